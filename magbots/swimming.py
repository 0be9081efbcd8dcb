"""The frog swimmer (SPEC.md 2.5) under the paper's stroke, and its measurement (``magbots swim``).

Planar two-leg model. The paper's robot is two crossed four-cell systems (eight cells, four
legs) meeting at their middle S joints. Each system is a chain non-magnetic | A | magnetic
| S | magnetic | A | non-magnetic: the S joint is the robot's centre and each half of the
chain is one leg (a magnetic "muscle" cell and a non-magnetic "foot" joined by the A joint
in the middle of the leg). The two systems are identical, perpendicular and driven by the
same vertical field, so each carries half of the weight, half of the buoyancy and half of
the thrust and drag: one free chain in the x-z plane (scene ``frog-swimmer``) moves
vertically like the whole robot (the crossing's hydrodynamic interaction is neglected).
Planar joints: x slide, z slide, pitch; z is up, the swim direction.

Control robot (scene ``frog-swimmer-control``): "symmetric joints in the middle of each
leg (bending only)". In the planar chain the joints in the middle of the legs are the two
outer joints; the control makes them symmetric joints (S) with a gap of 0.01 mm, whose free
range (under 8 deg with the film inside, 0.5 deg outside) is negligible: each leg is then
stiff both ways, its cells bending beyond that (the same block stiffness as the swimmer's A
joints), so the control can neither fold its feet away in the recovery stroke nor differ
from the swimmer in the power stroke. Everything else is the swimmer's.

The stroke (magbots.profiles.SwimmerCycle, 7 cycles in 2.45 s):
- negative thrust, positive field: the muscles lift the legs' outer ends (magnetizations
  -x | +x), pushing water up; the swimmer's A joints fold (film below, the foot trails), so
  the feet slide through the water edge-on: little drag;
- positive thrust, negative field: the legs sweep down; the A joints are blocked, the leg
  is stiff and broad and pushes water down (the power stroke). The middle S joint folds up
  to 163 deg this way (film inside) and 50 deg the other (film outside): the legs end the
  power stroke hanging down, the paper's 15 mm maximum vertical extension;
- glide at zero field: the soft middle joint (film bending only) keeps the legs trailing
  and the robot coasts on its added mass.

Physics at this scale (see magbots/physics/fluid.py and buoyancy.py): Re = 400-2000, so the
drag is quadratic (C_d = 1.2 broadside, Blasius skin friction edge-on); the added mass
(2.35x the cells' mass) is what lets the robot glide: without it the drag relaxation time
m / (rho C_d A v) is ~3 ms and the robot sinks at its terminal speed (53 mm/s) in every
glide. The muscles' torque is small (M = 16.35 kA/m: m = 4.3e-4 A m^2 per muscle), so the
stroke needs ~190 mT; the stroke's timing and fields are fitted below.

Measurement. ``displacement_mm`` is the upward displacement (+ = up) of the robot's centre
(:func:`body_centre_m`: the middle S joint, the frog's body; the centre of mass moves with
the legs' swing) over the run, ``com_displacement_mm`` the centre of mass's;
``phase_velocity_mm_s[p]`` is the centre's mean vertical velocity over every control step
whose midpoint lies in phase p, over all cycles (its displacement there over its time);
``speed_bl_s`` divides the mean speed by the chain's length (31 mm, the robot's span).
The field is written once per control step (1 ms), never per physics substep
(:class:`magbots.locomotion.Rollout`), and every MuJoCo warning or non-finite state is
reported in ``warnings`` (the run stops there, ``completed`` = False).

Calibration. References (SPEC 2.5): after 7 cycles in 2.45 s the swimmer's displacement is
2.5x the control's; in the negative-thrust phase the swimmer moves at -70 mm/s, the control
at -155 mm/s. Fitted by hand on a grid (``python -m magbots.swimming`` prints the check),
on the converged model (6 segments per cell at dt = 1.25e-4 s, which agrees within 3 %
with "accurate" and with 20 segments at 2.5e-4 s); every other number is measured or
reasoned in the scene and material files:

| fitted parameter | value | where |
| --- | --- | --- |
| fields +B (negative thrust), -B (power stroke) | 190 mT, 190 mT | SWIMMER_THRUST_MT, _POWER_MT |
| phase shares negative thrust / positive thrust / glide | 0.36 / 0.35 / 0.29 | SWIMMER_*_SHARE |
| the legs' A-joint fold stiffness | 6.0e-7 N m/rad (1.4x film bending) | envs/frog-swimmer.toml |

Measured with the scenes' "accurate" preset (7 cycles):

| quantity | swimmer | control | reference | error |
| --- | --- | --- | --- | --- |
| displacement (mm) | +97.2 | +34.3 | ratio 2.5 | ratio 2.83 (+13 %) |
| negative-thrust velocity (mm/s) | -80.9 | -153.1 | -70 / -155 | +16 % / -1 % |
| positive-thrust velocity (mm/s) | +179.6 | +180.0 | | |
| glide velocity (mm/s) | +21.4 | +21.9 | | |

Discretization matters here: with "balanced" (0.5 ms) the swimmer's negative-thrust
velocity is -64 mm/s (ratio 2.84), with "fast" -37 mm/s (ratio 3.09): the feet's fold under
drag needs dt <= 2.5e-4 s. Sensitivity (converged resolution): leg-joint fold stiffnesses
from 4e-7 to 8e-7 N m/rad give a 75-88 mm rise, but there is a cliff just below (4e-7 with
a 0.40 negative-thrust share: the swimmer sinks, -15 mm); the fitted 6e-7 keeps a margin.
Not modelled: the crossing of the two leg pairs (hydrodynamic interaction), the free
surface (the paper's floating at 40 mT), wakes and vortex shedding (the fluid model is
stateless).
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from magbots.errors import InputError
from magbots.locomotion import DEFAULT_CONTROL_DT_S, DEFAULT_DAMPING_TIME_S, Rollout
from magbots.physics.builder import build
from magbots.physics.model import BuiltModel
from magbots.presets import Preset
from magbots.profiles import SWIMMER_PHASES, SwimmerCycle, register_paper_profile
from magbots.scene import Scene, load_scene

#: FITTED (see the module docstring): the stroke's positive (negative-thrust) field, mT.
SWIMMER_THRUST_MT = 190.0
#: FITTED: the stroke's negative (power-stroke) field magnitude, mT.
SWIMMER_POWER_MT = 190.0
#: FITTED: the shares of the cycle in the negative- and positive-thrust phases (the glide
#: takes the rest, 29 %). The paper gives the phases' order, not their timing.
SWIMMER_NEGATIVE_THRUST_SHARE = 0.36
SWIMMER_POSITIVE_THRUST_SHARE = 0.35
SWIMMER_SCENES = ("frog-swimmer", "frog-swimmer-control")
#: The paper's references (SPEC.md 2.5).
REFERENCE = {"displacement_ratio": 2.5, "swimmer_negative_thrust_mm_s": -70.0,
             "control_negative_thrust_mm_s": -155.0}


def swimmer_profile(**overrides: object) -> SwimmerCycle:
    """The paper's stroke with the calibrated fields; keyword overrides go to SwimmerCycle."""
    kw: dict[str, object] = {"thrust_mT": SWIMMER_THRUST_MT, "power_mT": SWIMMER_POWER_MT,
                             "negative_thrust_share": SWIMMER_NEGATIVE_THRUST_SHARE,
                             "positive_thrust_share": SWIMMER_POSITIVE_THRUST_SHARE}
    kw.update(overrides)
    return SwimmerCycle(**kw)  # type: ignore[arg-type]


