"""Tests of magbots.theory: the paper's Eq. (1)-(2), the beam models behind them, the elastica."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.special import ellipkinc, ellipkm1

from magbots.theory import (
    BEND_LENGTH_OVER_CELL_THICKNESS,
    YOUNG_OVER_SHEAR_MODULUS,
    bilayer_bending_stiffness,
    cantilever_large_deflection,
    cantilever_small_deflection,
    field_from_normalized,
    film_hinge_stiffness,
    fold_bend_crossover_beta,
    fold_hinge_length,
    magnetic_energy_scale_J,
    normalized_field,
    v_bend,
    v_fold,
)

ALPHA = 8.6  # G_cell / G_film = 164 kPa / 19 kPa (rounded, as in the paper)
BETA = 6.7  # T_cell / T_film = 2 mm / 0.3 mm (rounded)


# --------------------------------------------------------------------------- Eq. (1), (2)


def test_eq1_eq2_at_paper_values_against_hand_computation() -> None:
    """Eq. (1) and (2) at the paper's alpha = 8.6, beta = 6.7, against numbers computed by
    hand from the printed equations (SPEC 1), typed here:
    Eq. (1): 400 a b^2 (a b^2 + b) = 400 x 8.6 x 44.89 x 392.754 = 60648.4...,
    3 [a^2 b^4 + 1 + 4 a (b^3 + b + 1.5 b^2)] = 3 x 162.07... = 485.78...: 124.846 per unit Bn;
    Eq. (2): 4 a b^3 = 4 x 8.6 x 300.763 = 10346.2472 per unit Bn."""
    assert v_bend(ALPHA, BETA, 1.0) == pytest.approx(124.846, abs=1e-3)
    assert v_fold(ALPHA, BETA, 1.0) == pytest.approx(10346.2472, rel=1e-9)
    # linear in the normalized field: at the paper's plotted Bn = 6e-4
    assert v_bend(ALPHA, BETA, 6e-4) == pytest.approx(6e-4 * 124.846, abs=1e-6)
    assert v_fold(ALPHA, BETA, 6e-4) == pytest.approx(6e-4 * 10346.2472, rel=1e-9)


def test_linear_in_field_and_odd() -> None:
    assert v_bend(ALPHA, BETA, -2e-4) == pytest.approx(-v_bend(ALPHA, BETA, 2e-4), rel=1e-15)
    assert v_fold(ALPHA, BETA, 0.0) == 0.0


def test_vectorised_matches_scalar_and_scalar_returns_float() -> None:
    betas = np.linspace(0.5, 20.0, 7)
    bend = v_bend(ALPHA, betas, 6e-4)
    fold = v_fold(ALPHA, betas, 6e-4)
    assert isinstance(bend, np.ndarray) and bend.shape == betas.shape
    for b, vb, vf in zip(betas, bend, fold, strict=True):
        assert vb == pytest.approx(v_bend(ALPHA, float(b), 6e-4), rel=1e-15)
        assert vf == pytest.approx(v_fold(ALPHA, float(b), 6e-4), rel=1e-15)
    assert type(v_bend(ALPHA, BETA, 6e-4)) is float
    assert type(v_fold(ALPHA, BETA, 6e-4)) is float


def test_folding_outgrows_bending_above_beta_crossover() -> None:
    # At alpha = 8.6 the sign of v_fold - v_bend changes exactly once on beta in
    # [0.5, 20], at beta = 1.28002440347 (root of 3[a^2b^4+1+4a(b^3+b+1.5b^2)] = 100(ab+1)),
    # i.e. below the paper's quoted "beta > 2", which therefore holds with margin.
    betas = np.linspace(0.5, 20.0, 4001)
    diff = v_fold(ALPHA, betas, 6e-4) - v_bend(ALPHA, betas, 6e-4)
    changes = np.flatnonzero(np.diff(np.sign(diff)) != 0)
    assert changes.size == 1
    crossing = fold_bend_crossover_beta(ALPHA)
    assert betas[changes[0]] <= crossing <= betas[changes[0] + 1]
    assert crossing == pytest.approx(1.28002440347413, abs=1e-12)
    assert v_fold(ALPHA, crossing, 1.0) == pytest.approx(v_bend(ALPHA, crossing, 1.0), rel=1e-12)
    assert diff[0] < 0.0 and diff[-1] > 0.0
    assert np.all(diff[betas > 2.0] > 0.0)


def test_bending_plateaus_at_large_beta() -> None:
    v50 = v_bend(ALPHA, 50.0, 1.0)
    v100 = v_bend(ALPHA, 100.0, 1.0)
    assert abs(v100 - v50) / v50 < 0.02
    # the plateau is 400 / (3 alpha) * alpha = 400 / 3 (cells dominate the stiffness)
    assert v_bend(ALPHA, 1e6, 1.0) == pytest.approx(400.0 / 3.0, rel=1e-5)


# --------------------------------------------------------------------------- normalizations


def test_normalized_field_roundtrip_and_paper_numbers() -> None:
    m, g = 109e3, 164e3
    bn = normalized_field(m, 0.010, g)
    assert bn == pytest.approx(109e3 * 0.010 / 164e3, rel=1e-15)
    assert field_from_normalized(bn, m, g) == pytest.approx(0.010, rel=1e-15)
    assert field_from_normalized(6e-4, m, g) == pytest.approx(6e-4 * 164e3 / 109e3, rel=1e-15)
    fields = np.array([-0.02, 0.0, 0.15])
    np.testing.assert_allclose(
        field_from_normalized(normalized_field(m, fields, g), m, g), fields, rtol=1e-15, atol=1e-18
    )


def test_magnetic_energy_scale() -> None:
    u = magnetic_energy_scale_J(109e3, 0.010, 7e-3, 2e-3, 15e-3)
    assert u == pytest.approx(109e3 * 0.010 * 7e-3 * 2e-3 * 15e-3, rel=1e-15)
    assert u == pytest.approx(2.289e-4, rel=1e-3)  # the cell's 0.023 A m^2 times 10 mT
    assert magnetic_energy_scale_J(109e3, -0.010, 7e-3, 2e-3, 15e-3) == pytest.approx(u, rel=1e-15)


# --------------------------------------------------------------------------- beam models


def _bilayer_v(alpha: float, beta: float, bn: float) -> float:
    """Eq. (1) rebuilt from the cantilever: v = c L^2 / (3 EI), L = 10 T_cell."""
    g_film, t_film, width = 19e3, 0.3e-3, 7e-3
    g_cell, t_cell = alpha * g_film, beta * t_film
    magnetization = 109e3
    field = field_from_normalized(bn, magnetization, g_cell)
    ei = bilayer_bending_stiffness(
        YOUNG_OVER_SHEAR_MODULUS * g_cell, t_cell, YOUNG_OVER_SHEAR_MODULUS * g_film, t_film, width
    )
    length = BEND_LENGTH_OVER_CELL_THICKNESS * t_cell
    couple = magnetization * field * width * t_cell
    _, tip = cantilever_small_deflection(couple, length, ei)
    assert tip / length == pytest.approx(couple * length**2 / (3.0 * ei), rel=1e-14)
    return tip / length


@pytest.mark.parametrize("alpha", [0.3, 1.0, 8.6, 50.0])
@pytest.mark.parametrize("beta", [0.2, 1.0, 2.0, 6.7, 40.0])
def test_eq1_is_bilayer_cantilever_exactly(alpha: float, beta: float) -> None:
    bn = 6e-4
    assert _bilayer_v(alpha, beta, bn) == pytest.approx(v_bend(alpha, beta, bn), rel=1e-12)


@pytest.mark.parametrize("alpha", [0.3, 1.0, 8.6, 50.0])
@pytest.mark.parametrize("beta", [0.2, 1.0, 2.0, 6.7, 40.0])
def test_eq2_is_rigid_cell_on_film_hinge_exactly(alpha: float, beta: float) -> None:
    g_film, t_film, width, magnetization, bn = 19e3, 0.3e-3, 7e-3, 109e3, 6e-4
    g_cell, t_cell = alpha * g_film, beta * t_film
    field = field_from_normalized(bn, magnetization, g_cell)
    length = BEND_LENGTH_OVER_CELL_THICKNESS * t_cell
    hinge = fold_hinge_length(t_cell, length)
    assert hinge == pytest.approx(t_cell / 10.0, rel=1e-15)
    k = film_hinge_stiffness(YOUNG_OVER_SHEAR_MODULUS * g_film, width, t_film, hinge)
    moment = magnetization * width * t_cell * length
    theta = moment * field / k
    assert theta == pytest.approx(v_fold(alpha, beta, bn), rel=1e-12)


def test_bilayer_reduces_to_single_layer() -> None:
    e, t, w = 492e3, 2e-3, 7e-3
    single = e * w * t**3 / 12.0
    assert bilayer_bending_stiffness(e, t, 57e3, 0.0, w) == pytest.approx(single, rel=1e-14)
    assert bilayer_bending_stiffness(e, t, 0.0, 0.3e-3, w) == pytest.approx(single, rel=1e-14)
    assert bilayer_bending_stiffness(e, t, 57e3, 1e-12, w) == pytest.approx(single, rel=1e-9)
    # two equal layers are one layer of twice the thickness
    assert bilayer_bending_stiffness(e, t, e, t, w) == pytest.approx(
        e * w * (2 * t) ** 3 / 12.0, rel=1e-14
    )


def test_paper_orders_of_magnitude() -> None:
    # SPEC: the cell's own E_c I_c ~ 2.3e-6 N m^2; film over a 1 mm hinge ~ 1e-6 N m/rad
    assert 3 * 164e3 * 7e-3 * (2e-3) ** 3 / 12 == pytest.approx(2.296e-6, rel=1e-3)
    assert film_hinge_stiffness(3 * 19e3, 7e-3, 0.3e-3, 1e-3) == pytest.approx(8.98e-7, rel=1e-3)


def test_small_deflection_formulas() -> None:
    angle, tip = cantilever_small_deflection(2.0, 0.5, 3.0)
    assert angle == pytest.approx(2.0 * 0.25 / 6.0, rel=1e-15)
    assert tip == pytest.approx(2.0 * 0.125 / 9.0, rel=1e-15)


# --------------------------------------------------------------------------- large deflection


def _elliptic_length_mismatch(load: float, phi: float, tip_angle: float) -> float:
    """sqrt(c L^2/EI) - [K(k) - F(asin(cos(phi/2)/k) | k^2)]: zero for the exact elastica.

    With chi = pi - (phi - theta) the equation is a pendulum; the free end is its turning
    point, k = sin(chi_tip / 2), and the complementary parameter 1 - k^2 = sin^2(psi_tip/2)
    is passed to ellipkm1 to stay accurate as the tip aligns with the field.
    """
    psi_tip = phi - tip_angle
    k = math.cos(psi_tip / 2.0)
    m1 = math.sin(psi_tip / 2.0) ** 2
    theta0 = math.asin(math.cos(phi / 2.0) / k)
    return math.sqrt(load) - (ellipkm1(m1) - ellipkinc(theta0, 1.0 - m1))


@pytest.mark.parametrize("load", [1e-12, 1e-9, 1e-7])
@pytest.mark.parametrize("phi", [math.pi / 2, 0.4, 2.8])
def test_large_deflection_small_load_limit(load: float, phi: float) -> None:
    length, ei = 0.06, 2.3e-6
    couple = load * ei / length**2
    sol = cantilever_large_deflection(couple, length, ei, phi)
    # linear theory with the couple at the undeformed orientation, c sin(phi)
    angle, tip = cantilever_small_deflection(couple * math.sin(phi), length, ei)
    assert sol.tip_angle_rad == pytest.approx(angle, rel=1e-6)
    assert sol.tip_z == pytest.approx(tip, rel=1e-6)
    assert sol.tip_x == pytest.approx(length, rel=1e-6)
    # whole profile: theta = c sin(phi) (L s - s^2/2) / EI
    expected = couple * math.sin(phi) * (length * sol.s - sol.s**2 / 2.0) / ei
    np.testing.assert_allclose(sol.theta, expected, rtol=1e-6, atol=1e-6 * angle)


@pytest.mark.parametrize("phi", [math.pi / 2, 0.4, 2.8])
def test_large_deflection_departs_from_linear_theory_at_the_right_order(phi: float) -> None:
    # The first nonlinear correction is O(load cot(phi)) relative, O(load^2) at phi = pi/2:
    # halving the load halves (quarters) the departure from the linear tip angle.
    def departure(load: float) -> float:
        sol = cantilever_large_deflection(load, 1.0, 1.0, phi)
        return sol.tip_angle_rad / (load * math.sin(phi) / 2.0) - 1.0

    order = 2.0 if phi == math.pi / 2 else 1.0
    ratio = departure(2e-3) / departure(1e-3)
    assert ratio == pytest.approx(2.0**order, rel=5e-3)


def test_large_deflection_case_beyond_one_radian() -> None:
    length, ei, phi = 0.06, 2.3e-6, math.pi / 2
    couple = 15.0 * ei / length**2  # c L^2 / EI = 15
    n = 2001
    sol = cantilever_large_deflection(couple, length, ei, phi, n_points=n)
    assert sol.load_parameter == pytest.approx(15.0, rel=1e-14)
    assert 1.0 < sol.tip_angle_rad < phi
    assert sol.s[0] == 0.0 and sol.s[-1] == pytest.approx(length, rel=1e-15)
    # boundary conditions: clamp at the origin along +x, moment-free tip
    assert abs(sol.theta[0]) < 1e-12
    assert sol.x[0] == 0.0 and sol.z[0] == 0.0
    h = sol.s[1] - sol.s[0]
    tip_slope = (3.0 * sol.theta[-1] - 4.0 * sol.theta[-2] + sol.theta[-3]) / (2.0 * h)
    curvature_scale = couple * length / ei
    assert abs(tip_slope) < 1e-5 * curvature_scale
    # ODE residual EI theta'' + c sin(phi - theta) by central differences, O(h^2)
    second = (sol.theta[2:] - 2.0 * sol.theta[1:-1] + sol.theta[:-2]) / h**2
    residual = ei * second + couple * np.sin(phi - sol.theta[1:-1])
    assert np.max(np.abs(residual)) < 1e-5 * couple
    # inextensible centerline: x' = cos(theta), z' = sin(theta) (midpoint rule, O(h^2))
    mid = 0.5 * (sol.theta[1:] + sol.theta[:-1])
    np.testing.assert_allclose(np.diff(sol.x) / h, np.cos(mid), atol=1e-5)
    np.testing.assert_allclose(np.diff(sol.z) / h, np.sin(mid), atol=1e-5)
    np.testing.assert_allclose(np.hypot(np.diff(sol.x), np.diff(sol.z)), h, rtol=1e-5)
    assert sol.tip_x == sol.x[-1] and sol.tip_z == sol.z[-1] and sol.tip_angle_rad == sol.theta[-1]
    # monotone bending towards the field
    assert np.all(np.diff(sol.theta) > 0.0)


@pytest.mark.parametrize("load", [0.3, 2.0, 15.0, 40.0])
@pytest.mark.parametrize("phi", [math.pi / 2, 0.4, 2.8])
def test_large_deflection_converged_against_elliptic_solution(load: float, phi: float) -> None:
    sol = cantilever_large_deflection(load, 1.0, 1.0, phi, n_points=11)
    assert abs(_elliptic_length_mismatch(load, phi, sol.tip_angle_rad)) < 1e-9
    # the profile does not depend on the output sampling
    fine = cantilever_large_deflection(load, 1.0, 1.0, phi, n_points=1001)
    assert fine.tip_angle_rad == pytest.approx(sol.tip_angle_rad, abs=1e-12)
    assert fine.tip_z == pytest.approx(sol.tip_z, abs=1e-12)
    np.testing.assert_allclose(fine.theta[::100], sol.theta, atol=1e-11)


def test_large_deflection_tip_angle_range_and_regime_seams() -> None:
    # tip angles up to ~1.5 rad and beyond for a perpendicular field, continuous in the load
    loads = [1e-3, 0.5, 1.0 - 1e-10, 1.0 + 1e-10, 10.0, 25.0, 36.0**2 - 1e-6, 36.0**2 + 1e-6, 1e5]
    tips = [cantilever_large_deflection(q, 1.0, 1.0).tip_angle_rad for q in loads]
    assert np.all(np.diff(tips) >= -1e-12)
    assert tips[2] == pytest.approx(tips[3], abs=1e-9)
    assert tips[6] == pytest.approx(tips[7], abs=1e-10)
    assert 1.5 < tips[5] < math.pi / 2
    assert tips[-1] == pytest.approx(math.pi / 2, abs=1e-12)
    below = cantilever_large_deflection(36.0**2 - 1e-6, 1.0, 1.0, 2.8)
    above = cantilever_large_deflection(36.0**2 + 1e-6, 1.0, 1.0, 2.8)
    np.testing.assert_allclose(below.theta, above.theta, atol=1e-10)
    np.testing.assert_allclose(below.z, above.z, atol=1e-10)


def test_large_deflection_mirror_and_trivial_cases() -> None:
    up = cantilever_large_deflection(5.0, 1.0, 1.0, math.pi / 2)
    down = cantilever_large_deflection(5.0, 1.0, 1.0, -math.pi / 2)
    np.testing.assert_allclose(down.theta, -up.theta, atol=1e-15)
    np.testing.assert_allclose(down.z, -up.z, atol=1e-15)
    for sol in (
        cantilever_large_deflection(0.0, 0.1, 1.0),
        cantilever_large_deflection(3.0, 0.1, 1.0, 0.0),
        cantilever_large_deflection(1.0, 1.0, 1.0, math.pi),  # anti-aligned, below buckling
    ):
        assert np.all(sol.theta == 0.0) and sol.tip_x == pytest.approx(sol.s[-1])
    with pytest.raises(ValueError, match="pi\\^2/4"):
        cantilever_large_deflection(3.0, 1.0, 1.0, math.pi)


# --------------------------------------------------------------------------- bad inputs


@pytest.mark.parametrize(
    ("call", "name"),
    [
        (lambda: v_bend(0.0, BETA, 1e-4), "alpha"),
        (lambda: v_bend(ALPHA, -1.0, 1e-4), "beta"),
        (lambda: v_bend(math.nan, BETA, 1e-4), "alpha"),
        (lambda: v_bend(ALPHA, np.array([1.0, math.inf]), 1e-4), "beta"),
        (lambda: v_bend(ALPHA, BETA, math.nan), "field_normalized"),
        (lambda: v_fold(-8.6, BETA, 1e-4), "alpha"),
        (lambda: v_fold(ALPHA, math.inf, 1e-4), "beta"),
        (lambda: v_fold(ALPHA, BETA, "x"), "field_normalized"),
        (lambda: normalized_field(-1.0, 0.01, 164e3), "magnetization_A_per_m"),
        (lambda: normalized_field(109e3, 0.01, 0.0), "shear_modulus_Pa"),
        (lambda: field_from_normalized(1e-4, 0.0, 164e3), "magnetization_A_per_m"),
        (lambda: magnetic_energy_scale_J(109e3, 0.01, 0.0, 2e-3, 15e-3), "width_m"),
        (lambda: bilayer_bending_stiffness(0.0, 2e-3, 57e3, 3e-4, 7e-3), "E_cell"),
        (lambda: bilayer_bending_stiffness(492e3, 2e-3, -1.0, 3e-4, 7e-3), "E_film"),
        (lambda: fold_hinge_length(2e-3, 0.0), "L"),
        (lambda: film_hinge_stiffness(57e3, 7e-3, 3e-4, -1e-3), "hinge_length"),
        (lambda: cantilever_small_deflection(1.0, -1.0, 1.0), "length"),
        (lambda: cantilever_small_deflection(1.0, 1.0, math.inf), "EI"),
        (lambda: cantilever_large_deflection(-1.0, 1.0, 1.0), "couple_per_length_at_alignment"),
        (lambda: cantilever_large_deflection(1.0, 1.0, 1.0, 4.0), "field_angle_rad"),
        (lambda: cantilever_large_deflection(1.0, 1.0, 1.0, n_points=1), "n_points"),
        (lambda: cantilever_large_deflection(1.0, 1.0, 1.0, n_points=10.5), "n_points"),
        (lambda: fold_bend_crossover_beta(0.0), "alpha"),
    ],
)
def test_bad_inputs_raise_value_error_naming_argument(call, name: str) -> None:
    with pytest.raises(ValueError, match=rf"^{name} = .* allowed: "):
        call()
