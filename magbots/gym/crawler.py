"""The crawler and the dual-direction crawler (SPEC 2.3-2.4) as Gymnasium envs."""

from __future__ import annotations

import math
from typing import Any

import mujoco
import numpy as np
from gymnasium.utils import EzPickle

from magbots.errors import InputError
from magbots.gym.base import MagbotsEnv, _check_number
from magbots.profiles import CRAWLERS


class LowestPoint:
    """The lowest world z (m) of a set of box and capsule geoms, from the current geom_xpos /
    geom_xmat (call after kinematics): a box's centre z - sum_j |R_2j| size_j, a capsule's
    (axis = local z) centre z - |R_22| half-length - radius. The per-geom extents are looked
    up once (this runs every env step)."""

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData, geom_ids: np.ndarray):
        ids = np.asarray(geom_ids, dtype=int)
        size = model.geom_size[ids]
        capsule = model.geom_type[ids] == mujoco.mjtGeom.mjGEOM_CAPSULE
        self._extent = np.where(capsule[:, None], np.c_[0 * size[:, :2], size[:, 1]], size)
        self._offset = np.where(capsule, size[:, 0], 0.0)
        contiguous = len(ids) > 0 and np.array_equal(ids, np.arange(ids[0], ids[0] + len(ids)))
        self._rows = slice(int(ids[0]), int(ids[0]) + len(ids)) if contiguous else ids
        self._xpos, self._xmat = data.geom_xpos, data.geom_xmat  # live views

    def __call__(self) -> float:
        rows = self._rows
        z = self._xpos[rows, 2]
        reach = np.einsum("ij,ij->i", np.abs(self._xmat[rows, 6:9]), self._extent)
        return float((z - reach - self._offset).min())


class _CrawlerBase(MagbotsEnv):
    """What both crawlers share: progress along the scene's forward x (see CRAWLERS), and
    the options that keep the task a crawl (``flight_penalty_weight``,
    ``max_flight_height_mm``, ``healthy_reward``)."""

    default_cycle_period_s = 1.0  # the paper-profile reference, CrawlerCycle(frequency_hz=1)

    def __init__(
        self,
        forward_direction: int = +1,
        flight_penalty_weight: float = 0.0,
        max_flight_height_mm: float | None = None,
        healthy_reward: float = 0.0,
        **kwargs: Any,
    ):
        if forward_direction not in (1, -1) or isinstance(forward_direction, bool):
            raise InputError(
                "forward_direction", forward_direction, "+1 (the scene's forward) or -1 (backward)"
            )
        self.forward_direction = int(forward_direction)
        scene_forward = CRAWLERS[self.scene_name].forward_x
        self.progress_direction = (float(scene_forward * forward_direction), 0.0, 0.0)
        self.flight_penalty_weight = _check_number("flight_penalty_weight", flight_penalty_weight, 0.0)
        self.max_flight_height_mm = (
            None
            if max_flight_height_mm is None
            else _check_number("max_flight_height_mm", max_flight_height_mm, 0.0, lo_open=True)
        )
        self.healthy_reward = _check_number("healthy_reward", healthy_reward, 0.0)
        self._step_flight_mm: float | None = None  # this step's h, computed once (reward)
        super().__init__(**kwargs)
        bodies = {s.body_id for s in self.built.segments}
        # the segments' own boxes or capsules (the floor's edge points lie inside them)
        shapes = (int(mujoco.mjtGeom.mjGEOM_BOX), int(mujoco.mjtGeom.mjGEOM_CAPSULE))
        self._segment_geoms = np.array(
            [g for g in range(self.model.ngeom)
             if int(self.model.geom_bodyid[g]) in bodies and int(self.model.geom_type[g]) in shapes],
            dtype=int,
        )
        self._lowest_point = LowestPoint(self.model, self.data, self._segment_geoms)
        EzPickle.__init__(
            self,
            forward_direction=forward_direction,
            flight_penalty_weight=flight_penalty_weight,
            max_flight_height_mm=max_flight_height_mm,
            healthy_reward=healthy_reward,
            **self._ezpickle_kwargs,
        )

    def flight_height_mm(self) -> float:
        """How far the body's lowest point is above the substrate (mm; 0 when it touches,
        slightly negative within the contact's penetration)."""
        return self._lowest_point() * 1e3

    def _reward_terms(
        self, com_before_m: np.ndarray, com_after_m: np.ndarray, field_mT: np.ndarray
    ) -> dict[str, float]:
        terms = super()._reward_terms(com_before_m, com_after_m, field_mT)
        h = self._step_flight_mm = self.flight_height_mm()
        terms["flight"] = -self.flight_penalty_weight * max(h, 0.0)
        terms["healthy"] = self.healthy_reward
        return terms

    def batch_unsupported(self) -> list[str]:
        """The crawl-keeping options, where switched on: off (the default) their reward term
        is 0 and they never terminate, so the batch's MagbotsEnv terms are the env's."""
        out = [f"{type(self).__name__}'s extra observations"] if self._extra_observation_names() else []
        if self.flight_penalty_weight != 0.0:
            out.append("flight_penalty_weight")
        if self.max_flight_height_mm is not None:
            out.append("max_flight_height_mm")
        if self.healthy_reward != 0.0:
            out.append("healthy_reward")
        return out

    def _task_terminated(self) -> bool:
        limit = self.max_flight_height_mm
        return limit is not None and self._current_flight_mm() > limit

    def _current_flight_mm(self) -> float:
        """h of the current state: this step's (from the reward), else computed now."""
        if self._step_flight_mm is None:
            self._step_flight_mm = self.flight_height_mm()
        return self._step_flight_mm

    def set_state(self, qpos: np.ndarray, qvel: np.ndarray) -> None:
        super().set_state(qpos, qvel)
        self._step_flight_mm = None

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        self._step_flight_mm = None
        return super().reset(seed=seed, options=options)

    def _info(self, unstable: bool = False, warnings: list[str] | None = None) -> dict[str, Any]:
        info = super()._info(unstable, warnings)
        height = self._current_flight_mm() if hasattr(self, "_segment_geoms") else math.nan
        info["flight_height_mm"] = height
        limit = self.max_flight_height_mm
        info["flight_terminated"] = bool(limit is not None and height > limit)
        return info


