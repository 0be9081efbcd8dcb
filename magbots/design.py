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
"""

from __future__ import annotations

import math
import re
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Literal

from magbots.errors import InputError
from magbots.materials import get_material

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


@dataclass(frozen=True)
class Structure:
    """Cells joined by joints. An open chain has len(joints) == len(cells) - 1; a closed
    ring has one joint per cell (the last joins the last cell to the first)."""

    cells: tuple[Cell, ...]
    joints: tuple[Joint, ...]
    film: Film = field(default_factory=Film)
    closed: bool = False

    def __post_init__(self) -> None:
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

    @property
    def n_cells(self) -> int:
        return len(self.cells)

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
