"""froxwarp next to the paper's own figures, measured at the paper's classroom size (4×4 at 1920×1200).

Paper (Kremer, classroom scene rendered in Blender, 4×4 array): 4 × 4 × 1920 × 1200 = 36,864,000 rays;
a mean filter over every froxel keeps 3,185,991 (8.64 %) at SSIM 0.96419 (fig. 7c); the surface-aware
reduction with τσ = 2, τz = 4 keeps 10,483,959 (28.4 %) at SSIM 0.98384 (fig. 7d); the round trip
without reduction shows "a slight degradation" (fig. 7b, no number given); a view renders in 200 ms on
one core of an Intel i7-7700 @ 3.60 GHz; NeRF takes ~30 s per frame on a V100.

Here: froxwarp's own classroom (pyrender, not the Blender scene — ray counts and SSIMs are comparable in
kind, not digit for digit), full field and the ``mean-all``, ``median-lambertian`` and ``adaptive``
reductions (paper thresholds), SSIM / PSNR over all 16 original views, render time per view. Warp's CPU
backend runs every kernel on one core, so a CPU run is a one-core number like the paper's.

    python -m benchmarks.paper_comparison --device cpu
    python -m benchmarks.paper_comparison --device cuda
"""

from __future__ import annotations

import argparse
import sys
import time
from typing import Any

import numpy as np

PAPER = {
    "size": "4x4x1920x1200",
    "input_rays": 36_864_000,
    "mean_filter": {"rays": 3_185_991, "percent": 8.64, "ssim": 0.96419, "figure": "7c"},
    "surface_aware": {"rays": 10_483_959, "percent": 28.4, "ssim": 0.98384, "std_threshold": 2.0,
                      "z_threshold": 4.0, "figure": "7d"},
    "round_trip": {"ssim": None, "note": "'a slight degradation' (fig. 7b), no number given"},
    "render_ms_per_view": 200.0,
    "render_hardware": "one core of an Intel i7-7700 CPU @ 3.60GHz",
    "nerf_s_per_frame": 30.0,
    "nerf_hardware": "NVIDIA V100 (Mildenhall et al. 2020, quoted)",
}
DEFAULT_SIZE = "4x4x1920x1200"


