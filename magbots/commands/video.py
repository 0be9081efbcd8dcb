"""`magbots video SCENE_OR_ENV_ID -o F.mp4 [--seconds T]`: a headless video of a scene under
its paper field profile, with the field drawn as an arrow and labelled in mT.

A scene is named directly (``crawler``) or through a registered env id
(``magbots/Crawler-v0``: the env's scene). Its profile comes from
:data:`magbots.profiles.PAPER_PROFILES` (a scene without one is an error naming those that
have one); the dynamics are :class:`magbots.locomotion.Rollout` with its defaults.
"""

from __future__ import annotations

import argparse
import math
from dataclasses import dataclass

import mujoco
import numpy as np

from magbots.commands._common import add_preset, check_output_path, positive_float
from magbots.errors import InputError
from magbots.profiles import paper_profile

NAME = "video"
HELP = "render a headless MP4 of a scene (or env id) under its paper field profile"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "target",
        metavar="SCENE_OR_ENV_ID",
        help="a scene with a paper profile (e.g. crawler) or an env id (magbots/Crawler-v0)",
    )
    parser.add_argument("-o", "--output", required=True, help="the MP4 file to write")
    parser.add_argument(
        "--seconds",
        type=positive_float,
        default=None,
        help="simulated duration (default: two cycles of the profile, or the "
        "paper run for a profile with a fixed length)",
    )
    parser.add_argument("--fps", type=positive_float, default=30.0, help="frames per second (default 30)")
    parser.add_argument("--width", type=int, default=640)
    parser.add_argument("--height", type=int, default=480)
    add_preset(parser)
    parser.add_argument(
        "--policy",
        metavar="DIR/model.zip",
        default=None,
        help="render a trained policy (train/train.py run folder) on its env instead of the "
        "paper profile; SCENE_OR_ENV_ID must be that run's env id or its scene",
    )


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


def simulate_scene_frames(
    target: str, seconds: float | None = None, fps: float = 30.0, preset: str | None = None
) -> SceneFrames:
    """Run a scene (or env id) under its paper profile and keep frames at about ``fps``."""
    from magbots.build.builder import build
    from magbots.locomotion import Rollout
    from magbots.scene import load_scene

    scene = load_scene(scene_of(target))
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


def render_scene_video(
    target: str,
    output: str,
    seconds: float | None = None,
    fps: float = 30.0,
    width: int = 640,
    height: int = 480,
    preset: str | None = None,
) -> dict:
    """Simulate and render; returns a summary (path, frames, seconds, warnings)."""
    from magbots.render import render_trajectory

    clip = simulate_scene_frames(target, seconds, fps, preset)
    path = render_trajectory(clip.model, clip.qpos, output, fps=clip.fps, field_frames_T=clip.fields_T,
                             texts=clip.texts, width=width, height=height)
    return {"path": str(path), "frames": len(clip.qpos), "seconds": clip.seconds,
            "completed": clip.completed, "warnings": clip.warnings}


def _run_policy(args: argparse.Namespace) -> dict:
    """``--policy``: the run folder's env and kwargs (magbots.training.evaluate)."""
    from pathlib import Path

    from magbots.training.evaluate import read_run_json, render_policy_file

    env_id = read_run_json(Path(args.policy).parent)["config"]["env_id"]
    if args.target not in (env_id, scene_of(env_id)):
        raise InputError("SCENE_OR_ENV_ID", args.target, f"the policy's env {env_id}")
    return render_policy_file(args.policy, args.output, args.seconds, args.fps, args.width,
                              args.height)


def run(args: argparse.Namespace) -> int:
    from magbots.render import _check_side

    check_output_path(args.output)
    _check_side("--width", args.width)
    _check_side("--height", args.height)
    if getattr(args, "policy", None):
        summary = _run_policy(args)
        print(f"wrote {summary['path']}: {summary['frames']} frames, {summary['seconds']:.2f} s")
        return 0 if summary["completed"] else 1
    summary = render_scene_video(
        args.target, args.output, args.seconds, args.fps, args.width, args.height, args.preset
    )
    print(f"wrote {summary['path']}: {summary['frames']} frames, {summary['seconds']:.2f} s simulated")
    for w in summary["warnings"]:
        print(f"  warning: {w}")
    return 0 if summary["completed"] else 1
