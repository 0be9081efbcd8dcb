"""The 2D mesh of a chain of cells and films (x along the chain, z up; SI units).

Layout (the reading of SPEC.md section 1 the reference uses, documented in docs/fidelity.md):

* cells are rectangles ``L x T_c`` with their bottom face at ``z = 0``; an A joint's cells
  touch (gap 0), an S joint leaves its gap ``g`` between them;
* each joint carries a film patch ``T_f`` thick on its side (top: ``T_c <= z <= T_c + T_f``;
  bottom: ``-T_f <= z <= 0``) from the middle of its left cell to the middle of its right
  cell (patches of consecutive joints on one side meet and form one film); a scene without
  joints can ask for an explicit patch (the bilayer cantilever);
* the film is bonded to the cells (shared nodes); the two cells of a joint are separate
  bodies: they share no node except where both meet the film (an A joint's corner under its
  film), and their facing end faces are listed for the penalty contact;
* quadratic 9-node quadrilaterals (scikit-fem ``ElementQuad2`` on ``MeshQuad1``), ``n_thick``
  through a cell, ``n_film`` through the film; along x the element length grows from
  ``h_joint`` at each joint face by ``growth`` per unit distance up to ``h_max``.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

FILM_BODY = -1


@dataclass(frozen=True)
class MeshParams:
    """Element sizes (m). ``refined(r)`` divides every size by ``r`` (mesh convergence)."""

    n_thick: int = 2
    n_film: int = 1
    h_joint_m: float = 0.15e-3
    h_max_m: float = 1.0e-3
    growth: float = 0.3

    def refined(self, r: float) -> MeshParams:
        return MeshParams(
            n_thick=max(1, round(self.n_thick * r)),
            n_film=max(1, round(self.n_film * r)),
            h_joint_m=self.h_joint_m / r,
            h_max_m=self.h_max_m / r,
            growth=self.growth,
        )


@dataclass(frozen=True)
class CellBlock:
    x0_m: float
    length_m: float
    thickness_m: float
    shear_Pa: float
    density_kg_per_m3: float
    #: referential magnetization (A/m), (x, z)
    magnetization_A_per_m: tuple[float, float]


@dataclass(frozen=True)
class FilmPatch:
    x0_m: float
    x1_m: float
    side: int  # +1 top, -1 bottom
    thickness_m: float
    shear_Pa: float
    density_kg_per_m3: float


@dataclass(frozen=True)
class Layout:
    cells: tuple[CellBlock, ...]
    films: tuple[FilmPatch, ...]
    #: indices j of cell pairs (j, j + 1) that face each other at a joint
    joints: tuple[int, ...] = ()


@dataclass
class ChainMesh:
    """Vertices ``p`` (2, N), quads ``t`` (4, E), and per element: body (cell index or
    FILM_BODY), shear modulus, density, magnetization (2,)."""

    p: NDArray
    t: NDArray
    body: NDArray
    shear_Pa: NDArray
    density: NDArray
    magnetization: NDArray  # (2, E)
    #: the chain's Layout (build_mesh); None for a block mesh (build_block_mesh)
    layout: Layout | None
    extra: dict = field(default_factory=dict)


def _graded(a: float, b: float, joints: NDArray, params: MeshParams) -> NDArray:
    """Points from a to b whose spacing follows h(x) = min(h_max, h_joint + growth d(x))."""
    xs = np.linspace(a, b, 4001)
    d = np.min(np.abs(xs[:, None] - joints[None, :]), axis=1) if joints.size else np.full_like(xs, np.inf)
    h = np.minimum(params.h_max_m, params.h_joint_m + params.growth * d)
    dens = 1.0 / h
    cum = np.concatenate([[0.0], np.cumsum(0.5 * (dens[1:] + dens[:-1]) * np.diff(xs))])
    n = max(1, int(np.ceil(cum[-1] - 1e-9)))
    return np.interp(np.linspace(0.0, cum[-1], n + 1), cum, xs)


def build_mesh(layout: Layout, params: MeshParams) -> ChainMesh:
    """The conforming quad mesh of ``layout`` (see the module doc for the merging rule)."""
    cells, films = layout.cells, layout.films
    t_c = cells[0].thickness_m
    if any(abs(c.thickness_m - t_c) > 1e-12 for c in cells):
        raise ValueError("the FE reference needs cells of one thickness")
    t_f = {f.side: f.thickness_m for f in films}
    breaks = set()
    for c in cells:
        breaks |= {c.x0_m, c.x0_m + c.length_m, c.x0_m + c.length_m / 2}
    for f in films:
        breaks |= {f.x0_m, f.x1_m}
    breaks = np.array(sorted(round(b, 12) for b in breaks))
    joint_x = []
    for j in layout.joints:
        joint_x += [cells[j].x0_m + cells[j].length_m, cells[j + 1].x0_m]
    joint_x = np.array(joint_x)
    xs = [breaks[0]]
    for a, b in itertools.pairwise(breaks):
        xs.extend(_graded(a, b, joint_x, params)[1:])
    xs = np.array(xs)
    # z levels: bottom film, cell, top film
    zb = np.linspace(-t_f.get(-1, 0.0), 0.0, params.n_film + 1)[:-1] if -1 in t_f else np.array([])
    zc = np.linspace(0.0, t_c, params.n_thick + 1)
    zt = np.linspace(t_c, t_c + t_f[1], params.n_film + 1)[1:] if 1 in t_f else np.array([])
    zs = np.concatenate([zb, zc, zt])
    iz_cell0 = len(zb)

    nodes: dict[tuple, int] = {}
    pts: list[tuple[float, float]] = []
    by_point: dict[tuple[int, int], dict[int, int]] = {}

    def node(body: int, ix: int, iz: int) -> int:
        key = (body, ix, iz)
        if key not in nodes:
            nodes[key] = len(pts)
            pts.append((xs[ix], zs[iz]))
            by_point.setdefault((ix, iz), {})[body] = nodes[key]
        return nodes[key]

    elems, body, shear, dens, mag = [], [], [], [], []

    def add(bid: int, ix: int, iz: int, g: float, rho: float, m: tuple[float, float]) -> None:
        elems.append(
            (node(bid, ix, iz), node(bid, ix + 1, iz), node(bid, ix + 1, iz + 1), node(bid, ix, iz + 1))
        )
        body.append(bid)
        shear.append(g)
        dens.append(rho)
        mag.append(m)

    for ix in range(len(xs) - 1):
        xm = 0.5 * (xs[ix] + xs[ix + 1])
        for ci, c in enumerate(cells):
            if c.x0_m < xm < c.x0_m + c.length_m:
                for k in range(params.n_thick):
                    add(ci, ix, iz_cell0 + k, c.shear_Pa, c.density_kg_per_m3, c.magnetization_A_per_m)
        for f in films:
            if f.x0_m < xm < f.x1_m:
                first = 0 if f.side < 0 else iz_cell0 + params.n_thick
                for k in range(params.n_film):
                    add(FILM_BODY, ix, first + k, f.shear_Pa, f.density_kg_per_m3, (0.0, 0.0))
    return _bonded(pts, by_point, elems, body, shear, dens, mag, layout)


def _bonded(pts: list, by_point: dict, elems: list, body: list, shear: list, dens: list, mag: list,
            layout: Layout | None) -> ChainMesh:
    """The mesh with the bonding rule applied: wherever the film has a node, every body's
    node at that point (``by_point``: point -> {body: node}) is the film's; unused nodes
    dropped and the rest renumbered."""
    remap = np.arange(len(pts))
    for owners in by_point.values():
        if FILM_BODY in owners:
            for nid in owners.values():
                remap[nid] = owners[FILM_BODY]
    used = np.unique(remap)
    renum = -np.ones(len(pts), dtype=int)
    renum[used] = np.arange(len(used))
    return ChainMesh(p=np.array(pts)[used].T, t=renum[remap[np.array(elems)]].T, body=np.array(body),
                     shear_Pa=np.array(shear), density=np.array(dens), magnetization=np.array(mag).T,
                     layout=layout)


@dataclass(frozen=True)
class Block:
    """One structured patch of a :func:`build_block_mesh`: the bilinear image of the unit
    square through ``corners`` (4, 2), counter-clockwise from (s, t) = (0, 0), (1, 0),
    (1, 1), (0, 1), its vertices at the given ``s`` and ``t`` fractions (each from 0 to 1).
    ``body``: a cell index or FILM_BODY."""

    corners: NDArray
    s: NDArray
    t: NDArray
    body: int
    shear_Pa: float
    density_kg_per_m3: float
    magnetization_A_per_m: tuple[float, float] = (0.0, 0.0)

    def points(self) -> NDArray:
        """Vertices (len(s), len(t), 2)."""
        p00, p10, p11, p01 = (np.asarray(c, dtype=float) for c in self.corners)
        s, t = np.asarray(self.s)[:, None, None], np.asarray(self.t)[None, :, None]
        return (1 - t) * ((1 - s) * p00 + s * p10) + t * ((1 - s) * p01 + s * p11)


#: Vertices closer than this (m) are one point of a block mesh.
MERGE_TOLERANCE_M = 1e-9


def build_block_mesh(blocks: tuple[Block, ...]) -> ChainMesh:
    """The conforming quad mesh of ``blocks`` (any 2D layout of structured patches: a ring's
    cells and films). Bonding follows :func:`build_mesh`'s rule: wherever a film vertex
    lies, every block's vertex at that point is the film's; two cells' coincident vertices
    stay separate nodes (the cells of a joint are separate bodies, held apart by contact).
    Blocks that meet must have coincident vertices along their common edge."""
    keys: dict[tuple[int, int, int], int] = {}
    pts: list[NDArray] = []
    owners: dict[tuple[int, int], dict[int, int]] = {}

    def node(body: int, xy: NDArray) -> int:
        point = (round(float(xy[0]) / MERGE_TOLERANCE_M), round(float(xy[1]) / MERGE_TOLERANCE_M))
        key = (body, *point)
        if key not in keys:
            keys[key] = len(pts)
            pts.append(xy)
            owners.setdefault(point, {})[body] = keys[key]
        return keys[key]

    elems, body, shear, dens, mag = [], [], [], [], []
    for b in blocks:
        grid = b.points()
        ids = np.array([[node(b.body, grid[i, j]) for j in range(grid.shape[1])]
                        for i in range(grid.shape[0])])
        for i in range(grid.shape[0] - 1):
            for j in range(grid.shape[1] - 1):
                elems.append((ids[i, j], ids[i + 1, j], ids[i + 1, j + 1], ids[i, j + 1]))
                body.append(b.body)
                shear.append(b.shear_Pa)
                dens.append(b.density_kg_per_m3)
                mag.append(b.magnetization_A_per_m)
    return _bonded(pts, owners, elems, body, shear, dens, mag, None)
