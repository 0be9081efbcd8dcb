"""The validated description of a structure: cells, joints, the film, chains and rings.

Conventions (fixed once for the whole package):
- SI units inside; a cell frame has x along the cell's length and z normal to its faces
  (the +z face is the "top" face, where a "+" film lies).
- 1D structures lie along world +x in the x-z plane, z up; joint angles are positive
  counter-clockwise seen from -y (the distal cell turns upward), so a positive angle at a
  joint makes the top side concave.
- A film on side s = +1 (top) or -1 (bottom) makes the fold that puts the film on the
  concave side the easy one (the cells pivot about the film, see SPEC.md section 1):
  the easy direction of a joint is sign(q) = s.
- 2D structures (closed rings, lattices of rings) lie in the world x-y plane, hinges about
  +z. A ring is the same chain of cells stood on edge: traversed counter-clockwise seen
  from +z, a cell's x runs along the traversal, its "top" (+z cell face) is the ring's
  inner face (the left of the traversal) and its width is out of the plane. So side +1 is a
  film on the inside, -1 on the outside, and a positive joint angle turns the ring to the
  left (counter-clockwise). A joint's angle q is measured from its rest turning
  (``Structure.rest_turning_rad``: pi/2 at the corners of a square ring, 0 elsewhere).
"""

from __future__ import annotations

import math
import re
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Literal

from magbots.errors import InputError
from magbots.materials import get_material

#: The joint model a structure's joints take their defaults from unless it names another:
#: "fe", assets/joints.toml, derived from the FE reference (magbots.physics.joint_model).
DEFAULT_JOINT_MODEL = "fe"

JointKind = Literal["S", "A"]

_MAGNETIZATION_WORDS: dict[str, tuple[float, float] | None] = {
    "+x": (1.0, 0.0),
    "-x": (-1.0, 0.0),
    "+z": (0.0, 1.0),
    "-z": (0.0, -1.0),
    "none": None,
}


def _positive(name: str, value: float) -> float:
    if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
        raise InputError(name, value, "a finite number > 0")
    return float(value)


@dataclass(frozen=True)
class Cell:
    """One elastomer block.

    Attributes:
        material: a key of ``assets/materials.toml``.
        length_m, width_m, thickness_m: L, W, T_c (m).
        magnetization: unit direction of the remanent magnetization in the cell frame as
            (x, z) components, or None for a non-magnetic cell. Its magnitude is the
            material's ``magnetization_A_per_m``.
    """

    material: str = "magnetic-pdms-20"
    length_m: float = 15e-3
    width_m: float = 7e-3
    thickness_m: float = 2e-3
    magnetization: tuple[float, float] | None = (1.0, 0.0)

    def __post_init__(self) -> None:
        _positive("cell.length_m", self.length_m)
        _positive("cell.width_m", self.width_m)
        _positive("cell.thickness_m", self.thickness_m)
        mat = get_material(self.material)
        if self.magnetization is not None:
            mx, mz = self.magnetization
            norm = math.hypot(mx, mz)
            if not (math.isfinite(norm) and abs(norm - 1.0) < 1e-9):
                raise InputError("cell.magnetization", self.magnetization, "a unit (x, z) vector")
            if mat.magnetization_A_per_m == 0.0:
                raise InputError(
                    "cell.magnetization",
                    self.magnetization,
                    f"none: material {self.material!r} is not magnetic",
                )

    @property
    def volume_m3(self) -> float:
        return self.length_m * self.width_m * self.thickness_m

    @property
    def magnetization_A_per_m(self) -> float:
        return (
            0.0 if self.magnetization is None else get_material(self.material).magnetization_A_per_m
        )

    @property
    def moment_Am2(self) -> float:
        """|m| = M V of the whole cell (A m^2)."""
        return self.magnetization_A_per_m * self.volume_m3


@dataclass(frozen=True)
class Film:
    """The soft film that bonds the cells, spin-coated on one face (SPEC.md section 1)."""

    material: str = "ecoflex-00-30"
    thickness_m: float = 0.3e-3

    def __post_init__(self) -> None:
        _positive("film.thickness_m", self.thickness_m)
        get_material(self.material)


