"""Evaluation of a learned field policy against the paper's hand-made profile, on one env.

Both sides report the same metrics, measured the same way:

- crawlers: ``speed_mm_s``, ``strain_per_cycle``, ``displacement_mm`` of the whole body's
  centre of mass along the env's rewarded direction;
- swimmers: ``mean_speed_mm_s``, ``displacement_mm`` of the robot's centre
  (:func:`magbots.swimming.body_centre_m`), upward;

over the same window: ``EVAL_CYCLES`` cycles of the paper profile (crawler: 5 of 1 s,
swimmer: 7 of 0.35 s), from the same rest state (no reset noise). The baseline is
measured by the very functions behind ``magbots crawl`` / ``magbots swim``
(:func:`magbots.locomotion.crawl`, :func:`magbots.swimming.swim`) on the env's scene,
preset and damping, so its numbers are those commands' numbers; the policy is rolled out
in the env (its field held for one env step, ``dt``) and measured with the same formulas.
``baseline_in_env`` is the paper profile played through the env like a policy (sampled
at each step's midpoint): it shows what the env's coarser field hold alone changes.
``strain_per_cycle`` divides by the number of paper cycles in the window (the policy
has no cycle of its own).

A saved run is a folder with ``model.zip``, ``run.json`` (and ``vecnormalize.pkl`` when
trained with observation normalization); :func:`evaluate_run` rewrites its ``eval.json``.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from magbots.errors import InputError
from magbots.io import atomic_path, atomic_write_json

#: Cycles of the paper profile in one evaluation window, per robot kind.
EVAL_CYCLES = {"crawler": 5, "swimmer": 7}
#: The keys eval.json compares, per robot kind.
METRICS = {
    "crawler": ("speed_mm_s", "strain_per_cycle", "displacement_mm"),
    "swimmer": ("mean_speed_mm_s", "displacement_mm"),
}


def robot_kind(env: Any) -> str:
    """"crawler" or "swimmer" for an (unwrapped) magbots env."""
    from magbots.gym.crawler import _CrawlerBase
    from magbots.gym.swimmer import FrogSwimmerEnv

    if isinstance(env, _CrawlerBase):
        return "crawler"
    if isinstance(env, FrogSwimmerEnv):
        return "swimmer"
    raise InputError("env", type(env).__name__, "a magbots crawler or swimmer env")


def make_env(
    env_id: str,
    env_kwargs: dict[str, Any] | None = None,
    max_episode_steps: int | None = None,
    **overrides: Any,
):
    """The env as a policy sees it: ``gymnasium.make(env_id, **env_kwargs, **overrides)``
    with the action rescaled to [-1, 1] (the field in units of the coil limit; PPO's unit
    Gaussian then explores the whole range instead of +/- 1 mT)."""
    import gymnasium as gym
    from gymnasium.wrappers import RescaleAction

    import magbots.gym  # noqa: F401  (registers the ids)

    kwargs = {**(env_kwargs or {}), **overrides}
    extra = {} if max_episode_steps is None else {"max_episode_steps": max_episode_steps}
    env = gym.make(env_id, disable_env_checker=True, **extra, **kwargs)
    unit = np.ones(env.action_space.shape, dtype=np.float32)
    return RescaleAction(env, -unit, unit)


def pitch_deg(env: Any) -> float:
    """The body pitch of an (unwrapped) magbots env now, degrees (0 for a clamped root)."""
    q = env._pitch_qpos
    return math.degrees(float(env.data.qpos[q])) if q >= 0 else 0.0


def _pitch_guard_class():
    import gymnasium as gym

    class PitchGuard(gym.Wrapper):
        """Training-time gait guard: ends the episode (terminated, ``info["pitch_guard"]``)
        once the body pitch leaves +/- ``max_pitch_deg``. Under fast fields the crawler
        flips and tumbles end over end, which gains ground but is not crawling; the paper
        profile stays within -3..34 deg, so 60 deg leaves room for any crawl. Evaluation
        does not use it (it reports the pitch range instead)."""

        def __init__(self, env: Any, max_pitch_deg: float):
            super().__init__(env)
            self.max_pitch_deg = float(max_pitch_deg)

        def step(self, action):
            obs, reward, terminated, truncated, info = self.env.step(action)
            if abs(pitch_deg(self.env.unwrapped)) > self.max_pitch_deg:
                terminated = True
                info = {**info, "pitch_guard": True}
            return obs, reward, terminated, truncated, info

    return PitchGuard


def guard_env(env: Any, max_pitch_deg: float | None) -> Any:
    """``env`` wrapped by the pitch guard (see ``PitchGuard``), or itself when None."""
    if max_pitch_deg is None:
        return env
    return _pitch_guard_class()(env, max_pitch_deg)


#: Crawler scenes the paper drives with a "switching field" (SPEC 2.4: the dual-direction
#: crawler, 30 mT peak, "it crawls either way"): the same cycle, its sign switched to choose
#: the direction. Which sign drives which way is a property of the model, not a convention
#: (at the revision of this writing the upward storage field crawls towards -x although
#: ``CRAWLERS["dual-crawler"]`` names +x forward), so it is measured: see
#: :func:`switching_choice`.
SWITCHING_CRAWLERS = frozenset({"dual-crawler"})
#: Paper cycles over which :func:`switching_choice` compares the two signs (the evaluation's).
SWITCHING_CHOICE_CYCLES = EVAL_CYCLES["crawler"]
_SWITCHING_CACHE: dict[tuple, dict] = {}


def switching_choice(env: Any) -> dict:
    """The switching field's sign for this env's rewarded direction: ``crawl()`` of the paper
    cycle with both signs over :data:`SWITCHING_CHOICE_CYCLES` cycles on the env's scene,
    preset and damping; the sign that moves the body further the rewarded way is the
    paper's profile for that direction (the operator switches the field to pick a way).

    Returns ``{"reverse": bool (relative to the scene's storage sign), "sign": +1/-1,
    "speed_mm_s": {"scene_sign": v, "reversed": v}}`` (speeds along the rewarded
    direction). Cached per scene, preset, damping and direction."""
    from magbots.locomotion import crawl
    from magbots.profiles import paper_profile

    key = (repr(env.scene), repr(env.built.preset), float(env.damping_time_s),
           int(env.forward_direction))
    if key not in _SWITCHING_CACHE:
        paper = paper_profile(env.scene.name)
        speeds = {}
        for name, reverse in (("scene_sign", False), ("reversed", True)):
            r = crawl(env.scene, peak_mT=paper.peak_mT, frequency_hz=paper.frequency_hz,
                      cycles=SWITCHING_CHOICE_CYCLES, reverse=reverse, preset=env.built.preset,
                      damping_time_s=env.damping_time_s)
            ok = r["completed"] and math.isfinite(r["speed_mm_s"])
            speeds[name] = env.forward_direction * r["speed_mm_s"] if ok else -math.inf
        reverse = speeds["reversed"] > speeds["scene_sign"]
        _SWITCHING_CACHE[key] = {
            "reverse": bool(reverse),
            "sign": int(-paper.sign if reverse else paper.sign),
            "speed_mm_s": {k: (v if math.isfinite(v) else None) for k, v in speeds.items()},
            "cycles": SWITCHING_CHOICE_CYCLES,
        }
    return dict(_SWITCHING_CACHE[key])


def paper_profile_of(env: Any):
    """The paper's profile on this env: the scene's; for the one-way crawler reversed when
    rewarded backwards (``forward_direction = -1``); for a switching crawler
    (:data:`SWITCHING_CRAWLERS`) the sign that drives it the rewarded way
    (:func:`switching_choice`)."""
    from magbots.profiles import paper_profile

    profile = paper_profile(env.scene.name)
    if robot_kind(env) != "crawler":
        return profile
    if env.scene.name in SWITCHING_CRAWLERS:
        reverse = switching_choice(env)["reverse"]
    else:
        reverse = env.forward_direction < 0
    return profile.reversed() if reverse else profile


def paper_profile_record(env: Any) -> dict:
    """What eval.json says about the baseline profile: its class and parameters, and for a
    switching crawler how its sign was chosen."""
    from dataclasses import asdict, is_dataclass

    profile = paper_profile_of(env)
    out: dict[str, Any] = {"class": type(profile).__name__,
                           "params": asdict(profile) if is_dataclass(profile) else {}}
    if robot_kind(env) == "crawler" and env.scene.name in SWITCHING_CRAWLERS:
        out["switching"] = switching_choice(env)
    return out


def eval_cycles_of(env: Any, cycles: int | None = None) -> int:
    return EVAL_CYCLES[robot_kind(env)] if cycles is None else int(cycles)


def eval_duration_s(env: Any, cycles: int | None = None) -> float:
    return eval_cycles_of(env, cycles) * paper_profile_of(env).period_s


# -- the baseline: the functions behind `magbots crawl` / `magbots swim` ------------------


def baseline_result(env: Any, cycles: int | None = None, **profile_overrides: Any) -> dict:
    """The full ``crawl()`` / ``swim()`` result of the paper profile (with overrides, e.g.
    an optimized one) on the env's scene, preset and damping."""
    from magbots.locomotion import crawl
    from magbots.profiles import paper_profile
    from magbots.swimming import swim

    kind = robot_kind(env)
    cycles = eval_cycles_of(env, cycles)
    if kind == "crawler":
        paper = paper_profile_of(env)
        kw = {"peak_mT": paper.peak_mT, "frequency_hz": paper.frequency_hz, **profile_overrides}
        return crawl(
            env.scene,
            cycles=cycles,
            reverse=paper.sign != paper_profile(env.scene.name).sign,
            preset=env.built.preset,
            damping_time_s=env.damping_time_s,
            **kw,
        )
    return swim(
        env.scene,
        cycles=cycles,
        preset=env.built.preset,
        damping_time_s=env.damping_time_s,
        **profile_overrides,
    )


def baseline_metrics(env: Any, cycles: int | None = None, **profile_overrides: Any) -> dict:
    """:func:`baseline_result` reduced to eval.json's metrics, along the env's rewarded
    direction (for a backward-rewarded crawler the sign of crawl()'s "forward" flips)."""
    r = baseline_result(env, cycles, **profile_overrides)
    kind = robot_kind(env)
    sign = env.forward_direction if kind == "crawler" else 1
    out = {k: sign * r[k] for k in METRICS[kind]}
    out.update(
        duration_s=r["duration_s"],
        completed=r["completed"],
        warnings=list(r["warnings"]),
        source="magbots.locomotion.crawl" if kind == "crawler" else "magbots.swimming.swim",
    )
    return out


# -- the policy, rolled out in the env ------------------------------------------------------


@dataclass
class EnvRecord:
    """One evaluation rollout in the env, one row per env step (row 0: the reset state).

    Attributes:
        times_s: (n,) time.
        com_m: (n, 3) centre of mass.
        centre_m: (n, 3) the robot's centre (swimmers; the COM for crawlers).
        field_mT: (n,) the env's field at that row (info["field_mT"]: where the slew-limited
            field stood at the end of the step; 0 at row 0).
        qpos: (n, nq) states, for videos.
        completed: no instability stopped it.
        warnings: what stopped it.
        pitch_deg: (n,) body pitch (empty if not recorded).
        ended: why the rollout stopped: "window" (it ran the whole window), "flight"
            (the crawler's flight termination), "pitch_guard", "terminated" (another
            task termination) or "unstable".
    """

    times_s: np.ndarray
    com_m: np.ndarray
    centre_m: np.ndarray
    field_mT: np.ndarray
    qpos: np.ndarray
    completed: bool
    warnings: list[str] = field(default_factory=list)
    pitch_deg: np.ndarray = field(default_factory=lambda: np.zeros(0))
    ended: str = "window"


def rollout_in_env(
    env_id: str, env_kwargs: dict[str, Any], act, duration_s: float | None = None
) -> tuple[EnvRecord, Any]:
    """Roll ``act(obs, t_s) -> action in [-1, 1]`` out in a fresh env with no reset noise
    for ``duration_s`` (default: the evaluation window). Returns (record, the env: the
    wrapped one, ``.unwrapped`` is the magbots env)."""
    from magbots.swimming import body_centre_m

    probe = make_env(env_id, env_kwargs, reset_noise_scale=0.0).unwrapped
    duration_s = eval_duration_s(probe) if duration_s is None else duration_s
    n_steps = max(1, round(duration_s / probe.dt))
    probe.close()
    env = make_env(env_id, env_kwargs, max_episode_steps=n_steps, reset_noise_scale=0.0)
    base = env.unwrapped
    kind = robot_kind(base)
    obs, _ = env.reset(seed=0)

    def centre() -> np.ndarray:
        if kind == "swimmer":
            return body_centre_m(base.built, base.data)
        return base._compute_com()

    times, coms, centres = [0.0], [base._compute_com()], [centre()]
    fields, qpos, pitch = [0.0], [base.data.qpos.copy()], [pitch_deg(base)]
    completed, warnings, ended = True, [], "window"
    for _ in range(n_steps):
        action = np.asarray(act(obs, base.data.time), dtype=np.float32).reshape(
            env.action_space.shape
        )
        obs, _, terminated, truncated, info = env.step(np.clip(action, -1.0, 1.0))
        if info.get("sim_unstable"):
            completed, warnings, ended = False, list(info.get("sim_warnings", [])), "unstable"
            break
        times.append(float(base.data.time))
        coms.append(base._compute_com())
        centres.append(centre())
        fields.append(float(info["field_mT"][0]))
        qpos.append(base.data.qpos.copy())
        pitch.append(pitch_deg(base))
        if terminated:
            ended = ("flight" if info.get("flight_terminated")
                     else "pitch_guard" if info.get("pitch_guard") else "terminated")
        if terminated or truncated:
            break
    record = EnvRecord(
        np.array(times),
        np.array(coms),
        np.array(centres),
        np.array(fields),
        np.array(qpos),
        completed,
        warnings,
        np.array(pitch),
        ended,
    )
    return record, env


def metrics_of_record(env: Any, record: EnvRecord) -> dict:
    """The baseline's metrics computed from an env rollout, with crawl()'s / swim()'s
    formulas (displacement over the whole run; per cycle = per paper cycle)."""
    kind = robot_kind(env)
    elapsed = float(record.times_s[-1] - record.times_s[0])
    length_m = env.body_length_m
    if kind == "crawler":
        forward_m = float(record.com_m[-1, 0] - record.com_m[0, 0]) * float(env._direction[0])
        period = paper_profile_of(env).period_s
        cycles = elapsed / period
        out = {
            "speed_mm_s": forward_m / elapsed * 1e3 if elapsed > 0 else 0.0,
            "strain_per_cycle": forward_m / cycles / length_m if cycles > 0 else 0.0,
            "displacement_mm": forward_m * 1e3,
        }
    else:
        dz = float(record.centre_m[-1, 2] - record.centre_m[0, 2]) if len(record.times_s) > 1 else 0.0
        out = {
            "mean_speed_mm_s": dz / elapsed * 1e3 if elapsed > 0 else 0.0,
            "displacement_mm": dz * 1e3,
        }
    for key, value in list(out.items()):
        if not math.isfinite(value):
            out[key] = None
    out.update(duration_s=elapsed, completed=record.completed, warnings=list(record.warnings),
               ended=record.ended)
    # How it moved: a crawl stays within tens of degrees and a few mm off the substrate; a
    # body that flips or tumbles shows here (crawl() and swim() do not report these).
    if len(record.pitch_deg):
        out["pitch_range_deg"] = [float(record.pitch_deg.min()), float(record.pitch_deg.max())]
    out["max_com_height_mm"] = float(np.max(record.com_m[:, 2]) * 1e3)
    return out


def profile_actor(profile: Any, coil_limit_mT: float, dt_s: float):
    """An ``act(obs, t)`` that plays a field profile through the env (midpoint of each
    step, in units of the coil limit)."""

    def act(obs: np.ndarray, t: float) -> np.ndarray:
        value = profile.scalar_mT(t + 0.5 * dt_s) / coil_limit_mT
        return np.array([value])

    return act


# -- saved runs ---------------------------------------------------------------------------


class LoadedPolicy:
    """A saved model (and its observation normalization) as ``act(obs, t)``."""

    def __init__(self, run_dir: str | Path, device: str = "cpu"):
        run_dir = Path(run_dir)
        self.run_dir = run_dir
        self.run_info = read_run_json(run_dir)
        cfg = self.run_info["config"]
        self.env_id: str = cfg["env_id"]
        self.env_kwargs: dict[str, Any] = dict(cfg["env_kwargs"])
        algo = cfg["algo"]
        from stable_baselines3 import PPO, SAC

        cls = {"ppo": PPO, "sac": SAC}[algo]
        self.model = cls.load(run_dir / "model.zip", device=device)
        self.obs_rms = None
        norm = run_dir / "vecnormalize.pkl"
        if norm.is_file():
            import pickle

            with open(norm, "rb") as f:
                vecnorm = pickle.load(f)
            self.obs_rms = vecnorm.obs_rms if vecnorm.norm_obs else None
            self.clip_obs = float(vecnorm.clip_obs)
            self.epsilon = float(vecnorm.epsilon)

    def __call__(self, obs: np.ndarray, t: float = 0.0) -> np.ndarray:
        expected = self.model.observation_space.shape
        if np.shape(obs) != expected:
            raise ValueError(
                f"the env's observation has shape {np.shape(obs)}, the policy in "
                f"{str(self.run_dir)!r} was trained on {expected}: the env (or its preset) "
                "changed since training; retrain, or pass the training env_kwargs"
            )
        if self.obs_rms is not None:
            obs = np.clip(
                (obs - self.obs_rms.mean) / np.sqrt(self.obs_rms.var + self.epsilon),
                -self.clip_obs,
                self.clip_obs,
            )
        action, _ = self.model.predict(obs.astype(np.float32), deterministic=True)
        return action


def read_run_json(run_dir: str | Path) -> dict:
    path = Path(run_dir) / "run.json"
    if not path.is_file():
        raise FileNotFoundError(f"{str(path)!r} does not exist: not a training run folder")
    return json.loads(path.read_text())


def evaluate_policy_and_baseline(
    env_id: str, env_kwargs: dict[str, Any], act, cycles: int | None = None
) -> tuple[dict, EnvRecord, Any]:
    """eval.json's content for ``act`` on the env over ``cycles`` paper cycles (None: the
    robot's default); also the policy's record and the env."""
    probe = make_env(env_id, env_kwargs, reset_noise_scale=0.0).unwrapped
    window_s = eval_duration_s(probe, cycles)
    cycles = eval_cycles_of(probe, cycles)
    probe.close()
    record, env = rollout_in_env(env_id, env_kwargs, act, window_s)
    base = env.unwrapped
    profile = paper_profile_of(base)
    paper_record, _ = rollout_in_env(
        env_id, env_kwargs, profile_actor(profile, base.coil_limit_mT, base.dt), window_s
    )
    result = {
        "policy": metrics_of_record(base, record),
        "baseline": baseline_metrics(base, cycles),
        "baseline_in_env": metrics_of_record(base, paper_record),
        "measurement": {
            "env_id": env_id,
            "env_kwargs": env_kwargs,
            "robot": robot_kind(base),
            "window_s": window_s,
            "paper_cycles": cycles,
            "env_dt_s": base.dt,
            "coil_limit_mT": base.coil_limit_mT,
            "paper_peak_mT": float(profile.peak_abs_mT),
            "policy_peak_mT": float(np.max(np.abs(record.field_mT))),
            "reset_noise_scale": 0.0,
            "paper_profile": paper_profile_record(base),
        },
    }
    return result, record, env


def evaluate_run(run_dir: str | Path, video: bool = False, plot: bool = True) -> dict:
    """Re-evaluate a saved run: rewrite ``eval.json`` (atomically), ``profile.png`` and,
    with ``video``, ``policy.mp4`` and ``baseline.mp4``. The window is run.json's
    ``config.eval_cycles`` (null: the default). Returns eval.json's content."""
    run_dir = Path(run_dir)
    policy = LoadedPolicy(run_dir)
    cycles = policy.run_info["config"].get("eval_cycles")
    result, record, env = evaluate_policy_and_baseline(
        policy.env_id, policy.env_kwargs, policy, cycles
    )
    atomic_write_json(run_dir / "eval.json", result)
    if plot:
        plot_profiles(env.unwrapped, record, run_dir / "profile.png")
    if video:
        render_policy_video(env.unwrapped, record, run_dir / "policy.mp4")
        render_baseline_video(env.unwrapped, run_dir / "baseline.mp4",
                              duration_s=result["measurement"]["window_s"])
    env.close()
    return result


# -- pictures -------------------------------------------------------------------------------


def plot_profiles(env: Any, record: EnvRecord, path: str | Path, optimized: Any = None) -> Path:
    """profile.png: the learned field B(t) over the last paper cycle of the evaluation
    (the steadiest one), beside the paper profile over one cycle (and an optimized
    profile, if given)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    profile = paper_profile_of(env)
    period = profile.period_s
    t_end = float(record.times_s[-1])
    t0 = max(0.0, t_end - period)
    # Row i holds the field of the step (t_{i-1}, t_i]: draw it as a step function.
    sel = np.nonzero(record.times_s >= t0 - 1e-12)[0]
    sel = sel[sel > 0]
    t_steps = np.concatenate([[record.times_s[sel[0] - 1]], record.times_s[sel]]) - t0
    b_steps = np.concatenate([record.field_mT[sel], [record.field_mT[sel[-1]]]])
    t = np.linspace(0.0, period, 400)
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.6), sharey=True)
    axes[0].step(t_steps, b_steps, where="post", color="C0")
    axes[0].set_title(f"learned policy, t = {t0:.2f}-{t_end:.2f} s")
    axes[1].plot(t, profile.samples_mT(t), color="C1", label="paper")
    if optimized is not None:
        axes[1].plot(t, optimized.samples_mT(t * optimized.period_s / period), "--", color="C2",
                     label="optimized (its own period, rescaled)")
        axes[1].legend(loc="best", fontsize=8)
    axes[1].set_title(f"paper profile ({type(profile).__name__})")
    for ax in axes:
        ax.axhline(0.0, color="0.7", lw=0.8)
        ax.axhline(env.coil_limit_mT, color="0.5", ls=":", lw=0.8)
        ax.axhline(-env.coil_limit_mT, color="0.5", ls=":", lw=0.8)
        ax.set_xlabel("time in the cycle (s)")
        ax.set_xlim(0.0, period)
    axes[0].set_ylabel(f"B_{env.field_axes[0]} (mT)")
    fig.suptitle(f"{env.scene.name}: field over one cycle of {period:g} s "
                 f"(coil limit +/-{env.coil_limit_mT:g} mT dotted)", fontsize=10)
    fig.tight_layout()
    path = Path(path)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110)
    plt.close(fig)
    return path


def _subsample(n: int, dt_s: float, fps: float) -> np.ndarray:
    every = max(1, round(1.0 / (fps * dt_s)))
    idx = np.arange(0, n, every)
    if idx[-1] != n - 1:
        idx = np.append(idx, n - 1)
    return idx


def _camera_kwargs(render_trajectory: Any) -> dict:
    """``track=True`` (a camera that follows the robot) where ``render_trajectory`` has it."""
    import inspect

    if "track" in inspect.signature(render_trajectory).parameters:
        return {"track": True}
    # TODO(api11): render_trajectory(..., track=True) comes with branch api11; until it is
    # merged the videos use the fixed default camera (this branch then needs no change).
    return {}


def render_policy_video(
    env: Any, record: EnvRecord, path: str | Path, fps: float = 30.0,
    width: int = 640, height: int = 480,
) -> Path:
    """policy.mp4 of an evaluation rollout (field arrow and label per frame)."""
    from magbots.render import render_trajectory

    idx = _subsample(len(record.times_s), env.dt, fps)
    fields = np.zeros((len(idx), 3))
    fields[:, 2 if env.field_axes[0] == "z" else 0] = record.field_mT[idx] * 1e-3
    texts = [f"policy  t = {record.times_s[i]:.2f} s  B = {record.field_mT[i]:+.1f} mT" for i in idx]
    real_fps = 1.0 / (env.dt * max(1, round(1.0 / (fps * env.dt))))
    return render_trajectory(env.model, record.qpos[idx], path, fps=real_fps,
                             field_frames_T=fields, texts=texts, width=width, height=height,
                             **_camera_kwargs(render_trajectory))


def render_baseline_video(
    env: Any, path: str | Path, fps: float = 30.0, duration_s: float | None = None
) -> Path:
    """baseline.mp4: the paper profile over the evaluation window (Rollout, as crawl())."""
    from magbots.locomotion import Rollout
    from magbots.physics.builder import build
    from magbots.render import render_trajectory

    profile = paper_profile_of(env)
    rollout = Rollout(build(env.scene, env.built.preset), damping_time_s=env.damping_time_s)
    every = max(1, round(1.0 / (fps * rollout.control_dt_s)))
    frames = [rollout.built.model.qpos0.copy()]
    fields = [profile.value(0.0)]
    texts = ["paper profile  t = 0.00 s"]

    def keep(d) -> None:
        frames.append(d.qpos.copy())
        b = rollout.built.field_of(d)
        fields.append(b)
        texts.append(f"paper profile  t = {d.time:.2f} s  B = {1e3 * float(np.sum(b)):+.1f} mT")

    window_s = eval_duration_s(env) if duration_s is None else duration_s
    rollout.run(profile, window_s, record_every=every, on_step=keep)
    return render_trajectory(
        rollout.built.model,
        frames,
        path,
        fps=1.0 / (every * rollout.control_dt_s),
        field_frames_T=fields,
        texts=texts,
        **_camera_kwargs(render_trajectory),
    )


def render_policy_file(
    model_path: str | Path,
    output: str | Path,
    seconds: float | None = None,
    fps: float = 30.0,
    width: int = 640,
    height: int = 480,
) -> dict:
    """``magbots video --policy DIR/model.zip``: a video of a saved policy on its env (the
    run folder's run.json says which env and kwargs). Returns a summary like the video
    command's (path, frames, seconds, completed, warnings)."""
    model_path = Path(model_path)
    if not model_path.is_file():
        raise FileNotFoundError(f"policy {str(model_path)!r} does not exist (DIR/model.zip)")
    policy = LoadedPolicy(model_path.parent)
    record, env = rollout_in_env(policy.env_id, policy.env_kwargs, policy, seconds)
    path = render_policy_video(env.unwrapped, record, output, fps, width, height)
    env.close()
    frames = len(_subsample(len(record.times_s), env.unwrapped.dt, fps))
    return {"path": str(path), "frames": frames, "seconds": float(record.times_s[-1]),
            "completed": record.completed, "warnings": record.warnings}
