"""Measure the paper's field profile on an env: the baseline row of the training table.

    python train/paper_baseline.py --env magbots/DualCrawler-v0 [--env-kwargs k=v ...]
        [--variant NAME] [--eval-cycles N] [--out FILE.json]

Writes FILE.json (atomically): ``baseline`` (the metrics of ``magbots crawl`` / ``magbots
swim`` on the env's scene, preset and damping, as eval.json's), ``baseline_in_env`` (the
profile played through the env like a policy), ``gait`` (pitch range and highest centre of
mass under crawl()'s rollout, crawlers), ``paper_profile`` (the profile used: class,
parameters, and for the dual crawler's switching field how its sign was chosen),
``git_revision``, ``git_dirty``, ``wall_s``. The env kwargs default to
train/hyperparams/ppo.yml's for the env id (the same field limit as the policy), then the
variant's, then ``--env-kwargs``. See :mod:`magbots.training.evaluate`.
"""

from __future__ import annotations

import argparse
import os
import shlex
import sys
import time
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from magbots.training.config import load_hyperparams, parse_env_kwargs, variant_spec


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--env", required=True, help="a registered env id")
    p.add_argument("--env-kwargs", nargs="*", default=[], metavar="K=V",
                   help="env keyword arguments, merged over ppo.yml's (and the variant's)")
    p.add_argument("--variant", default=None, help="a variant of the env's ppo.yml entry")
    p.add_argument("--eval-cycles", type=int, default=None,
                   help="paper cycles in the window (default: the evaluation's)")
    p.add_argument("--out", default=None, help="JSON file (default runs/<env>-paper.json)")
    args = p.parse_args(argv)

    from magbots.errors import MagbotsError
    from magbots.io import atomic_write_json
    from magbots.training.baseline_opt import gait_of
    from magbots.training.evaluate import (
        baseline_metrics,
        eval_cycles_of,
        eval_duration_s,
        make_env,
        metrics_of_record,
        paper_profile_of,
        paper_profile_record,
        profile_actor,
        robot_kind,
        rollout_in_env,
    )
    from magbots.training.run import git_state

    try:
        hp = load_hyperparams("ppo", args.env)
        spec = variant_spec(hp, args.variant, f" (of {args.env} in ppo.yml)")
        env_kwargs = {**(hp.get("env_kwargs") or {}), **(spec.get("env_kwargs") or {}),
                      **parse_env_kwargs(args.env_kwargs)}
        env = make_env(args.env, env_kwargs, reset_noise_scale=0.0).unwrapped
    except (MagbotsError, FileNotFoundError) as e:
        print(f"paper_baseline.py: error: {e}", file=sys.stderr)
        return 2
    start = time.perf_counter()
    cycles = eval_cycles_of(env, args.eval_cycles)
    window_s = eval_duration_s(env, cycles)
    profile = paper_profile_of(env)
    record, in_env = rollout_in_env(
        args.env, env_kwargs, profile_actor(profile, env.coil_limit_mT, env.dt), window_s
    )
    result = {
        "env_id": args.env,
        "env_kwargs": env_kwargs,
        "variant": args.variant,
        "robot": robot_kind(env),
        "window_s": window_s,
        "paper_cycles": cycles,
        "paper_profile": paper_profile_record(env),
        "baseline": baseline_metrics(env, cycles),
        "baseline_in_env": metrics_of_record(in_env.unwrapped, record),
        "gait": gait_of(env, profile, window_s) if robot_kind(env) == "crawler" else None,
        **git_state(),
        "command_line": shlex.join(["train/paper_baseline.py", *argv]),
        "wall_s": time.perf_counter() - start,
    }
    in_env.close()
    env.close()
    out = Path(args.out or os.path.join("runs", f"{args.env.replace('/', '_')}-paper.json"))
    out.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_json(out, result)
    key = "speed_mm_s" if result["robot"] == "crawler" else "mean_speed_mm_s"
    print(f"{out}: paper profile {key} {result['baseline'][key]:+.3f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
