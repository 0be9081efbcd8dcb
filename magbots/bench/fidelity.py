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
Both models follow each sweep by continuation from zero field outward (positive and
negative fields separately): the FE from the last converged solution, the reduced model from
the previous equilibrium of one solver (a warm start, as ``magbots sweep``), each with the
fitted (assets/joints-fitted.toml) and the FE-derived joints (assets/joints.toml, the default). A row whose
FE solve did not converge (or ran past its wall-clock budget) carries nulls for the FE.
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
FOUR_CELL_FIELDS_MT = (-30.0, -10.0, 10.0, 30.0)
#: --quick: the four-cell chains at +/-10 mT and the eight-cell at -10 mT, as-is only.
QUICK_FOUR_CELL_FIELDS_MT = (-10.0, 10.0)
EIGHT_CELL_FIELDS_MT = (10.0, -10.0, -150.0)
VARIANTS = ("as-is", "free", "turned-over")
#: The reduced model's two joint models (magbots.physics.joint_model.JOINT_MODELS).
JOINT_MODELS = ("fitted", "fe")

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


def _outward(fields_mT: tuple[float, ...]) -> list[list[float]]:
    """The fields as continuation paths from zero: the positive ones, then the negative ones,
    each ordered by magnitude."""
    return [sorted((f for f in fields_mT if f * sign > 0), key=abs) for sign in (1.0, -1.0)]


def _reduced(scene: Scene, fields_mT: tuple[float, ...], joints: str = "fitted") -> dict[float, dict]:
    from magbots.api import with_joint_model
    from magbots.physics import build
    from magbots.reports_2d import field_vector_T, make_solver, point

    built = build(with_joint_model(scene, joints))
    solver = make_solver(built)
    out = {}
    for path in _outward(fields_mT):
        solver.reset()  # each path starts at rest, then warm-starts
        for b in path:
            out[b] = _summary(point(built, solver, solver.solve(field_vector_T(built.scene, b))))
    return out


def _fe(scene: Scene, fields_mT: tuple[float, ...], time_limit_s: float | None = None) -> dict[float, dict]:
    """FE rows by continuation from zero outward, each field from the last converged
    solution of its path (so a field that fails does not send the next back to zero)."""
    from magbots.reference.model import ReferenceModel, reference_point

    model = ReferenceModel.from_scene(scene)
    out: dict[float, dict] = {}
    for path in _outward(fields_mT):
        start = None
        for b in path:
            t0 = time.perf_counter()
            sol = model.solve((0.0, b * 1e-3), start=start, time_limit_s=time_limit_s)
            p = reference_point(model, sol, scene.name, t0)
            out[b] = _summary(p) | {
                "elements": p["mesh"]["elements"],
                "dofs": p["mesh"]["dofs"],
                "from_mT": 0.0 if start is None else start.field_T[1] * 1e3,
                "warnings": p["warnings"],
                "joint_turning_deg": p.get("joint_turning_deg"),
                "stable": p["stable"],
                "cell_overlap_mm": p["cell_overlap_mm"],
                "film_overlap_mm": p["film_overlap_mm"],
                "snap_throughs": p["snap_throughs"],
            }
            if sol.path.converged:
                start = sol
    return out


def _paper(name: str, b: float) -> dict:
    row: dict[str, Any] = {"mode": PAPER_MODES[name]["+" if b > 0 else "-"]}
    if name == "eight-cell" and b in PAPER_EIGHT_CELL:
        row |= PAPER_EIGHT_CELL[b]
    return row


def _gap(reduced: dict, fe: dict) -> float | None:
    """(reduced - FE) / FE in amplitude, where both converged."""
    if fe["converged"] and reduced["converged"] and reduced["amplitude_mm"] and fe["amplitude_mm"]:
        return (reduced["amplitude_mm"] - fe["amplitude_mm"]) / fe["amplitude_mm"]
    return None


def run_fidelity(
    quick: bool = False,
    progress: Callable[[str], None] | None = None,
    scenes: tuple[str, ...] | None = None,
    variants: tuple[str, ...] | None = None,
    fe_time_limit_s: float | None = None,
    on_row: Callable[[dict], None] | None = None,
) -> dict:
    """Every row (scene, variant, field): reduced (fitted and FE joints), FE, paper, and the
    reduced-FE amplitude gaps. ``scenes`` / ``variants`` select a part of the grid;
    ``fe_time_limit_s`` bounds each FE solve's wall time (a row past it is not converged);
    ``on_row`` sees each row as it is made (e.g. to save a long run as it goes)."""
    rows = []
    four = QUICK_FOUR_CELL_FIELDS_MT if quick else FOUR_CELL_FIELDS_MT
    cases = [(n, four) for n in FOUR_CELL] + [("eight-cell", (-10.0,) if quick else EIGHT_CELL_FIELDS_MT)]
    if scenes is not None:
        unknown = sorted(set(scenes) - {n for n, _ in cases})
        if unknown:
            raise ValueError(f"scenes {unknown} are invalid; allowed: {', '.join(n for n, _ in cases)}")
        cases = [(n, f) for n, f in cases if n in scenes]
    variants = variants or (("as-is",) if quick else VARIANTS)
    for name, fields in cases:
        for variant in variants:
            scene = variant_scene(load_scene(name), variant)
            if progress:
                progress(f"{name} {variant}: reduced model")
            red = {j: _reduced(scene, fields, j) for j in JOINT_MODELS}
            if progress:
                progress(f"{name} {variant}: FE")
            fe = _fe(scene, fields, fe_time_limit_s)
            for b in fields:
                r, rf, f = red["fitted"][b], red["fe"][b], fe[b]
                row = {
                    "scene": name,
                    "variant": variant,
                    "field_mT": b,
                    "reduced": r,
                    "reduced_fe_joints": rf,
                    "fe": f,
                    "paper": _paper(name, b),
                    "reduced_vs_fe_amplitude": _gap(r, f),
                    "reduced_fe_joints_vs_fe_amplitude": _gap(rf, f),
                }
                rows.append(row)
                if on_row:
                    on_row(row)
    _eight_cell_ratios(rows)
    return {"rows": rows, "quick": quick, "fe_plane": "plane-stress"}


