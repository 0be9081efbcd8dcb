"""The straight-bar check of issue 10: a bar of cells and films compressed along its axis
in the FE reference against E A / L (magbots.reference.axial).

The reduced model's segments are rigid, so this is the continuum's number that the 2D
stiffness readings are put beside (magbots.stiffness.axial_limit_kPa)."""

from __future__ import annotations

import math

import pytest

pytest.importorskip("skfem")

from magbots.errors import InputError
from magbots.reference import axial
from magbots.reference.material import beam_modulus_Pa

G_C = 164e3


@pytest.mark.parametrize("plane", ["plane-stress", "plane-strain"])
def test_one_cell_is_a_homogeneous_bar(plane):
    """Protects the platens, the reaction's sign and the strain bookkeeping: one cell
    compressed by 0.25 % reads E' (the plane's beam modulus) to the neo-Hookean
    nonlinearity, O(strain) (plane stress, incompressible: P = G (lambda^-2 - lambda), to 1e-6)."""
    r = axial.compress(axial.bar(1), 0.0025, plane)
    assert r.converged and r.force_N > 0
    assert r.modulus_Pa == pytest.approx(beam_modulus_Pa(G_C, plane), rel=2 * r.strain)
    assert r.series_modulus_Pa == pytest.approx(beam_modulus_Pa(G_C, plane), rel=1e-12)
    if plane == "plane-stress":
        lam = 1.0 - r.strain
        assert r.force_N == pytest.approx(G_C * (lam**-2 - lam) * r.area_m2, rel=1e-6)


def test_a_side_of_the_rings_is_its_cells_in_series():
    """Protects the reading the 2D stiffness command's axial limit rests on: the rings' side
    (2 cells, an A joint, its film outside) in compression is E A / L of its cells within
    1.5 %: the touching faces carry the load through the contact, the film patches (E_f T_f
    beside E_c T_c on half the length) add ~0.9 % (measured 0.50 %, 0.92 % refined x2), and
    the reading is linear (half the strain within 0.5 %). It fails if the contact let the
    faces pass or the film alone carried the load (as across an S joint's gap: 0.47)."""
    side = axial.compress(axial.bar(2, "A", -1), 0.0025)
    assert side.converged, side.warnings
    assert side.modulus_Pa / side.series_modulus_Pa == pytest.approx(1.0, abs=0.015)
    assert side.modulus_Pa >= side.series_modulus_Pa * (1.0 - 2 * side.strain)
    half = axial.compress(axial.bar(2, "A", -1), 0.00125)
    assert half.modulus_Pa == pytest.approx(side.modulus_Pa, rel=0.005)
    s_bar = axial.compress(axial.bar(2, "S", 1), 0.0025)
    assert s_bar.converged and s_bar.modulus_Pa < 0.6 * s_bar.series_modulus_Pa


def test_the_ring_limit_is_two_sides_in_parallel():
    """2 E T_c / side, exactly (the formula the stiffness command uses)."""
    assert axial.ring_axial_limit_Pa(492e3, 2e-3, 30e-3) == pytest.approx(65.6e3, rel=1e-12)


@pytest.mark.parametrize("strain", [0.0, -0.01, 0.2, math.nan])
def test_bad_strain_is_refused(strain):
    with pytest.raises(InputError, match="strain"):
        axial.compress(axial.bar(1), strain)


def test_bad_cell_count_is_refused():
    with pytest.raises(InputError, match="n_cells"):
        axial.bar(0)


def test_the_table_command(capsys):
    """``python -m magbots.reference.axial --json``: four bars, no NaN, the ring's limit from
    the FE side within 1 % of the formula's 65.6 kPa; a bad strain is one line, exit 2."""
    import json

    assert axial.main(["--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert len(out["bars"]) == 4 and all(b["converged"] for b in out["bars"])
    assert out["ring_axial_limit_kPa"] == pytest.approx(65.6, rel=0.01)
    assert axial.main(["--strain", "0.5"]) == 2
    err = capsys.readouterr().err.strip()
    assert "strain" in err and len(err.splitlines()) == 1
