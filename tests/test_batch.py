"""magbots.batch: the unit change (MuJoCo C, no extra needed) and the MuJoCo Warp batch
(marked ``warp``; needs the ``.[gpu]`` extra and runs on Warp's CPU device without a GPU).

Budget: about 60 s with Warp's kernel cache warm, about 90 s more on a cold cache (the
crawler's and the swimmer's kernels compile once with LLVM)."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from magbots.batch.buffers import contact_buffers
from magbots.batch.units import UnitScale, scale_model
from magbots.locomotion import DEFAULT_DAMPING_TIME_S, apply_joint_damping
from magbots.physics import build
from magbots.scene import load_scene


def _built(name: str):
    built = build(load_scene(name))
    apply_joint_damping(built, DEFAULT_DAMPING_TIME_S)
    return built


def _ramp(t: float, peak_T: float) -> float:
    return peak_T * float(np.interp(t, [0.0, 0.25, 0.4], [0.0, 1.0, 0.0]))


def _c_rollouts(built, units: UnitScale, n_steps: int, peak_T: float,
                reference: UnitScale | None = None) -> float:
    """Max |q_a / factor_a - q_b / factor_b| over a field ramp on MuJoCo C (float64), a in
    ``units``, b in ``reference`` (default SI: the CPU path's own model)."""
    m0 = built.model if reference is None else scale_model(built.model, reference)
    m1 = scale_model(built.model, units)
    d0, d1 = mujoco.MjData(m0), mujoco.MjData(m1)
    qf = units.qpos_factors(built.model)
    q0f = np.ones(m0.nq) if reference is None else reference.qpos_factors(built.model)
    axis = {"x": 0, "z": 2}[built.scene.field.axes[-1]]
    worst = 0.0
    for _ in range(n_steps):
        field = np.zeros(3)
        field[axis] = _ramp(d0.time, peak_T)
        built.set_field(d0, field)  # ctrl ids are the same in every copy
        d1.ctrl[:] = d0.ctrl  # the control stays in tesla
        mujoco.mj_step(m0, d0)
        mujoco.mj_step(m1, d1)
        worst = max(worst, float(np.abs(d1.qpos / qf - d0.qpos / q0f).max()))
    assert np.isfinite(d0.qpos).all()
    return worst


def test_scaled_crawler_on_mujoco_c_follows_si_to_rounding():
    """Protects the completeness of scale_model: a field or constant left in SI (or the
    solver's stopping rule left unscaled) makes the contact rollout differ by 1e-3..0.4."""
    built = _built("crawler")
    assert _c_rollouts(built, UnitScale(), 800, 0.03) < 1e-7


def test_scaled_swimmer_on_mujoco_c_is_unit_covariant():
    """Fluid, added mass, gravcomp and the stabilizer's dampers are scaled too: mm-g-s and
    mm-(g/3)-s agree to rounding (a mass-carrying field left unscaled shows at O(1)).
    Against SI the swimmer differs by 1.0e-5 rad, and any change of the length or time unit
    gives the same 1.3e-5 jump within the first 5 steps: a discrete switch inside MuJoCo's
    fluid model (a threshold that is not unit-covariant), not a missing factor (docs/gpu.md)."""
    built = _built("frog-swimmer")
    assert _c_rollouts(built, UnitScale(1e3, 3e3, 1.0), 400, 0.1, reference=UnitScale()) < 1e-10
    assert _c_rollouts(built, UnitScale(), 400, 0.1) < 1e-4


def test_scaling_conditions_the_mass_matrix():
    """mm-g-s brings the crawler's mass matrix from cond ~1e8 to ~1e5 (float32-factorable)."""
    built = _built("crawler")
    conds = []
    for m in (built.model, scale_model(built.model, UnitScale())):
        d = mujoco.MjData(m)
        mujoco.mj_forward(m, d)
        dense = np.zeros((m.nv, m.nv))
        mujoco.mj_fullM(m, d, dense)
        conds.append(np.linalg.cond(dense))
    assert conds[0] > 1e7 and conds[1] < 1e6


def test_scale_model_leaves_the_original_alone_and_refuses_the_unknown():
    built = _built("crawler")
    before = built.model.body_mass.copy()
    scaled = scale_model(built.model, UnitScale())
    assert np.array_equal(built.model.body_mass, before)
    assert np.allclose(scaled.body_mass, before * 1e3)
    spec = mujoco.MjSpec()
    body = spec.worldbody.add_body(pos=[0, 0, 1])
    body.add_joint(type=mujoco.mjtJoint.mjJNT_BALL)
    body.add_geom(type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[0.1, 0, 0])
    with pytest.raises(NotImplementedError, match="ball joints"):
        scale_model(spec.compile(), UnitScale())
    with pytest.raises(ValueError, match=r"UnitScale\.length"):
        UnitScale(length=0.0)


def test_mujoco_and_mujoco_warp_must_share_a_release_line():
    """The batch refuses a MuJoCo Warp of another major.minor line than MuJoCo's (mujoco 4.1.0
    under mujoco-warp 4.0.0 moved the batched swimmer 20x past the match tolerance), naming
    both versions and the pinned extra; the same line passes."""
    from magbots.batch.newton import check_versions

    check_versions("4.0.1", "4.0.0")
    expected = r"mujoco-warp 4\.0\.0 does not pair with mujoco 4\.1\.0.*magbots\[gpu\]"
    with pytest.raises(RuntimeError, match=expected):
        check_versions("4.1.0", "4.0.0")


def test_buffers_come_from_the_scene():
    """4 floor contacts per segment (what MuJoCo C makes at rest), 4 pyramid rows each."""
    built = _built("crawler")
    b = contact_buffers(built)
    assert (b.nconmax, b.njmax) == (4 * 32, 4 * 4 * 32)
    d = mujoco.MjData(built.model)
    mujoco.mj_forward(built.model, d)
    assert d.ncon <= b.nconmax and d.nefc <= b.njmax
    assert contact_buffers(_built("frog-swimmer")).nconmax == 1  # no contact: Warp's minimum


# -- MuJoCo Warp (CPU device without a GPU) ---------------------------------------------------


@pytest.fixture(scope="module")
def warp_mods():
    pytest.importorskip("mujoco_warp")
    torch = pytest.importorskip("torch")
    return torch


@pytest.mark.warp
def test_batched_crawler_matches_mujoco_c(warp_mods):
    """Warp (float32, mm-g-s) against the CPU model (float64, SI) on the crawler's paper
    profile (28 mT) and the same profile scaled to the coil limit (200 mT), 150 steps
    (75 ms: the storage ramp's start; docs/gpu.md has the whole cycle: 2e-4 rad)."""
    from magbots.batch.match import match_rollout

    r = match_rollout("crawler", [28.0, 200.0], n_steps=150)
    assert r["device"] == "cpu"
    assert r["first_unstable_step"] == [None, None]
    # measured 4.2e-6 and 5.8e-5 rad, COM 1.1e-5 and 1.7e-4 mm (Warp CPU device)
    assert r["max_hinge_error_rad"][0] < 1e-4
    assert r["max_hinge_error_rad"][1] < 1e-3
    assert max(r["max_com_error_mm"]) < 2e-3


@pytest.mark.warp
def test_batched_swimmer_matches_mujoco_c(warp_mods):
    """The frog swimmer's paper stroke (190 mT) and the coil limit, 100 steps (25 ms;
    docs/gpu.md has the whole stroke: 1.1e-4 rad)."""
    from magbots.batch.match import match_rollout

    r = match_rollout("frog-swimmer", [190.0, 200.0], n_steps=100)
    assert r["first_unstable_step"] == [None, None]
    # measured 1.1e-4 rad, COM 1.8e-5 mm
    assert max(r["max_hinge_error_rad"]) < 1e-3
    assert max(r["max_com_error_mm"]) < 2e-4


@pytest.mark.warp
def test_unstable_world_is_flagged_and_reset_alone(warp_mods):
    """A NaN in one world, or a world whose contacts overflow, is flagged per world; reset
    touches only the masked worlds."""
    torch = warp_mods
    from magbots.batch.buffers import Buffers
    from magbots.batch.sim import BatchSim

    built = _built("crawler")
    sim = BatchSim(built, 3, device="cpu")
    assert sim.on_cpu and sim.device == "cpu"
    sim.step(2)
    before = sim.qpos.clone()
    sim.qvel[1, 5] = math.nan
    h = sim.health()
    assert h["nonfinite"].tolist() == [False, True, False] and not h["overflow"].any()
    sim.reset(h["unstable"], qpos_si=sim.qpos0_si.expand(3, -1), qvel_si=torch.zeros(3, built.model.nv))
    assert not sim.health()["unstable"].any()
    assert torch.equal(sim.qpos[[0, 2]], before[[0, 2]])
    # buffers too small for the resting contacts: every world overflows, and says so
    small = BatchSim(built, 2, device="cpu", buffers=Buffers(8, 32, 4, 4, 32))
    small.step(3)
    assert small.health()["overflow"].all()


@pytest.mark.warp
def test_make_vec_gives_the_batched_env(warp_mods):
    import gymnasium as gym

    import magbots.gym  # noqa: F401  (registers the ids)
    from magbots.batch.vector_env import WARP_FLOOR_CONTACT, BatchedMagbotsEnv

    env = gym.make_vec("magbots/Crawler-v0", num_envs=3, vectorization_mode="vector_entry_point",
                       device="cpu", reset_noise_scale=0.0)
    assert isinstance(env, BatchedMagbotsEnv) and env.device == "cpu"
    assert env.sim.built.model.npair == 0  # the batch's floor contact: the segments' geoms
    cpu = gym.make("magbots/Crawler-v0", reset_noise_scale=0.0, floor_contact=WARP_FLOOR_CONTACT)
    obs, _ = env.reset(seed=0)
    obs_c, _ = cpu.reset(seed=0)
    assert obs.shape == (3, *cpu.observation_space.shape)
    np.testing.assert_allclose(obs[0], obs_c, atol=1e-5)
    action = np.full((3, 1), 20.0, dtype=np.float32)
    for _ in range(3):
        obs, reward, term, trunc, info = env.step(action)
        obs_c, reward_c, *_ = cpu.step(action[0])
    assert not term.any() and not trunc.any()
    np.testing.assert_allclose(reward, info["reward_progress"] + info["reward_field_cost"], rtol=1e-6)
    assert abs(reward[0] - reward_c) < 0.05 * max(1.0, abs(reward_c))
    # one world made non-finite: it alone ends, with reward 0, and comes back reset
    env.sim.qvel[1, 4] = math.nan
    obs, reward, term, trunc, info = env.step(action)
    assert term.tolist() == [False, True, False] and info["sim_unstable"].tolist() == [False, True, False]
    assert reward[1] == 0.0 and info["_final_obs"][1] and np.isfinite(obs).all()
    assert np.isfinite(env.sim.qvel.numpy()).all()
    with pytest.raises(ValueError, match="coil limit"):
        env.step(np.full((3, 1), np.nan, dtype=np.float32))
    env.close()


@pytest.mark.warp
def test_sb3_trains_on_the_batch(warp_mods):
    pytest.importorskip("stable_baselines3")
    from stable_baselines3 import PPO

    from magbots.batch.sb3 import make_sb3_vec_env

    venv = make_sb3_vec_env("magbots/Crawler-v0", 2, {"max_episode_steps": 6}, seed=0, device="cpu")
    model = PPO("MlpPolicy", venv, n_steps=8, batch_size=8, n_epochs=1, device="cpu", seed=0)
    model.learn(total_timesteps=16)
    assert model.num_timesteps >= 16
    assert len(model.ep_info_buffer) >= 2  # truncations after 6 steps reached VecMonitor
    venv.close()


@pytest.mark.warp
def test_warp_speed_rows_name_their_device(warp_mods):
    from magbots.bench.speed import warp_speed, warp_table

    rows = warp_speed("crawler", nworlds=(2,), steps=2)
    assert rows[0]["device"] == "cpu" and rows[0]["nworld"] == 2
    for key in ("warp_world_steps_per_s", "mujoco_c_one_core", "rollout"):
        assert rows[0][key] > 0
    result = {"rows": rows, "notes": []}
    assert "warp world-steps/s" in warp_table(result)


@pytest.mark.warp
def test_train_py_backend_warp_trains_ppo(warp_mods, tmp_path):
    """train/train.py --backend warp: PPO on the batch, a few steps, then the usual
    evaluation on the CPU env; a conflicting --vec-env is refused."""
    import importlib.util
    import json
    from pathlib import Path

    import yaml

    root = Path(__file__).resolve().parents[1]
    entry = yaml.safe_load((root / "train/hyperparams/ppo.yml").read_text())["magbots/Crawler-v0"]
    entry.update(n_steps=8, batch_size=8, n_epochs=1, n_envs=2, n_timesteps=16)
    (tmp_path / "hp").mkdir()
    (tmp_path / "hp/ppo.yml").write_text(yaml.safe_dump({"magbots/Crawler-v0": entry}))
    spec = importlib.util.spec_from_file_location("train_script", root / "train/train.py")
    train_script = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(train_script)
    args = ["--env", "magbots/Crawler-v0", "--algo", "ppo", "--backend", "warp", "--n-envs", "2",
            "--timesteps", "16", "--hyperparams-dir", str(tmp_path / "hp"), "--out", str(tmp_path / "run")]
    with pytest.raises(SystemExit):
        train_script.main([*args, "--vec-env", "dummy"])
    assert train_script.main(args) == 0
    run = json.loads((tmp_path / "run/run.json").read_text())
    assert run["vec_env"]["chosen"] == "warp" and run["trained_timesteps"] >= 16
    assert (tmp_path / "run/eval.json").is_file()
