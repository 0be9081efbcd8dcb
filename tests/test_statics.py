"""Quasi-static equilibria: the paper's 1D modes, the eight-cell calibration, convergence
reporting, warm-started sweeps and non-finite state."""

from __future__ import annotations

import json
import tomllib

import numpy as np
import pytest

from magbots import measure
from magbots.calibration import REFERENCE, eight_cell_metrics, fitted_eight_cell
from magbots.materials import ASSETS_DIR
from magbots.physics import build
from magbots.scene import load_scene
from magbots.statics import StaticSolver


def solve(name: str, field_mT: float, preset: str = "fast"):
    built = build(load_scene(name), preset)
    solver = StaticSolver(built)
    result = solver.solve(np.array([0.0, 0.0, field_mT * 1e-3]))
    return built, solver, result


@pytest.mark.parametrize(
    "name, field_mT, shape, mechanisms",
    [
        ("four-cell-sss", 10.0, "M", ["fold", "fold", "fold"]),
        ("four-cell-sss", -10.0, "W", ["fold", "fold", "fold"]),
        ("four-cell-sas", 10.0, "M", ["fold", "fold", "fold"]),
        ("four-cell-sas", -10.0, None, ["fold", "bend", "fold"]),  # the A joint is blocked
        ("four-cell-asa", 10.0, "two arcs", ["bend", "fold", "bend"]),
        ("four-cell-asa", -10.0, "W", ["fold", "fold", "fold"]),
    ],
)
def test_four_cell_modes(name, field_mT, shape, mechanisms):
    built, solver, result = solve(name, field_mT)
    assert result.converged, result.warnings
    modes = measure.joint_modes(built, solver.data)
    assert [m.split("-")[1] for m in modes] == mechanisms
    if shape:
        assert measure.shape_name(modes) == shape


def test_sss_is_a_near_mirror_image():
    """SPEC 2.1: S-S-S folds into an M under +B and a W under -B, a near mirror image: the
    two amplitudes within 20 % of each other. (A strict xfail under the fitted joints, whose
    S outside stop at the geometric 50 deg held the M's outer joints: 1.55x. The FE-derived
    default stops them at 82 deg, where the FE's cells stop: tests/test_joint_models.py keeps
    the fitted model's miss as its control.)"""
    amp = {}
    for b in (10.0, -10.0):
        built, solver, result = solve("four-cell-sss", b)
        assert result.converged
        amp[b] = measure.amplitude_m(measure.centerline(built, solver.data))
    assert amp[10.0] / amp[-10.0] == pytest.approx(1.0, rel=0.2)


def test_bending_needs_a_larger_field_than_folding():
    built, s_fold, _ = solve("two-cell-a", -5.0)  # film on top: -B folds the A joint
    fold_amp = measure.amplitude_m(measure.centerline(built, s_fold.data))
    built, s_bend, _ = solve("two-cell-a", 5.0)
    bend_amp = measure.amplitude_m(measure.centerline(built, s_bend.data))
    assert fold_amp > 1.5 * bend_amp
    assert (
        measure.energies(built, s_bend.data).cells_J > measure.energies(built, s_bend.data).film_J
    )


@pytest.fixture(scope="module")
def eight_cell():
    return eight_cell_metrics(fitted_eight_cell(), "balanced")


#: How far a metric may move from the calibration record (relative): under the drift the
#: record once went stale by (+2.2 % on the fitted energy) and under what a 10 % change of
#: the fitted fold stiffness moves it (-3.9 %).
CALIBRATION_TOLERANCE = 0.015


