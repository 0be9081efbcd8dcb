"""The crawler rollout: forward motion under the paper cycle, the CLI's JSON contract, the
instability report."""

from __future__ import annotations

import json

import numpy as np
import pytest

from magbots import cli
from magbots.locomotion import Rollout, apply_joint_damping, control_substeps, crawl
from magbots.physics.builder import build
from magbots.presets import get_preset
from magbots.profiles import ConstantField, CrawlerCycle
from magbots.scene import load_scene

#: SPEC 2.3: translational strain per cycle at a 28 mT peak (distance / 60 mm)
PAPER_STRAIN_PER_CYCLE = 0.10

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
    # SPEC 2.3: 10 % per cycle at 28 mT. The calibration (locomotion.py) reaches 11.0 %; the
    # band is the paper's value +/-15 %, tight enough to catch the gait's physics changing:
    # the substrate's friction x0.6 gives 8.2 %.
    assert PAPER_STRAIN_PER_CYCLE * 0.85 < fwd["strain_per_cycle"] < PAPER_STRAIN_PER_CYCLE * 1.15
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


def test_video_of_a_scene_and_of_an_env_id(tmp_path, gl):
    from magbots.commands.video import render_scene_video, scene_of
    from magbots.errors import InputError

    assert scene_of("magbots/Crawler-v0") == "crawler"
    with pytest.raises(InputError, match="paper profile"):
        render_scene_video("eight-cell", str(tmp_path / "x.mp4"), seconds=0.1)
    summary = render_scene_video(
        "magbots/Crawler-v0",
        str(tmp_path / "c.mp4"),
        seconds=0.2,
        width=160,
        height=120,
        preset="fast",
    )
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


def test_the_fine_step_gait_crawls_like_the_paper_and_its_spread_is_bounded():
    """Where the integrator's numerical damping no longer shapes the gait (8 segments,
    dt = 6.25e-5 s), the crawler under the default elastomer loss time still crawls like the
    paper (10 % per cycle +/-15 %), and tiny perturbations of the field (1e-6 relative, the
    size of rounding in a profile) spread the two-cycle strain by less than 10 % of it
    (measured 3.6 %; at the former loss time 3e-4 s the spread was 16 %: the gait had no
    converged value, see locomotion.DEFAULT_DAMPING_TIME_S). A gait at fine steps is not
    smooth in its inputs (contact switching): the spread is the bound asserted, not a
    derivative."""
    from magbots.locomotion import DEFAULT_DAMPING_TIME_S

    strains = [float(np.mean(_fine_step_cycles(DEFAULT_DAMPING_TIME_S, rel))) for rel in (0.0, 1e-6, -1e-6)]
    for strain in strains:
        assert PAPER_STRAIN_PER_CYCLE * 0.85 < strain < PAPER_STRAIN_PER_CYCLE * 1.15, strains
    assert (max(strains) - min(strains)) / np.mean(strains) < 0.10, strains
