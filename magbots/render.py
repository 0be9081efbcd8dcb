"""Headless video rendering of magbots scenes (MuJoCo's classic OpenGL renderer on EGL).

Three layers, each usable on its own:

* :class:`VideoWriter` writes H.264 MP4 files (yuv420p, plays everywhere) atomically: the
  frames go to a hidden temporary file next to the target, renamed onto it only when the
  writer closes cleanly; an exception leaves no partial file behind.
* :class:`SceneRenderer` wraps :class:`mujoco.Renderer` with a side-view free camera that
  frames the structure automatically (structures live in the x-z plane: x along the chain,
  z up, so the camera looks along +y with x to the right), fast CPU settings, a field arrow
  drawn into the 3D scene and a text overlay (value in mT).
* :func:`render_trajectory` renders a list of ``qpos`` frames to an MP4 with one camera for
  the whole video.

Typical use::

    from magbots.render import render_trajectory
    render_trajectory(model, qpos_frames, "out/run.mp4", fps=30, field_frames_T=fields)

Backend.  ``MUJOCO_GL`` selects MuJoCo's OpenGL backend and is read once, when ``mujoco``
is first imported.  We default it to ``egl`` here, before importing mujoco, because the
default (GLFW) needs an X display, which servers, CI runners and containers don't have;
EGL renders offscreen, on a GPU or on Mesa's llvmpipe CPU rasteriser.  ``setdefault``
keeps a value the user chose (``osmesa``, ``glfw``).  If ``mujoco`` was already imported
without ``MUJOCO_GL`` (another module imported it first), the backend is already chosen;
:class:`SceneRenderer` then creates its context with MuJoCo's EGL class directly (see
``_make_mujoco_renderer``).  Setting ``MUJOCO_GL=egl`` in the environment, or importing
this module before anything imports mujoco, avoids that detour.

Speed on CPU (Mesa llvmpipe, 640x480, 2 vCPUs): ``fast=True`` (the default) turns shadows
and reflections off and uses no multisampling: about 55-85 frames/s from :meth:`render`
against 4-7 with the model's shadows and 4x multisampling (``fast=False``).  Encoding
(libx264 ``veryfast``) runs at about 80 frames/s.

Conventions: SI units (m, T) in, mT in the overlay text; images are ``(H, W, 3)`` uint8 RGB
with row 0 at the top.
"""

from __future__ import annotations

import os
import sys

# Must run before ``import mujoco``: see "Backend" in the module docstring.
os.environ.setdefault("MUJOCO_GL", "egl")

import math
import secrets
import threading
import warnings
from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from types import TracebackType
from typing import Any

import imageio.v2 as iio
import mujoco
import numpy as np

from magbots.errors import InputError

try:  # Pillow draws the text overlay; without it frames carry no text (the arrow stays).
    from PIL import Image, ImageDraw, ImageFont
except ImportError:  # pragma: no cover - Pillow is a dependency
    Image = ImageDraw = ImageFont = None

__all__ = [
    "MAX_VIDEO_SIDE",
    "CameraFrame",
    "SceneRenderer",
    "VideoWriter",
    "auto_frame",
    "bounding_box",
    "frame_for_trajectory",
    "nice_spacing_m",
    "render_trajectory",
    "tracking_frames",
    "visible_fraction",
]

#: Largest width or height :class:`VideoWriter` accepts (H.264 level limits, sanity).
MAX_VIDEO_SIDE = 4096

#: Side view: looking along +y, x to the right, z up (structures live in the x-z plane).
DEFAULT_AZIMUTH_DEG = 90.0
#: Slightly from above, so a floor shows as a strip under the structure.
DEFAULT_ELEVATION_DEG = -8.0
#: Fraction of the image width (or height, when taller) the structure fills.
DEFAULT_FILL = 0.7
#: Light, slightly blue backdrop: dark and grey structures contrast well on it.
DEFAULT_BACKGROUND_RGB = (0.86, 0.90, 0.96)
ARROW_RGBA = (0.85, 0.08, 0.08, 1.0)
#: The arrow lives in a square box in the top-right corner, this fraction of the height.
ARROW_BOX_FRACTION = 0.24
#: MuJoCo 4.0.1 draws an mjGEOM_ARROW from ``pos`` over this fraction of ``size[2]``
#: (measured: an mjv_connector arrow from a to b ends half way); tests check the length.
_ARROW_DRAWN_FRACTION = 0.5
#: Without an explicit scale, a field of this magnitude fills the arrow box.
DEFAULT_FIELD_REF_T = 0.05

_GEOM_SKIP_TYPES = (int(mujoco.mjtGeom.mjGEOM_PLANE), int(mujoco.mjtGeom.mjGEOM_HFIELD))

#: Reference marks fixed in the world, so that motion reads under a tracking camera: tiles
#: on a floor (light and dark in turn), and suspended particles in a fluid, about this
#: many grid spacings across the view (a 1-2-5 spacing, named in the frame's corner).
MARKS_ACROSS = 8
FLOOR_TILE_RGBA = ((0.86, 0.86, 0.82, 1.0), (0.62, 0.63, 0.59, 1.0))  # light, dark
#: A fluid seen from the side: a light water blue behind the robot, darker particles.
WATER_RGB = (0.66, 0.80, 0.92)
PARTICLE_RGBA = (0.30, 0.48, 0.66, 1.0)
#: The tracking camera keeps the robot at this share of the frame or more (its extent
#: across the view, or up it, whichever is larger), filling up to TRACK_MAX_FILL at its
#: largest pose when its poses differ much in size.
TRACK_MIN_SHARE = 1.0 / 3.0
TRACK_MAX_FILL = 0.9
#: Smoothing of the tracking camera's aim: a centred moving average over this many frames
#: each side (the robot's box centre jitters as its limbs move).
TRACK_SMOOTH_FRAMES = 4


# --------------------------------------------------------------------------- video file


def _check_side(name: str, value: Any) -> int:
    allowed = f"an even integer in [2, {MAX_VIDEO_SIDE}] (H.264 yuv420p needs even sides)"
    if (
        isinstance(value, bool)
        or not isinstance(value, int | np.integer)
        or not 2 <= int(value) <= MAX_VIDEO_SIDE
        or int(value) % 2
    ):
        raise InputError(name, value, allowed)
    return int(value)


