"""The parameters a study varies: a list of values (categorical), or a numeric range.

A parameter's name is either a dotted key of the scene file (``structure.sides``,
``structure.cell.length_mm``, ``arena.substrate_friction``: any key ``magbots.scene``
accepts) or an argument of the evaluation (``field_mT``; ``peak_mT``, ``frequency_hz`` and
the crawler cycle's shares; the swimmer stroke's fields and shares). A grid takes every
combination, in the order the parameters are written (the last varies fastest); an
optimizer (optuna) draws from the same space.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

Value = bool | int | float | str


@dataclass(frozen=True)
class Choice:
    """A categorical parameter: one of ``values`` (numbers, strings or booleans)."""

    name: str
    values: tuple[Value, ...]

    def grid(self) -> list[Value]:
        return list(self.values)

    def suggest(self, trial: Any) -> Value:
        return trial.suggest_categorical(self.name, list(self.values))

    def distribution(self) -> Any:
        import optuna

        return optuna.distributions.CategoricalDistribution(list(self.values))


@dataclass(frozen=True)
class Range:
    """A numeric parameter in [low, high]: ``steps`` evenly spaced points on a grid (both
    ends included; geometric with ``log``), a continuous draw for an optimizer (integers
    with ``integer``)."""

    name: str
    low: float
    high: float
    steps: int | None = None
    log: bool = False
    integer: bool = False

    def grid(self) -> list[Value]:
        if self.steps is None:
            raise ValueError(f"parameter {self.name!r} needs steps for a grid")
        if self.steps == 1:
            points = np.array([self.low])
        elif self.log:
            points = np.geomspace(self.low, self.high, self.steps)
        else:
            points = np.linspace(self.low, self.high, self.steps)
        if self.integer:
            return sorted({round(float(p)) for p in points})
        return [float(p) for p in points]

    def suggest(self, trial: Any) -> Value:
        if self.integer:
            return trial.suggest_int(self.name, round(self.low), round(self.high), log=self.log)
        return trial.suggest_float(self.name, self.low, self.high, log=self.log)

    def distribution(self) -> Any:
        import optuna

        if self.integer:
            return optuna.distributions.IntDistribution(round(self.low), round(self.high), log=self.log)
        return optuna.distributions.FloatDistribution(self.low, self.high, log=self.log)


Parameter = Choice | Range


def grid_designs(parameters: list[Parameter]) -> list[dict[str, Value]]:
    """Every combination, the first parameter varying slowest."""
    names = [p.name for p in parameters]
    return [
        dict(zip(names, combo, strict=True)) for combo in itertools.product(*(p.grid() for p in parameters))
    ]


def grid_size(parameters: list[Parameter]) -> int:
    return math.prod(len(p.grid()) for p in parameters)
