"""The demo: one headless MP4 with three clips, each simulated and rendered here.

1. the eight-cell chain morphing through a quasi-static field sweep: the field is ramped
   slowly while the structure relaxes with the statics' damping (every frame is close to
   the equilibrium at its field), 0 -> +10 mT (zigzag fold) -> 0 -> -10 mT (bending) -> 0;
2. the crawler under the paper's crawler cycle (two cycles);
3. the frog swimmer under the paper's swimmer cycle (the 7 strokes in 2.45 s);
4. the ring-outside ring seen from above, morphing through a quasi-static sweep
   0 -> -40 mT (star, close-packed X) -> +40 mT (flower) -> 0 (magbots.clips).
"""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np

from magbots.clips import TOP_VIEW, SceneFrames, simulate_scene_frames
from magbots.diagnostics import collect_warnings, reset_warnings, state_is_finite
from magbots.errors import SimulationError
from magbots.physics import build
from magbots.render import SceneRenderer, VideoWriter, tracking_frames
from magbots.scene import load_scene
from magbots.statics import StaticSolver

DEMO_SCENE = "eight-cell"
DEMO_FIELDS_MT = (0.0, 10.0, 10.0, 0.0, -10.0, -10.0, 0.0)  # waypoints, linearly interpolated
DEMO_FPS = 30.0
LOCOMOTION_CLIPS = (("crawler", 2.0), ("frog-swimmer", None))  # (scene, seconds or its profile's)
RING_CLIP = ("ring-outside", 4.0)  # (scene, seconds): a 2D scene's quasi-static sweep


def field_schedule_mT(frames: int, waypoints: tuple[float, ...] = DEMO_FIELDS_MT) -> np.ndarray:
    s = np.linspace(0.0, len(waypoints) - 1, frames)
    return np.interp(s, np.arange(len(waypoints)), waypoints)


def sweep_frames(scene: str = DEMO_SCENE, frames: int = 120, steps_per_frame: int = 60,
                 preset: str | None = "fast") -> SceneFrames:
    """The quasi-static sweep clip (statics' damping, the field ramped between frames)."""
    built = build(load_scene(scene), preset)
    solver = StaticSolver(built)
    m, d = solver.model, solver.data
    reset_warnings(d)
    qpos, fields, texts = [], [], []
    for b_mT in field_schedule_mT(frames):
        field = np.array([0.0, 0.0, b_mT * 1e-3])
        built.set_field(d, field)
        for _ in range(steps_per_frame):
            mujoco.mj_step(m, d)
        if not state_is_finite(d):
            raise SimulationError(f"demo: non-finite state at {b_mT:.2f} mT")
        qpos.append(d.qpos.copy())
        fields.append(field)
        texts.append(f"{built.scene.name}: quasi-static sweep   B = {b_mT:+6.2f} mT")
    return SceneFrames(built.model, qpos, fields, texts, DEMO_FPS, frames / DEMO_FPS, True,
                       collect_warnings(d))


def demo_video(path: str | Path, frames: int = 120, width: int = 640, height: int = 480,
               locomotion: bool = True) -> dict:
    clips = [sweep_frames(frames=frames)]
    if locomotion:
        clips += [simulate_scene_frames(name, seconds, DEMO_FPS) for name, seconds in LOCOMOTION_CLIPS]
        clips.append(simulate_scene_frames(RING_CLIP[0], RING_CLIP[1], DEMO_FPS, preset="fast"))
    written = 0
    with VideoWriter(path, fps=DEMO_FPS, width=width, height=height) as video:
        for clip in clips:
            view = TOP_VIEW if clip.top_view else {}
            renderer = SceneRenderer(clip.model, width=width, height=height, **view)
            data = mujoco.MjData(clip.model)
            if clip.top_view:  # a 2D structure morphs in place: one view from above
                aims = [renderer.frame_trajectory(data, clip.qpos)] * len(clip.qpos)
            else:  # the camera follows each robot, so one that travels stays large in the frame
                aims = tracking_frames(clip.model, data, clip.qpos, width=width, height=height)
            for aim, qpos, field, text in zip(aims, clip.qpos, clip.fields_T, clip.texts, strict=True):
                renderer.set_frame(aim)
                data.qpos[:] = qpos
                mujoco.mj_forward(clip.model, data)
                video.append(renderer.render(data, field_T=field, text=text))
                written += 1
            renderer.close()
    return {"video": str(path), "frames": written, "clips": len(clips),
            "warnings": [w for c in clips for w in c.warnings]}
