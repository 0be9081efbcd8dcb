"""The demo: the eight-cell chain morphing through a quasi-static field sweep, rendered
headless. The field is ramped slowly while the structure relaxes with the statics' damping
(so every frame is close to the equilibrium at its field), from 0 up to +10 mT (the
zigzag fold), back through 0 to -10 mT (the bending sinusoid) and back to 0."""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np

from magbots.build import build
from magbots.diagnostics import collect_warnings, reset_warnings, state_is_finite
from magbots.errors import SimulationError
from magbots.render import render_trajectory
from magbots.scene import load_scene
from magbots.statics import StaticSolver

DEMO_SCENE = "eight-cell"
DEMO_FIELDS_MT = (0.0, 10.0, 10.0, 0.0, -10.0, -10.0, 0.0)  # waypoints, linearly interpolated


def field_schedule_mT(frames: int, waypoints: tuple[float, ...] = DEMO_FIELDS_MT) -> np.ndarray:
    s = np.linspace(0.0, len(waypoints) - 1, frames)
    return np.interp(s, np.arange(len(waypoints)), waypoints)


def sweep_video(
    path: str | Path,
    scene: str = DEMO_SCENE,
    frames: int = 120,
    seconds: float = 6.0,
    steps_per_frame: int = 60,
    preset: str | None = "fast",
) -> dict:
    built = build(load_scene(scene), preset)
    solver = StaticSolver(built)
    m, d = solver.model, solver.data
    reset_warnings(d)
    fields = field_schedule_mT(frames)
    qpos, field_frames, texts = [], [], []
    for b_mT in fields:
        built.set_field(d, np.array([0.0, 0.0, b_mT * 1e-3]))
        for _ in range(steps_per_frame):
            mujoco.mj_step(m, d)
        if not state_is_finite(d):
            raise SimulationError(f"demo: non-finite state at {b_mT:.2f} mT")
        qpos.append(d.qpos.copy())
        field_frames.append(np.array([0.0, 0.0, b_mT * 1e-3]))
        texts.append(f"{built.scene.name}   B = {b_mT:+6.2f} mT")
    out = render_trajectory(
        built.model,
        qpos,
        path,
        fps=max(1, round(frames / seconds)),
        field_frames_T=field_frames,
        texts=texts,
    )
    return {
        "video": str(out),
        "frames": frames,
        "scene": built.scene.name,
        "warnings": collect_warnings(d),
    }
