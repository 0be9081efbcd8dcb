"""Load-stepped Newton with a backtracking line search on the total potential energy.

Convergence norm (stated in docs/fidelity.md): at every load step the free-dof residual
``||R||_2 <= rtol * ||f||_2 + atol`` with ``f`` the external load vector of that step
(magnetic + weight), ``rtol = 1e-8``, ``atol = 1e-9 N`` (a cell weighs 5e-3 N). A Newton
step moves no node by more than ``max_step_m`` (0.5 mm), so that the penalty contacts see
a penetration before it is deeper than their detection depth. A Newton direction that is not a
descent direction (an indefinite tangent past a snap, or a singular one) is replaced by a
Levenberg-shifted one; a step that fails (no convergence in ``max_iter`` iterations, an
inverted element) is halved, down to ``min_fraction`` of the full load; a load that cannot
be reached is reported as not converged, never as an answer.

Snap-throughs (limit points of the load path): where the load-stepped Newton stalls at a
step, :func:`relax` takes over at that step's load (``load_path(snap="relax")``, the default):
pseudo-transient continuation (a viscous relaxation), each pseudo-step
``(K + mu M) du = -R`` with ``M`` the lumped mass (the viscous term ``(c/dt) M`` of a
pseudo time step, ``mu = c/dt``), ``mu`` raised until ``K + mu M`` is positive definite
(checked by its LDL^T pivots), an Armijo line search on the total energy, ``mu`` lowered
after full steps (SER), down to 0, where the steps are Newton's. It stops at the
unregularized residual in the stated norm with a positive definite tangent on the free dofs
(a stable equilibrium of the original problem); the snap is reported with the potential energy
it released. Newton also converges onto unstable equilibria (a branch past a bifurcation, where
nothing stalls): with ``snap="relax"`` every load step's equilibrium is checked, and one whose
tangent has a certified direction of negative curvature (:func:`negative_curvature`, from the
same LDL^T) is nudged along it both ways and relaxed to the lower stable state. ``snap="off"``:
no relaxation (the stall is reported, an unstable end state too).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from numpy.typing import NDArray

#: Pseudo-steps allowed to the relaxation of one snap-through (each one linear solve).
RELAX_MAX_STEPS = 3000
#: Every STALL_STEPS pseudo-steps the relaxation must have halved the residual or lowered the energy.
STALL_STEPS = 200
#: What load_path does where the load-stepped Newton stalls (see the module doc).
SNAP_MODES = ("relax", "off")
#: The warning of a Newton solve stopped by its deadline (load_path's time_limit_s).
TIME_LIMIT = "time limit"
#: The nudge off an unstable equilibrium along its certified negative-curvature direction z
#: (largest node move h): it starts where the quadratic model's drop |z^T K z| h^2 / 2 is
#: ESCAPE_ROUNDOFFS round-offs of the energy (eps |E|) and doubles while the energy falls, up to
#: ESCAPE_MAX_MOVE_M (Newton's step cap). The well can be narrow: the refined FE star's
#: (ring-outside -10 mT, refined(8): the compressed film surface over a joint creases) falls
#: only within 1e-7 m and rises at 1e-6 m; ring-inside's at refined(3) (the squeezed film of an
#: inside corner folds) falls at 1e-6 m (docs/metamaterials.md "The continuum ring").
ESCAPE_ROUNDOFFS = 1e4
ESCAPE_MAX_MOVE_M = 5e-4

#: (U, tangent) -> (energy J, gradient N, Hessian or None, external load N)
EnergyFn = Callable[[NDArray, bool], tuple[float, NDArray, sp.spmatrix | None]]


@dataclass
class NewtonResult:
    U: NDArray
    converged: bool
    iterations: int
    residual_N: float
    load_N: float
    warnings: list[str] = field(default_factory=list)
    #: the energy and the tangent at U where converged (load_path's stability check uses them)
    energy_J: float = math.nan
    tangent: sp.spmatrix | None = None


def newton(
    energy: EnergyFn,
    U0: NDArray,
    free: NDArray,
    load_norm_N: float,
    rtol: float = 1e-8,
    atol: float = 1e-9,
    max_iter: int = 150,
    max_step_m: float = 5e-4,
    deadline: float | None = None,
) -> NewtonResult:
    """Minimize ``energy`` over the ``free`` dofs from ``U0`` (the others stay as they are).
    ``deadline``: a ``time.perf_counter()`` value after which it stops, not converged."""
    U = U0.copy()
    tol = rtol * load_norm_N + atol
    E, g, K = energy(U, True)
    if not np.isfinite(E):
        return NewtonResult(U, False, 0, np.inf, load_norm_N, ["inverted element at the start"])
    shift = 0.0
    for it in range(1, max_iter + 1):
        r = g[free]
        rn = float(np.linalg.norm(r))
        if rn <= tol:
            return NewtonResult(U, True, it - 1, rn, load_norm_N, energy_J=E, tangent=K)
        if deadline is not None and time.perf_counter() > deadline:
            return NewtonResult(U, False, it - 1, rn, load_norm_N, [TIME_LIMIT])
        Kf = K.tocsc()[free][:, free]
        diag_scale = float(np.mean(np.abs(Kf.diagonal())))
        du = None
        for _attempt in range(16):
            try:
                A = Kf if shift == 0.0 else Kf + shift * diag_scale * sp.identity(Kf.shape[0], format="csc")
                cand = spla.spsolve(A, -r, permc_spec="MMD_AT_PLUS_A")
                if np.all(np.isfinite(cand)) and float(cand @ r) < 0.0:
                    du = cand
                    break
            except RuntimeError:
                pass
            shift = max(1e-8, 10.0 * shift)
        if du is None:
            return NewtonResult(U, False, it, rn, load_norm_N, ["no descent direction"])
        shift = shift / 100.0 if shift > 1e-8 else 0.0
        _cap_step(du, max_step_m)
        accepted, _alpha, Ut, Et, gt, Kt = _backtrack(energy, U, free, du, E, float(du @ r), rn,
                                                     tangent_at_full_step=False)
        if not accepted:
            Ut = U.copy()
            Ut[free] += du
            Et, gt, Kt = energy(Ut, True)
            # at round-off level the energy cannot rank steps: take a full step that lowers the residual
            accepted = bool(np.isfinite(Et)) and float(np.linalg.norm(gt[free])) < 0.5 * rn
        if not accepted:
            return NewtonResult(U, False, it, rn, load_norm_N, ["line search failed"])
        if Kt is None:
            Et, gt, Kt = energy(Ut, True)
        U, E, g, K = Ut, Et, gt, Kt
    rn = float(np.linalg.norm(g[free]))
    if rn <= tol:
        return NewtonResult(U, True, max_iter, rn, load_norm_N, energy_J=E, tangent=K)
    return NewtonResult(U, False, max_iter, rn, load_norm_N, ["max iterations"])


def negative_curvature(A: sp.spmatrix, lu: spla.SuperLU | None) -> NDArray | None:
    """A direction ``z`` of negative curvature of the symmetric ``A`` (``z^T A z < 0``) from the
    LDL^T that :func:`positive_definite` made, or None. For the most negative pivot d_k,
    ``z = Pc L^-T e_k`` has ``z^T A z = d_k`` (A permuted is L D L^T; where SuperLU had to
    swap rows it is not, and z is only a candidate); the product with ``A`` itself is the
    certificate: a direction that does not curve down in ``A`` (the factor's round-off on a
    nearly singular ``A``) gives None. No eigen-solver: ARPACK's
    shift-invert near zero does not see a negative eigenvalue farther below zero than the
    smallest positive one lies above it (the refined FE stars, docs/metamaterials.md)."""
    if lu is None:
        return None
    d = lu.U.diagonal()
    k = int(np.argmin(d))
    if not d[k] < 0.0:
        return None
    e = np.zeros(d.size)
    e[k] = 1.0
    y = spla.spsolve_triangular(lu.L.T.tocsr(), e, lower=False, unit_diagonal=True)
    z = y[lu.perm_c]  # SuperLU: Pr A Pc = L U with Pc[i, perm_c[i]] = 1 and Pr = Pc^T here
    curvature = float(z @ (A @ z))
    return z if curvature < 0.0 else None


def positive_definite(A: sp.spmatrix) -> tuple[bool, spla.SuperLU | None]:
    """Whether the symmetric ``A`` is positive definite: the pivots of its LDL^T (a
    symmetric-mode LU without row pivoting; by Sylvester's law their signs are those of
    the eigenvalues) all > 0. Returns the factor too, for solves."""
    try:
        lu = spla.splu(A.tocsc(), permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
                       options={"SymmetricMode": True})
    except RuntimeError:  # an exactly zero pivot
        return False, None
    if not np.array_equal(lu.perm_r, lu.perm_c):  # not a symmetric factorization: no inertia
        return False, lu
    d = lu.U.diagonal()
    return bool(np.all(np.isfinite(d)) and np.all(d > 0.0)), lu


@dataclass
class RelaxResult:
    """A pseudo-transient relaxation: ``converged`` means the unregularized residual is
    within the norm AND the tangent on the free dofs is positive definite (``stable``)."""

    U: NDArray
    converged: bool
    steps: int
    residual_N: float
    energy_released_J: float
    largest_jump_m: float
    stable: bool
    warnings: list[str] = field(default_factory=list)


def relax(
    energy: EnergyFn,
    U0: NDArray,
    free: NDArray,
    load_norm_N: float,
    metric: NDArray | None = None,
    rtol: float = 1e-8,
    atol: float = 1e-9,
    max_steps: int = RELAX_MAX_STEPS,
    max_step_m: float = 5e-4,
    deadline: float | None = None,
    reference: NDArray | None = None,
) -> RelaxResult:
    """Pseudo-transient continuation of the equilibrium at a fixed load from ``U0`` (see the
    module doc). ``metric``: the diagonal ``M`` of the viscous term (kg per dof, the lumped
    mass; ones if None). The starting ``mu`` makes ``mu M`` as large as the tangent's median
    diagonal (a pseudo time step of the order of the stiffest element's period).
    ``reference``: the state the energy released and the largest jump are measured from
    (load_path: the last converged state; ``U0`` if None)."""
    U = U0.copy()
    tol = rtol * load_norm_N + atol
    E, g, K = energy(U, True)
    if not np.isfinite(E):
        return RelaxResult(U, False, 0, np.inf, 0.0, 0.0, False, ["inverted element at the start"])
    U_ref = U0 if reference is None else reference
    E0 = E if reference is None else energy(reference, False)[0]
    m = np.ones(len(free)) if metric is None else np.asarray(metric, dtype=float)[free]
    Kf = K.tocsc()[free][:, free]
    mu_ref = float(np.median(np.abs(Kf.diagonal())) / np.median(m))
    mu = mu_ref
    Mdiag = sp.diags(m, format="csc")
    rn = float(np.linalg.norm(g[free]))
    check_r, check_E = rn, E
    for step in range(1, max_steps + 1):
        r = g[free]
        rn = float(np.linalg.norm(r))
        if step % STALL_STEPS == 0:
            if rn > 0.5 * check_r and check_E - E <= 1e-9 * abs(E):
                # neither the residual halved nor the energy dropped: a kink of the energy (a
                # contact corner) the relaxation cannot smooth, not a snap it can follow
                return RelaxResult(U, False, step - 1, rn, E0 - E, 0.0, False,
                                   [f"relaxation stagnated ({STALL_STEPS} pseudo-steps without progress)"])
            check_r, check_E = rn, E
        if rn <= tol:
            stable, _ = positive_definite(Kf)
            jump = float(np.max(np.abs(U - U_ref))) if U.size else 0.0
            w = [] if stable else ["equilibrium not stable (tangent not positive definite on the free dofs)"]
            return RelaxResult(U, stable, step - 1, rn, float(E0 - E), jump, stable, w)
        if deadline is not None and time.perf_counter() > deadline:
            return RelaxResult(U, False, step - 1, rn, E0 - E, 0.0, False, [TIME_LIMIT])
        # the smallest tried mu that makes K + mu M positive definite
        for _ in range(60):
            ok, lu = positive_definite(Kf + mu * Mdiag if mu > 0.0 else Kf)
            if ok:
                break
            mu = max(4.0 * mu, 1e-6 * mu_ref)
        else:
            return RelaxResult(U, False, step, rn, E0 - E, 0.0, False, ["no positive definite shift"])
        du = -lu.solve(r)
        biggest = _cap_step(du, max_step_m)
        # the full step usually passes: its tangent is computed with it
        accepted, alpha, Ut, Et, gt, Kt = _backtrack(energy, U, free, du, E, float(du @ r), rn,
                                                     tangent_at_full_step=True)
        if not accepted:  # the quadratic model is wrong at this mu: a shorter pseudo time step
            mu = max(10.0 * mu, 1e-6 * mu_ref)
            continue
        U, E, g, K = Ut, Et, gt, Kt
        if K is None:
            E, g, K = energy(U, True)
        Kf = K.tocsc()[free][:, free]
        if alpha == 1.0 and biggest <= max_step_m:
            mu = 0.0 if mu < 1e-9 * mu_ref else mu / 4.0  # a longer pseudo time step (SER)
        elif alpha < 0.25:
            mu *= 4.0
    return RelaxResult(U, False, max_steps, rn, E0 - E, 0.0, False, ["max pseudo-steps"])


def _cap_step(du: NDArray, max_step_m: float) -> float:
    """Scale ``du`` (in place) so that no node moves more than ``max_step_m``: contact must see
    a penetration before it is too deep. Returns the largest move before the cap (m)."""
    biggest = float(np.max(np.abs(du)))
    if biggest > max_step_m:
        du *= max_step_m / biggest
    return biggest


def _backtrack(energy, U: NDArray, free: NDArray, du: NDArray, E: float, slope: float, rn: float,
               tangent_at_full_step: bool):
    """Armijo backtracking along ``du`` from ``U`` (energy ``E``, slope ``slope``, free-dof
    residual norm ``rn``), at most 30 halvings. Near the minimum the energy change is
    round-off, so a step that lowers the residual is accepted too. The tangent is computed at
    the trial point only for the full step when ``tangent_at_full_step``. Returns
    (accepted, alpha, U, E, gradient, tangent or None) at the last trial."""
    alpha = 1.0
    Ut, Et, gt, Kt = U, E, None, None
    for _ in range(30):
        Ut = U.copy()
        Ut[free] += alpha * du
        Et, gt, Kt = energy(Ut, tangent_at_full_step and alpha == 1.0)
        if np.isfinite(Et):
            drop_ok = Et <= E + 1e-4 * alpha * slope
            roundoff = abs(Et - E) <= 1e-10 * max(abs(E), 1e-12) and np.linalg.norm(gt[free]) < rn
            if drop_ok or roundoff:
                return True, alpha, Ut, Et, gt, Kt
        alpha *= 0.5
    return False, alpha, Ut, Et, gt, Kt


@dataclass
class PathResult:
    U: NDArray
    converged: bool
    steps: int
    newton_iterations: int
    residual_N: float
    reached_fraction: float
    warnings: list[str]
    wall_s: float
    #: per snap-through crossed by the relaxation: fraction, kind ("limit point": the Newton
    #: stalled; "instability": it converged onto an unstable equilibrium), energy_released_J,
    #: largest_jump_m, pseudo_steps
    snaps: list[dict] = field(default_factory=list)
    #: the final state's tangent is positive definite on the free dofs (None: not checked)
    stable: bool | None = None


def _escape(fn: EnergyFn, U: NDArray, E0: float, K: sp.spmatrix, free: NDArray, load_norm_N: float,
            metric: NDArray | None, deadline: float | None) -> tuple[RelaxResult | None, str]:
    """The stable state the equilibrium ``U`` leaves for, where ``U`` is unstable. Along its
    certified negative-curvature direction (:func:`negative_curvature`), both ways, the nudge
    grows x2 while the energy falls (from where its fall is above round-off,
    ESCAPE_ROUNDOFFS; at most ESCAPE_MAX_MOVE_M); each way's lowest point is relaxed
    (:func:`relax`, the energy released measured from ``U``) and the lower of the stable
    states kept. ``E0``, ``K``: the energy and the tangent at ``U``. Returns (that relaxation
    or None, why an unstable ``U`` was not left: "" when it is stable or was left)."""
    Kf = K.tocsc()[free][:, free]
    stable, lu = positive_definite(Kf)
    if stable:
        return None, ""
    z = negative_curvature(Kf, lu)
    if z is None:  # a negative pivot without a direction that curves down: not settled
        return None, "its negative LDL^T pivot has no direction that curves down in the tangent"
    z = z / float(np.max(np.abs(z)))
    curvature = -float(z @ (Kf @ z))
    first = np.sqrt(2.0 * ESCAPE_ROUNDOFFS * np.finfo(float).eps * max(abs(E0), 1e-300) / curvature)
    best, why = None, "the energy rises both ways along its direction of negative curvature"
    for sign in (1.0, -1.0):
        move, E_low, U_low = first, E0, None
        while move <= ESCAPE_MAX_MOVE_M:
            Ut = U.copy()
            Ut[free] += sign * move * z
            Et = fn(Ut, False)[0]
            if not (np.isfinite(Et) and Et < E_low):
                break
            E_low, U_low, move = Et, Ut, 2.0 * move
        if U_low is None:
            continue
        rel = relax(fn, U_low, free, load_norm_N, metric=metric, deadline=deadline, reference=U)
        if rel.converged and (best is None or rel.energy_released_J > best.energy_released_J):
            best = rel
        elif best is None:
            why = "its relaxation did not converge (" + ";".join(rel.warnings) + ")"
    return best, "" if best is not None else why


def load_path(
    make_energy: Callable[[float], tuple[EnergyFn, float]],
    U0: NDArray,
    free: NDArray,
    first_fraction: float = 0.1,
    max_fraction_step: float = 0.1,
    min_fraction_step: float = 1e-4,
    time_limit_s: float | None = None,
    snap: str = "relax",
    metric: NDArray | None = None,
    newton_max_iter: int = 150,
) -> PathResult:
    """Follow the load from fraction 0 to 1: ``make_energy(s)`` gives the energy at load
    fraction s and the norm of its external load. Steps grow x1.5 after an easy success
    (at most ``max_fraction_step``) and halve after a failure. ``time_limit_s``: a wall-clock
    budget; a path that runs past it stops there, not converged (said in ``warnings``).
    ``snap``: "relax" (default) continues a step whose Newton stalls by :func:`relax` at that
    step's load (``metric``: its viscous diagonal, the lumped mass), a crossed snap-through
    recorded in ``snaps`` and ``warnings``, and leaves every converged step's equilibrium
    that is unstable for the stable state beside it (:func:`_escape`; ``snaps`` kind
    "instability"); "off" only halves the step. The final state's stability (positive
    definite tangent on the free dofs) is checked either way.
    ``newton_max_iter``: Newton iterations per load step before it counts as stalled."""
    if snap not in SNAP_MODES:
        raise ValueError(f"snap={snap!r} is invalid; allowed: {', '.join(SNAP_MODES)}")
    t0 = time.perf_counter()
    deadline = None if time_limit_s is None else t0 + time_limit_s
    U = U0.copy()
    s, ds = 0.0, min(first_fraction, max_fraction_step)
    steps = iters = 0
    warnings: list[str] = []
    snaps: list[dict] = []
    # the state at s = 0 (gravity alone, or nothing)
    fn, norm = make_energy(0.0)
    res = newton(fn, U, free, norm)
    iters += res.iterations
    if not res.converged:
        return PathResult(
            U,
            False,
            0,
            iters,
            res.residual_N,
            0.0,
            ["initial state: " + ";".join(res.warnings)],
            time.perf_counter() - t0,
        )
    U = res.U
    last = res
    # relax mode: whether the last accepted state is stable, as its step found (the end needs no
    # second check); None where no step checked it (snap="off")
    last_stable: bool | None = None
    while s < 1.0 - 1e-12:
        step_stable: bool | None = None
        target = min(1.0, s + ds)
        fn, norm = make_energy(target)
        res = newton(fn, U, free, norm, max_iter=newton_max_iter, deadline=deadline)
        iters += res.iterations
        if res.warnings == [TIME_LIMIT]:
            warnings.append(f"wall-clock limit of {time_limit_s:g} s reached at {s:.4f} of the load; "
                            "result not converged")
            return PathResult(U, False, steps, iters, res.residual_N, s, warnings, time.perf_counter() - t0)
        if not res.converged and snap == "relax":
            # the load-stepped Newton stalls (a limit point: the equilibrium snaps to a distant
            # state, or the tangent is indefinite): relax at this load, starting where Newton's
            # descent stopped (lower in energy than the last converged state U); the energy
            # released and the jump are measured from U
            start = res.U if np.isfinite(fn(res.U, False)[0]) else U
            rel = relax(fn, start, free, norm, metric=metric, deadline=deadline, reference=U)
            iters += rel.steps
            if rel.warnings == [TIME_LIMIT]:
                warnings.append(f"wall-clock limit of {time_limit_s:g} s reached relaxing a snap-through "
                                f"at {target:.4f} of the load; result not converged")
                return PathResult(U, False, steps, iters, rel.residual_N, s, warnings,
                                  time.perf_counter() - t0, snaps)
            if rel.converged:
                snaps.append({"fraction": target, "kind": "limit point",
                              "energy_released_J": rel.energy_released_J,
                              "largest_jump_m": rel.largest_jump_m, "pseudo_steps": rel.steps,
                              "newton_warnings": list(res.warnings)})
                warnings.append(
                    f"snap-through at {target:.4f} of the load crossed by pseudo-transient relaxation "
                    f"({rel.steps} pseudo-steps; potential energy released "
                    f"{rel.energy_released_J * 1e3:.4g} mJ, "
                    f"largest node jump {rel.largest_jump_m * 1e3:.3g} mm; Newton: {';'.join(res.warnings)})"
                )
                res, step_stable = NewtonResult(rel.U, True, 0, rel.residual_N, norm), True
            else:
                res = NewtonResult(rel.U, False, 0, rel.residual_N, norm, res.warnings + rel.warnings)
        elif res.converged and snap == "relax":
            # Newton converges onto unstable equilibria too (past a bifurcation, on the branch
            # that lost stability): leave one for the stable state beside it (_escape)
            esc, why = _escape(fn, res.U, res.energy_J, res.tangent, free, norm, metric, deadline)
            step_stable = esc is not None or not why
            if why:
                warnings.append(f"unstable equilibrium at {target:.4f} of the load not left: {why}")
            if esc is not None:
                iters += esc.steps
                snaps.append({"fraction": target, "kind": "instability",
                              "energy_released_J": esc.energy_released_J,
                              "largest_jump_m": esc.largest_jump_m, "pseudo_steps": esc.steps,
                              "newton_warnings": []})
                warnings.append(
                    f"unstable equilibrium at {target:.4f} of the load (a direction of negative "
                    f"curvature) left by pseudo-transient relaxation ({esc.steps} pseudo-steps; "
                    f"potential energy released {esc.energy_released_J * 1e3:.4g} mJ, "
                    f"largest node jump {esc.largest_jump_m * 1e3:.3g} mm)"
                )
                res = NewtonResult(esc.U, True, res.iterations, esc.residual_N, norm)
        if res.converged:
            U, s, last, last_stable = res.U, target, res, step_stable
            steps += 1
            if res.iterations <= 6:
                ds = min(max_fraction_step, 1.5 * ds)
        else:
            ds *= 0.5
            if ds < min_fraction_step:
                warnings.append(
                    f"load stepping stalled at {s:.4f} of the load ({';'.join(res.warnings)}); "
                    "result not converged"
                )
                return PathResult(
                    U, False, steps, iters, res.residual_N, s, warnings, time.perf_counter() - t0, snaps
                )
    if last_stable is None:
        fn, _ = make_energy(1.0)
        K = fn(U, True)[2]
        stable = positive_definite(K.tocsc()[free][:, free])[0]
    else:
        stable = last_stable
    if not stable:
        warnings.append("final equilibrium not stable (tangent not positive definite on the free dofs); "
                        "result not converged")
    return PathResult(U, stable, steps, iters, last.residual_N, 1.0, warnings, time.perf_counter() - t0,
                      snaps, stable)
