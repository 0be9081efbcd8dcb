"""Effective stiffness by platen compression (magbots.stiffness): the reaction's work equals
the elastic energy stored, the reading converges as the strain shrinks and with the
discretization, and bad strains are refused."""

from __future__ import annotations

import dataclasses
import itertools

import numpy as np
import pytest

from magbots.errors import InputError
from magbots.physics import build
from magbots.scene import load_scene
from magbots.stiffness import check_strain, compress


@pytest.fixture(scope="module")
def fast_ring():
    return build(load_scene("ring-outside"), "fast")


def test_work_equals_stored_energy_and_strain_convergence(fast_ring):
    """In the star at -10 mT: the platens' work (trapezoid over the ramp) equals the change
    of total energy (strain - m . B) to 2 %; halving the strain moves the stiffness by less
    than 10 % at the default strain, and by less each time it is halved again (it converges)."""
    readings = []
    for strain in (0.005, 0.0025, 0.00125):
        c = compress(fast_ring, -10.0, "x", strain)
        assert c.converged, c.warnings
        assert c.force_N > 0 and c.stiffness_kPa > 0
        assert c.work_J == pytest.approx(c.energy_change_J, rel=0.02)
        readings.append(c.stiffness_kPa)
    steps = [abs(b - a) for a, b in itertools.pairwise(readings)]
    assert steps[1] < steps[0]
    assert steps[1] / readings[2] < 0.1


def test_discretization_convergence():
    """fast (4 segments per cell) and balanced (8) agree within 15 % at -10 mT."""
    fast = compress(build(load_scene("ring-outside"), "fast"), -10.0, "x", 0.0025)
    balanced = compress(build(load_scene("ring-outside"), "balanced"), -10.0, "x", 0.0025)
    assert fast.converged and balanced.converged
    assert balanced.stiffness_kPa == pytest.approx(fast.stiffness_kPa, rel=0.15)


def test_symmetric_axes_agree(fast_ring):
    """The star is four-fold symmetric: compressions along x and along y agree."""
    x = compress(fast_ring, -10.0, "x", 0.0025)
    y = compress(fast_ring, -10.0, "y", 0.0025)
    assert y.stiffness_kPa == pytest.approx(x.stiffness_kPa, rel=0.05)


@pytest.mark.parametrize("strain", [0.0, -0.01, 0.2, float("nan")])
def test_bad_strain(strain):
    with pytest.raises(InputError):
        check_strain(strain)


def test_open_chain_refused():
    with pytest.raises(InputError):
        compress(build(load_scene("four-cell-sas"), "fast"), 5.0)


def test_flower_is_softer_than_star(fast_ring):
    """At +10 mT (flower: the corners folded open) the ring is far softer than the star at
    -10 mT (its folds closing): the compression acts on open film folds."""
    flower = compress(fast_ring, 10.0, "x", 0.0025)
    star = compress(fast_ring, -10.0, "x", 0.0025)
    assert flower.converged and star.converged
    assert flower.work_J == pytest.approx(flower.energy_change_J, rel=0.02)
    assert 0 < flower.stiffness_kPa < 0.5 * star.stiffness_kPa


def _packed_2x2(gap_m: float):
    scene = load_scene("metamaterial-packed")
    lattice = dataclasses.replace(scene.structure.lattice, rows=2, cols=2, ring_gap_m=gap_m)
    return dataclasses.replace(scene, structure=dataclasses.replace(scene.structure, lattice=lattice))


def test_platens_push_every_ring_they_reach():
    """The platens are unilateral: on a 2 x 2 packed lattice at -10 mT the two rings of a
    column reach their platen 0.6 um (ring gap 0.01 mm) or 2.8 um (0.05 mm) apart, beyond the
    1 um touch tolerance in the second case. Both rings must be pushed either way, so that
    the reading does not depend on the gap (it halved, 3.40 -> 1.62 kPa, when only the
    first-touching ring was held and the other passed through the platen), and the work
    still equals the energy stored."""
    readings = {}
    for gap in (1e-5, 5e-5):
        built = build(_packed_2x2(gap), "fast")
        c = compress(built, -10.0, "x", 0.0025)
        assert c.converged, c.warnings
        assert c.work_J == pytest.approx(c.energy_change_J, rel=0.02)
        readings[gap] = c.stiffness_kPa
    assert readings[5e-5] == pytest.approx(readings[1e-5], rel=0.05)


def test_report_flags_work_that_does_not_match_the_energy(fast_ring, monkeypatch):
    """A compression whose platen work and stored energy disagree (a jump on the way) is
    reported with a warning, not silently."""
    from magbots import stiffness

    def fake(built, field_mT, axis, strain, solver=None, unload=False):
        return stiffness.Compression(strain, 1e-3, 1.0, 1.0, True, [], 0.03, 2e-6, -1e-6)

    monkeypatch.setattr(stiffness, "compress", fake)
    report = stiffness.stiffness_report(fast_ring, -10.0, "x", 0.0025)
    assert any("work and the energy stored differ" in w for w in report["warnings"])
    monkeypatch.setattr(stiffness, "compress", lambda b, f, a, s, solver=None, unload=False:
                        stiffness.Compression(s, 1e-3, 1.0, 1.0, True, [], 0.03, 2e-6, 2.01e-6))
    report = stiffness.stiffness_report(fast_ring, -10.0, "x", 0.0025)
    assert not any("work and the energy stored differ" in w for w in report["warnings"])


