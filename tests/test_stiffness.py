"""Effective stiffness by platen compression (magbots.stiffness): the reaction's work equals
the elastic energy stored, the reading converges as the strain shrinks and with the
discretization, and bad strains are refused."""

from __future__ import annotations

import itertools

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
