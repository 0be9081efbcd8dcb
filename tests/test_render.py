"""Tests of magbots.render: atomic MP4 writing, framing, field arrow and text overlay.

The rendering tests need an OpenGL context (EGL: Mesa llvmpipe on CPU is enough); they
are skipped, with the reason, only when one cannot be created.
"""

from __future__ import annotations

import os

# Before mujoco is first imported (see magbots/render.py, "Backend").
os.environ.setdefault("MUJOCO_GL", "egl")

import imageio.v2 as iio
import mujoco
import numpy as np
import pytest

from magbots import render
from magbots.render import (
    CameraFrame,
    SceneRenderer,
    VideoWriter,
    auto_frame,
    bounding_box,
    frame_for_trajectory,
    render_trajectory,
)

SEG_L = 0.015  # 15 x 7 x 2 mm segments
N_SEG = 4
W, H = 320, 240


def chain_model(floor: bool = True) -> mujoco.MjModel:
    """A 4-segment hinge chain along x (hinges about y, z up) over an optional floor."""
    spec = mujoco.MjSpec()
    spec.compiler.degree = False
    if floor:
        spec.worldbody.add_geom(
            type=mujoco.mjtGeom.mjGEOM_PLANE, size=[0, 0, 0.01], rgba=[0.6, 0.6, 0.6, 1]
        )
    spec.worldbody.add_light(pos=[0, -0.2, 0.3], dir=[0, 0.5, -1])
    parent = spec.worldbody
    for i in range(N_SEG):
        body = parent.add_body(pos=[0 if i == 0 else SEG_L, 0, 0.01 if i == 0 else 0])
        body.add_joint(type=mujoco.mjtJoint.mjJNT_HINGE, axis=[0, 1, 0])
        body.add_geom(
            type=mujoco.mjtGeom.mjGEOM_BOX,
            size=[SEG_L / 2, 0.0035, 0.001],
            pos=[SEG_L / 2, 0, 0],
            rgba=[0.15, 0.35, 0.8, 1] if i % 2 == 0 else [0.9, 0.5, 0.1, 1],
        )
        parent = body
    return spec.compile()


def bend_frames(n: int = 10) -> list[np.ndarray]:
    return [np.full(N_SEG, -0.35 * np.sin(np.pi * k / (n - 1))) for k in range(n)]


def read_frames(path) -> list[np.ndarray]:
    with iio.get_reader(path, format="FFMPEG") as reader:
        return [np.asarray(f) for f in reader]


# --------------------------------------------------------------------------- VideoWriter


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"width": 641}, "width"),
        ({"width": 0}, "width"),
        ({"width": 4098}, "width"),
        ({"width": 64.0}, "width"),
        ({"height": 239}, "height"),
        ({"height": -2}, "height"),
        ({"fps": 0}, "fps"),
        ({"fps": -5}, "fps"),
        ({"fps": float("nan")}, "fps"),
    ],
)
def test_video_writer_rejects_bad_arguments(tmp_path, kwargs, name):
    args = {"fps": 30, "width": 64, "height": 48, **kwargs}
    with pytest.raises(ValueError, match=name) as info:
        VideoWriter(tmp_path / "bad.mp4", **args)
    assert repr(kwargs[name]) in str(info.value) or str(kwargs[name]) in str(info.value)
    assert list(tmp_path.iterdir()) == []


def test_video_writer_error_message_names_range(tmp_path):
    with pytest.raises(ValueError, match=r"width = 641.*even integer in \[2, 4096\]"):
        VideoWriter(tmp_path / "bad.mp4", width=641)


def test_video_writer_writes_and_renames(tmp_path):
    path = tmp_path / "sub" / "ok.mp4"
    rng = np.random.default_rng(0)
    with VideoWriter(path, fps=10, width=64, height=48) as video:
        tmp = video.temp_path
        assert tmp.parent == path.parent and tmp != path
        for _ in range(5):
            video.append(rng.integers(0, 255, (48, 64, 3), dtype=np.uint8))
        assert not path.exists()  # nothing at the target until closed
    assert path.is_file() and not tmp.exists()
    frames = read_frames(path)
    assert len(frames) >= 5 and frames[0].shape == (48, 64, 3)
    assert sorted(p.name for p in path.parent.iterdir()) == ["ok.mp4"]


def test_video_writer_exception_leaves_no_file(tmp_path):
    path = tmp_path / "fail.mp4"
    with pytest.raises(RuntimeError, match="boom"):
        with VideoWriter(path, fps=10, width=64, height=48) as video:
            video.append(np.zeros((48, 64, 3), np.uint8))
            raise RuntimeError("boom")
    assert list(tmp_path.iterdir()) == []


