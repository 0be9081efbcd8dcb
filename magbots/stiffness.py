"""Effective stiffness of a 2D structure (SPEC.md section 2: "the slope of reaction stress
(force / (out-of-plane width x side length)) against nominal strain in a small uniaxial
compression of the equilibrium shape at a fixed field, in kPa").

Method: the equilibrium at the field is found first (magbots.statics_planar). Two rigid,
frictionless platens normal to ``axis`` then touch the shape at its extremes along it (the
segment boxes' in-plane corners within ``TOUCH_TOLERANCE_M`` of the extreme) and move in
by half of strain x extent each: the touching corners' coordinates along the axis are held
at the platens by equality constraints in the same Newton balance (field held fixed, the
structure free to slide along the platens and to turn). The platens are unilateral: after
each balance any other corner found past a platen is added to the held set, and a held
corner the platen would have to pull is let go, and the balance is repeated until the set
stands (at most ``MAX_PLATEN_PASSES``). Without that, a structure whose extremes differ by
more than the touch tolerance (a lattice's rings in one column, a few micrometres apart)
would be pushed at one ring only and the others would pass through the platen (measured:
a 2 x 2 packed lattice's reading halved between ring gaps of 0.01 and 0.05 mm for that
reason alone). The reaction is the sum of the
constraint multipliers on one platen (the two agree at balance; their mean is reported);
stress = reaction / (W x side), side = the structure's outer size at rest across the axis;
stiffness = stress / strain. The compression is applied in ``RAMP_STEPS`` increments.
The same measurement at half the strain is returned beside it: a small-strain (linear)
reading agrees with it (``strain_check``).

The segments are rigid along their axis (they bend at their hinges only), so a straight
side in line with the platens reads as rigid here, and a flat structure's reading comes
from its hinges alone. ``axial_limit_kPa`` is the stiffness the cells' own axial
compliance allows the structure's sides along the axis (E A / L in series and parallel,
checked against the FE reference's straight bar in magbots.reference.axial); a reading
above ``AXIAL_LIMIT_FRACTION`` of it is flagged (docs/metamaterials.md, "Axial compliance").
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from magbots import measure_2d
from magbots.errors import InputError
from magbots.materials import get_material
from magbots.physics.model import BuiltModel
from magbots.reports_2d import AXIS_INDEX, field_vector_T
from magbots.statics_planar import PlanarStaticSolver

TOUCH_TOLERANCE_M = 1e-6
RAMP_STEPS = 4
#: balances per ramp step while the platens' touching set changes (unilateral platens)
MAX_PLATEN_PASSES = 8
#: a held corner whose multiplier pulls by more than this (N) is let go
PLATEN_PULL_TOLERANCE_N = 1e-9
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
    #: the state the structure settles in when the platens are withdrawn at the end, and how
    #: far its energy lies below the equilibrium the test started from (J; ~0 when it returns)
    unloaded_qpos: np.ndarray | None = None
    unloaded_drop_J: float = 0.0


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


def _total_energy(built: BuiltModel, solver: PlanarStaticSolver, interaction: bool = True) -> float:
    """Strain + magnetic energy (J), and the interaction's energy_J unless ``interaction``
    is False."""
    from magbots import measure

    e = measure.energies(built, solver.data)
    inter = built.interaction.energy_J(solver.data) if built.interaction is not None and interaction else 0.0
    return e.strain_J + e.magnetic_J + inter


def _interaction_load(built: BuiltModel, solver: PlanarStaticSolver) -> np.ndarray | None:
    """The magnetic interaction's generalized force (nv,) at the solver's state where the
    solve takes it as a load refreshed to a fixed point (statics_planar.INTERACTION_MODEL
    "fixed-point"), else None. That force (the surface charges') is not the gradient of
    energy_J (a volume quadrature), so the stored energy's change counts the interaction as
    the work done against its force along the compression, as the platens' work is
    counted: the identity then checks the balance itself, not the two quadratures' gap."""
    newton = getattr(solver, "energy_newton", None)
    if built.interaction is None or newton is None or newton.interaction_model != "fixed-point":
        return None
    return newton.interaction_force(solver.data.qpos.copy())


def compress(
    built: BuiltModel,
    field_mT: float,
    axis: str = "x",
    strain: float = DEFAULT_STRAIN,
    solver: PlanarStaticSolver | None = None,
    unload: bool = False,
) -> Compression:
    """One compression test (see the module docstring); ``solver`` may hold the
    equilibrium already (it is solved again at the field, warm-started), and is left at the
    uncompressed equilibrium. ``unload``: withdraw the platens at the end and solve again at
    the field from the compressed state (``unloaded_qpos``, ``unloaded_drop_J``)."""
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
    load0 = _interaction_load(built, solver)
    by_load = load0 is not None  # the interaction's energy as the work against its force
    stored0 = _total_energy(built, solver, interaction=False) if by_load else energy0
    q_prev, load_prev, against = solver.data.qpos.copy(), load0, 0.0
    # the structure may slide along the compression axis between the platens
    slide = built.root_dofs[0] if ax == 0 else built.root_dofs[1]
    solver.release_dofs([int(slide)])
    x = platens.corners(solver.data)[..., ax]
    # one touching corner per segment (two corners of one rigid segment would be redundant)
    left = _touching(platens, x, x < lo + TOUCH_TOLERANCE_M, lowest=True, data=solver.data)
    right = _touching(platens, x, x > hi - TOUCH_TOLERANCE_M, lowest=False, data=solver.data)
    solver.hold_points(left + right, ax, _targets(left, right, lo, hi))
    converged = base.converged
    work, previous_force, previous_delta = 0.0, 0.0, 0.0
    n_closure = 2 * len(solver.closures)
    reached = strain
    try:
        for k in range(1, RAMP_STEPS + 1):
            delta = strain * extent * k / RAMP_STEPS
            left_at, right_at = lo + delta / 2.0, hi - delta / 2.0
            for _ in range(MAX_PLATEN_PASSES):
                solver.set_hold_targets(_targets(left, right, left_at, right_at))
                r = solver.solve(field_T)
                converged = converged and r.converged and r.method.startswith("newton")
                warnings += r.warnings
                mu = solver.multipliers[n_closure:]
                balanced = r.converged and len(mu) == len(left) + len(right)
                if not balanced:
                    break  # a failed balance: its multipliers say nothing of this set
                push = np.concatenate([mu[: len(left)], -mu[len(left) :]])
                left, right, changed = _platen_set(platens, solver.data, left, right, push[: len(left)],
                                                   push[len(left) :], left_at, right_at)
                if not changed:
                    break
                if not left or not right:  # a platen let go of every corner: no compression
                    balanced = False
                    warnings.append("a platen lost contact with the structure (every corner it held "
                                    "pulled on it)")
                    break
                solver.hold_points(left + right, ax, _targets(left, right, left_at, right_at))
            else:
                converged = False
                warnings.append(f"the platens' touching set still changed after {MAX_PLATEN_PASSES} balances")
            if not balanced:
                converged = False
                reached = previous_delta / extent
                warnings.append(f"the compression's balance failed at strain {delta / extent:.3g}: "
                                f"the reading is the last balanced step's (strain {reached:.3g})")
                break
            force = 0.5 * float(np.sum(push))
            work += 0.5 * (force + previous_force) * (delta - previous_delta)
            previous_force, previous_delta = force, delta
            if by_load:
                q, load = solver.data.qpos.copy(), _interaction_load(built, solver)
                against -= 0.5 * float((load + load_prev) @ (q - q_prev))
                q_prev, load_prev = q, load
        stored1 = _total_energy(built, solver, interaction=not by_load)
        unloaded_qpos, drop = None, 0.0
        if unload:  # withdraw the platens: does the structure return to where it started?
            solver.release_points()
            solver.release_dofs([])
        if unload and solver.solve(field_T).converged:
            unloaded_qpos, drop = solver.data.qpos.copy(), energy0 - _total_energy(built, solver)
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
        stress / reached * 1e-3 if reached > 0.0 else math.nan,  # no balanced step: none
        bool(converged),
        warnings,
        extent,
        work,
        stored1 - stored0 + against,
        unloaded_qpos,
        drop,
    )


