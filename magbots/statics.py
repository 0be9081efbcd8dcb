"""Quasi-static equilibrium at a fixed field, and field sweeps.

Method: dynamic relaxation in MuJoCo itself (so contact, friction and the one-sided joint
stops are exactly the model's): the structure is stepped with the ``discrete`` integrator
(unconditionally stable for stiff joint springs and stops) and heavy, statics-only joint
damping until it stops moving.

Convergence criterion (stated, and reported with the result):
- without contact: the largest generalized force imbalance excluding damping,
      r = qfrc_actuator + qfrc_spring - qfrc_bias + qfrc_constraint,
  relative to the largest load on any dof (magnetic, spring or gravity), is below the
  preset's ``static_tolerance`` and no dof moves more than that (rad or m) per step;
- with contact (substrate, cell contact): MuJoCo's soft constraints leave a force residual
  of order (1 - impedance) of the load and a slow creep, so instead no hinge angle may
  move more than ``static_shape_tolerance_rad`` over each of two successive windows of
  ``SHAPE_WINDOW`` steps. The force residual is still reported.
A solve that reaches ``static_max_steps`` first returns ``converged = False``; MuJoCo
warnings and non-finite state are reported, never
hidden. A sweep warm-starts each field from the previous equilibrium (so a sweep up and a
sweep down can differ: hysteresis, snap-through).

Methods (``StaticSolver(built, method=...)``, CLI ``--method``):
- ``relaxation``: the dynamic relaxation above, the reference;
- ``newton``: energy minimization with exact Hessians. Clamped chains without contact use
  Newton on the joint angles (below); structures on a floor use the contact-aware solver of
  magbots.statics_contact on the closed-form problem of magbots.statics_problem: the total
  potential energy with the floor gaps as unilateral constraints (augmented Lagrangian),
  frictionless, the horizontal translation held where the solve starts, and only stable
  equilibria accepted (docs/statics.md). The free reading (a free structure with no floor,
  no gravity and no cell contact: issue 9's "free" set-up) is the same solve with no
  constraint and every root translation held (none changes the energy in a uniform field);
  the root's rotation stays free. No fallback: a failure is reported.
- ``auto`` (default): ``newton`` where it applies, the relaxation where it does not or
  where it fails (``StaticResult.fallback`` says why).
"""

from __future__ import annotations

import copy
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import mujoco
import numpy as np

from magbots import statics_contact
from magbots.diagnostics import collect_warnings, reset_warnings, state_is_finite
from magbots.errors import InputError
from magbots.physics.magnetic import stable_timestep_s
from magbots.physics.model import BuiltModel
from magbots.statics_problem import ChainProblem, NotPlanar

#: Relaxation damping time: each hinge gets b = k * STATIC_DAMPING_TIME_S. Near-critical for
#: the slow modes of the chains here (measured: fewest steps to converge on the eight-cell).
STATIC_DAMPING_TIME_S = 1e-2
#: Root slides get damping proportional to the total mass (1/s).
STATIC_ROOT_DAMPING_PER_S = 200.0
#: The relaxation is critically damped against the field's stiffness too (solve()), and the
#: discrete integrator treats that damping implicitly, so statics may step closer to the
#: explicit magnetic limit 2 / omega than undamped dynamics (measured: 1.0 relaxes the
#: eight-cell at +/-200 mT and a free two-cell chain at 125 mT; without the cap the latter
#: diverged at 5 ms steps).
STATIC_MAGNETIC_SAFETY = 1.0
CHECK_EVERY = 10
SHAPE_WINDOW = 100
#: Newton on the joint angles (clamped chains without contact): iterations before falling
#: back to relaxation, finite-difference step (rad), and the largest angle change per step.
NEWTON_MAX_ITERATIONS = 30
NEWTON_FD_STEP_RAD = 1e-7
NEWTON_MAX_STEP_RAD = 0.5
#: Iterations of the energy descent that follows a failed plain Newton on a clamped chain
#: (_PlanarChainEnergy.descend): each costs one Hessian and a few energy evaluations of a
#: small chain, so a long path (a soft fold to 120 deg) stays well under a relaxation's cost.
DESCENT_MAX_ITERATIONS = 300
#: The static methods (module docstring).
METHODS = ("auto", "newton", "relaxation")
#: The effects a free structure may have for the energy solve of its free reading: the
#: torque, and the fluid (no static force: its drag is zero at rest). Gravity would need a
#: floor; anything else is not in the closed-form energy.
FREE_READING_EFFECTS = frozenset({"magnetic-torque", "fluid"})
#: Contact solver (magbots.statics_contact): the largest penetration and the largest gap of
#: a contact that carries force (MuJoCo's soft contact rests about 5 um deep here), and the
#: augmented-Lagrangian penalty rho = CONTACT_PENALTY_FACTOR x (the stiffest spring or field
#: stiffness) / (the shortest segment)^2: a contact spring 1e3 times stiffer than anything
#: it acts against, so the multipliers converge about 1e3-fold per update while the Newton
#: matrices stay well conditioned (about 1e7 against the softest film hinge).
CONTACT_GAP_TOLERANCE_M = 1e-9
CONTACT_PENALTY_FACTOR = 1e3
#: How far (rad, along the most unstable mode) the state is moved off an unstable balance
#: Newton found, so that the relaxation leaves it instead of reporting it converged.
UNSTABLE_NUDGE_RAD = 1e-3


