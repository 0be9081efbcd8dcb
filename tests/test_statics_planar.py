"""The 2D rings' and lattices' energy statics (magbots.statics_planar._EnergyNewton on
magbots.statics_problem): exact derivatives against finite differences, cell contact against
MuJoCo's collision, agreement with the converged relaxation, and the packed lattice against
its single ring."""

from __future__ import annotations

import numpy as np
import pytest

from magbots import measure, measure_2d
from magbots.physics import build
from magbots.scene import load_scene
from magbots.statics_planar import PlanarStaticSolver
from magbots.statics_problem import CellContact


def _field(mT: float) -> np.ndarray:
    return np.array([0.0, mT * 1e-3, 0.0])


@pytest.fixture(scope="module")
def ring():
    built = build(load_scene("ring-outside"), "fast")
    solver = PlanarStaticSolver(built, "newton")
    for b in (-10.0, -20.0, -30.0):  # into the close-packed contact, warm-started
        result = solver.solve(_field(b))
        assert result.converged and result.method == "newton", result.warnings
    return built, solver


def _fd_jacobian(f, q: np.ndarray, h: float = 1e-6) -> np.ndarray:
    return np.column_stack([(f(q + h * e) - f(q - h * e)) / (2 * h) for e in np.eye(len(q))])


def test_ring_energy_hessian_and_constraint_curvatures_match_finite_differences(ring):
    """Energy gradient and Hessian, the closure's and a held coordinate's curvature, and the
    cell-contact gaps' Jacobian and curvature, at the contact state (-30 mT) perturbed off
    balance, against central differences."""
    built, solver = ring
    newton = solver.energy_newton
    problem = newton.problem
    q = solver.data.qpos.copy() + np.random.default_rng(12).uniform(-0.02, 0.02, len(solver.data.qpos))
    _, grad, hess = problem.energy_derivatives(q)
    np.testing.assert_allclose(grad, _fd_jacobian(lambda x: np.array([problem.energy(x)]), q)[0],
                               atol=1e-9 * max(np.abs(grad).max(), 1e-12) + 1e-12)
    fd_hess = _fd_jacobian(lambda x: problem.energy_derivatives(x)[1], q)
    np.testing.assert_allclose(hess, fd_hess, atol=1e-6 * np.abs(hess).max())
    newton.hold([built.segments[3].body_id], [np.zeros(3)], 0, [0.0])
    try:
        k = len(problem.equalities(q))
        mu = np.random.default_rng(1).normal(size=k) * 1e-2
        curvature = problem.equality_curvature(q, mu)
        fd = _fd_jacobian(lambda x: problem.equality_jacobian(x).T @ mu, q)
        np.testing.assert_allclose(curvature, fd, atol=1e-6 * max(np.abs(curvature).max(), 1e-12))
    finally:
        newton.release_holds()
    cells = problem.cells
    assert cells is not None and len(cells.corner) >= 4
    rows = np.arange(len(cells.corner))
    np.testing.assert_allclose(cells.jacobian(q, rows), _fd_jacobian(cells.values, q), atol=1e-8)
    lam = np.random.default_rng(2).uniform(0.0, 1.0, len(rows))
    curvature = cells.curvature(q, lam)
    fd = _fd_jacobian(lambda x: cells.jacobian(x, rows).T @ lam, q)
    np.testing.assert_allclose(curvature, fd, atol=1e-6 * np.abs(curvature).max())


def test_cell_contact_gaps_are_mujocos_and_the_balance_is_stable(ring):
    """At the close-packed state the active corner-face gaps are closed (|gap| <= 1 nm),
    MuJoCo's own collision finds the cells touching, its box-box distances within 0.1 um of
    touching (measured: -7 nm), and the
    accepted point is a stable KKT point (contact forces >= 0, reduced Hessian positive
    definite)."""
    _, solver = ring
    sol = solver.energy_newton.last
    assert sol.converged and sol.stable and sol.min_reduced_eigenvalue > 0.0
    active = sol.lam > 0.0
    assert np.any(active) and np.all(sol.lam >= 0.0)
    gaps = solver.energy_newton.problem.cells.values(sol.q)
    assert np.max(np.abs(gaps[active])) <= 1e-9
    assert np.min(gaps) >= -1e-9
    d = solver.data
    dists = [d.contact[i].dist for i in range(d.ncon)]
    assert d.ncon > 0 and min(dists) > -1e-7
    # a fresh candidate set at the solution holds no penetrating pair either
    corner, face = solver.energy_newton.outlines.candidates(sol.q, solver.energy_newton.box_pairs, 1e-4)
    assert np.min(CellContact(solver.energy_newton.outlines, corner, face).values(sol.q)) >= -1e-9


