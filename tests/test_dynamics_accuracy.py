"""The dynamic cantilever (bench accuracy's ``cantilever-dynamic``) at the shipped presets,
and the discrete integrator's damping compensation (``Preset.damping_compensation``).

Protects: issue 12's accuracy goal (accurate within 1 %, balanced within 5 % of the converged
trajectory), the algebraic identity that makes the compensation exact on the hinge springs
(discrete with b = k (tau - h) is implicitfast with b = k tau), and the per-preset rows of
``magbots bench accuracy --json``.
"""

from __future__ import annotations

import numpy as np
import pytest

from magbots.bench import accuracy
from magbots.errors import InputError
from magbots.presets import PRESETS, Preset
from magbots.scene import load_scene


@pytest.fixture(scope="module")
def cantilever():
    return load_scene("cantilever")


@pytest.fixture(scope="module")
def reference(cantilever):
    # the bench's own reference: implicit at 4e-6 s, Richardson from 12 and 24 segments
    return accuracy.cantilever_dynamic_reference(cantilever)


def _error(cantilever, reference, preset: Preset) -> float:
    (row,) = accuracy.cantilever_dynamic_rows(cantilever, [preset], reference)
    assert row["stable"]
    return row["error"]


def test_accurate_preset_is_within_one_percent(cantilever, reference):
    assert _error(cantilever, reference, PRESETS["accurate"]) < 0.01


def test_balanced_preset_is_within_five_percent(cantilever, reference):
    assert _error(cantilever, reference, PRESETS["balanced"]) < 0.05


def test_without_the_compensation_the_discrete_integrator_damps_the_swing(cantilever, reference):
    """What the compensation removes: the same settings, uncompensated, are several times
    further off (the integrator's own damping, a loss time of ~h on the slow mode)."""
    acc = PRESETS["accurate"]
    plain = _error(cantilever, reference, acc.with_(damping_compensation=0.0))
    assert plain > 2.0 * _error(cantilever, reference, acc)
    assert plain > 0.02


def test_full_compensation_equals_implicitfast_on_the_hinge_springs(cantilever):
    """discrete's metric M + h D + h^2 K with D = (tau - h) K is implicitfast's M + h tau K,
    and both right-hand sides are -K q - tau K v: the two trajectories coincide."""
    p = PRESETS["balanced"].with_(segments_per_cell=6, timestep_s=2.5e-4)
    comp, _ = accuracy._cantilever_trajectory(cantilever, p.with_(damping_compensation=1.0))
    fast, _ = accuracy._cantilever_trajectory(cantilever, p.with_(integrator="implicitfast"))
    plain, _ = accuracy._cantilever_trajectory(cantilever, p.with_(damping_compensation=0.0))
    assert np.max(np.abs(comp - fast)) < 1e-6 * np.max(np.abs(fast))
    assert np.max(np.abs(plain - fast)) > 1e-2 * np.max(np.abs(fast))  # the check can fail


def test_hinge_damping_time_follows_the_preset():
    p = PRESETS["balanced"].with_(damping_compensation=0.5)
    assert p.hinge_damping_time_s(6e-4) == pytest.approx(6e-4 - 0.5 * p.timestep_s)
    assert p.with_(integrator="implicitfast").hinge_damping_time_s(6e-4) == 6e-4
    assert PRESETS["fast"].hinge_damping_time_s(6e-4) == 6e-4  # fast: no compensation
    assert p.with_(damping_compensation=1.0, timestep_s=1e-3).hinge_damping_time_s(6e-4) == 0.0


@pytest.mark.parametrize("bad", [-0.1, 1.5, float("nan"), True])
def test_bad_compensation_is_refused(bad):
    with pytest.raises(InputError, match="damping_compensation"):
        PRESETS["balanced"].with_(damping_compensation=bad).__post_init__()


def test_preset_rows_name_each_presets_error_per_problem():
    rows = [
        {"problem": "a", "preset": "fast", "error": 0.1, "wall_s_per_sim_s": 1.0, "cost_kind": "x", "n": 4},
        {"problem": "a", "preset": None, "error": 0.2, "wall_s_per_sim_s": 2.0, "cost_kind": "x"},
        {"problem": "b", "preset": "accurate", "error": None, "wall_s_per_sim_s": 3.0, "cost_kind": "y"},
        {"problem": "a", "preset": "accurate", "error": 0.01, "wall_s_per_sim_s": 4.0, "cost_kind": "x"},
    ]
    out = accuracy.preset_rows(rows)
    assert out == [
        {"problem": "a", "preset": "fast", "error": 0.1, "wall_s_per_sim_s": 1.0, "cost_kind": "x"},
        {"problem": "a", "preset": "accurate", "error": 0.01, "wall_s_per_sim_s": 4.0, "cost_kind": "x"},
        {"problem": "b", "preset": "accurate", "error": None, "wall_s_per_sim_s": 3.0, "cost_kind": "y"},
    ]
