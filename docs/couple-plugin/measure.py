"""The measurement behind docs/dynamics.md's "a cheaper exact couple" (issue 12): the
crawler's m x B through a C passive-force plugin (magnetic_couple.c, beside this file)
against the shipped site-actuator couples, on the same states and the same controls.

    python docs/couple-plugin/measure.py [--steps 300] [--repeats 5]

It compiles the plugin with the system C compiler ($CC, else cc / gcc / clang) into a
temporary directory, builds Crawler-v0 (balanced preset, the env's defaults), and a second
model from the same spec with the couple actuators and their sites removed and the plugin
added (one zero-gear carrier actuator per field axis keeps ctrl = B_axis in tesla). Then:

1. exactness: over a rollout of random actions, at every env step, both models' magnetic
   generalized force at the actuator model's state (actuators: moment^T actuator_force of
   the couples; plugin: the change it makes to qfrc_passive), max |difference| / max |force|;
   and the two trajectories under the same controls, beside the actuator model's own
   trajectory with the field 1 ulp larger (how far rounding alone carries it); and 400
   steps under each of MuJoCo's five integrators.
2. cost at fixed states (mj_forward on the recorded states: no trajectory effect), with
   contact and with contact disabled: actuators, plugin, and no couple at all (the plugin
   model at B = 0: no implementation of the couple can be cheaper).
3. the env step: env.step (actuators) against frame_skip x mj_step of each model along the
   env's own trajectory (its controls recorded per physics call and replayed), under
   `magbots bench speed`'s fixed action (0.5 x the coil limit, from the state after one
   step) and under uniform random actions. The plugin env's step is estimated as the
   actuator env's Python overhead (env.step minus its physics) plus the plugin's physics.
CPU time (time.process_time), best of --repeats, interleaved. Prints one JSON object.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import tempfile
import time
from pathlib import Path

import gymnasium as gym
import mujoco
import numpy as np

import magbots.gym  # noqa: F401  (registers the ids)
from magbots.physics.magnetic import FIELD_FRAME_SITE

HERE = Path(__file__).parent
PLUGIN = "magbots.magnetic_couple"
AXES = "xyz"


def compile_plugin(out_dir: Path) -> Path:
    cc = os.environ.get("CC") or shutil.which("cc") or shutil.which("gcc") or shutil.which("clang")
    if not cc:
        raise SystemExit("no C compiler: set $CC or install gcc / clang")
    mj = Path(mujoco.__file__).parent
    lib = next(iter(sorted(mj.glob("libmujoco.so*")) + sorted(mj.glob("libmujoco*.dylib"))))
    out = out_dir / "magnetic_couple.so"
    subprocess.run([cc, "-O2", "-shared", "-fPIC", f"-I{mj / 'include'}", str(HERE / "magnetic_couple.c"),
                    str(lib), f"-Wl,-rpath,{mj}", "-o", str(out)], check=True)
    return out


def plugin_model(built, model: mujoco.MjModel, moment_scale: float = 1.0):
    """The built spec with the couples replaced by the plugin: (plugin model, for each of its
    actuators the actuator model's actuator whose ctrl it takes, the couple actuators' ids).
    ``moment_scale`` scales the plugin's moments (1: the same as the actuators')."""
    spec = built.spec.copy()
    couple = np.concatenate([np.asarray(v, dtype=int) for v in built.field_actuators.values()])
    for i in couple:
        spec.delete(spec.actuator(model.actuator(int(i)).name))
    for site in {model.site(int(model.actuator_trnid[i, 0])).name for i in couple}:
        spec.delete(spec.site(site))
    carriers = []
    for axis in AXES:
        if axis in built.field_actuators:
            spec.add_actuator(name=f"field_B{axis}_T", trntype=mujoco.mjtTrn.mjTRN_SITE,
                              target=FIELD_FRAME_SITE, gear=[0.0] * 6, ctrllimited=False)
            carriers.append(f"field_B{axis}_T")
        else:
            carriers.append("-")
    segments = [s for s in built.segments if np.linalg.norm(s.moment_body_Am2) > 0]
    spec.activate_plugin(PLUGIN)
    plugin = spec.add_plugin(name="magnetic_couple", plugin_name=PLUGIN, active=True)
    plugin.config = {
        "bodies": " ".join(model.body(s.body_id).name for s in segments),
        "moments": " ".join(repr(float(moment_scale * v)) for s in segments for v in s.moment_body_Am2),
        "field": " ".join(carriers),
    }
    m2 = spec.compile()
    m2.dof_damping[:] = model.dof_damping  # the env's joint damping (set after compiling)
    # ctrl of the plugin model from the actuator model's: same actuator by name, carriers from
    # the first couple actuator of their axis
    source = np.empty(m2.nu, dtype=int)
    for j in range(m2.nu):
        name = m2.actuator(j).name
        if name.startswith("field_B") and name.endswith("_T"):
            source[j] = int(built.field_actuators[name[len("field_B")]][0])
        else:
            source[j] = model.actuator(name).id
    return m2, source, couple


def magnetic_qfrc(model, data, couple) -> np.ndarray:
    moment = np.zeros((model.nu, model.nv))
    mujoco.mju_sparse2dense(moment, data.actuator_moment, data.moment_rownnz, data.moment_rowadr,
                            data.moment_colind)
    return moment[couple].T @ data.actuator_force[couple]


def mirror(d, d2, source, ctrl=None) -> None:
    """The actuator model's state (and ctrl, or ``ctrl``) into the plugin model's data."""
    d2.qpos[:], d2.qvel[:], d2.act[:], d2.time = d.qpos, d.qvel, d.act, d.time
    d2.ctrl[:] = (d.ctrl if ctrl is None else ctrl)[source]


def force_diff(m, d, m2, d2, source, couple) -> tuple[float, float]:
    """At the actuator model's current state: max |plugin - actuators| of the magnetic
    generalized force, and max |actuators'| (N m)."""
    mujoco.mj_forward(m, d)
    mirror(d, d2, source)
    mujoco.mj_forward(m2, d2)
    q_act = magnetic_qfrc(m, d, couple)
    q_plug = d2.qfrc_passive - d.qfrc_passive  # the same springs and dampers in both
    return float(np.abs(q_plug - q_act).max()), float(np.abs(q_act).max())


