"""Warp's Newton solver with its constraint Hessian rebuilt every iteration (float32-safe).

Why. Newton's Hessian is H = M_eff + sum_i D_i J_i' J_i over the constraint rows in their
quadratic state (M_eff: the discrete integrator's effective metric, M + h C + h^2 K).
MuJoCo Warp 4.0.x, with the pyramidal cone, keeps H between iterations and only adds or
subtracts D_i J_i' J_i for the rows whose state flipped
(``mujoco_warp._src.solver._update_gradient_h_incremental``). In float32 each subtraction
leaves a cancellation residue of about eps32 * D_i |J_i|^2 in H. On a magbots chain on a
floor a stiff contact row carries D |J|^2 up to 2.5e4 g mm^2 (mm-g-s), against a smallest
eigenvalue of H of 0.08-0.4 g mm^2: each flip leaves up to 0.7-2.3 % of it (dual crawler;
docs/gpu.md, "Conditioning"), and the hundreds of flips of a contact-rich solve (the dual
crawler landing on 110-150 box corners) add up until H is indefinite and its Cholesky
factor turns NaN (step 1508 of its paper cycle). MuJoCo C does the same updates in float64,
where the residues are 1e-9 of that. Rebuilding H from the rows every iteration (what Warp
itself does for the elliptic cone) leaves no residue: the dual crawler's cycle then follows
MuJoCo C to 6e-6 rad at its paper field and stays finite up to the coil limit.

This changes no physics and no answer in exact arithmetic: it is the same Newton method,
with H formed afresh instead of updated. It costs the J'DJ product of every iteration
(docs/gpu.md, "Speed").

How. Warp exposes no option for it; it decides with the module function
``_use_incremental(m)``, called from Python each time a step sets up its solve.
:func:`rebuilt_hessian` swaps that function for one answering False for the duration of a
``with`` block (our ``mjw.step`` calls), and puts it back after, so other users of
mujoco_warp in the process keep Warp's default. A Warp without that function (a version
other than the 4.0.x the ``.[gpu]`` extra pins) is refused with a clear error rather than
run with the float32-unsafe update.
"""

from __future__ import annotations

import contextlib
import functools
from collections.abc import Iterator

#: Newton Hessian modes the batch offers: "rebuilt" (default, float32-safe) or Warp's own
#: "incremental" (faster, goes NaN on contact-rich chains: the dual crawler, the eight-cell).
HESSIAN_MODES = ("rebuilt", "incremental")


def _solver_module():
    from mujoco_warp._src import solver

    if not (callable(getattr(solver, "_use_incremental", None))
            and callable(getattr(solver, "_cholesky_factorize_solve", None))):
        import mujoco_warp

        raise RuntimeError(
            f"magbots.batch: mujoco_warp {getattr(mujoco_warp, '__version__', '?')} has no "
            "solver._use_incremental / _cholesky_factorize_solve, so its Newton Hessian cannot be "
            "rebuilt every iteration "
            "(float32-safe, docs/gpu.md); install the pinned extra: pip install 'magbots[gpu]'")
    return solver


def check_available() -> None:
    """Raise RuntimeError now if this mujoco_warp cannot rebuild its Hessian, or if it is not
    the release line of the installed MuJoCo (see check_versions)."""
    check_versions()
    _solver_module()


def check_versions(mujoco_version: str | None = None, warp_version: str | None = None) -> None:
    """Raise RuntimeError unless MuJoCo and MuJoCo Warp share a major.minor release line.
    mujoco-warp 4.0.x mirrors mujoco 4.0.x: under mujoco 4.1.0 with mujoco-warp 4.0.0, a
    batched swimmer's centre of mass drifted 4.5e-3 mm from MuJoCo C over its match (against
    2e-4 mm within one line; tests/test_batch.py). Defaults: the installed versions."""
    from importlib.metadata import version as installed

    from packaging.version import Version

    mj = Version(mujoco_version or installed("mujoco"))
    mjw = Version(warp_version or installed("mujoco-warp"))
    if (mj.major, mj.minor) != (mjw.major, mjw.minor):
        raise RuntimeError(
            f"magbots.batch: mujoco-warp {mjw} does not pair with mujoco {mj} (the batch's match "
            f"with MuJoCo C holds within one release line, {mjw.major}.{mjw.minor}.x); install "
            f"the pinned extra: pip install 'magbots[gpu]' (mujoco {mjw.major}.{mjw.minor}.x)")


@contextlib.contextmanager
def rebuilt_hessian(enabled: bool = True, shift=None) -> Iterator[None]:
    """Within the block, Warp's Newton rebuilds H every iteration (see the module doc), and
    where ``shift`` (a Warp float array, one value per world) is > 0 it factors
    H + shift * diag(H) for that world's search direction (:data:`DEFAULT_DIRECTION_SHIFT`)."""
    if not enabled:
        yield
        return
    solver = _solver_module()
    original = solver._use_incremental
    original_factor = solver._cholesky_factorize_solve
    solver._use_incremental = _never_incremental
    if shift is not None:
        solver._cholesky_factorize_solve = _shifted_factorization(original_factor, shift)
    try:
        yield
    finally:
        solver._use_incremental = original
        solver._cholesky_factorize_solve = original_factor


