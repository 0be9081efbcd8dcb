"""What is measured on a (static or moving) state: shape, amplitude, energies, modes.

Energy bookkeeping (SPEC.md section 2; README "Physical model"):
- film strain energy: the film hinges' springs, 1/2 k_fold q^2;
- cell strain energy: the cells' bending hinges, 1/2 (EI/ds) q^2, plus the joint stops
  beyond each joint's free range (the cells pressing on each other and bending there);
- magnetic energy: U = -sum m . B over segments.
Amplitude: the vertical distance between the highest and the lowest point of the deformed
centerline (SPEC.md section 2, item 1).
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import mujoco
import numpy as np

from magbots.physics.magnetic import magnetic_energy_J, moments_world
from magbots.physics.model import BuiltModel


@dataclass(frozen=True)
class Energies:
    film_J: float
    cells_J: float
    magnetic_J: float

    @property
    def strain_J(self) -> float:
        return self.film_J + self.cells_J


def centerline(built: BuiltModel, data: mujoco.MjData) -> np.ndarray:
    """The deformed centerline as (N, 2) points [x, z] in metres, from one end to the other:
    each segment's proximal and distal points (a gap or an opened joint shows as a step)."""
    pts = []
    for seg in built.segments:
        origin = data.xpos[seg.body_id]
        tip = origin + data.xmat[seg.body_id].reshape(3, 3)[:, 0] * seg.length_m
        pts.append(origin[[0, 2]])
        pts.append(tip[[0, 2]])
    out = [pts[0]]
    for p in pts[1:]:
        if np.linalg.norm(p - out[-1]) > 1e-12:
            out.append(p)
    return np.array(out)


def amplitude_m(shape_xz: np.ndarray) -> float:
    return float(np.max(shape_xz[:, 1]) - np.min(shape_xz[:, 1]))


def energies(built: BuiltModel, data: mujoco.MjData) -> Energies:
    q = data.qpos
    dof_to_qpos = built.model.jnt_qposadr[built.model.dof_jntid]
    film = sum(
        0.5 * s.stiffness_Nm_per_rad * q[dof_to_qpos[s.index]] ** 2 for s in built.film_springs
    )
    cells = sum(
        0.5 * s.stiffness_Nm_per_rad * q[dof_to_qpos[s.index]] ** 2 for s in built.cell_springs
    )
    for s in built.closing_springs:  # a ring's closing joint: film spring on a tendon
        film += 0.5 * s.stiffness_Nm_per_rad * data.ten_length[s.index] ** 2
    for s in built.stops:
        length = data.ten_length[s.index]
        lo, hi = s.free_range_rad
        excess = length - min(max(length, lo), hi)
        cells += 0.5 * s.stiffness_Nm_per_rad * excess**2
    magnetic = magnetic_energy_J(moments_world(built, data), built.field_of(data))
    return Energies(float(film), float(cells), magnetic)


def joint_angles(built: BuiltModel, data: mujoco.MjData) -> np.ndarray:
    """Film-hinge angles (rad), one per joint, positive = top side concave."""
    adr = built.model.jnt_qposadr[built.model.dof_jntid]
    return np.array([data.qpos[adr[s.index]] for s in built.film_springs])


def joint_modes(built: BuiltModel, data: mujoco.MjData) -> list[str]:
    """Per joint: "mountain"/"valley" (the sign of the turning of the centerline between the
    middles of the two cells) and "fold"/"bend": fold when the film hinge carries most of
    that turning, bend when the cells' own bending or the stop does."""
    adr = built.model.jnt_qposadr[built.model.dof_jntid]
    angles = _cell_mid_angles(built, data)
    out = []
    for j, s in enumerate(built.film_springs):
        turning = angles[j + 1] - angles[j]
        hinge = data.qpos[adr[s.index]]
        lo, hi = built.stops[j].free_range_rad
        within = min(max(hinge, lo), hi)
        fold = abs(within) > 0.5 * abs(turning) and abs(turning) > 1e-3
        sign = "valley" if turning > 0 else "mountain"
        out.append(f"{sign}-{'fold' if fold else 'bend'}" if abs(turning) > 1e-3 else "flat")
    return out


def shape_name(modes: list[str]) -> str:
    """A name for the whole shape from the joints' modes (SPEC.md section 2 vocabulary)."""
    signs = [m.split("-")[0] for m in modes if m != "flat"]
    if not modes:
        return "single cell"
    if not signs:
        return "flat"
    if all(s == signs[0] for s in signs):
        if all("fold" in m for m in modes if m != "flat"):
            return "V" if signs[0] == "valley" else "inverted V"
        return "arc" if signs[0] == "valley" else "arch"
    alternating = all(a != b for a, b in itertools.pairwise(signs))
    folds = ["fold" in m for m in modes]
    if alternating and len(modes) == 3:
        base = "M" if signs[0] == "mountain" else "W"
        if all(folds):
            return base
        if not folds[0] and not folds[2] and folds[1]:
            return "two arcs"
        return f"{base} (bending)"
    if alternating:
        return "zigzag" if sum(folds) > len(folds) / 2 else "sinusoid"
    return "mixed"


def _cell_mid_angles(built: BuiltModel, data: mujoco.MjData) -> np.ndarray:
    """Tangent angle (rad, CCW from +x) at the middle segment of each cell."""
    by_cell: dict[int, list[int]] = {}
    for seg in built.segments:
        by_cell.setdefault(seg.cell, []).append(seg.body_id)
    out = []
    for cell in sorted(by_cell):
        bodies = by_cell[cell]
        b = bodies[len(bodies) // 2]
        ex = data.xmat[b].reshape(3, 3)[:, 0]
        out.append(np.arctan2(ex[2], ex[0]))
    return np.unwrap(np.array(out))
