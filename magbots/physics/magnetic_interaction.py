"""Effect "magnetic-interaction": forces and torques between magnetized cells (SPEC.md
section 3: "magnetic attraction between cells, the close-packed 2D states").

Model (the cheap in-step one; its error against magpylib-force is measured in
tests/test_magnetic_interaction.py and docs/metamaterials.md):
- each magnetic cell is one uniformly magnetized cuboid L x W x T_c (the material's M along
  its own magnetization), placed on the chord of its segments (centre: the middle of its two
  ends; x: from its proximal to its distal end; z: the middle segment's face normal made
  orthogonal). A cell bent by a few degrees is still close to that box;
- the field of every source cuboid is magpylib's closed form (``magpylib.core.
  magnet_cuboid_Bfield``, the surface-charge expressions; not hand-written here);
- the force on a target cell is that on its magnetic surface charges sigma = M . n, on the
  faces its magnetization crosses: dF = sigma B_src dA, integrated by Gauss-Legendre
  points on each face (3 x 3 on an end face, 5 x 3 on a long face); the torque about the
  target's centre is sum (p - c) x dF (in the charge picture this is the whole torque). Where
  a target point lies inside the source (cells pressed into each other by the contact
  model's softness) the source's own polarization is removed, i.e. mu0 H is used there;
- the interaction energy is -integral M_t . B_src dV over the target (3 x 2 x 3 Gauss
  points), halved over ordered pairs; it is reported, not used by the dynamics.
Pairs of cells whose centres are more than ``cutoff_m`` apart are skipped (the attraction
there is below about 1e-3 N for these cells: MUJOCO4.md). So are two cells joined by a joint
(neighbours in a ring): their magnetostatics acts in the 1D chains too, where the joint
model (assets/joints.toml) was derived and checked against the paper without it, so it is
part of that joint's stiffness; counting it again would fold every joint at zero field
(end to end, opposite magnetizations repel with 0.1 N, about 1.2e-4 N m about the film).

It needs magpylib (the ``mag`` extra); a scene naming this effect without it gets one clear
error. The forces go into ``data.xfrc_applied`` of each cell's middle segment (:meth:`apply`)
or into a generalized force vector (:meth:`generalized_force`), from the current pose: the
static solver refreshes them (magbots.statics_planar).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import mujoco
import numpy as np

from magbots.errors import MagbotsError

MU0 = 4e-7 * np.pi
#: centre-to-centre distance beyond which a pair is skipped, in cell lengths
CUTOFF_CELL_LENGTHS = 3.0
#: Gauss points on a charged face (2 across the width instead of 3 cost 4 % at 1 mm gap)
END_FACE_POINTS = (3, 3)  # (across the thickness, across the width)
LONG_FACE_POINTS = (5, 3)  # (along the length, across the width)
VOLUME_POINTS = (3, 2, 3)  # (length, thickness, width) for the energy


def _core():
    try:
        import magpylib.core as core
    except ImportError:  # pragma: no cover - depends on the environment
        raise MagbotsError(
            'the "magnetic-interaction" effect needs magpylib: pip install "magbots[mag]"'
        ) from None
    return core


def _gauss(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Nodes in [-1/2, 1/2] and weights summing to 1."""
    x, w = np.polynomial.legendre.leggauss(n)
    return x / 2.0, w / 2.0


def _face_points(u_axis: int, v_axis: int, nu: int, nv: int) -> tuple[np.ndarray, np.ndarray]:
    """Unit-box face grid: (k, 3) offsets (fractions of the dimensions) and weights."""
    xu, wu = _gauss(nu)
    xv, wv = _gauss(nv)
    pts = np.zeros((nu * nv, 3))
    pts[:, u_axis] = np.repeat(xu, nv)
    pts[:, v_axis] = np.tile(xv, nu)
    return pts, np.outer(wu, wv).ravel()


@dataclass(frozen=True)
class CellCuboid:
    """One magnetic cell as a cuboid: its segments' body ids (in order along the cell) and
    the last segment's length, its dimensions (L, W, T, m) and magnetization (A/m) in the
    cell frame (x along, y across the width, z the face normal)."""

    bodies: tuple[int, ...]
    last_length_m: float
    dimensions_m: np.ndarray
    magnetization_A_per_m: np.ndarray


