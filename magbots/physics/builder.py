"""Scene -> MjSpec -> MjModel. The chain and its joints are built here; each effect adds
itself from its own module, and only when the scene names it (SPEC.md section 3)."""

from __future__ import annotations

import math
import re

import mujoco
import numpy as np

from magbots.design import Cell, Structure
from magbots.errors import InputError
from magbots.materials import get_material
from magbots.physics import (
    buoyancy,
    cell_contact,
    fluid,
    gravity,
    joint_model,
    magnetic,
    substrate,
)
from magbots.physics.joint_model import ResolvedJoint, resolve_joint
from magbots.physics.model import BuiltModel, Segment, Spring
from magbots.presets import Preset, get_preset
from magbots.scene import Scene

HINGE_AXIS = (0.0, -1.0, 0.0)
#: a numeric element naming the magnetic-interaction effect in a compiled model
INTERACTION_MARKER = "magnetic_interaction"  # positive angle = counter-clockwise seen from -y (distal end up)

_INTEGRATORS = {
    "discrete": mujoco.mjtIntegrator.mjINT_DISCRETE,
    "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST,
    "implicit": mujoco.mjtIntegrator.mjINT_IMPLICIT,
    "Euler": mujoco.mjtIntegrator.mjINT_EULER,
    "RK4": mujoco.mjtIntegrator.mjINT_RK4,
}
_SOLVERS = {"Newton": mujoco.mjtSolver.mjSOL_NEWTON, "CG": mujoco.mjtSolver.mjSOL_CG,
            "PGS": mujoco.mjtSolver.mjSOL_PGS}


def segment_lengths(cell_length_m: float, n: int) -> np.ndarray:
    """n segments with half-length first and last ones: hinges at spacing L / (n - 1),
    which converges at second order (MUJOCO4.md)."""
    ds = cell_length_m / (n - 1)
    lengths = np.full(n, ds)
    lengths[0] = lengths[-1] = ds / 2.0
    return lengths


def cell_bending_stiffness(cell: Cell, structure: Structure) -> float:
    """EI of a cell of this structure (bilayer with the structure's film), N m^2."""
    return joint_model.cell_bending_stiffness(cell, structure.film)


def _configure_options(spec: mujoco.MjSpec, preset: Preset) -> None:
    opt = spec.option
    opt.timestep = preset.timestep_s
    opt.integrator = _INTEGRATORS[preset.integrator]
    opt.solver = _SOLVERS[preset.solver]
    opt.iterations = preset.iterations
    opt.gravity = [0.0, 0.0, 0.0]  # the gravity effect sets it
    # MuJoCo would silently reset diverged state to qpos0; we detect and report instead.
    opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_AUTORESET)


def build(scene: Scene, preset: Preset | str | None = None, max_field_T: float | None = None) -> BuiltModel:
    """Compile a scene. ``preset`` overrides the scene's own solver preset. ``max_field_T``
    (optional): the largest |B| the model will ever be given (e.g. an env's coil limit);
    segments whose magnetic stabilizer would switch on only above it get none (the
    dynamics under that bound are exactly the same, and each step is cheaper)."""
    if preset is None:
        preset = scene.preset
    if isinstance(preset, str):
        preset = get_preset(preset)
    structure = scene.structure

    spec = mujoco.MjSpec()
    spec.modelname = scene.name
    spec.compiler.degree = False
    spec.compiler.autolimits = True
    _configure_options(spec, preset)
    spec.visual.global_.offwidth = 1920
    spec.visual.global_.offheight = 1080

    resolved = resolve_joints(structure)
    if structure.closed:
        chain = _build_rings(spec, scene, preset, resolved)
    else:
        chain = _Chain(spec, scene, preset, resolved)
        chain.build()

    if scene.has("gravity"):
        gravity.add(spec)
    if scene.has("substrate"):
        if preset.floor_contact == "edges":
            substrate.add_points(spec, scene.arena, chain.edge_points)
        else:
            substrate.add(spec, scene.arena, chain.segment_geoms)
    if scene.has("cell-contact"):
        cell_contact.add(chain.segment_geoms, scene.arena)
        cell_contact.exclude(spec, getattr(chain, "contact_exclusions", []))
    added_mass = fluid.add(spec, chain.segment_geoms, scene.arena, preset.segments_per_cell,
                           structure.cells[0].length_m) if scene.has("fluid") else {}
    if scene.has("gravity") and (scene.has("buoyancy") or any(added_mass.values())):
        buoyancy.add(spec, chain.solid_masses(), scene.arena, added_mass, buoyant=scene.has("buoyancy"))
    if not (scene.has("substrate") or scene.has("cell-contact")):
        spec.option.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
    field_names = magnetic.add(spec, chain.magnetic_segments, scene.field.axes)
    if scene.has("magnetic-interaction"):  # computed from Python; the model records that it is on
        spec.add_numeric(name=INTERACTION_MARKER, data=[1.0])
    cell_of = {name: ci for name, ci, _, _ in chain.segment_records}
    stabilized = [s for s in chain.magnetic_segments if max_field_T is None
                  or _stabilizer_onset_estimate_T(scene, preset, s, cell_of[s.name]) < max_field_T]
    stabilizer_names = (
        magnetic.add_stabilizer(spec, stabilized, chain.pitch_paths,
                                preset.timestep_s, preset.magnetic_damping)
        if preset.magnetic_damping > 0.0 else []
    )

    model = spec.compile()
    segments = [
        Segment(model.body(name).id, cell, length, moment)
        for name, cell, length, moment in chain.segment_records
    ]
    cell_springs = [Spring(int(model.joint(n).dofadr[0]), k) for n, k in chain.cell_hinges]
    by_joint = lambda item: _joint_key(item[0])  # noqa: E731 ("j3_film" -> (0, 3))
    film_springs = [Spring(int(model.joint(n).dofadr[0]), k)
                    for n, k in sorted(chain.film_hinges, key=by_joint)]
    stops = [Spring(model.tendon(n).id, k, r) for n, k, r in sorted(chain.stops, key=by_joint)]
    field_actuators = {
        axis: np.array([model.actuator(n).id for n in names], dtype=int)
        for axis, names in field_names.items()
    }
    stabilizer_ids = np.array([model.actuator(n).id for n in stabilizer_names], dtype=int)
    stabilizer_bodies = [model.body(n.removesuffix("_field_damper")).id for n in stabilizer_names]
    moment_of = {s.body_id: float(np.linalg.norm(s.moment_body_Am2)) for s in segments}
    stabilizer_onset = magnetic.stabilizer_onset_T(
        model, stabilizer_bodies, [moment_of[b] for b in stabilizer_bodies], preset.timestep_s,
        preset.magnetic_damping_onset,
    )
    root_dofs = np.array([int(model.joint(n).dofadr[0]) for n in chain.root_joints], dtype=int)
    # pitch_matrix[i] . qvel = segment i's pitch rate (about HINGE_AXIS): the signed hinges on
    # its path from the root (the same sums as the stabilizer's tendons)
    pitch_matrix = np.zeros((len(segments), model.nv))
    pitch_paths = chain.pitch_paths  # a lattice's is a property that merges its rings'
    for i, seg in enumerate(segments):
        for joint, sign in pitch_paths[model.body(seg.body_id).name]:
            pitch_matrix[i, int(model.joint(joint).dofadr[0])] = sign
    closing = [Spring(model.tendon(n).id, k) for n, k in sorted(getattr(chain, "closing_films", []),
                                                                 key=by_joint)]
    interaction = None
    if scene.has("magnetic-interaction"):
        from magbots.physics import magnetic_interaction

        interaction = magnetic_interaction.MagneticInteraction.of(
            model, segments, structure.n_cells if structure.closed else 0)
    return BuiltModel(scene, preset, spec, model, segments, cell_springs, film_springs, stops,
                      field_actuators, root_dofs, stabilizer_actuators=stabilizer_ids,
                      stabilizer_onset_T=stabilizer_onset, pitch_matrix=pitch_matrix,
                      closing_springs=closing, interaction=interaction)


