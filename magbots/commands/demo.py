"""`magbots demo -o F.mp4`: simulate and render the showcase headless (MUJOCO_GL=egl)."""

from __future__ import annotations

import argparse

from magbots.commands._common import check_output_path, positive_int
from magbots.demo import demo_video

NAME = "demo"
HELP = (
    "render the eight-cell sweep, the crawler, the frog swimmer and a ring (from above) into "
    "one MP4 (headless)"
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("-o", "--output", default="demo.mp4", metavar="F.mp4")
    parser.add_argument("--frames", type=positive_int, default=120, help="frames of the sweep clip")
    parser.add_argument("--sweep-only", action="store_true", help="only the eight-cell sweep clip")


def run(args: argparse.Namespace) -> int:
    check_output_path(args.output)
    info = demo_video(args.output, frames=args.frames, locomotion=not args.sweep_only)
    print(f"wrote {info['video']} ({info['frames']} frames, {info['clips']} clips)")
    for w in info["warnings"]:
        print(f"warning: {w}")
    return 0
