"""A ``gymnasium.vector.VectorEnv`` of N copies of a magbots env on MuJoCo Warp.

``gymnasium.make_vec("magbots/Crawler-v0", num_envs=N, vectorization_mode="vector_entry_point")``
returns :class:`BatchedMagbotsEnv` (registered by :mod:`magbots.registration`). Every world
is the registered env (same keyword arguments, same validation: one CPU env is built as the
template and its settings are read, nothing is re-derived) with its physics on Warp:

- action (N, n_axes) in mT, checked as the CPU env checks it (NaN or out of bounds raises
  ValueError naming the value and the coil limit; never clipped silently);
- the field slew limit, its update chunks and the stabilizer onset exactly as the CPU env
  (:class:`magbots.gym.base.MagbotsEnv`), per world, as tensors;
- observation, reward terms (``info["reward_progress"]``, ``info["reward_field_cost"]``,
  summing to the reward), episode end and the phase clock as the CPU env's, float32;
- per-world safety: a world whose state turns non-finite or whose contacts / constraint rows
  overflow their buffers ends its episode with ``terminated``, reward 0, the last finite
  observation and ``info["sim_unstable"][i] = True`` (``info["sim_nonfinite"]``,
  ``info["sim_overflow"]`` say which); it is then reset alone, never stepped on silently;
- truncation after the registered ``max_episode_steps``;
- autoreset in the same step (``AutoresetMode.SAME_STEP``): a finished world's last
  observation is in ``info["final_obs"]`` (mask ``info["_final_obs"]``) and the returned
  observation is its first of the next episode.

``env.device`` names the Warp device ("cpu": Warp's CPU device, for tests; a log line says
so). :meth:`step_tensors` returns torch tensors on that device (no host copy) for pipelines
that stay on the GPU; :meth:`step` returns numpy as Gymnasium expects.
"""

from __future__ import annotations

import math
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.vector import VectorEnv
from gymnasium.vector.utils import batch_space

from magbots.batch.sim import BatchSim
from magbots.errors import InputError
from magbots.gym.base import MagbotsEnv

#: The floor contact the batch builds (see _template_env): the segments' own geoms.
WARP_FLOOR_CONTACT = "shape"


def _template_env(env_id: str, env_kwargs: dict[str, Any]) -> tuple[MagbotsEnv, int | None]:
    spec = gym.spec(env_id)
    # Warp's explicit contact pairs (Preset.floor_contact = "edges", the CPU default) drift
    # from MuJoCo C: on the crawler, 150 steps at 200 mT, 0.033 rad against 7e-5 rad with the
    # segments' own geoms touching the floor (docs/gpu.md). The batch keeps geom contact.
    env_kwargs = {"floor_contact": WARP_FLOOR_CONTACT, **env_kwargs}
    env = gym.make(env_id, **env_kwargs).unwrapped
    if not isinstance(env, MagbotsEnv):
        raise InputError("env_id", env_id, "a magbots env id (magbots.registration.ENV_IDS)")
    unsupported = env.batch_unsupported()
    if unsupported:
        raise NotImplementedError(
            f"{env_id}: the batched env does not compute {', '.join(unsupported)}; "
            "use the CPU envs for it")
    return env, spec.max_episode_steps