def test_video_writer_exception_keeps_existing_target(tmp_path):
    path = tmp_path / "keep.mp4"
    path.write_bytes(b"old")
    with pytest.raises(KeyError):
        with VideoWriter(path, fps=10, width=64, height=48) as video:
            video.append(np.zeros((48, 64, 3), np.uint8))
            raise KeyError("x")
    assert path.read_bytes() == b"old"
    assert [p.name for p in tmp_path.iterdir()] == ["keep.mp4"]


def test_video_writer_bad_frame_and_zero_frames(tmp_path):
    path = tmp_path / "v.mp4"
    with pytest.raises(ValueError, match=r"frame\.shape"):
        with VideoWriter(path, fps=10, width=64, height=48) as video:
            video.append(np.zeros((48, 66, 3), np.uint8))
    with pytest.raises(ValueError, match=r"frame\.dtype"):
        with VideoWriter(path, fps=10, width=64, height=48) as video:
            video.append(np.zeros((48, 64, 3), np.float32))
    with pytest.raises(RuntimeError, match="no frames"):
        with VideoWriter(path, fps=10, width=64, height=48):
            pass
    assert list(tmp_path.iterdir()) == []


# --------------------------------------------------------------------------- framing


def test_bounding_box_covers_segment_ends():
    model = chain_model()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    lo, hi = bounding_box(model, data)
    # Straight chain: x from 0 to 4 segments (past the last body origin), floor excluded.
    np.testing.assert_allclose(lo, [0, -0.0035, 0.009], atol=1e-9)
    np.testing.assert_allclose(hi, [N_SEG * SEG_L, 0.0035, 0.011], atol=1e-9)


def test_auto_frame_side_view_fills_width():
    model = chain_model()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    frame = auto_frame(model, data, width=640, height=480)
    assert frame.azimuth == 90 and -10 <= frame.elevation <= 0
    np.testing.assert_allclose(frame.lookat, [N_SEG * SEG_L / 2, 0, 0.01], atol=1e-9)
    tan_half = np.tan(np.radians(model.vis.global_.fovy) / 2)
    visible_w = 2 * (frame.distance - 0.0035) * tan_half * 640 / 480
    # (the lookat plane is 3.5 mm behind the near face; elevation tilts it slightly)
    assert N_SEG * SEG_L / visible_w == pytest.approx(0.7, rel=0.01)


def test_frame_for_trajectory_covers_all_frames_and_restores_qpos():
    model = chain_model()
    data = mujoco.MjData(model)
    data.qpos[:] = 0.1
    mujoco.mj_forward(model, data)
    frames = bend_frames()
    frame = frame_for_trajectory(model, data, frames)
    np.testing.assert_array_equal(data.qpos, 0.1)
    for q in frames:
        data.qpos[:] = q
        mujoco.mj_kinematics(model, data)
        lo, hi = bounding_box(model, data)
        assert np.all(lo >= np.array(frame.bbox_min) - 1e-12)
        assert np.all(hi <= np.array(frame.bbox_max) + 1e-12)
    with pytest.raises(ValueError, match="qpos_frames"):
        frame_for_trajectory(model, data, [np.zeros(3)])


# --------------------------------------------------------------------------- rendering


def test_render_frame_structure_fills_70_percent(gl):
    model = chain_model(floor=False)  # uniform backdrop: every other pixel is structure
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    with SceneRenderer(model, 640, 480) as scene:
        image = scene.render(data)
        assert isinstance(scene.camera_frame, CameraFrame)
    assert image.shape == (480, 640, 3) and image.dtype == np.uint8
    background = image[5, 320].astype(int)
    assert background.min() > 170  # bright backdrop, not MuJoCo's black
    cols = np.nonzero(np.abs(image.astype(int) - background).sum(axis=2).max(axis=0) > 60)[0]
    fill = (cols.max() - cols.min() + 1) / 640
    assert 0.62 < fill < 0.78
    assert abs((cols.max() + cols.min()) / 2 - 320) < 15  # centred


