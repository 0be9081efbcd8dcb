"""The substrate's contact points (``Preset.floor_contact = "edges"``, issue 12 item 4).

Protects: a flat chain touches the floor at one point per edge line (n + 1 per cell, the
cell's shared edges merged) instead of four box corners per segment; the points carry the
chain's whole weight and are as stiff together as the corners they replace (same rest
penetration, from merged_solimp); the points do not touch anything but the floor and carry
no mass; a free chain's statics equal those of the box contacts; bad values are refused.
The measured equivalence of the crawler's gait is in docs/dynamics.md (too slow to test)."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from magbots.errors import InputError
from magbots.measure import amplitude_m, centerline, energies
from magbots.physics import build
from magbots.physics.substrate import CONTACT_SOLIMP, merged_solimp
from magbots.presets import PRESETS
from magbots.scene import load_scene
from magbots.statics import StaticSolver


def _rest(floor_contact: str, steps: int = 3000):
    built = build(load_scene("crawler"), PRESETS["balanced"].with_(floor_contact=floor_contact))
    m = built.model
    d = mujoco.MjData(m)
    for _ in range(steps):
        mujoco.mj_step(m, d)
    return built, d


def _normal_force(m: mujoco.MjModel, d: mujoco.MjData) -> float:
    total, f = 0.0, np.zeros(6)
    for i in range(d.ncon):
        mujoco.mj_contactForce(m, d, i, f)
        total += f[0]
    return total


def test_flat_chain_touches_at_its_edge_lines_with_the_boxes_weight_and_stiffness():
    box, d_box = _rest("shape")
    edges, d_edges = _rest("edges")
    n, cells = PRESETS["balanced"].segments_per_cell, box.scene.structure.n_cells
    assert d_box.ncon == 4 * n * cells  # four corners per flat box
    assert d_edges.ncon == (n + 1) * cells  # the bottom edge lines, shared ones merged
    assert edges.model.npair == 2 * (n + 1) * cells  # bottom and top points
    weight = float(np.sum(edges.model.body_mass)) * 9.81
    assert _normal_force(edges.model, d_edges) == pytest.approx(weight, rel=1e-6)
    # merged_solimp: the points together are as stiff as the corners (one point with the
    # floor's own solimp sank 3.1x deeper)
    z_box = d_box.qpos[box.model.joint("root_z").qposadr[0]]
    z_edges = d_edges.qpos[edges.model.joint("root_z").qposadr[0]]
    assert z_box < 0 and z_edges == pytest.approx(z_box, rel=0.05)


def test_edge_points_are_massless_and_touch_only_the_floor():
    shape = build(load_scene("crawler"), PRESETS["balanced"].with_(floor_contact="shape")).model
    edges = build(load_scene("crawler"), "balanced").model
    assert np.allclose(edges.body_mass, shape.body_mass, rtol=1e-12)
    assert np.allclose(edges.body_inertia, shape.body_inertia, rtol=1e-12)
    spheres = edges.geom_type == mujoco.mjtGeom.mjGEOM_SPHERE
    assert spheres.sum() == edges.npair
    assert not np.any(edges.geom_contype[spheres] | edges.geom_conaffinity[spheres])
    # the boxes no longer touch the floor themselves
    boxes = edges.geom_type == mujoco.mjtGeom.mjGEOM_BOX
    assert not np.any(edges.geom_conaffinity[boxes])


def test_merged_solimp_is_the_floors_for_one_and_stiffer_for_more():
    assert merged_solimp(1) == pytest.approx(list(CONTACT_SOLIMP))
    dmin, dmax = CONTACT_SOLIMP[:2]
    for m in (2, 4):
        d_min, d_max = merged_solimp(m)[:2]
        # regularization (1 - d) / d divided by m
        assert (1 - d_min) / d_min == pytest.approx((1 - dmin) / dmin / m, rel=1e-12)
        assert (1 - d_max) / d_max == pytest.approx((1 - dmax) / dmax / m, rel=1e-12)


def test_statics_on_the_floor_equal_the_box_contacts():
    out = {}
    for fc in ("shape", "edges"):
        built = build(load_scene("four-cell-sas"), PRESETS["fast"].with_(floor_contact=fc))
        solver = StaticSolver(built)
        r = solver.solve(np.array([0.0, 0.0, -0.01]))
        assert r.converged
        out[fc] = (amplitude_m(centerline(built, solver.data)), energies(built, solver.data).strain_J)
    assert out["edges"][0] == pytest.approx(out["shape"][0], rel=1e-2)
    assert out["edges"][1] == pytest.approx(out["shape"][1], rel=2e-2)


def test_bad_floor_contact_is_refused():
    with pytest.raises(InputError, match="floor_contact"):
        PRESETS["balanced"].with_(floor_contact="corners")
