"""Field profiles: shapes, periods, phases, validation, the paper-profile registry."""

from __future__ import annotations

import math

import numpy as np
import pytest

from magbots.errors import InputError
from magbots.profiles import (
    CRAWLERS,
    PAPER_PROFILES,
    ConstantField,
    CrawlerCycle,
    SwimmerCycle,
    paper_profile,
    register_paper_profile,
)


def test_constant_field_is_a_3_vector_in_tesla():
    f = ConstantField(12.5, axis="x")
    assert np.array_equal(f.value(3.0), [12.5e-3, 0.0, 0.0])
    assert math.isinf(f.period_s) and f.phase(1.0) == 0.0
    assert ConstantField(-4.0).value(0.0)[2] == pytest.approx(-4e-3)


def test_crawler_cycle_shape():
    c = CrawlerCycle(peak_mT=28.0, frequency_hz=2.0)
    assert c.period_s == 0.5
    assert c.scalar_mT(0.0) == 0.0
    assert c.scalar_mT(0.25 * c.storage_share) == pytest.approx(14.0)  # half way up the ramp (T = 0.5 s)
    assert c.scalar_mT(c.storage_share * c.period_s) == pytest.approx(28.0)  # the peak
    t_rec = (c.storage_share + c.moving_share + 0.5 * c.recovery_share) * c.period_s
    assert c.scalar_mT(t_rec) == pytest.approx(-c.recovery_mT)
    assert c.phase_name(t_rec) == "recovery" and c.phase_name(0.01) == "storage"
    assert c.phase_name(0.99 * c.period_s) == "rest" and c.scalar_mT(0.99 * c.period_s) == 0.0
    # periodic, and its largest |B| is the peak
    assert c.scalar_mT(0.1) == pytest.approx(c.scalar_mT(0.1 + 3 * c.period_s))
    assert c.peak_abs_mT == pytest.approx(28.0, rel=1e-3)
    # continuous: no jump bigger than the steepest ramp allows
    t = np.linspace(0, 2 * c.period_s, 20001)
    b = c.samples_mT(t)
    assert np.max(np.abs(np.diff(b))) < 28.0 / (c.moving_share * c.period_s) * (t[1] - t[0]) * 1.01 + 1e-9


def test_crawler_cycle_sign_and_reverse():
    c = CrawlerCycle(peak_mT=10.0, sign=-1)
    assert c.scalar_mT(0.5) == pytest.approx(-10.0)
    r = c.reversed()
    t = np.linspace(0, 1, 101)
    assert np.allclose(r.samples_mT(t), -c.samples_mT(t))


@pytest.mark.parametrize(
    "kwargs, field",
    [
        ({"peak_mT": -1.0}, "peak_mT"),
        ({"peak_mT": float("nan")}, "peak_mT"),
        ({"frequency_hz": 0.0}, "frequency_hz"),
        (
            {"storage_share": 0.7, "moving_share": 0.3, "recovery_share": 0.2},
            "storage_share + moving_share + recovery_share",
        ),
        ({"axis": "y"}, "axis"),
        ({"sign": 2}, "sign"),
    ],
)
def test_crawler_cycle_validation(kwargs, field):
    with pytest.raises(InputError) as e:
        CrawlerCycle(**kwargs)
    assert e.value.field == field and "allowed" in str(e.value)


def test_swimmer_cycle_phases():
    s = SwimmerCycle(thrust_mT=15.0, power_mT=40.0)
    assert s.period_s == pytest.approx(0.35) and s.cycles == 7
    assert s.duration_s == pytest.approx(2.45)
    mid_neg = 0.5 * s.negative_thrust_share * s.period_s
    mid_pos = (s.negative_thrust_share + 0.5 * s.positive_thrust_share) * s.period_s
    mid_glide = (1 - 0.5 * s.glide_share) * s.period_s
    assert s.phase_name(mid_neg) == "negative_thrust" and s.scalar_mT(mid_neg) == pytest.approx(15.0)
    assert s.phase_name(mid_pos) == "positive_thrust" and s.scalar_mT(mid_pos) == pytest.approx(-40.0)
    assert s.phase_name(mid_glide) == "glide" and s.scalar_mT(mid_glide) == 0.0
    assert s.value(mid_pos + 2 * s.period_s)[2] == pytest.approx(-40e-3)
    with pytest.raises(InputError):
        SwimmerCycle(negative_thrust_share=0.6, positive_thrust_share=0.6)
    with pytest.raises(InputError):
        SwimmerCycle(cycles=0)


def test_paper_profile_registry():
    c = paper_profile("crawler")
    assert isinstance(c, CrawlerCycle) and c.peak_mT == 28.0
    assert c.sign == CRAWLERS["crawler"].storage_sign
    assert paper_profile("crawler", peak_mT=12.0).peak_mT == 12.0
    with pytest.raises(InputError, match="crawler"):
        paper_profile("eight-cell")
    register_paper_profile("test-only-scene", lambda **kw: ConstantField(1.0))
    try:
        assert paper_profile("test-only-scene").value(0)[2] == pytest.approx(1e-3)
    finally:
        PAPER_PROFILES.pop("test-only-scene")


def test_profiles_command_writes_a_png(tmp_path):
    from magbots import cli

    out = tmp_path / "profiles.png"
    assert cli.main(["profiles", "-o", str(out)]) == 0
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no temp file left
