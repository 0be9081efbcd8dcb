"""Effective stiffness of a 2D structure (SPEC.md section 2: "the slope of reaction stress
(force / (out-of-plane width x side length)) against nominal strain in a small uniaxial
compression of the equilibrium shape at a fixed field, in kPa").

Method: the equilibrium at the field is found first (magbots.statics_planar). Two rigid,
frictionless platens normal to ``axis`` then touch the shape at its extremes along it (the
segment boxes' in-plane corners within ``TOUCH_TOLERANCE_M`` of the extreme) and move in
by half of strain x extent each: those corners' coordinates along the axis are held at the
platens by equality constraints in the same Newton balance (field held fixed, the structure
free to slide along the platens and to turn), valid while the touching set does not change
(small strain; the reading at half the strain checks it). The reaction is the sum of the
constraint multipliers on one platen (the two agree at balance; their mean is reported);
stress = reaction / (W x side), side = the structure's outer size at rest across the axis;
stiffness = stress / strain. The compression is applied in ``RAMP_STEPS`` increments.
The same measurement at half the strain is returned beside it: a small-strain (linear)
reading agrees with it (``strain_check``).
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from magbots import measure_2d
from magbots.errors import InputError
from magbots.physics.model import BuiltModel
from magbots.reports_2d import AXIS_INDEX, field_vector_T
from magbots.statics_planar import PlanarStaticSolver

TOUCH_TOLERANCE_M = 1e-6
RAMP_STEPS = 4
MAX_STRAIN = 0.1
#: the CLI's default strain: the ring star's reading still moves by ~4 % per halving of
#: the strain there (measured: 4.0, 5.1, 5.9, 6.4, 6.7 kPa at 0.02 ... 0.00125, fast preset)
DEFAULT_STRAIN = 0.0025


def check_strain(strain: float) -> float:
    if not (isinstance(strain, int | float) and np.isfinite(strain) and 0.0 < strain <= MAX_STRAIN):
        raise InputError("--strain", strain, f"a compression strain in (0, {MAX_STRAIN:g}]")
    return float(strain)


@dataclass
class Compression:
    strain: float
    force_N: float
    stress_Pa: float
    stiffness_kPa: float
    converged: bool
    warnings: list[str]
    extent_m: float
    work_J: float
    energy_change_J: float


class _Platens:
    """The segments' in-plane box corners, where platens touch."""

    def __init__(self, built: BuiltModel, axis: int):
        self.built, self.axis = built, axis
        self.lo, self.hi = -np.inf, np.inf
        segs = built.segments
        self.bodies = np.array([s.body_id for s in segs])
        corners = []
        for s in segs:
            half_t = s_thickness(built, s) / 2.0
            corners.append(
                [
                    [0.0, 0.0, -half_t],
                    [0.0, 0.0, half_t],
                    [s.length_m, 0.0, -half_t],
                    [s.length_m, 0.0, half_t],
                ]
            )
        self.local = np.array(corners)  # (n, 4, 3) in body frames

    def corners(self, data: mujoco.MjData) -> np.ndarray:
        rot = data.xmat[self.bodies].reshape(-1, 3, 3)
        return data.xpos[self.bodies][:, None, :] + np.einsum("nij,nkj->nki", rot, self.local)

    def extent(self, data: mujoco.MjData) -> tuple[float, float]:
        x = self.corners(data)[..., self.axis]
        return float(x.min()), float(x.max())


def s_thickness(built: BuiltModel, seg) -> float:
    return built.scene.structure.cells[seg.cell % built.scene.structure.n_cells].thickness_m


def _total_energy(built: BuiltModel, solver: PlanarStaticSolver) -> float:
    from magbots import measure

    e = measure.energies(built, solver.data)
    inter = built.interaction.energy_J(solver.data) if built.interaction is not None else 0.0
    return e.strain_J + e.magnetic_J + inter


