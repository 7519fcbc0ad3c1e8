"""The viewer (``froxwarp view`` / ``froxwarp.view``) on a tiny classroom (2×2 cameras at 48×32 px, CPU).

A real viser server on a free localhost port, driven the way a browser drives it: a Python viser client
(:class:`froxwarp.viewer.client.HeadlessClient`, viser's own websocket protocol) reports its camera and edits
controls; the server's API moves that client's camera; the rendered frames are read back (from the viewer and as
the JPEG the browser receives). Camera conventions are checked against froxwarp's own renders: at a capture camera's pose the
refined view is that camera's input image, and a rotated browser camera renders as ``fw.render`` does for the
same eye, target and up. Where Chromium and Playwright are installed, the page is loaded in headless Chromium
and its screenshot must show the render.
"""

from __future__ import annotations

import gc
import io
import json
import os
import shutil
import signal
import subprocess
import sys
import time
import urllib.request
import weakref
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("viser", reason="the viewer needs viser (pip install 'froxwarp[viewer]')")

import froxwarp as fw  # noqa: E402
from froxwarp import cli  # noqa: E402
from froxwarp.cameras import Camera  # noqa: E402
from froxwarp.scenes import render_classroom, render_classroom_video  # noqa: E402
from froxwarp.viewer import PipelineSettings, ViewerOptions, open_source, view  # noqa: E402
from froxwarp.viewer.pacing import RenderPacer, scaled_size  # noqa: E402
from froxwarp.viewer.client import HeadlessClient  # noqa: E402
from froxwarp.viewer.scene import (CLASS_COLORS, camera_from_viser, froxel_points, rotation_from_wxyz,  # noqa: E402
                                   viser_pose, wxyz_from_rotation)

W, H = 48, 32
FAST = ViewerOptions(settle_seconds=0.1)


@pytest.fixture(scope="module")
def lf():
    return render_classroom(rows=2, cols=2, width=W, height=H, progress=False).lightfield


@pytest.fixture(scope="module")
def field(lf):
    return fw.froxelize(lf, device="cpu")


def _table(browser, *, containing: str = "", unlike: str | None = None, timeout: float = 30.0) -> str:
    """The class table of the panel as the browser has it, once it contains ``containing`` (and differs from
    ``unlike``): GUI updates travel separately from the frames."""
    deadline = time.monotonic() + timeout
    while True:
        tables = [m for m in browser.markdowns() if m.startswith("| class")]
        if tables and containing in tables[0] and tables[0] != unlike:
            return tables[0]
        if time.monotonic() > deadline:
            raise TimeoutError(f"panel table {tables!r} never showed {containing!r}")
        time.sleep(0.05)


def _refined(viewer, after: int, *, settings=None, timeout: float = 60.0):
    """The first refined frame after sequence ``after`` (with the content at ``settings``, if given)."""
    while True:
        f = viewer.frame(after=after, refined=True, timeout=timeout)
        if settings is None or viewer.content.settings == settings:
            return f
        after = f.sequence


# -- conventions, without a server -------------------------------------------------------------------------
def test_quaternions_match_viser_and_cameras_round_trip():
    from viser import transforms as vtf

    rng = np.random.default_rng(3)
    for q in rng.normal(size=(20, 4)):
        q /= np.linalg.norm(q)
        np.testing.assert_allclose(rotation_from_wxyz(q), vtf.SO3(q).as_matrix(), atol=1e-12)
        back = wxyz_from_rotation(rotation_from_wxyz(q))
        np.testing.assert_allclose(back, q if q[0] >= 0 else -q, atol=1e-12)
    cam = Camera.look_at((0.03, -0.02, -0.1), (0.5, 0.2, 3.0), width=64, height=40, fx=50.0)
    wxyz, position, fov, aspect = viser_pose(cam)
    again = camera_from_viser(wxyz, position, fov, 64, 40)
    np.testing.assert_allclose(again.rotation, cam.rotation, atol=1e-12)
    np.testing.assert_allclose([again.fx, again.fy, again.cx, again.cy], [cam.fx, cam.fy, cam.cx, cam.cy])
    assert aspect == 64 / 40
    # viser's camera frame is OpenCV's: its +z is the look direction, +y points down the image
    assert rotation_from_wxyz((1, 0, 0, 0))[:, 2] @ np.array([0, 0, 1.0]) == 1.0


