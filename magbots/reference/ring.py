"""The FE continuum reference of a closed square ring (issue 10; the paper's method, SPEC.md
section 5): the continuum judge of the reduced 2D model's ring shapes, areas and energies.

``python -m magbots.reference.ring [--scene ring-outside[,ring-inside]] [--fields=-10,-5,5,10]
[--strain 0.0025] [--refine R] [--inside-corner mitre|notch] [--plot F.png] [--json]`` prints
the FE ring beside the reduced model (``magbots static``; with ``--strain`` the effective
stiffness too: :func:`compress` against ``magbots stiffness``) at each field.

Geometry (the reduced model's rest outlines, without its overlaps; docs/metamaterials.md
"The continuum ring"). The ring is traversed as the reduced model does (magbots.physics.
builder._Ring: cell 0 from the origin along +x, counter-clockwise, every joint an A joint,
gap 0, its hinge on the film face), in the x-y plane, plane stress with the cells'
out-of-plane width W (the chains' reference bends its cells the same way, across T_c):

* a straight joint: the two cells' end faces touch, the film patch runs on the film side
  from the middle of one cell to the middle of the next (as in the chains' mesh);
* a corner with its film outside (ring-outside): the reduced model pivots the two cells on
  the outer corner, so their inner ends overlap by a T_c x T_c square. The continuum reading
  is a mitre: each cell's end is cut along that square's diagonal (outer face L long, inner
  face L - T_c), the two cut faces touch (penalty contact) and the film wraps the outer
  corner (a T_f x T_f film square joins the two sides' strips). Same outer and inner squares
  as the reduced model; each mitred cell has T_c^2 / 2 less material (and magnetic moment)
  than the reduced model's full L x T_c box, 1/15 of a 15 mm x 2 mm cell;
* a corner with its film inside (ring-inside): the reduced model's cells are full boxes that
  meet at the inner corner, leaving a T_c x T_c notch outside; so here, the film on the inner
  faces joined by a T_f x T_f square in the concave corner.

Alternatives kept out: a butt corner (one cell spans the corner square, the other ends on its
side face) breaks the ring's mirror symmetry; a corner square of film would put a soft block
where the reduced model has cell.

Boundary conditions: none but two rigid-motion fixes (cell 0's middle node held in x and y,
the node across the ring above it in x; ``fixed_dof_reaction_N`` is reported, ~0 when the
field's net force and torque on the ring vanish). Contact: the penalty contact of each
joint's two cells (:func:`magbots.reference.contact.face_contact`, both ways, within
``CONTACT_REACH`` cell lengths of the joint). Contact between cells away from their joint
(the close-packed states) and the magnetic interaction are not modelled: a state where the
cells of different joints meet is reported with ``cell_overlap_mm`` and a warning, and the
comparison is made with the reduced model's magnetic interaction off (``compare``).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
import time
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray

from magbots.design import Structure
from magbots.materials import get_material
from magbots.reference.contact import PENALTY
from magbots.reference.material import Plane
from magbots.reference.mesh import FILM_BODY, Block, MeshParams, _graded, build_block_mesh
from magbots.reference.model import CONTACT_REACH, ReferenceModel, Solution, overlaps, snap_throughs
from magbots.reference.solver import load_path
from magbots.scene import Scene

#: A reaction at the rigid-motion fixes above this (N) carries a warning (a cell's weight is
#: 5e-3 N; the symmetric states measured carry ~1e-15 N).
REACTION_WARN_N = 1e-6
#: A dof lies on a block edge when it is closer than this to it (m).
ON_EDGE_M = 1e-9


def _rot(v: NDArray) -> NDArray:
    """v turned by +90 degrees."""
    return np.array([-v[1], v[0]])


@dataclass(frozen=True)
class RingCell:
    """One cell of the ring at rest: its quadrilateral ``corners`` (outer start, outer end,
    inner end, inner start; counter-clockwise), its along-fractions ``s`` and heading."""

    index: int
    corners: NDArray
    s: NDArray
    heading: NDArray  # unit vector along the cell
    normal: NDArray  # unit vector towards the ring's inside


def _fractions(lo: float, hi: float, length: float, params: MeshParams) -> NDArray:
    """Graded fractions on [lo, hi] of a cell ``length`` long (joints at both cell ends)."""
    x = _graded(lo * length, hi * length, np.array([0.0, length]), params) / length
    x[0], x[-1] = lo, hi
    return x


#: How an inside-film corner is read (module doc): "mitre" (the reduced model's corner stop
#: at the rest turning) or "notch" (full boxes meeting at the inner corner: the stop only
#: where the notch closes, at turning 0).
INSIDE_CORNERS = ("mitre", "notch")


def ring_cells(structure: Structure, params: MeshParams, inside_corner: str = "mitre") -> list[RingCell]:
    """The ring's cells at rest (module doc: mitres at outside-film corners; at inside-film
    corners a mitre or the notch), each with the fractions its film patches and corners need."""
    if inside_corner not in INSIDE_CORNERS:
        raise ValueError(f"inside_corner = {inside_corner!r} is invalid; "
                         f"allowed: {', '.join(INSIDE_CORNERS)}")
    if not structure.closed or structure.lattice is not None:
        raise ValueError("the ring FE reference meshes one closed ring (structure.closed, no lattice)")
    if any(j.kind != "A" for j in structure.joints):
        raise ValueError("the ring FE reference meshes A joints (gap 0) only")
    t_c = structure.cells[0].thickness_m
    if any(abs(c.thickness_m - t_c) > 1e-12 for c in structure.cells):
        raise ValueError("the ring FE reference needs cells of one thickness")
    t_f = structure.film.thickness_m
    turning = structure.rest_turning_rad
    corner = [t != 0.0 for t in turning]
    out, p, phi = [], np.zeros(2), 0.0
    for i, cell in enumerate(structure.cells):
        e, length = np.array([math.cos(phi), math.sin(phi)]), cell.length_m
        nrm = _rot(e)
        j_in, j_out = structure.joints[i - 1], structure.joints[i]
        # a mitre cuts the T_c x T_c square at an outside-film corner (the cells' overlap in
        # the reduced model) and fills it at an inside-film one (the notch), on its diagonal
        mitre_start = corner[i - 1] and (j_in.side < 0 or inside_corner == "mitre")
        mitre_end = corner[i] and (j_out.side < 0 or inside_corner == "mitre")
        cut_in_start = t_c if mitre_start and j_in.side < 0 else 0.0
        cut_in_end = t_c if mitre_end and j_out.side < 0 else 0.0
        add_out_start = t_c if mitre_start and j_in.side > 0 else 0.0
        add_out_end = t_c if mitre_end and j_out.side > 0 else 0.0
        inner_start = p + cut_in_start * e + t_c / 2 * nrm
        inner_end = p + (length - cut_in_end) * e + t_c / 2 * nrm
        corners = np.array([p - add_out_start * e - t_c / 2 * nrm,
                            p + (length + add_out_end) * e - t_c / 2 * nrm,
                            inner_end, inner_start])
        inner_len = float(np.linalg.norm(inner_end - inner_start))
        # along-fractions: the middle (film patches end there); a film square's edge at an
        # inside-film corner (the inner face's first / last T_f in n_film equal elements)
        lo, hi = 0.0, 1.0
        head, tail = np.array([0.0]), np.array([1.0])
        if corner[i - 1] and j_in.side > 0:
            lo = t_f / inner_len
            head = np.linspace(0.0, lo, params.n_film + 1)
        if corner[i] and j_out.side > 0:
            hi = 1.0 - t_f / inner_len
            tail = np.linspace(hi, 1.0, params.n_film + 1)
        s = np.concatenate([head[:-1], _fractions(lo, 0.5, length, params)[:-1],
                            _fractions(0.5, hi, length, params)[:-1], tail])
        out.append(RingCell(i, corners, s, e, nrm))
        # the next cell's start, as the reduced model places it (hinge on the film face)
        hinge_off = j_out.side * t_c / 2
        hinge = p + length * e + hinge_off * nrm
        phi += turning[i]
        p = hinge - hinge_off * _rot(np.array([math.cos(phi), math.sin(phi)]))
    closure = float(np.linalg.norm(p))  # back at cell 0's start
    if closure > 1e-9:
        raise ValueError(f"the ring does not close at rest (misses by {closure:.3g} m)")
    return out


def _face(c: RingCell, outer: bool) -> tuple[NDArray, NDArray]:
    """A cell face's start and end points along the traversal (outer: t = 0; inner: t = 1)."""
    return (c.corners[0], c.corners[1]) if outer else (c.corners[3], c.corners[2])


