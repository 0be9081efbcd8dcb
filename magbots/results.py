"""Typed results of the Python API (:mod:`magbots.api`).

Each result wraps the CLI's JSON object for the same run: ``to_dict()`` returns exactly what
``magbots <command> --json`` prints (README "JSON contract"), so a notebook and a shell
script read the same keys. The documented keys are also typed attributes (units in their
names: mm, mT, mJ, s); keys added later stay reachable with ``result["key"]`` and
``to_dict()``. ``.plot()`` draws the result with matplotlib where a picture helps (the shape
of a static point, the curves of a sweep) and returns the matplotlib Axes.
"""

from __future__ import annotations

import copy
from collections.abc import Callable, Iterator, Mapping, Sequence
from typing import Any

import numpy as np

__all__ = ["CrawlResult", "Result", "StaticPoint", "Sweep", "SwimResult"]


class Result(Mapping):
    """A read-only view of one CLI JSON object (a Mapping of its keys)."""

    #: The command whose ``--json`` output this is (for the repr and the docs).
    command = ""

    def __init__(self, data: Mapping[str, Any]):
        self._data = copy.deepcopy(dict(data))

    def to_dict(self) -> dict[str, Any]:
        """The ``magbots <command> --json`` object (a fresh deep copy)."""
        return copy.deepcopy(self._data)

    def __getitem__(self, key: str) -> Any:
        return self._data[key]

    def __iter__(self) -> Iterator[str]:
        return iter(self._data)

    def __len__(self) -> int:
        return len(self._data)

    def __eq__(self, other: object) -> bool:
        if isinstance(other, Result):
            return type(self) is type(other) and self._data == other._data
        return NotImplemented

    __hash__ = None  # type: ignore[assignment]  # results are values, compared by content

    @property
    def warnings(self) -> list[str]:
        """Every MuJoCo warning and solver problem, as text (empty when all went well)."""
        return list(self._data.get("warnings", []))


def _axes(ax: Any) -> Any:
    """``ax``, or new Axes from pyplot (whose backend matplotlib picks: inline in a notebook,
    a window on a desktop, Agg headless)."""
    if ax is not None:
        return ax
    import matplotlib.pyplot as plt

    _, ax = plt.subplots(figsize=(6, 3))
    return ax


class StaticPoint(Result):
    """One quasi-static equilibrium: ``magbots static --json``.

    Attributes are the contract's keys: ``scene``, ``field_mT``, ``amplitude_mm``,
    ``shape_mm`` ((n, 2) array of [x, z] in mm), ``strain_energy_mJ`` ({film, cells, total}),
    ``magnetic_energy_mJ``, ``mode``, ``joint_modes``, ``converged``, ``warnings``, ``wall_s``;
    for rings and lattices also ``area_ratio`` and, in a sweep, ``snapped`` (the JSON has
    more keys: ``point["contacts"]``, docs/cli.md).
    """

    command = "static"

    scene = property(lambda self: self._data["scene"], doc="the scene name")
    field_mT = property(
        lambda self: self._data["field_mT"],
        doc="the field (mT): along +z for a chain, along the drive axis for a ring or lattice",
    )
    area_ratio = property(
        lambda self: self._data.get("area_ratio"),
        doc="a ring's or lattice's deformed over initial area (None for a chain; docs/metamaterials.md)",
    )
    snapped = property(
        lambda self: bool(self._data.get("snapped", False)),
        doc="in a sweep: the shape jumped to this point (snap-through; energy_released_mJ)",
    )
    amplitude_mm = property(
        lambda self: self._data["amplitude_mm"],
        doc="highest minus lowest point of the deformed centerline (mm; None if not finite)",
    )
    strain_energy_mJ = property(
        lambda self: dict(self._data["strain_energy_mJ"]), doc="{film, cells, total} (mJ)"
    )
    magnetic_energy_mJ = property(
        lambda self: self._data["magnetic_energy_mJ"], doc="-sum m.B (mJ)"
    )
    mode = property(lambda self: self._data.get("mode"), doc="the shape's name (M, W, zigzag...)")
    joint_modes = property(
        lambda self: list(self._data.get("joint_modes", [])), doc="per joint: mountain/valley, fold/bend"
    )
    converged = property(lambda self: bool(self._data["converged"]), doc="the solve met its criterion")
    wall_s = property(lambda self: self._data["wall_s"], doc="wall time of the solve (s)")

    @property
    def shape_mm(self) -> np.ndarray:
        """The deformed centerline, (n, 2) points [x, z] in mm, from one end to the other."""
        return np.asarray(self._data["shape_mm"], dtype=float).reshape(-1, 2)

    def __repr__(self) -> str:
        amp = self.amplitude_mm
        amp_text = "None" if amp is None else f"{amp:.3f}"
        return (
            f"StaticPoint(scene={self.scene!r}, field_mT={self.field_mT:g}, mode={self.mode!r}, "
            f"amplitude_mm={amp_text}, converged={self.converged})"
        )

    def plot(self, ax: Any = None, **line_options: Any) -> Any:
        """Draw the deformed centerline (x, z in mm, equal aspect); returns the Axes."""
        ax = _axes(ax)
        xz = self.shape_mm
        ax.plot(xz[:, 0], xz[:, 1], **({"label": f"{self.field_mT:+g} mT"} | line_options))
        ax.set(xlabel="x (mm)", ylabel="z (mm)", title=f"{self.scene} at {self.field_mT:+g} mT")
        ax.set_aspect("equal", adjustable="datalim")
        return ax


