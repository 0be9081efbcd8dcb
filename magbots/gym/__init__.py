"""Gymnasium environments of magbots, registered on import.

Ids (``gymnasium.make(id)`` works with no import of magbots once magbots is installed: the
installed ``magbots_gymnasium_hook`` registers them when gymnasium is imported; see
``magbots/registration.py``). ``ENV_IDS`` lists them all:

| id | class | episode |
| --- | --- | --- |
| magbots/Crawler-v0 | magbots.gym.crawler:CrawlerEnv | 500 steps of 10 ms (5 paper cycles) |
| magbots/DualCrawler-v0 | magbots.gym.crawler:DualCrawlerEnv | 500 steps of 10 ms |
| magbots/FrogSwimmer-v0 | magbots.gym.swimmer:FrogSwimmerEnv | 490 steps (see the class) |
| magbots/FrogSwimmerControl-v0 | magbots.gym.swimmer:FrogSwimmerControlEnv | 490 steps |

The one list of ids is ``magbots.registration.ENVS``.
"""

from __future__ import annotations

from magbots.gym.base import MagbotsEnv
from magbots.registration import ENV_IDS, register_envs

register_envs()

__all__ = ["ENV_IDS", "MagbotsEnv"]