def test_eight_cell_calibration_reproduces_the_paper_within_its_residuals(eight_cell):
    """The model against the paper's five eight-cell numbers (SPEC 2.2, typed here): the
    fitted +10 mT energy is the paper's 0.35 mJ, and each other number sits at the residual
    docs/calibration.json documents (reference x (1 + residual)), both within
    CALIBRATION_TOLERANCE. The record's fitted stiffness is the one in
    assets/joints-fitted.toml (the "fitted" joint model; the default is FE-derived)."""
    paper = {"energy_plus10_mJ": 0.35, "energy_minus10_mJ": 0.08, "amplitude_ratio_minus10": 1 / 3,
             "amplitude_ratio_minus150": 1.0, "energy_minus150_mJ": 9.0}
    assert paper == pytest.approx(REFERENCE, rel=1e-12)  # calibration.py fits to these
    with (ASSETS_DIR / "joints-fitted.toml").open("rb") as f:
        joints = tomllib.load(f)["asymmetric"]
    record = json.loads((ASSETS_DIR.parent.parent / "docs" / "calibration.json").read_text())
    fitted = record["fold_stiffness_Nm_per_rad"]
    assert joints["fold_stiffness_Nm_per_rad"] == pytest.approx(fitted, rel=1e-12)
    assert record["fitted_to"] == "energy_plus10_mJ"
    # The fit was made with the relaxation statics; under the exact contact Newton the fitted
    # energy sits 2.7 % above the paper's 0.35 mJ (docs/calibration.json "note": the refit
    # waits for the crawler's refit). Bounded here, and asserted at its documented value below.
    fitted_energy = eight_cell["energy_plus10_mJ"]
    assert fitted_energy == pytest.approx(paper["energy_plus10_mJ"], rel=0.03)
    for key, value in paper.items():
        documented = value * (1.0 + record["relative_residuals"][key])
        assert eight_cell[key] == pytest.approx(documented, rel=CALIBRATION_TOLERANCE), key
    # the paper's qualitative facts
    assert eight_cell["film_share_plus10"] > 0.5  # folding: most energy in the film
    assert eight_cell["cells_share_minus10"] > 0.5  # bending: most energy in the cells
    assert eight_cell["energy_minus150_mJ"] > 10 * eight_cell["energy_plus10_mJ"]
    assert all(eight_cell[f"converged_{b}"] for b in ("+10", "-10", "-150"))


def test_eight_cell_modes():
    built, solver, _ = solve("eight-cell", 10.0)
    modes = measure.joint_modes(built, solver.data)
    assert all(m.endswith("fold") for m in modes) and measure.shape_name(modes) == "zigzag"
    built, solver, _ = solve("eight-cell", -10.0)
    modes = measure.joint_modes(built, solver.data)
    assert all(m.endswith("bend") for m in modes) and measure.shape_name(modes) == "sinusoid"


def test_non_convergence_is_reported():
    built = build(load_scene("eight-cell"), "fast")
    result = StaticSolver(built, method="relaxation").solve(np.array([0.0, 0.0, 0.01]), max_steps=200)
    assert not result.converged
    assert any("did not converge" in w for w in result.warnings)


def test_non_finite_state_is_reported():
    built = build(load_scene("two-cell-s"), "fast")
    solver = StaticSolver(built)
    solver.data.qpos[built.hinge_dofs[0]] = np.nan
    result = solver.solve(np.array([0.0, 0.0, 0.01]))
    assert not result.converged
    assert any("non-finite" in w for w in result.warnings)


def test_sweep_warm_starts_from_the_previous_equilibrium():
    """A sweep starts each field from the previous equilibrium: after 9.9 mT, the 10 mT
    shape is nearly there and takes a small fraction of the Newton iterations a solve from
    the flat rest state needs (measured: 2 against 8 with the FE-derived joints, 2 against
    10 with the fitted ones), to the same shape."""
    built = build(load_scene("two-cell-s"), "fast")
    solver = StaticSolver(built)
    fields = [np.array([0.0, 0.0, b * 1e-3]) for b in (9.9, 10.0)]
    results = solver.sweep(fields)
    assert all(r.converged for r in results)
    cold_solver = StaticSolver(built)
    cold = cold_solver.solve(fields[-1])
    assert cold.converged
    assert results[-1].steps <= 0.25 * cold.steps, (results[-1].steps, cold.steps)
    hinges = solver.hinge_qpos
    np.testing.assert_allclose(solver.data.qpos[hinges], cold_solver.data.qpos[hinges], atol=5e-3)