def _check_fps(fps: Any) -> float:
    ok = isinstance(fps, int | float | np.integer | np.floating) and not isinstance(fps, bool)
    if not ok or not math.isfinite(float(fps)) or float(fps) <= 0:
        raise InputError("fps", fps, "a finite number > 0 (frames per second)")
    return float(fps)


class VideoWriter:
    """Write an H.264 MP4 (yuv420p) atomically: all of it on success, nothing on failure.

    Frames go to a hidden temporary file in the target's folder; :meth:`close` (or leaving
    the ``with`` block normally) renames it onto ``path``.  An exception inside the ``with``
    block, or :meth:`abort`, removes the temporary file and leaves any existing ``path``
    untouched.  Closing after zero frames is an error (no file is written).

    Args:
        path: target file; its folder is created if missing.  The container is MP4 whatever
            the suffix.
        fps: frames per second, > 0 (fractional allowed, e.g. 29.97).
        width, height: frame size in pixels, even integers in [2, 4096]; every frame must
            have exactly this shape, ``(height, width, 3)`` uint8 (RGBA: alpha is dropped).
        crf: x264 constant rate factor, 0 (lossless) .. 51 (worst); 18-23 is visually good.
        preset: x264 speed preset ("ultrafast" .. "veryslow").

    Example::

        with VideoWriter("out/a.mp4", fps=30, width=640, height=480) as video:
            for frame in frames:
                video.append(frame)
    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        fps: float = 30,
        width: int = 640,
        height: int = 480,
        *,
        crf: int = 20,
        preset: str = "veryfast",
    ) -> None:
        self.fps = _check_fps(fps)
        self.width = _check_side("width", width)
        self.height = _check_side("height", height)
        if isinstance(crf, bool) or not isinstance(crf, int) or not 0 <= crf <= 51:
            raise InputError("crf", crf, "an integer in [0, 51] (x264 constant rate factor)")
        self.path = Path(path)
        if self.path.is_dir():
            raise InputError("path", str(path), "a file path (this is a folder)")
        self.path.parent.mkdir(parents=True, exist_ok=True)
        # Unique hidden name in the same folder, so the final rename is atomic (same
        # filesystem).  The .mp4 suffix makes ffmpeg choose the MP4 muxer.
        self._tmp = self.path.with_name(f".{self.path.name}.{secrets.token_hex(4)}.part.mp4")
        self.frames_written = 0
        self._closed = False
        self._writer = iio.get_writer(
            self._tmp,
            format="FFMPEG",
            mode="I",
            fps=self.fps,
            codec="libx264",
            pixelformat="yuv420p",
            quality=None,  # we pass -crf ourselves
            macro_block_size=1,  # never rescale; sides are validated even
            ffmpeg_log_level="error",
            output_params=["-crf", str(crf), "-preset", preset, "-movflags", "+faststart"],
        )

    @property
    def temp_path(self) -> Path:
        """Where frames go until :meth:`close` renames the file onto :attr:`path`."""
        return self._tmp

    def append(self, frame: np.ndarray) -> None:
        """Add one frame, ``(height, width, 3)`` (or ``(height, width, 4)``) uint8 RGB."""
        if self._closed:
            raise RuntimeError(f"VideoWriter for {self.path} is closed")
        frame = np.asarray(frame)
        want = (self.height, self.width)
        if frame.ndim != 3 or frame.shape[:2] != want or frame.shape[2] not in (3, 4):
            raise InputError("frame.shape", frame.shape, f"({self.height}, {self.width}, 3) RGB (or 4: RGBA)")
        if frame.dtype != np.uint8:
            raise InputError("frame.dtype", str(frame.dtype), "uint8")
        self._writer.append_data(np.ascontiguousarray(frame[..., :3]))
        self.frames_written += 1

    write = append

    def close(self) -> Path:
        """Finish encoding and move the file onto :attr:`path`; returns it.  Idempotent."""
        if self._closed:
            return self.path
        try:
            self._writer.close()
            if self.frames_written == 0:
                raise RuntimeError(f"no frames were written to {self.path}; no file created")
            if not self._tmp.is_file() or self._tmp.stat().st_size == 0:
                raise RuntimeError(f"ffmpeg produced no output for {self.path}")
            os.replace(self._tmp, self.path)
        except BaseException:
            self.abort()
            raise
        self._closed = True
        return self.path

    def abort(self) -> None:
        """Stop without producing a file: the temporary file is removed.  Idempotent."""
        if self._closed:
            return
        self._closed = True
        try:
            self._writer.close()
        except Exception:  # the ffmpeg process may already be broken; we discard it anyway
            pass
        self._tmp.unlink(missing_ok=True)

    def __enter__(self) -> VideoWriter:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()

    def __del__(self) -> None:  # never leave a temp file behind if close() was forgotten
        if not getattr(self, "_closed", True):
            try:
                self.abort()
            except Exception:
                pass


# --------------------------------------------------------------------------- framing


@dataclass(frozen=True)
class CameraFrame:
    """A free-camera placement (MuJoCo conventions: degrees, ``elevation < 0`` = from above).

    ``bbox_min``/``bbox_max`` record the world box (m) the frame was computed for.
    """

    lookat: tuple[float, float, float]
    distance: float
    azimuth: float = DEFAULT_AZIMUTH_DEG
    elevation: float = DEFAULT_ELEVATION_DEG
    bbox_min: tuple[float, float, float] | None = None
    bbox_max: tuple[float, float, float] | None = None

    def apply(self, cam: mujoco.MjvCamera) -> mujoco.MjvCamera:
        """Set ``cam`` to this free-camera placement and return it."""
        cam.type = mujoco.mjtCamera.mjCAMERA_FREE
        cam.fixedcamid = -1
        cam.trackbodyid = -1
        cam.lookat[:] = self.lookat
        cam.distance = self.distance
        cam.azimuth = self.azimuth
        cam.elevation = self.elevation
        return cam


def bounding_box(model: mujoco.MjModel, data: mujoco.MjData) -> tuple[np.ndarray, np.ndarray]:
    """World axis-aligned box (min, max) in m of the structure in ``data``'s current pose.

    It covers the positions of all bodies except the world (``data.xpos``) and the extent
    of every visible geom (its oriented bounding box ``geom_aabb`` at ``geom_xpos`` /
    ``geom_xmat``), so the end of a segment past the last body origin is inside.  Planes
    and height fields (floors) are left out.  Needs kinematics: call ``mj_forward`` (or
    ``mj_kinematics``) first.
    """
    pts_lo: list[np.ndarray] = []
    pts_hi: list[np.ndarray] = []
    if model.nbody > 1:
        xpos = np.asarray(data.xpos[1:])
        pts_lo.append(xpos.min(axis=0))
        pts_hi.append(xpos.max(axis=0))
    if model.ngeom:
        visible = mujoco.MjvOption().geomgroup
        group = np.clip(model.geom_group, 0, len(visible) - 1)
        keep = (
            ~np.isin(model.geom_type, _GEOM_SKIP_TYPES) & (model.geom_rgba[:, 3] > 0) & (visible[group] != 0)
        )
        if np.any(keep):
            aabb = np.asarray(model.geom_aabb)[keep]
            rot = np.asarray(data.geom_xmat)[keep].reshape(-1, 3, 3)
            center = np.asarray(data.geom_xpos)[keep] + np.einsum("nij,nj->ni", rot, aabb[:, :3])
            half = np.einsum("nij,nj->ni", np.abs(rot), aabb[:, 3:])
            pts_lo.append((center - half).min(axis=0))
            pts_hi.append((center + half).max(axis=0))
    if not pts_lo:
        c = np.asarray(model.stat.center, dtype=float)
        h = 0.5 * float(model.stat.extent)
        return c - h, c + h
    return np.min(pts_lo, axis=0), np.max(pts_hi, axis=0)


def _camera_axes(azimuth: float, elevation: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(forward, right, up) unit vectors of a MuJoCo free camera."""
    az, el = math.radians(azimuth), math.radians(elevation)
    fwd = np.array([math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)])
    right = np.array([math.sin(az), -math.cos(az), 0.0])
    up = np.cross(right, fwd)
    return fwd, right, up


