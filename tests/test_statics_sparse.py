"""The lattice's sparse Newton algebra (magbots.statics_algebra.SparseLowRank and
BorderedFactor, magbots.statics_contact._sparse_direction): definiteness from the bordered
matrix's inertia agrees with numpy's eigenvalues, solves and the lowest eigenpair agree with
the dense ones, and on a 2 x 2 packed lattice (sparse path forced below its size threshold)
every Newton direction equals the dense one."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import scipy.sparse

from magbots import statics_algebra, statics_contact
from magbots.statics_algebra import BorderedFactor, SparseLowRank

#: a sparse linear solve may differ from the dense one by this fraction of the rounding
#: bound cond(H) x eps (where it is above 1e-6 relative)
LINEAR_SOLVE_ERROR_FACTOR = 0.1


def _random_case(seed: int, n: int = 40, rank: int = 1, shift: float = 0.0):
    """A sparse symmetric S (a banded stiffness-like matrix with random couplings, its
    diagonal moved by ``shift``) and ``rank`` dense rows with positive weights."""
    rng = np.random.default_rng(seed)
    s = scipy.sparse.random(n, n, density=0.08, random_state=rng).toarray()
    s = s + s.T + np.diag(rng.uniform(0.5, 2.0, n) + shift)
    rows = rng.normal(size=(rank, n))
    weights = rng.uniform(0.5, 5.0, rank)
    return SparseLowRank(scipy.sparse.csr_matrix(s), rows, weights), s, rows, weights


@pytest.mark.parametrize("rank", [0, 1, 2])
@pytest.mark.parametrize("seed", range(12))
def test_bordered_inertia_matches_eigenvalues(seed, rank):
    """For shifts that make S + U^T C U definite and indefinite (and S alone indefinite while
    the sum is definite: the low-rank term lifts S's negative directions), BorderedFactor
    says definite exactly where numpy's smallest eigenvalue is positive (away from zero by
    1e-8 relative), and its solve equals numpy's to 1e-10 relative."""
    shift = [-3.0, -1.0, -0.5, 0.0, 1.0, 3.0][seed % 6]
    m, s, rows, weights = _random_case(seed, rank=rank, shift=shift)
    dense = s + rows.T @ (rows * weights[:, None])
    np.testing.assert_allclose(m.dense(), dense, rtol=0, atol=1e-12)
    w = np.linalg.eigvalsh(dense)
    assert abs(w[0]) > 1e-8 * np.max(np.abs(w))  # the case is decidable
    factor = BorderedFactor(m)
    assert factor.definite == bool(w[0] > 0.0), (w[0], factor.definite)
    if factor.lu is not None:
        b = np.random.default_rng(seed + 100).normal(size=len(s))
        x = factor.solve(b)
        np.testing.assert_allclose(x, np.linalg.solve(dense, b), rtol=1e-10,
                                   atol=1e-10 * np.max(np.abs(np.linalg.solve(dense, b))))
    # a second factorization reuses the first one's order (m.order): shifted, the same
    # agreement with numpy
    assert (m.order is not None) == (factor.lu is not None)
    shift = np.linspace(0.5, 1.5, len(s)) * (1.0 + abs(shift))
    w = np.linalg.eigvalsh(dense + np.diag(shift))
    again = BorderedFactor(m, shift)
    assert again.definite == bool(w[0] > 0.0)
    if again.lu is not None:
        b = np.random.default_rng(seed + 200).normal(size=len(s))
        expected = np.linalg.solve(dense + np.diag(shift), b)
        np.testing.assert_allclose(again.solve(b), expected, rtol=1e-10,
                                   atol=1e-10 * np.max(np.abs(expected)))


def test_low_rank_lifts_an_indefinite_sparse_part():
    """S with one negative eigenvalue along u, S + c u u^T definite for c large: definite;
    for c small: not. (The hold's penalty is what makes a lattice's matrix definite.)"""
    n = 30
    rng = np.random.default_rng(5)
    u = rng.normal(size=n)
    u /= np.linalg.norm(u)
    s = np.eye(n) - 2.0 * np.outer(u, u)  # eigenvalue -1 along u, 1 elsewhere
    s[np.abs(s) < 0.02] = 0.0  # sparse-ish; eigenvalues move a little
    w_s = np.linalg.eigvalsh(s)
    assert w_s[0] < -0.5 and w_s[1] > 0.5
    for c, definite in ((10.0, True), (0.5, False)):
        m = SparseLowRank(scipy.sparse.csr_matrix(s), u[None, :], np.array([c]))
        assert bool(np.linalg.eigvalsh(m.dense())[0] > 0.0) == definite
        assert BorderedFactor(m).definite == definite


