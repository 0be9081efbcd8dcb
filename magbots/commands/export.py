"""`magbots export SCENE -o F.xml`: the compiled model as MJCF that plain MuJoCo loads, with
the field as its controls (ctrl = B in mT per axis, range = the coil limit)."""

from __future__ import annotations

import argparse

from magbots.commands._common import add_preset, check_output_path
from magbots.field_control import documented_xml, field_actuator_name, field_control_model
from magbots.io import atomic_write_text
from magbots.physics import build
from magbots.scene import load_scene

NAME = "export"
HELP = "write a scene's model as MJCF with the field as its controls (mT), for MuJoCo's simulate"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("scene", help="a scene name or a path to a .toml file")
    parser.add_argument("-o", "--output", required=True, metavar="F.xml")
    parser.add_argument(
        "--per-segment",
        action="store_true",
        help="write the built model as magbots runs it: one actuator pair per magnetic segment, ctrl in T",
    )
    add_preset(parser)


def run(args: argparse.Namespace) -> int:
    check_output_path(args.output)
    built = build(load_scene(args.scene), args.preset)
    if args.per_segment:
        atomic_write_text(args.output, built.spec.to_xml())
        print(f"wrote {args.output} ({built.model.nbody - 1} bodies, {built.model.nu} actuators, ctrl in T)")
        return 0
    spec, model = field_control_model(built)
    atomic_write_text(args.output, documented_xml(built, spec))
    controls = ", ".join(field_actuator_name(a) for a in built.field_actuators)
    limit = built.scene.field.coil_limit_mT
    print(f"wrote {args.output} ({model.nbody - 1} bodies; field controls {controls}: B in mT, "
          f"+/-{limit:g} mT); open it with: python -m mujoco.viewer --mjcf {args.output}")
    return 0
