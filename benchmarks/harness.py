"""Shared pieces of the issue-7 benchmark suites (trade-off, scaling, NeRF, gsplat, paper comparison).

* :func:`device_of` / :func:`timed`: Warp device selection and timing (CUDA events after a warm-up on a
  GPU, ``perf_counter`` on the CPU, where every Warp launch is synchronous and runs on one core).
* :class:`DeviceQuality`: SSIM / PSNR of renders on their device against the capture views.
* :func:`load_scene`: the classroom (pyrender, cached on disk when small) or the analytic slanted plane.
* :class:`FrameContext`: the light field, froxel fields and froxwarp render times of one frame, shared by
  the NeRF and gsplat comparisons (one process, one device).
* :func:`fit_exponent`, :func:`md_table`, :func:`fmt`: result formatting.
* :func:`write_plotted`: JSON + markdown + plots of a suite into ``benchmarks/results/``.
"""

from __future__ import annotations

import math
import statistics
import time
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
import warp as wp

from froxwarp._device import resolve_device

wp.config.log_level = 30  # warnings only: keep kernel-load chatter out of benchmark logs

__all__ = [
    "DEFAULT_CACHE_RAYS",
    "DeviceQuality",
    "FRAME_SIZES",
    "FrameContext",
    "device_of",
    "fit_exponent",
    "fmt",
    "load_scene",
    "md_table",
    "memory_high_water",
    "parse_size",
    "summarise_quality",
    "timed",
    "write_plotted",
]

#: Scenes with at most this many rays are read from / written to the fixture cache; larger ones are
#: rendered afresh (compressing a 150 M-ray light field to disk costs more than rendering it on a GPU).
DEFAULT_CACHE_RAYS = 40_000_000


def device_of(name: str) -> wp.context.Device:
    """``"cpu"`` or ``"cuda"``/``"cuda:N"`` → the Warp device (``cuda`` means ``cuda:0``); a benchmark's
    ``--device`` that this machine lacks ends the run with one line."""
    wp.init()
    if name.startswith("cuda") and wp.get_cuda_device_count() == 0:
        raise SystemExit(f"--device {name}: Warp sees no CUDA device on this machine")
    try:
        return resolve_device("cuda:0" if name == "cuda" else name)
    except ValueError as exc:
        raise SystemExit(f"--device {name}: {exc}") from None


def parse_size(text: str) -> tuple[int, int, int, int]:
    """``"4x4x1920x1200"`` → (rows, cols, width, height)."""
    parts = [int(x) for x in text.lower().split("x")]
    if len(parts) != 4 or min(parts) <= 0:
        raise ValueError(f"size must be ROWSxCOLSxWIDTHxHEIGHT, got {text!r}")
    return parts[0], parts[1], parts[2], parts[3]


_SCENES: dict[tuple, Any] = {}


def load_scene(scene: str, rows: int, cols: int, width: int, height: int, *, cache: bool | None = None,
               memo: bool = True):
    """The light field of ``scene`` (``classroom`` or ``slanted-plane``) for a rows×cols array of
    width×height views, and the seconds it took (render or cache read).

    ``cache``: use the on-disk fixture cache (default: for light fields up to :data:`DEFAULT_CACHE_RAYS`).
    ``memo``: keep the last light field in this process, so suites run by one ``benchmarks.run`` call
    share it (0 seconds on reuse).
    """
    key = (scene, rows, cols, width, height)
    if memo and key in _SCENES:
        return _SCENES[key], 0.0
    t0 = time.perf_counter()
    if scene == "classroom":
        from froxwarp.scenes import render_classroom

        rays = rows * cols * width * height
        use_cache = rays <= DEFAULT_CACHE_RAYS if cache is None else cache
        lf = render_classroom(rows=rows, cols=cols, width=width, height=height, cache=use_cache,
                              progress=False).lightfield
    elif scene == "slanted-plane":
        from benchmarks.common import slanted_plane_lightfield

        lf = slanted_plane_lightfield(rows, cols, width, height)
    else:
        raise ValueError(f"unknown scene {scene!r}; choose classroom or slanted-plane")
    lf.invalid_counts()  # validation bookkeeping, cached on the light field
    if memo:
        _SCENES.clear()
        _SCENES[key] = lf
    return lf, time.perf_counter() - t0