class Sweep(Result):
    """A quasi-static field sweep: ``magbots sweep --json``, ``{"points": [...]}``.

    ``points`` holds one :class:`StaticPoint` per field, in sweep order; ``field_mT``,
    ``amplitude_mm`` and ``strain_energy_mJ`` give the curves as arrays.
    """

    command = "sweep"

    @property
    def points(self) -> list[StaticPoint]:
        return [StaticPoint(p) for p in self._data["points"]]

    @property
    def field_mT(self) -> np.ndarray:
        return np.array([p["field_mT"] for p in self._data["points"]], dtype=float)

    def _curve(self, value: Callable[[dict], float | None]) -> np.ndarray:
        """``value`` of each point, None as NaN."""
        return np.array([_nan(value(p)) for p in self._data["points"]], dtype=float)

    @property
    def amplitude_mm(self) -> np.ndarray:
        return self._curve(lambda p: p["amplitude_mm"])

    @property
    def area_ratio(self) -> np.ndarray:
        """Each point's area ratio (NaN for a chain or a non-finite point)."""
        return self._curve(lambda p: p.get("area_ratio"))

    @property
    def snapped(self) -> np.ndarray:
        """Each point's snap-through flag (bool)."""
        return np.array([bool(p.get("snapped", False)) for p in self._data["points"]], dtype=bool)

    def strain_energy_mJ(self, part: str = "total") -> np.ndarray:
        """One part ("film", "cells" or "total") of the strain energy along the sweep (mJ)."""
        return self._curve(lambda p: p["strain_energy_mJ"][part])

    @property
    def converged(self) -> bool:
        return all(p["converged"] for p in self._data["points"])

    @property
    def warnings(self) -> list[str]:
        return [w for p in self._data["points"] for w in p.get("warnings", [])]

    def __repr__(self) -> str:
        b = self.field_mT
        scene = self._data["points"][0]["scene"] if len(b) else "?"
        return f"Sweep(scene={scene!r}, {len(b)} points, {b[0]:+g} -> {b[-1]:+g} mT)" if len(b) else "Sweep()"

    def plot(self, ax: Any = None) -> Any:
        """Amplitude (left axis, mm) and strain energies (right axis, mJ) against the field;
        returns the amplitude Axes."""
        ax = _axes(ax)
        b = self.field_mT
        ax.plot(b, self.amplitude_mm, "o-", color="C0", label="amplitude")
        ax.set(xlabel="field (mT)", ylabel="amplitude (mm)")
        right = ax.twinx()
        for part, style in (("total", "k-"), ("film", "b--"), ("cells", "r:")):
            right.plot(b, self.strain_energy_mJ(part), style, label=f"{part} strain energy")
        right.set_ylabel("strain energy (mJ)")
        right.legend(loc="best", fontsize="small")
        return ax


def _nan(value: float | None) -> float:
    return float("nan") if value is None else float(value)


class CrawlResult(Result):
    """The paper's crawler cycle on a crawler scene: ``magbots crawl --json``."""

    command = "crawl"

    scene = property(lambda self: self._data["scene"])
    strain_per_cycle = property(
        lambda self: self._data["strain_per_cycle"],
        doc="signed displacement per cycle / body length; + is the scene's forward",
    )
    strain_each_cycle = property(lambda self: list(self._data["strain_each_cycle"]))
    displacement_mm = property(lambda self: self._data["displacement_mm"])
    speed_mm_s = property(lambda self: self._data["speed_mm_s"])
    speed_bl_s = property(lambda self: self._data["speed_bl_s"])
    cycles = property(lambda self: self._data["cycles"])
    completed = property(lambda self: bool(self._data["completed"]))

    def __repr__(self) -> str:
        return (
            f"CrawlResult(scene={self.scene!r}, strain_per_cycle={self.strain_per_cycle:+.4f}, "
            f"speed_mm_s={self.speed_mm_s:+.3f}, completed={self.completed})"
        )

    def plot(self, ax: Any = None) -> Any:
        """Strain of each whole cycle (%); returns the Axes."""
        ax = _axes(ax)
        each = 100 * np.asarray(self.strain_each_cycle, dtype=float)
        ax.bar(np.arange(1, len(each) + 1), each)
        ax.set(xlabel="cycle", ylabel="strain per cycle (%)", title=self.scene)
        return ax


class SwimResult(Result):
    """The paper's frog-swimmer stroke on a swimmer scene: ``magbots swim --json``."""

    command = "swim"

    scene = property(lambda self: self._data["scene"])
    displacement_mm = property(lambda self: self._data["displacement_mm"], doc="upward +")
    duration_s = property(lambda self: self._data["duration_s"])
    mean_speed_mm_s = property(lambda self: self._data["mean_speed_mm_s"])
    speed_bl_s = property(lambda self: self._data["speed_bl_s"])
    phase_velocity_mm_s = property(lambda self: dict(self._data["phase_velocity_mm_s"]))
    completed = property(lambda self: bool(self._data["completed"]))

    def __repr__(self) -> str:
        speed = self.mean_speed_mm_s
        return (
            f"SwimResult(scene={self.scene!r}, mean_speed_mm_s="
            f"{'None' if speed is None else format(speed, '+.3f')}, completed={self.completed})"
        )


def points_of(points: Sequence[Mapping[str, Any]]) -> Sweep:
    """A :class:`Sweep` of static JSON objects in sweep order."""
    return Sweep({"points": [dict(p) for p in points]})
