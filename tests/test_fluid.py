"""The "fluid" and "buoyancy" effects (magbots/physics/fluid.py, buoyancy.py): present only
where a scene names them, forces of the right size and sign at the millimetre scale."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from magbots.physics import build
from magbots.physics import fluid as fluid_effect
from magbots.errors import SceneError
from magbots.materials import get_material
from magbots.scene import load_scene, scene_from_dict, scene_names

SWIMMERS = ("frog-swimmer", "frog-swimmer-control")
G = 9.81


@pytest.fixture(scope="module")
def swimmer():
    return build(load_scene("frog-swimmer"))


def fluid_geoms(model: mujoco.MjModel) -> np.ndarray:
    return np.flatnonzero(model.geom_fluid[:, 0] > 0)


@pytest.mark.parametrize("name", SWIMMERS)
def test_swimmer_scenes_build_exactly_their_effects(name):
    built = build(load_scene(name))
    m = built.model
    assert built.scene.effects == {"magnetic-torque", "gravity", "buoyancy", "fluid"}
    assert m.opt.density == pytest.approx(1000.0)
    assert m.opt.viscosity == 0.0  # MuJoCo's Stokes term off: viscosity is in the skin friction
    assert np.allclose(m.geom_fluid[fluid_geoms(m), 2], 1.328 / math.sqrt(1000 * 0.1 * 7.5e-3 / 1e-3))
    assert len(fluid_geoms(m)) == len(built.segments)  # one fluid proxy per segment
    assert not np.any(m.geom_type == mujoco.mjtGeom.mjGEOM_PLANE)  # no floor
    assert m.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_CONTACT  # no contact
    assert np.all(m.geom_contype == 0) and np.all(m.geom_conaffinity == 0)
    assert m.opt.gravity[2] == pytest.approx(-G)
    assert np.all(m.body_gravcomp[1:] > 0)  # buoyancy on every body
    assert m.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_AUTORESET


@pytest.mark.parametrize("name", [n for n in scene_names() if n not in SWIMMERS])
def test_land_scenes_have_no_fluid_and_no_buoyancy(name):
    scene = load_scene(name)
    assert not scene.has("fluid") and not scene.has("buoyancy")
    m = build(scene, "fast").model
    assert m.opt.density == 0.0 and m.opt.viscosity == 0.0
    assert len(fluid_geoms(m)) == 0
    assert np.all(m.body_gravcomp == 0.0)


def _state_with_root_velocity(built, vx: float, vz: float) -> mujoco.MjData:
    d = mujoco.MjData(built.model)
    x, z = built.root_dofs[:2]
    d.qvel[x], d.qvel[z] = vx, vz
    mujoco.mj_forward(built.model, d)
    return d


def test_broadside_drag_matches_the_plate_estimate_and_does_not_underflow(swimmer):
    scene = swimmer.scene
    area = sum(c.length_m * c.width_m for c in scene.structure.cells)  # 105 mm^2 flat
    cd = 2.0 * fluid_effect.DEFAULT_BLUNT_DRAG  # conventional C_d on the true area (1.2)
    z = swimmer.root_dofs[1]
    for v in (0.01, 0.07, 0.2):  # the speeds of the stroke (m/s)
        d = _state_with_root_velocity(swimmer, 0.0, -v)
        force = d.qfrc_fluid[z]
        hand = 0.5 * 1000.0 * cd * area * v**2
        assert force > 0  # opposes the (downward) motion
        assert force == pytest.approx(hand, rel=0.02)
        assert force > 1e-7  # far from underflow: 1.3e-5 N at 1 cm/s
    up = _state_with_root_velocity(swimmer, 0.0, +0.07).qfrc_fluid[z]
    down = _state_with_root_velocity(swimmer, 0.0, -0.07).qfrc_fluid[z]
    assert up == pytest.approx(-down)


def test_drag_is_quadratic_at_this_reynolds_number_and_small_edge_on(swimmer):
    x, z = swimmer.root_dofs[:2]
    f1 = _state_with_root_velocity(swimmer, 0.0, 0.05).qfrc_fluid[z]
    f2 = _state_with_root_velocity(swimmer, 0.0, 0.10).qfrc_fluid[z]
    assert f1 < 0 and f2 < 0
    assert f2 / f1 == pytest.approx(4.0, rel=1e-6)  # quadratic: Re ~ 1e3
    edge = _state_with_root_velocity(swimmer, 0.05, 0.0).qfrc_fluid[x]
    assert edge < 0
    # a plate moving in its own plane: end faces and skin friction (hand estimate 11 %)
    assert 0.05 * abs(f1) < abs(edge) < 0.2 * abs(f1)


def test_buoyancy_leaves_exactly_the_net_weight(swimmer):
    m = swimmer.model
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    z = swimmer.root_dofs[1]
    cells = swimmer.scene.structure.cells
    solid = sum(get_material(c.material).density_kg_per_m3 * c.volume_m3 for c in cells)
    volume = sum(c.volume_m3 for c in swimmer.scene.structure.cells)
    net = -(d.qfrc_bias[z] - d.qfrc_gravcomp[z])  # gravity minus buoyancy, along +z
    assert net == pytest.approx(-(solid - 1000.0 * volume) * G, rel=1e-9)
    assert net == pytest.approx(-(1 - 1000 / 1170) * solid * G, rel=1e-9)  # the robot sinks


def test_added_mass_is_the_strip_value_and_weightless(swimmer):
    m = swimmer.model
    total_added = 0.0
    for gid in fluid_geoms(m):
        body = m.geom_bodyid[gid]
        length = 2 * m.geom_size[gid - 1][0]  # the segment's box is the geom before its proxy
        width = 2 * m.geom_size[gid - 1][1]
        expected = fluid_effect.ADDED_MASS_FRACTION * 1000 * math.pi * width**2 / 4 * length
        box_mass = 1170.0 * np.prod(2 * m.geom_size[gid - 1])
        assert m.body_mass[body] == pytest.approx(box_mass + expected, rel=1e-6)
        total_added += expected
    solid = sum(1170.0 * c.volume_m3 for c in swimmer.scene.structure.cells)
    assert 2.0 < total_added / solid < 2.6  # rho pi W^2 / 4 against rho_b W T: 2.35


def _raw(effects, arena=None):
    raw = {"structure": {"cells": 2, "joints": "A", "magnetization": ["+x", "-x"]},
           "effects": {"names": effects}}
    if arena:
        raw["arena"] = arena
    return raw


def test_scene_validation_of_the_fluid_keys():
    with pytest.raises(SceneError, match="gravity"):
        scene_from_dict(_raw(["magnetic-torque", "buoyancy"]))
    with pytest.raises(SceneError, match="fluid_density_kg_per_m3"):
        scene_from_dict(_raw(["magnetic-torque", "fluid"], {"fluid_density_kg_per_m3": -1.0}))
    with pytest.raises(SceneError, match="fluid_blunt_drag"):
        scene_from_dict(_raw(["magnetic-torque", "fluid"], {"fluid_blunt_drag": "big"}))
    s = scene_from_dict(_raw(["magnetic-torque", "fluid"], {"fluid_blunt_drag": 0.9,
                                                             "fluid_viscosity_Pa_s": 0.0}))
    m = build(s, "fast").model
    assert np.allclose(m.geom_fluid[fluid_geoms(m), 1], 0.9)  # blunt drag coefficient
    assert np.allclose(m.geom_fluid[fluid_geoms(m), 2], 0.0)  # no viscosity: no skin friction
    assert np.all(m.body_gravcomp[1:] == 0.0)  # no gravity: nothing to compensate


def test_fluid_without_buoyancy_compensates_only_the_added_mass():
    s = scene_from_dict(_raw(["magnetic-torque", "gravity", "fluid"]))
    b = build(s, "fast")
    d = mujoco.MjData(b.model)
    mujoco.mj_forward(b.model, d)
    solid = sum(get_material(c.material).density_kg_per_m3 * c.volume_m3 for c in s.structure.cells)
    z = b.root_dofs[1]
    assert -(d.qfrc_bias[z] - d.qfrc_gravcomp[z]) == pytest.approx(-solid * G, rel=1e-9)


def test_per_cell_materials_and_per_joint_lists():
    raw = {"structure": {"cells": 3, "joints": "A-S", "magnetization": ["none", "+x", "-x"],
                         "gap_mm": [0.5, 1.5], "fold_stiffness_Nm_per_rad": [1e-6, 2e-6],
                         "cell": {"materials": ["pdms-15", "magnetic-pdms-15-3", "magnetic-pdms-15-3"]}}}
    s = scene_from_dict(raw)
    assert [c.material for c in s.structure.cells] == ["pdms-15", "magnetic-pdms-15-3", "magnetic-pdms-15-3"]
    assert s.structure.joints[0].gap_m is None and s.structure.joints[1].gap_m == pytest.approx(1.5e-3)
    assert [j.fold_stiffness_Nm_per_rad for j in s.structure.joints] == [1e-6, 2e-6]
    bad = {**raw, "structure": {**raw["structure"], "gap_mm": [1.0]}}
    with pytest.raises(SceneError, match="gap_mm"):
        scene_from_dict(bad)
    bad = {**raw, "structure": {**raw["structure"], "cell": {"materials": ["pdms-15"]}}}
    with pytest.raises(SceneError, match="materials"):
        scene_from_dict(bad)
    magnetic_foot = {**raw, "structure": {**raw["structure"], "magnetization": ["+x", "+x", "-x"]}}
    with pytest.raises(SceneError, match="not magnetic"):
        scene_from_dict(magnetic_foot)
