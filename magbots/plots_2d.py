"""Figures of 2D structures: a sweep's area ratio and energies against the field, with the
shapes at a few fields (``magbots sweep --plot`` on a ring or lattice scene)."""

from __future__ import annotations

import numpy as np

from magbots.io import atomic_path

SNAPSHOTS = 5
#: the stiffness panel is drawn on a log scale where its readings span more than this ratio
#: (a lattice's flat 0 mT reading is 100-1000x its folded ones)
LOG_STIFFNESS_SPAN = 30.0


def write_sweep_plot(path: str, points: list[dict], title: str, rings: int = 1) -> None:
    """The figure at ``path``; ``rings``: the structure's ring count (a lattice's
    snapshots show its first ring, the points' ``shape_mm``, and say so)."""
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
    fig.suptitle(title)
    axes[0].set(xlabel="field (mT)", ylabel="area ratio (deformed / initial)")
    axes[1].set(xlabel="field (mT)", ylabel="strain energy (mJ)")
    if has_k:
        axes[2].set(xlabel="field (mT)", ylabel="effective stiffness (kPa)")
        k = np.array([p["effective_stiffness_kPa"] for p in points
                      if p.get("effective_stiffness_kPa") is not None], dtype=float)
        k = k[np.isfinite(k) & (k > 0.0)]
        if len(k) and k.max() > LOG_STIFFNESS_SPAN * k.min():
            axes[2].set_yscale("log")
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
        which = f" (ring 1 of {rings})" if rings > 1 else ""
        ax.set_title(f"{p['field_mT']:+.0f} mT: {p['mode']}{which}\narea {p['area_ratio']:.2f}",
                     fontsize=8)
        ax.tick_params(labelsize=6)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)
