"""Penalty contacts of the 2D reference: the substrate (frictionless floor) and the facing end
faces of the two cells of a joint (node to segment, both ways).

Each returns ``(energy_J, gradient, (rows, cols, values))`` over the global displacement
vector (2 dofs per node, x then z). The Hessian is the Gauss-Newton part
``k grad(g) grad(g)^T`` of each active gap ``g`` (exact for the floor; the face contact drops
the small curvature term of the gap, which the line search absorbs).

The face contact's energy is C1 (its gradient continuous): near a flat vertex of a master
polyline (its two segments' normals within 60 deg) a slave's energy blends the two segments'
line gaps with a smoothstep, and near the polyline's first and last vertices it fades out
over a quarter segment. A plain node-to-segment gap has a kink at every vertex, and a slave
pressed on a vertex (two cells' coincident end-face nodes, pressed together at a blocked
A joint) sits in it: Newton and any relaxation stall there at a residual of about the
contact force times the vertex's angle; and a node-to-vertex gap beyond the polyline's end
jumped from 0 to the slave's distance when it crossed the end segment's line. Away from the
blend zones (and at the cells' real corners) the gap is the signed distance to the polyline,
as before.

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

#: Blend zone at a flat vertex of a master polyline, as a fraction of each segment's length.
BLEND_FRACTION = 0.25
#: A vertex is "flat" (its two segments' gaps are blended) when their normals are within 60 deg.
FLAT_COS = 0.5


def _line_gap(d: NDArray, t: NDArray) -> tuple[float, float, NDArray, NDArray]:
    """Gap to a segment's line and its parameter: d = slave - a, t = b - a. Returns
    (g, xi, dg, dxi), the derivatives by (slave, a, b) as 6-vectors."""
    ell2 = float(t @ t)
    ell = ell2**0.5
    n = _ROT_CW @ t / ell
    g = float(d @ n)
    xi = float(d @ t) / ell2
    dg_dt = _ROT_CW.T @ d / ell - g * t / ell2
    dxi_dt = d / ell2 - 2.0 * xi * t / ell2
    return (g, xi, np.concatenate([n, -n - dg_dt, dg_dt]),
            np.concatenate([t / ell2, -t / ell2 - dxi_dt, dxi_dt]))


def _smoothstep(t: float) -> tuple[float, float]:
    """3 t^2 - 2 t^3 on [0, 1], clamped outside, and its derivative."""
    tc = min(1.0, max(0.0, t))
    return tc * tc * (3.0 - 2.0 * tc), (6.0 * tc * (1.0 - tc) if 0.0 < t < 1.0 else 0.0)


def _terminal(
    x: NDArray, s: int, master: NDArray, k: int, start: bool, k_node: float, depth: float
) -> tuple[float, tuple[NDArray, NDArray, NDArray]] | None:
    """The penalty of slave s near the first (``start``) or last vertex of the master
    polyline, on segment k: ``w 0.5 k g^2`` with g the segment's line gap and w a smoothstep
    from 1 at xi = BLEND_FRACTION inside the segment to 0 at BLEND_FRACTION beyond its end."""
    ids = np.array([s, master[k], master[k + 1]])
    xs, a, b = (x[:, i] for i in ids)
    g, xi, dg, dxi = _line_gap(xs - a, b - a)
    if not -depth < g < 0.0:
        return None
    u = xi if start else 1.0 - xi
    w, dw = _smoothstep(0.5 * (1.0 + u / BLEND_FRACTION))
    if w == 0.0:
        return None
    dt = (1.0 if start else -1.0) * 0.5 / BLEND_FRACTION * dxi
    e = 0.5 * k_node * g * g
    grad = w * k_node * g * dg + e * dw * dt
    dofs = np.stack([2 * ids, 2 * ids + 1], axis=1).ravel()
    return w * e, (dofs, grad, w * k_node * np.outer(dg, dg))


def _blend_at_vertex(
    x: NDArray, s: int, master: NDArray, v: int, k_node: float, depth: float
) -> tuple[float, tuple[NDArray, NDArray, NDArray]] | None:
    """The penalty of slave s near the flat interior vertex v of the master polyline: the
    line gaps of its two segments L = (v-1, v) and R = (v, v+1), their energies blended by
    sigma = smoothstep((1 + xi_R / delta - (1 - xi_L) / delta) / 2) (0 on L's side of the
    zone, 1 on R's). The energy is C1 across the vertex (a node-to-segment gap alone has a
    kink there, in which Newton stalls when a slave presses on a vertex: two cells' coincident
    end-face nodes pressed together). Returns (energy, (dofs, gradient, Gauss-Newton
    Hessian)) or None when neither line is penetrated."""
    ids = np.array([s, master[v - 1], master[v], master[v + 1]])
    xs, a, b, c = (x[:, i] for i in ids)
    gL, xiL, dgL, dxiL = _line_gap(xs - a, b - a)
    gR, xiR, dgR, dxiR = _line_gap(xs - b, c - b)
    actL, actR = -depth < gL < 0.0, -depth < gR < 0.0
    if not (actL or actR):
        return None
    sig, dsig_dt = _smoothstep(0.5 * (1.0 + xiR / BLEND_FRACTION - (1.0 - xiL) / BLEND_FRACTION))
    # 6-vectors (slave, a, b) of L and (slave, b, c) of R onto the 8 dofs (s, v-1, v, v+1)
    def on4(vec: NDArray, nodes: tuple[int, int, int]) -> NDArray:
        out = np.zeros(8)
        for j, node in enumerate(nodes):
            out[2 * node : 2 * node + 2] += vec[2 * j : 2 * j + 2]
        return out

    dgL4, dgR4 = on4(dgL, (0, 1, 2)), on4(dgR, (0, 2, 3))
    dt4 = 0.5 * (on4(dxiR, (0, 2, 3)) + on4(dxiL, (0, 1, 2))) / BLEND_FRACTION
    eL = 0.5 * k_node * gL**2 if actL else 0.0
    eR = 0.5 * k_node * gR**2 if actR else 0.0
    energy = (1.0 - sig) * eL + sig * eR
    grad = (1.0 - sig) * (k_node * gL * dgL4 if actL else 0.0) + sig * (k_node * gR * dgR4 if actR else 0.0)
    grad = grad + (eR - eL) * dsig_dt * dt4
    hess = np.zeros((8, 8))
    if actL:
        hess += (1.0 - sig) * k_node * np.outer(dgL4, dgL4)
    if actR:
        hess += sig * k_node * np.outer(dgR4, dgR4)
    dofs = np.stack([2 * ids, 2 * ids + 1], axis=1).ravel()
    return energy, (dofs, grad, hess)


def _node_to_polyline(
    x: NDArray, slaves: NDArray, master: NDArray, k_node: float, depth: float
) -> tuple[float, list[tuple[NDArray, NDArray, NDArray]]]:
    """Slave nodes against the master polyline (a piece of a cell's boundary, node ids in
    counter-clockwise order, so that (tz, -tx) points out of the cell). The gap is the signed
    distance to the polyline: the distance to the closest point, negative behind it (by the
    segment's normal, or at a vertex by the mean normal of its two segments), which keeps the
    penalty energy continuous when a node slides past a vertex. A slave is in contact when
    -depth < gap < 0. Within BLEND_FRACTION of a flat vertex, or of the first or last vertex,
    the energy is the smooth blend of the module doc (_blend_at_vertex, _terminal)."""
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
    flat = np.zeros(len(master), dtype=bool)  # interior vertices whose segments' normals are close
    flat[1:-1] = np.sum(n[:, :-1] * n[:, 1:], axis=0) > FLAT_COS
    for s in slaves:
        d = x[:, s : s + 1] - a
        xi = np.sum(d * t, axis=0) / ell2
        xc = np.clip(xi, 0.0, 1.0)
        dist = np.linalg.norm(d - xc * t, axis=0)
        k = int(np.argmin(dist))
        # the vertex whose blend zone holds the closest point, if it is flat
        v = k if xi[k] < BLEND_FRACTION else k + 1 if xi[k] > 1.0 - BLEND_FRACTION else -1
        if v > 0 and flat[v]:
            got = _blend_at_vertex(x, s, master, v, k_node, depth)
            if got is not None:
                energy += got[0]
                entries.append(got[1])
            continue
        if v == 0 or v == len(master) - 1:
            # near a terminal vertex (where the contact zone ends): the segment's line gap, faded
            # out smoothly over +-BLEND_FRACTION of its length (a node-to-vertex gap there would
            # jump from 0 to the slave's distance as it crosses the line's extension)
            got = _terminal(x, s, master, k, v == 0, k_node, depth)
            if got is not None:
                energy += got[0]
                entries.append(got[1])
            continue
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
