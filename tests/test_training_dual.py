"""Tests of the training re-run (magbots/training/rerun.py), the DualCrawler-v0 baseline (the
paper's switching field), the hyperparameter variants (the crawl-keeping option) and the
git state that results record. Runs on the cheap "fast" preset; nothing asserts on time.
"""

from __future__ import annotations

import json
import os
import re
import subprocess
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import pytest

pytest.importorskip("stable_baselines3")
pytest.importorskip("yaml")

from magbots.errors import InputError
from magbots.locomotion import crawl
from magbots.training import baseline_opt, rerun
from magbots.training.config import (
    load_variant,
    make_config,
    variant_names,
)
from magbots.training.evaluate import (
    _camera_kwargs,
    baseline_metrics,
    make_env,
    paper_profile_of,
    rollout_in_env,
    switching_choice,
)
from magbots.training.run import git_state

FAST = {"preset": "fast"}
DUAL = "magbots/DualCrawler-v0"


# -- git state ------------------------------------------------------------------------------


def _git(cwd: Path, *args: str) -> str:
    return subprocess.run(
        ["git", "-c", "user.email=t@example.org", "-c", "user.name=t", *args],
        cwd=cwd, check=True, capture_output=True, text=True,
    ).stdout.strip()


def test_git_state_is_the_commit_hash_and_marks_a_dirty_tree(tmp_path):
    _git(tmp_path, "init", "-q")
    (tmp_path / "code.py").write_text("x = 1\n")
    _git(tmp_path, "add", "code.py")
    _git(tmp_path, "commit", "-q", "-m", "first")
    state = git_state(tmp_path)
    assert state["git_revision"] == _git(tmp_path, "rev-parse", "HEAD")
    assert re.fullmatch(r"[0-9a-f]{40}", state["git_revision"])
    assert state["git_dirty"] is False
    # what the runs write is no change of the code
    (tmp_path / "docs" / "training").mkdir(parents=True)
    (tmp_path / "docs" / "training" / "eval.json").write_text("{}")
    assert git_state(tmp_path)["git_dirty"] is False
    (tmp_path / "new_module.py").write_text("y = 2\n")  # untracked code: dirty
    assert git_state(tmp_path)["git_dirty"] is True
    (tmp_path / "new_module.py").unlink()
    (tmp_path / "code.py").write_text("x = 2\n")  # a modified tracked file: dirty
    assert git_state(tmp_path)["git_dirty"] is True


def test_git_state_outside_a_checkout_is_null(tmp_path):
    if subprocess.run(["git", "rev-parse"], cwd=tmp_path, capture_output=True).returncode == 0:
        pytest.skip("the temporary folder lies inside a git checkout")
    assert git_state(tmp_path) == {"git_revision": None, "git_dirty": None}


# -- the crawl-keeping variant ----------------------------------------------------------------


def test_crawler_entries_share_one_crawl_keeping_variant_and_the_swimmer_has_none():
    crawl_keeping = load_variant("ppo", "magbots/Crawler-v0", "crawl")
    assert load_variant("ppo", DUAL, "crawl") == crawl_keeping  # one anchor, one place to edit
    assert set(crawl_keeping) <= {"env_kwargs", "optimizer"}
    assert variant_names("ppo", "magbots/FrogSwimmer-v0") == []
    with pytest.raises(InputError, match="--variant"):
        make_config("magbots/FrogSwimmer-v0", "ppo", variant="crawl")


def test_variant_env_kwargs_merge_under_the_command_line(tmp_path):
    (tmp_path / "ppo.yml").write_text(
        "_v: &v\n  env_kwargs: {flight_x: 1.0, coil_limit_mT: 20.0}\n  n_timesteps: 7\n"
        "  optimizer: {max_com_height_mm: 3.0}\n"
        "magbots/Crawler-v0:\n  n_timesteps: 100\n  n_steps: 64\n"
        "  env_kwargs: {coil_limit_mT: 28.0, cycle_period_s: 0.2}\n  variants: {crawl: *v}\n"
    )
    plain = make_config("magbots/Crawler-v0", "ppo", hyperparams_dir=tmp_path)
    assert plain.env_kwargs == {"coil_limit_mT": 28.0, "cycle_period_s": 0.2}
    assert plain.variant is None and plain.total_timesteps == 100
    cfg = make_config("magbots/Crawler-v0", "ppo", hyperparams_dir=tmp_path, variant="crawl",
                      env_kwargs={"coil_limit_mT": 25.0}, hp_overrides={"n_steps": 32})
    assert cfg.env_kwargs == {"coil_limit_mT": 25.0, "cycle_period_s": 0.2, "flight_x": 1.0}
    assert cfg.total_timesteps == 7 and cfg.algo_kwargs["n_steps"] == 32
    assert "optimizer" not in cfg.algo_kwargs and "variants" not in cfg.algo_kwargs
    assert cfg.to_json()["variant"] == "crawl"
    with pytest.raises(InputError, match=r"'nope'.*crawl"):
        make_config("magbots/Crawler-v0", "ppo", hyperparams_dir=tmp_path, variant="nope")


