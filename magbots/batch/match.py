"""The batch against MuJoCo C: the same scene, field and steps on both, errors measured.

World i of the batch follows the scene's field profile scaled to peak ``peaks_mT[i]``; a
MuJoCo C (float64, SI, the CPU path's own model) run follows each of them too, and the
hinge angles (rad) and the center of mass (mm) are compared at every step. The profile is
the scene's paper profile when it has one (``magbots.profiles.paper_profile``), else
:func:`ramp_profile_mT` (up to the peak in half a cycle, back to 0 at 3/4, a -10 % dip).
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable

import mujoco
import numpy as np

from magbots.batch.newton import check_float32_solvable
from magbots.batch.vector_env import WARP_FLOOR_CONTACT
from magbots.errors import InputError
from magbots.locomotion import DEFAULT_DAMPING_TIME_S, apply_joint_damping
from magbots.physics import BuiltModel, build
from magbots.presets import get_preset
from magbots.scene import load_scene


def ramp_profile_mT(t_s: float, period_s: float = 1.0) -> float:
    """A unit-peak cycle: 0 -> 1 over half a period, back to 0 at 3/4, -0.1 dip, rest."""
    return float(np.interp((t_s / period_s) % 1.0, [0, 0.5, 0.75, 0.8, 0.9, 1.0], [0, 1, 0, -0.1, 0, 0]))


def unit_profile(scene_name: str) -> tuple[Callable[[float], float], float, str]:
    """(t -> field / peak, period s, name) for a scene."""
    from magbots.profiles import paper_profile

    try:
        prof = paper_profile(scene_name)
    except InputError:
        return ramp_profile_mT, 1.0, "ramp (no paper profile)"
    peak = prof.peak_abs_mT
    return (lambda t: prof.scalar_mT(t) / peak), float(prof.period_s), f"paper ({type(prof).__name__})"


@dataclasses.dataclass(frozen=True)
class ReferenceCycle:
    """A scene's MuJoCo C reference for the batch comparisons: the model built as the batch
    builds it (floor contact ``WARP_FLOOR_CONTACT``, joints damped over
    ``DEFAULT_DAMPING_TIME_S``) and the field cycle (:func:`unit_profile`) along the
    world axis of the scene's last field component."""

    built: BuiltModel
    shape: Callable[[float], float]  # t (s) -> field / peak
    period_s: float
    profile: str
    axis: int  # world axis of the field (0: x, 2: z)

    @classmethod
    def of(cls, scene_name: str) -> ReferenceCycle:
        scene = load_scene(scene_name)
        built = build(scene, dataclasses.replace(get_preset(scene.preset), floor_contact=WARP_FLOOR_CONTACT))
        apply_joint_damping(built, DEFAULT_DAMPING_TIME_S)
        shape, period, profile = unit_profile(scene_name)
        return cls(built, shape, period, profile, {"x": 0, "z": 2}[scene.field.axes[-1]])

    @property
    def dt_s(self) -> float:
        return float(self.built.model.opt.timestep)

    @property
    def cycle_steps(self) -> int:
        """Physics steps in one profile period."""
        return round(self.period_s / self.dt_s)

    def field_T(self, peak_mT: float, k: int) -> np.ndarray:
        """The world field (tesla, 3-vector) at physics step ``k`` of the cycle scaled to
        ``peak_mT``."""
        field = np.zeros(3)
        field[self.axis] = peak_mT * 1e-3 * self.shape(k * self.dt_s)
        return field


