"""The estimated-depth part of ``froxwarp demo --depth estimate``: depth from the classroom's colour alone,
scored against the scene's true depth and followed downstream (a section of the demo report).

The demo's light field has true (rendered) depth. Here its colour alone goes through
:func:`froxwarp.estimate_depth`, and the estimate is compared with the truth two ways:

* as a depth map: the HCI 4D benchmark's scores (:func:`froxwarp.depth_metrics.disparity_scores`: disparity
  error in pixels between adjacent views, BadPix 0.07 / 0.03 / 0.01, MSE × 100) on the centre view and as the
  mean over all views, and a figure of the maps, the error and the confidence;
* by what it does downstream, with the demo's own functions on both fields: froxel count, the classes of
  the rays (the class of each ray's froxel with estimated depth against the one with true depth, and each
  classification against the scene's materials), rays kept by each reduction mode, and leave-one-out
  PSNR / SSIM of the held-out camera. For leave-one-out the depth of the remaining cameras is estimated
  *without* the held-out camera (its colour must not help make the depth that predicts it); the held-out
  view is scored against its captured colour over the pixels where its true depth is valid, as for true depth.
"""

from __future__ import annotations

import copy
import warnings
from pathlib import Path
from typing import Any

import numpy as np

from . import report as rep
from ._device import StageTimer

__all__ = ["DEPTH_ERROR_RANGE_PX", "depth_boundary", "ray_classes", "run_depth_demo"]

#: The disparity-error map saturates at ± this many pixels (between adjacent views).
DEPTH_ERROR_RANGE_PX = 0.5
#: Colour of pixels without an estimate (NaN) in the depth and confidence maps, and in the error map.
NAN_COLOR_DEPTH = "#ff00ff"
NAN_COLOR_ERROR = "#000000"


