"""A cheap, strong baseline beside RL: the paper's profile family optimized directly.

The crawler's family is :class:`magbots.profiles.CrawlerCycle` (peak, frequency, storage
and moving ramp shares, recovery pulse height and share), the swimmer's
:class:`magbots.profiles.SwimmerCycle` (thrust and power fields, period, the two thrust
shares, the ramp share). The objective is the speed eval.json reports for the baseline
(``speed_mm_s`` / ``mean_speed_mm_s``), measured by the same functions
(:func:`magbots.training.evaluate.baseline_result`, i.e. ``crawl()`` / ``swim()``) on the
same env (scene, preset, damping) and within the same field limit: every field bound is
the env's ``coil_limit_mT``.

The window is kept near the evaluation's (5 s for the crawler, 2.45 s for the swimmer):
the number of cycles is ``max(1, round(window * frequency))``, so a fast gait is not
measured over a shorter start-up. The same coils as well: a profile steeper than the
env's ``field_slew_mT_per_s`` (which the policy's field obeys) is rejected. Shares that
add up to more than the cycle are scaled
down to fill it (a smooth map, so the optimizer needs no constraint). The optimizer is
scipy's ``differential_evolution`` (default; population ``popsize`` x the number of
parameters, ``maxiter`` generations, no gradient polish) or Nelder-Mead from the paper
profile (``maxfev`` evaluations). A run whose simulation went unstable scores
-inf (not kept).
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from magbots.errors import InputError

METHODS = ("de", "nelder-mead")


@dataclass(frozen=True)
class Param:
    """One optimized parameter: its name (a profile field), bounds and unit."""

    name: str
    lo: float
    hi: float
    unit: str


def parameter_space(kind: str, coil_limit_mT: float) -> list[Param]:
    if kind == "crawler":
        return [
            Param("peak_mT", 0.2 * coil_limit_mT, coil_limit_mT, "mT"),
            Param("frequency_hz", 0.5, 6.0, "Hz"),
            Param("storage_share", 0.05, 0.9, "1"),
            Param("moving_share", 0.03, 0.9, "1"),
            Param("recovery_mT", 0.0, coil_limit_mT, "mT"),
            Param("recovery_share", 0.0, 0.5, "1"),
        ]
    if kind == "swimmer":
        return [
            Param("thrust_mT", 0.0, coil_limit_mT, "mT"),
            Param("power_mT", 0.2 * coil_limit_mT, coil_limit_mT, "mT"),
            Param("period_s", 0.1, 1.0, "s"),
            Param("negative_thrust_share", 0.05, 0.9, "1"),
            Param("positive_thrust_share", 0.05, 0.9, "1"),
            Param("ramp_share", 0.0, 0.5, "1"),
        ]
    raise InputError("kind", kind, '"crawler" or "swimmer"')


def make_profile(env: Any, overrides: dict[str, float]):
    """The profile object of a parameter set on this env (the paper's, overridden)."""
    from magbots.profiles import paper_profile
    from magbots.training.evaluate import paper_profile_of

    sign = getattr(paper_profile_of(env), "sign", None)
    extra = {} if sign is None else {"sign": sign}
    return paper_profile(env.scene.name, **overrides, **extra)


def max_slew_mT_per_s(profile: Any, samples: int = 4000) -> float:
    """The profile's steepest field change over one period (mT/s), sampled."""
    t = np.linspace(0.0, profile.period_s, samples + 1)
    return float(np.max(np.abs(np.diff(profile.samples_mT(t)))) / (t[1] - t[0]))


def gait_of(env: Any, profile: Any, duration_s: float) -> dict[str, Any]:
    """How the body moves under ``profile`` with crawl()'s rollout (same model, damping and
    control step), for the gait check: ``pitch_range_deg`` (min, max; (0, 0) for a clamped
    root), ``max_com_height_mm`` (the centre of mass above z = 0, every 5 ms) and, for the
    crawlers, ``max_flight_height_mm`` (the body's lowest point above the floor, every
    physics step: the envs' ``info["flight_height_mm"]``, read the same way)."""
    from magbots.gym.crawler import LowestPoint
    from magbots.locomotion import Rollout
    from magbots.physics.builder import build

    q = env._pitch_qpos
    rollout = Rollout(build(env.scene, env.built.preset), damping_time_s=env.damping_time_s)
    geoms = getattr(env, "_segment_geoms", None)
    lowest = (LowestPoint(rollout.built.model, rollout.data, geoms)
              if geoms is not None and len(geoms) else None)
    pitch: list[float] = [0.0]
    flight: list[float] = [-math.inf]

    def on_step(d) -> None:
        if q >= 0:
            pitch.append(d.qpos[q])
        if lowest is not None:
            flight.append(lowest())

    result = rollout.run(profile, duration_s, record_every=5,
                         on_step=on_step if q >= 0 or lowest is not None else None)
    out = {"pitch_range_deg": [math.degrees(min(pitch)), math.degrees(max(pitch))],
           "max_com_height_mm": float(np.max(result.com_m[:, 2]) * 1e3)}
    if lowest is not None:
        out["max_flight_height_mm"] = max(flight) * 1e3
    return out


def pitch_range_deg(env: Any, profile: Any, duration_s: float) -> tuple[float, float]:
    """The body pitch range (deg) under ``profile`` (see :func:`gait_of`)."""
    lo, hi = gait_of(env, profile, duration_s)["pitch_range_deg"]
    return (lo, hi)


def gait_violation(
    gait: dict[str, Any], max_pitch_deg: float | None, max_com_height_mm: float | None,
    max_flight_height_mm: float | None = None,
) -> str | None:
    """Why a gait is not a crawl under the checks (None: it passes)."""
    lo, hi = gait["pitch_range_deg"]
    if max_pitch_deg is not None and max(abs(lo), abs(hi)) > max_pitch_deg:
        return f"pitch {lo:.0f}..{hi:.0f} deg: not a crawl"
    height = gait["max_com_height_mm"]
    if max_com_height_mm is not None and height > max_com_height_mm:
        return f"centre of mass up to {height:.1f} mm > {max_com_height_mm:g} mm: it flies"
    if max_flight_height_mm is not None:
        flight = gait.get("max_flight_height_mm")
        if flight is None:
            raise InputError("max_flight_height_mm", max_flight_height_mm,
                             "None for a robot without a floor (the crawlers have one)")
        if flight > max_flight_height_mm:
            return f"lowest point up to {flight:.1f} mm > {max_flight_height_mm:g} mm: it flies"
    return None


def _shares_fit(values: dict[str, float], names: tuple[str, ...]) -> None:
    total = sum(values[n] for n in names)
    if total > 1.0:
        for n in names:
            values[n] /= total * (1.0 + 1e-9)


def profile_overrides(kind: str, x: np.ndarray, space: list[Param]) -> dict[str, float]:
    """The optimizer's vector as profile keyword arguments (shares scaled to fit)."""
    values = {p.name: float(np.clip(v, p.lo, p.hi)) for p, v in zip(space, x, strict=True)}
    if kind == "crawler":
        _shares_fit(values, ("storage_share", "moving_share", "recovery_share"))
    else:
        _shares_fit(values, ("negative_thrust_share", "positive_thrust_share"))
    return values


def paper_vector(kind: str, env: Any, space: list[Param]) -> np.ndarray:
    from magbots.training.evaluate import paper_profile_of

    profile = paper_profile_of(env)
    return np.array([float(getattr(profile, p.name)) for p in space])


def speed_key(kind: str) -> str:
    return "speed_mm_s" if kind == "crawler" else "mean_speed_mm_s"


def evaluate_overrides(env: Any, kind: str, overrides: dict[str, float], window_s: float) -> dict:
    """The baseline measurement of one parameter set over about ``window_s``."""
    from magbots.training.evaluate import baseline_result

    if kind == "crawler":
        cycles = max(1, round(window_s * overrides["frequency_hz"]))
    else:
        cycles = max(1, round(window_s / overrides["period_s"]))
    return baseline_result(env, cycles=cycles, **overrides)


def optimize(
    env_id: str,
    env_kwargs: dict[str, Any] | None = None,
    method: str = "de",
    maxiter: int = 4,
    popsize: int = 5,
    maxfev: int = 80,
    seed: int = 0,
    log: Any = None,
    time_limit_s: float | None = None,
    checkpoint: str | None = None,
    max_pitch_deg: float | None = None,
    max_com_height_mm: float | None = None,
    max_flight_height_mm: float | None = None,
    window_cycles: int | None = None,
    variant: str | None = None,
) -> dict:
    """Optimize the paper profile's parameters on the env for its speed metric, along the
    env's rewarded direction (a crawler with ``forward_direction = -1``: crawl()'s speed
    with its sign flipped; ``best``'s speed is that, its ``result`` crawl()'s own output).

    Returns a JSON-able dict: ``best`` (parameters and the full crawl()/swim() result),
    ``paper`` (the paper profile's result over the same window), ``space``, ``method``,
    ``evaluations``, ``wall_s``, ``history`` (every evaluation: parameters and speed).
    ``log(text)`` (e.g. print) gets one line per improvement. With ``time_limit_s`` the
    search stops after that much wall time (``stopped`` says so) and returns the best so
    far; with ``checkpoint`` (a JSON path) the result so far is rewritten at every
    improvement, so an interrupted search leaves its best behind. With ``max_pitch_deg``
    (the policy's gait guard) a candidate that would become the best is first rolled out
    once more to check that the body pitch stays within +/- that; one that does not (it
    hops or tumbles rather than crawls) is rejected; likewise with ``max_com_height_mm``
    (a gait whose centre of mass rises above that, mm, flies rather than crawls) and with
    ``max_flight_height_mm`` (the crawl-keeping variant's check, the env's flight
    termination: the body's lowest point above the floor, mm). ``window_cycles``: paper
    cycles in the window (None: the evaluation's,
    :data:`~magbots.training.evaluate.EVAL_CYCLES`; smoke runs use 1).
    ``variant`` is only recorded (the caller has merged its env kwargs and checks).
    """
    from scipy.optimize import differential_evolution, minimize

    from magbots.io import atomic_write_json
    from magbots.training.evaluate import EVAL_CYCLES, make_env, paper_profile_of, robot_kind
    from magbots.training.run import git_state

    git = git_state()

    if method not in METHODS:
        raise InputError("method", method, ", ".join(METHODS))
    env = make_env(env_id, env_kwargs or {}, reset_noise_scale=0.0).unwrapped
    kind = robot_kind(env)
    space = parameter_space(kind, env.coil_limit_mT)
    cycles = EVAL_CYCLES[kind] if window_cycles is None else int(window_cycles)
    window_s = cycles * paper_profile_of(env).period_s
    key = speed_key(kind)
    history: list[dict[str, Any]] = []
    best: dict[str, Any] = {"speed": -math.inf}
    start = time.perf_counter()

    slew_limit = float(getattr(env, "field_slew_mT_per_s", math.inf))
    # crawl() measures along the scene's forward; the env may reward the other way
    direction = int(getattr(env, "forward_direction", 1)) if kind == "crawler" else 1

    def objective(x: np.ndarray) -> float:
        if time_limit_s is not None and time.perf_counter() - start > time_limit_s:
            raise _Stop
        ov = profile_overrides(kind, np.asarray(x), space)
        slew = max_slew_mT_per_s(make_profile(env, ov))
        if slew > slew_limit * 1.001:  # the env's coils could not follow it: not allowed
            history.append({"params": ov, "speed": None, "error": f"slew {slew:.0f} mT/s"})
            return 1e6 + slew / slew_limit
        try:
            r = evaluate_overrides(env, kind, ov, window_s)
        except InputError as e:  # e.g. a profile outside the scene's limits: not allowed
            history.append({"params": ov, "speed": None, "error": str(e)})
            return 1e6
        speed = direction * r[key] if r["completed"] and r[key] is not None else -math.inf
        entry: dict[str, Any] = {"params": ov, "speed": speed if math.isfinite(speed) else None}
        history.append(entry)
        gait = None
        checked = (max_pitch_deg is not None or max_com_height_mm is not None
                   or max_flight_height_mm is not None)
        if speed > best["speed"] and checked:
            gait = gait_of(env, make_profile(env, ov), r["duration_s"])
            entry.update(gait)
            why = gait_violation(gait, max_pitch_deg, max_com_height_mm, max_flight_height_mm)
            if why is not None:
                entry["error"] = why
                return 1e6
        if speed > best["speed"]:
            best.update(speed=speed, params=ov, result=r, gait=gait)
            if log is not None:
                log(f"[{len(history)}] {key} = {speed:.3f}: "
                    + ", ".join(f"{k}={v:.4g}" for k, v in ov.items()))
            if checkpoint is not None:
                atomic_write_json(checkpoint, result(stopped="running"))
        return -speed if math.isfinite(speed) else 1e6

    x0 = paper_vector(kind, env, space)
    paper: dict[str, Any] = {}

    sign = getattr(paper_profile_of(env), "sign", None)

    def result(stopped: str) -> dict:
        gait = best.get("gait") or {}
        return {
            "env_id": env_id,
            "env_kwargs": dict(env_kwargs or {}),
            "variant": variant,
            **git,
            "robot": kind,
            "metric": key,
            "window_s": window_s,
            "coil_limit_mT": env.coil_limit_mT,
            "field_slew_mT_per_s": slew_limit if math.isfinite(slew_limit) else None,
            "method": method,
            "settings": {"maxiter": maxiter, "popsize": popsize, "maxfev": maxfev, "seed": seed,
                         "time_limit_s": time_limit_s},
            "stopped": stopped,
            "space": [asdict(p) for p in space],
            "paper": {"params": profile_overrides(kind, x0, space), "result": paper,
                      key: direction * paper[key] if paper.get(key) is not None else None},
            "max_pitch_deg": max_pitch_deg,
            "max_com_height_mm": max_com_height_mm,
            "max_flight_height_mm": max_flight_height_mm,
            "profile_sign": sign,
            "direction": direction,
            "best": {"params": best.get("params"), "result": best.get("result"),
                     "pitch_range_deg": gait.get("pitch_range_deg"),
                     "max_com_height_mm": gait.get("max_com_height_mm"),
                     "max_flight_height_mm": gait.get("max_flight_height_mm"),
                     key: best["speed"] if math.isfinite(best["speed"]) else None},
            "evaluations": len(history),
            "wall_s": time.perf_counter() - start,
            "history": history,
        }

    objective(x0)  # the paper profile itself is the first candidate (and the window's)
    paper.update(best.get("result") or {})
    bounds = [(p.lo, p.hi) for p in space]
    x0_in = np.clip(x0, [b[0] for b in bounds], [b[1] for b in bounds])
    stopped = "converged or budget spent"
    try:
        if method == "de":
            differential_evolution(
                objective, bounds, maxiter=maxiter, popsize=popsize, seed=seed, polish=False,
                init="latinhypercube", tol=0.0, x0=x0_in,
            )
        else:
            minimize(objective, x0_in, method="Nelder-Mead", bounds=bounds,
                     options={"maxfev": maxfev, "xatol": 1e-3, "fatol": 1e-3})
    except _Stop:
        stopped = f"time limit {time_limit_s:g} s"
    out = result(stopped)
    if checkpoint is not None:
        atomic_write_json(checkpoint, out)
    return out


class _Stop(Exception):
    """Raised inside the objective when the time limit is spent."""


def best_profile(result: dict):
    """The optimized profile object of an :func:`optimize` result (for plots, videos)."""
    from magbots.profiles import CrawlerCycle, SwimmerCycle, paper_profile

    params = result["best"]["params"]
    if result["robot"] == "crawler":
        sign = result.get("profile_sign")  # the sign optimized (older files: the scene's)
        if sign is None:
            sign = paper_profile(result["best"]["result"]["scene"]).sign  # type: ignore[attr-defined]
        return CrawlerCycle(sign=sign, **params)
    from magbots.swimming import swimmer_profile

    assert isinstance(swimmer_profile(), SwimmerCycle)
    return swimmer_profile(**params)