@dataclass
class StaticResult:
    """One static solve. ``steps`` counts relaxation steps, or Newton iterations for a
    clamped chain without contact (``method`` says which)."""

    field_T: np.ndarray
    converged: bool
    steps: int
    residual: float
    warnings: list[str] = field(default_factory=list)
    wall_s: float = 0.0
    method: str = "relaxation"
    #: why ``auto`` used the relaxation (None when it did not fall back)
    fallback: str | None = None


class StaticSolver:
    """Solves one BuiltModel for its static equilibria; keeps its own MjData (and the contact
    multipliers) so sweeps warm-start. ``method``: one of METHODS (module docstring)."""

    def __init__(self, built: BuiltModel, method: str = "auto"):
        if method not in METHODS:
            raise InputError("method", method, ", ".join(METHODS))
        self.method = method
        scene = built.scene
        if scene.arena.support == "free" and scene.has("gravity") and not scene.has("substrate"):
            raise InputError(
                "scene",
                scene.name,
                "a clamped structure, or one on a substrate, or one without gravity: a free "
                "structure under gravity with nothing to rest on has no static equilibrium",
            )
        self.built = built
        # Statics runs on its own copy of the model: dynamics damping and timestep stay intact.
        self.model = _static_model(built)
        self.data = mujoco.MjData(self.model)
        self.has_contact = built.scene.has("substrate") or built.scene.has("cell-contact")
        #: the free reading (issue 9): a free structure with neither floor nor gravity nor cell
        #: contact. Its energy solve is the contact solver's with no constraint and the root's
        #: translations held (they carry no energy in a uniform field).
        self._free_reading = (scene.arena.support == "free" and not self.has_contact
                              and scene.effects <= FREE_READING_EFFECTS)
        self.base_timestep_s = float(self.model.opt.timestep)
        self._base_damping = self.model.dof_damping.copy()
        self._inertia, self._carried_moment = _inertia_and_carried_moment(self.model, built)
        self._max_segment_moment = max(
            (float(np.linalg.norm(g.moment_body_Am2)) for g in built.segments), default=0.0
        )
        gravity = float(np.linalg.norm(self.model.opt.gravity))
        self._max_segment_weight_moment = max(
            (gravity * float(self.model.body_mass[g.body_id]) * g.length_m for g in built.segments),
            default=0.0,
        )
        self._load_scale = 0.0
        self._rotational_dofs = np.flatnonzero(
            self.model.jnt_type[self.model.dof_jntid] == mujoco.mjtJoint.mjJNT_HINGE
        )
        self.hinge_qpos = self.model.jnt_qposadr[self.model.dof_jntid[built.hinge_dofs]]
        self._unstable_direction: np.ndarray | None = None
        # Newton on the joint angles needs a unique, well-posed force balance: a clamped
        # chain of hinges only (no contact, no free root whose translation has no stiffness).
        self._newton_applies = (
            not self.has_contact
            and scene.arena.support == "clamped"
            and self.model.nq == self.model.nv
            and bool(np.all(self.model.jnt_type == mujoco.mjtJoint.mjJNT_HINGE))
        )
        mujoco.mj_forward(self.model, self.data)
        self._energy = _PlanarChainEnergy.of(self) if self._newton_applies else None
        self._contact_problem, self._contact_reason = self._contact_problem_of()
        self._contact_lam: np.ndarray | None = None
        #: the contact solver's last outcome (magbots.statics_contact.Solution), if any
        self.last_contact_solution: statics_contact.Solution | None = None
        # stable_timestep_s scales as |B|^(-1/2): evaluate it once, at 1 T
        self._magnetic_limit_at_1T = stable_timestep_s(
            self.model, built.segments, 1.0, STATIC_MAGNETIC_SAFETY
        )

    def reset(self) -> None:
        """Back to the flat reference pose, forgetting the contact forces of earlier solves."""
        mujoco.mj_resetData(self.model, self.data)
        mujoco.mj_forward(self.model, self.data)
        self._contact_lam = None

    def solve(
        self, field_T: np.ndarray, tolerance: float | None = None, max_steps: int | None = None
    ) -> StaticResult:
        """The equilibrium at ``field_T`` (world, tesla), from the current state.

        ``tolerance``: the Newton solvers' force tolerance relative to the load scale
        (default: the preset's ``static_tolerance``), and the relaxation's criterion (with
        contact: ``static_shape_tolerance_rad``, in rad; without: the force residual).
        ``max_steps`` bounds the relaxation's steps and the contact Newton's iterations (the
        count ``StaticResult.steps`` reports; default: the preset's ``static_max_steps`` for
        the relaxation, the solver's own limits for Newton)."""
        t0 = time.perf_counter()
        preset = self.built.preset
        max_steps = preset.static_max_steps if max_steps is None else max_steps
        m, d = self.model, self.data
        field_T = np.asarray(field_T, dtype=float)
        self.built.set_field(d, field_T)
        # The magnetic couple is explicit in every integrator: keep the relaxation step under
        # its stability limit at this field (magbots.physics.magnetic.stable_timestep_s).
        field_magnitude = float(np.linalg.norm(field_T))
        # what the field and gravity can exert on one segment: the residual's reference scale
        self._load_scale = field_magnitude * self._max_segment_moment + self._max_segment_weight_moment
        m.opt.timestep = min(
            self.base_timestep_s,
            self._magnetic_limit_at_1T / math.sqrt(field_magnitude) if field_magnitude > 0 else math.inf,
        )
        # The field stiffens every rotational dof by about |B| times the moments it carries:
        # keep the relaxation near-critical against that too (a free chain otherwise swings
        # about the field direction for seconds).
        rotational = self._rotational_dofs
        magnetic_k = field_magnitude * self._carried_moment[rotational]
        m.dof_damping[rotational] = np.maximum(
            self._base_damping[rotational], 2.0 * np.sqrt(magnetic_k * self._inertia[rotational])
        )
        reset_warnings(d)
        d.qvel[:] = 0.0
        method, fallback, early = "relaxation", None, []
        if self.method != "relaxation" and (self.has_contact or self._free_reading):
            tol = preset.static_tolerance if tolerance is None else tolerance
            if self._contact_problem is not None:
                result = self._solve_contact(field_T, tol, t0, max_steps)
                if result.converged or self.method == "newton":
                    return result
                fallback = f"the contact Newton solve failed ({'; '.join(result.warnings)})"
                early = [f"fell back to relaxation: {fallback}"]
            elif self.method == "newton":
                raise InputError("method", "newton", f"auto or relaxation for scene "
                                 f"{self.built.scene.name!r} ({self._contact_reason})")
            else:
                fallback = f"no energy solver for this scene ({self._contact_reason})"
        if self.has_contact:
            tol = preset.static_shape_tolerance_rad if tolerance is None else tolerance
            converged, steps = self._relax_to_stationary_shape(tol, max_steps)
        else:
            tol = preset.static_tolerance if tolerance is None else tolerance
            converged, steps = False, 0
            if self.method == "newton" and not self._newton_applies:
                raise InputError("method", "newton", f"auto or relaxation for scene "
                                 f"{self.built.scene.name!r} (Newton covers clamped chains "
                                 "without contact and structures on a floor)")
            if self._newton_applies and self.method != "relaxation":
                converged, steps = self._newton_force_balance(tol)
                if converged or self.method == "newton":
                    method = "newton"
                else:
                    fallback = "the clamped Newton solve found no stable balance"
                if not converged and self._unstable_direction is not None:
                    # Newton found an unstable balance (e.g. the straight beam anti-aligned
                    # with the field): at rest there, the relaxation would stay and report it
                    # converged. Nudge the state along the unstable mode, as any disturbance
                    # would, so that the relaxation leaves it.
                    d.qpos[:] += UNSTABLE_NUDGE_RAD * self._unstable_direction
            elif self.method == "auto" and fallback is None:
                fallback = ("no energy solver for this scene (Newton covers clamped chains "
                            "without contact and structures on a floor)")
            if not converged and method != "newton":
                converged, relax = self._relax_to_force_balance(tol, max_steps)
                steps += relax
        mujoco.mj_forward(m, d)
        residual = force_residual(d, self._load_scale) if state_is_finite(d) else math.inf
        warnings = early + collect_warnings(d)
        if not state_is_finite(d):
            converged = False
            warnings.append(f"non-finite state after {steps} relaxation steps")
        elif not converged:
            warnings.append(
                f"static solve did not converge in {steps} steps (tolerance {tol:.1e}, "
                f"force residual {residual:.2e})"
            )
        return StaticResult(
            np.asarray(field_T, dtype=float),
            converged,
            steps,
            residual,
            warnings,
            time.perf_counter() - t0,
            method,
            fallback,
        )

    def _contact_problem_of(self) -> tuple[ChainProblem | None, str]:
        """The closed-form energy and floor constraints of this model, or None and why not."""
        scene = self.built.scene
        if self.method == "relaxation":
            return None, "the relaxation was asked for"
        if scene.has("cell-contact"):
            return None, "cell-cell contact is not modelled by the energy solver"
        if not scene.has("substrate") and not self._free_reading:
            return None, "no floor"
        moments = [(s.body_id, s.moment_body_Am2) for s in self.built.segments
                   if np.any(s.moment_body_Am2)]
        floor = self.model.geom("floor").id if scene.has("substrate") else None
        try:
            problem = ChainProblem.of_model(self.model, moments, floor)
        except (NotPlanar, KeyError) as e:
            return None, str(e)
        return problem, ""

    def _contact_settings(self, field_magnitude_T: float, tol: float) -> statics_contact.Settings:
        m, problem = self.model, self._contact_problem
        slide = m.jnt_type[m.dof_jntid] == mujoco.mjtJoint.mjJNT_SLIDE
        length = self.built.scene.structure.cells[0].length_m
        scale = np.where(slide, length, 1.0)
        # frictionless: the energy does not change under a horizontal translation, so the
        # horizontal slides stay where the solve starts (docs/statics.md, "Friction"); in the
        # free reading no translation changes it, so every slide stays
        axes = m.jnt_axis[m.dof_jntid]
        free = ~slide if self._free_reading else ~(slide & (np.abs(axes[:, 2]) < 1e-12))
        stiffest = max(float(np.max(problem.stiffness, initial=0.0)),
                       float(np.max(problem.tendon_stiffness, initial=0.0)),
                       field_magnitude_T * self._max_segment_moment)
        shortest = min(g.length_m for g in self.built.segments)
        return statics_contact.Settings(
            force_tol_Nm=tol * self._load_scale,
            gap_tol_m=CONTACT_GAP_TOLERANCE_M,
            penalty_N_per_m=CONTACT_PENALTY_FACTOR * stiffest / shortest**2,
            scale=scale,
            free=free,
        )

    def _solve_contact(self, field_T: np.ndarray, tol: float, t0: float,
                       max_iterations: int | None = None) -> StaticResult:
        """The contact-aware energy solve (magbots.statics_contact) from the current state,
        at most ``max_iterations`` Newton iterations (None: the solver's own limits),
        checked against MuJoCo's own forces; on failure the state is left where it started."""
        m, d, problem = self.model, self.data, self._contact_problem
        q0 = d.qpos.copy()
        warnings: list[str] = []
        if not np.all(np.isfinite(q0)):
            return StaticResult(field_T, False, 0, math.inf, ["non-finite state before the solve"],
                                time.perf_counter() - t0, "newton")
        problem.field_T = field_T
        settings = self._contact_settings(float(np.linalg.norm(field_T)), tol)
        if max_iterations is not None:
            settings.max_iterations = int(max_iterations)
        sol = statics_contact.solve(problem, q0, settings, self._contact_lam)
        self.last_contact_solution = sol
        residual = math.inf
        if np.all(np.isfinite(sol.q)):
            d.qpos[:] = sol.q
            d.qvel[:] = 0.0
            mujoco.mj_forward(m, d)
            residual = self._mujoco_contact_residual(sol, settings)
        converged = sol.converged and residual < 10.0 * tol
        if not sol.converged:
            warnings.append(sol.reason)
        elif not converged:
            warnings.append(f"MuJoCo's forces disagree with the energy solve (residual "
                            f"{residual:.2e})")
        if converged:
            self._contact_lam = sol.lam
            warnings += collect_warnings(d)
        else:
            d.qpos[:] = q0
            mujoco.mj_forward(m, d)
        return StaticResult(np.asarray(field_T, dtype=float), converged, sol.iterations, residual,
                            warnings, time.perf_counter() - t0, "newton")

    def _mujoco_contact_residual(self, sol: statics_contact.Solution,
                                 settings: statics_contact.Settings) -> float:
        """max |MuJoCo's net static force + the solver's contact forces| on the free
        coordinates, relative to the load scale: qfrc_actuator + qfrc_passive - qfrc_bias at
        zero velocity is -dE/dq computed by MuJoCo itself."""
        d = self.data
        active = np.flatnonzero(sol.lam > 0.0)
        jac = self._contact_problem.inequality_jacobian(sol.q, active)
        force = d.qfrc_actuator + d.qfrc_passive - d.qfrc_bias + jac.T @ sol.lam[active]
        force = (force * settings.scale)[settings.free]
        return float(np.max(np.abs(force), initial=0.0)) / max(self._load_scale, 1e-300)

    def _relax_to_force_balance(self, tol: float, max_steps: int) -> tuple[bool, int]:
        m, d = self.model, self.data
        steps = 0
        while steps < max_steps:
            for _ in range(CHECK_EVERY):
                mujoco.mj_step(m, d)
            steps += CHECK_EVERY
            if not state_is_finite(d):
                return False, steps
            mujoco.mj_forward(m, d)
            if (
                force_residual(d, self._load_scale) < tol
                and float(np.max(np.abs(d.qvel), initial=0.0)) * m.opt.timestep < tol
            ):
                return True, steps
        return False, steps

    def _static_force(self) -> np.ndarray:
        """The static residual's force (force_residual's numerator) at the current qpos, from
        the position, velocity and actuation stages only (no constraints here, so the
        acceleration and constraint stages add nothing)."""
        m, d = self.model, self.data
        mujoco.mj_fwdPosition(m, d)
        mujoco.mj_fwdVelocity(m, d)
        mujoco.mj_fwdActuation(m, d)
        return d.qfrc_actuator + d.qfrc_spring - d.qfrc_bias

    def _newton_force_balance(self, tol: float) -> tuple[bool, int]:
        """Newton's method on the hinge angles for f(q) = 0, f the net static generalized
        force (the residual force_residual measures), with a finite-difference stiffness
        K = -df/dq. Accepted only at a stable equilibrium (K positive definite); otherwise
        the state is restored and the caller relaxes instead, which leaves an unstable
        balance the way the dynamics would. With qvel = 0 damping plays no part."""
        m, d = self.model, self.data
        q0 = d.qpos.copy()
        self._unstable_direction = None
        if self._energy is not None:
            field_T = self.built.field_of(d)
            done, iterations = self._energy.newton(d.qpos, field_T, tol, self._load_scale)
            if done:
                d.qpos[:] = self._energy.q
                self._static_force()
                if force_residual(d, self._load_scale) < tol:  # MuJoCo's own forces agree
                    return True, iterations
            d.qpos[:] = q0
        n = m.nv
        stiffness = np.empty((n, n))
        previous = math.inf
        for iteration in range(1, NEWTON_MAX_ITERATIONS + 1):
            f = self._static_force()
            if not np.all(np.isfinite(f)):
                break
            residual = force_residual(d, self._load_scale)
            base = d.qpos.copy()
            # the stiffness is refreshed only when the last step did not cut the residual
            # tenfold (a chord step costs one evaluation, a Newton step n + 1)
            if iteration == 1 or (residual >= tol and residual > 0.1 * previous):
                for j in range(n):
                    d.qpos[j] = base[j] + NEWTON_FD_STEP_RAD
                    stiffness[:, j] = -(self._static_force() - f) / NEWTON_FD_STEP_RAD
                    d.qpos[j] = base[j]
                f = self._static_force()
            previous = residual
            if residual < tol:  # stable? (the last stiffness evaluated, near this state)
                symmetric = 0.5 * (stiffness + stiffness.T)
                values, vectors = np.linalg.eigh(symmetric)
                if np.all(values > 0.0):
                    return True, iteration
                self._unstable_direction = vectors[:, 0]  # the most unstable mode
                break  # a balance, but unstable: let the relaxation leave it
            try:
                step = np.linalg.solve(stiffness, f)
            except np.linalg.LinAlgError:
                break
            largest = float(np.max(np.abs(step), initial=0.0))
            if not math.isfinite(largest):
                break
            if largest > NEWTON_MAX_STEP_RAD:
                step *= NEWTON_MAX_STEP_RAD / largest
            d.qpos[:] = base + step
        d.qpos[:] = q0
        mujoco.mj_forward(m, d)
        return False, 0

    def _relax_to_stationary_shape(self, tol: float, max_steps: int) -> tuple[bool, int]:
        """With contact, MuJoCo's soft constraints leave a residual of order (1 - d) of
        the load and a slow creep, so the force balance cannot reach machine precision:
        converge instead when, over two successive windows of SHAPE_WINDOW steps, no
        hinge angle moves more than tol (rad)."""
        m, d = self.model, self.data
        steps, calm = 0, 0
        previous = d.qpos[self.hinge_qpos].copy()
        while steps < max_steps:
            for _ in range(SHAPE_WINDOW):
                mujoco.mj_step(m, d)
            steps += SHAPE_WINDOW
            if not state_is_finite(d):
                return False, steps
            current = d.qpos[self.hinge_qpos]
            change = float(np.max(np.abs(current - previous), initial=0.0))
            previous = current.copy()
            calm = calm + 1 if change < tol else 0
            if calm >= 2:
                return True, steps
        return False, steps

    def sweep(
        self, fields_T: Sequence[np.ndarray], on_point: Callable[[StaticResult], None] | None = None
    ) -> list[StaticResult]:
        out = []
        for f in fields_T:
            r = self.solve(f)
            out.append(r)
            if on_point:
                on_point(r)
        return out


