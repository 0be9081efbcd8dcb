"""The contact-aware static solver (issue 12 item 1; docs/statics.md): the closed-form
energy against MuJoCo's own forces, the floor constraints against MuJoCo's geometry, the
equilibria against the converged relaxation, the stability test on a saddle, the KKT
conditions of the contact solution, the equality-constraint path and the CLI contract."""

from __future__ import annotations

import json

import mujoco
import numpy as np
import pytest

from magbots import measure, statics_contact
from magbots.physics import build
from magbots.scene import load_scene, scene_from_dict
from magbots.statics import StaticSolver
from magbots.statics_problem import ChainProblem


def _problem(built, model=None) -> ChainProblem:
    model = built.model if model is None else model
    moments = [(s.body_id, s.moment_body_Am2) for s in built.segments if np.any(s.moment_body_Am2)]
    floor = model.geom("floor").id if built.scene.has("substrate") else None
    return ChainProblem.of_model(model, moments, floor)


def _random_pose(rng, nv: int) -> np.ndarray:
    q = rng.uniform(-1.2, 1.2, nv)  # far enough to engage the stops
    q[:2] = rng.uniform(-0.01, 0.01, 2)  # the root slides (m)
    return q


def test_energy_gradient_is_minus_mujocos_generalized_force():
    """dE/dq = -(qfrc_actuator + qfrc_passive - qfrc_bias) at zero velocity (springs, dead-band
    stops, gravity, m x B couples) at random poses of a free chain, and the Hessian is the
    derivative of that gradient."""
    built = build(load_scene("four-cell-sas"), "fast")
    m, d = built.model, mujoco.MjData(built.model)
    problem = _problem(built)
    field = np.array([0.0, 0.0, -0.03])
    problem.field_T = field
    built.set_field(d, field)
    rng = np.random.default_rng(3)
    for _ in range(4):
        q = _random_pose(rng, m.nv)
        d.qpos[:], d.qvel[:] = q, 0.0
        mujoco.mj_forward(m, d)
        force = d.qfrc_actuator + d.qfrc_passive - d.qfrc_bias
        energy, grad, hess = problem.energy_derivatives(q)
        assert energy == pytest.approx(problem.energy(q), rel=1e-12)
        np.testing.assert_allclose(grad, -force, rtol=1e-9, atol=1e-12 * np.max(np.abs(force)))
        h = 1e-7
        fd = np.column_stack([(problem.energy_derivatives(q + h * e)[1] - grad) / h
                              for e in np.eye(m.nv)])
        np.testing.assert_allclose(hess, fd, rtol=1e-4, atol=1e-5 * np.max(np.abs(hess)))


def _shape_contact(preset: str):
    """The preset with the box/capsule geoms themselves as the floor's contacts."""
    import dataclasses

    from magbots.presets import get_preset

    return dataclasses.replace(get_preset(preset), floor_contact="shape")


def test_floor_gaps_are_mujocos_box_corners_with_exact_derivatives():
    built = build(load_scene("four-cell-sss"), _shape_contact("fast"))
    m, d = built.model, mujoco.MjData(built.model)
    problem = _problem(built)
    rng = np.random.default_rng(4)
    q = _random_pose(rng, m.nv)
    d.qpos[:] = q
    mujoco.mj_forward(m, d)
    corners = []
    for seg in built.segments:
        g = next(i for i in range(m.ngeom) if m.geom_bodyid[i] == seg.body_id)
        rot, size = d.geom_xmat[g].reshape(3, 3), m.geom_size[g]
        corners += [(d.geom_xpos[g] + rot @ [sx * size[0], 0.0, sz * size[2]])[2]
                    for sx in (-1, 1) for sz in (-1, 1)]
    gaps = problem.inequalities(q)
    assert len(gaps) == 4 * len(built.segments)
    np.testing.assert_allclose(np.sort(gaps), np.sort(corners), atol=1e-15)
    rows = np.arange(len(gaps))
    jac = problem.inequality_jacobian(q, rows)
    h = 1e-7
    fd = np.column_stack([(problem.inequalities(q + h * e) - gaps) / h for e in np.eye(m.nv)])
    np.testing.assert_allclose(jac, fd, atol=1e-7)
    lam = rng.uniform(0.0, 1.0, len(gaps))
    curvature = problem.inequality_curvature(q, lam)
    fd = np.column_stack([(problem.inequality_jacobian(q + h * e, rows).T @ lam - jac.T @ lam) / h
                          for e in np.eye(m.nv)])
    np.testing.assert_allclose(curvature, fd, atol=1e-6 * np.max(np.abs(curvature)))
    dq = rng.normal(size=m.nv)
    np.testing.assert_allclose(problem.inequality_directional(q, dq), jac @ dq, atol=1e-15)


