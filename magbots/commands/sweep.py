"""`magbots sweep SCENE --from-mt A --to-mt B --steps N [--both-ways]`: equilibria along a
field sweep, each warm-started from the previous one (so sweeping up and down can differ).

Every point carries ``area_ratio`` (null for open chains), ``snapped`` and
``energy_released_mJ``: a point snapped when the shape jumped there from the previous point
(the largest hinge angle change exceeds magbots.statics_planar.SNAP_JUMP_RAD, and for a 2D
structure the previous equilibrium's branch ended: Newton from it found no stable state),
and the energy released is the previous shape's total energy (strain + interaction - m . B)
at the new field minus the new equilibrium's (0 where it did not snap). ``--both-ways``
sweeps A -> B and back to A (2N + 1 points); each point says its ``direction``
("up"/"down": the field's sense of change, "start" for the first)."""

from __future__ import annotations

import argparse
import csv
import sys

from magbots import api
from magbots.commands._common import add_joints, add_preset, check_output_path, emit, field_mT, positive_int
from magbots.commands.static import add_method
from magbots.io import atomic_path

NAME = "sweep"
HELP = "quasi-static sweep of the field from A to B in N steps (N + 1 points), warm-started"

CSV_COLUMNS = (
    "field_mT",
    "amplitude_mm",
    "film_mJ",
    "cells_mJ",
    "total_mJ",
    "magnetic_mJ",
    "mode",
    "converged",
)
#: appended for 2D scenes
PLANAR_CSV_COLUMNS = ("area_ratio", "direction", "snapped", "energy_released_mJ")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("scene", help="a scene name or a path to a .toml file")
    parser.add_argument("--from-mt", type=field_mT, required=True)
    parser.add_argument("--to-mt", type=field_mT, required=True)
    parser.add_argument(
        "--steps", type=positive_int, required=True, help="number of field steps (>= 1)"
    )
    add_preset(parser)
    add_method(parser)
    add_joints(parser)
    parser.add_argument("--json", action="store_true", help='print {"points": [...]} as JSON')
    parser.add_argument("--csv", metavar="F", help="write a CSV table")
    parser.add_argument("--plot", metavar="F.png", help="write a plot of amplitude and energies "
                        "(2D scenes: area ratio and energies, with the shapes)")
    parser.add_argument("--both-ways", action="store_true",
                        help="sweep from A to B and back to A, flagging snap-through points")


def sweep_points(
    scene_arg: str,
    start_mT: float,
    stop_mT: float,
    steps: int,
    preset: str | None,
    progress: bool = False,
    method: str = "auto",
    both_ways: bool = False,
    joints: str | None = None,
) -> list[dict]:
    return api.sweep(scene_arg, start_mT, stop_mT, steps, preset, progress=progress,
                     method=method, both_ways=both_ways, joints=joints).to_dict()["points"]


def write_csv(path: str, points: list[dict]) -> None:
    planar = bool(points) and points[0].get("area_ratio") is not None
    with atomic_path(path) as tmp, tmp.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow((*CSV_COLUMNS, *(PLANAR_CSV_COLUMNS if planar else ())))
        for p in points:
            e = p["strain_energy_mJ"]
            extra = [p[k] for k in PLANAR_CSV_COLUMNS] if planar else []
            w.writerow(
                [
                    p["field_mT"],
                    p["amplitude_mm"],
                    e["film"],
                    e["cells"],
                    e["total"],
                    p["magnetic_energy_mJ"],
                    p["mode"],
                    p["converged"],
                    *extra,
                ]
            )


def write_plot(path: str, points: list[dict], title: str, rings: int = 1) -> None:
    if points and points[0].get("area_ratio") is not None:
        from magbots.plots_2d import write_sweep_plot

        write_sweep_plot(path, points, title, rings)
        return
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    b = [p["field_mT"] for p in points]
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 4))
    a1.plot(b, [p["amplitude_mm"] for p in points], "o-")
    a1.set(xlabel="field (mT)", ylabel="amplitude (mm)", title=title)
    for key, style in (("total", "k-"), ("film", "b--"), ("cells", "r:")):
        a2.plot(b, [p["strain_energy_mJ"][key] for p in points], style, label=key)
    a2.set(xlabel="field (mT)", ylabel="strain energy (mJ)")
    a2.legend()
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=120, format="png")
    plt.close(fig)


def run(args: argparse.Namespace) -> int:
    check_output_path(args.csv, "--csv")
    check_output_path(args.plot, "--plot")
    points = sweep_points(
        args.scene, args.from_mt, args.to_mt, args.steps, args.preset, progress=sys.stderr.isatty(),
        method=args.method,
        both_ways=args.both_ways,
        joints=args.joints,
    )
    if args.csv:
        write_csv(args.csv, points)
    if args.plot:
        write_plot(args.plot, points, points[0]["scene"], api.load_scene(args.scene).structure.n_rings)
    human = "\n".join(
        f"{p['field_mT']:+9.3f} mT  amplitude {p['amplitude_mm']:8.3f} mm  "
        f"strain {p['strain_energy_mJ']['total']:8.4f} mJ  {p['mode']}"
        + ("" if p.get("area_ratio") is None else f"  area ratio {p['area_ratio']:.3f}")
        + (f"  SNAPPED, released {p['energy_released_mJ']:.4f} mJ" if p.get("snapped") else "")
        + f"{'' if p['converged'] else '  (not converged)'}"
        for p in points
    )
    emit({"points": points}, args.json, human)
    return 0
