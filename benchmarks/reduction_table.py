"""The paper's reduction table on the classroom scene, plus classification accuracy under sensor noise.

Reproduces paper section 4 (figs. 5–7): fristogram, surface classes, and rays kept per reduction mode
as a count and as a share of rows × cols × W × H, with the SSIM of the 16 original views rendered back
from each reduced field against the input views (paper, 4×4 at 1920×1200: one ray per froxel keeps
8.64 % at SSIM 0.964; τσ = 2, τz = 4 keeps 28.4 % at SSIM 0.984).

Then measures how well each classification method separates view-independent from view-dependent
surfaces, with and without sensor noise (``froxwarp.accuracy.material_confusion``), against two truths:

* ``material``: the per-pixel material kind (diffuse → should be lambertian; glossy / metal → not);
* ``reference``: the same, but positives only where the surface really changes colour across the
  views: the froxel's rays differ by more than τσ in a noise-free, texture-free render of the same
  scene (same geometry, so the same froxels). With point lights and no environment map most of a
  glossy or metal surface is as view-independent as a wall, so the material label alone caps every
  classifier's balanced accuracy far below 1.

Usage (CPU, small)::

    python benchmarks/reduction_table.py --width 480 --height 300 --device cpu

GPU, the paper's size::

    python benchmarks/reduction_table.py --width 1920 --height 1200 --device cuda:0

Writes ``<out>/<name>.json`` and ``<out>/<name>.md`` and figures (PNG + SVG) under ``<out>/<name>_figures``.
"""

from __future__ import annotations

import argparse
import dataclasses
import datetime
import json
import os
import sys
import time
from pathlib import Path

import numpy as np
import warp as wp

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import froxwarp as fw  # noqa: E402
from benchmarks.common import RESULTS, machine  # noqa: E402
from benchmarks.harness import timed as harness_timed  # noqa: E402
from froxwarp import plots  # noqa: E402
from froxwarp._device import resolve_device  # noqa: E402
from froxwarp.analysis import class_distribution, example_froxels, fristogram  # noqa: E402
from froxwarp.accuracy import froxel_materials, material_confusion, view_dependence_reference  # noqa: E402
from froxwarp.aware import AwareOptions  # noqa: E402
from froxwarp.classification import classify  # noqa: E402
from froxwarp.reduction import reduce  # noqa: E402

PAPER = {
    "rays_captured": 36_864_000,
    "one_ray_per_froxel": {"rays": 3_185_991, "percent": 8.64, "ssim": 0.96419},
    "std2_z4": {"rays": 10_483_959, "percent": 28.4, "ssim": 0.98384},
}

#: (label, reduction mode, classification method or None)
REDUCTIONS = [
    ("full (no reduction)", None, None),
    ("mean-all", "mean-all", None),
    ("median-all", "median-all", None),
    ("median-lambertian (paper)", "median-lambertian", "paper"),
    ("adaptive (paper)", "adaptive", "paper"),
    ("adaptive (robust)", "adaptive", "robust"),
    ("median-lambertian (aware)", "median-lambertian", "aware"),
    ("adaptive (aware)", "adaptive", "aware"),
]


def _ssim_pair(pair) -> float:
    img, ref = pair
    try:
        from froxwarp import metrics

        return float(metrics.ssim(ref, img, data_range=1.0))
    except ImportError:
        from skimage.metrics import structural_similarity

        return float(structural_similarity(ref, img, data_range=1.0, channel_axis=-1))


class _SsimPool:
    """SSIM of many (image, reference) pairs in worker processes (SSIM holds the GIL; views are independent)."""

    def __init__(self, workers: int):
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor

        self.workers = max(1, workers)
        self.pool = ProcessPoolExecutor(self.workers, mp_context=multiprocessing.get_context("spawn")) \
            if self.workers > 1 else None

    def __call__(self, pairs):
        if self.pool is None:
            return [_ssim_pair(p) for p in pairs]
        return list(self.pool.map(_ssim_pair, pairs))


