"""The frog swimmer and its control robot (SPEC 2.5) as Gymnasium envs.

Thin subclasses of :class:`magbots.gym.base.MagbotsEnv`: the scene, upward progress and
the stroke's period. The physics (planar two-leg model, water, buoyancy, drag) and the
paper's stroke are documented in :mod:`magbots.swimming`.
"""

from __future__ import annotations

from typing import Any

from gymnasium.utils import EzPickle

import magbots.swimming  # noqa: F401  (registers the swimmer scenes' paper profiles)
from magbots.gym.base import MagbotsEnv

#: 7 cycles of 0.35 s (the paper's run) in steps of 5 ms.
SWIMMER_EPISODE_STEPS = 490


class FrogSwimmerEnv(MagbotsEnv):
    """The frog swimmer (SPEC 2.5): a free four-cell chain non-magnetic | A | magnetic | S |
    magnetic | A | non-magnetic (planar model of the four-legged robot: one of its two
    crossed leg pairs) in water, swimming upward against its own weight (1.17 g/ml).

    A vertical field lifts the legs when positive (the asymmetric joints fold the feet away:
    little drag) and sweeps them down when negative (the feet are blocked: a stiff, broad
    paddle); at zero field the robot glides and sinks. The paper's stroke
    (``magbots.profiles.paper_profile("frog-swimmer")``, 7 cycles in 2.45 s) is the baseline.

    ## Action space

    | index | action | unit | range |
    | --- | --- | --- | --- |
    | 0 | B_z, the vertical field (+ = up) | mT | [-coil_limit_mT, coil_limit_mT] |

    ## Observation space

    As :class:`magbots.gym.base.MagbotsEnv`: hinge angles (rad) and rates (rad/s), the root
    pitch (rad), centre-of-mass height (mm) and velocity (vx, vz, mm/s), pitch rate (rad/s),
    the field (mT) and the phase clock sin, cos(2 pi t / 0.35 s). With the scene's default
    "accurate" preset (16 segments per cell) there are 63 hinges: 134 entries
    (``observation_names``).

    ## Rewards

    | term | formula | unit |
    | --- | --- | --- |
    | reward_progress | progress_reward_weight * upward COM speed / body length (31 mm) | 1/s |
    | reward_field_cost | -field_cost_weight * (B_z / coil_limit_mT)^2 | 1 |

    ## Episode end

    Terminated on any MuJoCo warning or non-finite state (``info["sim_unstable"]``); the
    registered id truncates after 490 steps (2.45 s: the paper's 7 strokes).

    ## Arguments

    | argument | default | unit |
    | --- | --- | --- |
    | coil_limit_mT | 200 | mT |
    | frame_skip | 20 (dt = 5 ms with the accurate preset's 0.25 ms step) | steps |
    | preset | the scene's: "accurate", the calibrated, converged model (see below) | |
    | timestep_s, integrator, damping_time_s | as MagbotsEnv | |
    | reward weights, reset_noise_scale, cycle_period_s | as MagbotsEnv | |
    | render_mode, width, height | as MagbotsEnv | |

    ``preset="balanced"`` runs about 4x faster and keeps the swimmer ahead of its control
    (displacement ratio 2.8) but its recovery stroke is 20 % slower than the converged one
    (magbots.swimming, "Calibration").

    ## Version history

    - v0: first release.
    """

    scene_name = "frog-swimmer"
    progress_direction = (0.0, 0.0, 1.0)
    default_cycle_period_s = 0.35
    default_frame_skip = 20

    def __init__(self, coil_limit_mT: float = 200.0, **kwargs: Any):
        super().__init__(coil_limit_mT=coil_limit_mT, **kwargs)
        EzPickle.__init__(self, **self._ezpickle_kwargs)


class FrogSwimmerControlEnv(FrogSwimmerEnv):
    """The frog swimmer's control robot (SPEC 2.5): the swimmer with symmetric, bending-only
    joints in the middle of each leg (its feet cannot fold away), scene
    ``frog-swimmer-control``. Action, observation, rewards, episode and arguments as
    :class:`FrogSwimmerEnv`.

    ## Version history

    - v0: first release.
    """

    scene_name = "frog-swimmer-control"
