"""The magnetic cantilever against beam theory, and the magnetic torque against m x B.

The scene ``cantilever`` is one magnetic cell (15 x 7 x 2 mm, a 0.3 mm film on one face)
clamped at its left end, magnetized along its length; a field along +z puts the uniform
couple c = M W T_c B per unit length on it. Every reference number is typed here from
SPEC.md (G_c = 164 kPa, G_f = 19 kPa, M_c = 109 kA/m, L, W, T_c, T_f), never read back
from the code under test:
- the beam's EI: the bilayer (cell + film) of the model's documented law, E = 3 G for both
  elastomers (incompressible, plane stress), derived here by the parallel-axis theorem;
- small deflection: a cantilever under a uniform couple per length c has M(x) = c (L - x),
  so the tip turns by c L^2 / (2 EI) and rises by c L^3 / (3 EI);
- large deflection: the exact elastica (``theory.cantilever_large_deflection``, itself
  checked against the closed forms in test_theory.py), with the literal EI.
The hinge chain has half-length end segments, so the tip deflection converges at second
order in the hinge spacing L / (n - 1) (MUJOCO4.md).
"""

from __future__ import annotations

import dataclasses
import itertools
import math
import tomllib

import mujoco
import numpy as np
import pytest

from magbots import theory
from magbots.materials import ASSETS_DIR, get_material
from magbots.physics import build
from magbots.physics.magnetic import moments_world, torque
from magbots.presets import PRESETS
from magbots.scene import load_scene, scene_from_dict
from magbots.statics import StaticSolver

# SPEC.md section 1, the paper's measured values (SI)
G_CELL, G_FILM, M_CELL = 164e3, 19e3, 109e3
LENGTH, WIDTH, T_CELL, T_FILM = 15e-3, 7e-3, 2e-3, 0.3e-3
#: Young's modulus of an incompressible elastomer beam in plane stress: E = 3 G (SPEC 5)
E_OVER_G = 3.0


def bilayer_ei(e1: float, t1: float, e2: float, t2: float, width: float) -> float:
    """EI of two bonded layers about their common neutral axis (parallel-axis theorem)."""
    layers = [(e1, t1, t1 / 2.0), (e2, t2, t1 + t2 / 2.0)]  # (E, thickness, centroid height)
    neutral = sum(e * t * z for e, t, z in layers) / sum(e * t for e, t, _ in layers)
    return sum(e * width * (t**3 / 12.0 + t * (z - neutral) ** 2) for e, t, z in layers)


#: the paper's cell with its film: 2.45e-6 N m^2 (SPEC 2 quotes E_c I_c ~ 2.3e-6 without film)
EI_LITERAL = bilayer_ei(E_OVER_G * G_CELL, T_CELL, E_OVER_G * G_FILM, T_FILM, WIDTH)
#: the couple per unit length per tesla, M W T_c (N m / m / T)
COUPLE_PER_T = M_CELL * WIDTH * T_CELL

SMALL_FIELD_T = 1e-4  # tip angle ~7e-3 rad: the nonlinearity is ~2e-5 of the response
LARGE_FIELD_T = 0.05  # tip angle ~1.33 rad
#: Small-deflection tolerances at the accurate preset (measured: tip angle 2e-5, tip
#: deflection 1.1e-3, the second-order discretization error of 16 segments). Tight enough
#: that a 10 % change of the film's modulus (0.6 % of EI) fails the tip angle.
SMALL_ANGLE_TOLERANCE = 2e-3
SMALL_DEFLECTION_TOLERANCE = 3e-3
#: Large-deflection tolerance at the accurate preset, on both the tip angle and the tip
#: deflection against the exact elastica (measured: 0.08 % and 0.36 % at 12 segments).
LARGE_TOLERANCE = 5e-3


