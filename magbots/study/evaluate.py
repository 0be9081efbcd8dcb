"""One design of a study: its scene, its run, its row of the results table.

:func:`evaluate` is a plain top-level function of picklable arguments, so a process pool
and Ray run it as they are; it never raises: a failed design comes back with status
"error" and its one-line error, a rollout that stopped on an instability with "unstable".
"""

from __future__ import annotations

import copy
import time
import traceback
from typing import Any

from magbots.errors import MagbotsError
from magbots.scene import Scene, scene_from_dict
from magbots.study.objectives import DEFAULT_ARGUMENTS, metrics_of
from magbots.study.spec import SCENE_TABLES, StudySpec


def split(params: dict[str, Any]) -> tuple[dict[str, Any], dict[str, Any]]:
    """(scene keys, evaluation arguments) of a design's values."""
    scene_keys = {k: v for k, v in params.items() if "." in k and k.split(".", 1)[0] in SCENE_TABLES}
    return scene_keys, {k: v for k, v in params.items() if k not in scene_keys}


def scene_for(spec: StudySpec, params: dict[str, Any]) -> Scene:
    """The study's scene with a design's scene keys applied, validated as a scene file."""
    raw = copy.deepcopy(spec.scene_raw)
    scene_keys, _ = split({**spec.fixed, **params})
    for dotted, value in scene_keys.items():
        table = raw
        *parents, leaf = dotted.split(".")
        for key in parents:
            table = table.setdefault(key, {})
            if not isinstance(table, dict):
                from magbots.errors import SceneError

                raise SceneError(f"{dotted}: {key} is not a table of the scene")
        table[leaf] = value
    return scene_from_dict(raw, file=f"{spec.name} design", default_name=spec.scene_raw.get("name", "scene"))


def arguments_for(spec: StudySpec, params: dict[str, Any]) -> dict[str, Any]:
    _, arguments = split({**spec.fixed, **params})
    return {**DEFAULT_ARGUMENTS[spec.kind], **arguments}


def run_design(spec: StudySpec, params: dict[str, Any]) -> tuple[dict[str, Any], bool]:
    """Run one design; returns (the runs the metrics read, completed)."""
    from magbots import api

    scene = scene_for(spec, params)
    args = arguments_for(spec, params)
    if spec.kind == "static":
        needs_reversed = any(metrics_of("static")[m].reversed for m in spec.metrics_needed())
        b = args.pop("field_mT")
        runs = {"point": api.static(scene, b, spec.preset, **args).to_dict()}
        if needs_reversed:
            runs["reversed"] = api.static(scene, -b, spec.preset, **args).to_dict()
        completed = all(r["converged"] for r in runs.values())
        return runs, completed
    if spec.kind == "crawl":
        peak = args.pop("peak_mT")
        r = api.crawl(scene, peak_mT=peak, preset=spec.preset, **args).to_dict()
        return {"crawl": r}, bool(r["completed"])
    r = api.swim(scene, preset=spec.preset, **args).to_dict()
    return {"swim": r}, bool(r["completed"])


def evaluate(spec: StudySpec, design_id: int, params: dict[str, Any]) -> dict[str, Any]:
    """One row of the results table: id, the parameters, the metrics, feasible, status,
    error, wall_s, warnings (a count). Never raises."""
    t0 = time.perf_counter()
    row: dict[str, Any] = {"id": design_id, **params}
    metrics = spec.metrics_needed()
    row.update({m: None for m in metrics})
    violated = [c.text for c in spec.design_constraints() if not c.holds({**spec.fixed, **params}[c.name])]
    if violated:
        row.update(
            feasible=False,
            status="skipped",
            error="constraint violated: " + "; ".join(violated),
            warnings=0,
            wall_s=0.0,
        )
        return row
    try:
        runs, completed = run_design(spec, params)
        table = metrics_of(spec.kind)
        for m in metrics:
            value = table[m].fn(runs)
            row[m] = None if value is None else float(value)
        warnings = sum(len(r.get("warnings", [])) for r in runs.values())
        status, error = ("ok", "") if completed else ("unstable", _first_warning(runs))
    except (MagbotsError, ValueError, ZeroDivisionError, KeyError, TypeError) as e:
        status, error, warnings = "error", f"{type(e).__name__}: {e}".splitlines()[0], 0
    except Exception as e:  # a design must never take the study down; say what it was
        where = traceback.extract_tb(e.__traceback__)[-1]
        status, error, warnings = "error", f"{type(e).__name__}: {e} (at {where.filename}:{where.lineno})", 0
    values = {c.name: row.get(c.name) for c in spec.metric_constraints()}
    feasible = status == "ok" and all(c.holds(values[c.name]) for c in spec.metric_constraints())
    feasible = feasible and all(row[m] is not None for m in spec.objectives)
    row.update(
        feasible=feasible,
        status=status,
        error=error.replace("\n", " "),
        warnings=warnings,
        wall_s=time.perf_counter() - t0,
    )
    return row


def _first_warning(runs: dict[str, Any]) -> str:
    for r in runs.values():
        if r.get("warnings"):
            return "not completed: " + r["warnings"][0]
    return "not completed (not converged)"
