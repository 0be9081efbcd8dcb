"""Resolve a Joint of the description into hinge geometry and stiffness (assets/joints.toml).

Which joint-model file a structure uses is its ``joint_model`` (``Structure.joint_model``,
the scene key ``[structure] joint_model``, the CLI's ``--joints``): ``"fe"`` (the default,
assets/joints.toml: every number derived from the FE continuum reference, docs/fidelity.md),
``"fitted"`` (assets/joints-fitted.toml: the former default, the A fold stiffness fitted to
the paper's eight-cell energy, kept for comparison and for the calibration record
docs/calibration.json) or a path to a TOML file of the same schema.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass
from functools import cache
from pathlib import Path

from magbots.design import DEFAULT_JOINT_MODEL, Cell, Film, Joint
from magbots.errors import InputError
from magbots.materials import ASSETS_DIR, get_material
from magbots.theory import bilayer_bending_stiffness

JOINTS_FILE = ASSETS_DIR / "joints.toml"

#: The named joint models: the default ("fe", derived from the FE reference, issue 9) and the
#: former default fitted to the paper ("fitted").
JOINT_MODELS = {"fe": JOINTS_FILE, "fitted": ASSETS_DIR / "joints-fitted.toml"}

#: The keys every joint-model file must hold (the schema of assets/joints.toml).
_REQUIRED = {
    "asymmetric": ("fold_stiffness_Nm_per_rad", "block_stiffness_Nm_per_rad"),
    "symmetric": ("gap_m", "fold_stiffness_Nm_per_rad"),
}


def joints_file(model: str = DEFAULT_JOINT_MODEL) -> Path:
    """The TOML file of a joint model: a name of JOINT_MODELS or a path to a .toml file."""
    if model in JOINT_MODELS:
        return JOINT_MODELS[model]
    path = Path(model)
    if path.suffix != ".toml" or not path.is_file():
        names = " or ".join(map(repr, JOINT_MODELS))
        raise InputError("joint_model", model, f"{names} or the path of an existing .toml file")
    return path


def joint_defaults(model: str = DEFAULT_JOINT_MODEL) -> dict:
    """The tables of a joint model's file (see joints_file), checked against the schema."""
    return _load(joints_file(model).resolve())


@cache
def _load(path: Path) -> dict:
    try:
        with path.open("rb") as f:
            data = tomllib.load(f)
    except tomllib.TOMLDecodeError as e:
        raise InputError("joint_model", str(path), f"a valid TOML file ({e})") from None
    for section, keys in _REQUIRED.items():
        for key in keys:
            if key not in data.get(section, {}):
                raise InputError("joint_model", str(path),
                                 f"a joints file with [{section}] {key} (as assets/joints.toml)")
    return data


@dataclass(frozen=True)
class ResolvedJoint:
    """What the builder needs for one film joint.

    Attributes:
        gap_m: distance between the two cells (0 for A).
        hinge_z_m: height of the hinge above the cells' centerline (the film face for A,
            the film mid-plane for S), signed by the film side.
        fold_stiffness_Nm_per_rad: hinge spring (film).
        block_stiffness_Nm_per_rad: spring beyond the free range (cells).
        free_range_rad: (lo, hi) joint angles between which only the film resists.
    """

    gap_m: float
    hinge_z_m: float
    fold_stiffness_Nm_per_rad: float
    block_stiffness_Nm_per_rad: float
    free_range_rad: tuple[float, float]


def film_bending_stiffness(film: Film, width_m: float, span_m: float) -> float:
    """k = E_f W T_f^3 / (12 span): the film bending as a beam over the gap (N m/rad)."""
    e_f = get_material(film.material).youngs_modulus_Pa
    return e_f * width_m * film.thickness_m**3 / (12.0 * span_m)


def cell_bending_stiffness(cell: Cell, film: Film) -> float:
    """EI of a cell with the film bonded on one face (bilayer beam, E = 3G), N m^2."""
    e_c = get_material(cell.material).youngs_modulus_Pa
    e_f = get_material(film.material).youngs_modulus_Pa
    return bilayer_bending_stiffness(e_c, cell.thickness_m, e_f, film.thickness_m, cell.width_m)


