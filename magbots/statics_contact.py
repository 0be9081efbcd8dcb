"""Stable equilibria of a conservative structure with unilateral contact: minimize the total
potential energy E(q) subject to g(q) >= 0 (contact gaps) and c(q) = 0 (e.g. loop closure),
with some coordinates held fixed (docs/statics.md).

Method: the augmented Lagrangian (method of multipliers, as in finite-element contact:
Simo and Laursen 1992), with a Newton inner solve on exact Hessians:

    L(q; lam, mu) = E + sum_i (max(0, lam_i - rho g_i)^2 - lam_i^2) / (2 rho)
                      + mu . c + rho/2 |c|^2
    inner:  minimize L over the free coordinates (Newton; where the Hessian is not positive
            definite, its eigenvalues are replaced by their absolute values and a direction
            of negative curvature is followed out of a saddle; Armijo backtracking on L);
    outer:  lam <- max(0, lam - rho g),  mu <- mu + rho c,   until the KKT conditions hold:
            stationarity |dE/dq - J^T lam + A^T mu| <= tol x load scale (N m), no gap below
            -gap_tol, no active contact (lam > 0) with a gap above gap_tol, |c| <= gap_tol.
Multipliers are contact forces (N for a gap in m) and nonnegative by construction.

Stability: a KKT point is accepted only if the Hessian of the Lagrangian,
d2E - sum lam_i d2g_i + sum mu_j d2c_j, is positive definite on the null space of the
strongly active constraints (lam_i > 0), the equalities and the fixed coordinates (the
second-order sufficient condition for a strict local minimum). Otherwise the solve follows
the most negative curvature direction out and goes on (at most MAX_ESCAPES times); a saddle
or maximum is never returned as converged.

The problem is any object with the StaticProblem interface below (magbots.statics_problem.
ChainProblem implements it for planar chains on a floor).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import NamedTuple, Protocol

import numpy as np
import scipy.linalg
import scipy.sparse
import scipy.sparse.linalg

from magbots.statics_algebra import (
    SPARSE_MIN_COLUMNS,
    BorderedFactor,
    SparseLowRank,
    SparseSum,
    add_gram,
    dense_rows,
)

#: what Settings.watch says of a trial point
WATCH_OK, WATCH_INFEASIBLE, WATCH_RECHOOSE = 0, 1, 2
#: Newton iterations per inner solve, outer multiplier updates, saddle escapes.
MAX_INNER = 60
MAX_OUTER = 25
MAX_ESCAPES = 3
#: consecutive exact inner solves at the final penalty, each moving q, before a violation
#: that falls too slowly to reach the gap tolerance within MAX_OUTER updates ends the solve
#: (_creeps)
CREEP_UPDATES = 3
#: ... and only where the violation is above this many gap tolerances
CREEP_MIN_FACTOR = 10.0
#: Largest step of any coordinate per Newton iteration, in units of its scale (rad for a
#: hinge; the length scale for a slide).
MAX_STEP = 0.5
#: Relative eigenvalue floor: Hessian eigenvalues below EIG_FLOOR x the largest are treated
#: as zero (modified Newton), and the reduced Hessian must exceed it to be called definite.
EIG_FLOOR = 1e-10
#: Armijo sufficient-decrease constant and the number of halvings tried.
ARMIJO = 1e-4
MAX_HALVINGS = 40
#: The penalty starts PENALTY_START times below its final value (from cold: a soft floor
#: whose kinks barely cut Newton's steps) and grows PENALTY_GROWTH-fold per update.
PENALTY_START = 1e4
#: Diagonal shifts tried on an indefinite Newton matrix (_direction), and the scaled step
#: below which an indefinite point counts as near-stationary (the saddle treatment).
SHIFTS = (1e-4, 1e-3, 1e-2, 1e-1, 1.0, 10.0, 100.0)
SADDLE_STEP = 0.05
#: Passes of the contact-aware Newton step (_contact_aware_direction); a lattice's pass
#: that joins at most WOODBURY_MAX_ROWS contacts solves by the plain step's factor and the
#: Woodbury identity instead of a new factorization (~10 ms on the packed lattice, a
#: solve ~0.1 ms: 64 to 200 rows measured alike, 7-11 % off a cold +40 mT solve)
MAX_MODEL_PASSES = 8
WOODBURY_MAX_ROWS = 100
PENALTY_GROWTH = 10.0
PENALTY_RATE = 0.1
#: coordinates above which the dense eigen- and singular-value decompositions give way to
#: cheaper ones (null_space: pivoted QR; a saddle step: the lowest eigenpair only); the 1D
#: chains (at most ~130 coordinates) stay below it
QR_NULL_SPACE_MIN = 300
#: Lanczos basis size and restarts of the lowest eigenpair of a lattice's Newton matrix
#: (_lowest_eigenpair; ARPACK's defaults are 2k + 1 = 3 vectors and n x 10 restarts)
LANCZOS_VECTORS = 20
LANCZOS_RESTARTS = 300
#: Lanczos' relative residual tolerance
LANCZOS_TOL = 1e-8


class StaticProblem(Protocol):
    """What the solver needs (units: q in rad or m, E in J, g and c in m)."""

    n: int

    def energy(self, q: np.ndarray) -> float: ...

    def energy_derivatives(self, q: np.ndarray, out: SparseSum | None = None
                           ) -> tuple[float, np.ndarray, np.ndarray | SparseSum]: ...

    def inequalities(self, q: np.ndarray) -> np.ndarray: ...

    def inequality_jacobian(self, q: np.ndarray, rows: np.ndarray, sparse: bool = False): ...

    def inequality_directional(self, q: np.ndarray, dq: np.ndarray) -> np.ndarray: ...

    def inequality_curvature(self, q: np.ndarray, lam: np.ndarray,
                             out: SparseSum | None = None) -> np.ndarray | SparseSum: ...

    def equalities(self, q: np.ndarray) -> np.ndarray: ...

    def equality_jacobian(self, q: np.ndarray) -> np.ndarray: ...

    def equality_curvature(self, q: np.ndarray, mu: np.ndarray,
                           out: SparseSum | None = None) -> np.ndarray | SparseSum: ...


@dataclass
class Settings:
    """Tolerances and scales of one solve.

    Attributes:
        force_tol_Nm: stationarity tolerance on each generalized force (N m; a slide's force
            is multiplied by its coordinate scale).
        gap_tol_m: largest penetration, and largest gap of a contact carrying force.
        penalty_N_per_m: rho, the augmented Lagrangian's penalty.
        scale: (n,) coordinate scales (1 for angles, a length in m for slides).
        free: (n,) bool, the coordinates solved for (the others stay at q0).
        max_iterations: the budget of Newton iterations, all inner solves together.
        watch: None, or a check of each Newton trial point q: WATCH_OK, WATCH_INFEASIBLE (the
            line search shortens the step: e.g. it would push two cells through each other
            where the inequalities chosen for this solve do not see them) or WATCH_RECHOOSE
            (take the step, then stop: the solution says ``rechoose`` so that the caller
            chooses its inequalities again there and solves on).
        penalty_start: the soft start's ratio (0: PENALTY_START).
        blocking_cut_min: the shortest fraction of a Newton step that the blocking
            contact (_contact_aware_direction) cuts it to; where the first kink lies
            closer, the step is not cut and the line search takes the kink (0: always cut).
        inexact_factor: the inner solves stop at this multiple of force_tol_Nm while the
            multipliers are still far from converged (the violation above gap_tol_m /
            PENALTY_RATE: the next update moves the forces more than that); the last ones
            are exact (1: every inner solve exact).
    """

    force_tol_Nm: float
    gap_tol_m: float
    penalty_N_per_m: float
    scale: np.ndarray
    free: np.ndarray
    max_iterations: int = MAX_INNER * MAX_OUTER
    watch: Callable[[np.ndarray], int] | None = None
    penalty_start: float = 0.0  # rho starts at penalty / this (0: PENALTY_START)
    blocking_cut_min: float = 0.0
    inexact_factor: float = 1.0


@dataclass
class Solution:
    """The outcome. ``converged`` means a KKT point that passed the stability test."""

    q: np.ndarray
    lam: np.ndarray  # inequality multipliers (N), >= 0
    mu: np.ndarray  # equality multipliers
    converged: bool
    stable: bool
    iterations: int  # Newton iterations, all inner solves together
    outer: int
    stationarity_Nm: float
    penetration_m: float
    #: of the scaled reduced Hessian, relative to its largest diagonal entry (< 0: unstable;
    #: EIG_FLOOR where a lattice's sparse test proved it at least that, _penalized_definite)
    min_reduced_eigenvalue: float
    escapes: int
    reason: str
    rechoose: bool = False  # stopped where settings.watch asked for new inequalities
    #: Newton steps taken where the Hessian was not positive definite (the start was not
    #: in a minimum's basin: e.g. past a limit point, where a sweep's branch ended)
    indefinite_steps: int = 0


@dataclass
class _Progress:
    """What one solve carries from Newton step to Newton step."""

    #: steps taken on a Newton matrix that was not positive definite
    indefinite: int = 0
    #: the lowest eigenvalue _lowest_eigenpair last found (where its next shift is tried
    #: first; None: none yet in this solve)
    lowest: float | None = None
    #: the q-only parts of the last points evaluated (the problem is fixed within a solve)
    memo: _Memo | None = None


class _Memo:
    """The parts of _Eval that depend on q alone (the energy and its derivatives, the gaps,
    the equalities and their Jacobian), kept for the last q each was asked at: an inner
    solve starts where the multiplier update evaluated the last one's end, and a Newton
    iteration where the line search evaluated its accepted trial (on the packed lattice
    about a sixth of an iteration's work). Each part is the same call's result as before,
    so the iterates are unchanged; a SparseSum Hessian is handed out as a copy (the
    curvature terms add into it)."""

    def __init__(self) -> None:
        self._parts: dict[str, tuple[bytes, object]] = {}

    def get(self, name: str, q: np.ndarray, compute: Callable[[], object]):
        key = q.tobytes()
        hit = self._parts.get(name)
        if hit is None or hit[0] != key:
            hit = (key, compute())
            self._parts[name] = hit
        return hit[1]


def solve(problem: StaticProblem, q0: np.ndarray, settings: Settings,
          lam0: np.ndarray | None = None, mu0: np.ndarray | None = None) -> Solution:
    """Minimize ``problem``'s energy from ``q0`` (see the module docstring)."""
    progress = _Progress(memo=_Memo())
    sol = _solve(problem, q0, settings, lam0, mu0, progress)
    sol.indefinite_steps = progress.indefinite
    return sol


def _solve(problem: StaticProblem, q0: np.ndarray, settings: Settings, lam0: np.ndarray | None,
           mu0: np.ndarray | None, progress: _Progress) -> Solution:
    q = np.array(q0, dtype=float)
    free = settings.free
    m, k = len(problem.inequalities(q)), len(problem.equalities(q))
    lam = np.zeros(m) if lam0 is None or len(lam0) != m else np.maximum(lam0, 0.0)
    mu = np.zeros(k) if mu0 is None or len(mu0) != k else np.array(mu0, dtype=float)
    rho = settings.penalty_N_per_m / (settings.penalty_start or PENALTY_START)
    iterations, escapes, previous_violation = 0, 0, math.inf
    # consecutive updates after an exact inner solve at the final penalty that moved q (one
    # that took no Newton iteration leaves the gaps, and so the violation, as they were: no
    # rate to read, and a stall that more updates resolve, as on a chain at 200 mT)
    exact_final = 0
    # an inexact augmented Lagrangian: the inner solves loose until the violation says the
    # multipliers are near their values, then exact (the solution is an exact one's)
    inner_tol = settings.force_tol_Nm * max(settings.inexact_factor, 1.0)
    for outer in range(1, MAX_OUTER + 1):
        budget = min(MAX_INNER, settings.max_iterations - iterations)
        exact = rho >= settings.penalty_N_per_m and inner_tol <= settings.force_tol_Nm
        q, n_inner, ok = _minimize(problem, q, lam, mu, rho, settings, budget, progress,
                                   inner_tol)
        exact_final = exact_final + 1 if exact and n_inner > 0 else 0
        iterations += n_inner
        if ok is None:
            sol = _finish(problem, q, lam, mu, settings, iterations, outer, escapes, False,
                          "new inequalities to choose (settings.watch)")
            sol.rechoose = True
            return sol
        if not ok:
            return _finish(problem, q, lam, mu, settings, iterations, outer, escapes, False,
                           f"the inner Newton solve did not converge in {n_inner} iterations"
                           f" ({iterations} in all, budget {settings.max_iterations})")
        state = _Eval(problem, q, lam, mu, rho, free, derivatives=False, memo=progress.memo)
        g, c = state.g, state.c
        lam = np.maximum(lam - rho * g, 0.0)
        mu = mu + rho * c
        violation = max(float(np.max(-g, initial=0.0)),
                        float(np.max(np.abs(g[lam > 0.0]), initial=0.0)),
                        float(np.max(np.abs(c), initial=0.0)))
        was_loose = inner_tol > settings.force_tol_Nm
        if violation <= settings.gap_tol_m / PENALTY_RATE:
            inner_tol = settings.force_tol_Nm
        if violation <= settings.gap_tol_m and was_loose:
            continue  # the multipliers are right: solve the last inner problem exactly
        if violation <= settings.gap_tol_m:
            stable, eig, direction = reduced_stability(problem, q, lam, mu, settings)
            if stable:
                return _finish(problem, q, lam, mu, settings, iterations, outer, escapes, True, "",
                               (stable, eig))
            if escapes >= MAX_ESCAPES or direction is None:
                return _finish(problem, q, lam, mu, settings, iterations, outer, escapes, False,
                               f"an unstable equilibrium (reduced Hessian eigenvalue {eig:.2e})")
            escapes += 1
            q = _escape(problem, q, lam, mu, rho, settings, direction)
            continue
        # the multipliers converge at a rate ~ stiffness / rho: where an update did not cut
        # the violation tenfold, stiffen towards the final penalty (a soft start keeps the
        # first, far-from-contact Newton steps long)
        if violation > PENALTY_RATE * previous_violation:
            if rho >= settings.penalty_N_per_m:
                # at the final penalty: either loose inner solves that no longer move q (0-1
                # Newton iterations while the multipliers change; the packed lattice from -30
                # to -40 mT at the fast preset stalled at 7e-8 m for 17 updates and failed),
                # so solve exactly from here; or, solved exactly, the multipliers' linear
                # rate (~ stiffness / rho, slow where contacts press against stiff stops):
                # where it cannot reach the gap tolerance in the updates left, end now and
                # let the caller take finer field steps (balanced, -20 to -30 mT: 90 -> 58
                # Newton iterations before it does)
                if inner_tol > settings.force_tol_Nm:
                    inner_tol = settings.force_tol_Nm
                elif exact_final >= CREEP_UPDATES and \
                        _creeps(violation, previous_violation, settings.gap_tol_m, MAX_OUTER - outer):
                    return _finish(problem, q, lam, mu, settings, iterations, outer, escapes, False,
                                   f"the contact multipliers would not converge in {MAX_OUTER} "
                                   f"updates (the violation {violation:.2e} m fell "
                                   f"{violation / previous_violation:.3f}x in the last one)")
            rho = min(rho * PENALTY_GROWTH, settings.penalty_N_per_m)
        previous_violation = violation
    return _finish(problem, q, lam, mu, settings, iterations, MAX_OUTER, escapes, False,
                   f"the contact multipliers did not converge in {MAX_OUTER} updates")


def _creeps(violation: float, previous: float, target: float, updates_left: int) -> bool:
    """Whether the violation, falling as it did in the last update (a geometric rate), would
    still be above ``target`` after ``updates_left`` more updates. Never within
    CREEP_MIN_FACTOR of the target: a stall there may still resolve (ring-inside at -40 mT,
    fast preset, under the platens: 1.02e-9 m against 1e-9, unchanged for updates, then
    converged)."""
    if violation <= CREEP_MIN_FACTOR * target:
        return False
    if not (0.0 < violation < previous) or not math.isfinite(previous):
        return violation >= previous
    rate = violation / previous
    return violation * rate ** updates_left > target


class _Eval:
    """L, its gradient and Hessian on the free coordinates at one q."""

    def __init__(self, problem: StaticProblem, q: np.ndarray, lam: np.ndarray, mu: np.ndarray,
                 rho: float, free: np.ndarray, derivatives: bool = True,
                 memo: _Memo | None = None):
        self._sparse = sparse = on_sparse_path(free)
        memo = _Memo() if memo is None else memo
        if derivatives:
            e, grad, hess = memo.get("derivatives", q,
                                     lambda: _energy_derivatives(problem, q, sparse))
            if isinstance(hess, SparseSum):
                hess = hess.copy()
        else:
            e = memo.get("energy", q, lambda: problem.energy(q))
        g = memo.get("inequalities", q, lambda: problem.inequalities(q))
        c = memo.get("equalities", q, lambda: problem.equalities(q))
        self.g, self.c = g, c
        lam_hat = np.maximum(lam - rho * g, 0.0)
        mu_hat = mu + rho * c
        self.value = (e + float(np.sum(lam_hat**2 - lam**2)) / (2.0 * rho)
                      + float(mu @ c) + 0.5 * rho * float(c @ c))
        if not derivatives:
            return
        # touching counts as active (the floor's side of the kink): its rows enter Newton's
        # matrix, so a chain resting on the floor has the floor's stiffness from the start
        self.active = lam - rho * g >= 0.0
        active = np.flatnonzero(self.active)
        jac = _inequality_jacobian(problem, q, active, self._sparse)
        grad = grad - jac.T @ lam_hat[active]
        a = memo.get("equality_jacobian", q, lambda: problem.equality_jacobian(q)) if len(c) else None
        if a is not None:
            grad = grad + a.T @ mu_hat
        self.grad = grad[free]
        self._parts = (problem, q, hess, jac, a, lam_hat, mu_hat, rho, free)
        self._hess = None

    @property
    def hess(self) -> np.ndarray | SparseLowRank:
        """The Hessian of L on the free coordinates, formed where it is first asked for (a
        converged point, and the multiplier update, need only the gradient and gaps)."""
        if self._hess is None:
            problem, q, hess, jac, a, lam_hat, mu_hat, rho, free = self._parts
            if self._sparse:
                self._hess = _sparse_hessian(problem, q, hess, jac, a, lam_hat, mu_hat, rho, free)
            else:
                hess = add_gram(hess - problem.inequality_curvature(q, lam_hat), jac, scale=rho)
                if a is not None:
                    hess = add_gram(hess + problem.equality_curvature(q, mu_hat), a, scale=rho)
                self._hess = hess[np.ix_(free, free)]
            self._parts = None
        return self._hess


def _sparse_hessian(problem: StaticProblem, q: np.ndarray, hess: SparseSum, jac: np.ndarray,
                    a: np.ndarray | None, lam_hat: np.ndarray, mu_hat: np.ndarray, rho: float,
                    free: np.ndarray) -> SparseLowRank:
    """_Eval's Hessian of L on the free coordinates of a lattice (SPARSE_MIN_COLUMNS free
    coordinates and more) as a SparseLowRank: the energy's Hessian (``hess``, summed sparse
    by the problem), the constraints' curvature added into it by the problem, and the
    penalty Gram terms rho J^T J, rho A^T A summed sparse, except the dense rows of A (the
    rigid-turn hold's mean angle over every hinge), whose rho a a^T would fill the matrix:
    they are the low-rank part. No dense (n, n) array is formed. S is made exactly
    symmetric from its upper triangle (the dense Cholesky reads that triangle too)."""
    problem.inequality_curvature(q, -lam_hat, hess)  # L has -sum lam d2g
    if a is not None:
        problem.equality_curvature(q, mu_hat, hess)
    return _plus_penalty(hess.csr(free), jac, a, rho, free)


def _plus_penalty(lagrangian: scipy.sparse.csr_matrix, jac, a: np.ndarray | None, rho: float,
                  free: np.ndarray) -> SparseLowRank:
    """``lagrangian`` (sparse, on the free coordinates) + rho (J^T J + A^T A) as a
    SparseLowRank: the Gram terms summed sparse but A's dense rows' (the rigid-turn hold's
    mean angle over every hinge, whose rho a a^T would fill the matrix), which are the
    low-rank part. S is made exactly symmetric from its upper triangle (the dense Cholesky
    reads that triangle too)."""
    rows, low = [scipy.sparse.csr_matrix(jac)], np.zeros((0, int(np.count_nonzero(free))))
    if a is not None and len(a):
        full = dense_rows(a)
        rows.append(scipy.sparse.csr_matrix(a[~full]))
        low = a[full][:, free]
    gram = scipy.sparse.vstack(rows, format="csr")[:, free]
    return SparseLowRank(_upper_mirrored(lagrangian + rho * (gram.T @ gram)), low,
                         np.full(len(low), rho))


def _upper_mirrored(matrix: scipy.sparse.spmatrix) -> scipy.sparse.csr_matrix:
    """The symmetric matrix of ``matrix``'s upper triangle (triu(M) + triu(M, 1)^T), in one
    conversion: the strict upper entries are copied to their mirror positions."""
    coo = scipy.sparse.coo_matrix(matrix)
    up = coo.row <= coo.col
    r, c, v = coo.row[up], coo.col[up], coo.data[up]
    strict = r < c
    return scipy.sparse.csr_matrix(
        (np.concatenate([v, v[strict]]), (np.concatenate([r, c[strict]]), np.concatenate([c, r[strict]]))),
        shape=matrix.shape)


def on_sparse_path(free: np.ndarray) -> bool:
    """Whether a solve over the ``free`` coordinates takes the sparse algebra (a lattice:
    SPARSE_MIN_COLUMNS free coordinates and more; a chain or a ring: dense)."""
    return int(np.count_nonzero(free)) >= SPARSE_MIN_COLUMNS


def _energy_derivatives(problem: StaticProblem, q: np.ndarray, sparse: bool):
    """problem.energy_derivatives, its Hessian summed sparse (a SparseSum) where ``sparse``
    (a lattice: SPARSE_MIN_COLUMNS free coordinates and more)."""
    return problem.energy_derivatives(q, out=SparseSum(problem.n)) if sparse \
        else problem.energy_derivatives(q)


def _inequality_jacobian(problem: StaticProblem, q: np.ndarray, rows: np.ndarray, sparse: bool):
    """problem.inequality_jacobian of ``rows``, as a CSR matrix where ``sparse``."""
    return problem.inequality_jacobian(q, rows, sparse=True) if sparse \
        else problem.inequality_jacobian(q, rows)


def _minimize(problem: StaticProblem, q: np.ndarray, lam: np.ndarray, mu: np.ndarray,
              rho: float, settings: Settings, budget: int = MAX_INNER,
              progress: _Progress | None = None, tol_Nm: float | None = None
              ) -> tuple[np.ndarray, int, bool | None]:
    """Newton on L(.; lam, mu) over the free coordinates from q, at most ``budget``
    iterations, to the force tolerance ``tol_Nm`` (None: settings.force_tol_Nm); (q,
    iterations, converged; None: stopped where settings.watch asked);
    ``progress.indefinite`` counts the steps taken on a Hessian not positive definite."""
    progress = _Progress() if progress is None else progress
    tol = settings.force_tol_Nm if tol_Nm is None else tol_Nm
    free, scale = settings.free, settings.scale[settings.free]
    q = q.copy()
    for it in range(1, budget + 1):
        ev = _Eval(problem, q, lam, mu, rho, free, memo=progress.memo)
        gs = ev.grad * scale  # N m per coordinate
        if float(np.max(np.abs(gs), initial=0.0)) <= tol:
            return q, it - 1, True
        if isinstance(ev.hess, SparseLowRank):
            hs = ev.hess.scaled(scale)
        else:
            hs = ev.hess * np.outer(scale, scale)
        step, definite = _contact_aware_direction(problem, q, ev, lam, rho, settings, hs, gs,
                                                  progress)
        largest = float(np.max(np.abs(step), initial=0.0))
        if not math.isfinite(largest):
            return q, it, False
        trial = q.copy()
        watch = settings.watch
        if definite and largest < 1e-4:  # the quadratic region: take the full step
            trial[free] += step * scale
            verdict = WATCH_OK if watch is None else watch(trial)
            if verdict != WATCH_INFEASIBLE:
                q = trial
                if verdict == WATCH_RECHOOSE:
                    return q, it, None
                continue
        # Armijo on the quadratic model's decrease; along a direction of negative curvature
        # its curvature part scales with alpha^2 (not alpha: a large negative curvature
        # would otherwise ask more decrease of a short step than its slope gives)
        slope = float(gs @ step)
        bend = min(0.0, 0.5 * float(step @ hs @ step)) * (not definite)
        alpha, accepted = 1.0, False
        for _ in range(MAX_HALVINGS):
            trial[free] = q[free] + alpha * step * scale
            verdict = WATCH_OK if watch is None else watch(trial)
            if verdict == WATCH_INFEASIBLE:
                alpha *= 0.5
                continue
            value = _Eval(problem, trial, lam, mu, rho, free, derivatives=False,
                          memo=progress.memo).value
            if value <= ev.value + ARMIJO * min(alpha * slope + alpha**2 * bend, 0.0):
                accepted = True
                break
            alpha *= 0.5
        if not accepted:
            # no decrease within rounding: converged as far as L can tell, unless the force
            # is still well above tolerance
            return q, it, float(np.max(np.abs(gs))) <= 1e3 * tol
        q = trial.copy()
        if not definite:
            progress.indefinite += 1
        if verdict == WATCH_RECHOOSE:
            return q, it, None
    ev = _Eval(problem, q, lam, mu, rho, free, memo=progress.memo)
    return q, max(budget, 0), float(np.max(np.abs(ev.grad * scale), initial=0.0)) <= tol


def _contact_aware_direction(problem: StaticProblem, q: np.ndarray, ev: _Eval, lam: np.ndarray,
                             rho: float, settings: Settings, hs: np.ndarray,
                             gs: np.ndarray, progress: _Progress | None = None
                             ) -> tuple[np.ndarray, bool]:
    """Newton's step on the piecewise-quadratic model of L: the contacts that the step
    would push through the floor (linearized gap below lam / rho) join the model's active
    set and the step is solved again (a lattice's: _model_passes; a chain's or a ring's:
    _undamped_passes), so a chain lifting off or falling back lands on its contacts instead
    of the line search cutting the step by the stiffness ratio. The step is limited to
    MAX_STEP (scaled)."""
    progress = _Progress() if progress is None else progress
    free, scale = settings.free, settings.scale[settings.free]
    candidates = np.flatnonzero(~ev.active)
    plain = _direction(hs, gs, progress)
    base, definite = plain.step, plain.definite
    step, joined = base, np.zeros(0, dtype=int)
    passes = len(candidates) > 0 and bool(np.all(np.isfinite(base)))
    if passes and not isinstance(hs, SparseLowRank):
        step, joined = _undamped_passes(problem, q, ev, lam, rho, settings, hs, gs, progress,
                                        candidates, base)
    elif passes and plain.shift is not None:  # a lattice whose plain step has a definite matrix
        step, joined = _model_passes(problem, q, ev, lam, rho, settings, hs, gs, plain.shift,
                                     candidates, base, plain.factor)
    if not (np.all(np.isfinite(step)) and float(gs @ step) < 0.0):
        step, joined = base, np.zeros(0, dtype=int)
    largest = float(np.max(np.abs(step), initial=0.0))
    if math.isfinite(largest) and largest > MAX_STEP:
        step = step * (MAX_STEP / largest)
    # the blocking contact: a step that would carry a contact left out of the model through
    # its kink (gap lam / rho) stops just past it, as in an active-set method; the next
    # Newton matrix then holds that contact's stiffness (a chain above the floor, whose
    # vertical translation no energy term resists, lands on its first contact)
    others = np.setdiff1d(candidates, joined, assume_unique=True)
    if len(others) and np.all(np.isfinite(step)):
        full = np.zeros(problem.n)
        full[free] = step * scale
        rate = problem.inequality_directional(q, full)[others]
        room = ev.g[others] - lam[others] / rho  # > 0 for a contact out of the model
        closing = rate < 0.0
        if np.any(closing):
            alpha = float(np.min(room[closing] / -rate[closing]))
            if settings.blocking_cut_min <= alpha < 1.0:
                step = step * max(alpha * (1.0 + 1e-6), 1e-12)
    return step, definite


def _undamped_passes(problem: StaticProblem, q: np.ndarray, ev: _Eval, lam: np.ndarray,
                     rho: float, settings: Settings, hs: np.ndarray, gs: np.ndarray,
                     progress: _Progress, candidates: np.ndarray, base: np.ndarray
                     ) -> tuple[np.ndarray, np.ndarray]:
    """The contact passes of a dense Newton matrix (a chain, a ring; a lattice's before
    _model_passes: 128 Newton iterations where those take 77, tests/test_lattice_contact.py,
    measured at 0ee5cae with these passes made sparse-aware): each pass joins the
    candidates that the last step pushes in and solves the step again (_direction on the
    model's matrix), at most MAX_MODEL_PASSES; where they cycle, the plain step ``base``
    (then the line search takes the kinks). The rings' energy-interaction snap
    (tests/test_ring_cross.py) needs these: with _model_passes it took 14x as long and
    failed. Returns (step, the joined candidates)."""
    free, scale = settings.free, settings.scale[settings.free]
    step, joined, rows_all = base, np.zeros(0, dtype=int), None
    for _ in range(MAX_MODEL_PASSES):
        full = np.zeros(problem.n)
        full[free] = step * scale
        predicted = ev.g[candidates] + problem.inequality_directional(q, full)[candidates]
        now = candidates[lam[candidates] - rho * predicted > 0.0]
        if np.array_equal(now, joined):  # consistent: the model's own minimizer
            return step, joined
        joined = now
        if rows_all is None:
            rows_all = problem.inequality_jacobian(q, candidates)[:, free] * scale
        rows = rows_all[np.searchsorted(candidates, joined)]
        step = _direction(add_gram(hs.copy(), rows, scale=rho),
                          gs - rows.T @ (lam - rho * ev.g)[joined], progress).step
        if not np.all(np.isfinite(step)):
            return step, joined
    return base, joined  # the passes cycled: the plain step (the blocking contact then
    # sees the candidates out of the last pass's set)


def _model_passes(problem: StaticProblem, q: np.ndarray, ev: _Eval, lam: np.ndarray, rho: float,
                  settings: Settings, hs: SparseLowRank, gs: np.ndarray, shift: np.ndarray,
                  candidates: np.ndarray, base: np.ndarray, plain: BorderedFactor | None = None
                  ) -> tuple[np.ndarray, np.ndarray]:
    """The contact passes of a lattice's (SparseLowRank) Newton matrix: a globalized
    semismooth Newton method on the step's convex piecewise-quadratic model

        m(s) = gs . s + s . (H + diag(shift)) s / 2 + sum_c max(0, b_c - rho J_c s)^2 / (2 rho),

    b = lam - rho g over the ``candidates`` (the contacts out of the Newton matrix), H +
    diag(shift) the positive definite matrix of the plain step ``base`` (shift 0 where H is
    definite). Each pass solves the model's quadratic on the candidates active at the
    current s (a primal-dual active-set pass) and moves s towards it, halving the move
    until m does not increase, so the passes cannot cycle; they end where the active set of
    a full move repeats (the model's own minimizer) or after MAX_MODEL_PASSES. Undamped, the
    passes cycled on the packed lattice's hundreds of kinks and the plain step went to the
    line search (docs/statics.md). A pass joining at most WOODBURY_MAX_ROWS contacts solves
    by ``plain``, the factor of H + diag(shift), and the Woodbury identity (_woodbury_solve;
    the sum of a definite matrix and rho R^T R is definite). Returns (step, the candidates
    active at it)."""
    free, scale = settings.free, settings.scale[settings.free]
    b = lam[candidates] - rho * ev.g[candidates]  # <= 0: out of the Newton matrix
    full = np.zeros(problem.n)
    full[free] = base * scale
    js = problem.inequality_directional(q, full)[candidates]  # J s, m
    if not np.any(b - rho * js > 0.0):  # the plain step pushes no candidate in
        return base, np.zeros(0, dtype=int)
    rows_all = (problem.inequality_jacobian(q, candidates, sparse=True)[:, free]
                @ scipy.sparse.diags(scale)).tocsr()

    def model(x: np.ndarray, jx: np.ndarray) -> float:
        return float(gs @ x + 0.5 * x @ (hs @ x + shift * x)
                     + np.sum(np.maximum(b - rho * jx, 0.0) ** 2) / (2.0 * rho))

    step, value, joined, exact = base, model(base, js), None, False
    for _ in range(MAX_MODEL_PASSES):
        active = b - rho * js > 0.0
        if exact and np.array_equal(active, joined):
            break
        joined, rows = active, rows_all[active]
        rhs = rows.T @ b[active] - gs
        target = (_woodbury_solve(plain, hs, shift, rows, rho, rhs)
                  if plain is not None and rows.shape[0] <= WOODBURY_MAX_ROWS else None)
        if target is None:
            factor = BorderedFactor(hs.plus_gram(rows, rho), shift)
            if not factor.definite:
                break
            target = factor.solve(rhs)
        move, jmove = target - step, rows_all @ target - js
        t = 1.0
        for _ in range(MAX_HALVINGS):
            trial = model(step + t * move, js + t * jmove)
            if trial <= value:
                break
            t *= 0.5
        else:
            break
        step, js, value, exact = step + t * move, js + t * jmove, trial, t == 1.0
    return step, candidates[b - rho * js > 0.0]


def _woodbury_solve(plain: BorderedFactor, hs: SparseLowRank, shift: np.ndarray,
                    rows: scipy.sparse.csr_matrix, rho: float, rhs: np.ndarray
                    ) -> np.ndarray | None:
    """(H + diag(shift) + rho R^T R) x = rhs by the factor ``plain`` of H + diag(shift)
    and the Woodbury identity, x = y - Y (I / rho + R Y)^-1 R y with y = plain^-1 rhs,
    Y = plain^-1 R^T (k solves for k rows of R), with one step of iterative refinement
    on the whole matrix; None where it is not finite (the caller factorizes)."""
    y_rows = plain.solve(rows.toarray().T, refine=False)
    capacitance = np.eye(rows.shape[0]) / rho + rows @ y_rows

    def apply(v: np.ndarray) -> np.ndarray:
        y = plain.solve(v, refine=False)
        return y - y_rows @ np.linalg.solve(capacitance, rows @ y)

    try:
        x = apply(rhs)
        x = x + apply(rhs - (hs @ x + shift * x + rho * (rows.T @ (rows @ x))))
    except np.linalg.LinAlgError:
        return None
    return x if np.all(np.isfinite(x)) else None


class Direction(NamedTuple):
    """_direction's result."""

    step: np.ndarray
    definite: bool
    #: the smallest eigenvalue where it was computed, else 0
    lowest: float
    #: the diagonal shift of the matrix the step was solved with (zeros: none; None: not a
    #: shifted Newton step, the absolute-eigenvalue one)
    shift: np.ndarray | None = None
    #: that matrix's sparse factor (a lattice's; None: a dense one), which _model_passes
    #: reuses for the passes that join few contacts
    factor: BorderedFactor | None = None


def _direction(hs: np.ndarray, gs: np.ndarray, progress: _Progress | None = None) -> Direction:
    """A descent direction for the scaled Hessian and gradient: Newton's when the Hessian is
    positive definite (Cholesky). Otherwise, away from a stationary point, Newton's on the
    Hessian shifted by delta x its diagonal's magnitudes, delta raised tenfold until the
    Cholesky factorization succeeds (cheap, and each coordinate is shifted in its own
    units); near a stationary point (|step| under SADDLE_STEP), the absolute-eigenvalue
    Newton step plus the most negative curvature direction, which leaves a saddle.
    Returns a Direction (the step, definite, the smallest eigenvalue where it was computed,
    the shift of the matrix solved). A SparseLowRank matrix (a lattice) takes the same
    branches by sparse factorizations (_sparse_direction)."""
    if isinstance(hs, SparseLowRank):
        return _sparse_direction(hs, gs, progress)
    try:
        factor = scipy.linalg.cho_factor(hs, check_finite=False)
        return Direction(scipy.linalg.cho_solve(factor, -gs, check_finite=False), True, 0.0,
                         np.zeros(len(gs)))
    except np.linalg.LinAlgError:
        pass
    diagonal = np.maximum(np.abs(np.diag(hs)), EIG_FLOOR * float(np.max(np.abs(hs))) + 1e-300)
    for delta in SHIFTS:
        try:
            factor = scipy.linalg.cho_factor(hs + np.diag(delta * diagonal), check_finite=False)
        except np.linalg.LinAlgError:
            continue
        step = scipy.linalg.cho_solve(factor, -gs, check_finite=False)
        if float(np.max(np.abs(step), initial=0.0)) >= SADDLE_STEP:
            return Direction(step, False, 0.0, delta * diagonal)
        if len(gs) > QR_NULL_SPACE_MIN:
            return _large_saddle_step(hs, gs, step, progress=progress, shift=delta * diagonal)
        break
    w, v = scipy.linalg.eigh(hs, check_finite=False)
    top = float(np.max(np.abs(w), initial=0.0))
    floor = max(EIG_FLOOR * top, 1e-300)
    coefficients = (v.T @ gs) / np.maximum(np.abs(w), floor)
    step = -v @ coefficients
    if w[0] < -floor:
        direction = v[:, 0]
        if float(direction @ gs) > 0.0:
            direction = -direction
        size = float(np.max(np.abs(step), initial=0.0))
        if size < SADDLE_STEP:  # near a saddle the gradient step is small: leave along the curvature
            step = step + SADDLE_STEP * direction / float(np.max(np.abs(direction)))
    return Direction(step, False, float(w[0]))


def _large_saddle_step(hs, gs: np.ndarray, step: np.ndarray, below: float | None = None,
                       progress: _Progress | None = None, shift: np.ndarray | None = None,
                       factor: BorderedFactor | None = None) -> Direction:
    """_direction's saddle treatment for a large problem (more than QR_NULL_SPACE_MIN
    coordinates, a lattice): the shifted Newton step stands for the absolute-eigenvalue one
    and only the lowest eigenpair is computed (a full eigendecomposition of a 1000-square
    matrix cost seconds per iteration); the most negative curvature direction is added as
    in _direction. A SparseLowRank ``hs`` (with ``below``, a bound under its spectrum) gets
    the eigenpair by shift-invert Lanczos (_lowest_eigenpair), the dense eigh where that
    fails. ``shift`` and ``factor``: those of the shifted step ``step`` (the Direction's)."""
    pair = None
    if isinstance(hs, SparseLowRank):
        start = step if np.any(step) else np.ones(len(step))
        pair = _lowest_eigenpair(hs, below, start, progress) if below is not None else None
        if pair is None:
            hs = hs.dense()
    if pair is None:
        w, v = scipy.linalg.eigh(hs, check_finite=False, subset_by_index=[0, 0])
    else:
        w, v = np.array([pair[0]]), pair[1][:, None]
    top = float(np.max(np.abs(hs.diagonal() if isinstance(hs, SparseLowRank) else np.diag(hs)),
                       initial=0.0))
    floor = max(EIG_FLOOR * top, 1e-300)
    if w[0] < -floor:
        direction = v[:, 0]
        if float(direction @ gs) > 0.0:
            direction = -direction
        step = step + SADDLE_STEP * direction / float(np.max(np.abs(direction)))
    return Direction(step, False, float(w[0]), shift, factor)


def _sparse_direction(hs: SparseLowRank, gs: np.ndarray, progress: _Progress | None = None
                      ) -> Direction:
    """_direction's branches for a lattice's SparseLowRank Newton matrix: a sparse
    factorization (BorderedFactor) stands for each dense Cholesky (the plain one, then the
    shift ladder), its inertia deciding definiteness; a small shifted step goes to
    _large_saddle_step with the lower bound on the spectrum that the successful shift
    gives. Where no shift succeeds, the dense matrix takes _direction's full treatment."""
    factor = BorderedFactor(hs)
    if factor.definite:
        return Direction(factor.solve(-gs), True, 0.0, np.zeros(len(gs)), factor)
    diagonal = np.maximum(np.abs(hs.diagonal()), EIG_FLOOR * hs.max_abs() + 1e-300)
    for delta in SHIFTS:
        factor = BorderedFactor(hs, delta * diagonal)
        if not factor.definite:
            continue
        step = factor.solve(-gs)
        if float(np.max(np.abs(step), initial=0.0)) >= SADDLE_STEP:
            return Direction(step, False, 0.0, delta * diagonal, factor)
        # hs + delta diag(diagonal) > 0, so every eigenvalue of hs exceeds -delta max(diagonal)
        return _large_saddle_step(hs, gs, step, -delta * float(np.max(diagonal)), progress,
                                  delta * diagonal, factor)
    return _direction(hs.dense(), gs, progress)


def _lowest_eigenpair(hs: SparseLowRank, below: float, start: np.ndarray,
                      progress: _Progress | None = None) -> tuple[float, np.ndarray] | None:
    """The lowest eigenpair of ``hs`` by shift-invert Lanczos (ARPACK) about a shift sigma
    under its whole spectrum (so the eigenvalue nearest sigma is the lowest), solves by the
    BorderedFactor of hs - sigma I; ``below`` is such a bound (from the shift ladder) and
    ``start`` the Lanczos start vector. Lanczos converges at the rate the shifted spectrum
    separates the lowest eigenvalue, so sigma is moved up towards it: from the last lowest
    eigenvalue found in this solve (``progress.lowest``, an earlier Newton step's) or
    from ``below``, a shift is kept where the factor of hs - sigma I stays definite
    (Sylvester: no eigenvalue under sigma), at most four factorizations. The eigenvalues
    of a lattice come in clusters of nearly equal ones (identical rings): the residual tolerance LANCZOS_TOL
    accepts any vector of such a cluster, as the dense eigh's choice among them is
    rounding. None where no definite factor is found or ARPACK does not converge."""
    n = hs.shape[0]
    factor, sigma = None, below
    last = None if progress is None else progress.lowest
    if last is not None and below < last < 0.0:
        tries = [f * last for f in (1.5, 4.0, 16.0) if f * last > below] + [below]
    else:
        tries = [below / 64.0, below / 8.0, below]
    for s in tries:  # ``below``, a bound under the spectrum, last
        trial = BorderedFactor(hs, np.full(n, -s))
        if trial.definite:
            factor, sigma = trial, s
            break
    if factor is None:
        return None
    op = scipy.sparse.linalg.LinearOperator((n, n), matvec=factor.solve, dtype=float)
    a = scipy.sparse.linalg.LinearOperator((n, n), matvec=hs.__matmul__, dtype=float)
    try:
        w, v = scipy.sparse.linalg.eigsh(a, k=1, sigma=sigma, which="LM", OPinv=op, v0=start,
                                         ncv=min(n, LANCZOS_VECTORS), maxiter=LANCZOS_RESTARTS,
                                         tol=LANCZOS_TOL)
    except scipy.sparse.linalg.ArpackNoConvergence:
        return None
    if progress is not None:
        progress.lowest = float(w[0])
    return float(w[0]), v[:, 0]


def reduced_stability(problem: StaticProblem, q: np.ndarray, lam: np.ndarray, mu: np.ndarray,
                      settings: Settings) -> tuple[bool, float, np.ndarray | None]:
    """Second-order test at a KKT point: the Lagrangian's Hessian on the null space of the
    strongly active constraints (lam > 0), the equalities and the fixed coordinates.
    Returns (positive definite, its smallest eigenvalue relative to the largest, and a full
    (n,) direction of most negative curvature when not definite). A lattice (
    SPARSE_MIN_COLUMNS free coordinates) first tries _penalized_definite; where that proves
    the margin, the eigenvalue returned is the margin, EIG_FLOOR (a lower bound)."""
    free, scale = settings.free, settings.scale[settings.free]
    if on_sparse_path(free) and _penalized_definite(problem, q, lam, mu, settings):
        return True, EIG_FLOOR, None
    _, _, hess = problem.energy_derivatives(q)
    active = np.flatnonzero(lam > 0.0)
    jac = problem.inequality_jacobian(q, active)
    a = problem.equality_jacobian(q)
    hl = hess - problem.inequality_curvature(q, np.where(lam > 0.0, lam, 0.0))
    hl = hl + problem.equality_curvature(q, mu)
    hs = hl[np.ix_(free, free)] * np.outer(scale, scale)
    rows = np.vstack([jac, a])[:, free] * scale
    z = null_space(rows, len(scale))
    if z.shape[1] == 0:
        return True, math.inf, None
    reduced = z.T @ hs @ z
    reduced = 0.5 * (reduced + reduced.T)
    top = max(float(np.max(np.abs(np.diag(hs)), initial=0.0)), 1e-300)
    # positive definite with a margin: K - EIG_FLOOR top I admits a Cholesky factor
    try:
        scipy.linalg.cho_factor(reduced - EIG_FLOOR * top * np.eye(len(reduced)),
                                check_finite=False)
        definite = True
    except np.linalg.LinAlgError:
        definite = False
    w, v = scipy.linalg.eigh(reduced, check_finite=False, subset_by_index=[0, 0])
    relative = float(w[0]) / top
    if definite:
        return True, relative, None
    direction = np.zeros(problem.n)
    direction[free] = (z @ v[:, 0]) * scale
    return False, relative, direction


def _penalized_definite(problem: StaticProblem, q: np.ndarray, lam: np.ndarray, mu: np.ndarray,
                        settings: Settings) -> bool:
    """reduced_stability's sufficient test for a lattice, sparse: the scaled Lagrangian
    Hessian H plus the final penalty's rho R^T R (R: the strongly active contacts' and the
    equalities' rows), less EIG_FLOOR x its largest diagonal entry, positive definite
    (BorderedFactor's inertia). On the null space of R the sum is H itself, so this proves
    the dense test's margin there without forming the null space (a QR of ~1000 columns
    and a dense (n, n) triple product: ~0.25 s on the packed lattice, a sparse
    factorization ~10 ms). Where it does not prove it (a penalty too soft for the
    constraint directions, or an unstable point), the dense test decides."""
    free, scale = settings.free, settings.scale[settings.free]
    _, _, hess = _energy_derivatives(problem, q, sparse=True)
    problem.inequality_curvature(q, -np.where(lam > 0.0, lam, 0.0), hess)
    problem.equality_curvature(q, mu, hess)
    lagrangian = hess.csr(free)
    top = max(float(np.max(np.abs(lagrangian.diagonal() * scale**2), initial=0.0)), 1e-300)
    jac = _inequality_jacobian(problem, q, np.flatnonzero(lam > 0.0), sparse=True)
    penalized = _plus_penalty(lagrangian, jac, problem.equality_jacobian(q),
                              settings.penalty_N_per_m, free).scaled(scale)
    return BorderedFactor(penalized, np.full(len(scale), -EIG_FLOOR * top)).definite


def null_space(rows: np.ndarray, n: int) -> np.ndarray:
    """Orthonormal basis (n, k) of the null space of ``rows`` (r, n): by SVD, or for more than
    QR_NULL_SPACE_MIN coordinates by a column-pivoted QR of rows^T (rank from |R_ii| >
    1e-10 |R_00|)."""
    if rows.shape[0] == 0:
        return np.eye(n)
    if n > QR_NULL_SPACE_MIN:
        q, r, _ = scipy.linalg.qr(rows.T, pivoting=True, check_finite=False)
        d = np.abs(np.diag(r))
        rank = int(np.sum(d > 1e-10 * max(float(d[0]), 1e-300))) if len(d) else 0
        return q[:, rank:]
    _, s, vt = np.linalg.svd(rows)
    rank = int(np.sum(s > 1e-10 * max(float(s[0]), 1e-300)))
    return vt[rank:].T


def _escape(problem: StaticProblem, q: np.ndarray, lam: np.ndarray, mu: np.ndarray, rho: float,
            settings: Settings, direction: np.ndarray) -> np.ndarray:
    """Leave an unstable equilibrium along ``direction`` (either sign: the lower L)."""
    free = settings.free
    size = float(np.max(np.abs(direction[free] / settings.scale[free]), initial=0.0))
    d = direction * (0.05 / max(size, 1e-300))
    candidates = [q + d, q - d]
    values = [_Eval(problem, x, lam, mu, rho, free, derivatives=False).value for x in candidates]
    return candidates[int(np.argmin(values))]


def _finish(problem: StaticProblem, q: np.ndarray, lam: np.ndarray, mu: np.ndarray,
            settings: Settings, iterations: int, outer: int, escapes: int, converged: bool,
            reason: str, stability: tuple[bool, float] | None = None) -> Solution:
    sparse = on_sparse_path(settings.free)
    _, grad, _ = _energy_derivatives(problem, q, sparse)  # its Hessian is not needed
    g = problem.inequalities(q)
    active = np.flatnonzero(lam > 0.0)
    jac = _inequality_jacobian(problem, q, active, sparse)
    a = problem.equality_jacobian(q)
    force = (grad - jac.T @ lam[active] + a.T @ mu)[settings.free] * settings.scale[settings.free]
    stationarity = float(np.max(np.abs(force), initial=0.0))
    stable, eig = stability or reduced_stability(problem, q, lam, mu, settings)[:2]
    ok = converged and stable and stationarity <= 10.0 * settings.force_tol_Nm
    if converged and not ok and not reason:
        reason = f"KKT check failed (stationarity {stationarity:.2e} N m)"
    return Solution(q, lam, mu, ok, stable, iterations, outer, stationarity,
                    float(np.max(-g, initial=0.0)), eig, escapes, reason)
