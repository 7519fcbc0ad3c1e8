"""Depth from the light field's colour (issue 24): HCI scores, baselines, ablation, downstream, speed.

On scenes with true depth — the pyrender classroom, the Cycles lab scene (``benchmarks/blender_lab.py``)
and the HCI-layout Blender scenes of :mod:`froxwarp.capture.hci_scenes` (textured, textureless,
repeated_thin, specular) — :func:`froxwarp.estimate_depth` is scored as the HCI 4D light-field
benchmark's toolkit scores a submission (:mod:`froxwarp.depth_metrics`: disparity in pixels between
adjacent views, BadPix(0.07 / 0.03 / 0.01) in %, MSE × 100, a 15 px border left out; a NaN estimate
counts as bad): on the centre view and as the mean over all views, over the whole image and per region
(edges = within 2 px of a true depth discontinuity, non-edges, and the object kinds of the labels:
textured, textureless, repeated, thin, specular, glass; the classroom's diffuse / specular / emissive).

* **Baselines in the same run**: OpenCV's StereoSGBM (``opencv-python-headless``, one thread) on the
  centre view and its right neighbour in the centre row (disparity → depth; its disparity search range
  is set from the true depth, a favour to the baseline), scored on the centre view; and the plain
  one-pixel plane sweep :meth:`DepthOptions.plain() <froxwarp.depth_estimation.DepthOptions.plain>`.
* **Ablation**: the full estimator, then each part off (``occlusion=False``, ``aggregation="box"`` and
  ``"none"``, ``refine="parabola"`` and ``False`` (none), ``consistency=False``, ``exposure=False``, the noise
  pre-filter ``smooth_sigma=0``) and the view sets
  ``views="cross"`` / ``"sub3"`` (the full method uses ``"all"``), with the seconds of each.
* **Downstream, against the true depth**: froxels, invalid rays, classification agreement (per ray: the
  class of its froxel with estimated depth against the class of its froxel with true depth; rules
  ``paper`` and ``aware``), rays kept by ``median-lambertian`` reduction, and leave-one-out PSNR / SSIM
  of held-out cameras. Leave-one-out is honest: the held-out camera's image takes no part in the
  estimate (depth is estimated from the other cameras, froxelized, and the held-out pose rendered and
  scored against its true image on its valid true-depth pixels).
* **Speed**: seconds of ``estimate_depth`` (all views, all frames; wall clock around the call, the
  device synchronised, after a warm-up call) on synthetic analytic light fields — HCI-like
  (:func:`benchmarks.common.hci_like_lightfield`) for square ``RxCxSxS`` sizes with ``R = C = 9``,
  the slanted plane (:func:`benchmarks.common.slanted_plane_lightfield`) otherwise. Warp's CPU backend
  runs every launch on one core of the calling thread, so CPU seconds are one-core seconds
  (``cpu_seconds / wall_seconds`` of the process is recorded to show it).

Rendering the Blender scenes needs ``bpy`` (in this interpreter or ``$FROXWARP_BPY_PYTHON``, see
:mod:`froxwarp.capture.hci_scenes`); renders are cached, and a scene that cannot be rendered is skipped
with the reason in the results. Usage::

    python -m benchmarks.depth_estimation                          # CPU → results/depth_estimation_cpu.{json,md}
    python -m benchmarks.depth_estimation --device cuda            # GPU: also the 9x9x512² / 4x4x1920x1200 speed
    python -m benchmarks.depth_estimation --speed-only --speed-sizes 9x9x512x512 --speed-views all
    python -m benchmarks.depth_estimation --quick                  # tiny smoke run (classroom only)
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import warp as wp

import froxwarp as fw
from benchmarks import common
from benchmarks.harness import device_of, fmt, md_table, parse_size
from froxwarp.depth_estimation import DepthOptions, estimate_depth
from froxwarp.depth_metrics import BADPIX_THRESHOLDS, BOUNDARY_PX, disparity_scores
from froxwarp.evaluate import central_camera, score_view

wp.config.log_level = 30

__all__ = ["ABLATION", "Scene", "load_scenes", "sgbm_depth", "score_depth", "main"]

ALL_SCENES = ("classroom", "lab", "textured", "textureless", "repeated_thin", "specular")
HCI_SCENES = ("textured", "textureless", "repeated_thin", "specular")
#: (name, DepthOptions overrides of the full method) of the ablation table; "full" is the default method.
ABLATION = (
    ("full", {}),
    ("occlusion off", {"occlusion": False}),
    ("aggregation box", {"aggregation": "box"}),
    ("aggregation none", {"aggregation": "none"}),
    ("refine parabola", {"refine": "parabola"}),
    ("refine off", {"refine": False}),
    ("consistency off", {"consistency": False}),
    ("exposure off", {"exposure": False}),
    ("pre-filter off", {"smooth_sigma": 0.0}),
    ("views cross", {"views": "cross"}),
    ("views sub3", {"views": "sub3"}),
)
#: The methods of the accuracy and per-region tables, in order.
METHODS = ("full", "plain", "sgbm")
#: Default sizes (rows x cols x width x height) per device.
DEFAULTS = {
    "classroom": "5x5x160x100",
    "lab": "4x4x200x125",
    "hci": "5x5x128x128",
    "speed": {"cpu": "9x9x128x128,4x4x240x150", "cuda": "9x9x512x512,4x4x1920x1200"},
    "speed_views": {"cpu": "cross,sub3", "cuda": "all,cross,sub3"},
}
CLASSROOM_ALIAS = {"glossy": "specular", "metal": "specular"}  # diffuse / emissive stay as they are


# -- scenes ----------------------------------------------------------------------------------------------

@dataclass
class Scene:
    """A light field with true depth and what the benchmark knows about it."""
    name: str
    lightfield: fw.LightField
    source: str
    labels: np.ndarray | None = None
    kinds: dict = field(default_factory=dict)
    alias: dict | None = None
    load_seconds: float = 0.0
    render_seconds: float | None = None

    def regions(self) -> dict[str, np.ndarray]:
        from froxwarp.capture.hci_scenes import region_masks

        return region_masks(self.lightfield, self.labels, self.kinds, alias=self.alias)


def _dims(text: str) -> tuple[int, int, int, int]:
    return parse_size(text)


def load_classroom(size: str) -> Scene:
    from froxwarp.scenes import render_classroom

    rows, cols, w, h = _dims(size)
    t0 = time.perf_counter()
    sr = render_classroom(rows=rows, cols=cols, width=w, height=h, progress=False)
    kinds = {int(i): m.kind for i, m in sr.materials.items()}
    return Scene("classroom", sr.lightfield, f"pyrender classroom {size}", labels=np.asarray(sr.material_ids),
                 kinds=kinds, alias=CLASSROOM_ALIAS, load_seconds=time.perf_counter() - t0)


def load_lab(size: str, variant: str) -> Scene:
    from benchmarks.blender_lab import lab_folder
    from froxwarp.io import read_capture

    rows, cols, w, h = _dims(size)
    t0 = time.perf_counter()
    folder = lab_folder(variant, rows=rows, cols=cols, width=w, height=h)
    lf = read_capture(folder)
    meta = json.loads((Path(folder) / "cameras.json").read_text())["generator"]
    kinds = {int(k): v["kind"] for k, v in meta["materials"].items()}
    return Scene("lab", lf, f"Cycles lab scene {size}, variant {variant}", labels=lf.labels, kinds=kinds,
                 load_seconds=time.perf_counter() - t0, render_seconds=meta.get("seconds"))


def load_hci(name: str, size: str, samples: int) -> Scene:
    from froxwarp.capture.hci_scenes import load_hci_scene

    rows, cols, w, h = _dims(size)
    if w != h:
        raise ValueError(f"HCI scenes are square: {size}")
    t0 = time.perf_counter()
    s = load_hci_scene(name, rows=rows, cols=cols, size=w, samples=samples)
    return Scene(name, s.lightfield, f"HCI-layout Cycles scene {size}, {samples} spp", labels=s.labels, kinds=s.kinds,
                 load_seconds=time.perf_counter() - t0, render_seconds=s.render_seconds)


def load_scenes(names, args) -> tuple[list[Scene], dict[str, str]]:
    """The scenes that load, and ``{scene: reason}`` for those that could not be made here."""
    scenes, skipped = [], {}
    for name in names:
        try:
            if name == "classroom":
                scenes.append(load_classroom(args.classroom))
            elif name == "lab":
                scenes.append(load_lab(args.lab, args.lab_variant))
            else:
                scenes.append(load_hci(name, args.hci, args.hci_samples))
        except Exception as exc:  # noqa: BLE001 — a scene this machine cannot make is reported, not fatal
            skipped[name] = f"{type(exc).__name__}: {exc}".splitlines()[0][:300]
            print(f"[depth] {name}: skipped ({skipped[name]})", file=sys.stderr, flush=True)
    return scenes, skipped


# -- scores ----------------------------------------------------------------------------------------------

def _pitch(cams) -> float:
    return float(cams.spacing[0])


def score_depth(depth: np.ndarray, scene: Scene, masks: dict[str, np.ndarray], *, views: bool = True) -> dict:
    """HCI scores of estimated depth ``depth`` ((N, H, W) metres, or (H, W) of the centre view only).

    Returns ``{"centre": {region: scores}, "views_mean": {region: mean of the per-view scores}}``; region
    ``all`` is the whole image (background included), the others the masks.
    """
    lf, cams = scene.lightfield, scene.lightfield.cameras
    c = central_camera(cams)
    truth = lf.depth[0]
    pitch = _pitch(cams)
    regions = {"all": None, **{k: v[0] for k, v in masks.items()}}

    def one(est, k):
        out = {}
        for name, m in regions.items():
            if m is not None and not m[k].any():
                continue
            out[name] = disparity_scores(est, truth[k], focal_px=float(cams.fx[k]), pitch_m=pitch,
                                         mask=None if m is None else m[k])
        return out

    centre_depth = depth if depth.ndim == 2 else depth[c]
    res = {"centre": one(centre_depth, c)}
    if views and depth.ndim == 3:
        per_view = [one(depth[k], k) for k in range(cams.num_cameras)]
        mean = {}
        for name in regions:
            rows = [v[name] for v in per_view if name in v and v[name]["pixels"] > 0]
            if rows:
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore", RuntimeWarning)  # a score NaN in every view (no estimate)
                    mean[name] = {key: float(np.nanmean([r[key] for r in rows])) for key in rows[0]}
                mean[name]["views"] = len(rows)
        res["views_mean"] = mean
    return res


def _display_u8(lf: fw.LightField, k: int) -> np.ndarray:
    """View ``k`` of frame 0 as 8-bit display sRGB (what an 8-bit matcher sees)."""
    img = lf.color[0, k]
    if img.dtype == np.uint8 and lf.color_encoding != "linear":
        return np.ascontiguousarray(img)
    from froxwarp.color import srgb_encode

    f = lf.color_float(0, k)
    if lf.color_encoding == "linear":
        f = srgb_encode(np.clip(f, 0.0, None))
    return np.rint(np.clip(f, 0.0, 1.0) * 255.0).astype(np.uint8)


def sgbm_depth(lf: fw.LightField, *, block: int = 5, threads: int = 1) -> tuple[np.ndarray, dict]:
    """OpenCV StereoSGBM depth of the centre view from its neighbour in the centre row.

    The left image is the centre view, the right its right neighbour (or, in the last column, the left
    neighbour with both images mirrored). A disparity ``d`` (u_left − u_right) is depth
    ``f·Δ / (d − (cx_l − cx_r))`` (shifted sensors included); ``d`` ≤ the sensor-shift term is
    infinitely far; pixels SGBM marks invalid are NaN. The disparity search range covers the true
    depth's range (± 2 px).
    """
    import cv2

    cv2.setNumThreads(int(threads))
    cams = lf.cameras
    c = central_camera(cams)
    r, col = cams.row_col(c)
    mirror = col + 1 >= cams.cols
    other = cams.index(r, col - 1 if mirror else col + 1)
    left, right = _display_u8(lf, c), _display_u8(lf, other)
    if mirror:
        left, right = left[:, ::-1].copy(), right[:, ::-1].copy()
    f = float(cams.fx[c])
    delta = abs(float(cams.positions[other, 0] - cams.positions[c, 0]))
    shift = float(cams.cx[c] - cams.cx[other]) * (-1.0 if mirror else 1.0)  # d = f·Δ/z + shift
    truth = lf.depth[0, c].astype(np.float64)
    ok = truth > 0
    with np.errstate(divide="ignore"):
        d_true = f * delta / truth[ok] + shift
    lo = int(math.floor(float(d_true.min()))) - 2
    hi = int(math.ceil(float(d_true.max()))) + 2
    num = 16 * int(math.ceil(max(16, hi - lo) / 16))
    p = 3 * block * block
    matcher = cv2.StereoSGBM_create(minDisparity=lo, numDisparities=num, blockSize=block, P1=8 * p, P2=32 * p,
                                    disp12MaxDiff=1, uniquenessRatio=10, speckleWindowSize=50, speckleRange=2,
                                    mode=cv2.STEREO_SGBM_MODE_HH)
    t0 = time.perf_counter()
    disp16 = matcher.compute(left, right)
    seconds = time.perf_counter() - t0
    disp = disp16.astype(np.float64) / 16.0
    if mirror:
        disp = disp[:, ::-1]
    invalid = disp16[:, ::-1] < lo * 16 if mirror else disp16 < lo * 16
    inv_z = (disp - shift) / (f * delta)
    with np.errstate(divide="ignore"):
        depth = np.where(inv_z > 0, 1.0 / np.where(inv_z > 0, inv_z, 1.0), np.inf)
    depth[invalid] = np.nan
    info = {"pair": [int(c), int(other)], "min_disparity": lo, "num_disparities": num, "block": block,
            "mode": "HH", "threads": threads, "seconds": seconds, "opencv": cv2.__version__,
            "nan_fraction": float(np.mean(invalid))}
    return depth.astype(np.float32), info


def _estimate(lf: fw.LightField, device, options: DepthOptions) -> tuple[Any, dict]:
    """``estimate_depth`` of ``lf`` without its depth; the estimate and a small record (warnings kept)."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        t0, cpu0 = time.perf_counter(), time.process_time()
        est = estimate_depth(lf.without_depth(), device=device, options=options)
        wall, cpu = time.perf_counter() - t0, time.process_time() - cpu0
    info = est.info
    rec = {"seconds": info["seconds"], "wall_seconds": wall, "cpu_seconds": cpu, "num_slices": info["sweep"]["num_slices"],
           "depth_range_m": info["depth_range_m"], "nan_fraction": info["nan_fraction"],
           "views_per_camera": float(np.mean(info["views_per_camera"])),
           "warnings": sorted({str(w.message) for w in caught})}
    return est, rec


