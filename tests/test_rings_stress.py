"""Stress set for 2D structures (issue 10): random square rings (cells per side, joint kinds
and sides repeated per side, magnetization patterns in either frame) at random in-plane
fields up to the coil limit: finite, warnings reported as lists, convergence flagged; a ring
whose sides differ either closes or is refused with one line."""

from __future__ import annotations

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from magbots.errors import InputError, SceneError
from magbots.physics import build
from magbots.reports_2d import make_solver, point
from magbots.scene import scene_from_dict

COIL_T = 0.2


@st.composite
def rings(draw):
    p = draw(st.integers(1, 3))
    kinds = draw(st.lists(st.sampled_from("SA"), min_size=p, max_size=p))
    sides = draw(st.lists(st.sampled_from("+-"), min_size=p, max_size=p))
    frame = draw(st.sampled_from(["world", "cell"]))
    words = ["+x", "-x", "+y", "-y"] if frame == "world" else ["+x", "-x", "+z", "-z"]
    mag = draw(st.one_of(st.just("alternating"), st.lists(st.sampled_from(words), min_size=4 * p,
                                                           max_size=4 * p)))
    effects = ["magnetic-torque"] + (["cell-contact"] if draw(st.booleans()) else [])
    raw = {
        "structure": {"cells": 4 * p, "closed": True, "cells_per_side": p, "joints": "-".join(kinds * 4),
                      "sides": "/".join(sides * 4), "magnetization": mag, "magnetization_frame": frame},
        "field": {"axes": ["x", "y"]},
        "effects": {"names": effects},
    }
    angle = draw(st.floats(0.0, 2.0 * np.pi))
    magnitude = draw(st.floats(0.0, COIL_T))
    return raw, np.array([magnitude * np.cos(angle), magnitude * np.sin(angle), 0.0])


@settings(max_examples=8, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(rings())
def test_random_rings_stay_finite_and_report(case):
    raw, field = case
    try:
        built = build(scene_from_dict(raw), "fast")
    except (InputError, SceneError) as e:  # a ring that does not close is refused cleanly
        assert "\n" not in str(e)
        return
    solver = make_solver(built)
    result = solver.solve(field, max_steps=4000)
    p = point(built, solver, result)
    assert isinstance(p["warnings"], list) and isinstance(p["converged"], bool)
    if p["converged"]:
        assert np.isfinite(p["area_ratio"]) and p["closure_gap_mm"] < 1e-3
        assert all(np.isfinite(v) for v in p["strain_energy_mJ"].values())
    else:
        assert p["warnings"]