def test_field_arrow_and_text_drawn(gl):
    model = chain_model(floor=False)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    with SceneRenderer(model, 640, 480) as scene:
        plain = scene.render(data)
        arrow = scene.render(data, field_T=[0.0, 0.0, render.DEFAULT_FIELD_REF_T])
        half = scene.render(data, field_T=[0.0, 0.0, render.DEFAULT_FIELD_REF_T / 2])
        texted = scene.render(data, text="t = 1.00 s")
        side, cx, cy = scene._arrow_box_px()

    def red_rows(img):  # the arrow's pixels, in the top third (orange segments stay out)
        top = img[: 480 // 3].astype(int)
        red = (top[..., 0] > 150) & (top[..., 1] < 90) & (top[..., 2] < 90)
        return np.nonzero(red.any(axis=1))[0], np.nonzero(red.any(axis=0))[0]

    rows, cols = red_rows(arrow)
    assert len(rows) and not len(red_rows(plain)[0])
    # A field of field_ref_T fills 90 % of the corner box, centred there, pointing up (+z).
    assert rows.max() - rows.min() + 1 == pytest.approx(0.9 * side, rel=0.08)
    assert abs((rows.max() + rows.min()) / 2 - cy) <= 3
    assert abs((cols.max() + cols.min()) / 2 - cx) <= 3
    assert cx > 0.75 * 640 and cy < 0.25 * 480  # top-right corner
    rows_half, _ = red_rows(half)
    assert rows_half.max() - rows_half.min() + 1 == pytest.approx(0.45 * side, rel=0.12)
    # The mT label under the arrow, the free text top-left: dark text pixels appear there.
    label = arrow[cy + side // 2 :, int(0.7 * 640) :][:60]
    assert (label.max(axis=2) < 80).sum() > 30
    corner = texted[:40, :150]
    assert (corner.max(axis=2) < 80).sum() > 30
    assert not np.array_equal(corner, plain[:40, :150])


def test_render_rejects_bad_field(gl):
    model = chain_model()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    with SceneRenderer(model, 64, 48) as scene:
        with pytest.raises(ValueError, match="field_T"):
            scene.render(data, field_T=[0.0, 0.01])
        with pytest.raises(ValueError, match="field_T"):
            scene.render(data, field_T=[0.0, np.nan, 0.0])


def test_fast_settings_do_not_change_model(gl):
    model = chain_model()
    before = (model.vis.quality.offsamples, model.vis.global_.offwidth)
    with SceneRenderer(model, 800, 600, fast=True) as scene:  # larger than offwidth 640
        assert scene.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] == 0
        assert scene.scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] == 0
        data = mujoco.MjData(model)
        mujoco.mj_forward(model, data)
        assert scene.render(data).shape == (600, 800, 3)
    assert (model.vis.quality.offsamples, model.vis.global_.offwidth) == before
    with SceneRenderer(model, 64, 48, fast=False) as scene:
        assert scene.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] == 1


def test_render_trajectory_mp4(gl, tmp_path):
    model = chain_model()
    frames = bend_frames(10)
    fields = [np.array([0.0, 0.0, 0.002 * (k + 1)]) for k in range(10)]
    texts = [f"t = {k / 10:.2f} s" for k in range(10)]
    path = render_trajectory(
        model,
        frames,
        tmp_path / "traj.mp4",
        fps=10,
        field_frames_T=fields,
        texts=texts,
        width=W,
        height=H,
    )
    assert path == tmp_path / "traj.mp4" and path.is_file()
    assert path.stat().st_size > 5_000
    assert [p.name for p in tmp_path.iterdir()] == ["traj.mp4"]  # no temp file left
    video = read_frames(path)
    assert len(video) >= 10
    assert all(f.shape == (H, W, 3) for f in video)
    stack = np.stack(video[:10]).astype(float)
    assert stack.std(axis=(1, 2)).min() > 10  # no uniform frames
    # The structure moves: the first and the most bent frame differ clearly.
    assert np.abs(stack[0] - stack[5]).mean() > 2
    assert len({f.tobytes() for f in video}) > 5
    with iio.get_reader(path, format="FFMPEG") as reader:
        meta = reader.get_meta_data()
    assert meta["fps"] == pytest.approx(10)
    assert "h264" in meta["codec"]


def test_render_trajectory_failure_leaves_no_file(gl, tmp_path, monkeypatch):
    model = chain_model()
    calls = {"n": 0}
    original = SceneRenderer.render

    def failing(self, *args, **kwargs):
        calls["n"] += 1
        if calls["n"] == 4:
            raise RuntimeError("render failed")
        return original(self, *args, **kwargs)

    monkeypatch.setattr(SceneRenderer, "render", failing)
    with pytest.raises(RuntimeError, match="render failed"):
        render_trajectory(model, bend_frames(8), tmp_path / "x.mp4", width=W, height=H)
    assert list(tmp_path.iterdir()) == []


def test_render_trajectory_validates_inputs(tmp_path):
    model = chain_model()
    frames = bend_frames(3)
    with pytest.raises(ValueError, match="width"):
        render_trajectory(model, frames, tmp_path / "a.mp4", width=321, height=240)
    with pytest.raises(ValueError, match="fps"):
        render_trajectory(model, frames, tmp_path / "a.mp4", fps=0, width=W, height=H)
    with pytest.raises(ValueError, match="field_frames_T"):
        render_trajectory(model, frames, tmp_path / "a.mp4", field_frames_T=[[0, 0, 0]])
    with pytest.raises(ValueError, match="texts"):
        render_trajectory(model, frames, tmp_path / "a.mp4", texts=["a"])
    with pytest.raises(ValueError, match="qpos_frames"):
        render_trajectory(model, [], tmp_path / "a.mp4")
    assert list(tmp_path.iterdir()) == []
