"""One shared test set over every registered magbots env id (SPEC: Gymnasium envs).

Modules that add envs register them in ``magbots.gym`` (``ENV_IDS``); they are picked up
here automatically. Pinned model counts are listed per id in ``PINNED_COUNTS``.
"""

from __future__ import annotations

import math
import os
import pickle
import subprocess
import sys
import warnings

os.environ.setdefault("MUJOCO_GL", "egl")

import gymnasium as gym
import mujoco
import numpy as np
import pytest

import magbots.gym
from magbots.gym import ENV_IDS

ENV_IDS_NOW = list(ENV_IDS)

#: (nq, nv, nu, nbody, ngeom) with each env's default preset. A change here is a model change.
PINNED_COUNTS: dict[str, tuple[int, int, int, int, int]] = {
    # 4 cells x 8 segments (balanced) + root; per segment 2 couple actuators, and a stabilizer
    # damper on the 8 half-length end segments only (the others' onset, 59.7 mT, is above the
    # env's 50 mT coil limit: builder.build(max_field_T)); ngeom: floor + 32 boxes + the
    # floor's 2 x 9 edge points per cell (Preset.floor_contact = "edges")
    "magbots/Crawler-v0": (34, 34, 72, 33, 105),
    "magbots/DualCrawler-v0": (42, 42, 90, 41, 131),
    # the swimmers' scenes default to accurate: 4 cells x 16 segments
    "magbots/FrogSwimmer-v0": (66, 66, 96, 65, 128),
    "magbots/FrogSwimmerControl-v0": (66, 66, 96, 65, 128),
}


#: The checkers' warnings about choices the envs make on purpose (their docstrings): the
#: observations are unbounded Boxes, the action is the field in mT (+/- the coil limit), not
#: a normalized [-1, 1]. Matched from the start of the message (gymnasium colours it).
INTENDED_CHECKER_WARNINGS = (
    r".*A Box observation space (maximum|minimum) value is -?infinity",
    r".*For Box action spaces, we recommend using a symmetric and normalized space",
    r".*We recommend you to use a symmetric and normalized Box action space",
)


def make(env_id: str, **kwargs):
    return gym.make(env_id, disable_env_checker=True, **kwargs)


def rollout(env, seed: int, n: int) -> tuple[list[np.ndarray], list[float]]:
    rng = np.random.default_rng(seed)
    obs, _ = env.reset(seed=seed)
    observations, rewards = [obs], []
    for _ in range(n):
        action = rng.uniform(env.action_space.low, env.action_space.high).astype(np.float32)
        obs, reward, terminated, truncated, _ = env.step(action)
        observations.append(obs)
        rewards.append(reward)
        if terminated or truncated:
            break
    return observations, rewards


def test_all_ids_registered():
    assert {"magbots/Crawler-v0", "magbots/DualCrawler-v0"} <= set(ENV_IDS_NOW)
    for env_id in ENV_IDS_NOW:
        assert env_id in gym.registry


@pytest.mark.parametrize("env_id", ENV_IDS_NOW)
def test_gymnasium_and_sb3_env_checkers(env_id):
    from gymnasium.utils.env_checker import check_env as gym_check
    from stable_baselines3.common.env_checker import check_env as sb3_check

    env = make(env_id)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # any other checker warning fails the test
        for message in INTENDED_CHECKER_WARNINGS:
            warnings.filterwarnings("ignore", message=message)
        gym_check(env.unwrapped, skip_render_check=True)
        sb3_check(env.unwrapped, warn=True)
    env.close()


@pytest.mark.parametrize("env_id", ENV_IDS_NOW)
def test_mujoco_conventions_and_pinned_counts(env_id):
    env = make(env_id).unwrapped
    m = env.model
    assert isinstance(m, mujoco.MjModel) and isinstance(env.data, mujoco.MjData)
    assert env.dt == pytest.approx(m.opt.timestep * env.frame_skip)
    assert env.metadata["render_fps"] == round(1 / env.dt)
    if env_id not in PINNED_COUNTS:
        pytest.skip(f"no pinned model counts for {env_id}")
    assert (m.nq, m.nv, m.nu, m.nbody, m.ngeom) == PINNED_COUNTS[env_id]


@pytest.mark.parametrize("env_id", ENV_IDS_NOW)
def test_same_seed_same_trajectory(env_id):
    a, ra = rollout(make(env_id), seed=3, n=15)
    b, rb = rollout(make(env_id), seed=3, n=15)
    assert len(a) == len(b)
    assert all(np.array_equal(x, y) for x, y in zip(a, b, strict=True))
    assert ra == rb
    c, _ = rollout(make(env_id), seed=4, n=1)
    assert not np.array_equal(a[0], c[0])  # the reset noise is seeded


