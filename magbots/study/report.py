"""What a study shows: the best designs, the Pareto front of two or more objectives, a plot
of the objectives, a text table, and pictures of the best designs."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from magbots.io import atomic_path


def _signed(row: dict[str, Any], objectives: dict[str, str]) -> list[float]:
    """Objective values turned to "larger is better"."""
    return [float(row[m]) * (1.0 if d == "maximize" else -1.0) for m, d in objectives.items()]


def feasible_rows(rows: list[dict[str, Any]], objectives: dict[str, str]) -> list[dict[str, Any]]:
    return [
        r
        for r in rows
        if r.get("feasible")
        and all(isinstance(r.get(m), int | float) and math.isfinite(float(r[m])) for m in objectives)
    ]


def pareto_front(rows: list[dict[str, Any]], objectives: dict[str, str]) -> list[dict[str, Any]]:
    """The feasible rows no other feasible row dominates (at least as good in every
    objective, better in one), ordered by the first objective, best first."""
    ok = feasible_rows(rows, objectives)
    values = [_signed(r, objectives) for r in ok]
    front = []
    for i, vi in enumerate(values):
        dominated = any(
            all(a >= b for a, b in zip(vj, vi, strict=True))
            and any(a > b for a, b in zip(vj, vi, strict=True))
            for j, vj in enumerate(values)
            if j != i
        )
        if not dominated:
            front.append(ok[i])
    return sorted(front, key=lambda r: _signed(r, objectives)[0], reverse=True)


def best(rows: list[dict[str, Any]], objectives: dict[str, str], n: int = 3) -> list[dict[str, Any]]:
    """One objective: the ``n`` best feasible rows; several: the Pareto front (at most ``n``
    rows, spread along it)."""
    if len(objectives) == 1:
        return sorted(feasible_rows(rows, objectives), key=lambda r: _signed(r, objectives)[0], reverse=True)[
            :n
        ]
    front = pareto_front(rows, objectives)
    if len(front) <= n:
        return front
    picks = np.unique(np.linspace(0, len(front) - 1, n).round().astype(int))
    return [front[i] for i in picks]


def text_table(rows: list[dict[str, Any]], columns: list[str], limit: int = 10) -> str:
    shown = rows[:limit]

    def cell(v: Any) -> str:
        if isinstance(v, float):
            return f"{v:.4g}"
        return "" if v is None else str(v)

    table = [columns, *[[cell(r.get(c)) for c in columns] for r in shown]]
    widths = [max(len(row[i]) for row in table) for i in range(len(columns))]
    lines = ["  ".join(v.ljust(w) for v, w in zip(row, widths, strict=True)) for row in table]
    lines.insert(1, "  ".join("-" * w for w in widths))
    return "\n".join(lines)


def plot_objectives(
    path: str | Path,
    rows: list[dict[str, Any]],
    objectives: dict[str, str],
    parameters: list[str],
    title: str,
) -> Path:
    """Two or more objectives: the first two against each other, feasible designs, the
    Pareto front joined and marked. One objective: its value per design, against the
    first numeric parameter if there is one."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ok = feasible_rows(rows, objectives)
    names = list(objectives)
    fig, ax = plt.subplots(figsize=(6.4, 4.8))
    if len(names) >= 2:
        x, y = names[0], names[1]
        ax.scatter([r[x] for r in ok], [r[y] for r in ok], s=18, color="0.6", label="feasible designs")
        front = sorted(pareto_front(rows, {x: objectives[x], y: objectives[y]}), key=lambda r: r[x])
        ax.plot([r[x] for r in front], [r[y] for r in front], "o-", color="C3", label="Pareto front")
        for r in front:
            ax.annotate(f"#{r['id']}", (r[x], r[y]), textcoords="offset points", xytext=(4, 4), fontsize=8)
        ax.set(xlabel=f"{x} ({objectives[x]})", ylabel=f"{y} ({objectives[y]})")
        ax.legend(fontsize="small")
    else:
        (m,) = names
        numeric = [
            p
            for p in parameters
            if all(isinstance(r.get(p), int | float) and not isinstance(r.get(p), bool) for r in ok)
        ]
        key = numeric[0] if numeric else "id"
        others = [p for p in parameters if p != key]
        groups: dict[str, list[dict[str, Any]]] = {}
        for r in ok:
            groups.setdefault(", ".join(f"{p}={r.get(p)}" for p in others), []).append(r)
        for label, rs in groups.items():
            rs = sorted(rs, key=lambda r: r[key])
            ax.plot([r[key] for r in rs], [r[m] for r in rs], "o-", label=label or None)
        ax.set(xlabel=key, ylabel=f"{m} ({objectives[m]})")
        if len(groups) > 1:
            ax.legend(fontsize="x-small")
    ax.set_title(title)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)
    return Path(path)


def render_design(
    path: str | Path, spec: Any, row: dict[str, Any], width: int = 480, height: int = 320
) -> Path:
    """A picture of one design: its equilibrium at the study's field (static), at the
    storage peak (crawl: the shape that stores the step's energy), or at rest (swim)."""
    import mujoco

    from magbots.physics import build
    from magbots.profiles import CRAWLERS, CrawlerDirection
    from magbots.render import SceneRenderer
    from magbots.statics import StaticSolver
    from magbots.study.evaluate import arguments_for, scene_for

    params = {p: row[p] for p in spec.parameter_names}
    scene = scene_for(spec, params)
    args = arguments_for(spec, params)
    built = build(scene, spec.preset)
    field_mT = 0.0
    if spec.kind == "static":
        field_mT = float(args["field_mT"])
    elif spec.kind == "crawl":
        sign = CRAWLERS.get(scene.name, CrawlerDirection(storage_sign=+1, forward_x=+1)).storage_sign
        field_mT = float(args["peak_mT"]) * sign * (-1 if args.get("reverse") else 1)
    field = np.array([0.0, 0.0, field_mT * 1e-3])
    if spec.kind == "swim":
        model, data = built.model, mujoco.MjData(built.model)
        mujoco.mj_forward(model, data)
    else:
        solver = StaticSolver(built)
        solver.solve(field)
        model, data = solver.model, solver.data
    label = f"#{row['id']}  " + "  ".join(f"{p}={row[p]}" for p in spec.parameter_names)
    with SceneRenderer(model, width=width, height=height) as renderer:
        image = renderer.render(data, field_T=field, text=label)
    with atomic_path(path) as tmp:
        from PIL import Image

        Image.fromarray(image).save(tmp, format="PNG")
    return Path(path)