def test_sparse_low_rank_operations():
    """@ (both sides), diagonal, max_abs (an upper bound, exact where attained on S's
    pattern), scaled and plus_gram (sparse and dense rows) equal the dense matrix's."""
    m, s, *_ = _random_case(7, rank=2)
    dense = m.dense()
    x = np.random.default_rng(1).normal(size=len(s))
    np.testing.assert_allclose(m @ x, dense @ x, rtol=1e-13, atol=1e-13)
    np.testing.assert_allclose(x @ m, x @ dense, rtol=1e-13, atol=1e-13)
    np.testing.assert_allclose(m.diagonal(), np.diag(dense), rtol=1e-14)
    assert m.max_abs() >= np.max(np.abs(dense)) * (1 - 1e-14)
    assert m.max_abs() <= 2 * np.max(np.abs(dense))
    scale = np.random.default_rng(2).uniform(0.1, 2.0, len(s))
    np.testing.assert_allclose(m.scaled(scale).dense(), dense * np.outer(scale, scale),
                               rtol=1e-13, atol=1e-13)
    extra = np.zeros((3, len(s)))
    extra[0, :3] = [1.0, -2.0, 0.5]
    extra[1, 5:9] = 1.0
    extra[2] = 0.3  # a dense row: joins the low-rank rows where the matrix is wide
    for rows_in in (extra, scipy.sparse.csr_matrix(extra)):
        np.testing.assert_allclose(m.plus_gram(rows_in, 2.5).dense(),
                                   dense + 2.5 * extra.T @ extra, rtol=1e-13, atol=1e-13)


@pytest.mark.parametrize("seed", range(8))
def test_sparse_direction_equals_dense(seed):
    """_sparse_direction against _direction on the dense matrix: the same branch (definite
    or not, the lowest eigenvalue where computed, to 1e-8 relative) and the same step to
    1e-7 relative, for definite, shifted and saddle cases (n above QR_NULL_SPACE_MIN, so
    the dense side is _large_saddle_step's eigh too)."""
    n = statics_contact.QR_NULL_SPACE_MIN + 20
    shift = [10.0, -0.3, -1e-3, -0.05][seed % 4]
    m, *_ = _random_case(seed, n=n, rank=1 + seed % 2, shift=shift)
    rng = np.random.default_rng(seed + 50)
    gs = rng.normal(size=n) * (1e-4 if seed % 2 else 1.0)  # small: near-stationary (saddle)
    dense = m.dense()
    step_s, definite_s, w_s = statics_contact._sparse_direction(m, gs)[:3]
    step_d, definite_d, w_d = statics_contact._direction(dense, gs)[:3]
    assert definite_s == definite_d
    assert w_s == pytest.approx(w_d, rel=1e-8, abs=1e-14)
    np.testing.assert_allclose(step_s, step_d, rtol=0, atol=1e-7 * np.max(np.abs(step_d)))


def test_sparse_direction_branches_are_covered():
    """The cases above take every branch of the dense direction: plain Cholesky, a shifted
    step, and the saddle's eigenpair (a test that cannot fail quietly by covering one)."""
    seen = set()
    n = statics_contact.QR_NULL_SPACE_MIN + 20
    for seed in range(8):
        shift = [10.0, -0.3, -1e-3, -0.05][seed % 4]
        m, *_ = _random_case(seed, n=n, rank=1 + seed % 2, shift=shift)
        gs = np.random.default_rng(seed + 50).normal(size=n) * (1e-4 if seed % 2 else 1.0)
        _, definite, w0 = statics_contact._sparse_direction(m, gs)[:3]
        seen.add("plain" if definite else ("saddle" if w0 != 0.0 else "shifted"))
    assert seen == {"plain", "shifted", "saddle"}


#: the 2 x 2 lattice's field (T): tests/test_lattice_contact.py's pushed lattice
LATTICE_FIELD_T = np.array([0.0, 0.03, 0.0])


