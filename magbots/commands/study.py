"""`magbots study STUDY.toml`: evaluate a design space against named objectives; every
finished design is appended to DIR/results.csv, so an interrupted study resumes."""

from __future__ import annotations

import argparse
from pathlib import Path

from magbots.commands._common import positive_int
from magbots.study import load_study, run_study
from magbots.study.backends import BACKENDS
from magbots.study.report import text_table

NAME = "study"
HELP = "run a design study (grid or optimizer) on a local process pool or a Ray cluster"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("study", help="a study file (see studies/*.toml and docs/studies.md)")
    parser.add_argument(
        "--backend", choices=BACKENDS, default="local", help="where designs run (default local)"
    )
    parser.add_argument("--address", default=None, help="ray: a cluster's address (auto, ray://HOST:10001)")
    parser.add_argument("--max-evals", type=positive_int, default=None, help="evaluate at most N designs")
    parser.add_argument(
        "--workers", type=positive_int, default=None, help="processes (local) or CPUs (local ray)"
    )
    parser.add_argument("--out", default=None, metavar="DIR", help="output folder (default runs/study-NAME)")
    parser.add_argument(
        "--pictures", type=int, default=3, metavar="N", help="render the N best designs (0: none)"
    )
    parser.add_argument("--json", action="store_true", help="print the summary as JSON")


def run(args: argparse.Namespace) -> int:
    spec = load_study(args.study)
    out = Path(args.out) if args.out else Path("runs") / f"study-{spec.name}"
    outcome = run_study(
        spec,
        out,
        backend=args.backend,
        address=args.address,
        max_evals=args.max_evals,
        workers=args.workers,
        pictures=max(0, args.pictures),
        create_parents=not args.out,
    )
    if args.json:
        import json
        import sys

        summary = json.loads(Path(outcome.files["summary"]).read_text())
        json.dump(summary, sys.stdout, indent=2)
        print()
    else:
        shown = ["id", *spec.parameter_names, *spec.objectives, "status"]
        title = "Pareto front" if len(spec.objectives) > 1 else "best designs"
        print(
            f"{spec.name}: {len(outcome.rows)} designs ({outcome.ran} run now, {outcome.backend}), "
            f"{len(outcome.failed)} failed"
        )
        print(f"{title}:\n{text_table(outcome.front if len(spec.objectives) > 1 else outcome.best, shown)}")
        for row in outcome.failed[:5]:
            print(f"  design {row['id']} {row['status']}: {row['error']}")
        print(
            "wrote "
            + ", ".join(str(v) for k, v in outcome.files.items() if k != "pictures")
            + "".join(f", {p}" for p in outcome.files.get("pictures", []))
        )
    return 1 if outcome.failed else 0