def _strip(c: RingCell, outer: bool, s0: float, s1: float, t_f: float, n_film: int,
           shear: float, density: float) -> Block:
    """The film strip on a face of cell c between the along-fractions s0 and s1, ``t_f``
    thick, its vertices on the cell's face vertices."""
    a, b = _face(c, outer)
    fa, fb = a + s0 * (b - a), a + s1 * (b - a)
    sel = c.s[(c.s >= s0 - 1e-12) & (c.s <= s1 + 1e-12)]
    s = (sel - s0) / (s1 - s0)
    t = np.linspace(0.0, 1.0, n_film + 1)
    if outer:  # offset away from the inside: t runs from the offset line to the face
        d = -c.normal * t_f
        corners = np.array([fa + d, fb + d, fb, fa])
    else:
        d = c.normal * t_f
        corners = np.array([fa, fb, fb + d, fa + d])
    return Block(corners, s, t, FILM_BODY, shear, density)


def ring_blocks(structure: Structure, cells: list[RingCell], params: MeshParams) -> tuple[Block, ...]:
    """Cells and film patches of the ring (module doc)."""
    t_f, n = structure.film.thickness_m, structure.n_cells
    fm = get_material(structure.film.material)
    g_f, rho_f = fm.shear_modulus_Pa, fm.density_kg_per_m3
    blocks = []
    for rc, cell in zip(cells, structure.cells, strict=True):
        mat = get_material(cell.material)
        m = cell.magnetization or (0.0, 0.0)
        mw = cell.magnetization_A_per_m * (m[0] * rc.heading + m[1] * rc.normal)  # world frame
        blocks.append(Block(rc.corners, rc.s, np.linspace(0.0, 1.0, params.n_thick + 1), rc.index,
                            mat.shear_modulus_Pa, mat.density_kg_per_m3, (float(mw[0]), float(mw[1]))))
    uniform = np.linspace(0.0, 1.0, params.n_film + 1)
    for j, joint in enumerate(structure.joints):
        a, b = cells[j], cells[(j + 1) % n]
        outer = joint.side < 0
        if structure.rest_turning_rad[j] == 0.0:
            blocks.append(_strip(a, outer, 0.5, 1.0, t_f, params.n_film, g_f, rho_f))
            blocks.append(_strip(b, outer, 0.0, 0.5, t_f, params.n_film, g_f, rho_f))
        elif outer:  # the convex corner: a's strip, the film square round the corner, b's strip
            blocks.append(_strip(a, True, 0.5, 1.0, t_f, params.n_film, g_f, rho_f))
            p = a.corners[1]
            sq = np.array([p - a.normal * t_f, p - a.normal * t_f + a.heading * t_f, p + a.heading * t_f, p])
            blocks.append(Block(sq, uniform, uniform, FILM_BODY, g_f, rho_f))
            blocks.append(_strip(b, True, 0.0, 0.5, t_f, params.n_film, g_f, rho_f))
        else:  # the concave corner: the film square sits on a's last and b's first T_f
            hi, lo = a.s[-params.n_film - 1], b.s[params.n_film]
            blocks.append(_strip(a, False, 0.5, hi, t_f, params.n_film, g_f, rho_f))
            q = a.corners[2]
            sq = np.array([q - a.heading * t_f, q, q + a.normal * t_f, q - a.heading * t_f + a.normal * t_f])
            blocks.append(Block(sq, uniform, uniform, FILM_BODY, g_f, rho_f))
            blocks.append(_strip(b, False, lo, 0.5, t_f, params.n_film, g_f, rho_f))
    return tuple(blocks)


