"""`magbots theory`: simulation against the paper's Eq. (1)-(2) across beta at Bn = 6e-4."""

from __future__ import annotations

import argparse
import csv
import dataclasses

from magbots import theory_check
from magbots.commands._common import check_output_path, emit
from magbots.io import atomic_path

NAME = "theory"
HELP = "table and plot of simulated vs analytic folding/bending deflection across beta (Fig. 1e-f)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--csv", default="theory.csv", metavar="F", help="table (default theory.csv)"
    )
    parser.add_argument(
        "--plot", default="theory.png", metavar="F.png", help="plot (default theory.png)"
    )
    parser.add_argument("--preset", default="accurate", choices=("fast", "balanced", "accurate"))
    parser.add_argument("--json", action="store_true")


def run(args: argparse.Namespace) -> int:
    check_output_path(args.csv, "--csv")
    check_output_path(args.plot, "--plot")
    alpha, rows = theory_check.run(preset=args.preset)
    fields = [f.name for f in dataclasses.fields(theory_check.TheoryRow)]
    with atomic_path(args.csv) as tmp, tmp.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(fields)
        for r in rows:
            w.writerow(
                [getattr(r, k) if k != "warnings" else "; ".join(r.warnings) for k in fields]
            )
    _plot(args.plot, alpha, rows)
    out = {
        "alpha": alpha,
        "field_normalized": theory_check.BN,
        "rows": [dataclasses.asdict(r) | {"warnings": list(r.warnings)} for r in rows],
    }
    human = "\n".join(
        [
            f"alpha = {alpha:.2f}, Bn = {theory_check.BN}",
            "beta   v_bend theory   sim      v_fold theory   sim",
        ]
        + [
            f"{r.beta:5.2f}  {r.v_bend_theory:10.4g} {r.v_bend_sim:10.4g}   {r.v_fold_theory:10.4g} "
            f"{r.v_fold_sim:10.4g}{'  (not converged)' if r.warnings else ''}"
            for r in rows
        ]
        + [f"wrote {args.csv} and {args.plot}"]
    )
    emit(out, args.json, human)
    return 0


def _plot(path: str, alpha: float, rows: list) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    from magbots import theory

    betas = np.geomspace(0.8, 25, 200)
    fig, ax = plt.subplots(figsize=(6, 4.5))
    ax.loglog(betas, theory.v_fold(alpha, betas, theory_check.BN), "b-", label="Eq. (2) folding")
    ax.loglog(betas, theory.v_bend(alpha, betas, theory_check.BN), "r-", label="Eq. (1) bending")
    ax.loglog([r.beta for r in rows], [r.v_fold_sim for r in rows], "bo", label="magbots folding")
    ax.loglog([r.beta for r in rows], [r.v_bend_sim for r in rows], "rs", label="magbots bending")
    ax.set(
        xlabel=r"thickness ratio $\beta = T_c / T_f$",
        ylabel=r"$v = v_{max} / L$",
        title=rf"small-deflection limit, $\alpha$ = {alpha:.1f}, $B_n$ = {theory_check.BN}",
    )
    ax.legend()
    ax.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=120, format="png")
    plt.close(fig)
