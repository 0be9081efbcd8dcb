"""`magbots bench fidelity` readings of the set-up (issue 9): what each variant changes."""

from __future__ import annotations

import pytest

from magbots.bench.fidelity import variant_scene
from magbots.scene import load_scene


def test_turned_over_reverses_every_film_side_and_magnetization():
    """The issue's reading: eight-cell "-/+/-/+/-/+/-", first cell +x, turned over is
    "+/-/+/-/+/-/+" with the first cell -x; nothing else changes."""
    scene = load_scene("eight-cell")
    over = variant_scene(scene, "turned-over")
    assert [j.side for j in over.structure.joints] == [1, -1, 1, -1, 1, -1, 1]
    assert over.structure.cells[0].magnetization == (-1.0, -0.0)
    assert [j.kind for j in over.structure.joints] == [j.kind for j in scene.structure.joints]
    assert over.effects == scene.effects


def test_free_reading_drops_gravity_and_substrate_only():
    scene = load_scene("four-cell-sas")
    free = variant_scene(scene, "free")
    assert free.effects == frozenset({"magnetic-torque"})
    assert free.structure == scene.structure


def test_unknown_reading_is_an_error():
    with pytest.raises(ValueError, match="allowed"):
        variant_scene(load_scene("eight-cell"), "upside-down")