def test_gait_check_rejects_flight_and_admits_the_paper_crawl():
    env = make_env("magbots/Crawler-v0", {**FAST, "coil_limit_mT": 28.0},
                   reset_noise_scale=0.0).unwrapped
    gait = baseline_opt.gait_of(env, paper_profile_of(env), 1.0)  # one paper cycle
    threshold = load_variant("ppo", "magbots/Crawler-v0", "crawl")["optimizer"][
        "max_com_height_mm"]
    assert 1.0 < gait["max_com_height_mm"] < threshold  # it rises, but crawls
    assert baseline_opt.gait_violation(gait, 60.0, threshold) is None
    assert "flies" in baseline_opt.gait_violation(gait, None, gait["max_com_height_mm"] / 2)
    assert "pitch" in baseline_opt.gait_violation(gait, 1.0, None)
    # the env's own flight check: the paper crawl keeps its lowest point on the floor
    flight = load_variant("ppo", "magbots/Crawler-v0", "crawl")["optimizer"]["max_flight_height_mm"]
    assert flight == load_variant("ppo", "magbots/Crawler-v0", "crawl")["env_kwargs"][
        "max_flight_height_mm"]
    assert -0.05 < gait["max_flight_height_mm"] < 0.1 < flight
    assert baseline_opt.gait_violation(gait, None, None, flight) is None
    assert "lowest point" in baseline_opt.gait_violation(gait, None, None, -1.0)


def test_the_flight_check_sees_a_launch():
    # a strong constant field at the coil limit throws the crawler off the floor
    from magbots.profiles import ConstantField

    env = make_env("magbots/Crawler-v0", {**FAST, "coil_limit_mT": 50.0},
                   reset_noise_scale=0.0).unwrapped
    gait = baseline_opt.gait_of(env, ConstantField(50.0), 0.5)
    assert gait["max_flight_height_mm"] > 2.0


def test_a_rollout_that_flies_says_it_ended_early():
    # a strong constant field launches the crawler; the flight option at 0.01 mm ends it
    kwargs = {**FAST, "coil_limit_mT": 28.0, "max_flight_height_mm": 0.01}
    record, env = rollout_in_env("magbots/Crawler-v0", kwargs, lambda obs, t: [1.0], 1.0)
    env.close()
    assert record.ended == "flight" and record.completed
    assert record.times_s[-1] < 1.0 - 1e-6
    whole, env = rollout_in_env("magbots/Crawler-v0", {**FAST, "coil_limit_mT": 28.0},
                                lambda obs, t: [0.0], 0.2)
    env.close()
    assert whole.ended == "window"


def test_the_table_flags_a_policy_whose_episode_ended_early():
    policy = {"speed_mm_s": 78.5, "duration_s": 3.1, "ended": "flight",
              "pitch_range_deg": [-48.0, 62.0], "max_com_height_mm": 10.0}
    assert "ended at 3.1 of 5.0 s (flight)" in rerun._gait(policy, window_s=5.0)
    assert "ended" not in rerun._gait({**policy, "duration_s": 5.0}, window_s=5.0)
    # files made before the key existed still get flagged, from the duration alone
    old = {k: v for k, v in policy.items() if k != "ended"}
    assert "ended at 3.1 of 5.0 s (terminated)" in rerun._gait(old, window_s=5.0)


# -- DualCrawler-v0: the switching field ------------------------------------------------------


@pytest.mark.parametrize("direction", [1, -1])
def test_dual_crawler_paper_profile_crawls_the_rewarded_way(direction):
    env = make_env(DUAL, {**FAST, "coil_limit_mT": 30.0, "forward_direction": direction},
                   reset_noise_scale=0.0).unwrapped
    choice = switching_choice(env)
    profile = paper_profile_of(env)
    assert profile.peak_mT == 30.0 and profile.sign == choice["sign"]
    m = baseline_metrics(env, cycles=2)
    assert m["speed_mm_s"] > 0  # the paper profile is the sign that goes the rewarded way
    # and it is `magbots crawl dual-crawler --peak-mt 30 [--reverse]`, signed along the reward
    r = crawl(env.scene, peak_mT=30.0, cycles=2, reverse=choice["reverse"], preset="fast",
              damping_time_s=env.damping_time_s)
    assert m["speed_mm_s"] == pytest.approx(direction * r["speed_mm_s"], rel=1e-12)


