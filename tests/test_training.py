"""Tests of magbots.training (train/train.py, train/evaluate.py, train/optimize_baseline.py).

Smoke runs are a few hundred steps on the cheap "fast" preset; nothing asserts on wall time.
"""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")
pytest.importorskip("yaml")
torch = pytest.importorskip("torch")
torch.set_num_threads(1)

from magbots.cli import main as magbots_main  # noqa: E402
from magbots.errors import InputError  # noqa: E402
from magbots.gym import ENV_IDS  # noqa: E402
from magbots.training import baseline_opt  # noqa: E402
from magbots.training.config import (  # noqa: E402
    ALGOS,
    HYPERPARAMS_DIR,
    algo_kwargs_for_sb3,
    learning_rate_schedule,
    load_hyperparams_file,
    make_config,
    parse_env_kwargs,
)
from magbots.training.evaluate import (  # noqa: E402
    METRICS,
    EnvRecord,
    baseline_metrics,
    evaluate_run,
    make_env,
    metrics_of_record,
)
from magbots.training.run import train  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
FAST = {"preset": "fast"}


# -- hyperparameter files -------------------------------------------------------------------


@pytest.mark.parametrize("algo", ALGOS)
def test_hyperparameter_files_parse_with_anchors(algo):
    path = HYPERPARAMS_DIR / f"{algo}.yml"
    raw = path.read_text()
    assert "<<: *" in raw and "&defaults" in raw  # shared defaults come from anchors
    entries = load_hyperparams_file(path)
    assert set(ENV_IDS) <= set(entries), "every registered env has an entry"
    assert not any(k.startswith("_") for k in entries)  # anchor holders are not env ids
    for env_id, entry in entries.items():
        # merged from the anchors
        assert entry["policy"] == "MlpPolicy"
        assert isinstance(entry["learning_rate"], float)
        assert isinstance(entry["policy_kwargs"]["net_arch"], list)
        assert entry["n_timesteps"] > 0
        cfg = make_config(env_id, algo)
        kwargs = algo_kwargs_for_sb3(cfg.algo_kwargs)
        assert callable(kwargs["policy_kwargs"]["activation_fn"])
        assert cfg.env_kwargs["coil_limit_mT"] > 0
        json.dumps(cfg.to_json())  # run.json can hold it


def test_env_kwargs_are_literals_never_evaluated():
    kw = parse_env_kwargs(["coil_limit_mT=28", "preset=fast", "x=[1, 2]", "flag=True",
                           "cmd=__import__('os').getcwd()"])
    assert kw == {"coil_limit_mT": 28, "preset": "fast", "x": [1, 2], "flag": True,
                  "cmd": "__import__('os').getcwd()"}
    with pytest.raises(InputError):
        parse_env_kwargs(["no-equals-sign"])
    cfg = make_config("magbots/Crawler-v0", "ppo", env_kwargs={"coil_limit_mT": 20.0})
    assert cfg.env_kwargs["coil_limit_mT"] == 20.0  # the command line wins over the file


def test_learning_rate_schedules():
    assert learning_rate_schedule(3e-4) == 3e-4
    lin = learning_rate_schedule("lin_1e-3")
    assert lin(1.0) == pytest.approx(1e-3) and lin(0.5) == pytest.approx(5e-4)
    for bad in ("exp_1e-3", "lin_x", -1.0, True):
        with pytest.raises(InputError):
            learning_rate_schedule(bad)


# -- the baseline is `magbots crawl` / `magbots swim` ---------------------------------------


def _cli_json(capsys, argv: list[str]) -> dict:
    capsys.readouterr()
    assert magbots_main(argv) == 0
    return json.loads(capsys.readouterr().out)


def test_crawler_baseline_reproduces_magbots_crawl(capsys):
    # 2 cycles keep it cheap; eval.json's 5 go down the same path (baseline_metrics)
    env_kwargs = make_config("magbots/Crawler-v0", "ppo").env_kwargs  # the training env
    preset = ["--preset", env_kwargs["preset"]] if "preset" in env_kwargs else []
    cli = _cli_json(capsys, ["crawl", "crawler", "--peak-mt", "28", "--cycles", "2", *preset,
                             "--json"])
    env = make_env("magbots/Crawler-v0", env_kwargs, reset_noise_scale=0.0).unwrapped
    base = baseline_metrics(env, cycles=2)
    for key in METRICS["crawler"]:
        assert base[key] == cli[key]  # exactly: the same function on the same inputs
    assert base["completed"] and base["duration_s"] == cli["duration_s"]


