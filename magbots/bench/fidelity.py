"""``magbots bench fidelity``: the reduced model against the FE continuum reference against
the paper (issue 9, SPEC.md section 2), on the same scenes.

Rows: the three four-cell chains swept over fields in -30..+30 mT and the eight-cell chain
at +10, -10 and -150 mT, each in three readings of the set-up:
* ``as-is``: the scene file (gravity, frictionless FE substrate / MuJoCo floor);
* ``free``: no gravity and no substrate (a chain that cannot tell "M" from "W" except by
  its own asymmetry);
* ``turned-over``: the chain resting on its other face: every film side and every cell's
  magnetization reversed (issue 9's reading: eight-cell "+/-/+/-/+/-/+" with the first cell
  magnetized -x).
The FE follows each sweep by continuation from zero field outward (positive and negative
fields separately); a row whose FE solve did not converge carries nulls for the FE.
Paper column: the modes and the eight-cell amplitude ratio and energies of SPEC.md section 2
(the four-cell amplitudes are not given there).
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from typing import Any

from magbots.scene import Scene, load_scene

FOUR_CELL = ("four-cell-sss", "four-cell-sas", "four-cell-asa")
FOUR_CELL_FIELDS_MT = (-30.0, -20.0, -10.0, -5.0, 5.0, 10.0, 20.0, 30.0)
#: --quick: the four-cell chains at +/-10 mT and the eight-cell at -10 mT, as-is only.
QUICK_FOUR_CELL_FIELDS_MT = (-10.0, 10.0)
EIGHT_CELL_FIELDS_MT = (10.0, -10.0, -150.0)
VARIANTS = ("as-is", "free", "turned-over")

#: SPEC.md section 2: the paper's modes and eight-cell figures.
PAPER_MODES = {
    "four-cell-sss": {"+": "M", "-": "W"},
    "four-cell-sas": {"+": "M", "-": "arc"},
    "four-cell-asa": {"+": "two arcs", "-": "W"},
    "eight-cell": {"+": "zigzag", "-": "sinusoid"},
}
PAPER_EIGHT_CELL = {
    10.0: {"total_mJ": 0.35, "note": "zigzag, most energy in the film"},
    -10.0: {"total_mJ": 0.08, "amplitude_over_plus10": 1 / 3, "note": "sinusoid, most energy in the cells"},
    -150.0: {"total_mJ": 9.0, "amplitude_over_plus10": 1.0, "note": "same amplitude as +10 mT"},
}


def variant_scene(scene: Scene, variant: str) -> Scene:
    """The scene in one reading of the set-up (see the module doc)."""
    if variant == "as-is":
        return scene
    if variant == "free":
        return dataclasses.replace(scene, effects=frozenset({"magnetic-torque"}))
    if variant == "turned-over":
        st = scene.structure
        cells = tuple(
            dataclasses.replace(
                c,
                magnetization=None if c.magnetization is None else (-c.magnetization[0], -c.magnetization[1]),
            )
            for c in st.cells
        )
        joints = tuple(dataclasses.replace(j, side=-j.side) for j in st.joints)
        return dataclasses.replace(scene, structure=dataclasses.replace(st, cells=cells, joints=joints))
    raise ValueError(f"variant {variant!r} is invalid; allowed: {', '.join(VARIANTS)}")


def _summary(p: dict) -> dict:
    e = p["strain_energy_mJ"]
    return {
        "amplitude_mm": p["amplitude_mm"],
        "mode": p["mode"],
        "film_mJ": e["film"],
        "cells_mJ": e["cells"],
        "total_mJ": e["total"],
        "converged": p["converged"],
        "wall_s": p["wall_s"],
    }


def _reduced(scene: Scene, fields_mT: tuple[float, ...]) -> dict[float, dict]:
    from magbots.physics import build
    from magbots.reports import static_point
    from magbots.reports_2d import field_vector_T
    from magbots.statics import StaticSolver

    built = build(scene)
    out = {}
    for b in fields_mT:
        solver = StaticSolver(built)
        out[b] = _summary(static_point(built, solver, solver.solve(field_vector_T(built.scene, b))))
    return out


def _fe(scene: Scene, fields_mT: tuple[float, ...]) -> dict[float, dict]:
    from magbots.reference.model import ReferenceModel, reference_point

    model = ReferenceModel(
        scene.structure,
        gravity=scene.has("gravity"),
        substrate=scene.has("substrate"),
        clamped=scene.arena.support == "clamped",
    )
    out: dict[float, dict] = {}
    for sign in (1.0, -1.0):
        start = None
        for b in sorted((f for f in fields_mT if f * sign > 0), key=abs):
            t0 = time.perf_counter()
            sol = model.solve((0.0, b * 1e-3), start=start)
            p = reference_point(model, sol, scene.name, t0)
            out[b] = _summary(p) | {"elements": p["mesh"]["elements"], "dofs": p["mesh"]["dofs"]}
            start = sol if sol.path.converged else None
    return out


def _paper(name: str, b: float) -> dict:
    row: dict[str, Any] = {"mode": PAPER_MODES[name]["+" if b > 0 else "-"]}
    if name == "eight-cell" and b in PAPER_EIGHT_CELL:
        row |= PAPER_EIGHT_CELL[b]
    return row


def run_fidelity(quick: bool = False, progress: Callable[[str], None] | None = None) -> dict:
    """Every row (scene, variant, field): reduced, FE, paper, and the FE-reduced amplitude gap."""
    rows = []
    four = QUICK_FOUR_CELL_FIELDS_MT if quick else FOUR_CELL_FIELDS_MT
    cases = [(n, four) for n in FOUR_CELL] + [("eight-cell", (-10.0,) if quick else EIGHT_CELL_FIELDS_MT)]
    variants = ("as-is",) if quick else VARIANTS
    for name, fields in cases:
        for variant in variants:
            scene = variant_scene(load_scene(name), variant)
            if progress:
                progress(f"{name} {variant}: reduced model")
            red = _reduced(scene, fields)
            if progress:
                progress(f"{name} {variant}: FE")
            fe = _fe(scene, fields)
            for b in fields:
                r, f = red[b], fe[b]
                gap = None
                if f["converged"] and r["amplitude_mm"] and f["amplitude_mm"]:
                    gap = (r["amplitude_mm"] - f["amplitude_mm"]) / f["amplitude_mm"]
                rows.append(
                    {
                        "scene": name,
                        "variant": variant,
                        "field_mT": b,
                        "reduced": r,
                        "fe": f,
                        "paper": _paper(name, b),
                        "reduced_vs_fe_amplitude": gap,
                    }
                )
    _eight_cell_ratios(rows)
    return {"rows": rows, "quick": quick, "fe_plane": "plane-stress"}


def _eight_cell_ratios(rows: list[dict]) -> None:
    """The eight-cell amplitude over its +10 mT amplitude, per variant and model."""
    for variant in VARIANTS:
        sel = {r["field_mT"]: r for r in rows if r["scene"] == "eight-cell" and r["variant"] == variant}
        if 10.0 not in sel:
            continue
        for key in ("reduced", "fe"):
            ref = sel[10.0][key]["amplitude_mm"]
            for r in sel.values():
                a = r[key]["amplitude_mm"]
                r[key]["amplitude_over_plus10"] = a / ref if (a is not None and ref) else None


def _fmt(x: float | None, spec: str = ".3g") -> str:
    return "-" if x is None else format(x, spec)


def table(result: dict) -> str:
    """A markdown table of every row."""
    head = (
        "| scene | reading | B (mT) | reduced: amplitude mm, mode, film/cells mJ | "
        "FE: amplitude mm, mode, film/cells mJ | paper | reduced vs FE amplitude |\n"
        "| --- | --- | --- | --- | --- | --- | --- |"
    )
    lines = [head]
    for r in result["rows"]:
        red, fe, pa = r["reduced"], r["fe"], r["paper"]
        paper = pa["mode"] + (f", {pa['total_mJ']} mJ" if "total_mJ" in pa else "")
        fe_txt = (
            f"{_fmt(fe['amplitude_mm'])}, {fe['mode']}, {_fmt(fe['film_mJ'])}/{_fmt(fe['cells_mJ'])}"
            if fe["converged"]
            else "not converged"
        )
        gap = r["reduced_vs_fe_amplitude"]
        lines.append(
            f"| {r['scene']} | {r['variant']} | {r['field_mT']:+g} | "
            f"{_fmt(red['amplitude_mm'])}, {red['mode']}, {_fmt(red['film_mJ'])}/{_fmt(red['cells_mJ'])} | "
            f"{fe_txt} | {paper} | {'-' if gap is None else f'{100 * gap:+.0f} %'} |"
        )
    return "\n".join(lines)
