"""Scenes: one TOML file each under ``envs/`` (or any path a user gives).

A scene holds the structure, the arena, the field, the effects it needs and the solver
preset. ``load_scene(name_or_path)`` validates everything and reports a bad file as one
line naming the file, the key, the value and what is allowed.

Schema (units in the key names; mm and mT at this user-facing surface, SI inside):

    name = "eight-cell"                 # optional, defaults to the file stem
    description = "..."
    [structure]
    cells = 8                           # number of cells
    joints = "A-A-A-A-A-A-A"            # kinds, or one letter for all
    sides = "-/+/-/+/-/+/-"             # film side per joint, or one sign for all
    magnetization = "alternating"       # or a list of "+x" "-x" "+z" "-z" "none"
    closed = false                      # true: a closed square ring in the x-y plane
    cells_per_side = 2                  # a ring's cells per side (cells = 4 x this)
    magnetization_frame = "cell"        # or "world" (rings: "+x" "-x" "+y" "-y" world words)
    [structure.lattice]                 # optional (rings only): a grid of identical rings
    shape = [4, 4]; spacing = "packed"  # or "spaced"
    ring_gap_mm = 0.1                   # packed only: gap between neighbouring rings at rest
    gap_mm = 2.0                        # optional S-joint gap override (or one per joint)
    fold_stiffness_Nm_per_rad = ...     # optional overrides of the joint model (a number,
    block_stiffness_Nm_per_rad = ...    #   or a list: one per joint)
    [structure.cell]                    # the cell all cells share
    material = "magnetic-pdms-20"
    materials = ["pdms-15", ...]        # optional: one material per cell instead
    length_mm = 15.0; width_mm = 7.0; thickness_mm = 2.0
    [structure.film]
    material = "ecoflex-00-30"; thickness_mm = 0.3
    [arena]
    support = "free"                    # "free" (planar x, z, pitch) or "clamped" (left end)
    substrate_friction = 1.0            # with the "substrate" effect
    fluid_density_kg_per_m3 = 1000.0    # with "fluid" / "buoyancy" (water at 20 C)
    fluid_viscosity_Pa_s = 1.0e-3       # with "fluid"
    fluid_blunt_drag = 0.5              # optional: the ellipsoid model's blunt drag coefficient
    [field]
    axes = ["z"]                        # field components the model carries: x, z (1D)
                                        #   or x, y (2D: in the ring's plane)
    drive_axis = "z"                    # the axis of the CLI's --field-mt (default: the
                                        #   first of axes)
    coil_limit_mT = 200.0
    [effects]
    names = ["magnetic-torque", "gravity", "substrate"]
    [solver]
    preset = "balanced"
    segment_shape = "box"               # or "capsule": the rigid segments' shape (docs/dynamics.md)
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

from magbots.design import (
    MAX_RING_GAP_M,
    PACKED_RING_GAP_M,
    Cell,
    Film,
    Joint,
    Lattice,
    Structure,
    parse_kinds,
    parse_magnetization,
    parse_sides,
    parse_world_magnetization,
)
from magbots.errors import InputError, SceneError
from magbots.presets import PRESETS

SCENES_DIR = Path(__file__).resolve().parent / "envs"

#: Every effect a scene may name (SPEC.md section 3). The builder adds only these.
KNOWN_EFFECTS: dict[str, str] = {
    "magnetic-torque": "tau = m x B on every magnetic segment (site force couples)",
    "gravity": "gravity -9.81 m/s^2 along -z",
    "substrate": "a floor plane at z = 0 with friction; segments touch it",
    "cell-contact": "contact between non-adjacent cell segments",
    "fluid": "quadratic and viscous drag, lift and added-mass terms of a fluid (MuJoCo ellipsoid model)",
    "buoyancy": "Archimedes' force rho_fluid V g on every body, at its centre (gravcomp); needs gravity",
    "magnetic-interaction": "forces and torques between magnetized cells (uniformly magnetized "
    "cuboids, magpylib field; 2D structures)",
}

#: Field axes a model can carry (1D structures live in the x-z plane, 2D ones in x-y).
FIELD_AXES = ("x", "y", "z")
PLANE_AXES = {False: ("x", "z"), True: ("x", "y")}


SEGMENT_SHAPES = ("box", "capsule")


@dataclass(frozen=True)
class Arena:
    support: Literal["free", "clamped"] = "free"
    #: Coulomb friction of PDMS on the substrate: PDMS is tacky, mu ~ 1 (the crawler
    #: calibration uses it; README "Physical model").
    substrate_friction: float = 1.0
    #: Contact stiffness as MuJoCo's solref time constant (s): small because the robots are
    #: millimetre-sized (the default 0.02 s lets a cell sink ~0.4 mm under its own weight).
    contact_timeconst_s: float = 2e-3
    #: With the "fluid" and "buoyancy" effects: the fluid's density (kg/m^3) and dynamic
    #: viscosity (Pa s); defaults are water at 20 C.
    fluid_density_kg_per_m3: float = 1000.0
    fluid_viscosity_Pa_s: float = 1.0e-3
    #: With "fluid": the ellipsoid model's blunt drag coefficient (None: magbots.physics.fluid's
    #: calibrated default).
    fluid_blunt_drag: float | None = None


@dataclass(frozen=True)
class FieldSpec:
    axes: tuple[str, ...] = ("z",)
    coil_limit_mT: float = 200.0
    #: the axis along which the CLI's single --field-mt value is applied
    drive_axis: str = "z"


@dataclass(frozen=True)
class Scene:
    name: str
    description: str
    structure: Structure
    arena: Arena = field(default_factory=Arena)
    field: FieldSpec = field(default_factory=FieldSpec)
    effects: frozenset[str] = frozenset({"magnetic-torque"})
    preset: str = "balanced"
    source: Path | None = None
    #: The rigid segments' geometry: "box" (the cell's cross-section, L x W x T pieces) or
    #: "capsule" (radius T/2 along the centerline, mass and inertia still the box's; it
    #: touches the floor at two points per segment instead of up to four corners). See
    #: docs/dynamics.md for the measurements behind each scene's choice.
    segment_shape: Literal["box", "capsule"] = "box"

    def has(self, effect: str) -> bool:
        return effect in self.effects


class _Table:
    """A TOML table that knows its file and key path, for one-line errors."""

    def __init__(self, data: dict[str, Any], path: str, file: str):
        self.data, self.path, self.file = data, path, file

    def key(self, k: str) -> str:
        return f"{self.path}.{k}" if self.path else k

    def fail(self, k: str, value: object, allowed: str) -> SceneError:
        return SceneError(f"{self.file}: {self.key(k)} = {value!r} is invalid; allowed: {allowed}")

    def check_keys(self, allowed: set[str]) -> None:
        for k in self.data:
            if k not in allowed:
                raise self.fail(k, self.data[k], "one of the keys " + ", ".join(sorted(allowed)))

    def sub(self, k: str) -> _Table:
        v = self.data.get(k, {})
        if not isinstance(v, dict):
            raise self.fail(k, v, "a table")
        return _Table(v, self.key(k), self.file)

    def get(self, k: str, default: Any, kind: type | tuple[type, ...]) -> Any:
        v = self.data.get(k, default)
        if kind is float and isinstance(v, int) and not isinstance(v, bool):
            v = float(v)
        if not isinstance(v, kind) or (isinstance(v, bool) and kind is not bool):
            name = kind.__name__ if isinstance(kind, type) else "/".join(t.__name__ for t in kind)
            raise self.fail(k, v, f"a {name}")
        return v

    def number(
        self, k: str, default: float | None, lo: float = 0.0, lo_open: bool = True, hi: float = math.inf
    ) -> float | None:
        if k not in self.data and default is None:
            return None
        v = self.get(k, default, float)
        ok = math.isfinite(v) and (v > lo if lo_open else v >= lo) and v <= hi
        if not ok:
            bound = f"> {lo}" if lo_open else f">= {lo}"
            raise self.fail(k, v, f"a finite number {bound}" + (f" and <= {hi}" if hi < math.inf else ""))
        return v


def _structure(t: _Table) -> Structure:
    t.check_keys(
        {
            "cells",
            "joints",
            "sides",
            "magnetization",
            "closed",
            "gap_mm",
            "fold_stiffness_Nm_per_rad",
            "block_stiffness_Nm_per_rad",
            "cell",
            "film",
            "cells_per_side",
            "magnetization_frame",
            "lattice",
            "joint_model",
        }
    )
    n = t.get("cells", None, int)
    if n is None or not 1 <= n <= 64:
        raise t.fail("cells", n, "an integer 1..64")
    closed = t.get("closed", False, bool)
    n_joints = n if closed else n - 1
    per_side = t.get("cells_per_side", None, (int, type(None))) if "cells_per_side" in t.data else None
    if closed and per_side is None:
        raise t.fail("cells_per_side", None, "an integer 1..16 for a closed (square) ring")
    frame = t.get("magnetization_frame", "cell", str)
    if frame not in ("cell", "world"):
        raise t.fail("magnetization_frame", frame, '"cell" or "world"')
    if frame == "world" and not closed:
        raise t.fail("magnetization_frame", frame, '"cell" for an open chain (world frame: rings only)')
    lattice = _lattice(t.sub("lattice")) if "lattice" in t.data else None
    ct, ft = t.sub("cell"), t.sub("film")
    ct.check_keys({"material", "materials", "length_mm", "width_mm", "thickness_mm"})
    ft.check_keys({"material", "thickness_mm"})
    try:
        kinds = parse_kinds(t.get("joints", "A", str), n_joints) if n_joints else []
        sides = parse_sides(t.get("sides", "+", str), n_joints) if n_joints else []
        mag_spec = t.get("magnetization", "alternating", (str, list))
        if frame == "world":
            headings = Structure(
                cells=(Cell(),) * n, joints=(Joint("A", 1),) * n_joints, closed=closed,
                cells_per_side=per_side,
            ).rest_heading_rad
            mag = parse_world_magnetization(mag_spec, headings)
        else:
            mag = parse_magnetization(mag_spec, n)
        material = ct.get("material", "magnetic-pdms-20", str)
        materials = [material] * n
        if "materials" in ct.data:  # per-cell override, e.g. the swimmer's non-magnetic feet
            materials = ct.get("materials", None, list)
            if len(materials) != n or not all(isinstance(x, str) for x in materials):
                raise ct.fail("materials", materials, f"a list of {n} material names, one per cell")
        cells = tuple(
            Cell(
                material=mat,
                length_m=ct.number("length_mm", 15.0) * 1e-3,
                width_m=ct.number("width_mm", 7.0) * 1e-3,
                thickness_m=ct.number("thickness_mm", 2.0) * 1e-3,
                magnetization=m,
            )
            for m, mat in zip(mag, materials, strict=True)
        )
        film = Film(
            material=ft.get("material", "ecoflex-00-30", str),
            thickness_m=ft.number("thickness_mm", 0.3) * 1e-3,
        )
        gaps = _per_joint(t, "gap_mm", n_joints)
        folds = _per_joint(t, "fold_stiffness_Nm_per_rad", n_joints)
        blocks = _per_joint(t, "block_stiffness_Nm_per_rad", n_joints)
        joints = tuple(
            Joint(
                kind=k,
                side=s,
                gap_m=(gap * 1e-3 if (gap and k == "S") else None),
                fold_stiffness_Nm_per_rad=fold,
                block_stiffness_Nm_per_rad=block,
            )
            for k, s, gap, fold, block in zip(kinds, sides, gaps, folds, blocks, strict=True)
        )
        return Structure(cells=cells, joints=joints, film=film, closed=closed,
                         cells_per_side=per_side, lattice=lattice, joint_model=_joint_model(t))
    except InputError as e:
        raise SceneError(
            f"{t.file}: {t.path}.{e.field} = {e.value!r} is invalid; allowed: {e.allowed}"
        ) from None


def _joint_model(t: _Table) -> str:
    """``joint_model``: "fe" (default), "fitted" or a joints TOML path (relative to the
    scene file's folder), checked here so that a bad one fails at load time."""
    from magbots.physics.joint_model import DEFAULT_JOINT_MODEL, JOINT_MODELS, joint_defaults

    model = t.get("joint_model", DEFAULT_JOINT_MODEL, str)
    if model not in JOINT_MODELS:
        here = Path(t.file).parent
        path = Path(model) if Path(model).is_absolute() or not here.is_dir() else here / model
        model = str(path)
    try:
        joint_defaults(model)
    except InputError as e:
        raise t.fail("joint_model", model, e.allowed) from None
    return model


def _lattice(t: _Table) -> Lattice:
    t.check_keys({"shape", "spacing", "ring_gap_mm", "bond_contact"})
    shape = t.data.get("shape")
    ok = (isinstance(shape, list) and len(shape) == 2
          and all(isinstance(v, int) and not isinstance(v, bool) and 1 <= v <= 8 for v in shape))
    if not ok:
        raise t.fail("shape", shape, "[rows, cols], two integers 1..8")
    spacing = t.get("spacing", "packed", str)
    if spacing not in ("packed", "spaced"):
        raise t.fail("spacing", spacing, '"packed" or "spaced"')
    gap_m = PACKED_RING_GAP_M
    if "ring_gap_mm" in t.data:
        gap_mm = t.data["ring_gap_mm"]
        if spacing != "packed":
            raise t.fail("ring_gap_mm", gap_mm,
                         'only with spacing = "packed" (spaced rings are joined by bars)')
        ok = (isinstance(gap_mm, (int, float)) and not isinstance(gap_mm, bool)
              and math.isfinite(gap_mm) and 0.0 <= gap_mm <= MAX_RING_GAP_M * 1e3)
        if not ok:
            raise t.fail("ring_gap_mm", gap_mm, f"a number of mm in [0, {MAX_RING_GAP_M * 1e3:g}]")
        gap_m = float(gap_mm) * 1e-3
    bond_contact = t.get("bond_contact", False, bool)
    if bond_contact and spacing != "packed":
        raise t.fail("bond_contact", bond_contact,
                     'only with spacing = "packed" (spaced rings are joined by bars)')
    return Lattice(rows=shape[0], cols=shape[1], spacing=spacing,  # type: ignore[arg-type]
                   ring_gap_m=gap_m, bond_contact=bond_contact)


def _per_joint(t: _Table, key: str, n_joints: int) -> list[float | None]:
    """``key`` (``gap_mm``, ``fold_stiffness_Nm_per_rad``, ``block_stiffness_Nm_per_rad``):
    one number for every joint, or a list with one entry per joint, e.g. the swimmer's soft
    leg joints beside its middle joint (a gap entry at an A joint is ignored)."""
    v = t.data.get(key)
    if isinstance(v, list):
        ok = len(v) == n_joints and all(
            isinstance(x, int | float) and not isinstance(x, bool) and math.isfinite(x) and x > 0 for x in v
        )
        if not ok:
            raise t.fail(key, v, f"a number > 0 or a list of {n_joints} numbers > 0, one per joint")
        return [float(x) for x in v]
    return [t.number(key, None)] * n_joints


def scene_from_dict(raw: dict[str, Any], file: str = "<scene>", default_name: str = "scene") -> Scene:
    top = _Table(raw, "", file)
    top.check_keys({"name", "description", "structure", "arena", "field", "effects", "solver"})
    structure = _structure(top.sub("structure"))

    at = top.sub("arena")
    at.check_keys(
        {
            "support",
            "substrate_friction",
            "contact_timeconst_s",
            "fluid_density_kg_per_m3",
            "fluid_viscosity_Pa_s",
            "fluid_blunt_drag",
        }
    )
    support = at.get("support", "free", str)
    if support not in ("free", "clamped"):
        raise at.fail("support", support, '"free" or "clamped"')
    arena = Arena(
        support=support,  # type: ignore[arg-type]
        substrate_friction=at.number("substrate_friction", 1.0, lo=0.0, lo_open=False, hi=10.0),
        contact_timeconst_s=at.number("contact_timeconst_s", 2e-3, hi=0.1),
        fluid_density_kg_per_m3=at.number("fluid_density_kg_per_m3", 1000.0, hi=2.0e4),
        fluid_viscosity_Pa_s=at.number("fluid_viscosity_Pa_s", 1.0e-3, lo=0.0, lo_open=False, hi=1.0e3),
        fluid_blunt_drag=at.number("fluid_blunt_drag", None, hi=100.0),
    )

    fl = top.sub("field")
    fl.check_keys({"axes", "coil_limit_mT", "drive_axis"})
    plane = PLANE_AXES[structure.planar]
    kind = "a 2D (ring) scene: its plane is x-y, hinges about z" if structure.planar else (
        "a 1D scene: its plane is x-z")
    axes = fl.get("axes", list(plane[-1:]), list)
    if not axes or any(a not in plane for a in axes) or len(set(axes)) != len(axes):
        raise fl.fail("axes", axes, f'a non-empty list of distinct {" ".join(map(repr, plane))} for {kind}')
    preferred = "y" if structure.planar else "z"  # perpendicular to the cells' length at rest
    drive = fl.get("drive_axis", preferred if preferred in axes else axes[0], str)
    if drive not in axes:
        raise fl.fail("drive_axis", drive, "one of the field axes " + ", ".join(axes))
    field_spec = FieldSpec(axes=tuple(axes), coil_limit_mT=fl.number("coil_limit_mT", 200.0, hi=1000.0),
                           drive_axis=drive)

    et = top.sub("effects")
    et.check_keys({"names"})
    names = et.get("names", ["magnetic-torque"], list)
    for n in names:
        if n not in KNOWN_EFFECTS:
            raise et.fail("names", n, "effects among " + ", ".join(KNOWN_EFFECTS))
    if "magnetic-torque" not in names:
        raise et.fail("names", names, 'a list that includes "magnetic-torque" (every scene has it)')
    if "substrate" in names and support == "clamped":
        raise et.fail("names", names, 'no "substrate" for a clamped structure')
    if "buoyancy" in names and "gravity" not in names:
        raise et.fail("names", names, 'a list with "gravity" wherever "buoyancy" is named')
    if structure.planar:
        off_plane = [e for e in names if e in ("gravity", "substrate", "fluid", "buoyancy")]
        if off_plane:
            raise et.fail("names", off_plane, "magnetic-torque, cell-contact, magnetic-interaction "
                          "for a 2D structure (it lies in the x-y plane, out of gravity's)")
        if support == "clamped":
            raise at.fail("support", support, '"free" for a 2D structure')
    elif "magnetic-interaction" in names:
        raise et.fail("names", "magnetic-interaction", "effects of a 1D chain: magnetic-interaction is "
                      "built for 2D structures (rings, lattices)")

    st = top.sub("solver")
    st.check_keys({"preset", "segment_shape"})
    preset = st.get("preset", "balanced", str)
    if preset not in PRESETS:
        raise st.fail("preset", preset, ", ".join(PRESETS))
    segment_shape = st.get("segment_shape", "box", str)
    if segment_shape not in SEGMENT_SHAPES:
        raise st.fail("segment_shape", segment_shape, '"box" or "capsule"')

    return Scene(
        name=top.get("name", default_name, str),
        description=top.get("description", "", str),
        structure=structure,
        arena=arena,
        field=field_spec,
        effects=frozenset(names),
        preset=preset,
        segment_shape=segment_shape,  # type: ignore[arg-type]
    )


def scene_names() -> list[str]:
    """Names of the scenes shipped under ``envs/``."""
    return sorted(p.stem for p in SCENES_DIR.glob("*.toml"))


def resolve_scene_path(name_or_path: str | Path) -> Path:
    """A shipped scene name, or a path to a user's TOML file."""
    p = Path(name_or_path)
    if p.suffix == ".toml" or p.exists():
        if not p.is_file():
            raise SceneError(f"scene file {str(p)!r} does not exist")
        return p
    shipped = SCENES_DIR / f"{name_or_path}.toml"
    if not shipped.is_file():
        names = ", ".join(scene_names())
        raise SceneError(f"unknown scene {str(name_or_path)!r}; allowed: {names} or a path to a .toml file")
    return shipped


def load_scene(name_or_path: str | Path) -> Scene:
    path = resolve_scene_path(name_or_path)
    try:
        with path.open("rb") as f:
            raw = tomllib.load(f)
    except tomllib.TOMLDecodeError as e:
        raise SceneError(f"{path}: malformed TOML: {e}") from None
    except UnicodeDecodeError as e:
        raise SceneError(
            f"{path}: not UTF-8 text ({e.reason} at byte {e.start}); allowed: a UTF-8 TOML file"
        ) from None
    scene = scene_from_dict(raw, file=str(path), default_name=path.stem)
    return Scene(**{**scene.__dict__, "source": path})