def run(device_name: str = "cpu", *, size: str = DEFAULT_SIZE, views: str = "all", repeats: int | None = None
        ) -> dict[str, Any]:
    import froxwarp as fw
    from benchmarks.harness import DeviceQuality, device_of, load_scene, parse_size, summarise_quality, timed
    from froxwarp.classification import classify
    from froxwarp.transform import upload
    from froxwarp.reduction import reduce
    from froxwarp.rendering import Renderer

    device = device_of(device_name)
    rows, cols, w, h = parse_size(size)
    lf, scene_s = load_scene("classroom", rows, cols, w, h, cache=None if device.is_cpu else False)
    view_ids = list(range(lf.num_cameras)) if views == "all" else [int(v) for v in views.split(",")]
    repeats = repeats or (20 if device.is_cuda else 3)
    t_rep, t_warm = (3, 1) if device.is_cuda else (1, 0)
    resident = upload(lf, device)
    field, fro_t = timed(lambda: fw.froxelize(resident), device, repeats=t_rep, warmup=t_warm)
    cls, cls_t = timed(lambda: classify(field, assign=False), device, repeats=t_rep, warmup=t_warm)
    fields = {"full field": (field, {"median_s": 0.0})}
    for mode in ("mean-all", "median-lambertian", "adaptive"):
        fields[mode] = timed(lambda: reduce(field, mode, classification=cls if mode != "mean-all" else None),
                             device, repeats=t_rep, warmup=t_warm)
    quality = DeviceQuality(lf, device)
    centre = int(np.argmin(np.linalg.norm(lf.cameras.positions - lf.cameras.positions.mean(axis=0), axis=1)))
    out_fields = {}
    for name, (f, red_t) in fields.items():
        ren = Renderer(f)
        _, t_orig = timed(lambda: ren.render(lf.cameras[centre]), device, repeats=repeats, warmup=1)
        _, t_novel = timed(lambda: ren.render(lf.cameras.reference), device, repeats=repeats, warmup=1)
        per_view = []
        for k in view_ids:
            res = ren.render(lf.cameras[k])
            per_view.append({"camera": k, **quality.score(res.color_array, k, check=quality.checked < 1)})
        q = summarise_quality(per_view)
        out_fields[name] = {
            "rays": f.num_rays, "froxels": f.num_froxels, "percent": 100.0 * f.num_rays / lf.num_rays,
            "reduce_s": red_t["median_s"], "render_original_s": t_orig["median_s"],
            "render_original_min_s": t_orig["min_s"], "render_novel_s": t_novel["median_s"],
            **{k: v for k, v in q.items() if k != "views"}, "per_view": per_view,
        }
        print(f"  {name:>18}: {f.num_rays:>12,} rays ({100.0 * f.num_rays / lf.num_rays:6.2f} %), SSIM "
              f"{q['ssim_mean']:.5f}, render {t_orig['median_s'] * 1e3:.1f} ms", flush=True)
    return {
        "size": size, "scene": "classroom (froxwarp.scenes, pyrender)", "input_rays": lf.num_rays,
        "froxels": field.num_froxels, "scene_s": scene_s, "froxelize_s": fro_t["median_s"],
        "classify_s": cls_t["median_s"], "views": view_ids, "render_camera": centre, "render_repeats": repeats,
        "classification": cls.to_dict(), "fields": out_fields, "paper": PAPER,
        "quality_check_max_diff": quality.max_abs_diff_vs_reference,
    }


