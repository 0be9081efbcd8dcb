"""Learning field profiles with stable-baselines3 (``python train/train.py``).

- :mod:`magbots.training.config`: hyperparameter files (one YAML per algorithm, keyed by
  env id, anchors for shared defaults) and the run configuration;
- :mod:`magbots.training.run`: one training run into a folder (model.zip, run.json,
  eval.json, TensorBoard logs, profile.png, videos);
- :mod:`magbots.training.evaluate`: the learned policy against the paper's profile, the
  same metrics measured the same way (``python train/evaluate.py DIR``);
- :mod:`magbots.training.baseline_opt`: the paper's profile family optimized directly by
  a derivative-free optimizer (``python train/optimize_baseline.py``);
- :mod:`magbots.training.rerun`: every reported run (paper profile, optimized profile,
  PPO with and without the crawl-keeping option) in sequence, resumable, with its table
  (``python -m magbots.training.rerun``, ``train/rerun_all.sh``; docs/training-rerun.md).

Needs the ``train`` extra (stable-baselines3, torch, tensorboard, pyyaml); importing this
package does not import them (each module imports them where it uses them).
"""

from magbots.training.config import ALGOS, TrainConfig, make_config

__all__ = ["ALGOS", "TrainConfig", "make_config"]
