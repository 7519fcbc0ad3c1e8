"""The viewer: a viser server showing a froxel field in the browser, and the one worker thread that renders.

Threads. viser runs its web server in a thread of its own and calls the GUI and camera callbacks in its
thread pool; those callbacks only record what is wanted (a camera pose, a threshold) and wake the
**worker**, a daemon thread that does all device work in order — classify, reduce, build the point cloud,
render — so the caller's thread (the pipeline API) is never blocked and no two stages race on the device.

Rendering. Each connected browser tab (a viser client) gets froxwarp renders of its own camera as the
scene's background image (with planar depth, so frustums and points are depth-composited with it). While
the camera moves, views are splatted in ``interactive_mode`` (default ``"froxels"``: one splat per froxel)
at the size :class:`~froxwarp.viewer.pacing.RenderPacer` picks for ``frame_seconds``; once the camera has
rested ``settle_seconds``, one refined view in ``refined_mode`` (default ``"rays"``) at the canvas size
(capped by ``max_pixels`` and by what ``refine_seconds`` affords); a field whose refined view took more than
twice ``refine_seconds`` is refined in ``interactive_mode`` at the canvas size from then on. The frame time the
pacer budgets is the whole frame: render, JPEG encoding (and the coarse depth PNG) and queueing for sending.
A render cannot be interrupted: a camera move waits for the render in progress.
"""

from __future__ import annotations

import atexit
import contextlib
import dataclasses
import io
import math
import threading
import time as _time
import warnings
from typing import Any

import numpy as np
import warp as wp

from ..cameras import Camera
from ..rendering import Renderer
from .content import PipelineSettings, ViewerContent
from .pacing import RenderPacer, scaled_size
from .panel import HOLDS, Panel
from .scene import camera_from_viser, display_uint8, froxel_points, viser_pose

__all__ = ["Frame", "Viewer", "ViewerOptions"]

#: Most pixels of the depth image sent with a view: viser encodes it as a PNG, which is slow at full size without
#: OpenCV (measured in ``benchmarks/results/viewer_cpu.md``); compositing needs no fine depth.
DEPTH_PIXELS = 320 * 200

#: Most points the budget slider offers (15 bytes each on the wire).
_MAX_POINTS = 2_000_000

# A frame finished just after its browser tab closed is dropped: that is expected, not worth a warning.
warnings.filterwarnings("ignore", message=r"Queued a \w+ on a closed connection", category=UserWarning)


@dataclasses.dataclass(frozen=True)
class ViewerOptions:
    """How the viewer paces and draws (seconds, pixels, points).

    Attributes:
        frame_seconds: render-time budget of a view while the camera moves (default 1/15 s).
        refine_seconds: budget of the refined view once the camera rests.
        settle_seconds: how long the camera must rest before the refined view.
        max_pixels: largest image rendered (a refined view at most this many pixels).
        min_pixels: smallest image rendered while moving.
        interactive_mode, refined_mode: :meth:`froxwarp.Renderer.render` modes while moving / at rest
            (:data:`froxwarp.rendering.MODES`; ``"points"``, one pixel per froxel, is the fastest preview).
        point_budget: most froxels drawn as points (sub-sampled beyond).
        jpeg_quality: of the images sent to the browser (1–100).
        show_render, show_points, show_cameras: what is drawn at start.
        color_by: initial point colouring (:data:`froxwarp.viewer.scene.COLOR_BY`).
    """

    frame_seconds: float = 1.0 / 15.0
    refine_seconds: float = 1.0
    settle_seconds: float = 0.3
    max_pixels: int = 1920 * 1200
    min_pixels: int = 96 * 60
    interactive_mode: str = "froxels"
    refined_mode: str = "rays"
    point_budget: int = 200_000
    jpeg_quality: int = 90
    show_render: bool = True
    show_points: bool = False
    show_cameras: bool = True
    color_by: str = "mean colour"


