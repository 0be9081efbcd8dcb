"""The compiled model with everything downstream needs, looked up by name once."""

from __future__ import annotations

from dataclasses import dataclass, field

import mujoco
import numpy as np

from magbots.presets import Preset
from magbots.scene import Scene


@dataclass(frozen=True)
class Segment:
    """One rigid segment of a cell.

    Attributes:
        body_id: MuJoCo body id; the body frame sits on the cell centerline at the
            segment's proximal end, x along the segment.
        cell: index of the cell it belongs to.
        length_m: segment length.
        moment_body_Am2: magnetic moment in the body frame (3,), zeros if non-magnetic.
    """

    body_id: int
    cell: int
    length_m: float
    moment_body_Am2: np.ndarray


@dataclass(frozen=True)
class Spring:
    """A linear rotational spring on one hinge dof, or a dead-band stop on a tendon."""

    index: int  # dof address (hinge) or tendon id (stop)
    stiffness_Nm_per_rad: float
    free_range_rad: tuple[float, float] = (0.0, 0.0)


@dataclass
class BuiltModel:
    """A scene compiled to MuJoCo, with named ids and the springs' energy bookkeeping.

    ``field_actuators[axis]`` are (actuator ids, shape (n,)) whose ctrl is the field
    component B_axis in tesla: set them all with :meth:`set_field`.
    """

    scene: Scene
    preset: Preset
    spec: mujoco.MjSpec
    model: mujoco.MjModel
    segments: list[Segment]
    cell_springs: list[Spring]  # hinges inside cells (bending)
    film_springs: list[Spring]  # joint hinges (film)
    stops: list[Spring]  # tendon stops beyond each joint's free range (cells pressing)
    field_actuators: dict[str, np.ndarray]
    root_dofs: np.ndarray  # dof addresses of the root's planar joints (empty if clamped)
    axis_index: dict[str, int] = field(default_factory=lambda: {"x": 0, "y": 1, "z": 2})
    #: damper actuators on the segments' pitch tendons (magnetic.add_stabilizer), and the |B|
    #: above which each is on (ctrl = |B| there, else 0)
    stabilizer_actuators: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))
    stabilizer_onset_T: np.ndarray = field(default_factory=lambda: np.zeros(0))
    #: (n_segments, nv): row i maps joint velocities to segment i's pitch rate about the
    #: hinge axis (0, -1, 0); its pitch is row i . qpos of the hinges (the chain is built flat)
    pitch_matrix: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    #: closed rings: the closing joints' film springs, on fixed tendons (index = tendon id)
    closing_springs: list[Spring] = field(default_factory=list)
    #: the "magnetic-interaction" effect (magbots.physics.magnetic_interaction), or None
    interaction: object | None = None
    #: caches of magbots.measure_2d, filled on first use (read them through it): an MjData at
    #: the rest pose (rest_data) and the rest area (area_ratio's denominator, m^2)
    rest_data_cache: mujoco.MjData | None = field(default=None, repr=False, compare=False)
    rest_area_cache_m2: float | None = field(default=None, repr=False, compare=False)

    @property
    def hinge_dofs(self) -> np.ndarray:
        return np.array(sorted(s.index for s in self.cell_springs + self.film_springs), dtype=int)

    def set_field(self, data: mujoco.MjData, field_T: np.ndarray) -> None:
        """Write a uniform field (3-vector, tesla, world frame) into the actuators' ctrl.
        Components along axes the model does not carry must be zero. The magnetic
        stabilizer's dampers (if any) get |B| where |B| is over their onset, else 0."""
        field_T = np.asarray(field_T, dtype=float)
        self.set_stabilizer(data, float(np.linalg.norm(field_T)))
        for axis, idx in self.axis_index.items():
            value = field_T[idx]
            if axis in self.field_actuators:
                data.ctrl[self.field_actuators[axis]] = value
            elif value != 0.0:
                raise ValueError(
                    f"field component B{axis} = {value!r} T but scene {self.scene.name!r} carries "
                    f"only the axes {', '.join(self.field_actuators)}"
                )

    def set_stabilizer(self, data: mujoco.MjData, field_magnitude_T: float) -> None:
        """The magnetic stabilizer's dampers (if any): ctrl = |B| (T) where |B| is over their
        onset, else 0. :meth:`set_field` calls it; so must anything that writes the field
        actuators' ctrl itself (the envs)."""
        if len(self.stabilizer_actuators):
            data.ctrl[self.stabilizer_actuators] = np.where(
                field_magnitude_T > self.stabilizer_onset_T, field_magnitude_T, 0.0)

    def field_of(self, data: mujoco.MjData) -> np.ndarray:
        """The field currently applied (3-vector, tesla)."""
        out = np.zeros(3)
        for axis, idx in self.field_actuators.items():
            if len(idx):
                out[self.axis_index[axis]] = data.ctrl[idx[0]]
        return out