def _eight_cell_ratios(rows: list[dict]) -> None:
    """The eight-cell amplitude over its +10 mT amplitude, per variant and model."""
    for variant in VARIANTS:
        sel = {r["field_mT"]: r for r in rows if r["scene"] == "eight-cell" and r["variant"] == variant}
        if 10.0 not in sel:
            continue
        for key in ("reduced", "reduced_fe_joints", "fe"):
            ref = sel[10.0][key]["amplitude_mm"]
            for r in sel.values():
                a = r[key]["amplitude_mm"]
                r[key]["amplitude_over_plus10"] = a / ref if (a is not None and ref) else None


def _fmt(x: float | None, spec: str = ".3g") -> str:
    return "-" if x is None else format(x, spec)


def _cell(m: dict) -> str:
    if not m["converged"]:
        budget = any("wall-clock limit" in w for w in m.get("warnings", []))
        return f"not finished in {m['wall_s']:.0f} s (budget)" if budget else "not converged"
    return f"{_fmt(m['amplitude_mm'], '.4g')}, {m['mode']}, {_fmt(m['film_mJ'])}/{_fmt(m['cells_mJ'])}"


def _fe_cell(m: dict) -> str:
    """The FE cell: as :func:`_cell`, then its snap-throughs and wall time in brackets."""
    text = _cell(m)
    if not m["converged"]:
        return text
    snaps = [f"snap at {s['field_mT']:+.3g} mT, {s['energy_released_mJ']:.3g} mJ released"
             for s in m.get("snap_throughs", [])]
    wall = f"{m['wall_s']:.0f} s"
    return f"{text} ({'; '.join([*snaps, wall])})"


def _pct(x: float | None) -> str:
    return "-" if x is None else f"{100 * x:+.0f} %"


def table(result: dict) -> str:
    """A markdown table of every row."""
    head = (
        "| scene | reading | B (mT) | reduced, fitted joints: amplitude mm, mode, film/cells mJ | "
        "reduced, FE joints | FE | paper | reduced vs FE amplitude (fitted / FE joints) |\n"
        "| --- | --- | --- | --- | --- | --- | --- | --- |"
    )
    lines = [head]
    for r in result["rows"]:
        pa = r["paper"]
        paper = pa["mode"] + (f", {pa['total_mJ']} mJ" if "total_mJ" in pa else "")
        lines.append(
            f"| {r['scene']} | {r['variant']} | {r['field_mT']:+g} | {_cell(r['reduced'])} | "
            f"{_cell(r['reduced_fe_joints'])} | {_fe_cell(r['fe'])} | {paper} | "
            f"{_pct(r['reduced_vs_fe_amplitude'])} / {_pct(r['reduced_fe_joints_vs_fe_amplitude'])} |"
        )
    return "\n".join(lines)


def plot(result: dict, path) -> None:
    """Amplitude against field, one panel per scene: the reduced model with the fitted and
    the FE joints (lines, as-is reading), the FE (filled: converged; the other readings as
    open markers); atomic (``magbots bench fidelity --plot F.png``)."""
    from magbots.bench import figure

    rows = result["rows"]
    scenes = list(dict.fromkeys(r["scene"] for r in rows))
    styles = {"as-is": "o", "turned-over": "s", "free": "^"}
    with figure(path, len(scenes), size=(4.2, 3.6), n_cols=min(4, len(scenes))) as axes:
        for ax, name in zip(axes, scenes, strict=True):
            mine = [r for r in rows if r["scene"] == name]
            for variant, marker in styles.items():
                sel = sorted((r for r in mine if r["variant"] == variant), key=lambda r: r["field_mT"])
                if not sel:
                    continue
                for key, color, label in (("reduced", "C0", "reduced, fitted"),
                                          ("reduced_fe_joints", "C2", "reduced, FE joints")):
                    pts = [(r["field_mT"], r[key]["amplitude_mm"]) for r in sel if r[key]["converged"]]
                    if pts:
                        ax.plot(*zip(*pts, strict=True), marker, ls="-" if variant == "as-is" else ":",
                                color=color, ms=4, mfc="none", label=f"{label} ({variant})")
                fe = [(r["field_mT"], r["fe"]["amplitude_mm"]) for r in sel if r["fe"]["converged"]]
                if fe:
                    ax.plot(*zip(*fe, strict=True), marker, ls="none", color="C3", ms=7,
                            label=f"FE ({variant})")
            ax.set_title(name, fontsize=10)
            ax.set_xlabel("B (mT)")
            ax.set_ylabel("amplitude (mm)")
            ax.grid(True, alpha=0.3)
        axes[0].legend(fontsize=6)
