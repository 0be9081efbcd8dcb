"""The magnetic stabilizer (magbots.physics.magnetic.add_stabilizer): exact pitch tendons, no
effect at rest, O(h) in motion, and what it buys: stability over the explicit couple's limit."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from magbots.diagnostics import state_is_finite
from magbots.physics import build
from magbots.presets import PRESETS
from magbots.scene import load_scene


def _pitch(data: mujoco.MjData, body_id: int) -> float:
    """A body's rotation about the hinge axis (0, -1, 0): the angle of its x axis up from +x."""
    x = data.xmat[body_id].reshape(3, 3)[:, 0]
    return float(np.arctan2(x[2], x[0]))


@pytest.mark.parametrize("scene_name", ["eight-cell", "cantilever", "crawler"])
def test_pitch_tendons_are_the_segments_pitch(scene_name):
    """Every damper acts on a tendon equal to its segment's pitch, on both branches of the
    middle-rooted chain and on a clamped one (to machine precision, at random poses)."""
    built = build(load_scene(scene_name), "fast")
    m, d = built.model, mujoco.MjData(built.model)
    magnetic = [s for s in built.segments if np.any(s.moment_body_Am2)]
    clamped = built.scene.arena.support == "clamped"
    assert len(built.stabilizer_actuators) == len(magnetic) - (1 if clamped else 0)
    rng = np.random.default_rng(3)
    for _ in range(5):
        d.qpos[:] = rng.uniform(-1.0, 1.0, m.nq)
        mujoco.mj_forward(m, d)
        for aid in built.stabilizer_actuators:
            tendon = m.actuator_trnid[aid, 0]
            body = m.body(m.tendon(tendon).name.removesuffix("_pitch")).id
            wrapped = np.angle(np.exp(1j * (_pitch(d, body) - d.ten_length[tendon])))
            assert abs(wrapped) < 1e-12


def test_damper_gain_and_control():
    """c = beta h |m| per tesla, ctrl = |B| where h omega > onset, else 0: the damping torque
    is -beta h |m| |B| pitch' on the segments whose explicit couple needs it."""
    p = PRESETS["fast"]
    built = build(load_scene("crawler"), p)
    m, d = built.model, mujoco.MjData(built.model)
    built.set_field(d, np.array([0.0, 0.0, -0.01]))
    for aid in built.stabilizer_actuators:
        body = m.body(m.tendon(m.actuator_trnid[aid, 0]).name.removesuffix("_pitch")).id
        seg = next(s for s in built.segments if s.body_id == body)
        kv = p.magnetic_damping * p.timestep_s * np.linalg.norm(seg.moment_body_Am2)
        assert m.actuator_gainprm[aid, 2] == pytest.approx(-kv, rel=1e-12)
        inertia = m.body_inertia[body, 1]
        h_omega = p.timestep_s * np.sqrt(np.linalg.norm(seg.moment_body_Am2) * 0.01 / inertia)
        assert d.ctrl[aid] == (0.01 if h_omega > p.magnetic_damping_onset else 0.0)
    on = d.ctrl[built.stabilizer_actuators] > 0
    assert 0 < on.sum() < len(on)  # at 10 mT and 1 ms (onset 0.5): the short end segments only
    d.qvel[:] = np.random.default_rng(0).normal(size=m.nv)
    mujoco.mj_forward(m, d)
    force = d.actuator_force[built.stabilizer_actuators]
    velocity = d.actuator_velocity[built.stabilizer_actuators]
    gains = m.actuator_gainprm[built.stabilizer_actuators, 2]
    control = d.ctrl[built.stabilizer_actuators]
    np.testing.assert_allclose(force, gains * control * velocity, rtol=1e-12, atol=0)
    assert np.all(force[on] != 0.0) and np.all(force[~on] == 0.0)


def test_no_force_at_rest_so_the_same_equilibria():
    """At zero velocity the dampers exert nothing: at any pose and field the generalized
    forces are those without the stabilizer, so every equilibrium (forces in balance) is the
    same. (The step's acceleration is not: an implicit integrator solves (M + h D) a = f, so
    the damping D slows the approach, it does not move the rest point.)"""
    scene = load_scene("eight-cell")
    rng = np.random.default_rng(5)
    qpos = rng.uniform(-0.5, 0.5, build(scene, "fast").model.nq)
    forces = []
    for beta in (0.0, 2.0):
        built = build(scene, PRESETS["fast"].with_(magnetic_damping=beta))
        m, d = built.model, mujoco.MjData(built.model)
        d.qpos[:] = qpos
        d.qpos[1] += 0.02  # off the floor: no contact
        built.set_field(d, np.array([0.0, 0.0, -0.15]))
        mujoco.mj_forward(m, d)
        if beta:
            assert np.all(d.actuator_force[built.stabilizer_actuators] == 0.0)
        forces.append(d.qfrc_actuator + d.qfrc_passive)
    assert np.max(np.abs(forces[0])) > 1e-6
    np.testing.assert_allclose(forces[1], forces[0], rtol=0, atol=1e-15)


def test_its_effect_in_motion_is_of_order_the_timestep():
    """A free swing of the cantilever (20 mT, undamped hinges): the stabilized trajectory
    differs from the plain one by O(beta h theta'), i.e. it vanishes with the timestep."""
    scene = load_scene("cantilever")

    def deviation(dt: float) -> float:
        runs = []
        for beta in (0.0, 2.0):
            preset = PRESETS["balanced"].with_(timestep_s=dt, magnetic_damping=beta,
                                               magnetic_damping_onset=0.0)  # always on
            built = build(scene, preset)
            m, d = built.model, mujoco.MjData(built.model)
            built.set_field(d, np.array([0.0, 0.0, 0.02]))
            tip = []
            for _ in range(round(0.05 / 1e-3)):
                mujoco.mj_step(m, d, nstep=round(1e-3 / dt))
                tip.append(_pitch(d, built.segments[-1].body_id))
            runs.append(np.array(tip))
        return float(np.max(np.abs(runs[1] - runs[0])) / np.max(np.abs(runs[0])))

    coarse, fine = deviation(1e-4), deviation(2.5e-5)
    assert coarse < 0.05
    assert fine < coarse / 2.5  # first order: 4x smaller step, at least 2.5x smaller effect


def test_over_the_couples_limit_only_the_stabilizer_keeps_it_finite():
    """The clamped cantilever at 200 mT flipped every 20 ms at dt = 1 ms (the explicit
    couple's limit there is ~6e-4 s): diverges without, stays finite with."""
    scene = load_scene("cantilever")
    finite = {}
    for beta in (0.0, PRESETS["fast"].magnetic_damping):
        built = build(scene, PRESETS["fast"].with_(magnetic_damping=beta))
        m, d = built.model, mujoco.MjData(built.model)
        for i in range(1000):
            built.set_field(d, np.array([0.0, 0.0, 0.2 if (i // 20) % 2 == 0 else -0.2]))
            mujoco.mj_step(m, d)
        finite[beta] = state_is_finite(d) and float(np.max(np.abs(d.qvel))) < 1e4
    assert finite == {0.0: False, PRESETS["fast"].magnetic_damping: True}