for _name in SWIMMER_SCENES:
    register_paper_profile(_name, swimmer_profile)


def body_centre_m(built: BuiltModel, data: mujoco.MjData) -> np.ndarray:
    """The robot's centre (3,), m: the middle of the chain's middle joint (an even number of
    cells: for the swimmer, the S joint where the legs meet, the frog's body), or the middle
    of the middle cell (an odd number). Unlike the centre of mass it does not move when the
    legs swing (a 15 mm leg swinging by 90 deg moves the centre of mass by ~4 mm within a
    100 ms phase: 40 mm/s of apparent velocity)."""
    segs = built.segments
    n_cells = built.scene.structure.n_cells
    def tip(seg) -> np.ndarray:
        return data.xpos[seg.body_id] + data.xmat[seg.body_id].reshape(3, 3)[:, 0] * seg.length_m
    if n_cells % 2 == 0:
        left = [s for s in segs if s.cell == n_cells // 2 - 1][-1]
        right = next(s for s in segs if s.cell == n_cells // 2)
        return 0.5 * (tip(left) + data.xpos[right.body_id])
    mid = [s for s in segs if s.cell == n_cells // 2]
    return 0.5 * (data.xpos[mid[0].body_id] + tip(mid[-1]))


def swim(scene: Scene | str, cycles: int = 7, preset: Preset | str | None = None,
         damping_time_s: float = DEFAULT_DAMPING_TIME_S, control_dt_s: float = DEFAULT_CONTROL_DT_S,
         profile: SwimmerCycle | None = None, **profile_overrides: object) -> dict:
    """Run ``cycles`` strokes of the swimmer profile on a swimmer scene (from rest) and
    measure it. Returns the ``magbots swim`` JSON contract: ``displacement_mm`` (upward +),
    ``duration_s``, ``mean_speed_mm_s``, ``speed_bl_s``, ``phase_velocity_mm_s``
    {negative_thrust, positive_thrust, glide}, ``warnings``; plus ``scene``, ``cycles``,
    ``completed``, ``period_s``, ``thrust_mT``, ``power_mT``."""
    if isinstance(scene, str):
        scene = load_scene(scene)
    if not isinstance(cycles, int) or isinstance(cycles, bool) or cycles < 1:
        raise InputError("cycles", cycles, "an integer >= 1")
    if not scene.has("fluid"):
        raise InputError("scene", scene.name, 'a scene with the "fluid" effect (a swimmer)')
    if profile is None:
        profile = swimmer_profile(**profile_overrides)
    elif profile_overrides:
        raise InputError("profile_overrides", sorted(profile_overrides), "none when a profile is given")
    if profile.peak_abs_mT > scene.field.coil_limit_mT:
        raise InputError("field", profile.peak_abs_mT,
                         f"at most the scene's coil limit {scene.field.coil_limit_mT:g} mT")
    built = build(scene, preset)
    rollout = Rollout(built, damping_time_s=damping_time_s, control_dt_s=control_dt_s)
    first = mujoco.MjData(built.model)
    mujoco.mj_forward(built.model, first)
    centre = [body_centre_m(built, first)]
    result = rollout.run(profile, cycles * profile.period_s, record_every=1,
                         on_step=lambda d: centre.append(body_centre_m(built, d)))
    t = result.times_s
    z = np.array(centre)[: len(t), 2]
    com_dz = float(result.com_m[-1, 2] - result.com_m[0, 2])
    elapsed = float(t[-1] - t[0])
    dz = np.diff(z)
    dt = np.diff(t)
    names = np.array([profile.phase_name(float(m)) for m in 0.5 * (t[1:] + t[:-1])])
    phase_velocity = {}
    for p in SWIMMER_PHASES:
        sel = names == p
        total = float(np.sum(dt[sel]))
        phase_velocity[p] = float(np.sum(dz[sel]) / total * 1e3) if total > 0 else 0.0
    displacement = float(z[-1] - z[0]) if len(z) > 1 else 0.0
    speed = displacement / elapsed if elapsed > 0 else 0.0
    out = {
        "scene": scene.name,
        "cycles": cycles,
        "period_s": float(profile.period_s),
        "thrust_mT": float(profile.thrust_mT),
        "power_mT": float(profile.power_mT),
        "completed": result.completed,
        "displacement_mm": displacement * 1e3,
        "duration_s": elapsed,
        "mean_speed_mm_s": speed * 1e3,
        "speed_bl_s": speed / scene.structure.length_m,
        "phase_velocity_mm_s": phase_velocity,
        "com_displacement_mm": com_dz * 1e3,
        "warnings": list(result.warnings),
    }
    for key, value in list(out.items()):
        if isinstance(value, float) and not math.isfinite(value):
            out[key] = None
            out["warnings"].append(f"{key} is not finite")
    for p, value in list(phase_velocity.items()):
        if not math.isfinite(value):
            phase_velocity[p] = None  # type: ignore[assignment]
            out["warnings"].append(f"phase_velocity_mm_s.{p} is not finite")
    return out


def compare(cycles: int = 7, preset: Preset | str | None = None, **profile_overrides: object) -> dict:
    """Swimmer against control (the calibration's view): both results and the ratios."""
    sw = swim("frog-swimmer", cycles, preset, **profile_overrides)
    ct = swim("frog-swimmer-control", cycles, preset, **profile_overrides)
    ratio = sw["displacement_mm"] / ct["displacement_mm"] if ct["displacement_mm"] else math.inf
    return {"swimmer": sw, "control": ct, "displacement_ratio": ratio, "reference": REFERENCE}


if __name__ == "__main__":  # python -m magbots.swimming: the calibration check
    import json

    print(json.dumps(compare(), indent=2))
