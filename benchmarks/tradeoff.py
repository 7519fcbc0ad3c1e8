"""The speed/accuracy trade-off sweep on the classroom scene.

Knobs, varied one group at a time around the **native** setting (native raster ``s_lat = s_dep = 1``,
``median-lambertian`` reduction with the paper's τσ = 2, τz = 4, default render options):

* froxel scale: finer (0.5) and coarser (1.5 … 4) rasters, lateral and depth together or alone;
* reduction mode and thresholds: full field, mean-all, median-all, median-lambertian, adaptive
  (paper and robust outlier tests), τσ from 1 to 8;
* render options: hard z-buffer vs soft depth test widths, cameras blended, one splat per froxel,
  footprint margin, cell vs centroid anchor, hole filling;
* two fast combinations (coarse raster + mean-all, + one splat per froxel).

For each setting: transform time (froxelize + classify + reduce), render time of one view (median of
repeats), froxels, rays kept, field memory, SSIM / PSNR over the original views and over leave-one-out
views (the camera is removed before froxelizing, then rendered and compared with its own capture).
Writes ``tradeoff_<dev>.json`` / ``.md`` and a Pareto plot ``tradeoff_<dev>.png`` / ``.svg`` with the
paper's two classroom points (8.64 % / 0.964 and 28.4 % / 0.984).

    python -m benchmarks.tradeoff --device cpu
    python -m benchmarks.tradeoff --device cuda --size 4x4x1920x1200
"""

from __future__ import annotations

import argparse
import dataclasses
import gc
import sys
import time
from typing import Any

import numpy as np

from froxwarp.raster import RasterOptions

from benchmarks.harness import (
    device_of,
    fmt,
    load_scene,
    md_table,
    memory_high_water,
    parse_size,
    summarise_quality,
    timed,
    write_plotted,
)

DEFAULT_SIZES = {"cpu": "4x4x480x300", "cuda": "4x4x1920x1200"}
#: Renders whose device SSIM/PSNR is also computed by froxwarp.metrics on the host (agreement check).
CROSS_CHECKS = 2
#: The paper's classroom points (4×4, 1920×1200): (rays kept % of capture, SSIM, label).
PAPER_POINTS = [(8.64, 0.96419, "paper: mean filter (fig. 7c)"),
                (28.4, 0.98384, "paper: τσ=2, τz=4 (fig. 7d)")]


@dataclasses.dataclass(frozen=True)
class Setting:
    """One point of the sweep."""

    name: str
    group: str
    lateral_scale: float = 1.0
    depth_scale: float = 1.0
    mode: str | None = "median-lambertian"  # None: the full field
    method: str = "paper"
    std_threshold: float = 2.0
    z_threshold: float = 4.0
    render: tuple[tuple[str, Any], ...] = ()

    @property
    def grid_key(self) -> tuple[float, float]:
        return (self.lateral_scale, self.depth_scale)

    @property
    def needs_classes(self) -> bool:
        return self.mode in ("median-lambertian", "adaptive")

    @property
    def class_key(self) -> tuple:
        return (self.method, self.std_threshold, self.z_threshold) if self.needs_classes else ()

    def describe(self) -> dict[str, Any]:
        return {"lateral_scale": self.lateral_scale, "depth_scale": self.depth_scale,
                "mode": self.mode or "full", "method": self.method if self.needs_classes else None,
                "std_threshold": self.std_threshold if self.needs_classes else None,
                "z_threshold": self.z_threshold if self.needs_classes else None,
                "render": {k: dataclasses.asdict(v) if dataclasses.is_dataclass(v) else v for k, v in self.render}}


