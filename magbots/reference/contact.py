"""Penalty contacts of the 2D reference: the substrate (frictionless floor) and the facing end
faces of the two cells of a joint (node to segment, both ways).

Each returns ``(energy_J, gradient, (rows, cols, values))`` over the global displacement
vector (2 dofs per node, x then z). The Hessian is the Gauss-Newton part
``k grad(g) grad(g)^T`` of each active gap ``g`` (exact for the floor; the face contact drops
the small curvature term of the gap, which the line search absorbs).

Stiffness: every node on contact carries ``k_node = penalty * E_c * W`` (N/m): with the
default ``penalty`` (1000, see :data:`PENALTY`) a cell's weight sinks it by ~1e-10 m and the
-150 mT blocking moment pushes the corners ~1e-7 m into each other (0.005 % of T_c).
docs/fidelity.md shows the answers change little when the penalty is ten times larger.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

#: Default penalty factor: k_node = PENALTY * E_cell * W (N/m); 1000: the two-cell A joint blocked
#: at +10 mT changes by 0.04 % from 1000 to 10000 (100 and 300 land on another contact state).
PENALTY = 1000.0


def floor_penalty(
    X: NDArray, U: NDArray, z_floor: float, k_node: float
) -> tuple[float, NDArray, tuple[NDArray, NDArray, NDArray]]:
    """Frictionless floor ``z >= z_floor`` on every node. X, U: (2, N) positions and
    displacements (m)."""
    pen = X[1] + U[1] - z_floor
    active = np.flatnonzero(pen <= 0.0)  # touching nodes carry stiffness from the start
    grad = np.zeros(2 * X.shape[1])
    dof = 2 * active + 1
    grad[dof] = k_node * pen[active]
    energy = 0.5 * k_node * float(np.sum(pen[active] ** 2))
    return energy, grad, (dof, dof, np.full(active.size, k_node))


_ROT_CW = np.array([[0.0, 1.0], [-1.0, 0.0]])  # (tz, -tx): the outward normal of a CCW boundary


def _node_to_polyline(
    x: NDArray, slaves: NDArray, master: NDArray, k_node: float, depth: float
) -> tuple[float, list[tuple[NDArray, NDArray, NDArray]]]:
    """Slave nodes against the master polyline (a piece of a cell's boundary, node ids in
    counter-clockwise order, so that (tz, -tx) points out of the cell). The gap is the signed
    distance to the polyline: the distance to the closest point, negative behind it (by the
    segment's normal, or at a vertex by the mean normal of its two segments), which keeps the
    penalty energy continuous when a node slides past a vertex. A slave is in contact when
    -depth < gap < 0."""
    energy, entries = 0.0, []
    a, b = x[:, master[:-1]], x[:, master[1:]]
    t = b - a
    ell2 = np.sum(t * t, axis=0)
    ell = np.sqrt(ell2)
    n = (_ROT_CW @ t) / ell
    nv = np.zeros((2, len(master)))  # vertex pseudo-normals
    nv[:, :-1] += n
    nv[:, 1:] += n
    nv /= np.linalg.norm(nv, axis=0)
    for s in slaves:
        d = x[:, s : s + 1] - a
        xi = np.sum(d * t, axis=0) / ell2
        xc = np.clip(xi, 0.0, 1.0)
        dist = np.linalg.norm(d - xc * t, axis=0)
        k = int(np.argmin(dist))
        if 0.0 < xi[k] < 1.0:
            gk = float(d[:, k] @ n[:, k])
            if not -depth < gk < 0.0:
                continue
            nk, tk, dk = n[:, k], t[:, k], d[:, k]
            dg_dt = _ROT_CW.T @ dk / ell[k] - gk * tk / ell2[k]
            dg = np.concatenate([nk, -nk - dg_dt, dg_dt])  # by p, a, b
            ids = np.array([s, master[k], master[k + 1]])
        else:
            v = k if xi[k] <= 0.0 else k + 1
            dv = x[:, s] - x[:, master[v]]
            r = float(np.linalg.norm(dv))
            if r == 0.0 or dv @ nv[:, v] >= 0.0 or r >= depth:
                continue
            gk = -r
            e = -dv / r  # dg/dp
            dg = np.concatenate([e, -e])
            ids = np.array([s, master[v]])
        dofs = np.stack([2 * ids, 2 * ids + 1], axis=1).ravel()
        energy += 0.5 * k_node * gk**2
        entries.append((dofs, k_node * gk * dg, k_node * np.outer(dg, dg)))
    return energy, entries


def face_contact(
    X: NDArray,
    U: NDArray,
    faces: list[tuple[NDArray, NDArray]],
    k_node: float,
    depth: float,
) -> tuple[float, NDArray, tuple[NDArray, NDArray, NDArray]]:
    """Penalty contact between the two cells of each joint: ``faces`` holds, per joint, the
    boundary of the left cell near its right end and of the right cell near its left end
    (bottom, end and top faces, node ids counter-clockwise); each cell's nodes are checked
    against the other's polyline. Nodes both share (under an A joint's film) are skipped."""
    x = X + U
    grad = np.zeros(2 * X.shape[1])
    rows, cols, vals = [], [], []
    energy = 0.0
    for left, right in faces:
        shared = np.intersect1d(left, right)
        ls, rs = np.setdiff1d(left, shared), np.setdiff1d(right, shared)
        for slaves, master in ((rs, left), (ls, right)):
            e, entries = _node_to_polyline(x, slaves, master, k_node, depth)
            energy += e
            for dofs, g, h in entries:
                np.add.at(grad, dofs, g)
                rows.append(np.repeat(dofs, dofs.size))
                cols.append(np.tile(dofs, dofs.size))
                vals.append(h.ravel())
    if rows:
        return energy, grad, (np.concatenate(rows), np.concatenate(cols), np.concatenate(vals))
    empty = np.zeros(0, dtype=int)
    return energy, grad, (empty, empty, np.zeros(0))
