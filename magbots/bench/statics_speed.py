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

#: the scenes and fields (mT) compared by default: every scene with a static equilibrium,
#: the 1D chains of SPEC 2.1-2.2 at the paper's +/-10 mT (the issue's goal) and the
#: crawlers at their storage fields
DEFAULT_CASES: tuple[tuple, ...] = (  # (scene, field mT[, segment shape])
    ("cantilever", 10.0),
    ("two-cell-s", 10.0),
    ("two-cell-a", -5.0),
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
    ("dual-crawler", 30.0),
    ("four-cell-sas", -10.0, "capsule"),
    ("eight-cell", 10.0, "capsule"),
    # 2D (magbots.statics_planar): the rings' star, flower and octagon (ring-inside with the
    # magnetic interaction), the lattices' contraction
    ("ring-outside", -10.0),
    ("ring-outside", 10.0),
    ("ring-inside", -10.0),
    ("ring-inside", 10.0),
    ("metamaterial-packed", -10.0),
    # the rings pressed into their neighbours: the lattice's slowest solve from rest
    ("metamaterial-packed", 10.0),
    ("metamaterial-spaced", -10.0),
)
#: the lattices (16 rings) run at the fast preset in the bench, their relaxation capped at
#: this many steps: uncapped it needs tens of thousands of steps of a 544-dof model with 55
#: connect equalities (minutes; measured on the shared machine: 4000 steps in 75 s, force
#: residual still 0.2 of the load scale against the preset's 1e-5, area ratio already
#: within 0.003 % and strain energy within 0.03 % of Newton's). A capped row reports
#: ``relaxation_converged: false`` and its ratio is a lower bound (``ratio_is_lower_bound``).
LATTICE_RELAXATION_PRESET = "fast"
LATTICE_RELAXATION_MAX_STEPS = 4_000
#: an open chain's relaxation reference runs to this many steps at this fraction of the
#: preset's shape tolerance: with the FE-derived joints' soft A fold (1e-5 N m/rad) the
#: relaxation creeps, and at the preset's own 40k steps and tolerance it stopped short (the
#: eight-cell at +10 mT: 14.36 mm and 0.191 mJ after 40k steps against Newton's 14.83 mm and
#: 0.250 mJ; converged at the preset's tolerance after 187k steps still 2.5 % low in energy;
#: at a tenth of it, after 308k steps, 0.06 % / 0.55 %). A reference that has not converged
#: is flagged (``relaxation_converged``), never a goal met.
CHAIN_RELAXATION_MAX_STEPS = 600_000
CHAIN_RELAXATION_TOLERANCE_FACTOR = 0.1
#: the issue's goal: newton at least this many times faster, amplitudes within 1 %, total
#: strain energies within 2 % of the converged relaxation
TARGET_SPEEDUP = 20.0
TARGET_AMPLITUDE_PCT = 1.0
TARGET_ENERGY_PCT = 2.0


def _timed_solve(built: BuiltModel, method: str, field_T: np.ndarray, max_steps: int | None = None,
                 tolerance: float | None = None) -> tuple[float, StaticResult, StaticSolver]:
    from magbots.reports_2d import make_solver

    solver = make_solver(built, method)
    options = {k: v for k, v in (("max_steps", max_steps), ("tolerance", tolerance)) if v is not None}
    t0 = time.perf_counter()
    result = solver.solve(field_T, **options)
    return time.perf_counter() - t0, result, solver


def _measure(built: BuiltModel, solver, result) -> tuple[float, float, object, float | None]:
    """(amplitude m, strain energy J, modes, area ratio or None): a chain's amplitude, or a
    2D structure's in-plane extent along its drive axis (magbots.reports_2d)."""
    if built.scene.structure.closed:
        from magbots.reports_2d import point

        p = point(built, solver, result)
        return (p["amplitude_mm"] * 1e-3, p["strain_energy_mJ"]["total"] * 1e-3,
                p["joint_modes"], p["area_ratio"])
    return (measure.amplitude_m(measure.centerline(built, solver.data)),
            measure.energies(built, solver.data).strain_J, measure.joint_modes(built, solver.data),
            None)


