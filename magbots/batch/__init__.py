"""Batched magbots worlds on MuJoCo Warp (the optional extra ``.[gpu]``): thousands of
copies of one scene stepped together on a GPU, or on Warp's CPU device for tests.

| module | holds |
| --- | --- |
| :mod:`magbots.batch.units` | the float32-safe change of units (mm, g, s) of a compiled model |
| :mod:`magbots.batch.buffers` | contact / constraint buffers sized from the scene |
| :mod:`magbots.batch.sim` | :class:`BatchSim`: nworld worlds, field per world, per-world safety |
| :mod:`magbots.batch.vector_env` | the ``gymnasium.vector.VectorEnv`` (each id's vector entry point) |
| :mod:`magbots.batch.sb3` | the stable-baselines3 ``VecEnv`` adapter |
| :mod:`magbots.batch.match` | the batch against MuJoCo C over a field cycle |

Only :mod:`magbots.batch.units` and :mod:`magbots.batch.buffers` import without the extra.
See docs/gpu.md for the measured match errors, buffer sizes and speeds.
"""
