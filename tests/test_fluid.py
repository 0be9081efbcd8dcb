"""The "fluid" and "buoyancy" effects (magbots/physics/fluid.py, buoyancy.py): present only
where a scene names them, forces of the right size and sign at the millimetre scale.

The references are typed here from the literature and SPEC.md, never read from the code:
a flat plate broadside at Re ~ 1e3 has C_d = 1.2 (Hoerner, "Fluid-dynamic drag": 1.1-1.3 at
aspect ratios 1-5); Blasius skin friction C_f = 1.328 / sqrt(Re); the potential-flow added
mass of a strip of width W moving broadside, rho pi W^2 / 4 per length; water 1000 kg/m3;
the swimmer's cells 7.5 x 3.5 x 1 mm at the robot's measured 1170 kg/m3; g = 9.81 m/s2.
"""

from __future__ import annotations

import dataclasses
import math

import mujoco
import numpy as np
import pytest

from magbots.errors import SceneError
from magbots.physics import build
from magbots.scene import load_scene, scene_from_dict, scene_names

SWIMMERS = ("frog-swimmer", "frog-swimmer-control")
G = 9.81
RHO_WATER = 1000.0
RHO_ROBOT = 1170.0  # the paper's whole-robot density (SPEC 1)
#: a flat plate broadside at Re ~ 1e3 (Hoerner); MuJoCo's blunt coefficient is C_d / 2 on
#: the area-matched ellipsoid (fluid.py's docstring)
PLATE_DRAG_COEFFICIENT = 1.2
#: MuJoCo's ellipsoid-model defaults kept for angular drag, Kutta and Magnus lift
MUJOCO_ANGULAR, MUJOCO_KUTTA, MUJOCO_MAGNUS = 1.5, 1.0, 1.0
CELL_L, CELL_W, CELL_T, N_CELLS = 7.5e-3, 3.5e-3, 1e-3, 4
CELL_VOLUME = CELL_L * CELL_W * CELL_T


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
    coefficients = m.geom_fluid[fluid_geoms(m), 1:6]  # blunt, slender, angular, Kutta, Magnus
    blasius = 1.328 / math.sqrt(1000 * 0.1 * 7.5e-3 / 1e-3)  # Re = rho v L / mu at 0.1 m/s
    np.testing.assert_allclose(
        coefficients,
        np.tile([PLATE_DRAG_COEFFICIENT / 2, blasius, MUJOCO_ANGULAR, MUJOCO_KUTTA, MUJOCO_MAGNUS],
                 (len(coefficients), 1)),
        rtol=1e-12,
    )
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
    area = N_CELLS * CELL_L * CELL_W  # 105 mm^2 flat
    assert sum(c.length_m * c.width_m for c in swimmer.scene.structure.cells) == pytest.approx(area)
    cd = PLATE_DRAG_COEFFICIENT
    z = swimmer.root_dofs[1]
    for v in (0.01, 0.07, 0.2):  # the speeds of the stroke (m/s)
        d = _state_with_root_velocity(swimmer, 0.0, -v)
        force = d.qfrc_fluid[z]
        hand = 0.5 * RHO_WATER * cd * area * v**2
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


def test_buoyancy_leaves_exactly_the_net_weight():
    """Gravity minus Archimedes: (rho_robot - rho_water) V g downward, from the literals.
    (Each of these model tests builds its own model: a shared fixture would credit the
    build to whichever test ran first, which misleads mutmut's test selection.)"""
    swimmer = build(load_scene("frog-swimmer"))
    m = swimmer.model
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    z = swimmer.root_dofs[1]
    net = -(d.qfrc_bias[z] - d.qfrc_gravcomp[z])  # gravity minus buoyancy, along +z
    assert net == pytest.approx(-(RHO_ROBOT - RHO_WATER) * N_CELLS * CELL_VOLUME * G, rel=1e-9)
    assert net < 0  # the robot sinks


def test_added_mass_is_the_strip_value_and_weightless():
    """The fluid adds rho pi W^2 / 4 per length of chain (potential flow, SPEC-sized cells:
    2.35x the solid mass), and that mass feels no weight."""
    swimmer = build(load_scene("frog-swimmer"))
    dry = build(dataclasses.replace(swimmer.scene, effects=frozenset({"magnetic-torque", "gravity"})))
    bodies = [s.body_id for s in swimmer.segments]
    added = float(np.sum(swimmer.model.body_mass[bodies]) - np.sum(dry.model.body_mass[bodies]))
    strip = RHO_WATER * math.pi * CELL_W**2 / 4 * N_CELLS * CELL_L
    assert added == pytest.approx(strip, rel=1e-9)
    assert added / (RHO_ROBOT * N_CELLS * CELL_VOLUME) == pytest.approx(2.35, rel=0.01)
    # weightless: fluid without buoyancy leaves exactly the solid's weight (below), with
    # buoyancy exactly the net weight (above); here the solid mass alone feels gravity
    assert float(np.sum(dry.model.body_mass[bodies])) == pytest.approx(RHO_ROBOT * N_CELLS * CELL_VOLUME)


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
    solid = 2 * 2272.0 * 15e-3 * 7e-3 * 2e-3  # two magnetic-pdms-20 cells (SPEC 1 sizes)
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
