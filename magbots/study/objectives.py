"""What an evaluation measures: per evaluation kind, the named metrics a study may use as
objectives or in constraints.

Kinds and their runs (all through :mod:`magbots.api`, so a study measures what the CLI
measures):

- ``static``: the equilibrium at ``field_mT``, and, only when a metric needs it, the one at
  ``-field_mT`` (each from flat);
- ``crawl``: the paper's crawler cycle (``magbots crawl``);
- ``swim``: the paper's swimmer stroke (``magbots swim``).

A metric is a function of the run's JSON objects. New ones (for instance the 2D scenes'
area range and stiffness ratio) are added with :func:`register_metric`; ``area_ratio`` and
``stiffness_ratio`` already read keys of those names from the static result where a scene
reports them, and fail with a clear error where it does not.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, fields
from typing import Any

from magbots.errors import InputError

KINDS = ("static", "crawl", "swim")


@dataclass(frozen=True)
class Metric:
    """``fn(runs) -> float``: ``runs`` maps "point" (and "reversed", when ``reversed`` is
    set) to static JSON objects, or "crawl" / "swim" to that command's JSON object."""

    name: str
    kind: str
    fn: Callable[[dict[str, Any]], float | None]
    doc: str
    reversed: bool = False  # static: needs the solve at -field_mT too


METRICS: dict[tuple[str, str], Metric] = {}


def register_metric(
    kind: str, name: str, fn: Callable[[dict[str, Any]], float | None], doc: str, reversed: bool = False
) -> Metric:
    """Add a named metric for an evaluation kind (a hook for new objectives)."""
    if kind not in KINDS:
        raise InputError("kind", kind, ", ".join(KINDS))
    metric = Metric(name, kind, fn, doc, reversed)
    METRICS[(kind, name)] = metric
    return metric


def metrics_of(kind: str) -> dict[str, Metric]:
    return {name: m for (k, name), m in METRICS.items() if k == kind}


def _ratio(a: float | None, b: float | None) -> float | None:
    if a is None or b is None:
        return None
    return a / b if b != 0 else math.inf


def _key(name: str) -> Callable[[dict[str, Any]], float | None]:
    def read(runs: dict[str, Any]) -> float | None:
        point = runs["point"]
        if name not in point:
            raise InputError(
                "objective",
                name,
                f"a metric the scene {point['scene']!r} reports (its static result has no {name!r})",
            )
        return point[name]

    return read


for _name, _fn, _doc, _rev in (
    ("amplitude_mm", lambda r: r["point"]["amplitude_mm"], "amplitude at +field_mT (mm)", False),
    ("amplitude_reversed_mm", lambda r: r["reversed"]["amplitude_mm"], "amplitude at -field_mT (mm)", True),
    (
        "fold_bend_ratio",
        lambda r: _ratio(r["point"]["amplitude_mm"], r["reversed"]["amplitude_mm"]),
        "amplitude at +field_mT / amplitude at -field_mT (the paper's structures fold under one sign and "
        "bend under the other; > 1: the + shape is the larger)",
        True,
    ),
    (
        "strain_energy_mJ",
        lambda r: r["point"]["strain_energy_mJ"]["total"],
        "strain energy at +field_mT (mJ)",
        False,
    ),
    (
        "film_share",
        lambda r: _ratio(r["point"]["strain_energy_mJ"]["film"], r["point"]["strain_energy_mJ"]["total"]),
        "film energy / strain energy at +field_mT (folding puts it in the film)",
        False,
    ),
    ("magnetic_energy_mJ", lambda r: r["point"]["magnetic_energy_mJ"], "-sum m.B at +field_mT (mJ)", False),
    ("area_ratio", _key("area_ratio"), "2D scenes: the static result's area_ratio", False),
    ("stiffness_ratio", _key("stiffness_ratio"), "2D scenes: the static result's stiffness_ratio", False),
):
    register_metric("static", _name, _fn, _doc, _rev)


def _steady(r: dict[str, Any]) -> float | None:
    each = r["crawl"]["strain_each_cycle"]
    tail = each[1:] if len(each) > 1 else each
    return sum(tail) / len(tail) if tail else None


for _name, _fn, _doc in (
    (
        "strain_per_cycle",
        lambda r: r["crawl"]["strain_per_cycle"],
        "displacement per cycle / body length (+: forward)",
    ),
    ("steady_strain_per_cycle", _steady, "the mean strain of cycles 2..N (the first starts from rest)"),
    ("speed_mm_s", lambda r: r["crawl"]["speed_mm_s"], "mean forward speed (mm/s)"),
    ("speed_bl_s", lambda r: r["crawl"]["speed_bl_s"], "mean forward speed (body lengths/s)"),
    ("displacement_mm", lambda r: r["crawl"]["displacement_mm"], "forward displacement (mm)"),
):
    register_metric("crawl", _name, _fn, _doc)

for _name, _fn, _doc in (
    ("mean_speed_mm_s", lambda r: r["swim"]["mean_speed_mm_s"], "mean upward speed (mm/s)"),
    ("speed_bl_s", lambda r: r["swim"]["speed_bl_s"], "mean upward speed (body lengths/s)"),
    ("displacement_mm", lambda r: r["swim"]["displacement_mm"], "upward displacement (mm)"),
    (
        "negative_thrust_mm_s",
        lambda r: r["swim"]["phase_velocity_mm_s"]["negative_thrust"],
        "mean velocity in the negative-thrust phase (mm/s)",
    ),
):
    register_metric("swim", _name, _fn, _doc)


def _profile_fields(cls: type, drop: tuple[str, ...] = ("axis", "sign")) -> tuple[str, ...]:
    return tuple(f.name for f in fields(cls) if f.name not in drop)


def evaluation_arguments(kind: str) -> tuple[str, ...]:
    """The bare parameter names an evaluation kind accepts (field and profile parameters)."""
    from magbots.profiles import CrawlerCycle, SwimmerCycle

    if kind == "static":
        return ("field_mT",)
    if kind == "crawl":
        return ("cycles", "reverse", "damping_time_s", *_profile_fields(CrawlerCycle))
    return ("cycles", "damping_time_s", *_profile_fields(SwimmerCycle, ("axis", "cycles")))


#: What each kind runs when a study leaves the argument out.
DEFAULT_ARGUMENTS: dict[str, dict[str, Any]] = {
    "static": {"field_mT": 10.0},
    "crawl": {"peak_mT": 28.0, "cycles": 3},
    "swim": {"cycles": 2},
}
