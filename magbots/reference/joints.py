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
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from magbots.design import Cell, Joint, Structure
from magbots.materials import get_material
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
