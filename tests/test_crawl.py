"""The crawler rollout: forward motion under the paper cycle, the CLI's JSON contract, the
instability report."""

from __future__ import annotations

import json

import numpy as np
import pytest

from magbots import cli
from magbots.physics.builder import build
from magbots.locomotion import Rollout, apply_joint_damping, control_substeps, crawl
from magbots.presets import get_preset
from magbots.profiles import ConstantField, CrawlerCycle
from magbots.scene import load_scene

CONTRACT_KEYS = {
    "strain_per_cycle",
    "strain_each_cycle",
    "displacement_mm",
    "speed_mm_s",
    "speed_bl_s",
    "cycles",
    "warnings",
}


@pytest.fixture(scope="module")
def forward_and_reverse():
    # The calibrated preset ("balanced", the scene's own); "fast" crawls ~20 % further.
    fwd = crawl("crawler", peak_mT=28.0, cycles=2)
    rev = crawl("crawler", peak_mT=28.0, cycles=2, reverse=True)
    return fwd, rev


def test_crawler_moves_forward_near_the_paper_reference(forward_and_reverse):
    fwd, _ = forward_and_reverse
    assert fwd["completed"] and fwd["warnings"] == []
    # SPEC 2.3: 10 % per cycle at 28 mT; the calibration reaches it within a few %, the
    # test keeps the 30 % band.
    assert 0.07 < fwd["strain_per_cycle"] < 0.13
    assert fwd["displacement_mm"] == pytest.approx(fwd["strain_per_cycle"] * 60.0 * 2, rel=1e-9)
    assert fwd["speed_mm_s"] == pytest.approx(fwd["displacement_mm"] / 2.0, rel=1e-9)
    assert fwd["speed_bl_s"] == pytest.approx(fwd["speed_mm_s"] / 60.0, rel=1e-9)
    assert fwd["com_dx_mm"] == pytest.approx(fwd["forward_x"] * fwd["displacement_mm"])
    # The cycles add up to the whole run.
    assert len(fwd["strain_each_cycle"]) == 2
    assert sum(fwd["strain_each_cycle"]) == pytest.approx(2 * fwd["strain_per_cycle"], rel=1e-9)


def test_crawler_is_one_way(forward_and_reverse):
    fwd, rev = forward_and_reverse
    assert abs(rev["strain_per_cycle"]) < 0.2 * fwd["strain_per_cycle"]


def test_crawl_cli_json_contract(capsys):
    rc = cli.main(["crawl", "crawler", "--peak-mt", "28", "--cycles", "1", "--preset", "fast", "--json"])
    assert rc == 0
    out = json.loads(capsys.readouterr().out)
    assert CONTRACT_KEYS <= set(out)
    assert out["cycles"] == 1 and out["strain_per_cycle"] > 0.03 and out["warnings"] == []


def test_crawl_cli_rejects_bad_input(capsys):
    assert cli.main(["crawl", "crawler", "--peak-mt", "0", "--cycles", "1"]) == 2
    assert "--peak-mt" in capsys.readouterr().err
    assert cli.main(["crawl", "crawler", "--peak-mt", "500", "--cycles", "1"]) == 2
    assert "coil limit" in capsys.readouterr().err


def test_rollout_reports_divergence_instead_of_hiding_it():
    built = build(load_scene("crawler"), get_preset("fast").with_(integrator="Euler", timestep_s=5e-3))
    rollout = Rollout(built, control_dt_s=5e-3)
    result = rollout.run(ConstantField(200.0), 1.0)
    assert not result.completed
    assert result.warnings and any("MuJoCo" in w or "non-finite" in w for w in result.warnings)


def test_rollout_field_and_damping():
    built = build(load_scene("crawler"), "fast")
    apply_joint_damping(built, 1e-3)
    k = built.film_springs[0]
    assert built.model.dof_damping[k.index] == pytest.approx(k.stiffness_Nm_per_rad * 1e-3)
    assert all(built.model.dof_damping[i] == 0.0 for i in built.root_dofs)
    assert control_substeps(built.preset, 2e-3) == 2
    with pytest.raises(ValueError, match="multiple"):
        control_substeps(built.preset, 1.5e-3)
    rollout = Rollout(built)
    profile = CrawlerCycle(peak_mT=20.0)
    result = rollout.run(profile, 0.1)
    # the field recorded at each control step is the profile at the hold's midpoint
    t_mid = result.times_s[1:] - 0.5 * rollout.control_dt_s
    assert np.allclose(result.field_T[1:, 2], [profile.value(t)[2] for t in t_mid])


def test_video_of_a_scene_and_of_an_env_id(tmp_path):
    from magbots.commands.video import render_scene_video, scene_of
    from magbots.errors import InputError

    assert scene_of("magbots/Crawler-v0") == "crawler"
    with pytest.raises(InputError, match="paper profile"):
        render_scene_video("eight-cell", str(tmp_path / "x.mp4"), seconds=0.1)
    try:
        summary = render_scene_video(
            "magbots/Crawler-v0",
            str(tmp_path / "c.mp4"),
            seconds=0.2,
            width=160,
            height=120,
            preset="fast",
        )
    except RuntimeError as e:  # no OpenGL context on this machine
        pytest.skip(str(e))
    assert summary["completed"] and summary["frames"] >= 6
    assert (tmp_path / "c.mp4").stat().st_size > 0


def _fine_step_cycles(damping_time_s: float, rel_change: float) -> list[float]:
    from magbots.presets import PRESETS

    # 8 segments, 1/8 of balanced's step, uncompensated (Preset.damping_compensation): the
    # loss time given is the one the hinges get
    fine = PRESETS["balanced"].with_(timestep_s=6.25e-5, damping_compensation=0.0,
                                     # the box corners' contacts, with which the loss time
                                     # was chosen (with the floor's edge points the 3e-4 s
                                     # gait moved by 2.5e-6 only: docs/dynamics.md)
                                     floor_contact="shape")
    r = crawl(
        "crawler", peak_mT=28.0 * (1.0 + rel_change), cycles=2, preset=fine, damping_time_s=damping_time_s
    )
    assert r["completed"], r["warnings"]
    return r["strain_each_cycle"]


def _sensitivity(damping_time_s: float) -> float:
    """The largest relative change of a cycle's strain under a 1e-6 relative field change."""
    a = _fine_step_cycles(damping_time_s, 0.0)
    b = _fine_step_cycles(damping_time_s, 1e-6)
    return max(abs(y / x - 1.0) for x, y in zip(a, b, strict=True))


def test_the_fine_step_gait_is_far_less_sensitive_at_the_default_loss_time():
    """At timesteps where the integrator's numerical damping no longer shapes the gait (8
    segments, dt = 6.25e-5 s), a 1e-6 relative change of the field moved the second cycle's
    strain by 12 % at the former loss time, 3e-4 s, and by 2.6 % at the default, 6e-4 s (see
    locomotion.DEFAULT_DAMPING_TIME_S; a residual sensitivity the accuracy benchmark's crawler
    reference measures as its standard error)."""
    from magbots.locomotion import DEFAULT_DAMPING_TIME_S

    assert _sensitivity(DEFAULT_DAMPING_TIME_S) < 0.05
    assert _sensitivity(3e-4) > 0.08
