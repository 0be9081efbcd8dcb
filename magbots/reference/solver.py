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
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from numpy.typing import NDArray

#: Newton iterations allowed to follow a snap-through to its distant equilibrium.
SNAP_MAX_ITER = 2000
#: The warning of a Newton solve stopped by its deadline (load_path's time_limit_s).
TIME_LIMIT = "time limit"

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
            return NewtonResult(U, True, it - 1, rn, load_norm_N)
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
        biggest = float(np.max(np.abs(du)))
        if biggest > max_step_m:  # contact must see a penetration before it is too deep
            du *= max_step_m / biggest
        slope = float(du @ r)
        alpha, accepted = 1.0, False
        for _ in range(30):
            Ut = U.copy()
            Ut[free] += alpha * du
            Et, gt, Kt = energy(Ut, False)
            if np.isfinite(Et):
                drop_ok = Et <= E + 1e-4 * alpha * slope
                # near the minimum the energy change is round-off: accept a smaller residual
                roundoff = abs(Et - E) <= 1e-10 * max(abs(E), 1e-12) and np.linalg.norm(gt[free]) < rn
                if drop_ok or roundoff:
                    accepted = True
                    break
            alpha *= 0.5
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
    return NewtonResult(U, rn <= tol, max_iter, rn, load_norm_N, [] if rn <= tol else ["max iterations"])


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


def load_path(
    make_energy: Callable[[float], tuple[EnergyFn, float]],
    U0: NDArray,
    free: NDArray,
    first_fraction: float = 0.1,
    max_fraction_step: float = 0.1,
    min_fraction_step: float = 1e-4,
    time_limit_s: float | None = None,
) -> PathResult:
    """Follow the load from fraction 0 to 1: ``make_energy(s)`` gives the energy at load
    fraction s and the norm of its external load. Steps grow x1.5 after an easy success
    (at most ``max_fraction_step``) and halve after a failure. ``time_limit_s``: a wall-clock
    budget; a path that runs past it stops there, not converged (said in ``warnings``)."""
    t0 = time.perf_counter()
    deadline = None if time_limit_s is None else t0 + time_limit_s
    U = U0.copy()
    s, ds = 0.0, min(first_fraction, max_fraction_step)
    steps = iters = 0
    warnings: list[str] = []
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
    while s < 1.0 - 1e-12:
        target = min(1.0, s + ds)
        fn, norm = make_energy(target)
        res = newton(fn, U, free, norm, deadline=deadline)
        iters += res.iterations
        if res.warnings == [TIME_LIMIT]:
            warnings.append(f"wall-clock limit of {time_limit_s:g} s reached at {s:.4f} of the load; "
                            "result not converged")
            return PathResult(U, False, steps, iters, res.residual_N, s, warnings, time.perf_counter() - t0)
        if not res.converged and res.warnings == ["max iterations"]:
            # still descending after max_iter steps of at most max_step_m: the equilibrium
            # has snapped to a distant state; follow the descent there (and say so)
            res = newton(fn, res.U, free, norm, max_iter=SNAP_MAX_ITER, deadline=deadline)
            iters += res.iterations
            if res.warnings == [TIME_LIMIT]:
                warnings.append(f"wall-clock limit of {time_limit_s:g} s reached following a snap-through "
                                f"at {target:.4f} of the load; result not converged")
                return PathResult(U, False, steps, iters, res.residual_N, s, warnings,
                                  time.perf_counter() - t0)
            if res.converged:
                warnings.append(f"snap-through at {target:.4f} of the load (the path jumps)")
        if res.converged:
            U, s, last = res.U, target, res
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
                    U, False, steps, iters, res.residual_N, s, warnings, time.perf_counter() - t0
                )
    return PathResult(U, True, steps, iters, last.residual_N, 1.0, warnings, time.perf_counter() - t0)
