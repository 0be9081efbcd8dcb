"""The FE reference across snap-throughs (issue 9): the pseudo-transient relaxation that takes
over where the load-stepped Newton stalls, the stability check of its answer, and the smooth
contact energy without which Newton stalls in a kink (docs/fidelity.md, "Snap-throughs")."""

from __future__ import annotations

import json

import numpy as np
import pytest

pytest.importorskip("skfem")

import scipy.sparse as sp

from magbots.cli import main
from magbots.reference.contact import _node_to_polyline
from magbots.reference.mesh import MeshParams
from magbots.reference.model import ReferenceModel
from magbots.reference.solver import load_path, negative_curvature, positive_definite
from magbots.scene import load_scene

#: A coarse mesh (1 element through a cell, 0.5 mm at the joint growing to 2 mm): 350 dofs.
COARSE = MeshParams(n_thick=1, h_joint_m=0.5e-3, h_max_m=2e-3)


def test_positive_definite_is_the_sign_of_the_smallest_eigenvalue():
    """Protects the stability test (the LDL^T pivots' signs, Sylvester's law of inertia)
    against numpy's eigenvalues, on matrices on both sides of definiteness."""
    rng = np.random.default_rng(3)
    for trial in range(12):
        a = sp.random(60, 60, density=0.08, random_state=int(rng.integers(1 << 30)))
        a = a + a.T
        lam = np.linalg.eigvalsh(a.toarray())
        for shift in (-lam[0] + 1e-3, -lam[0] - 1e-3, -lam[1]):  # just PD, just not, one zero eigenvalue
            m = (a + shift * sp.identity(60)).tocsc()
            ok, _ = positive_definite(m)
            assert ok == bool(np.linalg.eigvalsh(m.toarray())[0] > 1e-9), (trial, shift)


def test_negative_curvature_is_a_certified_direction_of_the_factor():
    """Protects the instability's direction (no eigen-solver): on matrices just past
    definiteness and far past it, under a fill-reducing order that permutes, the direction
    curves down in the matrix itself by exactly the most negative LDL^T pivot; where a zero
    diagonal made SuperLU swap rows (not an LDL^T) the direction still curves down; a
    positive definite matrix has none."""
    rng = np.random.default_rng(5)
    for trial in range(8):
        a = sp.random(60, 60, density=0.08, random_state=int(rng.integers(1 << 30)))
        a = a + a.T
        lam = np.linalg.eigvalsh(a.toarray())
        for shift in (-lam[0] - 1e-3, -lam[3], 0.0):
            m = (a + shift * sp.identity(60)).tocsc()
            ok, lu = positive_definite(m)
            assert not ok and not np.array_equal(lu.perm_c, np.arange(60))
            z = negative_curvature(m, lu)
            assert z is not None and float(z @ (m @ z)) < 0.0, (trial, shift)
            if np.array_equal(lu.perm_r, lu.perm_c):  # an LDL^T
                assert float(z @ (m @ z)) == pytest.approx(lu.U.diagonal().min(), rel=1e-8)
            else:
                assert shift == 0.0
        m = (a + (-lam[0] + 1e-3) * sp.identity(60)).tocsc()
        ok, lu = positive_definite(m)
        assert ok and negative_curvature(m, lu) is None
    assert negative_curvature(sp.identity(3, format="csc"), None) is None


def _pitchfork(s: float):
    """A two-dof buckling problem at load fraction s: u loaded by s (1 N), v's stiffness
    0.45 - s N/m with a quartic 1e4 v^4 / 4: v = 0 (where Newton from rest stays, the gradient
    in v being 0 there) loses stability at s = 0.45; the stable branches are v = +-sqrt((s -
    0.45) / 1e4)."""

    def fn(U: np.ndarray, tangent: bool):
        u, v = U
        k_v = 0.45 - s
        E = 0.5 * 1e3 * u * u - s * u + 0.25 * 1e4 * v**4 + 0.5 * k_v * v * v
        g = np.array([1e3 * u - s, 1e4 * v**3 + k_v * v])
        K = sp.diags([1e3, 3e4 * v * v + k_v], format="csc") if tangent else None
        return E, g, K

    return fn, max(s, 1e-3)