def test_dual_crawler_directions_use_opposite_fields():
    signs = {d: paper_profile_of(make_env(DUAL, {**FAST, "forward_direction": d},
                                          reset_noise_scale=0.0).unwrapped).sign
             for d in (1, -1)}
    assert signs[1] == -signs[-1]


def test_optimizer_maximizes_along_the_rewarded_direction():
    res = baseline_opt.optimize(DUAL, {**FAST, "coil_limit_mT": 30.0, "forward_direction": -1},
                                method="nelder-mead", maxfev=2, window_cycles=1)
    assert res["direction"] == -1 and res["paper"]["speed_mm_s"] > 0
    assert res["best"]["speed_mm_s"] >= res["paper"]["speed_mm_s"]
    assert res["best"]["result"]["speed_mm_s"] == pytest.approx(-res["best"]["speed_mm_s"])
    assert res["profile_sign"] == paper_profile_of(
        make_env(DUAL, {**FAST, "forward_direction": -1}).unwrapped).sign
    assert baseline_opt.best_profile(res).sign == res["profile_sign"]
    assert re.fullmatch(r"[0-9a-f]{40}", res["git_revision"] or "0" * 40)


# -- the re-run -------------------------------------------------------------------------------


def test_plan_covers_every_run_of_the_table(tmp_path):
    names = [s.name for s in rerun.plan(tmp_path)]
    for env in ("crawler", "dual-fwd", "dual-back"):
        for suffix in ("-paper", "-opt", "-opt-crawl", "-ppo", "-ppo-crawl"):
            assert env + suffix in names
    assert {"swimmer-paper", "swimmer-opt", "swimmer-ppo", "swimmer-ppo-ft"} <= set(names)
    assert not any(n.startswith("swimmer") and n.endswith("crawl") for n in names)
    order = [s.stage for s in rerun.plan(tmp_path)]
    assert order == sorted(order, key=rerun.STAGES.index)  # baselines first, PPO last
    ft = next(s for s in rerun.plan(tmp_path) if s.name == "swimmer-ppo-ft")
    assert ft.parent == "swimmer-ppo" and "80000" in ft.argv
    assert [s.name for s in rerun.plan(tmp_path, crawl_variant=False)
            if s.variant is not None] == []


def test_rerun_steps_resume_and_fill_the_table(tmp_path, capsys):
    out = tmp_path / "rerun"
    argv = ["--smoke", "--target", "dual", "--out", str(out), "--only", "dual-fwd-paper"]
    assert rerun.main(argv) == 0
    paper = json.loads((out / "dual-fwd-paper.json").read_text())
    assert paper["paper_profile"]["switching"]["sign"] == paper["paper_profile"]["params"]["sign"]
    assert paper["baseline"]["speed_mm_s"] > 0 and "git_dirty" in paper
    assert paper["command_line"].startswith("train/paper_baseline.py --env magbots/DualCrawler-v0")
    steps = json.loads((out / "steps.json").read_text())
    assert steps["dual-fwd-paper"]["status"] == "done"
    capsys.readouterr()
    assert rerun.main(argv) == 0  # resumed: the finished step is not run again
    assert "done, skipped" in capsys.readouterr().out
    table = (out / "README.md").read_text()
    row = next(line for line in table.splitlines() if line.startswith("| DualCrawler-v0, towards +x | off"))
    assert f"| {paper['baseline']['speed_mm_s']:.2f} |" in row
    assert paper["git_revision"] is None or paper["git_revision"] in table
    rows = json.loads((out / "summary.json").read_text())["rows"]
    assert {r["target"] for r in rows} == {"dual-fwd", "dual-back"}


def test_step_done_reads_the_result_files(tmp_path):
    run = tmp_path / "run"
    run.mkdir()
    assert not rerun.step_done("ppo", run)
    (run / "run.json").write_text(json.dumps({"status": "training"}))
    assert not rerun.step_done("ppo", run)  # half trained: run again
    (run / "run.json").write_text(json.dumps({"status": "done"}))
    assert rerun.step_done("ppo", run)
    opt = tmp_path / "opt.json"
    opt.write_text(json.dumps({"stopped": "running"}))  # an interrupted search's checkpoint
    assert not rerun.step_done("opt", opt)
    opt.write_text(json.dumps({"stopped": "converged or budget spent"}))
    assert rerun.step_done("opt", opt)
    opt.write_text("{not json")
    assert not rerun.step_done("opt", opt)


# -- videos -----------------------------------------------------------------------------------


def test_policy_videos_track_the_robot_where_the_renderer_can():
    def with_track(model, frames, path, *, track=False):
        return track

    def without(model, frames, path, *, camera=None):
        return camera

    assert _camera_kwargs(with_track) == {"track": True}
    assert _camera_kwargs(without) == {}