def resolve_joints(structure: Structure) -> list[ResolvedJoint]:
    """Each joint of ``structure`` resolved between the cells it joins (joint i: cells i
    and i + 1; a ring's last joint joins its last cell to the first)."""
    n_cells = structure.n_cells
    return [
        resolve_joint(j, structure.cells[i], structure.cells[(i + 1) % n_cells], structure.film,
                      structure.joint_model)
        for i, j in enumerate(structure.joints)
    ]


def _joint_key(name: str) -> tuple[int, int]:
    """(ring, joint) of a film hinge or stop name: "j3_film" -> (0, 3), "r2_j3_stop" -> (2, 3)."""
    match = re.match(r"(?:r(\d+)_)?j(\d+)_", name)
    if match is None:
        raise ValueError(f"not a joint element name: {name!r}")
    return int(match.group(1) or 0), int(match.group(2))


def _stabilizer_onset_estimate_T(scene: Scene, preset: Preset, seg: magnetic.MagneticSegment,
                                 cell_index: int) -> float:
    """|B| above which this segment's stabilizer would be on, before compiling:
    magnetic.onset_field_T with the segment's pitch inertia rho l W T (l^2 + T^2) / 12 (a
    box's, which a capsule segment is given too). ``cell_index`` counts ring by ring in a
    lattice, whose rings share the structure's cells."""
    cells = scene.structure.cells
    cell = cells[cell_index % len(cells)]
    rho = get_material(cell.material).density_kg_per_m3
    length, width, thick = seg.length_m, cell.width_m, cell.thickness_m
    inertia = rho * length * width * thick * (length**2 + thick**2) / 12.0
    moment = float(np.linalg.norm(seg.moment_body_Am2))
    return float(magnetic.onset_field_T(inertia, moment, preset.timestep_s, preset.magnetic_damping_onset))


