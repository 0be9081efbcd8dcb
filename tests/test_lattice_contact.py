"""Cell contact in the 4 x 4 lattices (magbots.statics_planar._EnergyNewton with the
"cell-contact" effect, which both lattice scenes name): the box pairs it considers are the
ones MuJoCo's model lets collide, its per-cell broad phase loses no candidate of the box-pair
search over all pairs, the packed reading's ring gap and bonds are as documented, and on a
2 x 2 packed lattice pushed together (+30 mT) the contact solve converges honestly with the
cells apart, where without contact they pass through each other."""

from __future__ import annotations

import dataclasses
import math

import mujoco
import numpy as np
import pytest

from magbots.physics import build
from magbots.scene import load_scene
from magbots.statics_planar import PlanarStaticSolver


def _with_contact(name: str):
    scene = load_scene(name)
    return dataclasses.replace(scene, effects=scene.effects | {"cell-contact"})


def _without_contact(scene):
    return dataclasses.replace(scene, effects=scene.effects - {"cell-contact"})


def _small(scene, rows: int = 2, cols: int = 2, **lattice):
    """The scene's lattice cut to rows x cols rings (other lattice keys replaced)."""
    shape = dataclasses.replace(scene.structure.lattice, rows=rows, cols=cols, **lattice)
    return dataclasses.replace(scene, structure=dataclasses.replace(scene.structure, lattice=shape))


@pytest.fixture(scope="module")
def packed():
    built = build(_with_contact("metamaterial-packed"), "fast")
    return built, PlanarStaticSolver(built, "newton")


def test_contact_pairs_are_the_models_and_only_where_named(packed):
    """Named: every contact MuJoCo's collision finds in a perturbed lattice is between boxes of
    a pair the energy solve considers, and each ring keeps its joint-neighbour exclusions (16
    times the single ring's). Not named (the shipped scene): no contact in the model, no
    contact geometry in the solve."""
    _, solver = packed
    newton = solver.energy_newton
    m, d = solver.model, mujoco.MjData(solver.model)
    ring = build(_with_contact("ring-outside"), "fast").model
    bonds = solver.built.scene.structure.lattice
    assert bonds is not None and len(m.exclude_signature) > 16 * len(ring.exclude_signature) > 0
    d.qpos[:] = solver.data.qpos
    d.qpos[solver._hinge_qpos] += np.random.default_rng(3).uniform(-0.15, 0.15, len(solver._hinge_qpos))
    mujoco.mj_forward(m, d)
    assert d.ncon > 0
    index = {int(g): k for k, g in enumerate(newton.outlines.geoms)}
    pairs = {tuple(p) for p in newton.box_pairs.tolist()}
    for c in d.contact[: d.ncon]:
        a, b = sorted((index[int(c.geom1)], index[int(c.geom2)]))
        assert (a, b) in pairs
    for name in ("metamaterial-packed", "metamaterial-spaced"):
        assert load_scene(name).has("cell-contact")
        bare = build(_without_contact(load_scene(name)), "fast")
        assert bare.model.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_CONTACT
        assert PlanarStaticSolver(bare, "newton").energy_newton.outlines is None


@pytest.mark.parametrize("spread", [0.0, 0.15])
def test_per_cell_broad_phase_keeps_every_candidate(packed, spread):
    """At rest (faces of neighbouring rings touching) and with the hinges perturbed (boxes
    overlapping), the (corner, face) candidates chosen after the per-cell broad phase are those
    of the search over every box pair, from a small part of the pairs."""
    _, solver = packed
    newton = solver.energy_newton
    q = solver.data.qpos.copy()
    q[solver._hinge_qpos] += np.random.default_rng(4).uniform(-spread, spread, len(solver._hinge_qpos))
    near = newton._box_pairs_near(q)
    assert len(near) < 0.2 * len(newton.box_pairs)
    fast = newton.outlines.candidates(q, near, newton.reach_m)
    full = newton.outlines.candidates(q, newton.box_pairs, newton.reach_m)
    assert len(full[0]) > 0
    assert sorted(zip(*map(list, fast), strict=True)) == sorted(zip(*map(list, full), strict=True))


