"""MuJoCo Warp's contact and constraint buffers, sized from the scene (not Warp's defaults).

Warp allocates contacts (``nconmax`` per world) and constraint rows (``njmax`` per world)
up front; its defaults overflow on a chain lying on a floor and the answers then go wrong
silently by up to 0.9 rad (MUJOCO4.md). A magbots scene knows how many contacts it can make:

- "substrate": each segment is a box; a box resting on a plane touches it with at most its
  4 lower corners (MuJoCo C makes exactly 4 per segment on the flat crawler: 128 for 32
  segments), so ``FLOOR_CONTACTS_PER_SEGMENT`` = 4;
- "cell-contact": a segment can press on non-adjacent segments of a folded chain; box-box
  gives up to 8 points per pair, and a segment of a planar chain meets at most two others
  at once (one on each face): ``CELL_CONTACTS_PER_SEGMENT`` = 16.

Rows per contact follow the friction cone: pyramidal 2 (condim - 1), elliptic condim,
frictionless 1; joint and tendon limits add one row each. A world whose counts exceed its
buffers is flagged in ``Data.overflow`` (Warp's bitmask, per world) and reset alone by
:class:`magbots.batch.sim.BatchSim`, never stepped on with dropped contacts.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from magbots.physics.model import BuiltModel

FLOOR_CONTACTS_PER_SEGMENT = 4
CELL_CONTACTS_PER_SEGMENT = 16


@dataclass(frozen=True)
class Buffers:
    """Per-world buffer sizes and how they were derived."""

    nconmax: int  # contacts per world
    njmax: int  # constraint rows per world
    contacts_per_segment: int
    rows_per_contact: int
    n_segments: int

    def as_dict(self) -> dict:
        return dict(self.__dict__)


def rows_per_contact(model: mujoco.MjModel) -> int:
    """Constraint rows of the widest contact the model can make."""
    condims = [int(c) for c, ct, ca in zip(model.geom_condim, model.geom_contype, model.geom_conaffinity,
                                           strict=True) if ct or ca]
    condim = max(condims, default=1)
    if condim == 1:
        return 1
    if model.opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC:
        return condim
    return 2 * (condim - 1)


def contact_buffers(built: BuiltModel) -> Buffers:
    """Buffers for one world of ``built``'s scene (see the module docstring)."""
    scene = built.scene
    per_segment = (FLOOR_CONTACTS_PER_SEGMENT if scene.has("substrate") else 0) + (
        CELL_CONTACTS_PER_SEGMENT if scene.has("cell-contact") else 0
    )
    n_seg = len(built.segments)
    m = built.model
    nconmax = per_segment * n_seg
    rows = rows_per_contact(m)
    limits = int(np.count_nonzero(m.jnt_limited)) + int(np.count_nonzero(m.tendon_limited))
    njmax = nconmax * rows + limits + int(m.neq) * 6
    # Warp needs a non-empty buffer even in a scene without contact
    return Buffers(max(nconmax, 1), max(njmax, 1), per_segment, rows, n_seg)