def timed(fn: Callable[[], Any], device: wp.context.Device, *, repeats: int = 5, warmup: int = 1
          ) -> tuple[Any, dict[str, float]]:
    """Run ``fn`` ``warmup`` times untimed, then ``repeats`` times timed; (last result, stats in seconds).

    On CUDA each run is bracketed by CUDA events on the device's stream (host work inside ``fn`` that
    blocks, such as a count read back, is part of the time, as it is for a user); on the CPU by
    ``perf_counter`` (Warp's CPU launches are synchronous).
    """
    out = None
    with wp.ScopedDevice(device):
        for _ in range(max(0, warmup)):
            out = fn()
        wp.synchronize_device(device)
        times = []
        for _ in range(max(1, repeats)):
            if device.is_cuda:
                start, end = wp.Event(device, enable_timing=True), wp.Event(device, enable_timing=True)
                wp.record_event(start)
                out = fn()
                wp.record_event(end)
                wp.synchronize_event(end)
                times.append(wp.get_event_elapsed_time(start, end) / 1000.0)
            else:
                t0 = time.perf_counter()
                out = fn()
                times.append(time.perf_counter() - t0)
    return out, {"median_s": statistics.median(times), "min_s": min(times), "repeats": len(times), "times_s": times}


def peak_rss_bytes() -> int:
    """This process's peak resident memory in bytes: Linux's VmHWM (``ru_maxrss`` would include the
    parent's peak for a benchmark subprocess, as Linux carries it across fork and exec)."""
    try:
        with open("/proc/self/status") as status:
            for line in status:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    import resource

    return int(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024)


def memory_high_water(device: wp.context.Device) -> int | None:
    """CUDA mempool high-water mark of this process in bytes (None on the CPU)."""
    if device.is_cuda:
        try:
            return int(wp.get_mempool_used_mem_high(device))
        except (RuntimeError, ValueError):
            return None
    return None


# -- image quality ------------------------------------------------------------------------------------

class DeviceQuality:
    """Scores renders against the views of one light field on the render device (``froxwarp.metrics.WarpSSIM``).

    SSIM and PSNR as :mod:`froxwarp.metrics` defines them (data range 1, the render clipped to [0, 1]),
    computed where the render lives: a GPU scores a full-size view in milliseconds, where the host path
    would first copy it back. References are uploaded once per camera.

    Args:
        lightfield: the reference (uint8 colour; frame 0).
        device: the Warp device renders live on.
        use_masks: exclude reference pixels without a valid depth (as ``froxwarp.metrics`` with a mask);
            applied only to views that have such pixels.
    """

    def __init__(self, lightfield, device: wp.context.Device, *, use_masks: bool = True):
        from froxwarp.metrics import WarpSSIM

        if lightfield.color.dtype != np.uint8:
            raise ValueError("DeviceQuality needs an 8-bit light field")
        self.lightfield = lightfield
        self.device = device
        self.use_masks = use_masks
        shape = (lightfield.height, lightfield.width, 3)
        self._quality = WarpSSIM(shape, device=device, data_range=1.0)
        self._render = wp.empty(shape, dtype=wp.float64, device=device)
        self._reference = wp.empty(shape, dtype=wp.float64, device=device)
        self._refs: dict[int, tuple[wp.array, wp.array | None]] = {}
        #: Largest |SSIM difference| (or relative PSNR difference) against ``froxwarp.metrics`` over the checks.
        self.max_abs_diff_vs_reference: float = 0.0
        self.checked = 0

    def _ref(self, camera: int) -> tuple[wp.array, wp.array | None]:
        if camera not in self._refs:
            lf = self.lightfield
            ref = wp.array(np.ascontiguousarray(lf.color[0, camera]), dtype=wp.vec3ub, device=self.device)
            mask = None
            if self.use_masks:
                valid = lf.depth[0, camera] > 0
                if not valid.all():
                    mask = wp.array(valid.astype(np.uint8), dtype=wp.uint8, device=self.device)
            self._refs[camera] = (ref, mask)
        return self._refs[camera]

    def score(self, color: wp.array, camera: int, *, check: bool = False) -> dict[str, float]:
        """SSIM and PSNR (dB) of a render (``(H, W)`` vec3 Warp array, 0–1) against capture view ``camera``.

        With ``check``, also compute ``froxwarp.metrics`` on the host and record the difference.
        """
        from froxwarp.kernels import ssim as ssim_kernels

        ref, mask = self._ref(camera)
        if color.shape != ref.shape:
            raise ValueError(f"render is {color.shape}, reference view {camera} is {ref.shape}")
        dim = self._render.shape
        wp.launch(ssim_kernels.clipped_unit, dim=dim, inputs=[color], outputs=[self._render], device=self.device)
        wp.launch(ssim_kernels.unit_from_uint8, dim=dim, inputs=[ref], outputs=[self._reference], device=self.device)
        score = self._quality.score(self._reference, self._render, mask=mask)
        out = {"ssim": score.ssim, "psnr": score.psnr}
        if check:
            from froxwarp import metrics

            a = np.clip(color.numpy(), 0.0, 1.0)
            b = self.lightfield.color_float(0, camera)
            m = mask.numpy().astype(bool) if mask is not None else None
            ref_ssim = metrics.ssim(b, a, mask=m)
            ref_psnr = metrics.psnr(b, a, mask=m)
            diff = abs(ref_ssim - score.ssim)
            if np.isfinite(ref_psnr) and np.isfinite(score.psnr):
                diff = max(diff, abs(ref_psnr - score.psnr) / max(1.0, abs(ref_psnr)))
            self.max_abs_diff_vs_reference = max(self.max_abs_diff_vs_reference, diff)
            self.checked += 1
            out["reference_ssim"] = ref_ssim
        return out


