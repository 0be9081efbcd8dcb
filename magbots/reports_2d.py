"""Static results of 2D structures (rings, lattices) as the CLI's JSON, and the dispatch
that lets `magbots static` / `magbots sweep` serve chains and rings alike.

A 2D point has every key of a 1D point (magbots.reports.static_point) with these readings:
``field_mT`` is the component along the scene's ``field.drive_axis`` (in the ring's
plane), ``amplitude_mm`` the in-plane extent along that axis (max - min of the
centrelines), ``shape_mm`` the first ring's centreline polygon [[x, y], ...], ``mode`` the
ring's shape in SPEC.md's words (magbots.measure_2d.shape_name), ``joint_modes`` per
joint "fold"/"bend" with the sign of its vertex ("in"/"out"). Added keys: ``area_ratio``,
``interaction_energy_mJ`` (null without the magnetic-interaction effect),
``closure_gap_mm``, ``contacts`` (MuJoCo contact points between cells) and
``field_vector_mT``.
"""

from __future__ import annotations

from typing import Any

import mujoco
import numpy as np

from magbots import measure, measure_2d
from magbots.physics.magnetic import moments_world
from magbots.physics.model import BuiltModel
from magbots.scene import Scene

AXIS_INDEX = {"x": 0, "y": 1, "z": 2}


def field_along_T(axis: str, field_mT_value: float) -> np.ndarray:
    """A field of ``field_mT_value`` mT along ``axis`` ("x", "y" or "z"), in tesla."""
    out = np.zeros(3)
    out[AXIS_INDEX[axis]] = field_mT_value * 1e-3
    return out


def field_vector_T(scene: Scene, field_mT_value: float) -> np.ndarray:
    """The CLI's single field value, applied along the scene's drive axis (1D scenes: z,
    vertical, upward positive: unchanged)."""
    return field_along_T(scene.field.drive_axis, field_mT_value)


def make_solver(built: BuiltModel, method: str = "auto"):
    """The static solver for this structure (``method``: auto, newton or relaxation):
    planar (rings and lattices, magbots.statics_planar) or the chains' own."""
    if built.scene.structure.closed:
        from magbots.statics_planar import PlanarStaticSolver

        return PlanarStaticSolver(built, method)
    from magbots.statics import StaticSolver

    return StaticSolver(built, method)


def point(built: BuiltModel, solver, result) -> dict[str, Any]:
    """One static equilibrium as JSON: a chain's or a ring's."""
    if not built.scene.structure.closed:
        from magbots.reports import static_point

        out = static_point(built, solver, result)
        out.setdefault("area_ratio", None)
        return out
    return planar_point(built, solver, result)


def total_moment_Am2(built: BuiltModel, data: mujoco.MjData) -> np.ndarray:
    """Sum of the segments' world moments (the magnetic energy is -this . B)."""
    return moments_world(built, data).sum(axis=0)


def planar_point(built: BuiltModel, solver, result) -> dict[str, Any]:
    m, d = solver.model, solver.data
    mujoco.mj_forward(m, d)
    finite = bool(np.isfinite(d.qpos).all())
    scene = built.scene
    drive = AXIS_INDEX[scene.field.drive_axis]
    outlines = measure_2d.outlines(built, d) if finite else []
    e = measure.energies(built, d) if finite else None
    interaction = built.interaction.energy_J(d) if (finite and built.interaction is not None) else None
    turn = measure_2d.cell_turnings(built, d) if finite else np.zeros(0)
    folded = measure_2d.joint_folds(built, d, turn) if finite else []
    extent = (float(np.ptp(np.vstack(outlines)[:, drive])) * 1e3) if finite else None
    return {
        "scene": scene.name,
        "field_mT": float(result.field_T[drive] * 1e3),
        "field_vector_mT": (np.asarray(result.field_T) * 1e3).tolist(),
        "amplitude_mm": extent,
        "shape_mm": (outlines[0] * 1e3).round(6).tolist() if finite else [],
        "strain_energy_mJ": {"film": e.film_J * 1e3, "cells": e.cells_J * 1e3, "total": e.strain_J * 1e3}
        if e
        else {"film": None, "cells": None, "total": None},
        "magnetic_energy_mJ": e.magnetic_J * 1e3 if e else None,
        "interaction_energy_mJ": interaction * 1e3 if interaction is not None else None,
        "mode": measure_2d.shape_name(built, d, d.ncon > 0, turn, folded) if finite else None,
        "joint_modes": [
            f"{'in' if t < 0 else 'out'}-{f}" if abs(t) > 1e-3 else "flat"
            for t, f in zip(turn, folded, strict=False)
        ],
        "area_ratio": measure_2d.area_ratio(built, d) if finite else None,
        "closure_gap_mm": solver.closure_gap_m() * 1e3 if finite else None,
        "contacts": int(d.ncon),
        "converged": bool(result.converged),
        "relaxation_steps": int(result.steps),
        "static_method": result.method,
        "static_fallback": getattr(result, "fallback", None),
        "force_residual": float(result.residual) if np.isfinite(result.residual) else None,
        "warnings": list(result.warnings),
        "wall_s": float(result.wall_s),
    }


def energy_at(point_: dict[str, Any], moment_Am2: np.ndarray, field_T: np.ndarray) -> float:
    """Total energy (J) of a stored shape at another field: strain + interaction (shape
    only) - m . B."""
    strain = point_["strain_energy_mJ"]["total"] * 1e-3
    interaction = (point_.get("interaction_energy_mJ") or 0.0) * 1e-3
    return strain + interaction - float(np.dot(moment_Am2, field_T))
