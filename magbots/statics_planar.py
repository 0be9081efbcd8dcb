"""Static equilibria of 2D structures (closed rings, lattices), and snap-through detection.

The default (``method`` "auto" or "newton") is the exact-Hessian, contact-aware energy
solve, _EnergyNewton: magbots.statics_problem.ChainProblem in the x-y plane with the
model's connect equalities as PointCoincidence constraints, cell contact as CellContact
inequalities and the magnetic interaction as a load refreshed to a fixed point (or, with
INTERACTION_MODEL "energy", an energy term: _InteractionEnergy), solved by
magbots.statics_contact (docs/metamaterials.md, "Statics of closed loops"). "relaxation"
is MuJoCo's dynamic relaxation, the reference. Where the energy solve fails, "auto" falls
back to the previous path (_fallback_solve), described here:

Fallback method, per field:
1. Newton on the hinge angles with the loop closures as exact constraints (a KKT system;
   the root's two slides are fixed, its turn is free): the static force f(q) is MuJoCo's
   own (field couples, joint and tendon springs, the stops) plus the magnetic interaction's
   generalized force where the scene names it; the Lagrangian's stiffness is a
   finite-difference Jacobian. Accepted only at a stable point (the stiffness reduced to
   the closure's null space is positive semi-definite; a rigid turn at zero field is
   neutral). With the "cell-contact" effect, the contacts MuJoCo's collision pass finds
   push the two cells apart with a stiff linear penalty, ``CONTACT_PENALTY_N_PER_M`` per
   contact point times the overlap, along the contact normal (overlaps of a few um at the
   forces here; MuJoCo's own soft contact, which the relaxation uses, is of the same
   order). A jump of the field that Newton cannot follow in one go is split into up to
   ``CONTINUATION_STEPS`` smaller ones.
2. Otherwise dynamic relaxation in MuJoCo (magbots.statics.StaticSolver: contact, stops
   and closure exactly the model's), started from the previous equilibrium with a small
   fixed imperfection when Newton had found an unstable balance (a perfectly symmetric
   ring could otherwise sit on it). The magnetic interaction's wrenches are refreshed
   from the pose every ``INTERACTION_REFRESH_STEPS`` steps until they stop changing. A
   relaxed state is then polished by Newton (which checks its stability).
A sweep warm-starts each field from the previous equilibrium. A point is flagged
``snapped`` when the previous equilibrium's branch ended there (Newton from it converged to
an unstable balance, or could not follow it and the state that was found instead made or
broke cell contacts) and the shape jumped by more than ``SNAP_JUMP_RAD`` in some hinge;
``energy_released_mJ`` is the total energy (strain + magnetic + interaction) of the
previous shape at the new field minus that of the new equilibrium.
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass

import mujoco
import numpy as np

from magbots import measure, measure_2d, statics_contact
from magbots.diagnostics import collect_warnings, reset_warnings, state_is_finite
from magbots.errors import InputError
from magbots.physics import cell_contact
from magbots.physics.model import BuiltModel
from magbots.statics import CONTACT_PENALTY_FACTOR, METHODS, StaticResult, StaticSolver
from magbots.statics_problem import (
    BoxOutlines,
    CellContact,
    ChainProblem,
    LinearEquality,
    NotPlanar,
    PointCoordinates,
)

NEWTON_MAX_ITERATIONS = 40
NEWTON_FD_STEP_RAD = 1e-7
NEWTON_MAX_STEP_RAD = 0.2
#: contact penalty per contact point (N/m): 0.05 N through one point overlaps 5 um
CONTACT_PENALTY_N_PER_M = 1e4
CONTINUATION_STEPS = (4, 16)
#: a relaxed or finite-difference state whose cells MuJoCo's contact finds deeper than this
#: inside each other (m) is not an equilibrium of the model and is reported not converged:
#: 5 % of a 2 mm cell. The cell contact's stiffness (physics/cell_contact.py) rests 0.002 -
#: 0.021 mm deep in ring-outside's X; MuJoCo's default one let relaxed cells sit 0.4-2.4 mm
#: inside each other and called ring-inside's points converged (docs/metamaterials.md)
CELL_OVERLAP_MAX_M = 1e-4
#: where a sub-step of the energy solve's path fails, take it again in finer steps from
#: the last converged sub-step (True) or from the start of the jump (False: the path
#: before, which for the packed lattice with the FE joints at -40 mT from rest redid -10
#: and -20 mT in 2.5 mT steps after its -30 mT sub-step failed)
CONTINUATION_FROM_LAST = True
#: method "auto" falls back to the finite-difference Newton and relaxation path only for
#: structures under this many coordinates (the rings, 2 x 2 lattices): its Hessian costs one
#: force evaluation per coordinate per iteration (about 1 s an iteration on a 4 x 4
#: lattice's 1056, with up to 21 continuation attempts of 40 iterations) and a 4 x 4
#: lattice's relaxation tens of thousands of steps; a failed packed 0 mT compression spent
#: over 15 minutes there. A larger structure's failed energy Newton is reported as such,
#: its state left where the solve started (``--method relaxation`` runs the relaxation).
FALLBACK_MAX_COORDINATES = 300
LINE_SEARCH_HALVINGS = 8
#: closure gap (m) weighing like one load scale of residual force in the line search
GAP_SCALE_M = 1e-6
#: relative negative eigenvalue of the reduced stiffness still taken as neutral (rigid turn)
NEUTRAL_EIGENVALUE = 1e-7
#: the imperfection (rad per hinge, a fixed pseudo-random pattern) seeded before relaxing
#: away from an unstable balance
IMPERFECTION_RAD = 2e-3
INTERACTION_REFRESH_STEPS = 200
INTERACTION_MAX_ROUNDS = 200
#: relative change of the interaction wrenches between refreshes taken as settled
INTERACTION_SETTLED = 1e-3
SNAP_JUMP_RAD = 0.25
#: strain energy (J) below which a state counts as the unloaded rest state (the interaction
#: prestresses ring-inside at zero field by 7e-8 J; the rings store 0.07 mJ at 5 mT)
AT_REST_J = 1e-6
#: the energy solve (_EnergyNewton): largest closure gap, penetration and gap of a contact
#: carrying force (m); cell-contact candidates are the corners within CONTACT_REACH_FACTOR
#: cell thicknesses of a face; candidate sets tried per solve
GAP_TOLERANCE_M = 1e-9
CONTACT_REACH_FACTOR = 0.5
CONTACT_ROUNDS = 4
#: with the magnetic interaction, the new choices of candidates within one solve
#: (_EnergyNewton._watch)
RECHOOSE_ROUNDS = 200
#: with the magnetic interaction, the contact penalty's soft start (statics_contact's
#: PENALTY_START is 1e4): the attraction does not soften with the penalty, and at 1e4 it
#: pressed ring-mixed's cells 0.26 mm (of 2 mm) into each other, where the interaction's
#: volume points enter the other cell and the line search stalls (measured: 1e4 fails at
#: 1.78 mT, 1e3 converges; 1 fails before the fold)
INTERACTION_PENALTY_START = 1e3
#: with cell contact, the largest field step (T) the energy solve takes in one go
#: (docs/metamaterials.md, "Cell contact in the lattices"). 10 mT. It was 5 mT while the
#: contact passes were undamped (their cycling made a 10 mT step take 120-230 Newton
#: iterations); with the damped passes (statics_contact._model_passes) 10 mT is faster:
#: the packed lattice's 9-point sweep 53.3 -> 35.7 CPU s, cold +10 / +40 mT in 1 / 4
#: sub-steps instead of 2 / 8, the same states (area to 1e-7) but +10 mT, which lands
#: on the other of its two states 2.2e-5 apart (the augmented Lagrangian's kink, kkt10).
#: 20 mT is not: from rest to -20 mT in one step the packed lattice lands on another
#: branch (area 0.836 against the sweep's 0.807)
CONTACT_FIELD_STEP_T = 0.01
#: with cell contact, the shortest fraction of a Newton step the blocking contact may cut
#: it to (statics_contact.Settings.blocking_cut_min). A lattice has hundreds of candidate
#: corners near their kinks: cut to the first, the steps shrank to 1e-5 - 1e-10 of
#: Newton's and the packed lattice's first 5 mT sub-step from rest at +5 mT stalled (60
#: inner iterations, 26 s, then the 2.5 mT sub-steps); at 1e-2 it converges (cold +10 /
#: +20 / +40 mT: 55 / 77 / 91 -> 32 / 45 / 57 CPU s, at 0.1 or never cutting the same
#: within 10 %; the 9-point sweep's states to 1e-14, its time unchanged). The cut stays
#: for the chains (0), whose unresisted fall onto the floor it stops at the first contact
BLOCKING_CUT_MIN = 1e-2
#: the augmented Lagrangian's soft start (statics_contact.Settings.penalty_start: the
#: penalty starts this many times below its final value) of a solve after the first in
#: one field's contact rounds (candidates chosen again at the last solution, starting
#: from the contact forces kept at the last converged solve, _keep_contact_forces, where
#: any are known): the cold start's 1e4 (statics_contact.PENALTY_START) let those
#: contacts give way and took 4-8 multiplier updates to win them back (packed, cold +10
#: mT: the 5 -> 10 mT sub-step's last two rounds 29 + 34 -> 13 + 14 Newton iterations;
#: cold +20 mT 45 -> 36 CPU s; the 9-point sweep 70 -> 64 CPU s, its states to 1e-9). Not
#: across fields: there (a warm start at 1e3 on every warm solve) the cold -40 mT solve
#: was 1.2x faster but the sweep's +10 mT point 1.7x slower. (Carrying the last round's
#: own contact forces into the next, instead of the last converged solve's: no faster,
#: +10 mT 23 -> 25 CPU s.)
ROUND_PENALTY_START = 1e2
#: the energy solve's inner Newton solves stop at this multiple of the force tolerance
#: while the contact multipliers are far from converged (statics_contact.Settings.
#: inexact_factor: an inexact augmented Lagrangian, the last inner solves exact, so the
#: solution meets the same tolerances). Each of a lattice's ~9 multiplier updates per
#: field step solved its inner problem to the final tolerance, though the next update
#: moves the contact forces by more: at 1e4 (1e-2 of the load scale at the balanced
#: preset) the packed lattice's cold +40 / +10 / -40 mT solves take 148 / 62 / 47 Newton
#: iterations instead of 193 / 77 / 62 (0.75-0.85 of the CPU time, interleaved in one
#: process), the same states (area to 1e-8); 1e2 / 1e3 save less (177 / 162 at +40 mT).
#: The lattices only (the sparse path, SPARSE_MIN_COLUMNS free coordinates and more): the
#: rings' snap with the interaction's energy term (tests/test_ring_cross.py) took minutes
#: with it instead of seconds
INEXACT_INNER_FACTOR = 1e4
#: whether a continuation's intermediate field steps let the structure turn rigidly too
#: (_EnergyNewton.solve's turned solve, the mean-angle hold released). Off: they are a
#: path to the last field, whose solve turns it (the packed lattice's cold +40 / +30 mT:
#: 148 / 117 -> 128 / 99 Newton iterations, the first 10 mT step's turn alone took 19;
#: the same states, area to 3e-9)
INTERMEDIATE_TURN = False
#: how the energy solve takes the magnetic interaction: "fixed-point" (the default: the
#: surface-charge force, 0-5 % from magpylib-force at 0.1-2 mm, as a load refreshed to a
#: fixed point, INTERACTION_ROUNDS at most per solve) or "energy" (energy_J's volume
#: quadrature as an energy term with its exact gradient and Hessian, _InteractionEnergy:
#: the Newton then descends the true total energy and follows a snap through the
#: octagon's limit point, but that gradient is 8-29 % from magpylib-force at 0.1-2 mm and
#: ring-inside's sweep costs 2.5x; docs/metamaterials.md "Statics of closed loops")
INTERACTION_MODEL = "fixed-point"
INTERACTION_ROUNDS = 30


@dataclass
class _FixedLoad:
    """A generalized force held fixed: energy -force . q, its gradient -force, no Hessian."""

    force: np.ndarray

    def energy(self, q: np.ndarray) -> float:
        return -float(self.force @ q)

    def derivatives(self, q: np.ndarray) -> tuple[float, np.ndarray, None]:
        return -float(self.force @ q), -self.force, None



class _InteractionEnergy:
    """The magnetic interaction as an energy term of the ChainProblem (``extra_energy``):
    E(q) = energy_J at the cells' poses P(q) (magnetic_interaction.PlanarInteractionEnergy:
    the chord's middle c = (s + e) / 2 and direction theta = atan2(e - s) of each cell, s
    its first segment's origin, e its last segment's far end), dE/dq = J^T dE/dP and
    d2E/dq2 = J^T d2E/dP2 J + sum dE/dP . d2P/dq2 (the points' curvature from
    PointSet.weighted_hessian, the angle's from atan2's second derivatives): the gradient is
    the exact derivative of the energy (up to the pose differences' truncation), so the
    energy Newton's line search and stability test see the interaction."""

    def __init__(self, interaction, kinematics, model: mujoco.MjModel, ref: mujoco.MjData):
        from magbots.physics.magnetic_interaction import PlanarInteractionEnergy

        cells = interaction.cells
        bodies, points = [], []
        for c in cells:
            last = ref.xmat[c.bodies[-1]].reshape(3, 3)
            bodies += [c.bodies[0], c.bodies[-1]]
            points += [ref.xpos[c.bodies[0]].copy(), ref.xpos[c.bodies[-1]] + last[:, 0] * c.last_length_m]
        self.points = kinematics.points(np.array(bodies), np.array(points))
        centres, frames = interaction.poses(ref)
        self.pose_energy = PlanarInteractionEnergy.at(interaction, centres, frames,
                                                      kinematics.e1, kinematics.e2)
        self.n = len(cells)
        self._cache: tuple[bytes, tuple] | None = None

    def _pose(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        p = self.points.positions(q).reshape(self.n, 2, 2)  # (cell, start/end, u/v)
        d = p[:, 1] - p[:, 0]
        pose = np.column_stack([0.5 * (p[:, 0] + p[:, 1]), np.arctan2(d[:, 1], d[:, 0])])
        return pose, d

    def energy(self, q: np.ndarray) -> float:
        return self.pose_energy.energy(self._pose(q)[0])

    def derivatives(self, q: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
        key = q.tobytes()
        if self._cache is not None and self._cache[0] == key:
            return self._cache[1]
        pose, d = self._pose(q)
        e, g_pose, h_pose = self.pose_energy.derivatives(pose)
        jac = self.points.jacobian(q).reshape(self.n, 2, 2, -1)  # (cell, s/e, u/v, nv)
        jd = jac[:, 1] - jac[:, 0]  # (cell, 2, nv)
        r2 = np.sum(d**2, axis=1)
        dtheta_dd = np.column_stack([-d[:, 1], d[:, 0]]) / r2[:, None]  # (cell, 2)
        rows = np.empty((self.n, 3, jac.shape[-1]))
        rows[:, :2] = 0.5 * (jac[:, 0] + jac[:, 1])
        rows[:, 2] = np.einsum("ci,cin->cn", dtheta_dd, jd)
        rows = rows.reshape(3 * self.n, -1)
        grad = rows.T @ g_pose.ravel()
        hess = rows.T @ h_pose @ rows
        # the pose map's own curvature: the points' (weights on s and e) and atan2's
        gc, gt = g_pose[:, :2], g_pose[:, 2]
        w = np.empty((self.n, 2, 2))
        w[:, 0] = 0.5 * gc - gt[:, None] * dtheta_dd
        w[:, 1] = 0.5 * gc + gt[:, None] * dtheta_dd
        hess += self.points.weighted_hessian(q, w.reshape(-1, 2))
        x, y = d[:, 0], d[:, 1]
        r4 = r2**2
        a = np.empty((self.n, 2, 2))
        a[:, 0, 0], a[:, 1, 1] = 2.0 * x * y / r4, -2.0 * x * y / r4
        a[:, 0, 1] = a[:, 1, 0] = (y**2 - x**2) / r4
        hess += np.einsum("c,cin,cij,cjm->nm", gt, jd, a, jd)
        hess = 0.5 * (hess + hess.T)
        out = (e, grad, hess)
        self._cache = (key, out)
        return out


class _EnergyNewton:
    """The exact-Hessian energy solve of a 2D structure: magbots.statics_problem.ChainProblem
    in the x-y plane with the loop closures and lattice pins as PointCoincidence equalities,
    held platen corners as PointCoordinates, cell contact as CellContact inequalities and
    each only where the scene names it (the magnetic interaction as a load refreshed to a
    fixed point, see solve, or with INTERACTION_MODEL "energy" an energy term), solved
    by magbots.statics_contact (augmented Lagrangian, Newton inner solves, only stable
    equilibria accepted). Ring 0's root slides are fixed. The
    structure's rigid turn is held first, by holding its mean segment angle at its start
    (a LinearEquality: a symmetric structure's balance does not turn it, and a free turn
    lets a reversed field flip a folded shape round by half a turn instead of unfolding
    it); it is released and the solve resumed where the field still exerts a net torque on
    it (the hold's multiplier above the force tolerance); at zero field it stays held (the
    energy does not depend on it)."""

    def __init__(self, built: BuiltModel, model: mujoco.MjModel, fixed_slides: list[int]):
        self.built, self.model = built, model
        m = model
        ref = measure_2d.rest_data(built)
        pairs = []
        for e in range(m.neq):
            if m.eq_type[e] != mujoco.mjtEq.mjEQ_CONNECT or m.eq_objtype[e] != mujoco.mjtObj.mjOBJ_SITE:
                raise NotPlanar(f"equality {m.equality(e).name!r} is not a site connect")
            a, b = int(m.eq_obj1id[e]), int(m.eq_obj2id[e])
            pairs.append(((int(m.site_bodyid[a]), ref.site_xpos[a].copy()),
                          (int(m.site_bodyid[b]), ref.site_xpos[b].copy())))
        moments = [(s.body_id, s.moment_body_Am2) for s in built.segments if np.any(s.moment_body_Am2)]
        self.problem = ChainProblem.of_model(m, moments, plane="xy", closures=pairs)
        self.kinematics = self.problem.kinematics
        self.n_closure_rows = 2 * len(pairs)
        self.outlines, self.box_pairs = None, []
        self._chosen: tuple[bytes, np.ndarray, np.ndarray] | None = None
        if built.scene.has("cell-contact"):
            self._contact_geometry()
        # the magnetic interaction: INTERACTION_MODEL "energy": an energy term
        # (_InteractionEnergy: energy_J with its exact gradient and Hessian); "fixed-point"
        # (the default): the surface-charge generalized force (not the gradient of energy_J: 12 % apart on
        # ring-inside at -30 mT) as a load held fixed during each energy solve and
        # refreshed from the solution until it settles (see solve)
        self.interaction = built.interaction
        self._load = _FixedLoad(np.zeros(m.nv))
        self.interaction_model = INTERACTION_MODEL
        if self.interaction is not None:
            self._idata = mujoco.MjData(m)
            if self.interaction_model == "energy":
                self.problem.extra_energy = _InteractionEnergy(self.interaction, self.kinematics, m, ref)
            else:
                self.problem.extra_energy = self._load
        self.fixed_slides = list(fixed_slides)
        #: the mean in-plane angle of the segments (rad per unit q)
        self._mean_angle_row = self.kinematics.body_angle_rows[
            [s.body_id for s in built.segments]].mean(axis=0)
        slide = m.jnt_type[m.dof_jntid] == mujoco.mjtJoint.mjJNT_SLIDE
        self.scale = np.where(slide, built.scene.structure.cells[0].length_m, 1.0)
        stiffest = max(float(np.max(self.problem.stiffness, initial=0.0)),
                       float(np.max(self.problem.tendon_stiffness, initial=0.0)))
        self.shortest_m = min(g.length_m for g in built.segments)
        self._stiffest = stiffest
        self._max_moment = max((float(np.linalg.norm(s.moment_body_Am2)) for s in built.segments),
                               default=0.0)
        self._lam: dict[tuple[int, int], float] = {}
        self._mu: np.ndarray | None = None
        self._known_rechoose_rounds = RECHOOSE_ROUNDS
        self.holds: PointCoordinates | None = None
        self.last: statics_contact.Solution | None = None

    def forget(self) -> None:
        """Drop the warm-start multipliers."""
        self._lam, self._mu = {}, None

    def _contact_geometry(self) -> None:
        """The colliding segment boxes and the pairs MuJoCo lets collide (contype and
        conaffinity, no parent-child pair, no excluded body pair), found with array
        operations (a 4 x 4 lattice at balanced has 1024 boxes, half a million pairs), and
        each box pair's cell pair, for the per-cell broad phase of _box_pairs_near."""
        m = self.model
        cell_of = {s.body_id: s.cell for s in self.built.segments}
        geoms = np.array([g for g in range(m.ngeom) if int(m.geom_bodyid[g]) in cell_of
                          and m.geom_contype[g] & cell_contact.CELL_BIT], dtype=int)
        self.outlines = BoxOutlines.of(self.kinematics, geoms)
        body = m.geom_bodyid[geoms].astype(np.int64)
        i, j = np.triu_indices(len(geoms), k=1)
        bi, bj = body[i], body[j]
        keep = bi != bj
        excluded = np.array([int(s) for s in m.exclude_signature], dtype=np.int64)
        if len(excluded):
            keep &= ~np.isin((bi << 16) + bj, excluded) & ~np.isin((bj << 16) + bi, excluded)
        if not (m.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_FILTERPARENT):
            parent = m.body_parentid.astype(np.int64)
            keep &= (parent[bi] != bj) & (parent[bj] != bi)
        contype, conaff = m.geom_contype[geoms], m.geom_conaffinity[geoms]
        keep &= ((contype[i] & conaff[j]) | (contype[j] & conaff[i])) != 0
        self.box_pairs = np.column_stack([i[keep], j[keep]])
        #: the cell of each box (cells are numbered over the whole structure)
        self.box_cell = np.array([cell_of[int(b)] for b in body], dtype=int)
        self.n_cells = int(self.box_cell.max()) + 1
        self.reach_m = CONTACT_REACH_FACTOR * max(c.thickness_m for c in self.built.scene.structure.cells)

    def _box_pairs_near(self, q: np.ndarray) -> np.ndarray:
        """The box pairs of cells whose bounding circles (about the mean of the cell's box
        corners, through its farthest corner) come within the contact reach of each other at
        q: a broad phase over the cell pairs (8128 for a lattice's 128 cells) before
        BoxOutlines.candidates' own circle test per box pair."""
        corners = self.outlines.corners.positions(q).reshape(-1, 4, 2)
        cells = self.box_cell
        count = np.bincount(cells, minlength=self.n_cells)[:, None]
        centre = np.column_stack([np.bincount(cells, corners[:, :, k].sum(axis=1), self.n_cells)
                                  for k in range(2)]) / (4 * count)
        radius = np.zeros(self.n_cells)
        np.maximum.at(radius, cells, np.linalg.norm(corners - centre[cells][:, None], axis=2).max(axis=1))
        gap = (np.linalg.norm(centre[:, None] - centre[None], axis=2)
               - radius[:, None] - radius[None])
        near = gap <= self.reach_m
        pairs = self.box_pairs
        return pairs[near[cells[pairs[:, 0]], cells[pairs[:, 1]]]]

    def hold(self, bodies, reference_world, axis: int, targets) -> None:
        """Hold points along world axis ``axis`` (0: x, 1: y) at ``targets`` (m)."""
        direction = np.zeros(3)
        direction[axis] = 1.0
        self.holds = PointCoordinates.of(self.kinematics, bodies, reference_world, direction, targets)
        self.problem.holds = self.holds
        self._hold_load = 0.0
        self._mu = None

    def release_holds(self) -> None:
        self.holds = self.problem.holds = None
        self._mu = None

    def settings(self, field_T: np.ndarray, tol: float, released: list[int],
                 q0: np.ndarray | None = None) -> statics_contact.Settings:
        """The solve's tolerances. The force tolerance is ``tol`` times the load scale: the
        field's couple on one segment (floored at 1 mT's) or, with held points (platens), the
        load they exert if larger: the largest generalized force the holds carried in the
        last solve, or the stiffest spring turned by the holds' pending travel over the
        shortest segment. (At 0 mT, compressed, the field's floor alone asks for 1e-13 N m
        at the accurate preset, below what the balance of 1e-3 N m reactions resolves.)"""
        magnitude = float(np.linalg.norm(field_T))
        load = max(magnitude, 1e-3) * max(self._max_moment, 1e-12)
        if self.holds is not None:
            travel = 0.0 if q0 is None else float(np.max(np.abs(self.holds.values(q0)), initial=0.0))
            load = max(load, self._hold_load, self._stiffest * travel / self.shortest_m)
        free = np.ones(self.model.nv, dtype=bool)
        free[[d for d in self.fixed_slides if d not in released]] = False
        stiffest = max(self._stiffest, magnitude * self._max_moment)
        return statics_contact.Settings(
            force_tol_Nm=tol * load, gap_tol_m=GAP_TOLERANCE_M,
            penalty_N_per_m=CONTACT_PENALTY_FACTOR * stiffest / self.shortest_m**2,
            scale=self.scale, free=free, blocking_cut_min=BLOCKING_CUT_MIN,
            inexact_factor=INEXACT_INNER_FACTOR if statics_contact.on_sparse_path(free) else 1.0)

    def interaction_force(self, q: np.ndarray) -> np.ndarray:
        """The magnetic interaction's generalized force (nv,) at q."""
        d = self._idata
        d.qpos[:] = q
        mujoco.mj_kinematics(self.model, d)
        mujoco.mj_comPos(self.model, d)
        return self.interaction.generalized_force(self.model, d)

    def solve(self, q0: np.ndarray, field_T: np.ndarray, tol: float, released: list[int],
              max_iterations: int | None = None, turn: bool = True) -> statics_contact.Solution:
        """From q0 at ``field_T``; ``turn``: then let the structure turn rigidly where the
        field leaves a net torque on it (False: keep its mean angle, a continuation's
        intermediate field step). With the magnetic interaction: energy solves under the
        interaction's generalized force held fixed (a load f: energy -f . q), f refreshed at
        each solution until it changes by less than the force tolerance
        (INTERACTION_ROUNDS at most; the stability test then sees the structure's stiffness
        without the interaction's, a small part of it: docs/metamaterials.md)."""
        if self.interaction is None:
            return self._solve_once(q0, field_T, tol, released, max_iterations, turn)
        if self.interaction_model == "energy":
            # new candidates for known corners re-chosen throughout (what follows ring-mixed's
            # snap at 1.8 mT), else, where that fails, never (what its cold 10 mT solve needs)
            iterations = 0
            for known in (RECHOOSE_ROUNDS, 0):
                self._known_rechoose_rounds = known
                sol = self._solve_once(q0, field_T, tol, released, max_iterations, turn)
                iterations += sol.iterations
                if sol.converged:
                    break
            sol.iterations = iterations
            return sol
        q, iterations = np.array(q0, dtype=float), 0
        force = self.interaction_force(q)
        for _ in range(INTERACTION_ROUNDS):
            self._load.force = force
            sol = self._solve_once(q, field_T, tol, released, max_iterations, turn)
            iterations += sol.iterations
            if not sol.converged:
                break
            q = sol.q
            new = self.interaction_force(q)
            change = float(np.max(np.abs(new - force)))
            force = new
            if change <= self._force_tol:
                break
        else:
            sol.converged = False
            sol.reason = (f"the magnetic interaction's load did not settle in {INTERACTION_ROUNDS} "
                          f"rounds (last change {change:.2e} N m)")
        sol.iterations = iterations
        return sol

    def _solve_once(self, q0: np.ndarray, field_T: np.ndarray, tol: float, released: list[int],
                    max_iterations: int | None = None, turn: bool = True) -> statics_contact.Solution:
        """One energy solve from q0 at ``field_T``; cell contact's candidate pairs are chosen
        at q0 and again at each solution until the solution penetrates none of the new
        candidates."""
        problem = self.problem
        problem.field_T = np.asarray(field_T, dtype=float)
        settings = self.settings(problem.field_T, tol, released, np.asarray(q0, dtype=float))
        self._force_tol = settings.force_tol_Nm
        if max_iterations is not None:
            settings.max_iterations = int(max_iterations)
        q0 = np.array(q0, dtype=float)
        mean = self._mean_angle_row
        problem.linear = LinearEquality(mean[None, :], np.array([float(mean @ q0)]))
        mu0 = None if self._mu is None else np.concatenate([self._mu, [0.0]])
        sol = self._solve_rounds(q0, settings, mu0)
        if turn and sol.converged and float(np.linalg.norm(field_T)) > 0.0 and \
                abs(float(sol.mu[-1])) > settings.force_tol_Nm:  # a net torque: let it turn
            problem.linear = None
            self._keep_contact_forces(sol)  # the turned solve starts from these
            more = self._solve_rounds(sol.q, settings, sol.mu[:-1], warm=True)
            more.iterations += sol.iterations
            more.indefinite_steps += sol.indefinite_steps
            sol = more
        if problem.linear is not None:
            sol.mu = sol.mu[:-1]  # the multipliers of the closures and holds only
        problem.linear = None
        if sol.converged and self.holds is not None:
            k = len(self.holds.targets)
            start = self.n_closure_rows
            rows = self.holds.jacobian(sol.q)
            self._hold_load = float(np.max(np.abs(rows.T @ sol.mu[start:start + k]), initial=0.0))
        if sol.converged:
            self._keep_contact_forces(sol)
            self._mu = sol.mu.copy()
        self.last = sol
        return sol

    def _keep_contact_forces(self, sol: statics_contact.Solution) -> None:
        """Remember the solution's contact multipliers by (corner, face) for warm starts (no
        floor on a 2D structure: every inequality is a cell-contact candidate)."""
        self._lam = {k: float(v) for k, v in zip(self._keys, sol.lam, strict=True) if v > 0.0}

    def _solve_rounds(self, q: np.ndarray, settings: statics_contact.Settings,
                      mu0: np.ndarray | None, warm: bool = False) -> statics_contact.Solution:
        """The contact rounds at one field from q. Every round but the first starts the
        penalty at ROUND_PENALTY_START where contact forces are kept; ``warm``: the first
        too (the turned solve, which starts from a converged solve at the same field: from
        the cold start it took 57 Newton iterations at the packed lattice's first +5 mT
        sub-step, from the round start 33)."""
        problem, sol, iterations = self.problem, None, 0
        if self.outlines is not None and self.interaction is not None and self.interaction_model == "energy":
            # the attraction can pull cells from afar into contact within one solve: stop
            # where new candidates come within reach (and never step through a cell that
            # the chosen candidates do not see), choose again there and solve on
            settings = dataclasses.replace(settings, watch=self._watch,
                                           penalty_start=INTERACTION_PENALTY_START)
        rounds, rechosen, indefinite = 0, 0, 0
        while rounds < CONTACT_ROUNDS:
            self._rechoose_known = rechosen < self._known_rechoose_rounds
            keys = self._candidates(q)
            lam0 = np.array([self._lam.get(k, 0.0) for k in keys]) if keys else None
            again = (rounds or rechosen or warm) and lam0 is not None and np.any(lam0 > 0.0)
            sol = statics_contact.solve(
                problem, q, dataclasses.replace(settings, penalty_start=ROUND_PENALTY_START)
                if again and not settings.penalty_start else settings, lam0, mu0)
            iterations += sol.iterations
            indefinite += sol.indefinite_steps
            if sol.rechoose and rechosen < RECHOOSE_ROUNDS:
                rechosen += 1
                self._keep_contact_forces(sol)
                q, mu0 = sol.q, sol.mu
                continue
            rounds += 1
            if not sol.converged or self.outlines is None:
                break
            if self._settled(sol.q, keys):
                break
            q = sol.q
        sol.iterations = iterations
        sol.indefinite_steps = indefinite
        return sol

    def _candidate_pairs(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The (corner, face) candidates at q (broad phase, then BoxOutlines.candidates),
        remembered for the last q: _settled's choice at a solution is the next round's."""
        key = q.tobytes()
        if self._chosen is None or self._chosen[0] != key:
            self._chosen = (key, *self.outlines.candidates(q, self._box_pairs_near(q), self.reach_m))
        return self._chosen[1], self._chosen[2]

    def _candidates(self, q: np.ndarray) -> list[tuple[int, int]]:
        if self.outlines is None:
            self._keys = []
            return []
        corner, face = self._candidate_pairs(q)
        self.problem.cells = CellContact(self.outlines, corner, face) if len(corner) else None
        self._keys = list(zip(corner.tolist(), face.tolist(), strict=True))
        return self._keys

    def _watch(self, q: np.ndarray) -> int:
        """settings.watch of the solves with the magnetic interaction: a candidate (corner,
        face) at q outside the chosen ones that penetrates makes q infeasible; one that
        does not asks for a new choice."""
        corner, face = self._candidate_pairs(q)
        known = set(self._keys)
        new = np.array([k not in known for k in zip(corner.tolist(), face.tolist(), strict=True)],
                       dtype=bool)
        if not np.any(new):
            return statics_contact.WATCH_OK
        gaps = CellContact(self.outlines, corner[new], face[new]).values(q)
        # a corner that is a candidate already, in front of a new face (sliding past a
        # face's end), asks for a new choice only in the first _known_rechoose_rounds (see
        # solve); a known corner inside a new face (an inside corner's separating-axis face)
        # is left to the end's _settled test
        seen = np.isin(corner[new], [c for c, _ in self._keys])
        if np.any(~seen & (gaps < -GAP_TOLERANCE_M)):
            return statics_contact.WATCH_INFEASIBLE
        if np.any(~seen) or (self._rechoose_known and np.any(gaps >= 0.0)):
            return statics_contact.WATCH_RECHOOSE
        return statics_contact.WATCH_OK

    def _settled(self, q: np.ndarray, keys: list[tuple[int, int]]) -> bool:
        """No candidate pair at q outside ``keys`` penetrates."""
        corner, face = self._candidate_pairs(q)
        known = set(keys)
        new = [i for i, k in enumerate(zip(corner.tolist(), face.tolist(), strict=True))
               if k not in known]
        if not new:
            return True
        gaps = CellContact(self.outlines, corner[new], face[new]).values(q)
        return bool(np.min(gaps) >= -GAP_TOLERANCE_M)


@dataclass
class PlanarResult(StaticResult):
    """A StaticResult plus what the sweep needs to flag a snap-through."""

    branch_lost: bool = False


class PlanarStaticSolver:
    """Statics of one built 2D structure; keeps its MjData so sweeps warm-start.

    ``method``: "newton" (the exact-Hessian energy solve, _EnergyNewton; a failure is
    reported), "relaxation" (MuJoCo's dynamic relaxation, the reference), "auto" (newton,
    falling back to the finite-difference Newton and relaxation path, _fallback_solve, with
    ``StaticResult.fallback`` saying why; under FALLBACK_MAX_COORDINATES coordinates only,
    a larger structure's failure is reported as newton's is)."""

    def __init__(self, built: BuiltModel, method: str = "auto"):
        if method not in METHODS:
            raise InputError("method", method, ", ".join(METHODS))
        self.method = method
        self.built = built
        self.relaxer = StaticSolver(built)
        self.model, self.data = self.relaxer.model, self.relaxer.data
        m = self.model
        # the first ring's root slides are fixed (a lattice's other rings move with the links)
        slides = {
            int(d) for d in built.root_dofs[:3] if m.jnt_type[m.dof_jntid[d]] == mujoco.mjtJoint.mjJNT_SLIDE
        }
        self._fixed_slides = sorted(slides)
        #: an extra generalized force f(model, data), and extra equality constraints
        #: (model, data) -> (values (k,), Jacobian (k, nv)) (e.g. magbots.stiffness's platens)
        self.extra_force = None
        self.extra_constraints = None
        #: the last Newton solve's constraint multipliers (closures first, then the extras)
        self.multipliers = np.zeros(0)
        self.free = np.array([d for d in range(m.nv) if d not in slides], dtype=int)
        self._root_slide_qpos = np.array([m.jnt_qposadr[m.dof_jntid[d]] for d in sorted(slides)], dtype=int)
        self.closures = [
            (int(m.eq_obj1id[e]), int(m.eq_obj2id[e]))
            for e in range(m.neq)
            if m.eq_type[e] == mujoco.mjtEq.mjEQ_CONNECT and m.eq_objtype[e] == mujoco.mjtObj.mjOBJ_SITE
        ]
        self.interaction = built.interaction
        self.contact = built.scene.has("cell-contact")
        self._max_moment = max(
            (float(np.linalg.norm(s.moment_body_Am2)) for s in built.segments), default=0.0
        )
        rng = np.random.default_rng(10)
        self._imperfection = IMPERFECTION_RAD * rng.uniform(-1.0, 1.0, len(built.hinge_dofs))
        self._hinge_qpos = m.jnt_qposadr[m.dof_jntid[built.hinge_dofs]]
        self._newton_residual = math.inf
        # independent trees (rings) for the colored finite differences, where nothing but
        # the equality constraints couples them (no contact, no interaction)
        self._colors = self._coloring()
        self._last_field = np.zeros(3)
        self._released: list[int] = []
        self.energy_newton: _EnergyNewton | None = None
        self.energy_reason = ""
        if method != "relaxation":
            try:
                self.energy_newton = _EnergyNewton(built, m, self._fixed_slides)
            except NotPlanar as e:
                self.energy_reason = str(e)
                if method == "newton":
                    raise InputError("method", "newton", f"auto or relaxation for scene "
                                     f"{built.scene.name!r} ({e})") from e

    # --- forces and constraints -------------------------------------------------------------
    def _positions(self) -> None:
        m, d = self.model, self.data
        mujoco.mj_fwdPosition(m, d)
        mujoco.mj_fwdVelocity(m, d)
        mujoco.mj_fwdActuation(m, d)

    def _force(self, interaction: bool = True) -> np.ndarray:
        """The static generalized force (nv,) at d.qpos, qvel = 0 (positions computed here)."""
        self._positions()
        d = self.data
        f = d.qfrc_actuator + d.qfrc_spring - d.qfrc_bias
        if interaction and self.interaction is not None:
            f = f + self.interaction.generalized_force(self.model, d)
        if self.contact and d.ncon:
            f = f + self._contact_force()
        if self.extra_force is not None:
            f = f + self.extra_force(self.model, d)
        return f

    def release_dofs(self, dofs: list[int]) -> None:
        """Let these root dofs (fixed by default) move in the Newton balance, e.g. the
        slide along a compression test's axis; [] restores the default."""
        m = self.model
        fixed = [d for d in self._fixed_slides if d not in dofs]
        self.free = np.array([d for d in range(m.nv) if d not in fixed], dtype=int)
        self._colors = self._coloring()
        self._released = [int(d) for d in dofs]

    def hold_points(self, points: list[tuple[int, np.ndarray]], axis: int, targets: np.ndarray) -> None:
        """Hold material points (body, body-frame point) along world axis ``axis`` at
        ``targets`` (m; a compression test's platens) in every following Newton solve, until
        :meth:`release_points`. Change the targets with :meth:`set_hold_targets`."""
        self._holds = (list(points), int(axis))
        self._hold_targets = np.array(targets, dtype=float)
        jac = np.zeros((3, self.model.nv))

        def constraints(model, data):
            values, rows = [], []
            for (body, local), target in zip(self._holds[0], self._hold_targets, strict=True):
                point = data.xpos[body] + data.xmat[body].reshape(3, 3) @ local
                mujoco.mj_jac(model, data, jac, None, point, body)
                values.append(point[axis] - target)
                rows.append(jac[axis].copy())
            return np.array(values, dtype=float), np.array(rows, dtype=float).reshape(-1, model.nv)

        self.extra_constraints = constraints
        if self.energy_newton is not None:
            ref = measure_2d.rest_data(self.built)
            world = [ref.xpos[b] + ref.xmat[b].reshape(3, 3) @ local for b, local in points]
            self.energy_newton.hold([b for b, _ in points], world, axis, self._hold_targets)

    def set_hold_targets(self, targets: np.ndarray) -> None:
        self._hold_targets[:] = targets
        if self.energy_newton is not None and self.energy_newton.holds is not None:
            self.energy_newton.holds.targets[:] = targets

    def release_points(self) -> None:
        self.extra_constraints = None
        if self.energy_newton is not None:
            self.energy_newton.release_holds()

    def _contact_force(self) -> np.ndarray:
        """The penalty contact's generalized force at the computed pose."""
        m, d = self.model, self.data
        out = np.zeros(m.nv)
        torque = np.zeros(3)
        for i in range(d.ncon):
            con = d.contact[i]
            if con.dist >= 0.0 or con.exclude:
                continue
            push = CONTACT_PENALTY_N_PER_M * (-con.dist) * con.frame[:3]
            b1, b2 = int(m.geom_bodyid[con.geom[0]]), int(m.geom_bodyid[con.geom[1]])
            mujoco.mj_applyFT(m, d, push, torque, con.pos, b2, out)
            mujoco.mj_applyFT(m, d, -push, torque, con.pos, b1, out)
        return out

    def _closure(self) -> tuple[np.ndarray, np.ndarray]:
        """In-plane closure gaps (2k,) and their Jacobian (2k, nv) at the computed pose."""
        m, d = self.model, self.data
        gaps, rows = [], []
        ja, jb = np.zeros((3, m.nv)), np.zeros((3, m.nv))
        for a, b in self.closures:
            mujoco.mj_jacSite(m, d, ja, None, a)
            mujoco.mj_jacSite(m, d, jb, None, b)
            gaps.append((d.site_xpos[a] - d.site_xpos[b])[:2])
            rows.append((ja - jb)[:2])
        if self.extra_constraints is not None:
            c2, j2 = self.extra_constraints(m, d)
            gaps.append(c2)
            rows.append(j2)
        if not gaps:
            return np.zeros(0), np.zeros((0, m.nv))
        return np.concatenate(gaps), np.vstack(rows)

    def closure_gap_m(self) -> float:
        """Largest closure gap (m) at the current state (full 3D distance)."""
        mujoco.mj_kinematics(self.model, self.data)
        d = self.data
        return max(
            (float(np.linalg.norm(d.site_xpos[a] - d.site_xpos[b])) for a, b in self.closures), default=0.0
        )

    def _lagrangian_force(
        self, mu: np.ndarray, interaction: bool = True
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        f = self._force(interaction)
        c, jac = self._closure()
        return f + jac.T @ mu, c, jac

    # --- Newton -------------------------------------------------------------------------------
    def _continued_newton(self, field_T: np.ndarray, scale: float, tol: float) -> tuple[str, int]:
        """Newton at ``field_T``, else from the last field towards it in smaller steps."""
        verdict, total = self._newton(scale, tol)
        if verdict == "stable":
            return verdict, total
        # failed, or landed on an unstable balance: follow the branch in smaller field steps
        start = self._last_field.copy()
        q0 = self.data.qpos.copy()
        for n in CONTINUATION_STEPS:
            self.data.qpos[:] = q0
            for k in range(1, n + 1):
                self.built.set_field(self.data, start + (field_T - start) * k / n)
                verdict, it = self._newton(scale, tol)
                total += it
                if verdict != "stable":
                    break
            if verdict == "stable" or k == n:
                break
        self.built.set_field(self.data, field_T)
        return verdict, total

    def _newton(self, scale: float, tol: float) -> tuple[str, int]:
        """Returns ("stable" | "unstable" | "failed", iterations); on "stable" the solution
        is in d.qpos."""
        d, free = self.data, self.free
        q0 = d.qpos.copy()
        f = self._force()
        c, jac = self._closure()
        mu = np.linalg.lstsq(jac[:, free].T, -f[free], rcond=None)[0] if len(c) else np.zeros(0)
        n, k = len(free), len(c)
        interaction_k = np.zeros((n, n))
        previous, fresh = math.inf, False
        for iteration in range(1, NEWTON_MAX_ITERATIONS + 1):
            g, c, jac = self._lagrangian_force(mu)
            residual = float(np.max(np.abs(g[free]), initial=0.0)) / scale
            closed = float(np.max(np.abs(c), initial=0.0)) < 1e-10
            base = d.qpos.copy()
            # the stiffness is refreshed unless the last (chord) step cut the residual
            # tenfold, and always before a converged point is classified
            converged = residual < tol and closed
            if iteration == 1 or residual > 0.1 * previous or (converged and not fresh):
                # the interaction's (costly) part of the stiffness is taken once per solve
                if iteration == 1 and self.interaction is not None:
                    interaction_k = self._fd(mu, base, g, free, only_interaction=True)
                g_rest = g if self.interaction is None else self._lagrangian_force(mu, False)[0]
                stiffness = self._fd(mu, base, g_rest, free, interaction=False)
                if self.interaction is not None:
                    stiffness = stiffness + interaction_k
                d.qpos[:] = base
                self._positions()
                sym = 0.5 * (stiffness + stiffness.T)
                fresh = True
            else:
                fresh = False
            previous = residual
            self._newton_residual = residual
            if converged:
                self._positions()
                self.multipliers = mu.copy()
                return self._classify(sym, jac[:, free]), iteration
            kkt = np.zeros((n + k, n + k))
            kkt[:n, :n] = sym
            kkt[:n, n:] = -jac[:, free].T
            kkt[n:, :n] = jac[:, free]
            rhs = np.concatenate([g[free], -c])
            try:
                sol = np.linalg.solve(kkt, rhs)
            except np.linalg.LinAlgError:
                sol = np.linalg.lstsq(kkt, rhs, rcond=None)[0]
            step, dmu = sol[:n], sol[n:]
            largest = float(np.max(np.abs(step), initial=0.0))
            if not math.isfinite(largest):
                break
            if largest > NEWTON_MAX_STEP_RAD:
                factor = NEWTON_MAX_STEP_RAD / largest
                step, dmu = step * factor, dmu * factor
            merit = _merit(g[free], c, scale)
            for _ in range(LINE_SEARCH_HALVINGS):  # backtrack on the residual (the stops' kinks)
                d.qpos[:] = base
                for col, dof in enumerate(free):
                    _add_dof(self.model, d, dof, float(step[col]))
                trial_g, trial_c, _ = self._lagrangian_force(mu + dmu)
                if _merit(trial_g[free], trial_c, scale) < merit:
                    break
                step, dmu = 0.5 * step, 0.5 * dmu
            mu = mu + dmu
        d.qpos[:] = q0
        self._positions()
        return "failed", NEWTON_MAX_ITERATIONS

    def _fd(
        self,
        mu: np.ndarray,
        base: np.ndarray,
        g: np.ndarray,
        free: np.ndarray,
        interaction: bool = True,
        only_interaction: bool = False,
    ) -> np.ndarray:
        """-d(force)/dq over the free dofs by forward differences from ``base`` (where the
        force is ``g``): the whole Lagrangian force, or it without the magnetic
        interaction, or the interaction's generalized force alone."""
        d, m = self.data, self.model
        if (
            not only_interaction
            and not (interaction and self.interaction is not None)
            and self._colors is not None
        ):
            return self._colored_fd(mu, base, g, free)
        out = np.empty((len(free), len(free)))
        if only_interaction:
            self._positions()
            g = self.interaction.generalized_force(m, d)
        for col, dof in enumerate(free):
            d.qpos[:] = base
            _add_dof(m, d, dof, NEWTON_FD_STEP_RAD)
            if only_interaction:
                mujoco.mj_kinematics(m, d)
                mujoco.mj_comPos(m, d)
                gp = self.interaction.generalized_force(m, d)
            else:
                gp = self._lagrangian_force(mu, interaction)[0]
            out[:, col] = -(gp[free] - g[free]) / NEWTON_FD_STEP_RAD
        d.qpos[:] = base
        return out

    def _coloring(self) -> tuple[np.ndarray, np.ndarray] | None:
        m = self.model
        roots = m.body_rootid[m.dof_bodyid[self.free]]
        if len(set(roots.tolist())) <= 1 or self.contact or self.interaction is not None:
            return None
        groups = np.unique(roots, return_inverse=True)[1]
        colors = np.zeros(len(self.free), dtype=int)
        for gi in range(int(groups.max()) + 1):
            members = np.flatnonzero(groups == gi)
            colors[members] = np.arange(len(members))
        return groups, colors

    def _colored_fd(self, mu: np.ndarray, base: np.ndarray, g: np.ndarray, free: np.ndarray) -> np.ndarray:
        """The same Jacobian for independent trees (a lattice's rings, whose forces and
        closure terms depend on their own dofs only): one dof of every ring is perturbed at
        once, so the cost is that of one ring, not of all."""
        d, m = self.data, self.model
        out = np.zeros((len(free), len(free)))
        groups, colors = self._colors
        for color in range(int(colors.max()) + 1):
            cols = np.flatnonzero(colors == color)
            d.qpos[:] = base
            for col in cols:
                _add_dof(m, d, int(free[col]), NEWTON_FD_STEP_RAD)
            gp = self._lagrangian_force(mu, False)[0]
            delta = -(gp[free] - g[free]) / NEWTON_FD_STEP_RAD
            for col in cols:
                rows = groups == groups[col]
                out[rows, col] = delta[rows]
        d.qpos[:] = base
        return out

    def _classify(self, sym: np.ndarray, jac: np.ndarray) -> str:
        if jac.shape[0]:
            _, s, vt = np.linalg.svd(jac)
            rank = int(np.sum(s > 1e-9 * max(float(s[0]), 1e-300)))
            null = vt[rank:].T
            reduced = null.T @ sym @ null
        else:
            reduced = sym
        eig = np.linalg.eigvalsh(0.5 * (reduced + reduced.T))
        if eig.size and eig[0] < -NEUTRAL_EIGENVALUE * max(float(np.max(np.abs(np.diag(sym)))), 1e-300):
            return "unstable"
        return "stable"

    # --- relaxation -----------------------------------------------------------------------------
    def _relax(self, field_T: np.ndarray, max_steps: int, tolerance: float | None = None) -> StaticResult:
        if self.interaction is None:
            return self.relaxer.solve(field_T, tolerance=tolerance, max_steps=max_steps)
        m, d = self.model, self.data
        steps, previous, result = 0, None, None
        for _ in range(INTERACTION_MAX_ROUNDS):
            mujoco.mj_kinematics(m, d)
            self.interaction.apply(m, d)
            current = d.xfrc_applied.copy()
            budget = min(INTERACTION_REFRESH_STEPS, max_steps - steps)
            if budget <= 0:
                break
            result = self.relaxer.solve(field_T, tolerance=tolerance, max_steps=budget)
            steps += result.steps
            if not state_is_finite(d):
                break
            scale = max(float(np.max(np.abs(current))), 1e-12)
            settled = (
                previous is not None
                and float(np.max(np.abs(current - previous))) < INTERACTION_SETTLED * scale
            )
            if result.converged and settled:
                break
            previous = current
        assert result is not None
        result.steps = steps
        result.converged = bool(result.converged and previous is not None)
        return result

    # --- public ---------------------------------------------------------------------------------
    def reset(self) -> None:
        self.relaxer.reset()
        self._last_field = np.zeros(3)
        if self.energy_newton is not None:
            self.energy_newton.forget()

    def solve(
        self, field_T: np.ndarray, tolerance: float | None = None, max_steps: int | None = None
    ) -> PlanarResult:
        """The stable equilibrium at ``field_T`` (world, tesla) from the current state, by
        ``self.method`` (class docstring)."""
        if self.method == "relaxation":
            return self._overlap_checked(self._relaxation_solve(field_T, tolerance, max_steps))
        if self.energy_newton is None:
            result = self._overlap_checked(self._fallback_solve(field_T, tolerance, max_steps))
            result.fallback = f"no energy solver for this scene ({self.energy_reason})"
            return result
        t0 = time.perf_counter()
        result = self._energy_solve(field_T, tolerance, max_steps)
        if result.converged or self.method == "newton":
            return result
        if self.model.nv >= FALLBACK_MAX_COORDINATES:
            result.warnings.append(
                f"no fallback to the finite-difference Newton and relaxation: minutes to hours "
                f"for {self.model.nv} coordinates (statics_planar.FALLBACK_MAX_COORDINATES = "
                f"{FALLBACK_MAX_COORDINATES}); --method relaxation runs the relaxation alone")
            return result
        fallback = f"the energy Newton solve failed ({'; '.join(result.warnings)})"
        out = self._overlap_checked(self._fallback_solve(field_T, tolerance, max_steps))
        out.fallback = fallback
        out.warnings.insert(0, f"fell back to the finite-difference Newton and relaxation: {fallback}")
        out.wall_s = time.perf_counter() - t0
        return out

    def _overlap_checked(self, result: PlanarResult) -> PlanarResult:
        """A relaxed or finite-difference state (MuJoCo's soft contact) whose cells lie more
        than CELL_OVERLAP_MAX_M inside each other is reported not converged (the energy
        Newton's contact is exact and needs no such check)."""
        d = self.data
        if not self.contact or not d.ncon:
            return result
        deepest = -min(float(d.contact[k].dist) for k in range(d.ncon))
        if deepest > CELL_OVERLAP_MAX_M:
            result.converged = False
            result.warnings.append(
                f"cells {deepest * 1e3:.3g} mm inside each other (MuJoCo's contact; more than "
                f"{CELL_OVERLAP_MAX_M * 1e3:g} mm): not an equilibrium of the model")
        return result

    def _prepare(self, field_T: np.ndarray) -> np.ndarray:
        field_T = np.asarray(field_T, dtype=float)
        self.built.set_field(self.data, field_T)
        self.data.qvel[:] = 0.0
        self.data.xfrc_applied[:] = 0.0
        reset_warnings(self.data)
        return field_T

    def _load_scale(self, field_T: np.ndarray) -> float:
        return max(float(np.linalg.norm(field_T)), 1e-3) * max(self._max_moment, 1e-12)

    def _energy_solve(self, field_T: np.ndarray, tolerance: float | None,
                      max_steps: int | None) -> PlanarResult:
        """The exact-Hessian energy solve (_EnergyNewton) from the current state; on failure
        the state is left where it started."""
        t0 = time.perf_counter()
        m, d = self.model, self.data
        field_T = self._prepare(field_T)
        tol = self.built.preset.static_tolerance if tolerance is None else tolerance
        start = d.qpos.copy()
        mujoco.mj_fwdPosition(m, d)
        start_strain_J = measure.energies(self.built, d).strain_J
        # follow the branch from the last field: in one step, else in smaller ones; with cell
        # contact in steps of at most CONTACT_FIELD_STEP_T from the start (a jump from rest
        # into the close-packed states otherwise starts on every facing side's corners at once)
        origin = self._last_field.copy()
        first = 1
        if self.contact:
            first = max(1, math.ceil(float(np.linalg.norm(field_T - origin)) / CONTACT_FIELD_STEP_T - 1e-9))
        # a sub-step that fails is taken again from the last converged one in steps
        # CONTINUATION_STEPS[0] times shorter, while they are longer than
        # 1 / CONTINUATION_STEPS[-1] of the jump (CONTINUATION_FROM_LAST)
        iterations, indefinite, q, done, n = 0, 0, start, 0, first
        while True:  # n sub-steps of the jump, done of them reached
            # the rigid turn at the last field only (the intermediate ones are a path:
            # INTERMEDIATE_TURN)
            sol = self.energy_newton.solve(q, origin + (field_T - origin) * (done + 1) / n, tol,
                                           self._released, max_steps,
                                           turn=done + 1 == n or INTERMEDIATE_TURN)
            iterations += sol.iterations
            if sol.converged:
                indefinite += sol.indefinite_steps
                q, done = sol.q, done + 1
                if done == n:
                    break
                continue
            if n >= CONTINUATION_STEPS[-1]:
                break
            refine = CONTINUATION_STEPS[0]
            if not CONTINUATION_FROM_LAST:
                q, done, indefinite = start, 0, 0
            done, n = done * refine, n * refine  # the same field reached, in finer steps
        sol.iterations = iterations
        warnings: list[str] = []
        converged = bool(sol.converged and np.all(np.isfinite(sol.q)))
        if converged:
            d.qpos[:] = sol.q
        else:
            d.qpos[:] = start
            warnings.append(sol.reason or "the energy Newton solve did not converge")
        d.qvel[:] = 0.0
        mujoco.mj_forward(m, d)
        self._last_field = field_T.copy()
        # the finite-difference path's convention: force + J^T multipliers = 0
        self.multipliers = -sol.mu.copy() if converged else self.multipliers
        self._newton_residual = sol.stationarity_Nm / self._load_scale(field_T)
        if self.interaction is not None:
            self.interaction.apply(m, d)
        warnings = collect_warnings(d) + warnings
        if not state_is_finite(d):
            converged = False
            warnings.append("non-finite state after the energy Newton solve")
        # the branch ended: Newton from it met an unstable balance and left it, or (with the
        # interaction as an energy term) had to step on a Hessian that was not positive
        # definite (the start was past a limit point, e.g. ring-mixed's octagon at 1.8 mT: no
        # escape, the descent alone finds the close-packed state). The second sign is kept
        # to that model: on the packed lattice a 10 mT field step alone meets indefinite
        # steps without a limit point (it flagged -20 mT, and +20 mT with 5 mT sub-steps,
        # where the hinge jump and the state are those of the unflagged runs)
        indefinite_counts = self.energy_newton.interaction is not None and \
            self.energy_newton.interaction_model == "energy"
        branch_lost = (converged and (sol.escapes > 0 or (indefinite > 0 and indefinite_counts))
                       and start_strain_J >= AT_REST_J)
        return PlanarResult(field_T.copy(), converged, int(sol.iterations),
                            self._newton_residual if converged else math.inf, warnings,
                            time.perf_counter() - t0, "newton", branch_lost=branch_lost)

    def _relaxation_solve(self, field_T: np.ndarray, tolerance: float | None,
                          max_steps: int | None) -> PlanarResult:
        """MuJoCo's dynamic relaxation from the current state (the reference), with the
        magnetic interaction's wrenches refreshed as it goes."""
        t0 = time.perf_counter()
        field_T = self._prepare(field_T)
        max_steps = self.built.preset.static_max_steps if max_steps is None else max_steps
        relaxed = self._relax(field_T, max_steps, tolerance)
        self._last_field = field_T.copy()
        m, d = self.model, self.data
        d.qvel[:] = 0.0
        mujoco.mj_forward(m, d)
        if self.interaction is not None:
            self.interaction.apply(m, d)
        finite = state_is_finite(d)
        residual = self._residual(self._load_scale(field_T)) if finite else math.inf
        return PlanarResult(field_T.copy(), bool(relaxed.converged and finite), int(relaxed.steps),
                            residual, list(relaxed.warnings), time.perf_counter() - t0,
                            "relaxation")

    def _fallback_solve(
        self, field_T: np.ndarray, tolerance: float | None = None, max_steps: int | None = None
    ) -> PlanarResult:
        """The finite-difference Newton, continuation and relaxation path (module docstring)."""
        t0 = time.perf_counter()
        m, d = self.model, self.data
        preset = self.built.preset
        field_T = np.asarray(field_T, dtype=float)
        self.built.set_field(d, field_T)
        d.qvel[:] = 0.0
        d.xfrc_applied[:] = 0.0
        tol = preset.static_tolerance if tolerance is None else tolerance
        max_steps = preset.static_max_steps if max_steps is None else max_steps
        # the residual's scale: the field's load on one segment, floored at 1 mT's
        scale = max(float(np.linalg.norm(field_T)), 1e-3) * max(self._max_moment, 1e-12)
        reset_warnings(d)
        start = d.qpos.copy()
        verdict, iterations = self._continued_newton(field_T, scale, tol)
        self._last_field = field_T.copy()
        # the branch ended where Newton from the last equilibrium converged to an unstable
        # balance, or could not follow it and the new state made or broke cell contacts
        # (a failure of Newton alone is not, nor is leaving the unloaded rest state, where
        # every stop has its kink and Newton may first land on a spurious unstable balance)
        mujoco.mj_kinematics(m, d)
        start_contacts = self._contact_count(start)
        mujoco.mj_fwdPosition(m, d)
        start_strain_J = measure.energies(self.built, d).strain_J
        first_verdict = verdict
        method, converged, steps, warnings = "newton", verdict == "stable", iterations, []
        if not converged and verdict == "failed":
            # Newton lost its way (the stops' kinks): try once from the rest pose
            d.qpos[:] = m.qpos0
            d.qpos[self._root_slide_qpos] = start[self._root_slide_qpos]
            verdict, more = self._newton(scale, tol)
            iterations += more
            converged = verdict == "stable"
            method = "newton (from rest)"
        if not converged:
            d.qpos[:] = start
            if verdict == "unstable":
                d.qpos[self._hinge_qpos] += self._imperfection
            relaxed = self._relax(field_T, max_steps)
            method, converged, steps = "relaxation", relaxed.converged, iterations + relaxed.steps
            warnings = [w for w in relaxed.warnings if "did not converge" not in w]
            mujoco.mj_forward(m, d)
            if converged and state_is_finite(d):
                polished = d.qpos.copy()
                verdict, more = self._newton(scale, tol)
                steps += more
                if verdict == "stable":
                    method = "relaxation+newton"
                else:
                    d.qpos[:] = polished
        d.qvel[:] = 0.0
        mujoco.mj_forward(m, d)
        at_rest = start_strain_J < AT_REST_J
        branch_lost = not at_rest and (first_verdict == "unstable" or (
            first_verdict == "failed" and int(d.ncon) != start_contacts))
        if self.interaction is not None:
            self.interaction.apply(m, d)
        finite = state_is_finite(d)
        if not finite:
            residual = math.inf
        elif method == "relaxation":
            residual = self._residual(scale)
        else:  # the KKT balance (MuJoCo's soft closure would show its own 1 - impedance)
            residual = self._newton_residual
        warnings = collect_warnings(d) + warnings
        if not finite:
            converged = False
            warnings.append(f"non-finite state after {steps} steps")
        elif not converged:
            warnings.append(
                f"static solve did not converge in {steps} steps (tolerance {tol:.1e}, "
                f"force residual {residual:.2e})"
            )
        return PlanarResult(
            field_T.copy(),
            bool(converged),
            int(steps),
            residual,
            warnings,
            time.perf_counter() - t0,
            method,
            branch_lost=branch_lost,
        )

    def _residual(self, scale: float) -> float:
        """Largest net generalized force on the free dofs, constraint and contact forces
        included (MuJoCo's), relative to the field's load on one segment."""
        d = self.data
        f = d.qfrc_actuator + d.qfrc_spring - d.qfrc_bias + d.qfrc_constraint
        if self.interaction is not None:
            f = f + self.interaction.generalized_force(self.model, d)
        return float(np.max(np.abs(f[self.free]), initial=0.0)) / scale

    def _contact_count(self, qpos: np.ndarray) -> int:
        """Contacts MuJoCo's collision finds at ``qpos`` (the state is restored)."""
        m, d = self.model, self.data
        saved = d.qpos.copy()
        d.qpos[:] = qpos
        mujoco.mj_fwdPosition(m, d)
        count = int(d.ncon)
        d.qpos[:] = saved
        mujoco.mj_fwdPosition(m, d)
        return count

    def hinge_angles(self) -> np.ndarray:
        return self.data.qpos[self._hinge_qpos].copy()


def _merit(force: np.ndarray, gaps: np.ndarray, scale: float) -> float:
    return float(np.linalg.norm(force)) / scale + float(np.linalg.norm(gaps)) / GAP_SCALE_M


def _add_dof(model: mujoco.MjModel, data: mujoco.MjData, dof: int, amount: float) -> None:
    """qpos of a hinge or slide dof += amount (every dof here is a 1-dof joint)."""
    data.qpos[model.jnt_qposadr[model.dof_jntid[dof]]] += amount
