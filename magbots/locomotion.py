"""Dynamics rollouts under a field profile, and the crawler measurement (``magbots crawl``).

The rollout engine steps a built model at the preset's timestep with the preset's
integrator and writes the field B(t) into the actuators' ctrl once per *control step*
(``control_dt_s``, default 1 ms, a whole number of physics steps): the paper's fields change
over tens to hundreds of ms, so holding B for 1 ms changes nothing measurable, and the
physics substeps run inside one ``mujoco.mj_step(model, data, nstep)`` call with no Python
in between. Every control step checks MuJoCo's warning counters and the state's finiteness
(:mod:`magbots.diagnostics`); a rollout that diverges stops there and reports why.

Dynamics damping (elastomer viscoelasticity). The builder's model has springs but no
dissipation; a rollout adds stiffness-proportional joint damping b = k * tau to every hinge
(film hinges with the fold stiffness, cell hinges with EI/ds), with the loss time
``damping_time_s``. Default: DEFAULT_DAMPING_TIME_S (see its comment). It is written into
the compiled model's ``dof_damping`` (:func:`apply_joint_damping`), so the builder and the
statics (which use their own relaxation damping) are untouched.

Calibration (SPEC 2.3: 10 % strain per cycle at a 28 mT peak), on the joint model of
``assets/joints.toml`` as of this writing (fold 1.13e-4 N m/rad, blocked side
"cell-bending"). Candidates: the substrate friction, the damping time and the profile's
phase shares. The shares keep their documented defaults
(:class:`~magbots.profiles.CrawlerCycle`, not fitted). Chosen: ``substrate_friction = 1.0``
in the crawler scenes (PDMS is tacky, and MuJoCo's default geom friction of 1 wins its max()
mixing rule anyway) and ``DEFAULT_DAMPING_TIME_S = 6e-4`` s (the upper end of the physical
estimate, chosen so that the fine-step gait is not chaotic: see its comment; the former
3e-4 s gave 11.4 % at the former 6-segment balanced). Measured at 6e-4 s (8-segment
balanced, with the magnetic stabilizer), strain per cycle at 28 mT, 1 Hz, 5 cycles: 11.0 %
("balanced", the scenes' preset), 13.2 % ("fast"), 10.7 % ("accurate"); 6.6 mm/s, 0.11 body
lengths/s. Sensitivity (former 6-segment balanced, 3 cycles): tau 3e-4 / 6e-4 / 1e-3 / 1.5e-3 s
-> 11.4 / 10.9 / 10.6 / 10.9 %; friction 0.5 / 0.3 (set on the compiled model) -> 7.8 / 9.2 %.
It grows with the peak (1 Hz, 5 cycles): 15 / 20 / 28 / 36 / 45 mT -> 4.1 / 6.3 / 11.0 / 12.5 /
12.9 %. The fastest crawl on a small grid (1-4 Hz, 28 and 40 mT) is 18.9 mm/s (0.31 body
lengths/s, 40 mT at 2 Hz) against the paper's 34 mm/s (0.56); from 3 Hz on the body no longer
settles between cycles and progress collapses. The field reversed, the crawler stays put
(-0.1 %): a one-way crawler.

Dual-direction crawler (not tuned), 30 mT, 1 Hz, 5 cycles: with an upward storage field it
crawls towards -x, -1.1 % per cycle; reversed, towards +x, +1.2 % (balanced, tau 6e-4 s). It
goes both ways, mirror-symmetrically as its structure demands, but an order of magnitude
slower than the crawler (its forward is +x by convention, see
:data:`~magbots.profiles.CRAWLERS`). Neither crawler's folds bring two non-adjacent cells
into contact (none in 2 cycles at 28-45 mT with "cell-contact" switched on), so the scenes
leave that effect out. At the presets' timesteps runs repeat exactly; at fine timesteps a
1e-6 relative change of the field moves a cycle by up to a few % (``magbots bench accuracy``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import mujoco
import numpy as np

from magbots.diagnostics import collect_warnings, reset_warnings, state_is_finite
from magbots.errors import InputError
from magbots.physics.builder import build
from magbots.physics.model import BuiltModel
from magbots.presets import Preset
from magbots.profiles import CRAWLERS, CrawlerCycle, CrawlerDirection, FieldProfile
from magbots.scene import Scene, load_scene

#: Loss time of the elastomers' joint damping, b = k * tau (s). PDMS and Ecoflex have loss
#: tangents of about 0.05-0.2 at 1-10 Hz; tau = tan(delta) / omega at the first bending modes
#: of a cell (omega ~ 2 pi * 50-100 Hz here) gives 1e-4 to 6e-4 s. CHOSEN at the upper end of
#: that range, because below it the crawler's dynamics has no converged answer: at 3e-4 s and
#: timesteps under 1e-4 s (where the discrete integrator's numerical damping no longer hides
#: it) the gait is chaotic, a 1e-6 relative change of the field moves one cycle's strain by up
#: to 40 %, and even 7-cycle means scatter from 8 % to 12.5 % between 8, 12 and 16 segments per
#: cell. At 6e-4 s the same runs repeat to about 0.2 % and agree within about 6 % over n = 8-24
#: and dt = 3e-5 to 5e-4 s (``magbots bench accuracy``, crawler rows). Alternatives: 3e-4 s
#: (the range's middle, chaotic); 1e-3 s (regular too, but a loss tangent of 0.4-0.6 at the
#: cells' first modes, above PDMS's). The film hinges' fold mode is slower (about 10 Hz), where
#: a loss tangent of 0.1 would mean tau ~ 1.6e-3 s; it does not decide the chaos (1.6e-3 s on
#: the films alone leaves it) and keeps the common value.
DEFAULT_DAMPING_TIME_S = 6e-4
#: The field is held for this long between updates (s).
DEFAULT_CONTROL_DT_S = 1e-3


def apply_joint_damping(
    built: BuiltModel, damping_time_s: float, model: mujoco.MjModel | None = None
) -> None:
    """Set b = k * damping_time_s on every film and cell hinge of ``model`` (default: the
    built model's own), N m s/rad, less the preset's compensation of the discrete
    integrator's own damping (``Preset.damping_compensation``). Root dofs stay undamped
    (rigid motion is resisted only by the substrate's friction or the fluid)."""
    if not (
        isinstance(damping_time_s, int | float) and math.isfinite(damping_time_s) and damping_time_s >= 0
    ):
        raise InputError("damping_time_s", damping_time_s, "a finite number >= 0 (s)")
    m = built.model if model is None else model
    tau = built.preset.hinge_damping_time_s(damping_time_s)  # the preset's compensation
    for spring in built.film_springs + built.cell_springs:
        m.dof_damping[spring.index] = spring.stiffness_Nm_per_rad * tau


def control_substeps(preset: Preset, control_dt_s: float) -> int:
    """The number of physics steps per control step (control_dt_s rounded to whole steps)."""
    if not (isinstance(control_dt_s, int | float) and math.isfinite(control_dt_s) and control_dt_s > 0):
        raise InputError("control_dt_s", control_dt_s, "a finite number > 0 (s)")
    n = round(control_dt_s / preset.timestep_s)
    if n < 1 or abs(n * preset.timestep_s - control_dt_s) > 1e-9 * max(1.0, control_dt_s) + 1e-12:
        raise InputError(
            "control_dt_s",
            control_dt_s,
            f"a whole multiple of the preset timestep {preset.timestep_s:g} s",
        )
    return n


def body_com_m(built: BuiltModel, data: mujoco.MjData) -> np.ndarray:
    """The whole body's center of mass (3,), m, from the current qpos."""
    mujoco.mj_kinematics(built.model, data)
    mujoco.mj_comPos(built.model, data)
    return data.subtree_com[0].copy()  # the world body holds no mass: the robot's COM


@dataclass
class RolloutResult:
    """A rollout's record, one row per recorded control step.

    Attributes:
        times_s: (n,) times.
        com_m: (n, 3) center of mass.
        field_T: (n, 3) applied field.
        completed: the rollout reached its duration (False: stopped on instability).
        warnings: MuJoCo warnings and non-finite-state reports, as text.
    """

    times_s: np.ndarray
    com_m: np.ndarray
    field_T: np.ndarray
    completed: bool
    warnings: list[str] = field(default_factory=list)


class Rollout:
    """Runs a built model under a field profile (see the module docstring)."""

    def __init__(
        self,
        built: BuiltModel,
        damping_time_s: float = DEFAULT_DAMPING_TIME_S,
        control_dt_s: float = DEFAULT_CONTROL_DT_S,
    ):
        self.built = built
        apply_joint_damping(built, damping_time_s)
        self.substeps = control_substeps(built.preset, control_dt_s)
        self.control_dt_s = self.substeps * built.preset.timestep_s
        self.data = mujoco.MjData(built.model)

    def reset(self) -> None:
        mujoco.mj_resetData(self.built.model, self.data)
        mujoco.mj_forward(self.built.model, self.data)

    def run(
        self,
        profile: FieldProfile,
        duration_s: float,
        record_every: int = 1,
        on_step: object = None,
    ) -> RolloutResult:
        """Reset, then run ``duration_s`` (rounded up to control steps). ``on_step(data)``, if
        given, is called after every recorded control step (e.g. to render frames)."""
        if not (isinstance(duration_s, int | float) and math.isfinite(duration_s) and duration_s > 0):
            raise InputError("duration_s", duration_s, "a finite number > 0 (s)")
        m, d, built = self.built.model, self.data, self.built
        self.reset()
        reset_warnings(d)
        n_ctrl = math.ceil(duration_s / self.control_dt_s - 1e-9)
        times, coms, fields = [0.0], [body_com_m(built, d)], [np.zeros(3)]
        warnings: list[str] = []
        completed = True
        counts = d.warning.number  # a live view: cheap to test every control step
        qpos, qvel = d.qpos, d.qvel
        for k in range(n_ctrl):
            t = k * self.control_dt_s
            b = profile.value(t + 0.5 * self.control_dt_s)  # midpoint of the hold
            built.set_field(d, b)
            mujoco.mj_step(m, d, self.substeps)
            if counts.any() or not (math.isfinite(float(qpos.sum())) and math.isfinite(float(qvel.sum()))):
                warnings = collect_warnings(d)
                if not state_is_finite(d):
                    warnings.append(f"non-finite state at t = {d.time:.6g} s")
                completed = False
                break
            if (k + 1) % record_every == 0 or k == n_ctrl - 1:
                times.append((k + 1) * self.control_dt_s)
                coms.append(body_com_m(built, d))
                fields.append(b)
                if on_step is not None:
                    on_step(d)  # type: ignore[operator]
        return RolloutResult(np.array(times), np.array(coms), np.array(fields), completed, warnings)


def crawl(
    scene: Scene | str,
    peak_mT: float = 28.0,
    cycles: int = 5,
    frequency_hz: float = 1.0,
    reverse: bool = False,
    preset: Preset | str | None = None,
    damping_time_s: float = DEFAULT_DAMPING_TIME_S,
    **profile_overrides: object,
) -> dict:
    """Run the paper's crawler cycle on a crawler scene and measure its progress.

    The profile is :class:`~magbots.profiles.CrawlerCycle` with the scene's storage sign
    (:data:`~magbots.profiles.CRAWLERS`; a scene not listed there: +1, forward +x), every
    field sign flipped by ``reverse``. Progress is the whole body's center-of-mass
    displacement along the scene's forward x direction, over the whole run.

    Returns the ``magbots crawl`` JSON contract: ``strain_per_cycle`` (displacement per
    cycle / body length, signed, + = the scene's forward), ``displacement_mm``,
    ``speed_mm_s``, ``speed_bl_s`` (same sign), ``strain_each_cycle`` (each whole cycle's
    strain, in order), ``cycles``, ``warnings``; and ``scene``,
    ``peak_mT``, ``frequency_hz``, ``reverse``, ``duration_s``, ``forward_x`` (+1/-1, the
    world direction called forward), ``com_dx_mm`` (world x displacement), ``completed``
    (False if the run stopped on an instability, which ``warnings`` then explains).
    """
    if isinstance(scene, str):
        scene = load_scene(scene)
    if not isinstance(cycles, int) or isinstance(cycles, bool) or cycles < 1:
        raise InputError("cycles", cycles, "an integer >= 1")
    direction = CRAWLERS.get(scene.name, CrawlerDirection(storage_sign=+1, forward_x=+1))
    sign = direction.storage_sign * (-1 if reverse else 1)
    profile = CrawlerCycle(peak_mT=peak_mT, frequency_hz=frequency_hz, sign=sign, **profile_overrides)  # type: ignore[arg-type]
    if profile.peak_abs_mT > scene.field.coil_limit_mT:
        raise InputError(
            "peak_mT", peak_mT, f"at most the scene's coil limit {scene.field.coil_limit_mT:g} mT"
        )
    built = build(scene, preset)
    rollout = Rollout(built, damping_time_s=damping_time_s)
    per_cycle_steps = profile.period_s / rollout.control_dt_s
    result = rollout.run(profile, cycles * profile.period_s, record_every=max(1, round(per_cycle_steps / 20)))
    elapsed = float(result.times_s[-1])
    dx_m = float(result.com_m[-1, 0] - result.com_m[0, 0])
    forward_m = dx_m * direction.forward_x
    body_length_m = scene.structure.length_m
    done_cycles = elapsed / profile.period_s
    # Each whole cycle's progress, from the center of mass interpolated at the cycle bounds
    # (a cycle need not end on a control step).
    bounds_s = np.arange(math.floor(done_cycles + 1e-9) + 1) * profile.period_s
    x_fwd = np.interp(bounds_s, result.times_s, result.com_m[:, 0] * direction.forward_x)
    strain_each = [float(v) for v in np.diff(x_fwd) / body_length_m]
    per_cycle_m = forward_m / done_cycles if done_cycles > 0 else 0.0
    speed = forward_m / elapsed if elapsed > 0 else 0.0
    return {
        "scene": scene.name,
        "peak_mT": float(peak_mT),
        "frequency_hz": float(frequency_hz),
        "reverse": bool(reverse),
        "cycles": cycles,
        "duration_s": elapsed,
        "forward_x": direction.forward_x,
        "com_dx_mm": dx_m * 1e3,
        "completed": result.completed,
        "strain_per_cycle": per_cycle_m / body_length_m,
        "strain_each_cycle": strain_each,
        "displacement_mm": forward_m * 1e3,
        "speed_mm_s": speed * 1e3,
        "speed_bl_s": speed / body_length_m,
        "warnings": result.warnings,
    }
