"""The magnetic interaction as an energy term of the 2D energy Newton (issue 10,
magbots.statics_planar._InteractionEnergy): its energy is energy_J, its gradient the
derivative of that energy and its Hessian the derivative of that gradient, on a deformed
ring (ring-inside at the balanced preset: 8 cells, 66 coordinates). The term is the
INTERACTION_MODEL "energy" option (the default is the fixed-point load), set here."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

pytest.importorskip("magpylib")

from magbots import statics_planar
from magbots.physics import build
from magbots.reports_2d import make_solver
from magbots.scene import load_scene

#: central-difference step in q (rad; m for the two root slides, scaled below)
STEP = 1e-6


@pytest.fixture(scope="module")
def ring():
    built = build(load_scene("ring-inside"))
    with pytest.MonkeyPatch.context() as mp:  # read when the solver is made
        mp.setattr(statics_planar, "INTERACTION_MODEL", "energy")
        solver = make_solver(built, "newton")
    term = solver.energy_newton.problem.extra_energy
    q = solver.model.qpos0.copy()
    rng = np.random.default_rng(1)
    q[built.hinge_dofs] += rng.uniform(-0.3, 0.3, len(built.hinge_dofs))
    return built, solver, term, q


def test_energy_is_energy_J(ring):
    built, solver, term, q = ring
    d = mujoco.MjData(solver.model)
    d.qpos[:] = q
    mujoco.mj_kinematics(solver.model, d)
    assert term.energy(q) == pytest.approx(built.interaction.energy_J(d), rel=1e-12)
    assert term.energy(q) < 0.0


def test_gradient_is_the_energy_derivative(ring):
    _, solver, term, q = ring
    scale = solver.energy_newton.scale
    _, grad, _ = term.derivatives(q)
    fd = np.zeros_like(grad)
    for i in range(len(q)):
        h = STEP * scale[i]
        qp, qm = q.copy(), q.copy()
        qp[i] += h
        qm[i] -= h
        fd[i] = (term.energy(qp) - term.energy(qm)) / (2.0 * h)
    g, f = grad * scale, fd * scale  # N m per coordinate
    assert np.max(np.abs(g)) > 1e-5
    assert np.max(np.abs(g - f)) <= 1e-6 * np.max(np.abs(g))  # measured 1.1e-9


def test_hessian_is_symmetric_and_the_gradient_derivative(ring):
    _, solver, term, q = ring
    scale = solver.energy_newton.scale
    _, _, hess = term.derivatives(q)
    assert np.array_equal(hess, hess.T)
    columns = range(0, len(q), 5)  # every fifth coordinate, the two root slides included
    hs = hess * np.outer(scale, scale)
    for i in columns:
        h = STEP * scale[i]
        qp, qm = q.copy(), q.copy()
        qp[i] += h
        qm[i] -= h
        fd = (term.derivatives(qp)[1] - term.derivatives(qm)[1]) / (2.0 * h)
        # measured 7e-6 of the largest entry (the pose differences' truncation)
        assert np.max(np.abs(hs[:, i] - fd * scale * scale[i])) <= 1e-4 * np.max(np.abs(hs))


def test_sweep_counts_no_snap_into_an_unconverged_point(monkeypatch):
    """magbots.sweep flags ``snapped`` and counts ``energy_released_mJ`` only where the new
    point converged (issue 10: a relaxation that ran out of steps was "snapped" with -0.9 mJ
    released). ring-inside from -15 to -10 mT: the close-packed X opens (measured snapped,
    0.030 mJ released, with the interaction as an energy term); the same step reported
    unconverged is no snap."""
    import magbots
    from magbots.statics_planar import PlanarStaticSolver

    monkeypatch.setattr(statics_planar, "INTERACTION_MODEL", "energy")
    s = magbots.sweep("ring-inside", from_mT=-15, to_mT=-10, steps=1)
    assert [p["converged"] for p in s.points] == [True, True]
    assert s.points[1]["snapped"] and s.points[1]["energy_released_mJ"] > 0.0
    solve = PlanarStaticSolver.solve

    def unconverged_at_minus_10(self, field_T, **options):
        result = solve(self, field_T, **options)
        if abs(float(np.linalg.norm(field_T)) - 0.010) < 1e-9:
            result.converged = False
        return result

    monkeypatch.setattr(PlanarStaticSolver, "solve", unconverged_at_minus_10)
    s = magbots.sweep("ring-inside", from_mT=-15, to_mT=-10, steps=1)
    assert not s.points[1]["converged"]
    assert not s.points[1]["snapped"] and s.points[1]["energy_released_mJ"] == 0.0
