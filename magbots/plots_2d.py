"""Figures of 2D structures: a sweep's area ratio and energies against the field, with the
shapes at a few fields (``magbots sweep --plot`` on a ring or lattice scene)."""

from __future__ import annotations

import numpy as np

from magbots.io import atomic_path

SNAPSHOTS = 5


def write_sweep_plot(path: str, points: list[dict], title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    has_k = any(p.get("effective_stiffness_kPa") is not None for p in points)
    ncols = 3 if has_k else 2
    fig = plt.figure(figsize=(4.2 * ncols, 7.2))
    grid = fig.add_gridspec(2, max(ncols, SNAPSHOTS))
    span = max(ncols, SNAPSHOTS) // ncols
    axes = [fig.add_subplot(grid[0, i * span : (i + 1) * span]) for i in range(ncols)]
    for direction, style in (("up", "o-"), ("down", "s--")):
        sel = [
            p
            for i, p in enumerate(points)
            if p.get("direction", "up") in (direction, "start") or (direction == "up" and i == 0)
        ]
        if direction == "down" and not any(p.get("direction") == "down" for p in points):
            continue
        if direction == "down":  # the way back starts at the turning point
            turn = next(i for i, p in enumerate(points) if p.get("direction") == "down") - 1
            sel = points[turn:]
        elif any(p.get("direction") == "down" for p in points):
            sel = points[: next(i for i, p in enumerate(points) if p.get("direction") == "down")]
        b = [p["field_mT"] for p in sel]
        axes[0].plot(b, [p["area_ratio"] for p in sel], style, ms=3, label=direction)
        axes[1].plot(
            b, [p["strain_energy_mJ"]["total"] for p in sel], style, ms=3, label=f"total ({direction})"
        )
        if has_k:
            k = [np.nan if p.get("effective_stiffness_kPa") is None else p["effective_stiffness_kPa"]
                 for p in sel]
            if np.any(np.isfinite(k)):
                axes[2].plot(b, k, style, ms=3, label=direction)
    snapped = [p for p in points if p.get("snapped")]
    if snapped:
        axes[0].plot(
            [p["field_mT"] for p in snapped], [p["area_ratio"] for p in snapped], "r*", ms=10, label="snapped"
        )
    axes[0].set(xlabel="field (mT)", ylabel="area ratio (deformed / initial)", title=title)
    axes[1].set(xlabel="field (mT)", ylabel="strain energy (mJ)")
    if has_k:
        axes[2].set(xlabel="field (mT)", ylabel="effective stiffness (kPa)")
    for ax in axes:
        ax.legend(fontsize=7)
        ax.grid(alpha=0.3)
    picks = np.unique(np.linspace(0, len(points) - 1, SNAPSHOTS).round().astype(int))
    for k, idx in enumerate(picks):
        ax = fig.add_subplot(grid[1, k])
        p = points[idx]
        shape = np.asarray(p["shape_mm"])
        if shape.size:
            closed = np.vstack([shape, shape[:1]])
            ax.plot(closed[:, 0], closed[:, 1], "-", color="C3", lw=1.2)
        ax.set_aspect("equal")
        ax.set_title(f"{p['field_mT']:+.0f} mT: {p['mode']}\narea {p['area_ratio']:.2f}", fontsize=8)
        ax.tick_params(labelsize=6)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)