@pytest.mark.parametrize("path, joints", [((-10.0,), None), ((10.0,), None),
                                          ((-10.0, -20.0, -30.0), "fitted")])
def test_newton_agrees_with_the_converged_relaxation(path, joints):
    """ring-outside at the fast preset: the energy Newton and MuJoCo's relaxation (tight
    tolerance), each warm-started along the same field path, agree to 1 % in area ratio
    and amplitude and 2 % in strain energy (contact at -30 mT, where the ring is nearly shut:
    its area ratio 0.018 is held to 0.001 of the rest area instead, MuJoCo's soft contact
    letting the cells sink in by micrometres). The contact path uses the fitted joints: with
    the scene's FE joints MuJoCo's soft contact lets the cells sink 0.64 mm into each other
    there (docs/fidelity.md), so the relaxation is no reference for it."""
    from magbots.api import with_joint_model

    out = {}
    for method in ("newton", "relaxation"):
        built = build(with_joint_model("ring-outside", joints), "fast")
        solver = PlanarStaticSolver(built, method)
        for b in path:
            result = solver.solve(_field(b), tolerance=1e-7 if method == "relaxation" else None)
        assert result.converged and result.method == method, result.warnings
        d = solver.data
        outline = np.vstack(measure_2d.outlines(built, d))
        out[method] = (measure_2d.area_ratio(built, d), float(np.ptp(outline[:, 1])),
                       measure.energies(built, d).strain_J)
    for a, b, tol, floor in zip(out["newton"], out["relaxation"], (0.01, 0.01, 0.02),
                                (1e-3, 0.0, 0.0), strict=True):
        assert abs(a - b) <= max(tol * abs(b), floor), out


def test_packed_lattice_is_sixteen_of_its_ring():
    """Without contact, every ring of the packed lattice deforms as the free ring does (the
    pinned corners of identical, translated rings coincide): the lattice's strain energy is
    16 times the ring's and its outer box shrinks like the ring's outer extent."""
    field = _field(-10.0)
    lattice = build(load_scene("metamaterial-packed"), "fast")
    ls = PlanarStaticSolver(lattice, "newton")
    lr = ls.solve(field)
    assert lr.converged and lr.method == "newton", lr.warnings
    assert ls.closure_gap_m() < 1e-9
    from magbots.api import with_joint_model

    # the ring with the lattice's own joint model (the packed scene pins the fitted joints)
    single = build(with_joint_model("ring-outside", lattice.scene.structure.joint_model), "fast")
    rs = PlanarStaticSolver(single, "newton")
    assert rs.solve(field).converged
    np.testing.assert_allclose(measure.energies(lattice, ls.data).strain_J,
                               16 * measure.energies(single, rs.data).strain_J, rtol=1e-6)


def test_bench_reports_2d_rows():
    """`magbots bench speed` times a ring like a chain (physics row under the drive-axis
    field, a static solve by make_solver), and statics_speed compares both methods on it
    with the area ratio beside amplitude and energy."""
    from magbots.bench import speed, statics_speed

    row = speed.scene_speed("ring-outside", 50, with_statics=True)
    assert row["finite"] and row["static_converged"] and row["static_method"] == "newton"
    cmp = statics_speed.compare("ring-outside", -10.0, preset="fast", repeats=1)
    assert cmp["newton_converged"] and cmp["relaxation_converged"] and cmp["same_modes"]
    assert abs(cmp["area_diff_pct"]) < 1.0 and abs(cmp["energy_diff_pct"]) < 2.0
    assert statics_speed.within_targets(cmp) in (True, False)  # a goal scene: a verdict


def test_magnetic_interaction_enters_as_a_settled_load(monkeypatch):
    """ring-inside (magnetic interaction between cells not joined), the energy Newton's
    INTERACTION_MODEL "fixed-point" option: it holds the interaction's generalized force as
    a load refreshed to a fixed point: at the solution the load held is the interaction's
    force there (within 10 force tolerances), and the state agrees with the
    finite-difference Newton on the full force balance to 1 % in area and 2 % in strain
    energy."""
    import magbots.statics_planar as statics_planar

    monkeypatch.setattr(statics_planar, "INTERACTION_MODEL", "fixed-point")
    field = _field(-10.0)
    built = build(load_scene("ring-inside"), "fast")
    newton = PlanarStaticSolver(built, "newton")
    result = newton.solve(field)
    assert result.converged and result.method == "newton", result.warnings
    sol = newton.energy_newton.last
    q = sol.q
    force = newton.energy_newton.interaction_force(q)
    np.testing.assert_allclose(newton.energy_newton._load.force, force,
                               atol=10 * newton.energy_newton._force_tol)
    reference = PlanarStaticSolver(built, "auto")
    r2 = reference._fallback_solve(field)
    assert r2.converged
    a, b = measure_2d.area_ratio(built, newton.data), measure_2d.area_ratio(built, reference.data)
    ea = measure.energies(built, newton.data).strain_J
    eb = measure.energies(built, reference.data).strain_J
    assert abs(a / b - 1.0) < 0.01 and abs(ea / eb - 1.0) < 0.02, (a, b, ea, eb)