def ssim_function():
    """(callable(list of (rendered, reference)) → SSIMs, source): froxwarp.metrics when present, else scikit-image."""
    try:
        from froxwarp import metrics  # noqa: F401

        source = "froxwarp.metrics.ssim"
    except ImportError:
        source = "skimage.metrics.structural_similarity (froxwarp.metrics not importable)"
    return _SsimPool(min(16, os.cpu_count() or 1)), source


def renderer_available() -> bool:
    try:
        from froxwarp.rendering import Renderer  # noqa: F401

        return True
    except ImportError:
        return False


def evaluate_views(field, reference_lf, views, ssim, device):
    """Mean / min SSIM and PSNR of the original views rendered from ``field`` against ``reference_lf``."""
    from froxwarp.rendering import Renderer

    renderer = Renderer(field)
    out, pairs = [], []
    start = time.perf_counter()
    for k in views:
        res = renderer.render(field.cameras[k])
        ref = reference_lf.color_float(0, k)
        img = np.clip(res.color, 0.0, 1.0)
        mse = float(np.mean((img - ref) ** 2))
        out.append({"camera": int(k), "psnr": 10 * np.log10(1.0 / mse) if mse > 0 else float("inf"),
                    "coverage": res.coverage})
        pairs.append((img, ref))
    render_seconds = (time.perf_counter() - start) / max(1, len(views))
    for r, v in zip(out, ssim(pairs)):
        r["ssim"] = v
    s = [r["ssim"] for r in out]
    p = [r["psnr"] for r in out if np.isfinite(r["psnr"])]
    return {"ssim_mean": float(np.mean(s)), "ssim_min": float(np.min(s)),
            "psnr_mean": float(np.mean(p)) if p else float("inf"),
            "render_seconds_per_view": render_seconds, "per_view": out}


def untextured_render(width, height, seed, cameras):
    """The classroom with every texture replaced by its mean colour, noise-free (same geometry)."""
    from froxwarp.scenes._render import render_scene
    from froxwarp.scenes.classroom import classroom_scene

    scene = classroom_scene(seed)
    objects = []
    for obj in scene.objects:
        mat = obj.material
        if mat.texture is not None:
            lin = (mat.texture().astype(np.float64) / 255.0) ** 2.2
            mean = lin.reshape(-1, 3).mean(axis=0)
            mat = dataclasses.replace(mat, texture=None,
                                      base_color=tuple(float(x) for x in np.asarray(mat.base_color) * mean))
        objects.append(dataclasses.replace(obj, material=mat))
    color, depth, ids = render_scene(dataclasses.replace(scene, objects=objects), cameras, progress=False)
    return fw.LightField(cameras, color, depth, name="classroom untextured")


