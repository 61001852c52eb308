"""Offline video of a logged run (``testbed run --video``): MuJoCo offscreen rendering of the
log's states, without rerunning physics.

``render_run(mcap, out.mp4)`` reads the log (:func:`testbed.logs.log_reader.read_run`), compiles the
MJCF attachment ``model.xml`` (self-contained: obstacle meshes are inline vertices, textures
are builtin, so no asset files are needed), and for every video frame k at simulated time
``t_k = t_start + k * speed / fps`` sets each vessel's joints ``<v>/surge_x, <v>/sway_y,
<v>/yaw`` to the logged NED state linearly interpolated at ``t_k`` (heading unwrapped first),
converted with :mod:`testbed.plant.frames` (qpos = X, Y, theta = x, -y, -psi), calls
``mj_kinematics`` and renders with :class:`mujoco.Renderer`. Frames are piped one by one into
ffmpeg (libx264, yuv420p, ``-preset veryfast -crf 23``) through ``imageio_ffmpeg``; nothing
but the current frame is held, so memory stays flat for runs of any length. The MP4 and the
PNG still are written to temporary names next to the output and renamed at the end, so an
error never leaves a half-written file under the final name.

Cameras (all MuJoCo free cameras, parameters from :func:`camera_pose`):

* ``overview``: fixed, oblique (elevation -60 deg), perspective, fitted so that the map's
  static geometry (walls, obstacles) and all logged tracks are in view;
* ``top``: orthographic top-down (north up, east right) over the vessels' bounding box at each
  frame (margin ``max(2 d_safe, 3 m)``, at least 8 m across), following the fleet;
* ``chase:VESSEL``: perspective, 7 m behind along the heading and 20 deg above the named
  vessel, looking 1.5 m ahead of it.

Overlays (``overlays=True``) are user geoms added to ``renderer.scene`` after
``update_scene``: for each vessel the reference (green) and predicted horizon (orange) from
the ``/<v>/reference`` JSON message of the latest control instant <= t (the same arrays that
the ``/<v>/plan`` SceneUpdate draws, so the protobuf scene is not decoded), the global
reference (grey), the track sailed so far (vessel colour), a d_safe circle (radius d_safe
from ``/kpis`` or the scenario's ``guidance.d_safe``, default 1.5 m; it turns red while
another vessel is inside it) and, for every ``contact_*`` event in ``/events``, a red marker
at the vessel(s) involved, shown for :data:`CONTACT_MARKER_S` seconds of *video* time (so it
is visible at any --speed). A text strip (``text=True``, Pillow, DejaVu Sans Mono from
matplotlib) shows the simulated time, each vessel's speed and the running KPIs (minimum
separation so far, computed from the logged states; contacts so far).

Still: one PNG per run, the frame at 60 % of the rendered time span (mid-manoeuvre, with the
track so far, the current plans and the formation visible; the final frame often shows a
fleet that has stopped at the end of its route). It is taken from the video pass itself and
written after the MP4 is complete.

GL backend
----------
``testbed/__init__.py`` sets ``MUJOCO_GL=egl`` (setdefault). MuJoCo's Python package picks its
GL backend once, when ``mujoco`` is imported (``mujoco.rendering.classic.gl_context`` reads
``MUJOCO_GL`` at import time; PyOpenGL likewise fixes ``PYOPENGL_PLATFORM`` at its first
import), so the backend cannot be switched inside a process. If creating the renderer fails
under EGL, :func:`render_run` therefore reruns itself once in a subprocess with
``MUJOCO_GL=osmesa PYOPENGL_PLATFORM=osmesa`` (when libOSMesa is installed). When neither
works it raises :class:`RenderError`, which names the Debian packages to install.

Quality settings and measured speed
-----------------------------------
Measured with :func:`bench_render` (S1 log, 3 vessels, marineterrein map, overview camera,
overlays and text strip on, 8 s per cell, side by side in one process) on a 2-vCPU Intel
Xeon VM (Firecracker), Mesa 22.3.6 llvmpipe (LLVM 15, 256-bit) through EGL, mujoco 4.0.0.
The VM was shared with other jobs (load average 3.7-4.9 on 2 CPUs), so frames/s are
pessimistic and noisy; CPU ms per frame (this process incl. llvmpipe threads, plus ffmpeg)
does not depend on the other load. "render" = scene + overlays + text, "+enc" = the full
render_run pipeline with libx264 ``-preset veryfast -crf 23``:

============  ==========================================  ========  =========  ===============
size          preset                                      render    render     CPU ms/frame
                                                          fps       +enc fps   render / +enc
============  ==========================================  ========  =========  ===============
640x480       ``fast``: offsamples 0, no shadow/reflect.  40.3      30.8       23.0 / 25.7
640x480       ``antialiased``: offsamples 4               12.4      18.7       38.4 / 41.0
640x480       ``high``: MSAA 4, shadows 2048, reflection  4.6       5.8        88.6 / 99.6
1280x720      ``fast``                                    16.7      13.2       38.4 / 43.7
1280x720      ``antialiased``                             6.8       8.1        61.5 / 71.5
1280x720      ``high``                                    3.1       3.4        135.8 / 150.4
============  ==========================================  ========  =========  ===============

Chosen default: ``fast`` (no multisampling, no shadows, no reflection of the water). 4x MSAA
costs 1.6-1.7x CPU per frame and the shadow map plus the planar reflection pass another 2.2x,
for a scene of flat boxes on a plane where neither adds information; only ``fast`` keeps a
1280x720 video of a run at --speed 4 (7.5 frames per simulated second) faster than the run's
sailing time on this machine (13 frames/s wall under load; 23 frames/s per CPU core). The
other presets stay available (``quality=``) for stills and short clips. The scene flags
skybox/haze/post-processing were measured too and change nothing measurable (< 10 %).
"""

