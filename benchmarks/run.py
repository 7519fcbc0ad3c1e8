"""Entry point of the benchmark suites: ``python -m benchmarks.run --device cpu|cuda --suite all``.

Suites (comma list; ``all`` = every one, ``frame`` = nerf,gsplat):

``tradeoff``  speed/accuracy sweep on the classroom (froxel scale, reduction mode and thresholds, render
              options) → table + Pareto plot (:mod:`benchmarks.tradeoff`)
``scaling``   transform and render cost vs rays, cameras and output resolution, with fitted exponents
              (:mod:`benchmarks.scaling`)
``paper``     the paper's figures next to ours at 4×4 × 1920×1200 (:mod:`benchmarks.paper_comparison`)
``nerf``      original NeRF (random weights) vs froxwarp for one frame, same process and device
              (:mod:`benchmarks.nerf_timing`)
``gsplat``    gsplat's ``rasterization`` with one Gaussian per froxel vs froxwarp, same process and device
              (:mod:`benchmarks.gsplat_timing`; CUDA only, skipped on the CPU)
``subframing`` synchronous vs staggered capture of the same animation: moving-object error at sub-frame
              times against rays per froxel per time slice (:mod:`benchmarks.subframing`)
``gaussians`` froxels exported as 3D Gaussians: PLY size and SH fit error per degree (:mod:`benchmarks.gaussian_export`)
``distributed`` the video pipeline on a Dask LocalCluster into a Zarr store: frames/s with 1 and 2 workers,
              scheduler overhead, store size, a 100,000-frame extrapolation (:mod:`benchmarks.distributed_bench`)
``video``     the windowed light-field video pipeline on the animated classroom: seconds per frame and stage,
              5D vs 4D rays, SSIM, peak memory against frame count (:mod:`benchmarks.video_bench`)
``live``      the video pipeline as frames arrive: steady-state frames/s with the upload, staged (pinned ring,
              copy stream) vs unstaged in one run, latency, device memory, a GPU profile (:mod:`benchmarks.live_bench`)
``seed``      the seed paper's design (numba typed-dict transform, nearest-froxel render) vs froxwarp on
              one CPU core, interleaved in one process: HCI-style 9×9 × 512² and the 4×4 classroom
              (:mod:`benchmarks.seed_comparison`; CPU only, needs numba: the ``bench`` extra)

``nerf`` and ``gsplat`` share one light field, froxel fields and froxwarp render timings (one run, one
card). Every suite writes ``benchmarks/results/<suite>_<cpu|cuda>.json`` and ``.md`` naming the CPU or GPU,
the Warp version and the inputs; then ``benchmarks/results/SUMMARY.md`` is rebuilt from every result file
present (CPU and CUDA side by side). ``--quick`` runs tiny sizes (smoke tests); ``--out DIR`` writes
somewhere else.

    python -m benchmarks.run --device cpu --suite all
    python -m benchmarks.run --device cuda --suite frame
    python -m benchmarks.run --device cuda --suite tradeoff,scaling,paper
    python -m benchmarks.run --summary-only
"""

from __future__ import annotations

import argparse
import datetime
import json
import sys
import time
import traceback
from pathlib import Path
from typing import Any

SUITES = ("tradeoff", "scaling", "paper", "nerf", "gsplat", "seed", "video", "live", "subframing", "gaussians",
          "distributed")
ALIASES = {"all": SUITES, "frame": ("nerf", "gsplat")}