def summarise_quality(rows: Sequence[dict[str, float]]) -> dict[str, float]:
    """Mean / min SSIM and PSNR over views (PSNR mean over finite values)."""
    if not rows:
        return {"views": 0}
    ssim = [r["ssim"] for r in rows]
    psnr = [r["psnr"] for r in rows]
    finite = [p for p in psnr if math.isfinite(p)]
    return {
        "views": len(rows),
        "ssim_mean": float(np.mean(ssim)), "ssim_min": float(np.min(ssim)),
        "psnr_mean": float(np.mean(finite)) if finite else float("inf"),
        "psnr_min": float(np.min(psnr)),
    }


# -- formatting ----------------------------------------------------------------------------------------

def fit_exponent(x: Sequence[float], y: Sequence[float]) -> float | None:
    """Least-squares slope of log y against log x (the exponent b of y ∝ x^b); None with < 2 points."""
    pts = [(a, b) for a, b in zip(x, y) if a and b and a > 0 and b > 0 and math.isfinite(a) and math.isfinite(b)]
    if len({a for a, _ in pts}) < 2:
        return None
    xs, ys = np.log([a for a, _ in pts]), np.log([b for _, b in pts])
    return float(np.polyfit(xs, ys, 1)[0])


def fmt(value: Any, digits: int = 3) -> str:
    """Compact number formatting for tables (None/NaN → '–')."""
    if value is None:
        return "–"
    if isinstance(value, (int, np.integer)):
        return f"{int(value):,}"
    try:
        v = float(value)
    except (TypeError, ValueError):
        return str(value)
    if math.isnan(v):
        return "–"
    if math.isinf(v):
        return "∞"
    return f"{v:.{digits}f}"


def md_table(header: Sequence[str], rows: Sequence[Sequence[Any]]) -> list[str]:
    """A markdown table as a list of lines."""
    out = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    out += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return out


# -- one frame, shared by the NeRF and gsplat comparisons ----------------------------------------------

#: Default scene size of the frame comparisons: the paper's classroom capture on CUDA, a tiny one on CPU.
FRAME_SIZES = {"cuda": "4x4x1920x1200", "cpu": "4x4x48x30"}