def test_points_sit_in_their_froxels_and_keep_their_subsample(field):
    classes = fw.classify(field).numpy()
    full = froxel_points(field, budget=10**9, color_by="class", classes=classes)
    finite = field.numpy("centroid_ref")[:, 2] > 0
    assert len(full) == full.candidates == int(finite.sum())
    i, j, k, _ = field.ijkt()
    ci, cj, ck = field.grid.cell_of(full.positions.astype(np.float64))
    inside = (ci == i[full.froxels]) & (cj == j[full.froxels]) & (np.abs(ck - k[full.froxels]) <= 1)
    assert inside.mean() > 0.99  # a centroid lies in its froxel (float32 positions: depth-slice rounding)
    np.testing.assert_array_equal(full.colors, CLASS_COLORS[classes[full.froxels]])
    some = froxel_points(field, budget=500, color_by="mean colour", classes=classes)
    other = froxel_points(field, budget=500, color_by="spread", classes=classes)
    assert len(some) == 500 and np.array_equal(some.froxels, other.froxels)  # recolouring keeps the points
    assert some.point_size > full.point_size
    lamb = froxel_points(field, budget=10**9, classes=classes, visible_classes={int(fw.FroxelClass.LAMBERTIAN)})
    assert len(lamb) == int(((classes == 1) & finite).sum())


def test_pacer_picks_the_size_the_budget_affords():
    pacer = RenderPacer(min_pixels=1000)
    fixed, per_pixel = 0.01, 1e-7
    pacer.calibrate("k", lambda w, h: fixed + per_pixel * w * h, 1600, 1000)
    model = pacer.models["k"]
    assert model.fixed == pytest.approx(fixed) and model.per_pixel == pytest.approx(per_pixel)
    w, h = pacer.size_for("k", 0.05, 1600, 1000)  # (0.05 - 0.01) / 1e-7 = 400k pixels
    assert 0.9 * 4e5 <= w * h <= 4e5 and abs(w / h - 1.6) < 0.05
    assert pacer.size_for("k", 1.0, 1600, 1000) == (1600, 1000)  # never more than the canvas
    assert pacer.size_for("k", 0.005, 1600, 1000)[0] * pacer.size_for("k", 0.005, 1600, 1000)[1] <= 1100
    for _ in range(20):  # the device got twice as slow
        pacer.record("k", 400_000, 2 * (fixed + per_pixel * 400_000))
    w2, h2 = pacer.size_for("k", 0.05, 1600, 1000)
    assert w2 * h2 < 0.5 * w * h
    assert scaled_size(1000, 500, 2e9) == (1000, 500)


def test_content_holds_the_base_and_one_derived_field(field):
    content = open_source(field, device="cpu")
    content.update(PipelineSettings(field="adaptive"))
    first = weakref.ref(content.shown)
    assert content.shown.reduction == "adaptive" and len(content.resident_fields()) == 2
    content.update(PipelineSettings(field="mean-all"))
    gc.collect()
    assert first() is None, "the replaced reduced field is still referenced"
    assert content.shown.reduction == "mean-all" and len(content.resident_fields()) == 2
    lamb = content.classification.counts["lambertian"]
    content.update(PipelineSettings(field="mean-all", std_threshold=15.0))
    assert content.classification.counts["lambertian"] > lamb
    content.update(PipelineSettings(field="full"))
    assert content.resident_fields() == [field]
    # a reduced field (e.g. a saved .froxel) is shown as it is, with the classes it was saved with
    reduced = fw.reduce(field, "adaptive", classification=fw.classify(field))
    saved = open_source(reduced, device="cpu")
    assert not saved.editable
    saved.update(PipelineSettings(field="mean-all", std_threshold=9.0))
    assert saved.shown is reduced and saved.classification is None and saved.resident_fields() == [reduced]
    np.testing.assert_array_equal(saved.classes, reduced.classes.numpy())
    assert saved.summary()["saved_reduced"] and saved.summary()["captured_rays"] == field.num_rays


