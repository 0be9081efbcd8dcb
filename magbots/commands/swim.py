"""`magbots swim SCENE --cycles N`: the paper's swimmer stroke and the robot's progress."""

from __future__ import annotations

import argparse

from magbots import api
from magbots.commands._common import add_joints, add_preset, emit, positive_int

NAME = "swim"
HELP = "run the paper's frog-swimmer stroke on a swimmer scene and measure its upward progress"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("scene", help="a swimmer scene (frog-swimmer, frog-swimmer-control) or a .toml path")
    parser.add_argument("--cycles", type=positive_int, required=True,
                        help="number of strokes (the paper: 7 in 2.45 s)")
    add_preset(parser)
    add_joints(parser)
    parser.add_argument("--json", action="store_true", help="print the JSON result")


def human_summary(r: dict) -> str:
    pv = r["phase_velocity_mm_s"]
    lines = [
        f"{r['scene']}, {r['cycles']} strokes of {r['period_s']:g} s (+{r['thrust_mT']:g} / "
        f"-{r['power_mT']:g} mT):",
        f"  displacement {r['displacement_mm']:+.2f} mm upward in {r['duration_s']:.3f} s, mean speed "
        f"{r['mean_speed_mm_s']:+.2f} mm/s ({r['speed_bl_s']:+.3f} body lengths/s)",
        f"  phase velocity (mm/s): negative thrust {pv['negative_thrust']:+.1f}, positive thrust "
        f"{pv['positive_thrust']:+.1f}, glide {pv['glide']:+.1f}",
    ]
    if not r["completed"]:
        lines.append(f"  stopped early at t = {r['duration_s']:.3f} s (instability)")
    lines += [f"  warning: {w}" for w in r["warnings"]]
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    result = api.swim(args.scene, cycles=args.cycles, preset=args.preset, joints=args.joints).to_dict()
    emit(result, args.json, None if args.json else human_summary(result))
    return 0 if result["completed"] else 1
