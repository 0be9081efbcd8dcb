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
_FLOOR_SPIN_FRICTION, _FLOOR_ROLL_FRICTION = 0.005, 0.0001


def add(spec: mujoco.MjSpec, arena: Arena, geoms: list[mujoco.MjsGeom]) -> None:
    """The floor, and the segments' own ``geoms`` made to touch it."""
    _add_floor(spec, arena)
    for geom in geoms:
        geom.conaffinity |= FLOOR_BIT
        stiffen(geom, arena)


def stiffen(geom: mujoco.MjsGeom, arena: Arena) -> None:
    """The contact stiffness of the module docstring on one geom (the floor's segments and
    the cell-contact effect's alike)."""
    geom.solref = [arena.contact_timeconst_s, 1.0]
    geom.solimp = list(CONTACT_SOLIMP)


def floor_friction(arena: Arena) -> float:
    """The floor's Coulomb coefficient (the scene's ``arena.substrate_friction``): the one
    place both contact modes (the segments' geoms, or the edge points' pairs) read it."""
    return arena.substrate_friction


def merged_solimp(multiplicity: int) -> list[float]:
    """solimp of one contact that stands for ``multiplicity`` coincident ones.

    m contacts at one point (same Jacobian) with regularization R each act, in MuJoCo's
    convex problem, like one contact of regularization R / m: same total force, but a
    single point with the floor's own solimp would be m times softer (deeper penetration,
    more frictional creep). R = (1 - d) / d x diag(A), so (1 - d') / d' = (1 - d) / (m d),
    applied to solimp's dmin and dmax (width, midpoint and power kept)."""
    dmin, dmax, *rest = CONTACT_SOLIMP
    merge = lambda d: multiplicity * d / (1.0 - d + multiplicity * d)  # noqa: E731
    return [merge(dmin), merge(dmax), *rest]


def add_points(spec: mujoco.MjSpec, arena: Arena, points: list[tuple[mujoco.MjsGeom, int]]) -> None:
    """The floor, and explicit contact pairs of it with each (geom, multiplicity) point
    (Preset.floor_contact = "edges"): the points themselves collide with nothing else, so
    they cost no broadphase; each pair has the floor's friction and solref and the
    solimp of ``multiplicity`` merged contacts (merged_solimp)."""
    _add_floor(spec, arena)
    mu = floor_friction(arena)
    for geom, multiplicity in points:
        spec.add_pair(geomname1=FLOOR_GEOM, geomname2=geom.name, condim=3,
                      friction=[mu, mu, _FLOOR_SPIN_FRICTION, _FLOOR_ROLL_FRICTION, _FLOOR_ROLL_FRICTION],
                      solref=[arena.contact_timeconst_s, 1.0], solimp=merged_solimp(multiplicity))


def _add_floor(spec: mujoco.MjSpec, arena: Arena) -> None:
    spec.worldbody.add_geom(
        name=FLOOR_GEOM,
        type=mujoco.mjtGeom.mjGEOM_PLANE,
        size=[1.0, 1.0, 0.01],
        contype=FLOOR_BIT,
        conaffinity=0,
        friction=[floor_friction(arena), _FLOOR_SPIN_FRICTION, _FLOOR_ROLL_FRICTION],
        # MuJoCo mixes two geoms' friction by taking the larger one unless one has a higher
        # priority: the floor's own value must win over the segments' default of 1.
        priority=1,
        solref=[arena.contact_timeconst_s, 1.0],
        solimp=list(CONTACT_SOLIMP),
        rgba=[0.93, 0.93, 0.9, 1.0],
        condim=3,
    )
