"""`magbots demo -o F.mp4`: simulate and render the main showcase headless (MUJOCO_GL=egl)."""

from __future__ import annotations

import argparse

from magbots.commands._common import positive_int
from magbots.demo import sweep_video

NAME = "demo"
HELP = "render the eight-cell chain morphing through a field sweep to an MP4 (headless)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("-o", "--output", default="demo.mp4", metavar="F.mp4")
    parser.add_argument("--frames", type=positive_int, default=120)


def run(args: argparse.Namespace) -> int:
    info = sweep_video(args.output, frames=args.frames)
    print(f"wrote {info['video']} ({info['frames']} frames of {info['scene']})")
    for w in info["warnings"]:
        print(f"warning: {w}")
    return 0