def test_newton_on_a_clamped_chain_agrees_with_relaxation():
    """Clamped chains without contact are solved by Newton on the joint angles; the
    relaxation (the fallback) reaches the same equilibrium."""
    import numpy as np

    from magbots.physics import build
    from magbots.statics import StaticSolver

    built = build(load_scene("cantilever"), "balanced")
    field = np.array([0.0, 0.0, 0.05])
    newton = StaticSolver(built)
    r1 = newton.solve(field)
    relax = StaticSolver(built)
    relax._newton_applies = False
    r2 = relax.solve(field)
    assert (r1.method, r2.method) == ("newton", "relaxation")
    assert r1.converged and r2.converged and r1.steps < 20 < r2.steps
    hinges = built.hinge_dofs
    np.testing.assert_allclose(newton.data.qpos[hinges], relax.data.qpos[hinges], atol=1e-5)


def test_newton_rejects_an_unstable_balance():
    """Anti-aligned with the field, the straight cantilever is a balance, but an unstable
    one: no method may return it as the solution. Newton declines it, and the relaxation
    (which, started at rest exactly there, would stay) leaves it: the result is a bent beam
    whose tip turned towards the field, and Newton, which accepts only a positive-definite
    stiffness, confirms that state as a stable equilibrium."""
    built = build(load_scene("cantilever"), "fast")
    solver = StaticSolver(built)
    solver.data.qpos[:] = 0.0
    m = np.array(built.segments[-1].moment_body_Am2)
    direction = -m / np.linalg.norm(m)
    result = solver.solve(0.05 * direction)
    assert result.method == "relaxation"
    assert result.converged, result.warnings
    assert np.max(np.abs(solver.data.qpos[built.hinge_dofs])) > 0.1  # not the straight beam
    seg = built.segments[-1]
    tip = solver.data.xmat[seg.body_id].reshape(3, 3)[:, 0]
    assert tip @ direction > 0.5  # turned well past 90 deg, towards the field
    again = solver.solve(0.05 * direction)
    assert again.method == "newton" and again.converged and again.steps <= 2


def _clamped_chain():
    from magbots.scene import scene_from_dict

    return scene_from_dict(
        {
            "name": "clamped-chain",
            "structure": {"cells": 3, "joints": "S-A", "sides": "+/-", "magnetization": ["+x", "-z", "+x"]},
            "arena": {"support": "clamped"},
            "field": {"axes": ["x", "z"]},
            "effects": {"names": ["magnetic-torque"]},
        }
    )


def test_the_closed_form_energy_matches_mujocos_forces_and_its_own_hessian():
    """The planar chain energy's gradient is minus MuJoCo's net static force (springs, the
    tendon stops beyond their band, the couples) at random poses, and its Hessian is the
    derivative of that gradient."""
    import mujoco
    import numpy as np

    from magbots.physics import build
    from magbots.statics import StaticSolver

    built = build(_clamped_chain(), "fast")
    solver = StaticSolver(built)
    energy = solver._energy
    assert energy is not None
    m, d = solver.model, solver.data
    field = np.array([0.07, 0.0, -0.12])
    built.set_field(d, field)
    rng = np.random.default_rng(2)
    for _ in range(5):
        q = rng.uniform(-1.5, 1.5, m.nv)  # far enough to engage the stops
        d.qpos[:] = q
        mujoco.mj_forward(m, d)
        force = d.qfrc_actuator + d.qfrc_spring - d.qfrc_bias
        grad, hess = energy.gradient_and_hessian(q, field)
        np.testing.assert_allclose(grad, -force, rtol=1e-9, atol=1e-12 * np.max(np.abs(force)))
        h = 1e-6
        fd = np.column_stack(
            [(energy.gradient_and_hessian(q + h * e, field)[0] - grad) / h for e in np.eye(m.nv)]
        )
        np.testing.assert_allclose(hess, fd, rtol=1e-4, atol=1e-6 * np.max(np.abs(hess)))


