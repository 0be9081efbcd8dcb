"""One training run: build the vectorized envs, train an SB3 model, save and evaluate it.

A run folder holds:

| file | content |
| --- | --- |
| model.zip | the SB3 model (``PPO.load`` / ``SAC.load``) |
| vecnormalize.pkl | the observation / reward normalization statistics (when ``normalize``) |
| run.json | config, arguments, command line, seed, versions, git revision, wall times, vec env |
| eval.json | policy, baseline, baseline_in_env, measurement (:mod:`magbots.training.evaluate`) |
| profile.png | the learned B(t) over one steady cycle beside the paper profile |
| tb/ | TensorBoard logs (``tensorboard --logdir DIR/tb``) |
| policy.mp4, baseline.mp4 | with ``video``: the policy's and the paper profile's evaluation runs |

Vectorization (:func:`choose_vec_env`). SB3's MlpPolicy on CPU is network-bound when one
env step is cheap; worker processes then only add pickling and IPC (MUJOCO4.md: they pay
off only when one step costs more than about 1 ms). "auto" times a few steps of one env and
takes SubprocVecEnv when a step costs more than ``SUBPROC_THRESHOLD_S`` and there are at
least two envs and two CPUs; DummyVecEnv otherwise. Measured here (2 shared cores, 4
envs): a crawler step costs 2-5 ms and a swimmer step 1-2 ms, both above the threshold.
"""

from __future__ import annotations

import importlib.metadata
import os
import shlex
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

from magbots.io import atomic_write_json
from magbots.training.config import TrainConfig, algo_kwargs_for_sb3

#: One env step slower than this (s) makes "auto" choose SubprocVecEnv (MUJOCO4.md: ~1 ms).
SUBPROC_THRESHOLD_S = 1e-3
#: Steps timed by :func:`measure_step_s`.
TIMING_STEPS = 20
#: Packages whose versions run.json records.
VERSIONED_PACKAGES = (
    "magbots", "mujoco", "gymnasium", "stable-baselines3", "torch", "numpy", "scipy",
    "pyyaml", "tensorboard",
)


def package_versions() -> dict[str, str | None]:
    out: dict[str, str | None] = {}
    for name in VERSIONED_PACKAGES:
        try:
            out[name] = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            out[name] = None
    out["python"] = sys.version.split()[0]
    return out


#: Paths whose changes do not make the source tree "dirty": what training runs write
#: (results, run folders), not code (:func:`git_dirty`).
RESULT_PATHS = ("docs/training", "runs")


def _git(args: list[str], cwd: str | Path | None) -> str | None:
    where = Path(cwd) if cwd is not None else Path(__file__).resolve().parent
    try:
        out = subprocess.run(["git", *args], cwd=where, capture_output=True, text=True,
                             timeout=10)
    except (OSError, subprocess.SubprocessError):
        return None
    return out.stdout if out.returncode == 0 else None


def git_revision(cwd: str | Path | None = None) -> str | None:
    """``git rev-parse HEAD`` of the source tree (the full 40-hex commit hash), or None (no
    git, not a checkout)."""
    out = _git(["rev-parse", "HEAD"], cwd)
    rev = (out or "").strip()
    return rev or None


def git_dirty(cwd: str | Path | None = None) -> bool | None:
    """Whether the source tree differs from :func:`git_revision`: modified, staged or
    untracked files (``git status --porcelain``), ignoring :data:`RESULT_PATHS` (what the
    runs themselves write). None outside a checkout."""
    top = _git(["rev-parse", "--show-toplevel"], cwd)
    if top is None:
        return None
    excludes = [f":(exclude){p}" for p in RESULT_PATHS]
    out = _git(["status", "--porcelain", "--", ".", *excludes], top.strip())
    return None if out is None else bool(out.strip())