from __future__ import annotations

import ctypes.util
import json
import math
import os
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

import numpy as np

from testbed.errors import TestbedError, one_line
from testbed.logs.log_reader import LogError
from testbed.plant import frames

__all__ = [
    "RenderError",
    "CameraPose",
    "QUALITY",
    "render_run",
    "bench_render",
    "camera_pose",
    "camera_names",
    "project_points",
    "load_view",
]

#: Quality presets: MSAA samples of the offscreen buffer (model.vis.quality.offsamples),
#: shadow map size (0 = off; also switches mjRND_SHADOW and the lights' castshadow) and the
#: planar reflection of the water (mjRND_REFLECTION).
QUALITY: dict[str, dict[str, Any]] = {
    "fast": {"offsamples": 0, "shadowsize": 0, "reflection": False},
    "antialiased": {"offsamples": 4, "shadowsize": 0, "reflection": False},
    "high": {"offsamples": 4, "shadowsize": 2048, "reflection": True},
}
#: Measured (render only, render + encode) frames/s per preset and size; see the module docstring.
QUALITY_FPS: dict[str, dict[str, tuple[float, float]]] = {
    "fast": {"640x480": (40.3, 30.8), "1280x720": (16.7, 13.2)},
    "antialiased": {"640x480": (12.4, 18.7), "1280x720": (6.8, 8.1)},
    "high": {"640x480": (4.6, 5.8), "1280x720": (3.1, 3.4)},
}
DEFAULT_QUALITY = "fast"

#: How long a contact marker stays on screen [s of video time].
CONTACT_MARKER_S = 2.0
#: Fraction of the rendered time span at which the PNG still is taken.
STILL_FRACTION = 0.6
DEFAULT_D_SAFE = 1.5

_X264_PARAMS = ["-preset", "veryfast", "-crf", "23", "-movflags", "+faststart", "-f", "mp4"]
_DEBIAN_HINT = (
    "install the GL libraries for headless rendering, e.g. on Debian/Ubuntu "
    "`apt-get install libegl1 libgl1-mesa-dri` (EGL with Mesa llvmpipe, MUJOCO_GL=egl) or "
    "`apt-get install libosmesa6` (OSMesa, MUJOCO_GL=osmesa)"
)
_CHILD_ENV = "TESTBED_RENDER_CHILD"

# colours (r, g, b, a)
_REF_RGBA = (0.2, 0.85, 0.3, 1.0)
_PRED_RGBA = (1.0, 0.6, 0.1, 1.0)
_GLOBAL_RGBA = (0.7, 0.7, 0.7, 0.8)
_SAFE_RGBA = (1.0, 0.95, 0.4, 0.9)
_VIOLATION_RGBA = (1.0, 0.15, 0.1, 1.0)
_CONTACT_RGBA = (1.0, 0.1, 0.1, 0.55)
_TRACK_PALETTE = [
    (0.3, 0.75, 1.0, 0.9),
    (1.0, 0.4, 0.8, 0.9),
    (0.6, 1.0, 0.5, 0.9),
    (1.0, 0.85, 0.3, 0.9),
    (0.7, 0.55, 1.0, 0.9),
    (0.4, 1.0, 0.95, 0.9),
]
_Z_LINE = 0.06  # overlay lines a little above the water (hull deck is at +0.115 m)


class RenderError(RuntimeError):
    """Rendering is impossible here (no working GL backend, missing log content...)."""


# ------------------------------------------------------------------ the log, prepared
@dataclass
class _Track:
    t: np.ndarray
    X: np.ndarray
    Y: np.ndarray
    theta: np.ndarray  # unwrapped
    speed: np.ndarray


@dataclass
class _Plans:
    t: np.ndarray
    ref: list[np.ndarray]  # (N, 2) world XY
    pred: list[np.ndarray]
    glob: list[np.ndarray]


@dataclass
class RunView:
    """What rendering needs from a run log, in the plant's world frame (NWU)."""

    xml: str
    vessels: list[str]
    tracks: dict[str, _Track]
    plans: dict[str, _Plans]
    contacts: list[tuple[float, np.ndarray, str]]  # (t, world XY, event name)
    d_safe: float
    t_begin: float
    t_end: float
    kpis: dict[str, Any]
    sep_t: np.ndarray  # running minimum separation at the common state times
    sep_min: np.ndarray

    def pose(self, v: str, t: float) -> tuple[float, float, float]:
        tr = self.tracks[v]
        return (float(np.interp(t, tr.t, tr.X)), float(np.interp(t, tr.t, tr.Y)),
                float(np.interp(t, tr.t, tr.theta)))

    def speed(self, v: str, t: float) -> float:
        tr = self.tracks[v]
        return float(np.interp(t, tr.t, tr.speed))

    def plan(self, v: str, t: float):
        p = self.plans.get(v)
        if p is None or len(p.t) == 0:
            return None
        i = int(np.searchsorted(p.t, t + 1e-9, side="right")) - 1
        if i < 0:
            return None
        return p.ref[i], p.pred[i], p.glob[i]

    def min_separation(self, t: float) -> float | None:
        if len(self.sep_t) == 0:
            return None
        i = int(np.searchsorted(self.sep_t, t + 1e-9, side="right")) - 1
        return None if i < 0 else float(self.sep_min[i])


def _world_xy(d: dict | None) -> np.ndarray:
    if not d or d.get("x") is None or d.get("y") is None:
        return np.zeros((0, 2))
    x = np.array([np.nan if a is None else a for a in d["x"]], dtype=float)
    y = np.array([np.nan if a is None else a for a in d["y"]], dtype=float)
    xy = np.c_[x, y]
    xy = xy[np.isfinite(xy).all(axis=1)]
    return frames.ned_to_world_xy(xy)


