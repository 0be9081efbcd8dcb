"""The paper's analytic theory (SPEC section 1) and the beam theory behind it.

Pure functions, SI units throughout, no MuJoCo. They give the reference values
that the simulator is judged against in the small-deflection limit:

* Eq. (1), :func:`v_bend`: normalized tip deflection of a bending chain,
* Eq. (2), :func:`v_fold`: normalized tip deflection of a folding chain,
* the normalizations of the paper (:func:`normalized_field`,
  :func:`magnetic_energy_scale_J`),
* the beam models from which Eq. (1) and Eq. (2) follow *exactly*
  (:func:`bilayer_bending_stiffness`, :func:`fold_hinge_length`,
  :func:`film_hinge_stiffness`, :func:`cantilever_small_deflection`),
* the exact large-deflection solution of a magnetic cantilever
  (:func:`cantilever_large_deflection`), to see where the linear theory stops.

Notation: ``alpha = G_cell / G_film`` (modulus ratio), ``beta = T_cell / T_film``
(thickness ratio), ``Bn = M_cell B / G_cell`` (normalized field, dimensionless),
``v = v_max / L`` (tip deflection over cell length, dimensionless).

Where Eq. (1) and Eq. (2) come from (both identities are exact and tested):

* **Bending, Eq. (1).** A cantilever of length ``L = 10 T_cell`` carries a
  uniform distributed magnetic couple ``c = M B W T_cell`` per unit length
  (the cell magnetized along its length, field across it). Its cross section
  is the cell bonded to the film, a two-layer composite beam with
  :func:`bilayer_bending_stiffness` and ``E = 3 G`` (incompressible) for both
  layers. Euler-Bernoulli gives the tip deflection ``c L^3 / (3 EI)``, i.e.
  ``v = c L^2 / (3 EI)``; writing it in ``alpha``, ``beta`` and ``Bn`` gives
  Eq. (1) with ``400 / 3 = (4 / 3) (L / T_cell)^2``.
* **Folding, Eq. (2).** A rigid magnetic cell of length ``L = 10 T_cell``
  (moment ``m = M W T_cell L``) turns against a film hinge of bending
  stiffness ``k = E_f W T_f^3 / (12 l_h)`` with hinge length
  ``l_h = T_cell^2 / L = T_cell / 10``; the rotation ``theta = m B / k`` is
  ``4 alpha beta^3 Bn``, Eq. (2) (``v = theta`` for a small rotation).

Where folding overtakes bending: ``v_fold = v_bend`` reduces to
``3 [a^2 b^4 + 1 + 4 a (b^3 + b + 1.5 b^2)] = 100 (a b + 1)``; for the paper's
``alpha = 8.6`` the one positive root is ``beta = 1.2800`` (folding is larger
above it), so the paper's "folding outgrows bending for beta > 2" holds with
margin. See :func:`fold_bend_crossover_beta`.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import overload

import numpy as np
from numpy.typing import ArrayLike, NDArray

from magbots.errors import InputError

__all__ = [
    "BEND_LENGTH_OVER_CELL_THICKNESS",
    "YOUNG_OVER_SHEAR_MODULUS",
    "LargeDeflectionSolution",
    "bilayer_bending_stiffness",
    "cantilever_large_deflection",
    "cantilever_small_deflection",
    "field_from_normalized",
    "film_hinge_stiffness",
    "fold_bend_crossover_beta",
    "fold_hinge_length",
    "magnetic_energy_scale_J",
    "normalized_field",
    "v_bend",
    "v_fold",
]


def solve_ivp(*args, **kwargs):
    """scipy.integrate.solve_ivp, imported where first called: scipy.integrate and
    scipy.optimize take about 0.4 s to import and most commands (every planar solve) never
    shoot a beam."""
    from scipy.integrate import solve_ivp as ivp

    return ivp(*args, **kwargs)


def brentq(*args, **kwargs):
    """scipy.optimize.brentq, imported where first called (as solve_ivp)."""
    from scipy.optimize import brentq as root

    return root(*args, **kwargs)


BEND_LENGTH_OVER_CELL_THICKNESS: float = 10.0
"""Aspect ratio ``L / T_cell`` behind the paper's Eq. (1) and Eq. (2).

