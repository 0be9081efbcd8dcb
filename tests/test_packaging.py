"""An installed magbots registers its Gymnasium ids with no explicit import (the
magbots_gymnasium_hook .pth), from any working directory."""

from __future__ import annotations

import importlib.metadata
import os
import subprocess
import sys

import pytest


def _installed() -> bool:
    try:
        importlib.metadata.distribution("magbots")
    except importlib.metadata.PackageNotFoundError:
        return False
    return True


@pytest.mark.skipif(not _installed(), reason="magbots is not pip-installed in this interpreter")
def test_gymnasium_make_without_importing_magbots(tmp_path):
    code = (
        "import sys, gymnasium as gym\n"
        "assert 'magbots.gym' not in sys.modules\n"
        "env = gym.make('magbots/Crawler-v0')\n"
        "obs, info = env.reset(seed=0)\n"
        "print(type(env.unwrapped).__name__, obs.shape)\n"
    )
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    out = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, env=env, capture_output=True,
                         text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    assert out.stdout.startswith("CrawlerEnv")


def test_registration_is_idempotent():
    import gymnasium as gym

    from magbots.registration import ENV_IDS, register_envs

    register_envs()
    register_envs()
    assert all(i in gym.registry for i in ENV_IDS)
