"""Raw speed: physics steps/s and real-time factor of every scene, static-solve wall time of
every scene, and the Gymnasium envs' overhead over bare physics.

- physics: ``mujoco.mj_step(model, data, nstep)`` under a 10 mT field (on the scene's
  first field axis) at the scene's own preset, after a short settling run; the real-time
  factor is simulated seconds per wall second on one core (single-threaded MuJoCo).
- statics: one static solve (method auto; magbots.reports_2d.make_solver) at +10 mT from
  flat (2D scenes: along their drive axis), at the scene's own preset (a scene with no
  static equilibrium, e.g. a free swimmer under gravity, says so instead); and, in
  ``statics``, newton against relaxation solve for solve on the 1D chains, the crawler,
  the rings and the lattices (magbots.bench.statics_speed; a lattice's relaxation runs at
  the fast preset with a step cap, see there).
- goals_2d: issue 10's speed goals at the balanced preset, each measured as the process
  CPU time of that work alone (one core) with its wall time beside it: ring-outside's
  17-point sweep -40..+40 mT (goal 30 s), metamaterial-packed's 9-point sweep (2 min) and
  one metamaterial-packed solve from rest at -40 and +40 mT, its slowest (10 s; the
  build and contact geometry before it, ~1 s, are reported apart as ``setup_cpu_s``).
  ``met``: converged at every point and under the goal.
- envs (``magbots.gym``, ids magbots/*): ``env.step`` with a fixed in-range action
  against ``frame_skip`` x ``mj_step`` on the same model and data, each run from the same
  saved state (so both follow one trajectory), measured alternately in one run; the ratio
  env.step / (frame_skip x mj_step) is the env's overhead. Gymnasium's
  Swimmer-v5 is measured the same way in the same run for comparison.
Every time is the best of a few repeats (the machine is shared).
"""

from __future__ import annotations

from collections.abc import Callable

import mujoco
import numpy as np

from magbots.bench import best_wall_s, format_table
from magbots.errors import MagbotsError
from magbots.physics import build
from magbots.reports_2d import make_solver
from magbots.scene import load_scene, scene_names

FIELD_T = 0.01


def _field(scene) -> np.ndarray:
    """10 mT on the scene's last field axis (1D: z), or along a 2D scene's drive axis."""
    if scene.structure.closed:
        from magbots.reports_2d import field_vector_T

        return field_vector_T(scene, FIELD_T * 1e3)
    f = np.zeros(3)
    f[{"x": 0, "z": 2}[scene.field.axes[-1]]] = FIELD_T
    return f


def scene_speed(name: str, steps: int, with_statics: bool = True) -> dict:
    scene = load_scene(name)
    built = build(scene)
    m = built.model
    d = mujoco.MjData(m)
    built.set_field(d, _field(scene))
    mujoco.mj_step(m, d, nstep=50)
    wall = best_wall_s(lambda: mujoco.mj_step(m, d, nstep=steps), repeats=3)
    row = {
        "scene": name,
        "preset": built.preset.name,
        "nv": int(m.nv),
        "timestep_s": float(m.opt.timestep),
        "integrator": built.preset.integrator,
        "steps_per_s": steps / wall,
        "realtime_factor": steps * m.opt.timestep / wall,
        "finite": bool(np.isfinite(d.qpos).all()),
    }
    if with_statics:
        try:
            solver = make_solver(built)
        except MagbotsError as e:  # e.g. a free swimmer under gravity has no equilibrium
            row["static_note"] = str(e)
            return row
        r = solver.solve(_field(scene))
        row.update({"static_wall_s": r.wall_s, "static_converged": r.converged, "static_steps": r.steps,
                    "static_method": r.method})
    return row