class RingReference(ReferenceModel):
    """The FE problem of one closed ring in the x-y plane (SI units; field (Bx, By) in T).
    Solves with :meth:`ReferenceModel.solve` (the field's two components in the places of
    the chains' (Bx, Bz)); no gravity, no substrate (both act across the plane)."""

    def __init__(self, structure: Structure, plane: Plane = "plane-stress", mesh: MeshParams | None = None,
                 penalty: float = PENALTY, contact_reach: float = CONTACT_REACH, bulk_ratio: float = 100.0,
                 inside_corner: str = "mitre"):
        self.structure = structure
        self.params = mesh or MeshParams()
        self.inside_corner = inside_corner
        self.cells = ring_cells(structure, self.params, inside_corner)
        self.layout = None
        self.mesh = build_block_mesh(ring_blocks(structure, self.cells, self.params))
        self.gravity = self.substrate = self.clamped = False
        self._assemble(plane, bulk_ratio, penalty, contact_reach)
        n = len(self.cells)
        self.faces = [(self._end_boundary(j, True), self._end_boundary((j + 1) % n, False)) for j in range(n)]
        self.fixed = self._fixed_dofs()
        self.free = np.setdiff1d(np.arange(self.asm.n_dofs), self.fixed)

    # ------------------------------------------------------------------ geometry helpers
    def _edge(self, ci: int, a: NDArray, b: NDArray) -> NDArray:
        """Cell ci's nodes on the segment a -> b, in order from a."""
        nodes, X = self._cell_dofs[ci], self.X
        t = b - a
        q = X[:, nodes].T - a
        xi = q @ t / (t @ t)
        dist = np.linalg.norm(q - xi[:, None] * t, axis=1)
        on = (dist < ON_EDGE_M) & (xi > -1e-9) & (xi < 1 + 1e-9)
        return nodes[on][np.argsort(xi[on])]

    def _sides(self, ci: int) -> tuple[NDArray, NDArray, NDArray, NDArray]:
        """Cell ci's boundary nodes counter-clockwise: outer face (along the traversal), end
        face, inner face (backwards), start face; the end faces without their corners."""
        p00, p10, p11, p01 = self.cells[ci].corners
        return (self._edge(ci, p00, p10), self._edge(ci, p10, p11)[1:-1],
                self._edge(ci, p11, p01), self._edge(ci, p01, p00)[1:-1])

    def _end_boundary(self, ci: int, right_end: bool) -> NDArray:
        """Cell ci's boundary within contact_reach_m of its end (or start) face,
        counter-clockwise (the chains' ReferenceModel._end_boundary, on a quadrilateral)."""
        bottom, right, top, left = self._sides(ci)
        c = self.cells[ci]
        ref_b, ref_t = (c.corners[1], c.corners[2]) if right_end else (c.corners[0], c.corners[3])
        near = lambda f, ref: f[np.linalg.norm(self.X[:, f].T - ref, axis=1) <= self.contact_reach_m + 1e-9]  # noqa: E731
        bottom, top = near(bottom, ref_b), near(top, ref_t)
        return np.concatenate([bottom, right, top] if right_end else [top, left, bottom])

    def midline(self, ci: int) -> NDArray:
        """Cell ci's nodes on its mid-line (the middles of its start and end faces), in order."""
        c = self.cells[ci]
        return self._edge(ci, 0.5 * (c.corners[0] + c.corners[3]), 0.5 * (c.corners[1] + c.corners[2]))

    def _outline(self, ci: int) -> NDArray:
        return np.concatenate(self._sides(ci))

    def _fixed_dofs(self) -> NDArray:
        """Cell 0's middle node in x and y; the node across the ring from it (the farthest
        on the line normal to cell 0) in x: rigid motions only."""
        c0 = self.cells[0]
        mid = 0.25 * c0.corners.sum(axis=0)
        a = self._nearest(mid[0], mid[1], self._cell_dofs[0])
        cell_nodes = np.unique(np.concatenate(self._cell_dofs))
        rel = self.X[:, cell_nodes].T - self.X[:, a]
        far = cell_nodes[rel @ c0.normal > 0.5 * np.max(rel @ c0.normal)]  # the far side
        off_line = np.abs((self.X[:, far].T - self.X[:, a]) @ c0.heading)
        b = int(far[np.argmin(off_line)])
        return np.array([2 * a, 2 * a + 1, 2 * b])

    # ------------------------------------------------------------------ measures
    def inner_polygon(self, U: NDArray) -> NDArray:
        """The cells' inner faces in traversal order (N, 2), deformed (m)."""
        x = self.X + U.reshape(-1, 2).T
        pts = [x[:, self._edge(c.index, c.corners[3], c.corners[2])].T for c in self.cells]
        return np.concatenate(pts)

    def area_ratio(self, U: NDArray) -> float:
        """Deformed over rest area of the inner boundary polygon (measure_2d's reading)."""
        from magbots.measure_2d import polygon_area_m2

        return polygon_area_m2(self.inner_polygon(U)) / polygon_area_m2(self.inner_polygon(np.zeros_like(U)))

    def centerline(self, U: NDArray) -> NDArray:
        """Deformed cell mid-lines (N, 2) (m), cell after cell."""
        x = self.X + U.reshape(-1, 2).T
        return np.concatenate([x[:, self.midline(c.index)].T for c in self.cells])

    def cell_centres(self, U: NDArray) -> NDArray:
        """Each cell's mean mid-line position (n_cells, 2), deformed (m)."""
        x = self.X + U.reshape(-1, 2).T
        return np.array([x[:, self.midline(c.index)].mean(axis=1) for c in self.cells])

    def cell_overlap_m(self, U: NDArray) -> float:
        """The deepest a node of one cell lies inside another cell (m), over every pair."""
        x = self.X + U.reshape(-1, 2).T
        n = len(self.cells)
        return max(self._depth_inside(x, a, b) for a in range(n) for b in range(n) if a != b)

    def film_overlap_m(self, U: NDArray) -> float:
        """How far the films of a folded joint pass through each other (m; 0 when they do
        not): per joint, twice the film thickness less the closest approach of its two cells'
        film-side faces farther than one cell thickness from the joint's hinge (the chains'
        ReferenceModel.film_overlap_m; film self-contact is not modelled)."""
        x = self.X + U.reshape(-1, 2).T
        t_f, n = self.structure.film.thickness_m, len(self.cells)
        worst = 0.0
        for j, joint in enumerate(self.structure.joints):
            a, b = self.cells[j], self.cells[(j + 1) % n]
            hinge = a.corners[1] if joint.side < 0 else a.corners[2]
            sets = []
            for c in (a, b):
                f0, f1 = _face(c, joint.side < 0)
                face = self._edge(c.index, f0, f1)
                sets.append(face[np.linalg.norm(self.X[:, face].T - hinge, axis=1) > self.t_c])
            pa, pb = x[:, sets[0]], x[:, sets[1]]
            closest = float(np.min(np.linalg.norm(pa[:, :, None] - pb[:, None, :], axis=0)))
            worst = max(worst, 2.0 * t_f - closest)
        return max(0.0, worst)

    def joint_turning(self, U: NDArray) -> list[float]:
        """Per joint, the change of the turning between the two cells' mid-line chords
        (their middle thirds) from rest, rad, counter-clockwise positive."""
        x = self.X + U.reshape(-1, 2).T
        ang = []
        for c in self.cells:
            mid = self.midline(c.index)
            k = len(mid)
            p, q = x[:, mid[k // 3]], x[:, mid[(2 * k) // 3]]
            p0, q0 = self.X[:, mid[k // 3]], self.X[:, mid[(2 * k) // 3]]
            ang.append(math.atan2(q[1] - p[1], q[0] - p[0]) - math.atan2(q0[1] - p0[1], q0[0] - p0[0]))
        wrap = lambda a: (a + math.pi) % (2 * math.pi) - math.pi  # noqa: E731
        n = len(ang)
        return [wrap(ang[(j + 1) % n] - ang[j]) for j in range(n)]


#: Compression increments of the FE platen test (as magbots.stiffness.RAMP_STEPS).
COMPRESSION_STEPS = 4


@dataclass
class FECompression:
    """The FE ring's platen compression (SPEC's stress over nominal strain)."""

    strain: float
    force_N: float
    stiffness_kPa: float | None
    converged: bool
    warnings: list[str]
    extent_m: float
    side_m: float


def _holds_across(model: RingReference, axis: int) -> NDArray:
    """The across-axis dofs of the two ends of the mid-line along the first side parallel
    to the axis: they fix the ring's drift across the platens and its turn, and carry no
    load along the axis (the platens carry all of it)."""
    e = np.eye(2)[axis]
    side = [c for c in model.cells if c.heading @ e > 0.99]
    mids = np.concatenate([model.midline(c.index) for c in side])
    along = model.X[axis, mids]
    a, b = int(mids[np.argmin(along)]), int(mids[np.argmax(along)])
    return np.array([2 * a + 1 - axis, 2 * b + 1 - axis])


def compress(model: RingReference, sol: Solution, strain: float, axis: str = "x") -> FECompression:
    """Compress the FE equilibrium ``sol`` between two rigid frictionless platens normal to
    ``axis`` (penalty walls on every node, the contact's k_node), moved in by half of strain
    x extent each in COMPRESSION_STEPS increments at the fixed field; stiffness = the mean
    platen reaction / (W x side) / strain, side = the cells' outer size at rest across the
    axis (magbots.stiffness's definitions; the extent here includes the film, which the
    reduced model's boxes do not: 2 T_f of ~40 mm)."""
    ax = {"x": 0, "y": 1}[axis]
    U0 = sol.U.copy()
    x0 = model.X + U0.reshape(-1, 2).T
    lo, hi = float(x0[ax].min()), float(x0[ax].max())
    extent = hi - lo
    cell_nodes = np.unique(np.concatenate(model._cell_dofs))
    side = float(np.ptp(model.X[1 - ax, cell_nodes]))
    delta = strain * extent
    fixed = _holds_across(model, ax)
    free = np.setdiff1d(np.arange(model.asm.n_dofs), fixed)
    base, load_norm = model.energy_fn(sol.field_T)
    k = model.k_node
    dof = 2 * np.arange(model.asm.n_nodes) + ax

    def platens(s: float):
        left, right = lo + s * delta / 2, hi - s * delta / 2

        def fn(U: NDArray, tangent: bool):
            E, g, K = base(U, tangent)
            if not np.isfinite(E):
                return E, g, K
            xa = x0[ax] - U0[dof] + U[dof]
            pl, pr = np.minimum(xa - left, 0.0), np.maximum(xa - right, 0.0)
            E += 0.5 * k * float(pl @ pl + pr @ pr)
            g = g.copy()
            g[dof] += k * (pl + pr)
            if tangent:
                on = dof[(pl < 0) | (pr > 0)]
                K = (K + sp.coo_matrix((np.full(on.size, k), (on, on)), shape=K.shape)).tocoo()
            return E, g, K

        return fn, load_norm

    path = load_path(platens, U0, free, first_fraction=1.0 / COMPRESSION_STEPS,
                     max_fraction_step=1.0 / COMPRESSION_STEPS, snap="off", metric=model.asm.lumped_mass)
    warnings = list(path.warnings)
    if not path.converged:
        return FECompression(strain, math.nan, None, False, warnings, extent, side)
    x1 = (model.X + path.U.reshape(-1, 2).T)[ax]
    left, right = lo + delta / 2, hi - delta / 2
    force = 0.5 * k * (float(np.maximum(left - x1, 0.0).sum()) + float(np.maximum(x1 - right, 0.0).sum()))
    stress = force / (model.width_m * side)
    return FECompression(strain, force, stress / strain * 1e-3, True, warnings, extent, side)


def field_T(structure_field_axis: str, field_mT: float) -> tuple[float, float]:
    """The in-plane field (Bx, By) in T of a ring driven along ``structure_field_axis``."""
    b = field_mT * 1e-3
    return (b, 0.0) if structure_field_axis == "x" else (0.0, b)


def ring_point(model: RingReference, sol: Solution, field_mT: float,
               t0: float | None = None) -> dict[str, Any]:
    """The FE ring's result as a JSON object (keys of ``magbots static --json`` where they
    apply; nulls, never numbers, where the solve did not converge)."""
    U = sol.U
    finite = bool(np.all(np.isfinite(U)))
    good = sol.path.converged and finite
    warnings = list(sol.path.warnings) + ([] if finite else ["non-finite displacement"])
    overlap, film = overlaps(model, U, good, warnings,
                             "cells overlap by {} mm (contact away from a joint is not modelled)")
    e = model.energies_J(sol) if good else None
    reaction = None
    if good:
        _, g, _ = model.energy_fn(sol.field_T)[0](U, False)
        reaction = float(np.abs(g[model.fixed]).max())
        if reaction > REACTION_WARN_N:
            warnings.append(f"the rigid-motion fix carries {reaction:.3g} N: the field's net torque on the "
                            "deformed ring is not zero (a free ring would turn)")
    return {
        "field_mT": field_mT,
        "area_ratio": model.area_ratio(U) if good else None,
        "strain_energy_mJ": ({k: e[k] * 1e3 for k in ("film", "cells", "total")} if good
                             else {"film": None, "cells": None, "total": None}),
        "magnetic_energy_mJ": e["magnetic"] * 1e3 if good else None,
        "joint_turning_deg": [math.degrees(a) for a in model.joint_turning(U)] if good else [],
        "shape_mm": (model.centerline(U) * 1e3).round(4).tolist() if good else [],
        "cell_centres_mm": (model.cell_centres(U) * 1e3).round(4).tolist() if good else [],
        "converged": bool(good),
        "stable": sol.path.stable,
        "snap_throughs": snap_throughs(sol),
        "load_steps": sol.path.steps,
        "newton_iterations": sol.path.newton_iterations,
        "cell_overlap_mm": None if overlap is None else overlap * 1e3,
        "film_overlap_mm": None if film is None else film * 1e3,
        "fixed_dof_reaction_N": reaction,
        "warnings": warnings,
        "wall_s": float(sol.path.wall_s if t0 is None else time.perf_counter() - t0),
        "mesh": {"elements": int(model.mesh.t.shape[1]), "dofs": int(model.asm.n_dofs), "plane": model.plane},
    }


def without_interaction(scene: Scene) -> Scene:
    """The scene with its magnetic interaction off (the FE does not model it)."""
    return dataclasses.replace(scene, effects=frozenset(scene.effects) - {"magnetic-interaction"})


def compare(scene_name: str, fields_mT: tuple[float, ...], refine: float = 1.0, preset: str = "balanced",
            plane: Plane = "plane-stress", inside_corner: str = "mitre",
            strain: float | None = None) -> dict[str, Any]:
    """The FE ring and the reduced model (its magnetic interaction off) along a field path
    (each FE point continues from the last, as a sweep); with ``strain``, each point's
    effective stiffness along x too (FE: :func:`compress`; reduced: magbots.stiffness),
    at the strain and at half of it."""
    import magbots
    from magbots.physics import build
    from magbots.scene import load_scene
    from magbots.stiffness import stiffness_report

    scene = load_scene(scene_name)
    model = RingReference(scene.structure, plane=plane, mesh=MeshParams().refined(refine),
                          inside_corner=inside_corner)
    reduced_scene = without_interaction(scene)
    rows, start, prev, built = [], None, None, None
    for b in fields_mT:
        t0 = time.perf_counter()
        same_sign = prev is not None and prev * b > 0 and abs(b) > abs(prev)
        sol = model.solve(field_T(scene.field.drive_axis, b), start=start if same_sign else None)
        fe = ring_point(model, sol, b, t0)
        start, prev = (sol if fe["converged"] else None), b
        red = magbots.static(reduced_scene, b, preset=preset).to_dict()
        row = {"field_mT": b, "fe": fe, "reduced": {
            "area_ratio": red["area_ratio"], "strain_energy_mJ": red["strain_energy_mJ"],
            "mode": red["mode"], "converged": red["converged"], "shape_mm": red["shape_mm"]}}
        if strain is not None:
            if fe["converged"]:
                readings = [compress(model, sol, e) for e in (strain, strain / 2)]
                fe["effective_stiffness_kPa"] = [c.stiffness_kPa for c in readings]
                fe["warnings"] += [w for c in readings for w in c.warnings]
            else:
                fe["effective_stiffness_kPa"] = [None, None]
            if built is None:
                built = build(reduced_scene, preset)
            rep = stiffness_report(built, b, "x", strain)
            row["reduced"]["effective_stiffness_kPa"] = [rep["effective_stiffness_kPa"],
                                                         rep["strain_check"]["effective_stiffness_kPa"]]
        rows.append(row)
    return {"scene": scene_name, "preset": preset, "refine": refine, "plane": plane,
            "inside_corner": inside_corner, "strain": strain,
            "mesh": rows[0]["fe"]["mesh"] if rows else None, "rows": rows}


def _table(result: dict[str, Any]) -> str:
    lines = [f"{result['scene']}: FE ring (refine {result['refine']:g}, {result['plane']}, "
             f"{result['mesh']['dofs']} dofs, inside corners {result['inside_corner']}) against the "
             f"reduced model ({result['preset']}, interaction off)",
             "| field mT | area FE | area reduced | diff | energy FE mJ (film / cells / total) | "
             "reduced total | diff | stiffness kPa FE (half strain) | reduced (half strain) | FE wall s |",
             "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]

    def kpa(pair: list | None) -> str:
        if not pair:
            return ""
        return " (".join("-" if v is None else f"{v:.3g}" for v in pair) + ")"

    for r in result["rows"]:
        fe, red = r["fe"], r["reduced"]
        if not fe["converged"]:
            lines.append(f"| {r['field_mT']:+g} | not converged | {red['area_ratio']:.4f} | | | | | | "
                         f"{kpa(red.get('effective_stiffness_kPa'))} | |")
            continue
        e, er = fe["strain_energy_mJ"], red["strain_energy_mJ"]["total"]
        lines.append(
            f"| {r['field_mT']:+g} | {fe['area_ratio']:.4f} | {red['area_ratio']:.4f} | "
            f"{red['area_ratio'] / fe['area_ratio'] - 1:+.1%} | {e['film']:.4f} / {e['cells']:.4f} / "
            f"{e['total']:.4f} | {er:.4f} | {er / e['total'] - 1:+.1%} | "
            f"{kpa(fe.get('effective_stiffness_kPa'))} | {kpa(red.get('effective_stiffness_kPa'))} | "
            f"{fe['wall_s']:.1f} |"
            + ("".join(f" {w}" for w in fe["warnings"]) if fe["warnings"] else ""))
    return "\n".join(lines)


def _aligned(reduced_mm: NDArray, fe_centres_mm: NDArray) -> NDArray:
    """The reduced model's shape (N, 2) turned and shifted onto the FE ring (least squares
    over the cells' centres, Kabsch in 2D): the free reduced ring may turn and drift, the FE
    ring is held at two nodes."""
    n = len(fe_centres_mm)
    centres = np.array([chunk.mean(axis=0) for chunk in np.array_split(reduced_mm, n)])
    a, b = centres - centres.mean(axis=0), fe_centres_mm - fe_centres_mm.mean(axis=0)
    u, _, vt = np.linalg.svd(a.T @ b)
    d = np.sign(np.linalg.det(u @ vt))
    rot = u @ np.diag([1.0, d]) @ vt
    return (reduced_mm - centres.mean(axis=0)) @ rot + fe_centres_mm.mean(axis=0)


def plot(results: list[dict[str, Any]], path: str) -> None:
    """One panel per scene and field: the FE ring's cell mid-lines and the reduced model's
    (aligned), with both area ratios; written atomically to ``path`` (.png)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from magbots.io import atomic_path

    cols = max(1, max(len(res["rows"]) for res in results))
    fig, axes = plt.subplots(len(results), cols, figsize=(2.6 * cols, 2.8 * len(results)), squeeze=False)
    for ax in axes.ravel():
        ax.set_axis_off()
    for i, res in enumerate(results):
        for j, row in enumerate(r for r in res["rows"] if r["fe"]["converged"]):
            ax = axes[i, j]
            fe, red = row["fe"], row["reduced"]
            shape = np.array(fe["shape_mm"])
            ax.plot(shape[:, 0], shape[:, 1], ".", ms=1.2, color="C0", label=f"FE {fe['area_ratio']:.3f}")
            if red["shape_mm"]:
                r = _aligned(np.array(red["shape_mm"]), np.array(fe["cell_centres_mm"]))
                ax.plot(r[:, 0], r[:, 1], "-", lw=0.8, color="C3", label=f"reduced {red['area_ratio']:.3f}")
            ax.set_aspect("equal")
            ax.set_axis_on()
            ax.set_xticks([])
            ax.set_yticks([])
            ax.set_title(f"{res['scene']} {row['field_mT']:+g} mT", fontsize=8)
            ax.legend(fontsize=6, loc="lower center", frameon=False)
    fig.suptitle("FE ring (dots, cell mid-lines) against the reduced model (line; area ratios)", fontsize=9)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m magbots.reference.ring",
                                 description=__doc__.split("\n\n")[0])
    ap.add_argument("--scene", default="ring-outside",
                    help="a ring scene, or several separated by commas (default ring-outside)")
    ap.add_argument("--fields", default="-5,-10,5,10,20",
                    help="fields in mT, comma-separated (default -5,-10,5,10,20)")
    ap.add_argument("--refine", type=float, default=1.0, help="mesh refinement factor (default 1)")
    ap.add_argument("--preset", default="balanced", help="the reduced model's preset (default balanced)")
    ap.add_argument("--inside-corner", choices=INSIDE_CORNERS, default="mitre",
                    help="how an inside-film corner is read (default mitre)")
    ap.add_argument("--strain", type=float, default=None,
                    help="also the effective stiffness along x at this compression strain (e.g. 0.0025)")
    ap.add_argument("--json", action="store_true", help="print JSON instead of the table")
    ap.add_argument("--plot", metavar="F.png", default=None,
                    help="also draw the shapes, FE against reduced (several scenes: --scene a,b)")
    args = ap.parse_args(argv)
    try:
        fields = tuple(float(f) for f in args.fields.split(","))
    except ValueError:
        print(f"--fields {args.fields!r} is invalid; allowed: numbers in mT separated by commas",
              file=sys.stderr)
        return 2
    if not (0 < args.refine <= 8):
        print(f"--refine {args.refine!r} is invalid; allowed: a number in (0, 8]", file=sys.stderr)
        return 2
    if args.strain is not None and not (0.0 < args.strain <= 0.1):
        print(f"--strain {args.strain!r} is invalid; allowed: a compression strain in (0, 0.1]",
              file=sys.stderr)
        return 2
    if args.plot is not None and not args.plot.endswith(".png"):
        print(f"--plot {args.plot!r} is invalid; allowed: a file name ending in .png", file=sys.stderr)
        return 2
    results = [compare(name, fields, args.refine, args.preset, inside_corner=args.inside_corner,
                       strain=args.strain) for name in args.scene.split(",")]
    print(json.dumps(results if len(results) > 1 else results[0], indent=1) if args.json
          else "\n\n".join(_table(r) for r in results))
    if args.plot:
        plot(results, args.plot)
    return 0


if __name__ == "__main__":
    sys.exit(main())