@dataclasses.dataclass(eq=False)
class Frame:
    """A view rendered for a client: ``image`` (h, w, 3) uint8 display colour and ``depth`` (h, w) planar
    metres (inf: nothing) as sent to the browser, the froxwarp ``camera``, ``time`` (recording frames),
    ``mode`` and whether it was the ``refined`` view, render ``seconds``, the client's frame ``sequence``
    number (from 1) and the ``field`` shown (``"full"`` or a reduction mode)."""

    client_id: int
    image: np.ndarray
    depth: np.ndarray
    camera: Camera
    time: float | None
    mode: str
    refined: bool
    seconds: float
    sequence: int
    field: str


@contextlib.contextmanager
def _silenced():
    """viser prints a banner and a stop line on stdout: keep stdout clean (the CLI prints the one URL line)."""
    with contextlib.redirect_stdout(io.StringIO()):
        yield


class _Client:
    """A connected browser tab: its latest camera (written by viser's callbacks) and what was sent to it."""

    def __init__(self, handle):
        self.handle = handle
        self.camera: tuple | None = None  # (wxyz, position, fov, width, height)
        self.camera_version = 0
        self.camera_time = 0.0
        self.rendered: tuple[int, int] | None = None  # (camera version, scene version) of the last frame
        self.refined = False
        self.background = False
        self.sequence = 0

    def take(self, cam) -> None:
        self.camera = (np.array(cam.wxyz, dtype=np.float64), np.array(cam.position, dtype=np.float64),
                       float(cam.fov), int(cam.image_width), int(cam.image_height))
        self.camera_version += 1
        self.camera_time = _time.monotonic()