@pytest.mark.parametrize("env_id", ENV_IDS_NOW)
def test_zero_reset_noise_reproduces_the_initial_state(env_id):
    env = make(env_id, reset_noise_scale=0.0).unwrapped
    obs, info = env.reset(seed=123)
    assert np.array_equal(env.data.qpos, env.init_qpos)
    assert np.array_equal(env.data.qvel, env.init_qvel)
    obs2, _ = env.reset(seed=9)
    assert np.array_equal(obs, obs2)
    assert info["sim_unstable"] is False


@pytest.mark.parametrize("env_id", ENV_IDS_NOW)
def test_reward_terms_sum_exactly_and_info_keys(env_id):
    env = make(env_id)
    _, reset_info = env.reset(seed=0)
    steps = 0
    for _ in range(10):
        _, reward, terminated, _, info = env.step(env.action_space.sample())
        steps += 1
        terms = [v for k, v in info.items() if k.startswith("reward_")]
        assert len(terms) >= 2
        total = 0.0
        for v in terms:
            total += v
        assert reward == total
        assert not terminated
    state_keys = {
        "body_position_mm",
        "body_velocity_mm_s",
        "x_position_mm",
        "z_position_mm",
        "x_velocity_mm_s",
        "z_velocity_mm_s",
        "field_mT",
        "sim_unstable",
        "time_s",
    }
    assert state_keys <= set(reset_info) and state_keys <= set(info)
    assert info["time_s"] == pytest.approx(steps * env.unwrapped.dt)
    assert info["body_position_mm"].shape == (2,) and np.all(np.isfinite(info["body_velocity_mm_s"]))


@pytest.mark.parametrize("env_id", ENV_IDS_NOW)
def test_pickle_round_trip(env_id):
    env = make(env_id, frame_skip=7, coil_limit_mT=40.0).unwrapped
    clone = pickle.loads(pickle.dumps(env))
    assert type(clone) is type(env)
    assert clone.frame_skip == 7 and clone.coil_limit_mT == 40.0
    a, _ = env.reset(seed=5)
    b, _ = clone.reset(seed=5)
    assert np.array_equal(a, b)
    action = np.full(env.action_space.shape, 20.0, dtype=np.float32)
    assert np.array_equal(env.step(action)[0], clone.step(action)[0])


@pytest.mark.parametrize("env_id", ENV_IDS_NOW)
def test_instability_guard_fires_on_a_diverging_model(env_id):
    # explicit Euler with a 5 ms step and 1000x stiffer hinges: far beyond h < 2 / omega_max
    env = make(env_id, integrator="Euler", timestep_s=5e-3, frame_skip=5, coil_limit_mT=200.0).unwrapped
    env.model.jnt_stiffness[:] *= 1e3
    env.reset(seed=0)
    action = np.full(env.action_space.shape, 200.0, dtype=np.float32)
    for _ in range(50):
        obs, reward, terminated, _, info = env.step(action)
        if terminated:
            break
    assert terminated and info["sim_unstable"] is True
    assert info["sim_warnings"] and all(isinstance(w, str) for w in info["sim_warnings"])
    assert np.all(np.isfinite(obs)) and reward == 0.0


@pytest.mark.parametrize("env_id", ENV_IDS_NOW)
def test_bad_actions_raise(env_id):
    env = make(env_id, coil_limit_mT=30.0)
    env.reset(seed=0)
    n = env.action_space.shape[0]
    with pytest.raises(ValueError, match=r"nan.*\[-30, 30\] mT"):
        env.step(np.full(n, np.nan, dtype=np.float32))
    with pytest.raises(ValueError, match=r"31.*\[-30, 30\] mT"):
        env.step(np.full(n, 31.0, dtype=np.float32))
    with pytest.raises(ValueError, match="shape"):
        env.step(np.zeros(n + 1, dtype=np.float32))
    env.step(np.full(n, 30.0, dtype=np.float32))  # the bound itself is allowed


def test_crawler_forward_direction_flips_the_progress_reward():
    a = make("magbots/DualCrawler-v0", reset_noise_scale=0.0)
    b = make("magbots/DualCrawler-v0", reset_noise_scale=0.0, forward_direction=-1)
    a.reset(seed=0)
    b.reset(seed=0)
    action = np.array([25.0], dtype=np.float32)
    for _ in range(3):
        ia, ib = a.step(action)[4], b.step(action)[4]
    assert ia["reward_progress"] == -ib["reward_progress"] != 0.0
    with pytest.raises(ValueError, match="forward_direction"):
        make("magbots/Crawler-v0", forward_direction=0)


