"""Render benchmark: one 1920×1200 view from the full and the reduced classroom fields (4×4 × 1920×1200).

Times a view per field (full; reduced ``mean-all`` = one ray per froxel, the paper's fig. 7c; reduced
``adaptive``, fig. 7d) × renderer configuration × target (an original camera and a novel view at the
array centre), with the DIBR baseline beside it, and reports seconds per view and per stage:

* CPU (Warp's CPU backend runs a launch on one core): warm-up, then ``--repeats`` renders; the median of
  the wall clock and of the thread's CPU time (the CPU time is what a shared machine cannot inflate).
* CUDA: CUDA events around each render (``wp.Event(enable_timing=True)``), after a warm-up; per-stage
  times from events recorded between the stages (``time_stages=True``, separate runs).

Renderer configurations:

``quality``  the default: ``mode="rays"`` (each chosen ray its own splat), soft depth test (2 slices).
``fast``     ``mode="froxels", soft_depth=None``: one splat per froxel, hard z-buffer (the paper's scheme).

Quality: SSIM/PSNR of the original views from each field (round trip, views ``--views``) and, with
``--loo``, leave-one-out of camera 5 (froxwarp vs DIBR on the same view).

    python benchmarks/render_bench.py --device cpu                    # this 2-core CPU machine
    python benchmarks/render_bench.py --device cuda:0                 # a GPU machine
    python benchmarks/render_bench.py --device cpu --width 480 --height 300 --repeats 3

Results: ``benchmarks/results/render_<cpu|cuda>_<W>x<H>.json`` and ``.md`` (machine, card, Warp version).
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np
import warp as wp

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from benchmarks.common import machine, write_result  # noqa: E402

import froxwarp as fw  # noqa: E402
from froxwarp import metrics  # noqa: E402
from froxwarp.dibr import DibrRenderer  # noqa: E402
from froxwarp.reduction import reduce  # noqa: E402
from froxwarp.rendering import Renderer  # noqa: E402

CONFIGS = {
    "quality": {},
    "fast": {"mode": "froxels", "soft_depth": None},
}


def time_view(fn, device, repeats: int, warmup: int = 2) -> dict:
    """Median seconds of ``fn()`` (one render): CUDA events on GPUs; wall clock and thread CPU time on CPU."""
    for _ in range(warmup):
        fn()
    wall, cpu = [], []
    if device.is_cuda:
        for _ in range(repeats):
            a, b = wp.Event(device, enable_timing=True), wp.Event(device, enable_timing=True)
            wp.synchronize_device(device)
            t0 = time.perf_counter()
            wp.record_event(a)
            fn()
            wp.record_event(b)
            wp.synchronize_event(b)
            wall.append(time.perf_counter() - t0)
            cpu.append(wp.get_event_elapsed_time(a, b) / 1000.0)
        return {"seconds": statistics.median(cpu), "gpu_seconds": cpu, "host_wall_seconds": statistics.median(wall)}
    for _ in range(repeats):
        t0, c0 = time.perf_counter(), time.thread_time()
        fn()
        wall.append(time.perf_counter() - t0)
        cpu.append(time.thread_time() - c0)
    return {"seconds": statistics.median(cpu), "cpu_seconds": cpu, "wall_seconds": statistics.median(wall)}


def stage_times(renderer, camera, options, repeats: int) -> dict:
    runs = [renderer.render(camera, time_stages=True, **options).timings for _ in range(max(1, repeats))]
    return {k: statistics.median(r[k] for r in runs) for k in runs[0]}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--device", default="cuda:0" if wp.get_cuda_device_count() else "cpu")
    ap.add_argument("--width", type=int, default=1920)
    ap.add_argument("--height", type=int, default=1200)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--views", default="0,5,10,15", help="cameras for the round-trip quality ('all' = 16)")
    ap.add_argument("--loo", action=argparse.BooleanOptionalAction, default=True,
                    help="leave-one-out of camera 5 (froxelizes 15 views once more)")
    ap.add_argument("--fields", default="full,mean-all,adaptive")
    ap.add_argument("--name", default=None, help="result file stem (default render_<cpu|cuda>_<W>x<H>)")
    args = ap.parse_args(argv)

    wp.config.log_level = 30
    wp.init()
    device = wp.get_device(args.device)
    import froxwarp.scenes as scenes

    t0 = time.perf_counter()
    scene = scenes.render_classroom(rows=4, cols=4, width=args.width, height=args.height)
    lf = scene.lightfield
    t_scene = time.perf_counter() - t0
    print(f"classroom {lf} ({'cache' if scene.cached else 'rendered'} in {t_scene:.1f} s)", flush=True)

    t0 = time.perf_counter()
    field = fw.froxelize(lf, device=device)
    wp.synchronize_device(device)
    t_frox = time.perf_counter() - t0
    fields = {"full": field}
    for mode in [m for m in args.fields.split(",") if m != "full"]:
        fields[mode] = reduce(field, mode)
    wp.synchronize_device(device)
    print(f"froxelize {t_frox:.2f} s: {field}", flush=True)

    cams = lf.cameras
    original = cams[5]
    novel = cams.reference  # the array centre: between cameras 5, 6, 9, 10
    targets = {"original (camera 5)": original, "novel (array centre)": novel}
    views = list(range(len(cams))) if args.views == "all" else [int(v) for v in args.views.split(",")]

    rows = []
    for fname, f in fields.items():
        renderer = Renderer(f)
        for cname, opts in CONFIGS.items():
            for tname, cam in targets.items():
                t = time_view(lambda: renderer.render(cam, **opts), device, args.repeats)
                st = stage_times(renderer, cam, opts, 3)
                row = {"field": fname, "rays": f.num_rays, "froxels": f.num_froxels, "config": cname,
                       "options": {k: v for k, v in opts.items()}, "target": tname, **t, "stages": st}
                rows.append(row)
                print(f"{fname:>9} {cname:>8} {tname:<22} {t['seconds'] * 1e3:9.2f} ms  "
                      + " ".join(f"{k}={v * 1e3:.2f}" for k, v in st.items()), flush=True)
    dib = DibrRenderer(lf, device=device)
    dibr_rows = []
    for tname, cam in targets.items():
        excl = [5] if cam is original else []
        t = time_view(lambda: dib.render(cam, exclude=excl), device, args.repeats)
        st = dib.render(cam, exclude=excl, time_stages=True).timings
        dibr_rows.append({"target": tname, "exclude": excl, **t, "stages": st})
        print(f"     dibr  4 views {tname:<22} {t['seconds'] * 1e3:9.2f} ms", flush=True)

    quality = []
    for fname, f in fields.items():
        renderer = Renderer(f)
        for cname, opts in CONFIGS.items():
            ss, ps = [], []
            for k in views:
                res = renderer.render(cams[k], **opts)
                gt = lf.color_float(0, k)
                ss.append(metrics.ssim(gt, res.color))
                ps.append(metrics.psnr(gt, res.color))
            quality.append({"field": fname, "config": cname, "views": views, "ssim_mean": float(np.mean(ss)),
                            "ssim_min": float(np.min(ss)), "psnr_mean": float(np.mean(ps)), "ssim": ss, "psnr": ps})
            print(f"round trip {fname:>9} {cname:>8}: SSIM mean {np.mean(ss):.4f} min {np.min(ss):.4f}, "
                  f"PSNR {np.mean(ps):.2f} dB", flush=True)

    loo = None
    if args.loo:
        k = 5
        sub = fw.froxelize(lf.without_camera(k), device=device)
        gt = lf.color_float(0, k)
        loo = {"camera": k}
        for cname, opts in CONFIGS.items():
            res = Renderer(sub).render(cams[k], **opts)
            loo[f"froxwarp_{cname}"] = {"psnr": metrics.psnr(gt, res.color), "ssim": metrics.ssim(gt, res.color),
                                        "holes": res.num_holes}
        res = dib.render(cams[k], exclude=[k])
        loo["dibr"] = {"psnr": metrics.psnr(gt, res.color), "ssim": metrics.ssim(gt, res.color), "holes": res.num_holes}
        print("leave-one-out camera 5:", {a: {b: round(c, 4) for b, c in v.items()} for a, v in loo.items()
                                          if isinstance(v, dict)}, flush=True)

    info = machine(str(device))
    kind = "cuda" if device.is_cuda else "cpu"
    name = args.name or f"render_{kind}_{args.width}x{args.height}"
    payload = {"machine": info, "scene": {"name": "classroom", "rows": 4, "cols": 4, "width": args.width,
                                         "height": args.height, "rays": lf.num_rays},
               "froxelize_seconds": t_frox, "fields": {k: v.summary() for k, v in fields.items()},
               "timing": rows, "dibr": dibr_rows, "quality": quality, "leave_one_out": loo,
               "command": "python benchmarks/render_bench.py " + " ".join(sys.argv[1:] if argv is None else argv)}
    md = [f"# Render benchmark: classroom 4×4 × {args.width}×{args.height}, {kind.upper()}", "",
          f"Machine: {info.get('gpu') or info['device_name']} — CPU {info['cpu']} ({info['cpu_count']} cores), "
          f"Warp {info['warp']}. Command: `{payload['command']}`.", "",
          "Seconds per view: " + ("CUDA events, median of the repeats." if device.is_cuda else
                                  "median thread CPU time (Warp's CPU backend runs each launch on one core); "
                                  "wall clock in the JSON."), "",
          "| field | rays | config | target | ms / view | stages (ms) |", "|---|---:|---|---|---:|---|"]
    for r in rows:
        md.append(f"| {r['field']} | {r['rays']:,} | {r['config']} | {r['target']} | {r['seconds'] * 1e3:.2f} | "
                  + ", ".join(f"{k} {v * 1e3:.2f}" for k, v in r["stages"].items() if k != "total") + " |")
    for r in dibr_rows:
        md.append(f"| DIBR (4 nearest views) | — | blend | {r['target']} | {r['seconds'] * 1e3:.2f} | "
                  + ", ".join(f"{k} {v * 1e3:.2f}" for k, v in r["stages"].items() if k != "total") + " |")
    md += ["", f"Round trip (original views {views}):", "", "| field | config | SSIM mean | SSIM min | PSNR mean |",
           "|---|---|---:|---:|---:|"]
    for q in quality:
        md.append(f"| {q['field']} | {q['config']} | {q['ssim_mean']:.4f} | {q['ssim_min']:.4f} | {q['psnr_mean']:.2f} |")
    if loo:
        md += ["", "Leave-one-out, camera 5 (field of the other 15 cameras vs DIBR from them):", "",
               "| method | PSNR | SSIM | holes |", "|---|---:|---:|---:|"]
        for key, v in loo.items():
            if isinstance(v, dict):
                md.append(f"| {key} | {v['psnr']:.2f} | {v['ssim']:.4f} | {v['holes']} |")
    md += ["", f"froxelize: {t_frox:.2f} s; fields: " + "; ".join(
        f"{k}: {v.num_froxels:,} froxels, {v.num_rays:,} rays" for k, v in fields.items())]
    jp, mp = write_result(name, payload, "\n".join(md))
    print(f"wrote {jp} and {mp}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
