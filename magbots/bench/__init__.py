"""Benchmarks: what accuracy costs in time (``accuracy``), raw speed (``speed``), the cost of
each effect (``effects``) and a PyElastica peer on the cantilever (``elastica_peer``).

Benchmarks print tables and write plots; they never assert on wall time (the tests do not
time anything). Ratios are always measured side by side in one run.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any


def best_wall_s(fn: Callable[[], object], repeats: int = 3) -> float:
    """The smallest wall time of ``repeats`` calls (the least disturbed by other jobs)."""
    best = float("inf")
    for _ in range(max(1, repeats)):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def format_table(rows: list[dict], columns: list[tuple[str, str, str]]) -> str:
    """A plain-text table; ``columns`` are (key, header, format spec)."""

    def cell(row: dict, key: str, spec: str) -> str:
        v = row.get(key)
        if v is None:
            return "-"
        try:
            return format(v, spec)
        except (TypeError, ValueError):
            return str(v)

    body = [[cell(r, k, f) for k, _, f in columns] for r in rows]
    heads = [h for _, h, _ in columns]
    widths = [max(len(h), *(len(b[i]) for b in body)) if body else len(h) for i, h in enumerate(heads)]
    lines = ["  ".join(h.ljust(w) for h, w in zip(heads, widths, strict=True))]
    lines.append("  ".join("-" * w for w in widths))
    lines.extend("  ".join(c.ljust(w) for c, w in zip(b, widths, strict=True)) for b in body)
    return "\n".join(lines)


@contextmanager
def figure(
    path: Any, n_panels: int = 1, size: tuple[float, float] = (5.0, 4.0), n_cols: int | None = None
) -> Iterator[list[Any]]:
    """A headless matplotlib figure of ``n_panels`` panels of ``size`` inches, ``n_cols`` to a
    row (default: all in one row), written to ``path`` (PNG) atomically when the block ends
    without an error; yields the panels' axes."""
    import math

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from magbots.io import atomic_path

    cols = n_cols or n_panels
    rows = math.ceil(n_panels / cols)
    fig, grid = plt.subplots(rows, cols, figsize=(size[0] * cols, size[1] * rows), squeeze=False)
    axes = list(grid.ravel())
    for extra in axes[n_panels:]:
        extra.set_visible(False)
    try:
        yield axes[:n_panels]
        fig.tight_layout()
        with atomic_path(path, suffix=".png") as tmp:
            fig.savefig(tmp, dpi=110, format="png")
    finally:
        plt.close(fig)