def test_load_path_leaves_an_equilibrium_that_lost_stability():
    """Protects the branch switch: Newton converges onto the unstable v = 0 past the
    bifurcation at s = 0.45 (nothing stalls); snap="relax" leaves it along the certified
    direction of negative curvature for the stable buckled branch, flagged as an
    "instability" with the energy released, and reaches the end on that branch, stable;
    snap="off" ends on the unstable state and says so, not converged."""
    off = load_path(_pitchfork, np.zeros(2), np.arange(2), snap="off")
    assert not off.converged and off.stable is False and off.U[1] == 0.0
    assert any("not stable" in w for w in off.warnings)

    on = load_path(_pitchfork, np.zeros(2), np.arange(2))
    assert on.converged and on.stable
    assert abs(on.U[1]) == pytest.approx(np.sqrt(0.55 / 1e4), rel=1e-6)
    assert on.U[0] == pytest.approx(1e-3, rel=1e-9)
    kinds = [s["kind"] for s in on.snaps]
    assert kinds == ["instability"] and 0.45 < on.snaps[0]["fraction"] <= 0.65
    s0 = on.snaps[0]["fraction"]
    assert on.snaps[0]["energy_released_J"] == pytest.approx((s0 - 0.45) ** 2 / (4 * 1e4), rel=1e-3)
    assert any("unstable equilibrium" in w for w in on.warnings)


def _contact(x: np.ndarray, slave: int, master: np.ndarray) -> tuple[float, np.ndarray]:
    e, entries = _node_to_polyline(x, [slave], master, 1.0, 1.0)
    g = np.zeros(x.size)
    for dofs, gr, _ in entries:
        np.add.at(g, dofs, gr)
    return e, g


