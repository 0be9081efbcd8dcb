"""Optimize the paper's field-profile family directly (a derivative-free baseline for RL).

    python train/optimize_baseline.py --env magbots/Crawler-v0 [--method de|nelder-mead]
        [--maxiter 4] [--popsize 5] [--maxfev 80] [--seed 0] [--time-limit-s T]
        [--env-kwargs k=v ...] [--out FILE.json]

FILE.json is rewritten at every improvement (an interrupted search leaves its best).

The env kwargs and the gait check default to ``env_kwargs`` and ``max_pitch_deg`` of
train/hyperparams/ppo.yml for the env id (the same field limit and gait guard as the
trained policy). See :mod:`magbots.training.baseline_opt`.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from magbots.training.config import load_hyperparams, parse_env_kwargs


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
    p.add_argument("--env-kwargs", nargs="*", default=None, metavar="K=V",
                   help="env keyword arguments (default: ppo.yml's for the env)")
    p.add_argument("--out", default=None, help="JSON file (default runs/<env>-baseline-opt.json)")
    args = p.parse_args(argv)

    from magbots.io import atomic_write_json
    from magbots.training.baseline_opt import optimize

    hp = load_hyperparams("ppo", args.env)
    if args.env_kwargs is None:
        env_kwargs = dict(hp.get("env_kwargs") or {})
    else:
        env_kwargs = parse_env_kwargs(args.env_kwargs)
    max_pitch = args.max_pitch_deg if args.max_pitch_deg is not None else hp.get("max_pitch_deg")
    out = Path(args.out or os.path.join("runs", f"{args.env.replace('/', '_')}-baseline-opt.json"))
    out.parent.mkdir(parents=True, exist_ok=True)
    result = optimize(args.env, env_kwargs, method=args.method, maxiter=args.maxiter,
                      popsize=args.popsize, maxfev=args.maxfev, seed=args.seed,
                      log=lambda s: print(s, flush=True), time_limit_s=args.time_limit_s,
                      checkpoint=str(out), max_pitch_deg=max_pitch)
    result["command_line"] = " ".join([sys.argv[0], *(argv if argv is not None else sys.argv[1:])])
    atomic_write_json(out, result)
    key = result["metric"]
    print(f"{out}: {key} paper {result['paper']['result'][key]:+.2f}, "
          f"optimized {result['best'][key]:+.2f} ({result['evaluations']} evaluations, "
          f"{result['wall_s']:.0f} s)")
    print(json.dumps(result["best"]["params"], indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
