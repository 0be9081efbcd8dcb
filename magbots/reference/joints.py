"""Moment-angle curves of one film joint from the FE reference (issue 9, item 3).

Set-up: two cells joined by one joint (A: touching; S: a gap), film on top (+z); the left
cell non-magnetic and clamped at its left end, the right cell magnetized +x; a vertical
field B loads the joint with the magnetic couple on the right cell, no gravity, no
substrate. The field has a fixed direction at ``field_angle_deg`` from +x and a growing
magnitude: +170 deg turns the right cell counter-clockwise (a valley: the film inside the
fold) towards 170 deg, -170 deg clockwise (a mountain: the film outside). A direction close
to anti-parallel keeps a couple m B sin(angle - turning) on the cell up to large turnings,
which a vertical field (whose couple vanishes at 90 deg) cannot.

At each converged field the curve records:
* ``moment_Nm``: the magnetic torque on the right cell, ``int (F M) x B dV`` (N m): what the
  joint carries at equilibrium;
* ``turning_rad``: the turning of the mid-plane between the middles of the two cells;
* ``joint_rad``: that turning less the beam-theory bending of the cells' own halves,
  ``7 M L / (8 EI)`` (uniform moment M over the left half, linearly falling over the right
  half, EI of the bilayer): the part the reduced model puts in its joint;
* the strain energy in the film and in the cells (J).

The numbers of assets/joints.toml come from two such curves by the rules written in its
comments, as functions here (:func:`derive_fold_stiffness`, :func:`derive_stop`,
:func:`derive_joint_numbers`; ``python -m magbots.reference.joints`` prints them beside the
file's; tests/test_joint_derivation.py re-derives them).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from magbots.design import Cell, Joint, Structure
from magbots.materials import get_material
from magbots.physics.joint_model import JOINTS_FILE
from magbots.reference.mesh import FILM_BODY, MeshParams
from magbots.reference.model import ReferenceModel
from magbots.theory import bilayer_bending_stiffness


@dataclass
class JointCurve:
    kind: str
    gap_m: float
    fields_mT: list[float] = field(default_factory=list)
    moment_Nm: list[float] = field(default_factory=list)
    turning_rad: list[float] = field(default_factory=list)
    joint_rad: list[float] = field(default_factory=list)
    film_J: list[float] = field(default_factory=list)
    cells_J: list[float] = field(default_factory=list)
    failed_at_mT: list[float] = field(default_factory=list)

    def as_dict(self) -> dict:
        return self.__dict__.copy()


def joint_structure(kind: str, gap_m: float | None = None) -> Structure:
    left = Cell(magnetization=None)
    right = Cell(magnetization=(1.0, 0.0))
    joint = Joint(kind=kind, side=1, gap_m=gap_m if kind == "S" else None)
    return Structure(cells=(left, right), joints=(joint,))


def right_cell_torque_Nm(model: ReferenceModel, U: np.ndarray, field_T: tuple[float, float]) -> float:
    """int (F M) x B dV over the magnetic elements (N m, counter-clockwise in x-z positive)."""
    asm = model.asm
    F = asm.deformation_gradient(U)  # (E, Q, 2, 2)
    M = model.mesh.magnetization  # (2, E)
    FM = np.einsum("eqiJ,Je->eqi", F, M)
    bx, bz = field_T
    # torque about +y of a moment (m_x, m_z) in (B_x, B_z): CCW from +x to +z is -y; we
    # report the CCW (x -> z) sense: m_x B_z - m_z B_x
    tau = FM[..., 0] * bz - FM[..., 1] * bx
    return float(np.sum(tau * asm.dx))


def joint_curve(
    kind: str,
    fields_mT: list[float],
    field_angle_deg: float = 90.0,
    gap_m: float | None = None,
    mesh: MeshParams | None = None,
    penalty: float | None = None,
    structure: Structure | None = None,
) -> JointCurve:
    """Follow the field magnitudes in order (a continuation; a sign change restarts from
    zero; a negative magnitude reverses the direction). ``structure``: another pair of
    cells and its joint (left cell non-magnetic, right cell magnetized +x, film on top, as
    joint_structure's), e.g. the frog swimmer's leg; default: the standard cells."""
    st = structure or joint_structure(kind, gap_m)
    if len(st.cells) != 2 or st.joints[0].kind != kind or st.joints[0].side != 1:
        raise ValueError(f"structure: two cells joined by one {kind} joint with its film on top (side +1)")
    kw = {} if penalty is None else {"penalty": penalty}
    model = ReferenceModel(st, mesh=mesh, gravity=False, substrate=False, clamped=True, **kw)
    cell, film = st.cells[0], st.film
    e_c = get_material(cell.material).youngs_modulus_Pa
    e_f = get_material(film.material).youngs_modulus_Pa
    ei = bilayer_bending_stiffness(e_c, cell.thickness_m, e_f, film.thickness_m, cell.width_m)
    curve = JointCurve(kind, model.layout.cells[1].x0_m - cell.length_m)
    start = None
    last_sign = 0.0
    for b in fields_mT:
        sign = math.copysign(1.0, b)
        if sign != last_sign:
            start, last_sign = None, sign
        phi = math.radians(field_angle_deg)
        sol = model.solve((b * 1e-3 * math.cos(phi), b * 1e-3 * math.sin(phi)), start=start)
        if not sol.path.converged:
            curve.failed_at_mT.append(b)
            start = None
            continue
        start = sol
        moment = right_cell_torque_Nm(model, sol.U, sol.field_T)
        turning = model.joint_turning(sol.U)[0][0]
        ee = model.asm.element_energy(sol.U)
        curve.fields_mT.append(b)
        curve.moment_Nm.append(moment)
        curve.turning_rad.append(turning)
        curve.joint_rad.append(turning - 7.0 * moment * cell.length_m / (8.0 * ei))
        curve.film_J.append(float(ee[model.mesh.body == FILM_BODY].sum()))
        curve.cells_J.append(float(ee[model.mesh.body != FILM_BODY].sum()))
    return curve


def secant_stiffness(curve: JointCurve, max_angle_rad: float, sign: float) -> float | None:
    """Least-squares slope M / theta through the origin of the points on one side with
    |joint angle| <= max_angle_rad (N m/rad)."""
    th = np.array(curve.joint_rad)
    mo = np.array(curve.moment_Nm)
    sel = (np.sign(th) == sign) & (np.abs(th) <= max_angle_rad) & (np.abs(th) > 0)
    if not sel.any():
        return None
    return float(np.sum(mo[sel] * th[sel]) / np.sum(th[sel] ** 2))


# --------------------------------------------------------------------------- the derivation

#: The field directions of the two curves the derivation reads (deg from +x): +170 folds the
#: A joint with its film inside (the easy side), -170 the S joint with its film outside.
EASY_FIELD_DEG = 170.0
OUTSIDE_FIELD_DEG = -170.0
#: assets/joints.toml [asymmetric] fold_stiffness: the energy-equivalent linear spring
#: 2 E / theta^2 at this joint angle (the angle the chains' A joints reach near 10 mT).
FOLD_ANGLE_DEG = 100.0
#: Fields (mT) of the A curve that bracket FOLD_ANGLE_DEG on the default mesh (97.9 and
#: 101.9 deg); the joint snaps shut past 1.15 mT.
FOLD_FIELDS_MT = (0.95, 1.0)
#: assets/joints.toml [symmetric] outside_stop_deg / block_stiffness: the least-squares line
#: through the S film-outside curve's points past the slip (the end faces in contact, 89-116
#: deg on the default mesh).
STOP_FIELDS_MT = (0.5, 1.0, 2.0, 5.0, 10.0)
#: Below this joint angle (deg) a point of the S outside curve is not past the slip (the far
#: corners still hold at 54-61 deg): derive_stop refuses it.
SLIP_ANGLE_DEG = 85.0


def energy_equivalent_stiffness(curve: JointCurve) -> np.ndarray:
    """2 E / theta^2 at every point of the curve (N m/rad), E the film + cells strain energy:
    the linear spring that stores the FE's energy at the FE's joint angle."""
    energy = np.array(curve.film_J) + np.array(curve.cells_J)
    return 2.0 * energy / np.array(curve.joint_rad) ** 2


def derive_fold_stiffness(curve: JointCurve, angle_deg: float = FOLD_ANGLE_DEG,
                          max_bracket_deg: float = 10.0) -> float:
    """The A fold stiffness by the rule of assets/joints.toml: the energy-equivalent linear
    spring 2 E / theta^2 at ``angle_deg``, interpolated linearly in the joint angle between
    the two consecutive points of the curve that bracket it (N m/rad). Raises ValueError
    when no pair of consecutive points within ``max_bracket_deg`` of each other brackets the
    angle (the curve does not reach it, or snaps across it)."""
    th = np.degrees(np.abs(np.array(curve.joint_rad)))
    k = energy_equivalent_stiffness(curve)
    for i in range(len(th) - 1):
        lo, hi = th[i], th[i + 1]
        if lo <= angle_deg <= hi and hi - lo <= max_bracket_deg:
            return float(np.interp(angle_deg, [lo, hi], [k[i], k[i + 1]]))
    raise ValueError(f"no two consecutive points of the {curve.kind} curve within {max_bracket_deg} deg "
                     f"bracket {angle_deg} deg (joint angles {np.round(th, 1).tolist()} deg at "
                     f"{curve.fields_mT} mT; failed at {curve.failed_at_mT})")


def derive_stop(curve: JointCurve, slip_angle_deg: float = SLIP_ANGLE_DEG) -> tuple[float, float]:
    """The S joint's outside stop by the rule of assets/joints.toml: the least-squares line
    M = k (theta - theta_0) through every point of the curve (magnitudes of moment and joint
    angle); returns (theta_0 in deg, k in N m/rad). Raises ValueError for fewer than two
    points or a point below ``slip_angle_deg`` (not past the slip: the corners still hold)."""
    th = np.abs(np.array(curve.joint_rad))
    mo = np.abs(np.array(curve.moment_Nm))
    if len(th) < 2 or np.degrees(th).min() < slip_angle_deg:
        raise ValueError(f"the stop line needs two or more points past the slip (> {slip_angle_deg} deg), "
                         f"not {np.round(np.degrees(th), 1).tolist()} deg at {curve.fields_mT} mT "
                         f"(failed at {curve.failed_at_mT})")
    k, c = np.polyfit(th, mo, 1)
    return float(math.degrees(-c / k)), float(k)


def derive_joint_numbers(mesh: MeshParams | None = None, stop: bool = True) -> dict:
    """The FE-derived numbers of assets/joints.toml, under its keys: the A fold stiffness
    from the A film-inside curve at FOLD_FIELDS_MT, and (``stop``) the S outside stop and
    its stiffness from the S film-outside curve at STOP_FIELDS_MT (default mesh: ~2 s and
    ~10 s on one core)."""
    a = joint_curve("A", list(FOLD_FIELDS_MT), EASY_FIELD_DEG, mesh=mesh)
    out: dict = {"asymmetric": {"fold_stiffness_Nm_per_rad": derive_fold_stiffness(a)}}
    if stop:
        theta0, k = derive_stop(joint_curve("S", list(STOP_FIELDS_MT), OUTSIDE_FIELD_DEG, mesh=mesh))
        out["symmetric"] = {"outside_stop_deg": theta0, "block_stiffness_Nm_per_rad": k}
    return out


def main(argv: list[str] | None = None) -> int:
    """Print the derived numbers beside a joints file's (default assets/joints.toml)."""
    import argparse
    import tomllib

    p = argparse.ArgumentParser(prog="python -m magbots.reference.joints", description=main.__doc__)
    p.add_argument("--refine", type=float, default=1.0, help="mesh refinement factor (MeshParams.refined)")
    p.add_argument("--file", default=str(JOINTS_FILE), help="the joints file to compare with")
    args = p.parse_args(argv)
    with open(args.file, "rb") as f:
        shipped = tomllib.load(f)
    derived = derive_joint_numbers(MeshParams().refined(args.refine))
    for section, values in derived.items():
        for key, value in values.items():
            ref = shipped.get(section, {}).get(key)
            rel = f"{value / float(ref) - 1:+.1%}" if isinstance(ref, int | float) else "-"
            print(f"[{section}] {key}: derived {value:.4g}, file {ref} ({rel})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
