"""The demo pipeline: the classroom scene → froxels → classes → reductions → renders → a report folder.

:func:`run_demo` renders the embedded classroom (pyrender), froxelizes, classifies (and scores each
classification method against the scene's materials), reduces in every mode, renders original views,
leave-one-out and novel views, measures SSIM and PSNR and writes ``index.html`` (:mod:`froxwarp.report`),
the figures and images as PNG and every number in ``report.json``. ``froxwarp demo`` is this function.
With ``depth_estimate`` it also estimates depth from the colour alone and compares it with the true depth
and downstream (:mod:`froxwarp.demo_depth`).
"""

from __future__ import annotations

import os
import time
from pathlib import Path
from typing import Any

import numpy as np

from . import report as rep
from ._device import StageTimer, describe_machine, resolve_device
from .io.images import save_png
from .raster import RasterOptions
from .summary import dump_json, field_summary, lightfield_summary

__all__ = ["DEMO_SIZE", "MIN_SIDE", "check_demo_options", "render_and_diff", "run_demo"]

#: Default size of the demo light field: 4×4 cameras at 320×200 px (16:10 like the paper's 1920×1200).
DEMO_SIZE = {"rows": 4, "cols": 4, "width": 320, "height": 200}
#: Smallest image side the demo scores: SSIM's 7×7 window (:mod:`froxwarp.metrics`).
MIN_SIDE = 7