def timed(fn, device):
    """(result, seconds) of one run of ``fn`` (:func:`benchmarks.harness.timed`, no warm-up)."""
    out, stats = harness_timed(fn, device, repeats=1, warmup=0)
    return out, stats["median_s"]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--width", type=int, default=480)
    ap.add_argument("--height", type=int, default=300)
    ap.add_argument("--rows", type=int, default=4)
    ap.add_argument("--cols", type=int, default=4)
    ap.add_argument("--device", default=None, help="Warp device (default: CUDA when present)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--noise", type=float, nargs="*", default=[0.0, 1.0, 2.0, 3.0, 5.0],
                    help="sensor noise levels σ (8-bit) for the accuracy measurement")
    ap.add_argument("--headline-noise", type=float, default=3.0,
                    help="noise level of the reduction table on a noisy capture")
    ap.add_argument("--views", default="all", help="views rendered for SSIM: 'all' or comma-separated ids")
    ap.add_argument("--sweep", type=float, nargs="*", default=[1.0, 1.5, 2.0, 3.0, 4.0, 6.0],
                    help="std thresholds τσ of the rate–distortion sweep (empty: no sweep)")
    ap.add_argument("--sweep-views", default="0,5,10,15", help="views rendered for the sweep's SSIM")
    ap.add_argument("--out", default=str(RESULTS), help="output folder")
    ap.add_argument("--name", default=None, help="result name (default reduction_<device>_<W>x<H>)")
    ap.add_argument("--no-figures", action="store_true")
    ap.add_argument("--no-cache", action="store_true", help="do not read/write the scene fixture cache")
    args = ap.parse_args(argv)

    from froxwarp.scenes.fixtures import render_classroom

    wp.config.log_level = 30
    device = str(resolve_device(args.device))
    kind = "cuda" if device.startswith("cuda") else "cpu"
    name = args.name or f"reduction_{kind}_{args.width}x{args.height}"
    out = Path(args.out)
    fig_dir = out / f"{name}_figures"
    out.mkdir(parents=True, exist_ok=True)
    ssim, ssim_source = ssim_function()
    have_renderer = renderer_available()
    log = lambda *a: print(*a, flush=True)  # noqa: E731

    def scene(noise):
        return render_classroom(rows=args.rows, cols=args.cols, width=args.width, height=args.height, seed=args.seed,
                                noise_sigma=noise, cache=not args.no_cache, progress=False)

    t0 = time.perf_counter()
    sr = scene(0.0)
    lf = sr.lightfield
    log(f"rendered {lf} in {time.perf_counter() - t0:.1f} s")
    views = list(range(lf.num_cameras)) if args.views == "all" else [int(v) for v in args.views.split(",")]
    field, t_frox = timed(lambda: fw.froxelize(lf, device=device), device)
    log(f"froxelized: {field} in {t_frox:.2f} s")
    result = {
        "date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        "command": " ".join(["python", "benchmarks/reduction_table.py"] + (argv if argv is not None else sys.argv[1:])),
        "machine": machine(device),
        "scene": {"name": "classroom", "rows": args.rows, "cols": args.cols, "width": args.width,
                  "height": args.height, "seed": args.seed, "captured_rays": lf.num_rays},
        "paper": PAPER,
        "ssim_source": ssim_source if have_renderer else None,
        "field": field.summary(),
        "froxelize_seconds": t_frox,
    }

    # -- fristograms -----------------------------------------------------------------------------------
    fr_cam = fristogram(field, "cameras", label=f"classroom {args.rows}×{args.cols}")
    fr_rays = fristogram(field, "rays", label=f"classroom {args.rows}×{args.cols}")
    result["fristogram"] = fr_cam.to_dict()
    result["fristogram_rays"] = fr_rays.to_dict()
    log(f"fristogram: {100 * fr_cam.fraction_seen_by_all():.1f} % of froxels seen by all {fr_cam.num_cameras} cameras, "
        f"median {fr_cam.median} cameras")

    # -- classification (noise-free) -------------------------------------------------------------------
    classes = {}
    result["classification"] = {}
    for method in ("paper", "robust", "aware"):
        c = classify(field, method=method, assign=False)
        classes[method] = c
        result["classification"][method] = c.to_dict()
        log(f"classify {method}: {c.counts} in {c.seconds:.3f} s" + "".join(f"\n  warning: {w}" for w in c.warnings))

    # -- reduction table (noise-free) ------------------------------------------------------------------
    def reduction_rows(fld, cls_by_method, reference_lf, label):
        rows = []
        for row_label, mode, method in REDUCTIONS:
            if mode is None:
                red, secs = fld, 0.0
            else:
                red, secs = timed(lambda: reduce(fld, mode, classification=cls_by_method.get(method)), device)
            row = {"label": row_label, "mode": mode or "full", "classification": method, "rays": red.num_rays,
                   "kept_percent": 100.0 * red.num_rays / fld.input_rays,
                   "kept_percent_of_stored": 100.0 * red.num_rays / fld.num_rays,
                   "bytes": red.nbytes, "reduce_seconds": secs}
            if have_renderer:
                row.update(evaluate_views(red, reference_lf, views, ssim, device))
                row.pop("per_view")
            rows.append(row)
            log(f"  [{label}] {row_label:<28} {row['rays']:>12,} rays  {row['kept_percent']:6.2f} %"
                + (f"  SSIM {row['ssim_mean']:.4f} (min {row['ssim_min']:.4f})" if have_renderer else ""))
        return rows

    log("reduction (noise-free capture):")
    result["reduction"] = reduction_rows(field, classes, lf, "clean")

    # -- rate–distortion sweep over τσ -------------------------------------------------------------------
    sweep = []
    if have_renderer and args.sweep:
        sweep_views = list(range(lf.num_cameras)) if args.sweep_views == "all" else [
            int(v) for v in args.sweep_views.split(",")]
        log(f"rate–distortion sweep over τσ (views {sweep_views}):")
        series = [("median-lambertian (paper)", "median-lambertian", "paper"),
                  ("adaptive (robust)", "adaptive", "robust"), ("adaptive (aware)", "adaptive", "aware")]
        for tau in args.sweep:
            for label, mode, method in series:
                c = classify(field, method=method, std_threshold=tau, assign=False)
                red = reduce(field, mode, classification=c)
                ev = evaluate_views(red, lf, sweep_views, ssim, device)
                sweep.append({"series": label, "std_threshold": tau, "rays": red.num_rays,
                              "kept_percent": 100.0 * red.num_rays / field.input_rays, "ssim": ev["ssim_mean"]})
                log(f"  τσ = {tau:<4g} {label:<28} {sweep[-1]['kept_percent']:6.2f} %  SSIM {ev['ssim_mean']:.4f}")
        for label, mode, _ in [("mean-all", "mean-all", None)]:
            ev = evaluate_views(reduce(field, mode), lf, sweep_views, ssim, device)
            sweep.append({"series": label, "std_threshold": None, "rays": field.num_froxels,
                          "kept_percent": 100.0 * field.num_froxels / field.input_rays, "ssim": ev["ssim_mean"]})
    result["sweep"] = sweep

    # -- figures -----------------------------------------------------------------------------------------
    figures = {}
    if not args.no_figures:
        figs = {
            "fristogram_cameras": lambda: plots.plot_fristogram(fr_cam),
            "fristogram_rays": lambda: plots.plot_fristogram(fr_rays, title="Froxels by rays per froxel"),
            "classes_paper": lambda: plots.plot_class_distribution(class_distribution(field, classes["paper"])),
            "classes_robust": lambda: plots.plot_class_distribution(class_distribution(field, classes["robust"])),
            "classes_aware": lambda: plots.plot_class_distribution(class_distribution(field, classes["aware"])),
            "ray_charts": lambda: plots.plot_froxel_rays(field, example_froxels(field, classes["robust"]),
                                                         classification=classes["robust"]),
            "reduction": lambda: plots.plot_reduction(
                [{"mode": r["label"], "kept_percent": r["kept_percent"], "ssim": r.get("ssim_mean")}
                 for r in result["reduction"][1:]], width=5.0),
        }
        if sweep:
            figs["rate_distortion"] = lambda: plots.plot_rate_distortion(
                sweep, reference=[(PAPER["one_ray_per_froxel"]["percent"], PAPER["one_ray_per_froxel"]["ssim"],
                                   "paper: one ray per froxel"),
                                  (PAPER["std2_z4"]["percent"], PAPER["std2_z4"]["ssim"], "paper: τσ 2, τz 4")])
        for key, make in figs.items():
            fig = make()
            figures[key] = [str(p) for p in plots.save_figure(fig, fig_dir / key)]

    # -- accuracy under noise ---------------------------------------------------------------------------
    log("accuracy: untextured noise-free reference render")
    ref_lf = untextured_render(args.width, args.height, args.seed, lf.cameras)
    ref_field = fw.froxelize(ref_lf, device=device)
    truth = view_dependence_reference(ref_field, field)
    acc_rows = []
    noisy_tables = {}
    for noise in args.noise:
        srn = sr if noise == 0 else scene(noise)
        fld = field if noise == 0 else fw.froxelize(srn.lightfield, device=device)
        fm = froxel_materials(fld, srn.material_ids)
        variants = [("paper", {}), ("robust", {}), ("aware", {}),
                    ("aware (σ given)", {"aware": AwareOptions(noise_sigma=noise)}),
                    ("aware (no position fit)", {"aware": AwareOptions(fit_min_rays=1 << 30)})]
        cls_noise = {}
        for label, kw in variants:
            method = label.split(" ")[0]
            c = classify(fld, method=method, assign=False, **kw)
            cls_noise[label] = c
            for truth_name, vt in (("material", None), ("reference", truth)):
                mc = material_confusion(fld, c, srn, froxel_material=fm, view_dependent_truth=vt, label=label)
                row = {"noise_sigma": noise, "method": label, "truth": truth_name,
                       "balanced_accuracy": mc.balanced_accuracy, "tpr": mc.tpr, "tnr": mc.tnr,
                       "balanced_accuracy_rays": mc.balanced_accuracy_rays, "tp": mc.tp, "fn": mc.fn, "tn": mc.tn,
                       "fp": mc.fp, "undetermined": mc.undetermined,
                       "view_independent_positives": mc.view_independent_positives,
                       "noise_sigma_used": c.noise_sigma, "counts": c.counts}
                acc_rows.append(row)
                if truth_name == "reference" and not args.no_figures and noise == args.headline_noise and label in (
                        "paper", "aware"):
                    figures.setdefault("_confusions", []).append(mc)
            log(f"  σ = {noise:g} {label:<24} BA material {acc_rows[-2]['balanced_accuracy']:.3f}  "
                f"reference {acc_rows[-1]['balanced_accuracy']:.3f} (TPR {acc_rows[-1]['tpr']:.3f}, "
                f"TNR {acc_rows[-1]['tnr']:.3f}), σ_n used {c.noise_sigma:.2f}")
        if noise == args.headline_noise and noise > 0:
            log(f"reduction (noisy capture σ = {noise:g}, SSIM against the noise-free views):")
            noisy_tables[f"{noise:g}"] = reduction_rows(
                fld, {"paper": cls_noise["paper"], "robust": cls_noise["robust"], "aware": cls_noise["aware"]},
                lf, f"σ={noise:g}")
    result["accuracy"] = acc_rows
    result["reference_truth"] = {"view_dependent_froxels": int(truth.sum()), "froxels": int(truth.size)}
    result["reduction_noisy"] = noisy_tables
    if not args.no_figures:
        confs = figures.pop("_confusions", [])
        fig = plots.plot_accuracy([r for r in acc_rows if r["method"] in ("paper", "robust", "aware")],
                                  title="Balanced accuracy, classroom")
        figures["accuracy"] = [str(p) for p in plots.save_figure(fig, fig_dir / "accuracy")]
        if confs:
            fig = plots.plot_material_classes(confs, titles=[f"{c.label}, σ = {args.headline_noise:g}" for c in confs])
            figures["material_classes"] = [str(p) for p in plots.save_figure(fig, fig_dir / "material_classes")]
    result["figures"] = figures
    result["total_seconds"] = time.perf_counter() - t0

    (out / f"{name}.json").write_text(json.dumps(result, indent=2, default=float) + "\n")
    (out / f"{name}.md").write_text(markdown(result, args) + "\n")
    log(f"wrote {out / (name + '.json')} and {out / (name + '.md')} ({result['total_seconds']:.0f} s)")
    return result