@dataclass
class MagneticInteraction:
    cells: list[CellCuboid]
    cutoff_m: float
    #: index pairs (into ``cells``) that do not interact (cells joined by a joint)
    skip: frozenset[tuple[int, int]] = frozenset()
    #: per target cell: charge points (k, 3) in units of its dimensions, and sigma dA / (M A)
    _charges: list[tuple[np.ndarray, np.ndarray]] = field(default_factory=list)

    @classmethod
    def of(cls, model: mujoco.MjModel, segments, ring_cells: int = 0) -> MagneticInteraction:
        """From the built segments; ``ring_cells`` > 0: cells are numbered ring by ring,
        that many per ring, and a ring's neighbours (joined by a joint) do not interact."""
        _core()
        by_cell: dict[int, list] = {}
        for seg in segments:
            by_cell.setdefault(seg.cell, []).append(seg)
        cells, index = [], []
        for ci, segs in sorted(by_cell.items()):
            moment = sum(float(np.linalg.norm(s.moment_body_Am2)) for s in segs)
            if moment == 0.0:
                continue
            length = sum(s.length_m for s in segs)
            geom = model.geom(int(np.flatnonzero(model.geom_bodyid == segs[0].body_id)[0]))
            width, thickness = 2.0 * float(geom.size[1]), 2.0 * float(geom.size[2])
            direction = segs[0].moment_body_Am2 / np.linalg.norm(segs[0].moment_body_Am2)
            magnitude = moment / (length * width * thickness)
            cells.append(
                CellCuboid(
                    tuple(s.body_id for s in segs),
                    segs[-1].length_m,
                    np.array([length, width, thickness]),
                    magnitude * direction,
                )
            )
            index.append(ci)
        skip = set()
        if ring_cells:
            for a, ca in enumerate(index):
                for b, cb in enumerate(index):
                    same_ring = ca // ring_cells == cb // ring_cells
                    if same_ring and (ca - cb) % ring_cells in (1, ring_cells - 1):
                        skip.add((a, b))
        return cls.from_cuboids(cells, frozenset(skip))

    @classmethod
    def from_cuboids(
        cls, cells: list[CellCuboid], skip: frozenset[tuple[int, int]] = frozenset()
    ) -> MagneticInteraction:
        longest = max((float(c.dimensions_m[0]) for c in cells), default=0.0)
        out = cls(cells, CUTOFF_CELL_LENGTHS * longest, skip)
        out._charges = [out._charge_points(c) for c in cells]
        return out

    @staticmethod
    def _charge_points(cell: CellCuboid) -> tuple[np.ndarray, np.ndarray]:
        """Charge points (fractions of the dimensions) and the charge per point (A m):
        sigma = M . n times the Gauss weight times the face area."""
        dims, mag = cell.dimensions_m, cell.magnetization_A_per_m
        pts, charges = [], []
        for axis, (u, v), counts in ((0, (2, 1), END_FACE_POINTS), (2, (0, 1), LONG_FACE_POINTS)):
            if abs(mag[axis]) < 1e-12 * np.linalg.norm(mag):
                continue
            grid, weights = _face_points(u, v, *counts)
            area = dims[u] * dims[v]
            for sign in (1.0, -1.0):
                p = grid.copy()
                p[:, axis] = sign * 0.5
                pts.append(p)
                charges.append(sign * mag[axis] * area * weights)
        return np.vstack(pts), np.concatenate(charges)

    # poses ----------------------------------------------------------------------------
    def poses(self, data: mujoco.MjData) -> tuple[np.ndarray, np.ndarray]:
        """Cell centres (n, 3) and frames (n, 3, 3), columns = cell x, y, z in world."""
        centres = np.empty((len(self.cells), 3))
        frames = np.empty((len(self.cells), 3, 3))
        for i, c in enumerate(self.cells):
            start = data.xpos[c.bodies[0]]
            last = data.xmat[c.bodies[-1]].reshape(3, 3)
            end = data.xpos[c.bodies[-1]] + last[:, 0] * c.last_length_m
            ex = end - start
            ex /= np.linalg.norm(ex)
            ez = data.xmat[c.bodies[len(c.bodies) // 2]].reshape(3, 3)[:, 2]
            ez = ez - (ez @ ex) * ex
            ez /= np.linalg.norm(ez)
            centres[i] = 0.5 * (start + end)
            frames[i] = np.column_stack([ex, np.cross(ez, ex), ez])
        return centres, frames

    def _pairs(self, centres: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(source, target) index arrays of the interacting pairs at these centres."""
        n = len(self.cells)
        s_idx, t_idx = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
        s_idx, t_idx = s_idx.ravel(), t_idx.ravel()
        keep = s_idx != t_idx
        keep &= np.linalg.norm(centres[s_idx] - centres[t_idx], axis=1) <= self.cutoff_m
        if self.skip:
            keep &= np.array([(a, b) not in self.skip for a, b in zip(s_idx, t_idx, strict=True)])
        return s_idx[keep], t_idx[keep]

    def wrenches(self, centres: np.ndarray, frames: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Force (n, 3) on each cell and torque (n, 3) about its centre (world, N and N m)."""
        n = len(self.cells)
        forces, torques = np.zeros((n, 3)), np.zeros((n, 3))
        sources, targets = self._pairs(centres)
        if not len(sources):
            return forces, torques
        if not hasattr(self, "_flat"):
            counts = np.array([len(q) for _, q in self._charges])
            self._flat = (
                np.vstack([u * c.dimensions_m for (u, _), c in zip(self._charges, self.cells, strict=True)]),
                np.concatenate([q for _, q in self._charges]),
                np.repeat(np.arange(n), counts),
                np.concatenate([[0], np.cumsum(counts)]),
                np.array([c.dimensions_m for c in self.cells]),
                np.array([MU0 * c.magnetization_A_per_m for c in self.cells]),
            )
        offsets, charges, owner, starts, dims, pols = self._flat
        # every target's charge points in world coordinates
        world = centres[owner] + np.einsum("kij,kj->ki", frames[owner], offsets)
        arm = world - centres[owner]
        # one row per (pair, charge point of the pair's target)
        lengths = starts[targets + 1] - starts[targets]
        rows = np.concatenate([np.arange(starts[t], starts[t + 1]) for t in targets])
        src = np.repeat(sources, lengths)
        local = np.einsum("kji,kj->ki", frames[src], world[rows] - centres[src])
        b_local = _core().magnet_cuboid_Bfield(local, dims[src], pols[src])
        inside = np.all(np.abs(local) < dims[src] / 2.0, axis=1)
        b_local[inside] -= pols[src][inside]  # mu0 H inside the source
        df = charges[rows, None] * np.einsum("kij,kj->ki", frames[src], b_local)
        who = owner[rows]
        np.add.at(forces, who, df)
        np.add.at(torques, who, np.cross(arm[rows], df))
        return forces, torques

    def energy_J(self, data: mujoco.MjData) -> float:
        """Interaction energy -1/2 sum_t integral M_t . B_s dV (J)."""
        centres, frames = self.poses(data)
        n = len(self.cells)
        if n < 2:
            return 0.0
        grid, weights = _volume_grid()
        total = 0.0
        core = _core()
        for t in range(n):
            dims = self.cells[t].dimensions_m
            world = centres[t] + (grid * dims) @ frames[t].T
            m_world = frames[t] @ self.cells[t].magnetization_A_per_m
            for s in range(n):
                if s == t or (s, t) in self.skip or np.linalg.norm(centres[s] - centres[t]) > self.cutoff_m:
                    continue
                local = (world - centres[s]) @ frames[s]
                k = len(local)
                b = core.magnet_cuboid_Bfield(
                    local,
                    np.broadcast_to(self.cells[s].dimensions_m, (k, 3)),
                    np.broadcast_to(MU0 * self.cells[s].magnetization_A_per_m, (k, 3)),
                )
                b_world = b @ frames[s].T
                total -= float(np.prod(dims) * np.sum(weights * (b_world @ m_world)))
        return 0.5 * total

    # application -------------------------------------------------------------------------
    def _targets(self, model: mujoco.MjModel, data: mujoco.MjData):
        centres, frames = self.poses(data)
        forces, torques = self.wrenches(centres, frames)
        for i, c in enumerate(self.cells):
            yield c.bodies[len(c.bodies) // 2], forces[i], torques[i], centres[i]

    def apply(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        """Write the wrenches at the current pose into ``data.xfrc_applied`` (at each cell's
        middle segment's centre of mass)."""
        data.xfrc_applied[:] = 0.0
        for body, f, tau, point in self._targets(model, data):
            data.xfrc_applied[body, :3] += f
            data.xfrc_applied[body, 3:] += tau + np.cross(point - data.xipos[body], f)

    def generalized_force(self, model: mujoco.MjModel, data: mujoco.MjData) -> np.ndarray:
        """J^T of the wrenches at the current pose (nv,); needs positions computed."""
        out = np.zeros(model.nv)
        for body, f, tau, point in self._targets(model, data):
            mujoco.mj_applyFT(model, data, f, tau, point, body, out)
        return out


# the interaction as an energy of the cells' planar poses (the 2D energy Newton) ----------
#: finite-difference steps in pose space for the gradient and the Hessian, in cell lengths
#: (translations) and radians (turns): central differences of a smooth closed form, with
#: truncation ~ step^2 (1e-10 and 1e-8 relative) well above the rounding of the ~1e-4 J sums
POSE_GRADIENT_STEP = 1e-5
POSE_HESSIAN_STEP = 1e-4


def _volume_grid() -> tuple[np.ndarray, np.ndarray]:
    """energy_J's volume Gauss points (fractions of the dimensions) and weights."""
    xs, wx = _gauss(VOLUME_POINTS[0])
    zs, wz = _gauss(VOLUME_POINTS[1])
    ys, wy = _gauss(VOLUME_POINTS[2])
    grid = np.array([[x, y, z] for x in xs for z in zs for y in ys])
    weights = np.array([a * c * b for a in wx for c in wz for b in wy])
    return grid, weights


@dataclass
class PlanarInteractionEnergy:
    """energy_J as a function of the cells' in-plane poses P = (c_u, c_v, theta) per cell
    (the chord's middle and direction in the plane spanned by ``e1``, ``e2``; the face normal
    is +-perp(chord), its sign per cell fixed at the reference pose; the out-of-plane
    coordinate of each centre fixed too), with its exact pose gradient and Hessian up to the
    central differences' truncation (POSE_GRADIENT_STEP, POSE_HESSIAN_STEP): every pair's
    energy -integral M_t . B_s dV (the same volume quadrature) at the perturbed poses of its
    two cells, all pairs and perturbations in one magpylib call."""

    interaction: MagneticInteraction
    e1: np.ndarray
    e2: np.ndarray
    normal_sign: np.ndarray  # (n,) ez = sign perp(ex)
    height: np.ndarray  # (n,) the centres' out-of-plane coordinate (m)

    @classmethod
    def at(cls, interaction: MagneticInteraction, centres: np.ndarray, frames: np.ndarray,
           e1: np.ndarray, e2: np.ndarray) -> PlanarInteractionEnergy:
        """From the cells' poses (MagneticInteraction.poses) in a planar state."""
        normal = np.cross(e1, e2)
        ex, ez = frames[:, :, 0], frames[:, :, 2]
        perp = np.cross(normal[None, :], ex)  # perp(ex) in the plane
        sign = np.where(np.einsum("ij,ij->i", ez, perp) >= 0.0, 1.0, -1.0)
        return cls(interaction, np.asarray(e1, float), np.asarray(e2, float), sign,
                   centres @ normal)

    # world poses of planar ones ---------------------------------------------------------------
    def _world(self, cells: np.ndarray, pose: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Centres (k, 3) and frames (k, 3, 3) of ``cells`` (k,) at planar poses (k, 3)."""
        e1, e2 = self.e1, self.e2
        normal = np.cross(e1, e2)
        c, s = np.cos(pose[:, 2]), np.sin(pose[:, 2])
        ex = c[:, None] * e1 + s[:, None] * e2
        ez = self.normal_sign[cells, None] * (-s[:, None] * e1 + c[:, None] * e2)
        ey = np.cross(ez, ex)
        centres = pose[:, :1] * e1 + pose[:, 1:2] * e2 + self.height[cells, None] * normal
        return centres, np.stack([ex, ey, ez], axis=2)

    def _pair_energies(self, src: np.ndarray, tgt: np.ndarray, ps: np.ndarray,
                       pt: np.ndarray) -> np.ndarray:
        """-integral M_t . B_s dV (J) of each (source, target) at planar poses (k, 3) each."""
        grid, weights = self._grid
        g = len(grid)
        cs, rs = self._world(src, ps)
        ct, rt = self._world(tgt, pt)
        dims_t = self._dims[tgt]
        world = ct[:, None, :] + np.einsum("kij,kgj->kgi", rt, grid[None] * dims_t[:, None, :])
        local = np.einsum("kji,kgj->kgi", rs, world - cs[:, None, :]).reshape(-1, 3)
        b = _core().magnet_cuboid_Bfield(
            local, np.repeat(self._dims[src], g, axis=0), np.repeat(MU0 * self._mags[src], g, axis=0))
        b_src = b.reshape(-1, g, 3)  # in the source's frame
        m_src = np.einsum("kji,kjl,kl->ki", rs, rt, self._mags[tgt])  # M_t in the source frame
        return -np.prod(dims_t, axis=1) * np.einsum("g,kgi,ki->k", weights, b_src, m_src)

    def pairs(self, pose: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The interacting (source, target) pairs at planar poses (n, 3)."""
        centres = np.zeros((len(pose), 3))
        centres[:, :2] = pose[:, :2]
        return self.interaction._pairs(centres)

    def energy(self, pose: np.ndarray) -> float:
        """energy_J at planar poses (n, 3)."""
        s, t = self.pairs(pose)
        if not len(s):
            return 0.0
        return 0.5 * float(np.sum(self._pair_energies(s, t, pose[s], pose[t])))

    def derivatives(self, pose: np.ndarray, hessian: bool = True
                    ) -> tuple[float, np.ndarray, np.ndarray | None]:
        """(E, dE/dP (n, 3), d2E/dP2 (3n, 3n) or None): central differences of each pair's
        energy in its two cells' six pose coordinates."""
        n = len(pose)
        s, t = self.pairs(pose)
        grad = np.zeros((n, 3))
        hess = np.zeros((3 * n, 3 * n)) if hessian else None
        if not len(s):
            return 0.0, grad, hess
        length = float(np.max(self._dims[:, 0]))
        unit = np.array([length, length, 1.0] * 2)
        hg, hh = POSE_GRADIENT_STEP * unit, POSE_HESSIAN_STEP * unit
        # perturbations of the six coordinates (source u, v, theta, target u, v, theta)
        eye = np.eye(6)
        offsets = [np.zeros(6)]
        offsets += [sign * hg[i] * eye[i] for i in range(6) for sign in (1.0, -1.0)]
        if hessian:
            offsets += [sign * hh[i] * eye[i] for i in range(6) for sign in (1.0, -1.0)]
            offsets += [a * hh[i] * eye[i] + b * hh[j] * eye[j]
                        for i in range(6) for j in range(i + 1, 6)
                        for a, b in ((1, 1), (1, -1), (-1, 1), (-1, -1))]
        offsets = np.array(offsets)  # (o, 6)
        k, o = len(s), len(offsets)
        ps = np.repeat(pose[s], o, axis=0) + np.tile(offsets[:, :3], (k, 1))
        pt = np.repeat(pose[t], o, axis=0) + np.tile(offsets[:, 3:], (k, 1))
        e = 0.5 * self._pair_energies(np.repeat(s, o), np.repeat(t, o), ps, pt).reshape(k, o)
        e0 = e[:, 0]
        g6 = (e[:, 1:13:2] - e[:, 2:13:2]) / (2.0 * hg)  # (k, 6)
        np.add.at(grad, s, g6[:, :3])
        np.add.at(grad, t, g6[:, 3:])
        if hessian:
            h6 = np.zeros((k, 6, 6))
            diag = e[:, 13:25]
            h6[:, range(6), range(6)] = (diag[:, 0::2] + diag[:, 1::2] - 2.0 * e0[:, None]) / hh**2
            col = 25
            for i in range(6):
                for j in range(i + 1, 6):
                    pp, pm, mp, mm = (e[:, col + c] for c in range(4))
                    h6[:, i, j] = h6[:, j, i] = (pp - pm - mp + mm) / (4.0 * hh[i] * hh[j])
                    col += 4
            index = np.concatenate([3 * s[:, None] + np.arange(3), 3 * t[:, None] + np.arange(3)], axis=1)
            np.add.at(hess, (index[:, :, None], index[:, None, :]), h6)
        return float(np.sum(e0)), grad, hess

    @cached_property
    def _grid(self) -> tuple[np.ndarray, np.ndarray]:
        return _volume_grid()

    @cached_property
    def _dims(self) -> np.ndarray:
        """The cells' dimensions (n, 3), m."""
        return np.array([c.dimensions_m for c in self.interaction.cells])

    @cached_property
    def _mags(self) -> np.ndarray:
        """The cells' magnetizations (n, 3) in their own frames, A/m."""
        return np.array([c.magnetization_A_per_m for c in self.interaction.cells])