# -- downstream ------------------------------------------------------------------------------------------

def _field_stats(lf: fw.LightField, grid, device, truth_classes: dict | None) -> tuple[dict, dict]:
    from benchmarks.depth_noise import balanced_accuracy, ray_class_image
    from froxwarp.classification import classify
    from froxwarp.reduction import reduce

    field = fw.froxelize(lf, grid, device=device)
    out = {"froxels": field.num_froxels, "rays": field.num_rays, "invalid_rays": field.num_invalid_rays,
           "invalid_percent": 100.0 * field.num_invalid_rays / max(1, lf.num_rays)}
    classes = {}
    for method in ("paper", "aware"):
        c = classify(field, method=method, assign=False)
        classes[method] = ray_class_image(field, c.numpy())
        red = reduce(field, "median-lambertian", classification=c)
        out[f"kept_percent_{method}"] = 100.0 * red.info["reduction"]["kept_fraction_of_capture"]
        if truth_classes is not None:
            out[f"agreement_{method}"] = balanced_accuracy(truth_classes[method], classes[method])
    return out, classes


def holdout_cameras(cams, count: int) -> list[int]:
    """The centre camera, a corner and the middle of the first column (in that order), ``count`` of them."""
    picks = [central_camera(cams), 0, cams.index(cams.rows // 2, 0)]
    out = []
    for k in picks:
        if k not in out:
            out.append(int(k))
    return out[:max(0, count)]


def leave_one_out(scene: Scene, holdouts: list[int], device, methods: dict[str, DepthOptions | None]) -> dict:
    """``{method: {"views": [...], "psnr", "ssim"}}``; method None = the true depth."""
    from froxwarp.rendering import render

    lf = scene.lightfield
    out = {m: {"views": []} for m in methods}
    for k in holdouts:
        rest = lf.without_camera(k)
        grid = fw.FroxelGrid.from_cameras(rest.cameras)
        color, depth = lf.view(k)
        for name, opts in methods.items():
            if opts is None:
                used, secs = rest, 0.0
            else:
                est, rec = _estimate(rest, device, opts)
                used, secs = est.lightfield, rec["seconds"]
            f = fw.froxelize(used, grid, device=device)
            s = score_view(render(f, lf.cameras[k]), color, depth, camera=k)
            out[name]["views"].append({"camera": k, "psnr": s.psnr, "ssim": s.ssim, "coverage": s.coverage,
                                       "estimate_seconds": secs})
    for name, row in out.items():
        row["psnr"] = float(np.mean([v["psnr"] for v in row["views"]])) if row["views"] else float("nan")
        row["ssim"] = float(np.mean([v["ssim"] for v in row["views"]])) if row["views"] else float("nan")
    return out


# -- one scene -------------------------------------------------------------------------------------------

def run_scene(scene: Scene, device, args) -> dict:
    lf, cams = scene.lightfield, scene.lightfield.cameras
    masks = scene.regions()
    c = central_camera(cams)
    truth = lf.depth[0]
    fin = np.isfinite(truth) & (truth > 0)
    disp = float(cams.fx[c]) * _pitch(cams) / truth[fin]
    row: dict[str, Any] = {
        "scene": scene.name, "source": scene.source, "rows": cams.rows, "cols": cams.cols, "width": lf.width,
        "height": lf.height, "rays": lf.num_rays, "centre_camera": c, "color_encoding": lf.color_encoding,
        "background_percent": 100.0 * float(np.mean(np.isinf(truth))),
        "adjacent_disparity_px": [float(disp.min()), float(disp.max())] if disp.size else None,
        "load_seconds": scene.load_seconds, "render_seconds": scene.render_seconds,
        "region_pixels_centre": {k: int(v[0, c].sum()) for k, v in masks.items()},
    }
    say = lambda msg: print(f"[depth] {scene.name}: {msg}", flush=True)  # noqa: E731
    # accuracy: full, plain, SGBM
    est_full, rec_full = _estimate(lf, device, DepthOptions())
    est_plain, rec_plain = _estimate(lf, device, DepthOptions.plain())
    methods = {
        "full": {**rec_full, "scores": score_depth(est_full.depth[0], scene, masks)},
        "plain": {**rec_plain, "scores": score_depth(est_plain.depth[0], scene, masks)},
    }
    try:
        sg_depth, sg_info = sgbm_depth(lf)
        methods["sgbm"] = {**sg_info, "scores": score_depth(sg_depth, scene, masks, views=False)}
    except ImportError as exc:  # no OpenCV on this machine: the table says so
        methods["sgbm"] = {"skipped": f"{type(exc).__name__}: {exc}", "seconds": None, "scores": {"centre": {}}}
    row["methods"] = methods
    for m in METHODS:
        s = methods[m]["scores"]["centre"].get("all")
        if s is None:
            say(f"{m:>6}: skipped ({methods[m].get('skipped')})")
            continue
        say(f"{m:>6}: centre BadPix(0.07) {s['badpix_0.07']:.1f} %, MSE×100 {s['mse_x100']:.2f}, "
            f"{methods[m]['seconds']:.2f} s")
    # ablation
    if args.ablation:
        abl = []
        for name, overrides in ABLATION:
            if name == "full":
                est, rec = est_full, rec_full
            else:
                est, rec = _estimate(lf, device, DepthOptions(**overrides))
            sc = score_depth(est.depth[0], scene, {"edges": masks["edges"]})
            abl.append({"variant": name, "overrides": overrides, **rec, "scores": sc})
            say(f"ablation {name:>17}: BadPix(0.07) {sc['centre']['all']['badpix_0.07']:.1f} %, {rec['seconds']:.2f} s")
        abl.append({"variant": "plain", "overrides": "DepthOptions.plain()", **rec_plain,
                    "scores": score_depth(est_plain.depth[0], scene, {"edges": masks["edges"]})})
        row["ablation"] = abl
    # downstream
    if args.downstream:
        grid = fw.FroxelGrid.from_cameras(cams)
        true_stats, true_classes = _field_stats(lf, grid, device, None)
        down = {"true": true_stats}
        for name, est in (("full", est_full), ("plain", est_plain)):
            down[name], _ = _field_stats(est.lightfield, grid, device, true_classes)
        holdouts = holdout_cameras(cams, args.loo)
        if holdouts:
            loo = leave_one_out(scene, holdouts, device, {"true": None, "full": DepthOptions(),
                                                           "plain": DepthOptions.plain()})
            for name in down:
                down[name]["loo"] = loo[name]
        row["downstream"] = {"holdouts": holdouts, "by_depth": down}
        say("downstream: " + ", ".join(
            f"{k} {v['froxels']:,} froxels" + (f" LOO {v['loo']['psnr']:.2f} dB" if "loo" in v else "")
            for k, v in down.items()))
    return row


# -- speed -----------------------------------------------------------------------------------------------

def speed_lightfield(size: str) -> fw.LightField:
    rows, cols, w, h = _dims(size)
    if rows == cols == 9 and w == h:
        return common.hci_like_lightfield(rows, cols, w)
    return common.slanted_plane_lightfield(rows, cols, w, h)


#: Warp arrays hold at most 2^31 − 1 elements: a cost volume of more cells fails (see ``run_speed``).
_MAX_CELLS = 2**31 - 1


def run_speed(sizes: list[str], views: list[str], device, repeats: int, max_batch: int | None = None,
              partial: Path | None = None) -> list[dict]:
    """Seconds of ``estimate_depth`` per size and view set. The warm-up call (kernel compilation) is the
    same size on CUDA (also the memory pool's first allocations) and a 3×3 × 32² one on the CPU, where a
    call at the big sizes takes minutes."""
    out = []
    tiny = common.slanted_plane_lightfield(3, 3, 32, 32).without_depth()
    for size in sizes:
        lf = speed_lightfield(size)
        bare = lf.without_depth()
        # estimate_depth sizes its batch by free memory only; on a large card a batch of cost volumes can
        # exceed a Warp array's 2^31 − 1 elements (measured on an H200: 4.6 G cells at 9x9x512²): cap it here
        cap = max(1, _MAX_CELLS // (lf.height * lf.width * DepthOptions().max_slices))
        batch = min(max_batch, cap) if max_batch else cap
        for v in views:
            opts = DepthOptions(views=v, max_batch=batch)
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                t0 = time.perf_counter()
                warm = estimate_depth(bare if device.is_cuda else tiny, device=device, options=opts)  # compiles
                warm_s = time.perf_counter() - t0
                walls, secs = [], []
                cpu0 = time.process_time()
                for _ in range(max(1, repeats)):
                    t0 = time.perf_counter()
                    est = estimate_depth(bare, device=device, options=opts)
                    walls.append(time.perf_counter() - t0)
                    secs.append(est.info["seconds"])
                cpu_s = time.process_time() - cpu0
            k = est.info["sweep"]["num_slices"]
            vpc = float(np.mean(est.info["views_per_camera"]))
            med = float(np.median(walls))
            cells = lf.num_cameras * lf.height * lf.width * k
            rec = {"size": size, "views": v, "content": lf.name, "repeats": len(walls), "wall_s": walls,
                   "median_wall_s": med, "median_estimate_s": float(np.median(secs)), "first_call_s": warm_s,
                   "warmup": "same size" if device.is_cuda else "3x3x32x32", "max_batch": batch, "num_slices": k,
                   "views_per_camera": vpc, "cost_cells": cells,
                   "view_samples_per_s": cells * vpc / med, "cpu_over_wall": cpu_s / max(1e-9, sum(walls)),
                   "nan_fraction": est.info["nan_fraction"]}
            del warm
            scores = disparity_scores(est.depth[0, central_camera(lf.cameras)],
                                      lf.depth[0, central_camera(lf.cameras)], focal_px=float(lf.cameras.fx[0]),
                                      pitch_m=_pitch(lf.cameras), boundary=min(BOUNDARY_PX, lf.height // 8))
            rec["centre_badpix_0.07"] = scores["badpix_0.07"]
            out.append(rec)
            if partial is not None:  # what a run cut short by a time limit has measured so far
                partial.parent.mkdir(parents=True, exist_ok=True)
                partial.write_text(json.dumps(out, indent=2, default=float) + "\n")
            print(f"[depth] speed {size} views={v}: {med:.3f} s (median of {len(walls)}; {k} slices, "
                  f"{vpc:.0f} views per camera; warm-up {warm_s:.1f} s)", flush=True)
    return out


# -- report ----------------------------------------------------------------------------------------------

def _b(s: dict | None, key: str, digits: int = 1) -> str:
    return fmt(None if not s else s.get(key), digits)


def markdown(p: dict) -> str:
    m = p["machine"]
    dev = m.get("gpu", "").split(",")[0] or m["cpu"]
    lines = [f"# Depth from the light field's colour (issue 24) — {p['device_kind']}", "",
             f"`{p['command']}` — {p['date']}, commit {m.get('commit')}, device {m['device']} ({dev}; CPU {m['cpu']}, "
             f"{m['cpu_count']} CPU threads" + ("; Warp's CPU backend runs each launch on one core" if
                                               p["device_kind"] == "cpu" else "") + f"), Warp {m['warp']}, "
             f"OpenCV {p.get('opencv', '–')}. Whole run {p['seconds']:.0f} s.", ""]
    if p.get("provenance"):
        lines += [f"Provenance: {p['provenance']}.", ""]
    if p.get("scenes"):
        lines += ["Scores as the HCI 4D benchmark's toolkit computes them (`froxwarp.depth_metrics`): disparity "
                  "error in pixels between adjacent views, BadPix(t) = % of pixels with |error| > t (a NaN estimate "
                  f"counts as bad), MSE × 100, a {BOUNDARY_PX} px border left out. *Centre*: the central camera; "
                  "*views*: the mean of the per-view scores over all cameras. `full` = `DepthOptions()`, `plain` = "
                  "`DepthOptions.plain()` (one-pixel plane sweep), `sgbm` = OpenCV StereoSGBM on the centre view and "
                  "its right neighbour (search range from the true depth). Seconds: `estimate_depth` for all views "
                  "(full, plain), one pair (sgbm).", ""]
    if p.get("skipped"):
        lines += ["Skipped scenes: " + "; ".join(f"**{k}** ({v})" for k, v in p["skipped"].items()), ""]
    scenes = p.get("scenes", [])
    if scenes:
        lines += ["## Scenes", ""]
        lines += md_table(["scene", "source", "array", "size", "rays", "background %", "adjacent disparity px",
                           "render s"],
                          [[s["scene"], s["source"], f"{s['rows']}×{s['cols']}", f"{s['width']}×{s['height']}",
                            f"{s['rays']:,}", fmt(s["background_percent"], 1),
                            "–" if not s["adjacent_disparity_px"] else
                            f"{s['adjacent_disparity_px'][0]:.2f}–{s['adjacent_disparity_px'][1]:.2f}",
                            fmt(s["render_seconds"], 0)] for s in scenes])
        lines += ["", "## HCI scores (whole image)", ""]
        t = []
        for s in scenes:
            for meth in METHODS:
                r = s["methods"][meth]
                c = r["scores"]["centre"].get("all")
                v = r["scores"].get("views_mean", {}).get("all")
                t.append([s["scene"], meth, _b(c, "badpix_0.07"), _b(c, "badpix_0.03"), _b(c, "badpix_0.01"),
                          _b(c, "mse_x100", 2), _b(c, "coverage"), _b(c, "median_abs_error_px", 3),
                          _b(v, "badpix_0.07"), _b(v, "badpix_0.03"), _b(v, "badpix_0.01"), _b(v, "mse_x100", 2),
                          fmt(r["seconds"], 3 if meth == "sgbm" else 2)])
        lines += md_table(["scene", "method", "BadPix .07", "BadPix .03", "BadPix .01", "MSE×100", "coverage %",
                           "median |e| px", "views: BadPix .07", ".03", ".01", "MSE×100", "seconds"], t)
        lines += ["", "## Per region (centre view: BadPix(0.07) % / MSE×100; views: mean BadPix(0.07) over all views)", ""]
        t = []
        for s in scenes:
            regions = [r for r in s["methods"]["full"]["scores"]["centre"] if r != "all"]
            for reg in regions:
                cells = [s["scene"], reg, f"{s['region_pixels_centre'].get(reg, 0):,}"]
                for meth in METHODS:
                    c = s["methods"][meth]["scores"]["centre"].get(reg)
                    cells.append(f"{_b(c, 'badpix_0.07')} / {_b(c, 'mse_x100', 2)}")
                for meth in ("full", "plain"):
                    v = s["methods"][meth]["scores"].get("views_mean", {}).get(reg)
                    cells.append(_b(v, "badpix_0.07"))
                t.append(cells)
        lines += md_table(["scene", "region", "centre px", "full", "plain", "sgbm", "views: full", "views: plain"], t)
    abl = [s for s in scenes if "ablation" in s]
    if abl:
        lines += ["", "## Ablation (each part of the full method off; view sets)", "",
                  "Centre view BadPix / MSE; *edges*: BadPix(0.07) within 2 px of a true depth edge (centre); *views*: "
                  "mean BadPix(0.07) over all views; *views/cam*: cameras each reference is matched against; "
                  "*seconds*: wall clock of `estimate_depth` (all views), *CPU s*: this process's CPU seconds in it "
                  "(below the wall time where other work shared the cores).", ""]
        t = []
        for s in abl:
            for a in s["ablation"]:
                c, e = a["scores"]["centre"]["all"], a["scores"]["centre"].get("edges")
                v = a["scores"].get("views_mean", {}).get("all")
                t.append([s["scene"], a["variant"], _b(c, "badpix_0.07"), _b(c, "badpix_0.03"), _b(c, "badpix_0.01"),
                          _b(c, "mse_x100", 2), _b(e, "badpix_0.07"), _b(v, "badpix_0.07"), _b(v, "mse_x100", 2),
                          _b(c, "coverage"), fmt(a["views_per_camera"], 0), a["num_slices"], fmt(a["seconds"], 2),
                          fmt(a.get("cpu_seconds"), 2)])
        lines += md_table(["scene", "variant", "BadPix .07", ".03", ".01", "MSE×100", "edges .07", "views .07",
                           "views MSE×100", "coverage %", "views/cam", "slices", "seconds", "CPU s"], t)
    down = [s for s in scenes if "downstream" in s]
    if down:
        lines += ["", "## Downstream, against the true depth", "",
                  "Froxels of the native raster; *invalid*: rays with NaN depth (not binned); *same class*: share of "
                  "rays (present in both fields, determined) whose froxel has the same class as with true depth, "
                  "*BA*: balanced accuracy of view-dependent (outlier / non-lambertian) rays against the true-depth "
                  "classes; *kept*: median-lambertian rays as % of the capture; *LOO*: leave-one-out of the held-out "
                  "cameras (depth estimated without them), mean PSNR dB / SSIM.", ""]
        t = []
        for s in down:
            d = s["downstream"]
            base = d["by_depth"]["true"].get("loo", {}).get("psnr")
            for name, r in d["by_depth"].items():
                ap, aa = r.get("agreement_paper"), r.get("agreement_aware")
                loo = r.get("loo", {})
                dpsnr = (loo.get("psnr") - base) if (name != "true" and base is not None and loo) else None
                t.append([s["scene"], name, f"{r['froxels']:,}", fmt(r["invalid_percent"], 2),
                          "–" if ap is None else fmt(100 * ap["same_class"], 1),
                          "–" if aa is None else fmt(100 * aa["same_class"], 1),
                          "–" if aa is None else fmt(aa["balanced_accuracy"], 3),
                          fmt(r["kept_percent_paper"], 2), fmt(r["kept_percent_aware"], 2),
                          fmt(loo.get("psnr"), 2), fmt(loo.get("ssim"), 4),
                          "–" if dpsnr is None else f"{dpsnr:+.2f}",
                          ", ".join(map(str, d["holdouts"]))])
        lines += md_table(["scene", "depth", "froxels", "invalid %", "same class % (paper)", "same class % (aware)",
                           "BA aware", "kept % paper", "kept % aware", "LOO PSNR", "LOO SSIM", "Δ PSNR", "held out"], t)
    if p.get("speed"):
        lines += ["", "## Speed", "",
                  "`estimate_depth` of every view (one frame), wall seconds around the call (median of the repeats, "
                  "after a warm-up call: the same size on CUDA, 3×3 × 32² on the CPU); synthetic analytic content "
                  "(HCI-like for 9×9 square, slanted plane otherwise). *cpu/wall*: process CPU seconds over wall seconds (1.0 = one core busy). "
                  "*samples/s*: cost-volume cells × matching views per second.", ""]
        t = [[r["size"], r["views"], r["num_slices"], fmt(r["views_per_camera"], 0), fmt(r["median_wall_s"], 3),
              fmt(r["median_estimate_s"], 3), fmt(r["first_call_s"], 1), r["repeats"], fmt(r["cpu_over_wall"], 2),
              f"{r['view_samples_per_s']:.3g}", fmt(r["centre_badpix_0.07"], 1)] for r in p["speed"]]
        lines += md_table(["size", "views", "slices", "views/cam", "seconds", "estimate s (info)", "warm-up s",
                           "repeats", "cpu/wall", "samples/s", "centre BadPix .07"], t)
    if p.get("goals"):
        lines += ["", "## Issue 24 goals, as measured here", ""] + [f"- {g}" for g in p["goals"]]
    return "\n".join(lines)


def goals(p: dict) -> list[str]:
    """Sentences on the issue's goals, every number read from ``p``."""
    out = []
    for s in p.get("scenes", []):
        full = s["methods"]["full"]["scores"]["centre"]
        parts = [f"{reg} {full[reg]['badpix_0.07']:.1f} %" for reg in ("textured", "textureless", "edges", "specular",
                                                                        "glass", "diffuse") if reg in full]
        if parts:
            out.append(f"BadPix(0.07) ≤ 5 % on the centre view — {s['scene']}: " + ", ".join(parts)
                       + f" (all {full['all']['badpix_0.07']:.1f} %).")
    for s in p.get("scenes", []):
        d = s.get("downstream", {}).get("by_depth", {})
        if "loo" in d.get("true", {}) and "loo" in d.get("full", {}):
            gap = d["true"]["loo"]["psnr"] - d["full"]["loo"]["psnr"]
            side = f"{gap:.2f} dB below" if gap >= 0 else f"{-gap:.2f} dB above"
            out.append(f"Leave-one-out PSNR within 1 dB of the true-depth froxels — {s['scene']}: "
                       f"{d['full']['loo']['psnr']:.2f} vs {d['true']['loo']['psnr']:.2f} dB ({side}: "
                       f"{'met' if gap <= 1.0 else 'not met'}).")
    for r in p.get("speed", []):
        target = {("9x9x512x512", "cuda"): 0.1, ("4x4x1920x1200", "cuda"): 0.2, ("9x9x512x512", "cpu"): 30.0}.get(
            (r["size"], p["device_kind"]))
        tail = f" (goal ≤ {target:g} s: {'met' if r['median_wall_s'] <= target else 'not met'})" if target else \
            " (no goal at this size)"
        out.append(f"Speed {r['size']} views={r['views']} on {p['device_kind']}: {r['median_wall_s']:.3f} s{tail}.")
    return out


# -- entry point -----------------------------------------------------------------------------------------

def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--device", default="cpu", help="cpu, cuda or cuda:N")
    ap.add_argument("--scenes", default=",".join(ALL_SCENES), help=f"comma-separated, of {', '.join(ALL_SCENES)}")
    ap.add_argument("--classroom", default=DEFAULTS["classroom"], help="ROWSxCOLSxWxH of the pyrender classroom")
    ap.add_argument("--lab", default=DEFAULTS["lab"], help="ROWSxCOLSxWxH of the Cycles lab scene")
    ap.add_argument("--lab-variant", default="noisy256", help="benchmarks/blender_lab.py variant (default noisy256)")
    ap.add_argument("--hci", default=DEFAULTS["hci"], help="ROWSxCOLSxSxS of the HCI-layout Blender scenes")
    ap.add_argument("--hci-samples", type=int, default=48, help="Cycles samples of the HCI-layout scenes")
    ap.add_argument("--no-ablation", dest="ablation", action="store_false")
    ap.add_argument("--no-downstream", dest="downstream", action="store_false")
    ap.add_argument("--loo", type=int, default=3, help="held-out cameras per scene (centre, corner, edge)")
    ap.add_argument("--speed-sizes", default=None,
                    help="comma-separated ROWSxCOLSxWxH (default: " + "; ".join(f"{k}: {v}" for k, v in
                                                                                DEFAULTS["speed"].items()) + ")")
    ap.add_argument("--speed-views", default=None, help="view sets timed (default: " + "; ".join(
        f"{k}: {v}" for k, v in DEFAULTS["speed_views"].items()) + ")")
    ap.add_argument("--speed-repeats", type=int, default=None, help="timed calls per size (default 3 CPU, 10 CUDA)")
    ap.add_argument("--speed-only", action="store_true", help="only the speed table")
    ap.add_argument("--speed-max-batch", type=int, default=None,
                    help="DepthOptions.max_batch of the speed runs (reference cameras per cost volume; default: "
                         "as many as fit in memory and in a Warp array of 2^31 - 1 cells)")
    ap.add_argument("--no-speed", dest="speed", action="store_false")
    ap.add_argument("--quick", action="store_true", help="tiny smoke run: classroom 3x3x64x40, one holdout, tiny speed")
    ap.add_argument("--name", default=None, help="result name (default depth_estimation[_speed]_<cpu|cuda>)")
    ap.add_argument("--out", default=None, help="results folder (default benchmarks/results)")
    ap.add_argument("--rewrite", action="store_true",
                    help="rewrite the markdown (and goals) of an existing result JSON, --name, without measuring")
    args = ap.parse_args(argv)
    if args.out:
        common.RESULTS = Path(args.out)
    if args.rewrite:
        name = args.name or "depth_estimation_cpu"
        payload = json.loads((common.RESULTS / f"{name}.json").read_text())
        payload["goals"] = goals(payload)
        payload["command"] = payload["command"].strip()
        common.write_result(name, {k: v for k, v in payload.items() if k != "date"}, markdown(payload))
        # keep the measurement's date: write_result stamps a new one
        data = json.loads((common.RESULTS / f"{name}.json").read_text())
        data["date"] = payload["date"]
        (common.RESULTS / f"{name}.json").write_text(json.dumps(data, indent=2, default=float) + "\n")
        print(f"rewrote {common.RESULTS / name}.md")
        return 0
    if args.quick:
        args.scenes, args.classroom, args.loo = "classroom", "3x3x64x40", 1
        args.speed_sizes = args.speed_sizes or "3x3x64x48"
        args.speed_views = args.speed_views or "cross"
        args.speed_repeats = args.speed_repeats or 1
    device = device_of(args.device)
    kind = "cuda" if device.is_cuda else "cpu"
    names = [s.strip() for s in args.scenes.split(",") if s.strip()]
    bad = [s for s in names if s not in ALL_SCENES]
    if bad:
        ap.error(f"--scenes: unknown {bad}; choose from {', '.join(ALL_SCENES)}")
    t_start = time.perf_counter()
    cli = " ".join(argv if argv is not None else sys.argv[1:])
    payload: dict[str, Any] = {"command": ("python -m benchmarks.depth_estimation " + cli).strip(),
                               "device_kind": kind, "machine": common.machine(str(device))}
    if os.environ.get("FROXWARP_COMMIT"):  # depth_gpu.sh: the committed files laid over a device's copy
        payload["provenance"] = (f"the files of commit {os.environ['FROXWARP_COMMIT']} (git archive) laid over this "
                                 f"machine's copy of the working tree, whose git said {payload['machine']['commit']}")
        payload["machine"]["commit"] = os.environ["FROXWARP_COMMIT"]
    try:
        import cv2

        payload["opencv"] = cv2.__version__
    except ImportError:
        payload["opencv"] = None
    if not args.speed_only:
        # kernel compilation (and CUDA's first allocations) outside the timed estimates of the first scene
        tiny = common.slanted_plane_lightfield(3, 3, 32, 32).without_depth()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            for opts in (DepthOptions(), DepthOptions.plain(), DepthOptions(aggregation="box")):
                estimate_depth(tiny, device=device, options=opts)
        scenes, skipped = load_scenes(names, args)
        payload["skipped"] = skipped
        payload["scenes"] = [run_scene(s, device, args) for s in scenes]
        payload["settings"] = {"classroom": args.classroom, "lab": args.lab, "lab_variant": args.lab_variant,
                               "hci": args.hci, "hci_samples": args.hci_samples, "loo": args.loo,
                               "ablation": args.ablation, "downstream": args.downstream}
    if args.speed or args.speed_only:
        sizes = [s for s in (args.speed_sizes or DEFAULTS["speed"][kind]).split(",") if s]
        views = [v for v in (args.speed_views or DEFAULTS["speed_views"][kind]).split(",") if v]
        repeats = args.speed_repeats or (10 if device.is_cuda else 3)
        partial = common.RESULTS / f"{args.name or 'depth_estimation_speed_' + kind}.partial.json"
        payload["speed"] = run_speed(sizes, views, device, repeats, args.speed_max_batch, partial)
        partial.unlink(missing_ok=True)
    payload["seconds"] = time.perf_counter() - t_start
    payload["goals"] = goals(payload)
    import datetime

    payload["date"] = datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")
    name = args.name or f"depth_estimation{'_speed' if args.speed_only else ''}_{kind}"
    jp, mp = common.write_result(name, {k: v for k, v in payload.items() if k != "date"}, markdown(payload))
    print(f"wrote {jp} and {mp} in {payload['seconds']:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