def env_overhead(env_id: str, steps: int, **env_kwargs: object) -> dict:
    """env.step against frame_skip x mj_step on the same model, from the same saved state
    (so both follow the same trajectory), alternating, best of 3. ``env_kwargs`` go to
    gym.make (e.g. segment_shape="capsule") and are named in the row's ``env``."""
    import gymnasium as gym

    env = gym.make(env_id, max_episode_steps=10**9, **env_kwargs)  # no truncation inside a timing
    env.reset(seed=0)
    raw = env.unwrapped
    m, d, skip = raw.model, raw.data, int(raw.frame_skip)
    action = np.asarray(0.5 * env.action_space.high, dtype=env.action_space.dtype)
    env.step(action)  # ctrl now holds the action's field
    spec = mujoco.mjtState.mjSTATE_INTEGRATION
    state = np.empty(mujoco.mj_stateSize(m, spec))
    mujoco.mj_getState(m, d, state, spec)

    def restore() -> None:
        mujoco.mj_setState(m, d, state, spec)
        mujoco.mj_forward(m, d)

    done = {"steps": steps, "terminated": False}

    def env_steps() -> None:
        for i in range(steps):
            _, _, terminated, truncated, _ = env.step(action)
            if terminated or truncated:  # e.g. an env that stops an unstable episode
                done.update(steps=i + 1, terminated=True)
                break

    t_env, t_bare = float("inf"), float("inf")
    for _ in range(3):
        restore()
        t_env = min(t_env, best_wall_s(env_steps, 1) / done["steps"])
        restore()
        n = done["steps"]
        t_bare = min(t_bare, best_wall_s(lambda n=n: _bare(m, d, skip, n), 1) / n)
    finite = bool(np.isfinite(d.qpos).all())
    env.close()
    label = env_id + "".join(f" ({k}={v})" for k, v in env_kwargs.items())
    return {
        "env": label,
        "env_id": env_id,
        "env_kwargs": dict(env_kwargs),
        "frame_skip": skip,
        "timestep_s": float(m.opt.timestep),
        "nv": int(m.nv),
        "env_steps_per_s": 1.0 / t_env,
        "physics_steps_per_s": skip / t_bare,
        "ratio": t_env / t_bare,
        "realtime_factor": skip * m.opt.timestep / t_env,
        "finite": finite,
        "env_terminated_early": done["terminated"],
        "steps_timed": done["steps"],
    }


def _bare(m: mujoco.MjModel, d: mujoco.MjData, skip: int, n: int) -> None:
    """What env.step does to the physics: one mj_step(model, data, frame_skip) per step."""
    for _ in range(n):
        mujoco.mj_step(m, d, skip)


#: issue 10's speed goals (goals_2d): (goal, kind, scene, sweep steps or solve field in mT,
#: goal in CPU s)
GOALS_2D = (
    ("17-point sweep -40..+40 mT", "sweep", "ring-outside", 16, 30.0),
    ("9-point sweep -40..+40 mT", "sweep", "metamaterial-packed", 8, 120.0),
    ("one solve from rest at -40 mT", "solve", "metamaterial-packed", -40.0, 10.0),
    ("one solve from rest at +40 mT", "solve", "metamaterial-packed", 40.0, 10.0),
)


def goal_2d(goal: str, kind: str, scene: str, value: float, goal_s: float,
            preset: str = "balanced") -> dict:
    """One of GOALS_2D measured (see the module docstring): a sweep's ``value`` is its
    steps, a solve's its field (mT)."""
    import time

    from magbots import api
    from magbots.reports_2d import field_vector_T

    row = {"goal": goal, "kind": kind, "scene": scene, "preset": preset, "goal_s": goal_s}
    if kind == "sweep":
        t_cpu, t_wall = time.process_time(), time.perf_counter()
        points = api.sweep(scene, -40.0, 40.0, int(value), preset=preset).points
        row["cpu_s"], row["wall_s"] = time.process_time() - t_cpu, time.perf_counter() - t_wall
        row["points"], row["converged"] = len(points), all(p["converged"] for p in points)
    else:
        t_cpu = time.process_time()
        built = build(load_scene(scene), preset)
        solver = make_solver(built)
        row["setup_cpu_s"] = time.process_time() - t_cpu
        t_cpu, t_wall = time.process_time(), time.perf_counter()
        result = solver.solve(field_vector_T(built.scene, value))
        row["cpu_s"], row["wall_s"] = time.process_time() - t_cpu, time.perf_counter() - t_wall
        row["converged"], row["method"] = bool(result.converged), result.method
    row["met"] = bool(row["converged"] and row["cpu_s"] < goal_s)
    return row


def run_speed(quick: bool = False, progress: Callable[[str], None] = lambda _m: None) -> dict:
    steps = 500 if quick else 3000
    notes = []
    scenes = []
    for name in scene_names():
        progress(f"scene {name}")
        try:
            scenes.append(scene_speed(name, steps, with_statics=not quick))
        except Exception as e:
            notes.append(f"scene {name}: {type(e).__name__}: {e}")
    envs = []
    try:
        import magbots.gym

        ids = list(magbots.gym.ENV_IDS)
    except ImportError as e:
        ids = []
        notes.append(f"magbots.gym not available ({e}): env rows skipped")
    env_steps = 100 if quick else 300
    runs: list[tuple[str, dict]] = [(i, {}) for i in ids]
    if "magbots/Crawler-v0" in ids:  # the capsule chain beside the box one (docs/dynamics.md)
        runs.append(("magbots/Crawler-v0", {"segment_shape": "capsule"}))
    for env_id, kwargs in [*runs, ("Swimmer-v5", {})]:
        progress(f"env {env_id} {kwargs or ''}")
        try:
            envs.append(env_overhead(env_id, env_steps, **kwargs))
        except Exception as e:
            notes.append(f"env {env_id} {kwargs or ''}: {type(e).__name__}: {e}")
    statics: list[dict] = []
    goals: list[dict] = []
    if not quick:
        from magbots.bench import statics_speed

        statics, static_notes = statics_speed.run(progress=progress)
        notes += static_notes
        for spec in GOALS_2D:
            progress(f"goal {spec[2]}: {spec[0]}")
            goals.append(goal_2d(*spec))
    return {"scenes": scenes, "envs": envs, "statics": statics, "goals_2d": goals, "notes": notes}