def _frame_box(
    model: mujoco.MjModel,
    lo: np.ndarray,
    hi: np.ndarray,
    width: int,
    height: int,
    azimuth: float,
    elevation: float,
    fill: float,
) -> CameraFrame:
    if not 0 < fill <= 1:
        raise InputError("fill", fill, "a fraction in (0, 1]")
    if width <= 0 or height <= 0:
        raise InputError("width/height", (width, height), "positive integers")
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    fwd, right, up = _camera_axes(azimuth, elevation)
    corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    ext_r = np.ptp(corners @ right)
    ext_u = np.ptp(corners @ up)
    ext_f = np.ptp(corners @ fwd)
    floor = 1e-3 * max(float(model.stat.extent), 1e-6)
    if max(ext_r, ext_u) < floor:  # a point: frame the model's own size instead
        ext_r = ext_u = float(model.stat.extent)
    tan_half = math.tan(math.radians(model.vis.global_.fovy) / 2)
    aspect = width / height
    distance = max(ext_r / (fill * 2 * tan_half * aspect), ext_u / (fill * 2 * tan_half))
    distance += 0.5 * ext_f  # the near face of the box is closer than its centre
    center = 0.5 * (lo + hi)
    return CameraFrame(
        lookat=tuple(float(v) for v in center),
        distance=float(distance),
        azimuth=float(azimuth),
        elevation=float(elevation),
        bbox_min=tuple(float(v) for v in lo),
        bbox_max=tuple(float(v) for v in hi),
    )


def auto_frame(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    *,
    width: int = 640,
    height: int = 480,
    azimuth: float = DEFAULT_AZIMUTH_DEG,
    elevation: float = DEFAULT_ELEVATION_DEG,
    fill: float = DEFAULT_FILL,
) -> CameraFrame:
    """Side-view camera that frames the structure in ``data``'s current pose.

    Looks at the centre of :func:`bounding_box` from ``azimuth``/``elevation`` (default: a
    side view along +y, x to the right, 8 degrees from above), at the distance where the
    box fills ``fill`` (70 %) of the image width, or of its height when the box is taller
    than the image aspect.  ``mj_forward`` must have been called on ``data``.
    """
    lo, hi = bounding_box(model, data)
    return _frame_box(model, lo, hi, width, height, azimuth, elevation, fill)


def frame_for_trajectory(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    qpos_frames: Sequence[np.ndarray],
    *,
    width: int = 640,
    height: int = 480,
    azimuth: float = DEFAULT_AZIMUTH_DEG,
    elevation: float = DEFAULT_ELEVATION_DEG,
    fill: float = DEFAULT_FILL,
) -> CameraFrame:
    """One fixed camera for a whole video: :func:`auto_frame` of the union of the boxes.

    Runs ``mj_kinematics`` for every frame; afterwards ``data.qpos`` is restored and
    ``mj_forward`` called, so ``data`` is as consistent as before (its ``qpos`` unchanged).
    """
    frames = _check_qpos_frames(model, qpos_frames)
    saved = data.qpos.copy()
    lo = np.full(3, np.inf)
    hi = np.full(3, -np.inf)
    try:
        for q in frames:
            data.qpos[:] = q
            mujoco.mj_kinematics(model, data)
            flo, fhi = bounding_box(model, data)
            lo, hi = np.minimum(lo, flo), np.maximum(hi, fhi)
    finally:
        data.qpos[:] = saved
        mujoco.mj_forward(model, data)
    return _frame_box(model, lo, hi, width, height, azimuth, elevation, fill)