def markdown(result: dict[str, Any], info: dict[str, Any], folder=None) -> str:
    """The comparison table; adds the NeRF rows when ``nerf_<dev>.json`` is in ``folder`` (default results)."""
    from benchmarks.harness import fmt, md_table

    cuda = info["device"].startswith("cuda")
    dev = info.get("gpu") or info["cpu"]
    P = result["paper"]
    F = result["fields"]
    lines = [f"# froxwarp vs the paper's figures ({dev}, {info['device']})", "",
             f"Warp {info['warp']}; this run: {result['scene']} {result['size']} ({result['input_rays']:,} rays, "
             f"{result['froxels']:,} froxels); SSIM/PSNR over {len(result['views'])} original views; render time of "
             f"camera {result['render_camera']} (original view) and of the reference camera (novel view), median of "
             f"{result['render_repeats']} after a warm-up"
             + (" (CUDA events)." if cuda else " (Warp's CPU backend runs on one core, as the paper's figure; this "
                "machine may be shared, so CPU timings are noisy)."), "",
             "The paper's scene is Blender's classroom; ours is a pyrender classroom built for this project, so the "
             "numbers are comparable in kind, not digit for digit.", ""]
    rows = [
        ["input rays", fmt(P["input_rays"]), fmt(result["input_rays"])],
        ["round trip, no reduction: SSIM", "slight degradation (fig. 7b)", fmt(F["full field"]["ssim_mean"], 5)],
        ["mean filter (paper) / mean-all: rays kept", f"{P['mean_filter']['rays']:,} ({P['mean_filter']['percent']} %)",
         f"{F['mean-all']['rays']:,} ({F['mean-all']['percent']:.2f} %)"],
        ["mean filter / mean-all: SSIM", fmt(P["mean_filter"]["ssim"], 5), fmt(F["mean-all"]["ssim_mean"], 5)],
        ["τσ=2, τz=4: rays kept (ours: median-lambertian)",
         f"{P['surface_aware']['rays']:,} ({P['surface_aware']['percent']} %)",
         f"{F['median-lambertian']['rays']:,} ({F['median-lambertian']['percent']:.2f} %)"],
        ["τσ=2, τz=4: SSIM (ours: median-lambertian)", fmt(P["surface_aware"]["ssim"], 5),
         fmt(F["median-lambertian"]["ssim_mean"], 5)],
        ["τσ=2, τz=4 adaptive (outlier froxels: inlier median + outlier rays)", "–",
         f"{F['adaptive']['rays']:,} ({F['adaptive']['percent']:.2f} %), SSIM {F['adaptive']['ssim_mean']:.5f}"],
        ["render one view (τσ=2, τz=4 field)", f"{P['render_ms_per_view']:.0f} ms ({P['render_hardware']})",
         f"{F['median-lambertian']['render_original_s'] * 1e3:.1f} ms ({'GPU: ' + dev if cuda else 'one core of ' + dev})"],
        ["render one view (full field)", "–", f"{F['full field']['render_original_s'] * 1e3:.1f} ms"],
        ["transform (froxelize + classify + reduce)", "–",
         f"{(result['froxelize_s'] + result['classify_s'] + F['median-lambertian']['reduce_s']) * 1e3:.1f} ms"],
    ]
    from benchmarks.common import load_result

    nerf = load_result(f"nerf_{'cuda' if cuda else 'cpu'}", folder)
    if nerf and nerf.get("nerf"):
        n32 = next((r for r in nerf["nerf"] if r["precision"] == "fp32"), nerf["nerf"][0])
        fr = nerf.get("frame", {})
        ml = nerf["froxwarp"].get("median-lambertian", {})
        rows.append(["NeRF, one frame", f"~{P['nerf_s_per_frame']:.0f} s ({P['nerf_hardware']})",
                     f"{n32['seconds']:.2f} s fp32 at {n32['width']}×{n32['height']} on {nerf.get('torch_device')} "
                     f"({nerf['date']}, nerf_{'cuda' if cuda else 'cpu'}.json)"])
        if ml:
            rows.append(["NeRF / froxwarp, same frame and device", "30 s / 0.2 s = 150 (different machines)",
                         f"{n32['seconds'] / ml['median_s']:,.0f} (median-lambertian field, {fr.get('size', '?')})"])
    lines += md_table(["", "paper", "froxwarp (this run)"], rows)
    lines += ["", "| field | rays | kept % | SSIM mean | SSIM min | PSNR mean dB | render orig. ms | render novel ms |",
              "|---|---|---|---|---|---|---|---|"]
    for name, f in F.items():
        lines.append(f"| {name} | {f['rays']:,} | {f['percent']:.2f} | {f['ssim_mean']:.5f} | {f['ssim_min']:.5f} | "
                     f"{fmt(f['psnr_mean'], 2)} | {f['render_original_s'] * 1e3:.2f} | {f['render_novel_s'] * 1e3:.2f} |")
    c = result["classification"]
    lines += ["", f"Classification (paper rule, τσ = 2, τz = 4): {c['counts']}."]
    for wmsg in c.get("warnings", []):
        lines.append(f"Warning: {wmsg}.")
    return "\n".join(lines)


def write(result: dict[str, Any], device_name: str, name: str | None = None) -> int:
    from benchmarks.common import machine, write_result
    from benchmarks.harness import device_of

    device = device_of(device_name)
    info = machine(str(device))
    name = name or f"paper_{'cuda' if device.is_cuda else 'cpu'}"
    jp, mp = write_result(name, {"machine": info, **result}, markdown(result, info))
    print(f"wrote {jp} and {mp}")
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--size", default=DEFAULT_SIZE)
    parser.add_argument("--views", default="all")
    parser.add_argument("--repeats", type=int, default=None)
    parser.add_argument("--name", default=None)
    args = parser.parse_args(argv)
    t0 = time.perf_counter()
    result = run(args.device, size=args.size, views=args.views, repeats=args.repeats)
    result["seconds"] = time.perf_counter() - t0
    return write(result, args.device, args.name)


if __name__ == "__main__":
    sys.exit(main())
