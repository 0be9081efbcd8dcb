"""The static problem of a planar hinge structure in closed form: total potential energy of
the generalized coordinates and the unilateral contact constraints, with exact first and
second derivatives (docs/statics.md).

The generalized coordinates q are MuJoCo's ``qpos`` (hinges and slides only, nq = nv).
Kinematics is the product of exponentials of a planar tree: every hinge turns about an axis
normal to the plane (x-z with normal -y for the 1D chains; x-y with normal +z for rings),
every slide translates in the plane and sits before any hinge on its path (a root's
translations). A point p of body b with reference position p0 (q = 0) is then

    p(q) = U q + c + sum_h R(phi_h) d_h,        phi_h = C_h . q,

over the hinges h on b's path, with d_h the reference vector from the anchor of h to the
next anchor (or to p0), C_h the cumulative hinge-sign row (phi_h is the pitch of h's body)
and U the slides' in-plane axes. Its Jacobian and Hessian follow in closed form and cost a
few dense (points x hinges) products per evaluation.

Energy (J):
    E(q) = sum_dof 1/2 k (q - q_ref)^2                    joint springs (film, cells)
         + sum_tendon 1/2 k (L - clamp(L, lo, hi))^2      dead-band stops, L = J_t q
         + g sum_b m_b z_com,b(q)                          gravity (in the plane's "up")
         - sum_s m_s(q) . B                                the field on each moment
Inequalities g(q) >= 0 (m): the floor gap of each contact point, z(p) - r - z_floor
(box: its four corners in the plane, r = 0; capsule: its two end-sphere centres, r = its
radius; sphere: its centre, r = its radius).
Equalities c(q) = 0: point coincidences (PointCoincidence: a ring's loop closure, a
lattice's corner pins) and held point coordinates (PointCoordinates: a compression test's
platens); none on the open chains built today.
Cell contact (CellContact, 2D structures): g(q) = n_B(q) . (p(q) - a_B(q)) >= 0 for a box
corner p against a face of another box B (outward normal n_B turning with B, a_B the face's
midpoint), one inequality per candidate (corner, face) pair.
An extra energy term (``extra_energy``: E, dE/dq, d2E/dq2 or None; e.g. the magnetic interaction of
magbots.statics_planar) is added where a scene names one.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import mujoco
import numpy as np
import scipy.sparse

from magbots.errors import MagbotsError
from magbots.statics_algebra import SparseSum, add_gram, add_symmetric_product, operator

#: the in-plane axes (e1, e2) and the normal n = e1 x e2 of each supported plane; a hinge
#: about +n turns e1 towards e2 (counter-clockwise in the plane)
PLANES = {
    "xz": (np.array([1.0, 0.0, 0.0]), np.array([0.0, 0.0, 1.0]), np.array([0.0, -1.0, 0.0])),
    "xy": (np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0]), np.array([0.0, 0.0, 1.0])),
}


#: entries of the moments' pitch-row matrix above which a sparse product is used (a ring or
#: lattice; the 1D chains stay dense)
SPARSE_ROWS_MIN = 20_000
#: a corner level with a face's end counts as in front of the face within this fraction of
#: the face's half extent (rounding): the segments of cells side by side end at the same
#: places, so every facing corner lies exactly at the ends of the faces across, and whether
#: it is a contact candidate was decided by the last bit of its position (the fast preset's
#: packed lattice at rest had 111 candidates for its 864, on 51 of its 192 touching cell
#: pairs, and at +10 mT its sides passed through each other; docs/metamaterials.md, "Cell
#: contact in the lattices" item 7)
FACE_END_TOLERANCE = 1e-9


class NotPlanar(MagbotsError):
    """The model is outside what the closed-form static problem covers (the reason says
    what); the caller falls back to relaxation."""


class PlanarKinematics:
    """Closed-form kinematics of the planar tree of ``model`` (see the module docstring)."""

    def __init__(self, model: mujoco.MjModel, plane: str = "xz"):
        if plane not in PLANES:
            raise ValueError(f"plane {plane!r}: one of {', '.join(PLANES)}")
        self.model, self.plane = model, plane
        self.e1, self.e2, self.normal = PLANES[plane]
        if model.nq != model.nv:
            raise NotPlanar("a ball or free joint (nq != nv)")
        m = model
        data = mujoco.MjData(m)
        data.qpos[:] = 0.0  # the reference: slides at 0, hinges at 0 (the builders' flat pose)
        mujoco.mj_kinematics(m, data)
        self._reference = data
        self.hinges = [j for j in range(m.njnt) if m.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE]
        slides = [j for j in range(m.njnt) if m.jnt_type[j] == mujoco.mjtJoint.mjJNT_SLIDE]
        if len(self.hinges) + len(slides) != m.njnt:
            raise NotPlanar("a joint that is neither a hinge nor a slide")
        self._hinge_index = {j: i for i, j in enumerate(self.hinges)}
        self.sign = np.zeros(len(self.hinges))
        for i, j in enumerate(self.hinges):
            axis = data.xaxis[j]
            s = float(axis @ self.normal)
            if abs(abs(s) - 1.0) > 1e-9:
                raise NotPlanar(f"hinge {m.joint(j).name!r} is not normal to the {plane} plane")
            self.sign[i] = np.sign(s)
        for j in slides:
            if abs(float(data.xaxis[j] @ self.normal)) > 1e-9:
                raise NotPlanar(f"slide {m.joint(j).name!r} leaves the {plane} plane")
        self.nv = m.nv
        self._path = [self._joint_path(b) for b in range(m.nbody)]
        self._body_paths: dict[int, tuple[int, np.ndarray]] = {}  # _body_path's
        # cumulative hinge-sign rows: C[h] . q is the in-plane angle of h's body
        self.C = np.zeros((len(self.hinges), m.nv))
        for b in range(m.nbody):
            row = np.zeros(m.nv)
            for j in self._path[b]:
                if j in self._hinge_index:
                    row[m.jnt_dofadr[j]] += self.sign[self._hinge_index[j]]
                    self.C[self._hinge_index[j]] = row
        self.body_angle_rows = np.array([self._angle_row(b) for b in range(m.nbody)])

    def _joint_path(self, body: int) -> list[int]:
        """Joints from the root to ``body`` inclusive, in MuJoCo's order of application."""
        m = self.model
        chain = []
        while body > 0:
            chain.append(body)
            body = int(m.body_parentid[body])
        out: list[int] = []
        for b in reversed(chain):
            out += list(range(m.body_jntadr[b], m.body_jntadr[b] + m.body_jntnum[b]))
        return out

    def _angle_row(self, body: int) -> np.ndarray:
        hinges = [j for j in self._path[body] if j in self._hinge_index]
        return self.C[self._hinge_index[hinges[-1]]].copy() if hinges else np.zeros(self.nv)

    def to_plane(self, p_world: np.ndarray) -> np.ndarray:
        """World 3-vectors (..., 3) to in-plane coordinates (..., 2)."""
        p = np.asarray(p_world, dtype=float)
        return np.stack([p @ self.e1, p @ self.e2], axis=-1)

    def _hinge_tree(self) -> None:
        """Per hinge: its parent hinge (the previous one on its path, -1 if none), its
        reference anchor, the slides before it, and the ancestor-or-self relation."""
        m, ref = self.model, self._reference
        nh = len(self.hinges)
        self.parent = np.full(nh, -1)
        self.anchor0 = np.array([self.to_plane(ref.xanchor[j]) for j in self.hinges]).reshape(nh, 2)
        self.ancestor = np.zeros((nh, nh), dtype=bool)  # [j, k]: j on k's path (or j = k)
        self.anchor_slides = np.zeros((nh, 2, self.nv))
        self.hinge_dofs = np.array([m.jnt_dofadr[j] for j in self.hinges], dtype=int)
        for h, j in enumerate(self.hinges):
            path = self._path[m.jnt_bodyid[j]]
            before = path[: path.index(j)]
            hinges_before = [self._hinge_index[i] for i in before if i in self._hinge_index]
            self.parent[h] = hinges_before[-1] if hinges_before else -1
            self.ancestor[[*hinges_before, h], h] = True
            self.anchor_slides[h] = self._slides(before)
        self._ancestor_f = self.ancestor.astype(float)
        self._ancestor_t = self.ancestor.T.astype(float)
        self._sign_outer = np.outer(self.sign, self.sign)
        self._hinge_block = np.ix_(self.hinge_dofs, self.hinge_dofs)
        # independent trees (a lattice's rings): hinges with different first ancestors never
        # share a path, so the moments' Hessian is block-diagonal over them
        first_ancestor = np.array([np.flatnonzero(self.ancestor[:, h])[0] for h in range(nh)], dtype=int)
        groups = [np.flatnonzero(first_ancestor == r) for r in np.unique(first_ancestor)]
        self._tree_blocks = None if len(groups) <= 1 else [
            (g, np.ix_(self.hinge_dofs[g], self.hinge_dofs[g]), self._ancestor_f[np.ix_(g, g)],
             self._sign_outer[np.ix_(g, g)]) for g in groups]
        first = int(self.hinge_dofs[0]) if nh else 0
        contiguous = nh and np.array_equal(self.hinge_dofs, np.arange(first, first + nh))
        self._hinge_slice = slice(first, first + nh) if contiguous else None
        self.base = self.anchor0.copy()  # the reference anchor of the first hinge on the path
        self.lever0 = np.zeros((nh, 2))  # anchor(h) - anchor(parent(h)), reference
        for h in range(nh):
            if self.parent[h] >= 0:
                self.lever0[h] = self.anchor0[h] - self.anchor0[self.parent[h]]
                first = np.flatnonzero(self.ancestor[:, h])[0]
                self.base[h] = self.anchor0[first]

    def _slides(self, joints: list[int]) -> np.ndarray:
        """(2, nv) in-plane translation per unit q of the slides among ``joints`` (which
        must all come before any hinge on the path)."""
        m, out, seen_hinge = self.model, np.zeros((2, self.nv)), False
        for j in joints:
            if j in self._hinge_index:
                seen_hinge = True
            else:
                if seen_hinge:
                    raise NotPlanar(f"slide {m.joint(j).name!r} after a hinge on its path")
                out[:, m.jnt_dofadr[j]] = self.to_plane(self._reference.xaxis[j])
        return out

    def anchors(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(hinge angles phi (nh,), hinge anchors A (nh, 2)) at q (cached for the last q:
        every point set of this tree shares them)."""
        key = q.tobytes()
        if key != getattr(self, "_anchors_key", None):
            self._anchors_key, self._anchors = key, self._anchors_at(q)
        return self._anchors

    @cached_property
    def _ops(self) -> tuple:
        """C, the ancestor matrix (transposed) and the anchors' slide rows as operators:
        sparse in a lattice, whose rings are separate trees (statics_algebra.operator)."""
        return (operator(self.C), operator(self._ancestor_t),
                operator(self.anchor_slides.reshape(-1, self.nv)))

    def _anchors_at(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        c_op, ancestor_t_op, anchor_slides_op = self._ops
        phi = c_op @ q
        pa = np.where(self.parent >= 0, phi[np.maximum(self.parent, 0)], 0.0)
        c, s = np.cos(pa), np.sin(pa)
        lx, lz = self.lever0[:, 0], self.lever0[:, 1]
        rotated = np.empty((len(pa), 2))
        rotated[:, 0] = c * lx - s * lz
        rotated[:, 1] = s * lx + c * lz
        # A_h = base + sum over the hinges on h's path of their rotated levers + slides
        slid = (anchor_slides_op @ q).reshape(-1, 2)
        return phi, self.base + ancestor_t_op @ rotated + slid

    def hessian_of_moments(self, moment: np.ndarray, out: SparseSum | None = None):
        """(nv, nv) from per-hinge moments M_k = sum_i w_i . (p_i - A_k) over the points
        beyond hinge k: the entry of hinges j, k (k the distal one) is -s_j s_k M_k. With
        ``out`` (a SparseSum) added into it (as moments, expanded into the hinges' blocks
        by add_hessian_entries at its csr), and returned."""
        if out is not None:
            return out.add_moments(self, moment)
        out = np.zeros((self.nv, self.nv))
        if self._tree_blocks is not None:
            for (_, where, _, _), block in zip(self._tree_blocks, self._tree_block_values(moment),
                                               strict=True):
                out[where] = block
            return out
        m = self._one_tree_values(moment)
        if self._hinge_slice is not None:
            out[self._hinge_slice, self._hinge_slice] = m
        else:
            out[self._hinge_block] = m
        return out

    def _tree_block_values(self, moment: np.ndarray):
        """hessian_of_moments' block of each independent tree (self._tree_blocks' order)."""
        for g, _, anc, sign in self._tree_blocks:
            mg = moment[g]
            block = anc * mg[None, :] + anc.T * mg[:, None]
            block.flat[:: len(g) + 1] -= mg
            yield -sign * block

    def _one_tree_values(self, moment: np.ndarray) -> np.ndarray:
        """hessian_of_moments on the hinges (nh, nh) where they form one tree."""
        m = self._ancestor_f * moment[None, :] + self._ancestor_t * moment[:, None]
        m.flat[:: len(moment) + 1] -= moment
        return -self._sign_outer * m

    def add_hessian_entries(self, moment: np.ndarray, out: SparseSum) -> SparseSum:
        """hessian_of_moments' entries, the hinges' blocks only, added into ``out``."""
        if self._tree_blocks is None:
            dofs = self.hinge_dofs
            return out.add_entries(np.repeat(dofs, len(dofs)), np.tile(dofs, len(dofs)),
                                   self._one_tree_values(moment))
        rows, cols = self._tree_entries
        values = np.concatenate([b.ravel() for b in self._tree_block_values(moment)])
        return out.add_entries(rows, cols, values)

    @cached_property
    def _tree_entries(self) -> tuple[np.ndarray, np.ndarray]:
        """The (row, col) of every entry of the trees' blocks, in their row-major order."""
        dofs = [self.hinge_dofs[g] for g, _, _, _ in self._tree_blocks]
        return (np.concatenate([np.repeat(d, len(d)) for d in dofs]),
                np.concatenate([np.tile(d, len(d)) for d in dofs]))

    def are_root_paths(self, rows: np.ndarray) -> bool:
        """Whether each of ``rows`` (k, nv) is zero or a root path's signed hinge row: sign
        s_j at each hinge j from the root to some hinge h (C[h], a body's angle row), 0
        elsewhere."""
        rows = np.asarray(rows, dtype=float).reshape(-1, self.nv)
        if not len(self.hinges):
            return not np.any(rows)
        if not hasattr(self, "ancestor"):
            self._hinge_tree()
        on = rows[:, self.hinge_dofs] * self.sign  # 1 on the path's hinges
        if np.any(np.delete(rows, self.hinge_dofs, axis=1)) or not np.all((on == 0.0) | (on == 1.0)):
            return False
        depth = self.ancestor.sum(axis=0)  # hinges on each hinge's path, itself included
        deepest = np.argmax(on * depth, axis=1)
        paths = self.ancestor[:, deepest].T.astype(float)
        paths[~np.any(on, axis=1)] = 0.0
        return bool(np.array_equal(on, paths))

    def _body_path(self, body: int) -> tuple[int, np.ndarray]:
        """(the last hinge on ``body``'s path (-1: none), the (2, nv) slides on it), cached
        per body (a lattice's corner and face point sets ask for each body's again)."""
        if body not in self._body_paths:
            path = self._path[body]
            hinges = [self._hinge_index[j] for j in path if j in self._hinge_index]
            self._body_paths[body] = (hinges[-1] if hinges else -1, self._slides(path))
        return self._body_paths[body]

    def points(self, bodies: np.ndarray, reference_world: np.ndarray) -> PointSet:
        """A set of material points: ``bodies[i]`` carries the point at world position
        ``reference_world[i]`` (m, shape (n, 3)) in the reference pose q = 0."""
        if not hasattr(self, "ancestor"):
            self._hinge_tree()
        bodies = np.asarray(bodies, dtype=int)
        p0 = self.to_plane(np.asarray(reference_world, dtype=float).reshape(-1, 3))
        n = len(bodies)
        # per body (a lattice has 4 points on each of its ~1000 boxes): its path's last hinge
        # and slides
        unique, of_point = np.unique(bodies, return_inverse=True)
        body_last = np.full(len(unique), -1)
        body_slides = np.zeros((len(unique), 2, self.nv))
        for k, b in enumerate(unique):
            body_last[k], body_slides[k] = self._body_path(int(b))
        last, slides = body_last[of_point], body_slides[of_point]
        local = p0.copy()
        local[last >= 0] -= self.anchor0[last[last >= 0]]
        mask = np.zeros((n, len(self.hinges)))
        has = last >= 0
        mask[has] = self.ancestor[:, last[has]].T
        return PointSet(self, last, local, slides, mask)