class Viewer:
    """A running viewer (start one with :func:`froxwarp.view`). Non-blocking: the server and the worker run
    in background threads; :meth:`stop` ends both, :meth:`wait` blocks until stopped (or a timeout).

    Attributes:
        url: the local address to open in a browser; host, port: where the server listens.
        content: the :class:`~froxwarp.viewer.content.ViewerContent` shown; panel: the GUI controls; server:
            the ``viser.ViserServer``.
    """

    def __init__(self, content: ViewerContent, *, host: str = "127.0.0.1", port: int = 8080,
                 options: ViewerOptions | None = None, time: float | None = None):
        import viser

        self.options = opts = options or ViewerOptions()
        self.content = content
        self.pacer = RenderPacer(min_pixels=opts.min_pixels)
        self._cond = threading.Condition()
        self._clients: dict[int, _Client] = {}
        self._frames: dict[int, Frame] = {}
        self._stopping = False
        self._errors: list[str] = []
        self._scene_version = 0  # bumped when what a view shows changes (field, time): every client re-renders
        self._field_version = 0  # bumped when the shown field changes: render costs are measured again
        self._refine_modes: dict[int, str] = {}  # field version -> mode of its refined views (when rays are too slow)
        self._renderer: Renderer | None = None
        self._applied: dict[str, Any] = {}
        self._points_key: tuple | None = None
        self._points = None
        self._last_play = None
        self._last_info = 0.0
        self.render_log: list[dict[str, Any]] = []
        s = content.initial
        self._wanted: dict[str, Any] = {
            "field": s.field, "method": s.method, "std_threshold": s.std_threshold, "z_threshold": s.z_threshold,
            "classes": frozenset(range(4)), "show_render": opts.show_render, "show_points": opts.show_points,
            "show_cameras": opts.show_cameras, "color_by": opts.color_by, "budget": opts.point_budget,
            "budget_max": max(opts.point_budget, min(content.num_froxels, _MAX_POINTS)), "point_scale": 1.0,
            "hold": "latest", "playing": False,
            "speed": 0.25, "time": float(content.frames.start if time is None else time)}
        with _silenced():
            self.server = viser.ViserServer(host=host, port=port, verbose=False)
        self.host, self.port = host, int(self.server.get_port())
        shown_host = "localhost" if host in ("0.0.0.0", "::", "") else host
        self.url = f"http://{shown_host}:{self.port}"
        self.server.scene.set_up_direction("-y")  # froxwarp's world (y down) is viser's world; only 'up' is told
        self._set_initial_camera()
        self._add_cameras()
        self.panel = Panel(self.server.gui, content, self._wanted, self.request, self.goto)
        self.server.on_client_connect(self._connect)
        self.server.on_client_disconnect(self._disconnect)
        self._worker = threading.Thread(target=self._run, name="froxwarp-viewer", daemon=True)
        self._worker.start()
        atexit.register(self.stop)

    # -- the scene that does not change ----------------------------------------------------------------
    def _set_initial_camera(self) -> None:
        ref = self.content.cameras.reference
        wxyz, position, fov, _ = viser_pose(ref)
        self._distance = self.content.median_depth
        ic = self.server.initial_camera
        ic.position = position
        ic.look_at = position + ref.rotation[:, 2] * self._distance
        ic.up = -ref.rotation[:, 1]
        ic.fov = fov

    def _add_cameras(self) -> None:
        cams = self.content.cameras
        spacing = [s for s in np.asarray(cams.spacing).tolist() if s > 0]
        # small enough that, seen from the array centre (the initial view), no frustum enters the view
        scale = 0.2 * (min(spacing) if spacing else max(cams.baseline, 0.01))
        lf = self.content.lightfield
        self._frustums = []
        for k, cam in enumerate(cams):
            wxyz, position, fov, aspect = viser_pose(cam)
            image = None
            if lf is not None:
                step = max(1, lf.width // 160)
                image = display_uint8(lf.color[0, k, ::step, ::step], lf.color_encoding)
            handle = self.server.scene.add_camera_frustum(
                f"/cameras/{k}", fov=fov, aspect=aspect, scale=scale, thickness=scale * 0.03, color=(40, 40, 40),
                image=image, wxyz=wxyz, position=position, visible=self._wanted["show_cameras"])
            handle.on_click(lambda event, k=k: self.goto(event.client, k))
            self._frustums.append(handle)

    # -- clients ----------------------------------------------------------------------------------------
    def _connect(self, handle) -> None:
        client = _Client(handle)
        with self._cond:
            client.take(handle.camera)
            self._clients[handle.client_id] = client
            self._cond.notify_all()

        @handle.camera.on_update
        def _(cam) -> None:
            with self._cond:
                client.take(cam)
                self._cond.notify_all()

    def _disconnect(self, handle) -> None:
        with self._cond:
            self._clients.pop(handle.client_id, None)

    def goto(self, client, k: int) -> None:
        """Move ``client``'s camera (a viser ``ClientHandle``) to capture camera ``k``, keeping its canvas."""
        cam = self.content.cameras[k]
        _, position, fov, _ = viser_pose(cam)
        with client.atomic():
            client.camera.position = position
            client.camera.look_at = position + cam.rotation[:, 2] * self._distance
            client.camera.up_direction = -cam.rotation[:, 1]
            client.camera.fov = fov

    # -- what the controls ask for ------------------------------------------------------------------------
    def request(self, **changes: Any) -> None:
        """Record wanted settings (the panel's names, :mod:`froxwarp.viewer.panel`) and wake the worker."""
        unknown = set(changes) - set(self._wanted)
        if unknown:
            raise KeyError(f"unknown viewer settings {sorted(unknown)}")
        with self._cond:
            self._wanted.update(changes)
            self._cond.notify_all()

    def set(self, **values: Any) -> None:
        """Set panel controls as a user would (``field="adaptive"``, ``std_threshold=5.0``, ``time=1.25``, …)."""
        for name, value in values.items():
            self.panel.set(name, value)

    # -- the worker ---------------------------------------------------------------------------------------
    def _run(self) -> None:
        with wp.ScopedDevice(self.content.device):
            busy = True
            while True:
                with self._cond:
                    if not busy:
                        self._cond.wait(timeout=min(0.05, self.options.settle_seconds / 3))
                    if self._stopping:
                        return
                    wanted = dict(self._wanted)
                    clients = list(self._clients.values())
                try:
                    busy = self._step(wanted, clients)
                except Exception as exc:  # noqa: BLE001 - keep serving; the panel shows the error
                    busy = False
                    self._errors = (self._errors + [f"{type(exc).__name__}: {exc}"])[-50:]
                    with contextlib.suppress(Exception):
                        self.panel.show("render_info", f"**error:** {type(exc).__name__}: {exc}")

    def _step(self, wanted: dict[str, Any], clients: list[_Client]) -> bool:
        """One round of work; returns whether more may be waiting (skip the wait)."""
        now = _time.monotonic()
        if wanted["playing"] and "time" in self.panel.handles:
            self._advance_time(wanted, now)
        else:
            self._last_play = None
        settings = PipelineSettings(wanted["field"], wanted["method"], wanted["std_threshold"],
                                    wanted["z_threshold"])
        time_key = (wanted["time"], wanted["hold"])
        content = self.content
        if (settings != self._applied.get("settings") or content.window_at(wanted["time"]) is not content.window):
            self._applied["settings"] = settings  # also when it fails: no retry loop on a bad setting
            self._renderer = None  # no reference to the shown field while it is replaced
            changed = content.update(settings, wanted["time"])
            self._renderer = Renderer(content.shown)
            if changed["shown"] or changed["window"]:
                self._field_version += 1
            self._scene_version += 1
            self._show_field_info()
        if self._renderer is None:
            return False
        if time_key != self._applied.get("time"):
            self._applied["time"] = time_key
            self._scene_version += 1
        for handle in self._frustums:
            if handle.visible != wanted["show_cameras"]:
                handle.visible = wanted["show_cameras"]
        self._update_points(wanted)
        busy = False
        for client in clients:
            busy |= self._serve(client, wanted, now)
        return busy

    def _advance_time(self, wanted: dict[str, Any], now: float) -> None:
        """Playback: move the time slider on by the wall time × frame rate × speed (wrapping at the end)."""
        if self._last_play is not None:
            frames, slider = self.content.frames, self.panel.handles["time"]
            t = wanted["time"] + (now - self._last_play) * (self.content.frame_rate or 24.0) * float(wanted["speed"])
            t = frames.start + (t - frames.start) % (slider.max - frames.start + slider.step)
            self.panel.set("time", float(min(round(t / slider.step) * slider.step, slider.max)))
            wanted["time"] = slider.value
        self._last_play = now

    def _time_ranges(self, wanted: dict[str, Any]):
        if not self.content.is_video or self._renderer is None:
            return None
        window = self._renderer.time_window(wanted["time"], HOLDS[wanted["hold"]])
        return self._renderer.froxel_ranges(window)

    def _update_points(self, wanted: dict[str, Any]) -> None:
        key = (self._scene_version, wanted["show_points"], wanted["color_by"], wanted["budget"],
               wanted["classes"], wanted["point_scale"])
        if key == self._points_key:
            return
        self._points_key = key
        if not wanted["show_points"]:
            if self._points is not None:
                self._points.remove()
                self._points = None
            return
        shown = self.content.shown
        classes = self.content.classes
        cloud = froxel_points(shown, budget=int(wanted["budget"]), color_by=wanted["color_by"], classes=classes,
                              visible_classes=None if classes is None else wanted["classes"],
                              froxel_ranges=self._time_ranges(wanted))
        self._points = self.server.scene.add_point_cloud(
            "/froxels", cloud.positions, cloud.colors, point_size=cloud.point_size * float(wanted["point_scale"]),
            point_shape="square", precision="float32", point_shading="flat")
        self.panel.show("points_info", f"{len(cloud):,} of {cloud.candidates:,} froxels drawn")

    def _show_field_info(self) -> None:
        s = self.content.summary()
        if s["saved_reduced"]:  # a reduced field as loaded: compare with the rays it was reduced from
            lines = [f"{s['froxels']:,} froxels · reduced (**{s['reduction']}**) as loaded",
                     f"{s['shown_rays']:,} rays of {s['captured_rays']:,} captured "
                     f"({s['shown_rays'] / max(1, s['captured_rays']):.1%})"]
        else:
            lines = [f"{s['froxels']:,} froxels · {s['rays']:,} rays"]
            if s["reduction"]:
                lines.append(f"**{s['reduction']}**: {s['shown_rays']:,} rays kept "
                             f"({s['shown_rays'] / max(1, s['rays']):.1%})")
        self.panel.show("field_info", "  \n".join(lines))
        if "classes" not in s:
            self.panel.show("class_info", "no classes (this field was saved without them)")
            return
        kept = s.get("kept_by_class", s.get("class_rays", {}))
        total = max(1, sum(s["classes"].values()))
        rows = ["| class | froxels | rays " + ("kept |" if "kept_by_class" in s else "|"), "|---|---:|---:|"]
        for name, count in s["classes"].items():
            rays = f"{kept[name]:,}" if name in kept else "–"
            rows.append(f"| {name} | {count:,} ({count / total:.0%}) | {rays} |")
        self.panel.show("class_info", "\n".join(rows))

    # -- rendering ----------------------------------------------------------------------------------------
    def _serve(self, client: _Client, wanted: dict[str, Any], now: float) -> bool:
        """Render for one client if its view is stale; returns whether it may need more soon."""
        if client.camera is None or client.camera[3] <= 0 or client.camera[4] <= 0:
            return False
        if not wanted["show_render"]:
            if client.background:
                client.handle.scene.set_background_image(None)
                client.background = False
            return False
        state = (client.camera_version, self._scene_version)
        if client.rendered != state:
            self._render(client, wanted, state, refined=False)
            return True
        if not client.refined and now - client.camera_time >= self.options.settle_seconds:
            self._render(client, wanted, state, refined=True)
        return False

    def _render(self, client: _Client, wanted: dict[str, Any], state: tuple[int, int], *, refined: bool) -> None:
        opts = self.options
        wxyz, position, fov, width, height = client.camera
        width, height = scaled_size(width, height, opts.max_pixels, multiple=1)
        mode = self._refine_modes.get(self._field_version, opts.refined_mode) if refined else opts.interactive_mode
        key = (self._field_version, mode)
        time, hold = (wanted["time"] if self.content.is_video else None), HOLDS[wanted["hold"]]
        renderer = self._renderer

        def timed(w: int, h: int) -> float:
            cam = camera_from_viser(wxyz, position, fov, w, h)
            t0 = _time.perf_counter()
            renderer.render(cam, time=time, hold=hold, mode=mode).color  # noqa: B018 - .color waits for the device
            return _time.perf_counter() - t0

        if not refined and not self.pacer.calibrated(key):
            self.pacer.calibrate(key, timed, width, height)
        w, h = self.pacer.size_for(key, opts.refine_seconds if refined else opts.frame_seconds, width, height)
        camera = camera_from_viser(wxyz, position, fov, w, h)
        t0 = _time.perf_counter()
        result = renderer.render(camera, time=time, hold=hold, mode=mode)
        color = result.color  # waits for the device
        seconds = _time.perf_counter() - t0
        image = display_uint8(color, self.content.color_encoding)
        depth = None
        if wanted["show_points"] or wanted["show_cameras"]:  # depth-composite them with the render
            step = max(1, math.ceil(math.sqrt(w * h / DEPTH_PIXELS)))  # a coarse depth encodes ~10x faster
            d = result.depth[step // 2::step, step // 2::step]
            depth = np.ascontiguousarray(np.where(np.isfinite(d), d, 1000.0), dtype=np.float32)
        client.handle.scene.set_background_image(image, format="jpeg", jpeg_quality=opts.jpeg_quality, depth=depth)
        total = _time.perf_counter() - t0
        self.pacer.record(key, w * h, total)  # the budget is for the whole frame: render, encode, send
        if refined and mode != opts.interactive_mode and seconds > 2 * opts.refine_seconds:
            # the froxels alone cost more than a refined view may take: refine this field in the fast mode
            self._refine_modes[self._field_version] = opts.interactive_mode
        client.background = True
        client.rendered, client.refined = state, refined
        client.sequence += 1
        frame = Frame(client.handle.client_id, image, result.depth, camera, time, mode, refined, seconds,
                      client.sequence, self.content.shown.reduction or "full")
        with self._cond:
            self._frames[frame.client_id] = frame
            self.render_log.append({"client": frame.client_id, "width": w, "height": h, "mode": mode,
                                    "refined": refined, "seconds": seconds, "frame_seconds": total,
                                    "canvas": [width, height]})
            del self.render_log[:-1000]
            self._cond.notify_all()
        if refined or _time.monotonic() - self._last_info > 0.5:
            self._last_info = _time.monotonic()
            kind = "refined" if refined else "moving"
            self.panel.show("render_info", f"{kind}: {w}×{h} px, {mode} splats, {seconds * 1e3:.0f} ms "
                                           f"(canvas {width}×{height})")

    # -- reading back (tests, scripts) ------------------------------------------------------------------
    @property
    def errors(self) -> list[str]:
        """Errors the worker met (it keeps serving)."""
        return list(self._errors)

    def clients(self) -> list[int]:
        """Ids of the connected clients."""
        with self._cond:
            return list(self._clients)

    def frame(self, client_id: int | None = None, *, after: int = 0, refined: bool | None = None,
              timeout: float = 30.0) -> Frame:
        """The latest frame of ``client_id`` (default: the first client) with a sequence number above ``after``
        (and refined or not, if asked), waiting up to ``timeout`` seconds; ``TimeoutError`` otherwise."""
        deadline = _time.monotonic() + timeout
        with self._cond:
            while True:
                cid = client_id if client_id is not None else (min(self._frames) if self._frames else None)
                f = self._frames.get(cid) if cid is not None else None
                if f is not None and f.sequence > after and (refined is None or f.refined == refined):
                    return f
                left = deadline - _time.monotonic()
                if left <= 0 or self._stopping:
                    raise TimeoutError(f"no frame after {after} for client {cid} within {timeout} s "
                                       f"(errors: {self._errors or 'none'})")
                self._cond.wait(timeout=min(left, 0.1))

    def stats(self) -> dict[str, Any]:
        """Render sizes and times so far (median seconds per kind) and the pacer's models."""
        with self._cond:
            log = list(self.render_log)
        out: dict[str, Any] = {"frames": len(log), "models": self.pacer.describe()}
        for kind, flag in (("moving", False), ("refined", True)):
            rows = [r for r in log if r["refined"] == flag]
            if rows:
                out[kind] = {"frames": len(rows), "median_seconds": float(np.median([r["seconds"] for r in rows])),
                             "last_size": [rows[-1]["width"], rows[-1]["height"]], "mode": rows[-1]["mode"]}
        return out

    # -- life cycle -----------------------------------------------------------------------------------------
    def wait(self, timeout: float | None = None) -> bool:
        """Block until :meth:`stop` (True) or ``timeout`` seconds (False); Ctrl-C raises KeyboardInterrupt."""
        deadline = None if timeout is None else _time.monotonic() + timeout
        while not self._stopping:
            left = None if deadline is None else deadline - _time.monotonic()
            if left is not None and left <= 0:
                return False
            _time.sleep(0.1 if left is None else min(0.1, left))
        return True

    def stop(self) -> None:
        """Stop the worker and the server (idempotent)."""
        with self._cond:
            if self._stopping:
                return
            self._stopping = True
            self._cond.notify_all()
        atexit.unregister(self.stop)
        if self._worker is not threading.current_thread():
            self._worker.join(timeout=10.0)  # a render in flight ends first
        with _silenced():
            self.server.stop()
        self._renderer = None

    @property
    def running(self) -> bool:
        return not self._stopping

    @property
    def threads(self) -> list[threading.Thread]:
        """The viewer's own threads (the render worker), for a caller that must know when they have ended."""
        return [self._worker]

    def __enter__(self) -> Viewer:
        return self

    def __exit__(self, *exc) -> None:
        self.stop()

    def __repr__(self) -> str:
        return f"Viewer({self.url}, {'running' if self.running else 'stopped'}, {len(self.clients())} client(s))"
