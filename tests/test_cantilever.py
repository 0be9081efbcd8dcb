"""The magnetic cantilever against beam theory, and the magnetic torque against m x B.

The scene ``cantilever`` is one magnetic cell (15 x 7 x 2 mm, film on one face) clamped at
its left end, magnetized along its length; a field along +z puts the uniform couple
c = M W T_c B per unit length on it. References:
- small deflection: Euler-Bernoulli (``theory.cantilever_small_deflection``) with the
  builder's bilayer EI (``builder.cell_bending_stiffness``);
- large deflection: the exact elastica (``theory.cantilever_large_deflection``).
The hinge chain has half-length end segments, so the tip deflection converges at second
order in the hinge spacing L / (n - 1) (MUJOCO4.md).
"""

from __future__ import annotations

import itertools
import math

import mujoco
import numpy as np
import pytest

from magbots import theory
from magbots.physics import build
from magbots.physics.builder import cell_bending_stiffness
from magbots.physics.magnetic import moments_world, torque
from magbots.presets import PRESETS
from magbots.scene import load_scene, scene_from_dict
from magbots.statics import StaticSolver

SMALL_FIELD_T = 1e-4  # tip angle ~7e-3 rad: the nonlinearity is ~2e-5 of the response
LARGE_FIELD_T = 0.05  # tip angle ~1.33 rad
#: Large-deflection tolerance at the accurate preset, on both the tip angle and the tip
#: deflection against the exact elastica (measured: 0.08 % and 0.36 % at 12 segments).
LARGE_TOLERANCE = 5e-3


@pytest.fixture(scope="module")
def scene():
    return load_scene("cantilever")


def _beam(scene):
    cell = scene.structure.cells[0]
    ei = cell_bending_stiffness(cell, scene.structure)
    c_per_T = cell.magnetization_A_per_m * cell.width_m * cell.thickness_m
    return cell.length_m, ei, c_per_T


def _tip(built, data) -> tuple[float, np.ndarray]:
    seg = built.segments[-1]
    ex = data.xmat[seg.body_id].reshape(3, 3)[:, 0]
    return math.atan2(ex[2], ex[0]), data.xpos[seg.body_id] + ex * seg.length_m


def _solve(scene, field_T: float, preset):
    built = build(scene, preset)
    solver = StaticSolver(built)
    result = solver.solve(np.array([0.0, 0.0, field_T]))
    assert result.converged, result.warnings
    assert not result.warnings, result.warnings
    return _tip(built, solver.data)


def test_small_deflection_matches_euler_bernoulli_at_accurate(scene):
    length, ei, c_per_T = _beam(scene)
    angle, tip = _solve(scene, SMALL_FIELD_T, "accurate")
    theta_ref, w_ref = theory.cantilever_small_deflection(c_per_T * SMALL_FIELD_T, length, ei)
    assert angle == pytest.approx(theta_ref, rel=1e-2)
    assert tip[2] == pytest.approx(w_ref, rel=1e-2)
    assert tip[0] == pytest.approx(length, rel=1e-3)


def test_tip_deflection_converges_at_second_order(scene):
    length, ei, c_per_T = _beam(scene)
    _, w_ref = theory.cantilever_small_deflection(c_per_T * SMALL_FIELD_T, length, ei)
    ns = (4, 8, 16)
    errors = []
    for n in ns:
        _, tip = _solve(scene, SMALL_FIELD_T, PRESETS["accurate"].with_(segments_per_cell=n))
        errors.append(abs(tip[2] / w_ref - 1.0))
    assert errors[0] > errors[1] > errors[2]
    pairs = list(zip(ns, errors, strict=True))
    for (n1, e1), (n2, e2) in itertools.pairwise(pairs):
        order = math.log(e1 / e2) / math.log((n2 - 1) / (n1 - 1))
        assert 1.7 < order < 2.3, (n1, n2, errors)