@dataclass(frozen=True)
class Joint:
    """A film joint between two cells.

    Attributes:
        kind: "S" (symmetric: a gap, folds either way within the gap's geometric range) or
            "A" (asymmetric: the cells touch, folding against the film side is blocked).
        side: +1 if the film is on the top (+z) face at this joint, -1 if on the bottom.
        gap_m: the S joint's gap between the cells (m); None takes the joint model's
            default; must be None or 0 for an A joint.
        fold_stiffness_Nm_per_rad: override of the film hinge stiffness (None: the joint
            model's default for the kind).
        block_stiffness_Nm_per_rad: override of the stiffness beyond the free range.
    """

    kind: JointKind
    side: int
    gap_m: float | None = None
    fold_stiffness_Nm_per_rad: float | None = None
    block_stiffness_Nm_per_rad: float | None = None

    def __post_init__(self) -> None:
        if self.kind not in ("S", "A"):
            raise InputError("joint.kind", self.kind, '"S" or "A"')
        if self.side not in (1, -1):
            raise InputError("joint.side", self.side, "+1 (film on top) or -1 (film on bottom)")
        if self.kind == "A" and self.gap_m not in (None, 0, 0.0):
            raise InputError("joint.gap_m", self.gap_m, "none or 0 for an asymmetric joint")
        if self.kind == "S" and self.gap_m is not None:
            _positive("joint.gap_m", self.gap_m)
        for name in ("fold_stiffness_Nm_per_rad", "block_stiffness_Nm_per_rad"):
            value = getattr(self, name)
            if value is not None:
                _positive(f"joint.{name}", value)


#: a packed lattice's default gap between neighbouring rings (m) and the largest allowed
#: (docs/metamaterials.md, "Cell contact in the lattices": the reading and its alternatives)
PACKED_RING_GAP_M = 1e-4
MAX_RING_GAP_M = 2e-3


@dataclass(frozen=True)
class Lattice:
    """Copies of one closed ring on a rectangular grid (SPEC.md section 2, items 8-9).

    Attributes:
        rows, cols: grid shape (each 1..8).
        spacing: "packed" (neighbouring rings side by side, their facing outer sides in
            contact, bonded at the two corners where they meet) or "spaced" (rings at a
            pitch of twice their own size, so a ring-sized hole between them, joined corner
            to corner by bridges; see docs/metamaterials.md for the readings).
        bridge_stiffness_Nm_per_rad: a spaced lattice's bridge hinge stiffness (None: the
            film fold stiffness of the ring's joints).
        ring_gap_m: a packed lattice's gap between the facing outer sides of neighbouring
            rings at rest (m; 0: touching). The facing corners are bonded across it at its
            middle. A small gap keeps cell contact well posed: at zero gap every corner of
            the touching sides lies on a face of the neighbour (docs/metamaterials.md, "Cell
            contact in the lattices").
        bond_contact: a packed lattice's cells of different rings near a bond touch each
            other too (True) or not (False, the default: the bond is read as a joint, as a
            ring's own corner is, and no contact is built within JOINT_CONTACT_REACH of it;
            the boxes there then turn up to 0.23 mm into each other, measured by MuJoCo's
            distance). True resists that overlap, at 2-2.3x the solve time
            (docs/metamaterials.md, "Overlap").
    """

    rows: int
    cols: int
    spacing: Literal["packed", "spaced"] = "packed"
    ring_gap_m: float = PACKED_RING_GAP_M
    bond_contact: bool = False

    def __post_init__(self) -> None:
        for name in ("rows", "cols"):
            v = getattr(self, name)
            if not (isinstance(v, int) and not isinstance(v, bool) and 1 <= v <= 8):
                raise InputError(f"lattice.{name}", v, "an integer 1..8")
        if self.spacing not in ("packed", "spaced"):
            raise InputError("lattice.spacing", self.spacing, '"packed" or "spaced"')
        gap = self.ring_gap_m
        if not (isinstance(gap, (int, float)) and math.isfinite(gap) and 0.0 <= gap <= MAX_RING_GAP_M):
            raise InputError("lattice.ring_gap_m", gap, f"a number of metres in [0, {MAX_RING_GAP_M}]")
        if not isinstance(self.bond_contact, bool):
            raise InputError("lattice.bond_contact", self.bond_contact, "true or false")
        if self.bond_contact and self.spacing != "packed":
            raise InputError("lattice.bond_contact", self.bond_contact,
                             'only with spacing = "packed" (spaced rings are joined by bars)')

    @property
    def n_rings(self) -> int:
        return self.rows * self.cols