def test_corners_level_with_a_face_end_are_candidates(packed):
    """At rest the cells of neighbouring rings lie side by side with their segments ending at
    the same places, so each facing corner is exactly level with the ends of the faces
    across. Every such corner is a candidate (statics_problem.FACE_END_TOLERANCE), and every
    pair of cells whose sides face each other gets the same number of candidates: before,
    the last bit of each position decided, and the fast preset's lattice had 111 candidates
    on 51 of the 192 touching cell pairs (and at +10 mT its sides passed through each
    other)."""
    import collections

    _, solver = packed
    newton = solver.energy_newton
    outlines = newton.outlines
    q = solver.data.qpos.copy()
    corner, face = outlines.candidates(q, newton.box_pairs, newton.reach_m)
    chosen = set(zip(corner.tolist(), face.tolist(), strict=True))
    p = outlines.corners.positions(q)
    mid, n, _ = outlines.face_frames(q)
    expected = set()
    for a, b in newton.box_pairs.tolist():
        for box, other in ((a, b), (b, a)):
            for c in range(4 * box, 4 * box + 4):
                for f in range(4 * other, 4 * other + 4):
                    rel = p[c] - mid[f]
                    gap = float(rel @ n[f])
                    along = abs(float(rel @ np.array([-n[f, 1], n[f, 0]])))
                    if 0.0 <= gap <= newton.reach_m and along <= outlines.half_extent[f] * (1 + 1e-6):
                        expected.add((c, f))
    assert len(expected) > 0 and expected <= chosen, len(expected - chosen)
    cell = newton.box_cell
    count = collections.Counter(tuple(sorted((int(cell[c // 4]), int(cell[f // 4])))) for c, f in chosen)
    sides = [k for k in count.values() if k > 2]  # long sides face to face (corners alone: 1-2)
    assert len(sides) >= 48 and len(set(sides)) == 1, collections.Counter(count.values())


def test_fast_packed_lattice_reaches_10_mT_from_rest_by_newton():
    """The fast preset's 4 x 4 packed lattice from rest to +10 mT: the energy Newton
    converges (before the face-end fix its second contact round started with corners 1.8 mm
    inside the neighbours' cells, failed, and the fallback took ~9 CPU min), to a state with
    the cells apart."""
    from magbots import statics_planar

    built = build(load_scene("metamaterial-packed"), "fast")
    solver = PlanarStaticSolver(built, "newton")
    result = solver.solve(np.array([0.0, 0.01, 0.0]))
    assert result.converged and result.method == "newton", result.warnings
    assert solver.energy_newton.last.penetration_m <= statics_planar.GAP_TOLERANCE_M
    depth = _deepest_overlap_m(solver.energy_newton, solver.data.qpos.copy())
    assert depth <= 2 * statics_planar.GAP_TOLERANCE_M


def test_packed_reading_ring_gap_and_bonds(tmp_path):
    """The packed rings' facing outer sides lie ring_gap_m apart at rest (no candidate gap
    below it between rings), the bonds across the gap hold exactly at rest, the bond
    exclusions are between different rings only and near a bond, and a bad gap is one clear
    error."""
    from magbots.design import PACKED_RING_GAP_M
    from magbots.errors import InputError
    from magbots.statics_problem import CellContact

    scene = _small(load_scene("metamaterial-packed"))
    assert scene.structure.lattice.ring_gap_m == PACKED_RING_GAP_M > 0.0
    built = build(scene, "fast")
    solver = PlanarStaticSolver(built, "newton")
    assert solver.closure_gap_m() < 1e-12
    newton = solver.energy_newton
    q = built.model.qpos0.copy()
    corner, face = newton.outlines.candidates(q, newton.box_pairs, 2 * PACKED_RING_GAP_M)
    ring = built.model.body_rootid[built.model.geom_bodyid[newton.outlines.geoms]]
    between = ring[corner // 4] != ring[face // 4]
    gaps = CellContact(newton.outlines, corner[between], face[between]).values(q)
    assert len(gaps) > 0
    np.testing.assert_allclose(gaps.min(), PACKED_RING_GAP_M, atol=1e-12)
    touching = build(_small(load_scene("metamaterial-packed"), ring_gap_m=0.0), "fast")
    assert len(touching.model.exclude_signature) == len(built.model.exclude_signature)
    with pytest.raises(InputError, match="ring_gap"):
        _small(load_scene("metamaterial-packed"), ring_gap_m=-1e-4)
    from magbots.errors import SceneError
    from magbots.scene import SCENES_DIR

    for name, value in (("metamaterial-spaced", "0.1"), ("metamaterial-packed", "3.0")):
        lines = [line for line in (SCENES_DIR / f"{name}.toml").read_text().splitlines()
                 if not line.startswith("ring_gap_mm")]
        text = "\n".join(lines).replace("[structure.lattice]", f"[structure.lattice]\nring_gap_mm = {value}")
        path = tmp_path / f"{name}.toml"
        path.write_text(text)
        with pytest.raises(SceneError, match="ring_gap_mm"):
            load_scene(path)


@pytest.fixture(scope="module")
def pushed():
    """The 2 x 2 packed lattice at +30 mT (the flowers' lobes pushed into the neighbours),
    balanced preset, from rest: with cell contact and without."""
    scene = _small(load_scene("metamaterial-packed"))
    field = np.array([0.0, 0.03, 0.0])
    out = {}
    for label, s in (("with", scene), ("without", _without_contact(scene))):
        built = build(s, "balanced")
        solver = PlanarStaticSolver(built, "newton")
        out[label] = (built, solver, solver.solve(field))
    return out


def _deepest_overlap_m(newton, q) -> float:
    """The deepest corner of one box inside another, over every box pair of different rings
    or of one ring that the contact considers (bond-excluded pairs included)."""
    from magbots.statics_problem import CellContact

    outlines = newton.outlines
    corner, face = outlines.candidates(q, newton.box_pairs, 0.0)
    depth = 0.0
    if len(corner):
        depth = max(depth, -float(np.min(CellContact(outlines, corner, face).values(q))))
    return depth


def test_packed_lattice_pushed_together_stays_apart_with_contact(pushed):
    """+30 mT on the packed lattice: without contact neighbouring rings' cells pass about
    0.1 mm into each other (beyond their 0.1 mm gap); with it the converged, stable solve
    leaves no overlap beyond the solve's gap tolerance (1e-9 m) among the pairs it
    considers, stores less strain energy than the free rings (the neighbours hold the lobes
    back) and carries contact force."""
    from magbots import measure
    from magbots.statics_planar import GAP_TOLERANCE_M

    built, solver, result = pushed["with"]
    assert result.converged and result.method == "newton", result.warnings
    sol = solver.energy_newton.last
    assert sol.converged and sol.stable and sol.stationarity_Nm <= 10 * solver.energy_newton._force_tol
    assert np.sum(sol.lam > 0.0) > 0
    q = solver.data.qpos.copy()
    assert _deepest_overlap_m(solver.energy_newton, q) <= 2 * GAP_TOLERANCE_M
    assert solver.closure_gap_m() < 1e-9
    fbuilt, fsolver, fresult = pushed["without"]
    assert fresult.converged
    probe = solver.energy_newton  # the same geometry, with the contact's box pairs
    assert _deepest_overlap_m(probe, fsolver.data.qpos.copy()) > 5e-5  # 0.1 mm measured
    assert measure.energies(built, solver.data).strain_J < measure.energies(fbuilt, fsolver.data).strain_J


def test_contact_solve_reports_a_cut_budget_as_not_converged(pushed):
    """A contact solve stopped early (3 Newton iterations from rest at +30 mT) says so and
    leaves the state where it started: the converged flag is not a default."""
    built, _, _ = pushed["with"]
    solver = PlanarStaticSolver(built, "newton")
    start = solver.data.qpos.copy()
    result = solver.solve(np.array([0.0, 0.03, 0.0]), max_steps=3)
    assert not result.converged and result.warnings
    np.testing.assert_array_equal(solver.data.qpos, start)


def _packed_solver_counting_solves(energy_solves) -> tuple[PlanarStaticSolver, list]:
    """A balanced metamaterial-packed newton solver whose energy solves are recorded
    (conftest.energy_solves: field along y in T, converged, Newton iterations, turn), one
    per field step."""
    solver = PlanarStaticSolver(build(load_scene("metamaterial-packed"), "balanced"), "newton")
    return solver, energy_solves(solver)


def test_a_lattice_failure_is_reported_without_the_slow_fallback():
    """method "auto" on the 4 x 4 packed lattice (1056 coordinates, over
    statics_planar.FALLBACK_MAX_COORDINATES): an energy Newton stopped early (3 iterations
    from rest at +30 mT) is reported as not converged, with the reason and a warning that
    names the fallback left out, and the state is where the solve started; the
    finite-difference Newton and relaxation path (minutes to hours at this size) is not
    entered."""
    from magbots import statics_planar

    solver = PlanarStaticSolver(build(load_scene("metamaterial-packed"), "fast"), "auto")
    assert solver.model.nv >= statics_planar.FALLBACK_MAX_COORDINATES
    start = solver.data.qpos.copy()
    entered = []
    solver._fallback_solve = lambda *a, **k: entered.append(a)  # would take minutes
    result = solver.solve(np.array([0.0, 0.03, 0.0]), max_steps=3)
    assert not result.converged and result.method == "newton" and result.fallback is None
    assert not entered
    assert any("FALLBACK_MAX_COORDINATES" in w for w in result.warnings), result.warnings
    np.testing.assert_array_equal(solver.data.qpos, start)


def test_packed_lattice_presses_into_its_neighbours_in_one_sub_step(energy_solves):
    """From rest to +5 mT (one 5 mT field step) the 4 x 4 packed rings press into each
    other at 2400 candidate corners. With the blocking contact cutting each Newton step to
    the nearest of those kinks (statics_planar.BLOCKING_CUT_MIN = 0, the chains' rule) the
    steps shrank to 1e-5 - 1e-10 of Newton's, the inner solve stalled at 60 iterations and
    the solve had to restart in 2.5 mT sub-steps (26 CPU s lost); with the 1e-2 floor the
    first attempt converges, to a stable state with the cells apart."""
    from magbots import statics_planar

    solver, attempts = _packed_solver_counting_solves(energy_solves)
    result = solver.solve(np.array([0.0, 0.005, 0.0]))
    assert result.converged and result.method == "newton", result.warnings
    assert statics_planar.BLOCKING_CUT_MIN == 1e-2
    assert [(b, ok) for b, ok, _, _ in attempts] == [(0.005, True)]  # no failed attempt, no sub-steps
    assert solver.energy_newton.last.penetration_m <= statics_planar.GAP_TOLERANCE_M


def test_packed_lattice_reaches_10_mT_in_one_sub_step_with_damped_passes(energy_solves):
    """From rest to +10 mT (statics_planar.CONTACT_FIELD_STEP_T) in one field step: the
    lattice's contact passes are damped (statics_contact._model_passes), so they do not
    cycle on the hundreds of kinks and the solve converges in few Newton iterations
    (measured 67 in this step's two solves, the held and the turned one, 77 before the
    face-end fix; with the undamped passes of the chains, statics_contact._undamped_passes,
    128 before it: they cycle and the line search cuts the plain step to 1e-4 - 1e-6)."""
    from magbots import statics_planar

    solver, attempts = _packed_solver_counting_solves(energy_solves)
    result = solver.solve(np.array([0.0, 0.01, 0.0]))
    assert result.converged and result.method == "newton", result.warnings
    assert statics_planar.CONTACT_FIELD_STEP_T == 0.01
    assert [(b, ok) for b, ok, _, _ in attempts] == [(0.01, True)]
    assert attempts[0][2] < 100, attempts
    assert solver.energy_newton.last.stable


def test_packed_lattice_from_rest_to_minus_40_mT(energy_solves):
    """The slowest of the headline solves (README; docs/metamaterials.md "Speed", the issue's
    10 s for one solve from rest): the 4 x 4 packed lattice on its FE joints from rest to
    -40 mT at balanced. Converged by the energy Newton, stable, at the sweep's state (area
    ratio 0.65151, strain energy 13.072 mJ; to 0.03 % and 0.1 %, room for a neighbouring
    contact state), only the last field step turning, in 156 Newton iterations over its
    field steps as measured (175 allowed: 188 when the failing -30 mT step ran its 25
    multiplier updates to the end instead of stopping where their rate could not reach the
    gap tolerance, statics_contact._creeps; 261 with the jump restarted from its start, 358
    at 4ac4d47; the 10 mT path fails at -30 mT and 2.5 mT steps go on from -20 mT)."""
    from magbots import measure, measure_2d

    solver, attempts = _packed_solver_counting_solves(energy_solves)
    result = solver.solve(np.array([0.0, -0.04, 0.0]))
    assert result.converged and result.method == "newton", result.warnings
    assert solver.energy_newton.last.stable
    assert measure_2d.area_ratio(solver.built, solver.data) == pytest.approx(0.65151, abs=2e-4)
    assert measure.energies(solver.built, solver.data).strain_J == pytest.approx(13.072e-3, rel=1e-3)
    assert [turn for _, _, _, turn in attempts] == [False] * (len(attempts) - 1) + [True]
    assert sum(its for _, _, its, _ in attempts) <= 175, attempts


def test_packed_lattice_at_the_fast_preset_from_rest_to_minus_40_mT():
    """At the fast preset the last 10 mT step (-30 to -40 mT) stalled: its inner solves at the
    loose (inexact) tolerance took 0-1 Newton iterations while the multipliers changed, the
    violation stayed at 7e-8 m (gap tolerance 1e-9 m) for 17 updates, and the solve was
    reported not converged (area 1.0, the start). At the final penalty a stalled update now
    makes the inner solves exact: converged, at the close-packed X (area 0.650)."""
    from magbots import api, measure_2d

    built, solver = api._solver("metamaterial-packed", "fast")
    result = solver.solve(np.array([0.0, -0.04, 0.0]))
    assert result.converged and result.method == "newton", result.warnings
    assert measure_2d.area_ratio(built, solver.data) == pytest.approx(0.650, abs=2e-3)


@pytest.mark.parametrize(("violation", "previous", "left", "creeps"), [
    (5e-7, 1e-6, 25, False),  # halving: 5e-7 x 2^-25 = 1.5e-14 m
    (9.5e-8, 1e-7, 20, True),  # 0.95 a update: 9.5e-8 x 0.95^20 = 3.4e-8 m
    (9.5e-8, 1e-7, 0, True),  # no update left
    (1e-10, 1e-7, 0, False),  # already below the tolerance
    (1.1e-7, 1e-7, 25, True),  # rising
    (1e-7, math.inf, 25, False),  # the first update: no rate yet
    (1.02e-9, 1.02e-9, 20, False),  # stalled, but within 10 x the tolerance: may resolve
])
def test_the_multipliers_creep_test(violation, previous, left, creeps):
    from magbots.statics_contact import _creeps

    assert _creeps(violation, previous, 1e-9, left) is creeps


def test_bond_excluded_overlap_is_measured_between_rings_only():
    """bench planar_statics' bond-excluded overlap: 0 for a ring (its own joint neighbours
    overlap by construction and are left out) and for the flat 2 x 2 lattice; positive once
    -20 mT turns the 2 x 2's rings into each other about their bonds (docs/metamaterials.md
    "Overlap": measured 0.2554 mm, as on the 4 x 4; the deepest corner of those boxes inside
    a face is only 0.032 mm: a wedge about the pivot)."""
    from magbots.bench.planar_statics import _bond_excluded_depth_mm

    ring = build(load_scene("ring-outside"), "balanced")
    ring_solver = PlanarStaticSolver(ring, "newton")
    assert ring_solver.solve(np.array([0.0, -0.04, 0.0])).converged
    assert _bond_excluded_depth_mm(ring_solver.model, ring_solver.data) == 0.0
    built = build(_small(load_scene("metamaterial-packed")), "balanced")
    solver = PlanarStaticSolver(built, "newton")
    assert _bond_excluded_depth_mm(solver.model, solver.data) == 0.0
    assert solver.solve(np.array([0.0, -0.02, 0.0])).converged
    depth = _bond_excluded_depth_mm(solver.model, solver.data)
    assert 0.2 < depth < 0.3, depth


def test_bond_contact_keeps_the_rings_apart_at_their_bonds():
    """``lattice.bond_contact = true``: no exclusions at the bonds, so the 2 x 2's boxes that
    turned 0.2554 mm into each other at -20 mT (above) meet in contact instead: converged,
    MuJoCo's deepest distance between any two cells of different rings under 1 um, and the
    area larger (the bonded corners no longer pass through each other; measured 0.6890 ->
    0.7015, strain energy 2.865 -> 2.987 mJ)."""
    import mujoco

    from magbots import measure_2d

    results = {}
    for contact in (False, True):
        built = build(_small(load_scene("metamaterial-packed"), bond_contact=contact), "balanced")
        assert (built.model.nexclude > 0) if not contact else True
        solver = PlanarStaticSolver(built, "newton")
        result = solver.solve(np.array([0.0, -0.02, 0.0]))
        assert result.converged, result.warnings
        mujoco.mj_forward(solver.model, solver.data)
        d = solver.data
        results[contact] = (measure_2d.area_ratio(built, d),
                            -min([d.contact[k].dist for k in range(d.ncon)] + [0.0]))
    assert results[True][1] < 1e-6
    assert results[True][0] > results[False][0]


def test_bond_contact_is_for_packed_lattices():
    from magbots.design import Lattice
    from magbots.errors import InputError

    with pytest.raises(InputError, match=r"lattice\.bond_contact"):
        Lattice(rows=2, cols=2, spacing="spaced", bond_contact=True)
    with pytest.raises(InputError, match=r"lattice\.bond_contact"):
        Lattice(rows=2, cols=2, bond_contact=1)
