"""Offline video rendering of a logged run (testbed.viz.render)."""

from __future__ import annotations

import math
import os
import subprocess
import sys
from pathlib import Path

import imageio_ffmpeg  # noqa: F401  (a hard dependency: a broken install fails here, it never skips)
import numpy as np
import pytest

from testbed.plant import frames
from testbed.scenario import schema as scenario
from testbed.sim import runner
from testbed.viz import render

W, H = 320, 240
FPS, SPEED = 10, 1.0
T_END = 3.0


@pytest.fixture(scope="module")
def run_mcap(tmp_path_factory) -> Path:
    sc, text = scenario.load("S1", ["timing.duration=8"])
    out = tmp_path_factory.mktemp("render") / "run"
    runner.run_scenario(sc, text, out)
    return out / "run.mcap"


@pytest.fixture(scope="module")
def top_clip(run_mcap, tmp_path_factory):
    out = tmp_path_factory.mktemp("clip") / "top.mp4"
    try:
        res = render.render_run(run_mcap, out, camera="top", size=(W, H), fps=FPS, speed=SPEED,
                                t_end=T_END, overlays=False, text=False)
    except render.RenderError as exc:  # these machines render headless (EGL/llvmpipe): a failure
        assert "libegl1" in str(exc) and "libosmesa6" in str(exc)
        pytest.fail(f"no offscreen GL on this machine: {exc}")
    return out, res


def _read_frames(path: Path):
    import imageio_ffmpeg

    gen = imageio_ffmpeg.read_frames(str(path))
    meta = gen.__next__()
    w, h = meta["size"]
    frames_ = [np.frombuffer(b, dtype=np.uint8).reshape(h, w, 3) for b in gen]
    return meta, frames_


def _project(lookat, distance, azimuth, elevation, fovy, orthographic, p, size):
    """Own pinhole/orthographic projection of a MuJoCo free camera (mjv_updateCamera)."""
    w, h = size
    a, e = math.radians(azimuth), math.radians(elevation)
    fwd = np.array([math.cos(e) * math.cos(a), math.cos(e) * math.sin(a), math.sin(e)])
    up = np.array([-math.sin(e) * math.cos(a), -math.sin(e) * math.sin(a), math.cos(e)])
    right = np.cross(fwd, up)
    cam = np.asarray(lookat) - distance * fwd
    d = np.asarray(p, float) - cam
    if orthographic:
        half = fovy / 2
        nx, ny = d @ right / (half * w / h), d @ up / half
    else:
        th = math.tan(math.radians(fovy) / 2)
        z = d @ fwd
        nx, ny = d @ right / (z * th * w / h), d @ up / (z * th)
    return (nx + 1) / 2 * w, (1 - ny) / 2 * h