@dataclass(frozen=True)
class Structure:
    """Cells joined by joints. An open chain has len(joints) == len(cells) - 1; a closed
    ring has one joint per cell (the last joins the last cell to the first).

    A closed ring is a square of ``cells_per_side`` cells per side: joint i joins cell i to
    cell i + 1, and the joints that end a side (i + 1 a multiple of cells_per_side) are the
    corners, with a rest turning of pi/2; the others are straight at rest. ``lattice``
    repeats the ring on a grid (each ring identical)."""

    cells: tuple[Cell, ...]
    joints: tuple[Joint, ...]
    film: Film = field(default_factory=Film)
    closed: bool = False
    cells_per_side: int | None = None
    lattice: Lattice | None = None
    #: The joint model its joints' defaults come from: "fe" (assets/joints.toml, derived
    #: from the FE reference; the default, DEFAULT_JOINT_MODEL), "fitted"
    #: (assets/joints-fitted.toml, fitted to the paper) or the path of a joints TOML file
    #: (magbots.physics.joint_model.joints_file).
    joint_model: str = DEFAULT_JOINT_MODEL

    def __post_init__(self) -> None:
        if not isinstance(self.joint_model, str):
            raise InputError("structure.joint_model", self.joint_model, '"fe", "fitted" or a .toml path')
        if len(self.cells) < 1:
            raise InputError("structure.cells", len(self.cells), "at least 1 cell")
        expected = len(self.cells) if self.closed else len(self.cells) - 1
        if len(self.joints) != expected:
            kind = "closed ring" if self.closed else "open chain"
            raise InputError(
                "structure.joints",
                len(self.joints),
                f"{expected} joints for a {kind} of {len(self.cells)} cells",
            )
        if self.closed and len(self.cells) < 3:
            raise InputError("structure.cells", len(self.cells), "at least 3 cells for a ring")
        if self.closed:
            p = self.cells_per_side
            if not (isinstance(p, int) and not isinstance(p, bool) and 1 <= p <= 16):
                raise InputError("structure.cells_per_side", p, "an integer 1..16 for a square ring")
            if len(self.cells) != 4 * p:
                raise InputError(
                    "structure.cells",
                    len(self.cells),
                    f"4 x cells_per_side = {4 * p}: a square ring of {p} cells per side closes "
                    f"only with {4 * p} cells and {4 * p} joints",
                )
        elif self.cells_per_side is not None or self.lattice is not None:
            raise InputError("structure.closed", False, "true wherever cells_per_side or a lattice is given")

    @property
    def planar(self) -> bool:
        """True for 2D structures (rings, lattices) in the x-y plane."""
        return self.closed

    @property
    def rest_turning_rad(self) -> tuple[float, ...]:
        """Per joint, the turning of the centreline at rest (rad, counter-clockwise): pi/2
        at a square ring's corners, 0 elsewhere and in open chains."""
        if not self.closed:
            return (0.0,) * len(self.joints)
        p = self.cells_per_side or 1
        return tuple(math.pi / 2.0 if (i + 1) % p == 0 else 0.0 for i in range(len(self.joints)))

    @property
    def rest_heading_rad(self) -> tuple[float, ...]:
        """Per cell, the direction of its x axis at rest (rad from world +x, CCW)."""
        out, heading = [], 0.0
        for i in range(len(self.cells)):
            out.append(heading)
            if i < len(self.joints):
                heading += self.rest_turning_rad[i]
        return tuple(out)

    @property
    def n_cells(self) -> int:
        return len(self.cells)

    @property
    def n_rings(self) -> int:
        """The rings of the structure: a lattice's rows x cols, else 1 (a ring, or a chain)."""
        return 1 if self.lattice is None else self.lattice.n_rings

    @property
    def length_m(self) -> float:
        """Undeformed length along the chain, gaps included (m)."""
        return sum(c.length_m for c in self.cells) + sum(j.gap_m or 0.0 for j in self.joints)