def table(result: dict) -> str:
    s = format_table(
        result["scenes"],
        [
            ("scene", "scene", "s"),
            ("preset", "preset", "s"),
            ("nv", "nv", "d"),
            ("timestep_s", "dt_s", ".1e"),
            ("steps_per_s", "steps/s", ".0f"),
            ("realtime_factor", "realtime x", ".2f"),
            ("static_wall_s", "static solve s", ".3f"),
            ("static_converged", "converged", ""),
        ],
    )
    e = format_table(
        result["envs"],
        [
            ("env", "env", "s"),
            ("frame_skip", "frame_skip", "d"),
            ("env_steps_per_s", "env steps/s", ".0f"),
            ("physics_steps_per_s", "physics steps/s", ".0f"),
            ("ratio", "env/(skip x mj_step)", ".3f"),
            ("realtime_factor", "realtime x", ".2f"),
        ],
    )
    statics = [
        f"note: {r['scene']}: no static solve ({r['static_note']})"
        for r in result["scenes"]
        if r.get("static_note")
    ]
    compared = []
    if result.get("statics"):
        from magbots.bench import statics_speed

        compared = ["", "static solve, newton against relaxation (same run):",
                    statics_speed.table(result["statics"])]
    goals = []
    if result.get("goals_2d"):
        goals = ["", "issue 10's speed goals (balanced; CPU s of that work alone, one core):",
                 goals_table(result["goals_2d"])]
    return "\n".join([s, *statics, *compared, *goals, "", e,
                      *(f"note: {n}" for n in result["notes"])])


def goals_table(rows: list[dict]) -> str:
    return format_table(rows, [
        ("scene", "scene", "s"),
        ("goal", "goal", "s"),
        ("cpu_s", "CPU s", ".1f"),
        ("wall_s", "wall s", ".1f"),
        ("setup_cpu_s", "setup CPU s", ".1f"),
        ("goal_s", "goal s", ".0f"),
        ("converged", "converged", ""),
        ("met", "met", ""),
    ])


#: The issue's target for env.step / (frame_skip x mj_step).
ENV_OVERHEAD_TARGET = 1.15


def plot(result: dict, path) -> None:
    """Physics steps/s per scene, and each env's overhead ratio against the target; atomic."""
    from magbots.bench import figure

    with figure(path, n_panels=2, size=(5.6, 4.2)) as (ax_s, ax_e):
        scenes = result["scenes"]
        names = [f"{r['scene']} ({r['preset']})" for r in scenes]
        ax_s.barh(names, [r["steps_per_s"] for r in scenes], color="C0")
        ax_s.set_xscale("log")
        ax_s.invert_yaxis()
        ax_s.set_xlabel("physics steps / s (log)")
        ax_s.set_title("raw mj_step speed per scene", fontsize=10)
        for i, r in enumerate(scenes):
            label = f" {r['realtime_factor']:.2g}x real time"
            ax_s.annotate(label, (r["steps_per_s"], i), va="center", fontsize=7)
        envs = result["envs"]
        colors = ["0.55" if not r["env"].startswith("magbots/") else "C0" for r in envs]
        ax_e.barh([r["env"] for r in envs], [r["ratio"] for r in envs], color=colors)
        ax_e.axvline(ENV_OVERHEAD_TARGET, ls=":", color="C3", label=f"target {ENV_OVERHEAD_TARGET}")
        ax_e.axvline(1.0, lw=0.8, color="0.3")
        ax_e.invert_yaxis()
        ax_e.set_xlabel("env.step / (frame_skip x mj_step)")
        ax_e.set_title("env overhead (grey: Gymnasium's own)", fontsize=10)
        ax_e.legend(fontsize=8, loc="lower right")


# -- MuJoCo Warp batches (issue 13; the optional extra .[gpu]) ---------------------------------

#: Scenes and world counts of the batch speed table; on Warp's CPU device the list stops
#: where one measurement would exceed WARP_CPU_BUDGET_S.
WARP_SCENES = ("crawler", "frog-swimmer")
WARP_NWORLDS = (1, 4, 16, 64, 256, 1024, 4096, 8192)
WARP_CPU_BUDGET_S = 20.0


