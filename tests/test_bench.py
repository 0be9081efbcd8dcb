"""The accuracy benchmark's pieces that do not need its full run: the Pareto front, and the
crawler reference and rows on coarse, cheap settings."""

from __future__ import annotations

import math

import numpy as np
import pytest

from magbots.bench import accuracy
from magbots.presets import PRESETS
from magbots.scene import load_scene


def test_pareto_front_keeps_only_unbeaten_rows():
    rows = [
        {"wall_s_per_sim_s": 1.0, "error": 0.5},
        {"wall_s_per_sim_s": 2.0, "error": 0.6},  # beaten by the first
        {"wall_s_per_sim_s": 3.0, "error": 0.1},
        {"wall_s_per_sim_s": 0.5, "error": None},  # no error: not a candidate
    ]
    front = accuracy.pareto_front(rows)
    assert [(r["wall_s_per_sim_s"], r["error"]) for r in front] == [(1.0, 0.5), (3.0, 0.1)]


@pytest.fixture
def cheap_crawler(monkeypatch):
    monkeypatch.setattr(accuracy, "CRAWLER_CYCLES", 3)
    monkeypatch.setattr(accuracy, "CRAWLER_CHECK_SEGMENTS", 4)
    monkeypatch.setattr(accuracy, "CRAWLER_CHECK_TIMESTEP_S", 1e-3)
    monkeypatch.setattr(accuracy.crawler_reference, "__defaults__", (4, 1e-3, 2))
    return load_scene("crawler")


def test_crawler_reference_statistics(cheap_crawler):
    ref = accuracy.crawler_reference(cheap_crawler)
    x = np.array(ref["samples"])
    assert len(x) == 2 * (3 - 1)  # two runs, the first cycle of each left out
    assert ref["mean"] == pytest.approx(x.mean(), rel=1e-12)
    assert ref["sd"] == pytest.approx(x.std(ddof=1), rel=1e-9, abs=1e-15)
    assert ref["sem"] == pytest.approx(ref["sd"] / math.sqrt(len(x)), rel=1e-9, abs=1e-15)
    assert 0.05 < ref["mean"] < 0.25 and ref["segments_per_cell"] == 4 and ref["timestep_s"] == 1e-3
    # at a coarse step the gait is deterministic: a 1e-6 field change changes the first cycle
    # by about that much, not by percent
    assert ref["first_cycle_spread"] < 1e-4


def test_crawler_rows_error_is_relative_to_the_reference(cheap_crawler):
    fast = PRESETS["fast"]
    rows, note, ref = accuracy.crawler_rows([fast, fast.with_(timestep_s=5e-4)])
    assert note is None and len(rows) == 2
    assert ref["check_difference"] == pytest.approx(0.0, abs=1e-3)  # the check equals the reference here
    for r in rows:
        assert r["problem"] == "crawler" and r["failure"] is None
        assert r["error"] == pytest.approx(abs(r["strain_per_cycle"] / ref["mean"] - 1.0), rel=1e-12)
        assert r["wall_s_per_sim_s"] > 0
    assert rows[0]["preset"] == "fast" and rows[1]["preset"] is None


def test_speed_and_effects_plots_are_written(tmp_path):
    from magbots.bench import effects, speed

    speed_result = {
        "scenes": [{"scene": "crawler", "preset": "balanced", "steps_per_s": 1.2e4, "realtime_factor": 6.0}],
        "envs": [
            {"env": "magbots/Crawler-v0", "ratio": 1.1},
            {"env": "Swimmer-v5", "ratio": 1.3},
        ],
        "notes": [],
    }
    effects_result = {
        "scene": "eight-cell",
        "preset": "balanced",
        "rows": [
            {"variant": "magnetic-torque only", "ratio": 1.0, "us_per_step": 300.0},
            {"variant": "fluid", "ratio": 5.0, "us_per_step": 1500.0},
        ],
    }
    for mod, result in ((speed, speed_result), (effects, effects_result)):
        out = tmp_path / f"{mod.__name__.rsplit('.', 1)[-1]}.png"
        mod.plot(result, out)
        assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []  # no temp file left


def test_a_failing_plot_leaves_no_file(tmp_path):
    from magbots.bench import speed

    out = tmp_path / "speed.png"
    with pytest.raises(KeyError):
        speed.plot({"scenes": [{"scene": "x"}], "envs": []}, out)
    assert list(tmp_path.iterdir()) == []


def test_speed_goal_rows_measure_the_work_they_name():
    """bench speed's goals_2d rows (issue 10's speed goals): a sweep row times api.sweep's
    points and a solve row one solve from rest after its setup; ``met`` is converged and
    under the goal (a goal of 0 s is never met), and the table names every row. Cheap
    stand-ins: ring-outside, 2 steps and a -10 mT solve, at the fast preset."""
    from magbots.bench import speed

    sweep = speed.goal_2d("2-step sweep", "sweep", "ring-outside", 2, 30.0, preset="fast")
    solve = speed.goal_2d("a solve", "solve", "ring-outside", -10.0, 0.0, preset="fast")
    assert sweep["points"] == 3 and sweep["converged"] and "setup_cpu_s" not in sweep
    assert sweep["met"] == (sweep["cpu_s"] < 30.0)
    assert solve["converged"] and solve["method"] == "newton" and solve["setup_cpu_s"] > 0.0
    assert solve["met"] is False  # under 0 s: never
    for row in (sweep, solve):
        assert row["cpu_s"] > 0.0 and row["wall_s"] > 0.0 and row["preset"] == "fast"
    text = speed.goals_table([sweep, solve])
    assert "2-step sweep" in text and "a solve" in text
    assert len(speed.GOALS_2D) == 4
    assert {g[2] for g in speed.GOALS_2D} == {"ring-outside", "metamaterial-packed"}
