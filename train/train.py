"""Train a field-profile policy on a magbots env with stable-baselines3.

    python train/train.py --env magbots/Crawler-v0 --algo ppo [--timesteps N] [--seed S]
        [--n-envs K] [--out DIR] [--video] [--env-kwargs k=v ...] [--init-from DIR]
        [--variant NAME] [--hp k=v ...] [--eval-cycles N]
        [--backend warp]   (the K envs as one MuJoCo Warp batch: extra .[gpu], docs/gpu.md)

A thin entry over :func:`magbots.training.run.train`; hyperparameters come from
train/hyperparams/<algo>.yml (keyed by env id). Writes DIR/model.zip, run.json, eval.json,
profile.png, tb/ (TensorBoard) and, with --video, policy.mp4 and baseline.mp4.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # run from a fresh clone

from magbots.training.config import ALGOS, VEC_ENVS, make_config, parse_env_kwargs


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--env", required=True, help="a registered env id, e.g. magbots/Crawler-v0")
    p.add_argument("--algo", required=True, choices=ALGOS)
    p.add_argument("--timesteps", type=int, default=None, help="default: the YAML n_timesteps")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--n-envs", type=int, default=None, help="default: the YAML n_envs")
    p.add_argument("--out", default=None, help="run folder (default runs/<env>-<algo>-s<seed>)")
    p.add_argument("--video", action="store_true", help="also write policy.mp4, baseline.mp4")
    p.add_argument("--env-kwargs", nargs="*", default=[], metavar="K=V",
                   help="env keyword arguments (Python literals), merged over the YAML's")
    p.add_argument("--hyperparams-dir", default=None, help="default: train/hyperparams")
    p.add_argument("--vec-env", choices=VEC_ENVS, default=None, help="default: the YAML's (auto)")
    p.add_argument("--backend", choices=("mujoco", "warp"), default="mujoco",
                   help="warp: step the --n-envs envs together on MuJoCo Warp (= --vec-env warp)")
    p.add_argument("--torch-threads", type=int, default=1, help="torch threads (default 1)")
    p.add_argument("--verbose", type=int, default=0, help="SB3 verbosity (0, 1, 2)")
    p.add_argument("--init-from", default=None, metavar="DIR",
                   help="continue a saved run: train --timesteps more from DIR's model")
    p.add_argument("--variant", default=None,
                   help="a variant of the env's entry (e.g. crawl: the crawl-keeping option)")
    p.add_argument("--hp", nargs="*", default=[], metavar="K=V",
                   help="hyperparameter overrides (Python literals), e.g. n_steps=128")
    p.add_argument("--eval-cycles", type=int, default=None,
                   help="paper cycles in the evaluation window (default: the robot's)")
    args = p.parse_args(argv)
    if args.backend == "warp":
        if args.vec_env not in (None, "warp"):
            p.error(f"--vec-env {args.vec_env} conflicts with --backend warp")
        args.vec_env = "warp"

    from magbots.errors import MagbotsError
    from magbots.training.run import summary_line, train

    try:
        config = make_config(
            args.env, args.algo, timesteps=args.timesteps, seed=args.seed, n_envs=args.n_envs,
            env_kwargs=parse_env_kwargs(args.env_kwargs), hyperparams_dir=args.hyperparams_dir,
            vec_env=args.vec_env, torch_threads=args.torch_threads, video=args.video,
            variant=args.variant, hp_overrides=parse_env_kwargs(args.hp, "--hp"),
            eval_cycles=args.eval_cycles,
        )
    except (MagbotsError, FileNotFoundError) as e:
        print(f"train.py: error: {e}", file=sys.stderr)
        return 2
    out = args.out or os.path.join(
        "runs", f"{args.env.replace('/', '_')}-{args.algo}-s{args.seed}"
    )
    # the script by its path in the repository (sys.argv[0] is the caller's when
    # magbots.training.rerun runs this main() in its own process)
    result = train(config, out, argv=["train/train.py", *argv], arguments=vars(args),
                   verbose=args.verbose, init_from=args.init_from)
    print(f"{out}: {summary_line(result)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