def compress(
    built: BuiltModel,
    field_mT: float,
    axis: str = "x",
    strain: float = DEFAULT_STRAIN,
    solver: PlanarStaticSolver | None = None,
) -> Compression:
    """One compression test (see the module docstring); ``solver`` may hold the
    equilibrium already (it is solved again at the field, warm-started), and is left at the
    uncompressed equilibrium."""
    check_strain(strain)
    if not built.scene.structure.closed:
        raise InputError("scene", built.scene.name, "a 2D scene (ring or lattice) for a compression test")
    if axis not in ("x", "y"):
        raise InputError("--axis", axis, '"x" or "y" (in the structure\'s plane)')
    ax = AXIS_INDEX[axis]
    solver = solver or PlanarStaticSolver(built)
    field_T = field_vector_T(built.scene, field_mT)
    base = solver.solve(field_T)
    base_q = solver.data.qpos.copy()
    warnings = list(base.warnings)
    platens = _Platens(built, ax)
    lo, hi = platens.extent(solver.data)
    extent = hi - lo
    energy0 = _total_energy(built, solver)
    # the structure may slide along the compression axis between the platens
    slide = built.root_dofs[0] if ax == 0 else built.root_dofs[1]
    solver.release_dofs([int(slide)])
    x = platens.corners(solver.data)[..., ax]
    # one touching corner per segment (two corners of one rigid segment would be redundant)
    left = _touching(platens, x, x < lo + TOUCH_TOLERANCE_M, lowest=True, data=solver.data)
    right = _touching(platens, x, x > hi - TOUCH_TOLERANCE_M, lowest=False, data=solver.data)
    points = left + right
    solver.hold_points(points, ax, np.array([lo] * len(left) + [hi] * len(right)))
    converged = base.converged
    work, previous_force, previous_delta = 0.0, 0.0, 0.0
    n_closure = 2 * len(solver.closures)
    try:
        for k in range(1, RAMP_STEPS + 1):
            delta = strain * extent * k / RAMP_STEPS
            solver.set_hold_targets(np.array([lo + delta / 2.0] * len(left)
                                             + [hi - delta / 2.0] * len(right)))
            r = solver.solve(field_T)
            converged = converged and r.converged and r.method.startswith("newton")
            warnings += r.warnings
            mu = solver.multipliers[n_closure:]
            push_left, push_right = float(np.sum(mu[: len(left)])), float(-np.sum(mu[len(left) :]))
            force = 0.5 * (push_left + push_right)
            work += 0.5 * (force + previous_force) * (delta - previous_delta)
            previous_force, previous_delta = force, delta
        energy1 = _total_energy(built, solver)
    finally:
        solver.release_points()
        solver.release_dofs([])
        solver.data.qpos[:] = base_q
        solver.data.qvel[:] = 0.0
        mujoco.mj_forward(solver.model, solver.data)
    if not converged:
        warnings.append("a compression step did not reach a stable Newton balance")
    side = _rest_side_m(built, 1 - ax if ax < 2 else 0)
    width = built.scene.structure.cells[0].width_m
    stress = previous_force / (width * side)
    return Compression(
        strain,
        previous_force,
        stress,
        stress / strain * 1e-3,
        bool(converged),
        warnings,
        extent,
        work,
        energy1 - energy0,
    )


def _touching(platens: _Platens, x: np.ndarray, mask: np.ndarray, lowest: bool,
              data: mujoco.MjData) -> list:
    """(body, local corner) of each segment that touches: its most extreme corner; corners of
    two segments that are one point (a joint's vertex) count once (a repeated constraint)."""
    out, seen = [], []
    points = platens.corners(data)
    for i in np.flatnonzero(mask.any(axis=1)):
        k = int(np.argmin(x[i]) if lowest else np.argmax(x[i]))
        p = points[i, k]
        if any(np.linalg.norm(p - q) < 1e-7 for q in seen):
            continue
        seen.append(p)
        out.append((int(platens.bodies[i]), platens.local[i, k]))
    return out


def _rest_side_m(built: BuiltModel, axis: int) -> float:
    lo, hi = _Platens(built, axis).extent(measure_2d.rest_data(built))
    return hi - lo


def stiffness_report(built: BuiltModel, field_mT: float, axis: str, strain: float) -> dict:
    """The `magbots stiffness --json` object."""
    solver = PlanarStaticSolver(built)  # one solver: the second test starts at the equilibrium
    main = compress(built, field_mT, axis, strain, solver)
    half = compress(built, field_mT, axis, strain / 2.0, solver)
    spread = abs(main.stiffness_kPa - half.stiffness_kPa) / max(abs(main.stiffness_kPa), 1e-300)
    warnings = list(dict.fromkeys(main.warnings + half.warnings))
    if spread > STRAIN_AGREEMENT:
        warnings.append(
            f"stiffness at strain {strain:g} and {strain / 2:g} differ by {spread:.1%}: "
            "not in the linear (small-strain) range"
        )
    return {
        "scene": built.scene.name,
        "field_mT": field_mT,
        "axis": axis,
        "effective_stiffness_kPa": main.stiffness_kPa,
        "strain": strain,
        "force_N": main.force_N,
        "stress_Pa": main.stress_Pa,
        "extent_mm": main.extent_m * 1e3,
        "strain_check": {
            "strain": strain / 2.0,
            "effective_stiffness_kPa": half.stiffness_kPa,
            "relative_difference": spread,
        },
        "work_mJ": main.work_J * 1e3,
        "energy_change_mJ": main.energy_change_J * 1e3,
        "converged": bool(main.converged and half.converged),
        "warnings": warnings,
    }


#: the half-strain reading must agree to this for the reading to count as linear
STRAIN_AGREEMENT = 0.1
