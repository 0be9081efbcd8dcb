"""Re-evaluate a saved training run and rewrite its eval.json (atomically).

    python train/evaluate.py DIR [--video] [--no-plot]

The learned policy and the paper's profile, the same metrics measured the same way
(:mod:`magbots.training.evaluate`); also rewrites DIR/profile.png, and with --video
DIR/policy.mp4 and DIR/baseline.mp4.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("run_dir", metavar="DIR", help="a folder written by train/train.py")
    p.add_argument("--video", action="store_true", help="also write policy.mp4, baseline.mp4")
    p.add_argument("--no-plot", action="store_true", help="do not rewrite profile.png")
    args = p.parse_args(argv)

    import torch

    from magbots.training.evaluate import evaluate_run

    torch.set_num_threads(1)
    try:
        result = evaluate_run(args.run_dir, video=args.video, plot=not args.no_plot)
    except FileNotFoundError as e:
        print(f"evaluate.py: error: {e}", file=sys.stderr)
        return 2
    json.dump(result, sys.stdout, indent=2)
    sys.stdout.write("\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