def test_the_literal_beam_matches_the_documented_closed_form():
    """Our parallel-axis EI against the closed-form bilayer formula of theory.py (two
    derivations of the same law must agree), and the single-layer limit E W T^3 / 12."""
    assert EI_LITERAL == pytest.approx(2.4525e-6, rel=1e-4)
    closed = theory.bilayer_bending_stiffness(3 * G_CELL, T_CELL, 3 * G_FILM, T_FILM, WIDTH)
    assert closed == pytest.approx(EI_LITERAL, rel=1e-12)
    assert bilayer_ei(1e6, 2e-3, 0.0, 1e-3, 7e-3) == pytest.approx(1e6 * 7e-3 * 8e-9 / 12, rel=1e-12)


@pytest.fixture(scope="module")
def scene():
    return load_scene("cantilever")


def _beam(scene):
    """(L, EI, c per tesla) from the literals; the scene must be the paper's cell."""
    cell = scene.structure.cells[0]
    assert (cell.length_m, cell.width_m, cell.thickness_m) == (LENGTH, WIDTH, T_CELL)
    assert scene.structure.film.thickness_m == T_FILM
    return LENGTH, EI_LITERAL, COUPLE_PER_T


def _tip(built, data) -> tuple[float, np.ndarray]:
    seg = built.segments[-1]
    ex = data.xmat[seg.body_id].reshape(3, 3)[:, 0]
    return math.atan2(ex[2], ex[0]), data.xpos[seg.body_id] + ex * seg.length_m


def _solve(scene, field_T: float, preset):
    built = build(scene, preset)
    solver = StaticSolver(built)
    result = solver.solve(np.array([0.0, 0.0, field_T]))
    assert result.converged, result.warnings
    assert not result.warnings, result.warnings
    return _tip(built, solver.data)


def test_small_deflection_matches_euler_bernoulli_at_accurate(scene):
    """The tip rotates by c L^2 / (2 EI) and rises by c L^3 / (3 EI), upward: a +x moment
    in a +z field turns towards +z (m x B about -y, the hinges' positive sense)."""
    length, ei, c_per_T = _beam(scene)
    angle, tip = _solve(scene, SMALL_FIELD_T, "accurate")
    c = c_per_T * SMALL_FIELD_T
    theta_ref, w_ref = c * length**2 / (2 * ei), c * length**3 / (3 * ei)
    assert theta_ref == pytest.approx(7.0e-3, rel=1e-2)  # the magnitude quoted above
    assert angle > 0 and tip[2] > 0
    assert angle == pytest.approx(theta_ref, rel=SMALL_ANGLE_TOLERANCE)
    assert tip[2] == pytest.approx(w_ref, rel=SMALL_DEFLECTION_TOLERANCE)
    assert tip[0] == pytest.approx(length, rel=1e-3)


def test_energies_and_amplitude_of_the_bent_cantilever(scene):
    """measure.energies and measure.amplitude_m on the small-deflection cantilever: the
    strain energy is int M^2 / (2 EI) = c^2 L^3 / (6 EI), all of it in the cell (there is no
    film joint); the magnetic energy is -2x the strain energy (Clapeyron: a linear structure
    under a conservative load, and m . B = 0 on the straight beam); the amplitude (highest
    minus lowest point) is the tip's rise c L^3 / (3 EI)."""
    from magbots import measure

    length, ei, c_per_T = _beam(scene)
    built = build(scene, "accurate")
    solver = StaticSolver(built)
    assert solver.solve(np.array([0.0, 0.0, SMALL_FIELD_T])).converged
    c = c_per_T * SMALL_FIELD_T
    e = measure.energies(built, solver.data)
    assert e.film_J == 0.0
    assert e.cells_J == pytest.approx(c**2 * length**3 / (6 * ei), rel=SMALL_DEFLECTION_TOLERANCE)
    assert e.strain_J == e.cells_J
    assert e.magnetic_J == pytest.approx(-2.0 * e.strain_J, rel=1e-3)
    amplitude = measure.amplitude_m(measure.centerline(built, solver.data))
    assert amplitude == pytest.approx(c * length**3 / (3 * ei), rel=SMALL_DEFLECTION_TOLERANCE)


