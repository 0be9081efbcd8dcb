"""The FE continuum ring (magbots.reference.ring): its rest geometry against the reduced
model's, and the reduced model's ring shapes against it where they are meant to agree
(docs/metamaterials.md, "The continuum ring")."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

pytest.importorskip("skfem")

import magbots
from magbots.cli import main
from magbots.measure_2d import inner_area_m2, polygon_area_m2
from magbots.physics import build
from magbots.reference.mesh import FILM_BODY
from magbots.reference.ring import RingReference, field_T, ring_point, without_interaction
from magbots.reference.ring import main as ring_main
from magbots.scene import load_scene

L, T, T_F = 15e-3, 2e-3, 0.3e-3


def _areas(model: RingReference) -> tuple[float, float]:
    """Cell and film areas in the plane (m^2)."""
    area = model.asm.volume / model.width_m
    return float(area[model.mesh.body != FILM_BODY].sum()), float(area[model.mesh.body == FILM_BODY].sum())


@pytest.mark.parametrize(
    ("scene", "corner", "cells_m2", "films_m2"),
    [
        # a mitre cuts T^2 / 2 off each cell's corner end; strips L / 2 + L / 2 per joint, plus
        # a T_F^2 film square at each corner
        ("ring-outside", "mitre", 8 * (L * T - T * T / 2), 8 * L * T_F + 4 * T_F**2),
        # inside: the mitre fills the notch (+T^2 / 2 per cell); the concave corner's square
        # sits on both strips' last T_F
        ("ring-inside", "mitre", 8 * (L * T + T * T / 2), 8 * L * T_F - 4 * T_F**2),
        ("ring-inside", "notch", 8 * L * T, 8 * L * T_F - 4 * T_F**2),
    ],
)
def test_the_rest_ring_is_the_reduced_models_outline(scene, corner, cells_m2, films_m2):
    """Protects the geometry the comparison rests on: the FE ring's inner boundary at rest
    encloses the reduced model's rest inner area (measure_2d) exactly, each cell and film
    patch has the area its reading gives it (a mesh with a gap or an overlap fails), and each
    joint's two cells share exactly one node (the hinge under the film)."""
    sc = load_scene(scene)
    model = RingReference(sc.structure, inside_corner=corner)
    U = np.zeros(model.asm.n_dofs)
    built = build(sc, "fast")
    import mujoco

    data = mujoco.MjData(built.model)
    mujoco.mj_forward(built.model, data)
    assert polygon_area_m2(model.inner_polygon(U)) == pytest.approx(inner_area_m2(built, data), rel=1e-9)
    cells, films = _areas(model)
    assert cells == pytest.approx(cells_m2, rel=1e-9)
    assert films == pytest.approx(films_m2, rel=1e-9)
    assert [len(np.intersect1d(a, b)) for a, b in model.faces] == [1] * 8
    assert model.cell_overlap_m(U) < 1e-12
    energy, grad, _ = model.energy_fn((0.0, 0.0))[0](U, False)
    assert abs(energy) < 1e-20 and np.abs(grad).max() < 1e-9


def test_the_octagon_agrees_with_the_reduced_model():
    """Protects the reduced ring where the continuum confirms it: ring-inside at +10 mT (the
    octagon: the side middles fold out, the corners on their stops at the rest turning, as
    the mitre reading has them). Measured on the default mesh: area 1.1724 FE against 1.1630
    reduced (-0.8 %), total strain energy 0.335 against 0.352 mJ (+5 %; the mitred cells'
    6.7 % more magnetic moment, see the module doc). The notch reading, whose corners can
    unfold until the notch shuts, folds the other way instead (below)."""
    sc = load_scene("ring-inside")
    model = RingReference(sc.structure)
    point = ring_point(model, model.solve(field_T("y", 10.0)), 10.0)
    assert point["converged"] and point["stable"] and not point["warnings"] and point["snap_throughs"] == []
    reduced = magbots.static(without_interaction(sc), 10.0, preset="balanced").to_dict()
    assert point["area_ratio"] == pytest.approx(reduced["area_ratio"], rel=0.02)
    assert point["strain_energy_mJ"]["total"] == pytest.approx(reduced["strain_energy_mJ"]["total"], rel=0.10)
    assert point["fixed_dof_reaction_N"] < 1e-9  # the symmetric octagon: no net torque


def test_the_notch_reading_lets_the_corners_unfold():
    """Protects the reading parameter (inside_corner): with the notch the corners of
    ring-inside unfold under +10 mT (their turning falls, the middles fold far) and the ring
    contracts (measured 0.745) instead of opening into the octagon (1.17 with the mitre)."""
    model = RingReference(load_scene("ring-inside").structure, inside_corner="notch")
    point = ring_point(model, model.solve(field_T("y", 10.0)), 10.0)
    assert point["converged"]
    assert point["area_ratio"] < 0.9
    corners = point["joint_turning_deg"][1::2]
    assert all(a < -60.0 for a in corners)


