"""Which A-joint fold stiffness the paper's crawlers call for (issue 9, item 5):
``magbots bench locomotion [--json] [--plot F.png] [--quick]``.

The two joint models differ, for the crawlers (A joints only, "cell-bending" block law in
both), in one number: the A fold stiffness, 1.0e-5 N m/rad derived from the FE ("fe") against
1.13e-4 fitted to the paper's eight-cell energy ("fitted"). This benchmark runs the paper's
crawler cycle (:class:`~magbots.profiles.CrawlerCycle`, 1 Hz) on the scene's own preset with
that one number swept (every A joint's ``fold_stiffness_Nm_per_rad`` overridden; nothing else
changes), and, at the FE value, sweeps what a re-fit could move instead: the substrate
friction, the loss time (``damping_time_s``) and the peak field.

Per run it reports the strain of every cycle and, from cycle 2 on (the first starts flat),
their mean and standard deviation. A run *reproduces the paper's crawl* (SPEC 2.3: 10 % per
cycle at 28 mT) when that mean lies in ``PAPER_BAND`` and the gait is periodic: standard
deviation at most ``PERIODIC_SD`` (the fitted crawler repeats to 0.01 %). Both are stated
thresholds of this benchmark, not of the paper.

Rollouts at the presets' timesteps repeat exactly, so the table is deterministic for a
given MuJoCo version; near chaotic gaits a small change of any input moves single cycles.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import numpy as np

from magbots.bench import format_table
from magbots.locomotion import DEFAULT_DAMPING_TIME_S, crawl
from magbots.physics.joint_model import joint_defaults
from magbots.scene import Scene, load_scene

#: The strain per cycle (%) counted as the paper's crawl (SPEC 2.3: 10 % at 28 mT), +/- 2 %.
PAPER_BAND = (8.0, 12.0)
#: The largest cycle-to-cycle standard deviation (strain %, cycles 2 on) counted as periodic.
PERIODIC_SD = 0.5
#: The A fold stiffnesses swept (N m/rad) around the FE value and the fitted one (both added
#: from their files).
FOLD_GRID = (2.0e-5, 4.0e-5, 7.0e-5, 8.0e-5, 9.0e-5, 1.0e-4, 1.5e-4, 2.0e-4, 3.0e-4, 4.0e-4)
#: At the FE fold stiffness: the substrate friction x loss time grid, and the peak fields.
FRICTION_GRID = (0.5, 0.7, 1.0, 1.5, 2.0)
LOSS_TIME_GRID_S = (6e-4, 1.5e-3, 3e-3, 1.2e-2)
PEAK_GRID_MT = (8.0, 10.0, 12.0, 15.0, 20.0, 28.0, 40.0)
#: The robots: scene, peak field (mT), the storage signs run (+1 the scene's own, -1 reversed).
ROBOTS = (("crawler", 28.0, (False,)), ("dual-crawler", 30.0, (False, True)))


def with_fold_stiffness(scene: Scene, fold_Nm_per_rad: float) -> Scene:
    """The scene with every A joint's fold stiffness set to ``fold_Nm_per_rad``."""
    joints = tuple(
        dataclasses.replace(j, fold_stiffness_Nm_per_rad=fold_Nm_per_rad) if j.kind == "A" else j
        for j in scene.structure.joints
    )
    return dataclasses.replace(scene, structure=dataclasses.replace(scene.structure, joints=joints))


def with_friction(scene: Scene, mu: float) -> Scene:
    """The scene with its substrate's Coulomb coefficient set to ``mu``."""
    return dataclasses.replace(scene, arena=dataclasses.replace(scene.arena, substrate_friction=mu))


def fold_stiffness(model: str) -> float:
    """A joint model's A fold stiffness (N m/rad): "fe" (assets/joints.toml) or "fitted"."""
    return float(joint_defaults(model)["asymmetric"]["fold_stiffness_Nm_per_rad"])


def gait(scene: Scene, peak_mT: float, cycles: int, reverse: bool = False,
         damping_time_s: float = DEFAULT_DAMPING_TIME_S) -> dict:
    """One crawl: every cycle's strain (%), and from cycle 2 on their mean, sd and verdicts."""
    r = crawl(scene, peak_mT=peak_mT, cycles=cycles, reverse=reverse, damping_time_s=damping_time_s)
    each = [100.0 * s for s in r["strain_each_cycle"]]
    later = np.array(each[1:]) if len(each) > 1 else np.array(each)
    mean, sd = float(later.mean()), float(later.std())
    return {
        "scene": scene.name, "peak_mT": float(peak_mT), "reverse": bool(reverse),
        "strain_each_cycle_pct": each, "mean_pct": mean, "sd_pct": sd,
        "periodic": sd <= PERIODIC_SD, "completed": bool(r["completed"]), "warnings": r["warnings"],
        # the paper's 10 % is the crawler's (SPEC 2.3); the dual crawler has no number (SPEC 2.4)
        "paper_crawl": (bool(sd <= PERIODIC_SD and PAPER_BAND[0] <= mean <= PAPER_BAND[1])
                        if scene.name == "crawler" and not reverse else None),
    }


def paper_interval(rows: list[dict]) -> list[float] | None:
    """The smallest and largest fold stiffness of the grid at which the forward crawler
    reproduces the paper's crawl (None if none does)."""
    hits = [r["fold_Nm_per_rad"] for r in rows
            if r["paper_crawl"]]
    return [min(hits), max(hits)] if hits else None


