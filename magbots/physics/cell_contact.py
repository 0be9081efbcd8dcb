"""Effect "cell-contact": cell segments collide with each other (non-adjacent ones: MuJoCo
filters parent-child pairs), e.g. for close-packed states and folded crawlers."""

from __future__ import annotations

import mujoco

CELL_BIT = 2


def add(geoms: list[mujoco.MjsGeom]) -> None:
    for geom in geoms:
        geom.contype |= CELL_BIT
        geom.conaffinity |= CELL_BIT