# -- the server, driven by a Python viser client -------------------------------------------------------------
def test_viewer_renders_the_browser_camera_and_follows_the_controls(lf, field):
    viewer = view(field, port=0, device="cpu", options=FAST)
    browser = HeadlessClient(viewer.port, width=W, height=H)
    try:
        first = viewer.frame(timeout=60)
        assert first.image.shape == (H, W, 3) and first.image.std() > 10  # not blank
        # set the client's camera from the server's API: at capture camera 2 the refined view is its input
        client = viewer.server.get_clients()[viewer.clients()[0]]
        viewer.goto(client, 2)
        at_camera = _refined(viewer, first.sequence)
        while not np.allclose(at_camera.camera.position, lf.cameras.positions[2]):
            at_camera = _refined(viewer, at_camera.sequence)
        np.testing.assert_array_equal(at_camera.image, lf.color[0, 2])
        sent = browser.wait_background(browser.wait_quiet(0.3))  # the JPEG the browser got last
        err = np.abs(sent.astype(int) - at_camera.image).mean()
        assert sent.shape == (H, W, 3) and err < 8, err  # JPEG at quality 90 on a 48×32 image
        # a rotated browser camera renders as froxwarp renders the same eye / target / up
        eye, target = np.array([0.02, -0.01, -0.05]), np.array([0.6, 0.3, 3.0])
        browser.move(eye, look_at=target)
        moved = _refined(viewer, at_camera.sequence)
        while not np.allclose(moved.camera.position, eye):
            moved = _refined(viewer, moved.sequence)
        expected = fw.render(field, Camera.look_at(eye, target, width=W, height=H, fx=moved.camera.fx))
        diff = np.abs(moved.image.astype(int) - expected.color_uint8().astype(int))
        assert diff.mean() < 0.5 and np.mean(diff > 8) < 0.01, diff.mean()
        assert np.abs(moved.image.astype(int) - at_camera.image).mean() > 5  # the view changed
        # change the field and a threshold from the browser: classes and rays kept follow, a new frame arrives
        browser.set_gui("field", "adaptive")
        adaptive = _refined(viewer, moved.sequence, settings=PipelineSettings(field="adaptive"))
        kept = viewer.content.shown.num_rays
        previous = weakref.ref(viewer.content.shown)
        table = _table(browser, containing="rays kept")
        assert adaptive.field == "adaptive" and kept < field.num_rays
        browser.set_gui("τσ (8-bit)", 15.0)
        loose = _refined(viewer, adaptive.sequence,
                         settings=PipelineSettings(field="adaptive", std_threshold=15.0))
        assert viewer.content.shown.num_rays < kept and loose.image.std() > 10
        gc.collect()
        assert previous() is None, "the viewer still holds the replaced reduced field"
        _table(browser, unlike=table)  # the panel shows the new classes and rays kept
        assert len(viewer.content.resident_fields()) == 2  # the full field and the reduced one shown
        stats = viewer.stats()
        assert stats["refined"]["mode"] == "rays" and stats["moving"]["mode"] == "froxels"
        assert viewer.errors == []
    finally:
        browser.close()
        viewer.stop()
    assert not viewer.running and not viewer._worker.is_alive()


def test_viewer_points_cameras_and_time_of_a_video():
    video = render_classroom_video(frames=2, rows=2, cols=2, width=W, height=H, trigger_offsets="columns",
                                   progress=False).lightfield
    viewer = view(video, port=0, device="cpu", options=ViewerOptions(settle_seconds=0.1, show_points=True))
    browser = HeadlessClient(viewer.port, width=W, height=H)
    try:
        browser.wait_message("PointCloudMessage", timeout=60)
        assert "time (frames)" in browser.gui and "CameraFrustumMessage" in browser.message_types
        start = _refined(viewer, 0)
        browser.set_gui("time (frames)", 1.625)  # a sub-frame time of the second frame
        later = viewer.frame(after=start.sequence, refined=True, timeout=60)
        while later.time != 1.625:
            later = viewer.frame(after=later.sequence, refined=True, timeout=60)
        assert np.abs(later.image.astype(int) - start.image.astype(int)).max() > 0  # the scene moves
        browser.set_gui("colour by", "class")
        browser.set_gui("froxel points", False)
        browser.wait_quiet(0.3)
        assert viewer.errors == []
    finally:
        browser.close()
        viewer.stop()


