"""The Python API: what a notebook calls, and what the command line is a thin layer over.

Units at this surface are the CLI's: mm, mT, mJ, s (SI inside). Every function takes a
scene as a shipped name (``magbots.scene_names()``), a path to a TOML file, or a
:class:`~magbots.scene.Scene` built in code, and returns a typed result whose ``to_dict()``
is exactly the matching ``magbots <command> --json`` object (:mod:`magbots.results`).

>>> import magbots
>>> p = magbots.static("cantilever", field_mT=10, preset="fast")
>>> p.converged, p.mode
(True, 'single cell')
>>> round(p.amplitude_mm)  # the tip's rise under a perpendicular field
6
>>> sorted(p.strain_energy_mJ)
['cells', 'film', 'total']

A design built in code, no TOML file (mm and the scene files' patterns):

>>> s = magbots.chain(cells=2, joints="A", sides="+")
>>> scene = magbots.Scene(name="my-pair", description="two cells on an A joint", structure=s,
...                       effects=frozenset({"magnetic-torque"}), arena=magbots.Arena(support="clamped"))
>>> magbots.static(scene, field_mT=5, preset="fast").converged
True

or from the validated description itself (SI units: m), the same structure:

>>> cells = (magbots.Cell(magnetization=(1.0, 0.0)), magbots.Cell(magnetization=(-1.0, 0.0)))
>>> magbots.Structure(cells=cells, joints=(magbots.Joint(kind="A", side=+1),)) == s
True

Options beyond the documented arguments pass through as keywords to the solver that runs the
command (``static``/``sweep``: :meth:`magbots.statics.StaticSolver.solve`, e.g. ``tolerance``;
``crawl``/``swim``: the profile's parameters, e.g. ``storage_share``), so a new solver option
reaches the API without a new signature.
"""

from __future__ import annotations

import sys
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np

from magbots.errors import InputError
from magbots.presets import Preset
from magbots.results import CrawlResult, StaticPoint, Sweep, SwimResult
from magbots.scene import KNOWN_EFFECTS, FieldSpec, Scene, scene_from_dict
from magbots.scene import load_scene as _load_scene_file

__all__ = [
    "chain",
    "crawl",
    "field_vector_T",
    "load_scene",
    "static",
    "sweep",
    "swim",
    "with_joint_model",
]

SceneLike = Scene | str | Path


def load_scene(name_or_path: SceneLike) -> Scene:
    """A validated scene: a shipped name (``magbots scenes``), or a path to a ``.toml`` file.

    >>> import magbots
    >>> scene = magbots.load_scene("crawler")
    >>> scene.structure.n_cells, sorted(scene.effects)
    (4, ['gravity', 'magnetic-torque', 'substrate'])
    """
    if isinstance(name_or_path, Scene):
        return _checked(name_or_path)
    return _load_scene_file(name_or_path)


def chain(
    cells: int,
    joints: str = "A",
    sides: str = "+",
    magnetization: str | Iterable[str] = "alternating",
    *,
    cell: dict[str, Any] | None = None,
    film: dict[str, Any] | None = None,
    **structure_keys: Any,
):
    """A :class:`~magbots.design.Structure` from the scene files' ``[structure]`` keys: the
    patterns ("S-A-S", "-/+/+"), mm for sizes; ``cell`` and ``film`` are the
    ``[structure.cell]`` / ``[structure.film]`` tables (e.g. ``cell={"length_mm": 10}``).
    Bad values give the scene files' one-line errors.

    >>> import magbots
    >>> s = magbots.chain(cells=4, joints="S-A-S", sides="+", cell={"length_mm": 10.0})
    >>> [j.kind for j in s.joints], round(s.length_m * 1e3, 3)
    (['S', 'A', 'S'], 40.0)
    """
    table: dict[str, Any] = {"cells": cells, "joints": joints, "sides": sides}
    table["magnetization"] = magnetization if isinstance(magnetization, str) else list(magnetization)
    if cell:
        table["cell"] = dict(cell)
    if film:
        table["film"] = dict(film)
    table.update(structure_keys)
    return scene_from_dict({"structure": table}, file="magbots.chain()").structure


def field_vector_T(field_mT: float, scene: SceneLike | None = None) -> np.ndarray:
    """The field vector in tesla of the CLI's one ``--field-mt`` value: along the scene's
    ``field.drive_axis`` (the chains: z, vertical, upward positive; rings and lattices:
    their in-plane axis). Without a scene, the default field's axis (z). One rule with
    :func:`magbots.reports_2d.field_vector_T`, which the CLI uses.

    >>> import magbots
    >>> magbots.field_vector_T(10).tolist()
    [0.0, 0.0, 0.01]
    >>> magbots.field_vector_T(10, "ring-outside").tolist()
    [0.0, 0.01, 0.0]
    """
    from magbots.reports_2d import field_along_T

    axis = FieldSpec.drive_axis if scene is None else load_scene(scene).field.drive_axis
    return field_along_T(axis, float(field_mT))