def test_clapeyron_holds_with_a_blocked_a_joint():
    """A clamped two-cell chain, +x | -x, A joint with the film on top, in a small +z field:
    the joint bends the blocked way, so the stop spring beyond its free range works beside
    the cells' and the film's hinges; the structure is still linear from the flat state, and
    Clapeyron's theorem checks measure.energies' every term at once: U_mag = -2 U_strain."""
    from magbots import measure

    scene = _scene("A", "+")
    built = build(scene, "fast")
    solver = StaticSolver(built)
    result = solver.solve(np.array([0.0, 0.0, 1e-4]))
    assert result.converged, result.warnings
    (stop,) = built.stops
    assert solver.data.ten_length[stop.index] < stop.free_range_rad[0]  # the stop is engaged
    e = measure.energies(built, solver.data)
    assert e.film_J > 0 and e.cells_J > e.film_J
    assert e.magnetic_J == pytest.approx(-2.0 * e.strain_J, rel=2e-3)


def test_tip_deflection_converges_at_second_order(scene):
    length, ei, c_per_T = _beam(scene)
    w_ref = c_per_T * SMALL_FIELD_T * length**3 / (3 * ei)
    ns = (4, 8, 16)
    errors = []
    for n in ns:
        _, tip = _solve(scene, SMALL_FIELD_T, PRESETS["accurate"].with_(segments_per_cell=n))
        errors.append(abs(tip[2] / w_ref - 1.0))
    assert errors[0] > errors[1] > errors[2]
    pairs = list(zip(ns, errors, strict=True))
    for (n1, e1), (n2, e2) in itertools.pairwise(pairs):
        order = math.log(e1 / e2) / math.log((n2 - 1) / (n1 - 1))
        assert 1.7 < order < 2.3, (n1, n2, errors)


def test_large_deflection_matches_exact_elastica_at_accurate(scene):
    length, ei, c_per_T = _beam(scene)
    exact = theory.cantilever_large_deflection(c_per_T * LARGE_FIELD_T, length, ei)
    assert exact.tip_angle_rad > 1.0
    angle, tip = _solve(scene, LARGE_FIELD_T, "accurate")
    assert angle == pytest.approx(exact.tip_angle_rad, rel=LARGE_TOLERANCE)
    assert tip[2] == pytest.approx(exact.tip_z, rel=LARGE_TOLERANCE)
    assert tip[0] == pytest.approx(exact.tip_x, rel=LARGE_TOLERANCE, abs=LARGE_TOLERANCE * length)


def test_large_deflection_error_decreases_with_segments(scene):
    length, ei, c_per_T = _beam(scene)
    exact = theory.cantilever_large_deflection(c_per_T * LARGE_FIELD_T, length, ei)
    errors = []
    for n in (4, 8, 16):
        angle, _ = _solve(scene, LARGE_FIELD_T, PRESETS["accurate"].with_(segments_per_cell=n))
        errors.append(abs(angle / exact.tip_angle_rad - 1.0))
    assert errors[0] > errors[1] > errors[2]
    assert errors[0] / errors[2] > 10.0  # ~ (15 / 3)^2 = 25 at second order


def _generalized_magnetic_force(built, data, field_T: np.ndarray) -> np.ndarray:
    """sum over segments of J_rot^T (m_world x B)."""
    m, jacp, jacr = built.model, np.zeros((3, built.model.nv)), np.zeros((3, built.model.nv))
    out = np.zeros(m.nv)
    taus = torque(moments_world(built, data), field_T)
    for seg, tau in zip(built.segments, taus, strict=True):
        mujoco.mj_jacBody(m, data, jacp, jacr, seg.body_id)
        out += jacr.T @ tau
    return out


def _random_field(rng, axes) -> np.ndarray:
    field = np.zeros(3)
    for a in axes:
        field[{"x": 0, "z": 2}[a]] = rng.uniform(-0.2, 0.2)
    return field