def test_sparse_gram_and_add_match_the_dense_products():
    """magbots.statics_algebra: rows^T diag(w) rows added into a dense matrix, sparse rows
    with one dense row (the rigid-turn hold's) among them, and a small all-dense case; a
    sparse matrix with duplicate entries added once each."""
    import scipy.sparse

    from magbots.statics_algebra import add_gram, add_sparse

    rng = np.random.default_rng(7)
    n = 300
    rows = rng.normal(size=(120, n)) * (rng.uniform(size=(120, n)) < 0.03)
    rows[17] = rng.normal(size=n)  # a dense row
    w = rng.uniform(0.5, 2.0, size=120)
    base = rng.normal(size=(n, n))
    expected = base + 3.0 * (rows.T * w) @ rows
    np.testing.assert_allclose(add_gram(base.copy(), rows, w, 3.0), expected, rtol=0, atol=1e-12)
    np.testing.assert_allclose(add_gram(base.copy(), rows, scale=2.0), base + 2.0 * rows.T @ rows,
                               rtol=0, atol=1e-12)
    small = rng.normal(size=(3, 10))
    np.testing.assert_allclose(add_gram(np.eye(10), small), np.eye(10) + small.T @ small, atol=1e-14)
    assert add_gram(np.eye(4), np.zeros((0, 4))).tolist() == np.eye(4).tolist()
    dup = scipy.sparse.coo_matrix(([1.0, 2.0, 5.0], ([0, 0, 3], [1, 1, 2])), shape=(4, 4))
    out = add_sparse(np.zeros((4, 4)), dup, 2.0)
    assert out[0, 1] == 6.0 and out[3, 2] == 10.0 and np.count_nonzero(out) == 2


def test_bench_cost_counts_the_energy_newtons_work_and_restores_the_solver():
    """magbots.bench.planar_statics cost on the ring: per field the energy solves, Newton
    iterations and directions by branch, and the counting wrappers removed afterwards."""
    from magbots import statics_contact
    from magbots.bench.planar_statics import cost

    solve, direction = statics_contact.solve, statics_contact._direction
    rows = cost("ring-outside", "fast", [0.0, -10.0])
    assert statics_contact.solve is solve and statics_contact._direction is direction
    assert [r["field_mT"] for r in rows[:2]] == [0.0, -10.0] and "sweep_cpu_s" in rows[2]
    loaded = rows[1]
    assert loaded["converged"] and loaded["solved_by"] == "newton"
    assert loaded["solves_held"] >= 1 and loaded["newton_held"] >= 1
    assert sum(loaded["directions"].values()) >= loaded["newton_held"] + loaded["newton_released"]
    assert loaded["area_ratio"] < 0.9  # a negative field contracts the ring


@pytest.mark.parametrize("from_last", [True, False])
def test_a_failed_sub_step_is_taken_again_in_finer_steps(monkeypatch, energy_solves, from_last):
    """ring-outside from rest to -40 mT goes in 10 mT sub-steps (cell contact); where the
    third fails (made to here) the path goes on in 2.5 mT steps from the last converged
    sub-step, -20 mT (statics_planar.CONTINUATION_FROM_LAST), or, the path before, from
    rest; only the last field step turns, and the solve converges at -40 mT."""
    from magbots import statics_planar

    monkeypatch.setattr(statics_planar, "CONTINUATION_FROM_LAST", from_last)
    solver = PlanarStaticSolver(build(load_scene("ring-outside"), "fast"), "newton")

    def fail_the_third(sol, calls):
        if len(calls) == 2:
            sol.converged = False

    calls = energy_solves(solver, fail_the_third)
    assert solver.solve(np.array([0.0, -0.04, 0.0])).converged
    again = [-22.5 - 2.5 * k for k in range(8)] if from_last else [-2.5 * k for k in range(1, 17)]
    assert [round(c.field_y_T * 1e3, 6) for c in calls] == [-10.0, -20.0, -30.0, *again]
    assert [c.turn for c in calls] == [False] * (len(calls) - 1) + [True]