def git_state(cwd: str | Path | None = None) -> dict[str, Any]:
    """``{"git_revision": hash | None, "git_dirty": bool | None}``, as run.json records it.
    A dirty tree's results were not made by the commit named: the re-run refuses one."""
    return {"git_revision": git_revision(cwd), "git_dirty": git_dirty(cwd)}


def _env_factory(
    env_id: str, env_kwargs: dict[str, Any], seed: int, rank: int, max_pitch_deg: float | None
):
    from stable_baselines3.common.monitor import Monitor

    from magbots.training.evaluate import guard_env, make_env

    def make():
        env = Monitor(guard_env(make_env(env_id, env_kwargs), max_pitch_deg))
        env.reset(seed=seed + rank)
        env.action_space.seed(seed + rank)
        return env

    return make


def measure_step_s(env_id: str, env_kwargs: dict[str, Any], n_steps: int = TIMING_STEPS) -> float:
    """Mean wall time of one env step (s), random actions, after a warm-up step."""
    from magbots.training.evaluate import make_env

    env = make_env(env_id, env_kwargs)
    env.reset(seed=0)
    env.action_space.seed(0)
    env.step(env.action_space.sample())
    start = time.perf_counter()
    for _ in range(n_steps):
        _, _, terminated, truncated, _ = env.step(env.action_space.sample())
        if terminated or truncated:
            env.reset()
    elapsed = time.perf_counter() - start
    env.close()
    return elapsed / n_steps


def choose_vec_env(config: TrainConfig) -> tuple[str, float | None]:
    """("dummy" | "subproc", the measured step time in s or None if not measured)."""
    if config.vec_env != "auto":
        return config.vec_env, None
    if config.n_envs < 2 or (os.cpu_count() or 1) < 2:
        return "dummy", None
    step_s = measure_step_s(config.env_id, config.env_kwargs)
    return ("subproc" if step_s > SUBPROC_THRESHOLD_S else "dummy"), step_s


def make_vec_env(config: TrainConfig, kind: str, normalize_from: Path | None = None):
    """The training envs; ``normalize_from``: a vecnormalize.pkl to continue from."""
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecNormalize

    if kind == "warp":  # all n_envs worlds in one MuJoCo Warp batch (magbots.batch)
        from magbots.batch.sb3 import make_sb3_vec_env

        venv = make_sb3_vec_env(config.env_id, config.n_envs, config.env_kwargs, config.seed,
                                max_pitch_deg=config.max_pitch_deg)
    else:
        factories = [
            _env_factory(config.env_id, config.env_kwargs, config.seed, i, config.max_pitch_deg)
            for i in range(config.n_envs)
        ]
        venv = SubprocVecEnv(factories) if kind == "subproc" else DummyVecEnv(factories)
        venv.seed(config.seed)
    if normalize_from is not None and normalize_from.is_file():
        return VecNormalize.load(str(normalize_from), venv)
    if config.normalize:
        venv = VecNormalize(venv, **config.normalize)
    return venv


class _TqdmProgress:
    """A progress-bar callback on plain tqdm (SB3's needs rich as well)."""

    def __new__(cls):
        from stable_baselines3.common.callbacks import BaseCallback
        from tqdm import tqdm

        class Progress(BaseCallback):
            def _on_training_start(self) -> None:
                self.bar = tqdm(total=self.locals["total_timesteps"], unit="step")

            def _on_step(self) -> bool:
                self.bar.update(self.training_env.num_envs)
                return True

            def _on_training_end(self) -> None:
                self.bar.close()

        return Progress()


def _progress(show: bool | None) -> tuple[bool, list]:
    """(SB3 progress_bar flag, extra callbacks): a bar only when stdout is a terminal."""
    if show is None:
        show = sys.stdout.isatty()
    if not show:
        return False, []
    try:
        import rich  # noqa: F401
        import tqdm  # noqa: F401
    except ImportError:
        return False, [_TqdmProgress()]
    return True, []