@dataclass
class PointSet:
    """Material points of a PlanarKinematics, evaluated together. In-plane coordinates
    (u, v) = (e1, e2) components, m. Each point rides on the last hinge of its path:
    p = A_last(q) + R(phi_last) r; a hinge j on its path moves it at s_j perp(p - A_j)."""

    kinematics: PlanarKinematics
    last: np.ndarray  # (n,) the last hinge on each point's path (-1: none)
    local: np.ndarray  # (n, 2) p0 - anchor0[last] (p0 itself where there is no hinge)
    slides: np.ndarray  # (n, 2, nv) the slides' in-plane axes on each point's path
    mask: np.ndarray  # (n, nh) 1 where hinge h is on the point's path

    def __post_init__(self) -> None:
        self._q: bytes | None = None
        has = self.last >= 0
        self._hinged = np.flatnonzero(has)
        self._hinged_last = self.last[has]
        self._all_hinged = bool(np.all(has))
        self._unhinged = np.flatnonzero(~has)
        self._unhinged_slides = self.slides[~has]
        self._lx, self._lz = self.local[:, 0].copy(), self.local[:, 1].copy()
        #: the path mask's nonzeros (point, hinge): a lattice point rides on its own ring's
        #: hinges only, so the directional and projected derivatives run over these
        self._mask_csr = scipy.sparse.csr_matrix(self.mask)
        #: the slide columns any point moves with, and the slides on them (n, 2, ns)
        self._slide_cols = np.flatnonzero(np.any(self.slides, axis=(0, 1)))
        self._slides_on = self.slides[:, :, self._slide_cols].copy()

    # operators formed where first asked for: a lattice's point sets (4 points on each of
    # ~1000 boxes, ~1000 coordinates) never ask for the height terms' (a chain's floor
    # contact), and only the corners and faces for the moments'
    @cached_property
    def _slides_v(self) -> np.ndarray:
        return self.slides[:, 1].copy()  # (n, nv)

    @cached_property
    def _mask_t_op(self):
        return operator(self.mask.T.copy())

    @cached_property
    def _mask_t_cols(self):
        """_mask_t_op for selecting columns (points)."""
        op = self._mask_t_op
        return op.tocsc() if scipy.sparse.issparse(op) else op

    def _at(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(positions (n, 2), hinge angles, anchors), cached for the last q."""
        key = q.tobytes()
        if key != self._q:
            phi, anchors = self.kinematics.anchors(q)
            if self._all_hinged:
                a = phi[self.last]
            else:
                a = np.zeros(len(self.last))
                a[self._hinged] = phi[self._hinged_last]
            c, s = np.cos(a), np.sin(a)
            pos = np.empty((len(a), 2))
            pos[:, 0] = c * self._lx - s * self._lz
            pos[:, 1] = s * self._lx + c * self._lz
            if self._all_hinged:
                pos += anchors[self.last]  # the anchors carry the slides
            else:
                pos[self._hinged] += anchors[self._hinged_last]
                pos[self._unhinged] += self._unhinged_slides @ q
            self._q, self._cache = key, (pos, phi, anchors)
        return self._cache

    def positions(self, q: np.ndarray) -> np.ndarray:
        """(n, 2) in-plane positions."""
        return self._at(q)[0]

    def height(self, q: np.ndarray) -> np.ndarray:
        """(n,) e2 coordinate (the height, for the x-z plane)."""
        return self._at(q)[0][:, 1]

    def jacobian(self, q: np.ndarray, rows: np.ndarray | None = None) -> np.ndarray:
        """(k, 2, nv): d p / d q of the points ``rows`` (all if None)."""
        pos, _, anchors = self._at(q)
        kin = self.kinematics
        rows = np.arange(len(self.last)) if rows is None else np.asarray(rows)
        mask = self.mask[rows] * kin.sign
        out = self.slides[rows].copy()
        rel_u = pos[rows, 0][:, None] - anchors[None, :, 0]
        rel_v = pos[rows, 1][:, None] - anchors[None, :, 1]
        out[:, 0, kin.hinge_dofs] += -mask * rel_v  # perp(p - A) = (-dv, du)
        out[:, 1, kin.hinge_dofs] += mask * rel_u
        return out

    def projected_jacobian(self, q: np.ndarray, rows: np.ndarray, w: np.ndarray,
                           sparse: bool = False):
        """(k, nv): w_i . d p_i / d q of the points ``rows`` for in-plane weights ``w``
        (k, 2), without forming the (k, 2, nv) Jacobian; ``sparse``: as a CSR matrix (a
        lattice point's row has its own ring's hinges only)."""
        pos, _, anchors = self._at(q)
        kin = self.kinematics
        rows = np.asarray(rows, dtype=int)
        sub = self._mask_csr[rows].tocoo()
        i, h = sub.row, sub.col
        p = pos[rows]
        # w . perp(p - A_h) on the hinges of each point's path (each (point, hinge) once)
        values = sub.data * kin.sign[h] * (
            w[i, 1] * (p[i, 0] - anchors[h, 0]) - w[i, 0] * (p[i, 1] - anchors[h, 1]))
        slides = (np.einsum("kc,kcs->ks", w, self._slides_on[rows]) if len(self._slide_cols)
                  else None)
        if sparse:
            i, cols = [i], [kin.hinge_dofs[h]]
            if slides is not None:
                i.append(np.repeat(np.arange(len(rows)), len(self._slide_cols)))
                cols.append(np.tile(self._slide_cols, len(rows)))
                values = np.concatenate([values, slides.ravel()])
            return scipy.sparse.csr_matrix((values, (np.concatenate(i), np.concatenate(cols))),
                                           shape=(len(rows), kin.nv))
        out = np.zeros((len(rows), kin.nv))
        if slides is not None:
            out[:, self._slide_cols] = slides
        out[i, kin.hinge_dofs[h]] += values
        return out

    def directional(self, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """(n, 2): d p / d q . dq of every point, without forming the Jacobian."""
        pos, _, anchors = self._at(q)
        kin = self.kinematics
        turn = kin.sign * dq[kin.hinge_dofs]  # (nh,)
        mask = self._mask_csr
        spin = mask @ turn  # (n,) the total turn of each point's path
        out = self._slides_on @ dq[self._slide_cols] if len(self._slide_cols) else np.zeros((len(pos), 2))
        out[:, 0] -= spin * pos[:, 1] - mask @ (turn * anchors[:, 1])
        out[:, 1] += spin * pos[:, 0] - mask @ (turn * anchors[:, 0])
        return out

    def height_jacobian(self, q: np.ndarray, rows: np.ndarray | None = None) -> np.ndarray:
        """(k, nv): d height / d q of the points ``rows`` (all if None)."""
        pos, _, anchors = self._at(q)
        kin = self.kinematics
        rows = np.arange(len(self.last)) if rows is None else np.asarray(rows)
        out = self.slides[rows, 1].copy()
        out[:, kin.hinge_dofs] += self.mask[rows] * kin.sign * (
            pos[rows, 0][:, None] - anchors[None, :, 0])
        return out

    def height_directional(self, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """(n,): d height / d q . dq of every point, without forming the Jacobian."""
        pos, _, anchors = self._at(q)
        kin = self.kinematics
        turn = kin.sign * dq[kin.hinge_dofs]  # (nh,)
        return (self._slides_v @ dq + pos[:, 0] * (self.mask @ turn)
                - self.mask @ (turn * anchors[:, 0]))

    def weighted_gradient(self, q: np.ndarray, w: np.ndarray) -> np.ndarray:
        """sum_i w_i d height_i / dq (nv,) without forming the Jacobian."""
        pos, _, anchors = self._at(q)
        kin = self.kinematics
        out = w @ self._slides_v
        mask_t = self._mask_t_op
        per_hinge = mask_t @ (w * pos[:, 0]) - anchors[:, 0] * (mask_t @ w)
        out[kin.hinge_dofs] += kin.sign * per_hinge
        return out

    def hinge_moments(self, q: np.ndarray, w: np.ndarray) -> np.ndarray:
        """(nh,) M_k = sum over the points beyond hinge k of w_i . (p_i - A_k), for weights
        (n,) on the heights or (n, 2) on both coordinates."""
        pos, _, anchors = self._at(q)
        w = np.asarray(w, dtype=float)
        if w.ndim == 1:
            rows = np.flatnonzero(w)
            if len(rows) < len(w) // 2:  # few carrying points (contact forces): those rows only
                mask_t, w, height = self._mask_t_cols[:, rows], w[rows], pos[rows, 1]
            else:
                mask_t, height = self._mask_t_op, pos[:, 1]
            return mask_t @ (w * height) - anchors[:, 1] * (mask_t @ w)
        total = self._mask_t_op @ w  # (nh, 2) the weights beyond each hinge
        return self._mask_t_op @ np.sum(w * pos, axis=1) - np.sum(total * anchors, axis=1)

    def weighted_hessian(self, q: np.ndarray, w: np.ndarray, out: SparseSum | None = None):
        """sum_i w_i . d^2 p_i / dq^2 (nv, nv) for weights ``w``: shape (n,) on the heights
        only, or (n, 2) on both coordinates. Of hinges j, k on a point's path (k the distal
        one) it is -s_j s_k (p - A_k) . w; slides are linear and add nothing. With ``out``
        (a SparseSum): added into it."""
        return self.kinematics.hessian_of_moments(self.hinge_moments(q, w), out)


@dataclass
class ContactPoints:
    """The floor's contact points: body, reference world position, radius (m)."""

    bodies: np.ndarray
    reference_world: np.ndarray  # (n, 3)
    radius_m: np.ndarray
    geoms: np.ndarray  # the geom each point belongs to

    @classmethod
    def of(cls, model: mujoco.MjModel, floor_geom: int) -> ContactPoints:
        """Every geom that can touch the floor plane (MuJoCo's contype/conaffinity rule),
        as points: a box's corners, a capsule's end-sphere centres, a sphere's centre."""
        m = model
        if m.geom_type[floor_geom] != mujoco.mjtGeom.mjGEOM_PLANE:
            raise NotPlanar("the floor is not a plane")
        data = mujoco.MjData(m)
        data.qpos[:] = 0.0
        mujoco.mj_kinematics(m, data)
        if np.linalg.norm(data.geom_xmat[floor_geom].reshape(3, 3)[:, 2] - [0.0, 0.0, 1.0]) > 1e-12:
            raise NotPlanar("the floor's normal is not +z")
        bodies, points, radii, geoms = [], [], [], []
        ft, fa = int(m.geom_contype[floor_geom]), int(m.geom_conaffinity[floor_geom])
        # explicit contact pairs with the floor (Preset.floor_contact = "edges") count too
        paired = {int(b) for a, b in zip(m.pair_geom1, m.pair_geom2, strict=True) if a == floor_geom}
        paired |= {int(a) for a, b in zip(m.pair_geom1, m.pair_geom2, strict=True) if b == floor_geom}
        for g in range(m.ngeom):
            touches = (m.geom_contype[g] & fa) or (m.geom_conaffinity[g] & ft) or g in paired
            if g == floor_geom or not touches:
                continue
            kind, size = m.geom_type[g], m.geom_size[g]
            rot, centre = data.geom_xmat[g].reshape(3, 3), data.geom_xpos[g]
            if kind == mujoco.mjtGeom.mjGEOM_BOX:
                local = [(sx * size[0], sy * size[1], sz * size[2])
                         for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]
                r = 0.0
            elif kind == mujoco.mjtGeom.mjGEOM_CAPSULE:
                local, r = [(0.0, 0.0, -size[1]), (0.0, 0.0, size[1])], float(size[0])
            elif kind == mujoco.mjtGeom.mjGEOM_SPHERE:
                local, r = [(0.0, 0.0, 0.0)], float(size[0])
            else:
                raise NotPlanar(f"geom {m.geom(g).name!r} touches the floor and is not a box, "
                                "capsule or sphere")
            world = centre + np.asarray(local) @ rot.T
            # corners that differ only out of the plane (a box's width) are one in-plane point
            _, keep = np.unique(np.round(world[:, [0, 2]] / 1e-12), axis=0, return_index=True)
            for p in world[np.sort(keep)]:
                bodies.append(int(m.geom_bodyid[g]))
                points.append(p)
                radii.append(r)
                geoms.append(g)
        return cls(np.array(bodies, dtype=int), np.array(points).reshape(-1, 3),
                   np.array(radii), np.array(geoms, dtype=int))