def run_demo(
    out_dir: str | os.PathLike,
    *,
    rows: int = DEMO_SIZE["rows"],
    cols: int = DEMO_SIZE["cols"],
    width: int = DEMO_SIZE["width"],
    height: int = DEMO_SIZE["height"],
    spacing: float = 0.07,
    hfov_deg: float = 60.0,
    seed: int = 0,
    noise_sigma: float = 0.0,
    supersample: int = 1,
    cache: bool = True,
    classify_options: dict[str, Any] | None = None,
    view: int | None = None,
    holdout: int | None = None,
    diff_gain: float = 4.0,
    save_data: bool = False,
    frames: int = 1,
    depth_estimate=None,
    device=None,
    stages: StageTimer | None = None,
    command: str = "froxwarp demo",
) -> dict[str, Any]:
    """Run the whole pipeline on the classroom into ``out_dir``; returns the report data (as ``report.json``).

    Args:
        rows, cols, width, height: camera array and image size (pixels); ``spacing`` metres, ``hfov_deg``
            degrees, ``noise_sigma`` sensor noise on the 8-bit scale, ``supersample`` anti-aliasing factor,
            ``cache`` the scene cache, ``seed`` the scene seed.
        classify_options: keywords of :func:`froxwarp.classify` (``method``, thresholds; default the paper rule).
        view: camera of the render comparison (default: nearest the array centre); ``holdout``: the
            leave-one-out camera (default ``view``).
        diff_gain: difference images show |render − input| × gain.
        save_data: also write ``data/classroom.lightfield``, ``.froxel`` and ``.ply``.
        frames: with 2 or more, add the light-field video section (:mod:`froxwarp.demo_video`): the animated
            classroom over ``frames`` frames — temporal classes, the 5D reduction, sub-framed vs synchronous capture.
        depth_estimate: a :class:`froxwarp.DepthOptions` (or True: the default options) adds the estimated-depth
            section (:mod:`froxwarp.demo_depth`): depth estimated from the colour of the still light field, its
            HCI scores against the true depth, and froxels, classes, reductions and leave-one-out with it
            next to those with the true depth. None (default): true depth only.
        stages: stage timings, log lines and progress bars (default: silent).
    """
    from . import plots
    from .classification import classify
    from .evaluate import central_camera, leave_one_out_table, reduce_modes, round_trip_table
    from .reduction import MODES
    from .rendering import Renderer
    from .scenes import render_classroom
    from .transform import froxelize

    check_demo_options(rows=rows, cols=cols, width=width, height=height, view=view, holdout=holdout)
    depth_estimate = _depth_options(depth_estimate)
    out = _prepare_folder(Path(out_dir))
    stages = stages or StageTimer(enabled=False)
    stages.device = dev = resolve_device(device)
    options = {"method": "paper", **(classify_options or {})}
    wall0 = time.perf_counter()
    with stages.stage("scene", f"rendering the classroom ({rows}x{cols} cameras, {width}x{height} px)"):
        sr = render_classroom(rows=rows, cols=cols, width=width, height=height, spacing=spacing, hfov_deg=hfov_deg,
                              seed=seed, noise_sigma=noise_sigma, supersample=supersample, cache=cache,
                              progress=stages.bars)
    lf = sr.lightfield
    cams = lf.cameras
    view = central_camera(cams) if view is None else view
    holdout = view if holdout is None else holdout

    images: dict[str, Any] = {}
    with stages.stage("images"):
        images["inputs"] = [
            {"camera": k, "row": cams.row_col(k)[0], "col": cams.row_col(k)[1],
             "png": rep.relpath(save_png(out / "inputs" / f"cam_{k:03d}.png", lf.color[0, k]), out)}
            for k in range(len(cams))
        ]
    with stages.stage("froxelize", f"froxelizing {lf.num_rays:,} rays ({lf.num_frames} frame(s), "
                                   f"{lf.num_cameras} cameras) on {dev}"):
        field = froxelize(lf, device=dev)
    with stages.stage("classify", f"classifying {field.num_froxels:,} froxels ({options['method']})"):
        cls = classify(field, assign=True, **options)
    for w in cls.warnings:
        stages.log(f"warning: {w}")
    analysis = _analyse(field, cls, sr, options, stages)
    with stages.stage("figures", "figures"):
        figs = plots.write_stats_figures(out / "figures", field, analysis["fr_cam"], analysis["fr_rays"],
                                         analysis["dist"], cls, analysis["examples"])
        figs["material_classes"] = plots.save_plot(plots.plot_material_classes(analysis["confusion_objects"]),
                                                   out / "figures" / "material_classes.png")
    images["figures"] = {k: rep.relpath(v, out) for k, v in figs.items()}

    fields = reduce_modes(field, list(MODES), cls, stages=stages)
    with stages.stage("round_trip", f"round trip: {len(cams)} views x {len(fields)} fields"):
        round_trip = round_trip_table(fields, lf, list(range(len(cams))), stages=stages)
    with stages.stage("figures"):
        rows_ = [{"mode": k, "kept_percent": 100 * v["kept_fraction_of_capture"], "ssim": v["ssim_mean"]}
                 for k, v in round_trip.items()]
        images["figures"]["reduction"] = rep.relpath(
            plots.save_plot(plots.plot_reduction(rows_), out / "figures" / "reduction.png"), out)
    gain = diff_gain
    truth = lf.color[0, view]
    images["renders"] = {}
    with stages.stage("images"):
        images["renders_input"] = rep.relpath(save_png(out / "renders" / "input.png", truth), out)
        for name, f in fields.items():
            images["renders"][name] = render_and_diff(out, "renders", rep.slug(name),
                                                      Renderer(f).render(cams[view]), truth, gain)
        images["colorbar"] = rep.relpath(rep.save_colorbar(out / "renders" / "colorbar.png", gain=gain), out)

    loo_images: dict[str, Any] = {}
    truth_h = lf.color[0, holdout]

    def keep_loo(name, res):
        loo_images[name] = render_and_diff(out, "novel", "loo_" + rep.slug(name), res, truth_h, gain)

    loo = leave_one_out_table(lf, [holdout], modes=("adaptive",), classify_options=options, device=dev,
                              keep=keep_loo, stages=stages)
    images["leave_one_out"] = {"truth": rep.relpath(save_png(out / "novel" / "loo_truth.png", truth_h), out),
                               "methods": loo_images}
    novel = _novel_views(fields, lf, sr, out, gain=gain, device=dev, stages=stages)
    images["novel"] = novel.pop("images")
    depth_section = None
    if depth_estimate is not None:
        from .demo_depth import run_depth_demo

        depth_section, images["depth"] = run_depth_demo(
            out, lf=lf, sr=sr, field=field, classification=cls, round_trip=round_trip, leave_one_out=loo, view=view,
            holdout=holdout, depth_options=depth_estimate, classify_options=options, diff_gain=gain, device=dev,
            stages=stages)
    data_files = _save_data(out, lf, field, stages) if save_data else {}
    video = None
    if frames > 1:
        from .demo_video import run_video_demo

        video, images["video"] = run_video_demo(
            out, frames=frames, rows=rows, cols=cols, width=width, height=height, spacing=spacing, hfov_deg=hfov_deg,
            seed=seed, cache=cache, classify_options=options, device=dev, stages=stages)
    report = {
        "title": "froxwarp demo: the classroom light field",
        "scene": {**lightfield_summary(lf), "seed": seed, "noise_sigma": noise_sigma, "cached": sr.cached,
                  "spacing_m": spacing, "hfov_deg": hfov_deg, "view": view, "holdout": holdout,
                  "materials": {kind: int(len(sr.material_ids_of_kind(kind))) for kind in
                                ("diffuse", "glossy", "metal", "emissive")}},
        "field": field_summary(field),
        "grid": {"disparity_limit_depth_m": field.grid.disparity_limit_depth, "baseline_m": field.grid.baseline,
                 "froxel_width_at_3m_m": float(field.grid.froxel_width(3.0)),
                 "froxel_depth_at_3m_m": float(field.grid.froxel_depth(3.0))},
        "fristogram": analysis["fr_cam"].to_dict(), "fristogram_rays": analysis["fr_rays"].to_dict(),
        "classification": cls.to_dict(), "class_distribution": analysis["dist"].to_dict(),
        "example_froxels": analysis["examples"], "material_confusion": analysis["confusion"],
        "round_trip": round_trip, "leave_one_out": loo, "novel_views": novel,
        "diff_gain": gain, "images": images, "data": data_files, "video": video,
        "timings": dict(stages.seconds), "total_seconds": time.perf_counter() - wall0,
        "environment": describe_machine(dev), "command": command,
    }
    if depth_section is not None:
        report["depth_estimate"] = depth_section
    with stages.stage("report", "writing the report"):
        (out / "report.json").write_text(dump_json(report, indent=1) + "\n")
        report["index"] = str(rep.write_report(out, report))
    report["timings"] = dict(stages.seconds)
    return report


