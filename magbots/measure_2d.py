"""Measurements on 2D structures (closed rings, lattices of rings) in the x-y plane.

- ``area_ratio`` (SPEC.md section 2, items 6-9): deformed over initial area of the inner
  boundary polygon for a ring (the cells' inner faces, segment by segment, in order round
  the ring; at a turned joint the two cells' face lines are cut at their intersection, so
  a corner's overlap or notch does not count), and of the box through the four outer
  vertices for a lattice (the outer
  corners of its four corner rings; the quadrilateral's area, a rectangle at rest).
- ``outlines``: each ring's centreline polygon, for shapes in the JSON and the plots.
- ``shape_name``: the SPEC.md vocabulary for a ring, from its joints' turning.
Energies are those of magbots.measure (the closing joints' film springs included there).
"""

from __future__ import annotations

import mujoco
import numpy as np

from magbots.physics.model import BuiltModel


def polygon_area_m2(points: np.ndarray) -> float:
    """Shoelace area |sum x_i y_{i+1} - x_{i+1} y_i| / 2 of a closed polygon (N, 2)."""
    p = np.asarray(points, dtype=float)
    x, y = p[:, 0], p[:, 1]
    return float(abs(np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y)) / 2.0)


def _rings(built: BuiltModel) -> list[list[list]]:
    """Per ring, per cell, its segments in order (cells are numbered ring by ring)."""
    n = built.scene.structure.n_cells
    out: list[list[list]] = [[[] for _ in range(n)] for _ in range(built.scene.structure.n_rings)]
    for seg in built.segments:
        out[seg.cell // n][seg.cell % n].append(seg)
    return out


def _face_points(built: BuiltModel, data: mujoco.MjData, seg, offset: float) -> np.ndarray:
    """A segment's proximal and distal points on the line at ``offset`` (m) along its
    in-plane face normal (+: the ring's inside), world x-y."""
    frame = data.xmat[seg.body_id].reshape(3, 3)
    start = data.xpos[seg.body_id] + offset * frame[:, 2]
    return np.array([start[:2], (start + seg.length_m * frame[:, 0])[:2]])


def outlines(built: BuiltModel, data: mujoco.MjData, offset: float = 0.0) -> list[np.ndarray]:
    """Per ring, the polygon (N, 2) through every segment's end points on the line
    ``offset`` from the centreline (0: the centreline; +T/2: the inner faces)."""
    out = []
    for ring in _rings(built):
        cells = [[p for seg in cell for p in _face_points(built, data, seg, offset)] for cell in ring]
        if offset != 0.0:  # at a turned joint the two face lines meet at their intersection
            for i in range(len(cells)):
                a, b = cells[i], cells[(i + 1) % len(cells)]
                meet = _intersection(a[-2], a[-1], b[0], b[1])
                if meet is not None:
                    a[-1], b[0] = meet, meet
        out.append(np.array([p for cell in cells for p in cell]))
    return out


def _intersection(p1: np.ndarray, p2: np.ndarray, q1: np.ndarray, q2: np.ndarray) -> np.ndarray | None:
    """Where the lines p1-p2 and q1-q2 meet, unless they are within ~3 degrees of parallel."""
    u, v = p2 - p1, q2 - q1
    cross = u[0] * v[1] - u[1] * v[0]
    if abs(cross) < 0.05 * np.linalg.norm(u) * np.linalg.norm(v):
        return None
    w = q1 - p1
    t = (w[0] * v[1] - w[1] * v[0]) / cross
    return p1 + t * u


def inner_area_m2(built: BuiltModel, data: mujoco.MjData) -> float:
    """Area inside the cells' inner faces of the first ring (m^2)."""
    half = built.scene.structure.cells[0].thickness_m / 2.0
    return polygon_area_m2(outlines(built, data, half)[0])


def outer_vertices(built: BuiltModel, data: mujoco.MjData) -> np.ndarray:
    """The lattice's four outer vertices (4, 2), counter-clockwise from bottom-left: the
    outer corner of each corner ring (the distal end of the cell before that corner,
    on its outer face)."""
    lattice = built.scene.structure.lattice
    p = built.scene.structure.cells_per_side or 1
    rings = _rings(built)
    rows, cols = (1, 1) if lattice is None else (lattice.rows, lattice.cols)
    picks = (
        (0, 4 * p - 1),
        (cols - 1, p - 1),
        ((rows - 1) * cols + cols - 1, 2 * p - 1),
        ((rows - 1) * cols, 3 * p - 1),
    )
    half = built.scene.structure.cells[0].thickness_m / 2.0
    out = []
    for ring, cell in picks:
        seg = rings[ring][cell][-1]
        out.append(_face_points(built, data, seg, -half)[1])
    return np.array(out)


def rest_data(built: BuiltModel) -> mujoco.MjData:
    """An MjData at the model's rest pose (qpos0), kinematics computed; read it, do not
    change it (one per built model, kept on it)."""
    if built.rest_data_cache is None:
        rest = mujoco.MjData(built.model)
        mujoco.mj_kinematics(built.model, rest)
        built.rest_data_cache = rest
    return built.rest_data_cache


def area_m2(built: BuiltModel, data: mujoco.MjData) -> float:
    """The area SPEC.md names: a ring's inner area, or a lattice's outer-vertex box."""
    if built.scene.structure.lattice is None:
        return inner_area_m2(built, data)
    return polygon_area_m2(outer_vertices(built, data))


def area_ratio(built: BuiltModel, data: mujoco.MjData) -> float | None:
    """Deformed over initial area (None for an open chain)."""
    if not built.scene.structure.closed:
        return None
    if built.rest_area_cache_m2 is None:
        built.rest_area_cache_m2 = area_m2(built, rest_data(built))
    return area_m2(built, data) / built.rest_area_cache_m2


def cell_turnings(built: BuiltModel, data: mujoco.MjData) -> np.ndarray:
    """Per joint of the first ring, the turning (rad) of the chord from one cell to the
    next, minus its rest turning: negative = the joint's vertex moved inward."""
    structure = built.scene.structure
    ring = _rings(built)[0]
    headings = []
    for cell in ring:
        start = data.xpos[cell[0].body_id]
        last = cell[-1]
        end = data.xpos[last.body_id] + data.xmat[last.body_id].reshape(3, 3)[:, 0] * last.length_m
        headings.append(np.arctan2(end[1] - start[1], end[0] - start[0]))
    headings = np.array(headings)
    turn = np.roll(headings, -1) - headings - np.array(structure.rest_turning_rad)
    return (turn + np.pi) % (2.0 * np.pi) - np.pi


def shape_name(built: BuiltModel, data: mujoco.MjData, in_contact: bool,
               turn: np.ndarray | None = None, folds: list[str] | None = None) -> str:
    """The ring's shape in SPEC.md's words, from its joints' chord turnings (rad, beyond
    rest; SHAPE_TURNING_RAD is "visibly turned"): the side middles' vertices moved in:
    "star", and "close-packed X" once cells touch; moved out with the films folding:
    "octagon", "close-packed cross" once cells touch; corners opened (or the middles bent
    out): "flower"; else "flat". ``turn`` and ``folds``: cell_turnings and joint_folds at
    ``data`` where the caller has them."""
    turn = cell_turnings(built, data) if turn is None else turn
    p = built.scene.structure.cells_per_side or 1
    corner = np.array([(i + 1) % p == 0 for i in range(len(turn))])
    mid = float(turn[~corner].mean()) if (~corner).any() else 0.0
    cor = float(turn[corner].mean())
    if mid < -SHAPE_TURNING_RAD:
        return "close-packed X" if in_contact else "star"
    if mid > SHAPE_TURNING_RAD and _folded(built, data, turn, folds):
        return "close-packed cross" if in_contact else "octagon"
    if mid > SHAPE_TURNING_RAD or cor < -SHAPE_TURNING_RAD:
        return "flower"
    if cor > SHAPE_TURNING_RAD:
        return "pinched square"
    return "flat"


SHAPE_TURNING_RAD = 0.05


def _folded(built: BuiltModel, data: mujoco.MjData, turn: np.ndarray | None = None,
            folds: list[str] | None = None) -> bool:
    """True when the side middles' joints fold (their film hinges carry the turning)."""
    p = built.scene.structure.cells_per_side or 1
    folds = joint_folds(built, data, turn) if folds is None else folds
    mids = [f for i, f in enumerate(folds) if (i + 1) % p != 0]
    return bool(mids) and all(f == "fold" for f in mids)


def joint_folds(built: BuiltModel, d: mujoco.MjData, turn: np.ndarray | None = None) -> list[str]:
    """Per joint of the first ring: "fold" when its film hinge (within the free range)
    carries more of the turning than the stop and the cells, else "bend" (``turn``:
    cell_turnings at ``d`` where the caller has it)."""
    adr = built.model.jnt_qposadr[built.model.dof_jntid]
    n = built.scene.structure.n_cells
    turn = cell_turnings(built, d) if turn is None else turn
    out = []
    for j in range(n):
        if j < n - 1:
            q = float(d.qpos[adr[built.film_springs[j].index]])
        else:  # the closing joint's angle is its tendon's length
            q = float(d.ten_length[built.closing_springs[0].index])
        lo, hi = built.stops[j].free_range_rad
        within = min(max(q, lo), hi)
        out.append("fold" if abs(within) > 0.5 * abs(turn[j]) else "bend")
    return out