def _targets(left: list, right: list, left_at: float, right_at: float) -> np.ndarray:
    """The held corners' platen coordinates, left ones first."""
    return np.array([left_at] * len(left) + [right_at] * len(right))


def _platen_set(platens: _Platens, data: mujoco.MjData, left: list, right: list,
                push_left: np.ndarray, push_right: np.ndarray, left_at: float,
                right_at: float) -> tuple[list, list, bool]:
    """The platens' next touching set: held corners the platen pulls (push below
    -``PLATEN_PULL_TOLERANCE_N``) let go, corners past a platen (beyond the touch tolerance)
    added; ``changed`` when either happened."""
    keep_left = [p for p, f in zip(left, push_left, strict=True) if f >= -PLATEN_PULL_TOLERANCE_N]
    keep_right = [p for p, f in zip(right, push_right, strict=True) if f >= -PLATEN_PULL_TOLERANCE_N]
    x = platens.corners(data)[..., platens.axis]
    add_left = _touching(platens, x, x < left_at - TOUCH_TOLERANCE_M, lowest=True, data=data,
                         held=left)
    add_right = _touching(platens, x, x > right_at + TOUCH_TOLERANCE_M, lowest=False, data=data,
                          held=right)
    changed = bool(add_left or add_right) or len(keep_left) < len(left) or len(keep_right) < len(right)
    return keep_left + add_left, keep_right + add_right, changed