def test_swimmer_baseline_reproduces_magbots_swim(capsys):
    env_kwargs = make_config("magbots/FrogSwimmer-v0", "ppo").env_kwargs
    preset = ["--preset", env_kwargs["preset"]] if "preset" in env_kwargs else []
    cli = _cli_json(capsys, ["swim", "frog-swimmer", "--cycles", "2", *preset, "--json"])
    env = make_env("magbots/FrogSwimmer-v0", env_kwargs, reset_noise_scale=0.0).unwrapped
    base = baseline_metrics(env, cycles=2)
    for key in METRICS["swimmer"]:
        assert base[key] == cli[key]
    assert base["completed"] and base["duration_s"] == cli["duration_s"]


def test_policy_metrics_use_the_baseline_formulas():
    env = make_env("magbots/Crawler-v0", FAST, reset_noise_scale=0.0).unwrapped
    n = 11
    t = np.linspace(0.0, 2.0, n)  # two paper cycles
    com = np.zeros((n, 3))
    com[:, 0] = -0.006 * t  # 6 mm/s towards world -x, the crawler's forward
    rec = EnvRecord(t, com, com, np.zeros(n), np.zeros((n, env.model.nq)), True)
    m = metrics_of_record(env, rec)
    assert m["speed_mm_s"] == pytest.approx(6.0)
    assert m["displacement_mm"] == pytest.approx(12.0)
    assert m["strain_per_cycle"] == pytest.approx(0.006 / env.body_length_m)


def test_pitch_guard_ends_episodes_that_tip_the_body():
    from magbots.training.evaluate import guard_env

    env = guard_env(make_env("magbots/Crawler-v0", FAST), max_pitch_deg=0.5)
    env.reset(seed=0)
    for _ in range(50):
        _, _, terminated, _, info = env.step(np.array([1.0], dtype=np.float32))
        if terminated:
            break
    assert terminated and info["pitch_guard"]
    assert guard_env(env.unwrapped, None) is env.unwrapped


# -- smoke runs -----------------------------------------------------------------------------


def _smoke_config(algo: str):
    cfg = make_config("magbots/Crawler-v0", algo, timesteps=256, n_envs=1, env_kwargs=FAST)
    cfg.eval_cycles = 1  # a 1 s window: 100 env steps
    if algo == "ppo":
        cfg.algo_kwargs.update(n_steps=128, batch_size=64, n_epochs=1)
    else:
        cfg.algo_kwargs.update(learning_starts=64, batch_size=32, buffer_size=1000)
        cfg.algo_kwargs["policy_kwargs"] = {"net_arch": [32, 32]}
    return cfg


@pytest.fixture(scope="module", params=ALGOS)
def smoke_run(request, tmp_path_factory):
    out = tmp_path_factory.mktemp(f"smoke-{request.param}")
    cfg = _smoke_config(request.param)
    result = train(cfg, out, argv=["train.py", "--smoke"], arguments={"smoke": True},
                   progress=False)
    return request.param, out, result


def test_smoke_run_writes_loadable_files(smoke_run):
    from stable_baselines3 import PPO, SAC

    algo, out, result = smoke_run
    for name in ("model.zip", "run.json", "eval.json", "profile.png"):
        assert (out / name).is_file(), name
    assert any((out / "tb").rglob("events.out.tfevents.*"))  # TensorBoard logs
    model = {"ppo": PPO, "sac": SAC}[algo].load(out / "model.zip", device="cpu")
    assert model.num_timesteps >= 256
    run = json.loads((out / "run.json").read_text())
    assert run["status"] == "done" and run["seed"] == 0
    assert run["config"]["algo"] == algo and run["config"]["env_kwargs"]["preset"] == "fast"
    assert run["command_line"] == "train.py --smoke"
    assert run["versions"]["stable-baselines3"] and run["versions"]["mujoco"]
    assert "git_revision" in run  # a hash, or null outside a checkout
    saved = json.loads((out / "eval.json").read_text())
    assert saved == json.loads(json.dumps(result))
    assert set(saved["policy"]) >= set(METRICS["crawler"])
    assert set(saved["baseline"]) >= set(METRICS["crawler"])
    assert saved["measurement"]["paper_cycles"] == 1
    assert saved["measurement"]["policy_peak_mT"] <= saved["measurement"]["coil_limit_mT"] + 1e-6