@pytest.fixture(scope="module")
def lattice_2x2():
    """A 2 x 2 packed lattice (under SPARSE_MIN_COLUMNS coordinates, so the dense path)
    solved at +30 mT from rest at the balanced preset: (built model, its solver)."""
    from magbots.physics import build
    from magbots.scene import load_scene
    from magbots.statics_planar import PlanarStaticSolver

    scene = load_scene("metamaterial-packed")
    lattice = dataclasses.replace(scene.structure.lattice, rows=2, cols=2)
    scene = dataclasses.replace(scene, structure=dataclasses.replace(scene.structure, lattice=lattice))
    built = build(scene, "balanced")
    solver = PlanarStaticSolver(built, "newton")
    assert solver.solve(LATTICE_FIELD_T).converged
    return built, solver


def test_small_lattice_sparse_directions_equal_dense(monkeypatch, lattice_2x2):
    """A 2 x 2 packed lattice (under SPARSE_MIN_COLUMNS coordinates) solved at +30 mT
    (balanced preset, from rest, as tests/test_lattice_contact.py's pushed lattice)
    with the sparse path forced (threshold 100, and QR_NULL_SPACE_MIN so that the dense side
    takes the same lowest-eigenpair saddle step): every Newton direction equals the dense
    direction of the same matrix (definiteness; the step to 1e-6 relative where it is a
    linear solve, to 1e-4 where the lowest eigenvector is added, the eigenvalue to 1e-6
    relative or eigh's absolute accuracy), and the solve
    converges to a stable equilibrium with the area ratio of the dense path to 1e-6 (the
    two take different contact passes: the sparse path's are damped, _model_passes)."""
    from magbots import measure_2d
    from magbots.statics_planar import PlanarStaticSolver

    built, dense_solver = lattice_2x2
    dense_area = measure_2d.area_ratio(built, dense_solver.data)

    monkeypatch.setattr(statics_contact, "SPARSE_MIN_COLUMNS", 100)
    monkeypatch.setattr(statics_algebra, "SPARSE_MIN_COLUMNS", 100)
    monkeypatch.setattr(statics_contact, "QR_NULL_SPACE_MIN", 100)
    sparse_direction = statics_contact._sparse_direction
    compared = []

    def checked(hs, gs, progress=None):
        found = sparse_direction(hs, gs, progress)
        step, definite, w0 = found[:3]
        step_d, definite_d, w0_d = statics_contact._direction(hs.dense(), gs)[:3]
        difference = float(np.max(np.abs(step - step_d)) / max(np.max(np.abs(step_d)), 1e-300))
        # a linear solve's forward error is bounded by ~cond x eps (both sides backward
        # stable): the allowance where 1e-6 is not met (cond up to 2.7e11 measured)
        allowed = 1e-6 if difference < 1e-6 else LINEAR_SOLVE_ERROR_FACTOR * float(
            np.linalg.cond(hs.dense())) * np.finfo(float).eps
        compared.append((definite, definite_d, w0, w0_d, difference, hs.max_abs(), allowed))
        return found

    monkeypatch.setattr(statics_contact, "_sparse_direction", checked)
    solver = PlanarStaticSolver(built, "newton")
    result = solver.solve(LATTICE_FIELD_T)
    solves = [c for c in compared if c[3] == 0.0]  # plain or shifted: linear solves
    saddles = [c for c in compared if c[3] != 0.0]  # the lowest eigenpair added
    assert len(solves) > 10 and len(saddles) >= 5  # measured 110 and 7
    assert all(c[0] == c[1] for c in compared)
    # 1e-6 (measured 2.8e-7) or, on the ill-conditioned matrices near contact kinks, a
    # tenth of the rounding bound (1.5e-6 at cond 2.7e11 with multithreaded BLAS, where
    # the bound is 6e-5; 4e-7 single-threaded)
    assert all(c[4] <= c[6] for c in solves), max((c[4], c[6]) for c in solves)
    assert max(c[4] for c in saddles) < 1e-4  # measured 1.4e-5
    # the lowest eigenvalue: to 1e-6 relative, or within the dense eigh's absolute accuracy
    # (1e-12 x max |H|; one measured case, -8.69e-9 sparse / -8.60e-9 dense with max |H|
    # 7.4e4, is the sparse one's by the inertia of hs - sigma I between the two)
    assert all(abs(c[2] - c[3]) <= 1e-6 * abs(c[3]) + 1e-12 * c[5] for c in saddles)
    assert result.converged and solver.energy_newton.last.stable
    assert measure_2d.area_ratio(built, solver.data) == pytest.approx(dense_area, rel=1e-6)


