"""User-facing errors: each names what was wrong, the value, and what is allowed."""

from __future__ import annotations


class MagbotsError(Exception):
    """Base class of every error magbots reports to a user (the CLI prints it as one line)."""


class InputError(MagbotsError, ValueError):
    """A value given by a user is out of its allowed set."""

    def __init__(self, field: str, value: object, allowed: str, where: str | None = None):
        self.field = field
        self.value = value
        self.allowed = allowed
        self.where = where
        prefix = f"{where}: " if where else ""
        super().__init__(f"{prefix}{field} = {value!r} is invalid; allowed: {allowed}")


class SceneError(MagbotsError):
    """A scene file could not be read or does not describe a valid scene."""


class SimulationError(MagbotsError):
    """The simulation produced non-finite state or MuJoCo reported a fatal condition."""
