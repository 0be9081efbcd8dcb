"""Static results as the CLI's JSON contract (README "CLI"). Keys are stable: scripts parse them."""

from __future__ import annotations

from typing import Any

import numpy as np

from magbots import measure
from magbots.physics.model import BuiltModel
from magbots.statics import StaticResult, StaticSolver


def static_point(built: BuiltModel, solver: StaticSolver, result: StaticResult) -> dict[str, Any]:
    """One static equilibrium as the `magbots static --json` object."""
    data = solver.data
    shape = measure.centerline(built, data)
    e = measure.energies(built, data)
    modes = measure.joint_modes(built, data)
    finite = bool(np.isfinite(shape).all())
    return {
        "scene": built.scene.name,
        "field_mT": float(result.field_T[2] * 1e3),  # the CLI's field is vertical (z)
        "amplitude_mm": measure.amplitude_m(shape) * 1e3 if finite else None,
        "shape_mm": (shape * 1e3).round(6).tolist() if finite else [],
        "strain_energy_mJ": {
            "film": e.film_J * 1e3,
            "cells": e.cells_J * 1e3,
            "total": e.strain_J * 1e3,
        }
        if finite
        else {"film": None, "cells": None, "total": None},
        "magnetic_energy_mJ": e.magnetic_J * 1e3 if finite else None,
        "mode": measure.shape_name(modes) if finite else None,
        "joint_modes": modes if finite else [],
        "converged": bool(result.converged),
        "relaxation_steps": int(result.steps),
        "static_method": result.method,
        "static_fallback": result.fallback,
        "force_residual": float(result.residual) if np.isfinite(result.residual) else None,
        "warnings": list(result.warnings),
        "wall_s": float(result.wall_s),
    }