#: Sizes of ``--quick`` runs (CPU smoke tests: seconds, not minutes).
QUICK = {
    "tradeoff": {"size": "4x4x48x30", "quick": True, "views": "0,5", "loo": "5", "repeats": 2},
    "scaling": {"rays_sizes": "2x2x32x20,2x2x48x30", "camera_sizes": "2x2x32x20,3x3x32x20",
                "resolution_base": "2x2x48x30", "resolution_scales": "0.5,1", "repeats": 2},
    "paper": {"size": "4x4x48x30", "views": "0,5", "repeats": 2},
    "frame": {"size": "4x4x16x10"},
    "video": {"size": "2x2x48x30", "frames": 4, "window": 2, "views": "0,3", "memory_frames": "2",
              "memory_size": "2x2x32x20"},
    "live": {"size": "2x2x48x30", "frames": 8, "window": 2, "distinct": 2, "warm": 1},
    "subframing": {"size": "4x4x48x30", "patterns": ("sync", "columns"), "samples": 2, "frames": 2},
    "gaussians": {"size": "2x2x48x30"},
    "distributed": {"size": "2x2x48x30", "frames": 8, "window": 2, "lengths": "2,4", "repeats": 2,
                    "noop_sequential": 20, "noop_batch": 50},
    "seed": {"hci_size": "3x3x64x64", "classroom_size": "2x2x48x30", "repeats": 2},
}