def test_capsule_segments_touch_the_floor_at_their_end_sphere_bottoms():
    """A capsule segment (scene option segment_shape = "capsule") touches the floor at its
    end-sphere centres less the radius: the gaps equal MuJoCo's own capsule geometry at a
    random pose, and newton agrees with the relaxation on a capsule chain."""
    import dataclasses

    built = build(dataclasses.replace(load_scene("four-cell-sas"), segment_shape="capsule"),
                  _shape_contact("fast"))
    model = built.model
    problem = _problem(built)
    d = mujoco.MjData(model)
    q = _random_pose(np.random.default_rng(5), model.nv)
    d.qpos[:] = q
    mujoco.mj_forward(model, d)
    expected = []
    for g in range(model.ngeom):
        if model.geom_type[g] == mujoco.mjtGeom.mjGEOM_CAPSULE:
            axis = d.geom_xmat[g].reshape(3, 3)[:, 2]
            radius, half = model.geom_size[g][:2]
            expected += [(d.geom_xpos[g] + s * half * axis)[2] - radius for s in (-1, 1)]
    gaps = problem.inequalities(q)
    assert len(gaps) == 2 * len(built.segments) == len(expected)
    np.testing.assert_allclose(np.sort(gaps), np.sort(expected), atol=1e-15)
    field = np.array([0.0, 0.0, -0.01])
    newton, relax = StaticSolver(built, "newton"), StaticSolver(built, "relaxation")
    assert newton.solve(field).converged and relax.solve(field, tolerance=1e-5).converged
    for measure_of in (lambda s: measure.amplitude_m(measure.centerline(built, s.data)),
                       lambda s: measure.energies(built, s.data).strain_J):
        assert measure_of(newton) == pytest.approx(measure_of(relax), rel=0.01)
    assert measure.joint_modes(built, newton.data) == measure.joint_modes(built, relax.data)


@pytest.mark.parametrize("field_mT", [10.0, -10.0])
def test_newton_agrees_with_the_converged_relaxation(field_mT):
    """The issue's tolerances: amplitude within 1 %, total strain energy within 2 %, and the
    same mode at every joint (M under +B, W-like under -B on S-A-S: SPEC 2.1), against a
    converged relaxation: at the fast preset's own shape tolerance (2e-4 rad) the relaxation
    stops 2.8 % short in energy at +10 mT and approaches the Newton answer as the tolerance
    tightens (0.04 % at 2e-6 rad; docs/statics.md), so it relaxes to 1e-5 rad here."""
    built = build(load_scene("four-cell-sas"), "fast")
    field = np.array([0.0, 0.0, field_mT * 1e-3])
    out = {}
    for method in ("newton", "relaxation"):
        solver = StaticSolver(built, method)
        result = solver.solve(field, tolerance=1e-5 if method == "relaxation" else None,
                              max_steps=100_000)
        assert result.converged and result.method == method, result.warnings
        out[method] = (
            measure.amplitude_m(measure.centerline(built, solver.data)),
            measure.energies(built, solver.data).strain_J,
            measure.joint_modes(built, solver.data),
        )
    (a_n, e_n, modes_n), (a_r, e_r, modes_r) = out["newton"], out["relaxation"]
    assert modes_n == modes_r
    assert a_n == pytest.approx(a_r, rel=0.01)
    assert e_n == pytest.approx(e_r, rel=0.02)


