"""`magbots view SCENE`: MuJoCo's interactive viewer on a scene, the field as its controls
(drag field_Bz_mT in the Control panel). Needs a display; says so in one line without one."""

from __future__ import annotations

import argparse
import os
import sys

from magbots.commands._common import add_preset, field_mT
from magbots.errors import InputError

NAME = "view"
HELP = "open MuJoCo's interactive viewer on a scene with the field (mT) as a control"

#: Exit status when no display is there (README "Exit codes").
EXIT_NO_DISPLAY = 1


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("scene", help="a scene name or a path to a .toml file")
    parser.add_argument("--field-mt", type=field_mT, default=0.0, help="initial field along +z (mT)")
    add_preset(parser)


def display_missing() -> str | None:
    """Why no window can open here, or None. Linux and BSD need DISPLAY or WAYLAND_DISPLAY;
    macOS and Windows draw on their own desktops."""
    if sys.platform.startswith(("darwin", "win")):
        return None
    if os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"):
        return None
    return "no display (DISPLAY and WAYLAND_DISPLAY are unset)"


def run(args: argparse.Namespace) -> int:
    import mujoco

    from magbots.field_control import field_control_model, set_field_mT
    from magbots.physics import build
    from magbots.scene import load_scene

    built = build(load_scene(args.scene), args.preset)  # bad input fails first, with exit 2
    limit = built.scene.field.coil_limit_mT
    if abs(args.field_mt) > limit:
        raise InputError("--field-mt", args.field_mt, f"within the scene's coil limit +/-{limit:g} mT")
    why = display_missing()
    if why is not None:
        print(f"magbots view: {why}; on a machine with a display run magbots view {args.scene}, or "
              f"magbots export {args.scene} -o F.xml and open F.xml in MuJoCo's simulate; here "
              f"magbots video renders headless", file=sys.stderr)
        return EXIT_NO_DISPLAY
    _, model = field_control_model(built)
    data = mujoco.MjData(model)
    set_field_mT(model, data, {"z": args.field_mt})
    mujoco.mj_forward(model, data)
    try:
        import mujoco.viewer
    except (ImportError, RuntimeError) as e:
        print(f"magbots view: MuJoCo's viewer cannot start here ({e})", file=sys.stderr)
        return EXIT_NO_DISPLAY
    print(f"magbots view: {built.scene.name}; drag field_Bz_mT (mT, +/-{limit:g}) in the Control panel",
          file=sys.stderr)
    mujoco.viewer.launch(model, data)
    return 0
