"""A stable-baselines3 ``VecEnv`` over :class:`magbots.batch.vector_env.BatchedMagbotsEnv`.

SB3 wants numpy observations on the host and a list of per-env info dicts; the physics,
field, rewards and resets stay on the Warp device and only the (N, obs) array, rewards and
dones cross to the host once per step (SB3's PPO keeps its rollout buffer in numpy). Done
worlds carry ``terminal_observation`` and ``TimeLimit.truncated`` as SB3 expects (the batch
already reset them, as SB3's own VecEnvs do). Wrap it in ``VecMonitor`` for episode
statistics (:func:`make_sb3_vec_env` does). With ``unit_actions`` the actions are the field
in units of the coil limit, in [-1, 1], as magbots.training's ``make_env`` gives them to a
policy (so a policy trained here runs on the CPU envs unchanged).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from stable_baselines3.common.vec_env import VecMonitor
from stable_baselines3.common.vec_env.base_vec_env import VecEnv

from magbots.batch.vector_env import BatchedMagbotsEnv


class SB3BatchVecEnv(VecEnv):
    """SB3 view of a batched magbots env (``num_envs`` worlds on MuJoCo Warp)."""

    def __init__(self, env: BatchedMagbotsEnv, unit_actions: bool = True):
        from gymnasium import spaces

        self.env = env
        space = env.single_action_space
        self._action_scale = float(space.high.max()) if unit_actions else 1.0
        if unit_actions:
            space = spaces.Box(-1.0, 1.0, shape=space.shape, dtype=np.float32)
        super().__init__(env.num_envs, env.single_observation_space, space)
        self._actions: np.ndarray | None = None
        self._seed: int | None = None

    def reset(self) -> np.ndarray:
        obs, _ = self.env.reset(seed=self._seed)
        self._seed = None
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = self._action_scale * np.asarray(actions, dtype=np.float32).reshape(
            (self.num_envs, *self.action_space.shape))

    def step_wait(self):
        obs, reward, terminated, truncated, info = self.env.step(self._actions)
        done = terminated | truncated
        infos: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]
        if done.any():
            final = info["final_obs"]
            unstable = info["sim_unstable"]
            for i in np.flatnonzero(done):
                infos[i] = {"terminal_observation": final[i],
                            "TimeLimit.truncated": bool(truncated[i] and not terminated[i]),
                            "sim_unstable": bool(unstable[i])}
        return obs, reward.astype(np.float32), done, infos

    def close(self) -> None:
        self.env.close()

    def seed(self, seed: int | None = None):
        self._seed = seed
        return [seed] * self.num_envs

    def get_attr(self, attr_name: str, indices=None) -> list[Any]:
        value = getattr(self.env.template, attr_name)
        return [value for _ in self._indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices=None) -> None:
        raise NotImplementedError("the batched env's worlds share one configuration")

    def env_method(self, method_name: str, *args, indices=None, **kwargs) -> list[Any]:
        raise NotImplementedError(f"env_method({method_name!r}) on a batched env")

    def env_is_wrapped(self, wrapper_class, indices=None) -> list[bool]:
        return [False for _ in self._indices(indices)]

    def _indices(self, indices) -> list[int]:
        if indices is None:
            return list(range(self.num_envs))
        return [indices] if isinstance(indices, int) else list(indices)


def make_sb3_vec_env(env_id: str, n_envs: int, env_kwargs: dict[str, Any] | None = None,
                     seed: int = 0, device: str | None = None, max_pitch_deg: float | None = None,
                     unit_actions: bool = True) -> VecMonitor:
    """``n_envs`` worlds of ``env_id`` on MuJoCo Warp as an SB3 VecEnv with VecMonitor."""
    env = BatchedMagbotsEnv(env_id, n_envs, device=device, max_pitch_deg=max_pitch_deg, **(env_kwargs or {}))
    venv = SB3BatchVecEnv(env, unit_actions=unit_actions)
    venv.seed(seed)
    return VecMonitor(venv)