def run_locomotion(quick: bool = False, progress: Callable[[str], None] = lambda _m: None) -> dict:
    """The three sweeps (module docstring). ``quick``: 3 cycles and a few grid points."""
    cycles = 3 if quick else 10
    fe, fitted = fold_stiffness("fe"), fold_stiffness("fitted")
    folds = (fe, fitted) if quick else tuple(sorted({fe, fitted, *FOLD_GRID}))
    fold_rows = []
    for name, peak, signs in ROBOTS:
        base = load_scene(name)
        for k in folds:
            for reverse in signs:
                progress(f"{name} fold {k:.3g} N m/rad{' reversed' if reverse else ''}")
                row = gait(with_fold_stiffness(base, k), peak, cycles, reverse)
                fold_rows.append({"fold_Nm_per_rad": k, **row})
    crawler = with_fold_stiffness(load_scene("crawler"), fe)
    refit_rows = []
    for mu in (1.0,) if quick else FRICTION_GRID:
        for tau in (DEFAULT_DAMPING_TIME_S,) if quick else LOSS_TIME_GRID_S:
            progress(f"crawler, FE fold: friction {mu:g}, loss time {tau:g} s")
            row = gait(with_friction(crawler, mu), 28.0, cycles, damping_time_s=tau)
            refit_rows.append({"friction": mu, "damping_time_s": tau, **row})
    peak_rows = []
    for peak in (28.0,) if quick else PEAK_GRID_MT:
        progress(f"crawler, FE fold: peak {peak:g} mT")
        peak_rows.append(gait(crawler, peak, cycles))
    refits = [r for r in refit_rows + peak_rows if r["paper_crawl"]]
    return {
        "cycles": cycles,
        "paper_band_pct": list(PAPER_BAND),
        "periodic_sd_pct": PERIODIC_SD,
        "fe_fold_Nm_per_rad": fe,
        "fitted_fold_Nm_per_rad": fitted,
        "fold_rows": fold_rows,
        "refit_rows": refit_rows,
        "peak_rows": peak_rows,
        "paper_fold_interval_Nm_per_rad": paper_interval(fold_rows),
        "fe_refit_reproduces_paper": bool(refits),
    }


def table(result: dict) -> str:
    cols = [("scene", "scene", ""), ("fold_Nm_per_rad", "A fold (N m/rad)", ".3g"),
            ("reverse", "reversed", ""), ("mean_pct", "strain/cycle (%)", "+.2f"),
            ("sd_pct", "sd (%)", ".2f"), ("paper_crawl", "paper's crawl", "")]
    parts = [f"Strain per cycle, cycles 2-{result['cycles']} (paper: 10 % at 28 mT; counted in "
             f"{result['paper_band_pct']} % with sd <= {result['periodic_sd_pct']} %)",
             format_table(result["fold_rows"], cols)]
    parts.append("\nCrawler with the FE fold stiffness at 28 mT, friction x loss time:")
    parts.append(format_table(result["refit_rows"], [
        ("friction", "friction", "g"), ("damping_time_s", "loss time (s)", "g"),
        ("mean_pct", "strain/cycle (%)", "+.2f"), ("sd_pct", "sd (%)", ".2f"),
        ("paper_crawl", "paper's crawl", "")]))
    parts.append("\nCrawler with the FE fold stiffness, peak field:")
    parts.append(format_table(result["peak_rows"], [
        ("peak_mT", "peak (mT)", "g"), ("mean_pct", "strain/cycle (%)", "+.2f"),
        ("sd_pct", "sd (%)", ".2f"), ("paper_crawl", "paper's crawl", "")]))
    iv = result["paper_fold_interval_Nm_per_rad"]
    parts.append("\nFold stiffnesses of the grid that give the paper's crawl: "
                 + ("none" if iv is None else f"{iv[0]:.3g} to {iv[1]:.3g} N m/rad")
                 + f"; FE value {result['fe_fold_Nm_per_rad']:.3g}; re-fit at the FE value reproduces it: "
                 + ("yes" if result["fe_refit_reproduces_paper"] else "no"))
    return "\n".join(parts)


def plot(result: dict, path) -> None:
    """Strain per cycle (mean, sd bars) against the A fold stiffness, per robot; atomic."""
    from magbots.bench import figure

    with figure(path, n_panels=1, size=(8.0, 4.4)) as (ax,):
        series: dict[tuple[str, bool], list[dict]] = {}
        for r in result["fold_rows"]:
            series.setdefault((r["scene"], r["reverse"]), []).append(r)
        for (name, rev), rows in series.items():
            k = [r["fold_Nm_per_rad"] for r in rows]
            ax.errorbar(k, [r["mean_pct"] for r in rows], yerr=[r["sd_pct"] for r in rows],
                        marker="o", ms=3, capsize=2, label=f"{name}{' reversed' if rev else ''}")
        ax.axhspan(*result["paper_band_pct"], color="0.85", label="paper's crawler, 10 % (band)")
        ax.axhline(0.0, lw=0.6, color="0.3")
        fe = result["fe_fold_Nm_per_rad"]
        ax.axvline(fe, ls="--", color="C3", lw=0.8, label=f"FE-derived {fe:.2e}")
        fitted = result["fitted_fold_Nm_per_rad"]
        ax.axvline(fitted, ls=":", color="C2", lw=0.8, label=f"fitted {fitted:.2e}")
        ax.set_xscale("log")
        ax.set_xlabel("A fold stiffness (N m/rad)")
        ax.set_ylabel(f"strain per cycle, cycles 2-{result['cycles']} (%)")
        ax.set_title("crawler cycle, 1 Hz: crawler 28 mT, dual crawler 30 mT", fontsize=10)
        ax.legend(fontsize=7)