def match_rollout(scene_name: str, peaks_mT: list[float], n_steps: int | None = None,
                  device: str | None = "cpu", units=None, solver: str | None = None,
                  iterations: int | None = None, hessian: str = "rebuilt",
                  start_step: int = 0, direction_shift: float | None = None) -> dict:
    """Errors of the batch against MuJoCo C over ``n_steps`` physics steps (default: one
    profile period) of every world. Returns a JSON-ready dict (see docs/gpu.md).

    ``start_step`` > 0 compares a window of the cycle: MuJoCo C runs alone up to that step,
    each world starts from its C state (rounded to float32), and both go on for ``n_steps``
    (a short test of a late, contact-rich moment without the slow steps before it).
    ``direction_shift`` None: BatchSim's default."""
    import torch

    from magbots.batch.sim import BatchSim

    cycle = ReferenceCycle.of(scene_name)
    built = cycle.built
    check_float32_solvable(built)  # before the MuJoCo C reference, not after it
    m = built.model
    dt = cycle.dt_s
    shape, period, profile_name = cycle.shape, cycle.period_s, cycle.profile
    if isinstance(start_step, bool) or not isinstance(start_step, int) or start_step < 0:
        raise InputError("start_step", start_step, "an integer >= 0")
    if n_steps is None:
        n_steps = round(period / dt) - start_step
    if isinstance(n_steps, bool) or not isinstance(n_steps, int) or n_steps < 1:
        raise InputError("n_steps", n_steps, "an integer >= 1")
    hinge_q = m.jnt_qposadr[m.dof_jntid[built.hinge_dofs]]
    ref_q, ref_com, start_q, start_v = [], [], [], []
    for peak in peaks_mT:
        d = mujoco.MjData(m)
        qs, coms = [], []
        for k in range(start_step + n_steps):
            if k == start_step:
                start_q.append(d.qpos.copy())
                start_v.append(d.qvel.copy())
            built.set_field(d, cycle.field_T(peak, k))
            mujoco.mj_step(m, d)
            if k < start_step:
                continue
            qs.append(d.qpos[hinge_q].copy())
            mujoco.mj_kinematics(m, d)
            mujoco.mj_comPos(m, d)
            coms.append(d.subtree_com[0].copy())
        ref_q.append(qs)
        ref_com.append(coms)
    ref_q_a, ref_com_a = np.array(ref_q), np.array(ref_com)  # (nw, steps, .)
    start = time.perf_counter()
    shift = {} if direction_shift is None else {"direction_shift": direction_shift}
    sim = BatchSim(built, len(peaks_mT), device=device, units=units, solver=solver, iterations=iterations,
                   hessian=hessian, **shift)
    setup_s = time.perf_counter() - start
    if start_step:
        sim.set_state_si(torch.as_tensor(np.array(start_q), dtype=torch.float32, device=sim.torch_device),
                         torch.as_tensor(np.array(start_v), dtype=torch.float32, device=sim.torch_device))
    n_axes = len(built.scene.field.axes)
    col = built.scene.field.axes.index(built.scene.field.axes[-1])
    peaks = torch.tensor(peaks_mT, dtype=torch.float64, device=sim.torch_device) * 1e-3
    err_q = np.zeros(len(peaks_mT))
    err_com = np.zeros(len(peaks_mT))
    first_bad = np.full(len(peaks_mT), -1)  # the step a world went bad (-1: never)
    hinge_t = torch.as_tensor(hinge_q.astype(np.int64), device=sim.torch_device)
    start = time.perf_counter()
    for i in range(n_steps):
        k = start_step + i
        field = torch.zeros((len(peaks_mT), n_axes), dtype=torch.float64, device=sim.torch_device)
        field[:, col] = peaks * shape(k * dt)
        sim.set_field_T(field)
        sim.clear_flags()
        sim.step(1)
        bad = sim.health()["unstable"].cpu().numpy().astype(bool)
        q = sim.qpos_si()[:, hinge_t].double().cpu().numpy()
        com = sim.com_m().double().cpu().numpy()
        with np.errstate(invalid="ignore"):
            eq = np.abs(q - ref_q_a[:, i]).max(axis=1)
            ec = np.abs(com - ref_com_a[:, i]).max(axis=1) * 1e3
        first_bad[(bad | ~np.isfinite(eq)) & (first_bad < 0)] = k
        alive = first_bad < 0
        err_q[alive] = np.maximum(err_q[alive], eq[alive])
        err_com[alive] = np.maximum(err_com[alive], ec[alive])
    step_s = time.perf_counter() - start
    return {
        "scene": scene_name,
        "preset": built.preset.name,
        "profile": profile_name,
        "period_s": period,
        "start_step": start_step,
        "n_steps": n_steps,
        "simulated_s": n_steps * dt,
        "peaks_mT": list(peaks_mT),
        "max_hinge_error_rad": err_q.tolist(),
        "max_com_error_mm": err_com.tolist(),
        "hinge_range_rad": np.abs(ref_q_a).max(axis=(1, 2)).tolist(),
        "first_unstable_step": [None if k < 0 else int(k) for k in first_bad],
        "device": sim.device,
        "buffers": sim.buffers.as_dict(),
        "solver": {2: "Newton", 1: "CG"}.get(int(sim.model.opt.solver), str(sim.model.opt.solver)),
        "iterations": int(sim.model.opt.iterations),
        "hessian": sim.hessian,
        "direction_shift": sim.direction_shift,
        "units": {"length": sim.units.length, "mass": sim.units.mass, "time": sim.units.time},
        "setup_s": setup_s,
        "batch_wall_s": step_s,
    }


def c_sensitivity(scene_name: str, peaks_mT: list[float], rel: float = 1e-6,
                  n_steps: int | None = None) -> dict:
    """How far MuJoCo C (float64) moves from itself when the field is off by a relative
    ``rel`` (1e-6: a few float32 roundings) over the same cycle as :func:`match_rollout`:
    the floor under any float32 match error (docs/gpu.md). Max hinge (rad) and COM (mm)
    deviation per peak."""
    cycle = ReferenceCycle.of(scene_name)
    built, m = cycle.built, cycle.built.model
    n_steps = cycle.cycle_steps if n_steps is None else n_steps
    hinge_q = m.jnt_qposadr[m.dof_jntid[built.hinge_dofs]]
    dev_q, dev_com = [], []
    for peak in peaks_mT:
        runs = (mujoco.MjData(m), mujoco.MjData(m))
        eq = ec = 0.0
        for k in range(n_steps):
            for d, factor in zip(runs, (1.0, 1.0 + rel), strict=True):
                built.set_field(d, cycle.field_T(peak, k) * factor)
                mujoco.mj_step(m, d)
                mujoco.mj_kinematics(m, d)
                mujoco.mj_comPos(m, d)
            eq = max(eq, float(np.abs(runs[0].qpos[hinge_q] - runs[1].qpos[hinge_q]).max()))
            ec = max(ec, 1e3 * float(np.abs(runs[0].subtree_com[0] - runs[1].subtree_com[0]).max()))
        dev_q.append(eq)
        dev_com.append(ec)
    return {"scene": scene_name, "profile": cycle.profile, "n_steps": n_steps, "peaks_mT": list(peaks_mT),
            "rel": rel, "max_hinge_deviation_rad": dev_q, "max_com_deviation_mm": dev_com}