def depth_boundary(width: int, height: int) -> int:
    """Border (px) left out of the scores: the HCI toolkit's 15 px, at most a quarter of the smaller side."""
    from .depth_metrics import BOUNDARY_PX

    return int(min(BOUNDARY_PX, (min(width, height) - 1) // 4))


def ray_classes(field, classes: np.ndarray) -> np.ndarray:
    """The class of every ray's froxel as images (N, H, W) int8 of a one-frame full field; −1 where the
    camera pixel has no ray in the field (its depth was invalid or not estimated)."""
    cams = field.cameras
    out = np.full((cams.num_cameras, cams.height, cams.width), -1, np.int8)
    cam, pix = field.numpy("ray_camera"), field.numpy("ray_pixel")
    keep = cam >= 0
    out[cam[keep], pix[keep, 1], pix[keep, 0]] = np.asarray(classes)[field.ray_froxel()][keep]
    return out


def class_agreement(true_rays: np.ndarray, est_rays: np.ndarray) -> dict[str, Any]:
    """How the rays' classes with estimated depth agree with those with true depth (:func:`ray_classes` maps).

    ``same_class``: share of the rays present in both fields whose froxels have the same class;
    ``same_class_determined``: the same among rays whose class is determined (not undetermined) in both;
    ``confusion``: rays by true class (rows) and estimated class (columns, last: no ray with estimated depth).
    """
    from .classification import CLASS_NAMES

    both = (true_rays >= 0) & (est_rays >= 0)
    determined = both & (true_rays > 0) & (est_rays > 0)
    n_cls = len(CLASS_NAMES)
    confusion = {
        name: {**{other: int(np.count_nonzero((true_rays == i) & (est_rays == j)))
                  for j, other in enumerate(CLASS_NAMES)},
               "no ray": int(np.count_nonzero((true_rays == i) & (est_rays < 0)))}
        for i, name in enumerate(CLASS_NAMES[:n_cls])
    }
    compared, scored = int(np.count_nonzero(both)), int(np.count_nonzero(determined))
    return {
        "rays_compared": compared,
        "same_class": float(np.count_nonzero(both & (true_rays == est_rays))) / compared if compared else float("nan"),
        "rays_determined": scored,
        "same_class_determined": (float(np.count_nonzero(determined & (true_rays == est_rays))) / scored
                                  if scored else float("nan")),
        "confusion": confusion,
    }


def _quiet(stages: StageTimer) -> StageTimer:
    """A copy of ``stages`` with its own ``seconds`` (inner stages of this section do not add to the main ones)."""
    inner = copy.copy(stages)
    inner.seconds = {}
    return inner


def _estimate(lf, options, device, stages: StageTimer):
    from .depth_estimation import DepthEstimationWarning, estimate_depth

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DepthEstimationWarning)  # they are in est.warnings: logged and reported
        est = estimate_depth(lf.without_depth(), device=device, options=options)
    for w in est.warnings:
        stages.log(f"warning: depth estimate: {w}")
    return est


def _scores(depth_est: np.ndarray, depth_true: np.ndarray, cams, view: int) -> dict[str, Any]:
    """HCI scores of the centre view, per view and their mean over the views (one frame: (N, H, W) maps)."""
    from .depth_metrics import disparity_scores

    boundary = depth_boundary(cams.width, cams.height)
    pitch = float(cams.spacing[0]) if cams.spacing[0] > 0 else float(cams.spacing[1])
    per_view = [disparity_scores(depth_est[k], depth_true[k], focal_px=float(cams.fx[k]), pitch_m=pitch,
                                 boundary=boundary) for k in range(len(cams))]
    keys = [k for k in per_view[0] if k != "pixels"]
    mean = {k: float(np.nanmean([s[k] for s in per_view])) for k in keys}
    mean["pixels"] = int(sum(s["pixels"] for s in per_view))
    return {"view": view, "boundary_px": boundary, "pitch_m": pitch, "focal_px": float(cams.fx[view]),
            "centre_view": per_view[view], "mean_over_views": mean, "per_view": per_view}


def run_depth_demo(out: Path, *, lf, sr, field, classification, round_trip: dict[str, Any],
                   leave_one_out: dict[str, Any], view: int, holdout: int, depth_options,
                   classify_options: dict[str, Any], diff_gain: float, device,
                   stages: StageTimer) -> tuple[dict[str, Any], dict[str, Any]]:
    """Run the estimated-depth section into ``out`` (images under ``out/depth``); returns (report data, image paths).

    ``field``, ``classification``, ``round_trip`` and ``leave_one_out`` are the demo's results with true depth
    (compared here, not recomputed); ``depth_options``: the :class:`froxwarp.DepthOptions` of the estimate.
    """
    from .accuracy import material_confusion
    from .classification import classify
    from .demo import render_and_diff
    from .evaluate import leave_one_out_table, reduce_modes, round_trip_table
    from .reduction import MODES
    from .transform import froxelize

    cams = lf.cameras
    inner = _quiet(stages)
    views = depth_options.views
    with stages.stage("depth_estimate", f"estimating depth from the colour ({lf.num_cameras} cameras, views "
                                        f"{views})"):
        est = _estimate(lf, depth_options, device, stages)
    scores = _scores(est.depth[0], lf.depth[0], cams, view)
    with stages.stage("depth_downstream", "froxels, classes and reductions with the estimated depth"):
        field_est = froxelize(est.lightfield, device=device)
        cls_est = classify(field_est, assign=True, **classify_options)
        agreement = class_agreement(ray_classes(field, classification.numpy()), ray_classes(field_est, cls_est.numpy()))
        materials = {"true": material_confusion(field, classification, sr).balanced_accuracy,
                     "estimated": material_confusion(field_est, cls_est, sr).balanced_accuracy}
        fields_est = reduce_modes(field_est, list(MODES), cls_est, stages=inner)
        # the centre view of each field, scored against the captured colour where the true depth is valid
        rt_est = round_trip_table(fields_est, lf, [view], stages=inner)
    loo_images: dict[str, Any] = {}
    truth_h = lf.color[0, holdout]

    def keep_loo(name, res):
        loo_images[name] = render_and_diff(out, "depth", "loo_" + rep.slug(name), res, truth_h, diff_gain)

    with stages.stage("depth_holdout", f"leave-one-out with estimated depth: camera {holdout} (depth of the others "
                                       "estimated without it)"):
        rest = lf.without_camera(holdout)
        est_rest = _estimate(rest, depth_options, device, stages)
        keep = [k for k in range(len(cams)) if k != holdout]
        depth = np.array(lf.depth, copy=True)
        depth[:, keep] = est_rest.depth  # the held-out camera keeps its true depth: only its scoring mask
        loo_est = leave_one_out_table(lf.replace(depth=depth), [holdout], modes=("adaptive",),
                                      classify_options=classify_options, device=device, keep=keep_loo, stages=inner)
    with stages.stage("depth_figures", "estimated-depth figure"):
        fig_path = _depth_figure(out / "depth" / "depth_maps.png", lf, est, field, classification, field_est, cls_est,
                                 view)
    images = {"maps": rep.relpath(fig_path, out), "leave_one_out": loo_images}

    def pair(true_value, est_value):
        return {"true": true_value, "estimated": est_value}

    rt_true_view = {name: {p["camera"]: p for p in row["per_view"]}.get(view, {}) for name, row in round_trip.items()}
    downstream = {
        "froxels": pair(field.num_froxels, field_est.num_froxels),
        "rays_binned": pair(field.num_rays, field_est.num_rays),
        "classes": pair(dict(classification.counts), dict(cls_est.counts)),
        "class_agreement": agreement,
        "material_balanced_accuracy": materials,
        "rays_kept": {name: pair(round_trip[name]["kept_fraction_of_capture"], row["kept_fraction_of_capture"])
                      for name, row in rt_est.items()},
        "rays_kept_count": {name: pair(round_trip[name]["rays"], row["rays"]) for name, row in rt_est.items()},
        "view_ssim": {name: pair(rt_true_view[name].get("ssim"), row["ssim_mean"]) for name, row in rt_est.items()},
        "view_psnr": {name: pair(rt_true_view[name].get("psnr"), row["psnr_mean"]) for name, row in rt_est.items()},
        "leave_one_out": {name: {"true": {k: leave_one_out["methods"][name][k] for k in ("ssim", "psnr", "coverage")},
                                 "estimated": {k: row[k] for k in ("ssim", "psnr", "coverage")}}
                          for name, row in loo_est["methods"].items() if name in leave_one_out["methods"]},
    }
    info = {k: est.info[k] for k in ("depth_range_m", "native_slices_per_sweep_slice", "nan_fraction",
                                     "end_slice_fraction", "seconds", "device")}
    info["num_slices"] = est.info["sweep"]["num_slices"]
    info["views_per_camera_mean"] = float(np.mean(est.info["views_per_camera"]))
    data = {
        "views": views, "options": est.options.to_dict(), "info": info, "warnings": list(est.warnings),
        "valid_fraction": est.valid_fraction,
        "background_fraction": float(np.count_nonzero(np.isposinf(est.depth))) / max(1, est.depth.size),
        "true_background_fraction": float(np.count_nonzero(np.isposinf(lf.depth))) / max(1, lf.depth.size),
        "scores": scores,
        "downstream": downstream,
        "leave_one_out": {**loo_est, "estimate_seconds": est_rest.info["seconds"],
                          "estimate_warnings": list(est_rest.warnings), "note": _loo_note(views, len(cams))},
        "error_range_px": DEPTH_ERROR_RANGE_PX,
    }
    return data, images


def _loo_note(views: str, n: int) -> str | None:
    """What differs in the leave-one-out estimate: the remaining cameras are no grid (``CameraArray.subset``: one
    row of ``n − 1``), and ``estimate_depth`` chooses a view set other than ``all`` by row and column index."""
    if views == "all":
        return None
    return (f"the {n - 1} remaining cameras form no grid (a 1x{n - 1} subset at their positions) and estimate_depth "
            f"picks the view set {views!r} by row and column index, so the leave-one-out estimate does not match "
            "each camera against the same views as the estimate of the whole array")


def _depth_figure(path: Path, lf, est, field, classification, field_est, cls_est, view: int) -> Path:
    """Depth with true and estimated depth, the disparity error, the confidence and the ray classes of both."""
    import matplotlib
    from matplotlib.colors import ListedColormap, Normalize
    from matplotlib.figure import Figure
    from matplotlib.ticker import FuncFormatter

    from .classification import CLASS_NAMES
    from .depth_metrics import adjacent_disparity_error
    from .plots import CLASS_COLORS, paper_style, save_plot

    cams = lf.cameras
    fx = float(cams.fx[view])
    pitch = float(cams.spacing[0]) if cams.spacing[0] > 0 else float(cams.spacing[1])
    scale = fx * pitch  # disparity between adjacent views (px) = scale / depth

    def disparity(z):
        z = np.asarray(z, np.float64)
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.where(z > 0, scale / z, np.nan)  # inf → 0, NaN stays NaN

    d_true, d_est = disparity(lf.depth[0, view]), disparity(est.depth[0, view])
    finite = d_true[np.isfinite(d_true)]
    lo, hi = (float(finite.min()), float(finite.max())) if finite.size else (0.0, 1.0)
    if hi <= lo:
        hi = lo + 1e-6
    err = adjacent_disparity_error(est.depth[0, view], lf.depth[0, view], focal_px=fx, pitch_m=pitch)
    depth_cmap = matplotlib.colormaps["viridis"].with_extremes(bad=NAN_COLOR_DEPTH)
    err_cmap = matplotlib.colormaps["RdBu_r"].with_extremes(bad=NAN_COLOR_ERROR)
    conf_cmap = matplotlib.colormaps["magma"].with_extremes(bad=NAN_COLOR_DEPTH)
    class_cmap = ListedColormap(["#000000", *CLASS_COLORS])  # −1 (no ray) black, then the classes
    classes_true = ray_classes(field, classification.numpy())[view]
    classes_est = ray_classes(field_est, cls_est.numpy())[view]
    conf = np.where(np.isnan(est.depth[0, view]), np.nan, est.confidence[0, view])
    aspect = cams.height / cams.width
    with paper_style():
        fig = Figure(figsize=(9.6, 2 * (2.55 * aspect + 0.4) + 0.75), layout="constrained")
        axes = fig.subplots(2, 3)
        panels = [
            (axes[0, 0], d_true, depth_cmap, Normalize(lo, hi), "true depth"),
            (axes[0, 1], d_est, depth_cmap, Normalize(lo, hi), "estimated depth (magenta: NaN)"),
            (axes[0, 2], err, err_cmap, Normalize(-DEPTH_ERROR_RANGE_PX, DEPTH_ERROR_RANGE_PX),
             "disparity error (black: NaN)"),
            (axes[1, 2], conf, conf_cmap, Normalize(0.0, 1.0), "confidence (magenta: NaN)"),
        ]
        depth_ticks = FuncFormatter(lambda d, _pos: "∞" if d <= 0 else f"{scale / d:.2g}")
        for ax, image, cmap, norm, title in panels:
            im = ax.imshow(np.ma.masked_invalid(image), cmap=cmap, norm=norm, interpolation="nearest")
            ax.set_title(title)
            cb = fig.colorbar(im, ax=ax, fraction=0.05, pad=0.02, extend="both" if cmap is err_cmap else "neither")
            cb.ax.tick_params(labelsize=6.5)
            if cmap is depth_cmap:
                cb.ax.yaxis.set_major_formatter(depth_ticks)
                cb.set_label("depth (m)", fontsize=7)
            elif cmap is err_cmap:
                cb.set_label("estimate − truth (px)", fontsize=7)
        for ax, image, title in ((axes[1, 0], classes_true, "classes, true depth"),
                                 (axes[1, 1], classes_est, "classes, estimated depth (black: no ray)")):
            ax.imshow(image.astype(np.int32) + 1, cmap=class_cmap, vmin=0, vmax=len(CLASS_NAMES),
                      interpolation="nearest")
            ax.set_title(title)
        from matplotlib.patches import Patch

        handles = [Patch(color=c, label=n) for c, n in zip(CLASS_COLORS, CLASS_NAMES)]
        handles.append(Patch(color="#000000", label="no ray (depth NaN)"))
        fig.legend(handles=handles, loc="outside lower center", ncol=len(handles), fontsize=6.5)
        for ax in axes.flat:
            ax.set_xticks([])
            ax.set_yticks([])
        fig.suptitle(f"camera {view}: depth from the colour alone against the scene's true depth", fontsize=9)
        return save_plot(fig, path)