def test_torque_is_m_cross_b_at_arbitrary_orientations(scene):
    built = build(scene, "balanced")
    data = mujoco.MjData(built.model)
    rng = np.random.default_rng(7)
    for _ in range(20):
        data.qpos[:] = rng.uniform(-math.pi, math.pi, built.model.nq)
        field = _random_field(rng, ("x", "z"))
        built.set_field(data, field)
        mujoco.mj_forward(built.model, data)
        expected = _generalized_magnetic_force(built, data, field)
        assert np.linalg.norm(expected) > 0
        err = np.linalg.norm(data.qfrc_actuator - expected) / np.linalg.norm(expected)
        assert err < 1e-12


def _free_scene():
    return scene_from_dict(
        {
            "name": "free-three",
            "structure": {"cells": 3, "joints": "S-A", "sides": "+/-", "magnetization": ["+x", "-z", "-x"]},
            "arena": {"support": "free"},
            "field": {"axes": ["x", "z"]},
            "effects": {"names": ["magnetic-torque"]},
        }
    )


def test_free_chain_torque_exact_and_net_force_zero():
    built = build(_free_scene(), "fast")
    m = built.model
    data = mujoco.MjData(m)
    rng = np.random.default_rng(11)
    slides = [d for d in built.root_dofs if m.jnt_type[m.dof_jntid[d]] == mujoco.mjtJoint.mjJNT_SLIDE]
    assert len(slides) == 2
    for _ in range(20):
        data.qpos[:] = rng.uniform(-math.pi, math.pi, m.nq)
        data.qpos[m.jnt_qposadr[m.dof_jntid[slides]]] = rng.uniform(-0.1, 0.1, 2)
        field = _random_field(rng, ("x", "z"))
        built.set_field(data, field)
        mujoco.mj_forward(m, data)
        scale = np.linalg.norm(data.qfrc_actuator)
        assert scale > 0
        assert np.max(np.abs(data.qfrc_actuator[slides])) <= 1e-12 * scale
        expected = _generalized_magnetic_force(built, data, field)
        assert np.linalg.norm(data.qfrc_actuator - expected) <= 1e-12 * np.linalg.norm(expected)


def test_torque_of_a_plus_x_moment_in_a_plus_z_field_is_minus_y():
    """m x B with literal vectors, (2, 0, 0) x (0, 0, 0.5) = (0, -1, 0); and in MuJoCo, on the
    straight cantilever in a +z field, each hinge carries the couples of everything distal to
    it about -y (the hinges' positive sense): M W T_c B (L - x) at a hinge at x, with the
    hinges at ds / 2 + k ds, ds = L / (n - 1)."""
    np.testing.assert_allclose(torque(np.array([2.0, 0.0, 0.0]), np.array([0.0, 0.0, 0.5])), [0.0, -1.0, 0.0])
    field = 0.01
    built = build(load_scene("cantilever"), "fast")
    data = mujoco.MjData(built.model)
    built.set_field(data, np.array([0.0, 0.0, field]))
    mujoco.mj_forward(built.model, data)
    n = PRESETS["fast"].segments_per_cell
    ds = LENGTH / (n - 1)
    hinge_x = ds / 2 + ds * np.arange(n - 1)
    expected = COUPLE_PER_T * field * (LENGTH - hinge_x)
    got = np.sort(data.qfrc_actuator[built.hinge_dofs])[::-1]
    np.testing.assert_allclose(got, expected, rtol=1e-9)


def _scene(joints: str, sides: str, **structure) -> object:
    return scene_from_dict(
        {
            "name": "joint-laws",
            "structure": {"cells": 2, "joints": joints, "sides": sides, "magnetization": "alternating",
                          **structure},
            "arena": {"support": "clamped"},
            "field": {"axes": ["z"]},
            "effects": {"names": ["magnetic-torque"]},
        }
    )


