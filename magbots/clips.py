"""Simulated clips of a scene under its paper field profile, ready to render: what
`magbots video` and `magbots demo` draw (the simulation lives here, the commands only
render and write)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from magbots.errors import InputError
from magbots.profiles import paper_profile


def scene_of(target: str) -> str:
    """The scene name of an env id (``namespace/Name-vN``), or ``target`` itself."""
    if "/" not in target or target.endswith(".toml"):
        return target
    import gymnasium

    import magbots.gym  # noqa: F401  (registers the ids)

    spec = gymnasium.envs.registration.registry.get(target)
    if spec is None:
        ids = sorted(i for i in gymnasium.envs.registration.registry if i.startswith("magbots/"))
        raise InputError("SCENE_OR_ENV_ID", target, "a scene name or one of the env ids " + ", ".join(ids))
    entry = spec.entry_point
    if isinstance(entry, str):
        from gymnasium.envs.registration import load_env_creator

        entry = load_env_creator(entry)
    scene = spec.kwargs.get("scene") or getattr(entry, "scene_name", "")
    if not scene:
        raise InputError("SCENE_OR_ENV_ID", target, "an env id whose env names its scene")
    return scene


@dataclass
class SceneFrames:
    """A simulated clip, ready to render: the model and, per frame, qpos, field and caption."""

    model: mujoco.MjModel
    qpos: list[np.ndarray]
    fields_T: list[np.ndarray]
    texts: list[str]
    fps: float
    seconds: float
    completed: bool
    warnings: list[str]
    #: a 2D structure: drawn from above (TOP_VIEW)
    top_view: bool = False


def simulate_scene_frames(
    target: str, seconds: float | None = None, fps: float = 30.0, preset: str | None = None
) -> SceneFrames:
    """Run a scene (or env id) under its paper profile and keep frames at about ``fps``."""
    from magbots.locomotion import Rollout
    from magbots.physics.builder import build
    from magbots.scene import load_scene

    scene = load_scene(scene_of(target))
    if scene.structure.closed:  # 2D scenes have no paper profile: a quasi-static sweep
        return planar_sweep_frames(target, seconds, fps, preset)
    profile = paper_profile(scene.name)  # InputError naming the scenes that have one
    if seconds is None:
        seconds = getattr(profile, "duration_s", None) or 2.0 * profile.period_s
        if not math.isfinite(seconds):
            seconds = 2.0
    rollout = Rollout(build(scene, preset))
    every = max(1, round(1.0 / (fps * rollout.control_dt_s)))
    frames: list[np.ndarray] = [rollout.built.model.qpos0.copy()]
    fields: list[np.ndarray] = [profile.value(0.0)]
    texts: list[str] = [f"{scene.name}  t = 0.00 s"]

    def keep(d: mujoco.MjData) -> None:
        frames.append(d.qpos.copy())
        fields.append(rollout.built.field_of(d))
        texts.append(f"{scene.name}  t = {d.time:.2f} s")

    result = rollout.run(profile, seconds, record_every=every, on_step=keep)
    return SceneFrames(rollout.built.model, frames, fields, texts, 1.0 / (every * rollout.control_dt_s),
                       float(result.times_s[-1]), result.completed, list(result.warnings))


#: a 2D scene's clip: equilibria along a sweep 0 -> -40 -> +40 -> 0 mT (waypoints, mT)
PLANAR_SWEEP_MT = (0.0, -40.0, 0.0, 40.0, 0.0)
#: seen from above (MuJoCo's free camera: elevation -90 looks down the world z axis)
TOP_VIEW = {"azimuth": 90.0, "elevation": -89.9}


def planar_sweep_frames(target: str, seconds: float | None = None, fps: float = 30.0,
                        preset: str | None = None, points: int = 41) -> SceneFrames:
    """A ring or lattice morphing through a quasi-static sweep: ``points`` equilibria along
    PLANAR_SWEEP_MT (each warm-started from the last, magbots.statics_planar), each held for
    an equal share of ``seconds`` (default 8 s)."""
    from magbots.physics.builder import build
    from magbots.reports_2d import field_vector_T, make_solver
    from magbots.scene import load_scene

    scene = load_scene(scene_of(target))
    built = build(scene, preset)
    solver = make_solver(built)
    seconds = 8.0 if seconds is None else seconds
    s = np.linspace(0.0, len(PLANAR_SWEEP_MT) - 1, points)
    fields_mT = np.interp(s, np.arange(len(PLANAR_SWEEP_MT)), PLANAR_SWEEP_MT)
    hold = max(1, round(seconds * fps / points))
    frames, fields, texts, warnings, completed = [], [], [], [], True
    for b in fields_mT:
        field = field_vector_T(scene, float(b))
        result = solver.solve(field)
        completed = completed and result.converged
        warnings += result.warnings
        for _ in range(hold):
            frames.append(solver.data.qpos.copy())
            fields.append(field)
            texts.append(f"{scene.name}: quasi-static sweep   B{scene.field.drive_axis} = {b:+6.1f} mT")
    return SceneFrames(built.model, frames, fields, texts, fps, len(frames) / fps, completed,
                       list(dict.fromkeys(warnings)), top_view=True)