def test_a_failed_balance_stops_the_ramp_and_is_flagged(fast_ring):
    """When a compression step's balance fails, the reading is the last balanced step's,
    finite, flagged not converged with a warning naming the strain (not stale multipliers)."""
    import numpy as np

    from magbots.statics_planar import PlanarStaticSolver

    solver = PlanarStaticSolver(fast_ring)
    real, calls = solver.solve, []

    def failing(field_T):
        r = real(field_T)
        calls.append(1)
        if len(calls) == 4:  # the base solve, two ramp steps, then a failure
            r = dataclasses.replace(r, converged=False)
        return r

    solver.solve = failing
    c = compress(fast_ring, -10.0, "x", 0.0025, solver)
    assert not c.converged
    assert any("balance failed at strain" in w for w in c.warnings)
    assert np.isfinite(c.stiffness_kPa) and c.stiffness_kPa > 0
    good = compress(fast_ring, -10.0, "x", 0.0025 / 2)
    assert c.stiffness_kPa == pytest.approx(good.stiffness_kPa, rel=0.05)


def test_a_metastable_start_is_replaced_by_the_state_the_compression_finds(fast_ring):
    """In the close-packed X (-30 mT) the equilibrium solved cold is one of several nearby
    contact states: the first compression releases it into a lower one (the platens' work
    and the stored energy then disagree by over 100 %). The report measures from the state
    the structure settles in when the platens are withdrawn, says so, and its work equals
    its energy change."""
    from magbots.stiffness import stiffness_report

    report = stiffness_report(fast_ring, -30.0, "x", 0.0025)
    assert report["converged"], report["warnings"]
    assert any("metastable" in w for w in report["warnings"])
    assert report["work_mJ"] == pytest.approx(report["energy_change_mJ"], rel=0.05)


def test_axial_limit_is_the_cells_sides_in_series_and_parallel(fast_ring):
    """2 E T_c / side for a square ring (E = 3 G_c, side 2 x 15 mm; tests/test_reference_axial.py
    checks the FE bar against E A / L), and the same for a 4 x 4 lattice (4 rows of 2 sides in
    parallel, 4 rings in series over 4 x the extent)."""
    from magbots.stiffness import axial_limit_kPa

    limit = 2 * 3 * 164e3 * 2e-3 / 30e-3 / 1e3
    assert axial_limit_kPa(fast_ring, "x") == pytest.approx(limit, rel=1e-9)
    assert axial_limit_kPa(fast_ring, "y") == pytest.approx(limit, rel=1e-9)
    lattice = build(load_scene("metamaterial-packed"), "fast")
    assert axial_limit_kPa(lattice, "x") == pytest.approx(limit, rel=1e-6)


def test_a_reading_beyond_the_cells_axial_stiffness_is_flagged(fast_ring):
    """The flat square at 0 mT reads as stiff as its hinges (its sides stand in line with the
    platens, rigid along their axis): above 10 % of the axial limit, so it is flagged; the
    star at -10 mT (a few kPa) is not."""
    from magbots.stiffness import stiffness_report

    flat = stiffness_report(fast_ring, 0.0, "x", 0.0025)
    assert flat["effective_stiffness_kPa"] > 0.1 * flat["axial_limit_kPa"]
    assert any("axial compliance" in w for w in flat["warnings"]), flat["warnings"]
    star = stiffness_report(fast_ring, -10.0, "x", 0.0025)
    assert star["effective_stiffness_kPa"] < 0.1 * star["axial_limit_kPa"]
    assert not any("axial compliance" in w for w in star["warnings"]), star["warnings"]


def test_the_work_identity_holds_with_the_fixed_point_interaction():
    """ring-inside's X at -40 mT (fast): the interaction is a load refreshed to a fixed point
    (the surface-charge force, not the gradient of energy_J's volume quadrature), so the
    stored energy counts it as the work done against that force along the compression.
    The platens' work and that energy change agree within 2 % (measured 0.16 %); counted
    by energy_J, as before, they differed by 104 % and the reading was flagged."""
    pytest.importorskip("magpylib")
    from magbots.stiffness import stiffness_report

    built = build(load_scene("ring-inside"), "fast")
    report = stiffness_report(built, -40.0, "x", 0.0025)
    assert report["converged"], report["warnings"]
    assert report["work_mJ"] == pytest.approx(report["energy_change_mJ"], rel=0.02)
    assert not any("work and the energy stored differ" in w for w in report["warnings"])


def test_a_reading_with_no_balanced_step_is_null(fast_ring, monkeypatch):
    """A compression whose first ramp step fails has no reading: null in the JSON (never
    NaN or a 0 kPa that looks like one), and no strain-check ratio."""
    import json
    import math

    from magbots import stiffness

    monkeypatch.setattr(stiffness, "compress", lambda b, f, a, s, solver=None, unload=False:
                        stiffness.Compression(s, 0.0, 0.0, math.nan, False, ["failed"], 0.03, 0.0, 1e-9))
    report = stiffness.stiffness_report(fast_ring, -10.0, "x", 0.0025)
    assert report["effective_stiffness_kPa"] is None and not report["converged"]
    assert report["strain_check"]["effective_stiffness_kPa"] is None
    assert report["strain_check"]["relative_difference"] is None
    json.dumps(report, allow_nan=False)


def test_holding_no_points_leaves_a_closure_jacobian_of_the_right_shape(fast_ring):
    """A platen that let go of every corner holds an empty set: the finite-difference path's
    constraint Jacobian is (closures, nv), not a crash (it raised in numpy's vstack)."""
    from magbots.statics_planar import PlanarStaticSolver

    solver = PlanarStaticSolver(fast_ring)
    solver.hold_points([], 0, np.zeros(0))
    gaps, jac = solver._closure()
    assert jac.shape == (len(gaps), solver.model.nv)
