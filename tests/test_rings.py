"""2D structures (issue 10): ring closure and its stability under `discrete` at every
preset, the area measure on known polygons, SPEC.md's shapes, effects only when named,
sweeps both ways, and the bad-input lines."""

from __future__ import annotations

import json
import math
import subprocess
import sys

import mujoco
import numpy as np
import pytest

from magbots import measure_2d
from magbots.errors import InputError, SceneError
from magbots.physics import build
from magbots.physics.model import BuiltModel
from magbots.reports_2d import make_solver, point
from magbots.scene import load_scene, scene_from_dict
from magbots.statics_planar import PlanarStaticSolver

RING = {
    "structure": {
        "cells": 8,
        "closed": True,
        "cells_per_side": 2,
        "joints": "A",
        "sides": "-",
        "magnetization": "alternating",
        "magnetization_frame": "world",
    },
    "field": {"axes": ["x", "y"]},
    "effects": {"names": ["magnetic-torque"]},
}


def _ring(**structure) -> dict:
    raw = json.loads(json.dumps(RING))
    raw["structure"].update(structure)
    return raw


@pytest.mark.parametrize("preset", ["fast", "balanced", "accurate"])
def test_ring_stays_closed_and_stable_under_discrete(preset):
    """The closure is exact in the static solve and stays closed (gap < 1 um) and finite
    through 0.1 s of dynamics at the preset's own step, released at -20 mT."""
    built = build(load_scene("ring-outside"), preset)
    solver = PlanarStaticSolver(built)
    for field_mT in (-5.0, -20.0):
        result = solver.solve(np.array([0.0, field_mT * 1e-3, 0.0]))
        assert result.converged, result.warnings
    # Newton closes exactly; a relaxed point keeps MuJoCo's soft closure (~1e-8 m)
    assert solver.closure_gap_m() < 1e-7
    m, d = built.model, mujoco.MjData(built.model)
    d.qpos[:] = solver.data.qpos
    built.set_field(d, np.array([0.0, -30e-3, 0.0]))  # a jump: the ring moves
    a, b = m.site("close_a").id, m.site("close_b").id
    worst = 0.0
    for _ in range(int(0.1 / m.opt.timestep)):
        mujoco.mj_step(m, d)
        worst = max(worst, float(np.linalg.norm(d.site_xpos[a] - d.site_xpos[b])))
    assert np.isfinite(d.qpos).all()
    assert worst < 1e-6, f"closure gap {worst:.2e} m at {preset}"


def test_polygon_area_on_known_shapes():
    square = np.array([[0, 0], [2, 0], [2, 2], [0, 2]], dtype=float)
    assert measure_2d.polygon_area_m2(square) == pytest.approx(4.0)
    assert measure_2d.polygon_area_m2(square[::-1]) == pytest.approx(4.0)  # orientation-free
    tri = np.array([[0, 0], [3, 0], [0, 4]], dtype=float)
    assert measure_2d.polygon_area_m2(tri) == pytest.approx(6.0)
    hexagon = np.array([[math.cos(t), math.sin(t)] for t in np.linspace(0, 2 * math.pi, 7)[:-1]])
    assert measure_2d.polygon_area_m2(hexagon) == pytest.approx(1.5 * math.sqrt(3))


def test_rest_ring_inner_area_is_the_square_inside_the_cells():
    built = build(load_scene("ring-outside"), "fast")
    d = mujoco.MjData(built.model)
    mujoco.mj_kinematics(built.model, d)
    assert measure_2d.area_ratio(built, d) == pytest.approx(1.0)
    # outside films: the cells' centrelines span 28 mm (30 mm outer, 2 mm thick), so the
    # inner faces bound a 26 mm square
    assert measure_2d.inner_area_m2(built, d) == pytest.approx(0.026**2, rel=1e-9)
    # the rest pose and area are the model's declared caches, filled once: a copy through the
    # constructor (as field_control_model makes) keeps them (an attribute set on the side broke it)
    assert built.rest_area_cache_m2 == pytest.approx(0.026**2, rel=1e-9)
    copy = BuiltModel(**built.__dict__)
    assert measure_2d.rest_data(copy) is measure_2d.rest_data(built) is built.rest_data_cache


def test_spec_shapes_outside_and_inside():
    """SPEC 2.6: ring-outside folds into a star / close-packed X under a negative field
    (area down), bends into a flower under a positive one (area up); SPEC 2.7: ring-inside
    bends (star) under a negative field and folds its side middles outward under a positive."""
    out = build(load_scene("ring-outside"), "fast")
    s = make_solver(out)
    neg = point(out, s, s.solve(np.array([0.0, -30e-3, 0.0])))
    assert neg["mode"] in ("star", "close-packed X") and neg["area_ratio"] < 0.5
    pos = point(out, s, s.solve(np.array([0.0, 20e-3, 0.0])))
    assert pos["mode"] == "flower" and pos["area_ratio"] > 1.1
    inside = load_scene("ring-inside")
    inside_built = build(
        scene_from_dict(
            {**RING, "structure": {**RING["structure"], "sides": "+", "magnetization": ["-x", "+x"] * 4}}
        ),
        "fast",
    )
    assert inside.structure.joints[0].side == 1
    s = make_solver(inside_built)
    neg = point(inside_built, s, s.solve(np.array([0.0, -10e-3, 0.0])))
    assert neg["mode"] == "star" and neg["joint_modes"][0::2] == ["in-bend"] * 4  # middles bend
    pos = point(inside_built, s, s.solve(np.array([0.0, 10e-3, 0.0])))
    assert pos["area_ratio"] > 1.0 and pos["mode"] == "octagon"
    assert [m for m in pos["joint_modes"][0::2]] == ["out-fold"] * 4  # the side middles fold out