@pytest.mark.parametrize("side", ["+", "-"])
def test_joint_stiffness_laws_from_literal_numbers(side):
    """Each joint law of assets/joints.toml (the default, FE-derived model), evaluated from the
    SPEC.md literals:
    - cell bending hinge: EI / ds, ds = L / (n - 1) the hinge spacing;
    - A joint: the fold stiffness of joints.toml (a number read from the FE curve: its
      derivation is re-run by tests/test_joint_derivation.py), free range (0, pi) towards the film
      side; its stop: EI / T_c ("cell-bending");
    - S joint (gap g = 2 mm, the documented default): film bending E_f W T_f^3 / (12 g),
      free range 2 atan(g / T_f) towards the film; away from it the FE's stop angle and
      stiffness where the file gives them (``outside_stop_deg``), else the geometric
      2 atan(g / (2 T_c + T_f)) and the A joint's stop law."""
    with (ASSETS_DIR / "joints.toml").open("rb") as f:
        joints = tomllib.load(f)
    s_stop = joints["symmetric"].get("outside_stop_deg")
    sign = 1.0 if side == "+" else -1.0
    n = PRESETS["fast"].segments_per_cell
    for kind in ("A", "S"):
        built = build(_scene(kind, side), "fast")
        assert len(built.cell_springs) == 2 * (n - 1)
        for spring in built.cell_springs:
            assert spring.stiffness_Nm_per_rad == pytest.approx(EI_LITERAL * (n - 1) / LENGTH, rel=1e-9)
        (film,), (stop,) = built.film_springs, built.stops
        assert built.model.jnt_stiffness[built.model.dof_jntid[film.index]] == film.stiffness_Nm_per_rad
        assert built.model.tendon_stiffness[stop.index] == stop.stiffness_Nm_per_rad
        lo, hi = built.model.tendon_lengthspring[stop.index]
        if kind == "S" and s_stop is not None:
            assert stop.stiffness_Nm_per_rad == float(joints["symmetric"]["block_stiffness_Nm_per_rad"])
        elif joints["asymmetric"]["block_stiffness_Nm_per_rad"] == "cell-bending":
            assert stop.stiffness_Nm_per_rad == pytest.approx(EI_LITERAL / T_CELL, rel=1e-9)
        if kind == "A":
            fold = float(joints["asymmetric"]["fold_stiffness_Nm_per_rad"])
            assert film.stiffness_Nm_per_rad == pytest.approx(fold, rel=1e-12)
            expected = (0.0, math.pi) if sign > 0 else (-math.pi, 0.0)
        else:
            gap = 2e-3
            assert float(joints["symmetric"]["gap_m"]) == gap
            if joints["symmetric"]["fold_stiffness_Nm_per_rad"] == "film-bending":
                k = E_OVER_G * G_FILM * WIDTH * T_FILM**3 / (12 * gap)
                assert film.stiffness_Nm_per_rad == pytest.approx(k, rel=1e-9)
            inside, outside = 2 * math.atan(gap / T_FILM), 2 * math.atan(gap / (2 * T_CELL + T_FILM))
            if s_stop is not None:
                outside = math.radians(float(s_stop))
            expected = (-outside, inside) if sign > 0 else (-inside, outside)
        np.testing.assert_allclose((lo, hi), expected, rtol=1e-12, atol=1e-15)


def _rule_of_mixtures(phi: float, matrix: float = 965.0, filler: float = 7500.0) -> float:
    """PDMS 965 kg/m3 with NdFeB 7500 kg/m3 at volume fraction phi (materials.toml)."""
    return (1 - phi) * matrix + phi * filler


@pytest.mark.parametrize(
    "field, value",
    [("shear_modulus_Pa", 0.0), ("shear_modulus_Pa", -1.0), ("shear_modulus_Pa", math.nan),
     ("density_kg_per_m3", 0.0), ("density_kg_per_m3", math.inf), ("magnetization_A_per_m", -1.0),
     ("magnetization_A_per_m", math.nan)],
)
def test_material_records_reject_non_physical_numbers(field, value):
    from magbots.errors import InputError
    from magbots.materials import Material

    good = {"shear_modulus_Pa": 1e5, "density_kg_per_m3": 1000.0, "magnetization_A_per_m": 0.0}
    assert Material("ok", **good).youngs_modulus_Pa == 3e5
    assert Material("ok", **{**good, "magnetization_A_per_m": 0.0}).magnetization_A_per_m == 0.0
    with pytest.raises(InputError, match=rf"bad\.{field}"):
        Material("bad", **{**good, field: value})


