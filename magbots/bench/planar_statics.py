"""Measurements behind docs/metamaterials.md's statics tables (2D rings and lattices), each
method in the same process so that ratios are measured in one run.

    python -m magbots.bench.planar_statics path [--scene S] [--preset P] [--fields F,F,...]
        one warm-started field path by the energy Newton, the finite-difference Newton
        (the auto fallback, with its contact penalty) and the relaxation: per field the area
        ratio, strain energy, extent along the drive axis and MuJoCo's deepest contact
        overlap; CPU seconds of each method's whole path
    python -m magbots.bench.planar_statics stiffness [--scene S] [--presets P,P]
            [--fields F,...] [--strains E,...]
        magbots.stiffness.compress per (preset, field, strain): kPa, converged, work and
        stored-energy change, CPU seconds

    python -m magbots.bench.planar_statics overlap [--scene S] [--preset P] [--fields F,...]
        the deepest corner of one cell box inside another (mm, exact, from
        magbots.statics_problem.BoxOutlines over every box pair MuJoCo would let collide
        with "cell-contact" named; all pairs, between rings, within a ring) along one
        warm-started energy-Newton path of the scene as shipped; and the cost of the
        cell-contact candidate search: setup CPU s, and CPU s per call of the per-cell
        broad phase against the box-pair circle test alone; with --contact-at F,...: one
        energy solve from rest per field with and without cell-contact (--max-iterations)

    python -m magbots.bench.planar_statics cost [--scene S] [--preset P] [--fields F,...]
        where a warm-started sweep's time goes (api.sweep's path, the auto method): per
        field CPU s, the energy solves (with the rigid-turn hold / after releasing it),
        Newton iterations and contact multiplier updates of each kind, and the Newton
        directions by the branch they took (plain Cholesky, a shifted one, the lowest
        eigenpair of an indefinite matrix); then the whole sweep's CPU s

All print JSON lines (one per row).
"""

from __future__ import annotations

import argparse
import json
import re
import sys
import time

import mujoco
import numpy as np

from magbots import measure, measure_2d
from magbots.physics import build
from magbots.reports_2d import AXIS_INDEX, field_vector_T
from magbots.scene import load_scene
from magbots.statics_planar import PlanarStaticSolver

PATH_METHODS = ("newton", "fd-newton", "relaxation")


def _state(built, solver) -> dict:
    d = solver.data
    drive = AXIS_INDEX[built.scene.field.drive_axis]
    outline = np.vstack(measure_2d.outlines(built, d))
    return {
        "area_ratio": measure_2d.area_ratio(built, d),
        "strain_energy_mJ": measure.energies(built, d).strain_J * 1e3,
        "extent_mm": float(np.ptp(outline[:, drive])) * 1e3,
        "deepest_overlap_mm": -min([c.dist for c in d.contact[: d.ncon]] + [0.0]) * 1e3,
    }


def path(scene: str, preset: str, fields: list[float]) -> list[dict]:
    """The three methods along one warm-started path (module docstring)."""
    built = build(load_scene(scene), preset)
    rows = []
    for label in PATH_METHODS:
        solver = PlanarStaticSolver(built, "relaxation" if label == "relaxation" else "newton")
        t0 = time.process_time()
        for b in fields:
            field_T = field_vector_T(built.scene, b)
            r = solver._fallback_solve(field_T) if label == "fd-newton" else solver.solve(field_T)
            rows.append({"method": label, "field_mT": b, "solved_by": r.method,
                         "converged": bool(r.converged), **_state(built, solver)})
        rows.append({"method": label, "path_cpu_s": time.process_time() - t0})
    return rows


def stiffness(scene: str, presets: list[str], fields: list[float], strains: list[float]) -> list[dict]:
    from magbots.stiffness import compress

    rows = []
    for preset in presets:
        built = build(load_scene(scene), preset)
        for b in fields:
            for e in strains:
                t0 = time.process_time()
                c = compress(built, b, "x", e)
                rows.append({"scene": scene, "preset": preset, "field_mT": b, "strain": e,
                             "effective_stiffness_kPa": c.stiffness_kPa,
                             "converged": bool(c.converged), "work_mJ": c.work_J * 1e3,
                             "energy_change_mJ": c.energy_change_J * 1e3,
                             "cpu_s": time.process_time() - t0, "warnings": c.warnings})
    return rows


