"""Effect "cell-contact": cell segments collide with each other (non-adjacent ones: MuJoCo
filters parent-child pairs), e.g. for close-packed states and folded crawlers."""

from __future__ import annotations

import mujoco

CELL_BIT = 2


def add(geoms: list[mujoco.MjsGeom]) -> None:
    for geom in geoms:
        geom.contype |= CELL_BIT
        geom.conaffinity |= CELL_BIT


def exclude(spec: mujoco.MjSpec, pairs: list[tuple[str, str]]) -> None:
    """No contact between these body pairs (a ring's cells next to their joint)."""
    for a, b in pairs:
        spec.add_exclude(bodyname1=a, bodyname2=b)