def test_contact_solution_meets_the_kkt_conditions():
    """No penetration beyond the tolerance, nonnegative contact forces carried only where the
    gap is closed, zero net generalized force on the free coordinates, and the contact forces
    carry exactly the weight (a uniform field exerts no net force). Solved to a tight
    tolerance (1e-8): the solver's own force norm weighs a slide's force (N) by the body
    length (m), so at the fast preset's 1e-5 a root slide may keep 5e-5 x the load scale in
    newtons (the FE-derived joints' zigzag does), which the unweighted check below would see."""
    built = build(load_scene("eight-cell"), "fast")
    solver = StaticSolver(built, "newton")
    result = solver.solve(np.array([0.0, 0.0, 0.01]), tolerance=1e-8)
    assert result.converged and result.method == "newton", result.warnings
    sol = solver.last_contact_solution
    problem = solver._contact_problem
    gaps = problem.inequalities(sol.q)
    tol = 1e-9
    assert gaps.min() >= -tol
    assert np.all(sol.lam >= 0.0)
    carrying = sol.lam > 0.0
    assert 2 <= carrying.sum() < len(gaps)  # the zigzag stands on a few corners
    assert np.all(np.abs(gaps[carrying]) <= tol)
    weight = float(np.sum(built.model.body_mass)) * 9.81
    assert float(np.sum(sol.lam)) == pytest.approx(weight, rel=1e-6)
    _, grad, _ = problem.energy_derivatives(sol.q)
    active = np.flatnonzero(carrying)
    residual = grad - problem.inequality_jacobian(sol.q, active).T @ sol.lam[active]
    free = ~np.isin(np.arange(problem.n), [0])  # root_x is held (frictionless floor)
    assert np.max(np.abs(residual[free])) < 1e-6 * solver._load_scale
    assert sol.stable and sol.min_reduced_eigenvalue > 0.0
    assert result.residual < 1e-6  # and MuJoCo's own forces agree (StaticResult.residual)


def _straight_clamped_chain():
    return scene_from_dict({
        "name": "straight-clamped",
        "structure": {"cells": 2, "joints": "S", "sides": "+", "magnetization": ["+x", "+x"]},
        "arena": {"support": "clamped"},
        "field": {"axes": ["x", "z"]},
        "effects": {"names": ["magnetic-torque"]},
    })


def test_a_saddle_is_never_returned_as_a_stable_equilibrium():
    """A straight clamped chain magnetized along +x in a strong field along -x is a balance
    (every couple m x B vanishes) but a saddle: the solver started exactly there must leave
    it along negative curvature and return a stable, lower-energy equilibrium."""
    built = build(_straight_clamped_chain(), "fast")
    problem = _problem(built)
    problem.field_T = np.array([-0.05, 0.0, 0.0])
    n = problem.n
    q0 = np.zeros(n)
    _, grad, _ = problem.energy_derivatives(q0)
    assert np.max(np.abs(grad)) < 1e-15  # a balance
    settings = statics_contact.Settings(force_tol_Nm=1e-12, gap_tol_m=1e-9, penalty_N_per_m=1.0,
                                        scale=np.ones(n), free=np.ones(n, dtype=bool))
    stable, eigenvalue, direction = statics_contact.reduced_stability(
        problem, q0, np.zeros(0), np.zeros(0), settings)
    assert not stable and eigenvalue < 0.0 and direction is not None
    sol = statics_contact.solve(problem, q0, settings)
    assert sol.escapes >= 1
    assert sol.converged and sol.stable and sol.min_reduced_eigenvalue > 0.0
    assert np.max(np.abs(sol.q)) > 0.5  # it left the straight state
    assert problem.energy(sol.q) < problem.energy(q0)


