"""Static solve against static solve: the contact-aware Newton solver (``--method newton``)
against the dynamic relaxation (``--method relaxation``, the reference), per scene and
field, in one run (issue 12). Each solve starts from the flat chain with a fresh solver;
each method is timed as the best of ``repeats`` solves (the machine is shared), the two
methods alternating. The accuracy columns compare the two equilibria: amplitude and total
strain energy (relative to the relaxation's) and the per-joint modes.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

from magbots import measure
from magbots.errors import MagbotsError
from magbots.physics import build
from magbots.physics.model import BuiltModel
from magbots.scene import load_scene
from magbots.statics import StaticResult, StaticSolver

#: the scenes and fields (mT) compared by default: the 1D chains of SPEC 2.1-2.2 at the
#: paper's +/-10 mT (the issue's goal) and the crawlers at their storage field
DEFAULT_CASES: tuple[tuple[str, float], ...] = (
    ("four-cell-sss", 10.0),
    ("four-cell-sss", -10.0),
    ("four-cell-sas", 10.0),
    ("four-cell-sas", -10.0),
    ("four-cell-asa", 10.0),
    ("four-cell-asa", -10.0),
    ("eight-cell", 10.0),
    ("eight-cell", -10.0),
    ("eight-cell", -150.0),
    ("crawler", 28.0),
)
#: the issue's goal: newton at least this many times faster, amplitudes within 1 %, total
#: strain energies within 2 % of the converged relaxation
TARGET_SPEEDUP = 20.0
TARGET_AMPLITUDE_PCT = 1.0
TARGET_ENERGY_PCT = 2.0


def _timed_solve(built: BuiltModel, method: str, field_T: np.ndarray
                 ) -> tuple[float, StaticResult, StaticSolver]:
    solver = StaticSolver(built, method)
    t0 = time.perf_counter()
    result = solver.solve(field_T)
    return time.perf_counter() - t0, result, solver


def compare(scene_name: str, field_mT: float, preset: str | None = None, repeats: int = 2) -> dict:
    """One row: both methods' best wall time, their ratio and the equilibria's differences."""
    built = build(load_scene(scene_name), preset)
    field_T = np.array([0.0, 0.0, field_mT * 1e-3])
    best = {"newton": np.inf, "relaxation": np.inf}
    last: dict[str, tuple[StaticResult, StaticSolver]] = {}
    for _ in range(max(1, repeats)):
        for method in ("newton", "relaxation"):
            wall, result, solver = _timed_solve(built, method, field_T)
            best[method] = min(best[method], wall)
            last[method] = (result, solver)
    shape, energy, modes = {}, {}, {}
    for method, (_, solver) in last.items():
        shape[method] = measure.amplitude_m(measure.centerline(built, solver.data))
        energy[method] = measure.energies(built, solver.data).strain_J
        modes[method] = measure.joint_modes(built, solver.data)
    newton, relax = last["newton"][0], last["relaxation"][0]
    return {
        "scene": scene_name,
        "field_mT": field_mT,
        "preset": built.preset.name,
        "newton_wall_s": best["newton"],
        "relaxation_wall_s": best["relaxation"],
        "speedup": best["relaxation"] / best["newton"],
        "newton_converged": bool(newton.converged),
        "relaxation_converged": bool(relax.converged),
        "newton_iterations": int(newton.steps),
        "relaxation_steps": int(relax.steps),
        "amplitude_mm": {m: v * 1e3 for m, v in shape.items()},
        "strain_energy_mJ": {m: v * 1e3 for m, v in energy.items()},
        "amplitude_diff_pct": 100.0 * (shape["newton"] / shape["relaxation"] - 1.0),
        "energy_diff_pct": 100.0 * (energy["newton"] / energy["relaxation"] - 1.0),
        "same_modes": modes["newton"] == modes["relaxation"],
        "mode": measure.shape_name(modes["newton"]),
    }


def run(cases=DEFAULT_CASES, preset: str | None = None, repeats: int = 2,
        progress: Callable[[str], None] = lambda _m: None) -> tuple[list[dict], list[str]]:
    """Rows for every case, and notes for the cases that could not run."""
    rows, notes = [], []
    for scene_name, field_mT in cases:
        progress(f"statics {scene_name} {field_mT:+g} mT")
        try:
            rows.append(compare(scene_name, field_mT, preset, repeats))
        except MagbotsError as e:
            notes.append(f"statics {scene_name} {field_mT:+g} mT: {e}")
    return rows, notes


def within_targets(row: dict) -> bool:
    return (row["newton_converged"] and row["relaxation_converged"] and row["same_modes"]
            and row["speedup"] >= TARGET_SPEEDUP
            and abs(row["amplitude_diff_pct"]) <= TARGET_AMPLITUDE_PCT
            and abs(row["energy_diff_pct"]) <= TARGET_ENERGY_PCT)


def table(rows: list[dict]) -> str:
    from magbots.bench import format_table

    for r in rows:
        r["_target"] = "yes" if within_targets(r) else "NO"
    out = format_table(
        rows,
        [
            ("scene", "scene", "s"),
            ("field_mT", "B mT", "+g"),
            ("preset", "preset", "s"),
            ("newton_wall_s", "newton s", ".4f"),
            ("relaxation_wall_s", "relaxation s", ".3f"),
            ("speedup", "ratio", ".0f"),
            ("amplitude_diff_pct", "amplitude %", "+.3f"),
            ("energy_diff_pct", "energy %", "+.3f"),
            ("mode", "mode", "s"),
            ("same_modes", "same modes", ""),
            ("_target", f">= {TARGET_SPEEDUP:g}x, 1 %, 2 %", "s"),
        ],
    )
    for r in rows:
        r.pop("_target")
    return out


def main(argv: list[str] | None = None) -> int:
    """``python -m magbots.bench.statics_speed [--json] [--repeats N] [--preset P]
    [SCENE:FIELD_MT ...]``: the comparison alone (``magbots bench speed`` runs it too)."""
    import argparse
    import json
    import sys

    parser = argparse.ArgumentParser(prog="python -m magbots.bench.statics_speed")
    parser.add_argument("cases", nargs="*", help="SCENE:FIELD_MT (default: the issue's set)")
    parser.add_argument("--json", action="store_true")
    parser.add_argument("--repeats", type=int, default=2)
    parser.add_argument("--preset", default=None)
    args = parser.parse_args(argv)
    cases = [(c.split(":")[0], float(c.split(":")[1])) for c in args.cases] or DEFAULT_CASES
    rows, notes = run(cases, args.preset, args.repeats,
                      progress=lambda m: print(m, file=sys.stderr, flush=True))
    if args.json:
        print(json.dumps({"statics": rows, "notes": notes}, indent=1))
    else:
        print(table(rows))
        for n in notes:
            print(f"note: {n}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
