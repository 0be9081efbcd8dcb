"""Registers magbots' Gymnasium ids as soon as ``gymnasium`` is imported, without importing
magbots or gymnasium at interpreter start-up.

``magbots_gymnasium_hook.pth`` (installed next to this module) imports it at start-up; it
only puts a finder on ``sys.meta_path`` that waits for the ``gymnasium`` package to finish
loading, then calls ``magbots.registration.register_envs()`` (string entry points: the envs
themselves are imported when made). A failure here never breaks ``import gymnasium``.
"""

from __future__ import annotations

import sys


class _AfterGymnasium:
    """A meta path finder (duck-typed: importing importlib.abc would cost start-up time)."""

    def find_spec(self, fullname, path, target=None):
        if fullname != "gymnasium":
            return None
        sys.meta_path.remove(self)  # one shot; also keeps the lookup below from recursing
        from importlib.machinery import PathFinder

        spec = PathFinder.find_spec(fullname, path)
        if spec is None or spec.loader is None:
            return spec
        exec_module = spec.loader.exec_module

        def exec_then_register(module):
            exec_module(module)
            try:
                from magbots.registration import register_envs

                register_envs()
            except Exception as e:  # never break gymnasium for a magbots problem
                import warnings

                warnings.warn(f"magbots could not register its Gymnasium envs: {e}", stacklevel=2)

        spec.loader.exec_module = exec_then_register
        return spec


def install() -> None:
    if "gymnasium" in sys.modules:
        from magbots.registration import register_envs

        register_envs()
    elif not any(isinstance(f, _AfterGymnasium) for f in sys.meta_path):
        sys.meta_path.insert(0, _AfterGymnasium())


install()