@dataclass
class _PlanarChainEnergy:
    """Newton on the joint angles of a clamped planar hinge chain without contact, on the
    closed-form energy of magbots.statics_problem.ChainProblem (hinge springs, dead-band
    tendon stops, gravity, -m . B): exact gradient and Hessian, so Newton converges
    quadratically at the cost of a few small numpy products per iteration; the result is
    then checked against MuJoCo's own forces (force_residual)."""

    problem: ChainProblem
    q: np.ndarray = field(default_factory=lambda: np.zeros(0))

    @classmethod
    def of(cls, solver: StaticSolver) -> _PlanarChainEnergy | None:
        moments = [(s.body_id, s.moment_body_Am2) for s in solver.built.segments
                   if np.any(s.moment_body_Am2)]
        try:
            return cls(ChainProblem.of_model(solver.model, moments))
        except NotPlanar:
            return None

    def gradient_and_hessian(self, q: np.ndarray, field_T: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        self.problem.field_T = np.asarray(field_T, dtype=float)
        _, grad, hess = self.problem.energy_derivatives(np.asarray(q, dtype=float))
        return grad, hess

    def newton(self, q0: np.ndarray, field_T: np.ndarray, tol: float, scale: float) -> tuple[bool, int]:
        """Iterate to |grad| <= tol/10 x scale at a stable point (positive-definite Hessian);
        the solution is left in ``self.q``. Plain Newton first (quadratic from a near start);
        if it fails, a descent from ``q0`` (see ``descend``). Returns (stable, iterations)."""
        done, iterations = self._plain_newton(q0, field_T, tol, scale)
        if done:
            return True, iterations
        done, more = self.descend(q0, field_T, tol, scale)
        return done, iterations + more

    def descend(self, q0: np.ndarray, field_T: np.ndarray, tol: float, scale: float) -> tuple[bool, int]:
        """Minimize the energy from ``q0``: modified Newton (the Hessian shifted to positive
        definite where it is not, so every step goes downhill), steps capped at
        NEWTON_MAX_STEP_RAD, backtracking (Armijo) on the energy. It follows the energy down
        the way the relaxation does, so from a far start (a soft joint that folds by 120 deg)
        it reaches a minimum where plain Newton wanders off to a saddle or cycles; it ends
        only at a stable point (a positive-definite unshifted Hessian)."""
        q = np.array(q0, dtype=float)
        target = 0.1 * tol * max(scale, 1e-300)
        self.problem.field_T = np.asarray(field_T, dtype=float)
        energy, grad, hess = self.problem.energy_derivatives(q)
        for iteration in range(1, DESCENT_MAX_ITERATIONS + 1):
            lowest = float(np.linalg.eigvalsh(hess)[0]) if hess.size else 0.0
            if float(np.max(np.abs(grad), initial=0.0)) <= target:
                self.q = q
                return lowest > 0.0, iteration
            diagonal = max(float(np.max(np.abs(np.diag(hess)))), 1e-300)
            shift = 0.0 if lowest > 0.0 else -lowest + 1e-3 * diagonal
            step = _capped_newton_step(hess + shift * np.eye(len(q)), grad)
            if step is None:
                return False, iteration
            slope = float(grad @ step)
            alpha = 1.0
            while True:
                trial = q + alpha * step
                e_trial, g_trial, h_trial = self.problem.energy_derivatives(trial)
                if e_trial <= energy + 1e-4 * alpha * slope or alpha < 1e-6:
                    break
                alpha *= 0.5
            if alpha < 1e-6 and e_trial > energy:
                return False, iteration
            q, energy, grad, hess = trial, e_trial, g_trial, h_trial
        return False, DESCENT_MAX_ITERATIONS

    def _plain_newton(self, q0: np.ndarray, field_T: np.ndarray, tol: float,
                      scale: float) -> tuple[bool, int]:
        q = np.array(q0, dtype=float)
        target = 0.1 * tol * max(scale, 1e-300)
        for iteration in range(1, NEWTON_MAX_ITERATIONS + 1):
            grad, hess = self.gradient_and_hessian(q, field_T)
            if float(np.max(np.abs(grad), initial=0.0)) <= target:
                self.q = q
                return bool(np.all(np.linalg.eigvalsh(hess) > 0.0)), iteration
            step = _capped_newton_step(hess, grad)
            if step is None:
                return False, iteration
            q = q + step
        return False, NEWTON_MAX_ITERATIONS


def _capped_newton_step(hess: np.ndarray, grad: np.ndarray) -> np.ndarray | None:
    """-hess^-1 grad, scaled down so that no angle moves more than NEWTON_MAX_STEP_RAD; None
    where the matrix is singular or the step is not finite."""
    try:
        step = -np.linalg.solve(hess, grad)
    except np.linalg.LinAlgError:
        return None
    largest = float(np.max(np.abs(step), initial=0.0))
    if not math.isfinite(largest):
        return None
    if largest > NEWTON_MAX_STEP_RAD:
        step *= NEWTON_MAX_STEP_RAD / largest
    return step


def force_residual(data: mujoco.MjData, reference_scale: float = 0.0) -> float:
    """max |net generalized force excluding damping| / load scale, where the load scale is the
    largest current load on any dof or ``reference_scale`` (the loads the field and gravity
    can exert), whichever is larger: near an aligned equilibrium every current load tends to
    zero together, so they alone cannot be the scale."""
    r = data.qfrc_actuator + data.qfrc_spring - data.qfrc_bias + data.qfrc_constraint
    scale = max(
        reference_scale,
        float(np.max(np.abs(data.qfrc_actuator), initial=0.0)),
        float(np.max(np.abs(data.qfrc_spring), initial=0.0)),
        float(np.max(np.abs(data.qfrc_bias), initial=0.0)),
    )
    if scale == 0.0:
        return 0.0
    return float(np.max(np.abs(r))) / scale


def _inertia_and_carried_moment(model: mujoco.MjModel, built: BuiltModel) -> tuple[np.ndarray, np.ndarray]:
    """Per dof: the joint-space inertia M_ii at the reference pose, and the sum of |m| over
    the segments that the dof moves (its body's subtree)."""
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    mass_matrix = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, mass_matrix)
    subtree = np.zeros(model.nbody)
    for seg in built.segments:
        subtree[seg.body_id] = np.linalg.norm(seg.moment_body_Am2)
    for body in range(model.nbody - 1, 0, -1):  # MuJoCo orders children after their parents
        subtree[model.body_parentid[body]] += subtree[body]
    carried = subtree[model.dof_bodyid]
    return np.diag(mass_matrix).copy(), carried


