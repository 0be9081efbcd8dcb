"""The crawler and the dual-direction crawler (SPEC 2.3-2.4) as Gymnasium envs."""

from __future__ import annotations

from typing import Any

from gymnasium.utils import EzPickle

from magbots.errors import InputError
from magbots.gym.base import MagbotsEnv
from magbots.profiles import CRAWLERS


class _CrawlerBase(MagbotsEnv):
    """What both crawlers share: progress along the scene's forward x (see CRAWLERS)."""

    default_cycle_period_s = 1.0  # the paper-profile reference, CrawlerCycle(frequency_hz=1)

    def __init__(self, forward_direction: int = +1, **kwargs: Any):
        if forward_direction not in (1, -1) or isinstance(forward_direction, bool):
            raise InputError(
                "forward_direction", forward_direction, "+1 (the scene's forward) or -1 (backward)"
            )
        self.forward_direction = int(forward_direction)
        scene_forward = CRAWLERS[self.scene_name].forward_x
        self.progress_direction = (float(scene_forward * forward_direction), 0.0, 0.0)
        super().__init__(**kwargs)
        EzPickle.__init__(self, forward_direction=forward_direction, **self._ezpickle_kwargs)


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

    ## Arguments

    ``forward_direction`` (+1: reward the scene's forward, -x; -1: reward the other way),
    then every argument of :class:`magbots.gym.base.MagbotsEnv` (preset, frame_skip = 20 by
    default: dt = 10 ms with the balanced preset, coil_limit_mT = 50, damping_time_s,
    substrate_friction, reward weights, reset_noise_scale, render_mode, width, height).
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
