"""magbots: MuJoCo simulator of symmetry-breaking magnetic soft robots (Wu, Ze et al.)."""

import os

# Headless rendering: MuJoCo fixes its GL backend at first import, so choose EGL before any
# submodule imports mujoco (a user's explicit MUJOCO_GL still wins).
os.environ.setdefault("MUJOCO_GL", "egl")

__version__ = "0.1.0"
