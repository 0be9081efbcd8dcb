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

* ``film_crossing_m``: how far from the joint the film's free surface crosses itself (0
  when it does not; the FE models no film self-contact).

The numbers of assets/joints.toml come from two such curves by the rules written in its
comments (the A fold: the energy-equivalent spring at the crease's closing, read off the
curve :func:`fold_to_closing` follows), as functions here (:func:`derive_fold_stiffness`, :func:`derive_stop`,
:func:`derive_joint_numbers`; ``python -m magbots.reference.joints`` prints them beside the
file's; tests/test_joint_derivation.py re-derives them).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from magbots.design import Cell, Joint, Structure
from magbots.errors import InputError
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
    #: per point: how far from the joint (m, reference) the film's free surface crosses
    #: itself (0: it does not; film self-contact is not modelled), film_surface_crossing_m
    film_crossing_m: list[float] = field(default_factory=list)
    failed_at_mT: list[float] = field(default_factory=list)
    #: fold_to_closing only: the lowest field (mT) found with the crease closed (the joint
    #: snapped, or the film's free surface crossing itself) and which of the two it was
    closed_at_mT: float | None = None
    closed_by: str | None = None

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


def film_surface_crossing_m(model: ReferenceModel, U: np.ndarray) -> float:
    """How far the film's free surface (the face away from the cells) at the first joint
    crosses itself: the larger reference distance from the joint of the two crossing
    segments' far ends (m); 0 when it does not cross. Folded with its film inside, the film
    is squeezed into the crease and its free surface folds in; film self-contact is not
    modelled, so past the touching point the FE lets it pass through itself."""
    jt, t_f = model.structure.joints[0], model.structure.film.thickness_m
    z_free = model.t_c + t_f if jt.side > 0 else -t_f
    X = model.X
    nodes = np.nonzero(np.abs(X[1] - z_free) < 1e-9)[0]
    nodes = nodes[np.argsort(X[0, nodes])]
    p = X[:, nodes] + U.reshape(-1, 2).T[:, nodes]
    a, d = p[:, :-1], np.diff(p, axis=1)  # segments a_i + s d_i

    def cross(u: np.ndarray, v: np.ndarray) -> np.ndarray:
        return u[0] * v[1] - u[1] * v[0]

    ai, di, aj, dj = a[:, :, None], d[:, :, None], a[:, None, :], d[:, None, :]
    hit = ((cross(di, aj - ai) * cross(di, aj + dj - ai) < 0)
           & (cross(dj, ai - aj) * cross(dj, ai + di - aj) < 0))
    hit &= np.triu(np.ones(hit.shape, dtype=bool), k=2)  # distinct, non-adjacent segments
    if not hit.any():
        return 0.0
    i, j = np.nonzero(hit)
    left, right = (model.layout.cells[k] for k in (model.layout.joints[0], model.layout.joints[0] + 1))
    x_joint = 0.5 * (left.x0_m + left.length_m + right.x0_m)  # the middle of the gap
    far = np.maximum(np.abs(X[0, nodes[i]] - x_joint), np.abs(X[0, nodes[j + 1]] - x_joint))
    return float(far.max())


class _Recorder:
    """The model of one two-cell joint and the measures of joint_curve's points."""

    def __init__(self, kind: str, gap_m: float | None, mesh: MeshParams | None, penalty: float | None,
                 structure: Structure | None):
        st = structure or joint_structure(kind, gap_m)
        if len(st.cells) != 2 or st.joints[0].kind != kind or st.joints[0].side != 1:
            raise ValueError(f"structure: two cells joined by one {kind} joint with its film on top "
                             "(side +1)")
        kw = {} if penalty is None else {"penalty": penalty}
        self.model = ReferenceModel(st, mesh=mesh, gravity=False, substrate=False, clamped=True, **kw)
        cell, film = st.cells[0], st.film
        e_c = get_material(cell.material).youngs_modulus_Pa
        e_f = get_material(film.material).youngs_modulus_Pa
        self.ei = bilayer_bending_stiffness(e_c, cell.thickness_m, e_f, film.thickness_m, cell.width_m)
        self.length_m = cell.length_m
        self.curve = JointCurve(kind, self.model.layout.cells[1].x0_m - cell.length_m)

    def solve(self, b_mT: float, field_angle_deg: float, start, snap: str = "relax"):
        phi = math.radians(field_angle_deg)
        return self.model.solve((b_mT * 1e-3 * math.cos(phi), b_mT * 1e-3 * math.sin(phi)), start=start,
                                snap=snap)

    def point(self, b_mT: float, sol) -> dict:
        model = self.model
        moment = right_cell_torque_Nm(model, sol.U, sol.field_T)
        turning = model.joint_turning(sol.U)[0][0]
        ee = model.asm.element_energy(sol.U)
        return {"fields_mT": b_mT, "moment_Nm": moment, "turning_rad": turning,
                "joint_rad": turning - 7.0 * moment * self.length_m / (8.0 * self.ei),
                "film_J": float(ee[model.mesh.body == FILM_BODY].sum()),
                "cells_J": float(ee[model.mesh.body != FILM_BODY].sum()),
                "film_crossing_m": film_surface_crossing_m(model, sol.U)}

    def append(self, point: dict) -> None:
        for key, value in point.items():
            getattr(self.curve, key).append(value)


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
    rec = _Recorder(kind, gap_m, mesh, penalty, structure)
    start = None
    last_sign = 0.0
    for b in fields_mT:
        sign = math.copysign(1.0, b)
        if sign != last_sign:
            start, last_sign = None, sign
        sol = rec.solve(b, field_angle_deg, start)
        if not sol.path.converged:
            rec.curve.failed_at_mT.append(b)
            start = None
            continue
        start = sol
        rec.append(rec.point(b, sol))
    return rec.curve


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
#: 2 E / theta^2 at the crease's closing: the last state of the A film-inside curve before
#: the film's free surface, squeezed into the crease, touches itself, or the joint snaps shut
#: (the limit point), whichever comes first (fold_to_closing). A state is past the closing
#: when the load stepping cannot reach it from the state before without the relaxation (a
#: limit point), when its joint angle jumps from the state before by more than SNAP_JUMP_DEG
#: (a snap the Newton iteration crosses by itself), when its tangent is not positive definite,
#: when its joint angle is past SHUT_DEG (folded shut: a state after a snap, which the first
#: field of a continuation could reach from zero unseen), or when the film's free surface
#: crosses itself (film_surface_crossing_m > 0).
SNAP_JUMP_DEG = 20.0
#: The open fold ends below 115 deg on every mesh measured (the frog leg's at 117 deg;
#: docs/fidelity.md), the shut states after the snap lie at 150-180 deg.
SHUT_DEG = 140.0
#: fold_to_closing bisects the closing field to this relative width; 2 E / theta^2 is flat
#: there (within 0.4 % over the last 0.05 mT before the closing on the default mesh).
CLOSING_FIELD_RTOL = 5e-3
#: The continuation that finds the standard joint's closing on any mesh (mT): it lies at
#: 0.37-1.93 mT on the meshes refined(0.5) to refined(6) (another joint, e.g. the frog leg's,
#: needs its own fields).
FOLD_LADDER_MT = tuple(round(0.05 * i, 2) for i in range(1, 61))
#: The short continuation the test uses on the default mesh: 1.0 mT is open (101.9 deg),
#: 1.05 mT has the film's free surface crossing itself (105.8 deg).
FOLD_FIELDS_MT = (1.0, 1.05, 1.1, 1.15, 1.2)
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


def fold_to_closing(fields_mT: tuple[float, ...] | list[float] = FOLD_LADDER_MT,
                    mesh: MeshParams | None = None, field_angle_deg: float = EASY_FIELD_DEG,
                    rtol: float = CLOSING_FIELD_RTOL, structure: Structure | None = None) -> JointCurve:
    """The A film-inside curve up to the crease's closing (see SNAP_JUMP_DEG): the
    continuation over ``fields_mT`` (ascending; every solve without the relaxation) stops at
    the first state past the closing; the field between the last state before it and that one
    is then bisected, each trial from the last state before, to a relative width ``rtol``,
    and the closed end is solved again from the last open state (open now, the continuation
    goes on from it). The curve holds the states before the closing (its last point the last one, within
    ``rtol`` in field of the closing); ``closed_at_mT`` is the lowest closed field found,
    ``closed_by`` "snap" or "film contact". Raises ValueError when the first field is
    already past the closing or the last is not."""
    if not fields_mT or list(fields_mT) != sorted(fields_mT) or min(fields_mT) <= 0:
        raise InputError("fields_mT", list(fields_mT), "ascending positive fields (mT)",
                         where="fold_to_closing")
    rec = _Recorder("A", None, mesh, None, structure)
    state: dict = {"sol": None, "point": None}

    def closing(b: float) -> tuple[str | None, object, dict | None]:
        sol = rec.solve(b, field_angle_deg, state["sol"], snap="off")
        if not sol.path.converged or sol.path.stable is False:
            return "snap", sol, None
        pt = rec.point(b, sol)
        prev = state["point"]
        if abs(math.degrees(pt["joint_rad"])) > SHUT_DEG or (
                prev is not None and abs(math.degrees(pt["joint_rad"] - prev["joint_rad"])) > SNAP_JUMP_DEG):
            return "snap", sol, pt
        if pt["film_crossing_m"] > 0.0:
            return "film contact", sol, pt
        return None, sol, pt

    pending = list(fields_mT)
    while True:
        hi = None
        while pending:
            b = pending.pop(0)
            why, sol, pt = closing(b)
            if why:
                hi, rec.curve.closed_by = b, why
                break
            state.update(sol=sol, point=pt)
            rec.append(pt)
        if state["point"] is None:
            raise ValueError(f"the A crease is already closed ({rec.curve.closed_by}) at the first of "
                             f"{list(fields_mT)} mT: start lower")
        if hi is None:
            raise ValueError(f"the A crease does not close within {list(fields_mT)} mT (last joint angle "
                             f"{closing_angle_deg(rec.curve):.1f} deg): go higher")
        lo = state["point"]["fields_mT"]
        while hi - lo > rtol * hi:
            mid = 0.5 * (lo + hi)
            why, sol, pt = closing(mid)
            if why:
                hi, rec.curve.closed_by = mid, why
            else:
                lo = mid
                state.update(sol=sol, point=pt)
                rec.append(pt)
        # confirm from the last open state: a coarse field step can turn a fast but smooth fold
        # into an angle jump; reached now in a short step, it is open, and the ladder goes on
        why, sol, pt = closing(hi)
        if why:
            rec.curve.closed_by = why
            break
        state.update(sol=sol, point=pt)
        rec.append(pt)
        rec.curve.closed_by = None
    rec.curve.closed_at_mT = hi
    return rec.curve


def closing_angle_deg(curve: JointCurve) -> float:
    """The joint angle of the last state before the crease's closing (deg)."""
    return math.degrees(abs(curve.joint_rad[-1]))


def derive_fold_stiffness(curve: JointCurve, rtol: float = CLOSING_FIELD_RTOL) -> float:
    """The A fold stiffness by the rule of assets/joints.toml: the energy-equivalent linear
    spring 2 E / theta^2 at the crease's closing, i.e. at the last point of a fold_to_closing
    curve (N m/rad). Raises ValueError when the curve does not end at a closing located to
    ``rtol`` in field (no closing found, or its last point farther below it)."""
    c = curve.closed_at_mT
    if c is None or not curve.fields_mT or c - curve.fields_mT[-1] > rtol * c * (1 + 1e-9):
        raise ValueError(f"the {curve.kind} curve does not end at the crease's closing located to {rtol:g} "
                         f"in field (closed at {c} mT; its last point at "
                         f"{curve.fields_mT[-1] if curve.fields_mT else None} mT): use fold_to_closing")
    return float(energy_equivalent_stiffness(curve)[-1])


def fold_rule_alternatives(curve: JointCurve) -> dict[str, float]:
    """The A fold rule and the alternatives docs/fidelity.md weighs, on a fold_to_closing
    curve (N m/rad; the curve taken piecewise linear in the joint angle from (0, 0), so the
    two fits need a curve from small angles on, as FOLD_LADDER_MT's):
    ``energy_at_closing`` (the rule: 2 E / theta^2 at the closing), ``secant_at_closing``
    (M / theta there), ``energy_fit`` (the k of E = k theta^2 / 2 by least squares over
    [0, theta_c], continuous in theta), ``moment_fit`` (M = k theta likewise)."""
    th = np.concatenate([[0.0], np.abs(curve.joint_rad)])
    mo = np.concatenate([[0.0], np.abs(curve.moment_Nm)])
    en = np.concatenate([[0.0], np.array(curve.film_J) + np.array(curve.cells_J)])
    g = np.linspace(0.0, th[-1], 4001)
    e_g, m_g = np.interp(g, th, en), np.interp(g, th, mo)

    def integral(y: np.ndarray) -> float:  # trapezoids on g (np.trapezoid needs numpy 2)
        return float(np.sum(0.5 * (y[1:] + y[:-1]) * np.diff(g)))

    return {"energy_at_closing": derive_fold_stiffness(curve),
            "secant_at_closing": float(mo[-1] / th[-1]),
            "energy_fit": 2.0 * integral(e_g * g**2) / integral(g**4),
            "moment_fit": integral(m_g * g) / integral(g**2)}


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


def derive_joint_numbers(mesh: MeshParams | None = None, stop: bool = True,
                         fold_fields_mT: tuple[float, ...] = FOLD_LADDER_MT,
                         curves: dict | None = None) -> dict:
    """The FE-derived numbers of assets/joints.toml, under its keys: the A fold stiffness
    from the A film-inside curve up to its crease's closing (fold_to_closing over
    ``fold_fields_mT``), and (``stop``) the S outside stop and its stiffness from the S
    film-outside curve at STOP_FIELDS_MT (default mesh: ~10 s and ~10 s on one core).
    ``curves``: a dict that receives the two curves (keys "A", "S")."""
    a = fold_to_closing(fold_fields_mT, mesh=mesh)
    out: dict = {"asymmetric": {"fold_stiffness_Nm_per_rad": derive_fold_stiffness(a)}}
    if curves is not None:
        curves["A"] = a
    if stop:
        s_curve = joint_curve("S", list(STOP_FIELDS_MT), OUTSIDE_FIELD_DEG, mesh=mesh)
        theta0, k = derive_stop(s_curve)
        out["symmetric"] = {"outside_stop_deg": theta0, "block_stiffness_Nm_per_rad": k}
        if curves is not None:
            curves["S"] = s_curve
    return out


def main(argv: list[str] | None = None) -> int:
    """Print the derived numbers beside a joints file's (default assets/joints.toml)."""
    import argparse
    import tomllib

    p = argparse.ArgumentParser(prog="python -m magbots.reference.joints", description=main.__doc__)
    p.add_argument("--refine", type=float, default=1.0, help="mesh refinement factor (MeshParams.refined)")
    p.add_argument("--file", default=str(JOINTS_FILE), help="the joints file to compare with")
    p.add_argument("--no-stop", action="store_true", help="the A fold only (skip the S outside curve)")
    args = p.parse_args(argv)
    with open(args.file, "rb") as f:
        shipped = tomllib.load(f)
    curves: dict = {}
    derived = derive_joint_numbers(MeshParams().refined(args.refine), stop=not args.no_stop, curves=curves)
    a = curves["A"]
    alt = ", ".join(f"{k} {v:.4g}" for k, v in fold_rule_alternatives(a).items())
    print(f"A film inside: the crease closes ({a.closed_by}) at {closing_angle_deg(a):.2f} deg, "
          f"{a.fields_mT[-1]:.4g}-{a.closed_at_mT:.4g} mT, moment {a.moment_Nm[-1]:.4g} N m, film / cells "
          f"{a.film_J[-1] * 1e3:.4f} / {a.cells_J[-1] * 1e3:.4f} mJ; N m/rad: {alt}")
    for section, values in derived.items():
        for key, value in values.items():
            ref = shipped.get(section, {}).get(key)
            rel = f"{value / float(ref) - 1:+.1%}" if isinstance(ref, int | float) else "-"
            print(f"[{section}] {key}: derived {value:.4g}, file {ref} ({rel})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