def test_evaluate_script_rewrites_eval_json_deterministically(smoke_run, capsys):
    algo, out, result = smoke_run
    if algo != "ppo":
        pytest.skip("once is enough")
    sys.path.insert(0, str(REPO / "train"))
    try:
        import importlib

        script = importlib.import_module("evaluate")
        (out / "eval.json").unlink()
        assert script.main([str(out), "--no-plot"]) == 0
    finally:
        sys.path.remove(str(REPO / "train"))
        sys.modules.pop("evaluate", None)
    again = json.loads((out / "eval.json").read_text())
    assert again == json.loads(json.dumps(result))  # same policy, same state: same numbers
    assert json.loads(capsys.readouterr().out) == again


def test_init_from_continues_a_run(smoke_run, tmp_path):
    from stable_baselines3 import PPO

    algo, out, _ = smoke_run
    if algo != "ppo":
        pytest.skip("once is enough")
    cfg = _smoke_config("ppo")
    cfg.total_timesteps = 128
    train(cfg, tmp_path, argv=["train.py"], progress=False, init_from=out)
    before = PPO.load(out / "model.zip", device="cpu").num_timesteps
    assert PPO.load(tmp_path / "model.zip", device="cpu").num_timesteps == before + 128
    run = json.loads((tmp_path / "run.json").read_text())
    assert run["init_from"]["dir"] == str(out) and run["init_from"]["run"]["status"] == "done"
    assert (tmp_path / "vecnormalize.pkl").is_file()


def test_video_command_renders_a_policy(smoke_run, tmp_path):
    algo, out, _ = smoke_run
    if algo != "ppo":
        pytest.skip("once is enough")
    video = tmp_path / "policy.mp4"
    argv = ["video", "magbots/Crawler-v0", "--policy", str(out / "model.zip"), "-o", str(video),
            "--seconds", "0.05", "--width", "64", "--height", "48"]
    assert magbots_main(argv) == 0
    assert video.stat().st_size > 0
    assert magbots_main(["video", "frog-swimmer", *argv[2:]]) == 2  # not the policy's env


def test_evaluate_run_needs_a_run_folder(tmp_path):
    with pytest.raises(FileNotFoundError, match=r"run\.json"):
        evaluate_run(tmp_path)


# -- the optimized baseline -----------------------------------------------------------------


def test_profile_family_mapping_fits_the_cycle():
    space = baseline_opt.parameter_space("crawler", 28.0)
    x = np.array([p.hi for p in space])
    ov = baseline_opt.profile_overrides("crawler", x, space)
    assert ov["storage_share"] + ov["moving_share"] + ov["recovery_share"] <= 1.0
    env = make_env("magbots/Crawler-v0", FAST).unwrapped
    prof = baseline_opt.make_profile(env, ov)  # a valid CrawlerCycle with the scene's sign
    assert prof.peak_abs_mT == pytest.approx(28.0)
    paper = baseline_opt.make_profile(env, {})
    assert baseline_opt.max_slew_mT_per_s(paper) == pytest.approx(28.0 / 0.25, rel=1e-3)


def test_optimizer_starts_from_the_paper_profile():
    """The search's first candidate is the paper's stroke itself: its parameters are the
    paper profile's own (7 cycles in 2.45 s, SPEC 2.5), and its score is what a plain
    ``swimming.swim`` of the scene gives at the same preset; then the search moves on."""
    from magbots.profiles import paper_profile
    from magbots.swimming import swim

    res = baseline_opt.optimize("magbots/FrogSwimmer-v0", {"preset": "fast",
                                "field_slew_mT_per_s": 10000.0},
                                method="nelder-mead", maxfev=2)
    first = res["history"][0]
    paper = paper_profile("frog-swimmer")
    assert first["params"], first
    for name, value in first["params"].items():
        assert value == pytest.approx(float(getattr(paper, name)), rel=1e-12), name
    assert first["params"]["period_s"] == pytest.approx(2.45 / 7, rel=1e-12)
    direct = swim("frog-swimmer", cycles=7, preset="fast")
    assert first["speed"] == pytest.approx(direct["mean_speed_mm_s"], rel=1e-9)
    assert res["paper"]["result"]["mean_speed_mm_s"] == pytest.approx(direct["mean_speed_mm_s"], rel=1e-9)
    # then it moves on (scipy's Nelder-Mead evaluates its start once more first)
    assert any(h["params"] != first["params"] for h in res["history"][1:]), res["history"]
    json.dumps(res)