def block_stiffness(left: Cell, right: Cell, film: Film) -> float:
    """Beyond a joint's free range the cells press on each other and bend (the neutral axis
    moves to their mid-plane): the joint then acts like the cell material itself over a
    length of about one cell thickness (Saint-Venant: contact stresses spread over ~T_c),
    k = EI / T_c of the softer neighbour (N m/rad). Derived, not fitted: the eight-cell
    bending references change by a few % when it is varied tenfold (README)."""
    return min(cell_bending_stiffness(c, film) / c.thickness_m for c in (left, right))


def resolve_joint(
    joint: Joint, left: Cell, right: Cell, film: Film, model: str = DEFAULT_JOINT_MODEL
) -> ResolvedJoint:
    """A joint's hinge, springs and free range under a joint model (see joints_file)."""
    defaults = joint_defaults(model)
    a, s = defaults["asymmetric"], defaults["symmetric"]
    where = joints_file(model)
    thickness = min(left.thickness_m, right.thickness_m)
    width = min(left.width_m, right.width_m)
    block = _stiffness(joint.block_stiffness_Nm_per_rad, a["block_stiffness_Nm_per_rad"], where,
                       {"cell-bending": lambda: block_stiffness(left, right, film)})
    if joint.kind == "A":
        fold = _stiffness(joint.fold_stiffness_Nm_per_rad, a["fold_stiffness_Nm_per_rad"], where, {})
        easy = (0.0, math.pi)
        return ResolvedJoint(
            0.0, joint.side * thickness / 2.0, fold, block, _signed(easy, joint.side)
        )
    gap = joint.gap_m or float(s["gap_m"])
    # Optional keys (joints.toml, the FE-derived model): the outside stop and its stiffness measured on the FE
    # curve of the file's own gap; a joint with another gap keeps the geometric rule.
    own_geometry = math.isclose(gap, float(s["gap_m"]), rel_tol=1e-9)
    if own_geometry and "block_stiffness_Nm_per_rad" in s:
        block = _stiffness(joint.block_stiffness_Nm_per_rad, s["block_stiffness_Nm_per_rad"], where,
                           {"cell-bending": lambda: block_stiffness(left, right, film)})
    fold = _stiffness(joint.fold_stiffness_Nm_per_rad, s["fold_stiffness_Nm_per_rad"], where,
                      {"film-bending": lambda: film_bending_stiffness(film, width, gap)})
    t_f = film.thickness_m
    inside = 2.0 * math.atan(gap / t_f)  # film on the concave side: near corners meet
    outside = 2.0 * math.atan(gap / (2.0 * thickness + t_f))  # far corners meet
    if own_geometry and "outside_stop_deg" in s:
        outside = _angle(s["outside_stop_deg"], where)
    return ResolvedJoint(
        gap,
        joint.side * (thickness + t_f) / 2.0,
        fold,
        block,
        _signed((-outside, inside), joint.side),
    )


def _stiffness(override: float | None, default: float | str, where: Path, laws: dict) -> float:
    """A joint's own value, else the joint model's number, else the named law it gives."""
    if override is not None:
        return override
    if isinstance(default, str):
        if default not in laws:
            allowed = ", ".join(laws) or "a number"
            raise ValueError(f"{where}: stiffness law {default!r} is unknown; allowed: {allowed}")
        return laws[default]()
    return float(default)


def _angle(value: object, where: Path) -> float:
    """An optional stop angle of a joints file (deg, 0 < value < 180) in rad."""
    if isinstance(value, bool) or not isinstance(value, int | float) or not 0.0 < value < 180.0:
        raise InputError("joint_model", str(where),
                         f"[symmetric] outside_stop_deg in (0, 180) deg, not {value!r}")
    return math.radians(float(value))


def _signed(rng: tuple[float, float], side: int) -> tuple[float, float]:
    """A range written for a top film (+1); mirrored for a bottom film."""
    lo, hi = rng
    return (lo, hi) if side > 0 else (-hi, -lo)