def parse_suites(text: str) -> list[str]:
    out: list[str] = []
    for part in (p.strip() for p in text.split(",") if p.strip()):
        names = ALIASES.get(part, (part,))
        for n in names:
            if n not in SUITES:
                raise SystemExit(f"unknown suite {n!r}; choose from {', '.join(SUITES)}, all, frame")
            if n not in out:
                out.append(n)
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--device", default="cpu", help="cpu or cuda (default cpu)")
    parser.add_argument("--suite", default="all", help="comma list of " + ", ".join(SUITES) + ", all, frame")
    parser.add_argument("--quick", action="store_true", help="tiny sizes (smoke test)")
    parser.add_argument("--out", default=None, help="results folder (default benchmarks/results)")
    parser.add_argument("--tradeoff-size", default=None, help="ROWSxCOLSxWIDTHxHEIGHT of the sweep")
    parser.add_argument("--frame-size", default=None, help="scene/frame size of the NeRF and gsplat comparisons")
    parser.add_argument("--paper-size", default=None, help="size of the paper comparison (default 4x4x1920x1200)")
    parser.add_argument("--nerf-precisions", default=None, help="comma list of fp32,tf32,bf16 (CUDA default all)")
    parser.add_argument("--summary-only", action="store_true",
                        help="only rebuild SUMMARY.md from the result files present (e.g. after copying CUDA results in)")
    args = parser.parse_args(argv)

    import benchmarks.common as common

    if args.out:
        common.RESULTS = Path(args.out).resolve()
    if args.summary_only:
        print(f"summary: {write_summary(common.RESULTS)}")
        return 0
    suites = parse_suites(args.suite)
    from benchmarks.harness import device_of

    device = device_of(args.device)
    dev_name = "cuda:0" if device.is_cuda else "cpu"
    tag = "cuda" if device.is_cuda else "cpu"
    info = common.machine(dev_name)
    print(f"benchmarks on {info.get('gpu') or info['cpu']} ({dev_name}), Warp {info['warp']}: {', '.join(suites)}"
          + (" [quick]" if args.quick else ""), flush=True)
    status: dict[str, Any] = {}
    ctx = None
    for suite in suites:
        t0 = time.perf_counter()
        print(f"== {suite}", flush=True)
        try:
            if suite == "tradeoff":
                from benchmarks import tradeoff

                kw = dict(QUICK["tradeoff"]) if args.quick else {}
                if args.tradeoff_size:
                    kw["size"] = args.tradeoff_size
                tradeoff.write(tradeoff.run(dev_name, **kw), dev_name)
            elif suite == "scaling":
                from benchmarks import scaling

                kw = dict(QUICK["scaling"]) if args.quick else {}
                rc = scaling.write(scaling.run(dev_name, **kw), dev_name)
                if rc:
                    raise RuntimeError("some scaling sizes failed (see the scaling results)")
            elif suite == "paper":
                from benchmarks import paper_comparison

                kw = dict(QUICK["paper"]) if args.quick else {}
                if args.paper_size:
                    kw["size"] = args.paper_size
                t1 = time.perf_counter()
                res = paper_comparison.run(dev_name, **kw)
                res["seconds"] = time.perf_counter() - t1
                paper_comparison.write(res, dev_name)
            elif suite == "video":
                from benchmarks import video_bench

                kw = dict(QUICK["video"]) if args.quick else {}
                if device.is_cuda:
                    kw.setdefault("size", "4x4x1920x1200")
                    kw.setdefault("memory_size", "4x4x640x400")
                video_bench.write(video_bench.run(dev_name, **kw), dev_name)
            elif suite == "live":
                from benchmarks import live_bench

                kw = dict(QUICK["live"]) if args.quick else {}
                kw.setdefault("size", "4x4x1920x1200" if device.is_cuda else "4x4x160x100")
                kw.setdefault("frames", 64 if device.is_cuda else 16)
                live_bench.write(live_bench.run(dev_name, **kw), dev_name)
            elif suite == "distributed":
                from benchmarks import distributed_bench

                kw = dict(QUICK["distributed"]) if args.quick else {}
                distributed_bench.write(distributed_bench.run(dev_name, **kw), dev_name)
            elif suite == "gaussians":
                from benchmarks import gaussian_export

                kw = dict(QUICK["gaussians"]) if args.quick else {}
                gaussian_export.write(gaussian_export.run(dev_name, **kw), dev_name)
            elif suite == "subframing":
                from benchmarks import subframing

                kw = dict(QUICK["subframing"]) if args.quick else {}
                if device.is_cuda:
                    kw.setdefault("size", "4x4x1920x1200")
                subframing.write(subframing.run(dev_name, **kw), dev_name)
            elif suite == "seed":
                from benchmarks import seed_comparison

                if device.is_cuda:
                    print("  seed: CPU only (the seed design is a CPU design); skipped on CUDA", flush=True)
                else:
                    kw = dict(QUICK["seed"]) if args.quick else {}
                    t1 = time.perf_counter()
                    res = seed_comparison.run(dev_name, **kw)
                    res["seconds"] = time.perf_counter() - t1
                    seed_comparison.write(res)
            elif suite in ("nerf", "gsplat"):
                from benchmarks.harness import FrameContext

                if ctx is None:
                    size = args.frame_size or (QUICK["frame"]["size"] if args.quick else None)
                    ctx = FrameContext.create(dev_name, size)
                    ctx.froxwarp_times()
                if suite == "nerf":
                    from benchmarks import nerf_timing

                    prec = args.nerf_precisions.split(",") if args.nerf_precisions else None
                    res = nerf_timing.run(ctx, precisions=prec)
                    common.write_result(f"nerf_{tag}", {"machine": info, "frame": ctx.describe(), **res},
                                        nerf_timing.markdown(res, info, ctx.describe()))
                else:
                    from benchmarks import gsplat_timing

                    res = gsplat_timing.run(ctx)
                    common.write_result(f"gsplat_{tag}", {"machine": info, "frame": ctx.describe(), **res},
                                        gsplat_timing.markdown(res, info, ctx.describe()))
                    if device.is_cuda and "timing" not in res:
                        raise RuntimeError(res.get("skipped", "gsplat did not run"))
            status[suite] = {"ok": True, "seconds": time.perf_counter() - t0}
        except Exception as exc:  # noqa: BLE001 - one failing suite must not lose the others' results
            traceback.print_exc()
            status[suite] = {"ok": False, "seconds": time.perf_counter() - t0, "error": f"{type(exc).__name__}: {exc}"}
        print(f"== {suite}: {'ok' if status[suite]['ok'] else 'FAILED'} in {status[suite]['seconds']:.1f} s",
              flush=True)
    run_file = common.RESULTS / f"run_{tag}.json"
    previous = (common.load_result(f"run_{tag}") or {}).get("suites", {})
    previous.update({k: {**v, "date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
                         "quick": args.quick} for k, v in status.items()})
    common.RESULTS.mkdir(parents=True, exist_ok=True)
    run_file.write_text(json.dumps({"machine": info, "command": "python -m benchmarks.run " + " ".join(
        argv if argv is not None else sys.argv[1:]), "suites": previous}, indent=2) + "\n")
    path = write_summary(common.RESULTS)
    print(f"summary: {path}")
    return 0 if all(v["ok"] for v in status.values()) else 1