def default_settings(quick: bool = False) -> list[Setting]:
    """The sweep (``quick``: a handful, for smoke tests)."""
    S = Setting
    if quick:
        return [S("native", "baseline"), S("full field", "reduction", mode=None),
                S("mean-all", "reduction", mode="mean-all"), S("scale 2", "scale", 2.0, 2.0),
                S("scale 0.5", "scale", 0.5, 0.5), S("hard z-buffer", "render", render=(("soft_depth", None),)),
                S("fast: scale 2 + mean-all + 1 splat/froxel", "combo", 2.0, 2.0, mode="mean-all",
                  render=(("mode", "froxels"), ("blend", 1), ("soft_depth", None)))]
    out = [S("native", "baseline")]
    # reduction mode and thresholds (native raster)
    out += [S("full field", "reduction", mode=None), S("mean-all", "reduction", mode="mean-all"),
            S("median-all", "reduction", mode="median-all"),
            S("adaptive (paper z)", "reduction", mode="adaptive"),
            S("adaptive (robust z)", "reduction", mode="adaptive", method="robust"),
            S("median-lambertian aware", "reduction", method="aware")]
    out += [S(f"median-lambertian τσ={t:g}", "threshold", std_threshold=t) for t in (1.0, 4.0, 8.0)]
    out += [S("adaptive (robust z) τz=3", "threshold", mode="adaptive", method="robust", z_threshold=3.0)]
    # froxel scale
    for lat, dep in ((0.5, 0.5), (1.0, 0.5), (0.5, 1.0), (1.5, 1.5), (2.0, 2.0), (1.0, 2.0), (2.0, 1.0),
                     (3.0, 3.0), (4.0, 4.0)):
        out.append(S(f"scale {lat:g}×{dep:g}" if lat != dep else f"scale {lat:g}", "scale", lat, dep))
    out += [S("scale 0.5 full field", "scale", 0.5, 0.5, mode=None), S("scale 2 full field", "scale", 2.0, 2.0, mode=None)]
    # render options (native raster, median-lambertian)
    out += [S("hard z-buffer", "render", render=(("soft_depth", None),)),
            S("soft depth 1", "render", render=(("soft_depth", 1.0),)),
            S("soft depth 4", "render", render=(("soft_depth", 4.0),)),
            S("blend 1 camera", "render", render=(("blend", 1),)),
            S("blend 2 cameras", "render", render=(("blend", 2),)),
            S("one splat per froxel", "render", render=(("mode", "froxels"),)),
            S("footprint margin 0.5 px", "render", render=(("raster", RasterOptions(footprint_margin=0.5)),)),
            S("centroid anchor", "render", render=(("anchor", "centroid"),)),
            S("fill holes", "render", render=(("raster", RasterOptions(fill_holes=True)),))]
    # fast combinations
    out += [S("fast: scale 2 + mean-all", "combo", 2.0, 2.0, mode="mean-all"),
            S("fast: scale 2 + mean-all + 1 splat/froxel", "combo", 2.0, 2.0, mode="mean-all",
              render=(("mode", "froxels"), ("blend", 1), ("soft_depth", None))),
            S("fast: mean-all + 1 splat/froxel", "combo", mode="mean-all",
              render=(("mode", "froxels"), ("blend", 1), ("soft_depth", None))),
            S("accurate: τσ=1 + hard z-buffer", "combo", std_threshold=1.0, render=(("soft_depth", None),)),
            S("accurate: full field + hard z-buffer", "combo", mode=None, render=(("soft_depth", None),))]
    return out


def _parse_list(text: str | None, n: int, default: list[int]) -> list[int]:
    if text is None:
        return default
    if text == "all":
        return list(range(n))
    if text == "none":
        return []
    out = [int(x) for x in text.split(",") if x.strip()]
    for k in out:
        if not 0 <= k < n:
            raise SystemExit(f"camera {k} outside 0..{n - 1}")
    return out


def default_loo(cameras) -> list[int]:
    """Two interior cameras on a diagonal (5 and 10 on a 4×4 array); the centre-nearest one for 3×N."""
    r, c = cameras.rows, cameras.cols
    if r >= 4 and c >= 4:
        return [cameras.index(1, 1), cameras.index(r - 2, c - 2)]
    d = np.linalg.norm(cameras.positions - cameras.positions.mean(axis=0), axis=1)
    return [int(np.argmin(d))] if len(cameras) > 1 else []