def static(
    scene: SceneLike, field_mT: float, preset: Preset | str | None = None, method: str = "auto",
    joints: str | None = None, **options: Any,
) -> StaticPoint:
    """The quasi-static equilibrium at one field (``magbots static``): vertical (z) for the
    chains, along the scene's in-plane ``field.drive_axis`` for rings and lattices.

    ``preset``: "fast", "balanced" or "accurate" (default: the scene's own). ``method``:
    "auto", "newton" or "relaxation" (``--method``; docs/statics.md). ``joints``: the joint
    model (``--joints``, see :func:`with_joint_model`; default: the scene's own). ``options``
    go to :meth:`~magbots.statics.StaticSolver.solve`.

    >>> import magbots
    >>> p = magbots.static("two-cell-a", field_mT=-5, preset="fast")
    >>> p.scene, p.field_mT, p.converged
    ('two-cell-a', -5.0, True)
    >>> p.shape_mm.shape[1]
    2
    """
    from magbots.reports_2d import field_vector_T as scene_field_T
    from magbots.reports_2d import point

    _check_field("field_mT", field_mT)
    built, solver = _solver(with_joint_model(scene, joints), preset, method)
    result = solver.solve(scene_field_T(built.scene, field_mT), **options)
    return StaticPoint(point(built, solver, result))


def sweep(
    scene: SceneLike,
    from_mT: float,
    to_mT: float,
    steps: int,
    preset: Preset | str | None = None,
    progress: bool = False,
    method: str = "auto",
    both_ways: bool = False,
    joints: str | None = None,
    **options: Any,
) -> Sweep:
    """Equilibria at ``steps + 1`` fields from ``from_mT`` to ``to_mT`` (``magbots sweep``);
    each point starts from the previous one (its shape and its contact forces), so sweeping
    up and down can differ (hysteresis). ``both_ways``: from ``from_mT`` to ``to_mT`` and
    back (2 steps + 1 points). Each point says its ``direction`` ("start", "up", "down") and
    whether the shape ``snapped`` there, with the ``energy_released_mJ`` (see
    :mod:`magbots.commands.sweep`). ``progress`` shows a tqdm bar on stderr; ``method`` as
    for :func:`static`; ``options`` go to every solve.

    >>> import magbots
    >>> s = magbots.sweep("cantilever", from_mT=0, to_mT=20, steps=2, preset="fast")
    >>> s.field_mT.tolist()
    [0.0, 10.0, 20.0]
    >>> bool(s.amplitude_mm[2] > s.amplitude_mm[1] > s.amplitude_mm[0])
    True
    """
    from magbots.reports_2d import energy_at, point, total_moment_Am2
    from magbots.reports_2d import field_vector_T as scene_field_T
    from magbots.statics_planar import SNAP_JUMP_RAD

    _check_field("from_mT", from_mT)
    _check_field("to_mT", to_mT)
    if isinstance(steps, bool) or not isinstance(steps, int | np.integer) or steps < 1:
        raise InputError("steps", steps, "an integer >= 1")
    built, solver = _solver(with_joint_model(scene, joints), preset, method)
    fields = sweep_fields_mT(float(from_mT), float(to_mT), int(steps), both_ways)
    iterator: Iterable[float] = fields
    if progress:
        from tqdm import tqdm

        iterator = tqdm(fields, desc=f"sweep {built.scene.name}", unit="pt", file=sys.stderr)
    points: list[dict] = []
    hinge_qpos = solver.model.jnt_qposadr[solver.model.dof_jntid[built.hinge_dofs]]
    previous_q = previous_m = None
    for i, b in enumerate(iterator):
        field_T = scene_field_T(built.scene, float(b))
        result = solver.solve(field_T, **options)
        p = point(built, solver, result)
        q = solver.data.qpos[hinge_qpos].copy()
        moment = total_moment_Am2(built, solver.data)
        p["direction"] = "start" if i == 0 else ("up" if fields[i] > fields[i - 1] else "down")
        p["snapped"], p["energy_released_mJ"] = False, 0.0
        jump = 0.0 if previous_q is None else float(np.max(np.abs(q - previous_q), initial=0.0))
        # only between equilibria: an unconverged point (a relaxation that ran out of steps)
        # is no state the energy released could be counted to (issue 10: -0.9 mJ "released")
        if previous_q is not None and p["strain_energy_mJ"]["total"] is not None and p["converged"]:
            # a jump of the shape where the previous equilibrium's branch ended (2D: Newton
            # from it found no stable state; chains: any jump) is a snap-through
            if jump > SNAP_JUMP_RAD and getattr(result, "branch_lost", True):
                released = energy_at(points[-1], previous_m, field_T) - energy_at(p, moment, field_T)
                p["snapped"], p["energy_released_mJ"] = True, released * 1e3
        p["hinge_jump_rad"] = jump
        points.append(p)
        previous_q, previous_m = q, moment
    return Sweep({"points": points})


def sweep_fields_mT(start_mT: float, stop_mT: float, steps: int, both_ways: bool = False) -> np.ndarray:
    """The fields of a sweep: ``steps + 1`` from start to stop, and back with ``both_ways``."""
    up = np.linspace(start_mT, stop_mT, steps + 1)
    return np.concatenate([up, up[-2::-1]]) if both_ways else up


