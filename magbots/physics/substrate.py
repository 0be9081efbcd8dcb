"""Effect "substrate": a floor plane at z = 0 with Coulomb friction.

Contact is made stiff for millimetre-sized robots: solref (tc, 1) with the arena's time
constant (default 2 ms; MuJoCo's 20 ms default lets a 0.5 g cell sink ~0.4 mm) and a high
impedance over a 0.1 mm width, so a cell pressed by ~50 times its weight penetrates about
20 um. The timestep must stay below tc / 2 (MuJoCo's refsafe would soften it otherwise).
"""

from __future__ import annotations

import mujoco

from magbots.scene import Arena

FLOOR_BIT = 1
FLOOR_GEOM = "floor"
CONTACT_SOLIMP = (0.95, 0.99, 1e-4, 0.5, 2.0)
#: The segment shapes that touch the floor (scene ``segment_shape``: box or capsule).
SEGMENT_GEOM_TYPES = (mujoco.mjtGeom.mjGEOM_BOX, mujoco.mjtGeom.mjGEOM_CAPSULE)


def add(spec: mujoco.MjSpec, arena: Arena) -> None:
    spec.worldbody.add_geom(
        name=FLOOR_GEOM,
        type=mujoco.mjtGeom.mjGEOM_PLANE,
        size=[1.0, 1.0, 0.01],
        contype=FLOOR_BIT,
        conaffinity=0,
        friction=[arena.substrate_friction, 0.005, 0.0001],
        # MuJoCo mixes two geoms' friction by taking the larger one unless one has a higher
        # priority: the floor's own value must win over the segments' default of 1.
        priority=1,
        solref=[arena.contact_timeconst_s, 1.0],
        solimp=list(CONTACT_SOLIMP),
        rgba=[0.93, 0.93, 0.9, 1.0],
        condim=3,
    )
    for geom in spec.geoms:
        if geom.name != FLOOR_GEOM and geom.type in SEGMENT_GEOM_TYPES:
            geom.conaffinity |= FLOOR_BIT
            geom.solref = [arena.contact_timeconst_s, 1.0]
            geom.solimp = list(CONTACT_SOLIMP)