class _GridState:
    """Fields of one raster: the full field of all cameras and of each leave-one-out subset, and the
    classifications / reductions made from them (cached per key)."""

    def __init__(self, resident, loo_resident: dict, lat: float, dep: float, device, repeats: int, warmup: int):
        import froxwarp as fw
        from froxwarp.grid import FroxelGrid

        self.key = (lat, dep)
        self.device, self.repeats, self.warmup = device, repeats, warmup
        grid = FroxelGrid.from_cameras(resident.lightfield.cameras, lateral_scale=lat, depth_scale=dep)
        self.full, self.froxelize_t = timed(lambda: fw.froxelize(resident, grid), device, repeats=repeats,
                                            warmup=warmup)
        self.loo_full = {}
        for k, rest in loo_resident.items():
            g = FroxelGrid.from_cameras(rest.lightfield.cameras, lateral_scale=lat, depth_scale=dep)
            self.loo_full[k] = fw.froxelize(rest, g)
        self._cls: dict[tuple, Any] = {}
        self._red: dict[tuple, Any] = {}

    def classification(self, which, s: Setting):
        from froxwarp.classification import classify

        key = (which, s.class_key)
        if key not in self._cls:
            field = self.full if which == "all" else self.loo_full[which]
            kw = dict(method=s.method, std_threshold=s.std_threshold, z_threshold=s.z_threshold, assign=False)
            if which == "all":
                self._cls[key] = timed(lambda: classify(field, **kw), self.device, repeats=self.repeats,
                                       warmup=self.warmup)
            else:
                self._cls[key] = (classify(field, **kw), None)
        return self._cls[key]

    def reduced(self, which, s: Setting):
        """(field, reduce timing or None) for a setting; the full field itself when ``mode`` is None."""
        from froxwarp.reduction import reduce

        field = self.full if which == "all" else self.loo_full[which]
        if s.mode is None:
            return field, {"median_s": 0.0}
        key = (which, s.mode, s.class_key)
        if key not in self._red:
            cls = self.classification(which, s)[0] if s.needs_classes else None
            if which == "all":
                self._red[key] = timed(lambda: reduce(field, s.mode, classification=cls), self.device,
                                       repeats=self.repeats, warmup=self.warmup)
            else:
                self._red[key] = (reduce(field, s.mode, classification=cls), None)
        return self._red[key]


def run(device_name: str = "cpu", *, size: str | None = None, scene: str = "classroom", views: str | None = None,
        loo: str | None = None, repeats: int | None = None, settings: list[Setting] | None = None,
        quick: bool = False, timing_view: int | None = None) -> dict[str, Any]:
    """Run the sweep; returns the JSON-ready result (see module docstring)."""
    from froxwarp.rendering import Renderer

    device = device_of(device_name)
    tag = "cuda" if device.is_cuda else "cpu"
    size = size or DEFAULT_SIZES[tag]
    rows_, cols_, w, h = parse_size(size)
    from froxwarp.transform import upload

    lf, scene_s = load_scene(scene, rows_, cols_, w, h, cache=None if device.is_cpu else False)
    cams = lf.cameras
    view_ids = _parse_list(views, len(cams), list(range(len(cams))))
    loo_ids = _parse_list(loo, len(cams), default_loo(cams))
    if timing_view is None:
        d = np.linalg.norm(cams.positions - cams.positions.mean(axis=0), axis=1)
        timing_view = int(np.argmin(d))
    repeats = repeats or (10 if device.is_cuda else 5)
    t_repeats, t_warmup = (3, 1) if device.is_cuda else (1, 0)
    settings = settings or default_settings(quick)
    from benchmarks.harness import DeviceQuality

    quality = DeviceQuality(lf, device)
    _warm_up(device)
    # inputs resident on the device: transform times exclude the host→device copy (zero-copy on the CPU)
    resident = upload(lf, device)
    loo_resident = {k: upload(lf.without_camera(k), device) for k in loo_ids}

    results: list[dict[str, Any]] = []
    order = sorted(range(len(settings)), key=lambda i: (settings[i].grid_key != (1.0, 1.0), settings[i].grid_key))
    state: _GridState | None = None
    t_start = time.perf_counter()
    for i in order:
        s = settings[i]
        row: dict[str, Any] = {"name": s.name, "group": s.group, **s.describe()}
        try:
            if state is None or state.key != s.grid_key:
                state = None
                gc.collect()
                state = _GridState(resident, loo_resident, s.lateral_scale, s.depth_scale, device, t_repeats,
                                   t_warmup)
            row.update(_measure(s, state, lf, view_ids, loo_ids, quality, timing_view, repeats, Renderer))
        except Exception as exc:  # noqa: BLE001 - one failing setting is a result, not the end of the sweep
            row["error"] = f"{type(exc).__name__}: {exc}"
        results.append(row)
        if "error" in row:
            print(f"  {s.name:>44}: failed: {row['error']}", flush=True)
        else:
            print(f"  {s.name:>44}: {row['kept_percent']:6.2f} % rays, render {row['render_s'] * 1e3:8.2f} ms, "
                  f"transform {row['transform_s'] * 1e3:8.1f} ms, SSIM {row['ssim_mean']:.4f}"
                  + (f", LOO {row['loo_ssim_mean']:.4f}" if "loo_ssim_mean" in row else ""), flush=True)
    results.sort(key=lambda r: [s.name for s in settings].index(r["name"]))
    return {
        "scene": scene, "size": size, "rays": lf.num_rays, "scene_seconds": scene_s,
        "views": view_ids, "loo_cameras": loo_ids, "timing_view": timing_view, "render_repeats": repeats,
        "transform_repeats": t_repeats,
        "quality_backend": "Warp kernels (froxwarp.metrics.WarpSSIM): froxwarp.metrics' definition (scikit-image's SSIM, "
                           f"7x7 uniform window, float64), cross-checked against froxwarp.metrics on {quality.checked} "
                           f"renders: max difference {quality.max_abs_diff_vs_reference:.1e}",
        "sweep_seconds": time.perf_counter() - t_start, "peak_device_bytes": memory_high_water(device),
        "results": results, "highlights": highlights(results), "paper_points": PAPER_POINTS,
    }