def test_large_deflection_matches_exact_elastica_at_accurate(scene):
    length, ei, c_per_T = _beam(scene)
    exact = theory.cantilever_large_deflection(c_per_T * LARGE_FIELD_T, length, ei)
    assert exact.tip_angle_rad > 1.0
    angle, tip = _solve(scene, LARGE_FIELD_T, "accurate")
    assert angle == pytest.approx(exact.tip_angle_rad, rel=LARGE_TOLERANCE)
    assert tip[2] == pytest.approx(exact.tip_z, rel=LARGE_TOLERANCE)
    assert tip[0] == pytest.approx(exact.tip_x, rel=LARGE_TOLERANCE, abs=LARGE_TOLERANCE * length)


def test_large_deflection_error_decreases_with_segments(scene):
    length, ei, c_per_T = _beam(scene)
    exact = theory.cantilever_large_deflection(c_per_T * LARGE_FIELD_T, length, ei)
    errors = []
    for n in (4, 8, 16):
        angle, _ = _solve(scene, LARGE_FIELD_T, PRESETS["accurate"].with_(segments_per_cell=n))
        errors.append(abs(angle / exact.tip_angle_rad - 1.0))
    assert errors[0] > errors[1] > errors[2]
    assert errors[0] / errors[2] > 10.0  # ~ (15 / 3)^2 = 25 at second order


def _generalized_magnetic_force(built, data, field_T: np.ndarray) -> np.ndarray:
    """sum over segments of J_rot^T (m_world x B)."""
    m, jacp, jacr = built.model, np.zeros((3, built.model.nv)), np.zeros((3, built.model.nv))
    out = np.zeros(m.nv)
    taus = torque(moments_world(built, data), field_T)
    for seg, tau in zip(built.segments, taus, strict=True):
        mujoco.mj_jacBody(m, data, jacp, jacr, seg.body_id)
        out += jacr.T @ tau
    return out


def _random_field(rng, axes) -> np.ndarray:
    field = np.zeros(3)
    for a in axes:
        field[{"x": 0, "z": 2}[a]] = rng.uniform(-0.2, 0.2)
    return field


def test_torque_is_m_cross_b_at_arbitrary_orientations(scene):
    built = build(scene, "balanced")
    data = mujoco.MjData(built.model)
    rng = np.random.default_rng(7)
    for _ in range(20):
        data.qpos[:] = rng.uniform(-math.pi, math.pi, built.model.nq)
        field = _random_field(rng, ("x", "z"))
        built.set_field(data, field)
        mujoco.mj_forward(built.model, data)
        expected = _generalized_magnetic_force(built, data, field)
        assert np.linalg.norm(expected) > 0
        err = np.linalg.norm(data.qfrc_actuator - expected) / np.linalg.norm(expected)
        assert err < 1e-12


def _free_scene():
    return scene_from_dict(
        {
            "name": "free-three",
            "structure": {"cells": 3, "joints": "S-A", "sides": "+/-", "magnetization": ["+x", "-z", "-x"]},
            "arena": {"support": "free"},
            "field": {"axes": ["x", "z"]},
            "effects": {"names": ["magnetic-torque"]},
        }
    )


def test_free_chain_torque_exact_and_net_force_zero():
    built = build(_free_scene(), "fast")
    m = built.model
    data = mujoco.MjData(m)
    rng = np.random.default_rng(11)
    slides = [d for d in built.root_dofs if m.jnt_type[m.dof_jntid[d]] == mujoco.mjtJoint.mjJNT_SLIDE]
    assert len(slides) == 2
    for _ in range(20):
        data.qpos[:] = rng.uniform(-math.pi, math.pi, m.nq)
        data.qpos[m.jnt_qposadr[m.dof_jntid[slides]]] = rng.uniform(-0.1, 0.1, 2)
        field = _random_field(rng, ("x", "z"))
        built.set_field(data, field)
        mujoco.mj_forward(m, data)
        scale = np.linalg.norm(data.qfrc_actuator)
        assert scale > 0
        assert np.max(np.abs(data.qfrc_actuator[slides])) <= 1e-12 * scale
        expected = _generalized_magnetic_force(built, data, field)
        assert np.linalg.norm(data.qfrc_actuator - expected) <= 1e-12 * np.linalg.norm(expected)
