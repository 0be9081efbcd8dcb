"""`magbots export SCENE -o F.xml`: the compiled model as MJCF that plain MuJoCo loads."""

from __future__ import annotations

import argparse

from magbots.physics import build
from magbots.commands._common import add_preset, check_output_path
from magbots.io import atomic_write_text
from magbots.scene import load_scene

NAME = "export"
HELP = "write a scene's model as MJCF (loads with mujoco.MjModel.from_xml_path)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("scene", help="a scene name or a path to a .toml file")
    parser.add_argument("-o", "--output", required=True, metavar="F.xml")
    add_preset(parser)


def run(args: argparse.Namespace) -> int:
    check_output_path(args.output)
    built = build(load_scene(args.scene), args.preset)
    atomic_write_text(args.output, built.spec.to_xml())
    print(f"wrote {args.output} ({built.model.nbody - 1} bodies, {built.model.nu} field actuators)")
    return 0
