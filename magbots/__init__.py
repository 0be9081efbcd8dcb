"""magbots: MuJoCo simulator of symmetry-breaking magnetic soft robots (Wu, Ze et al.).

The Python API (:mod:`magbots.api`, results in :mod:`magbots.results`):

>>> import magbots
>>> point = magbots.static("two-cell-a", field_mT=10, preset="fast")   # a StaticPoint
>>> point.converged, point.mode
(True, 'arch')
>>> sorted(point.to_dict())[:4]          # to_dict() is `magbots static --json`
['amplitude_mm', 'area_ratio', 'converged', 'field_mT']

Names are loaded on first use, so ``import magbots`` stays cheap (the Gymnasium hook
imports this package).
"""

import os

# Headless rendering: MuJoCo fixes its GL backend at first import, so choose EGL before any
# submodule imports mujoco (a user's explicit MUJOCO_GL still wins).
os.environ.setdefault("MUJOCO_GL", "egl")

__version__ = "0.1.0"

#: public name -> the module that defines it
_LAZY = {
    "load_scene": "magbots.api",
    "static": "magbots.api",
    "sweep": "magbots.api",
    "crawl": "magbots.api",
    "swim": "magbots.api",
    "chain": "magbots.api",
    "field_vector_T": "magbots.api",
    "with_joint_model": "magbots.api",
    "StaticPoint": "magbots.results",
    "Sweep": "magbots.results",
    "CrawlResult": "magbots.results",
    "SwimResult": "magbots.results",
    "Scene": "magbots.scene",
    "Arena": "magbots.scene",
    "FieldSpec": "magbots.scene",
    "scene_names": "magbots.scene",
    "scene_from_dict": "magbots.scene",
    "Structure": "magbots.design",
    "Cell": "magbots.design",
    "Joint": "magbots.design",
    "Film": "magbots.design",
    "InputError": "magbots.errors",
    "MagbotsError": "magbots.errors",
}

__all__ = ["__version__", *_LAZY]


def __getattr__(name: str):
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'magbots' has no attribute {name!r}")
    import importlib

    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(__all__)