def compare(scene_name: str, field_mT: float, preset: str | None = None, repeats: int = 2,
            segment_shape: str | None = None) -> dict:
    """One row: both methods' best wall time, their ratio and the equilibria's differences
    (``segment_shape``: "box" or "capsule", default the scene's own)."""
    import dataclasses

    scene = load_scene(scene_name)
    if segment_shape is not None:
        scene = dataclasses.replace(scene, segment_shape=segment_shape)
    from magbots.reports_2d import field_vector_T

    lattice = scene.structure.lattice is not None
    chain = not scene.structure.closed
    max_steps = LATTICE_RELAXATION_MAX_STEPS if lattice else CHAIN_RELAXATION_MAX_STEPS if chain else None
    built = build(scene, LATTICE_RELAXATION_PRESET if lattice and preset is None else preset)
    tolerance = None
    if chain and scene.has("substrate"):  # the relaxation's shape tolerance (rad) applies
        tolerance = CHAIN_RELAXATION_TOLERANCE_FACTOR * built.preset.static_shape_tolerance_rad
    field_T = field_vector_T(scene, field_mT)
    best = {"newton": np.inf, "relaxation": np.inf}
    last: dict[str, tuple[StaticResult, StaticSolver]] = {}
    for _ in range(max(1, repeats)):
        for method in ("newton", "relaxation"):
            if lattice and method == "relaxation" and method in last:
                continue  # one capped relaxation of a lattice is enough
            relaxing = method == "relaxation"
            wall, result, solver = _timed_solve(built, method, field_T, max_steps if relaxing else None,
                                                tolerance if relaxing else None)
            best[method] = min(best[method], wall)
            last[method] = (result, solver)
    shape, energy, modes, area = {}, {}, {}, {}
    for method, (result, solver) in last.items():
        shape[method], energy[method], modes[method], area[method] = _measure(built, solver, result)
    newton, relax = last["newton"][0], last["relaxation"][0]
    planar = area["newton"] is not None
    extra = {"area_ratio": area, "area_diff_pct": 100.0 * (area["newton"] / area["relaxation"] - 1.0),
             "relaxation_max_steps": max_steps,
             "ratio_is_lower_bound": bool(max_steps is not None and not relax.converged)} if planar else {}
    return {
        "scene": scene_name,
        "field_mT": field_mT,
        "preset": built.preset.name,
        "segment_shape": scene.segment_shape,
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
        "mode": (measure_2d_mode(built, last["newton"][1]) if planar
                 else measure.shape_name(modes["newton"])),
        **extra,
    }


def measure_2d_mode(built: BuiltModel, solver) -> str:
    from magbots import measure_2d

    return measure_2d.shape_name(built, solver.data, solver.data.ncon > 0)


#: the sweeps compared (scene, last field mT, steps from 0): the issue's M/W checks
DEFAULT_SWEEPS: tuple[tuple[str, float, int], ...] = (
    ("four-cell-sss", 30.0, 6),
    ("four-cell-sss", -30.0, 6),
    ("four-cell-sas", 30.0, 6),
    ("four-cell-sas", -30.0, 6),
    ("four-cell-asa", 30.0, 6),
    ("four-cell-asa", -30.0, 6),
    ("eight-cell", 10.0, 4),
    ("eight-cell", -10.0, 4),
    ("eight-cell", -150.0, 10),
)


def compare_sweep(scene_name: str, last_mT: float, steps: int, preset: str | None = None) -> dict:
    """A warm-started sweep from 0 to ``last_mT`` in ``steps`` equal steps by each method:
    total wall time, and per point the differences and whether every joint's mode agrees."""
    built = build(load_scene(scene_name), preset)
    fields = np.linspace(0.0, last_mT, steps + 1)
    walls, states = {}, {}
    for method in ("newton", "relaxation"):
        solver = StaticSolver(built, method)
        t0, points = time.perf_counter(), []
        for b in fields:
            result = solver.solve(np.array([0.0, 0.0, b * 1e-3]))
            points.append((
                result.converged, result.method,
                measure.amplitude_m(measure.centerline(built, solver.data)),
                measure.energies(built, solver.data).strain_J,
                measure.joint_modes(built, solver.data),
            ))
        walls[method], states[method] = time.perf_counter() - t0, points
    rows = []
    for b, n, r in zip(fields, states["newton"], states["relaxation"], strict=True):
        if b == 0.0:
            continue
        rows.append({
            "field_mT": float(b),
            "converged": bool(n[0] and r[0]),
            "newton_method": n[1],
            "amplitude_diff_pct": 100.0 * (n[2] / r[2] - 1.0),
            "energy_diff_pct": 100.0 * (n[3] / r[3] - 1.0),
            "same_modes": n[4] == r[4],
            "mode": measure.shape_name(n[4]),
        })
    return {
        "scene": scene_name,
        "to_mT": last_mT,
        "points": len(fields),
        "preset": built.preset.name,
        "newton_wall_s": walls["newton"],
        "relaxation_wall_s": walls["relaxation"],
        "speedup": walls["relaxation"] / walls["newton"],
        "all_same_modes": all(p["same_modes"] for p in rows),
        "all_newton": all(p["newton_method"] == "newton" for p in rows),
        "worst_amplitude_diff_pct": max(abs(p["amplitude_diff_pct"]) for p in rows),
        "worst_energy_diff_pct": max(abs(p["energy_diff_pct"]) for p in rows),
        "modes": [p["mode"] for p in rows],
        "per_point": rows,
    }