def test_the_model_holds_the_materials_literal_numbers():
    """Every number of assets/materials.toml against its documented source, typed here, and
    the built models carry them: body masses rho V, magnetic moments M V per cell, the
    cells' bending hinges EI / ds with E = 3 G."""
    guth_gold = lambda phi: 1 + 2.5 * phi + 14.1 * phi**2  # noqa: E731
    expected = {  # (G Pa, rho kg/m3, M A/m), each from its source (see materials.toml)
        "magnetic-pdms-20": (G_CELL, _rule_of_mixtures(0.20), M_CELL),
        "ecoflex-00-30": (G_FILM, 1.07 * 1000.0, 0.0),  # Smooth-On specific gravity 1.07
        "pdms-15": (140e3, 1170.0, 0.0),  # 1.75 x the 20:1 matrix (164 kPa / 2.06); whole robot
        "magnetic-pdms-15-3": (140e3 * guth_gold(0.03), 1170.0, M_CELL * 3 / 20),
    }
    assert _rule_of_mixtures(0.20) == 2272.0
    for name, (g, rho, m) in expected.items():
        mat = get_material(name)
        assert mat.shear_modulus_Pa == pytest.approx(g, rel=5e-3), name  # 152.3 kPa -> 152 kPa
        assert mat.density_kg_per_m3 == pytest.approx(rho, rel=1e-9), name
        assert mat.magnetization_A_per_m == pytest.approx(m, rel=1e-9), name
    assert get_material("pdms-15").shear_modulus_Pa == pytest.approx(1.75 * G_CELL / guth_gold(0.2), rel=0.01)

    # the eight-cell chain: 8 cells of 15 x 7 x 2 mm at 2272 kg/m3, |m| = M V per cell
    built = build(load_scene("eight-cell"), "fast")
    volume = LENGTH * WIDTH * T_CELL
    masses = built.model.body_mass[[s.body_id for s in built.segments]]
    assert float(np.sum(masses)) == pytest.approx(8 * 2272.0 * volume, rel=1e-9)
    moments = sum(float(np.linalg.norm(s.moment_body_Am2)) for s in built.segments)
    assert moments == pytest.approx(8 * M_CELL * volume, rel=1e-9)

    # the swimmer's cells (7.5 x 3.5 x 1 mm, 0.15 mm film): solid mass 1170 kg/m3 (built
    # without its fluid effect, whose added mass would sit on the bodies), moments of the two
    # muscles at 109 kA/m x 3/20, the bending hinges of the feet and of the muscles
    scene = load_scene("frog-swimmer")
    dry = dataclasses.replace(scene, effects=frozenset({"magnetic-torque"}))
    swimmer = build(dry, "fast")
    length, w, t, tf = 7.5e-3, 3.5e-3, 1e-3, 0.15e-3
    cells = scene.structure.cells
    assert [(c.length_m, c.width_m, c.thickness_m) for c in cells] == [(length, w, t)] * 4
    assert scene.structure.film.thickness_m == tf
    masses = swimmer.model.body_mass[[s.body_id for s in swimmer.segments]]
    assert float(np.sum(masses)) == pytest.approx(4 * 1170.0 * length * w * t, rel=1e-9)
    moments = sum(float(np.linalg.norm(s.moment_body_Am2)) for s in swimmer.segments)
    assert moments == pytest.approx(2 * M_CELL * 3 / 20 * length * w * t, rel=1e-9)
    n = PRESETS["fast"].segments_per_cell
    hinge_k = sorted(s.stiffness_Nm_per_rad for s in swimmer.cell_springs)
    expected_k = sorted(
        bilayer_ei(E_OVER_G * expected[c.material][0], t, E_OVER_G * G_FILM, tf, w) * (n - 1) / length
        for c in cells for _ in range(n - 1)
    )
    np.testing.assert_allclose(hinge_k, expected_k, rtol=5e-3)
