"""`magbots profiles -o F.png`: plot the paper's crawler and swimmer field cycles."""

from __future__ import annotations

import argparse
import os
from pathlib import Path

import numpy as np

from magbots.commands._common import check_output_path
from magbots.io import atomic_path
from magbots.profiles import CrawlerCycle, FieldProfile, SwimmerCycle

NAME = "profiles"
HELP = "plot the paper's field profiles B(t) (crawler and frog-swimmer cycles) to a PNG"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("-o", "--output", required=True, help="the PNG file to write")
    parser.add_argument("--cycles", type=int, default=2, help="cycles shown per profile (default 2)")


def plot_profiles(
    path: str | os.PathLike[str], panels: list[tuple[str, FieldProfile]], cycles: int = 2
) -> Path:
    """Plot each (title, profile) over ``cycles`` periods, one panel each; atomic write."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(len(panels), 1, figsize=(7.0, 2.6 * len(panels)), squeeze=False)
    for ax, (title, profile) in zip(axes[:, 0], panels, strict=True):
        t = np.linspace(0.0, cycles * profile.period_s, 2000)
        ax.plot(t, profile.samples_mT(t), color="tab:red")
        ax.axhline(0.0, color="0.6", lw=0.8)
        names = getattr(profile, "phase_name", None)
        if names is not None:  # shade the phases
            labels = [names(float(x)) for x in t]
            colors = {}
            start = 0
            for i in range(1, len(t) + 1):
                if i == len(t) or labels[i] != labels[start]:
                    c = colors.setdefault(labels[start], f"C{len(colors)}")
                    ax.axvspan(
                        t[start],
                        t[i - 1],
                        color=c,
                        alpha=0.12,
                        label=labels[start]
                        if labels[start] not in ax.get_legend_handles_labels()[1]
                        else None,
                    )
                    start = i
            ax.legend(loc="upper right", fontsize=7)
        ax.set_title(title, fontsize=9)
        ax.set_xlabel("t (s)")
        ax.set_ylabel(f"B{profile.axis} (mT)")
    fig.tight_layout()
    path = Path(path)
    try:
        with atomic_path(path, suffix=".png") as tmp:
            fig.savefig(tmp, dpi=120, format="png")
    finally:
        plt.close(fig)
    return path


def run(args: argparse.Namespace) -> int:
    check_output_path(args.output)
    if args.cycles < 1:
        raise ValueError(f"--cycles = {args.cycles} is invalid; allowed: an integer >= 1")
    crawler, swimmer = CrawlerCycle(), SwimmerCycle()
    panels = [
        (f"crawler cycle: {crawler.peak_mT:g} mT peak, {crawler.frequency_hz:g} Hz", crawler),
        (
            f"frog-swimmer cycle: +{swimmer.thrust_mT:g} / -{swimmer.power_mT:g} mT, "
            f"period {swimmer.period_s:g} s",
            swimmer,
        ),
    ]
    out = plot_profiles(args.output, panels, args.cycles)
    print(f"wrote {out}")
    return 0