def parse_kinds(pattern: str, n_joints: int) -> list[JointKind]:
    """ "S-A-S" -> ["S", "A", "S"]; "A" alone is repeated for every joint."""
    tokens = [t.strip().upper() for t in re.split(r"[-/,\s]+", pattern.strip()) if t.strip()]
    if len(tokens) == 1 and n_joints > 1:
        tokens = tokens * n_joints
    if len(tokens) != n_joints or any(t not in ("S", "A") for t in tokens):
        raise InputError("joints", pattern, f'{n_joints} of "S"/"A" separated by "-", e.g. "S-A-S"')
    return tokens  # type: ignore[return-value]


def parse_sides(pattern: str, n_joints: int) -> list[int]:
    """ "-/+/+" -> [-1, +1, +1]; a single sign is repeated for every joint."""
    tokens = [t.strip() for t in pattern.strip().split("/") if t.strip()]
    if len(tokens) == 1 and n_joints > 1:
        tokens = tokens * n_joints
    if len(tokens) != n_joints or any(t not in ("+", "-") for t in tokens):
        raise InputError("sides", pattern, f'{n_joints} of "+"/"-" separated by "/", e.g. "-/+/+"')
    return [1 if t == "+" else -1 for t in tokens]


_WORLD_WORDS: dict[str, tuple[float, float] | None] = {
    "+x": (1.0, 0.0),
    "-x": (-1.0, 0.0),
    "+y": (0.0, 1.0),
    "-y": (0.0, -1.0),
    "none": None,
}


def parse_world_magnetization(
    spec: str | Sequence[str], headings_rad: Sequence[float]
) -> list[tuple[float, float] | None]:
    """In-plane magnetization of a 2D structure's cells given in the world frame ("+x",
    "-x", "+y", "-y", "none"; "alternating" = +x, -x, +x, ...: the paper's rings,
    "magnetized in the horizontal direction, adjacent cells opposite"), turned into each
    cell's own (x, z) frame from its rest heading (the cell's z is the in-plane left normal)."""
    n = len(headings_rad)
    if isinstance(spec, str):
        if spec == "alternating":
            spec = ["+x" if i % 2 == 0 else "-x" for i in range(n)]
        else:
            spec = [s.strip() for s in spec.split(",")]
    words = list(spec)
    if len(words) != n or any(w not in _WORLD_WORDS for w in words):
        raise InputError(
            "magnetization",
            spec,
            f'"alternating" or {n} of ' + ", ".join(f'"{w}"' for w in _WORLD_WORDS)
            + " (world frame)",
        )
    out: list[tuple[float, float] | None] = []
    for w, phi in zip(words, headings_rad, strict=True):
        v = _WORLD_WORDS[w]
        if v is None:
            out.append(None)
            continue
        c, s = math.cos(phi), math.sin(phi)
        mx, mz = v[0] * c + v[1] * s, -v[0] * s + v[1] * c
        out.append((round(mx, 15) + 0.0, round(mz, 15) + 0.0))
    return out


def parse_magnetization(
    spec: str | Sequence[str], n_cells: int
) -> list[tuple[float, float] | None]:
    """ "alternating" -> +x, -x, +x, ...; or a list of "+x", "-x", "+z", "-z", "none"."""
    if isinstance(spec, str):
        if spec == "alternating":
            return [(1.0, 0.0) if i % 2 == 0 else (-1.0, 0.0) for i in range(n_cells)]
        spec = [s.strip() for s in spec.split(",")]
    words = list(spec)
    if len(words) != n_cells or any(w not in _MAGNETIZATION_WORDS for w in words):
        raise InputError(
            "magnetization",
            spec,
            f'"alternating" or {n_cells} of ' + ", ".join(f'"{w}"' for w in _MAGNETIZATION_WORDS),
        )
    return [_MAGNETIZATION_WORDS[w] for w in words]