# -- summary -------------------------------------------------------------------------------------------

def _device_label(d: dict[str, Any]) -> str:
    m = d.get("machine", {})
    return (m.get("gpu", "").split(",")[0] or m.get("cpu", "?")) + f" ({m.get('device', '?')}, Warp {m.get('warp', '?')})"


def write_summary(folder: Path) -> Path:
    """Rebuild ``SUMMARY.md`` from the result files in ``folder`` (CPU and CUDA side by side)."""
    from benchmarks.common import load_result
    from benchmarks.harness import fmt, md_table

    lines = ["# froxwarp benchmark summary", "",
             "Generated by `python -m benchmarks.run` from the result files in this folder; each section links the "
             "full tables. CPU timings come from a shared 2-core machine (Warp's CPU backend uses one core) and are "
             "noisy; CUDA timings use CUDA events.", ""]
    for tag in ("cuda", "cpu"):
        paper = load_result(f"paper_{tag}", folder)
        if paper and "machine" in paper:  # re-render: the NeRF row needs nerf_<tag>.json, possibly from another call
            from benchmarks import paper_comparison

            try:
                (folder / f"paper_{tag}.md").write_text(paper_comparison.markdown(paper, paper["machine"], folder)
                                                        .rstrip() + "\n")
            except (KeyError, TypeError, ValueError) as exc:
                print(f"note: paper_{tag}.md not re-rendered: {exc}")
        t = load_result(f"tradeoff_{tag}", folder)
        s = load_result(f"scaling_{tag}", folder)
        p = load_result(f"paper_{tag}", folder)
        n = load_result(f"nerf_{tag}", folder)
        g = load_result(f"gsplat_{tag}", folder)
        sd = load_result(f"seed_comparison_{tag}", folder)
        if not any((t, s, p, n, g, sd)):
            continue
        first = next(x for x in (t, s, p, n, g, sd) if x)
        lines += [f"## {tag.upper()}: {_device_label(first)}", ""]
        rows = []
        if p:
            F = p["fields"]
            rows.append(["paper comparison", f"[paper_{tag}.md](paper_{tag}.md)",
                         f"{p['size']}: mean-all {F['mean-all']['percent']:.2f} % rays SSIM "
                         f"{F['mean-all']['ssim_mean']:.4f} (paper 8.64 % / 0.964); median-lambertian "
                         f"{F['median-lambertian']['percent']:.2f} % SSIM {F['median-lambertian']['ssim_mean']:.4f} "
                         f"(paper 28.4 % / 0.984); render {F['median-lambertian']['render_original_s'] * 1e3:.1f} ms "
                         f"per view (paper 200 ms, one i7 core)"])
        if t:
            by = {r["name"]: r for r in t["results"] if "error" not in r}
            hl = t.get("highlights", {})
            nat = by.get("native")

            def desc(name):
                r = by.get(name)
                if not r:
                    return "–"
                return (f"**{name}**: {r['render_s'] * 1e3:.2f} ms, SSIM {r['ssim_mean']:.4f}, LOO "
                        f"{fmt(r.get('loo_ssim_mean'), 4)}, {r['kept_percent']:.1f} % rays")

            if nat:
                rows.append(["trade-off: native", f"[tradeoff_{tag}.md](tradeoff_{tag}.md)",
                             f"{t['size']}: " + desc("native")])
                rows.append(["trade-off: faster than native", "", desc(hl.get("faster_than_native_best_ssim"))])
                rows.append(["trade-off: coarser froxels, faster", "", desc(hl.get("faster_scale_best_ssim"))])
                rows.append(["trade-off: froxel scale, more accurate", "", desc(hl.get("more_accurate_scale"))])
                rows.append(["trade-off: fastest", "", desc(hl.get("fastest"))])
                rows.append(["trade-off: more accurate than native", "",
                             desc(hl.get("more_accurate_than_native_fastest"))])
                rows.append(["trade-off: best leave-one-out", "", desc(hl.get("more_accurate_loo_best"))])
        if s:
            er, ec = s["vs_rays"]["exponents"], s["vs_cameras"]["exponents"]
            eres = s["vs_resolution"]["exponents"]
            ok = [r for r in s["results"] if "error" not in r]
            big = max(ok, key=lambda r: r["rays"]) if ok else None
            rows.append(["scaling", f"[scaling_{tag}.md](scaling_{tag}.md)",
                         f"time ∝ rays^b: froxelize b = {fmt(er.get('froxelize'), 2)}, transform "
                         f"{fmt(er.get('transform'), 2)}, render (full, original) {fmt(er.get('render full/original'), 2)}; "
                         f"vs cameras: froxelize {fmt(ec.get('froxelize'), 2)}, render {fmt(ec.get('render full/novel'), 2)}; "
                         f"vs output pixels: render {fmt(eres.get('full'), 2)}"
                         + (f"; largest: {big['size']} ({big['rays'] / 1e6:.0f} M rays) froxelize "
                            f"{big['froxelize_s'] * 1e3:.1f} ms" if big else "")])
        if n:
            n32 = next((r for r in n["nerf"] if r["precision"] == "fp32"), None)
            ratios = n["ratio_nerf_over_froxwarp"]
            if n32:
                rows.append(["NeRF (random weights, fp32)", f"[nerf_{tag}.md](nerf_{tag}.md)",
                             f"{n32['seconds']:.2f} s per {n32['width']}×{n32['height']} frame "
                             f"({n32['queries']:,} queries) vs froxwarp "
                             f"{n['froxwarp']['median-lambertian']['median_s'] * 1e3:.2f} ms (median-lambertian): "
                             f"**{ratios['fp32']['median-lambertian']:,.0f}×**"
                             + "".join(f"; {r['precision']} {r['seconds']:.2f} s" for r in n["nerf"]
                                       if r["precision"] != "fp32") + "; published ~30 s on a V100"])
        if g:
            if "timing" in g:
                rat = g["ratio_gsplat_over_froxwarp"]
                rows.append(["gsplat (one Gaussian per froxel)", f"[gsplat_{tag}.md](gsplat_{tag}.md)",
                             f"{g['timing']['median_s'] * 1e3:.2f} ms for {g['gaussians']:,} Gaussians vs froxwarp "
                             f"{g['froxwarp']['full, one splat per froxel']['median_s'] * 1e3:.2f} ms (one splat per "
                             f"froxel): ratio {rat['full, one splat per froxel']:.2f}; vs full field "
                             f"{rat['full']:.2f}"])
            else:
                rows.append(["gsplat", f"[gsplat_{tag}.md](gsplat_{tag}.md)", f"skipped: {g.get('skipped')}"])
        for sc in (sd or {}).get("scenes", []):
            sp, sr, R = sc["transform_speedup_over_seed"], sc["render_time_over_seed"], sc["render"]
            one = 'one ray per froxel, mode="froxels"'
            rows.append([f"seed design: {sc['scene']} {sc['size']}", f"[seed_comparison_{tag}.md](seed_comparison_{tag}.md)",
                         f"transform: plain froxelize {sp['froxelize(lf)']:.2f}× the seed's speed, uploaded "
                         f"{sp['froxelize(upload(lf)), workspace reused']:.2f}×; render one ray per froxel "
                         f"{sr[one]:.2f}× the seed's time (SSIM {R[one]['ssim']:.4f} vs {R['seed design']['ssim']:.4f}), "
                         f"full field default {sr['full field, default render']:.2f}×"])
        lines += md_table(["what", "details", "result"], rows) + [""]
    path = folder / "SUMMARY.md"
    path.write_text("\n".join(lines).rstrip() + "\n")
    return path


if __name__ == "__main__":
    sys.exit(main())