def _d_safe(run, kpis: dict) -> float:
    v = kpis.get("d_safe")
    if isinstance(v, (int, float)) and v > 0:
        return float(v)
    text = run.metadata.get("scenario_yaml")
    if text:
        try:
            import yaml

            g = (yaml.safe_load(text) or {}).get("guidance") or {}
            if isinstance(g.get("d_safe"), (int, float)) and g["d_safe"] > 0:
                return float(g["d_safe"])
        except Exception:  # noqa: BLE001 - a bad YAML only loses the d_safe value
            pass
    return DEFAULT_D_SAFE


def load_view(mcap_path: str | Path) -> RunView:
    """Read a run log and prepare tracks, plans, contacts and KPIs for rendering."""
    from testbed.logs.log_reader import read_run

    run = read_run(mcap_path)
    xml = run.attachments.get("model.xml")
    if xml is None:
        raise LogError(f"{mcap_path}: the log has no 'model.xml' attachment (the compiled MJCF): not a run log of testbed run")
    tracks: dict[str, _Track] = {}
    for v, s in run.states.items():
        ok = np.isfinite(np.c_[s["t"], s["x"], s["y"], s["psi"]]).all(axis=1)
        if ok.sum() == 0:
            continue
        t = s["t"][ok]
        order = np.argsort(t, kind="stable")
        t = t[order]
        XY = frames.ned_to_world_xy(np.c_[s["x"][ok][order], s["y"][ok][order]])
        theta = np.unwrap(-s["psi"][ok][order])
        u = np.nan_to_num(s["u"][ok][order])
        vv = np.nan_to_num(s["v"][ok][order])
        tracks[v] = _Track(t, XY[:, 0], XY[:, 1], theta, np.hypot(u, vv))
    if not tracks:
        raise LogError(f"{mcap_path}: the log has no vessel states (/<vessel>/state) to render")
    vessels = list(tracks)
    plans: dict[str, _Plans] = {}
    for v in vessels:
        msgs = run.json_messages.get(f"/{v}/reference", [])
        msgs = [m for m in msgs if isinstance(m.get("t"), (int, float))]
        msgs.sort(key=lambda m: m["t"])
        plans[v] = _Plans(
            np.array([m["t"] for m in msgs], dtype=float),
            [_world_xy(m.get("reference")) for m in msgs],
            [_world_xy(m.get("predicted")) for m in msgs],
            [_world_xy(m.get("global_reference")) for m in msgs],
        )
    kpis = run.json_messages.get("/kpis", [{}])[-1] if run.json_messages.get("/kpis") else {}
    t_begin = max(tr.t[0] for tr in tracks.values())
    t_end = min(tr.t[-1] for tr in tracks.values())

    def pose_at(v, t):
        tr = tracks[v]
        return np.array([np.interp(t, tr.t, tr.X), np.interp(t, tr.t, tr.Y)])

    contacts = []
    for ev in run.events:
        if not ev.name.startswith("contact_"):
            continue
        a, _, b = ev.message.partition(" touched ")
        involved = [n for n in (a.strip(), b.strip()) if n in tracks]
        if not involved:
            continue
        p = np.mean([pose_at(n, ev.t) for n in involved], axis=0)
        contacts.append((float(ev.t), p, ev.name))
    # running minimum separation over the first vessel's sample times
    sep_t = tracks[vessels[0]].t
    sep_t = sep_t[(sep_t >= t_begin) & (sep_t <= t_end)]
    if len(vessels) > 1 and len(sep_t):
        P = {v: np.c_[np.interp(sep_t, tracks[v].t, tracks[v].X), np.interp(sep_t, tracks[v].t, tracks[v].Y)]
             for v in vessels}
        d = np.full(len(sep_t), np.inf)
        for i, a in enumerate(vessels):
            for b in vessels[i + 1:]:
                d = np.minimum(d, np.linalg.norm(P[a] - P[b], axis=1))
        sep_min = np.minimum.accumulate(d)
    else:
        sep_t, sep_min = np.zeros(0), np.zeros(0)
    return RunView(xml.decode("utf-8"), vessels, tracks, plans, contacts, _d_safe(run, kpis),
                   float(t_begin), float(t_end), kpis, sep_t, sep_min)


