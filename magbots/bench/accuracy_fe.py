"""The FE continuum reference as the fine end of ``magbots bench accuracy`` (issue 9, item 6).

``magbots bench accuracy --with-fe`` adds, per static problem where the FE applies, the FE
reference's answer and wall time, and each shipped preset's answer, wall time and error
against the FE (extra ``.[fe]``; without it the key says so). The reduced model's own
references (beam theory, the elastica, its 24-segment eight-cell solve) stay where they
were: these rows sit beside them, so a user sees what the reduced model saves (wall time)
and what it gives up (the continuum's answer) on one problem.

Problems (the FE on its default mesh, plane stress, as docs/fidelity.md):
- ``cantilever-small`` (0.1 mT) and ``cantilever-large`` (50 mT): the clamped cantilever
  cell with a film bonded on its top face over its whole length (the reduced model's beam
  is that bilayer: ``builder.cell_bending_stiffness``); measures: tip angle (the end face's
  rotation) and tip rise; error = the larger relative error of the two (the bench's rule);
  the FE's own error against the reduced model's exact reference (beam theory / elastica)
  is reported as ``fe_vs_exact``.
- ``eight-cell`` at +10 and -10 mT, ``four-cell-sss`` and ``four-cell-sas`` at -10 mT (the
  scenes: gravity and substrate): measures amplitude and total strain energy; error = the
  larger relative error (the bench's eight-cell rule). The FE follows each from zero field.
Each FE solve has a wall-clock budget (``FE_TIME_LIMIT_S``): one that does not converge in
it (the eight-cell +10 mT zigzag snaps through at ~4 mT) has ``converged: false`` and no
errors, never a number.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable

import numpy as np

from magbots import theory
from magbots.presets import PRESETS

#: Wall-clock budget of one FE solve (s).
FE_TIME_LIMIT_S = 300.0
CANTILEVER_FIELDS_T = {"cantilever-small": 1e-4, "cantilever-large": 0.05}
#: (problem, scene, field mT) of the chain statics.
CHAIN_PROBLEMS = (
    ("four-cell-sss", "four-cell-sss", -10.0),
    ("four-cell-sas", "four-cell-sas", -10.0),
    ("eight-cell", "eight-cell", -10.0),
    ("eight-cell", "eight-cell", 10.0),
)


def _rel(a: float, b: float) -> float:
    return abs(a / b - 1.0)


def _error(values: list[float], ref: list[float]) -> float:
    return max(_rel(v, r) for v, r in zip(values, ref, strict=True))


def fe_cantilever(field_T: float, time_limit_s: float | None = FE_TIME_LIMIT_S) -> dict:
    """The FE cantilever (cell + full top film, clamped): tip angle (rad, the end face's
    rotation), tip rise (m), converged, wall_s, mesh."""
    from magbots.reference.model import ReferenceModel
    from magbots.scene import load_scene

    scene = load_scene("cantilever")
    t0 = time.perf_counter()
    m = ReferenceModel(scene.structure, gravity=False, substrate=False, clamped=True, full_film=1)
    sol = m.solve((0.0, field_T), time_limit_s=time_limit_s)
    wall = time.perf_counter() - t0
    out = {"converged": bool(sol.path.converged), "wall_s": wall,
           "mesh": {"elements": int(m.mesh.t.shape[1]), "dofs": int(m.asm.n_dofs)}}
    if not out["converged"]:
        return out | {"tip_angle_rad": None, "tip_z_m": None, "warnings": list(sol.path.warnings)}
    x = m.X + sol.U.reshape(-1, 2).T
    length = scene.structure.cells[0].length_m
    end = np.flatnonzero(np.abs(m.X[0] - length) < 1e-12)
    cell = end[m.X[1, end] <= m.t_c + 1e-12]  # the cell's end face (not the film's)
    lo, hi = cell[np.argmin(m.X[1, cell])], cell[np.argmax(m.X[1, cell])]
    face = x[:, hi] - x[:, lo]
    angle = math.atan2(-face[0], face[1])  # the face's normal turned from +x
    tip = m.centerline(sol.U)[-1]
    return out | {"tip_angle_rad": angle, "tip_z_m": float(tip[1] - m.t_c / 2),
                  "warnings": list(sol.path.warnings)}


def fe_chain(scene_name: str, field_mT: float, time_limit_s: float | None = FE_TIME_LIMIT_S) -> dict:
    """The FE chain (the scene's gravity / substrate) at one field from zero: amplitude (m),
    strain energy (J), converged, wall_s, mesh."""
    from magbots.reference.model import ReferenceModel, reference_point
    from magbots.scene import load_scene

    scene = load_scene(scene_name)
    t0 = time.perf_counter()
    m = ReferenceModel.from_scene(scene)
    sol = m.solve((0.0, field_mT * 1e-3), time_limit_s=time_limit_s)
    p = reference_point(m, sol, scene_name, t0)
    ok = bool(p["converged"])
    return {
        "converged": ok,
        "wall_s": time.perf_counter() - t0,
        "mesh": p["mesh"],
        "amplitude_m": p["amplitude_mm"] * 1e-3 if ok else None,
        "strain_J": p["strain_energy_mJ"]["total"] * 1e-3 if ok else None,
        "mode": p["mode"],
        "warnings": p["warnings"],
    }


def _reduced_cantilever(preset_name: str, field_T: float) -> tuple[float, float, float, bool]:
    from magbots.bench.accuracy import _timed_solve, tip
    from magbots.physics import build
    from magbots.reports_2d import field_vector_T
    from magbots.scene import load_scene

    built = build(load_scene("cantilever"), PRESETS[preset_name])
    solver, result, wall = _timed_solve(built, field_vector_T(built.scene, field_T * 1e3))
    angle, point = tip(built, solver.data)
    return angle, float(point[2]), wall, bool(result.converged)


def _reduced_chain(preset_name: str, scene_name: str, field_mT: float) -> tuple[float, float, float, bool]:
    from magbots.measure import amplitude_m, centerline, energies
    from magbots.physics import build
    from magbots.reports_2d import field_vector_T
    from magbots.scene import load_scene
    from magbots.statics import StaticSolver

    built = build(load_scene(scene_name), PRESETS[preset_name])
    solver = StaticSolver(built)
    r = solver.solve(field_vector_T(built.scene, field_mT))
    return (amplitude_m(centerline(built, solver.data)), energies(built, solver.data).strain_J,
            r.wall_s, bool(r.converged))


def run_fe_end(quick: bool = False, progress: Callable[[str], None] | None = None,
               time_limit_s: float | None = FE_TIME_LIMIT_S) -> dict:
    """The FE rows of ``bench accuracy --with-fe`` (``quick``: the two cantilever problems
    only). Each row: ``problem``, ``field_mT``, ``fe`` (answer, wall_s, mesh, converged),
    ``presets`` (per shipped preset: answer, wall_s, ``error_vs_fe``, ``fe_over_preset_wall``)."""
    say = progress or (lambda _m: None)
    from magbots.bench.accuracy import cantilever_beam
    from magbots.scene import load_scene

    length, ei, c = cantilever_beam(load_scene("cantilever"))
    small = theory.cantilever_small_deflection(c * CANTILEVER_FIELDS_T["cantilever-small"], length, ei)
    large = theory.cantilever_large_deflection(c * CANTILEVER_FIELDS_T["cantilever-large"], length, ei)
    exact = {"cantilever-small": small, "cantilever-large": (large.tip_angle_rad, large.tip_z)}
    rows = []
    for problem, b in CANTILEVER_FIELDS_T.items():
        say(f"FE {problem}")
        fe = fe_cantilever(b, time_limit_s)
        ref = [fe["tip_angle_rad"], fe["tip_z_m"]] if fe["converged"] else None
        fe["fe_vs_exact"] = _error(ref, list(exact[problem])) if ref else None
        presets = {}
        for name in PRESETS:
            angle, z, wall, ok = _reduced_cantilever(name, b)
            presets[name] = {
                "tip_angle_rad": angle, "tip_z_m": z, "wall_s": wall, "converged": ok,
                "error_vs_fe": _error([angle, z], ref) if (ref and ok) else None,
                "error_vs_exact": _error([angle, z], list(exact[problem])) if ok else None,
            }
        rows.append(_row(problem, b * 1e3, fe, presets))
    for problem, scene_name, b in () if quick else CHAIN_PROBLEMS:
        say(f"FE {scene_name} at {b:+g} mT")
        fe = fe_chain(scene_name, b, time_limit_s)
        ref = [fe["amplitude_m"], fe["strain_J"]] if fe["converged"] else None
        presets = {}
        for name in PRESETS:
            amp, strain, wall, ok = _reduced_chain(name, scene_name, b)
            presets[name] = {
                "amplitude_m": amp, "strain_J": strain, "wall_s": wall, "converged": ok,
                "error_vs_fe": _error([amp, strain], ref) if (ref and ok) else None,
            }
        rows.append(_row(problem, b, fe, presets, scene_name))
    return {"rows": rows, "fe_plane": "plane-stress", "time_limit_s": time_limit_s, "quick": quick}


def _row(problem: str, field_mT: float, fe: dict, presets: dict, scene: str | None = None) -> dict:
    for p in presets.values():
        p["fe_over_preset_wall"] = fe["wall_s"] / p["wall_s"] if p["wall_s"] > 0 else None
    return {"problem": problem, "scene": scene or "cantilever", "field_mT": field_mT, "fe": fe,
            "presets": presets}


def table(result: dict) -> str:
    """Markdown: per problem, the FE's wall time and each preset's error against it."""
    names = list(PRESETS)
    head = ("| problem | B (mT) | FE wall s (dofs) | FE vs exact | "
            + " | ".join(f"{n}: error vs FE, wall s" for n in names) + " |\n"
            + "| --- " * (4 + len(names)) + "|")
    lines = [head]
    for r in result["rows"]:
        fe = r["fe"]
        fe_txt = f"{fe['wall_s']:.3g} ({fe['mesh']['dofs']})" + ("" if fe["converged"] else ", not converged")
        vs = fe.get("fe_vs_exact")
        cells = []
        for n in names:
            p = r["presets"][n]
            e = p["error_vs_fe"]
            cells.append(f"{'-' if e is None else f'{100 * e:.2f} %'}, {p['wall_s']:.2g}")
        lines.append(f"| {r['problem']} | {r['field_mT']:+g} | {fe_txt} | "
                     f"{'-' if vs is None else f'{100 * vs:.2f} %'} | " + " | ".join(cells) + " |")
    return "\n".join(lines)
