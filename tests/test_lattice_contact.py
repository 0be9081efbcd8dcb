"""Cell contact in the 4 x 4 lattices (magbots.statics_planar._EnergyNewton with the
"cell-contact" effect): the box pairs it considers are the ones MuJoCo's model lets collide,
and its per-cell broad phase loses no candidate of the box-pair search over all pairs."""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np
import pytest

from magbots.physics import build
from magbots.scene import load_scene
from magbots.statics_planar import PlanarStaticSolver


def _with_contact(name: str):
    scene = load_scene(name)
    return dataclasses.replace(scene, effects=scene.effects | {"cell-contact"})


@pytest.fixture(scope="module")
def packed():
    built = build(_with_contact("metamaterial-packed"), "fast")
    return built, PlanarStaticSolver(built, "newton")


def test_contact_pairs_are_the_models_and_only_where_named(packed):
    """Named: every contact MuJoCo's collision finds in a perturbed lattice is between boxes of
    a pair the energy solve considers, and each ring keeps its joint-neighbour exclusions (16
    times the single ring's). Not named (the shipped scene): no contact in the model, no
    contact geometry in the solve."""
    _, solver = packed
    newton = solver.energy_newton
    m, d = solver.model, mujoco.MjData(solver.model)
    ring = build(_with_contact("ring-outside"), "fast").model
    assert len(m.exclude_signature) == 16 * len(ring.exclude_signature) > 0
    d.qpos[:] = solver.data.qpos
    d.qpos[solver._hinge_qpos] += np.random.default_rng(3).uniform(-0.15, 0.15, len(solver._hinge_qpos))
    mujoco.mj_forward(m, d)
    assert d.ncon > 0
    index = {int(g): k for k, g in enumerate(newton.outlines.geoms)}
    pairs = {tuple(p) for p in newton.box_pairs.tolist()}
    for c in d.contact[: d.ncon]:
        a, b = sorted((index[int(c.geom1)], index[int(c.geom2)]))
        assert (a, b) in pairs
    shipped = build(load_scene("metamaterial-packed"), "fast")
    assert shipped.model.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_CONTACT
    assert PlanarStaticSolver(shipped, "newton").energy_newton.outlines is None


@pytest.mark.parametrize("spread", [0.0, 0.15])
def test_per_cell_broad_phase_keeps_every_candidate(packed, spread):
    """At rest (faces of neighbouring rings touching) and with the hinges perturbed (boxes
    overlapping), the (corner, face) candidates chosen after the per-cell broad phase are those
    of the search over every box pair, from a small part of the pairs."""
    _, solver = packed
    newton = solver.energy_newton
    q = solver.data.qpos.copy()
    q[solver._hinge_qpos] += np.random.default_rng(4).uniform(-spread, spread, len(solver._hinge_qpos))
    near = newton._box_pairs_near(q)
    assert len(near) < 0.2 * len(newton.box_pairs)
    fast = newton.outlines.candidates(q, near, newton.reach_m)
    full = newton.outlines.candidates(q, newton.box_pairs, newton.reach_m)
    assert len(full[0]) > 0
    assert sorted(zip(*map(list, fast), strict=True)) == sorted(zip(*map(list, full), strict=True))