# ------------------------------------------------------------------ cameras
@dataclass(frozen=True)
class CameraPose:
    """A MuJoCo free camera. ``fovy``: vertical field of view [deg] (perspective) or the
    visible height [m] (orthographic), i.e. ``model.vis.global_.fovy`` while rendering."""

    lookat: tuple[float, float, float]
    distance: float
    azimuth: float  # deg
    elevation: float  # deg
    fovy: float
    orthographic: bool = False

    def basis(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(position, forward, up, right) in world coordinates (as mjv_updateCamera)."""
        a, e = math.radians(self.azimuth), math.radians(self.elevation)
        fwd = np.array([math.cos(e) * math.cos(a), math.cos(e) * math.sin(a), math.sin(e)])
        up = np.array([-math.sin(e) * math.cos(a), -math.sin(e) * math.sin(a), math.cos(e)])
        pos = np.asarray(self.lookat, dtype=float) - self.distance * fwd
        return pos, fwd, up, np.cross(fwd, up)


def camera_names(view: RunView) -> list[str]:
    return ["overview", "top", *[f"chase:{v}" for v in view.vessels]]


def _check_camera(view: RunView, camera: str) -> None:
    if camera in ("overview", "top"):
        return
    if camera.startswith("chase:"):
        v = camera[len("chase:"):]
        if v in view.vessels:
            return
        raise TestbedError(f"--camera {camera!r}: unknown vessel {v!r}; vessels in this run: "
                         f"{', '.join(view.vessels)} (allowed cameras: {', '.join(camera_names(view))})")
    raise TestbedError(f"--camera: unknown camera {camera!r}; allowed: overview, top, chase:VESSEL "
                     f"({', '.join(camera_names(view))})")


def project_points(pose: CameraPose, points, size: tuple[int, int]) -> np.ndarray:
    """World points (..., 3) -> pixel (column, row) (..., 2) of a ``size`` = (width, height)
    image rendered with ``pose`` (row 0 at the top). Points behind the camera give NaN."""
    W, H = size
    p = np.asarray(points, dtype=float)
    pos, fwd, up, right = pose.basis()
    d = p - pos
    zc, xc, yc = d @ fwd, d @ right, d @ up
    if pose.orthographic:
        half_h = pose.fovy / 2
        nx, ny = xc / (half_h * W / H), yc / half_h
    else:
        th = math.tan(math.radians(pose.fovy) / 2)
        with np.errstate(divide="ignore", invalid="ignore"):
            nx, ny = xc / (zc * th * W / H), yc / (zc * th)
        nx = np.where(zc > 0, nx, np.nan)
        ny = np.where(zc > 0, ny, np.nan)
    return np.stack([(nx + 1) / 2 * W, (1 - ny) / 2 * H], axis=-1)


@dataclass
class _StaticInfo:
    points: np.ndarray  # (N, 3) world points that the overview must show
    fovy: float


def _static_points(model, data) -> np.ndarray:
    """Corners of the static geoms' bounding boxes (walls, obstacles; not the water plane)."""
    import mujoco

    pts = []
    signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
    for g in range(model.ngeom):
        if model.geom_bodyid[g] != 0 or model.geom_type[g] == mujoco.mjtGeom.mjGEOM_PLANE:
            continue
        c, h = model.geom_aabb[g, :3], model.geom_aabb[g, 3:]
        R = data.geom_xmat[g].reshape(3, 3)
        pts.append(data.geom_xpos[g] + (c + signs * h) @ R.T)
    return np.concatenate(pts) if pts else np.zeros((0, 3))


def _overview_pose(view: RunView, static_pts: np.ndarray, size, fovy: float) -> CameraPose:
    pts = [static_pts]
    for tr in view.tracks.values():
        pts.append(np.c_[tr.X, tr.Y, np.zeros_like(tr.X)])
    P = np.concatenate(pts)
    P = P[np.isfinite(P).all(axis=1)]
    lo, hi = P.min(axis=0), P.max(axis=0)
    # keep a few metres of water around the tracks
    lo[:2] -= 3.0
    hi[:2] += 3.0
    ext_n, ext_w = hi[0] - lo[0], hi[1] - lo[1]
    aspect = size[0] / size[1]
    # longer side of the map across the image: azimuth 0 looks north (east to the right),
    # azimuth 90 looks west (north to the right)
    az = 0.0 if ext_w * 1.0 >= ext_n / aspect * 0.8 else 90.0
    el = -60.0
    c = (lo + hi) / 2
    corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (0.0, max(hi[2], 0.0))])
    # the bounding box's centre is not the centre of its perspective image: iterate the
    # look-at point along the image plane, then fit the distance (bisection)
    lookat = np.array([c[0], c[1], 0.0])
    dist = float(np.linalg.norm(hi[:2] - lo[:2]))
    margin = 0.94
    for _ in range(4):
        lo_d, hi_d = 0.5, 50.0 * max(dist, 1.0)
        for _ in range(50):
            mid = (lo_d + hi_d) / 2
            uv = project_points(CameraPose(tuple(lookat), mid, az, el, fovy), corners, size)
            ndc = np.abs(uv / np.array(size) * 2 - 1)
            if np.all(np.isfinite(uv)) and ndc.max() <= margin:
                hi_d = mid
            else:
                lo_d = mid
        dist = hi_d
        pose = CameraPose(tuple(lookat), dist, az, el, fovy)
        uv = project_points(pose, corners, size)
        off = (uv.min(axis=0) + uv.max(axis=0)) / 2 - np.array(size) / 2  # pixels
        if np.abs(off).max() < 2:
            break
        # move the look-at point on the ground by the pixel offset
        pos, fwd, up, right = pose.basis()
        px_m = 2 * dist * math.tan(math.radians(fovy) / 2) / size[1]
        ground_up = np.array([up[0], up[1], 0.0])
        n = np.linalg.norm(ground_up)
        ground_up = ground_up / n if n > 1e-9 else np.array([fwd[0], fwd[1], 0.0])
        lookat = lookat + off[0] * px_m * right - off[1] * px_m * ground_up / max(abs(math.sin(math.radians(el))), 0.3)
        lookat[2] = 0.0
    return pose


def camera_pose(view: RunView, camera: str, t: float, size: tuple[int, int],
                _static: _StaticInfo | None = None) -> CameraPose:
    """The free camera of ``camera`` at simulated time ``t`` for a ``size`` = (w, h) image."""
    _check_camera(view, camera)
    if camera == "overview":
        if _static is None:
            _static = _static_info(view)
        return _overview_pose(view, _static.points, size, _static.fovy)
    if camera == "top":
        xy = np.array([view.pose(v, t)[:2] for v in view.vessels])
        lo, hi = xy.min(axis=0), xy.max(axis=0)
        margin = max(2 * view.d_safe, 3.0)
        ext_n = hi[0] - lo[0] + 2 * margin
        ext_w = hi[1] - lo[1] + 2 * margin
        aspect = size[0] / size[1]
        height = max(ext_n, ext_w / aspect, 8.0)
        c = (lo + hi) / 2
        return CameraPose((float(c[0]), float(c[1]), 0.0), 30.0, 0.0, -90.0, float(height), True)
    v = camera[len("chase:"):]
    X, Y, th = view.pose(v, t)
    ahead = 1.5
    return CameraPose((X + ahead * math.cos(th), Y + ahead * math.sin(th), 0.2), 7.0,
                      math.degrees(th), -20.0, 45.0)


