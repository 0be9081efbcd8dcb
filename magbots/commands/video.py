"""`magbots video SCENE_OR_ENV_ID -o F.mp4 [--seconds T]`: a headless video of a scene under
its paper field profile, with the field drawn as an arrow and labelled in mT.

A scene is named directly (``crawler``) or through a registered env id
(``magbots/Crawler-v0``: the env's scene). Its profile comes from
:data:`magbots.profiles.PAPER_PROFILES` (a scene without one is an error naming those that
have one); the dynamics are :class:`magbots.locomotion.Rollout` with its defaults.
"""

from __future__ import annotations

import argparse

from magbots.clips import SceneFrames, scene_of, simulate_scene_frames
from magbots.commands._common import add_preset, check_output_path, positive_float
from magbots.errors import InputError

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
    camera = _top_camera(clip, width, height) if _is_planar(target) else None
    path = render_trajectory(clip.model, clip.qpos, output, fps=clip.fps, field_frames_T=clip.fields_T,
                             texts=clip.texts, width=width, height=height, camera=camera,
                             track=camera is None)  # 2D scenes: a fixed view from above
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


def _is_planar(target: str) -> bool:
    from magbots.scene import load_scene

    return load_scene(scene_of(target)).structure.closed


def _top_camera(clip: SceneFrames, width: int, height: int):
    """A fixed camera looking down on a 2D structure, framed on the whole clip."""
    import mujoco

    from magbots.clips import TOP_VIEW
    from magbots.render import frame_for_trajectory

    frame = frame_for_trajectory(clip.model, mujoco.MjData(clip.model), clip.qpos, width=width,
                                 height=height, **TOP_VIEW)
    return frame.apply(mujoco.MjvCamera())
