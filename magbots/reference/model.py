"""The FE reference of a scene at a field: layout, boundary conditions, solve, result.

``ReferenceModel(structure, ...)`` meshes a magbots Structure (magbots.design) and solves its
equilibrium at a field with :func:`magbots.reference.solver.load_path`; ``reference_point``
turns the solution into the keys of ``magbots static --json`` (plus ``mesh``).

Boundary conditions (docs/fidelity.md):
* ``support = "clamped"``: every node of the left end face (x = 0) is fixed;
* free with the substrate: the frictionless floor at the lowest reference point carries the
  chain; one node's x is fixed (nothing else pushes horizontally, so its reaction is zero);
* free without substrate: the left end's mid-plane node is fixed in x and z and the right
  end's mid-plane node in z (rigid motions; the reaction is reported when not ~0).
The penalty contact of the facing end faces of every joint's two cells is always on (it is
what makes an A joint asymmetric), so are the film's bonds; film self-contact and film-cell
contact away from the joint faces are not modelled.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from magbots.design import DEFAULT_JOINT_MODEL, Structure
from magbots.materials import get_material
from magbots.reference.assembly import Assembly
from magbots.reference.contact import PENALTY, face_contact, floor_penalty
from magbots.reference.material import Plane
from magbots.reference.mesh import FILM_BODY, CellBlock, FilmPatch, Layout, MeshParams, build_mesh
from magbots.reference.solver import PathResult, load_path
from magbots.scene import Scene

#: The joint contact zone: each cell's boundary within this fraction of a cell's length of
#: its end face (was one cell thickness, 2/15: an S joint folded far with its film outside
#: brings the cells' bottom faces together beyond it, cell_overlap_m).
CONTACT_REACH = 0.5
#: Cell overlap (m) past which a result carries a warning (a contact penetration is ~1e-7 m).
OVERLAP_WARN_M = 1e-5
#: Largest field increment of one load step (T): larger fields take more steps.
MAX_FIELD_STEP_T = 2.5e-3


def default_gap_m(joint_model: str = DEFAULT_JOINT_MODEL) -> float:
    """The S joint's gap of the joint model (assets/joints.toml), when a joint names none."""
    from magbots.physics.joint_model import joint_defaults

    return float(joint_defaults(joint_model)["symmetric"]["gap_m"])


def layout_of(structure: Structure, full_film: int = 0) -> Layout:
    """Cells, film patches and joints of an open chain (see magbots.reference.mesh).
    ``full_film`` (+1 / -1) covers every cell's top / bottom face with film instead (the
    bilayer cantilever of Eq. 1)."""
    if structure.closed:
        raise ValueError("structure.closed = true: the FE reference meshes open chains only")
    cells, x = [], 0.0
    gap0 = default_gap_m(structure.joint_model)
    gaps = [(j.gap_m or gap0) if j.kind == "S" else 0.0 for j in structure.joints]
    for i, c in enumerate(structure.cells):
        mat = get_material(c.material)
        m = c.magnetization or (0.0, 0.0)
        mag = c.magnetization_A_per_m
        cells.append(
            CellBlock(
                x,
                c.length_m,
                c.thickness_m,
                mat.shear_modulus_Pa,
                mat.density_kg_per_m3,
                (m[0] * mag, m[1] * mag),
            )
        )
        x += c.length_m + (gaps[i] if i < len(gaps) else 0.0)
    fm = get_material(structure.film.material)
    t_f = structure.film.thickness_m

    def patch(x0: float, x1: float, side: int) -> FilmPatch:
        return FilmPatch(x0, x1, side, t_f, fm.shear_modulus_Pa, fm.density_kg_per_m3)

    if full_film:
        films = [patch(cells[0].x0_m, cells[-1].x0_m + cells[-1].length_m, full_film)]
    else:
        films = [
            patch(
                cells[j].x0_m + cells[j].length_m / 2, cells[j + 1].x0_m + cells[j + 1].length_m / 2, jt.side
            )
            for j, jt in enumerate(structure.joints)
        ]
    return Layout(tuple(cells), tuple(films), tuple(range(len(structure.joints))))