def _ssim_cell(r):
    return f"{r['ssim_mean']:.4f} ({r['ssim_min']:.4f})" if "ssim_mean" in r else "n/a"


def markdown(r, args) -> str:
    sc, m = r["scene"], r["machine"]
    lines = [
        f"# Classroom reduction table — {sc['rows']}×{sc['cols']} cameras, {sc['width']}×{sc['height']} px",
        "",
        f"`{r['command']}` — {r['date']}, device {m['device']} ({m.get('gpu') or m['cpu']}, "
        f"{m['cpu_count']} CPU threads), Warp {m['warp']}.",
        "",
        f"{r['field']['froxels']:,} froxels, {r['field']['rays']:,} rays of {sc['captured_rays']:,} captured "
        f"(rows × cols × W × H); froxelize {r['froxelize_seconds']:.2f} s. "
        f"Fristogram: {100 * r['fristogram']['fraction_seen_by_all']:.1f} % of the froxels are seen by all "
        f"{r['fristogram']['num_cameras']} cameras (median {r['fristogram']['median']}).",
        "",
        "## Rays kept and SSIM (noise-free capture)",
        "",
        f"SSIM: mean (min) over the original views rendered back from each field against the input views"
        f" — {r['ssim_source'] or 'not measured: froxwarp.render is not importable (SSIM columns missing)'}.",
        "",
        "| mode | classes | rays kept | % of capture | SSIM mean (min) | PSNR dB | reduce s |",
        "|---|---|---:|---:|---:|---:|---:|",
    ]
    for row in r["reduction"]:
        lines.append(f"| {row['mode']} | {row['classification'] or '–'} | {row['rays']:,} | {row['kept_percent']:.2f} % | "
                     f"{_ssim_cell(row)} | {row.get('psnr_mean', float('nan')):.2f} | {row['reduce_seconds']:.3f} |")
    p = r["paper"]
    lines += [
        f"| *paper: one ray per froxel* | | {p['one_ray_per_froxel']['rays']:,} | {p['one_ray_per_froxel']['percent']} % | "
        f"{p['one_ray_per_froxel']['ssim']} | | |",
        f"| *paper: τσ = 2, τz = 4* | | {p['std2_z4']['rays']:,} | {p['std2_z4']['percent']} % | {p['std2_z4']['ssim']} | | |",
        "",
        "Classes (noise-free): " + "; ".join(
            f"{k}: " + ", ".join(f"{n} {v:,}" for n, v in c["counts"].items()) for k, c in r["classification"].items()),
        "",
    ]
    for k, c in r["classification"].items():
        for w in c["warnings"]:
            lines.append(f"- warning ({k}): {w}")
    for noise, rows in r["reduction_noisy"].items():
        lines += ["", f"## Rays kept on a noisy capture (σ = {noise}), SSIM against the noise-free views", "",
                  "| mode | classes | rays kept | % of capture | SSIM mean (min) |", "|---|---|---:|---:|---:|"]
        for row in rows:
            lines.append(f"| {row['mode']} | {row['classification'] or '–'} | {row['rays']:,} | "
                         f"{row['kept_percent']:.2f} % | {_ssim_cell(row)} |")
    lines += [
        "", "## Classification accuracy (balanced accuracy = (TPR + TNR) / 2, per froxel)", "",
        "Positives: froxels whose majority material is glossy or metal (`material`), and of those only the ones "
        "that change colour by more than τσ across their rays in a noise-free, texture-free render (`reference`, "
        f"{r['reference_truth']['view_dependent_froxels']:,} froxels). Negatives: all froxels of diffuse materials. "
        "Predicted view-dependent: outlier or non-lambertian; undetermined (1 ray) froxels are not scored.", "",
        "| σ | method | BA material | BA reference | TPR ref | TNR | σ_n used |", "|---:|---|---:|---:|---:|---:|---:|",
    ]
    acc = r["accuracy"]
    for i in range(0, len(acc), 2):
        a, b = acc[i], acc[i + 1]
        lines.append(f"| {a['noise_sigma']:g} | {a['method']} | {a['balanced_accuracy']:.3f} | {b['balanced_accuracy']:.3f} | "
                     f"{b['tpr']:.3f} | {b['tnr']:.3f} | {a['noise_sigma_used']:.2f} |")
    if r["sweep"]:
        lines += ["", "## Rate–distortion sweep over τσ (SSIM on views " + args.sweep_views + ")", "",
                  "| series | τσ | rays kept | % of capture | SSIM |", "|---|---:|---:|---:|---:|"]
        for row in r["sweep"]:
            tau = "–" if row["std_threshold"] is None else f"{row['std_threshold']:g}"
            lines.append(f"| {row['series']} | {tau} | {row['rays']:,} | {row['kept_percent']:.2f} % | {row['ssim']:.4f} |")
    if r["figures"]:
        lines += ["", "Figures: " + ", ".join(f"`{Path(v[0]).name}`" for v in r["figures"].values())]
    return "\n".join(lines)


if __name__ == "__main__":
    main()