def _warm_up(device) -> None:
    """Load / compile every kernel once on a tiny analytic light field, so no setting pays for it."""
    import froxwarp as fw
    from benchmarks.common import slanted_plane_lightfield
    from froxwarp.aware import AwareOptions
    from froxwarp.classification import classify
    from froxwarp.reduction import reduce
    from froxwarp.rendering import Renderer

    lf = slanted_plane_lightfield(2, 2, 32, 20)
    f = fw.froxelize(lf, device=device)
    for method in ("paper", "robust", "aware"):
        c = classify(f, method=method, **({"aware": AwareOptions(noise_sigma=0.0)} if method == "aware" else {}))
    for mode in ("mean-all", "median-all", "median-lambertian", "adaptive"):
        r = reduce(f, mode, classification=c if mode in ("median-lambertian", "adaptive") else None)
    ren = Renderer(r)
    for opts in ({}, {"soft_depth": None}, {"mode": "froxels"}, {"raster": RasterOptions(fill_holes=True)}):
        ren.render(lf.cameras[0], **opts)
        ren.render(lf.cameras.reference, **opts)


def _measure(s: Setting, state: _GridState, lf, view_ids, loo_ids, quality, timing_view, repeats, Renderer):
    opts = dict(s.render)
    cls_t = state.classification("all", s)[1] if s.needs_classes else {"median_s": 0.0}
    field, red_t = state.reduced("all", s)
    renderer = Renderer(field)
    _, render_t = timed(lambda: renderer.render(lf.cameras[timing_view], **opts), state.device, repeats=repeats,
                        warmup=1)
    per_view, coverage = [], []
    for k in view_ids:
        res = renderer.render(lf.cameras[k], **opts)
        q = quality.score(res.color_array, k, check=quality.checked < CROSS_CHECKS)
        per_view.append({"camera": k, **q, "coverage": res.coverage})
        coverage.append(res.coverage)
    out: dict[str, Any] = {
        "froxels": field.num_froxels, "rays_kept": field.num_rays,
        "kept_percent": 100.0 * field.num_rays / max(1, lf.num_rays), "field_bytes": field.nbytes,
        "froxelize_s": state.froxelize_t["median_s"], "classify_s": cls_t["median_s"], "reduce_s": red_t["median_s"],
        "render_s": render_t["median_s"], "render_min_s": render_t["min_s"],
        "coverage_mean": float(np.mean(coverage)) if coverage else None,
    }
    out["transform_s"] = out["froxelize_s"] + out["classify_s"] + out["reduce_s"]
    out.update({k: v for k, v in summarise_quality(per_view).items() if k != "views"})
    loo_rows = []
    for k in loo_ids:
        f_loo, _ = state.reduced(k, s)
        r = Renderer(f_loo)
        t0 = time.perf_counter()
        res = r.render(lf.cameras[k], **opts)
        sec = time.perf_counter() - t0
        loo_rows.append({"camera": k, **quality.score(res.color_array, k), "coverage": res.coverage,
                         "rays_kept": f_loo.num_rays, "render_wall_s": sec})
    if loo_rows:
        sq = summarise_quality(loo_rows)
        out.update({"loo_ssim_mean": sq["ssim_mean"], "loo_ssim_min": sq["ssim_min"],
                    "loo_psnr_mean": sq["psnr_mean"], "loo_coverage_mean": float(np.mean([r["coverage"] for r in loo_rows]))})
    out["per_view"] = per_view
    out["loo"] = loo_rows
    return out


