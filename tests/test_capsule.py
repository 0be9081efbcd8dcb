"""Capsule segments (scene ``[solver] segment_shape = "capsule"``, issue 12 item 2).

Protects: a capsule chain has exactly the box chain's masses and inertias (only the contact
geometry differs), its capsules are the cell's thickness and touch the floor, the option is
validated, and its statics stay close to the box chain's (the measured differences are in
docs/dynamics.md)."""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np
import pytest

from magbots.errors import SceneError
from magbots.measure import amplitude_m, centerline, energies
from magbots.physics import build
from magbots.physics.substrate import FLOOR_BIT
from magbots.presets import PRESETS
from magbots.scene import load_scene, scene_from_dict
from magbots.statics import StaticSolver


def _shaped(name: str, shape: str):
    return dataclasses.replace(load_scene(name), segment_shape=shape)


@pytest.mark.parametrize("preset", ["fast", "balanced"])
def test_capsule_chain_has_the_box_chains_mass_and_inertia(preset):
    box = build(_shaped("crawler", "box"), preset).model
    cap = build(_shaped("crawler", "capsule"), preset).model
    assert cap.nbody == box.nbody and cap.nv == box.nv
    for key in ("body_mass", "body_inertia", "body_ipos"):
        np.testing.assert_allclose(getattr(cap, key), getattr(box, key), rtol=1e-12, atol=1e-18)
    # the box's values are the cell's: rho L W T per segment, summing to the cells' masses
    cell = load_scene("crawler").structure.cells[0]
    from magbots.materials import get_material

    rho = get_material(cell.material).density_kg_per_m3
    expected = 4 * rho * cell.length_m * cell.width_m * cell.thickness_m
    assert float(np.sum(cap.body_mass)) == pytest.approx(expected, rel=1e-12)


def test_capsules_are_the_cells_thickness_and_touch_the_floor():
    # the capsules' own contacts (floor_contact "shape"; "edges": tests/test_floor_contact.py)
    built = build(_shaped("crawler", "capsule"), PRESETS["balanced"].with_(floor_contact="shape"))
    m = built.model
    caps = [g for g in range(m.ngeom) if m.geom_type[g] == mujoco.mjtGeom.mjGEOM_CAPSULE]
    assert len(caps) == len(built.segments)
    cell = built.scene.structure.cells[0]
    for g, seg in zip(caps, built.segments, strict=True):
        assert m.geom_size[g][0] == pytest.approx(cell.thickness_m / 2)
        assert m.geom_size[g][1] == pytest.approx(seg.length_m / 2)
        assert m.geom_conaffinity[g] & FLOOR_BIT
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    # flat on the floor: two contacts per capsule (a box gives four corners)
    assert d.ncon == 2 * len(caps)
    # the capsule's axis lies along the segment (x), so its lowest point is at z = 0
    assert np.allclose(d.geom_xmat[caps][:, 8], 0.0, atol=1e-12)


def test_segment_shape_is_validated():
    raw = {"structure": {"cells": 2, "joints": "S"}, "solver": {"segment_shape": "sphere"}}
    with pytest.raises(SceneError, match="segment_shape"):
        scene_from_dict(raw)
    assert scene_from_dict({"structure": {"cells": 2, "joints": "S"}}).segment_shape == "box"


def _statics(shape: str, field_T: float) -> tuple[float, float]:
    built = build(_shaped("four-cell-sas", shape), "balanced")
    solver = StaticSolver(built)
    r = solver.solve(np.array([0.0, 0.0, field_T]))
    assert r.converged
    return amplitude_m(centerline(built, solver.data)), energies(built, solver.data).strain_J


@pytest.mark.parametrize("field_T", [0.01, -0.01])
def test_capsule_statics_close_to_box_statics(field_T):
    """Measured (balanced): amplitude -1.9 / +0.3 %, strain energy -3.4 / -6.6 % at +/-10 mT;
    the shapes differ only where segments touch the floor (a box's corner, a capsule's side)."""
    a_box, e_box = _statics("box", field_T)
    a_cap, e_cap = _statics("capsule", field_T)
    assert a_cap == pytest.approx(a_box, rel=0.03)
    assert e_cap == pytest.approx(e_box, rel=0.08)


def test_env_takes_the_segment_shape():
    import gymnasium as gym

    import magbots.gym  # noqa: F401  (registers the envs)
    from magbots.errors import InputError

    env = gym.make("magbots/Crawler-v0", disable_env_checker=True, segment_shape="capsule")
    m = env.unwrapped.model
    assert int(np.sum(m.geom_type == mujoco.mjtGeom.mjGEOM_CAPSULE)) == len(env.unwrapped.built.segments)
    env.close()
    with pytest.raises(InputError, match="segment_shape"):
        gym.make("magbots/Crawler-v0", disable_env_checker=True, segment_shape="sphere")
