"""Effect "gravity": standard gravity along -z (1D scenes lie in the x-z plane, z up)."""

from __future__ import annotations

import mujoco

STANDARD_GRAVITY_M_S2 = 9.81


def add(spec: mujoco.MjSpec) -> None:
    spec.option.gravity = [0.0, 0.0, -STANDARD_GRAVITY_M_S2]
