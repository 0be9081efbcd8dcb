"""Effect "cell-contact": cell segments collide with each other (non-adjacent ones: MuJoCo
filters parent-child pairs), e.g. for close-packed states and folded crawlers.

The contact is as stiff as the substrate's (solref (tc, 1) with the arena's
``contact_timeconst_s``, the substrate's solimp; magbots.physics.substrate), not MuJoCo's
default solref (0.02 s): with that, a ring stepped to -40 mT in MuJoCo's dynamics folded
into the X with its cells 2.3-2.5 mm inside each other (more than a cell's 2 mm thickness;
area ratio 0.28 at fast, 0.071 at balanced, against the statics' 0.031 / 0.055), and with
the magnetic interaction the cells' overlap drove ring-mixed's snap to a non-finite state.
At the arena's 2 ms it ends 7-26 um deep at the statics' area (docs/metamaterials.md,
"Contact in the dynamics"). The energy Newton statics does not use these contacts (its cell
contact is exact, magbots.statics_problem.CellContact); MuJoCo's relaxation and dynamics do.
"""

from __future__ import annotations

import mujoco

from magbots.physics.substrate import stiffen
from magbots.scene import Arena

CELL_BIT = 2


def add(geoms: list[mujoco.MjsGeom], arena: Arena) -> None:
    for geom in geoms:
        geom.contype |= CELL_BIT
        geom.conaffinity |= CELL_BIT
        stiffen(geom, arena)


def exclude(spec: mujoco.MjSpec, pairs: list[tuple[str, str]]) -> None:
    """No contact between these body pairs (a ring's cells next to their joint)."""
    for a, b in pairs:
        spec.add_exclude(bodyname1=a, bodyname2=b)
