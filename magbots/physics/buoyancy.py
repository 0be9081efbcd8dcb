"""Effect "buoyancy": Archimedes' force on every body (neither MuJoCo fluid model has it).

Each segment body is a uniform box of density rho_body, so its buoyancy rho_fluid V g acts
at its centre of mass and equals the fraction rho_fluid / rho_body of its weight, opposite
to gravity: exactly MuJoCo's per-body gravity compensation, ``gravcomp = rho_fluid /
rho_body`` (MUJOCO4.md). It is computed inside the step, costs nothing measurable and acts
only where gravity does (the scene must name "gravity" too). A body lighter than the fluid
gets gravcomp > 1 and is pushed up. The swimmer's cells (1170 kg/m^3) keep 1 - 1000/1170
= 14.5 % of their weight: the robot sinks when idle.
"""

from __future__ import annotations

import mujoco

from magbots.materials import get_material
from magbots.scene import Arena


def add(spec: mujoco.MjSpec, segment_bodies: list[tuple[str, str, float]], arena: Arena,
        added_mass_kg: dict[str, float] | None = None, buoyant: bool = True) -> dict[str, float]:
    """``segment_bodies``: (body name, material name, solid mass kg) per segment;
    ``added_mass_kg``: the fluid effect's added mass per body (massive but weightless: its
    weight is compensated too). With ``buoyant`` False only the added mass is compensated
    (a scene with "fluid" but not "buoyancy"). Returns body -> gravcomp:

        gravcomp = (rho_f V [if buoyant] + m_added) / (m_solid + m_added)
    """
    added_mass_kg = added_mass_kg or {}
    out = {}
    for body_name, material, solid_kg in segment_bodies:
        added = added_mass_kg.get(body_name, 0.0)
        displaced = solid_kg * arena.fluid_density_kg_per_m3 / get_material(material).density_kg_per_m3
        ratio = ((displaced if buoyant else 0.0) + added) / (solid_kg + added)
        spec.body(body_name).gravcomp = ratio
        out[body_name] = ratio
    return out
