"""A straight bar of cells and films compressed along its axis: the FE reference's axial
stiffness against E A / L (issue 10's straight-bar check; docs/metamaterials.md, "Axial
compliance").

The reduced model's segments are rigid and its hinges bend only, so a straight bar of it
is rigid along its axis; the continuum is not. This module measures what the continuum
gives, so that the reduced model's effective-stiffness readings can be put beside the
stiffness the cells themselves would allow.

Method: the bar (an open chain of ``magbots.design`` cells, joints and films, meshed by
:mod:`magbots.reference.mesh`) stands between two rigid frictionless platens: every node
of its left end face (x = 0) is held at x = 0, every node of its right end face at
x = L (1 - strain), one node of the left face in z (the rigid motion); the rest is free
(the films' eccentric stiffness may bend the bar between the platens, the faces of its A
joints press on each other through the penalty contact of the reference). The compression
is applied in ``RAMP_STEPS`` increments, each solved by the reference's Newton from the
previous state stretched homogeneously. The reaction is the sum of the internal forces on
the right face's x dofs; the bar's axial modulus is reaction / (W T_c) / strain.

Exact answers it is checked against (tests/test_reference_axial.py): one homogeneous cell
(the neo-Hookean uniaxial closed form); cells in series with touching faces, E' W T_c / L
with E' the beam modulus of the plane idealization (material.beam_modulus_Pa), which the
film patches (E_f T_f on one face over half of each cell) and the contact penalty perturb
by a measured fraction.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from dataclasses import asdict, dataclass

import numpy as np

from magbots.design import Cell, Joint, Structure
from magbots.errors import InputError
from magbots.reference.material import Plane, beam_modulus_Pa
from magbots.reference.mesh import MeshParams
from magbots.reference.model import ReferenceModel
from magbots.reference.solver import newton

#: compression increments (each a Newton solve from the last state)
RAMP_STEPS = 4
#: the default nominal strain (the 2D stiffness command's default, magbots.stiffness)
DEFAULT_STRAIN = 0.0025
#: the largest strain this check takes (the stiffness command's bound)
MAX_STRAIN = 0.1


@dataclass(frozen=True)
class AxialResult:
    """One compression of a straight bar (SI units; ``modulus_Pa`` = stress / strain)."""

    strain: float
    length_m: float
    area_m2: float
    force_N: float
    stiffness_N_per_m: float
    modulus_Pa: float
    #: E A / L in series as a modulus: the cells and, across an S joint's gap, its film
    #: (the films beside touching cells and the contact compliance left out)
    series_modulus_Pa: float
    converged: bool
    newton_iterations: int
    warnings: tuple[str, ...] = ()


def bar(n_cells: int, kind: str = "A", side: int = -1, gap_m: float | None = None) -> Structure:
    """A straight chain of ``n_cells`` default cells (15 x 7 x 2 mm, SPEC.md section 1)
    joined by joints of one ``kind`` with their films on ``side``: a side of the 2D scenes'
    rings is ``bar(2, "A", -1)`` (2 cells per side, A joints, films outside)."""
    if not (isinstance(n_cells, int) and not isinstance(n_cells, bool) and 1 <= n_cells <= 16):
        raise InputError("n_cells", n_cells, "an integer 1..16")
    joint = Joint(kind, side, gap_m=gap_m)
    return Structure(cells=tuple(Cell() for _ in range(n_cells)), joints=(joint,) * (n_cells - 1))


def _check_strain(strain: float) -> float:
    if not (isinstance(strain, (int, float)) and math.isfinite(strain) and 0.0 < strain <= MAX_STRAIN):
        raise InputError("strain", strain, f"a number in (0, {MAX_STRAIN}]")
    return float(strain)


def compress(
    structure: Structure,
    strain: float = DEFAULT_STRAIN,
    plane: Plane = "plane-stress",
    mesh: MeshParams | None = None,
) -> AxialResult:
    """Compress the open chain ``structure`` along its axis by ``strain`` between
    frictionless platens (the module docstring) and return the reaction and modulus."""
    strain = _check_strain(strain)
    model = ReferenceModel(structure, plane=plane, mesh=mesh, gravity=False, substrate=False)
    X = model.X
    x_lo, x_hi = float(X[0].min()), float(X[0].max())
    length = x_hi - x_lo
    left = np.flatnonzero(np.abs(X[0] - x_lo) < 1e-12)
    right = np.flatnonzero(np.abs(X[0] - x_hi) < 1e-12)
    pin = int(left[np.argmin(np.abs(X[1, left] - model.t_c / 2))])
    fixed = np.concatenate([2 * left, 2 * right, [2 * pin + 1]])
    free = np.setdiff1d(np.arange(model.asm.n_dofs), fixed)
    energy, _ = model.energy_fn((0.0, 0.0))
    width = model.width_m
    area = width * min(c.thickness_m for c in structure.cells)
    series = length / _series_compliance(model, plane) / area
    U = np.zeros(model.asm.n_dofs)
    load = series * area * strain  # the reaction's scale for the tolerance
    iterations, warnings, converged = 0, [], True
    for k in range(1, RAMP_STEPS + 1):
        target = -strain * k / RAMP_STEPS * length
        guess = U.copy()
        guess[0::2] -= strain / RAMP_STEPS * (X[0] - x_lo)  # the increment, stretched homogeneously
        guess[2 * left] = 0.0
        guess[2 * right] = target
        res = newton(energy, guess, free, load)
        iterations += res.iterations
        if not res.converged:
            converged = False
            warnings += [f"ramp step {k} of {RAMP_STEPS}: " + w for w in res.warnings] or [
                f"ramp step {k} of {RAMP_STEPS} did not converge"]
            break
        U = res.U
    force = math.nan
    if converged:
        _, g, _ = energy(U, False)
        force = -float(g[2 * right].sum())  # compressive positive
        if not math.isfinite(force):
            converged, warnings = False, [*warnings, "non-finite reaction"]
    delta = strain * length
    return AxialResult(
        strain=strain,
        length_m=length,
        area_m2=area,
        force_N=force if converged else math.nan,
        stiffness_N_per_m=force / delta if converged else math.nan,
        modulus_Pa=force / area / strain if converged else math.nan,
        series_modulus_Pa=series,
        converged=converged,
        newton_iterations=iterations,
        warnings=tuple(warnings),
    )


def _series_compliance(model: ReferenceModel, plane: Plane) -> float:
    """sum L_i / (E'_c W T_c) over the cells plus g_j / (E'_f W T_f) over the S joints'
    gaps (the film alone bridges a gap), m/N: the bar's axial compliance with the films
    beside the touching cells and the contact left out."""
    layout, width = model.layout, model.width_m
    out = sum(c.length_m / (beam_modulus_Pa(c.shear_Pa, plane) * width * c.thickness_m)
              for c in layout.cells)
    film = layout.films[0] if layout.films else None
    for a, b in zip(layout.cells[:-1], layout.cells[1:], strict=True):
        gap = b.x0_m - (a.x0_m + a.length_m)
        if gap > 1e-12 and film is not None:
            out += gap / (beam_modulus_Pa(film.shear_Pa, plane) * width * film.thickness_m)
    return out


def ring_axial_limit_Pa(side_modulus_Pa: float, thickness_m: float, side_m: float) -> float:
    """The effective stiffness (SPEC's stress over strain, Pa) that a flat square ring's
    (or a packed lattice's) two sides along the axis allow by their own axial compliance:
    two bars of modulus ``side_modulus_Pa`` and cross-section W x T_c in parallel over the
    ring's extent ``side_m`` across, W cancelling: 2 E T_c / side. A lattice of such rings
    in rows and columns gives the same (rows x 2 bars in parallel, columns in series). The
    corners and the neighbours' contacts only add compliance, so it is an upper bound."""
    return 2.0 * side_modulus_Pa * thickness_m / side_m


def _row(name: str, r: AxialResult) -> dict:
    """One bar's JSON row: moduli in kPa, a failed reading's numbers null (never NaN)."""
    out = {"bar": name, **asdict(r)}
    out["warnings"] = list(r.warnings)
    for k in ("modulus_Pa", "series_modulus_Pa"):
        out[k.replace("_Pa", "_kPa")] = out.pop(k) / 1e3
    return {k: None if isinstance(v, float) and not math.isfinite(v) else v for k, v in out.items()}


def main(argv: list[str] | None = None) -> int:
    """``python -m magbots.reference.axial``: the table of docs/metamaterials.md's "Axial
    compliance" (one cell, the rings' side, longer A bars, an S bar), as text or JSON."""
    ap = argparse.ArgumentParser(prog="python -m magbots.reference.axial", description=main.__doc__)
    ap.add_argument("--strain", type=float, default=DEFAULT_STRAIN)
    ap.add_argument("--plane", choices=["plane-stress", "plane-strain"], default="plane-stress")
    ap.add_argument("--refine", type=float, default=1.0, help="mesh refinement factor (1: the default mesh)")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    try:
        _check_strain(args.strain)
        if not (math.isfinite(args.refine) and 0.5 <= args.refine <= 4.0):
            raise InputError("--refine", args.refine, "a number in [0.5, 4]")
    except InputError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    mesh = MeshParams().refined(args.refine)
    bars = {"one cell": bar(1), "ring side: 2 cells, A, film outside": bar(2, "A", -1),
            "4 cells, A, film outside": bar(4, "A", -1), "2 cells, S, film on top": bar(2, "S", 1)}
    rows = [_row(name, compress(s, args.strain, args.plane, mesh)) for name, s in bars.items()]
    side = rows[1]
    t_c, side_m = Cell().thickness_m, 2 * Cell().length_m
    limit = (ring_axial_limit_Pa(side["modulus_kPa"] * 1e3, t_c, side_m) / 1e3
             if side["modulus_kPa"] is not None else None)
    if args.json:
        print(json.dumps({"plane": args.plane, "strain": args.strain, "refine": args.refine,
                          "bars": rows, "ring_axial_limit_kPa": limit}, indent=1))
        return 0
    print(f"axial compression, strain {args.strain:g}, {args.plane}, mesh refined x{args.refine:g}")
    print(f"{'bar':<38} {'E_FE kPa':>10} {'E A/L kPa':>10} {'ratio':>7} {'F mN':>9} {'Newton':>6}")
    for r in rows:
        e, s = r["modulus_kPa"], r["series_modulus_kPa"]
        ratio = f"{e / s:7.4f}" if e is not None else "      -"
        e_txt = f"{e:10.2f}" if e is not None else "    failed"
        force = f"{r['force_N'] * 1e3:9.3f}" if r["force_N"] is not None else "        -"
        print(f"{r['bar']:<38} {e_txt} {s:10.2f} {ratio} {force} {r['newton_iterations']:6d}")
    if limit is not None:
        print(f"a flat square ring's axial limit 2 E T_c / side (side {side_m * 1e3:g} mm): {limit:.1f} kPa")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
