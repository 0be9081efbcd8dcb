"""Scene -> MjSpec -> MjModel. The chain and its joints are built here; each effect adds
itself from its own module, and only when the scene names it (SPEC.md section 3)."""

from __future__ import annotations

import mujoco
import numpy as np

from magbots.physics import buoyancy, cell_contact, fluid, gravity, joint_model, magnetic, substrate
from magbots.physics.joint_model import ResolvedJoint, resolve_joint
from magbots.physics.model import BuiltModel, Segment, Spring
from magbots.design import Cell, Structure
from magbots.errors import InputError
from magbots.materials import get_material
from magbots.presets import Preset, get_preset
from magbots.scene import Scene

HINGE_AXIS = (0.0, -1.0, 0.0)  # positive angle = counter-clockwise seen from -y (distal end up)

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
    if structure.closed:
        raise InputError("structure.closed", True, "false: closed rings are not built in this version")

    spec = mujoco.MjSpec()
    spec.modelname = scene.name
    spec.compiler.degree = False
    spec.compiler.autolimits = True
    _configure_options(spec, preset)
    spec.visual.global_.offwidth = 1920
    spec.visual.global_.offheight = 1080

    resolved = [
        resolve_joint(j, structure.cells[i], structure.cells[i + 1], structure.film)
        for i, j in enumerate(structure.joints)
    ]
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
        cell_contact.add(chain.segment_geoms)
    added_mass = fluid.add(spec, chain.segment_geoms, scene.arena, preset.segments_per_cell,
                           structure.cells[0].length_m) if scene.has("fluid") else {}
    if scene.has("gravity") and (scene.has("buoyancy") or any(added_mass.values())):
        buoyancy.add(spec, chain.solid_masses(), scene.arena, added_mass, buoyant=scene.has("buoyancy"))
    if not (scene.has("substrate") or scene.has("cell-contact")):
        spec.option.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
    field_names = magnetic.add(spec, chain.magnetic_segments, scene.field.axes)
    stabilized = [s for s in chain.magnetic_segments
                  if max_field_T is None or chain.stabilizer_onset_estimate_T(s) < max_field_T]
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
    by_joint = lambda item: int(item[0][1:].split("_")[0])  # noqa: E731 ("j3_film" -> 3)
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
    for i, seg in enumerate(segments):
        for joint, sign in chain.pitch_paths[model.body(seg.body_id).name]:
            pitch_matrix[i, int(model.joint(joint).dofadr[0])] = sign
    return BuiltModel(scene, preset, spec, model, segments, cell_springs, film_springs, stops,
                      field_actuators, root_dofs, stabilizer_actuators=stabilizer_ids,
                      stabilizer_onset_T=stabilizer_onset, pitch_matrix=pitch_matrix)


class _Chain:
    """Adds the segment bodies, cell hinges, film hinges and joint stops of an open chain."""

    def __init__(self, spec: mujoco.MjSpec, scene: Scene, preset: Preset,
                 joints: list[ResolvedJoint]):
        self.spec, self.scene, self.preset, self.joints = spec, scene, preset, joints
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

    def build(self) -> None:
        """Bodies are nested from a root in the middle of the chain (the left end if the
        structure is clamped) towards both ends: half the tree depth of a chain rooted at
        one end, which makes MuJoCo's factorizations of the (dense) chain mass matrix and
        constraint Jacobians about 4x cheaper on the eight-cell chain."""
        structure = self.scene.structure
        n = self.preset.segments_per_cell
        starts = self._segment_starts()
        order = [(ci, si) for ci in range(structure.n_cells) for si in range(n)]
        root_index = 0 if self.scene.arena.support == "clamped" else (structure.n_cells // 2) * n
        z0 = structure.cells[0].thickness_m / 2.0 if self.scene.has("substrate") else 0.0
        ci, si = order[root_index]
        root = self.spec.worldbody.add_body(name=f"c{ci}s{si}", pos=[starts[ci][si], 0.0, z0])
        self._add_root(root)
        self.pitch_paths[root.name] = [("root_pitch", 1.0)] if self.root_joints else []
        self._add_segment(root, ci, si)
        for direction in (+1, -1):
            parent, (pci, psi) = root, order[root_index]
            k = root_index + direction
            while 0 <= k < len(order):
                ci, si = order[k]
                body = parent.add_body(name=f"c{ci}s{si}", pos=[starts[ci][si] - starts[pci][psi], 0.0, 0.0])
                left, right = ((pci, psi), (ci, si)) if direction > 0 else ((ci, si), (pci, psi))
                hinge = self._add_link(body, left, right, child_is_right=direction > 0)
                self.pitch_paths[body.name] = self.pitch_paths[parent.name] + [
                    (hinge, 1.0 if direction > 0 else -1.0)]
                self._add_segment(body, ci, si)
                parent, (pci, psi) = body, (ci, si)
                k += direction
        self.segment_records.sort(key=lambda r: (r[1], int(r[0].split("s")[1])))

    def stabilizer_onset_estimate_T(self, seg: magnetic.MagneticSegment) -> float:
        """|B| above which this segment's stabilizer would be on, before compiling: the
        formula of magnetic.stabilizer_onset_T with the segment's pitch inertia
        rho l W T (l^2 + T^2) / 12 (a box's, which a capsule segment is given too)."""
        ci = int(seg.name[1:].split("s")[0])
        cell = self.scene.structure.cells[ci]
        rho = get_material(cell.material).density_kg_per_m3
        length, width, thick = seg.length_m, cell.width_m, cell.thickness_m
        inertia = rho * length * width * thick * (length**2 + thick**2) / 12.0
        moment = float(np.linalg.norm(seg.moment_body_Am2))
        onset, h = self.preset.magnetic_damping_onset, self.preset.timestep_s
        return onset**2 * inertia / (h**2 * moment)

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
            name = f"c{rc}s{right[1]}_bend"
            pos = [0.0, 0.0, 0.0] if child_is_right else [left_length, 0.0, 0.0]
            child.add_joint(name=name, type=mujoco.mjtJoint.mjJNT_HINGE, axis=axis, pos=pos,
                            stiffness=[k, 0.0, 0.0])
            self.cell_hinges.append((name, k))
            return name
        ji = lc
        rj = self.joints[ji]
        x = -rj.gap_m / 2.0 if child_is_right else left_length + rj.gap_m / 2.0
        name = f"j{ji}_film"
        child.add_joint(name=name, type=mujoco.mjtJoint.mjJNT_HINGE, axis=axis,
                        pos=[x, 0.0, rj.hinge_z_m], stiffness=[rj.fold_stiffness_Nm_per_rad, 0.0, 0.0])
        self.film_hinges.append((name, rj.fold_stiffness_Nm_per_rad))
        stop = self.spec.add_tendon(name=f"j{ji}_stop")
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
            body.add_joint(name=name, type=jtype, axis=axis)
            self.root_joints.append(name)

    def _add_segment(self, body: mujoco.MjsBody, ci: int, si: int) -> None:
        cell = self.scene.structure.cells[ci]
        length = float(segment_lengths(cell.length_m, self.preset.segments_per_cell)[si])
        name = f"c{ci}s{si}"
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
