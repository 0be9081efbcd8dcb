"""Hyperelastic energy densities of the 2D reference, vectorized over arrays of F (SI units).

Nearly incompressible neo-Hookean solid (SPEC.md section 5) in two plane idealizations of a
cell 7 mm wide and 2 mm thick; both are functions of the in-plane deformation gradient
``F`` (2 x 2, rows x and z) only:

* ``"plane-stress"`` (the comparisons' default): the out-of-plane stretch is set by exact
  incompressibility, ``lambda_3 = 1 / det F``, which makes the out-of-plane stress vanish
  once the pressure is eliminated, ``W = G/2 (F:F + J^-2 - 3)``. No volumetric term is left
  in the plane, so quadratic elements do not lock. Small strain: ``E = 3 G`` (beam modulus).
* ``"plane-strain"``: ``lambda_3 = 1``, ``W = G/2 (J^(-2/3) (F:F + 1) - 3) + K/2 (J - 1)^2``
  with ``K = bulk_ratio * G`` (default 100): beam modulus ``E / (1 - nu^2)``, 3.96 G at K = 100 G.

The hard-magnetic term ``-(F M) . B`` is linear in ``F``: it adds the constant stress
``-B (x) M`` and no stiffness (see :mod:`magbots.reference.assembly`).

Every function returns ``(W, P, A)``: the energy density (J/m^3), the first Piola-Kirchhoff
stress ``P = dW/dF`` (Pa, shape (..., 2, 2)) and the tangent ``A = dP/dF`` (Pa, shape
(..., 2, 2, 2, 2)). Where ``det F <= 0`` the energy is ``+inf`` (an inverted element).
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from numpy.typing import NDArray

Plane = Literal["plane-stress", "plane-strain"]
PLANES: tuple[str, ...] = ("plane-stress", "plane-strain")
#: Default bulk modulus over shear modulus of the plane-strain model (SPEC.md section 5).
BULK_RATIO = 100.0

_EYE = np.eye(2)
#: dcof(F)_iJ / dF_kL of the 2x2 cofactor, cof F = [[F11, -F10], [-F01, F00]].
_DCOF = np.zeros((2, 2, 2, 2))
_DCOF[0, 0, 1, 1] = _DCOF[1, 1, 0, 0] = 1.0
_DCOF[0, 1, 1, 0] = _DCOF[1, 0, 0, 1] = -1.0
_II = np.einsum("ik,jl->ijkl", _EYE, _EYE)


def cofactor(F: NDArray) -> NDArray:
    """``det(F) F^-T`` of 2 x 2 matrices (the derivative of det F by F)."""
    c = np.empty_like(F)
    c[..., 0, 0] = F[..., 1, 1]
    c[..., 0, 1] = -F[..., 1, 0]
    c[..., 1, 0] = -F[..., 0, 1]
    c[..., 1, 1] = F[..., 0, 0]
    return c


def _outer(a: NDArray, b: NDArray) -> NDArray:
    return a[..., :, :, None, None] * b[..., None, None, :, :]


def neo_hookean(
    F: NDArray, shear_Pa: NDArray | float, plane: Plane = "plane-stress", bulk_ratio: float = BULK_RATIO
) -> tuple[NDArray, NDArray, NDArray]:
    """``(W, P, A)`` of the nearly incompressible neo-Hookean solid (see the module doc).

    Args:
        F: deformation gradients, shape (..., 2, 2).
        shear_Pa: shear modulus G (Pa), broadcastable to ``F.shape[:-2]``.
        plane: "plane-stress" or "plane-strain".
        bulk_ratio: K / G of the plane-strain model (ignored in plane stress).
    """
    G = np.asarray(shear_Pa, dtype=float)[..., None, None]
    J = F[..., 0, 0] * F[..., 1, 1] - F[..., 0, 1] * F[..., 1, 0]
    bad = ~(J > 0)
    Js = np.where(bad, 1.0, J)[..., None, None]
    C = cofactor(F)
    FF = np.einsum("...ij,...ij->...", F, F)[..., None, None]
    G4 = G[..., None, None]
    if plane == "plane-stress":
        W = 0.5 * G * (FF + Js**-2 - 3.0)
        P = G * (F - Js**-3 * C)
        A = G4 * (_II + 3.0 * (Js**-4)[..., None, None] * _outer(C, C) - (Js**-3)[..., None, None] * _DCOF)
    elif plane == "plane-strain":
        K = bulk_ratio * G
        I1 = FF + 1.0
        W = 0.5 * G * (Js ** (-2.0 / 3.0) * I1 - 3.0) + 0.5 * K * (Js - 1.0) ** 2
        P = G * Js ** (-2.0 / 3.0) * F - G / 3.0 * I1 * Js ** (-5.0 / 3.0) * C + K * (Js - 1.0) * C
        e = lambda x: x[..., None, None]  # noqa: E731
        A = (
            G4 * e(Js ** (-2.0 / 3.0)) * _II
            - 2.0 / 3.0 * G4 * e(Js ** (-5.0 / 3.0)) * (_outer(F, C) + _outer(C, F))
            + 5.0 / 9.0 * G4 * e(I1 * Js ** (-8.0 / 3.0)) * _outer(C, C)
            - G4 / 3.0 * e(I1 * Js ** (-5.0 / 3.0)) * _DCOF
            + e(K) * _outer(C, C)
            + e(K * (Js - 1.0)) * _DCOF
        )
    else:
        raise ValueError(f"plane = {plane!r} is invalid; allowed: {', '.join(PLANES)}")
    W = W[..., 0, 0]
    W = np.where(bad, np.inf, W)
    return W, P, A


def beam_modulus_Pa(shear_Pa: float, plane: Plane, bulk_ratio: float = BULK_RATIO) -> float:
    """The small-strain modulus of a slender beam of this solid: 3 G in plane stress,
    ``E / (1 - nu^2)`` in plane strain (4 G as K / G -> infinity)."""
    if plane == "plane-stress":
        return 3.0 * shear_Pa
    K = bulk_ratio * shear_Pa
    nu = (3.0 * K - 2.0 * shear_Pa) / (2.0 * (3.0 * K + shear_Pa))
    return 2.0 * shear_Pa * (1.0 + nu) / (1.0 - nu**2)
