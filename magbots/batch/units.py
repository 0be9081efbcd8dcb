"""A change of units of a compiled MjModel, for the float32 batch only (the CPU path stays SI).

Why: magbots bodies are millimetres and milligrams. In SI the joint-space mass matrix mixes
translational entries (kg, about 1e-3 for the crawler's root slides) with rotational ones
(kg m^2, about 1e-11 for one 2 mm segment about its hinge): condition number 1e8-1e9, and
the constraint Hessian of Newton's method 1e11, which float32 (MuJoCo Warp) cannot factor
(the eight-cell chain went NaN at step 2). A rotational entry is a mass times a length
squared, so only the length unit changes that ratio: with lengths in mm both kinds of entry
are the same order (a segment's l^2 / 12 is about 0.3 mm^2) and the condition number drops
by 1e3-1e6 (crawler 1.8e8 -> 1.6e5, eight-cell 3.6e8 -> 2.1e6, swimmer 6.1e9 -> 2.4e6).
What is left is the chain's own spread (the whole body's rotational inertia against that of
a half-length end segment), which no unit changes; what float32 Newton still needed after
that is in :mod:`magbots.batch.newton`. Mass and time units change no condition
number (they scale every entry of M and of the Hessian alike); grams keep masses near 1.
Time stays in seconds: with milliseconds MuJoCo C still follows SI to 1e-9, but MuJoCo
Warp 4.0.0 did not (0.3 rad off the C rollout within 100 steps at 200 mT, against 5e-5 in
seconds): some part of Warp is not covariant in the time unit (not chased further).

:func:`scale_model` returns a copy of the model in the new units, every dimensioned field
multiplied by its factor, then ``mj_setConst`` recomputes the derived constants (invweights,
dof_M0, fluid virtual masses, bounding volumes). The control (the field in tesla, |B| for the
stabilizer's dampers) is left in tesla, so actuator gears and gains carry the force and
torque factors. :class:`UnitScale` converts states both ways. The change is exact in exact
arithmetic: the scaled model on MuJoCo C (float64) follows the unscaled one to rounding
(tests/test_batch.py, docs/gpu.md). One thing does not scale: MuJoCo's solvers stop when
improvement / trace(M) < tolerance, and the trace adds kg of slides to kg m^2 of hinges, so
the tolerance is rescaled to keep the SI stopping rule (:func:`_tolerance_factor`).

Only the elements magbots scenes use are scaled (hinge, slide and free joints, fixed
tendons over hinges, site actuators with a fixed gain, tendon actuators with an affine gain,
boxes, planes, ellipsoids, gravity compensation, the ellipsoid fluid model); anything else
raises NotImplementedError naming it, rather than being left in the wrong units.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass

import mujoco
import numpy as np

_J = mujoco.mjtJoint
_SUPPORTED_GEOMS = {int(mujoco.mjtGeom.mjGEOM_PLANE), int(mujoco.mjtGeom.mjGEOM_BOX),
                    int(mujoco.mjtGeom.mjGEOM_ELLIPSOID), int(mujoco.mjtGeom.mjGEOM_SPHERE),
                    int(mujoco.mjtGeom.mjGEOM_CAPSULE), int(mujoco.mjtGeom.mjGEOM_CYLINDER)}


@dataclass(frozen=True)
class UnitScale:
    """Model units as multiples of SI: a length of 1 m is ``length`` model units, etc.

    The default is millimetre, gram, second (length = mass = 1e3, time = 1).
    """

    length: float = 1e3  # model length units per metre
    mass: float = 1e3  # model mass units per kilogram
    time: float = 1.0  # model time units per second (kept: see the module docstring)

    def __post_init__(self) -> None:
        for name in ("length", "mass", "time"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and np.isfinite(value) and value > 0):
                from magbots.errors import InputError

                raise InputError(f"UnitScale.{name}", value, "a finite number > 0")

    @property
    def force(self) -> float:
        return self.mass * self.length / self.time**2

    @property
    def torque(self) -> float:
        return self.force * self.length

    @property
    def is_identity(self) -> bool:
        return self.length == self.mass == self.time == 1.0

    def qpos_factors(self, model: mujoco.MjModel) -> np.ndarray:
        """(nq,) model-unit qpos = SI qpos * factors (slides and free positions scale by length)."""
        out = np.ones(model.nq)
        for j in range(model.njnt):
            adr, jtype = int(model.jnt_qposadr[j]), int(model.jnt_type[j])
            if jtype == _J.mjJNT_SLIDE:
                out[adr] = self.length
            elif jtype == _J.mjJNT_FREE:
                out[adr : adr + 3] = self.length
        return out

    def qvel_factors(self, model: mujoco.MjModel) -> np.ndarray:
        """(nv,) model-unit qvel = SI qvel * factors."""
        out = np.full(model.nv, 1.0 / self.time)
        for j in range(model.njnt):
            adr, jtype = int(model.jnt_dofadr[j]), int(model.jnt_type[j])
            if jtype == _J.mjJNT_SLIDE:
                out[adr] = self.length / self.time
            elif jtype == _J.mjJNT_FREE:
                out[adr : adr + 3] = self.length / self.time
        return out


def _linear(model: mujoco.MjModel) -> np.ndarray:
    """(nv,) True where the dof is a translation (slide or a free joint's position)."""
    out = np.zeros(model.nv, dtype=bool)
    for j in range(model.njnt):
        adr, jtype = int(model.jnt_dofadr[j]), int(model.jnt_type[j])
        if jtype == _J.mjJNT_SLIDE:
            out[adr] = True
        elif jtype == _J.mjJNT_FREE:
            out[adr : adr + 3] = True
    return out


def _scale_solref(solref: np.ndarray, time: float) -> None:
    """In place: (timeconst, dampratio) when positive, (-stiffness, -damping) when negative."""
    ref = solref.reshape(-1, 2)
    positive = ref[:, 0] > 0
    ref[positive, 0] *= time
    ref[~positive, 0] /= time**2
    ref[~positive, 1] /= time


def _check_supported(m: mujoco.MjModel) -> None:
    problems = []
    for name in ("neq", "nflex", "nmesh", "nhfield", "nsensor", "nkey", "nplugin", "na"):
        if getattr(m, name):
            problems.append(f"{name} = {getattr(m, name)}")
    if (m.jnt_type == _J.mjJNT_BALL).any():
        problems.append("ball joints")
    bad_geoms = set(m.geom_type.tolist()) - _SUPPORTED_GEOMS
    if bad_geoms:
        problems.append(f"geom types {sorted(bad_geoms)}")
    for t in range(m.ntendon):
        adr, num = int(m.tendon_adr[t]), int(m.tendon_num[t])
        for w in range(adr, adr + num):
            if m.wrap_type[w] != mujoco.mjtWrap.mjWRAP_JOINT or m.jnt_type[m.wrap_objid[w]] != _J.mjJNT_HINGE:
                problems.append(f"tendon {t} is not a fixed tendon over hinges")
                break
    for a in range(m.nu):
        trn, gain, bias = int(m.actuator_trntype[a]), int(m.actuator_gaintype[a]), int(m.actuator_biastype[a])
        site_motor = trn == mujoco.mjtTrn.mjTRN_SITE and gain == mujoco.mjtGain.mjGAIN_FIXED
        tendon_affine = trn == mujoco.mjtTrn.mjTRN_TENDON and gain in (
            mujoco.mjtGain.mjGAIN_FIXED, mujoco.mjtGain.mjGAIN_AFFINE)
        if not (site_motor or tendon_affine) or bias != mujoco.mjtBias.mjBIAS_NONE or m.actuator_dyntype[a]:
            problems.append(f"actuator {a} (trn {trn}, gain {gain}, bias {bias})")
    if m.npair and np.any(m.pair_adhesion != 0):
        problems.append("contact pairs with adhesion")
    if problems:
        raise NotImplementedError(
            "magbots.batch.units.scale_model does not know the units of: " + "; ".join(problems))


def scale_model(model: mujoco.MjModel, units: UnitScale) -> mujoco.MjModel:
    """A copy of ``model`` (SI) in ``units``; the original is untouched. See the module doc."""
    _check_supported(model)
    m = copy.deepcopy(model)
    L, M, T = units.length, units.mass, units.time
    F, TQ = units.force, units.torque
    linear_dof = _linear(m)
    # options
    m.opt.timestep *= T
    m.opt.gravity[:] *= L / T**2
    m.opt.wind[:] *= L / T
    m.opt.density *= M / L**3
    m.opt.viscosity *= M / (L * T)
    m.opt.o_margin *= L
    _scale_solref(m.opt.o_solref, T)
    m.opt.o_solimp[2] *= L
    m.opt.o_friction[2:] *= L
    m.opt.ccd_tolerance *= L
    m.opt.sleep_tolerance *= L / T
    # bodies
    m.body_pos[:] *= L
    m.body_ipos[:] *= L
    m.body_mass[:] *= M
    m.body_inertia[:] *= M * L**2
    # joints and dofs
    qpos_f = units.qpos_factors(m)
    m.qpos0[:] *= qpos_f
    m.qpos_spring[:] *= qpos_f
    m.jnt_pos[:] *= L
    for j in range(m.njnt):
        jtype = int(m.jnt_type[j])
        lin = jtype == _J.mjJNT_SLIDE
        m.jnt_stiffness[j] *= F / L if lin else TQ
        if lin:
            m.jnt_range[j] *= L
            m.jnt_margin[j] *= L
            m.jnt_solimp[j, 2] *= L
    _scale_solref(m.jnt_solref, T)
    m.dof_damping[:] *= np.where(linear_dof, F * T / L, TQ * T)
    m.dof_armature[:] *= np.where(linear_dof, M, M * L**2)
    m.dof_frictionloss[:] *= np.where(linear_dof, F, TQ)
    _scale_solref(m.dof_solref, T)
    m.dof_solimp[linear_dof, 2] *= L
    # geoms and sites
    m.geom_size[:] *= L
    m.geom_pos[:] *= L
    m.geom_margin[:] *= L
    m.geom_gap[:] *= L
    m.geom_rbound[:] *= L
    m.geom_aabb[:] *= L
    m.geom_friction[:, 1:] *= L  # torsional and rolling friction are lengths
    _scale_solref(m.geom_solref, T)
    m.geom_solimp[:, 2] *= L
    # explicit contact pairs (the floor's edge points, Preset.floor_contact = "edges")
    m.pair_margin[:] *= L
    m.pair_gap[:] *= L
    m.pair_friction[:, 2:] *= L  # torsional and rolling friction are lengths
    _scale_solref(m.pair_solref, T)
    _scale_solref(m.pair_solreffriction, T)
    m.pair_solimp[:, 2] *= L
    m.site_pos[:] *= L
    m.site_size[:] *= L
    # tendons (fixed, over hinges: lengths in rad, forces are torques)
    m.tendon_stiffness[:] *= TQ
    m.tendon_damping[:] *= TQ * T
    m.tendon_frictionloss[:] *= TQ
    m.tendon_armature[:] *= M * L**2
    _scale_solref(m.tendon_solref_lim, T)
    _scale_solref(m.tendon_solref_fri, T)
    # actuators: ctrl stays in tesla
    for a in range(m.nu):
        if m.actuator_trntype[a] == mujoco.mjtTrn.mjTRN_SITE:
            m.actuator_gear[a, :3] *= F
            m.actuator_gear[a, 3:] *= TQ
            # actuator force gain * ctrl stays in tesla (the gear carries the force factor);
            # actuator length is gear . (site - refsite): force x length
            m.actuator_lengthrange[a] *= F * L
        else:  # tendon over hinges: actuator force is a torque
            m.actuator_gainprm[a, 0:2] *= TQ
            m.actuator_gainprm[a, 2] *= TQ * T
            m.actuator_forcerange[a] *= TQ
    # statistics (viewer only)
    m.stat.meanmass *= M
    m.stat.meansize *= L
    m.stat.extent *= L
    m.stat.center[:] *= L
    m.stat.meaninertia *= M * L**2
    d = mujoco.MjData(m)
    mujoco.mj_setConst(m, d)
    m.opt.tolerance = model.opt.tolerance * _tolerance_factor(model, m, units)
    return m


def _trace_M0(model: mujoco.MjModel) -> float:
    d = mujoco.MjData(model)
    mujoco.mj_forward(model, d)
    dense = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, d, dense)
    return float(np.trace(dense))


def _tolerance_factor(model: mujoco.MjModel, scaled: mujoco.MjModel, units: UnitScale) -> float:
    """The solvers stop when improvement / trace(M) < tolerance (MuJoCo C and Warp alike).
    The improvement is a cost (mass length^2 / time^4 in every dof), but the trace adds
    kilograms of the slides to kg m^2 of the hinges, so it does not scale with the units:
    in mm-g-ms the same tolerance would stop the solver far earlier (at 1e-8: 770x looser on
    the crawler). This factor makes the stopping rule the SI one, at qpos0."""
    cost = units.mass * units.length**2 / units.time**4
    return cost * _trace_M0(model) / _trace_M0(scaled)