@pytest.mark.parametrize("rank", [0, 1, 3])
def test_bordered_matrix_layout(rank):
    """SparseLowRank.bordered (built from S's arrays directly) equals the block matrix
    [[S, U^T], [U, -diag(1/c)]], with its diagonal positions right, also where S leaves a
    diagonal entry unstored (then stored as an explicit zero) and U's rows have zeros."""
    m, s, rows, weights = _random_case(11, n=50, rank=rank)
    s[4, 4] = 0.0
    rows[:, ::3] = 0.0
    m = SparseLowRank(scipy.sparse.csr_matrix(s), rows, weights)
    assert m.sparse[4, 4] == 0.0 and 4 not in m.sparse[4].indices
    k, diagonal = m.bordered()
    u = scipy.sparse.csr_matrix(rows)
    blocks = [[m.sparse, u.T], [u, scipy.sparse.diags(-1.0 / weights)]] if rank else [[m.sparse]]
    np.testing.assert_array_equal(k.toarray(), scipy.sparse.bmat(blocks).toarray())
    np.testing.assert_array_equal(k.indices[diagonal], np.arange(50))
    column = np.repeat(np.arange(k.shape[1]), np.diff(k.indptr))
    np.testing.assert_array_equal(column[diagonal], np.arange(50))


def test_penalized_stability_test_agrees_with_the_dense_one(lattice_2x2):
    """statics_contact._penalized_definite, reduced_stability's sparse sufficient test for a
    lattice (the Lagrangian Hessian plus the final penalty's rho R^T R, less the dense
    test's margin, positive definite), on a 2 x 2 packed lattice solved at +30 mT: at the
    equilibrium both say stable (dense: lowest reduced eigenvalue 2.7e-2 relative); with
    the contact forces or the closures' multipliers scaled tenfold (lowest reduced
    eigenvalue -0.48 / -0.029 relative) both say unstable. It can only be stricter than the
    dense test (where it fails the dense test decides), never laxer."""
    built, solver = lattice_2x2
    newton = solver.energy_newton
    sol, problem = newton.last, newton.problem
    settings = newton.settings(problem.field_T, built.preset.static_tolerance, solver._released, sol.q)
    assert np.count_nonzero(sol.lam > 0.0) > 5
    cases = [(sol.lam, sol.mu, True), (10.0 * sol.lam, sol.mu, False), (sol.lam, 10.0 * sol.mu, False)]
    for lam, mu, stable in cases:
        dense, eig, _ = statics_contact.reduced_stability(problem, sol.q, lam, mu, settings)
        assert dense == stable and abs(eig) > 1e-2, eig
        assert statics_contact._penalized_definite(problem, sol.q, lam, mu, settings) == stable


@pytest.mark.parametrize("rank", [0, 1])
@pytest.mark.parametrize("seed", range(4))
def test_woodbury_pass_solve_equals_the_dense_solve(seed, rank):
    """statics_contact._woodbury_solve, a lattice contact pass that joins few rows solved by
    the plain step's factor: (H + diag(shift) + rho R^T R) x = b to 1e-10 relative against
    numpy, for a definite H + diag(shift) (H itself indefinite for half the seeds) and rho
    from 1 to 1e6 (the penalty's range, scaled)."""
    m, s, rows, weights = _random_case(seed, rank=rank, shift=[-1.0, 2.0][seed % 2])
    dense = s + rows.T @ (rows * weights[:, None])
    shift = np.full(len(s), 1.5 - np.linalg.eigvalsh(dense)[0]) if seed % 2 == 0 else np.zeros(len(s))
    plain = BorderedFactor(m, shift)
    assert plain.definite
    rng = np.random.default_rng(seed + 7)
    joined = scipy.sparse.random(6, len(s), density=0.2, random_state=rng, format="csr")
    b = rng.normal(size=len(s))
    for rho in (1.0, 1e3, 1e6):
        x = statics_contact._woodbury_solve(plain, m, shift, joined, rho, b)
        full = dense + np.diag(shift) + rho * (joined.T @ joined).toarray()
        expected = np.linalg.solve(full, b)
        np.testing.assert_allclose(x, expected, rtol=0, atol=1e-10 * np.max(np.abs(expected)))