class _QuadraticWithConstraints:
    """E = 1/2 q.K q - f.q with one linear equality a.q = b and bounds q_i >= l_i: a QP whose
    exact KKT point is known, through the StaticProblem interface (how a ring's loop closure
    enters the solver)."""

    def __init__(self):
        self.n = 3
        self.K = np.array([[4.0, 1.0, 0.0], [1.0, 3.0, 1.0], [0.0, 1.0, 2.0]])
        self.f = np.array([1.0, -2.0, 3.0])
        self.a, self.b = np.array([1.0, 1.0, 1.0]), 0.5
        self.low = np.array([-10.0, 0.0, -10.0])

    def energy(self, q):
        return 0.5 * q @ self.K @ q - self.f @ q

    def energy_derivatives(self, q):
        return self.energy(q), self.K @ q - self.f, self.K.copy()

    def inequalities(self, q):
        return q - self.low

    def inequality_jacobian(self, q, rows):
        return np.eye(self.n)[rows]

    def inequality_directional(self, q, dq):
        return dq.copy()

    def inequality_curvature(self, q, lam):
        return np.zeros((self.n, self.n))

    def equalities(self, q):
        return np.array([self.a @ q - self.b])

    def equality_jacobian(self, q):
        return self.a[None, :]

    def equality_curvature(self, q, mu):
        return np.zeros((self.n, self.n))


def test_equality_and_bound_constraints_reach_the_exact_kkt_point():
    p = _QuadraticWithConstraints()
    settings = statics_contact.Settings(force_tol_Nm=1e-12, gap_tol_m=1e-12, penalty_N_per_m=1e3,
                                        scale=np.ones(3), free=np.ones(3, dtype=bool))
    sol = statics_contact.solve(p, np.zeros(3), settings)
    assert sol.converged, sol.reason
    # the unconstrained-in-q1 optimum would have q1 < 0: the bound q1 >= 0 is active
    kkt = np.block([[p.K, -np.eye(3)[[1]].T, p.a[:, None]],
                    [np.eye(3)[[1]], np.zeros((1, 2))],
                    [p.a[None, :], np.zeros((1, 2))]])
    exact = np.linalg.solve(kkt, np.concatenate([p.f, [0.0], [p.b]]))
    np.testing.assert_allclose(sol.q, exact[:3], atol=1e-9)
    assert sol.lam[1] == pytest.approx(exact[3], rel=1e-7) and exact[3] > 0.0
    assert sol.lam[0] == 0.0 and sol.lam[2] == 0.0
    assert sol.mu[0] == pytest.approx(exact[4], rel=1e-7)  # stationarity: dE + A^T mu - lam = 0


def test_a_sweep_warm_starts_and_follows_the_cold_solves():
    built = build(load_scene("four-cell-sss"), "fast")
    sweep = StaticSolver(built, "newton")
    fields = [np.array([0.0, 0.0, b * 1e-3]) for b in (0.0, 5.0, 10.0)]
    results = sweep.sweep(fields)
    assert all(r.converged and r.method == "newton" for r in results)
    cold = StaticSolver(built, "newton")
    r_cold = cold.solve(fields[-1])
    assert results[-1].steps < r_cold.steps
    hinges = built.hinge_dofs
    np.testing.assert_allclose(sweep.data.qpos[hinges], cold.data.qpos[hinges], atol=1e-6)


def test_auto_falls_back_to_relaxation_and_says_why():
    """Cell-cell contact is outside the energy solver: auto relaxes and names the reason;
    newton refuses with an input error."""
    scene = scene_from_dict({
        "name": "with-cell-contact",
        "structure": {"cells": 2, "joints": "S", "sides": "+", "magnetization": "alternating"},
        "arena": {"support": "free"},
        "field": {"axes": ["z"]},
        "effects": {"names": ["magnetic-torque", "gravity", "substrate", "cell-contact"]},
    })
    built = build(scene, "fast")
    result = StaticSolver(built, "auto").solve(np.array([0.0, 0.0, 0.005]))
    assert result.method == "relaxation" and "cell-cell contact" in result.fallback
    with pytest.raises(ValueError, match="method"):
        StaticSolver(built, "newton").solve(np.array([0.0, 0.0, 0.005]))
    with pytest.raises(ValueError, match="method"):
        StaticSolver(built, "simplex")