def train(
    config: TrainConfig,
    out_dir: str | Path,
    argv: list[str] | None = None,
    arguments: dict[str, Any] | None = None,
    progress: bool | None = None,
    verbose: int = 0,
    init_from: str | Path | None = None,
) -> dict:
    """Train, save and evaluate one run into ``out_dir`` (created). Returns eval.json's
    content. ``argv`` and ``arguments`` (the parsed command line) go into run.json.

    ``init_from``: a run folder to continue (the zoo's ``--trained-agent``): its model and
    normalization statistics are loaded and trained ``config.total_timesteps`` more (the
    algorithm's settings are the saved model's); run.json records the parent run."""
    import torch
    from stable_baselines3 import PPO, SAC

    from magbots.training import evaluate

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    torch.set_num_threads(config.torch_threads)
    vec_kind, step_s = choose_vec_env(config)
    run_info: dict[str, Any] = {
        "config": config.to_json(),
        "arguments": arguments or {},
        "command_line": shlex.join(argv) if argv is not None else shlex.join(sys.argv),
        "seed": config.seed,
        "versions": package_versions(),
        **git_state(),
        "vec_env": {"chosen": vec_kind, "measured_step_s": step_s,
                    "subproc_threshold_s": SUBPROC_THRESHOLD_S},
        "started_at": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
        "init_from": None,
        "status": "training",
    }
    atomic_write_json(out / "run.json", run_info)

    cls = {"ppo": PPO, "sac": SAC}[config.algo]
    if init_from is not None:
        parent = Path(init_from)
        parent_run = evaluate.read_run_json(parent)
        if parent_run["config"]["env_id"] != config.env_id:
            raise ValueError(f"--init-from {str(parent)!r} was trained on "
                             f"{parent_run['config']['env_id']}, not {config.env_id}")
        run_info["init_from"] = {"dir": str(parent), "run": parent_run}
        atomic_write_json(out / "run.json", run_info)
        venv = make_vec_env(config, vec_kind, normalize_from=parent / "vecnormalize.pkl")
        model = cls.load(parent / "model.zip", env=venv, device="cpu",
                         tensorboard_log=str(out / "tb"), verbose=verbose)
    else:
        venv = make_vec_env(config, vec_kind)
        model = cls(
            config.policy,
            venv,
            seed=config.seed,
            tensorboard_log=str(out / "tb"),
            verbose=verbose,
            device="cpu",
            **algo_kwargs_for_sb3(config.algo_kwargs),
        )
    progress_bar, callbacks = _progress(progress)
    start = time.perf_counter()
    model.learn(
        total_timesteps=config.total_timesteps,
        progress_bar=progress_bar,
        callback=callbacks or None,
        tb_log_name=config.algo,
        reset_num_timesteps=init_from is None,
    )
    wall_s = time.perf_counter() - start
    model.save(out / "model.zip")
    if hasattr(venv, "obs_rms"):  # a VecNormalize (configured, or the parent run's)
        venv.save(str(out / "vecnormalize.pkl"))
    venv.close()

    run_info.update(
        status="trained",
        train_wall_s=wall_s,
        trained_timesteps=int(model.num_timesteps),
        finished_at=time.strftime("%Y-%m-%dT%H:%M:%S%z"),
    )
    atomic_write_json(out / "run.json", run_info)
    eval_start = time.perf_counter()
    result = evaluate.evaluate_run(out, video=config.video)
    run_info["eval_wall_s"] = time.perf_counter() - eval_start
    run_info["status"] = "done"
    atomic_write_json(out / "run.json", run_info)
    return result


def summary_line(result: dict) -> str:
    """One line: policy against baseline in the kind's speed metric."""
    key = "speed_mm_s" if "speed_mm_s" in result["policy"] else "mean_speed_mm_s"
    p, b = result["policy"][key], result["baseline"][key]

    def fmt(v: float | None) -> str:
        return "n/a" if v is None else f"{v:+.2f}"

    return f"{key}: policy {fmt(p)}, paper profile {fmt(b)}"