@dataclass
class PointCoincidence:
    """Equality constraints c(q) = p_a(q) - p_b(q) = 0 between pairs of material points
    (2 rows per pair, in-plane, m): a ring's loop closure (the last segment's end on the
    first segment's start), or a point held at a world point (a point of body 0)."""

    points: PointSet  # 2k points: a_0, b_0, a_1, b_1, ...

    @classmethod
    def of(cls, kinematics: PlanarKinematics, pairs) -> PointCoincidence:
        """``pairs``: ((body_a, world_a), (body_b, world_b)) with the points' world positions
        (m) in the reference pose q = 0."""
        bodies = [b for pair in pairs for b, _ in pair]
        where = [np.asarray(p, dtype=float) for pair in pairs for _, p in pair]
        return cls(kinematics.points(np.array(bodies, dtype=int), np.array(where)))

    @property
    def size(self) -> int:
        """Rows of c: 2 per pair, one per point."""
        return len(self.points.last)

    def values(self, q: np.ndarray) -> np.ndarray:
        pos = self.points.positions(q)
        return (pos[0::2] - pos[1::2]).ravel()

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        jac = self.points.jacobian(q)
        return (jac[0::2] - jac[1::2]).reshape(-1, jac.shape[2])

    def curvature(self, q: np.ndarray, mu: np.ndarray, out: SparseSum | None = None):
        """sum_j mu_j d2 c_j / dq2 (added into ``out``, a SparseSum, where given)."""
        w = np.zeros((len(self.points.last), 2))
        w[0::2] = mu.reshape(-1, 2)
        w[1::2] = -mu.reshape(-1, 2)
        return self.points.weighted_hessian(q, w, out)


