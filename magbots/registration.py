"""The Gymnasium ids of magbots, registered with string entry points (nothing heavy is
imported until an env is made). ``magbots.gym`` calls :func:`register_envs` on import, and
the ``magbots_gymnasium_hook`` that the wheel installs calls it right after ``gymnasium``
itself is first imported, so ``gymnasium.make("magbots/Crawler-v0")`` works with no
explicit import of magbots (Gymnasium 1.x no longer reads plugin entry points)."""

from __future__ import annotations

#: id -> (entry point, max_episode_steps)
ENVS: dict[str, tuple[str, int]] = {
    "magbots/Crawler-v0": ("magbots.gym.crawler:CrawlerEnv", 500),
    "magbots/DualCrawler-v0": ("magbots.gym.crawler:DualCrawlerEnv", 500),
    "magbots/FrogSwimmer-v0": ("magbots.gym.swimmer:FrogSwimmerEnv", 490),
    "magbots/FrogSwimmerControl-v0": ("magbots.gym.swimmer:FrogSwimmerControlEnv", 490),
}
ENV_IDS: list[str] = list(ENVS)


def make_vector_env(env_id: str, num_envs: int, **kwargs):
    """Each id's vector entry point: ``gymnasium.make_vec(id, num_envs=N,
    vectorization_mode="vector_entry_point")`` gives N worlds on MuJoCo Warp
    (:class:`magbots.batch.vector_env.BatchedMagbotsEnv`, the optional extra ``.[gpu]``)."""
    from magbots.batch.vector_env import BatchedMagbotsEnv

    return BatchedMagbotsEnv(env_id, num_envs, **kwargs)


def register_envs() -> None:
    """Register every id once (importing twice must not warn)."""
    from functools import partial

    from gymnasium.envs.registration import register, registry

    for env_id, (entry_point, steps) in ENVS.items():
        if env_id not in registry:
            register(id=env_id, entry_point=entry_point, max_episode_steps=steps,
                     vector_entry_point=partial(make_vector_env, env_id))