def check_demo_options(*, rows: int, cols: int, width: int, height: int, view: int | None = None,
                       holdout: int | None = None) -> None:
    """``ValueError`` (naming the parameter and its valid range) for options the demo cannot run with,
    before anything is rendered or written: images below :data:`MIN_SIDE` px, cameras outside the array, an
    array of fewer than 2 cameras (leave-one-out needs one to keep)."""
    if rows < 1 or cols < 1 or rows * cols < 2:
        raise ValueError(f"rows x cols = {rows}x{cols}: the demo needs at least 2 cameras (leave-one-out)")
    if min(width, height) < MIN_SIDE:
        raise ValueError(f"width x height = {width}x{height}: the demo scores views with SSIM's {MIN_SIDE}x{MIN_SIDE} "
                         f"window, so both must be at least {MIN_SIDE} px")
    for name, k in (("view", view), ("holdout", holdout)):
        if k is not None and not 0 <= k < rows * cols:
            raise ValueError(f"{name} {k}: the array has cameras 0..{rows * cols - 1}")


def _depth_options(depth_estimate):
    """None, or the :class:`froxwarp.DepthOptions` of ``run_demo(depth_estimate=...)`` (True: the defaults)."""
    if depth_estimate is None or depth_estimate is False:
        return None
    from .depth_estimation import DepthOptions

    if depth_estimate is True:
        return DepthOptions()
    if not isinstance(depth_estimate, DepthOptions):
        raise TypeError(f"depth_estimate must be a DepthOptions, True or None, got {type(depth_estimate).__name__}")
    return depth_estimate


def _prepare_folder(out: Path) -> Path:
    """``out`` created, or emptied of an earlier report's images; never a folder that holds something else."""
    if out.exists() and not out.is_dir():
        raise NotADirectoryError(f"{out}: exists and is not a folder")
    if out.is_dir() and any(out.iterdir()) and not (out / "report.json").is_file():
        raise FileExistsError(f"{out}: is a non-empty folder that holds no froxwarp report; choose a new or empty "
                              "folder")
    # images of an earlier run (e.g. a larger array)
    for sub in ("inputs", "figures", "renders", "novel", "video", "depth"):
        for old in (out / sub).glob("*.png") if (out / sub).is_dir() else ():
            old.unlink()
    out.mkdir(parents=True, exist_ok=True)
    return out


def _analyse(field, cls, sr, options: dict[str, Any], stages: StageTimer) -> dict[str, Any]:
    """Fristograms, class distribution, example froxels, and each classification method against the materials."""
    from .accuracy import material_confusion
    from .analysis import class_distribution, example_froxels, fristogram
    from .classification import classify

    with stages.stage("analysis", "fristogram, class distribution, example froxels"):
        out: dict[str, Any] = {
            "fr_cam": fristogram(field, "cameras"), "fr_rays": fristogram(field, "rays"),
            "dist": class_distribution(field, cls, label=sr.lightfield.name), "examples": example_froxels(field, cls),
            "confusion": {}, "confusion_objects": [],
        }
        for method in ("paper", "robust", "aware", "model"):
            others = {k: v for k, v in options.items() if k not in ("aware", "model") or k == method}
            c = cls if method == options["method"] else classify(field, **{**others, "method": method})
            mc = material_confusion(field, c, sr)
            out["confusion_objects"].append(mc)
            out["confusion"][method] = {"counts": c.counts, "balanced_accuracy": mc.balanced_accuracy, "tpr": mc.tpr,
                                        "tnr": mc.tnr, "balanced_accuracy_rays": mc.balanced_accuracy_rays,
                                        "kinds": mc.kinds, "warnings": c.warnings,
                                        **({"degree_counts": c.params["degree_counts"]} if c.degree is not None else {})}
        field.classes = cls.classes
    return out


def render_and_diff(out: Path, sub: str, slug: str, res, truth: np.ndarray, gain: float) -> dict[str, str]:
    """Save a render and its difference image against ``truth``; returns their paths relative to ``out``."""
    return {
        "render": rep.relpath(save_png(out / sub / f"{slug}.png", res.color), out),
        "diff": rep.relpath(save_png(out / sub / f"{slug}_diff.png",
                                     rep.difference_image(res.color, truth, gain=gain)), out),
    }