def test_sparse_sums_equal_the_dense_problem_parts(lattice_2x2):
    """On a 2 x 2 packed lattice at its +30 mT equilibrium (contacts carrying force, the
    closures' multipliers nonzero): the parts the sparse path sums (statics_algebra.SparseSum,
    the hinge trees' Hessians summed as moments and expanded once) equal the dense problem's
    to 1e-12 of their largest entry, one by one and added into one sum (energy Hessian,
    contact curvature, closure curvature), and the sparse cell-contact Jacobian equals the
    dense one exactly."""
    from magbots.statics_algebra import SparseSum

    _, solver = lattice_2x2
    newton = solver.energy_newton
    sol, problem = newton.last, newton.problem
    q, lam, mu = sol.q, sol.lam, sol.mu
    assert np.count_nonzero(lam) > 5 and np.any(mu != 0.0)
    _, _, energy = problem.energy_derivatives(q)
    contact = problem.inequality_curvature(q, lam)
    closure = problem.equality_curvature(q, mu)
    parts = []
    for add in (lambda out: problem.energy_derivatives(q, out=out)[2],
                lambda out: problem.inequality_curvature(q, lam, out),
                lambda out: problem.equality_curvature(q, mu, out)):
        parts.append(add(SparseSum(problem.n)).csr().toarray())
    total = SparseSum(problem.n)
    problem.energy_derivatives(q, out=total)
    problem.inequality_curvature(q, -lam, total)
    problem.equality_curvature(q, mu, total)
    for got, expected in zip([*parts, total.csr().toarray()],
                             [energy, contact, closure, energy - contact + closure], strict=True):
        assert np.max(np.abs(expected)) > 0.0
        np.testing.assert_allclose(got, expected, rtol=0, atol=1e-12 * np.max(np.abs(expected)))
    rows = np.arange(len(lam))
    dense = problem.inequality_jacobian(q, rows)
    np.testing.assert_array_equal(problem.inequality_jacobian(q, rows, sparse=True).toarray(), dense)


def _solved_2x2(built, monkeypatch, energy_solves, sparse: bool = False, **constants):
    """A new newton solver of the 2 x 2 lattice solved at LATTICE_FIELD_T from rest, with
    statics_planar's ``constants`` set (``sparse``: on the lattices' sparse path, its
    threshold lowered to 100 coordinates, with the inexact inner solves it takes); (solver,
    the energy solves' turn arguments)."""
    from magbots import statics_planar

    if sparse:
        monkeypatch.setattr(statics_contact, "SPARSE_MIN_COLUMNS", 100)
        monkeypatch.setattr(statics_algebra, "SPARSE_MIN_COLUMNS", 100)
    for name, value in constants.items():
        monkeypatch.setattr(statics_planar, name, value)
    solver = statics_planar.PlanarStaticSolver(built, "newton")
    calls = energy_solves(solver)
    result = solver.solve(LATTICE_FIELD_T)
    assert result.converged and result.method == "newton", result.warnings
    return solver, [c.turn for c in calls]


def test_inexact_inner_solves_reach_the_exact_solution(monkeypatch, energy_solves, lattice_2x2):
    """The lattices' inexact augmented Lagrangian (statics_planar.INEXACT_INNER_FACTOR; the
    2 x 2 given it by lowering the sparse path's threshold): the inner solves loose while
    the multipliers are far from converged, the last ones exact. The solution meets the
    exact force tolerance and equals the all-exact solve's (area to 1e-7, strain energy to
    1e-6), in fewer Newton iterations."""
    from magbots import measure, measure_2d

    built, _ = lattice_2x2
    exact, _ = _solved_2x2(built, monkeypatch, energy_solves, sparse=True,
                           INEXACT_INNER_FACTOR=1.0)
    loose, _ = _solved_2x2(built, monkeypatch, energy_solves, sparse=True,
                           INEXACT_INNER_FACTOR=1e4)
    a, b = exact.energy_newton.last, loose.energy_newton.last
    assert a.converged and b.converged and b.stable
    assert b.stationarity_Nm <= loose.energy_newton._force_tol
    assert b.iterations < a.iterations, (a.iterations, b.iterations)
    assert measure_2d.area_ratio(built, loose.data) == pytest.approx(
        measure_2d.area_ratio(built, exact.data), abs=1e-7)
    assert measure.energies(built, loose.data).strain_J == pytest.approx(
        measure.energies(built, exact.data).strain_J, rel=1e-6)


