"""The measured, unshipped couple plugin (docs/couple-plugin, docs/dynamics.md "A cheaper
exact couple"): its generalized force equals the site-actuator couples' along a crawler
rollout, so the documented claim "exact" stays true. Skipped without a C compiler."""

from __future__ import annotations

import importlib.util
import os
import shutil
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
HAS_CC = bool(os.environ.get("CC") or shutil.which("cc") or shutil.which("gcc") or shutil.which("clang"))
pytestmark = pytest.mark.skipif(not HAS_CC, reason="no C compiler (the prototype plugin is C)")

#: relative tolerance on the generalized force (max |difference| / max |force|): the two sum
#: the same products in another order; measured 2.3e-13 over 100 random-action env steps
REL_TOL = 1e-12


@pytest.fixture(scope="module")
def measure(tmp_path_factory):
    import mujoco

    spec = importlib.util.spec_from_file_location("couple_measure", ROOT / "docs/couple-plugin/measure.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    # loaded once per process: a second library registering the same plugin name is an error
    mujoco.mj_loadPluginLibrary(str(module.compile_plugin(tmp_path_factory.mktemp("couple"))))
    return module


def _rollout_worst(measure, moment_scale: float, steps: int) -> float:
    import gymnasium as gym
    import mujoco

    env = gym.make("magbots/Crawler-v0", max_episode_steps=10**9)
    raw = env.unwrapped
    m, d = raw.model, raw.data
    m2, source, couple = measure.plugin_model(raw.built, m, moment_scale=moment_scale)
    d2 = mujoco.MjData(m2)
    env.reset(seed=0)
    env.action_space.seed(0)
    worst = 0.0
    for _ in range(steps):
        env.step(env.action_space.sample())
        diff, size = measure.force_diff(m, d, m2, d2, source, couple)
        assert size > 0.0
        worst = max(worst, diff / size)
    env.close()
    return worst


def test_plugin_force_equals_the_actuator_couples(measure):
    assert _rollout_worst(measure, 1.0, steps=100) <= REL_TOL


def test_the_comparison_sees_a_wrong_moment(measure):
    """The tolerance bites: moments off by 1e-9 relative fail it."""
    assert _rollout_worst(measure, 1.0 + 1e-9, steps=5) > 100 * REL_TOL


def test_plugin_model_drops_the_couple_actuators(measure):
    import gymnasium as gym

    env = gym.make("magbots/Crawler-v0")
    raw = env.unwrapped
    m2, source, couple = measure.plugin_model(raw.built, raw.model)
    assert len(couple) == 64 and raw.model.nu == 72
    assert m2.nu == raw.model.nu - len(couple) + len(raw.built.field_actuators)
    assert m2.nplugin == 1
    assert np.all(np.isin(raw.built.stabilizer_actuators, source))
    env.close()