def test_viewer_shows_video_windows_one_at_a_time(tmp_path):
    path = tmp_path / "video.lightfield"
    scene = ["--rows", 2, "--cols", 2, "--width", W, "--height", H]
    assert _run("scene", "-o", path, "--frames", 4, *scene, "--device", "cpu", "-q")[0] == 0
    out = tmp_path / "windows"
    assert _run("video", path, "-o", out, "--window", 2, "--device", "cpu", "-q")[0] == 0
    content = open_source(out, device="cpu")
    assert [w.first_frame for w in content.windows] == [0, 2] and content.is_video
    content.update(PipelineSettings(), 0.5)
    first = weakref.ref(content.base)
    assert content.base.reduction.startswith("temporal") and len(content.resident_fields()) == 1
    content.update(PipelineSettings(), 2.5)
    gc.collect()
    assert first() is None and content.base.first_frame == 2 and len(content.resident_fields()) == 1


# -- the command line ----------------------------------------------------------------------------------------------
def _run(*argv):
    out, err = io.StringIO(), io.StringIO()
    code = cli.main([str(a) for a in argv], stdout=out, stderr=err)
    return code, out.getvalue(), err.getvalue()


def test_cli_view_prints_only_the_url(field, tmp_path):
    path = tmp_path / "tiny.froxel"
    fw.io.save_field(path, field)
    code, out, err = _run("view", path, "--port", 0, "--duration", 0.3, "--device", "cpu")
    assert code == 0, err
    assert len(out.splitlines()) == 1 and out.startswith("froxwarp view: http://127.0.0.1:")
    code, out, err = _run("view", path, "--port", 0, "--duration", 0.3, "--device", "cpu", "--json")
    data = json.loads(out)
    assert code == 0 and data["ok"] and data["url"] in err and data["shown"]["froxels"] == field.num_froxels
    assert _run("view", tmp_path / "missing.froxel", "--port", 0, "--device", "cpu")[0] == 2


# The command line run as a user runs it, with Python's fault handler armed: on a hang the test reports every
# thread's stack (SIGUSR1) instead of a bare timeout. ``{prelude}`` runs first (a test's own setup).
# SIGINT handled as at a terminal even where the test runs in a background job (a non-interactive shell starts
# those with SIGINT ignored, and the child would inherit that and never see the Ctrl-C)
_CLI_WITH_STACKS = ("import faulthandler, runpy, signal, sys; faulthandler.register(signal.SIGUSR1, all_threads=True); "
                    "signal.signal(signal.SIGINT, signal.default_int_handler); "
                    "{prelude}sys.argv[0] = 'froxwarp'; runpy.run_module('froxwarp.cli', run_name='__main__')")


@pytest.fixture(scope="module")
def demo_output(tmp_path_factory):
    demo = tmp_path_factory.mktemp("view_demo") / "demo"
    code, _, err = _run("demo", "-o", demo, "--rows", 2, "--cols", 2, "--width", W, "--height", H, "--device",
                        "cpu", "-q")
    assert code == 0, err
    return demo


