"""`magbots static SCENE --field-mt B`: the quasi-static equilibrium at one field."""

from __future__ import annotations

import argparse

import numpy as np

from magbots.commands._common import add_preset, emit, field_mT
from magbots.physics import build
from magbots.reports_2d import field_vector_T as scene_field_T
from magbots.reports_2d import make_solver, point
from magbots.scene import load_scene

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
    parser.add_argument("--json", action="store_true", help="print the JSON result")


def field_vector_T(field_mT_value: float) -> np.ndarray:
    """The scenes' field convention: vertical (z), upward positive."""
    return np.array([0.0, 0.0, field_mT_value * 1e-3])


def human_summary(p: dict) -> str:
    e = p["strain_energy_mJ"]
    area = "" if p.get("area_ratio") is None else f", area ratio {p['area_ratio']:.3f}"
    lines = [
        f"{p['scene']} at {p['field_mT']:+.3g} mT: {p['mode']}, amplitude {p['amplitude_mm']:.3f} mm{area}",
        f"  strain energy {e['total']:.4f} mJ (film {e['film']:.4f}, cells {e['cells']:.4f}), "
        f"magnetic {p['magnetic_energy_mJ']:.4f} mJ",
        f"  converged: {p['converged']} in {p['relaxation_steps']} steps, {p['wall_s']:.2f} s",
    ]
    lines += [f"  warning: {w}" for w in p["warnings"]]
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    built = build(load_scene(args.scene), args.preset)
    solver = make_solver(built)
    result = point(built, solver, solver.solve(scene_field_T(built.scene, args.field_mt)))
    emit(result, args.json, None if args.json else human_summary(result))
    return 0