def crawl(
    scene: SceneLike,
    peak_mT: float = 28.0,
    cycles: int = 5,
    frequency_hz: float = 1.0,
    reverse: bool = False,
    preset: Preset | str | None = None,
    joints: str | None = None,
    **options: Any,
) -> CrawlResult:
    """The paper's crawler cycle on a crawler scene (``magbots crawl``): strain per cycle,
    displacement and speed along the scene's forward direction. ``joints``: the joint model
    (see :func:`with_joint_model`). ``options`` go to
    :func:`magbots.locomotion.crawl` (``damping_time_s``, the profile's shares).

    >>> import magbots
    >>> r = magbots.crawl("crawler", peak_mT=28, cycles=1, preset="fast")
    >>> r.completed, r.cycles, len(r.strain_each_cycle)
    (True, 1, 1)
    """
    from magbots import locomotion

    if isinstance(peak_mT, bool) or not isinstance(peak_mT, int | float) or not peak_mT > 0:
        raise InputError("peak_mT", peak_mT, "a peak field > 0 mT (use reverse=True to flip it)")
    _check_field("peak_mT", peak_mT)
    return CrawlResult(
        locomotion.crawl(
            with_joint_model(scene, joints),
            peak_mT=peak_mT,
            cycles=cycles,
            frequency_hz=frequency_hz,
            reverse=reverse,
            preset=preset,
            **options,
        )
    )


def swim(
    scene: SceneLike, cycles: int = 7, preset: Preset | str | None = None, joints: str | None = None,
    **options: Any,
) -> SwimResult:
    """The paper's frog-swimmer stroke on a swimmer scene (``magbots swim``): upward
    displacement, mean speed and the velocity in each phase. ``options`` go to
    :func:`magbots.swimming.swim` (``damping_time_s``, the stroke's parameters). The
    paper's numbers need ``preset="accurate"`` (docs/physics.md). ``joints``: the joint
    model (see :func:`with_joint_model`)."""
    from magbots import swimming

    return SwimResult(swimming.swim(with_joint_model(scene, joints), cycles=cycles, preset=preset, **options))


def with_joint_model(scene: SceneLike, joints: str | None) -> Scene:
    """The scene with its structure's joint model replaced (``--joints``): ``"fe"``
    (assets/joints.toml, derived from the FE reference, docs/fidelity.md; the default),
    ``"fitted"`` (assets/joints-fitted.toml, fitted to the paper) or the path of a joints
    TOML file; ``None`` keeps the scene's own (its ``[structure] joint_model``).

    >>> import magbots
    >>> magbots.load_scene("eight-cell").structure.joint_model
    'fe'
    >>> magbots.load_scene("crawler").structure.joint_model  # its locomotion was fitted with them
    'fitted'
    >>> magbots.with_joint_model("crawler", "fe").structure.joint_model
    'fe'
    """
    import dataclasses

    from magbots.physics.joint_model import joint_defaults

    loaded = load_scene(scene)
    if joints is None or joints == loaded.structure.joint_model:
        return loaded
    if not isinstance(joints, str):
        raise InputError("joints", joints, '"fe", "fitted" or the path of a joints .toml file')
    try:
        joint_defaults(joints)  # one clear error for an unknown name or a bad file
    except InputError as e:
        raise InputError("joints", joints, e.allowed) from None
    return dataclasses.replace(loaded, structure=dataclasses.replace(loaded.structure, joint_model=joints))


# --------------------------------------------------------------------------- helpers


def _solver(scene: SceneLike, preset: Preset | str | None, method: str = "auto"):
    from magbots.physics import build
    from magbots.reports_2d import make_solver

    built = build(load_scene(scene), preset)
    return built, make_solver(built, method)


def _check_field(name: str, value: Any) -> None:
    from magbots.commands._common import MAX_FIELD_MT

    ok = isinstance(value, int | float | np.floating) and not isinstance(value, bool)
    if not ok or not np.isfinite(value) or abs(value) > MAX_FIELD_MT:
        raise InputError(name, value, f"a finite field in mT within +/-{MAX_FIELD_MT:g}")


def _checked(scene: Scene) -> Scene:
    """The checks a scene file gets, for a Scene built in code (effects are known, the
    magnetic torque is there, and the effects fit the support)."""
    effects = frozenset(scene.effects)
    unknown = sorted(effects - set(KNOWN_EFFECTS))
    if unknown:
        raise InputError("Scene.effects", unknown, "effects among " + ", ".join(KNOWN_EFFECTS))
    if "magnetic-torque" not in effects:
        raise InputError("Scene.effects", sorted(effects), 'a set that includes "magnetic-torque"')
    if "substrate" in effects and scene.arena.support == "clamped":
        raise InputError("Scene.effects", sorted(effects), 'no "substrate" for a clamped structure')
    if "buoyancy" in effects and "gravity" not in effects:
        raise InputError("Scene.effects", sorted(effects), '"gravity" wherever "buoyancy" is named')
    return scene if isinstance(scene.effects, frozenset) else Scene(**{**scene.__dict__, "effects": effects})