Eq. (1) is exactly the small-deflection tip deflection ``v = c L^2 / (3 EI)`` of
a bilayer cantilever of length ``L = 10 T_cell`` under the uniform magnetic
couple ``c = M B W T_cell`` per unit length; its prefactor ``400 / 3`` is
``(4 / 3) * 10^2``. Eq. (2) is the rotation of one rigid cell of that length
against a film hinge of length ``T_cell^2 / L = T_cell / 10``. (The paper's own
cells are 15 mm x 2 mm, i.e. 7.5: the theory uses its own round ratio.)
"""

YOUNG_OVER_SHEAR_MODULUS: float = 3.0
"""``E / G`` of an incompressible elastomer (Poisson ratio 1/2), used for both layers."""

FloatOrArray = float | NDArray[np.float64]


# --------------------------------------------------------------------------- validation


def _as_checked(
    name: str,
    value: ArrayLike,
    *,
    minimum: float | None = None,
    strict: bool = True,
) -> NDArray[np.float64]:
    """Return ``value`` as a float array after checking it is finite (and above ``minimum``).

    Raises InputError (a ValueError) naming the argument, the offending value and the
    allowed range.
    """
    if minimum is None:
        allowed = "finite real numbers"
    elif strict:
        allowed = f"finite numbers > {minimum:g}"
    else:
        allowed = f"finite numbers >= {minimum:g}"
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise InputError(name, value, allowed) from None
    bad = ~np.isfinite(arr)
    if minimum is not None:
        with np.errstate(invalid="ignore"):
            bad |= (arr <= minimum) if strict else (arr < minimum)
    if np.any(bad):
        shown: object = arr.item() if arr.ndim == 0 else arr[bad][:5].tolist()
        raise InputError(name, shown, allowed)
    return arr


def _positive(name: str, value: ArrayLike) -> NDArray[np.float64]:
    return _as_checked(name, value, minimum=0.0, strict=True)


def _non_negative(name: str, value: ArrayLike) -> NDArray[np.float64]:
    return _as_checked(name, value, minimum=0.0, strict=False)


def _finite(name: str, value: ArrayLike) -> NDArray[np.float64]:
    return _as_checked(name, value)


def _scalar_float(
    name: str, value: ArrayLike, check: Callable[[str, ArrayLike], NDArray[np.float64]]
) -> float:
    """``value`` checked by ``check`` (e.g. :func:`_positive`) and required to be one number."""
    arr = check(name, value)
    if arr.ndim != 0:
        raise InputError(name, value, "a scalar (one number)")
    return float(arr)


def _out(result: NDArray[np.float64], *inputs: ArrayLike) -> FloatOrArray:
    """A Python float when every input was a scalar, else the broadcast array."""
    if all(np.ndim(x) == 0 for x in inputs):
        return float(result)
    return result


# --------------------------------------------------------------------------- Eq. (1), (2)


@overload
def v_bend(alpha: float, beta: float, field_normalized: float) -> float: ...
@overload
def v_bend(alpha: ArrayLike, beta: ArrayLike, field_normalized: ArrayLike) -> FloatOrArray: ...
def v_bend(alpha: ArrayLike, beta: ArrayLike, field_normalized: ArrayLike) -> FloatOrArray:
    """Paper's Eq. (1): normalized tip deflection ``v_max / L`` of a *bending* chain.

    ``v = 400 a b^2 (a b^2 + b) / (3 [a^2 b^4 + 1 + 4 a (b^3 + b + 1.5 b^2)]) * Bn``.

    Args:
        alpha: modulus ratio ``G_cell / G_film`` [-], finite and > 0.
        beta: thickness ratio ``T_cell / T_film`` [-], finite and > 0.
        field_normalized: ``Bn = M_cell B / G_cell`` [-], finite; its sign is the
            field's direction and the result is linear in it.

    Returns:
        ``v_max / L`` [-] (a float for scalar inputs, else a broadcast array).
        Linear theory: valid while ``|v|`` is small (well below ~0.1).

    Raises:
        ValueError: a non-finite or non-positive ``alpha``/``beta``, or a
            non-finite ``field_normalized``.
    """
    a = _positive("alpha", alpha)
    b = _positive("beta", beta)
    bn = _finite("field_normalized", field_normalized)
    numerator = 400.0 * a * b**2 * (a * b**2 + b)
    denominator = 3.0 * (a**2 * b**4 + 1.0 + 4.0 * a * (b**3 + b + 1.5 * b**2))
    return _out(numerator / denominator * bn, alpha, beta, field_normalized)


@overload
def v_fold(alpha: float, beta: float, field_normalized: float) -> float: ...
@overload
def v_fold(alpha: ArrayLike, beta: ArrayLike, field_normalized: ArrayLike) -> FloatOrArray: ...
def v_fold(alpha: ArrayLike, beta: ArrayLike, field_normalized: ArrayLike) -> FloatOrArray:
    """Paper's Eq. (2): normalized tip deflection ``v_max / L`` of a *folding* chain.

    ``v = 4 a b^3 * Bn``.

    Args:
        alpha: modulus ratio ``G_cell / G_film`` [-], finite and > 0.
        beta: thickness ratio ``T_cell / T_film`` [-], finite and > 0.
        field_normalized: ``Bn = M_cell B / G_cell`` [-], finite (signed).

    Returns:
        ``v_max / L`` [-] (float for scalar inputs, else a broadcast array);
        equals the hinge rotation in radians in the small-angle limit.

    Raises:
        ValueError: as :func:`v_bend`.
    """
    a = _positive("alpha", alpha)
    b = _positive("beta", beta)
    bn = _finite("field_normalized", field_normalized)
    return _out(4.0 * a * b**3 * bn, alpha, beta, field_normalized)


def fold_bend_crossover_beta(alpha: float) -> float:
    """The thickness ratio ``beta`` [-] above which ``v_fold > v_bend``, for a given ``alpha``.

    Root of ``3 [a^2 b^4 + 1 + 4 a (b^3 + b + 1.5 b^2)] = 100 (a b + 1)``, which is
    ``v_fold = v_bend`` with the common factor ``4 a b^2 Bn`` removed. The left side
    minus the right is negative at ``b = 0`` (for ``a > 0``) and grows like ``b^4``
    with one sign change on ``b > 0`` (Descartes), so the root is unique.
    For ``alpha = 8.6``: ``beta = 1.2800``.

    Args:
        alpha: modulus ratio ``G_cell / G_film`` [-], finite and > 0.
    """
    a = _scalar_float("alpha", alpha, _positive)

    def excess(b: float) -> float:
        return 3.0 * (a * a * b**4 + 1.0 + 4.0 * a * (b**3 + b + 1.5 * b * b)) - 100.0 * (
            a * b + 1.0
        )

    hi = 1.0
    while excess(hi) <= 0.0:
        hi *= 2.0
    return float(brentq(excess, 0.0, hi, xtol=1e-15, rtol=4 * np.finfo(float).eps))


# --------------------------------------------------------------------------- normalizations


def normalized_field(
    magnetization_A_per_m: ArrayLike, field_T: ArrayLike, shear_modulus_Pa: ArrayLike
) -> FloatOrArray:
    """Paper's normalized field ``Bn = M B / G`` [-].

    Args:
        magnetization_A_per_m: remanent magnetization ``M`` [A/m], finite and >= 0.
        field_T: applied flux density ``B`` [T], finite (signed).
        shear_modulus_Pa: shear modulus ``G`` of the magnetic cell [Pa], finite and > 0.

    Returns:
        ``M B / G`` [-] (``A/m * T / Pa`` is dimensionless).
    """
    m = _non_negative("magnetization_A_per_m", magnetization_A_per_m)
    b = _finite("field_T", field_T)
    g = _positive("shear_modulus_Pa", shear_modulus_Pa)
    return _out(m * b / g, magnetization_A_per_m, field_T, shear_modulus_Pa)


def field_from_normalized(
    field_normalized: ArrayLike, magnetization_A_per_m: ArrayLike, shear_modulus_Pa: ArrayLike
) -> FloatOrArray:
    """Inverse of :func:`normalized_field`: the field ``B = Bn G / M`` [T].

    Args:
        field_normalized: ``Bn`` [-], finite (signed).
        magnetization_A_per_m: ``M`` [A/m], finite and > 0.
        shear_modulus_Pa: ``G`` [Pa], finite and > 0.

    Returns:
        ``B`` [T]. E.g. the paper's ``Bn = 6e-4`` with ``M = 109 kA/m``,
        ``G = 164 kPa`` is 0.90 mT.
    """
    bn = _finite("field_normalized", field_normalized)
    m = _positive("magnetization_A_per_m", magnetization_A_per_m)
    g = _positive("shear_modulus_Pa", shear_modulus_Pa)
    return _out(bn * g / m, field_normalized, magnetization_A_per_m, shear_modulus_Pa)


def magnetic_energy_scale_J(
    magnetization_A_per_m: ArrayLike,
    field_T: ArrayLike,
    width_m: ArrayLike,
    thickness_m: ArrayLike,
    length_m: ArrayLike,
) -> FloatOrArray:
    """Paper's strain-energy normalization ``U_mag = M |B| W T L`` [J].

    The work scale of one cell (moment ``M W T L`` [A m^2] in field ``B`` [T]).
    The magnitude of ``B`` is used so that the scale is positive for either
    field direction and normalized energies keep their sign.

    Args:
        magnetization_A_per_m: ``M`` [A/m], finite and >= 0.
        field_T: ``B`` [T], finite (signed; its magnitude is used).
        width_m: cell width ``W`` [m], finite and > 0.
        thickness_m: cell thickness ``T_cell`` [m], finite and > 0.
        length_m: cell length ``L`` [m], finite and > 0.

    Returns:
        ``U_mag`` [J]; 0.23 mJ for the paper's cell at 10 mT.
    """
    m = _non_negative("magnetization_A_per_m", magnetization_A_per_m)
    b = _finite("field_T", field_T)
    w = _positive("width_m", width_m)
    t = _positive("thickness_m", thickness_m)
    length = _positive("length_m", length_m)
    return _out(
        m * np.abs(b) * w * t * length,
        magnetization_A_per_m,
        field_T,
        width_m,
        thickness_m,
        length_m,
    )


# --------------------------------------------------------------------------- beam models


def bilayer_bending_stiffness(
    E_cell: ArrayLike,
    T_cell: ArrayLike,
    E_film: ArrayLike,
    T_film: ArrayLike,
    width: ArrayLike,
) -> FloatOrArray:
    """Bending stiffness ``EI`` [N m^2] of a two-layer composite beam (cell bonded to film).

    ``EI = W/12 (E1^2 t1^4 + E2^2 t2^4 + 2 E1 E2 t1 t2 (2 t1^2 + 3 t1 t2 + 2 t2^2))
    / (E1 t1 + E2 t2)``, bending about the composite's neutral axis (perfect bond,
    plane sections). With ``E = 3 G`` for both layers and the cantilever of
    :data:`BEND_LENGTH_OVER_CELL_THICKNESS`, it reproduces Eq. (1) exactly (see the
    module docstring). A vanishing film (``E_film = 0`` or ``T_film = 0``) gives the
    single layer's ``E W T^3 / 12``.

    Args:
        E_cell: Young's modulus of the cell layer [Pa], finite and > 0.
        T_cell: cell thickness [m], finite and > 0.
        E_film: Young's modulus of the film [Pa], finite and >= 0.
        T_film: film thickness [m], finite and >= 0.
        width: common width ``W`` [m], finite and > 0.

    Returns:
        ``EI`` [N m^2]; about 2.45e-6 N m^2 for the paper's cell plus film.
    """
    e1 = _positive("E_cell", E_cell)
    t1 = _positive("T_cell", T_cell)
    e2 = _non_negative("E_film", E_film)
    t2 = _non_negative("T_film", T_film)
    w = _positive("width", width)
    numerator = (
        e1**2 * t1**4
        + e2**2 * t2**4
        + 2.0 * e1 * e2 * t1 * t2 * (2.0 * t1**2 + 3.0 * t1 * t2 + 2.0 * t2**2)
    )
    return _out(w / 12.0 * numerator / (e1 * t1 + e2 * t2), E_cell, T_cell, E_film, T_film, width)


def fold_hinge_length(T_cell: ArrayLike, L: ArrayLike) -> FloatOrArray:
    """Effective film-hinge length ``l_h = T_cell^2 / L`` [m] behind Eq. (2).

    With ``L = 10 T_cell`` (:data:`BEND_LENGTH_OVER_CELL_THICKNESS`) it is
    ``T_cell / 10``; with :func:`film_hinge_stiffness` a rigid cell's rotation
    ``m B / k`` is then exactly Eq. (2).

    Args:
        T_cell: cell thickness [m], finite and > 0.
        L: cell length [m], finite and > 0.
    """
    t = _positive("T_cell", T_cell)
    length = _positive("L", L)
    return _out(t**2 / length, T_cell, L)


def film_hinge_stiffness(
    E_film: ArrayLike, width: ArrayLike, T_film: ArrayLike, hinge_length: ArrayLike
) -> FloatOrArray:
    """Rotational stiffness ``k = E_f W T_f^3 / (12 l_h)`` [N m/rad] of a bent film hinge.

    A film strip of length ``l_h`` bent to a uniform curvature: moment over the
    relative rotation of its ends.

    Args:
        E_film: film Young's modulus [Pa], finite and > 0.
        width: film width ``W`` [m], finite and > 0.
        T_film: film thickness [m], finite and > 0.
        hinge_length: bent length ``l_h`` [m], finite and > 0.
    """
    e = _positive("E_film", E_film)
    w = _positive("width", width)
    t = _positive("T_film", T_film)
    lh = _positive("hinge_length", hinge_length)
    return _out(e * w * t**3 / (12.0 * lh), E_film, width, T_film, hinge_length)


def cantilever_small_deflection(
    couple_per_length: float, length: float, EI: float
) -> tuple[float, float]:
    """Linear Euler-Bernoulli cantilever under a uniform distributed couple.

    Clamped at ``s = 0``, free at ``s = L``; the couple ``c`` per unit length gives
    the bending moment ``c (L - s)``, so ``theta(s) = c (L s - s^2 / 2) / EI``.

    Args:
        couple_per_length: distributed couple ``c`` [N m / m = N], finite (signed).
        length: beam length ``L`` [m], finite and > 0.
        EI: bending stiffness [N m^2], finite and > 0.

    Returns:
        ``(tip_angle_rad, tip_deflection_m)`` = ``(c L^2 / (2 EI), c L^3 / (3 EI))``.
    """
    c = _scalar_float("couple_per_length", couple_per_length, _finite)
    length_ = _scalar_float("length", length, _positive)
    ei = _scalar_float("EI", EI, _positive)
    return c * length_**2 / (2.0 * ei), c * length_**3 / (3.0 * ei)


# --------------------------------------------------------------------------- large deflection


@dataclass(frozen=True)
class LargeDeflectionSolution:
    """Equilibrium of a magnetic elastica (see :func:`cantilever_large_deflection`).

    Attributes:
        s: arc length from the clamp [m], shape (n_points,), from 0 to L.
        theta: tangent angle from +x [rad], shape (n_points,); theta[0] = 0.
        x: centerline x [m], shape (n_points,); clamp at the origin.
        z: centerline z [m], shape (n_points,).
        tip_angle_rad: theta(L) [rad].
        tip_x: x(L) [m].
        tip_z: z(L) [m].
        load_parameter: dimensionless load ``c L^2 / EI`` [-].
        field_angle_rad: field direction from +x [rad].
    """

    s: NDArray[np.float64]
    theta: NDArray[np.float64]
    x: NDArray[np.float64]
    z: NDArray[np.float64]
    tip_angle_rad: float
    tip_x: float
    tip_z: float
    load_parameter: float
    field_angle_rad: float


# Integrator tolerances of the shooting solutions (dimensionless variables of O(1)).
_RTOL = 1e-13
_ATOL = 1e-15
# Below this load c L^2/EI, shoot in theta scaled by the load (keeps relative accuracy
# when theta is tiny); above, shoot in log(phi - theta(L)) (keeps accuracy when the tip
# is almost aligned with the field and the shooting problem is exponentially sensitive).
_SMALL_LOAD = 1.0
# Above this sqrt(c L^2 / EI), the separatrix solution is exact to within
# ~8 tan(phi/4) exp(-sqrt(load)) < 1e-15 rad, far below the integrator's error.
_SEPARATRIX_SQRT_LOAD = 36.0


def _shoot_small_load(lam: float, phi: float, u: NDArray[np.float64]) -> tuple[NDArray, ...]:
    """Shooting for lam < _SMALL_LOAD in y = theta / lam, from the free end backwards."""

    def rhs(_u: float, state: NDArray) -> list[float]:
        y, dy, _x, _z = state
        a = lam * y
        # z / lam' = sin(lam y) / lam = y sinc, exact for tiny lam
        return [dy, -math.sin(phi - a), math.cos(a), y * float(np.sinc(a / math.pi))]

    def integrate(y_tip: float, t_eval: NDArray | None = None):
        return solve_ivp(
            rhs,
            (1.0, 0.0),
            [y_tip, 0.0, 0.0, 0.0],
            method="DOP853",
            rtol=_RTOL,
            atol=_ATOL,
            t_eval=t_eval,
        )

    def residual(y_tip: float) -> float:
        return float(integrate(y_tip).y[0, -1])

    # residual(0) < 0 (the beam curls back below the axis), residual(phi / lam) = phi / lam > 0
    y_tip = brentq(residual, 0.0, phi / lam, xtol=1e-15, rtol=4 * np.finfo(float).eps, maxiter=200)
    sol = integrate(y_tip, t_eval=u[::-1])
    y, _dy, x_tip_rel, z_tip_rel = (row[::-1] for row in sol.y)
    return lam * y, x_tip_rel - x_tip_rel[0], lam * (z_tip_rel - z_tip_rel[0])


def _shoot_large_load(lam: float, phi: float, u: NDArray[np.float64]) -> tuple[NDArray, ...]:
    """Shooting for moderate loads in psi = phi - theta with unknown log psi(L)."""

    def rhs(_u: float, state: NDArray) -> list[float]:
        psi, dpsi, _x, _z = state
        return [dpsi, lam * math.sin(psi), math.cos(phi - psi), math.sin(phi - psi)]

    def integrate(log_psi_tip: float, t_eval: NDArray | None = None):
        psi_tip = math.exp(log_psi_tip)
        atol = [psi_tip * 1e-14, psi_tip * math.sqrt(lam) * 1e-14, _ATOL, _ATOL]
        return solve_ivp(
            rhs,
            (1.0, 0.0),
            [psi_tip, 0.0, 0.0, 0.0],
            method="DOP853",
            rtol=_RTOL,
            atol=atol,
            t_eval=t_eval,
        )

    def reached_base_angle(_u: float, state: NDArray) -> float:
        return state[0] - phi

    reached_base_angle.terminal = True  # type: ignore[attr-defined]
    reached_base_angle.direction = 1.0  # type: ignore[attr-defined]
    u_far = -2.0 - 10.0 / math.sqrt(lam)

    def residual(log_psi_tip: float) -> float:
        # Arc-length position (in units of L, measured from the clamp) at which the
        # backward solution first reaches psi = phi. Stopping at the first crossing keeps
        # to the monotone branch: for phi > pi/2 later crossings (the solution winding
        # around psi = pi) are other, unstable equilibria that a plain shooting on
        # psi(0) - phi would also accept.
        psi_tip = math.exp(log_psi_tip)
        if psi_tip >= phi:
            return 1.0
        atol = [psi_tip * 1e-14, psi_tip * math.sqrt(lam) * 1e-14]
        sol = solve_ivp(
            lambda _u, st: [st[1], lam * math.sin(st[0])],
            (1.0, u_far),
            [psi_tip, 0.0],
            method="DOP853",
            rtol=_RTOL,
            atol=atol,
            events=reached_base_angle,
        )
        hits = sol.t_events[0]
        return float(hits[0]) if hits.size else u_far

    # psi(L) = phi reaches phi at the tip itself: residual 1 > 0
    hi = math.log(phi)
    # separatrix estimate psi(L) ~ 4 tan(phi/4) exp(-sqrt(lam)), then well below it
    lo = math.log(4.0 * math.tan(phi / 4.0)) - math.sqrt(lam) - 3.0
    while residual(lo) >= 0.0:
        lo -= 5.0
    log_psi_tip = brentq(residual, lo, hi, xtol=1e-14, rtol=4 * np.finfo(float).eps, maxiter=200)
    sol = integrate(log_psi_tip, t_eval=u[::-1])
    psi, _dpsi, x_rel, z_rel = (row[::-1] for row in sol.y)
    return phi - psi, x_rel - x_rel[0], z_rel - z_rel[0]


def _separatrix(lam: float, phi: float, u: NDArray[np.float64]) -> tuple[NDArray, ...]:
    """Closed form for very large loads: psi = 4 atan(tan(phi/4) exp(-sqrt(lam) u))."""
    kappa = math.sqrt(lam)
    a = math.tan(phi / 4.0)
    w = a * np.exp(-kappa * u)
    psi = 4.0 * np.arctan(w)
    # integrals of cos(psi) and sin(psi) from 0 to u, with tan(psi/4) = w
    int_cos = u - 4.0 / kappa * (1.0 / (1.0 + w**2) - 1.0 / (1.0 + a**2))
    int_sin = 4.0 / kappa * (a / (1.0 + a**2) - w / (1.0 + w**2))
    # cos(phi - psi) = cos phi cos psi + sin phi sin psi, sin(phi - psi) = ...
    x = math.cos(phi) * int_cos + math.sin(phi) * int_sin
    z = math.sin(phi) * int_cos - math.cos(phi) * int_sin
    return phi - psi, x, z


def cantilever_large_deflection(
    couple_per_length_at_alignment: float,
    length: float,
    EI: float,
    field_angle_rad: float = math.pi / 2,
    n_points: int = 201,
) -> LargeDeflectionSolution:
    """Exact equilibrium of an inextensible magnetic cantilever in a uniform field (elastica).

    The beam is clamped at the origin along +x; its magnetization lies along its
    tangent, so a field at angle ``phi`` from +x exerts the couple
    ``c sin(phi - theta)`` per unit length, ``c = M A B`` (magnetization times
    cross-section area times field). Moment balance:

        ``EI theta'' = -c sin(phi - theta)``,  ``theta(0) = 0``,  ``theta'(L) = 0``.

    Solved in the dimensionless load ``lam = c L^2 / EI`` by shooting from the free
    end (where ``theta' = 0``) on the tip angle, with an 8th-order integrator at
    rtol 1e-13 and the root to machine precision; tangent angles are converged to
    about 1e-12 rad (checked against the elliptic-integral solution in the tests).
    Three regimes keep it robust from tiny to huge loads: ``lam < 1`` shoots in
    ``theta / lam`` (relative accuracy as ``lam -> 0``, where it tends to
    :func:`cantilever_small_deflection`); moderate loads shoot in
    ``log(phi - theta(L))`` (the tip approaches alignment exponentially); for
    ``sqrt(lam) > 36`` the separatrix closed form
    ``phi - theta = 4 atan(tan(phi/4) exp(-sqrt(lam) s/L))`` is exact to < 1e-15.
    The solution returned is the one that bends monotonically towards the field.

    Args:
        couple_per_length_at_alignment: ``c = M A B`` [N m / m = N], finite and >= 0.
            For a reversed field use ``field_angle_rad + pi`` instead of a negative c.
        length: ``L`` [m], finite and > 0.
        EI: bending stiffness [N m^2], finite and > 0.
        field_angle_rad: field direction ``phi`` from +x [rad], in [-pi, pi];
            negative angles bend towards -z (mirror image). At ``|phi| = pi``
            (anti-aligned) the straight beam is returned while it is stable,
            ``lam <= pi^2 / 4``; above that it buckles either way and a
            ValueError is raised.
        n_points: number of equally spaced stations along s, integer >= 2.

    Returns:
        :class:`LargeDeflectionSolution`, lengths in m and angles in rad.
    """
    c = _scalar_float(
        "couple_per_length_at_alignment", couple_per_length_at_alignment, _non_negative
    )
    length_ = _scalar_float("length", length, _positive)
    ei = _scalar_float("EI", EI, _positive)
    phi_signed = _scalar_float("field_angle_rad", field_angle_rad, _finite)
    if abs(phi_signed) > math.pi:
        raise InputError("field_angle_rad", field_angle_rad, "angles in [-pi, pi] rad")
    if isinstance(n_points, bool) or not isinstance(n_points, int | np.integer) or n_points < 2:
        raise InputError("n_points", n_points, "integers >= 2")

    lam = c * length_**2 / ei
    phi = abs(phi_signed)
    u = np.linspace(0.0, 1.0, int(n_points))
    if lam == 0.0 or phi == 0.0 or phi == math.pi:
        if phi == math.pi and lam > math.pi**2 / 4.0:
            raise InputError(
                "couple_per_length_at_alignment",
                couple_per_length_at_alignment,
                f"c L^2 / EI <= pi^2/4 for an anti-aligned field (got c L^2 / EI = {lam:.6g}: "
                "the straight beam has buckled; tilt field_angle_rad slightly to pick a side)",
            )
        theta, x, z = np.zeros_like(u), u.copy(), np.zeros_like(u)
    elif lam < _SMALL_LOAD:
        theta, x, z = _shoot_small_load(lam, phi, u)
    elif math.sqrt(lam) <= _SEPARATRIX_SQRT_LOAD:
        theta, x, z = _shoot_large_load(lam, phi, u)
    else:
        theta, x, z = _separatrix(lam, phi, u)

    sign = -1.0 if phi_signed < 0.0 else 1.0
    theta = sign * np.asarray(theta, dtype=float)
    x = length_ * np.asarray(x, dtype=float)
    z = sign * length_ * np.asarray(z, dtype=float)
    return LargeDeflectionSolution(
        s=length_ * u,
        theta=theta,
        x=x,
        z=z,
        tip_angle_rad=float(theta[-1]),
        tip_x=float(x[-1]),
        tip_z=float(z[-1]),
        load_parameter=lam,
        field_angle_rad=phi_signed,
    )
