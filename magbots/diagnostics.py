"""MuJoCo warnings and non-finite state, detected and reported rather than swallowed.

MuJoCo counts warnings in ``data.warning`` (INERTIA, CONTACTFULL, CNSTRFULL, BADQPOS,
BADQVEL, BADQACC, BADCTRL); with autoreset disabled (the builder does this) it lets a
diverged state through instead of silently resetting to qpos0, so we can see it.
``mujoco.set_mju_user_warning`` captures the text of messages that would otherwise go to
MUJOCO_LOG.TXT in the working directory.
"""

from __future__ import annotations

import mujoco
import numpy as np

_WARNING_NAMES = {
    int(getattr(mujoco.mjtWarning, n)): n.removeprefix("mjWARN_")
    for n in dir(mujoco.mjtWarning)
    if n.startswith("mjWARN_")
}
_messages: list[str] = []


def _capture(message: str) -> None:
    _messages.append(message.strip())


mujoco.set_mju_user_warning(_capture)


def reset_warnings(data: mujoco.MjData) -> None:
    """Zero the warning counters and forget captured messages."""
    for i in range(len(data.warning)):
        data.warning[i].number = 0
        data.warning[i].lastinfo = 0
    _messages.clear()


def collect_warnings(data: mujoco.MjData) -> list[str]:
    """Every warning since the last reset, as readable lines."""
    out = [
        f"MuJoCo warning {name}: {data.warning[i].number} time(s) (last info {data.warning[i].lastinfo})"
        for i, name in _WARNING_NAMES.items()
        if data.warning[i].number > 0
    ]
    out.extend(f"MuJoCo: {m}" for m in _messages)
    return out


def state_is_finite(data: mujoco.MjData) -> bool:
    return bool(np.isfinite(data.qpos).all() and np.isfinite(data.qvel).all())