def _touching(platens: _Platens, x: np.ndarray, mask: np.ndarray, lowest: bool,
              data: mujoco.MjData, held: list | None = None) -> list:
    """(body, local corner) of each segment that touches: its most extreme corner; corners of
    two segments that are one point (a joint's vertex) count once (a repeated constraint),
    and so do corners at a point already ``held``."""
    out = []
    points = platens.corners(data)
    seen = [data.xpos[b] + data.xmat[b].reshape(3, 3) @ local for b, local in (held or [])]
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


def axial_limit_kPa(built: BuiltModel, axis: str) -> float:
    """The effective stiffness (kPa, SPEC's stress over strain) that the cells' own axial
    compliance allows a structure whose sides along ``axis`` carry the load as straight
    bars: per ring two sides of ``cells_per_side`` cells, each E W T_c / L_side with
    E = 3 G_c (the uniaxial modulus of an incompressible neo-Hookean cell with free
    sides); a lattice's rings across the axis in parallel, along it in series; over the
    structure's rest extents along and across the axis. Corners, bridges and the rings'
    contacts only add compliance, so no structure of these cells is stiffer than this."""
    st = built.scene.structure
    cell = st.cells[0]
    modulus = 3.0 * get_material(cell.material).shear_modulus_Pa
    side = sum(c.length_m for c in st.cells[: st.cells_per_side])
    rows, cols = (st.lattice.rows, st.lattice.cols) if st.lattice is not None else (1, 1)
    along, across = (cols, rows) if axis == "x" else (rows, cols)
    k = 2 * across * modulus * cell.width_m * cell.thickness_m / (along * side)
    along_m, across_m = _rest_side_m(built, AXIS_INDEX[axis]), _rest_side_m(built, 1 - AXIS_INDEX[axis])
    return k * along_m / (cell.width_m * across_m) / 1e3


def _finite(value: float) -> float | None:
    """A reading as JSON: None where no compression step balanced (never NaN)."""
    return float(value) if math.isfinite(value) else None