@pytest.mark.parametrize("preset", ["fast", "balanced"])
def test_cells_do_not_pass_through_each_other_in_the_dynamics(preset):
    """Cell contact in MuJoCo's dynamics (the relaxation method, `magbots view`, an exported
    model): the flat ring stepped to -40 mT folds into the close-packed X and, 1.5 s later,
    rests with its cells less than 0.1 mm inside each other at the statics' area within
    10 % (measured 12 / 24 um, area 0.0308 / 0.0526 against 0.0314 / 0.0551). With MuJoCo's
    default contact (solref 0.02 s) the cells ended 2.5 / 2.3 mm deep (a cell is 2 mm thick),
    area 0.28 / 0.071 (physics/cell_contact.py)."""
    built = build(load_scene("ring-outside"), preset)
    m, d = built.model, mujoco.MjData(built.model)
    mujoco.mj_forward(m, d)
    built.set_field(d, np.array([0.0, -40e-3, 0.0]))
    for _ in range(int(1.5 / m.opt.timestep)):
        mujoco.mj_step(m, d)
    assert np.isfinite(d.qpos).all()
    deepest = min((d.contact[k].dist for k in range(d.ncon)), default=0.0)
    assert d.ncon > 0 and deepest > -1e-4, f"cells {-deepest * 1e3:.3f} mm inside each other"
    solver = make_solver(built, "newton")
    static = point(built, solver, solver.solve(np.array([0.0, -40e-3, 0.0])))
    assert measure_2d.area_ratio(built, d) == pytest.approx(static["area_ratio"], rel=0.1)


def test_a_relaxed_state_with_cells_inside_each_other_is_not_converged():
    """The relaxation's contact is MuJoCo's: a state whose cells it leaves more than 0.1 mm
    inside each other is no equilibrium of the model and is reported not converged, with the
    depth. At the cell contact's stiffness the X at -40 mT passes (0.021 mm at balanced);
    at MuJoCo's default solref (0.02 s, the contact before) the same solve is flagged."""
    field = np.array([0.0, -40e-3, 0.0])
    built = build(load_scene("ring-outside"), "fast")
    ok = PlanarStaticSolver(built, "relaxation").solve(field)
    assert ok.converged and not any("inside each other" in w for w in ok.warnings), ok.warnings
    soft = build(load_scene("ring-outside"), "fast")
    soft.model.geom_solref[:] = [0.02, 1.0]
    bad = PlanarStaticSolver(soft, "relaxation").solve(field)
    assert not bad.converged
    assert any("inside each other" in w for w in bad.warnings), bad.warnings


def test_effects_only_when_named():
    bare = build(scene_from_dict(RING), "fast")
    assert bare.interaction is None
    assert bare.model.opt.disableflags & int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
    assert not np.any(bare.model.geom_contype)
    outside = build(load_scene("ring-outside"), "fast")
    assert outside.interaction is None and np.all(outside.model.geom_contype > 0)
    pytest.importorskip("magpylib")
    inside = build(load_scene("ring-inside"), "fast")
    assert inside.interaction is not None and len(inside.interaction.cells) == 8


def test_open_chain_point_has_null_area_ratio():
    built = build(load_scene("four-cell-sas"), "fast")
    s = make_solver(built)
    p = point(built, s, s.solve(np.array([0.0, 0.0, 5e-3])))
    assert p["area_ratio"] is None and p["converged"]


BAD = {
    "ring-not-closing": (_ring(cells=7), "4 x cells_per_side = 8"),
    "lattice-bad-shape": (
        {**_ring(), "structure": {**_ring()["structure"], "lattice": {"shape": [0, 4]}}},
        "lattice.shape",
    ),
    "in-plane-field-on-1d": ({"structure": {"cells": 2}, "field": {"axes": ["y"]}}, "field.axes"),
    "vertical-field-on-ring": ({**RING, "field": {"axes": ["z"]}}, "field.axes"),
    "gravity-on-ring": ({**RING, "effects": {"names": ["magnetic-torque", "gravity"]}}, "effects.names"),
}


@pytest.mark.parametrize("name", sorted(BAD))
def test_bad_2d_scenes_fail_with_one_line(name):
    raw, needle = BAD[name]
    with pytest.raises((SceneError, InputError)) as err:
        scene_from_dict(raw)
    assert needle in str(err.value) and "\n" not in str(err.value)