#: Levenberg-Marquardt damping of Newton's search direction, relative to H's diagonal:
#: the direction solves (H + shift diag(H)) p = -g instead of H p = -g. The cost, its
#: gradient and the line search are untouched, so the converged answer is the same; only
#: the step is damped along H's softest directions, where a float32 Cholesky of H itself
#: fails. 1e-5 kept the dual crawler's reset states (partly inside the floor) and the
#: eight-cell finite, where 1e-6 left errors of 7e-3 rad and 1e-4 slowed Newton past its 50
#: iterations. It is applied only while a world resolves the penetration its reset noise
#: left (:data:`DIRECTION_SHIFT_STEPS` after a reset): applied throughout, it changed how the
#: crawler's sensitive touch-down at 28 mT came out (1.5e-2 rad from MuJoCo C instead of
#: 8e-4; MuJoCo C itself moves 1.5e-2 under a 1e-6 field change there; docs/gpu.md).
DEFAULT_DIRECTION_SHIFT = 1e-5
#: Physics steps after a reset with the shifted direction: 20 steps of 0.5 ms are five
#: contact time constants (2 ms), the time the floor takes to push a reset-noise
#: penetration of up to 1 mm out (the NaN came at the first step).
DIRECTION_SHIFT_STEPS = 20


def _shifted_factorization(original, shift):
    kernel = _shift_kernel()

    def factorize(m, d, ctx, *args, **kwargs):
        import warp as wp

        wp.launch(kernel, dim=(d.nworld, m.nv), inputs=[shift, ctx.done, ctx.h])
        return original(m, d, ctx, *args, **kwargs)

    return factorize


@functools.cache
def _shift_kernel():
    import warp as wp

    @wp.kernel
    def shift_diagonal(shift: wp.array(dtype=float), done: wp.array(dtype=bool), h: wp.array3d(dtype=float)):
        world, dof = wp.tid()
        if done[world] or shift[world] == 0.0:
            return
        h[world, dof, dof] = h[world, dof, dof] * (1.0 + shift[world])

    return shift_diagonal


def _never_incremental(m) -> bool:  # the signature of mujoco_warp's _use_incremental
    return False


#: The longest chain on a floor whose float32 batch was measured to follow MuJoCo C over a
#: whole field cycle up to the coil limit: the dual crawler (40 segments). The eight-cell
#: chain (64 segments) was not. In its contact-rich moments Newton's Hessian, freshly built,
#: reaches cond 1.6e8 (2.3e8 after Jacobi scaling; 2-6x the dual crawler's worst, 1/eps32 =
#: 1.7e7),
#: and Warp's float32 Cholesky of it returns NaN at the first iteration (steps 1437-1784 of
#: a 1 s ramp cycle at 10, 20 and 200 mT, the hinges 0.06 rad off MuJoCo C before). Neither
#: the units, the rebuilt Hessian, the elliptic cone nor CG fix it; a Levenberg-Marquardt
#: shift of the Newton direction keeps it finite but still 0.04-2 rad off (float32 solve
#: errors flip its chattering, grazing contacts), and a contact softening (impedance 0.9)
#: that kept it within 3e-5 rad through its 20 mT touch-down moves the answer itself by
#: 0.04-2 rad (docs/gpu.md, "The eight-cell chain").
MAX_FLOAT32_FLOOR_SEGMENTS = 40


def check_float32_solvable(built) -> None:
    """Refuse a scene the float32 batch is known (by measurement) not to follow.

    A chain on a floor ("substrate") longer than :data:`MAX_FLOAT32_FLOOR_SEGMENTS`
    raises NotImplementedError naming the scene, its length and why, instead of running
    and returning drifting or NaN worlds. Scenes without floor contact pass."""
    scene = built.scene
    n_seg = len(built.segments)
    if scene.has("substrate") and n_seg > MAX_FLOAT32_FLOOR_SEGMENTS:
        raise NotImplementedError(
            f"magbots.batch: scene {scene.name!r} is a chain of {n_seg} segments on a floor; the "
            f"float32 batch follows MuJoCo C only up to {MAX_FLOAT32_FLOOR_SEGMENTS} (measured: the "
            "dual crawler). Longer chains make Newton's constraint Hessian too ill-conditioned "
            "for float32 in contact-rich moments (eight-cell: cond 1.6e8, Warp's Cholesky NaN and "
            "0.06 rad drift within one field cycle; docs/gpu.md). Use the CPU path (MuJoCo C, "
            "float64)")