class CrawlerEnv(_CrawlerBase):
    """The four-cell crawler (SPEC 2.3): 60 mm, asymmetric joints "-/+/+", on a substrate.

    A vertical field (one action entry, B_z in mT, +up) folds joints 0 and 1 and bends
    cells 2-3 when positive (energy storage); releasing it lets the bent cells snap flat
    and grip, and the body steps towards world -x, the scene's forward. The paper's
    hand-made profile (:class:`magbots.profiles.CrawlerCycle`, 28 mT at 1 Hz) makes about
    10 % of the body length per cycle (6 mm/s).

    ## Action space

    | index | action | unit | range |
    | --- | --- | --- | --- |
    | 0 | B_z, the vertical field (+ = up) | mT | [-coil_limit_mT, coil_limit_mT] |

    ## Observation space

    As :class:`magbots.gym.base.MagbotsEnv` (hinge angles and rates, pitch, COM height and
    velocity, the field, the phase clock with T = 1 s); ``observation_names`` lists them.
    With the default "balanced" preset (8 segments per cell) there are 31 hinges: 70 entries.

    ## Rewards

    | term | formula |
    | --- | --- |
    | reward_progress | progress_reward_weight * COM speed along forward / body length (1/s) |
    | reward_field_cost | -field_cost_weight * (B_z / coil_limit_mT)^2 |
    | reward_flight | -flight_penalty_weight * max(h, 0), h = ``info["flight_height_mm"]`` |
    | reward_healthy | healthy_reward, every step the episode runs |

    The terms sum exactly to the reward. ``h`` is the height of the body's lowest point
    above the substrate (mm): 0 while any part touches it. A learned gait may bound (PPO's
    bounded up to 19 mm off the floor); ``flight_penalty_weight`` (per mm, per step; default
    0: off) makes flying cost, and ``max_flight_height_mm`` (default None: off) ends the
    episode (terminated, ``info["flight_terminated"] = True``) once h exceeds it, so the task
    stays a crawl. A flat crawler stands at h ~ 0; a storage stroke lifts its middle, not
    its lowest point. A termination alone rewards ending the episode when the steps left
    would earn less than one lunge: ``healthy_reward`` (per step, default 0: off; as
    Gymnasium's Hopper) makes leaving the floor forfeit the bonus of every step not run.

    ## Arguments

    ``forward_direction`` (+1: reward the scene's forward, -x; -1: reward the other way),
    ``flight_penalty_weight`` (>= 0, reward per mm of flight height per step),
    ``max_flight_height_mm`` (> 0 or None), ``healthy_reward`` (>= 0, reward per step),
    then every argument of
    :class:`magbots.gym.base.MagbotsEnv` (preset, frame_skip = 20 by default: dt = 10 ms
    with the balanced preset, coil_limit_mT = 50, damping_time_s, substrate_friction,
    reward weights, reset_noise_scale, render_mode, width, height).
    Registered as ``magbots/Crawler-v0`` with 500 steps (5 s, five paper cycles) per episode.

    ## Version history

    - v0: first release.
    """

    scene_name = "crawler"


class DualCrawlerEnv(_CrawlerBase):
    """The five-cell dual-direction crawler (SPEC 2.4): 75 mm, asymmetric joints "+/-/-/+".

    Mirror symmetric: a field of one sign and the same field flipped move it in opposite
    directions (by symmetry), so one env trains both ways with ``forward_direction`` (+1:
    reward world +x, -1: reward world -x).

    Action, observation (29 hinges with the balanced preset: 66 entries), rewards and
    arguments as :class:`CrawlerEnv`. Registered as ``magbots/DualCrawler-v0`` with 500 steps
    per episode.

    ## Version history

    - v0: first release.
    """

    scene_name = "dual-crawler"