def test_cli_sweep_both_ways_and_bad_strain(tmp_path):
    env_cmd = [sys.executable, "-m", "magbots"]
    out = subprocess.run(
        [
            *env_cmd,
            "sweep",
            "ring-outside",
            "--from-mt",
            "-10",
            "--to-mt",
            "10",
            "--steps",
            "2",
            "--both-ways",
            "--preset",
            "fast",
            "--json",
        ],
        capture_output=True,
        text=True,
        check=True,
    )
    points = json.loads(out.stdout)["points"]
    assert [p["field_mT"] for p in points] == [-10, 0, 10, 0, -10]
    assert all(p["area_ratio"] is not None and "snapped" in p and p["converged"] for p in points)
    assert [p["direction"] for p in points] == ["start", "up", "up", "down", "down"]
    # a smooth response (leaving the rest state included) is never flagged as a snap
    assert not any(p["snapped"] for p in points) and all(p["energy_released_mJ"] == 0 for p in points)
    bad = subprocess.run(
        [*env_cmd, "stiffness", "ring-outside", "--field-mt", "-10", "--strain", "0.2", "--json"],
        capture_output=True,
        text=True,
    )
    assert bad.returncode == 2 and len(bad.stderr.strip().splitlines()) == 1 and "(0, 0.1]" in bad.stderr
    assert bad.stdout == ""


def _deepest_box_overlap_m(newton, q) -> float:
    """The deepest overlap (m) of any colliding box pair at q by the separating-axis test
    (the smallest overlap of the two boxes' projections over the four face normals),
    independent of the contact candidates the solve chose."""
    corners = newton.outlines.corners.positions(q).reshape(-1, 4, 2)
    deepest = 0.0
    for a, b in newton.box_pairs:
        depth = math.inf
        for box in (a, b):
            for e in (corners[box][1] - corners[box][0], corners[box][2] - corners[box][0]):
                axis = e / np.linalg.norm(e)
                pa, pb = corners[a] @ axis, corners[b] @ axis
                depth = min(depth, min(pa.max(), pb.max()) - max(pa.min(), pb.min()))
        deepest = max(deepest, depth)
    return deepest


def test_ring_inside_folds_shut_face_on_face_with_the_fe_joints():
    """With the FE joints' soft fold (assets/joints.toml) ring-inside's corner joints fold
    shut at -40 mT: two hinged boxes face on face, each far corner a few um inside the other
    box near its far corner. That corner is pushed out through the side face (the one the
    separating-axis test picks); it used to be paired with the end face, 20 nm behind,
    whose normal the hinge cannot follow: the multipliers crept (0.7 N against 0.02 N real)
    and the energy Newton failed. Now it converges with no overlap left."""
    pytest.importorskip("magpylib")
    from magbots.api import with_joint_model

    built = build(with_joint_model("ring-inside", "fe"), "balanced")
    solver = PlanarStaticSolver(built, "newton")
    result = solver.solve(np.array([0.0, -40e-3, 0.0]))
    assert result.converged, result.warnings
    newton = solver.energy_newton
    q = newton.last.q
    assert int(np.sum(newton.last.lam > 0.0)) >= 8  # the X's contacts, the folds among them
    assert _deepest_box_overlap_m(newton, q) < 1e-8


def test_sweep_plot_of_a_lattice(tmp_path, monkeypatch):
    """plots_2d.write_sweep_plot: the stiffness panel goes to a log scale where the readings
    span more than LOG_STIFFNESS_SPAN (a lattice's flat 0 mT reading against its folded
    ones), the snapshots of a lattice say they show its first ring, and the title is the
    figure's; a ring's stays linear."""
    import matplotlib.pyplot as plt

    from magbots import plots_2d

    square = [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]]
    points = [{"field_mT": b, "area_ratio": 1.0 - abs(b) / 100.0, "strain_energy_mJ": {"total": abs(b)},
               "effective_stiffness_kPa": k, "shape_mm": square, "mode": "flat", "direction": "up"}
              for b, k in ((-40.0, 0.004), (0.0, 0.7), (40.0, 0.004))]
    figures = []
    monkeypatch.setattr(plt, "close", lambda fig=None: figures.append(fig))
    plots_2d.write_sweep_plot(str(tmp_path / "lattice.png"), points, "a lattice", rings=16)
    ring = [dict(p, effective_stiffness_kPa=1.0 + i) for i, p in enumerate(points)]
    plots_2d.write_sweep_plot(str(tmp_path / "ring.png"), ring, "a ring")
    lattice_fig, ring_fig = figures
    assert lattice_fig.axes[2].get_yscale() == "log" and ring_fig.axes[2].get_yscale() == "linear"
    assert all("ring 1 of 16" in ax.get_title() for ax in lattice_fig.axes[3:])
    assert not any("ring 1 of" in ax.get_title() for ax in ring_fig.axes[3:])
    assert lattice_fig._suptitle.get_text() == "a lattice"
    assert (tmp_path / "lattice.png").read_bytes()[:4] == b"\x89PNG"
