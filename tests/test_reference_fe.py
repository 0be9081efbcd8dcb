"""Validation of the FE continuum reference (issue 9) against exact answers.

Each test names what it protects; meshes are small (the fine ones are in docs/fidelity.md).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

pytest.importorskip("skfem")

from magbots.design import Cell, Structure
from magbots.reference.assembly import Assembly
from magbots.reference.material import beam_modulus_Pa, neo_hookean
from magbots.reference.mesh import CellBlock, Layout, MeshParams, build_mesh
from magbots.reference.model import ReferenceModel
from magbots.reference.solver import newton
from magbots.theory import cantilever_large_deflection, v_bend

G_C, G_F, M_C = 164e3, 19e3, 109e3
W, T_C, T_F = 7e-3, 2e-3, 0.3e-3


@pytest.mark.parametrize("plane", ["plane-stress", "plane-strain"])
def test_stress_and_tangent_are_the_derivatives_of_the_energy(plane):
    """Protects the Newton tangent: P = dW/dF and A = dP/dF by central differences."""
    rng = np.random.default_rng(3)
    F = np.eye(2) + 0.3 * rng.standard_normal((6, 2, 2))
    _, P, A = neo_hookean(F, G_C, plane)
    h = 1e-7
    for k in range(2):
        for m in range(2):
            d = np.zeros((2, 2))
            d[k, m] = h
            Wp, Pp, _ = neo_hookean(F + d, G_C, plane)
            Wm, Pm, _ = neo_hookean(F - d, G_C, plane)
            assert np.allclose((Wp - Wm) / (2 * h), P[:, k, m], rtol=1e-6, atol=1e-3)
            assert np.allclose((Pp - Pm) / (2 * h), A[:, :, :, k, m], rtol=1e-6, atol=1e-2)


def _uniaxial_force(plane: str, stretch: float) -> float:
    """FE: one block, left face on rollers, right face pulled to ``stretch``; the reaction (N)."""
    cell = CellBlock(0.0, 10e-3, T_C, G_C, 1000.0, (0.0, 0.0))
    mesh = build_mesh(Layout((cell,), ()), MeshParams(n_thick=2, h_max_m=2.5e-3))
    asm = Assembly(mesh, W, plane)
    X = asm.X
    left = np.flatnonzero(np.abs(X[0]) < 1e-12)
    right = np.flatnonzero(np.abs(X[0] - 10e-3) < 1e-12)
    corner = left[np.argmin(X[1, left])]
    fixed = np.concatenate([2 * left, 2 * right, [2 * corner + 1]])
    U = np.zeros(asm.n_dofs)
    U[0::2] = (stretch - 1.0) * X[0]  # start from the stretched x (no inverted element)
    free = np.setdiff1d(np.arange(asm.n_dofs), fixed)
    res = newton(lambda u, t: asm.elastic(u, t), U, free, G_C * W * T_C)
    assert res.converged
    _, g, _ = asm.elastic(res.U, False)
    return float(g[2 * right].sum())


@pytest.mark.parametrize("stretch", [0.8, 1.3, 2.0])
def test_uniaxial_stretch_matches_the_neo_hookean_closed_form(stretch):
    """Protects the constitutive law and the assembly: a homogeneous uniaxial stretch.

    Plane stress (incompressible): P11 = G (lambda - lambda^-2).
    Plane strain (K = 100 G): lambda_z from P_zz = 0, then P11, both written out here."""
    area = W * T_C
    fe = _uniaxial_force("plane-stress", stretch)
    exact = G_C * (stretch - stretch**-2) * area
    assert fe == pytest.approx(exact, rel=1e-9)

    K = 100.0 * G_C
    from scipy.optimize import brentq

    def pzz(lz):
        J, I1 = stretch * lz, stretch**2 + lz**2 + 1.0
        return G_C * J ** (-2 / 3) * lz - G_C / 3 * I1 * J ** (-5 / 3) * stretch + K * (J - 1) * stretch

    lz = brentq(pzz, 0.2, 3.0, xtol=1e-15)
    J, I1 = stretch * lz, stretch**2 + lz**2 + 1.0
    pxx = G_C * J ** (-2 / 3) * stretch - G_C / 3 * I1 * J ** (-5 / 3) * lz + K * (J - 1) * lz
    assert _uniaxial_force("plane-strain", stretch) == pytest.approx(pxx * area, rel=1e-9)


def _cantilever(
    length: float, field_T: float, plane: str, full_film: int = 0, mesh=None
) -> tuple[ReferenceModel, np.ndarray]:
    s = Structure(cells=(Cell(length_m=length),), joints=())
    m = ReferenceModel(
        s, plane=plane, gravity=False, substrate=False, clamped=True, full_film=full_film, mesh=mesh
    )
    sol = m.solve((0.0, field_T))
    assert sol.path.converged, sol.path.warnings
    return m, m.centerline(sol.U)[-1] - np.array([0.0, T_C / 2])


@pytest.mark.parametrize(("plane", "refine"), [("plane-stress", 1), ("plane-strain", 2)])
def test_small_deflection_cantilever_matches_beam_theory(plane, refine):
    """Protects the magnetic load -(F M).B and the beam modulus of each plane idealization:
    tip deflection c L^3 / (3 E I), c = M B W T_c, E = 3 G (plane stress) or E/(1 - nu^2).
    Plane strain (K = 100 G) locks mildly: -3.3 % on the default mesh, -1.4 % refined x2."""
    B, L = 0.2e-3, 15e-3
    _, tip = _cantilever(L, B, plane, mesh=MeshParams().refined(refine))
    EI = beam_modulus_Pa(G_C, plane) * W * T_C**3 / 12
    exact = M_C * B * W * T_C * L**3 / (3 * EI)
    assert tip[1] == pytest.approx(exact, rel=0.02)


def test_bilayer_cantilever_matches_the_papers_eq1():
    """Protects the film-cell bonding and the bilayer's neutral axis: the paper's Eq. 1
    (L = 10 T_c, film on one face, Bn = 6e-4) in plane stress (E = 3 G, as Eq. 1 assumes)."""
    L, bn = 10 * T_C, 6e-4
    B = bn * G_C / M_C
    _, tip = _cantilever(L, B, "plane-stress", full_film=1)
    v = v_bend(G_C / G_F, T_C / T_F, bn)
    assert tip[1] / L == pytest.approx(v, rel=0.03)


@pytest.mark.parametrize(("thickness", "field_T"), [(T_C, 10e-3), (1e-3, 5e-3)])
def test_large_deflection_cantilever_matches_the_magnetic_elastica(thickness, field_T):
    """Protects the geometric nonlinearity against the elastica ODE, tip within 1 % of L:
    the 15 x 2 mm cell at 10 mT (load c L^2/EI = 1.5, tip turned 37 deg; measured 0.47 % L)
    and a slender 15 x 1 mm cell at load 3 (56 deg; measured 0.12 % L). The thick cell at
    load 3 is 1.05 % L off: a thick, nonlinear-elastic beam is not an elastica."""
    L = 15e-3
    s = Structure(cells=(Cell(length_m=L, thickness_m=thickness),), joints=())
    m = ReferenceModel(s, gravity=False, substrate=False, clamped=True)
    sol = m.solve((0.0, field_T))
    assert sol.path.converged
    tip = m.centerline(sol.U)[-1] - np.array([0.0, thickness / 2])
    EI = 3 * G_C * W * thickness**3 / 12
    ref = cantilever_large_deflection(M_C * field_T * W * thickness, L, EI)
    assert math.degrees(ref.tip_angle_rad) > 35
    assert math.hypot(tip[0] - ref.tip_x, tip[1] - ref.tip_z) < 0.01 * L
