"""Effect "magnetic-torque": tau = m x B on every magnetic segment, inside the MuJoCo step.

Each magnetic segment carries two sites at +/- l/2 along its magnetization and, per field
axis, a pair of site actuators whose gear is written in the frame of a world site: a
force couple of magnetic charges q = |m| / l, forces +q B and -q B. Its moment is
(l e_m) x (q B) = m x B exactly, with e_m turning with the segment, and its net force is
zero (a uniform field exerts no force). ctrl of every actuator of axis a is B_a in tesla.
This runs inside every integrator stage with no Python per substep (MUJOCO4.md).
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

FIELD_FRAME_SITE = "field_frame"
_AXIS_VECTORS = {"x": np.array([1.0, 0.0, 0.0]), "y": np.array([0.0, 1.0, 0.0]),
                 "z": np.array([0.0, 0.0, 1.0])}


@dataclass
class MagneticSegment:
    body: mujoco.MjsBody
    name: str
    length_m: float
    moment_body_Am2: np.ndarray  # (3,) in the body frame


def add(spec: mujoco.MjSpec, segments: list[MagneticSegment], axes: tuple[str, ...]) -> dict[str, list[str]]:
    """Add the couples; returns actuator names per axis."""
    spec.worldbody.add_site(name=FIELD_FRAME_SITE, pos=[0.0, 0.0, 0.0], size=[1e-4, 1e-4, 1e-4], group=5)
    names: dict[str, list[str]] = {a: [] for a in axes}
    for seg in segments:
        magnitude = float(np.linalg.norm(seg.moment_body_Am2))
        direction = seg.moment_body_Am2 / magnitude
        lever = seg.length_m
        center = np.array([seg.length_m / 2.0, 0.0, 0.0])
        charge = magnitude / lever  # A m: force per tesla
        for sign, tag in ((1.0, "n"), (-1.0, "s")):
            seg.body.add_site(
                name=f"{seg.name}_{tag}",
                pos=(center + sign * lever / 2.0 * direction).tolist(),
                size=[2e-4, 2e-4, 2e-4],
                group=5,
            )
        for axis in axes:
            for sign, tag in ((1.0, "n"), (-1.0, "s")):
                name = f"{seg.name}_B{axis}_{tag}"
                gear = np.zeros(6)
                gear[:3] = sign * charge * _AXIS_VECTORS[axis]
                spec.add_actuator(
                    name=name,
                    trntype=mujoco.mjtTrn.mjTRN_SITE,
                    target=f"{seg.name}_{tag}",
                    refsite=FIELD_FRAME_SITE,
                    gear=gear.tolist(),
                    ctrllimited=False,
                )
                names[axis].append(name)
    return names


def add_stabilizer(
    spec: mujoco.MjSpec,
    segments: list[MagneticSegment],
    pitch_paths: dict[str, list[tuple[str, float]]],
    timestep_s: float,
    beta: float,
) -> list[str]:
    """The implicit part of the couple's stiffness, as damping on each segment's pitch.

    The couple m x B acts on a segment's absolute pitch like a rotational spring of
    stiffness up to k = |m| |B|, and MuJoCo integrates it explicitly: alone, a step h is
    stable only while h omega < 2 (omega^2 = k / I), which the presets' steps exceed at the
    coil limit. Semi-implicit Euler on I theta'' = -k theta with an implicit damping c
    has the update matrix [[1 - a h^2 w^2, a h], [-a h w^2, a]], a = 1 / (1 + h c / I):
    determinant a <= 1 and trace > -(1 + det) for every h once c >= h k / 2. So each
    magnetic segment gets a fixed tendon equal to its pitch (the root's pitch plus the
    signed hinges on its path, exact) and a damper actuator on it, c = beta h |m| |B|
    (ctrl = |B|, set with the field): beta = 0.5 is the linear bound, beta = 1 is backward
    Euler's own numerical damping of that mode (zeta = h omega / 2); the presets use
    ``Preset.magnetic_damping`` (see there for the value and why). MuJoCo's implicit
    integrators (discrete included) take actuator damping implicitly.

    What it changes: nothing at rest (it is a damping, so every static equilibrium is the
    same), and O(h) in motion: a damping torque beta h |m| |B| theta' next to the couple's
    |m| |B| sin(angle), i.e. a relative size beta h theta' (about 2 % at h = 1 ms, beta = 2
    and a 10 rad/s fold). It vanishes as h -> 0. Alternatives kept out: a timestep lowered
    to the limit at the strongest field (about 7x the cost of the fast preset at 200 mT),
    or the orientation-dependent stiffness |m| |B| cos(angle) refreshed every step
    (Python per substep).
    It is switched on per segment only where the explicit couple needs it: ctrl is |B| when
    h omega_i(|B|) > Preset.magnetic_damping_onset, else 0 (``stabilizer_onset_T``, applied by
    BuiltModel.set_field), so at the paper's fields and the balanced and accurate steps the
    dynamics are exactly those of the plain couple.
    Returns the damper actuators' names (the clamped root segment, which cannot turn, gets
    none).
    """
    names = []
    for seg in segments:
        path = pitch_paths[seg.name]
        if not path:
            continue
        tendon = spec.add_tendon(name=f"{seg.name}_pitch")
        for joint, sign in path:
            tendon.wrap_joint(joint, sign)
        actuator = spec.add_actuator(
            name=f"{seg.name}_field_damper", trntype=mujoco.mjtTrn.mjTRN_TENDON, target=tendon.name
        )
        actuator.set_to_damper(kv=beta * timestep_s * float(np.linalg.norm(seg.moment_body_Am2)))
        actuator.ctrllimited = False  # ctrl is |B| >= 0, written only by BuiltModel.set_field
        names.append(actuator.name)
    return names


def stabilizer_onset_T(model: mujoco.MjModel, body_ids, moments_Am2, timestep_s: float,
                       onset: float) -> np.ndarray:
    """|B| (T) above which each segment's damper is on: h^2 |m| |B| / I = onset^2, with
    ``onset`` = Preset.magnetic_damping_onset (h omega)."""
    inertia = model.body_inertia[np.asarray(body_ids, dtype=int), 1]
    return onset_field_T(inertia, np.asarray(moments_Am2, dtype=float), timestep_s, onset)


def onset_field_T(inertia_kg_m2, moment_Am2, timestep_s: float, onset: float):
    """The stabilizer's onset law h^2 |m| |B| / I = onset^2, solved for |B| (T): pitch
    inertia ``inertia_kg_m2`` and moment magnitude ``moment_Am2`` (scalars or arrays)."""
    return onset**2 * inertia_kg_m2 / (timestep_s**2 * moment_Am2)


#: Fraction of the single-segment estimate 2 / omega (below) that keeps the explicit
#: magnetic couple stable: measured on the eight-cell chain at 200 mT (free and on the
#: substrate, fast and balanced presets): 0.5 still diverged in some cases, 0.25 never did.
MAGNETIC_STABILITY_SAFETY = 0.25


def stable_timestep_s(
    model: mujoco.MjModel, segments, field_magnitude_T: float, safety: float = MAGNETIC_STABILITY_SAFETY
) -> float:
    """Largest timestep at which the magnetic couple stays numerically stable at |B|.

    MuJoCo integrates actuator forces explicitly (no position derivative enters even the
    implicit and discrete integrators), and the couple acts on a segment like a rotational
    spring of stiffness |m| |B| about its own axis: with the segment's inertia I about y the
    explicit limit is h < 2 / omega, omega = sqrt(|m| |B| / I) (MUJOCO4.md), times
    ``safety`` (MAGNETIC_STABILITY_SAFETY for undamped dynamics: the chain's coupled modes).
    Shortest, lightest segments (the half-length end segments) set it. Returns inf without
    field or magnetic segments.
    """
    if field_magnitude_T <= 0.0:
        return float("inf")
    best = float("inf")
    for seg in segments:
        m = float(np.linalg.norm(seg.moment_body_Am2))
        if m > 0.0:
            inertia = float(model.body_inertia[seg.body_id][1])
            best = min(best, 2.0 / np.sqrt(m * field_magnitude_T / inertia))
    return safety * best


def moments_world(built, data: mujoco.MjData) -> np.ndarray:
    """Magnetic moments of all segments in the world frame, shape (n_segments, 3), A m^2."""
    out = np.empty((len(built.segments), 3))
    for i, seg in enumerate(built.segments):
        out[i] = data.xmat[seg.body_id].reshape(3, 3) @ seg.moment_body_Am2
    return out


def torque(moment_Am2: np.ndarray, field_T: np.ndarray) -> np.ndarray:
    """tau = m x B (N m); broadcasts over leading dimensions."""
    return np.cross(moment_Am2, field_T)


def magnetic_energy_J(moments_world_Am2: np.ndarray, field_T: np.ndarray) -> float:
    """U = -sum m . B (J)."""
    return float(-np.sum(moments_world_Am2 @ np.asarray(field_T, dtype=float)))
