"""Optimize the paper's field-profile family directly (a derivative-free baseline for RL).

    python train/optimize_baseline.py --env magbots/Crawler-v0 [--method de|nelder-mead]
        [--maxiter 4] [--popsize 5] [--maxfev 80] [--seed 0] [--time-limit-s T]
        [--env-kwargs k=v ...] [--variant NAME] [--window-cycles N] [--out FILE.json]

FILE.json is rewritten at every improvement (an interrupted search leaves its best).

The env kwargs and the gait check default to ``env_kwargs`` and ``max_pitch_deg`` of
train/hyperparams/ppo.yml for the env id (the same field limit and gait guard as the
trained policy); ``--variant NAME`` merges that entry's variant (its ``env_kwargs``, and
its ``optimizer`` settings such as ``max_com_height_mm``, the crawl-keeping check), and
``--env-kwargs`` are merged last. See :mod:`magbots.training.baseline_opt`.
"""

from __future__ import annotations

import argparse
import json
import os
import shlex
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from magbots.training.config import load_hyperparams, parse_env_kwargs, variant_spec


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--env", required=True, help="a registered env id")
    p.add_argument("--method", choices=("de", "nelder-mead"), default="de")
    p.add_argument("--maxiter", type=int, default=4, help="DE generations (default 4)")
    p.add_argument("--popsize", type=int, default=5, help="DE population per parameter")
    p.add_argument("--maxfev", type=int, default=80, help="Nelder-Mead evaluations")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--max-pitch-deg", type=float, default=None,
                   help="gait check (default: ppo.yml's max_pitch_deg for the env, if any)")
    p.add_argument("--time-limit-s", type=float, default=None,
                   help="stop after this much wall time with the best so far")
    p.add_argument("--max-com-height-mm", type=float, default=None,
                   help="reject gaits whose centre of mass rises above this (default: the "
                        "variant's optimizer.max_com_height_mm, else none)")
    p.add_argument("--env-kwargs", nargs="*", default=None, metavar="K=V",
                   help="env keyword arguments, merged over ppo.yml's (and the variant's)")
    p.add_argument("--variant", default=None, help="a variant of the env's ppo.yml entry")
    p.add_argument("--window-cycles", type=int, default=None,
                   help="paper cycles per measurement (default: the evaluation's)")
    p.add_argument("--out", default=None, help="JSON file (default runs/<env>-baseline-opt.json)")
    args = p.parse_args(argv)

    from magbots.errors import MagbotsError
    from magbots.io import atomic_write_json
    from magbots.training.baseline_opt import optimize

    try:
        hp = load_hyperparams("ppo", args.env)
        spec = variant_spec(hp, args.variant, f" (of {args.env} in ppo.yml)")
        env_kwargs = {**(hp.get("env_kwargs") or {}), **(spec.get("env_kwargs") or {}),
                      **parse_env_kwargs(args.env_kwargs)}
    except (MagbotsError, FileNotFoundError) as e:
        print(f"optimize_baseline.py: error: {e}", file=sys.stderr)
        return 2
    opt = spec.get("optimizer") or {}
    max_pitch = args.max_pitch_deg
    if max_pitch is None:
        max_pitch = opt.get("max_pitch_deg", hp.get("max_pitch_deg"))
    max_height = args.max_com_height_mm
    if max_height is None:
        max_height = opt.get("max_com_height_mm")
    max_flight = opt.get("max_flight_height_mm")
    out = Path(args.out or os.path.join("runs", f"{args.env.replace('/', '_')}-baseline-opt.json"))
    out.parent.mkdir(parents=True, exist_ok=True)
    result = optimize(args.env, env_kwargs, method=args.method, maxiter=args.maxiter,
                      popsize=args.popsize, maxfev=args.maxfev, seed=args.seed,
                      log=lambda s: print(s, flush=True), time_limit_s=args.time_limit_s,
                      checkpoint=str(out), max_pitch_deg=max_pitch,
                      max_com_height_mm=max_height, max_flight_height_mm=max_flight,
                      window_cycles=args.window_cycles,
                      variant=args.variant)
    # the script by its path in the repository (sys.argv[0] is the caller's when
    # magbots.training.rerun runs this main() in its own process)
    result["command_line"] = shlex.join(
        ["train/optimize_baseline.py", *(argv if argv is not None else sys.argv[1:])])
    atomic_write_json(out, result)
    key = result["metric"]
    print(f"{out}: {key} paper {result['paper'][key]:+.2f}, "
          f"optimized {result['best'][key]:+.2f} ({result['evaluations']} evaluations, "
          f"{result['wall_s']:.0f} s)")
    print(json.dumps(result["best"]["params"], indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