def test_clip_decodes_with_expected_frames(top_clip):
    out, res = top_clip
    expected = int(math.floor(T_END * FPS / SPEED + 1e-9)) + 1
    assert out.exists() and res["frames"] == expected
    assert not list(out.parent.glob(".*part*")), "temporary files left behind"
    meta, fr = _read_frames(out)
    assert tuple(meta["size"]) == (W, H)
    assert len(fr) == expected
    for f in (fr[0], fr[len(fr) // 2], fr[-1]):
        assert f.std() > 5.0, "blank frame"
    still = Path(res["still_path"])
    assert still.exists() and still.suffix == ".png"


def test_vessels_appear_at_their_projected_positions(top_clip, run_mcap):
    from testbed.logs.log_reader import read_run

    out, res = top_clip
    _, fr = _read_frames(out)
    run = read_run(run_mcap)
    view = render.load_view(run_mcap)
    for k in (0, len(fr) // 2, len(fr) - 1):
        t = res["t_start"] + k * SPEED / FPS
        pose = render.camera_pose(view, "top", t, (W, H))
        img = fr[k].astype(int)
        for v, s in run.states.items():
            x, y = np.interp(t, s["t"], s["x"]), np.interp(t, s["t"], s["y"])
            X, Y = frames.ned_to_world_xy([x, y])
            # the hull's deck (top at z = +0.115 m); centre of the box at ~z = 0.04 m
            col, row = _project(pose.lookat, pose.distance, pose.azimuth, pose.elevation, pose.fovy,
                                pose.orthographic, [X, Y, 0.115], (W, H))
            assert 0 <= col < W and 0 <= row < H, f"{v} projects outside the frame"
            r0, c0 = int(round(row)), int(round(col))
            win = img[max(0, r0 - 2):r0 + 3, max(0, c0 - 2):c0 + 3]
            # hull near-white (0.95, 0.95, 0.92); water dark blue (R < 0.5)
            white = (win.min(axis=2) > 170).mean()
            assert white > 0.5, f"frame {k}, {v}: no hull at pixel ({c0}, {r0}): {win.mean(axis=(0, 1))}"
            # and the water a hull length and a half away is not white
            far = img[max(0, r0 - 2):r0 + 3, min(W - 1, c0 + 30):min(W, c0 + 33)]
            if far.size:
                assert (far.min(axis=2) > 170).mean() < 0.5


def test_overview_and_overlays(run_mcap, tmp_path, top_clip):
    out = tmp_path / "ov.mp4"
    res = render.render_run(run_mcap, out, camera="overview", size=(W, H), fps=FPS, speed=4.0, t_end=4.0)
    assert res["frames"] == int(math.floor(4.0 * FPS / 4.0 + 1e-9)) + 1
    _, fr = _read_frames(out)
    assert len(fr) == res["frames"] and fr[-1].std() > 5.0
    # the text strip (white text on a darkened band) is at the top
    assert (fr[-1][:12].min(axis=2) > 200).any()
    # overview: all vessels inside the frame
    view = render.load_view(run_mcap)
    pose = render.camera_pose(view, "overview", 0.0, (W, H))
    for v in view.vessels:
        X, Y, _ = view.pose(v, 0.0)
        col, row = render.project_points(pose, [X, Y, 0.0], (W, H))
        assert 0 <= col < W and 0 <= row < H


def test_chase_camera_renders(run_mcap, tmp_path, top_clip):
    res = render.render_run(run_mcap, tmp_path / "chase.mp4", camera="chase:leader", size=(W, H), fps=FPS,
                            speed=4.0, t_end=2.0, still_path=False)
    assert res["still_path"] is None and not (tmp_path / "chase.png").exists()
    _, fr = _read_frames(tmp_path / "chase.mp4")
    assert len(fr) == res["frames"] and fr[0].std() > 5.0


def test_unknown_camera_and_vessel(run_mcap, tmp_path):
    with pytest.raises(ValueError, match=r"overview, top, chase:VESSEL"):
        render.render_run(run_mcap, tmp_path / "x.mp4", camera="sideways", size=(W, H))
    with pytest.raises(ValueError, match=r"leader, follower1, follower2"):
        render.render_run(run_mcap, tmp_path / "x.mp4", camera="chase:nobody", size=(W, H))
    assert not (tmp_path / "x.mp4").exists()


def test_no_gl_gives_clear_error(run_mcap, tmp_path):
    """Break EGL (no vendor library): either the OSMesa fallback renders, or RenderError
    names the Debian packages."""
    env = dict(os.environ, MUJOCO_GL="egl", PYOPENGL_PLATFORM="egl",
               __EGL_VENDOR_LIBRARY_FILENAMES="/nonexistent.json",
               PYTHONPATH=str(Path(render.__file__).resolve().parents[2]))
    code = (
        "import sys\n"
        "from testbed.viz import render\n"
        "try:\n"
        f"    render.render_run({str(run_mcap)!r}, {str(tmp_path / 'y.mp4')!r}, size=(64, 48), t_end=1.0)\n"
        "    print('RENDERED')\n"
        "except render.RenderError as e:\n"
        "    print('RENDERERROR', e)\n"
    )
    p = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    if "RENDERED" in p.stdout:
        assert (tmp_path / "y.mp4").exists()
    else:
        assert "RENDERERROR" in p.stdout and "libegl1" in p.stdout and "libosmesa6" in p.stdout
        assert not (tmp_path / "y.mp4").exists()


def test_error_mid_render_leaves_no_output(run_mcap, tmp_path, top_clip):
    def boom(k, n):
        if k == 3:
            raise RuntimeError("stop")

    with pytest.raises(RuntimeError, match="stop"):
        render.render_run(run_mcap, tmp_path / "z.mp4", camera="top", size=(W, H), fps=FPS, t_end=2.0,
                          progress=boom)
    assert list(tmp_path.iterdir()) == []