class _Chain:
    """Adds the segment bodies, cell hinges, film hinges and joint stops of an open chain."""

    def __init__(self, spec: mujoco.MjSpec, scene: Scene, preset: Preset,
                 joints: list[ResolvedJoint]):
        self.spec, self.scene, self.preset, self.joints = spec, scene, preset, joints
        #: name prefix of every element ("" for a chain; "r3_" for ring 3 of a lattice)
        self.prefix = ""
        self.segment_records: list[tuple[str, int, float, np.ndarray]] = []
        self.segment_geoms: list[mujoco.MjsGeom] = []
        #: the floor's contact points under Preset.floor_contact = "edges" (else empty), each
        #: with the number of the segment geoms' contacts it stands for
        self.edge_points: list[tuple[mujoco.MjsGeom, int]] = []
        self.magnetic_segments: list[magnetic.MagneticSegment] = []
        self.cell_hinges: list[tuple[str, float]] = []
        self.film_hinges: list[tuple[str, float]] = []
        self.stops: list[tuple[str, float, tuple[float, float]]] = []
        self.root_joints: list[str] = []
        #: body name -> the hinges (name, sign) whose sum is the body's pitch about HINGE_AXIS
        self.pitch_paths: dict[str, list[tuple[str, float]]] = {}
        #: world x of each segment's left end in the flat chain (set by build)
        self._starts: list[list[float]] = []

    def build(self) -> None:
        """Bodies are nested from a root in the middle of the chain (the left end if the
        structure is clamped) towards both ends: half the tree depth of a chain rooted at
        one end, which makes MuJoCo's factorizations of the (dense) chain mass matrix and
        constraint Jacobians about 4x cheaper on the eight-cell chain."""
        middle = (self.scene.structure.n_cells // 2) * self.preset.segments_per_cell
        self._starts = self._segment_starts()
        self._nest(self.spec.worldbody, 0 if self.scene.arena.support == "clamped" else middle)

    def _nest(self, frame: mujoco.MjsBody, root_index: int) -> list[str]:
        """The traversal both chains and rings share: the segment ``root_index`` of the
        order (cell, segment) as a child of ``frame`` with the root joints, then each
        branch towards an end, every segment the child of its neighbour towards the root,
        joined by its hinge; the pitch paths follow the tree. Placement by
        :meth:`_root_placement` and :meth:`_child_placement`. Returns the hinges' names in
        the order they were added."""
        structure = self.scene.structure
        n = self.preset.segments_per_cell
        order = [(ci, si) for ci in range(structure.n_cells) for si in range(n)]
        ci, si = order[root_index]
        root = frame.add_body(name=f"{self.prefix}c{ci}s{si}", **self._root_placement(ci, si))
        self._add_root(root)
        self.pitch_paths[root.name] = [(f"{self.prefix}root_pitch", 1.0)] if self.root_joints else []
        self._add_segment(root, ci, si)
        hinges: list[str] = []
        for direction in (+1, -1):
            parent, (pci, psi) = root, order[root_index]
            k = root_index + direction
            while 0 <= k < len(order):
                ci, si = order[k]
                body = parent.add_body(name=f"{self.prefix}c{ci}s{si}",
                                       **self._child_placement((pci, psi), (ci, si)))
                left, right = ((pci, psi), (ci, si)) if direction > 0 else ((ci, si), (pci, psi))
                hinge = self._add_link(body, left, right, child_is_right=direction > 0)
                hinges.append(hinge)
                self.pitch_paths[body.name] = self.pitch_paths[parent.name] + [
                    (hinge, 1.0 if direction > 0 else -1.0)]
                self._add_segment(body, ci, si)
                parent, (pci, psi) = body, (ci, si)
                k += direction
        self.segment_records.sort(key=lambda r: (r[1], int(r[0].split("s")[-1])))
        return hinges

    def _root_placement(self, ci: int, si: int) -> dict:
        """The root body's placement in its frame (add_body keywords): the flat chain's
        segment start, on the floor if there is one."""
        z0 = self.scene.structure.cells[0].thickness_m / 2.0 if self.scene.has("substrate") else 0.0
        return {"pos": [self._starts[ci][si], 0.0, z0]}

    def _child_placement(self, parent: tuple[int, int], child: tuple[int, int]) -> dict:
        """A child body's placement in its parent (add_body keywords): along the flat chain."""
        (pci, psi), (ci, si) = parent, child
        return {"pos": [self._starts[ci][si] - self._starts[pci][psi], 0.0, 0.0]}

    def solid_masses(self) -> list[tuple[str, str, float]]:
        """(body name, material, mass kg) of every segment's solid box."""
        out = []
        for name, ci, length, _ in self.segment_records:
            cell = self.scene.structure.cells[ci]
            density = get_material(cell.material).density_kg_per_m3
            out.append((name, cell.material, density * length * cell.width_m * cell.thickness_m))
        return out

    def _segment_starts(self) -> list[list[float]]:
        """World x of each segment's proximal (left) end in the flat chain, left end at 0."""
        out, x = [], 0.0
        for ci, cell in enumerate(self.scene.structure.cells):
            row = []
            for length in segment_lengths(cell.length_m, self.preset.segments_per_cell):
                row.append(x)
                x += float(length)
            out.append(row)
            if ci < len(self.joints):
                x += self.joints[ci].gap_m
        return out

    def _add_link(self, child: mujoco.MjsBody, left: tuple[int, int], right: tuple[int, int],
                  child_is_right: bool) -> str:
        """The hinge between segments `left` and `right` (cell, segment), on the child body;
        returns its name. Angles keep one convention on both branches: positive = top side
        concave (so a left-branch hinge turns its child's pitch by -q)."""
        axis = list(HINGE_AXIS) if child_is_right else [-a for a in HINGE_AXIS]
        (lc, ls), (rc, _) = left, right
        left_length = float(segment_lengths(self.scene.structure.cells[lc].length_m,
                                            self.preset.segments_per_cell)[ls])
        if lc == rc:  # bending hinge inside a cell
            cell = self.scene.structure.cells[lc]
            ds = cell.length_m / (self.preset.segments_per_cell - 1)
            k = cell_bending_stiffness(cell, self.scene.structure) / ds
            name = f"{self.prefix}c{rc}s{right[1]}_bend"
            pos = [0.0, 0.0, 0.0] if child_is_right else [left_length, 0.0, 0.0]
            child.add_joint(name=name, type=mujoco.mjtJoint.mjJNT_HINGE, axis=axis, pos=pos,
                            stiffness=[k, 0.0, 0.0])
            self.cell_hinges.append((name, k))
            return name
        ji = lc
        rj = self.joints[ji]
        x = -rj.gap_m / 2.0 if child_is_right else left_length + rj.gap_m / 2.0
        name = f"{self.prefix}j{ji}_film"
        child.add_joint(name=name, type=mujoco.mjtJoint.mjJNT_HINGE, axis=axis,
                        pos=[x, 0.0, rj.hinge_z_m], stiffness=[rj.fold_stiffness_Nm_per_rad, 0.0, 0.0])
        self.film_hinges.append((name, rj.fold_stiffness_Nm_per_rad))
        stop = self.spec.add_tendon(name=f"{self.prefix}j{ji}_stop")
        stop.wrap_joint(name, 1.0)
        stop.stiffness[0] = rj.block_stiffness_Nm_per_rad
        stop.springlength[:] = list(rj.free_range_rad)
        self.stops.append((stop.name, rj.block_stiffness_Nm_per_rad, rj.free_range_rad))
        return name

    def _add_root(self, body: mujoco.MjsBody) -> None:
        if self.scene.arena.support == "clamped":
            return
        for name, jtype, axis in (
            ("root_x", mujoco.mjtJoint.mjJNT_SLIDE, [1.0, 0.0, 0.0]),
            ("root_z", mujoco.mjtJoint.mjJNT_SLIDE, [0.0, 0.0, 1.0]),
            ("root_pitch", mujoco.mjtJoint.mjJNT_HINGE, list(HINGE_AXIS)),
        ):
            name = self.prefix + name
            body.add_joint(name=name, type=jtype, axis=axis)
            self.root_joints.append(name)

    def _add_segment(self, body: mujoco.MjsBody, ci: int, si: int) -> None:
        cell = self.scene.structure.cells[ci]
        length = float(segment_lengths(cell.length_m, self.preset.segments_per_cell)[si])
        name = f"{self.prefix}c{ci}s{si}"
        density = get_material(cell.material).density_kg_per_m3
        geom = body.add_geom(
            name=f"{name}_geom",
            pos=[length / 2.0, 0.0, 0.0],
            contype=0,
            conaffinity=0,
            rgba=_cell_color(cell),
            **_segment_shape(self.scene.segment_shape, length, cell, density, body),
        )
        self.segment_geoms.append(geom)
        if self.preset.floor_contact == "edges" and self.scene.has("substrate"):
            last = si == self.preset.segments_per_cell - 1
            # per y-pair of box corners 2 contacts, per capsule end 1; an edge inside the
            # cell stands for both neighbours' (the chain's hinges lie on the edge lines)
            per_end = 2 if self.scene.segment_shape == "box" else 1
            for x in (0.0, length) if last else (0.0,):
                shared = 1 if (x == 0.0 and si == 0) or x > 0.0 else 2
                self.edge_points += [(g, per_end * shared) for g in
                                     _add_edge_points(body, name, x, cell, self.scene.segment_shape)]
        moment = np.zeros(3)
        if cell.magnetization is not None:
            mx, mz = cell.magnetization
            magnitude = cell.magnetization_A_per_m * length * cell.width_m * cell.thickness_m
            moment = magnitude * np.array([mx, 0.0, mz])
            self.magnetic_segments.append(magnetic.MagneticSegment(body, name, length, moment))
        self.segment_records.append((name, ci, length, moment))


def _segment_shape(shape: str, length: float, cell: Cell, density: float,
                   body: mujoco.MjsBody) -> dict:
    """The segment geom's type and size. A box is the cell's own piece (L x W x T; MuJoCo
    computes its mass and inertia from the density). A capsule has radius T / 2 and its
    cylinder spans the segment (the caps reach r past each end, into the neighbours); its
    body gets the box's mass and inertia explicitly, so the dynamics differ from the box
    only by where the floor touches it."""
    half = [length / 2.0, cell.width_m / 2.0, cell.thickness_m / 2.0]
    if shape == "box":
        return {"type": mujoco.mjtGeom.mjGEOM_BOX, "size": half, "density": density}
    if shape != "capsule":
        raise InputError("segment_shape", shape, '"box" or "capsule"')
    mass = density * length * cell.width_m * cell.thickness_m
    lx, ly, lz = length, cell.width_m, cell.thickness_m
    body.explicitinertial = True
    body.mass = mass
    body.ipos = [length / 2.0, 0.0, 0.0]
    body.iquat = [1.0, 0.0, 0.0, 0.0]
    body.inertia = [mass * (ly**2 + lz**2) / 12.0, mass * (lx**2 + lz**2) / 12.0,
                    mass * (lx**2 + ly**2) / 12.0]
    # capsule axis = local z: turn it onto the segment's x
    return {"type": mujoco.mjtGeom.mjGEOM_CAPSULE, "size": [cell.thickness_m / 2.0, length / 2.0, 0.0],
            "quat": [0.7071067811865476, 0.0, 0.7071067811865476, 0.0], "density": 0.0}


#: Radius of a box's edge point, as a fraction of the cell thickness T: the sphere sits
#: inside the corner (its lowest point is the corner when the segment lies flat), so a
#: segment tilted by phi touches r (1 - cos phi) <= 1e-3 T lower than its box would.
EDGE_POINT_RADIUS_FRACTION = 1e-3


def _add_edge_points(body: mujoco.MjsBody, name: str, x: float, cell: Cell,
                     shape: str) -> list[mujoco.MjsGeom]:
    """The floor's contact points on the edge line(s) at body-frame x (Preset.floor_contact
    = "edges"): in the y = 0 plane, where the planar chain's pair of corners at y = +/- W/2
    (or the capsule's end sphere) is. A box gets a tiny sphere inside its bottom and its top
    corner; a capsule one sphere of radius T/2 on its axis, i.e. the end sphere of the
    capsule. Massless, invisible (group 4, transparent); builder.py merges the edges that
    neighbouring segments of a cell share, so each sits on one of the two segments."""
    half_t = cell.thickness_m / 2.0
    if shape == "capsule":
        points = [(f"{name}_edge{x > 0:d}", half_t, 0.0)]
    else:
        r = EDGE_POINT_RADIUS_FRACTION * cell.thickness_m
        points = [(f"{name}_edge{x > 0:d}{tag}", r, z * (half_t - r)) for tag, z in (("b", -1.0), ("t", 1.0))]
    return [
        body.add_geom(name=gname, type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[radius, 0.0, 0.0],
                      pos=[x, 0.0, z], density=0.0, contype=0, conaffinity=0, group=4,
                      rgba=[0.0, 0.0, 0.0, 0.0])
        for gname, radius, z in points
    ]


def _cell_color(cell: Cell) -> list[float]:
    if cell.magnetization is None:
        return [0.85, 0.85, 0.8, 1.0]
    positive = cell.magnetization[0] + cell.magnetization[1] > 0
    return [0.8, 0.25, 0.2, 1.0] if positive else [0.2, 0.35, 0.8, 1.0]


# --- 2D structures: closed rings and lattices of rings (issue 10) ---------------------------

#: A planar structure's bodies hang from a static frame turned -90 degrees about world x: the
#: chain's own x-z plane (HINGE_AXIS -y) becomes the world x-y plane (hinges about +z).
PLANE_QUAT = (math.sqrt(0.5), -math.sqrt(0.5), 0.0, 0.0)
#: The loop closure: a site-based connect equality, stiff and critically damped
#: (MUJOCO4.md "Closed loops": gap ~1e-8 m, stable under discrete at 0.5-5 ms; MuJoCo's
#: default 0.02 s leaves a 0.5 mm gap).
CLOSURE_SOLREF = (1e-4, 1.0)
CLOSURE_SOLIMP = (0.95, 0.99, 1e-3, 0.5, 2.0)
#: The rest pose must close to within this (m); else the ring's joints do not close it.
CLOSURE_TOLERANCE_M = 1e-9


def _rotate_design(angle: float) -> list[float]:
    """Quaternion of a rotation by ``angle`` about HINGE_AXIS (positive: x turns towards z)."""
    return [math.cos(angle / 2.0), 0.0, -math.sin(angle / 2.0), 0.0]


def ring_size_m(scene: Scene, preset: Preset) -> float:
    """Outer-to-outer side of one ring at rest (m), from its rest pose."""
    return _Ring(mujoco.MjSpec(), scene, preset, resolve_joints(scene.structure), 0).outer_size_m


def _build_rings(spec: mujoco.MjSpec, scene: Scene, preset: Preset,
                 joints: list[ResolvedJoint]) -> _Rings:
    rings = _Rings(spec, scene, preset, joints)
    rings.build()
    return rings


class _Ring(_Chain):
    """One closed square ring in the x-y plane: the chain's segment bodies nested from a root
    in the middle of the traversal towards both ends, each child placed at its rest pose
    (corners turned by their rest angle, so every hinge angle is 0 at rest), the two ends
    joined by a site-based connect equality (the closing joint), and the closing joint's
    film spring and stop on fixed tendons over all the chain's hinges (its angle is minus
    their sum: the loop turns by 2 pi)."""

    def __init__(self, spec: mujoco.MjSpec, scene: Scene, preset: Preset,
                 joints: list[ResolvedJoint], index: int, offset_m: tuple[float, float] = (0.0, 0.0)):
        super().__init__(spec, scene, preset, joints)
        self.index = index
        self.prefix = f"r{index}_" if scene.structure.lattice is not None else ""
        self.offset_m = offset_m
        self.closing_films: list[tuple[str, float]] = []
        self.contact_exclusions: list[tuple[str, str]] = []
        self.poses = self._rest_poses()

    # rest geometry -----------------------------------------------------------------------
    def _rest_poses(self) -> dict[tuple[int, int], tuple[np.ndarray, float]]:
        """(cell, segment) -> (origin (x, z) in the design plane, heading) at rest. The
        traversal starts at cell 0's proximal end at the origin, heading +x; across joint i
        the centreline turns by its rest angle about the joint's hinge point."""
        structure = self.scene.structure
        n = self.preset.segments_per_cell
        out: dict[tuple[int, int], tuple[np.ndarray, float]] = {}
        p, phi = np.zeros(2), 0.0
        self.hinge_points: list[np.ndarray] = []
        for ci, cell in enumerate(structure.cells):
            for si, length in enumerate(segment_lengths(cell.length_m, n)):
                out[(ci, si)] = (p.copy(), phi)
                p = p + float(length) * _e(phi)
            rj = self.joints[ci]
            hinge = p + rj.gap_m / 2.0 * _e(phi) + rj.hinge_z_m * _n(phi)
            self.hinge_points.append(hinge)
            phi += structure.rest_turning_rad[ci]
            p = hinge + rj.gap_m / 2.0 * _e(phi) - rj.hinge_z_m * _n(phi)
        # closure at rest: the last joint's hinge point seen from cell 0's first segment
        rj = self.joints[-1]
        first = -rj.gap_m / 2.0 * _e(0.0) + rj.hinge_z_m * _n(0.0)
        self.rest_closure_gap_m = float(np.linalg.norm(self.hinge_points[-1] - first))
        if self.rest_closure_gap_m > CLOSURE_TOLERANCE_M or abs(phi - 2.0 * math.pi) > 1e-12:
            raise InputError(
                "structure.joints", self.scene.structure.n_cells,
                f"joints that close the ring at rest (its rest pose misses by "
                f"{self.rest_closure_gap_m * 1e3:.3g} mm; the sides must be alike: same joint "
                f"kinds, gaps and film sides on each side)")
        half_t = max(c.thickness_m for c in structure.cells) / 2.0
        box = []
        for (ci, si), (pos, heading) in out.items():
            length = float(segment_lengths(structure.cells[ci].length_m, n)[si])
            for a in (0.0, length):
                for b in (-half_t, half_t):
                    box.append(pos + a * _e(heading) + b * _n(heading))
        box = np.array(box)
        #: outer-to-outer extent of the ring at rest (m)
        self.outer_size_m = float(np.ptp(box[:, 0]))
        self.outer_min_m = box.min(axis=0)
        return out

    def corner_point(self, joint: int) -> np.ndarray:
        """Joint ``joint``'s hinge point at rest in the world plane (m)."""
        return np.asarray(self.offset_m) + self.hinge_points[joint]

    def corner_site(self, joint: int, tag: str, shift_m: np.ndarray | None = None) -> tuple[str, np.ndarray]:
        """A site at joint ``joint``'s hinge point plus ``shift_m`` (world plane, m; default
        none), on the last segment of the cell before it; returns its name and its rest
        position in the world plane (m)."""
        n = self.preset.segments_per_cell
        rj = self.joints[joint]
        length = float(segment_lengths(self.scene.structure.cells[joint].length_m, n)[-1])
        shift = np.zeros(2) if shift_m is None else np.asarray(shift_m, dtype=float)
        heading = self.poses[(joint, n - 1)][1]
        along, across = float(shift @ _e(heading)), float(shift @ _n(heading))
        name = f"{self.prefix}corner{joint}_{tag}"
        self.spec.body(f"{self.prefix}c{joint}s{n - 1}").add_site(
            name=name, pos=[length + rj.gap_m / 2.0 + along, 0.0, rj.hinge_z_m + across],
            size=[2e-4] * 3, group=5)
        return name, self.corner_point(joint) + shift

    def segments_near(self, point_m: np.ndarray, reach_m: float) -> list[str]:
        """Names of this ring's segments whose centreline passes within ``reach_m`` of
        ``point_m`` (world plane, m) at rest."""
        local = np.asarray(point_m) - np.asarray(self.offset_m)
        return [f"{self.prefix}c{ci}s{si}" for ci, si in self.poses
                if self._distance(ci, si, local) < reach_m]

    def build(self) -> None:
        """The chain's traversal (:meth:`_Chain._nest`, rooted in the middle) in a frame
        turned into the x-y plane at the ring's offset, each body at its rest pose; then
        the closing joint and the joints' contact exclusions."""
        frame = self.spec.worldbody.add_body(
            name=f"{self.prefix}plane", pos=[self.offset_m[0], self.offset_m[1], 0.0], quat=list(PLANE_QUAT))
        hinges = self._nest(frame, (self.scene.structure.n_cells // 2) * self.preset.segments_per_cell)
        self._close(hinges)
        self._exclude_joint_neighbours()

    def _root_placement(self, ci: int, si: int) -> dict:
        """The root at its rest pose in the design plane."""
        p, phi = self.poses[(ci, si)]
        return {"pos": [p[0], 0.0, p[1]], "quat": _rotate_design(phi)}

    def _child_placement(self, parent: tuple[int, int], child: tuple[int, int]) -> dict:
        """A child at its rest pose relative to its parent's."""
        (pp, pphi), (cp, cphi) = self.poses[parent], self.poses[child]
        d = cp - pp
        return {"pos": [float(d @ _e(pphi)), 0.0, float(d @ _n(pphi))], "quat": _rotate_design(cphi - pphi)}

    def _close(self, hinges: list[str]) -> None:
        """The closing joint (between the last cell and cell 0)."""
        structure = self.scene.structure
        n = self.preset.segments_per_cell
        last, ji = structure.n_cells - 1, structure.n_cells - 1
        rj = self.joints[ji]
        last_length = float(segment_lengths(structure.cells[last].length_m, n)[-1])
        a, b = f"{self.prefix}close_a", f"{self.prefix}close_b"
        self.spec.body(f"{self.prefix}c{last}s{n - 1}").add_site(
            name=a, pos=[last_length + rj.gap_m / 2.0, 0.0, rj.hinge_z_m], size=[2e-4] * 3, group=5)
        self.spec.body(f"{self.prefix}c0s0").add_site(
            name=b, pos=[-rj.gap_m / 2.0, 0.0, rj.hinge_z_m], size=[2e-4] * 3, group=5)
        eq = self.spec.add_equality(name=f"{self.prefix}closure")
        eq.type = mujoco.mjtEq.mjEQ_CONNECT
        eq.objtype = mujoco.mjtObj.mjOBJ_SITE
        eq.name1, eq.name2 = a, b
        eq.solref[:] = list(CLOSURE_SOLREF)
        eq.solimp[:] = list(CLOSURE_SOLIMP)
        film = self.spec.add_tendon(name=f"{self.prefix}j{ji}_close")
        stop = self.spec.add_tendon(name=f"{self.prefix}j{ji}_stop")
        for tendon in (film, stop):
            for h in hinges:  # the closing angle: minus the sum of all the chain's hinges
                tendon.wrap_joint(h, -1.0)
        film.stiffness[0] = rj.fold_stiffness_Nm_per_rad
        film.springlength[:] = [0.0, 0.0]
        stop.stiffness[0] = rj.block_stiffness_Nm_per_rad
        stop.springlength[:] = list(rj.free_range_rad)
        self.closing_films.append((film.name, rj.fold_stiffness_Nm_per_rad))
        self.stops.append((stop.name, rj.block_stiffness_Nm_per_rad, rj.free_range_rad))

    def _exclude_joint_neighbours(self) -> None:
        """No contact between the segments of two neighbouring cells that lie within one cell
        thickness of their joint at rest: at a square's corners the pivot on a film face
        leaves the cells' ends overlapping (outside films) or notched (inside films), which
        is the joint, not a collision. Cells that come together away from the joint (the
        close-packed states) still touch."""
        structure = self.scene.structure
        n = self.preset.segments_per_cell
        reach = joint_contact_reach_m(structure)
        for ji, hinge in enumerate(self.hinge_points):
            a, b = ji, (ji + 1) % structure.n_cells
            near_a = [si for si in range(n) if self._distance(a, si, hinge) < reach]
            near_b = [si for si in range(n) if self._distance(b, si, hinge) < reach]
            for sa in near_a:
                for sb in near_b:
                    self.contact_exclusions.append((f"{self.prefix}c{a}s{sa}", f"{self.prefix}c{b}s{sb}"))

    def _distance(self, ci: int, si: int, point: np.ndarray) -> float:
        """Distance (m) from ``point`` to segment (ci, si)'s centreline at rest."""
        p, phi = self.poses[(ci, si)]
        cell_length = self.scene.structure.cells[ci].length_m
        length = float(segment_lengths(cell_length, self.preset.segments_per_cell)[si])
        t = float(np.clip((point - p) @ _e(phi), 0.0, length))
        return float(np.linalg.norm(p + t * _e(phi) - point))

    def _add_root(self, body: mujoco.MjsBody) -> None:
        """A ring floats in its plane: two slides and a turn about the plane's normal."""
        for name, jtype, axis in (
            ("root_x", mujoco.mjtJoint.mjJNT_SLIDE, [1.0, 0.0, 0.0]),
            ("root_z", mujoco.mjtJoint.mjJNT_SLIDE, [0.0, 0.0, 1.0]),
            ("root_pitch", mujoco.mjtJoint.mjJNT_HINGE, list(HINGE_AXIS)),
        ):
            body.add_joint(name=self.prefix + name, type=jtype, axis=axis)
            self.root_joints.append(self.prefix + name)


class _Rings:
    """All the rings of a 2D structure (one, or a lattice's grid), with the records the
    builder reads from a chain, concatenated; cells are numbered ring by ring."""

    def __init__(self, spec: mujoco.MjSpec, scene: Scene, preset: Preset, joints: list[ResolvedJoint]):
        self.spec, self.scene, self.preset, self.joints = spec, scene, preset, joints
        self.rings: list[_Ring] = []
        self.bridge_hinges: list[tuple[str, float]] = []
        self.link_exclusions: list[tuple[str, str]] = []

    def build(self) -> None:
        lattice = self.scene.structure.lattice
        if lattice is None:
            ring = _Ring(self.spec, self.scene, self.preset, self.joints, 0)
            ring.build()
            self.rings = [ring]
            return
        probe = _Ring(mujoco.MjSpec(), self.scene, self.preset, self.joints, 0)
        pitch = lattice_pitch_m(probe.outer_size_m, lattice.spacing, lattice.ring_gap_m)
        for r in range(lattice.rows):
            for c in range(lattice.cols):
                ring = _Ring(self.spec, self.scene, self.preset, self.joints, r * lattice.cols + c,
                             (c * pitch, r * pitch))
                ring.build()
                self.rings.append(ring)
        self.bridge_hinges, self.link_exclusions = lattice_links(self.spec, self.rings, lattice)

    def _concat(self, attr: str) -> list:
        return [item for ring in self.rings for item in getattr(ring, attr)]

    @property
    def segment_records(self) -> list:
        n = self.scene.structure.n_cells
        return [(name, ring.index * n + ci, length, moment)
                for ring in self.rings for name, ci, length, moment in ring.segment_records]

    segment_geoms = property(lambda self: self._concat("segment_geoms"))
    magnetic_segments = property(lambda self: self._concat("magnetic_segments"))
    cell_hinges = property(lambda self: self._concat("cell_hinges"))
    film_hinges = property(lambda self: self._concat("film_hinges") + self.bridge_hinges)
    stops = property(lambda self: self._concat("stops"))
    root_joints = property(lambda self: self._concat("root_joints"))
    closing_films = property(lambda self: self._concat("closing_films"))
    contact_exclusions = property(lambda self: self._concat("contact_exclusions") + self.link_exclusions)

    @property
    def pitch_paths(self) -> dict[str, list[tuple[str, float]]]:
        return {k: v for ring in self.rings for k, v in ring.pitch_paths.items()}

    def solid_masses(self) -> list[tuple[str, str, float]]:
        return [m for ring in self.rings for m in ring.solid_masses()]


def lattice_pitch_m(ring_size_m: float, spacing: str, ring_gap_m: float = 0.0) -> float:
    """Centre-to-centre distance of neighbouring rings: their outer size plus the ring gap
    (packed: the facing outer faces ``ring_gap_m`` apart) or twice it (spaced: "placed at
    intervals of its own size")."""
    return ring_size_m + ring_gap_m if spacing == "packed" else 2.0 * ring_size_m


def lattice_links(spec: mujoco.MjSpec, rings: list[_Ring], lattice
                  ) -> tuple[list[tuple[str, float]], list[tuple[str, str]]]:
    """Join neighbouring rings at their facing corners (the corner joints' hinge points).
    "packed": the facing corner points lie ``lattice.ring_gap_m`` apart at rest (0: they
    coincide) and are pinned by connect equalities at the centroid of the corner points
    that meet there (two rings, or four; the rings' films bonded there). "spaced": a
    straight non-magnetic bar of the cells' cross-section spans the gap, hinged on the first
    ring's corner with the film fold stiffness and pinned by a connect equality to the
    second's. Returns the bar hinges' (name, stiffness), which count as film springs, and a
    packed lattice's bond exclusions: no cell contact between segments of different rings
    within JOINT_CONTACT_REACH cell thicknesses of the corner point where they are bonded
    (the bond is a joint, as _Ring._exclude_joint_neighbours reads a ring's own corners:
    pivoting on it, the cells' ends there touch at first order in the turn, and a contact
    there only restates the pin)."""
    p = rings[0].scene.structure.cells_per_side or 1
    br, tr, tl, bl = p - 1, 2 * p - 1, 3 * p - 1, 4 * p - 1
    pairs = []
    for r in range(lattice.rows):
        for c in range(lattice.cols):
            a = rings[r * lattice.cols + c]
            if c + 1 < lattice.cols:
                b = rings[r * lattice.cols + c + 1]
                pairs += [(a, br, b, bl, (1.0, 0.0)), (a, tr, b, tl, (1.0, 0.0))]
            if r + 1 < lattice.rows:
                b = rings[(r + 1) * lattice.cols + c]
                pairs += [(a, tl, b, bl, (0.0, 1.0)), (a, tr, b, br, (0.0, 1.0))]
    hinges: list[tuple[str, float]] = []
    exclusions: list[tuple[str, str]] = []
    if lattice.spacing == "packed":  # one pin per shared point: where four rings meet, three
        parent: dict[tuple[int, int], tuple[int, int]] = {}  # links (a cycle would be redundant)

        def root(node: tuple[int, int]) -> tuple[int, int]:
            while parent.get(node, node) != node:
                node = parent[node]
            return node

        kept = []
        for a, ja, b, jb, direction in pairs:
            ra, rb = root((a.index, ja)), root((b.index, jb))
            if ra != rb:
                parent[ra] = rb
                kept.append((a, ja, b, jb, direction))
        groups: dict[tuple[int, int], set[tuple[int, int]]] = {}
        for a, ja, b, jb, _ in pairs:
            for node in ((a.index, ja), (b.index, jb)):
                groups.setdefault(root(node), set()).add(node)
        # every bond of a meeting point sits at the centroid of its rings' corner points, so
        # that up to four rings turn about one point, as at zero gap (bonds at the middle of
        # each pair would chain the rings through 0.1 mm levers: a soft shear mode)
        centre = {key: np.mean([rings[r].corner_point(j) for r, j in nodes], axis=0)
                  for key, nodes in groups.items()}
        pairs = kept
        exclusions = [] if lattice.bond_contact else _bond_exclusions(rings, groups.values())
    for k, (a, ja, b, jb, direction) in enumerate(pairs):
        if lattice.spacing == "spaced":
            sa, pa = a.corner_site(ja, f"link{k}")
            sb, pb = b.corner_site(jb, f"link{k}")
            sa, hinge = _bridge(spec, a, ja, pa, pb, k)
            hinges.append(hinge)
        else:
            pa, pb = a.corner_point(ja), b.corner_point(jb)
            miss = float(np.linalg.norm(pb - pa - lattice.ring_gap_m * np.asarray(direction)))
            if miss > CLOSURE_TOLERANCE_M:
                raise InputError("structure.lattice.spacing", "packed",
                                 f"rings whose corners meet (their facing corners miss by "
                                 f"{miss * 1e3:.3g} mm; packed rings need outside films)")
            bond = centre[root((a.index, ja))]
            sa, _ = a.corner_site(ja, f"link{k}", bond - pa)
            sb, _ = b.corner_site(jb, f"link{k}", bond - pb)
        eq = spec.add_equality(name=f"link{k}")
        eq.type = mujoco.mjtEq.mjEQ_CONNECT
        eq.objtype = mujoco.mjtObj.mjOBJ_SITE
        eq.name1, eq.name2 = sa, sb
        eq.solref[:] = list(CLOSURE_SOLREF)
        eq.solimp[:] = list(CLOSURE_SOLIMP)
    return hinges, exclusions


#: No cell contact between segments within this many cell thicknesses of a joint's hinge
#: point: a ring's own joints (_Ring._exclude_joint_neighbours) and a packed lattice's bonds
#: (_bond_exclusions), which act as joints.
JOINT_CONTACT_REACH = 1.5


def joint_contact_reach_m(structure: Structure) -> float:
    """JOINT_CONTACT_REACH in metres: that many of the thickest cell's thickness."""
    return JOINT_CONTACT_REACH * max(c.thickness_m for c in structure.cells)


def _bond_exclusions(rings: list[_Ring], groups) -> list[tuple[str, str]]:
    """Segment pairs of different rings near one bond point (each group: the (ring, corner
    joint) nodes bonded together there, up to four rings)."""
    reach = joint_contact_reach_m(rings[0].scene.structure)
    out: list[tuple[str, str]] = []
    for group in groups:
        nodes = sorted(group)
        near = {node: rings[node[0]].segments_near(rings[node[0]].corner_point(node[1]), reach)
                for node in nodes}
        for i, u in enumerate(nodes):
            for v in nodes[i + 1:]:
                if u[0] != v[0]:
                    out += [(x, y) for x in near[u] for y in near[v]]
    return out


def _bridge(spec: mujoco.MjSpec, ring: _Ring, joint: int, start: np.ndarray, end: np.ndarray,
            k: int) -> tuple[str, tuple[str, float]]:
    """A spaced lattice's bar from ``start`` to ``end`` (world plane, m), a child of the
    corner segment of ``ring`` before ``joint``; returns its far-end site and hinge."""
    n = ring.preset.segments_per_cell
    structure = ring.scene.structure
    cell = structure.cells[joint]
    rj = ring.joints[joint]
    length_last = float(segment_lengths(cell.length_m, n)[-1])
    heading = ring.poses[(joint, n - 1)][1]
    direction = end - start
    span = float(np.linalg.norm(direction))
    angle = math.atan2(direction[1], direction[0]) - heading
    parent = spec.body(f"{ring.prefix}c{joint}s{n - 1}")
    body = parent.add_body(name=f"bridge{k}", pos=[length_last + rj.gap_m / 2.0, 0.0, rj.hinge_z_m],
                           quat=_rotate_design(angle))
    hinge = f"{ring.prefix}j{100 + k}_film"
    body.add_joint(name=hinge, type=mujoco.mjtJoint.mjJNT_HINGE, axis=list(HINGE_AXIS),
                   stiffness=[rj.fold_stiffness_Nm_per_rad, 0.0, 0.0])
    body.add_geom(name=f"bridge{k}_geom", type=mujoco.mjtGeom.mjGEOM_BOX,
                  size=[span / 2.0, cell.width_m / 2.0, cell.thickness_m / 2.0], pos=[span / 2.0, 0.0, 0.0],
                  density=get_material("pdms-15").density_kg_per_m3, contype=0, conaffinity=0,
                  rgba=[0.85, 0.85, 0.8, 1.0])
    site = f"bridge{k}_end"
    body.add_site(name=site, pos=[span, 0.0, 0.0], size=[2e-4] * 3, group=5)
    return site, (hinge, rj.fold_stiffness_Nm_per_rad)


def _e(phi: float) -> np.ndarray:
    return np.array([math.cos(phi), math.sin(phi)])


def _n(phi: float) -> np.ndarray:
    return np.array([-math.sin(phi), math.cos(phi)])