def test_closed_form_newton_agrees_with_relaxation_on_a_clamped_chain():
    import numpy as np

    from magbots.physics import build
    from magbots.statics import StaticSolver

    # With the FE-derived joints the A joint's soft fold (1e-5 N m/rad) turns by 84 deg and
    # the S joint by 124 deg: plain Newton from the straight chain does not converge, the
    # energy descent that follows it does (38 iterations). The relaxation reaches the same
    # state to 1.3e-6 rad, but its force residual stalls near 5e-6 (above the 1e-6 tolerance):
    # hence its longer run and the bound on its residual rather than its flag.
    built = build(_clamped_chain(), "balanced")
    field = np.array([0.0, 0.0, 0.02])
    newton = StaticSolver(built)
    r1 = newton.solve(field)
    relax = StaticSolver(built)
    relax._newton_applies, relax._energy = False, None
    r2 = relax.solve(field, max_steps=100_000)
    assert r1.method == "newton" and r1.converged and r2.residual < 1e-5
    np.testing.assert_allclose(newton.data.qpos, relax.data.qpos, atol=2e-5)


def _free_reading(name: str):
    """The scene with neither floor nor gravity (issue 9's "free" reading)."""
    import dataclasses

    return dataclasses.replace(load_scene(name), effects=frozenset({"magnetic-torque"}))


def test_free_reading_newton_agrees_with_the_converged_relaxation():
    """A free chain with no floor and no gravity is solved by the energy Newton (translations
    held, the root's rotation free) and lands where the relaxation converges."""
    built = build(_free_reading("four-cell-sas"), "balanced")
    field = np.array([0.0, 0.0, -0.03])
    newton, relax = StaticSolver(built), StaticSolver(built, "relaxation")
    r1, r2 = newton.solve(field), relax.solve(field)
    assert (r1.method, r2.method) == ("newton", "relaxation") and r1.fallback is None
    assert r1.converged and r2.converged
    a1 = measure.amplitude_m(measure.centerline(built, newton.data))
    a2 = measure.amplitude_m(measure.centerline(built, relax.data))
    assert a1 == pytest.approx(a2, rel=1e-5)
    e1, e2 = measure.energies(built, newton.data), measure.energies(built, relax.data)
    assert e1.cells_J == pytest.approx(e2.cells_J, rel=1e-5)
    assert e1.magnetic_J == pytest.approx(e2.magnetic_J, rel=1e-6)
    slides = built.root_dofs[:2]  # the planar root's two translations are held
    np.testing.assert_array_equal(newton.data.qpos[slides], built.model.qpos0[slides])


def test_free_reading_newton_converges_where_the_relaxation_runs_out_of_steps():
    built = build(_free_reading("eight-cell"), "balanced")
    field = np.array([0.0, 0.0, 0.01])
    newton, relax = StaticSolver(built), StaticSolver(built, "relaxation")
    r1 = newton.solve(field)
    r2 = relax.solve(field, max_steps=4000)
    assert r1.converged and r1.method == "newton" and not r2.converged
    # the zigzag of the +10 mT fold (FE joints): every A joint folded (docs/fidelity.md)
    assert measure.amplitude_m(measure.centerline(built, newton.data)) * 1e3 == pytest.approx(15.0, abs=0.3)


def test_free_reading_is_only_the_torque_alone():
    assert StaticSolver(build(_free_reading("four-cell-sss"), "fast"))._free_reading
    assert not StaticSolver(build(load_scene("four-cell-sss"), "fast"))._free_reading