@dataclass
class Solution:
    U: np.ndarray
    field_T: tuple[float, float]
    path: PathResult
    #: the field the load path started from (zero, or a continuation's start)
    start_field_T: tuple[float, float] = (0.0, 0.0)

    def field_at(self, fraction: float) -> tuple[float, float]:
        """The field (Bx, Bz in T) at a fraction of the load path, which runs straight from
        ``start_field_T`` to ``field_T`` (a snap's ``fraction``)."""
        return tuple(float(np.interp(fraction, (0, 1), (b0, b1)))
                     for b0, b1 in zip(self.start_field_T, self.field_T, strict=True))


def signed_field_mT(field_T: tuple[float, float]) -> float:
    """A field (Bx, Bz in T) as the one number ``field_mT`` reports (mT): Bz itself where
    Bx = 0 (the chains' vertical field, the CLI's ``--field-mt``), else the magnitude with
    the sign of Bz (of Bx where Bz = 0: an in-plane field along x is Bx)."""
    bx, bz = field_T
    if bx == 0.0:
        return float(bz * 1e3)
    return math.copysign(math.hypot(bx, bz), bz if bz != 0.0 else bx) * 1e3


class ReferenceModel:
    """The FE problem of one structure (SI units; field as (Bx, Bz) in T)."""

    @classmethod
    def from_scene(cls, scene: Scene, **options: Any) -> ReferenceModel:
        """The FE model of a scene: its structure, with gravity and the substrate where the
        scene names them and the left end clamped where its arena says so; ``options`` go
        to the constructor (plane, mesh, penalty, ...)."""
        return cls(scene.structure, gravity=scene.has("gravity"), substrate=scene.has("substrate"),
                   clamped=scene.arena.support == "clamped", **options)

    def __init__(
        self,
        structure: Structure,
        plane: Plane = "plane-stress",
        mesh: MeshParams | None = None,
        gravity: bool = True,
        substrate: bool = True,
        clamped: bool = False,
        penalty: float = PENALTY,
        contact_reach: float = CONTACT_REACH,
        full_film: int = 0,
        bulk_ratio: float = 100.0,
    ):
        self.structure = structure
        self.params = mesh or MeshParams()
        self.layout = layout_of(structure, full_film)
        self.mesh = build_mesh(self.layout, self.params)
        self.gravity, self.substrate, self.clamped = gravity, substrate, clamped
        self._assemble(plane, bulk_ratio, penalty, contact_reach)
        self.faces = [self._faces(j) for j in self.layout.joints]
        self.fixed = self._fixed_dofs()
        self.free = np.setdiff1d(np.arange(self.asm.n_dofs), self.fixed)

    def _assemble(self, plane: Plane, bulk_ratio: float, penalty: float, contact_reach: float) -> None:
        """What every reference derives from ``self.structure`` and ``self.mesh``: the
        assembly, the reference positions, the contact stiffness per node and reach, each
        cell's nodes (a chain's here, a ring's in magbots.reference.ring)."""
        self.width_m = min(c.width_m for c in self.structure.cells)
        self.asm = Assembly(self.mesh, self.width_m, plane, bulk_ratio)
        self.plane = plane
        self.X = self.asm.X
        self.z_floor = float(self.X[1].min())
        e_c = 3.0 * float(self.mesh.shear_Pa[self.mesh.body != FILM_BODY].max())
        self.k_node = penalty * e_c * self.width_m
        self.t_c = self.structure.cells[0].thickness_m
        self.contact_reach_m = contact_reach * min(c.length_m for c in self.structure.cells)
        self._cell_dofs = [np.unique(self.asm.edofs[:, self.mesh.body == ci])
                           for ci in range(self.structure.n_cells)]

    # ------------------------------------------------------------------ geometry helpers

    def _sides(self, ci: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Boundary nodes of cell ci, each side counter-clockwise: bottom (+x), right end (up),
        top (-x), left end (down); the end faces without the corners (bottom's and top's)."""
        c, nodes, X, tol = self.layout.cells[ci], self._cell_dofs[ci], self.X, 1e-9
        x0, x1 = c.x0_m, c.x0_m + c.length_m
        bottom = nodes[np.abs(X[1, nodes]) < tol]
        top = nodes[np.abs(X[1, nodes] - self.t_c) < tol]
        inner = (X[1, nodes] > tol) & (X[1, nodes] < self.t_c - tol)
        right = nodes[(np.abs(X[0, nodes] - x1) < tol) & inner]
        left = nodes[(np.abs(X[0, nodes] - x0) < tol) & inner]
        return (bottom[np.argsort(X[0, bottom])], right[np.argsort(X[1, right])],
                top[np.argsort(-X[0, top])], left[np.argsort(-X[1, left])])

    def _end_boundary(self, ci: int, right_end: bool) -> np.ndarray:
        """Boundary nodes of cell ci within contact_reach_m of its right (or left) end
        face: bottom face, end face, top face, in counter-clockwise order."""
        c = self.layout.cells[ci]
        bottom, right, top, left = self._sides(ci)
        xe = c.x0_m + c.length_m if right_end else c.x0_m
        bottom, top = (f[np.abs(self.X[0, f] - xe) <= self.contact_reach_m + 1e-9] for f in (bottom, top))
        return np.concatenate([bottom, right, top] if right_end else [top, left, bottom])

    def _outline(self, ci: int) -> np.ndarray:
        """Boundary nodes of cell ci, counter-clockwise (bottom, right end, top, left end)."""
        return np.concatenate(self._sides(ci))

    def cell_overlap_m(self, U: np.ndarray) -> float:
        """The deepest a node of one cell of a joint lies inside the other cell (m; 0 when they
        do not overlap). The penalty contact covers only each cell's boundary within
        ``contact_reach_m`` of the joint: a fold that brings the cells' faces together beyond
        it (an S joint folded far with its film outside) is not held apart there, and shows
        here."""

        x = self.X + U.reshape(-1, 2).T
        pairs = [p for j in self.layout.joints for p in ((j, j + 1), (j + 1, j))]
        return max((self._depth_inside(x, a, b) for a, b in pairs), default=0.0)

    def _depth_inside(self, x: np.ndarray, a: int, b: int) -> float:
        """How deep cell b's boundary nodes lie inside cell a's outline at positions ``x``
        (m; 0 when none does): the largest distance to the outline of a node inside it."""
        from matplotlib.path import Path as Polygon

        ring = self._outline(a)
        pts = np.setdiff1d(self._outline(b), ring)
        poly = x[:, ring].T
        inside = pts[Polygon(poly).contains_points(x[:, pts].T)]
        if inside.size == 0:
            return 0.0
        p0 = poly
        t = np.roll(poly, -1, axis=0) - p0
        q = x[:, inside].T[:, None, :] - p0[None]
        xi = np.clip(np.sum(q * t, axis=2) / np.sum(t * t, axis=1), 0.0, 1.0)
        return float(np.linalg.norm(q - xi[..., None] * t[None], axis=2).min(axis=1).max())

    def film_overlap_m(self, U: np.ndarray) -> float:
        """How far the films of a folded joint pass through each other (m; 0 when they do
        not): per joint, twice the film thickness less the closest approach of its two cells'
        film-side faces, away from the crease (farther than one cell thickness from the
        joint). Film self-contact is not modelled: a joint folded shut with its film inside
        (beyond ~170 deg) shows here."""
        x = self.X + U.reshape(-1, 2).T
        t_f = self.structure.film.thickness_m
        worst = 0.0
        for j, jt in zip(self.layout.joints, self.structure.joints, strict=True):
            z_face = self.t_c if jt.side > 0 else 0.0
            sets = []
            for ci, right_end in ((j, True), (j + 1, False)):
                c, nodes = self.layout.cells[ci], self._cell_dofs[ci]
                x_end = c.x0_m + c.length_m if right_end else c.x0_m
                face = nodes[np.abs(self.X[1, nodes] - z_face) < 1e-9]
                sets.append(face[np.abs(self.X[0, face] - x_end) > self.t_c])
            a, b = x[:, sets[0]], x[:, sets[1]]
            closest = float(np.min(np.linalg.norm(a[:, :, None] - b[:, None, :], axis=0)))
            worst = max(worst, 2.0 * t_f - closest)
        return worst

    def _faces(self, j: int) -> tuple[np.ndarray, np.ndarray]:
        return self._end_boundary(j, True), self._end_boundary(j + 1, False)

    def _nearest(self, x: float, z: float, nodes: np.ndarray | None = None) -> int:
        nodes = np.arange(self.asm.n_nodes) if nodes is None else nodes
        d = (self.X[0, nodes] - x) ** 2 + (self.X[1, nodes] - z) ** 2
        return int(nodes[np.argmin(d)])

    def _fixed_dofs(self) -> np.ndarray:
        X = self.X
        if self.clamped:
            left = np.flatnonzero(np.abs(X[0] - X[0].min()) < 1e-9)
            return np.sort(np.concatenate([2 * left, 2 * left + 1]))
        x_lo, x_hi = X[0].min(), X[0].max()
        mid = self.t_c / 2
        if self.substrate:
            n = self._nearest(0.5 * (x_lo + x_hi), self.z_floor)
            return np.array([2 * n])
        a, b = self._nearest(x_lo, mid), self._nearest(x_hi, mid)
        return np.array([2 * a, 2 * a + 1, 2 * b + 1])

    def centerline(self, U: np.ndarray) -> np.ndarray:
        """Deformed cell mid-planes as (N, 2) [x, z] (m), cell after cell."""
        x = self.X + U.reshape(-1, 2).T
        pts = []
        for nodes in self._cell_dofs:
            mid = nodes[np.abs(self.X[1, nodes] - self.t_c / 2) < 1e-9]
            mid = mid[np.argsort(self.X[0, mid])]
            pts.append(x[:, mid].T)
        return np.concatenate(pts)

    # ------------------------------------------------------------------ energy
    def energy_fn(self, field_T: tuple[float, float]):
        f = self.asm.field_load(np.asarray(field_T, dtype=float))
        if self.gravity:
            f = f + self.asm.f_gravity
        depth = self.t_c  # contact detection depth: 4 x the largest Newton step

        def fn(U: np.ndarray, tangent: bool):
            E, g, K = self.asm.elastic(U, tangent)
            if not np.isfinite(E):
                return np.inf, g, None
            E -= float(f @ U)
            g = g - f
            Ux = U.reshape(-1, 2).T
            extra = []
            if self.substrate:
                e, gr, h = floor_penalty(self.X, Ux, self.z_floor, self.k_node)
                E, g = E + e, g + gr
                extra.append(h)
            if self.faces:
                e, gr, h = face_contact(self.X, Ux, self.faces, self.k_node, depth)
                E, g = E + e, g + gr
                extra.append(h)
            if tangent and extra:
                import scipy.sparse as sp

                r = np.concatenate([K.row] + [h[0] for h in extra])
                c = np.concatenate([K.col] + [h[1] for h in extra])
                v = np.concatenate([K.data] + [h[2] for h in extra])
                K = sp.coo_matrix((v, (r, c)), shape=K.shape)
            return E, g, K

        return fn, float(np.linalg.norm(f[self.free]))

    def solve(
        self,
        field_T: tuple[float, float],
        start: Solution | None = None,
        max_step_T: float = MAX_FIELD_STEP_T,
        time_limit_s: float | None = None,
        snap: str = "relax",
        newton_max_iter: int = 150,
    ) -> Solution:
        """Equilibrium at ``field_T`` (Bx, Bz in T), the field ramped in load steps of at most
        ``max_step_T`` from zero, or from a converged ``start`` (continuation along a sweep).
        ``time_limit_s``: a wall-clock budget (load_path); past it the result is not converged.
        ``snap``: "relax" (default) crosses a snap-through where the load stepping stalls by a
        pseudo-transient relaxation with the lumped mass as its viscous metric; "off" does not
        (solver.load_path); ``newton_max_iter``: Newton iterations per load step before the
        step counts as stalled."""
        B = np.asarray(field_T, dtype=float)
        B0 = np.zeros(2) if start is None else np.asarray(start.field_T, dtype=float)
        U0 = np.zeros(self.asm.n_dofs) if start is None else start.U
        span = float(np.linalg.norm(B - B0))
        frac = 1.0 if span == 0 else min(1.0, max_step_T / span)
        path = load_path(
            lambda s: self.energy_fn(tuple(B0 + s * (B - B0))),
            U0,
            self.free,
            first_fraction=frac,
            max_fraction_step=frac,
            time_limit_s=time_limit_s,
            snap=snap,
            metric=self.asm.lumped_mass,
            newton_max_iter=newton_max_iter,
        )
        return Solution(path.U, (float(B[0]), float(B[1])), path, (float(B0[0]), float(B0[1])))

    # ------------------------------------------------------------------ measures
    def energies_J(self, sol: Solution) -> dict[str, float]:
        ee = self.asm.element_energy(sol.U)
        film = float(ee[self.mesh.body == FILM_BODY].sum())
        cells = float(ee[self.mesh.body != FILM_BODY].sum())
        B = np.asarray(sol.field_T)
        mag = float(self.asm.mag_const @ B - self.asm.field_load(B) @ sol.U)
        return {"film": film, "cells": cells, "total": film + cells, "magnetic": mag}

    def joint_turning(self, U: np.ndarray) -> list[tuple[float, float]]:
        """Per joint: (turning of the mid-plane between the two cells' middles, turning
        across the joint itself between the cells' end tangents), rad, CCW positive."""
        x = self.X + U.reshape(-1, 2).T
        ang_mid, ang_lo, ang_hi = [], [], []
        for nodes in self._cell_dofs:
            mid = nodes[np.abs(self.X[1, nodes] - self.t_c / 2) < 1e-9]
            mid = mid[np.argsort(self.X[0, mid])]
            p = x[:, mid]
            k = len(mid) // 2
            ang_mid.append(_chord_angle(p, k - 1, k + 1))
            ang_lo.append(_chord_angle(p, 0, 2))
            ang_hi.append(_chord_angle(p, -3, -1))
        wrap = lambda a: (a + math.pi) % (2 * math.pi) - math.pi  # noqa: E731
        return [
            (wrap(ang_mid[j + 1] - ang_mid[j]), wrap(ang_lo[j + 1] - ang_hi[j]))
            for j in range(len(ang_mid) - 1)
        ]

    def joint_modes(self, U: np.ndarray) -> list[str]:
        out = []
        for turning, local in self.joint_turning(U):
            if abs(turning) <= 1e-3:
                out.append("flat")
                continue
            sign = "valley" if turning > 0 else "mountain"
            out.append(f"{sign}-{'fold' if abs(local) > 0.5 * abs(turning) else 'bend'}")
        return out


def _chord_angle(p: np.ndarray, a: int, b: int) -> float:
    """Angle (rad, CCW from +x) of the chord from point a to point b of p (2, n)."""
    return math.atan2(p[1, b] - p[1, a], p[0, b] - p[0, a])


def snap_throughs(sol: Solution) -> list[dict[str, Any]]:
    """The JSON ``snap_throughs``: each snap the relaxation crossed ("limit point") and each
    unstable balance it left ("instability"), at the field of its load fraction."""
    return [{"field_mT": signed_field_mT(sol.field_at(s["fraction"])), "kind": s["kind"],
             "energy_released_mJ": s["energy_released_J"] * 1e3,
             "largest_jump_mm": s["largest_jump_m"] * 1e3, "pseudo_steps": s["pseudo_steps"]}
            for s in sol.path.snaps]


def overlaps(model: ReferenceModel, U: np.ndarray, good: bool, warnings: list[str],
             cell_message: str) -> tuple[float | None, float | None]:
    """The cell and film overlaps of a converged state (m; None where not ``good``), each
    past OVERLAP_WARN_M appended to ``warnings`` (``cell_message`` takes the depth in mm)."""
    if not good:
        return None, None
    cell, film = model.cell_overlap_m(U), model.film_overlap_m(U)
    if cell > OVERLAP_WARN_M:
        warnings.append(cell_message.format(f"{cell * 1e3:.3g}"))
    if film > OVERLAP_WARN_M:
        warnings.append(f"the films of a folded joint pass {film * 1e3:.3g} mm through each other "
                        "(film self-contact is not modelled)")
    return cell, film


def reference_point(
    model: ReferenceModel, sol: Solution, scene_name: str, t0: float | None = None
) -> dict[str, Any]:
    """The ``magbots reference --json`` object: the keys of ``magbots static --json`` plus
    ``mesh``; a result that did not converge carries nulls, never numbers."""
    from magbots.measure import amplitude_m, shape_name

    ok = sol.path.converged
    U = sol.U
    finite = bool(np.all(np.isfinite(U)))
    warnings = list(sol.path.warnings)
    if not finite:
        warnings.append("non-finite displacement")
    good = ok and finite
    overlap, film_overlap = overlaps(model, U, good, warnings, "the cells of a joint overlap by {} mm "
                                     "(their faces meet beyond the contact zone)")
    shape = model.centerline(U) if finite else np.zeros((0, 2))
    e = model.energies_J(sol) if good else None
    modes = model.joint_modes(U) if good else []
    reaction = None
    if good and len(model.fixed) and not model.clamped:
        _, g, _ = model.energy_fn(sol.field_T)[0](U, False)
        reaction = float(np.abs(g[model.fixed]).max())
    return {
        "scene": scene_name,
        "field_mT": signed_field_mT(sol.field_T),
        "amplitude_mm": amplitude_m(shape) * 1e3 if good else None,
        "shape_mm": (shape * 1e3).round(6).tolist() if good else [],
        "strain_energy_mJ": (
            {"film": e["film"] * 1e3, "cells": e["cells"] * 1e3, "total": e["total"] * 1e3}
            if good
            else {"film": None, "cells": None, "total": None}
        ),
        "magnetic_energy_mJ": e["magnetic"] * 1e3 if good else None,
        "mode": shape_name(modes) if good else None,
        "joint_modes": modes,
        "joint_turning_deg": [[math.degrees(a), math.degrees(b)] for a, b in model.joint_turning(U)]
        if good
        else [],
        "converged": bool(good),
        "load_steps": sol.path.steps,
        "newton_iterations": sol.path.newton_iterations,
        "force_residual": float(sol.path.residual_N) if math.isfinite(sol.path.residual_N) else None,
        "stable": sol.path.stable,
        "cell_overlap_mm": None if overlap is None else overlap * 1e3,
        "film_overlap_mm": None if film_overlap is None else max(0.0, film_overlap * 1e3),
        "snap_throughs": snap_throughs(sol),
        "fixed_dof_reaction_N": reaction,
        "warnings": warnings,
        "wall_s": float(sol.path.wall_s if t0 is None else time.perf_counter() - t0),
        "mesh": {
            "elements": int(model.mesh.t.shape[1]),
            "nodes": int(model.asm.n_nodes),
            "dofs": int(model.asm.n_dofs),
            "element": "9-node quadratic quadrilateral (scikit-fem ElementQuad2)",
            "plane": model.plane,
        },
    }