def _static_model(built: BuiltModel) -> mujoco.MjModel:
    model = copy.copy(built.model)  # MjModel copies deeply
    preset = built.preset
    model.opt.integrator = mujoco.mjtIntegrator.mjINT_DISCRETE
    dt = preset.static_timestep_s
    if built.scene.has("substrate") or built.scene.has("cell-contact"):
        dt = min(dt, built.scene.arena.contact_timeconst_s / 2.0)
    else:
        dt = 10.0 * dt  # no contact to resolve: the discrete integrator takes large steps
    model.opt.timestep = dt
    # The dynamics' magnetic stabilizer is a damping sized for the dynamics' timestep: the
    # relaxation has its own (critical) damping and step cap, so switch it off here.
    model.actuator_gainprm[built.stabilizer_actuators, 2] = 0.0
    # Critical damping of each hinge against the inertia it carries (the diagonal of the
    # joint-space mass matrix at the reference pose): b = 2 sqrt(k M_ii). Stiffness-only
    # damping (b = k t) leaves soft hinges carrying heavy cells underdamped for seconds.
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    mass_matrix = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, mass_matrix)
    inertia = np.diag(mass_matrix).copy()
    for s in built.cell_springs + built.film_springs:
        k = s.stiffness_Nm_per_rad
        model.dof_damping[s.index] = max(k * STATIC_DAMPING_TIME_S, 2.0 * math.sqrt(k * inertia[s.index]))
    total_mass = float(np.sum(model.body_mass))
    softest = min((s.stiffness_Nm_per_rad for s in built.film_springs + built.cell_springs), default=1e-4)
    for dof in built.root_dofs:
        if model.jnt_type[model.dof_jntid[dof]] == mujoco.mjtJoint.mjJNT_SLIDE:
            model.dof_damping[dof] = total_mass * STATIC_ROOT_DAMPING_PER_S  # N s/m
        else:  # the whole body's pitch, damped like the softest hinge so it is not the slow mode
            model.dof_damping[dof] = 2.0 * math.sqrt(softest * inertia[dof])
    return model