def _static_info(view: RunView) -> _StaticInfo:
    import mujoco

    model = mujoco.MjModel.from_xml_string(view.xml)
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    return _StaticInfo(_static_points(model, data), float(model.vis.global_.fovy))


# ------------------------------------------------------------------ GL backend
def _backend() -> str:
    return os.environ.get("MUJOCO_GL", "").lower().strip() or "glfw"


def _osmesa_available() -> bool:
    return ctypes.util.find_library("OSMesa") is not None


class _NeedFallback(Exception):
    pass


# ------------------------------------------------------------------ text strip
class _TextStrip:
    def __init__(self, width: int, height: int):
        from PIL import Image, ImageDraw, ImageFont

        self._Image, self._ImageDraw = Image, ImageDraw
        self.px = max(9, int(round(height / 40)))
        self.font = None
        try:
            import matplotlib

            path = Path(matplotlib.get_data_path()) / "fonts" / "ttf" / "DejaVuSansMono.ttf"
            self.font = ImageFont.truetype(str(path), self.px)
        except Exception:  # noqa: BLE001 - fall back to Pillow's own font
            self.font = ImageFont.load_default(self.px)
        self.width = width
        self.line_h = int(self.px * 1.3)

    def _wrap(self, parts: list[str], draw) -> list[str]:
        lines, cur = [], ""
        for p in parts:
            cand = p if not cur else cur + "   " + p
            if cur and draw.textlength(cand, font=self.font) > self.width - 2 * self.px:
                lines.append(cur)
                cur = p
            else:
                cur = cand
        if cur:
            lines.append(cur)
        return lines

    def draw(self, frame: np.ndarray, parts: list[str]) -> None:
        """Burn ``parts`` (wrapped to the width) into the top of ``frame`` (H, W, 3) uint8."""
        probe = self._ImageDraw.Draw(self._Image.new("L", (1, 1)))
        lines = self._wrap(parts, probe)
        h = min(frame.shape[0], self.line_h * len(lines) + self.px // 2)
        img = self._Image.new("L", (self.width, h), 0)
        d = self._ImageDraw.Draw(img)
        for i, line in enumerate(lines):
            d.text((self.px // 2, self.px // 4 + i * self.line_h), line, fill=255, font=self.font)
        mask = np.asarray(img, dtype=np.uint16)[..., None]
        band = (frame[:h].astype(np.uint16) * 115) >> 8  # darken to 45 %
        frame[:h] = (band + (((255 - band) * mask) >> 8)).astype(np.uint8)


# ------------------------------------------------------------------ frame renderer
class _FrameRenderer:
    """Renders the frames of one run view with one camera, size and quality."""

    def __init__(self, view: RunView, camera: str, size: tuple[int, int], *, quality: str,
                 overlays: bool, text: bool, fps: float, speed: float):
        import mujoco

        self.mj = mujoco
        _check_camera(view, camera)
        if quality not in QUALITY:
            raise TestbedError(f"unknown quality {quality!r}; allowed: {', '.join(QUALITY)}")
        W, H = size
        self.view, self.camera, self.size = view, camera, (int(W), int(H))
        self.overlays, self.fps, self.speed = overlays, fps, speed
        try:
            model = mujoco.MjModel.from_xml_string(view.xml)
        except Exception as exc:
            raise LogError(f"the log's model.xml does not compile: {one_line(exc)}") from exc
        q = QUALITY[quality]
        g = model.vis.global_
        g.offwidth = max(int(g.offwidth), W)
        g.offheight = max(int(g.offheight), H)
        model.vis.quality.offsamples = int(q["offsamples"])
        model.vis.quality.shadowsize = int(q["shadowsize"])
        if q["shadowsize"] > 0:
            model.light_castshadow[:] = 1
        self.model = model
        self.data = mujoco.MjData(model)
        mujoco.mj_kinematics(model, self.data)
        self.static = _StaticInfo(_static_points(model, self.data), float(g.fovy))
        self.fovy0 = float(g.fovy)
        self.qadr = {}
        for v in view.vessels:
            adr = []
            for j in ("surge_x", "sway_y", "yaw"):
                jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, f"{v}/{j}")
                if jid < 0:
                    raise RenderError(f"model.xml has no joint '{v}/{j}' for vessel {v!r}")
                adr.append(int(model.jnt_qposadr[jid]))
            self.qadr[v] = adr
        try:
            self.renderer = mujoco.Renderer(model, H, W, max_geom=20000)
        except Exception as exc:  # noqa: BLE001 - GL problems come in many types
            raise _NeedFallback(f"{type(exc).__name__}: {exc}") from exc
        self.option = mujoco.MjvOption()
        self.cam = mujoco.MjvCamera()
        self.cam.type = mujoco.mjtCamera.mjCAMERA_FREE
        self.flags = {
            mujoco.mjtRndFlag.mjRND_SHADOW: q["shadowsize"] > 0,
            mujoco.mjtRndFlag.mjRND_REFLECTION: bool(q["reflection"]),
            mujoco.mjtRndFlag.mjRND_SKYBOX: True,
        }
        self.text = _TextStrip(W, H) if text else None
        self.line_w = max(1.5, H / 360 * 2.0)
        self.colors = {v: _TRACK_PALETTE[i % len(_TRACK_PALETTE)] for i, v in enumerate(view.vessels)}
        self._overview = None
        self._circle = np.c_[np.cos(np.linspace(0, 2 * np.pi, 49)), np.sin(np.linspace(0, 2 * np.pi, 49))]

    def pose(self, t: float) -> CameraPose:
        if self.camera == "overview":
            if self._overview is None:
                self._overview = camera_pose(self.view, "overview", t, self.size, self.static)
            return self._overview
        return camera_pose(self.view, self.camera, t, self.size, self.static)

    def gl_info(self) -> dict[str, str]:
        try:
            from OpenGL import GL

            self.renderer._gl_context.make_current()
            return {"gl_renderer": GL.glGetString(GL.GL_RENDERER).decode(),
                    "gl_version": GL.glGetString(GL.GL_VERSION).decode()}
        except Exception:  # noqa: BLE001 - information only
            return {}

    # -------------------------------------------------------------- scene geoms
    def _geom(self):
        sc = self.renderer.scene
        if sc.ngeom >= sc.maxgeom:
            return None
        g = sc.geoms[sc.ngeom]
        sc.ngeom += 1
        return g

    def _polyline(self, xy: np.ndarray, rgba, width: float, z: float = _Z_LINE) -> None:
        mj = self.mj
        if len(xy) < 2:
            return
        rgba = np.asarray(rgba, dtype=np.float32)
        a3 = np.zeros(3)
        b3 = np.zeros(3)
        for a, b in zip(xy[:-1], xy[1:]):
            g = self._geom()
            if g is None:
                return
            mj.mjv_initGeom(g, mj.mjtGeom.mjGEOM_LINE, np.zeros(3), np.zeros(3), np.eye(3).ravel(), rgba)
            a3[:2], a3[2] = a, z
            b3[:2], b3[2] = b, z
            mj.mjv_connector(g, mj.mjtGeom.mjGEOM_LINE, width, a3, b3)
            g.category = mj.mjtCatBit.mjCAT_DECOR

    def _marker(self, xy, radius: float, rgba) -> None:
        mj = self.mj
        g = self._geom()
        if g is None:
            return
        mj.mjv_initGeom(g, mj.mjtGeom.mjGEOM_CYLINDER, np.array([radius, 0.08, 0.0]),
                        np.array([xy[0], xy[1], 0.08]), np.eye(3).ravel(), np.asarray(rgba, np.float32))
        g.category = mj.mjtCatBit.mjCAT_DECOR

    def _add_overlays(self, t: float, poses: dict) -> None:
        view = self.view
        w = self.line_w
        for v in view.vessels:
            tr = view.tracks[v]
            k = int(np.searchsorted(tr.t, t, side="right"))
            if k > 1:  # track so far, at most ~150 segments
                step = max(1, -(-k // 150))
                past = np.c_[tr.X[:k:step], tr.Y[:k:step]]
                past = np.vstack([past, poses[v][:2]])
                self._polyline(past, self.colors[v], w * 0.7, z=_Z_LINE - 0.01)
            plan = view.plan(v, t)
            if plan is not None:
                ref, pred, glob = plan
                self._polyline(glob, _GLOBAL_RGBA, w * 0.8)
                self._polyline(ref, _REF_RGBA, w)
                self._polyline(pred, _PRED_RGBA, w)
        for v in view.vessels:
            X, Y, _ = poses[v]
            violated = any(
                math.hypot(X - poses[o][0], Y - poses[o][1]) < view.d_safe for o in view.vessels if o != v)
            self._polyline(np.array([X, Y]) + view.d_safe * self._circle,
                           _VIOLATION_RGBA if violated else _SAFE_RGBA, w * 0.8)
        window = CONTACT_MARKER_S * self.speed  # video seconds -> simulated seconds
        for tc, xy, _ in view.contacts:
            if tc <= t <= tc + window:
                self._marker(xy, 0.9, _CONTACT_RGBA)

    # -------------------------------------------------------------- one frame
    def frame(self, t: float) -> np.ndarray:
        mj = self.mj
        poses = {v: self.view.pose(v, t) for v in self.view.vessels}
        for v, (X, Y, th) in poses.items():
            a = self.qadr[v]
            self.data.qpos[a[0]], self.data.qpos[a[1]], self.data.qpos[a[2]] = X, Y, th
        self.data.time = t
        mj.mj_kinematics(self.model, self.data)
        pose = self.pose(t)
        self.cam.lookat[:] = pose.lookat
        self.cam.distance = pose.distance
        self.cam.azimuth = pose.azimuth
        self.cam.elevation = pose.elevation
        self.cam.orthographic = int(pose.orthographic)
        self.model.vis.global_.fovy = pose.fovy
        self.renderer.update_scene(self.data, self.cam, self.option)
        for f, on in self.flags.items():
            self.renderer.scene.flags[f] = on
        if self.overlays:
            self._add_overlays(t, poses)
        img = self.renderer.render()
        if self.text is not None:
            parts = [f"t = {t:7.1f} s"]
            ms = self.view.min_separation(t)
            if ms is not None:
                parts.append(f"min sep {ms:5.2f} m (d_safe {self.view.d_safe:g})")
            n_contacts = sum(1 for tc, _, _ in self.view.contacts if tc <= t)
            parts.append(f"contacts {n_contacts}")
            parts += [f"{v} {self.view.speed(v, t):4.2f} m/s" for v in self.view.vessels]
            self.text.draw(img, parts)
        return img

    def close(self) -> None:
        self.renderer.close()


# ------------------------------------------------------------------ output helpers
def _rss_mb() -> float:
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    except OSError:
        pass
    import resource

    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def _tmp_name(path: Path) -> Path:
    return path.with_name(f".{path.stem}.part-{os.getpid()}{path.suffix}")


def _write_png(path: Path, img: np.ndarray) -> None:
    from PIL import Image

    tmp = _tmp_name(path)
    try:
        Image.fromarray(img).save(tmp, format="PNG")
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


MAX_FRAMES = 1_000_000
"""More frames than this is a flag mistake (e.g. --speed 1e-6), not a video."""


def _frame_times(t0: float, t1: float, fps: float, speed: float) -> int:
    return int(math.floor((t1 - t0) * fps / speed + 1e-9)) + 1


# ------------------------------------------------------------------ public API
def render_run(mcap_path, out_path, *, camera: str = "overview", size=(1280, 720), fps: float = 30,
               speed: float = 4.0, still_path=None, overlays: bool = True, text: bool = True,
               quality: str = DEFAULT_QUALITY, t_start: float | None = None, t_end: float | None = None,
               progress: Callable[[int, int], None] | None = None) -> dict:
    """Render the run in ``mcap_path`` to an H.264 MP4 at ``out_path`` (see module docstring).

    Frame k shows simulated time ``t_start + k * speed / fps`` (t_start defaults to the start of
    the logged states, t_end to their end). ``still_path`` (default ``out_path`` with .png; pass
    False for none) gets the frame at :data:`STILL_FRACTION` of the span. ``overlays``/``text``
    switch the in-scene overlays and the text strip. Returns a summary dict (frames, times,
    frames/s, RSS before/after, GL backend, camera pose of frame 0...).

    :raises TestbedError: unknown camera/vessel/quality, bad size/fps/speed/time range (a ValueError);
        LogError (a TestbedError): a file that is not a run log of testbed run.
    :raises RenderError: no working GL backend (names the Debian packages).
    """
    mcap_path, out_path = Path(mcap_path), Path(out_path)
    W, H = (int(size[0]), int(size[1]))
    if W <= 0 or H <= 0 or W % 2 or H % 2:
        raise TestbedError(f"--size {W}x{H}: width and height must be positive and even (yuv420p)")
    if not fps > 0 or not speed > 0:
        raise TestbedError(f"--fps {fps} and --speed {speed}: must be > 0")
    if still_path is None:
        still_path = out_path.with_suffix(".png")
    kwargs = dict(camera=camera, size=(W, H), fps=fps, speed=speed,
                  still_path=None if still_path is False else str(still_path), overlays=overlays,
                  text=text, quality=quality, t_start=t_start, t_end=t_end)
    try:
        return _render(mcap_path, out_path, progress=progress, **{**kwargs, "still_path": still_path})
    except _NeedFallback as exc:
        egl_error = str(exc)
    # EGL (or whatever MUJOCO_GL chose) cannot create a context: retry with OSMesa in a
    # subprocess, since the backend is fixed at `import mujoco` (see module docstring).
    if os.environ.get(_CHILD_ENV) or _backend() == "osmesa" or not _osmesa_available():
        raise RenderError(
            f"cannot create an offscreen OpenGL context (MUJOCO_GL={_backend()}: {egl_error}); "
            f"OSMesa fallback {'not installed' if not _osmesa_available() else 'failed'}. "
            f"To render videos, {_DEBIAN_HINT}."
        )
    return _render_in_subprocess(mcap_path, out_path, kwargs, egl_error)


def _render_in_subprocess(mcap_path: Path, out_path: Path, kwargs: dict, first_error: str) -> dict:
    env = dict(os.environ, MUJOCO_GL="osmesa", PYOPENGL_PLATFORM="osmesa", **{_CHILD_ENV: "1"})
    root = str(Path(__file__).resolve().parents[2])
    env["PYTHONPATH"] = root + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    args = json.dumps({"mcap": str(mcap_path), "out": str(out_path), **kwargs})
    proc = subprocess.run([sys.executable, "-m", "testbed.viz.render", "--child", args], env=env,
                          capture_output=True, text=True)
    if proc.returncode != 0:
        tail = (proc.stderr or proc.stdout).strip().splitlines()[-1:] or ["(no output)"]
        raise RenderError(
            f"cannot render: MUJOCO_GL=egl failed ({first_error}) and the OSMesa retry failed "
            f"({tail[0]}). To render videos, {_DEBIAN_HINT}.")
    result = json.loads(proc.stdout.strip().splitlines()[-1])
    result["gl_fallback_reason"] = first_error
    return result


def _render(mcap_path: Path, out_path: Path, *, camera, size, fps, speed, still_path, overlays, text,
            quality, t_start, t_end, progress) -> dict:
    import imageio_ffmpeg

    rss0 = _rss_mb()
    wall0 = time.perf_counter()
    view = load_view(mcap_path)
    _check_camera(view, camera)
    t0 = view.t_begin if t_start is None else max(float(t_start), view.t_begin)
    t1 = view.t_end if t_end is None else min(float(t_end), view.t_end)
    if not t1 >= t0:
        raise TestbedError(f"empty time range [{t0}, {t1}] (logged states cover "
                         f"[{view.t_begin}, {view.t_end}] s)")
    n = _frame_times(t0, t1, fps, speed)
    if n > MAX_FRAMES:
        raise TestbedError(f"--fps {fps} and --speed {speed}: {n} frames for {t1 - t0:.1f} s of run; at most "
                           f"{MAX_FRAMES} (raise --speed)")
    k_still = int(round(STILL_FRACTION * (n - 1)))
    fr = _FrameRenderer(view, camera, size, quality=quality, overlays=overlays, text=text, fps=fps, speed=speed)
    pose0 = fr.pose(t0)
    gl = fr.gl_info()
    out_path.parent.mkdir(parents=True, exist_ok=True)
    tmp = _tmp_name(out_path)
    render_s = 0.0
    rss_first = None
    still = None
    try:
        writer = imageio_ffmpeg.write_frames(
            str(tmp), size, fps=fps, codec="libx264", pix_fmt_in="rgb24", pix_fmt_out="yuv420p",
            quality=None, macro_block_size=2, output_params=list(_X264_PARAMS))
        writer.send(None)  # start ffmpeg
        try:
            for k in range(n):
                t = t0 + k * speed / fps
                c = time.perf_counter()
                img = fr.frame(t)
                render_s += time.perf_counter() - c
                writer.send(np.ascontiguousarray(img))
                if k == k_still and still_path:
                    still = img.copy()  # written after the video, so an error leaves neither
                if k == 0:
                    rss_first = _rss_mb()
                if progress is not None:
                    progress(k + 1, n)
        finally:
            writer.close()
        os.replace(tmp, out_path)
        if still_path:
            _write_png(Path(still_path), still)
    finally:
        tmp.unlink(missing_ok=True)
        fr.close()
    wall = time.perf_counter() - wall0
    return {
        "out_path": str(out_path),
        "still_path": str(still_path) if still_path else None,
        "still_time": t0 + k_still * speed / fps,
        "camera": camera,
        "size": list(size),
        "fps": fps,
        "speed": speed,
        "quality": quality,
        "frames": n,
        "t_start": t0,
        "t_end": t0 + (n - 1) * speed / fps,
        "video_s": n / fps,
        "wall_s": wall,
        "render_s": render_s,
        "frames_per_s": n / wall if wall > 0 else float("inf"),
        "rss_mb_start": rss0,
        "rss_mb_first_frame": rss_first,
        "rss_mb_end": _rss_mb(),
        "mujoco_gl": _backend(),
        **gl,
        "camera_pose_t0": pose0.__dict__,
    }


def _machine_info() -> dict:
    from testbed.machine import machine_info

    try:
        load = os.getloadavg()
    except OSError:
        load = None
    return {**machine_info(), "loadavg_at_start": load, "mujoco_gl": _backend()}


def bench_render(mcap_path=None, seconds: float = 10, *, sizes=((640, 480), (1280, 720)),
                 qualities=(DEFAULT_QUALITY,), camera: str = "overview") -> dict:
    """Frames/s at each size and quality: render only (scene + overlays + text) and render +
    H.264 encode (the full :func:`render_run` pipeline), each measured for ~``seconds`` of wall
    time, side by side in one process. Without ``mcap_path`` a 30 s S1 run is generated in a
    temporary directory."""
    import tempfile

    import imageio_ffmpeg

    with tempfile.TemporaryDirectory(prefix="bench_render_") as td:
        if mcap_path is None:
            from testbed.scenario import schema as scenario
            from testbed.sim import runner

            sc, text = scenario.load("S1", ["timing.duration=30"])
            runner.run_scenario(sc, text, Path(td) / "run", write_outputs=True)
            mcap_path = Path(td) / "run" / "run.mcap"
        view = load_view(mcap_path)
        span = view.t_end - view.t_begin
        results = []
        info = _machine_info()
        for q in qualities:
            for W, H in sizes:
                fr = _FrameRenderer(view, camera, (W, H), quality=q, overlays=True, text=True, fps=30, speed=4)
                info.update(fr.gl_info())
                fr.frame(view.t_begin)  # warm-up
                row = {"size": f"{W}x{H}", "quality": q, "camera": camera}
                for mode in ("render", "render+encode"):
                    writer = None
                    if mode == "render+encode":
                        writer = imageio_ffmpeg.write_frames(
                            str(Path(td) / f"bench_{W}x{H}_{q}.mp4"), (W, H), fps=30, codec="libx264",
                            pix_fmt_in="rgb24", pix_fmt_out="yuv420p", quality=None, macro_block_size=2,
                            output_params=list(_X264_PARAMS))
                        writer.send(None)
                    k = 0
                    cpu0 = os.times()
                    c0 = time.perf_counter()
                    while time.perf_counter() - c0 < seconds:
                        img = fr.frame(view.t_begin + (k * 4.0 / 30) % max(span, 1e-9))
                        if writer is not None:
                            writer.send(img)
                        k += 1
                    if writer is not None:
                        writer.close()  # include flushing the encoder in the time
                    dt = time.perf_counter() - c0
                    cpu1 = os.times()
                    cpu = sum(getattr(cpu1, a) - getattr(cpu0, a)
                              for a in ("user", "system", "children_user", "children_system"))
                    row[f"{mode}_fps"] = k / dt
                    row[f"{mode}_frames"] = k
                    # CPU time of this process (incl. llvmpipe threads) and of ffmpeg per frame:
                    # independent of other load on the machine
                    row[f"{mode}_cpu_ms_per_frame"] = 1e3 * cpu / max(k, 1)
                fr.close()
                results.append(row)
        return {"machine": info, "seconds": seconds, "results": results, "rss_mb": _rss_mb()}


def _child_main(argv: list[str]) -> int:
    if len(argv) == 2 and argv[0] == "--child":
        a = json.loads(argv[1])
        res = render_run(a.pop("mcap"), a.pop("out"), **{**a, "still_path": a["still_path"] or False,
                                                         "size": tuple(a["size"])})
        print(json.dumps(res))
        return 0
    if argv and argv[0] == "--bench":
        print(json.dumps(bench_render(argv[1] if len(argv) > 1 else None), indent=2))
        return 0
    print("usage: python -m testbed.viz.render --bench [run.mcap]", file=sys.stderr)
    return 2


if __name__ == "__main__":
    sys.exit(_child_main(sys.argv[1:]))