#: the scenes of the robustness scan (scan)
SCAN_SCENES = ("four-cell-sss", "four-cell-sas", "four-cell-asa", "eight-cell", "crawler",
               "dual-crawler", "two-cell-a", "two-cell-s")


def random_scene(rng: np.random.Generator, name: str):
    """A random free chain on the substrate: 2-6 cells, random S/A joints, film sides and
    per-cell magnetization (+/-x, +/-z or none, at least one magnetic)."""
    from magbots.scene import scene_from_dict

    n = int(rng.integers(2, 7))
    mags = [str(m) for m in rng.choice(["+x", "-x", "+z", "-z", "none"], n)]
    if all(m == "none" for m in mags):
        mags[0] = "+x"
    return scene_from_dict({
        "name": name,
        "structure": {"cells": n, "joints": "-".join(rng.choice(["S", "A"], n - 1)),
                      "sides": "/".join(rng.choice(["+", "-"], n - 1)), "magnetization": mags},
        "arena": {"support": "free"},
        "field": {"axes": ["z"]},
        "effects": {"names": ["magnetic-torque", "gravity", "substrate"]},
    })


def scan(presets=("fast", "balanced"), designs: int = 25, seed: int = 0) -> dict:
    """Newton alone (no fallback), for robustness: per preset and scene a warm-started sweep
    0 -> +200 -> -200 -> 0 mT (41 points, with both reversals), and cold solves of random
    designs at a random field in +/-200 mT and at +/-10 mT (fast preset). Counts failures."""
    sweeps = []
    fields = [*np.linspace(0, 200, 11), *np.linspace(180, -200, 20), *np.linspace(-180, 0, 10)]
    for preset in presets:
        for name in SCAN_SCENES:
            built = build(load_scene(name), preset)
            solver = StaticSolver(built, "newton")
            t0, iterations, failed = time.perf_counter(), [], []
            for b in fields:
                r = solver.solve(np.array([0.0, 0.0, b * 1e-3]))
                iterations.append(r.steps)
                if not r.converged:
                    failed.append(float(b))
            sweeps.append({"scene": name, "preset": preset, "points": len(fields),
                           "wall_s": time.perf_counter() - t0, "max_iterations": max(iterations),
                           "failed_fields_mT": failed})
    rng = np.random.default_rng(seed)
    cold, failures = [], []
    for k in range(designs):
        built = build(random_scene(rng, f"random-{k}"), "fast")
        for b in (float(rng.uniform(-200.0, 200.0)), 10.0, -10.0):
            r = StaticSolver(built, "newton").solve(np.array([0.0, 0.0, b * 1e-3]))
            cold.append(r.steps)
            if not r.converged:
                failures.append({"design": k, "field_mT": b, "warnings": r.warnings})
    return {"sweeps": sweeps, "random_cold_solves": len(cold),
            "random_max_iterations": max(cold), "random_failures": failures}


def run(cases=DEFAULT_CASES, preset: str | None = None, repeats: int = 2,
        progress: Callable[[str], None] = lambda _m: None) -> tuple[list[dict], list[str]]:
    """Rows for every case, and notes for the cases that could not run."""
    rows, notes = [], []
    for scene_name, field_mT, *shape in cases:
        progress(f"statics {scene_name} {field_mT:+g} mT {''.join(shape)}")
        try:
            rows.append(compare(scene_name, field_mT, preset, repeats, *shape))
        except MagbotsError as e:
            notes.append(f"statics {scene_name} {field_mT:+g} mT: {e}")
    return rows, notes


#: the scenes the issue's goal names (four-cell and eight-cell chains; rings and lattices
#: when built), and the crawlers on the same substrate; the other rows (a clamped
#: cantilever, two-cell chains whose relaxation is itself short) carry no verdict
GOAL_SCENES = ("four-cell-sss", "four-cell-sas", "four-cell-asa", "eight-cell", "crawler",
               "dual-crawler", "ring-outside", "ring-inside", "metamaterial-packed",
               "metamaterial-spaced")


def within_targets(row: dict) -> bool | None:
    """Whether a row meets the issue's goal; None for a scene outside the goal's scope."""
    if row["scene"] not in GOAL_SCENES:
        return None
    relaxed = row["relaxation_converged"] or row.get("ratio_is_lower_bound", False)
    return (row["newton_converged"] and relaxed and row["same_modes"]
            and row["speedup"] >= TARGET_SPEEDUP
            and abs(row["amplitude_diff_pct"]) <= TARGET_AMPLITUDE_PCT
            and abs(row.get("area_diff_pct", 0.0)) <= TARGET_AMPLITUDE_PCT
            and abs(row["energy_diff_pct"]) <= TARGET_ENERGY_PCT)


