"""The crawler envs' options that keep the task a crawl (issue 11 item 5, env side):
``flight_penalty_weight``, ``max_flight_height_mm`` and ``healthy_reward``. Protects: the
flight height is the lowest point's height above the floor, the flight and healthy terms are
part of the reward (terms sum to it), and a flight over the limit ends the episode."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import magbots.gym  # noqa: F401  (registers the envs)
from magbots.errors import InputError


def _lifted(env, lift_m: float) -> None:
    """Put the resting chain lift_m above where it rests (the root's z slide)."""
    raw = env.unwrapped
    qpos, qvel = raw.data.qpos.copy(), raw.data.qvel.copy()
    root_z = raw.model.jnt_qposadr[raw.model.joint("root_z").id]
    qpos[root_z] += lift_m
    raw.set_state(qpos, qvel)


@pytest.mark.parametrize("env_id", ["magbots/Crawler-v0", "magbots/DualCrawler-v0"])
def test_flight_height_and_penalty(env_id):
    env = gym.make(env_id, disable_env_checker=True, flight_penalty_weight=0.5, reset_noise_scale=0.0)
    _, info = env.reset(seed=0)
    assert abs(info["flight_height_mm"]) < 0.05  # resting on the floor: h ~ 0 (penetration um)
    _lifted(env, 5e-3)
    _, reward, terminated, _, info = env.step(np.zeros(env.action_space.shape, dtype=np.float32))
    terms = {k: v for k, v in info.items() if k.startswith("reward_")}
    assert set(terms) == {"reward_progress", "reward_field_cost", "reward_flight", "reward_healthy"}
    assert terms["reward_healthy"] == 0.0  # default: off
    assert sum(terms.values()) == pytest.approx(reward, abs=1e-12)
    # one 10 ms step of free fall from 5 mm: g t^2 / 2 = 0.5 mm
    assert 4.0 < info["flight_height_mm"] < 5.0
    assert terms["reward_flight"] == pytest.approx(-0.5 * info["flight_height_mm"], rel=1e-9)
    assert not terminated and not info["flight_terminated"]
    env.close()


def test_flight_over_the_limit_terminates():
    env = gym.make("magbots/Crawler-v0", disable_env_checker=True, max_flight_height_mm=2.0,
                   reset_noise_scale=0.0)
    env.reset(seed=0)
    zero = np.zeros(env.action_space.shape, dtype=np.float32)
    _, _, terminated, _, info = env.step(zero)
    assert not terminated and info["reward_flight"] == 0.0  # default weight 0: no penalty
    _lifted(env, 5e-3)
    _, _, terminated, _, info = env.step(zero)
    assert terminated and info["flight_terminated"] and not info["sim_unstable"]
    env.close()


def test_the_healthy_reward_is_a_term_of_every_step_and_changes_nothing_else():
    zero = np.zeros(1, dtype=np.float32)
    out = {}
    for bonus in (0.0, 0.5):
        env = gym.make("magbots/Crawler-v0", disable_env_checker=True, max_flight_height_mm=2.0,
                       healthy_reward=bonus, reset_noise_scale=0.0)
        env.reset(seed=0)
        _, reward, _, _, info = env.step(zero)
        terms = {k: v for k, v in info.items() if k.startswith("reward_")}
        assert terms["reward_healthy"] == bonus
        assert sum(terms.values()) == pytest.approx(reward, abs=1e-12)
        out[bonus] = (reward, env.unwrapped.data.qpos.copy())
        assert ("healthy_reward" in env.unwrapped.batch_unsupported()) == (bonus > 0)
        env.close()
    assert out[0.5][0] == pytest.approx(out[0.0][0] + 0.5, abs=1e-12)
    np.testing.assert_array_equal(out[0.5][1], out[0.0][1])  # the physics is not touched


@pytest.mark.parametrize(
    "kwargs",
    [{"flight_penalty_weight": -1.0}, {"max_flight_height_mm": 0.0}, {"max_flight_height_mm": float("nan")},
     {"healthy_reward": -0.5}, {"healthy_reward": float("inf")}],
)
def test_bad_flight_options_are_refused(kwargs):
    name = next(iter(kwargs))
    with pytest.raises(InputError, match=name):
        gym.make("magbots/Crawler-v0", disable_env_checker=True, **kwargs)