def test_contact_energy_is_smooth_past_vertices_and_past_the_end_of_the_contact_zone():
    """Protects the C1 contact energy: a slave pressed on a master polyline (a cell's end face,
    slightly kinked as a deformed face is) has a gradient that is the energy's derivative
    (finite differences, 1e-6) and a force that varies continuously as it slides past a
    vertex and out past the polyline's last vertex. A kink there (the plain node-to-segment
    gap) stalls Newton; the jump a node-to-vertex gap made beyond the last vertex (0 to the
    slave's distance squared) did too (four-cell-sas at 2.5 mT)."""
    master_xz = np.array([[0.0, 0.0], [1e-3, 1.0], [-2e-3, 2.0], [0.0, 3.0]]).T  # upward: outward normal +x
    master = np.arange(4)
    rng = np.random.default_rng(0)
    for _ in range(200):
        p = np.array([[rng.uniform(-0.05, 0.01)], [rng.uniform(-0.2, 3.3)]])
        x = np.concatenate([master_xz, p], axis=1)
        e, g = _contact(x, 4, master)
        if e == 0.0:
            continue
        fd = np.zeros(x.size)
        for i in range(x.size):
            xp, xm = x.copy(), x.copy()
            xp[i % 2, i // 2] += 1e-7
            xm[i % 2, i // 2] -= 1e-7
            fd[i] = (_contact(xp, 4, master)[0] - _contact(xm, 4, master)[0]) / 2e-7
        np.testing.assert_allclose(g, fd, atol=1e-6 * np.abs(g).max())
    # slide at a fixed penetration of 0.01 past the vertices at z = 1, 2 and out past z = 3
    zs = np.linspace(0.5, 3.5, 601)
    forces = np.array([_contact(np.concatenate([master_xz, [[-0.01], [z]]], axis=1), 4, master)[1][8:]
                       for z in zs])
    # 0.005 apart, no jump: the normal force (~0.01) by < 2e-4, the tangential one by < 1e-5 (the
    # plain node-to-segment gap turns it by the vertex's 0.004 rad at once: a 4e-5 jump)
    steps = np.abs(np.diff(forces, axis=0)).max(axis=0)
    assert steps[0] < 2e-4 and steps[1] < 1e-5, steps
    # the normal (x) force (0.008-0.0105: the face is kinked) holds up to the fade over the last
    # quarter segment (z > 2.75), then ends
    assert np.abs(forces[zs < 2.7, 0]).min() > 0.007 and np.all(forces[zs > 3.3] == 0.0)


def test_relaxation_crosses_the_snap_where_load_stepped_newton_stalls():
    """Protects the snap-through path: the two-cell A joint at -10 mT snaps shut into a V
    (the FE joint curve's snap between 1 and 2 mT; here the fold jumps ~10 mm). With 15 Newton
    iterations per load step the load stepping stalls on it (snap="off"); the relaxation
    crosses it, says so with the energy released, and lands on a stable equilibrium of the
    unregularized problem: residual within the stated norm, tangent positive definite on
    the free dofs (numpy's eigenvalues), the same state the uncapped Newton path reaches."""
    scene = load_scene("two-cell-a")
    model = ReferenceModel.from_scene(scene, mesh=COARSE)
    field = (0.0, -10e-3)
    stalled = model.solve(field, snap="off", newton_max_iter=15)
    assert not stalled.path.converged
    assert any("stalled" in w for w in stalled.path.warnings)

    sol = model.solve(field, newton_max_iter=15)  # snap="relax", the default
    assert sol.path.converged and sol.path.stable
    assert sol.path.snaps and all(s["energy_released_J"] > 0 for s in sol.path.snaps)
    assert {s["kind"] for s in sol.path.snaps} == {"limit point"}
    assert max(s["largest_jump_m"] for s in sol.path.snaps) > 1e-3
    assert any("snap-through" in w and "energy released" in w for w in sol.path.warnings)
    fn, load_norm = model.energy_fn(field)
    _, g, k = fn(sol.U, True)
    assert np.linalg.norm(g[model.free]) <= 1e-8 * load_norm + 1e-9
    kf = k.tocsc()[model.free][:, model.free].toarray()
    assert np.linalg.eigvalsh(0.5 * (kf + kf.T))[0] > 0.0

    plain = model.solve(field)  # 150 iterations a step: Newton follows the snap itself
    assert plain.path.converged
    assert np.abs(sol.U - plain.U).max() < 1e-7  # m: one equilibrium
    assert model.joint_modes(sol.U) == ["valley-fold"]
    # folded shut with the film inside: the two film halves pass through each other (film
    # self-contact is not modelled), which the result says
    assert model.film_overlap_m(sol.U) > 0.1e-3 and model.film_overlap_m(0 * sol.U) == 0.0


def test_asa_under_an_upward_field_converges_in_two_arcs(capsys):
    """Protects the smooth contact at the default mesh: four-cell-asa as-is at +10 mT, whose
    blocked A joints press two cells' coincident end-face nodes together, stalled in the
    node-to-segment kink (residual 1 % of the contact force, session fe9b: "line search
    failed") and converges now, in the paper's mode; `magbots reference` reports the state's
    stability and the snap-throughs crossed (new keys)."""
    rc = main(["reference", "four-cell-asa", "--field-mt", "10", "--json"])
    p = json.loads(capsys.readouterr().out)
    assert rc == 0 and p["converged"] and p["stable"] is True
    assert p["mode"] == "two arcs"
    assert isinstance(p["snap_throughs"], list)
    assert p["cell_overlap_mm"] < 0.01  # the contact holds the blocked cells apart


def test_cell_overlap_measures_a_penetration():
    """Protects the overlap diagnostic (a fold that brings two cells' faces together outside
    the contact zone is flagged, not returned silently): the right cell of the two-cell S
    joint moved 2.3 mm to the left (its 2 mm gap closed, 0.3 mm into the left cell) overlaps
    by 0.3 mm; at rest, by nothing."""
    model = ReferenceModel.from_scene(load_scene("two-cell-s"), mesh=COARSE)
    U = np.zeros(model.asm.n_dofs)
    assert model.cell_overlap_m(U) == 0.0
    U[2 * model._cell_dofs[1]] = -2.3e-3  # the measure looks at the cells' outlines only
    assert model.cell_overlap_m(U) == pytest.approx(0.3e-3, rel=1e-6)


def test_snap_field_is_interpolated_on_the_path_fraction_not_on_bz():
    """Protects the field a snap-through is reported at: the field vector at the snap's
    fraction of the load path, as one signed number (Bz for the chains' vertical field, the
    magnitude signed by Bz otherwise, Bx for a field along x). A path in the plane along x
    has Bz = 0 throughout: interpolating Bz alone reports every snap at 0 mT."""
    from magbots.reference.model import Solution, reference_point
    from magbots.reference.solver import PathResult

    model = ReferenceModel.from_scene(load_scene("two-cell-a"), mesh=COARSE)
    U = np.zeros(model.asm.n_dofs)

    def snap_fields(start_T, end_T, fractions):
        snaps = [{"fraction": f, "kind": "limit point", "energy_released_J": 1e-6, "largest_jump_m": 1e-3,
                  "pseudo_steps": 1}
                 for f in fractions]
        path = PathResult(U, True, 1, 0, 0.0, 1.0, [], 0.0, snaps, True)
        p = reference_point(model, Solution(U, end_T, path, start_T), "two-cell-a")
        return p["field_mT"], [s["field_mT"] for s in p["snap_throughs"]]

    end, snaps = snap_fields((2e-3, 0.0), (-8e-3, 0.0), (0.4, 1.0))  # in-plane, along x
    assert snaps == pytest.approx([-2.0, -8.0], rel=1e-12)
    assert end == pytest.approx(-8.0, rel=1e-12)
    end, snaps = snap_fields((0.0, 0.0), (6e-3, -8e-3), (0.5,))  # tilted: |B| = 5 mT, Bz < 0
    assert end == pytest.approx(-10.0, rel=1e-12) and snaps == pytest.approx([-5.0], rel=1e-12)
    end, snaps = snap_fields((0.0, 5e-3), (0.0, -10e-3), (0.4, 1.0))  # vertical: Bz itself
    assert end == -10.0 and snaps == pytest.approx([-1.0, -10.0], rel=1e-12)