def tracking_frames(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    qpos_frames: Sequence[np.ndarray],
    *,
    width: int = 640,
    height: int = 480,
    azimuth: float = DEFAULT_AZIMUTH_DEG,
    elevation: float = DEFAULT_ELEVATION_DEG,
    fill: float = DEFAULT_FILL,
    smooth_frames: int = TRACK_SMOOTH_FRAMES,
) -> list[CameraFrame]:
    """A camera that follows the robot: one :class:`CameraFrame` per frame.

    The distance is fixed for the whole video, set so that the robot's largest box in any
    single frame fills ``fill`` of the image (not the box of the whole trajectory, which
    shrinks a robot that travels far), or more, up to TRACK_MAX_FILL, where that is what
    keeps its smallest pose at TRACK_MIN_SHARE of the frame; the aim follows the centre of
    each frame's box, smoothed over ``smooth_frames`` frames each side. ``data`` is
    restored as in :func:`frame_for_trajectory`.
    """
    frames = _check_qpos_frames(model, qpos_frames)
    saved = data.qpos.copy()
    centers, sizes = [], []
    try:
        for q in frames:
            data.qpos[:] = q
            mujoco.mj_kinematics(model, data)
            lo, hi = bounding_box(model, data)
            centers.append(0.5 * (lo + hi))
            sizes.append(hi - lo)
    finally:
        data.qpos[:] = saved
        mujoco.mj_forward(model, data)
    size = np.max(sizes, axis=0)
    reference = _frame_box(model, -0.5 * size, 0.5 * size, width, height, azimuth, elevation, fill)
    boxes = [replace(reference, bbox_min=tuple(-0.5 * z), bbox_max=tuple(0.5 * z)) for z in sizes]
    shares = [visible_fraction(model, b, width, height) for b in boxes]
    if min(shares) < TRACK_MIN_SHARE:  # poses of very different sizes: come closer, within bounds
        closer = min(TRACK_MIN_SHARE / min(shares), TRACK_MAX_FILL / max(shares))
        if closer > 1.0:
            reference = replace(reference, distance=reference.distance / closer)
    centers_arr = np.asarray(centers)
    k = max(0, int(smooth_frames))
    padded = np.concatenate(
        [np.repeat(centers_arr[:1], k, 0), centers_arr, np.repeat(centers_arr[-1:], k, 0)]
    )
    kernel = np.ones(2 * k + 1) / (2 * k + 1)
    aim = np.column_stack([np.convolve(padded[:, i], kernel, mode="valid") for i in range(3)])
    return [
        replace(
            reference,
            lookat=tuple(float(v) for v in a),
            bbox_min=tuple(float(v) for v in c - 0.5 * z),
            bbox_max=tuple(float(v) for v in c + 0.5 * z),
        )
        for a, c, z in zip(aim, centers_arr, sizes, strict=True)
    ]


def visible_fraction(model: mujoco.MjModel, frame: CameraFrame, width: int, height: int) -> float:
    """The largest share of the image width or height the box ``frame.bbox_*`` covers
    under ``frame`` (side view: its extent across the view over the visible extent at the
    camera's distance)."""
    lo, hi = np.asarray(frame.bbox_min, float), np.asarray(frame.bbox_max, float)
    _, right, up = _camera_axes(frame.azimuth, frame.elevation)
    corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    tan_half = math.tan(math.radians(model.vis.global_.fovy) / 2)
    visible_h = 2 * frame.distance * tan_half
    across = np.ptp(corners @ right) / (visible_h * width / height)
    return float(max(across, np.ptp(corners @ up) / visible_h))


def nice_spacing_m(span_m: float, count: int = MARKS_ACROSS) -> float:
    """A 1-2-5 grid spacing (m) that puts about ``count`` marks across ``span_m``."""
    raw = max(span_m, 1e-9) / max(count, 1)
    exponent = math.floor(math.log10(raw))
    for step in (1.0, 2.0, 5.0, 10.0):
        if raw <= step * 10**exponent:
            return step * 10**exponent
    return 10.0 ** (exponent + 1)  # pragma: no cover - the loop always returns


def _check_qpos_frames(model: mujoco.MjModel, qpos_frames: Sequence[np.ndarray]) -> np.ndarray:
    try:
        frames = np.asarray(qpos_frames, dtype=float)
    except (TypeError, ValueError) as err:
        raise InputError(
            "qpos_frames", f"<{type(qpos_frames).__name__}>", f"a sequence of {model.nq}-vectors"
        ) from err
    if frames.ndim != 2 or frames.shape[0] == 0 or frames.shape[1] != model.nq:
        raise InputError("qpos_frames.shape", frames.shape, f"(n_frames >= 1, nq = {model.nq})")
    if not np.all(np.isfinite(frames)):
        raise InputError("qpos_frames", "non-finite values", "finite joint positions")
    return frames


# --------------------------------------------------------------------------- renderer

_GL_SWAP_LOCK = threading.Lock()


def _egl_backend_missed() -> bool:
    """True when EGL is wanted but mujoco was imported before MUJOCO_GL was set."""
    if not sys.platform.startswith("linux"):
        return False
    wanted = os.environ.get("MUJOCO_GL", "").lower().strip()
    try:
        from mujoco.rendering.classic import gl_context
    except ImportError:  # pragma: no cover - other mujoco layouts
        return False
    chosen = getattr(gl_context, "_MUJOCO_GL", wanted)
    return wanted == "egl" and chosen != "egl"


def _make_mujoco_renderer(
    model: mujoco.MjModel, height: int, width: int, max_geom: int = 10000
) -> mujoco.Renderer:
    """``mujoco.Renderer(model, height, width)`` on EGL even if mujoco picked GLFW.

    mujoco chooses its GL context class when first imported.  If that happened before
    ``MUJOCO_GL=egl`` was set (another module imported mujoco first, no display), the class
    is GLFW's and fails headless.  Then we hand mujoco's own EGL class to the renderer's
    constructor (it keeps the class it was built with; the module global is put back).
    """
    if _egl_backend_missed():
        from mujoco.egl import GLContext as EglContext
        from mujoco.rendering.classic import gl_context

        with _GL_SWAP_LOCK:
            previous = gl_context.GLContext
            gl_context.GLContext = EglContext
            try:
                return mujoco.Renderer(model, height, width, max_geom=max_geom)
            finally:
                gl_context.GLContext = previous
    return mujoco.Renderer(model, height, width, max_geom=max_geom)


def _load_font(size: int) -> Any:
    if ImageFont is None:
        return None
    try:
        return ImageFont.load_default(size=size)
    except TypeError:  # Pillow < 10.1: fixed-size bitmap font
        return ImageFont.load_default()


