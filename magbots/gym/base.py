"""The base Gymnasium env of every magbots robot: a scene driven by a uniform field.

Subclasses name their scene and their progress direction (class attributes) and may
override :meth:`MagbotsEnv._reward_terms` or :meth:`MagbotsEnv._extra_observation`; the
field action, the physics loop, the instability guard, reset noise, rendering, pickling
and the info dict are shared here (no copy-paste per robot).

A subclass with its own keyword arguments stores them, calls ``super().__init__(**kwargs)``
and then re-records the pickling arguments with
``EzPickle.__init__(self, my_arg=my_arg, **self._ezpickle_kwargs)`` (see
:class:`magbots.gym.crawler.CrawlerEnv`). Register the env in ``magbots/gym/__init__.py``
with ``_register(id, "module:Class", max_episode_steps)``; the shared tests in
``tests/test_envs.py`` then run over it.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, ClassVar

import gymnasium as gym
import mujoco
import numpy as np
from gymnasium import spaces
from gymnasium.utils import EzPickle

from magbots.diagnostics import collect_warnings, reset_warnings
from magbots.errors import InputError
from magbots.locomotion import DEFAULT_DAMPING_TIME_S, apply_joint_damping
from magbots.physics.builder import build
from magbots.physics.model import BuiltModel
from magbots.presets import get_preset
from magbots.scene import SEGMENT_SHAPES, Scene, load_scene

_AXIS_INDEX = {"x": 0, "z": 2}


def _check_number(name: str, value: object, lo: float, hi: float = math.inf, lo_open: bool = False) -> float:
    ok = isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)
    if ok:
        ok = (value > lo if lo_open else value >= lo) and value <= hi  # type: ignore[operator]
    if not ok:
        bound = f"{'>' if lo_open else '>='} {lo:g}" + (f" and <= {hi:g}" if hi < math.inf else "")
        raise InputError(name, value, f"a finite number {bound}")
    return float(value)  # type: ignore[arg-type]


def _finite_state(data: mujoco.MjData) -> bool:
    """qpos and qvel are finite (one reduction each: a NaN or inf anywhere makes the sum
    non-finite; inf - inf is that NaN, so numpy's "invalid value" warning is expected here)."""
    with np.errstate(invalid="ignore", over="ignore"):
        return math.isfinite(float(data.qpos.sum())) and math.isfinite(float(data.qvel.sum()))


class MagbotsEnv(gym.Env, EzPickle):
    """A magbots scene as a Gymnasium env: the action is the uniform field B (mT).

    Subclasses set ``scene_name``, ``progress_direction`` (unit world vector along which
    progress is rewarded) and ``default_cycle_period_s`` (the paper profile's period, for
    the phase clock in the observation), and document their robot.

    ## Action space

    ``Box(-coil_limit_mT, coil_limit_mT, shape=(n_axes,), float32)``: one entry per field
    axis the scene carries (its ``[field] axes``, in that order: "x" then "z" as listed),
    the field in mT that the coils are asked for. The applied field moves towards it at most
    ``field_slew_mT_per_s`` (the coils' slew rate), linearly over the step, updated every
    ``field_update_dt_s``; with ``field_slew_mT_per_s=math.inf`` it jumps to the action and is
    held for the ``frame_skip`` physics steps. An action that is NaN or outside the bounds
    raises ValueError (naming value and bounds); it is never clipped silently.

    Why a slew limit by default (2000 mT/s, i.e. 20 mT per 10 ms step): the magnetic couple
    is an explicit force in every integrator, and fields that jump by tens of mT every 10 ms
    fling these 2 g robots into the air and whip their segments past 1e3 rad/s, which the
    0.5 ms step no longer resolves: with instantaneous switching, uniform random actions at
    +/-50 mT diverged within 7-280 steps (8 of 8 episodes), at 2000 mT/s none did in 500
    steps (8 of 8), at 5000 mT/s 5 of 8 did. Helmholtz coil drivers reach a few T/s, and the
    paper's profiles ramp at well under 1 T/s, so the limit costs no realism.

    ## Observation space

    ``Box(-inf, inf, shape=(2 n_hinge + 5 + n_axes + 2,), float64)``, in this order
    (``observation_names`` lists every entry):

    | entries | quantity | unit |
    | --- | --- | --- |
    | n_hinge | hinge angles, cell bending and film hinges in dof order (> 0: top concave) | rad |
    | n_hinge | hinge angular velocities | rad/s |
    | 1 | body pitch: the root segment's angle (> 0 = counter-clockwise seen from -y) | rad |
    | 1 | center-of-mass height above z = 0 | mm |
    | 2 | center-of-mass velocity (vx, vz) over the last step | mm/s |
    | 1 | body pitch rate | rad/s |
    | n_axes | the field applied during the last step, per axis | mT |
    | 2 | phase clock sin(2 pi t / T), cos(2 pi t / T), T = ``cycle_period_s`` (0, 0 if T = 0) | 1 |
    | any | the subclass's ``_extra_observation()`` | documented there |

    The horizontal position is left out, so a policy is translation invariant.

    ## Rewards (per step; each term also in ``info["reward_<term>"]``, summing exactly)

    - ``progress`` = progress_reward_weight * (d com . direction) / dt / body_length: the
      body's speed along ``progress_direction`` in body lengths per second;
    - ``field_cost`` = -field_cost_weight * sum_axes (B / coil_limit)^2.

    ## Episode end

    Terminated when MuJoCo reports any warning or the state turns non-finite
    (``info["sim_unstable"] = True``, ``info["sim_warnings"]`` the text; the observation is
    the last finite one, the reward 0). Truncation comes from the registered
    ``max_episode_steps`` (TimeLimit).

    ## Info (step and reset)

    ``time_s``, ``body_position_mm`` (x, z of the center of mass), ``body_velocity_mm_s``
    (vx, vz), ``x_position_mm``, ``z_position_mm``, ``x_velocity_mm_s``, ``z_velocity_mm_s``,
    ``field_mT`` (per axis), ``sim_unstable``, ``sim_warnings``, and (step only) the reward
    terms.

    ## Arguments

    | argument | meaning |
    | --- | --- |
    | scene | scene name or TOML path (default: the class's ``scene_name``) |
    | preset | solver preset (default: the scene's) |
    | timestep_s, integrator | overrides of the preset's (None: keep) |
    | frame_skip | physics steps per env step; dt = timestep * frame_skip |
    | coil_limit_mT | |B| bound per axis (mT); at most the scene's ``[field] coil_limit_mT`` |
    | field_slew_mT_per_s | the coils' slew rate (mT/s, > 0; math.inf: ideal switching) |
    | field_update_dt_s | how often the ramping field is written during a step (s) |
    | damping_time_s | elastomer loss time, hinge damping b = k * tau (s) |
    | substrate_friction | override of the scene's friction (None: keep) |
    | segment_shape | override of the scene's ``segment_shape``, "box" or "capsule" (None: keep) |
    | floor_contact | override of the preset's ``floor_contact``, "shape" or "edges" (None: keep) |
    | progress_reward_weight, field_cost_weight | reward weights |
    | reset_noise_scale | hinge angles and velocities get U(-s, s) noise (rad, rad/s) at reset |
    | cycle_period_s | period of the observation's phase clock (s); 0 turns it off |
    | render_mode | None, "rgb_array" or "human" (needs a display) |
    | width, height | render size (pixels) |

    ## Version history

    - v0: first release.
    """

    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["rgb_array", "human"], "render_fps": 50}

    scene_name: ClassVar[str] = ""
    #: May be overridden per instance before ``super().__init__`` (see _CrawlerBase).
    progress_direction: tuple[float, float, float] = (1.0, 0.0, 0.0)
    default_cycle_period_s: ClassVar[float] = 0.0
    default_frame_skip: ClassVar[int] = 20

    def __init__(
        self,
        scene: str | None = None,
        preset: str | None = None,
        timestep_s: float | None = None,
        integrator: str | None = None,
        frame_skip: int | None = None,
        coil_limit_mT: float = 50.0,
        field_slew_mT_per_s: float = 2000.0,
        field_update_dt_s: float = 1e-3,
        damping_time_s: float = DEFAULT_DAMPING_TIME_S,
        substrate_friction: float | None = None,
        segment_shape: str | None = None,
        floor_contact: str | None = None,
        progress_reward_weight: float = 1.0,
        field_cost_weight: float = 0.01,
        reset_noise_scale: float = 0.01,
        cycle_period_s: float | None = None,
        render_mode: str | None = None,
        width: int = 640,
        height: int = 480,
    ):
        EzPickle.__init__(
            self,
            scene=scene,
            preset=preset,
            timestep_s=timestep_s,
            integrator=integrator,
            frame_skip=frame_skip,
            coil_limit_mT=coil_limit_mT,
            field_slew_mT_per_s=field_slew_mT_per_s,
            field_update_dt_s=field_update_dt_s,
            damping_time_s=damping_time_s,
            substrate_friction=substrate_friction,
            segment_shape=segment_shape,
            floor_contact=floor_contact,
            progress_reward_weight=progress_reward_weight,
            field_cost_weight=field_cost_weight,
            reset_noise_scale=reset_noise_scale,
            cycle_period_s=cycle_period_s,
            render_mode=render_mode,
            width=width,
            height=height,
        )
        scene_obj = load_scene(scene or self.scene_name or "")
        if substrate_friction is not None:
            friction = _check_number("substrate_friction", substrate_friction, 0.0, 10.0)
            scene_obj = dataclasses.replace(
                scene_obj, arena=dataclasses.replace(scene_obj.arena, substrate_friction=friction)
            )
        if segment_shape is not None:
            if segment_shape not in SEGMENT_SHAPES:
                raise InputError("segment_shape", segment_shape, '"box" or "capsule" (or None: the scene\'s)')
            scene_obj = dataclasses.replace(scene_obj, segment_shape=segment_shape)
        preset_obj = get_preset(preset or scene_obj.preset)
        changes: dict[str, object] = {}
        if timestep_s is not None:
            changes["timestep_s"] = _check_number("timestep_s", timestep_s, 0.0, 1.0, lo_open=True)
        if integrator is not None:
            changes["integrator"] = integrator
        if floor_contact is not None:
            changes["floor_contact"] = floor_contact
        if changes:
            preset_obj = preset_obj.with_(**changes)
            preset_obj.__post_init__()  # validate the overrides
        frame_skip = self.default_frame_skip if frame_skip is None else frame_skip
        if isinstance(frame_skip, bool) or not isinstance(frame_skip, int) or frame_skip < 1:
            raise InputError("frame_skip", frame_skip, "an integer >= 1")
        self.coil_limit_mT = _check_number(
            "coil_limit_mT", coil_limit_mT, 0.0, scene_obj.field.coil_limit_mT, lo_open=True
        )  # at most what the scene's coils can give ([field] coil_limit_mT)
        self.progress_reward_weight = _check_number(
            "progress_reward_weight", progress_reward_weight, -math.inf
        )
        self.field_cost_weight = _check_number("field_cost_weight", field_cost_weight, 0.0)
        self.reset_noise_scale = _check_number("reset_noise_scale", reset_noise_scale, 0.0)
        period = self.default_cycle_period_s if cycle_period_s is None else cycle_period_s
        self.cycle_period_s = _check_number("cycle_period_s", period, 0.0)
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise InputError("render_mode", render_mode, "None, " + ", ".join(self.metadata["render_modes"]))
        for name, value in (("width", width), ("height", height)):
            if isinstance(value, bool) or not isinstance(value, int) or value < 2:
                raise InputError(name, value, "an integer >= 2 (pixels)")

        self.scene: Scene = scene_obj
        # the largest |B| an action can ask for: stabilizer dampers that would switch on only
        # above it are left out of the model (identical dynamics, cheaper steps)
        max_field_T = self.coil_limit_mT * 1e-3 * math.sqrt(len(scene_obj.field.axes))
        self.built: BuiltModel = build(scene_obj, preset_obj, max_field_T=max_field_T)
        apply_joint_damping(self.built, damping_time_s)
        self.damping_time_s = float(damping_time_s)
        self.model: mujoco.MjModel = self.built.model
        self.data: mujoco.MjData = mujoco.MjData(self.model)
        self._warning_counts = self.data.warning.number
        self.frame_skip = frame_skip
        self.render_mode = render_mode
        self.width, self.height = width, height
        self.metadata = {**self.metadata, "render_fps": max(1, round(1.0 / self.dt))}

        self.field_axes: tuple[str, ...] = scene_obj.field.axes
        self._axis_index = np.array([_AXIS_INDEX[a] for a in self.field_axes], dtype=int)
        self.action_space = spaces.Box(
            -self.coil_limit_mT, self.coil_limit_mT, shape=(len(self.field_axes),), dtype=np.float32
        )
        direction = np.asarray(self.progress_direction, dtype=float)
        self._direction = direction / np.linalg.norm(direction)
        self.body_length_m = scene_obj.structure.length_m
        self._hinge_dofs = self.built.hinge_dofs
        self._hinge_qpos = self.model.jnt_qposadr[self.model.dof_jntid[self._hinge_dofs]]
        root = self.built.root_dofs
        self._pitch_qpos = (
            int(self.model.jnt_qposadr[self.model.dof_jntid[root[2]]]) if len(root) == 3 else -1
        )
        self._pitch_dof = int(root[2]) if len(root) == 3 else -1
        # The actuators of every action entry, looked up once: ctrl[ids] = B[axis of id].
        acts = [self.built.field_actuators[a] for a in self.field_axes]
        self._ctrl_ids = np.concatenate(acts).astype(int)
        self._ctrl_axis = np.concatenate([np.full(len(ids), i) for i, ids in enumerate(acts)])
        if field_slew_mT_per_s == math.inf:  # ideal coils: the field jumps to the action
            self.field_slew_mT_per_s = math.inf
        else:
            self.field_slew_mT_per_s = _check_number(
                "field_slew_mT_per_s", field_slew_mT_per_s, 0.0, lo_open=True
            )
        self._max_change_mT = self.field_slew_mT_per_s * self.dt
        self._per_dt = 1.0 / self.dt
        update = _check_number("field_update_dt_s", field_update_dt_s, 0.0, 1.0, lo_open=True)
        n_chunks = max(1, min(frame_skip, round(self.dt / update)))
        base, extra = divmod(frame_skip, n_chunks)
        self._chunks = [base + (1 if i < extra else 0) for i in range(n_chunks)]

        mujoco.mj_forward(self.model, self.data)
        self.init_qpos = self.data.qpos.ravel().copy()
        self.init_qvel = self.data.qvel.ravel().copy()
        self._field_mT = np.zeros(len(self.field_axes))
        self._com_m = self._compute_com()
        self._com_vel_m_s = np.zeros(3)
        self._last_obs: np.ndarray | None = None
        n_obs = len(self.observation_names)
        self.observation_space = spaces.Box(-np.inf, np.inf, shape=(n_obs,), dtype=np.float64)
        self._renderer: Any = None
        self._viewer: Any = None

    # -- gymnasium MuJoCo conventions ---------------------------------------------------

    @property
    def dt(self) -> float:
        return float(self.model.opt.timestep) * self.frame_skip

    def set_state(self, qpos: np.ndarray, qvel: np.ndarray) -> None:
        if np.shape(qpos) != (self.model.nq,) or np.shape(qvel) != (self.model.nv,):
            raise InputError(
                "qpos/qvel shapes",
                (np.shape(qpos), np.shape(qvel)),
                f"({self.model.nq},) and ({self.model.nv},)",
            )
        self.data.qpos[:] = qpos
        self.data.qvel[:] = qvel
        mujoco.mj_forward(self.model, self.data)

    @property
    def observation_names(self) -> list[str]:
        names = [f"hinge{i}_angle_rad" for i in range(len(self._hinge_dofs))]
        names += [f"hinge{i}_velocity_rad_s" for i in range(len(self._hinge_dofs))]
        names += ["pitch_rad", "com_z_mm", "com_vx_mm_s", "com_vz_mm_s", "pitch_rate_rad_s"]
        names += [f"field_{a}_mT" for a in self.field_axes]
        names += ["phase_sin", "phase_cos"]
        return names + self._extra_observation_names()

    # -- hooks for subclasses -----------------------------------------------------------

    def _extra_observation_names(self) -> list[str]:
        return []

    def batch_unsupported(self) -> list[str]:
        """What this env computes that the batched env (:mod:`magbots.batch`) does not: an
        overridden reward or extra observations (empty: the batch reproduces it)."""
        out = []
        if type(self)._reward_terms is not MagbotsEnv._reward_terms:
            out.append(f"{type(self).__name__}'s own reward terms")
        if self._extra_observation_names():
            out.append(f"{type(self).__name__}'s extra observations")
        return out

    def _extra_observation(self) -> np.ndarray:
        return np.zeros(0)

    def _task_terminated(self) -> bool:
        """Whether the episode ends for a task reason after this step (the state is fresh:
        kinematics and COM are up to date). Default: never."""
        return False

    def _reward_terms(
        self, com_before_m: np.ndarray, com_after_m: np.ndarray, field_mT: np.ndarray
    ) -> dict[str, float]:
        """Named reward terms; their sum (in this order) is the reward."""
        speed_bl_s = (
            float(np.dot(com_after_m - com_before_m, self._direction)) * self._per_dt / self.body_length_m
        )
        field_cost = float(((field_mT / self.coil_limit_mT) ** 2).sum())
        return {
            "progress": self.progress_reward_weight * speed_bl_s,
            "field_cost": -self.field_cost_weight * field_cost,
        }

    # -- internals ----------------------------------------------------------------------

    def _compute_com(self) -> np.ndarray:
        mujoco.mj_kinematics(self.model, self.data)
        mujoco.mj_comPos(self.model, self.data)
        return self.data.subtree_com[0].copy()

    def _get_obs(self) -> np.ndarray:
        d = self.data
        t = d.time
        if self.cycle_period_s > 0:
            w = 2.0 * math.pi * t / self.cycle_period_s
            clock = (math.sin(w), math.cos(w))
        else:
            clock = (0.0, 0.0)
        pitch = d.qpos[self._pitch_qpos] if self._pitch_qpos >= 0 else 0.0
        pitch_rate = d.qvel[self._pitch_dof] if self._pitch_dof >= 0 else 0.0
        return np.concatenate(
            [
                d.qpos[self._hinge_qpos],
                d.qvel[self._hinge_dofs],
                (
                    pitch,
                    self._com_m[2] * 1e3,
                    self._com_vel_m_s[0] * 1e3,
                    self._com_vel_m_s[2] * 1e3,
                    pitch_rate,
                ),
                self._field_mT,
                clock,
                self._extra_observation(),
            ]
        )

    def _info(self, unstable: bool = False, warnings: list[str] | None = None) -> dict[str, Any]:
        com, vel = self._com_m * 1e3, self._com_vel_m_s * 1e3
        return {
            "time_s": float(self.data.time),
            "body_position_mm": np.array([com[0], com[2]]),
            "body_velocity_mm_s": np.array([vel[0], vel[2]]),
            "x_position_mm": float(com[0]),
            "z_position_mm": float(com[2]),
            "x_velocity_mm_s": float(vel[0]),
            "z_velocity_mm_s": float(vel[2]),
            "field_mT": self._field_mT.copy(),
            "sim_unstable": unstable,
            "sim_warnings": list(warnings or []),
        }

    def _check_action(self, action: Any) -> np.ndarray:
        a = np.asarray(action, dtype=float).reshape(-1)
        if a.shape != self.action_space.shape:
            raise ValueError(
                f"action {action!r} has shape {np.shape(action)}; allowed: shape "
                f"{self.action_space.shape} (field in mT along {', '.join(self.field_axes)})"
            )
        lim = self.coil_limit_mT
        # |a| <= lim, with float32 rounding of the bound itself allowed; NaN fails the test
        if not (np.abs(a) <= lim * (1 + 1e-6)).all():
            raise ValueError(
                f"action {a.tolist()!r} mT is invalid; allowed: finite values in "
                f"[{-lim:g}, {lim:g}] mT (the coil limit) along {', '.join(self.field_axes)}"
            )
        return np.minimum(np.maximum(a, -lim), lim)

    # -- gymnasium API ------------------------------------------------------------------

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        mujoco.mj_resetData(self.model, self.data)
        qpos, qvel = self.init_qpos.copy(), self.init_qvel.copy()
        s = self.reset_noise_scale
        if s > 0:
            qpos[self._hinge_qpos] += self.np_random.uniform(-s, s, size=len(self._hinge_qpos))
            qvel[self._hinge_dofs] += self.np_random.uniform(-s, s, size=len(self._hinge_dofs))
        self.data.qpos[:] = qpos
        self.data.qvel[:] = qvel
        self._field_mT = np.zeros(len(self.field_axes))
        self.data.ctrl[self._ctrl_ids] = 0.0
        mujoco.mj_forward(self.model, self.data)
        reset_warnings(self.data)
        self._com_m = self._compute_com()
        self._com_vel_m_s = np.zeros(3)
        obs = self._get_obs()
        self._last_obs = obs
        if self.render_mode == "human":
            self.render()
        return obs, self._info()

    def _apply_field(self, field_mT: np.ndarray) -> None:
        self.data.ctrl[self._ctrl_ids] = field_mT[self._ctrl_axis] * 1e-3
        # the magnetic stabilizer follows |B| (without it the explicit couple diverges at the
        # coil limit: tests/test_stress.py, the env bang-bang test)
        self.built.set_stabilizer(self.data, math.sqrt(float(np.dot(field_mT, field_mT))) * 1e-3)

    def step(self, action: Any):
        target_mT = self._check_action(action)
        d = self.data
        start_mT = self._field_mT
        # The coils' slew rate: the field moves towards the action by at most slew * dt,
        # linearly, updated every field_update_dt_s (chunks of whole physics steps).
        change = target_mT - start_mT
        if self._max_change_mT < math.inf:
            lim = self._max_change_mT
            change = np.minimum(np.maximum(change, -lim), lim)
        field_mT = start_mT + change
        com_before = self._com_m
        if not change.any():
            self._apply_field(field_mT)
            mujoco.mj_step(self.model, d, self.frame_skip)
        else:
            for k, n in enumerate(self._chunks, start=1):
                self._apply_field(start_mT + change * (k / len(self._chunks)))
                mujoco.mj_step(self.model, d, n)
        # A live view of the warning counters (indexing d.warning[i] costs ~40 us each).
        if self._warning_counts.any() or not _finite_state(d):
            warnings = collect_warnings(d)
            if not _finite_state(d):
                warnings.append(f"non-finite state at t = {d.time:.6g} s")
            self._field_mT = field_mT
            info = self._info(unstable=True, warnings=warnings)
            terms = {k: 0.0 for k in self._reward_terms(com_before, com_before, field_mT)}
            info.update({f"reward_{k}": v for k, v in terms.items()})
            obs = self._last_obs if self._last_obs is not None else np.zeros(self.observation_space.shape)
            return obs, 0.0, True, False, info
        self._field_mT = field_mT
        self._com_m = self._compute_com()
        self._com_vel_m_s = (self._com_m - com_before) * self._per_dt
        terms = self._reward_terms(com_before, self._com_m, field_mT)
        reward = 0.0
        for v in terms.values():
            reward += v
        obs = self._get_obs()
        self._last_obs = obs
        info = self._info()
        info.update({f"reward_{k}": v for k, v in terms.items()})
        terminated = self._task_terminated()
        if self.render_mode == "human":
            self.render()
        return obs, reward, terminated, False, info

    # -- rendering ----------------------------------------------------------------------

    def _field_T(self) -> np.ndarray:
        out = np.zeros(3)
        out[self._axis_index] = self._field_mT * 1e-3
        return out

    def render(self):
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; pass render_mode='rgb_array'")
            return None
        if self.render_mode == "human":
            if self._viewer is None:
                import mujoco.viewer

                try:
                    self._viewer = mujoco.viewer.launch_passive(self.model, self.data)
                except Exception as err:  # no display: say so instead of hanging
                    raise RuntimeError(
                        f"render_mode='human' needs a display: {err}; use render_mode='rgb_array'"
                    ) from err
            self._viewer.sync()
            return None
        if self._renderer is None:
            from magbots.render import SceneRenderer

            self._renderer = SceneRenderer(
                self.model, self.width, self.height, field_ref_T=self.coil_limit_mT * 1e-3
            )
        text = f"t = {self.data.time:.2f} s"
        return self._renderer.render(self.data, self._field_T(), text)

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        if self._viewer is not None:
            self._viewer.close()
            self._viewer = None
