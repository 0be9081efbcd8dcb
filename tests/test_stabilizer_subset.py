"""The magnetic stabilizer only where it can switch on (issue 12 item 4: ``build(...,
max_field_T)``, used by the envs with their coil limit). Protects: the pre-compile onset
estimate is the compiled one, the dampers left out are exactly those whose onset is above
the bound, and under that bound the dynamics are bit-for-bit those of the full model."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from magbots.locomotion import apply_joint_damping
from magbots.physics import build
from magbots.scene import load_scene


@pytest.mark.parametrize("preset", ["fast", "balanced"])
def test_dampers_left_out_are_those_above_the_bound(preset):
    scene = load_scene("crawler")
    full = build(scene, preset)
    bound = 0.05
    part = build(scene, preset, max_field_T=bound)
    kept = int(np.sum(full.stabilizer_onset_T < bound))
    assert len(part.stabilizer_actuators) == kept
    np.testing.assert_allclose(
        np.sort(part.stabilizer_onset_T), np.sort(full.stabilizer_onset_T[full.stabilizer_onset_T < bound]),
        rtol=1e-9,
    )
    if preset == "balanced":  # the 8 half-length end segments (35.8 mT) of 32
        assert kept == 8 and full.model.nu - part.model.nu == 24


def test_dynamics_under_the_bound_are_identical():
    scene = load_scene("crawler")
    runs = []
    for bound in (None, 0.05):
        built = build(scene, "balanced", max_field_T=bound)
        apply_joint_damping(built, 6e-4)
        m, d = built.model, mujoco.MjData(built.model)
        for k in range(400):  # a 50 mT square wave: the end segments' dampers switch on
            built.set_field(d, np.array([0.0, 0.0, 0.05 if (k // 100) % 2 == 0 else -0.05]))
            mujoco.mj_step(m, d, 5)
        runs.append(d.qpos.copy())
    np.testing.assert_array_equal(runs[0], runs[1])