def test_only_the_last_field_step_turns(monkeypatch, energy_solves, lattice_2x2):
    """From rest to +30 mT in three 10 mT steps: only the last lets the lattice turn
    rigidly (statics_planar.INTERMEDIATE_TURN off); the state is the one found with every
    step turning (area to 1e-7)."""
    from magbots import measure_2d

    built, _ = lattice_2x2
    each, turns_each = _solved_2x2(built, monkeypatch, energy_solves, INTERMEDIATE_TURN=True)
    last, turns_last = _solved_2x2(built, monkeypatch, energy_solves, INTERMEDIATE_TURN=False)
    assert turns_each == [True, True, True] and turns_last == [False, False, True]
    assert measure_2d.area_ratio(built, last.data) == pytest.approx(
        measure_2d.area_ratio(built, each.data), abs=1e-7)


def test_remembered_points_leave_the_iterates_unchanged(monkeypatch, energy_solves, lattice_2x2):
    """statics_contact._Memo: the energy's derivatives, the gaps and the equalities kept for
    the last point evaluated (an inner solve starts where the multiplier update evaluated,
    a Newton step where the line search accepted). The 2 x 2 lattice on the sparse path
    solved with the memo and with one that never remembers: the same iterates to the last
    bit (the same Newton iterations, the same q), in fewer derivative evaluations."""
    built, _ = lattice_2x2
    counts, real = {}, statics_contact._energy_derivatives

    def counted(label):
        def wrapper(problem, q, sparse):
            assert sparse  # the sparse path: a SparseSum Hessian
            counts[label] = counts.get(label, 0) + 1
            return real(problem, q, sparse)

        return wrapper

    monkeypatch.setattr(statics_contact, "_energy_derivatives", counted("memo"))
    remembered, _ = _solved_2x2(built, monkeypatch, energy_solves, sparse=True)
    monkeypatch.setattr(statics_contact, "_energy_derivatives", counted("none"))
    monkeypatch.setattr(statics_contact._Memo, "get", lambda self, name, q, compute: compute())
    forgetful, _ = _solved_2x2(built, monkeypatch, energy_solves, sparse=True)
    a, b = remembered.energy_newton.last, forgetful.energy_newton.last
    assert a.iterations == b.iterations and a.outer == b.outer
    np.testing.assert_array_equal(remembered.data.qpos, forgetful.data.qpos)
    assert counts["memo"] < counts["none"], counts


def test_root_paths_are_recognized(lattice_2x2):
    """PlanarKinematics.are_root_paths, which lets the magnets' Gram go into the hinge
    trees' Hessian (ChainProblem.energy_derivatives with a SparseSum): the bodies' angle
    rows are root paths; a row over two rings' hinges, a path with a hinge missing, and
    a row with a slide are not (those take the Gram itself)."""
    _, solver = lattice_2x2
    problem = solver.energy_newton.problem
    kin = problem.kinematics
    assert problem._moment_paths
    rows = problem.moment_angle_rows
    assert kin.are_root_paths(rows) and kin.are_root_paths(np.zeros((2, kin.nv)))
    deep = int(np.argmax(np.count_nonzero(rows, axis=1)))
    gapped = rows[deep].copy()
    gapped[np.flatnonzero(gapped)[1]] = 0.0
    slid = rows[deep].copy()
    slid[np.setdiff1d(np.arange(kin.nv), kin.hinge_dofs)[0]] = 1.0
    two_rings = rows[0] + rows[-1]
    assert not np.any(rows[0] * rows[-1])  # the first and last magnets ride on different rings
    for bad in (gapped, slid, two_rings):
        assert not kin.are_root_paths(bad[None])