def stiffness_report(built: BuiltModel, field_mT: float, axis: str, strain: float) -> dict:
    """The `magbots stiffness --json` object."""
    solver = PlanarStaticSolver(built)  # one solver: the second test starts at the equilibrium
    main = compress(built, field_mT, axis, strain, solver, unload=True)
    settled = []
    for _ in range(SETTLE_PASSES):
        if main.unloaded_qpos is None or main.unloaded_drop_J <= WORK_AGREEMENT * abs(main.work_J):
            break
        # the equilibrium found first was metastable: the compression released it into a lower
        # state, which the platens' withdrawal left it in; measure that one instead
        settled.append(main.unloaded_drop_J)
        solver.data.qpos[:] = main.unloaded_qpos
        mujoco.mj_forward(solver.model, solver.data)
        main = compress(built, field_mT, axis, strain, solver, unload=True)
    half = compress(built, field_mT, axis, strain / 2.0, solver)
    readable = math.isfinite(main.stiffness_kPa) and math.isfinite(half.stiffness_kPa)
    spread = (abs(main.stiffness_kPa - half.stiffness_kPa) / max(abs(main.stiffness_kPa), 1e-300)
              if readable else None)
    warnings = list(dict.fromkeys(main.warnings + half.warnings))
    if settled:
        warnings.append(
            "the equilibrium found first was metastable: the compression released it into a state "
            + ", then ".join(f"{d * 1e3:.2e} mJ" for d in settled)
            + " lower, and the reading is that state's"
        )
    if spread is not None and spread > STRAIN_AGREEMENT:
        warnings.append(
            f"stiffness at strain {strain:g} and {strain / 2:g} differ by {spread:.1%}: "
            "not in the linear (small-strain) range"
        )
    limit = axial_limit_kPa(built, axis)
    if math.isfinite(main.stiffness_kPa) and main.stiffness_kPa > AXIAL_LIMIT_FRACTION * limit:
        series = 1.0 / (1.0 / main.stiffness_kPa + 1.0 / limit)
        warnings.append(
            f"the reading is {main.stiffness_kPa / limit:.0%} of the stiffness the cells' own axial "
            f"compliance allows ({limit:.3g} kPa): the segments are rigid along their axis, so the "
            f"reading is outside the model's range (in series with it, {series:.3g} kPa)"
        )
    scale = max(abs(main.work_J), abs(main.energy_change_J), 1e-300)
    mismatch = abs(main.work_J - main.energy_change_J) / scale
    if math.isfinite(main.stiffness_kPa) and mismatch > WORK_AGREEMENT:
        warnings.append(
            f"the platens' work and the energy stored differ by {mismatch:.0%}: the compression "
            f"did not follow one smooth balance (a jump to another state, or a contact or platen "
            f"set that changed within a ramp step)"
        )
    return {
        "scene": built.scene.name,
        "field_mT": field_mT,
        "axis": axis,
        "effective_stiffness_kPa": _finite(main.stiffness_kPa),
        "strain": strain,
        "force_N": main.force_N,
        "stress_Pa": main.stress_Pa,
        "extent_mm": main.extent_m * 1e3,
        "strain_check": {
            "strain": strain / 2.0,
            "effective_stiffness_kPa": _finite(half.stiffness_kPa),
            "relative_difference": spread,
        },
        "axial_limit_kPa": limit,
        "work_mJ": main.work_J * 1e3,
        "energy_change_mJ": main.energy_change_J * 1e3,
        "converged": bool(main.converged and half.converged),
        "warnings": warnings,
    }


#: the half-strain reading must agree to this for the reading to count as linear
STRAIN_AGREEMENT = 0.1
#: the platens' work (trapezoid over the ramp) and the stored energy change must agree to
#: this, or the reading is flagged (the identity tests/test_stiffness.py checks to 2 %)
WORK_AGREEMENT = 0.1
#: a reading above this fraction of axial_limit_kPa is flagged: the cells' axial compliance,
#: in series, would lower it by 9 % or more
AXIAL_LIMIT_FRACTION = 0.1
#: how many times a metastable start is replaced by the state the compression released it into
SETTLE_PASSES = 2