def test_the_ring_reference_refuses_what_it_cannot_mesh():
    sc = load_scene("ring-outside")
    with pytest.raises(ValueError, match="inside_corner"):
        RingReference(sc.structure, inside_corner="round")
    with pytest.raises(ValueError, match="one closed ring"):
        RingReference(load_scene("metamaterial-packed").structure)
    with pytest.raises(ValueError, match=r"open|closed"):
        RingReference(load_scene("two-cell-a").structure)


def test_magbots_reference_meshes_a_ring(capsys):
    """The CLI: a ring's FE point with its area ratio; a lattice is refused in one line."""
    assert main(["reference", "ring-outside", "--field-mt", "5", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["scene"] == "ring-outside" and out["converged"]
    assert 1.2 < out["area_ratio"] < 1.45 and math.isfinite(out["strain_energy_mJ"]["total"])
    assert main(["reference", "metamaterial-packed", "--field-mt", "5"]) == 2
    err = capsys.readouterr().err
    assert "lattice" in err and len(err.strip().splitlines()) == 1


def test_the_comparison_command_refuses_bad_fields(capsys):
    assert ring_main(["--fields", "a,b"]) == 2
    assert "--fields" in capsys.readouterr().err
    assert ring_main(["--refine", "0"]) == 2


def test_the_reduced_shape_is_aligned_onto_the_fe_ring():
    """The figure's alignment (least squares over the cells' centres) undoes a turn and a
    drift of the free reduced ring exactly."""
    from magbots.reference.ring import _aligned

    rng = np.random.default_rng(0)
    shape = rng.normal(size=(64, 2))
    centres = np.array([c.mean(axis=0) for c in np.array_split(shape, 8)])
    a = 0.7
    rot = np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]])
    moved = shape @ rot.T + np.array([3.0, -2.0])
    assert np.allclose(_aligned(moved, centres), shape, atol=1e-12)


def test_the_comparison_plot_is_written_whole(tmp_path, capsys):
    """--plot draws the FE and reduced shapes (a rest ring here, no solve) to a .png, written
    atomically; a bad file name is refused before any solve."""
    from magbots.reference.ring import plot

    model = RingReference(load_scene("ring-outside").structure)
    U = np.zeros(model.asm.n_dofs)
    reduced = magbots.static("ring-outside", 0.0, preset="fast").to_dict()
    row = {"field_mT": 0.0,
           "fe": {"converged": True, "area_ratio": 1.0, "shape_mm": (model.centerline(U) * 1e3).tolist(),
                  "cell_centres_mm": (model.cell_centres(U) * 1e3).tolist()},
           "reduced": {"area_ratio": reduced["area_ratio"], "shape_mm": reduced["shape_mm"]}}
    out = tmp_path / "ring.png"
    plot([{"scene": "ring-outside", "rows": [row]}], str(out))
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert [p.name for p in tmp_path.iterdir()] == ["ring.png"]
    assert ring_main(["--fields", "5", "--plot", str(tmp_path / "ring.svg")]) == 2
    assert "--plot" in capsys.readouterr().err


def test_the_flowers_stiffness_agrees_with_the_reduced_model():
    """Protects magbots stiffness against the continuum where both hold: ring-outside's
    flower at +10 mT compressed along x by 0.25 % between frictionless platens (FE: penalty
    walls on every node) reads 0.463 kPa in the FE and 0.461 kPa reduced (-0.4 %); both
    linear (the FE's half-strain reading within 0.2 %). Either side's platens, reaction or
    normalization (W x the rest side across) going wrong moves it far outside 3 %."""
    from magbots.reference.ring import compress
    from magbots.stiffness import stiffness_report

    sc = load_scene("ring-outside")
    model = RingReference(sc.structure)
    sol = model.solve(field_T("y", 10.0))
    fe = [compress(model, sol, e) for e in (0.0025, 0.00125)]
    assert all(c.converged and not c.warnings for c in fe)
    assert fe[1].stiffness_kPa == pytest.approx(fe[0].stiffness_kPa, rel=0.01)
    assert fe[0].side_m == pytest.approx(2 * L, rel=1e-12)
    reduced = stiffness_report(build(sc, "balanced"), 10.0, "x", 0.0025)
    assert reduced["converged"]
    assert fe[0].stiffness_kPa == pytest.approx(reduced["effective_stiffness_kPa"], rel=0.03)