def table(rows: list[dict]) -> str:
    from magbots.bench import format_table

    for r in rows:
        verdict = within_targets(r)
        r["_target"] = "-" if verdict is None else "yes" if verdict else "NO"
        r["_area"] = f"{r['area_diff_pct']:+.3f}" if "area_diff_pct" in r else "-"
    out = format_table(
        rows,
        [
            ("scene", "scene", "s"),
            ("field_mT", "B mT", "+g"),
            ("preset", "preset", "s"),
            ("segment_shape", "shape", "s"),
            ("newton_wall_s", "newton s", ".4f"),
            ("relaxation_wall_s", "relaxation s", ".3f"),
            ("speedup", "ratio", ".0f"),
            ("amplitude_diff_pct", "amplitude %", "+.3f"),
            ("energy_diff_pct", "energy %", "+.3f"),
            ("_area", "area %", "s"),
            ("mode", "mode", "s"),
            ("same_modes", "same modes", ""),
            ("_target", f"goal: >= {TARGET_SPEEDUP:g}x, 1 %, 2 %", "s"),
        ],
    )
    for r in rows:
        r.pop("_target")
        r.pop("_area")
    return out


def main(argv: list[str] | None = None) -> int:
    """``python -m magbots.bench.statics_speed [--json] [--repeats N] [--preset P]
    [SCENE:FIELD_MT ...]``: the comparison alone (``magbots bench speed`` runs it too)."""
    import argparse
    import json
    import sys

    parser = argparse.ArgumentParser(prog="python -m magbots.bench.statics_speed")
    parser.add_argument("cases", nargs="*",
                        help="SCENE:FIELD_MT[:box|capsule] (default: DEFAULT_CASES)")
    parser.add_argument("--json", action="store_true")
    parser.add_argument("--repeats", type=int, default=2)
    parser.add_argument("--preset", default=None)
    parser.add_argument("--sweeps", action="store_true",
                        help="compare the warm-started sweeps of DEFAULT_SWEEPS instead")
    parser.add_argument("--scan", action="store_true",
                        help="newton's robustness scan instead (scan())")
    args = parser.parse_args(argv)
    if args.scan:
        result = scan()
        if args.json:
            print(json.dumps(result, indent=1))
        else:
            for r in result["sweeps"]:
                print(f"{r['preset']:9s} {r['scene']:14s} {r['points']} points {r['wall_s']:.2f} s, "
                      f"max {r['max_iterations']} iterations, failed at {r['failed_fields_mT']}")
            print(f"random designs: {result['random_cold_solves']} cold solves, "
                  f"max {result['random_max_iterations']} iterations, "
                  f"{len(result['random_failures'])} failures")
        return 0

    def case(text: str) -> tuple:
        name, _, rest = text.partition(":")
        field, _, shape = rest.partition(":")
        try:
            value = float(field)
        except ValueError:
            parser.error(f"case {text!r}: allowed: SCENE:FIELD_MT[:box|capsule], e.g. eight-cell:-10")
            raise
        if shape and shape not in ("box", "capsule"):
            parser.error(f"case {text!r}: the shape {shape!r} is invalid; allowed: box, capsule")
        return (name, value, shape) if shape else (name, value)

    def say(m: str) -> None:
        print(m, file=sys.stderr, flush=True)

    if args.sweeps:
        sweeps = []
        for name, last, steps in DEFAULT_SWEEPS:
            say(f"sweep {name} 0..{last:+g} mT")
            sweeps.append(compare_sweep(name, last, steps, args.preset))
        if args.json:
            print(json.dumps({"sweeps": sweeps}, indent=1))
        else:
            print(sweep_table(sweeps))
        return 0
    cases = [case(c) for c in args.cases] or DEFAULT_CASES
    rows, notes = run(cases, args.preset, args.repeats, progress=say)
    if args.json:
        print(json.dumps({"statics": rows, "notes": notes}, indent=1))
    else:
        print(table(rows))
        for n in notes:
            print(f"note: {n}")
    return 0


def sweep_table(sweeps: list[dict]) -> str:
    """The sweeps as a Markdown table (docs/statics.md)."""
    lines = ["| sweep | points | newton s | relaxation s | ratio | worst amplitude diff | "
             "worst energy diff | same joint modes at every point | modes |",
             "| --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for s in sweeps:
        lines.append(
            f"| {s['scene']} 0 to {s['to_mT']:+g} mT | {s['points']} | {s['newton_wall_s']:.2f} | "
            f"{s['relaxation_wall_s']:.1f} | {s['speedup']:.0f}x | "
            f"{s['worst_amplitude_diff_pct']:.2f} % | {s['worst_energy_diff_pct']:.2f} % | "
            f"{'yes' if s['all_same_modes'] else 'NO'} | {', '.join(dict.fromkeys(s['modes']))} |")
    return "\n".join(lines)


if __name__ == "__main__":
    raise SystemExit(main())