@dataclass
class PointCoordinates:
    """Equality constraints c_i(q) = d_i . p_i(q) - t_i = 0 (m): material points held on
    lines of fixed in-plane direction d_i (unit, (k, 2)) at offsets t_i, e.g. the corners
    a compression test's rigid, frictionless platens touch. ``targets`` may be changed
    between solves (the platens' travel)."""

    points: PointSet
    directions: np.ndarray  # (k, 2)
    targets: np.ndarray  # (k,)

    @classmethod
    def of(cls, kinematics: PlanarKinematics, bodies, reference_world, direction_world,
           targets) -> PointCoordinates:
        """Points of ``bodies`` at ``reference_world`` (m, in the pose q = 0), held along
        the world direction ``direction_world`` (3-vector, in the plane) at ``targets``."""
        d = kinematics.to_plane(np.asarray(direction_world, dtype=float))
        d = d / np.linalg.norm(d)
        pts = kinematics.points(np.asarray(bodies, dtype=int), np.asarray(reference_world))
        k = len(pts.last)
        return cls(pts, np.tile(d, (k, 1)), np.array(targets, dtype=float).reshape(k))

    @property
    def size(self) -> int:
        """Rows of c: one per held point."""
        return len(self.targets)

    def values(self, q: np.ndarray) -> np.ndarray:
        return np.sum(self.directions * self.points.positions(q), axis=1) - self.targets

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        return np.einsum("kc,kcn->kn", self.directions, self.points.jacobian(q))

    def curvature(self, q: np.ndarray, mu: np.ndarray, out: SparseSum | None = None):
        return self.points.weighted_hessian(q, mu[:, None] * self.directions, out)