def test_cli_static_method_contract(capsys):
    from magbots.cli import main

    assert main(["static", "two-cell-a", "--field-mt", "-5", "--preset", "fast", "--json"]) == 0
    auto = json.loads(capsys.readouterr().out)
    assert auto["static_method"] == "newton" and auto["static_fallback"] is None
    assert auto["converged"]
    assert main(["static", "two-cell-a", "--field-mt", "-5", "--preset", "fast", "--json",
                 "--method", "relaxation"]) == 0
    relax = json.loads(capsys.readouterr().out)
    assert relax["static_method"] == "relaxation"
    assert set(relax) == set(auto)  # the same keys either way
    assert auto["amplitude_mm"] == pytest.approx(relax["amplitude_mm"], rel=0.01)


def _ring_arm_in_the_xy_plane(n_links: int = 4, link_m: float = 0.01) -> mujoco.MjModel:
    """A clamped chain of hinges about +z in the x-y plane (as a ring's cells lie), with
    joint springs, built directly with MjSpec."""
    spec = mujoco.MjSpec()
    spec.compiler.degree = False
    parent = spec.worldbody
    for i in range(n_links):
        body = parent.add_body(name=f"b{i}", pos=[link_m if i else 0.0, 0.0, 0.0])
        body.add_joint(name=f"h{i}", type=mujoco.mjtJoint.mjJNT_HINGE, axis=[0.0, 0.0, 1.0],
                       stiffness=[1e-4 * (i + 1), 0.0, 0.0])
        body.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=[link_m / 2, 1e-3, 1e-3],
                      pos=[link_m / 2, 0.0, 0.0], contype=0, conaffinity=0)
        parent = body
    spec.option.gravity = [0.0, 0.0, 0.0]
    return spec.compile()


def test_xy_plane_kinematics_and_a_closure_constraint():
    """The x-y plane (2D rings): positions and Jacobians against MuJoCo's, and a tip held at
    a world point by a PointCoincidence equality (a loop closure's form): the solve meets
    c = 0 and the KKT conditions, and matches scipy's SLSQP on the same energy."""
    from scipy.optimize import minimize

    model = _ring_arm_in_the_xy_plane()
    d = mujoco.MjData(model)
    link = 0.01
    tip_body = model.nbody - 1
    tip_world = np.array([4 * link, 0.0, 0.0])  # the tip in the reference pose
    target = np.array([2.5 * link, 1.5 * link, 0.0])
    moments = [(b, np.array([0.02, 0.0, 0.0])) for b in range(1, model.nbody)]
    problem = ChainProblem.of_model(model, moments, plane="xy",
                                    closures=[((tip_body, tip_world), (0, target))])
    problem.field_T = np.array([0.0, 0.01, 0.0])
    q = np.random.default_rng(6).uniform(-1.0, 1.0, model.nv)
    d.qpos[:] = q
    mujoco.mj_forward(model, d)
    pts = problem.closure.points
    tip = d.xpos[tip_body] + d.xmat[tip_body].reshape(3, 3)[:, 0] * link  # MuJoCo's
    np.testing.assert_allclose(pts.positions(q)[0], tip[:2], atol=1e-15)
    jac = np.zeros((3, model.nv))
    mujoco.mj_jac(model, d, jac, None, tip, tip_body)
    np.testing.assert_allclose(pts.jacobian(q)[0], jac[:2], atol=1e-15)
    h = 1e-7
    mu = np.array([0.3, -0.7])
    base = problem.equality_jacobian(q).T @ mu
    fd = np.column_stack([(problem.equality_jacobian(q + h * e).T @ mu - base) / h
                          for e in np.eye(model.nv)])
    np.testing.assert_allclose(problem.equality_curvature(q, mu), fd, atol=1e-6)
    settings = statics_contact.Settings(force_tol_Nm=1e-13, gap_tol_m=1e-11, penalty_N_per_m=10.0,
                                        scale=np.ones(model.nv), free=np.ones(model.nv, dtype=bool))
    sol = statics_contact.solve(problem, np.zeros(model.nv), settings)
    assert sol.converged and sol.stable, sol.reason
    assert np.max(np.abs(problem.equalities(sol.q))) < 1e-11
    reference = minimize(problem.energy, sol.q + 0.05, jac=lambda x: problem.energy_derivatives(x)[1],
                         constraints=[{"type": "eq", "fun": problem.equalities,
                                       "jac": problem.equality_jacobian}],
                         method="SLSQP", options={"ftol": 1e-15, "maxiter": 500})
    np.testing.assert_allclose(sol.q, reference.x, atol=1e-6)