def _mujoco_c_rates(built, steps: int, nworld: int) -> dict:
    """World-steps/s of MuJoCo C on one core (mj_step) and of ``mujoco.rollout`` with one
    thread per CPU over ``nworld`` copies, the same model and field."""
    import os

    from mujoco import rollout

    m = built.model
    d = mujoco.MjData(m)
    built.set_field(d, _field(built.scene))
    mujoco.mj_step(m, d, nstep=20)
    one = steps / best_wall_s(lambda: mujoco.mj_step(m, d, nstep=steps), repeats=2)
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    state = np.empty(mujoco.mj_stateSize(m, spec))
    mujoco.mj_getState(m, d, state, spec)
    nthread = os.cpu_count() or 1
    datas = [mujoco.MjData(m) for _ in range(nthread)]
    ctrl = np.tile(d.ctrl, (nworld, 1, 1))
    init = np.tile(state, (nworld, 1))
    n = max(2, steps // max(1, nworld // nthread))
    wall = best_wall_s(lambda: rollout.rollout(m, datas, init, ctrl, nstep=n), repeats=2)
    return {"mujoco_c_one_core": one, "rollout_threads": nthread, "rollout": nworld * n / wall}


def warp_speed(name: str, nworlds=WARP_NWORLDS, steps: int = 20, device: str | None = None,
               progress: Callable[[str], None] = lambda _m: None) -> list[dict]:
    """World-steps/s of one scene's batch against nworld, beside MuJoCo C (one core) and
    ``mujoco.rollout`` (threads) over as many worlds, all in this process, 10 mT field, the
    env's joint damping. On the CPU device it stops once a measurement costs more than
    WARP_CPU_BUDGET_S (said in the row's ``stopped``)."""
    import time

    import torch

    from magbots.batch.sim import BatchSim
    from magbots.locomotion import DEFAULT_DAMPING_TIME_S, apply_joint_damping

    built = build(load_scene(name))
    apply_joint_damping(built, DEFAULT_DAMPING_TIME_S)
    rows = []
    for nworld in nworlds:
        progress(f"warp {name} nworld={nworld}")
        sim = BatchSim(built, nworld, device=device)
        field = torch.zeros((nworld, len(built.scene.field.axes)), device=sim.torch_device)
        field[:, -1] = FIELD_T
        sim.set_field_T(field)
        sim.step(2)  # compile / warm up
        start = time.perf_counter()
        sim.step(1)
        one_step_s = time.perf_counter() - start
        n = max(2, min(steps, int(WARP_CPU_BUDGET_S / 2 / max(one_step_s, 1e-9)))) if sim.on_cpu else steps
        wall = best_wall_s(lambda n=n, sim=sim: sim.step(n), repeats=2)
        health = sim.health()
        row = {"scene": name, "nworld": nworld, "device": sim.device, "steps_timed": n,
               "warp_world_steps_per_s": nworld * n / wall,
               "unstable_worlds": int(health["unstable"].sum()),
               "nconmax": sim.buffers.nconmax, "njmax": sim.buffers.njmax}
        row.update(_mujoco_c_rates(built, max(n, 200), nworld))
        rows.append(row)
        if sim.on_cpu and 2 * wall > WARP_CPU_BUDGET_S:
            row["stopped"] = f"larger nworld skipped: {wall:.1f} s per measurement on the CPU device"
            break
    return rows


def run_warp_speed(quick: bool = False, device: str | None = None,
                   progress: Callable[[str], None] = lambda _m: None) -> dict:
    """The batch table of ``magbots bench speed --warp`` for WARP_SCENES."""
    nworlds = (1, 4) if quick else WARP_NWORLDS
    rows, notes = [], []
    for name in WARP_SCENES:
        try:
            rows.extend(warp_speed(name, nworlds, steps=5 if quick else 20, device=device,
                                   progress=progress))
        except ImportError as e:
            notes.append(f"warp rows skipped: {e}")
            break
    gpu = any(not r["device"].startswith("cpu") for r in rows)
    if not gpu:
        notes.append("GPU: not measured, no GPU was available (Warp's CPU device only)")
    return {"rows": rows, "notes": notes}


def warp_table(result: dict) -> str:
    t = format_table(
        result["rows"],
        [
            ("scene", "scene", "s"),
            ("device", "device", "s"),
            ("nworld", "nworld", "d"),
            ("warp_world_steps_per_s", "warp world-steps/s", ".0f"),
            ("mujoco_c_one_core", "C 1 core steps/s", ".0f"),
            ("rollout", "rollout world-steps/s", ".0f"),
            ("rollout_threads", "threads", "d"),
        ],
    )
    return "\n".join([t, *(f"note: {n}" for n in result["notes"])])