def overlap(scene: str, preset: str, fields: list[float], contact_at: list[float],
            max_iterations: int) -> list[dict]:
    """Inter-cell overlap along a path, and the candidate search's cost (module docstring);
    then one energy solve from rest at each ``contact_at`` field (mT) with and without
    cell-contact, at most ``max_iterations`` Newton iterations each, CPU s side by side."""
    import dataclasses

    from magbots.statics_problem import CellContact

    shipped = load_scene(scene)
    built = build(shipped, preset)
    solver = PlanarStaticSolver(built, "newton")
    t0 = time.process_time()
    probe = PlanarStaticSolver(build(dataclasses.replace(
        shipped, effects=shipped.effects | {"cell-contact"}), preset), "newton").energy_newton
    cells_per_ring = shipped.structure.n_cells
    rows = [{"what": "contact setup", "boxes": len(probe.outlines.geoms),
             "box_pairs": len(probe.box_pairs), "setup_cpu_s": time.process_time() - t0}]
    for b in fields:
        r = solver.solve(field_vector_T(built.scene, b))
        q = solver.data.qpos.copy()
        corner, face = probe.outlines.candidates(q, probe._box_pairs_near(q), 0.0)
        gaps = CellContact(probe.outlines, corner, face).values(q) if len(corner) else np.zeros(0)
        ring = probe.box_cell // cells_per_ring  # boxes are in corner order, 4 corners or faces each
        between = ring[corner // 4] != ring[face // 4]
        t1 = time.process_time()
        near = probe._box_pairs_near(q)
        cands = probe.outlines.candidates(q, near, probe.reach_m)
        t2 = time.process_time()
        probe.outlines.candidates(q, probe.box_pairs, probe.reach_m)
        t3 = time.process_time()
        rows.append({"field_mT": b, "converged": bool(r.converged),
                     "area_ratio": measure_2d.area_ratio(built, solver.data),
                     "deepest_overlap_mm": _depth_mm(gaps),
                     "between_rings_mm": _depth_mm(gaps[between]),
                     "within_a_ring_mm": _depth_mm(gaps[~between]),
                     "bond_excluded_mm": _bond_excluded_depth_mm(solver.model, solver.data),
                     "near_box_pairs": len(near), "candidates": len(cands[0]),
                     "broad_phase_cpu_s": t2 - t1, "all_pairs_cpu_s": t3 - t2})
    for b in contact_at:
        row = {"contact_solve_at_mT": b}
        for label, newton in (("without", PlanarStaticSolver(built, "newton").energy_newton),
                              ("with", probe)):
            newton.forget()
            t1 = time.process_time()
            sol = newton.solve(built.model.qpos0.copy(), field_vector_T(built.scene, b),
                               built.preset.static_tolerance, [], max_iterations)
            row[label] = {"converged": bool(sol.converged), "iterations": sol.iterations,
                          "cpu_s": time.process_time() - t1, "stationarity_Nm": sol.stationarity_Nm,
                          "force_tol_Nm": newton._force_tol, "candidates": len(newton._keys),
                          "active": int(np.sum(sol.lam > 0.0))}
        rows.append(row)
    return rows


def cost(scene: str, preset: str, fields: list[float]) -> list[dict]:
    """Per field of a warm-started sweep: what the energy Newton did (module docstring).
    Counting wrappers around magbots.statics_contact's solve and direction are installed
    for the run and removed after."""
    from magbots import statics_contact

    built = build(load_scene(scene), preset)
    solver = PlanarStaticSolver(built, "auto")
    solves: list[dict] = []
    branches = {"plain_cholesky": 0, "shifted_cholesky": 0, "lowest_eigenpair": 0}
    solve, direction, saddle = (statics_contact.solve, statics_contact._direction,
                                statics_contact._large_saddle_step)

    def counted_solve(problem, q0, settings, lam0=None, mu0=None):
        sol = solve(problem, q0, settings, lam0, mu0)
        solves.append({"held": problem.linear is not None, "iterations": sol.iterations,
                       "outer": sol.outer})
        return sol

    def counted_direction(hs, gs, progress=None):
        before = branches["lowest_eigenpair"]
        found = direction(hs, gs, progress)
        if found.definite:
            branches["plain_cholesky"] += 1
        elif branches["lowest_eigenpair"] == before and found.lowest == 0.0:
            branches["shifted_cholesky"] += 1
        elif branches["lowest_eigenpair"] == before:  # the small problem's full eigh
            branches["lowest_eigenpair"] += 1
        return found

    def counted_saddle(hs, gs, step, *args, **kwargs):
        branches["lowest_eigenpair"] += 1
        return saddle(hs, gs, step, *args, **kwargs)

    statics_contact.solve, statics_contact._direction = counted_solve, counted_direction
    statics_contact._large_saddle_step = counted_saddle
    rows, t_all = [], time.process_time()
    try:
        for b in fields:
            solves.clear()
            counts = dict.fromkeys(branches, 0)
            branches.update(counts)
            t0 = time.process_time()
            r = solver.solve(field_vector_T(built.scene, b))
            row = {"field_mT": b, "converged": bool(r.converged), "solved_by": r.method,
                   "cpu_s": time.process_time() - t0, **_state(built, solver)}
            for kind, held in (("held", True), ("released", False)):
                mine = [x for x in solves if x["held"] is held]
                row[f"solves_{kind}"] = len(mine)
                row[f"newton_{kind}"] = sum(x["iterations"] for x in mine)
                row[f"outer_{kind}"] = sum(x["outer"] for x in mine)
            row["directions"] = dict(branches)
            rows.append(row)
    finally:
        statics_contact.solve, statics_contact._direction = solve, direction
        statics_contact._large_saddle_step = saddle
    rows.append({"scene": scene, "preset": preset, "sweep_cpu_s": time.process_time() - t_all})
    return rows


#: a lattice body's ring (its bodies are named r<ring>_...)
_RING = re.compile(r"^r(\d+)_")


def _bond_excluded_depth_mm(model: mujoco.MjModel, data: mujoco.MjData) -> float:
    """The deepest overlap (mm, 0 where none) of the boxes of different rings whose
    contact the model excludes (a packed lattice's bonds: builder._bond_exclusions), by
    MuJoCo's geom distance at data's pose; a ring's own excluded joint neighbours (which
    overlap by construction) are left out."""
    mujoco.mj_kinematics(model, data)
    geoms: dict[int, list[int]] = {}
    for g in range(model.ngeom):
        geoms.setdefault(int(model.geom_bodyid[g]), []).append(g)
    deepest, fromto = 0.0, np.zeros(6)
    for signature in model.exclude_signature:
        a, b = int(signature) >> 16, int(signature) & 0xFFFF
        ring_a, ring_b = _RING.match(model.body(a).name), _RING.match(model.body(b).name)
        if ring_a is None or ring_b is None or ring_a[1] == ring_b[1]:
            continue  # not a lattice's, or the same ring (bodies r<ring>_c<cell>s<segment>)
        for ga in geoms.get(a, []):
            for gb in geoms.get(b, []):
                deepest = max(deepest, -mujoco.mj_geomDistance(model, data, ga, gb, 1e-3, fromto))
    return deepest * 1e3


def _depth_mm(gaps: np.ndarray) -> float:
    return max(0.0, -float(np.min(gaps, initial=0.0))) * 1e3


def _floats(text: str) -> list[float]:
    return [float(x) for x in text.split(",")]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m magbots.bench.planar_statics")
    sub = parser.add_subparsers(dest="what", required=True)
    p = sub.add_parser("path")
    p.add_argument("--scene", default="ring-outside")
    p.add_argument("--preset", default="balanced")
    p.add_argument("--fields", type=_floats, default=_floats("-5,-10,-15,-20,-25,-30,-35,-40"))
    s = sub.add_parser("stiffness")
    s.add_argument("--scene", default="ring-outside")
    s.add_argument("--presets", default="fast,balanced,accurate")
    s.add_argument("--fields", type=_floats, default=_floats("-10,0,10,-30"))
    s.add_argument("--strains", type=_floats, default=_floats("0.01,0.005,0.0025,0.00125,0.000625"))
    o = sub.add_parser("overlap")
    o.add_argument("--scene", default="metamaterial-packed")
    o.add_argument("--preset", default="balanced")
    o.add_argument("--fields", type=_floats, default=_floats("0,-10,-20,-30,-40,-30,-20,-10,0,10,20,30,40"))
    o.add_argument("--contact-at", type=_floats, default=[], help="fields (mT) of the solves from rest")
    o.add_argument("--max-iterations", type=int, default=80)
    c = sub.add_parser("cost")
    c.add_argument("--scene", default="metamaterial-packed")
    c.add_argument("--preset", default="balanced")
    c.add_argument("--fields", type=_floats, default=_floats("-40,-30,-20,-10,0,10,20,30,40"))
    args = parser.parse_args(argv)
    if args.what == "cost":
        rows = cost(args.scene, args.preset, args.fields)
    elif args.what == "path":
        rows = path(args.scene, args.preset, args.fields)
    elif args.what == "overlap":
        rows = overlap(args.scene, args.preset, args.fields, args.contact_at, args.max_iterations)
    else:
        rows = stiffness(args.scene, args.presets.split(","), args.fields, args.strains)
    for row in rows:
        sys.stdout.write(json.dumps(row) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