def _view_until_ctrl_c(source, *, prelude: str = "") -> tuple[int, str, str, float]:
    """``froxwarp view source`` in a subprocess: wait for its first frame in a headless client, press Ctrl-C;
    returns (exit code, stdout after the URL line, stderr, seconds from Ctrl-C to exit)."""
    env = dict(os.environ, PYTHONPATH=str(Path(fw.__file__).resolve().parents[1]))
    proc = subprocess.Popen([sys.executable, "-c", _CLI_WITH_STACKS.format(prelude=prelude), "view", str(source),
                             "--port", "0", "--device", "cpu", "-q"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    try:
        line = proc.stdout.readline()
        assert line.startswith("froxwarp view: http://"), proc.stderr.read() if proc.poll() is not None else line
        url = line.split(": ", 1)[1].strip()
        assert urllib.request.urlopen(url, timeout=20).status == 200
        browser = HeadlessClient(int(url.rsplit(":", 1)[1]), width=W, height=H)
        image = browser.wait_background(1, timeout=120)  # a cold kernel cache compiles first (loaded CI: slow)
        assert image.shape == (H, W, 3) and image.std() > 10
        browser.close()
        proc.send_signal(signal.SIGINT)
        start = time.monotonic()
        # the worker's render in flight ends first (up to 10 s), lingering threads get 5 s more, then the process
        # ends: 60 s leaves room for a loaded CI machine
        try:
            out, err = proc.communicate(timeout=60)
        except subprocess.TimeoutExpired:
            proc.send_signal(signal.SIGUSR1)
            time.sleep(2.0)
            proc.kill()
            out, err = proc.communicate()
            pytest.fail(f"froxwarp view did not exit within 60 s of Ctrl-C; its threads:\n{err[-8000:]}")
        return proc.returncode, out, err, time.monotonic() - start
    finally:
        if proc.poll() is None:
            proc.kill()


def test_cli_view_opens_the_demo_output_and_stops_on_ctrl_c(demo_output):
    code, out, err, _ = _view_until_ctrl_c(demo_output)
    assert code == 0, err
    assert out == ""  # nothing on stdout but the URL line


def test_cli_view_ends_on_ctrl_c_although_a_thread_never_ends(demo_output):
    """A thread that never ends (as a stuck library callback would) does not keep the process alive after Ctrl-C:
    the command ends it once its output is out (measured: 5.0 s after the signal on the 2-core CPU machine)."""
    never_ends = ("import threading, time; "
                  "threading.Thread(target=time.sleep, args=(3600,), name='never-ends').start(); ")
    code, out, err, seconds = _view_until_ctrl_c(demo_output, prelude=never_ends)
    assert code == 0 and out == "", err
    assert seconds < 40, seconds


# -- a real browser ----------------------------------------------------------------------------------------------
_CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser") or shutil.which("google-chrome")
try:
    import playwright.sync_api as _playwright
except ImportError:
    _playwright = None


@pytest.mark.skipif(_CHROMIUM is None, reason="chromium not installed (apt-get install chromium; or set "
                                              "FROXWARP_CI_CHROMIUM=1 for .ci/run)")
@pytest.mark.skipif(_playwright is None, reason="playwright's Python package not installed (pip install playwright)")
def test_page_in_headless_chromium_shows_the_render(lf, field, tmp_path):
    """The viewer's page in headless Chromium (software WebGL): after the initial camera (the reference view)
    is applied, the 3D view left of the panel shows froxwarp's render — not a blank canvas."""
    from PIL import Image

    viewer = view(lf, port=0, device="cpu", options=ViewerOptions(settle_seconds=0.2, show_cameras=False))
    ref = lf.cameras.reference
    try:
        with _playwright.sync_playwright() as p:
            browser = p.chromium.launch(executable_path=_CHROMIUM,
                                        args=["--no-sandbox", "--enable-unsafe-swiftshader", "--use-gl=swiftshader"])
            page = browser.new_page(viewport={"width": 1024, "height": 640})
            page.goto(viewer.url)
            frame = viewer.frame(refined=True, timeout=90)
            while not (np.allclose(frame.camera.position, ref.position, atol=1e-6)
                       and np.allclose(frame.camera.rotation, np.eye(3), atol=1e-6)):
                frame = viewer.frame(after=frame.sequence, refined=True, timeout=90)
            page.wait_for_timeout(1500)
            shot = tmp_path / "viewer.png"
            page.screenshot(path=str(shot))
            browser.close()
    finally:
        viewer.stop()
    screen = np.asarray(Image.open(shot).convert("RGB")).astype(np.float64)
    assert screen.shape[:2] == (640, 1024) and frame.image.shape[:2] == (640, 1024)
    # what the browser should show: the reference camera with the canvas' size at the reference's vertical fov
    f = ref.fy * 640 / ref.height
    truth = fw.render(field, Camera(width=1024, height=640, fx=f, fy=f, cx=511.5, cy=319.5,
                                    position=ref.position)).color_uint8().astype(np.float64)
    region = (slice(200, 600), slice(40, 640))  # the 3D view: below the notice, left of the panel
    seen = screen[region]
    assert seen.std() > 15, "blank canvas"
    for rendered in (frame.image.astype(np.float64)[region], truth[region]):
        corr = np.corrcoef(seen.mean(axis=2).ravel(), rendered.mean(axis=2).ravel())[0, 1]
        assert corr > 0.8 and np.abs(seen - rendered).mean() < 25, (corr, np.abs(seen - rendered).mean())
