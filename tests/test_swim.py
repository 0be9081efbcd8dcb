"""The frog swimmer (magbots/swimming.py, ``magbots swim``, the swimmer envs): it sinks when
idle, swims up under the paper's stroke, beats its control robot as the paper's did, and
reports instability instead of hiding it."""

from __future__ import annotations

import json
import math

import gymnasium as gym
import numpy as np
import pytest

import magbots.gym  # noqa: F401  (registers the envs)
from magbots import swimming
from magbots.cli import main
from magbots.errors import InputError
from magbots.presets import get_preset
from magbots.profiles import SWIMMER_PHASES, SwimmerCycle, paper_profile
from magbots.scene import load_scene

CONTRACT_KEYS = {"displacement_mm", "duration_s", "mean_speed_mm_s", "speed_bl_s",
                 "phase_velocity_mm_s", "warnings"}


@pytest.fixture(scope="module")
def paper_runs():
    """Swimmer and control under the paper's stroke: 7 cycles in 2.45 s."""
    return swimming.compare(cycles=7)


def test_idle_swimmer_sinks_at_its_terminal_speed():
    """At zero field the swimmer sinks broadside at the speed where its net weight in water
    meets a flat plate's drag: (1 - rho_w / rho) m g = 0.5 rho_w C_d A v^2, with SPEC's
    literals (4 cells of 7.5 x 3.5 x 1 mm at 1170 kg/m3) and Hoerner's C_d = 1.2 for a plate
    broadside at Re ~ 1e3: 52.7 mm/s (measured 52.2)."""
    r = swimming.swim("frog-swimmer", cycles=2, preset="balanced", thrust_mT=0.0, power_mT=0.0)
    assert r["completed"] and r["warnings"] == []
    assert r["displacement_mm"] < 0
    volume, area = 4 * 7.5e-3 * 3.5e-3 * 1e-3, 4 * 7.5e-3 * 3.5e-3
    net_weight = (1170.0 - 1000.0) * volume * 9.81
    v_terminal = math.sqrt(net_weight / (0.5 * 1000.0 * 1.2 * area))
    assert v_terminal == pytest.approx(0.0527, rel=1e-2)
    late = r["phase_velocity_mm_s"]["glide"] * 1e-3  # the second half of the run, all at rest shape
    assert late == pytest.approx(-v_terminal, rel=0.03)


def test_swim_contract_keys_and_phases(paper_runs):
    for r in (paper_runs["swimmer"], paper_runs["control"]):
        assert CONTRACT_KEYS <= set(r)
        assert set(r["phase_velocity_mm_s"]) == set(SWIMMER_PHASES)
        assert r["duration_s"] == pytest.approx(2.45, abs=1e-9)
        assert r["completed"] and r["warnings"] == []
        assert r["mean_speed_mm_s"] == pytest.approx(r["displacement_mm"] / r["duration_s"])
        length_mm = load_scene(r["scene"]).structure.length_m * 1e3  # 31 mm
        assert r["speed_bl_s"] == pytest.approx(r["mean_speed_mm_s"] / length_mm)
        json.dumps(r, allow_nan=False)


#: SPEC 2.5, typed: after 7 cycles in 2.45 s the swimmer's displacement is 2.5x the
#: control's; negative-thrust velocities -70 mm/s (swimmer) and -155 mm/s (control)
PAPER = {"displacement_ratio": 2.5, "swimmer_negative_thrust_mm_s": -70.0,
         "control_negative_thrust_mm_s": -155.0}


def test_swimmer_beats_control_as_in_the_paper(paper_runs):
    """Against the paper's three numbers, each band a few points wider than the model's
    documented residual (swimming.py: ratio +11 %, swimmer -84.5 mm/s +21 %, control -1 %):
    the fluid's blunt drag x1.25, for one, moves the ratio to 3.8."""
    sw, ct = paper_runs["swimmer"], paper_runs["control"]
    assert swimming.REFERENCE == pytest.approx(PAPER)
    assert sw["displacement_mm"] > ct["displacement_mm"] > 0  # both swim up against their weight
    assert paper_runs["displacement_ratio"] == pytest.approx(PAPER["displacement_ratio"], rel=0.2)
    v_sw = sw["phase_velocity_mm_s"]["negative_thrust"]
    v_ct = ct["phase_velocity_mm_s"]["negative_thrust"]
    assert v_sw == pytest.approx(PAPER["swimmer_negative_thrust_mm_s"], rel=0.3)
    assert v_ct == pytest.approx(PAPER["control_negative_thrust_mm_s"], rel=0.05)
    for r in (sw, ct):  # the power stroke lifts, the recovery stroke pushes down
        assert r["phase_velocity_mm_s"]["positive_thrust"] > 0 > r["phase_velocity_mm_s"]["negative_thrust"]


def test_cli_swim_json(capsys):
    assert main(["swim", "frog-swimmer", "--cycles", "1", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert CONTRACT_KEYS <= set(out)
    assert out["cycles"] == 1 and out["duration_s"] == pytest.approx(0.35)
    assert main(["swim", "frog-swimmer-control", "--cycles", "1", "--preset", "fast"]) == 0
    assert "phase velocity" in capsys.readouterr().out


def test_cli_swim_rejects_a_land_scene_and_bad_cycles(capsys):
    assert main(["swim", "four-cell-asa", "--cycles", "1"]) == 2
    assert "fluid" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["swim", "frog-swimmer", "--cycles", "0"])


def test_swim_reports_divergence_instead_of_hiding_it():
    preset = get_preset("fast").with_(integrator="Euler", timestep_s=5e-3)
    scene = load_scene("frog-swimmer")
    r = swimming.swim(scene, cycles=1, preset=preset, control_dt_s=5e-3)
    assert not r["completed"]
    assert r["warnings"] and all(isinstance(w, str) for w in r["warnings"])


def test_paper_profile_and_validation():
    prof = paper_profile("frog-swimmer")
    assert isinstance(prof, SwimmerCycle)
    assert prof.thrust_mT == swimming.SWIMMER_THRUST_MT and prof.power_mT == swimming.SWIMMER_POWER_MT
    assert prof.cycles * prof.period_s == pytest.approx(2.45)
    assert prof.peak_abs_mT <= load_scene("frog-swimmer").field.coil_limit_mT
    with pytest.raises(InputError, match="cycles"):
        swimming.swim("frog-swimmer", cycles=0)
    with pytest.raises(InputError, match="coil limit"):
        swimming.swim("frog-swimmer", cycles=1, power_mT=250.0)


def test_swimmer_envs_sink_idle_and_follow_the_stroke():
    env = gym.make("magbots/FrogSwimmer-v0", reset_noise_scale=0.0)
    _, info = env.reset(seed=0)
    z0 = info["z_position_mm"]
    for _ in range(40):  # 0.2 s at zero field
        _, reward, terminated, _, info = env.step(np.zeros(1, dtype=np.float32))
        assert not terminated
    assert info["z_position_mm"] < z0 and info["z_velocity_mm_s"] < 0
    assert reward == info["reward_progress"] + info["reward_field_cost"]
    assert env.unwrapped.progress_direction == (0.0, 0.0, 1.0)
    ctrl = gym.make("magbots/FrogSwimmerControl-v0").unwrapped
    assert ctrl.scene.name == "frog-swimmer-control" and ctrl.coil_limit_mT == 200.0