def _novel_views(fields: dict[str, Any], lf, sr, out: Path, *, gain: float, device,
                 stages: StageTimer) -> dict[str, Any]:
    """Novel poses where no capture camera is: the array centre (interpolation) and a pose beyond the
    array's edge (extrapolation), both scored against pyrender ground truth, and a pose moved into the
    room and turned (no ground truth: froxels vs DIBR side by side)."""
    from .cameras import Camera, CameraArray
    from .dibr import DibrRenderer
    from .evaluate import score_view
    from .rendering import Renderer
    from .scenes import render_scene

    cams = lf.cameras
    ref = cams.reference
    renderers = {"froxels (full)": Renderer(fields["full"])}
    if "adaptive" in fields:
        renderers["froxels (adaptive)"] = Renderer(fields["adaptive"])
    dibr_r = DibrRenderer(lf, device=device)
    result: dict[str, Any] = {"poses": {}}
    images: dict[str, Any] = {}
    x_edge = float(cams.positions[:, 0].max())
    step = float(cams.spacing[0]) if cams.spacing[0] > 0 else 0.07
    poses = [
        ("array centre", np.zeros(3), None),
        ("beyond the array edge", np.array([x_edge + 1.5 * step, -0.5 * step, 0.0]), None),
        ("forward and turned", np.array([0.12, -0.08, 0.3]), np.array([0.0, 0.0, 4.0])),
    ]
    with stages.stage("novel", "novel views"):
        for pose, eye, look_at in stages.progress(poses, desc="novel views", total=len(poses), unit="pose"):
            slug_p = rep.slug(pose)
            entry: dict[str, Any] = {"position": eye.tolist(), "methods": {}}
            imgs: dict[str, Any] = {"truth": None, "methods": {}}
            gt = None
            if look_at is None:
                # ground truth: pyrender, a 1x1 array at the pose with the reference intrinsics
                cam = ref.with_(position=eye)
                gt_cams = CameraArray(1, 1, width=ref.width, height=ref.height, fx=ref.fx, fy=ref.fy, cx=ref.cx,
                                      cy=ref.cy, positions=eye[None, :])
                gt_color, gt_depth, _ = render_scene(sr.scene, gt_cams, progress=False)
                gt = (gt_color[0, 0], gt_depth[0, 0])
                entry["ground_truth"] = "pyrender"
                imgs["truth"] = rep.relpath(save_png(out / "novel" / f"{slug_p}_truth.png", gt[0]), out)
            else:
                cam = Camera.look_at(eye, look_at, up=(0.0, -1.0, 0.0), width=ref.width, height=ref.height,
                                     fx=ref.fx)
                entry["look_at"] = look_at.tolist()
                entry["ground_truth"] = None
            methods = [(name, lambda r=r: r.render(cam)) for name, r in renderers.items()]
            if gt is None:
                methods.append(("froxels (full, holes filled)",
                                lambda: renderers["froxels (full)"].render(cam, raster=RasterOptions(fill_holes=True))))
            methods.append(("DIBR (4 views)", lambda: dibr_r.render(cam, views=4)))
            for name, fn in methods:
                t0 = time.perf_counter()
                res = fn()
                sec = time.perf_counter() - t0
                slug = f"{slug_p}_{rep.slug(name)}"
                if gt is not None:
                    score = score_view(res, gt[0], gt[1], seconds=sec)
                    entry["methods"][name] = {"ssim": score.ssim, "psnr": score.psnr, "coverage": score.coverage,
                                              "holes": score.holes, "render_seconds": sec}
                    imgs["methods"][name] = render_and_diff(out, "novel", slug, res, gt[0], gain)
                else:
                    entry["methods"][name] = {"coverage": res.coverage, "render_seconds": sec}
                    imgs["methods"][name] = {"render": rep.relpath(save_png(out / "novel" / f"{slug}.png",
                                                                            res.color), out)}
            result["poses"][pose] = entry
            images[pose] = imgs
    result["images"] = images
    return result


def _save_data(out: Path, lf, field, stages: StageTimer) -> dict[str, Any]:
    from .io.ply import export_ply
    from .io.store import save_field, save_lightfield

    with stages.stage("save", "saving the light field, fields and PLY"):
        (out / "data").mkdir(exist_ok=True)
        save_lightfield(out / "data" / "classroom.lightfield", lf)
        save_field(out / "data" / "classroom.froxel", field)
        return {"lightfield": "data/classroom.lightfield", "field": "data/classroom.froxel",
                "ply": "data/classroom.ply", "ply_vertices": export_ply(out / "data" / "classroom.ply", field)}
