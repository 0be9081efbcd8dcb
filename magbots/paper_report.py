"""The 1D reference systems against the paper (SPEC.md 2.1-2.2): four-cell modes and
amplitudes across the field, eight-cell energies, and what one static solve costs.

    python -m magbots.paper_report --out docs

writes four-cell.csv, four-cell.png, eight-cell.json and eight-cell.png (a still of the
deformed chains) into the folder; the README quotes them.
"""

from __future__ import annotations

import argparse
import csv
import json
import time
from pathlib import Path

import numpy as np

from magbots import measure
from magbots.calibration import REFERENCE, eight_cell_metrics
from magbots.io import atomic_path, atomic_write_json
from magbots.physics import build
from magbots.reports import static_point
from magbots.scene import load_scene
from magbots.statics import StaticSolver

FOUR_CELL = ("four-cell-sss", "four-cell-sas", "four-cell-asa")
FIELDS_MT = (-50.0, -30.0, -20.0, -10.0, -5.0, -2.0, 2.0, 5.0, 10.0, 20.0, 30.0, 50.0)


def four_cell_table(preset: str = "balanced") -> list[dict]:
    rows = []
    for name in FOUR_CELL:
        built = build(load_scene(name), preset)
        for sign in (1.0, -1.0):  # each branch swept outward from 0, warm-started
            solver = StaticSolver(built)
            for b in sorted((f for f in FIELDS_MT if f * sign > 0), key=abs):
                p = static_point(built, solver, solver.solve(np.array([0.0, 0.0, b * 1e-3])))
                rows.append(
                    {
                        "scene": name,
                        "field_mT": b,
                        "mode": p["mode"],
                        "joint_modes": "/".join(p["joint_modes"]),
                        "amplitude_mm": p["amplitude_mm"],
                        "strain_energy_mJ": p["strain_energy_mJ"]["total"],
                        "converged": p["converged"],
                        "wall_s": p["wall_s"],
                    }
                )
    rows.sort(key=lambda r: (r["scene"], r["field_mT"]))
    return rows


def plot_four_cell(rows: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4.5))
    for name, style in zip(FOUR_CELL, ("o-", "s-", "^-"), strict=True):
        rs = [r for r in rows if r["scene"] == name]
        ax.plot([r["field_mT"] for r in rs], [r["amplitude_mm"] for r in rs], style, label=name)
        for r in rs:
            if abs(r["field_mT"]) in (10.0, 50.0):
                ax.annotate(
                    r["mode"],
                    (r["field_mT"], r["amplitude_mm"]),
                    fontsize=7,
                    textcoords="offset points",
                    xytext=(3, 4),
                )
    ax.set(
        xlabel="field B (mT, + up)",
        ylabel="deformation amplitude (mm)",
        title="four-cell chains on a substrate (balanced preset)",
    )
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=120, format="png")
    plt.close(fig)


def still_image(path: Path) -> None:
    """The eight-cell chain folded at +10 mT and bent at -10 and -150 mT, side by side."""
    import imageio.v3 as iio

    from magbots.render import SceneRenderer

    built = build(load_scene("eight-cell"), "balanced")
    panels = []
    renderer = None
    for b in (10.0, -10.0, -150.0):
        solver = StaticSolver(built)
        solver.solve(np.array([0.0, 0.0, b * 1e-3]))
        data = solver.data
        if renderer is None:
            renderer = SceneRenderer(built.model, width=640, height=300)
            renderer.frame_data(data)
        panels.append(
            renderer.render(
                data,
                field_T=np.array([0.0, 0.0, b * 1e-3]),
                text=f"eight-cell at {b:+.0f} mT: {measure.shape_name(measure.joint_modes(built, data))}",
            )
        )
    with atomic_path(path) as tmp:
        iio.imwrite(tmp, np.concatenate(panels, axis=0), extension=".png")


def static_timing(repeats: int = 3) -> dict[str, dict[str, float]]:
    out = {}
    for name, field in (
        ("cantilever", 10.0),
        ("two-cell-a", 10.0),
        ("four-cell-sas", 10.0),
        ("eight-cell", 10.0),
        ("eight-cell", -10.0),
    ):
        for preset in ("fast", "balanced", "accurate"):
            built = build(load_scene(name), preset)
            walls = []
            for _ in range(repeats):
                solver = StaticSolver(built)
                t0 = time.perf_counter()
                solver.solve(np.array([0.0, 0.0, field * 1e-3]))
                walls.append(time.perf_counter() - t0)
            out.setdefault(f"{name} @ {field:+.0f} mT", {})[preset] = float(np.median(walls))
    return out


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", default="docs")
    p.add_argument("--skip-timing", action="store_true")
    args = p.parse_args()
    out = Path(args.out)
    rows = four_cell_table()
    with atomic_path(out / "four-cell.csv") as tmp, tmp.open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    plot_four_cell(rows, out / "four-cell.png")
    record = {
        "paper": REFERENCE,
        "magbots_balanced": eight_cell_metrics(load_scene("eight-cell"), "balanced"),
    }
    if not args.skip_timing:
        record["static_solve_wall_s"] = static_timing()
    atomic_write_json(out / "eight-cell.json", record)
    still_image(out / "eight-cell.png")
    print(json.dumps(record, indent=2))


if __name__ == "__main__":
    main()
