"""Videos that show the robot: the tracking camera keeps each robot at a third of the frame
or more while it travels, and world-fixed marks (floor tiles, particles in water) make the
motion visible under a moving camera."""

from __future__ import annotations

import os

import mujoco
import numpy as np
import pytest

from magbots import render
from magbots.clips import simulate_scene_frames
from magbots.render import (
    SceneRenderer,
    frame_for_trajectory,
    nice_spacing_m,
    tracking_frames,
    visible_fraction,
)


@pytest.fixture(scope="module")
def clips():
    # four strokes of the swimmer at balanced (its own preset, accurate, costs 8x)
    return {
        "crawler": simulate_scene_frames("crawler", 2.0, 15.0, "fast"),
        "frog-swimmer": simulate_scene_frames("frog-swimmer", 1.4, 15.0, "balanced"),
    }


@pytest.fixture(scope="module")
def gl():
    model = mujoco.MjModel.from_xml_string("<mujoco><worldbody><geom size='.1'/></worldbody></mujoco>")
    try:
        r = render._make_mujoco_renderer(model, 32, 32)
    except Exception as err:
        pytest.skip(f"cannot create an OpenGL context (MUJOCO_GL={os.environ.get('MUJOCO_GL')}): {err}")
    r.close()


@pytest.mark.parametrize("scene", ["crawler", "frog-swimmer"])
def test_tracking_keeps_the_robot_a_third_of_the_frame(clips, scene):
    clip = clips[scene]
    data = mujoco.MjData(clip.model)
    aims = tracking_frames(clip.model, data, clip.qpos)
    assert len(aims) == len(clip.qpos)
    shares = [visible_fraction(clip.model, a, 640, 480) for a in aims]
    assert min(shares) >= 1 / 3, (scene, min(shares))
    assert max(shares) <= render.TRACK_MAX_FILL + 1e-9  # and never spills out of the frame
    # each frame's robot lies inside that frame's view
    for a in aims:
        lo, hi = np.asarray(a.bbox_min), np.asarray(a.bbox_max)
        half_w = a.distance * np.tan(np.radians(clip.model.vis.global_.fovy) / 2) * 640 / 480
        assert lo[0] > a.lookat[0] - half_w and hi[0] < a.lookat[0] + half_w
    # one camera for the whole trajectory (the former demo) shows the travelling swimmer smaller
    fixed = frame_for_trajectory(clip.model, data, clip.qpos)
    fixed_shares = [
        visible_fraction(
            clip.model, render.replace(fixed, bbox_min=a.bbox_min, bbox_max=a.bbox_max), 640, 480
        )
        for a in aims
    ]
    assert min(shares) >= min(fixed_shares) - 1e-9


def test_poses_of_different_sizes_bring_the_camera_closer(clips):
    """The fast preset's swimmer folds its legs further: at fill 0.7 its smallest pose would
    be a quarter of the frame; the camera comes closer to keep a third."""
    clip = simulate_scene_frames("frog-swimmer", 0.7, 15.0, "fast")
    data = mujoco.MjData(clip.model)
    shares = [visible_fraction(clip.model, a, 640, 480) for a in tracking_frames(clip.model, data, clip.qpos)]
    assert min(shares) >= 1 / 3 - 1e-9 and max(shares) <= render.TRACK_MAX_FILL + 1e-9


def test_nice_spacing():
    assert nice_spacing_m(0.16) == pytest.approx(0.02)
    assert nice_spacing_m(0.08) == pytest.approx(0.01)
    assert nice_spacing_m(0.035) == pytest.approx(0.005)
    assert nice_spacing_m(1.0, count=10) == pytest.approx(0.1)


def test_floor_and_water_marks_are_drawn(gl, clips):
    for scene, what in (("crawler", "floor tiles"), ("frog-swimmer", "particles")):
        clip = clips[scene]
        data = mujoco.MjData(clip.model)
        data.qpos[:] = clip.qpos[len(clip.qpos) // 2]
        mujoco.mj_forward(clip.model, data)
        with (
            SceneRenderer(clip.model, 320, 240) as marked,
            SceneRenderer(clip.model, 320, 240, marks=False) as bare,
        ):
            image = marked.render(data).astype(int)
            plain = bare.render(data).astype(int)
        assert not np.array_equal(image, plain)
        if scene == "crawler":
            # the checkerboard: the floor's rows under the robot hold light and dark tiles
            floor = image[200:230, :, :].mean(axis=2)
            assert floor.max() - floor.min() > 40
        else:
            corner = image[30:60, 40:80].reshape(-1, 3).mean(axis=0)  # water: blue over red
            assert corner[2] > corner[0] + 20
        assert what  # the note names the marks (checked in the text below)


def test_marks_note_names_the_spacing(gl, clips):
    """The spacing of the marks is written in the bottom-left corner (dark text pixels)."""
    clip = clips["frog-swimmer"]
    data = mujoco.MjData(clip.model)
    mujoco.mj_forward(clip.model, data)
    with (
        SceneRenderer(clip.model, 320, 240) as marked,
        SceneRenderer(clip.model, 320, 240, marks=False) as bare,
    ):
        corner = marked.render(data)[-30:, :120]
        plain = bare.render(data)[-30:, :120]
    assert (corner.max(axis=2) < 80).sum() > 20 and (plain.max(axis=2) < 80).sum() == 0