class BatchedMagbotsEnv(VectorEnv):
    """N worlds of a registered magbots env on MuJoCo Warp (see the module docstring).

    Args:
        env_id: a registered magbots id ("magbots/Crawler-v0", ...).
        num_envs: number of worlds.
        device: Warp device ("cpu", "cuda:0") or None (Warp's default: a GPU if present).
        max_episode_steps: default the id's registered value.
        solver, iterations: the batch's solver ("Newton" or "CG") and iteration limit
            (default: the preset's; see :class:`magbots.batch.sim.BatchSim`, docs/gpu.md).
        hessian: Newton's Hessian, "rebuilt" (default, float32-safe) or "incremental"
            (:mod:`magbots.batch.newton`); ``direction_shift`` its search direction's damping
            (default: BatchSim's).
        max_pitch_deg: the training gait guard of magbots.training (None: off): a world
            whose body pitch leaves +/- this ends its episode (``info["pitch_guard"]``).
        **env_kwargs: the env's keyword arguments (as ``gymnasium.make``).
    """

    def __init__(self, env_id: str, num_envs: int, device: str | None = None,
                 max_episode_steps: int | None = None, max_pitch_deg: float | None = None,
                 solver: str | None = None, iterations: int | None = None, hessian: str = "rebuilt",
                 direction_shift: float | None = None, **env_kwargs: Any):
        import torch

        env_kwargs.pop("render_mode", None)
        tpl, registered_steps = _template_env(env_id, env_kwargs)
        self.template = tpl
        self.env_id = env_id
        self.num_envs = int(num_envs)
        shift = {} if direction_shift is None else {"direction_shift": direction_shift}
        self.sim = BatchSim(tpl.built, self.num_envs, device=device, solver=solver, iterations=iterations,
                            hessian=hessian, **shift)
        self.device = self.sim.device
        self.on_cpu = self.sim.on_cpu
        tdev = self.sim.torch_device
        self._t = torch
        self.max_episode_steps = max_episode_steps or registered_steps or 10**9
        if max_pitch_deg is not None and not (
                isinstance(max_pitch_deg, int | float) and 0 < max_pitch_deg < math.inf):
            raise InputError("max_pitch_deg", max_pitch_deg, "None or a number of degrees > 0")
        self.max_pitch_rad = math.inf if max_pitch_deg is None else math.radians(max_pitch_deg)
        self.single_action_space = tpl.action_space
        self.single_observation_space = spaces.Box(
            -np.inf, np.inf, shape=tpl.observation_space.shape, dtype=np.float32)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.metadata = {"autoreset_mode": gym.vector.AutoresetMode.SAME_STEP,
                         "render_modes": []}
        self.render_mode = None
        self.observation_names = tpl.observation_names
        # the template's settings, as tensors
        f32 = torch.float32
        self.dt = float(tpl.dt)
        self._chunks = list(tpl._chunks)
        self._max_change_mT = float(tpl._max_change_mT)
        self._coil = float(tpl.coil_limit_mT)
        self._direction = torch.as_tensor(tpl._direction, dtype=f32, device=tdev)
        self._hinge_q = torch.as_tensor(tpl._hinge_qpos.astype(np.int64), device=tdev)
        self._hinge_v = torch.as_tensor(tpl._hinge_dofs.astype(np.int64), device=tdev)
        self._pitch_q, self._pitch_v = int(tpl._pitch_qpos), int(tpl._pitch_dof)
        n_axes = len(tpl.field_axes)
        self._field_mT = torch.zeros((self.num_envs, n_axes), dtype=f32, device=tdev)
        self._steps = torch.zeros(self.num_envs, dtype=torch.int64, device=tdev)
        self._com = torch.zeros((self.num_envs, 3), dtype=f32, device=tdev)
        self._com_vel = torch.zeros_like(self._com)
        self._last_obs = torch.zeros((self.num_envs, *self.single_observation_space.shape), dtype=f32,
                                     device=tdev)
        self._init_qpos = torch.as_tensor(tpl.init_qpos, dtype=f32, device=tdev).expand(self.num_envs, -1)
        self._init_qvel = torch.as_tensor(tpl.init_qvel, dtype=f32, device=tdev).expand(self.num_envs, -1)
        self._gen = torch.Generator(device=tdev)
        self._gen.manual_seed(0)

    # -- helpers ------------------------------------------------------------------------------

    def _check_actions(self, actions) -> Any:
        t = self._t
        a = t.as_tensor(np.asarray(actions) if not isinstance(actions, t.Tensor) else actions,
                        dtype=t.float32, device=self.sim.torch_device)
        shape = (self.num_envs, *self.single_action_space.shape)
        if tuple(a.shape) != shape:
            raise ValueError(f"actions have shape {tuple(a.shape)}; allowed: {shape} (field in mT)")
        lim = self._coil
        ok = a.abs() <= lim * (1 + 1e-6)  # NaN fails this test
        if not bool(ok.all()):
            bad = a[~ok.all(dim=1)][0].tolist()
            raise ValueError(
                f"action {bad!r} mT is invalid; allowed: finite values in [{-lim:g}, {lim:g}] mT "
                f"(the coil limit) along {', '.join(self.template.field_axes)}")
        return a.clamp(-lim, lim)

    def _obs(self):
        t = self._t
        s = self.sim
        qpos, qvel = s.qpos_si(), s.qvel_si()
        n = self.num_envs
        zeros = t.zeros(n, device=s.torch_device)
        pitch = qpos[:, self._pitch_q] if self._pitch_q >= 0 else zeros
        pitch_rate = qvel[:, self._pitch_v] if self._pitch_v >= 0 else zeros
        period = self.template.cycle_period_s
        time_s = self._steps.to(t.float64) * self.dt
        if period > 0:
            w = 2.0 * math.pi * time_s / period
            clock = t.stack([t.sin(w), t.cos(w)], dim=1).to(t.float32)
        else:
            clock = t.zeros((n, 2), device=s.torch_device)
        parts = [
            qpos[:, self._hinge_q], qvel[:, self._hinge_v],
            t.stack([pitch, self._com[:, 2] * 1e3, self._com_vel[:, 0] * 1e3,
                     self._com_vel[:, 2] * 1e3, pitch_rate], dim=1),
            self._field_mT, clock,
        ]
        return t.cat(parts, dim=1)

    def _reset_worlds(self, mask) -> None:
        t = self._t
        s = self.sim
        qpos, qvel = self._init_qpos.clone(), self._init_qvel.clone()
        noise = self.template.reset_noise_scale
        if noise > 0:
            nq, nv = len(self._hinge_q), len(self._hinge_v)
            u = t.rand((self.num_envs, nq + nv), generator=self._gen, device=s.torch_device)
            u = (2 * u - 1) * noise
            qpos[:, self._hinge_q] += u[:, :nq]
            qvel[:, self._hinge_v] += u[:, nq:]
        s.reset(mask, qpos, qvel)
        self._field_mT[mask] = 0.0
        self._steps[mask] = 0
        com = s.com_m()
        self._com[mask] = com[mask]
        self._com_vel[mask] = 0.0

    def _info(self, unstable, nonfinite, overflow, terms) -> dict[str, Any]:
        com, vel = self._com * 1e3, self._com_vel * 1e3
        info = {
            "time_s": self._steps.to(self._t.float64) * self.dt,
            "x_position_mm": com[:, 0], "z_position_mm": com[:, 2],
            "x_velocity_mm_s": vel[:, 0], "z_velocity_mm_s": vel[:, 2],
            "field_mT": self._field_mT.clone(),
            "sim_unstable": unstable, "sim_nonfinite": nonfinite, "sim_overflow": overflow,
        }
        info.update({f"reward_{k}": v for k, v in terms.items()})
        return info

    # -- gymnasium API --------------------------------------------------------------------

    def reset(self, *, seed: int | list[int] | None = None, options: dict | None = None):
        t = self._t
        if seed is not None:
            self._gen.manual_seed(int(seed if isinstance(seed, int) else seed[0]))
        all_worlds = t.ones(self.num_envs, dtype=t.bool, device=self.sim.torch_device)
        self._reset_worlds(all_worlds)
        obs = self._obs()
        self._last_obs = obs
        zeros = t.zeros(self.num_envs, device=self.sim.torch_device)
        false = t.zeros(self.num_envs, dtype=t.bool, device=self.sim.torch_device)
        info = self._info(false, false, false, {"progress": zeros, "field_cost": zeros})
        return obs.cpu().numpy(), _numpy(info)

    def step_tensors(self, actions):
        """As :meth:`step`, everything a torch tensor on the env's device."""
        t = self._t
        s = self.sim
        target = self._check_actions(actions)
        start = self._field_mT
        change = target - start
        if self._max_change_mT < math.inf:
            change = change.clamp(-self._max_change_mT, self._max_change_mT)
        field = start + change
        com_before = self._com
        s.clear_flags()
        n_chunks = len(self._chunks)
        for k, n in enumerate(self._chunks, start=1):
            s.set_field_T((start + change * (k / n_chunks)) * 1e-3)
            s.step(n)
        health = s.health()
        unstable = health["unstable"]
        com_after = s.com_m()
        self._field_mT = field
        ok = ~unstable
        com_after = t.where(ok[:, None], com_after, com_before)
        self._com_vel = t.where(ok[:, None], (com_after - com_before) / self.dt, self._com_vel)
        self._com = com_after
        self._steps += 1
        tpl = self.template
        progress = tpl.progress_reward_weight * ((com_after - com_before) @ self._direction) / self.dt \
            / tpl.body_length_m
        field_cost = -tpl.field_cost_weight * ((field / self._coil) ** 2).sum(dim=1)
        progress = t.where(ok, progress, 0.0)
        field_cost = t.where(ok, field_cost, 0.0)
        reward = progress + field_cost
        obs = self._obs()
        obs = t.where(ok[:, None], obs, self._last_obs)
        guard = t.zeros_like(unstable)
        if self.max_pitch_rad < math.inf and self._pitch_q >= 0:
            guard = s.qpos_si()[:, self._pitch_q].abs() > self.max_pitch_rad
        terminated = unstable | guard
        truncated = (self._steps >= self.max_episode_steps) & ~terminated
        info = self._info(unstable, health["nonfinite"], health["overflow"],
                          {"progress": progress, "field_cost": field_cost})
        info["pitch_guard"] = guard
        done = terminated | truncated
        if bool(done.any()):
            info["final_obs"] = obs.clone()
            info["_final_obs"] = done.clone()
            self._reset_worlds(done)
            obs = t.where(done[:, None], self._obs(), obs)
        self._last_obs = obs
        return obs, reward, terminated, truncated, info

    def step(self, actions):
        obs, reward, terminated, truncated, info = self.step_tensors(actions)
        return (obs.cpu().numpy(), reward.cpu().numpy(), terminated.cpu().numpy(),
                truncated.cpu().numpy(), _numpy(info))

    def close_extras(self, **kwargs: Any) -> None:
        self.template.close()


def _numpy(info: dict[str, Any]) -> dict[str, Any]:
    return {k: (v.cpu().numpy() if hasattr(v, "cpu") else v) for k, v in info.items()}