class Recorder:
    """Records (ctrl, nstep) of every mj_step call on one data while active."""

    def __init__(self, data):
        self.data, self.calls, self._orig = data, [], mujoco.mj_step

    def __enter__(self):
        def step(m, d, nstep=1):
            if d is self.data:
                self.calls.append((d.ctrl.copy(), int(nstep)))
            self._orig(m, d, nstep)
        mujoco.mj_step = step
        return self

    def __exit__(self, *exc):
        mujoco.mj_step = self._orig


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--steps", type=int, default=300, help="env steps per timing")
    ap.add_argument("--check-steps", type=int, default=100, help="env steps of the exactness rollout")
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    tmp = Path(tempfile.mkdtemp(prefix="magbots-couple-"))
    mujoco.mj_loadPluginLibrary(str(compile_plugin(tmp)))

    env = gym.make("magbots/Crawler-v0", max_episode_steps=10**9)
    raw = env.unwrapped
    m, d, built = raw.model, raw.data, raw.built
    m2, source, couple = plugin_model(built, m)
    d2 = mujoco.MjData(m2)
    out: dict = {"nv": int(m.nv), "nu_actuators": int(m.nu), "nu_plugin": int(m2.nu),
                 "couple_actuators": len(couple), "magnetic_segments": int(sum(
                     np.linalg.norm(s.moment_body_Am2) > 0 for s in built.segments)),
                 "nsite_actuators": int(m.nsite), "nsite_plugin": int(m2.nsite),
                 "frame_skip": int(raw.frame_skip), "timestep_s": float(m.opt.timestep)}
    spec_i = mujoco.mjtState.mjSTATE_INTEGRATION

    def sync(ctrl=None) -> None:
        mirror(d, d2, source, ctrl)

    # 1. exactness along a random-action rollout; the same controls replayed on both models
    env.reset(seed=0)
    env.action_space.seed(0)
    start = np.empty(mujoco.mj_stateSize(m, spec_i))
    mujoco.mj_getState(m, d, start, spec_i)
    worst, scale, states = 0.0, 0.0, []
    with Recorder(d) as rec:
        for _ in range(args.check_steps):
            env.step(env.action_space.sample())
            s = np.empty_like(start)
            mujoco.mj_getState(m, d, s, spec_i)
            states.append(s)
            diff, size = force_diff(m, d, m2, d2, source, couple)
            worst, scale = max(worst, diff / size), max(scale, size)
    out["torque_rel_diff_max"] = worst
    out["magnetic_qfrc_max_Nm"] = scale
    mujoco.mj_setState(m, d, start, spec_i)
    sync()
    for ctrl, n in rec.calls:
        d.ctrl[:] = ctrl
        d2.ctrl[:] = ctrl[source]
        mujoco.mj_step(m, d, n)
        mujoco.mj_step(m2, d2, n)
    out["trajectory_qpos_diff_max"] = float(np.abs(d.qpos - d2.qpos).max())
    # for scale: the actuator model against itself with its field changed by 1 ulp
    end = d.qpos.copy()
    mujoco.mj_setState(m, d, start, spec_i)
    for ctrl, n in rec.calls:
        d.ctrl[:] = np.nextafter(ctrl, np.inf)
        mujoco.mj_step(m, d, n)
    out["trajectory_qpos_diff_1ulp_field"] = float(np.abs(d.qpos - end).max())
    out["trajectory_steps"] = args.check_steps * int(raw.frame_skip)

    # every integrator: 400 steps of the fixed action from the same state (dt 1e-5 where the
    # 0.5 ms step is not stable), the two models' qpos
    env.reset(seed=0)
    env.step(np.asarray(0.5 * env.action_space.high, dtype=env.action_space.dtype))
    saved = np.empty_like(start)
    mujoco.mj_getState(m, d, saved, spec_i)
    dt0, integrator0 = m.opt.timestep, m.opt.integrator
    per_integrator = {}
    for name in ("EULER", "IMPLICITFAST", "IMPLICIT", "RK4", "DISCRETE"):
        m.opt.integrator = m2.opt.integrator = getattr(mujoco.mjtIntegrator, f"mjINT_{name}")
        m.opt.timestep = m2.opt.timestep = dt0 if name == "DISCRETE" else 1e-5
        mujoco.mj_resetData(m, d)
        mujoco.mj_resetData(m2, d2)
        mujoco.mj_setState(m, d, saved, spec_i)
        sync()
        mujoco.mj_step(m, d, 400)
        mujoco.mj_step(m2, d2, 400)
        per_integrator[name] = float(np.abs(d.qpos - d2.qpos).max())
    m.opt.timestep = m2.opt.timestep = dt0
    m.opt.integrator = m2.opt.integrator = integrator0
    out["integrators_qpos_diff_400_steps"] = per_integrator

    def best(fn, prepare) -> float:
        t = float("inf")
        for _ in range(args.repeats):
            prepare()
            s = time.process_time()
            fn()
            t = min(t, time.process_time() - s)
        return t

    # 2. mj_forward at the recorded states (us per call)
    def fwd(model, data, zero=False):
        def run():
            for s in states:
                mujoco.mj_setState(m, d, s, spec_i)
                if model is m2:
                    sync(np.zeros(m.nu) if zero else None)
                mujoco.mj_forward(model, data)
        return run
    noop = lambda: None  # noqa: E731
    overhead = best(lambda: [mujoco.mj_setState(m, d, s, spec_i) or sync() for s in states], noop)
    t = {k: (best(f, noop) - overhead) / len(states) * 1e6 for k, f in
         (("actuators", fwd(m, d)), ("plugin", fwd(m2, d2)), ("no_couple", fwd(m2, d2, zero=True)))}
    out["mj_forward_us"] = t
    nocontact = int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
    m.opt.disableflags |= nocontact
    m2.opt.disableflags |= nocontact
    out["mj_forward_us_contact_disabled"] = {
        k: (best(f, noop) - overhead) / len(states) * 1e6 for k, f in
        (("actuators", fwd(m, d)), ("plugin", fwd(m2, d2)), ("no_couple", fwd(m2, d2, zero=True)))}
    m.opt.disableflags &= ~nocontact
    m2.opt.disableflags &= ~nocontact

    # 3. env step against each model's physics along the env's trajectory
    def env_case(name: str, actions) -> dict:
        env.reset(seed=0)
        if name == "fixed":
            env.step(actions[0])  # bench speed: ctrl holds the action's field
        saved = np.empty_like(start)
        mujoco.mj_getState(m, d, saved, spec_i)
        field_mT = raw._field_mT.copy()  # the env's slew-limited field (its own state)

        def restore():
            mujoco.mj_setState(m, d, saved, spec_i)
            mujoco.mj_forward(m, d)
            raw._field_mT[:] = field_mT
        with Recorder(d) as r:
            restore()
            for a in actions:
                env.step(a)
        calls = r.calls

        def physics(model, data, to_ctrl):
            def run():
                for ctrl, n in calls:
                    data.ctrl[:] = to_ctrl(ctrl)
                    mujoco.mj_step(model, data, n)
            return run

        def prep2():
            restore()
            sync()
        def once(fn, prepare) -> float:
            prepare()
            s = time.process_time()
            fn()
            return time.process_time() - s
        t_env = t_act = t_plug = float("inf")
        for _ in range(args.repeats):  # interleaved, best of each
            t_env = min(t_env, once(lambda: [env.step(a) for a in actions], restore))
            t_act = min(t_act, once(physics(m, d, lambda c: c), restore))
            t_plug = min(t_plug, once(physics(m2, d2, lambda c: c[source]), prep2))
        n = len(actions)
        sim_s = n * raw.dt
        est = t_env - t_act + t_plug
        return {"env_step_us": t_env / n * 1e6, "physics_actuators_us": t_act / n * 1e6,
                "physics_plugin_us": t_plug / n * 1e6, "physics_ratio": t_act / t_plug,
                "env_overhead_ratio": t_env / t_act, "env_realtime_actuators": sim_s / t_env,
                "env_realtime_plugin_estimated": sim_s / est, "env_ratio_estimated": t_env / est}

    fixed = np.asarray(0.5 * env.action_space.high, dtype=env.action_space.dtype)
    out["fixed_action"] = env_case("fixed", [fixed] * args.steps)
    env.action_space.seed(1)
    out["random_actions"] = env_case("random", [env.action_space.sample() for _ in range(args.steps)])
    out["mujoco"] = mujoco.__version__
    print(json.dumps(out, indent=1))
    shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
