"""`magbots stiffness SCENE --field-mt B [--axis x|y] [--strain S] [--json]`: the effective
stiffness of a 2D structure by a small uniaxial platen compression of its equilibrium at a
fixed field (magbots.stiffness; SPEC.md section 2)."""

from __future__ import annotations

import argparse

from magbots import api
from magbots.commands._common import add_joints, add_preset, emit, field_mT
from magbots.physics import build
from magbots.stiffness import DEFAULT_STRAIN, MAX_STRAIN, stiffness_report

NAME = "stiffness"
HELP = "effective stiffness (kPa) of a ring or lattice scene: platen compression at a fixed field"


def _strain(text: str) -> float:
    """argparse type: a compression strain in (0, MAX_STRAIN] (nan and inf fail the range)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"strain {text!r} is not a number; allowed: a compression strain in (0, {MAX_STRAIN:g}]"
        ) from None
    if not (0.0 < value <= MAX_STRAIN):
        raise argparse.ArgumentTypeError(
            f"strain {value!r} is invalid; allowed: a compression strain in (0, {MAX_STRAIN:g}]"
        )
    return value


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("scene", help="a 2D scene (ring or lattice) or a path to a .toml file")
    parser.add_argument(
        "--field-mt", type=field_mT, required=True, help="field in mT along the scene's field.drive_axis"
    )
    parser.add_argument("--axis", choices=("x", "y"), default="x", help="compression axis (default x)")
    parser.add_argument(
        "--strain",
        type=_strain,
        default=DEFAULT_STRAIN,
        help=f"nominal compression strain in (0, {MAX_STRAIN:g}] (default {DEFAULT_STRAIN:g})",
    )
    add_preset(parser)
    add_joints(parser)
    parser.add_argument("--json", action="store_true", help="print the JSON result")


def run(args: argparse.Namespace) -> int:
    built = build(api.with_joint_model(args.scene, args.joints), args.preset)
    report = stiffness_report(built, args.field_mt, args.axis, args.strain)
    def kpa(value: float | None) -> str:
        return "none (no compression step balanced)" if value is None else f"{value:.4g} kPa"

    human = (
        f"{report['scene']} at {report['field_mT']:+.3g} mT, compressed along {report['axis']} by "
        f"{report['strain']:.3g}: effective stiffness {kpa(report['effective_stiffness_kPa'])} "
        f"(force {report['force_N']:.3e} N; at half the strain "
        f"{kpa(report['strain_check']['effective_stiffness_kPa'])}), converged: {report['converged']}"
        + "".join(f"\n  warning: {w}" for w in report["warnings"])
    )
    emit(report, args.json, human)
    return 0