@dataclass
class LinearEquality:
    """Equality constraints c = rows . q - targets = 0 (linear: no curvature), e.g. a 2D
    structure's mean segment angle held against a rigid turn."""

    rows: np.ndarray  # (k, nv)
    targets: np.ndarray  # (k,)

    @property
    def size(self) -> int:
        """Rows of c: one per row of ``rows``."""
        return len(self.targets)

    def values(self, q: np.ndarray) -> np.ndarray:
        return self.rows @ q - self.targets

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        return self.rows

    def curvature(self, q: np.ndarray, mu: np.ndarray, out: SparseSum | None = None):
        return np.zeros((self.rows.shape[1], self.rows.shape[1])) if out is None else out


def _perp(v: np.ndarray) -> np.ndarray:
    """v turned by +90 degrees in the plane ((..., 2))."""
    return np.stack([-v[..., 1], v[..., 0]], axis=-1)


def _turn(v: np.ndarray, angle: np.ndarray) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.stack([c * v[..., 0] - s * v[..., 1], s * v[..., 0] + c * v[..., 1]], axis=-1)


@dataclass
class BoxOutlines:
    """The in-plane rectangles of a model's colliding box geoms (their two in-plane axes):
    per box its 4 corners and its 4 faces (midpoint, outward normal, half extent along the
    face), as material points of a PlanarKinematics."""

    kinematics: PlanarKinematics
    geoms: np.ndarray  # (nb,) geom ids
    corners: PointSet  # 4 per box, box k's at 4k .. 4k + 3
    faces: PointSet  # 4 per box
    normals0: np.ndarray  # (4 nb, 2) outward face normals at q = 0
    half_extent: np.ndarray  # (4 nb,) half length of each face, m
    angle_rows: np.ndarray  # (4 nb, nv): the pitch of the face's body

    @classmethod
    def of(cls, kinematics: PlanarKinematics, geoms) -> BoxOutlines:
        m, ref = kinematics.model, kinematics._reference
        geoms = np.asarray(geoms, dtype=int)
        bodies, corners, faces, normals, extent = [], [], [], [], []
        for g in geoms:
            if m.geom_type[g] != mujoco.mjtGeom.mjGEOM_BOX:
                raise NotPlanar(f"geom {m.geom(g).name!r} in cell contact is not a box")
            rot, centre, size = ref.geom_xmat[g].reshape(3, 3), ref.geom_xpos[g], m.geom_size[g]
            axes = [k for k in range(3) if abs(float(rot[:, k] @ kinematics.normal)) < 1e-9]
            if len(axes) != 2:
                raise NotPlanar(f"box {m.geom(g).name!r} is not aligned with the plane")
            (i, j), c = axes, kinematics.to_plane(centre)
            ai, aj = kinematics.to_plane(rot[:, i]), kinematics.to_plane(rot[:, j])
            si, sj = float(size[i]), float(size[j])
            corners += [c + a * si * ai + b * sj * aj for a in (-1, 1) for b in (-1, 1)]
            for axis, s, other in ((ai, si, sj), (aj, sj, si)):
                for sign in (-1.0, 1.0):
                    faces.append(c + sign * s * axis)
                    normals.append(sign * axis)
                    extent.append(other)
            bodies.append(int(m.geom_bodyid[g]))
        body4 = np.repeat(np.array(bodies, dtype=int), 4)
        plane = np.vstack([kinematics.e1, kinematics.e2])

        def world(points):
            return np.asarray(points).reshape(-1, 2) @ plane

        # the points' out-of-plane coordinate does not enter their in-plane motion
        corner_set = kinematics.points(body4, world(corners))
        face_set = kinematics.points(body4, world(faces))
        return cls(kinematics, geoms, corner_set, face_set, np.array(normals).reshape(-1, 2),
                   np.array(extent), kinematics.body_angle_rows[body4])

    @cached_property
    def angle_rows_op(self):
        """angle_rows, sparse where it is large (a face's pitch has the hinges of its own
        path only: in a lattice, one ring's; magbots.statics_algebra.operator)."""
        return operator(self.angle_rows)

    def face_frames(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(face midpoints (4nb, 2), outward normals (4nb, 2), face angles (4nb,)) at q."""
        angle = self.angle_rows_op @ q
        return self.faces.positions(q), _turn(self.normals0, angle), angle

    def candidates(self, q: np.ndarray, pairs, reach_m: float) -> tuple[np.ndarray, np.ndarray]:
        """(corner, face) index pairs for boxes that may touch: ``pairs`` are (box a, box b)
        indices into ``geoms`` (both ways are tried). A corner outside the other box counts
        against each face it lies in front of (0 <= gap <= reach_m, within the face's
        extent, its ends included: FACE_END_TOLERANCE); a corner inside it (a penetration)
        against the face along whose normal its own box is least deep in the other (the
        separating-axis choice: the largest, over the other box's faces, of the smallest
        gap of the box's four corners). For a lone corner poking into a face that is the
        face the corner is least deep behind; where two boxes overlap in a thin wedge
        ending at a common corner (a fold shut flat, face on face), the corner alone is
        least deep behind the other box's end face, whose normal no relative motion of the
        two boxes can follow (docs/metamaterials.md)."""
        p = self.corners.positions(q)
        mid, n, _ = self.face_frames(q)
        pairs = np.asarray(pairs, dtype=int).reshape(-1, 2)
        # only boxes whose circumscribed circles come within reach of each other
        centre = p.reshape(-1, 4, 2).mean(axis=1)
        radius = np.linalg.norm(p.reshape(-1, 4, 2)[:, 0] - centre, axis=1)
        near = (np.linalg.norm(centre[pairs[:, 0]] - centre[pairs[:, 1]], axis=1)
                <= radius[pairs[:, 0]] + radius[pairs[:, 1]] + reach_m)
        pairs = pairs[near]
        box = np.concatenate([pairs[:, 0], pairs[:, 1]])
        other = np.concatenate([pairs[:, 1], pairs[:, 0]])
        ci = 4 * box[:, None] + np.arange(4)  # (P, 4)
        fi = 4 * other[:, None] + np.arange(4)
        rel = p[ci][:, :, None, :] - mid[fi][:, None, :, :]  # (P, 4 corners, 4 faces, 2)
        nf = n[fi][:, None]
        gap = np.sum(rel * nf, axis=3)
        along = np.abs(np.sum(rel * _perp(nf), axis=3))
        inside = np.all(gap < 0.0, axis=2)  # (P, 4)
        ends = self.half_extent[fi][:, None, :] * (1.0 + FACE_END_TOLERANCE)
        front = ((gap >= 0.0) & (gap <= reach_m) & (along <= ends)
                 & ~inside[:, :, None])
        pk, ck, fk = np.nonzero(front)
        corner, face = [ci[pk, ck].ravel()], [fi[pk, fk].ravel()]
        pi, cj = np.nonzero(inside)
        if len(pi):
            corner.append(ci[pi, cj])
            face.append(fi[pi, np.argmax(gap.min(axis=1)[pi], axis=1)])
        return np.concatenate(corner), np.concatenate(face)


@dataclass
class CellContact:
    """Inequalities g_i(q) = n_f(q) . (p_c(q) - a_f(q)) >= 0 (m) of candidate (corner c,
    face f) pairs of a BoxOutlines (the signed distance of the corner from the face's line;
    valid where the corner faces the face, which BoxOutlines.candidates chooses), with their
    exact first and second derivatives."""

    outlines: BoxOutlines
    corner: np.ndarray  # (k,) corner indices
    face: np.ndarray  # (k,) face indices

    def _parts(self, q: np.ndarray):
        o = self.outlines
        p = o.corners.positions(q)[self.corner]
        mid, n, _ = o.face_frames(q)
        return p - mid[self.face], n[self.face]

    def values(self, q: np.ndarray) -> np.ndarray:
        rel, n = self._parts(q)
        return np.sum(rel * n, axis=1)

    def _rel_projected(self, q: np.ndarray, rows: np.ndarray, w: np.ndarray,
                       sparse: bool = False):
        """(k, nv): w_i . d (p_c - a_f) / d q of the candidates ``rows`` (``sparse``: CSR)."""
        o = self.outlines
        return (o.corners.projected_jacobian(q, self.corner[rows], w, sparse)
                - o.faces.projected_jacobian(q, self.face[rows], w, sparse))

    def jacobian(self, q: np.ndarray, rows: np.ndarray, sparse: bool = False):
        """d g / d q (k, nv) of the candidates ``rows``; ``sparse``: as a CSR matrix."""
        rows = np.asarray(rows, dtype=int)
        rel, n = self._parts(q)
        rel, n = rel[rows], n[rows]
        out = self._rel_projected(q, rows, n, sparse)
        lever = np.sum(_perp(n) * rel, axis=1)
        if sparse:
            turn = scipy.sparse.csr_matrix(self.outlines.angle_rows_op[self.face[rows]])
            return (out + scipy.sparse.diags(lever) @ turn).tocsr()
        return out + lever[:, None] * self.outlines.angle_rows[self.face[rows]]

    def directional(self, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """d g / d q . dq of every gap (k,), without forming the Jacobian."""
        o = self.outlines
        rel, n = self._parts(q)
        drel = o.corners.directional(q, dq)[self.corner] - o.faces.directional(q, dq)[self.face]
        turn = (o.angle_rows_op @ dq)[self.face]
        return np.sum(n * drel, axis=1) + np.sum(_perp(n) * rel, axis=1) * turn

    def curvature(self, q: np.ndarray, lam: np.ndarray, out: SparseSum | None = None):
        """sum_i lam_i d2 g_i / dq2 (nv, nv): n . d2(p - a) + the turning normal's cross
        terms (perp(n) . d(p - a)) x d theta + sym, and -(n . (p - a)) d theta x d theta.
        With ``out`` (a SparseSum): added into it."""
        o = self.outlines
        rows = np.flatnonzero(lam)
        if not len(rows):
            return np.zeros((o.kinematics.nv, o.kinematics.nv)) if out is None else out
        rel, n = self._parts(q)
        rel, n, w = rel[rows], n[rows], lam[rows]
        wc = np.zeros((len(o.corners.last), 2))
        wf = np.zeros((len(o.faces.last), 2))
        np.add.at(wc, self.corner[rows], w[:, None] * n)
        np.add.at(wf, self.face[rows], -w[:, None] * n)
        # the points' Hessians are linear in their hinge moments: one Hessian of the summed moments
        out = o.kinematics.hessian_of_moments(o.corners.hinge_moments(q, wc)
                                              + o.faces.hinge_moments(q, wf), out)
        # the products over the candidates run sparse: each row has one ring's coordinates
        theta = o.angle_rows_op[self.face[rows]]  # (k, nv)
        if out is None:
            cross = self._rel_projected(q, rows, _perp(n)) * w[:, None]
        else:  # formed sparse, not scanned out of a dense (k, nv) array
            cross = scipy.sparse.diags(w) @ self._rel_projected(q, rows, _perp(n), sparse=True)
        add_symmetric_product(out, theta, cross)
        return add_gram(out, theta, w * np.sum(rel * n, axis=1), -1.0)


@dataclass
class ChainProblem:
    """E(q), its gradient and Hessian, and the floor gaps g(q) >= 0 with their Jacobian and
    curvature, for a planar hinge structure built by magbots (or any model meeting
    PlanarKinematics' conditions). Implements the StaticProblem interface of
    magbots.statics_contact. ``field_T`` (world, tesla) is set by the caller per solve."""

    kinematics: PlanarKinematics
    stiffness: np.ndarray  # (nv,) joint springs, N m/rad or N/m
    reference: np.ndarray  # (nv,)
    tendon_jacobian: np.ndarray  # (nt, nv) fixed tendons with a spring (the stops)
    tendon_stiffness: np.ndarray  # (nt,)
    tendon_band: np.ndarray  # (nt, 2) dead band (lo, hi)
    moment_angle_rows: np.ndarray  # (nm, nv): the pitch of each magnetic body
    moment_plane: np.ndarray  # (nm, 2) reference in-plane moments, A m^2
    gravity_up_m_s2: float  # g along -e2 (0: none)
    masses: np.ndarray  # (nb,) kg
    com_points: PointSet | None
    contact: PointSet | None
    contact_radius: np.ndarray  # (nc,)
    floor_height_m: float = 0.0
    field_T: np.ndarray = field(default_factory=lambda: np.zeros(3))
    closure: PointCoincidence | None = None
    #: held point coordinates (equalities after the closures), cell contact (inequalities
    #: after the floor's), an extra energy term (energy(q), derivatives(q) -> (E, grad, hess))
    holds: PointCoordinates | None = None
    linear: LinearEquality | None = None
    cells: CellContact | None = None
    extra_energy: object | None = None

    def __post_init__(self) -> None:
        self._lo = self.tendon_band[:, 0].copy()  # the band holds lo <= hi
        self._hi = self.tendon_band[:, 1].copy()
        self._stiffness_matrix = np.diag(self.stiffness)
        #: the stops' tendons span a few hinges each: sparse in a lattice
        self._tendon_op = operator(self.tendon_jacobian)
        # the moments' pitch rows: each has only the hinges on its body's path (a lattice's
        # rings are independent trees): their Gauss-Newton-like product is formed sparse
        rows = self.moment_angle_rows
        self._sparse_rows = (scipy.sparse.csr_matrix(rows)
                             if rows.size > SPARSE_ROWS_MIN and np.count_nonzero(rows) < 0.2 * rows.size
                             else None)
        self._moment_rows_op = rows if self._sparse_rows is None else self._sparse_rows
        #: whether every pitch row is a root path of the hinge tree (as of_model builds
        #: them): then the moments' Gram sum_i w_i r_i r_i^T is the tree's Hessian of the
        #: per-hinge weight beyond each hinge, summed with the other tree terms
        self._moment_paths = self.kinematics.are_root_paths(rows)

    @classmethod
    def of_model(cls, model: mujoco.MjModel, moments: list[tuple[int, np.ndarray]],
                 floor_geom: int | None = None, plane: str = "xz",
                 closures=()) -> ChainProblem:
        """From a compiled model: ``moments`` are (body id, body-frame moment A m^2) pairs;
        ``floor_geom`` is the floor plane's geom id (None: no floor); ``closures`` are
        point pairs held together (PointCoincidence.of)."""
        m = model
        kin = PlanarKinematics(m, plane)
        ref = kin._reference
        stiffness = m.jnt_stiffness[m.dof_jntid].copy()
        reference = m.qpos_spring[m.jnt_qposadr[m.dof_jntid]].copy()
        springs = np.flatnonzero(m.tendon_stiffness > 0.0)
        tj = np.zeros((len(springs), m.nv))
        for row, t in enumerate(springs):
            for w in range(m.tendon_adr[t], m.tendon_adr[t] + m.tendon_num[t]):
                if m.wrap_type[w] != mujoco.mjtWrap.mjWRAP_JOINT:
                    raise NotPlanar(f"tendon {m.tendon(t).name!r} is not a fixed tendon")
                tj[row, m.jnt_dofadr[m.wrap_objid[w]]] += m.wrap_prm[w]
        band = m.tendon_lengthspring.reshape(-1, 2)[springs].copy()
        rows, planar = [], []
        for body, moment in moments:
            world = ref.xmat[body].reshape(3, 3) @ np.asarray(moment, dtype=float)
            if abs(float(world @ kin.normal)) > 1e-12 * max(np.linalg.norm(world), 1e-300):
                raise NotPlanar("a magnetic moment out of the plane")
            rows.append(kin.body_angle_rows[body])
            planar.append(kin.to_plane(world))
        gravity = np.asarray(m.opt.gravity, dtype=float)
        if m.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_GRAVITY:
            gravity = np.zeros(3)
        g_up = -float(gravity @ kin.e2)
        if np.linalg.norm(gravity + g_up * kin.e2) > 1e-12:
            raise NotPlanar("gravity is not along the plane's e2 axis")
        bodies = np.arange(1, m.nbody)
        masses = m.body_mass[bodies].copy()
        com = kin.points(bodies, ref.xipos[bodies]) if g_up != 0.0 else None
        contact, radius, floor_z = None, np.zeros(0), 0.0
        if floor_geom is not None:
            if plane != "xz":
                raise NotPlanar("a floor under a structure in the x-y plane")
            pts = ContactPoints.of(m, floor_geom)
            contact = kin.points(pts.bodies, pts.reference_world)
            radius, floor_z = pts.radius_m, float(ref.geom_xpos[floor_geom][2])
        closure = PointCoincidence.of(kin, closures) if len(closures) else None
        return cls(kin, stiffness, reference, tj, m.tendon_stiffness[springs].copy(), band,
                   np.array(rows).reshape(-1, m.nv), np.array(planar).reshape(-1, 2),
                   g_up, masses, com, contact, radius, floor_z, closure=closure)

    @property
    def n(self) -> int:
        return self.kinematics.nv

    @property
    def n_inequalities(self) -> int:
        return self._n_floor + (0 if self.cells is None else len(self.cells.corner))

    @property
    def _n_floor(self) -> int:
        return 0 if self.contact is None else len(self.contact_radius)

    def _field_plane(self) -> tuple[float, float]:
        """The field's in-plane components (tesla), cached per field."""
        b = np.asarray(self.field_T, dtype=float)
        key = b.tobytes()
        if key != getattr(self, "_field_key", None):
            if abs(float(b @ self.kinematics.normal)) > 0.0:
                raise NotPlanar("a field component normal to the plane")
            self._field_key = key
            self._field_uv = (float(b @ self.kinematics.e1), float(b @ self.kinematics.e2))
        return self._field_uv

    def energy(self, q: np.ndarray) -> float:
        """E(q) in J."""
        e = 0.5 * float(self.stiffness @ (q - self.reference) ** 2)
        if len(self.tendon_stiffness):
            length = self._tendon_op @ q
            stretch = (np.maximum(length - self._hi, 0.0) + np.minimum(length - self._lo, 0.0))
            e += 0.5 * float(self.tendon_stiffness @ stretch**2)
        if self.com_points is not None:
            e += self.gravity_up_m_s2 * float(self.masses @ self.com_points.height(q))
        if len(self.moment_plane):
            bu, bv = self._field_plane()
            theta = self._moment_rows_op @ q
            c, s = np.cos(theta), np.sin(theta)
            mu, mv = self.moment_plane[:, 0], self.moment_plane[:, 1]
            e -= float(np.sum(bu * (c * mu - s * mv) + bv * (s * mu + c * mv)))
        if self.extra_energy is not None:
            e += self.extra_energy.energy(q)
        return e

    def energy_derivatives(self, q: np.ndarray, out: SparseSum | None = None
                           ) -> tuple[float, np.ndarray, np.ndarray | SparseSum]:
        """(E, dE/dq, d2E/dq2), J and J per unit q; with ``out`` (a SparseSum) the Hessian
        is added into it and returned."""
        dq = q - self.reference
        e = 0.5 * float(self.stiffness @ dq**2)
        grad = self.stiffness * dq
        hess = self._stiffness_matrix.copy() if out is None else out.add_diagonal(self.stiffness)
        if len(self.tendon_stiffness):
            length = self._tendon_op @ q
            stretch = (np.maximum(length - self._hi, 0.0) + np.minimum(length - self._lo, 0.0))
            active = self.tendon_stiffness * (stretch != 0.0)
            e += 0.5 * float(self.tendon_stiffness @ stretch**2)
            grad += self._tendon_op.T @ (self.tendon_stiffness * stretch)
            add_gram(hess, self._tendon_op, active)
        if self.com_points is not None:
            weights = self.gravity_up_m_s2 * self.masses
            e += float(weights @ self.com_points.height(q))
            grad += self.com_points.weighted_gradient(q, weights)
            if out is None:
                hess += self.com_points.weighted_hessian(q, weights)
            else:
                self.com_points.weighted_hessian(q, weights, out)
        if len(self.moment_plane):
            bu, bv = self._field_plane()
            rows = self.moment_angle_rows
            theta = self._moment_rows_op @ q
            c, s = np.cos(theta), np.sin(theta)
            mu, mv = self.moment_plane[:, 0], self.moment_plane[:, 1]
            wu, wv = c * mu - s * mv, s * mu + c * mv  # the moments in the plane now
            e -= float(np.sum(bu * wu + bv * wv))
            grad += self._moment_rows_op.T @ (bu * wv - bv * wu)
            if out is not None and self._moment_paths:
                kin = self.kinematics
                # entry (j, k), k distal: s_j s_k sum of the weights of the bodies beyond k
                beyond = kin.sign * (self._moment_rows_op.T @ (bu * wu + bv * wv))[kin.hinge_dofs]
                out.add_moments(kin, -beyond)
            elif self._sparse_rows is not None or out is not None:
                add_gram(hess, self._moment_rows_op, bu * wu + bv * wv)
            else:
                hess += (rows.T * (bu * wu + bv * wv)) @ rows
        if self.extra_energy is not None:
            e2, g2, h2 = self.extra_energy.derivatives(q)
            e, grad = e + e2, grad + g2
            if h2 is not None:  # None: a term without curvature (a fixed load)
                hess = hess + h2 if out is None else out.add(h2)
        return e, grad, hess

    def inequalities(self, q: np.ndarray) -> np.ndarray:
        """Floor gaps, then cell-contact gaps: g (m,) >= 0, m."""
        floor = (np.zeros(0) if self.contact is None
                 else self.contact.height(q) - self.contact_radius - self.floor_height_m)
        return floor if self.cells is None else np.concatenate([floor, self.cells.values(q)])

    def inequality_jacobian(self, q: np.ndarray, rows: np.ndarray, sparse: bool = False):
        """d g / d q of the gaps ``rows`` (len(rows), nv), in the order of ``rows``;
        ``sparse``: as a CSR matrix (formed sparse where there is no floor: a ring's or a
        lattice's cell contact)."""
        rows = np.asarray(rows, dtype=int)
        nf = self._n_floor
        if sparse:
            if nf == 0 and self.cells is not None:
                return self.cells.jacobian(q, rows, sparse=True)
            return scipy.sparse.csr_matrix(self.inequality_jacobian(q, rows))
        out = np.zeros((len(rows), self.n))
        floor = rows < nf
        if np.any(floor):
            out[floor] = self.contact.height_jacobian(q, rows[floor])
        if self.cells is not None and not np.all(floor):
            out[~floor] = self.cells.jacobian(q, rows[~floor] - nf)
        return out

    def inequality_directional(self, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """d g / d q . dq of every gap (m,)."""
        floor = np.zeros(0) if self.contact is None else self.contact.height_directional(q, dq)
        return floor if self.cells is None else np.concatenate([floor, self.cells.directional(q, dq)])

    def inequality_curvature(self, q: np.ndarray, lam: np.ndarray, out: SparseSum | None = None):
        """sum_i lam_i d2 g_i / dq2 (nv, nv); with ``out`` (a SparseSum) added into it."""
        if out is not None:
            nf = self._n_floor
            if self.contact is not None and np.any(lam[:nf]):
                self.contact.weighted_hessian(q, lam[:nf], out)
            if self.cells is not None and np.any(lam[nf:]):
                self.cells.curvature(q, lam[nf:], out)
            return out
        out = np.zeros((self.n, self.n))
        if not np.any(lam):
            return out
        nf = self._n_floor
        if self.contact is not None and np.any(lam[:nf]):
            out += self.contact.weighted_hessian(q, lam[:nf])
        if self.cells is not None and np.any(lam[nf:]):
            out += self.cells.curvature(q, lam[nf:])
        return out

    def _equality_blocks(self) -> list[PointCoincidence | PointCoordinates | LinearEquality]:
        return [b for b in (self.closure, self.holds, self.linear) if b is not None]

    def equalities(self, q: np.ndarray) -> np.ndarray:
        """c (k,) = 0, m: the closures' point gaps, the held coordinates' offsets, then the
        linear equalities."""
        blocks = self._equality_blocks()
        return np.concatenate([b.values(q) for b in blocks]) if blocks else np.zeros(0)

    def equality_jacobian(self, q: np.ndarray) -> np.ndarray:
        blocks = self._equality_blocks()
        return np.vstack([b.jacobian(q) for b in blocks]) if blocks else np.zeros((0, self.n))

    def equality_curvature(self, q: np.ndarray, mu: np.ndarray, out: SparseSum | None = None):
        """sum_j mu_j d2 c_j / dq2 (nv, nv); with ``out`` (a SparseSum) added into it."""
        sparse = out is not None
        out = np.zeros((self.n, self.n)) if out is None else out
        start = 0
        for block in self._equality_blocks():
            k = block.size
            part = mu[start:start + k]
            if np.any(part):
                if sparse:
                    block.curvature(q, part, out)
                else:
                    out += block.curvature(q, part)
            start += k
        return out