def test_random_designs_reach_stable_kkt_points():
    """Random free chains on the substrate (2-6 cells, random joints, sides and
    magnetization) at random fields up to 200 mT: newton converges from flat without
    falling back, and every solution meets the KKT conditions with MuJoCo's forces."""
    from magbots.bench.statics_speed import random_scene

    rng = np.random.default_rng(11)
    for k in range(6):
        built = build(random_scene(rng, f"random-{k}"), "fast")
        field = np.array([0.0, 0.0, float(rng.uniform(-0.2, 0.2))])
        solver = StaticSolver(built, "newton")
        result = solver.solve(field)
        assert result.converged and result.method == "newton", result.warnings
        sol = solver.last_contact_solution
        gaps = solver._contact_problem.inequalities(sol.q)
        assert gaps.min() >= -1e-9 and np.all(sol.lam >= 0.0)
        assert np.all(np.abs(gaps[sol.lam > 0.0]) <= 1e-9)
        # vertical balance to the stationarity tolerance on root_z (a force times its scale)
        settings = solver._contact_settings(float(np.linalg.norm(field)),
                                            built.preset.static_tolerance)
        weight = float(np.sum(built.model.body_mass)) * 9.81
        assert abs(float(np.sum(sol.lam)) - weight) <= 10.0 * settings.force_tol_Nm / settings.scale[1]
        assert sol.stable and result.residual < 10.0 * built.preset.static_tolerance


def test_floor_gaps_follow_the_edge_points_of_the_default_floor_contact():
    """Preset.floor_contact = "edges" (the default): the floor touches explicit contact pairs
    with small spheres on the edge lines; the problem's gaps are those spheres' heights above
    the floor less their radius, as MuJoCo places them, at a random pose; and the solve on
    the edge points agrees with the solve on the box corners."""
    built = build(load_scene("four-cell-sas"), "balanced")
    m, d = built.model, mujoco.MjData(built.model)
    assert m.npair > 0
    problem = _problem(built)
    q = _random_pose(np.random.default_rng(7), m.nv)
    d.qpos[:] = q
    mujoco.mj_forward(m, d)
    spheres = sorted({int(g) for g in m.pair_geom2})
    expected = [d.geom_xpos[g][2] - m.geom_size[g][0] for g in spheres]
    np.testing.assert_allclose(np.sort(problem.inequalities(q)), np.sort(expected), atol=1e-15)
    amplitudes = []
    for b in (built, build(load_scene("four-cell-sas"), _shape_contact("balanced"))):
        solver = StaticSolver(b, method="newton")
        result = solver.solve(np.array([0.0, 0.0, -10e-3]))
        assert result.converged and result.method == "newton", result.fallback
        amplitudes.append(measure.amplitude_m(measure.centerline(b, solver.data)))
    assert amplitudes[0] == pytest.approx(amplitudes[1], rel=1e-3)
