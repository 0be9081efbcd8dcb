"""The substrate's Coulomb friction against the inclined-plane law: a chain lying on the
floor under gravity tilted by theta stays put while tan(theta) < mu and slides once
tan(theta) > mu. mu = 1 is the crawler scene's documented value (PDMS on a rigid substrate,
magbots/envs/crawler.toml), typed here; the check runs on the default floor contact (edge
points, explicit pairs) and on the segments' own geoms, so the coefficient reaches both."""

from __future__ import annotations

import dataclasses
import math

import mujoco
import numpy as np
import pytest

from magbots.physics import build
from magbots.presets import get_preset
from magbots.scene import load_scene

CRAWLER_MU = 1.0  # envs/crawler.toml: substrate_friction


def _slide_mm(tan_theta: float, floor_contact: str, seconds: float = 0.3) -> float:
    preset = dataclasses.replace(get_preset("balanced"), floor_contact=floor_contact)
    built = build(load_scene("crawler"), preset)
    m, d = built.model, mujoco.MjData(built.model)
    mujoco.mj_forward(m, d)
    mujoco.mj_step(m, d, int(0.1 / m.opt.timestep))  # settle on the floor, gravity upright
    theta = math.atan(tan_theta)
    g = float(np.linalg.norm(m.opt.gravity))
    m.opt.gravity[:] = [g * math.sin(theta), 0.0, -g * math.cos(theta)]
    x0 = d.subtree_com[0][0]
    mujoco.mj_step(m, d, int(seconds / m.opt.timestep))
    mujoco.mj_kinematics(m, d)
    mujoco.mj_comPos(m, d)
    assert np.all(np.isfinite(d.qpos))
    return abs(d.subtree_com[0][0] - x0) * 1e3


@pytest.mark.parametrize("floor_contact", ["edges", "shape"])
def test_chain_sticks_below_and_slides_above_the_friction_angle(floor_contact):
    # free sliding for 0.3 s at tan = 1.25 mu: a = g (sin - mu cos) = 1.53 m/s^2 -> 69 mm
    stuck = _slide_mm(0.8 * CRAWLER_MU, floor_contact)
    sliding = _slide_mm(1.25 * CRAWLER_MU, floor_contact)
    # MuJoCo's soft contacts creep below the friction angle (measured 0.71 mm with the edge
    # points, 0.017 mm with the box geoms, in 0.3 s); a slide at mu x 0.6 would be 69 mm
    assert stuck < 2.0, stuck
    theta = math.atan(1.25)
    expected = 0.5 * 9.81 * (math.sin(theta) - CRAWLER_MU * math.cos(theta)) * 0.3**2 * 1e3
    assert sliding == pytest.approx(expected, rel=0.05), (sliding, expected)
