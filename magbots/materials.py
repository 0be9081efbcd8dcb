"""The measured materials (``assets/materials.toml``) as typed, validated records."""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass
from functools import cache
from pathlib import Path

from magbots.errors import InputError

ASSETS_DIR = Path(__file__).resolve().parent / "assets"
MATERIALS_FILE = ASSETS_DIR / "materials.toml"


@dataclass(frozen=True)
class Material:
    """An elastomer (optionally hard-magnetic), SI units.

    Attributes:
        name: key in ``assets/materials.toml``.
        shear_modulus_Pa: small-strain shear modulus G (Pa).
        density_kg_per_m3: mass density (kg/m^3).
        magnetization_A_per_m: remanent magnetization magnitude (A/m); 0 if non-magnetic.
    """

    name: str
    shear_modulus_Pa: float
    density_kg_per_m3: float
    magnetization_A_per_m: float = 0.0
    description: str = ""

    def __post_init__(self) -> None:
        for field in ("shear_modulus_Pa", "density_kg_per_m3"):
            value = getattr(self, field)
            if not (math.isfinite(value) and value > 0):
                raise InputError(f"{self.name}.{field}", value, "a finite number > 0")
        m = self.magnetization_A_per_m
        if not (math.isfinite(m) and m >= 0):
            raise InputError(f"{self.name}.magnetization_A_per_m", m, "a finite number >= 0")

    @property
    def youngs_modulus_Pa(self) -> float:
        """E = 3 G: the elastomers are incompressible (Poisson's ratio 1/2)."""
        return 3.0 * self.shear_modulus_Pa


@cache
def material_table() -> dict[str, Material]:
    """All named materials, read once from ``assets/materials.toml``."""
    with MATERIALS_FILE.open("rb") as f:
        raw = tomllib.load(f)
    return {
        name: Material(
            name=name,
            shear_modulus_Pa=float(entry["shear_modulus_Pa"]),
            density_kg_per_m3=float(entry["density_kg_per_m3"]),
            magnetization_A_per_m=float(entry.get("magnetization_A_per_m", 0.0)),
            description=str(entry.get("description", "")),
        )
        for name, entry in raw.items()
    }


def get_material(name: str) -> Material:
    """The named material; raises InputError listing the known names."""
    table = material_table()
    if name not in table:
        raise InputError("material", name, "one of " + ", ".join(sorted(table)))
    return table[name]