class FrameContext:
    """The classroom light field, its froxel fields and one target view, for the frame comparisons.

    The target is the array's reference camera (centre of the array, mean intrinsics, same resolution as
    the capture): for an even array it is a novel view, not one of the capture cameras. Fields: the full
    native field, and its ``median-lambertian`` (paper τσ = 2, τz = 4) and ``mean-all`` reductions.
    froxwarp's render times (:meth:`froxwarp_times`) are measured once per context, so NeRF and gsplat
    ratios made in one process divide by the same numbers.
    """

    def __init__(self, device, lightfield, size: str, scene: str, timings: dict[str, Any]):
        import froxwarp as fw
        from froxwarp.classification import classify
        from froxwarp.reduction import reduce

        self.device = device
        self.lightfield = lightfield
        self.size = size
        self.scene = scene
        self.target = lightfield.cameras.reference
        self.timings = dict(timings)
        from froxwarp.transform import upload

        t0 = time.perf_counter()
        full = fw.froxelize(upload(lightfield, device))
        wp.synchronize_device(device)
        self.timings["upload_and_froxelize_s"] = time.perf_counter() - t0
        cls = classify(full, assign=False)
        self.fields = {
            "full": full,
            "median-lambertian": reduce(full, "median-lambertian", classification=cls),
            "mean-all": reduce(full, "mean-all"),
        }
        self._froxwarp: dict[str, dict[str, Any]] | None = None

    @classmethod
    def create(cls, device_name: str, size: str | None = None, scene: str = "classroom") -> FrameContext:
        device = device_of(device_name)
        size = size or FRAME_SIZES["cuda" if device.is_cuda else "cpu"]
        rows, cols, w, h = parse_size(size)
        lf, scene_s = load_scene(scene, rows, cols, w, h, cache=None if device.is_cpu else False)
        return cls(device, lf, size, scene, {"scene_s": scene_s})

    def describe(self) -> dict[str, Any]:
        t = self.target
        return {
            "scene": self.scene, "size": self.size, "width": t.width, "height": t.height,
            "pixels": t.width * t.height,
            "target": {"position": t.position.tolist(), "fx": t.fx, "fy": t.fy, "cx": t.cx, "cy": t.cy},
            "describe": (f"{self.scene} {self.size}, target = the array's reference camera (centre, a novel view "
                         f"for an even array) at {t.width}×{t.height}"),
            "fields": {k: {"froxels": f.num_froxels, "rays": f.num_rays} for k, f in self.fields.items()},
            "timings": self.timings,
        }

    def froxwarp_times(self, repeats: int | None = None) -> dict[str, dict[str, Any]]:
        """Median render time of the target for each field (default options; for the full field also
        ``mode="froxels"``, one splat per froxel), after a warm-up."""
        if self._froxwarp is not None:
            return self._froxwarp
        from froxwarp.rendering import Renderer

        repeats = repeats or (20 if self.device.is_cuda else 3)
        out: dict[str, dict[str, Any]] = {}
        variants = [(name, name, {}) for name in self.fields] + [("full, one splat per froxel", "full",
                                                                   {"mode": "froxels"})]
        for label, name, opts in variants:
            field = self.fields[name]
            renderer = Renderer(field)
            res, stats = timed(lambda: renderer.render(self.target, **opts), self.device, repeats=repeats, warmup=2)
            out[label] = {**stats, "froxels": field.num_froxels, "rays": field.num_rays, "options": opts,
                          "coverage": res.coverage}
            print(f"  froxwarp {label:>28}: {stats['median_s'] * 1e3:9.2f} ms ({field.num_froxels:,} froxels, "
                  f"{field.num_rays:,} rays)", flush=True)
        self._froxwarp = out
        return out


def write_plotted(
    suite: str,
    result: dict[str, Any],
    device_name: str,
    *,
    plot: Callable[[dict[str, Any], str], list[str]],
    markdown: Callable[[dict[str, Any], dict, list[str]], str],
    name: str | None = None,
) -> None:
    """Write ``<name>.json``, ``<name>.md`` and the suite's plots (default name ``<suite>_<cpu|cuda>``).

    ``plot(result, stem)`` returns the plot files it wrote; ``markdown(result, machine_info, plots)`` the
    summary text. The machine description goes into the JSON and ``result["device_label"]``.
    """
    from benchmarks.common import RESULTS, machine, write_result

    device = device_of(device_name)
    info = machine(str(device))
    result["device_label"] = info.get("gpu", "").split(",")[0] or info["cpu"]
    name = name or f"{suite}_{'cuda' if device.is_cuda else 'cpu'}"
    RESULTS.mkdir(parents=True, exist_ok=True)
    plots = plot(result, str(RESULTS / name))
    jp, mp = write_result(name, {"machine": info, **result, "plots": [p.split("/")[-1] for p in plots]},
                          markdown(result, info, plots))
    print(f"wrote {jp}, {mp}" + "".join(f", {p}" for p in plots))


def write_frame_result(name: str, ctx: FrameContext, result: dict, markdown: Callable[[dict, dict, dict], str]) -> int:
    """Write ``results/<name>_<cpu|cuda>.{json,md}`` of a frame comparison (NeRF, gsplat) and say where."""
    from benchmarks.common import machine, write_result

    info = machine(str(ctx.device))
    tag = "cuda" if ctx.device.is_cuda else "cpu"
    jp, mp = write_result(f"{name}_{tag}", {"machine": info, "frame": ctx.describe(), **result},
                          markdown(result, info, ctx.describe()))
    print(f"wrote {jp} and {mp}")
    return 0
