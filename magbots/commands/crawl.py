"""`magbots crawl SCENE --peak-mt B --cycles N`: the paper's crawler cycle and its progress."""

from __future__ import annotations

import argparse

from magbots import api
from magbots.commands._common import add_joints, add_preset, emit, field_mT, positive_float, positive_int
from magbots.errors import InputError

NAME = "crawl"
HELP = "run the paper's crawler field cycle on a crawler scene and measure strain per cycle"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("scene", help="a crawler scene (crawler, dual-crawler) or a .toml path")
    parser.add_argument(
        "--peak-mt",
        type=field_mT,
        required=True,
        help="peak field of the energy-storage ramp (mT, > 0)",
    )
    parser.add_argument("--cycles", type=positive_int, required=True, help="number of cycles")
    parser.add_argument(
        "--frequency-hz", type=positive_float, default=1.0, help="cycle frequency (Hz, default 1)"
    )
    parser.add_argument("--reverse", action="store_true", help="flip the sign of every field of the cycle")
    add_preset(parser)
    add_joints(parser)
    parser.add_argument("--json", action="store_true", help="print the JSON result")


def human_summary(r: dict) -> str:
    way = "reversed field" if r["reverse"] else "paper field"
    lines = [
        f"{r['scene']}, {r['cycles']} cycles at {r['peak_mT']:g} mT, {r['frequency_hz']:g} Hz ({way}):",
        f"  strain per cycle {100 * r['strain_per_cycle']:+.2f} % of the body length "
        f"(+ = forward, world {'+' if r['forward_x'] > 0 else '-'}x)",
        f"  displacement {r['displacement_mm']:+.2f} mm, speed {r['speed_mm_s']:+.2f} mm/s "
        f"({r['speed_bl_s']:+.3f} body lengths/s)",
    ]
    if not r["completed"]:
        lines.append(f"  stopped early at t = {r['duration_s']:.3f} s (instability)")
    lines += [f"  warning: {w}" for w in r["warnings"]]
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    if args.peak_mt <= 0:
        raise InputError("--peak-mt", args.peak_mt, "a peak field > 0 mT (use --reverse to flip it)")
    result = api.crawl(
        args.scene,
        peak_mT=args.peak_mt,
        cycles=args.cycles,
        frequency_hz=args.frequency_hz,
        reverse=args.reverse,
        preset=args.preset,
        joints=args.joints,
    ).to_dict()
    emit(result, args.json, None if args.json else human_summary(result))
    return 0 if result["completed"] else 1