class SceneRenderer:
    """Render a model's scene to RGB frames, with an optional field arrow and text.

    Args:
        model: the compiled model.
        width, height: image size in pixels (video needs even sides).  The model's offscreen
            buffer is enlarged for the renderer if it is smaller (the model is left as is).
        camera: ``None`` for a free camera framed automatically (side view, see
            :func:`auto_frame`; computed on the first :meth:`render` and then kept fixed,
            or given with ``frame``); a model camera name or id; or an ``mujoco.MjvCamera``.
        lookat, distance, azimuth, elevation: overrides of the automatic framing (free
            camera only).  ``azimuth``/``elevation`` also steer the automatic distance.
        frame: a precomputed :class:`CameraFrame` (e.g. :func:`frame_for_trajectory`).
        fast: turn shadows and reflections off and use no multisample antialiasing (about
            10x faster on CPU rasterisers); ``False`` keeps the model's visual settings.
            ``offsamples`` is read when the GL context is made, so it is set on the model
            only while the renderer is created and then put back.
        field_arrow_m_per_T: arrow length per tesla (m/T).  ``None``: a field of
            ``field_ref_T`` fills the arrow box.  Lengths are capped at the box (the text
            always shows the true value).
        field_ref_T: field magnitude that fills the arrow box when no scale is given.
        background_rgb: colour of a backdrop placed far behind the structure (MuJoCo's
            background is black otherwise); ``None`` for no backdrop.
        font_size: overlay text size in pixels (default: height / 30).
        marks: draw reference marks fixed in the world so that motion reads when the camera
            tracks the robot: light and dark tiles on a floor plane, suspended particles and a water
            blue backdrop when the model has a fluid (``opt.density > 0``); the grid
            spacing is named in the bottom-left corner. Models with neither get none.

    Call ``mujoco.mj_forward(model, data)`` (or step) before :meth:`render`: the scene is
    built from ``data``'s kinematics, and a fresh ``MjData`` draws every body at the origin.
    Use as a context manager, or call :meth:`close`, to free the GL context.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        width: int = 640,
        height: int = 480,
        camera: int | str | mujoco.MjvCamera | None = None,
        lookat: Sequence[float] | None = None,
        distance: float | None = None,
        azimuth: float | None = None,
        elevation: float | None = None,
        *,
        frame: CameraFrame | None = None,
        fast: bool = True,
        field_arrow_m_per_T: float | None = None,
        field_ref_T: float = DEFAULT_FIELD_REF_T,
        background_rgb: Sequence[float] | None = DEFAULT_BACKGROUND_RGB,
        font_size: int | None = None,
        max_geom: int = 10000,
        marks: bool = True,
    ) -> None:
        for name, value in (("width", width), ("height", height)):
            if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < 1:
                raise InputError(name, value, "a positive integer (pixels)")
        if camera is not None and any(v is not None for v in (lookat, distance, azimuth, elevation, frame)):
            raise InputError(
                "camera",
                camera,
                "None when lookat/distance/azimuth/elevation/frame are given (free camera)",
            )
        if distance is not None and not distance > 0:
            raise InputError("distance", distance, "a distance > 0 (m)")
        if field_arrow_m_per_T is not None and not field_arrow_m_per_T > 0:
            raise InputError("field_arrow_m_per_T", field_arrow_m_per_T, "> 0 (m/T) or None")
        if not field_ref_T > 0:
            raise InputError("field_ref_T", field_ref_T, "> 0 (T)")
        self.model = model
        self.width, self.height = int(width), int(height)
        self.fast = bool(fast)
        self.field_arrow_m_per_T = field_arrow_m_per_T
        self.field_ref_T = float(field_ref_T)
        self.marks = bool(marks)
        planes = np.flatnonzero(model.geom_type == mujoco.mjtGeom.mjGEOM_PLANE)
        self._floor_z = float(model.geom_pos[planes[0], 2]) if (self.marks and len(planes)) else None
        self._in_fluid = self.marks and float(model.opt.density) > 0
        if self._in_fluid and background_rgb is DEFAULT_BACKGROUND_RGB:
            background_rgb = WATER_RGB
        self.background_rgb = None if background_rgb is None else tuple(float(c) for c in background_rgb)
        self._overrides = {"lookat": lookat, "distance": distance}
        self._azimuth = DEFAULT_AZIMUTH_DEG if azimuth is None else float(azimuth)
        self._elevation = DEFAULT_ELEVATION_DEG if elevation is None else float(elevation)
        self._warned_full = False
        if self.background_rgb is not None:
            self._backdrop_rgb = np.asarray(self.background_rgb) / self._light_gain()

        self._renderer = self._create_renderer(max_geom)
        flags = self._renderer.scene.flags
        if self.fast:
            flags[mujoco.mjtRndFlag.mjRND_SHADOW] = 0
            flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = 0
        self.option = mujoco.MjvOption()

        self._free = camera is None
        self._frame: CameraFrame | None = None
        if camera is None:
            self._camera = mujoco.MjvCamera()
            mujoco.mjv_defaultFreeCamera(model, self._camera)
            if frame is not None:
                self.set_frame(frame)
        elif isinstance(camera, mujoco.MjvCamera):
            self._camera = camera
        else:
            camid = camera
            if isinstance(camera, str):
                camid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, camera)
            if not isinstance(camid, int | np.integer) or not 0 <= camid < model.ncam:
                names = [model.camera(i).name for i in range(model.ncam)]
                raise InputError("camera", camera, f"None, an MjvCamera, or one of {names}")
            self._camera = mujoco.MjvCamera()
            self._camera.type = mujoco.mjtCamera.mjCAMERA_FIXED
            self._camera.fixedcamid = int(camid)

        size = font_size if font_size is not None else max(10, round(self.height / 30))
        self._font = _load_font(int(size))
        self._measure: Any = None

    # -- setup -------------------------------------------------------------------------

    def _create_renderer(self, max_geom: int) -> mujoco.Renderer:
        """Create the GL renderer with temporary changes to the model's visual settings.

        MuJoCo reads the offscreen buffer size and multisampling (``offsamples``) when the
        GL context is made; both are restored on the model right after.
        """
        m = self.model
        glob, quality = m.vis.global_, m.vis.quality
        saved = (glob.offwidth, glob.offheight, quality.offsamples)
        glob.offwidth = max(glob.offwidth, self.width)
        glob.offheight = max(glob.offheight, self.height)
        if self.fast:
            quality.offsamples = 0
        try:
            renderer = _make_mujoco_renderer(m, self.height, self.width, max_geom)
        except Exception as err:
            raise RuntimeError(
                f"could not create an OpenGL context for rendering "
                f"(MUJOCO_GL={os.environ.get('MUJOCO_GL')!r}): {err}. Headless Linux needs "
                "EGL (libEGL, e.g. Mesa) and MUJOCO_GL=egl set before mujoco is imported."
            ) from err
        finally:
            glob.offwidth, glob.offheight, quality.offsamples = saved
        return renderer

    @property
    def renderer(self) -> mujoco.Renderer:
        """The wrapped :class:`mujoco.Renderer`."""
        return self._renderer

    @property
    def scene(self) -> mujoco.MjvScene:
        return self._renderer.scene

    @property
    def camera(self) -> mujoco.MjvCamera:
        return self._camera

    @property
    def camera_frame(self) -> CameraFrame | None:
        """The fixed free-camera placement, once set or computed (``None`` before)."""
        return self._frame

    def set_frame(self, frame: CameraFrame) -> CameraFrame:
        """Fix the free camera at ``frame`` (with this renderer's overrides applied)."""
        if not self._free:
            raise RuntimeError("set_frame applies to the free camera only (camera=None)")
        lookat, distance = self._overrides["lookat"], self._overrides["distance"]
        if lookat is not None:
            frame = replace(frame, lookat=tuple(float(v) for v in lookat))
        if distance is not None:
            frame = replace(frame, distance=float(distance))
        self._frame = frame
        frame.apply(self._camera)
        return frame

    def frame_data(self, data: mujoco.MjData) -> CameraFrame:
        """Frame the free camera on ``data``'s current pose (:func:`auto_frame`) and keep it."""
        return self.set_frame(self._auto(auto_frame, data))

    def frame_trajectory(self, data: mujoco.MjData, qpos_frames: Sequence[np.ndarray]) -> CameraFrame:
        """Frame the free camera on a whole trajectory (:func:`frame_for_trajectory`)."""
        return self.set_frame(self._auto(frame_for_trajectory, data, qpos_frames))

    def _auto(self, fn: Any, data: mujoco.MjData, *args: Any) -> CameraFrame:
        return fn(
            self.model,
            data,
            *args,
            width=self.width,
            height=self.height,
            azimuth=self._azimuth,
            elevation=self._elevation,
        )

    # -- drawing -----------------------------------------------------------------------

    def render(
        self,
        data: mujoco.MjData,
        field_T: np.ndarray | Sequence[float] | None = None,
        text: str | None = None,
    ) -> np.ndarray:
        """Render ``data`` (``mj_forward`` already called) to an ``(H, W, 3)`` uint8 image.

        ``field_T``: the applied field (3-vector, T, world frame), drawn as a red arrow in
        the top-right corner (length proportional to ``|B|``, see the constructor) and
        labelled in mT under it; a field along y points into the screen and shows as
        a short arrow.  ``text``: free text (may span lines) in the top-left corner.
        """
        field = None
        if field_T is not None:
            field = np.asarray(field_T, dtype=float).reshape(-1)
            if field.shape != (3,) or not np.all(np.isfinite(field)):
                raise InputError("field_T", field_T, "a finite 3-vector in tesla (world frame)")
        if self._free and self._frame is None:
            self.frame_data(data)
        self._renderer.update_scene(data, self._camera, self.option)
        view = self._view_geometry(data)
        if self.background_rgb is not None:
            self._add_backdrop(view)
        note = self._add_marks(view) if (self._floor_z is not None or self._in_fluid) else None
        arrow_box = None
        if field is not None:
            arrow_box = self._add_field_arrow(view, field)
        image = self._renderer.render()
        if (text or field is not None or note) and Image is not None:
            image = self._draw_text(image, text, field, arrow_box, note)
        return image

    def _view_geometry(self, data: mujoco.MjData) -> dict[str, Any]:
        """Camera pose and the size of the visible region at the structure's depth."""
        # The scene holds a stereo pair (eyes +/- ipd/2 apart, 68 mm: large at our scale);
        # a mono render uses their average.
        cams = [self.scene.camera[0], self.scene.camera[1]]
        glcam = cams[0]
        pos = np.mean([np.asarray(c.pos, dtype=float) for c in cams], axis=0)
        fwd = np.mean([np.asarray(c.forward, dtype=float) for c in cams], axis=0)
        up = np.mean([np.asarray(c.up, dtype=float) for c in cams], axis=0)
        fwd /= np.linalg.norm(fwd)
        up /= np.linalg.norm(up)
        right = np.cross(fwd, up)
        right /= np.linalg.norm(right)
        if self._free:
            depth = float(self._camera.distance)
        else:
            lo, hi = bounding_box(self.model, data)
            depth = float(np.dot(0.5 * (lo + hi) - pos, fwd))
        near = float(glcam.frustum_near)
        depth = max(depth, 2 * near)
        top, bottom = float(glcam.frustum_top), float(glcam.frustum_bottom)
        scale = 1.0 if glcam.orthographic else depth / near  # near-plane units -> at depth
        half_h = 0.5 * (top - bottom) * scale
        half_w = half_h * self.width / self.height
        center = pos + depth * fwd + up * (0.5 * (top + bottom) * scale)
        center += right * (float(glcam.frustum_center) * scale)
        zfar = float(glcam.frustum_far)
        return {
            "pos": pos,
            "fwd": fwd,
            "up": up,
            "right": right,
            "depth": depth,
            "half_w": half_w,
            "half_h": half_h,
            "center": center,
            "zfar": zfar,
            "ortho": bool(glcam.orthographic),
            "near": near,
            "top": top,
            "bottom": bottom,
        }

    def _new_geom(self) -> mujoco.MjvGeom | None:
        scene = self.scene
        if scene.ngeom >= scene.maxgeom:
            if not self._warned_full:
                warnings.warn(
                    "scene is full (maxgeom); field arrow/backdrop not drawn",
                    RuntimeWarning,
                    stacklevel=3,
                )
                self._warned_full = True
            return None
        geom = scene.geoms[scene.ngeom]
        scene.ngeom += 1
        return geom

    def _add_backdrop(self, view: dict[str, Any]) -> None:
        """A large emissive panel far behind the structure, facing the camera.

        MuJoCo clears the frame to black and has no background colour setting short of a
        skybox texture in the model; the panel hides the black.  Its colour is divided by
        the light it receives (:meth:`_light_gain`) so it renders close to
        ``background_rgb``.  (Linear fog, which would also blend a floor into the panel,
        did not render as expected in MuJoCo 4.0.1's classic renderer.)
        """
        depth, zfar = view["depth"], view["zfar"]
        back = 3.0 * depth  # far enough behind a planar structure, hides the far floor
        if zfar > 0:
            back = min(back, 0.9 * zfar)
        back = max(back, 1.5 * depth)
        geom = self._new_geom()
        if geom is None:
            return
        grow = 1.0 if view["ortho"] else back / depth
        half_w, half_h = 2.5 * view["half_w"] * grow, 2.5 * view["half_h"] * grow
        center = view["pos"] + back * view["fwd"]
        mat = np.column_stack([view["right"], view["up"], -view["fwd"]]).ravel()
        rgba = np.array([*np.clip(self._backdrop_rgb, 0, 1), 1.0], dtype=np.float32)
        mujoco.mjv_initGeom(
            geom,
            mujoco.mjtGeom.mjGEOM_BOX,
            np.array([half_w, half_h, 1e-3 * back]),
            center,
            mat,
            rgba,
        )
        geom.category = mujoco.mjtCatBit.mjCAT_DECOR
        geom.emission = 1.0
        geom.specular = 0.0
        geom.shininess = 0.0
        geom.castshadow = 0

    def _add_marks(self, view: dict[str, Any]) -> str:
        """World-fixed marks around the view (see ``marks``); returns the corner note."""
        spacing = nice_spacing_m(2.0 * view["half_w"])
        cx, cz = float(view["center"][0]), float(view["center"][2])
        reach_x = 1.6 * view["half_w"]
        ks = range(math.floor((cx - reach_x) / spacing), math.ceil((cx + reach_x) / spacing) + 1)
        if self._floor_z is not None:
            depth = view["depth"]
            # a checkerboard from under the camera to far behind the robot (the camera looks
            # along +y), so both the motion along x and the floor's depth read
            rows = range(math.floor(-1.0 * depth / spacing), math.ceil(3.0 * depth / spacing))
            for row in rows:
                # the view widens with the distance from the camera (at y = -depth)
                widen = max(1.0, (depth + (row + 1) * spacing) / depth)
                row_ks = range(
                    math.floor((cx - widen * reach_x) / spacing),
                    math.ceil((cx + widen * reach_x) / spacing) + 1,
                )
                for k in row_ks:
                    geom = self._new_geom()
                    if geom is None:
                        break
                    mujoco.mjv_initGeom(
                        geom,
                        mujoco.mjtGeom.mjGEOM_BOX,
                        np.array([0.5 * spacing, 0.5 * spacing, 1e-6 * depth]),
                        np.array([(k + 0.5) * spacing, (row + 0.5) * spacing, self._floor_z + 2e-4 * depth]),
                        np.eye(3).ravel(),
                        np.array(FLOOR_TILE_RGBA[(k + row) % 2], dtype=np.float32),
                    )
                    geom.category = mujoco.mjtCatBit.mjCAT_DECOR
                    geom.emission = 0.6  # a side view lights the floor grazingly: keep it readable
                    geom.castshadow = 0
        if self._in_fluid:
            back = 0.25 * view["depth"]  # behind the robot (the camera looks along +y)
            reach_z = 1.6 * view["half_h"]
            js = range(math.floor((cz - reach_z) / spacing), math.ceil((cz + reach_z) / spacing) + 1)
            radius = 0.04 * spacing
            for k in ks:
                for j in js:
                    geom = self._new_geom()
                    if geom is None:
                        break
                    mujoco.mjv_initGeom(
                        geom,
                        mujoco.mjtGeom.mjGEOM_SPHERE,
                        np.array([radius, radius, radius]),
                        np.array([k * spacing, back, j * spacing]),
                        np.eye(3).ravel(),
                        np.array(PARTICLE_RGBA, dtype=np.float32),
                    )
                    geom.category = mujoco.mjtCatBit.mjCAT_DECOR
                    geom.emission = 0.3
                    geom.castshadow = 0
        what = "floor tiles" if self._floor_z is not None else "particles"
        return f"{what}: {spacing * 1e3:g} mm apart"

    def _light_gain(self) -> np.ndarray:
        """Light on a far camera-facing emissive panel, per channel (estimate).

        Emission (1) + the headlight (ambient + diffuse, head-on) + the model lights'
        ambient.  Their diffuse part is left out: spot lights rarely reach that far and
        directional ones hit it obliquely; where they do, the panel comes out brighter.
        """
        vis = self.model.vis
        gain = np.ones(3)
        if vis.headlight.active:
            gain += np.asarray(vis.headlight.ambient) + np.asarray(vis.headlight.diffuse)
        for i in range(self.model.nlight):
            if self.model.light_active[i]:
                gain += np.asarray(self.model.light_ambient[i])
        return gain

    def _arrow_box_px(self) -> tuple[int, int, int]:
        """(box side, centre x, centre y) in pixels of the arrow's corner box."""
        side = max(8, round(ARROW_BOX_FRACTION * min(self.height, self.width)))
        margin = max(4, round(0.02 * self.height))
        return side, self.width - margin - side // 2, margin + side // 2

    def _add_field_arrow(self, view: dict[str, Any], field: np.ndarray) -> tuple[int, ...]:
        side_px, cx, cy = self._arrow_box_px()
        m_per_px = 2 * view["half_h"] / self.height
        max_len = 0.9 * side_px * m_per_px
        # Pixel (cx, cy) -> a world point at the structure's depth.
        x_ndc = (cx - 0.5 * self.width) / (0.5 * self.width)
        y_ndc = (0.5 * self.height - cy) / (0.5 * self.height)
        anchor = (
            view["center"] + view["right"] * (x_ndc * view["half_w"]) + view["up"] * (y_ndc * view["half_h"])
        )
        box = (cx - side_px // 2, cy - side_px // 2, cx + side_px // 2, cy + side_px // 2)
        magnitude = float(np.linalg.norm(field))
        if magnitude <= 1e-12:
            return box
        scale = self.field_arrow_m_per_T or max_len / self.field_ref_T
        length = min(magnitude * scale, max_len)
        direction = field / magnitude
        start = anchor - 0.5 * length * direction
        end = anchor + 0.5 * length * direction
        geom = self._new_geom()
        if geom is None:
            return box
        rgba = np.array(ARROW_RGBA, dtype=np.float32)
        mujoco.mjv_initGeom(
            geom, mujoco.mjtGeom.mjGEOM_ARROW, np.zeros(3), np.zeros(3), np.eye(3).ravel(), rgba
        )
        width = 0.045 * max_len
        mujoco.mjv_connector(geom, mujoco.mjtGeom.mjGEOM_ARROW, width, start, end)
        geom.size[2] = length / _ARROW_DRAWN_FRACTION
        geom.category = mujoco.mjtCatBit.mjCAT_DECOR
        geom.emission = 0.35
        geom.castshadow = 0
        return box

    def _draw_text(
        self,
        image: np.ndarray,
        text: str | None,
        field: np.ndarray | None,
        arrow_box: tuple[int, ...] | None,
        note: str | None = None,
    ) -> np.ndarray:
        """Draw labels (dark text on white boxes) into ``image`` in place; returns it.

        Each label is drawn on a small PIL image of its own box only (a whole-frame
        round trip through PIL costs more than the label).
        """
        font = self._font
        pad = max(2, round(0.006 * self.height))
        margin = max(4, round(0.02 * self.height))
        if self._measure is None:
            self._measure = ImageDraw.Draw(Image.new("RGB", (1, 1)))

        def label(xy: tuple[float, float], s: str, anchor: str, align: str) -> None:
            bbox = self._measure.multiline_textbbox(xy, s, font=font, anchor=anchor, align=align)
            x0, y0 = max(0, int(bbox[0]) - pad), max(0, int(bbox[1]) - pad)
            x1 = min(self.width, math.ceil(bbox[2]) + pad + 1)
            y1 = min(self.height, math.ceil(bbox[3]) + pad + 1)
            if x1 <= x0 or y1 <= y0:
                return
            patch = Image.new("RGB", (x1 - x0, y1 - y0), (255, 255, 255))
            draw = ImageDraw.Draw(patch)
            draw.rectangle((0, 0, x1 - x0 - 1, y1 - y0 - 1), outline=(150, 150, 150))
            local = (xy[0] - x0, xy[1] - y0)
            draw.multiline_text(local, s, font=font, fill=(20, 20, 20), anchor=anchor, align=align)
            image[y0:y1, x0:x1] = np.asarray(patch)

        if text:
            label((margin, margin), str(text), "la", "left")
        if field is not None:
            mt = 1e3 * field
            s = f"|B| = {np.linalg.norm(mt):.1f} mT\n({mt[0]:+.1f}, {mt[1]:+.1f}, {mt[2]:+.1f})"
            if arrow_box is not None:
                x, y = (arrow_box[0] + arrow_box[2]) / 2, arrow_box[3] + pad
            else:
                x, y = self.width - margin, margin
            label((x, y), s, "ma", "center")
        if note:
            label((margin, self.height - margin), note, "ld", "left")
        return image

    # -- lifetime ----------------------------------------------------------------------

    def close(self) -> None:
        """Free the GL context.  Idempotent."""
        renderer = getattr(self, "_renderer", None)
        if renderer is not None:
            renderer.close()
            self._renderer = None

    def __enter__(self) -> SceneRenderer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


# --------------------------------------------------------------------------- trajectory


def render_trajectory(
    model: mujoco.MjModel,
    qpos_frames: Sequence[np.ndarray],
    path: str | os.PathLike[str],
    fps: float = 30,
    field_frames_T: Sequence[np.ndarray] | None = None,
    texts: Sequence[str] | None = None,
    width: int = 640,
    height: int = 480,
    *,
    camera: int | str | mujoco.MjvCamera | None = None,
    fast: bool = True,
    field_arrow_m_per_T: float | None = None,
    data: mujoco.MjData | None = None,
    crf: int = 20,
    track: bool = False,
) -> Path:
    """Render ``qpos_frames`` to an H.264 MP4 at ``path`` and return ``Path(path)``.

    Each frame sets ``data.qpos``, calls ``mj_forward`` and renders.  The free camera
    (``camera=None``) is framed once on the whole trajectory and kept fixed.  Without
    ``field_arrow_m_per_T`` the largest field of the video fills the arrow box, so arrows
    compare across frames.  ``field_frames_T`` and ``texts``, when given, need one entry
    per frame.  ``track``: follow the robot instead (:func:`tracking_frames`), so a robot
    that travels stays large in the frame.  ``data`` (default: a new ``MjData``) is left at
    the last frame.  The file
    appears only when the whole video was written (see :class:`VideoWriter`).
    """
    frames = _check_qpos_frames(model, qpos_frames)
    n = len(frames)
    fields = None
    if field_frames_T is not None:
        fields = np.asarray(field_frames_T, dtype=float)
        if fields.shape != (n, 3) or not np.all(np.isfinite(fields)):
            raise InputError("field_frames_T.shape", fields.shape, f"({n}, 3) finite, in T")
    if texts is not None and len(texts) != n:
        raise InputError("len(texts)", len(texts), f"{n} (one per qpos frame)")
    if data is None:
        data = mujoco.MjData(model)
    ref = DEFAULT_FIELD_REF_T
    if fields is not None:
        biggest = float(np.max(np.linalg.norm(fields, axis=1)))
        ref = biggest if biggest > 0 else ref
    with VideoWriter(path, fps=fps, width=width, height=height, crf=crf) as video:
        with SceneRenderer(
            model,
            width,
            height,
            camera,
            fast=fast,
            field_arrow_m_per_T=field_arrow_m_per_T,
            field_ref_T=ref,
        ) as scene:
            aims = None
            if camera is None and track:
                aims = tracking_frames(model, data, frames, width=width, height=height)
            elif camera is None:
                scene.frame_trajectory(data, frames)
            for i, q in enumerate(frames):
                if aims is not None:
                    scene.set_frame(aims[i])
                data.qpos[:] = q
                mujoco.mj_forward(model, data)
                image = scene.render(
                    data,
                    None if fields is None else fields[i],
                    None if texts is None else texts[i],
                )
                video.append(image)
    return Path(path)
