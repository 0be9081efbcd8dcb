"""``magbots bench accuracy|speed|effects|elastica|fidelity|locomotion``: what accuracy costs in
time, raw speed, the cost of each effect, the PyElastica peer on the cantilever, the reduced
model against the FE, and the A fold stiffness the crawlers call for."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from magbots.commands._common import emit
from magbots.errors import MagbotsError

NAME = "bench"
HELP = ("benchmarks: accuracy against cost, speed, cost of each effect, PyElastica peer, "
        "reduced model against FE, the crawlers' A fold stiffness")

KINDS = ("accuracy", "speed", "effects", "elastica", "fidelity", "locomotion")
#: The benchmarks that write a plot with --plot.
PLOTTED = ("accuracy", "speed", "effects", "fidelity", "locomotion")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("kind", choices=KINDS, help="which benchmark")
    parser.add_argument("--json", action="store_true", help="print the result as JSON")
    parser.add_argument(
        "--plot",
        metavar="F.png",
        default=None,
        help="accuracy, speed, effects: write the benchmark's plot (PNG)",
    )
    parser.add_argument(
        "--out", metavar="F.json", default=None, help="also write the JSON result to this file (atomically)"
    )
    parser.add_argument(
        "--quick", action="store_true", help="smaller grids / fewer steps (a smoke run, not for quoting)"
    )
    parser.add_argument(
        "--scene",
        default=None,
        help="effects: the scene whose effects are switched on one at a time (default eight-cell)",
    )
    parser.add_argument("--with-fe", action="store_true",
                        help="accuracy: add the FE reference as the fine end (extra .[fe]; docs/fidelity.md)")
    parser.add_argument("--warp", action="store_true",
                        help="speed: add the MuJoCo Warp batch table (extra .[gpu]; docs/gpu.md)")


def _check_output(path: str | None, suffix: str, what: str) -> Path | None:
    if path is None:
        return None
    p = Path(path)
    if p.suffix.lower() != suffix:
        raise MagbotsError(f"{what} {path!r} is invalid; allowed: a file name ending in {suffix}")
    if not p.parent.exists():
        raise MagbotsError(f"{what} {path!r}: the folder {str(p.parent)!r} does not exist")
    return p


def _progress(msg: str) -> None:
    print(f"[bench] {msg}", file=sys.stderr, flush=True)


def run(args: argparse.Namespace) -> int:
    plot_path = _check_output(args.plot, ".png", "--plot")
    out_path = _check_output(args.out, ".json", "--out")
    if args.plot and args.kind not in PLOTTED:
        raise MagbotsError(
            f"--plot is invalid for bench {args.kind}; allowed: only with bench {', '.join(PLOTTED)}"
        )
    if args.scene is not None and args.kind != "effects":
        raise MagbotsError(f"--scene is invalid for bench {args.kind}; allowed: only with bench effects")
    if args.with_fe and args.kind != "accuracy":
        raise MagbotsError(f"--with-fe is invalid for bench {args.kind}; allowed: only with bench accuracy")
    if args.with_fe:
        import importlib.util

        if importlib.util.find_spec("skfem") is None:
            raise MagbotsError('--with-fe needs the FE extra (scikit-fem); allowed: pip install -e ".[fe]"')
    if args.kind == "accuracy":
        from magbots.bench import accuracy as mod

        mod.PROGRESS = _progress
        result = mod.run_accuracy(quick=args.quick)
        if args.with_fe:  # the FE continuum reference's rows (issue 9, item 6)
            from magbots.bench.accuracy_fe import run_fe_end

            result["fe_reference"] = run_fe_end(quick=args.quick, progress=_progress)
    elif args.kind == "speed":
        from magbots.bench import speed as mod

        result = mod.run_speed(quick=args.quick, progress=_progress)
        if args.warp:
            result["warp"] = mod.run_warp_speed(quick=args.quick, progress=_progress)
    elif args.kind == "effects":
        from magbots.bench import effects as mod
        from magbots.scene import load_scene

        scene = load_scene(args.scene or "eight-cell")
        result = mod.run_effects(scene, quick=args.quick, progress=_progress)
    elif args.kind == "fidelity":  # reduced model vs FE (.[fe]) vs paper, issue 9
        from magbots.bench import fidelity as mod

        result = mod.run_fidelity(quick=args.quick, progress=_progress)
    elif args.kind == "locomotion":  # which A fold stiffness the crawlers call for, issue 9
        from magbots.bench import locomotion as mod

        result = mod.run_locomotion(quick=args.quick, progress=_progress)
    else:
        from magbots.bench import elastica_peer as mod

        result = mod.run_peer(quick=args.quick, progress=_progress)
    if plot_path is not None:
        mod.plot(result, plot_path)
    if out_path is not None:
        from magbots.io import atomic_write_text

        atomic_write_text(out_path, json.dumps(result, indent=2, allow_nan=False, default=_jsonable) + "\n")
    if args.json:
        json.dump(result, sys.stdout, indent=2, allow_nan=False, default=_jsonable)
        sys.stdout.write("\n")
    else:
        text = mod.table(result)
        if "warp" in result:
            text += "\n\n" + mod.warp_table(result["warp"])
        if "fe_reference" in result:
            from magbots.bench.accuracy_fe import table as fe_table

            text += "\n\n" + fe_table(result["fe_reference"])
        emit(result, False, text)
    return 0


def _jsonable(obj: object) -> object:
    import numpy as np

    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    raise TypeError(f"not JSON serializable: {type(obj).__name__}")
