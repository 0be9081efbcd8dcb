"""`magbots static SCENE --field-mt B`: the quasi-static equilibrium at one field."""

from __future__ import annotations

import argparse

from magbots import api
from magbots.commands._common import add_joints, add_preset, emit, field_mT
from magbots.statics import METHODS

NAME = "static"
HELP = (
    "quasi-static equilibrium of a scene at a fixed field (mT; along z for chains, along the "
    "scene's in-plane drive axis for rings)"
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("scene", help="a scene name (magbots scenes) or a path to a .toml file")
    parser.add_argument("--field-mt", type=field_mT, required=True,
                        help="field in mT along +z (chains) or the scene's field.drive_axis (rings)")
    add_preset(parser)
    add_joints(parser)
    add_method(parser)
    parser.add_argument("--json", action="store_true", help="print the JSON result")


def add_method(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--method",
        choices=METHODS,
        default="auto",
        help="static solver: newton (energy minimization with unilateral floor contact, "
        "stable equilibria only), relaxation (dynamic relaxation in MuJoCo, the reference), "
        "auto (newton, falling back to relaxation, but on a 4 x 4 lattice; default). "
        "See docs/statics.md",
    )


def human_summary(p: dict) -> str:
    e = p["strain_energy_mJ"]
    area = "" if p.get("area_ratio") is None else f", area ratio {p['area_ratio']:.3f}"
    lines = [
        f"{p['scene']} at {p['field_mT']:+.3g} mT: {p['mode']}, amplitude {p['amplitude_mm']:.3f} mm{area}",
        f"  strain energy {e['total']:.4f} mJ (film {e['film']:.4f}, cells {e['cells']:.4f}), "
        f"magnetic {p['magnetic_energy_mJ']:.4f} mJ",
        f"  converged: {p['converged']} in {p['relaxation_steps']} "
        f"{'iterations' if p['static_method'] == 'newton' else 'steps'} of {p['static_method']}, "
        f"{p['wall_s']:.3f} s",
    ]
    if p.get("static_fallback"):
        lines.append(f"  fell back to relaxation: {p['static_fallback']}")
    lines += [f"  warning: {w}" for w in p["warnings"]]
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    point = api.static(args.scene, field_mT=args.field_mt, preset=args.preset,
                       method=args.method, joints=args.joints).to_dict()
    emit(point, args.json, None if args.json else human_summary(point))
    return 0