# -- analysis ------------------------------------------------------------------------------------------

def pareto_front(points: list[tuple[float, float]]) -> list[int]:
    """Indices of the points not dominated in (cost ↓, quality ↑)."""
    front = []
    for i, (c, q) in enumerate(points):
        # exact ties: only the first of equal points stays on the front
        dominated = any((c2 <= c and q2 >= q) and (c2 < c or q2 > q or j < i)
                        for j, (c2, q2) in enumerate(points) if j != i)
        if not dominated:
            front.append(i)
    return sorted(front, key=lambda i: points[i][0])


def highlights(results: list[dict[str, Any]]) -> dict[str, Any]:
    """The native row, and the best settings that render faster than it / are more accurate than it."""
    ok = [r for r in results if "error" not in r]
    native = next((r for r in ok if r["name"] == "native"), None)
    if native is None:
        return {}
    faster = [r for r in ok if r["render_s"] < native["render_s"] and r is not native]
    better = [r for r in ok if r["ssim_mean"] > native["ssim_mean"] and r is not native]
    better_loo = [r for r in ok if r.get("loo_ssim_mean", -1) > native.get("loo_ssim_mean", 2) and r is not native]
    pick = lambda rows, key, rev: sorted(rows, key=key, reverse=rev)[0]["name"] if rows else None  # noqa: E731
    return {
        "native": native["name"],
        "faster_than_native_best_ssim": pick(faster, lambda r: r["ssim_mean"], True),
        "fastest": pick(faster, lambda r: r["render_s"], False),
        "more_accurate_than_native_fastest": pick(better, lambda r: r["render_s"], False),
        "most_accurate": pick(better, lambda r: r["ssim_mean"], True),
        "more_accurate_loo_best": pick(better_loo, lambda r: r["loo_ssim_mean"], True),
        "faster_scale_best_ssim": pick([r for r in faster if r.get("group") == "scale"], lambda r: r["ssim_mean"], True),
        "more_accurate_scale": pick([r for r in better + better_loo if r.get("group") == "scale"],
                                    lambda r: r.get("loo_ssim_mean", r["ssim_mean"]), True),
        "fewest_rays_at_least_native_ssim": pick([r for r in ok if r["ssim_mean"] >= native["ssim_mean"]
                                                  and r["rays_kept"] < native["rays_kept"]],
                                                 lambda r: r["rays_kept"], False),
    }