def test_rgb_array_render(gl):
    env = make("magbots/Crawler-v0", render_mode="rgb_array", width=160, height=120)
    env.reset(seed=0)
    env.step(np.array([20.0], dtype=np.float32))
    frame = env.render()
    assert frame.shape == (120, 160, 3) and frame.dtype == np.uint8 and frame.std() > 0
    env.close()


def test_make_without_importing_magbots_in_a_fresh_interpreter(tmp_path):
    # Gymnasium 1.x has no plugin discovery: the "module:id" form imports the registrar.
    code = (
        "import gymnasium as g; e = g.make('magbots.gym:magbots/Crawler-v0'); "
        "o, _ = e.reset(seed=0); print(o.shape)"
    )
    root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(magbots.gym.__file__))))
    env = {**os.environ, "PYTHONPATH": root + os.pathsep + os.environ.get("PYTHONPATH", "")}
    out = subprocess.run(
        [sys.executable, "-c", code],
        cwd=tmp_path,
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert out.returncode == 0, out.stderr
    assert "(70,)" in out.stdout  # 4 cells x 8 segments (balanced): 31 hinges x 2 + 8


def test_observation_names_match_the_space():
    for env_id in ENV_IDS_NOW:
        env = make(env_id).unwrapped
        assert len(env.observation_names) == env.observation_space.shape[0]
        assert math.isinf(env.observation_space.high[0])


@pytest.mark.parametrize("env_id", ["magbots/Crawler-v0", "magbots/DualCrawler-v0"])
def test_the_field_follows_the_action_at_the_slew_rate(env_id):
    env = make(env_id, field_slew_mT_per_s=1000.0, reset_noise_scale=0.0).unwrapped
    env.reset(seed=0)
    step_mT = 1000.0 * env.dt
    info = env.step(np.array([50.0], dtype=np.float32))[4]
    assert info["field_mT"][0] == pytest.approx(step_mT)
    assert env.built.field_of(env.data)[2] == pytest.approx(step_mT * 1e-3)
    info = env.step(np.array([step_mT + 1.0], dtype=np.float32))[4]
    assert info["field_mT"][0] == pytest.approx(step_mT + 1.0)
    ideal = make(env_id, field_slew_mT_per_s=math.inf).unwrapped
    ideal.reset(seed=0)
    assert ideal.step(np.array([-40.0], dtype=np.float32))[4]["field_mT"][0] == -40.0


@pytest.mark.parametrize("env_id", ["magbots/Crawler-v0", "magbots/DualCrawler-v0"])
def test_random_fields_stay_stable(env_id):
    env = make(env_id)
    env.reset(seed=1)
    env.action_space.seed(1)
    for _ in range(150):
        terminated, info = env.step(env.action_space.sample())[2::2]
        assert not terminated, info["sim_warnings"]


@pytest.mark.parametrize("env_id", ["magbots/Crawler-v0", "magbots/FrogSwimmer-v0"])
def test_progress_reward_is_the_body_speed_under_the_paper_profile(env_id):
    """Driven by the paper's own profile, each robot moves along its progress direction (the
    crawler forward, SPEC 2.3; the swimmer up, SPEC 2.5), and the progress terms add up to
    exactly that displacement: sum(reward_progress) dt L = the centre of mass's travel along
    the direction (info's positions), with a positive sign."""
    from magbots.training.evaluate import paper_profile_of

    env = make(env_id, reset_noise_scale=0.0, preset="fast").unwrapped
    _, info = env.reset(seed=0)
    start = np.array([info["x_position_mm"], info["z_position_mm"]])
    profile = paper_profile_of(env)
    cycles = 1
    axis = {"x": 0, "z": 2}
    total = 0.0
    for k in range(round(cycles * profile.period_s / env.dt)):
        field_mT = profile.value_mT((k + 0.5) * env.dt)
        action = np.array([field_mT[axis[a]] for a in env.field_axes], dtype=np.float32)
        _, _, terminated, _, info = env.step(action)
        assert not terminated, info["sim_warnings"]
        total += info["reward_progress"]
    travel_mm = float(np.dot(np.array([info["x_position_mm"], info["z_position_mm"]]) - start,
                             np.array(env.progress_direction)[[0, 2]]))
    assert total * env.dt * env.body_length_m * 1e3 == pytest.approx(travel_mm, rel=1e-9)
    assert travel_mm > 0.02 * env.body_length_m * 1e3 * cycles  # it goes the paper's way
    assert total > 0