def plot(result: dict[str, Any], stem) -> list[str]:
    """Pareto plots (render time vs SSIM, rays kept vs SSIM, transform time vs SSIM) → PNG and SVG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = [r for r in result["results"] if "error" not in r]
    if not rows:
        return []
    groups = sorted({r["group"] for r in rows})
    colors = {g: c for g, c in zip(groups, plt.rcParams["axes.prop_cycle"].by_key()["color"] * 3)}
    fig, axes = plt.subplots(1, 3, figsize=(17, 5.6), layout="constrained")
    panels = [("render_s", 1e3, "render time per view (ms)"), ("kept_percent", 1.0, "rays kept (% of capture)"),
              ("transform_s", 1e3, "transform time: froxelize + classify + reduce (ms)")]
    for ax, (key, scale, label) in zip(axes, panels):
        x = [r[key] * scale for r in rows]
        for g in groups:
            sel = [i for i, r in enumerate(rows) if r["group"] == g]
            ax.scatter([x[i] for i in sel], [rows[i]["ssim_mean"] for i in sel], color=colors[g], label=g, s=30,
                       zorder=3)
            if any("loo_ssim_mean" in rows[i] for i in sel):
                ax.scatter([x[i] for i in sel if "loo_ssim_mean" in rows[i]],
                           [rows[i]["loo_ssim_mean"] for i in sel if "loo_ssim_mean" in rows[i]],
                           facecolors="none", edgecolors=colors[g], s=30, zorder=3)
        front = pareto_front([(x[i], r["ssim_mean"]) for i, r in enumerate(rows)])
        ax.plot([x[i] for i in front], [rows[i]["ssim_mean"] for i in front], "k--", lw=1, zorder=2,
                label="Pareto front (original views)")
        for i in front:
            ax.annotate(rows[i]["name"], (x[i], rows[i]["ssim_mean"]), fontsize=6, xytext=(3, -8),
                        textcoords="offset points")
        nat = next((i for i, r in enumerate(rows) if r["name"] == "native"), None)
        if nat is not None:
            ax.scatter([x[nat]], [rows[nat]["ssim_mean"]], marker="*", s=180, color="k", zorder=4, label="native")
        if key == "kept_percent":
            for kp, ss, lab in result["paper_points"]:
                ax.scatter([kp], [ss], marker="D", s=60, color="crimson", zorder=5)
                ax.annotate(lab, (kp, ss), fontsize=7, color="crimson", xytext=(4, 4), textcoords="offset points")
        else:
            for _, ss, lab in result["paper_points"]:
                ax.axhline(ss, color="crimson", lw=0.8, ls=":")
        ax.set_xscale("log")
        ax.set_xlabel(label)
        ax.set_ylabel("SSIM (filled: original views, hollow: leave-one-out)")
        ax.grid(True, which="both", alpha=0.3)
    axes[0].legend(fontsize=7, loc="lower right")
    fig.suptitle(f"froxwarp speed/accuracy trade-off — {result['scene']} {result['size']} on {result['device_label']}"
                 " (red: the paper's classroom points, 4×4 at 1920×1200)", fontsize=10)
    out = []
    for ext in ("png", "svg"):
        path = f"{stem}.{ext}"
        fig.savefig(path, dpi=120 if ext == "png" else None)
        out.append(path)
    plt.close(fig)
    return out


def markdown(result: dict[str, Any], info: dict[str, Any], plots: list[str]) -> str:
    dev = info.get("gpu") or info["cpu"]
    lines = [f"# Speed/accuracy trade-off ({dev}, {info['device']})", "",
             f"Warp {info['warp']}; scene `{result['scene']}` {result['size']} ({result['rays']:,} rays); quality over "
             f"{len(result['views'])} original views and leave-one-out cameras {result['loo_cameras']} "
             f"(SSIM/PSNR by {result['quality_backend']}, colour 0–1). Render time: camera {result['timing_view']}, "
             f"median of {result['render_repeats']} after a warm-up"
             + (" (CUDA events)" if info["device"].startswith("cuda") else
                " (Warp's CPU backend: one core; other work may share this machine's 2 cores, so timings are noisy)")
             + f". Transform time = froxelize + classify + reduce (median of {result['transform_repeats']}). "
             "Memory = the field's arrays (reduced fields share the per-froxel statistics of the full field).", ""]
    if plots:
        lines += [f"![Pareto plot]({plots[0].split('/')[-1]})", ""]
    rows = [r for r in result["results"]]
    header = ["setting", "group", "froxels", "rays kept", "kept %", "field MiB", "transform ms", "render ms",
              "render min ms", "SSIM", "PSNR dB", "LOO SSIM", "LOO PSNR", "coverage"]
    body = []
    for r in rows:
        if "error" in r:
            body.append([r["name"], r["group"], f"failed: {r['error']}"] + [""] * (len(header) - 3))
            continue
        body.append([("**native**" if r["name"] == "native" else r["name"]), r["group"], fmt(r["froxels"]),
                     fmt(r["rays_kept"]), fmt(r["kept_percent"], 2), fmt(r["field_bytes"] / 2**20, 1),
                     fmt(r["transform_s"] * 1e3, 1), fmt(r["render_s"] * 1e3, 2), fmt(r["render_min_s"] * 1e3, 2),
                     fmt(r["ssim_mean"], 4),
                     fmt(r["psnr_mean"], 2), fmt(r.get("loo_ssim_mean"), 4), fmt(r.get("loo_psnr_mean"), 2),
                     fmt(r["coverage_mean"], 3)])
    lines += md_table(header, body)
    hl = result.get("highlights") or {}
    by = {r["name"]: r for r in rows if "error" not in r}
    if hl and "native" in by:
        n = by["native"]

        def line(label, name, extra=""):
            if not name:
                return f"- {label}: none in this sweep."
            r = by[name]
            return (f"- {label}: **{name}** — render {r['render_s'] * 1e3:.2f} ms vs native {n['render_s'] * 1e3:.2f} ms "
                    f"({n['render_s'] / r['render_s']:.2f}× the speed), SSIM {r['ssim_mean']:.4f} vs {n['ssim_mean']:.4f}, "
                    f"LOO SSIM {fmt(r.get('loo_ssim_mean'), 4)} vs {fmt(n.get('loo_ssim_mean'), 4)}, "
                    f"{r['kept_percent']:.2f} % vs {n['kept_percent']:.2f} % rays{extra}.")

        lines += ["", "## How to choose", "",
                  line("Faster than native, best SSIM among those", hl.get("faster_than_native_best_ssim")),
                  line("Fastest", hl.get("fastest")),
                  line("More accurate than native, fastest among those", hl.get("more_accurate_than_native_fastest")),
                  line("Most accurate (original views)", hl.get("most_accurate")),
                  line("Most accurate on leave-one-out views", hl.get("more_accurate_loo_best")),
                  line("Fewer rays than native at native SSIM or better", hl.get("fewest_rays_at_least_native_ssim")),
                  line("Froxel scale only: faster than native, best SSIM", hl.get("faster_scale_best_ssim")),
                  line("Froxel scale only: more accurate than native (original or leave-one-out views)",
                       hl.get("more_accurate_scale"))]
    lines += ["", f"Paper (4×4 at 1920×1200): mean filter 8.64 % of the rays at SSIM 0.964; τσ = 2, τz = 4 "
              f"28.4 % at SSIM 0.984. This run: {result['size']}."]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--size", default=None, help="ROWSxCOLSxWIDTHxHEIGHT (default cpu 4x4x480x300, cuda 4x4x1920x1200)")
    parser.add_argument("--scene", default="classroom", choices=("classroom", "slanted-plane"))
    parser.add_argument("--views", default=None, help="original views scored: all (default), none or a comma list")
    parser.add_argument("--loo", default=None, help="leave-one-out cameras: comma list, none (default: 2 interior)")
    parser.add_argument("--repeats", type=int, default=None, help="render timing repeats")
    parser.add_argument("--quick", action="store_true", help="a handful of settings (smoke test)")
    parser.add_argument("--name", default=None)
    args = parser.parse_args(argv)
    return write(run(args.device, size=args.size, scene=args.scene, views=args.views, loo=args.loo,
                     repeats=args.repeats, quick=args.quick), args.device, args.name)


def write(result: dict[str, Any], device_name: str, name: str | None = None) -> int:
    write_plotted("tradeoff", result, device_name, plot=plot, markdown=markdown, name=name)
    return 0


if __name__ == "__main__":
    sys.exit(main())
