"""Scaling of transform and render cost: vs rays, vs output resolution, vs number of cameras.

Each light-field size runs in its own subprocess (peak memory per size; nothing cached between sizes).
Per size: the classroom light field (pyrender) is made resident on the device (upload timed apart),
then froxelize (native raster), classify (paper rule) + reduce (median-lambertian), and renders of one
original view (the capture camera nearest the array centre, at the capture resolution) and of the
reference camera (array centre, a novel view for even arrays) from the full and the reduced field.
One size (``--resolution-base``) also renders the reference camera at several output resolutions.

Fits: time ∝ x^b by least squares in log-log (b = the exponent) for
* rays (``--rays-sizes``: 1 M … 150 M on CUDA, up to 8×8 at 1920×1200),
* cameras at a fixed resolution (``--camera-sizes``: 2×2 … 8×8),
* output pixels (``--resolution-scales`` of the base size's reference camera).

    python -m benchmarks.scaling --device cpu
    python -m benchmarks.scaling --device cuda
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from typing import Any

DEFAULTS = {
    "cpu": {"rays": "4x4x160x100,4x4x320x200,4x4x480x300,4x4x960x600",
            "cameras": "2x2x320x200,3x3x320x200,4x4x320x200,6x6x320x200,8x8x320x200",
            "resolution_base": "4x4x480x300", "resolution_scales": "0.5,1,2,4"},
    "cuda": {"rays": "4x4x320x200,4x4x640x400,4x4x960x600,4x4x1920x1200,8x8x1920x1200",
             "cameras": "2x2x960x600,3x3x960x600,4x4x960x600,6x6x960x600,8x8x960x600",
             "resolution_base": "4x4x1920x1200", "resolution_scales": "0.25,0.5,1,1.5,2"},
}


def run_one(size: str, device_name: str, repeats: int, scene: str, resolution_scales: list[float] | None) -> dict:
    """Measure one size in this process (called in a subprocess by :func:`run`)."""
    import numpy as np
    import warp as wp

    import froxwarp as fw
    from benchmarks.harness import device_of, load_scene, memory_high_water, parse_size, peak_rss_bytes, timed
    from froxwarp.classification import classify
    from froxwarp.transform import upload
    from froxwarp.reduction import reduce
    from froxwarp.rendering import Renderer

    device = device_of(device_name)
    rows, cols, w, h = parse_size(size)
    lf, scene_s = load_scene(scene, rows, cols, w, h, cache=None if device.is_cpu else False)
    t0 = time.perf_counter()
    resident = upload(lf, device)
    wp.synchronize_device(device)
    upload_s = time.perf_counter() - t0
    big = lf.num_rays > 20_000_000 and device.is_cpu
    t_rep, t_warm = (repeats, 1) if device.is_cuda else ((1, 0) if big else (2, 1))
    field, fro_t = timed(lambda: fw.froxelize(resident), device, repeats=t_rep, warmup=t_warm)
    cls, cls_t = timed(lambda: classify(field, assign=False), device, repeats=t_rep, warmup=t_warm)
    red, red_t = timed(lambda: reduce(field, "median-lambertian", classification=cls), device, repeats=t_rep,
                       warmup=t_warm)
    cams = lf.cameras
    centre = int(np.argmin(np.linalg.norm(cams.positions - cams.positions.mean(axis=0), axis=1)))
    r_rep = repeats if device.is_cuda else max(2, repeats // 2)
    renders: dict[str, Any] = {}
    for fname, f in (("full", field), ("median-lambertian", red)):
        ren = Renderer(f)
        for vname, cam in (("original", cams[centre]), ("novel", cams.reference)):
            res, t = timed(lambda: ren.render(cam), device, repeats=r_rep, warmup=1)
            renders[f"{fname}/{vname}"] = {**t, "coverage": res.coverage, "pixels": cam.width * cam.height}
    resolution = []
    for s in resolution_scales or []:
        cam = cams.reference.scaled(s)
        for fname, f in (("full", field), ("median-lambertian", red)):
            ren = Renderer(f)
            res, t = timed(lambda: ren.render(cam), device, repeats=r_rep, warmup=1)
            resolution.append({"scale": s, "width": cam.width, "height": cam.height, "pixels": cam.width * cam.height,
                               "field": fname, **t, "coverage": res.coverage})
    out = {
        "size": size, "rows": rows, "cols": cols, "width": w, "height": h, "cameras": rows * cols,
        "rays": lf.num_rays, "froxels": field.num_froxels, "rays_kept": red.num_rays,
        "kept_percent": 100.0 * red.num_rays / lf.num_rays, "field_bytes": field.nbytes,
        "reduced_bytes": red.nbytes, "scene_s": scene_s, "upload_s": upload_s,
        "froxelize_s": fro_t["median_s"], "classify_s": cls_t["median_s"], "reduce_s": red_t["median_s"],
        "transform_repeats": fro_t["repeats"], "render_repeats": r_rep, "renders": renders,
        "resolution": resolution, "render_camera": centre,
    }
    out["transform_s"] = out["froxelize_s"] + out["classify_s"] + out["reduce_s"]
    if device.is_cuda:
        out["peak_device_bytes"] = memory_high_water(device)
    out["peak_rss_bytes"] = peak_rss_bytes()
    return out


def _sub(size: str, device: str, repeats: int, scene: str, scales: list[float] | None, timeout: float) -> dict:
    cmd = [sys.executable, "-m", "benchmarks.scaling", "--one", size, "--device", device, "--repeats", str(repeats),
           "--scene", scene]
    if scales:
        cmd += ["--resolution-scales", ",".join(f"{s:g}" for s in scales)]
    repo = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    env = dict(os.environ)
    env["PYTHONPATH"] = repo + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    try:
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, cwd=repo, env=env)
    except subprocess.TimeoutExpired:
        return {"size": size, "error": f"timed out after {timeout:.0f} s"}
    if proc.returncode != 0:
        tail = proc.stderr.strip().splitlines()
        return {"size": size, "error": tail[-1] if tail else f"exit {proc.returncode}",
                "stderr_tail": proc.stderr[-2000:]}
    return json.loads(proc.stdout.strip().splitlines()[-1])


def run(device_name: str = "cpu", *, rays_sizes: str | None = None, camera_sizes: str | None = None,
        resolution_base: str | None = None, resolution_scales: str | None = None, scene: str = "classroom",
        repeats: int | None = None, timeout: float = 300.0) -> dict[str, Any]:
    from benchmarks.harness import device_of, fit_exponent

    device = device_of(device_name)
    tag = "cuda" if device.is_cuda else "cpu"
    d = DEFAULTS[tag]
    rays_list = [s for s in (rays_sizes or d["rays"]).split(",") if s]
    cam_list = [s for s in (camera_sizes or d["cameras"]).split(",") if s]
    base = resolution_base or d["resolution_base"]
    scales = [float(x) for x in (resolution_scales or d["resolution_scales"]).split(",") if x]
    repeats = repeats or (10 if device.is_cuda else 3)
    sizes = list(dict.fromkeys(rays_list + cam_list + [base]))
    rows: dict[str, dict] = {}
    t_start = time.perf_counter()
    for size in sizes:
        r = _sub(size, "cuda:0" if device.is_cuda else "cpu", repeats, scene, scales if size == base else None, timeout)
        rows[size] = r
        if "error" in r:
            print(f"  {size:>16}: failed: {r['error']}", flush=True)
        else:
            print(f"  {size:>16}: {r['rays'] / 1e6:8.2f} M rays, froxelize {r['froxelize_s'] * 1e3:9.2f} ms, "
                  f"classify+reduce {(r['classify_s'] + r['reduce_s']) * 1e3:8.2f} ms, render full/original "
                  f"{r['renders']['full/original']['median_s'] * 1e3:8.2f} ms", flush=True)

    def series(names, xkey):
        ok = [rows[n] for n in names if "error" not in rows[n]]
        xs = [r[xkey] for r in ok]
        fits = {
            "froxelize": fit_exponent(xs, [r["froxelize_s"] for r in ok]),
            "transform": fit_exponent(xs, [r["transform_s"] for r in ok]),
            "classify+reduce": fit_exponent(xs, [r["classify_s"] + r["reduce_s"] for r in ok]),
        }
        for k in ("full/original", "full/novel", "median-lambertian/original", "median-lambertian/novel"):
            fits[f"render {k}"] = fit_exponent(xs, [r["renders"][k]["median_s"] for r in ok])
        return {"sizes": [r["size"] for r in ok], "x": xkey, "exponents": fits}

    res_rows = rows.get(base, {}).get("resolution", []) if "error" not in rows.get(base, {"error": 1}) else []
    res_fit = {}
    for fname in ("full", "median-lambertian"):
        pts = [r for r in res_rows if r["field"] == fname]
        res_fit[fname] = fit_exponent([r["pixels"] for r in pts], [r["median_s"] for r in pts])
    return {
        "scene": scene, "repeats": repeats, "results": list(rows.values()),
        "vs_rays": series(rays_list, "rays"), "vs_cameras": series(cam_list, "cameras"),
        "vs_resolution": {"base": base, "scales": scales, "rows": res_rows, "exponents": res_fit},
        "seconds": time.perf_counter() - t_start,
    }


def plot(result: dict[str, Any], stem: str) -> list[str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ok = {r["size"]: r for r in result["results"] if "error" not in r}
    fig, axes = plt.subplots(1, 3, figsize=(16, 4.8), layout="constrained")
    for ax, key, xkey, xlabel in ((axes[0], "vs_rays", "rays", "rays"), (axes[1], "vs_cameras", "cameras", "cameras")):
        pts = [ok[s] for s in result[key]["sizes"]]
        if not pts:
            ax.set_title(f"no {xlabel} series", fontsize=8)
            continue
        x = [p[xkey] for p in pts]
        ex = result[key]["exponents"]
        for label, get in (("froxelize", lambda p: p["froxelize_s"]),
                           ("classify+reduce", lambda p: p["classify_s"] + p["reduce_s"]),
                           ("render full/original", lambda p: p["renders"]["full/original"]["median_s"]),
                           ("render median-lambertian/novel",
                            lambda p: p["renders"]["median-lambertian/novel"]["median_s"])):
            e = ex.get(label if label.startswith("render") else label)
            ax.plot(x, [get(p) * 1e3 for p in pts], "o-", label=f"{label} (b = {e:.2f})" if e is not None else label)
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel(xlabel)
        ax.set_ylabel("ms")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7)
    rr = result["vs_resolution"]["rows"]
    if not rr:
        axes[2].set_title("no resolution series", fontsize=8)
    for fname in ("full", "median-lambertian") if rr else ():
        pts = [r for r in rr if r["field"] == fname]
        e = result["vs_resolution"]["exponents"].get(fname)
        axes[2].plot([r["pixels"] for r in pts], [r["median_s"] * 1e3 for r in pts], "o-",
                     label=f"render {fname} (b = {e:.2f})" if e is not None else fname)
    if rr:
        axes[2].set_xscale("log")
        axes[2].set_yscale("log")
    axes[2].set_xlabel(f"output pixels (reference camera of {result['vs_resolution']['base']})")
    axes[2].set_ylabel("ms")
    axes[2].grid(True, which="both", alpha=0.3)
    axes[2].legend(fontsize=7)
    fig.suptitle(f"froxwarp scaling — {result['scene']} on {result.get('device_label', '')}: time ∝ x^b", fontsize=10)
    out = []
    for ext in ("png", "svg"):
        fig.savefig(f"{stem}.{ext}", dpi=110 if ext == "png" else None)
        out.append(f"{stem}.{ext}")
    plt.close(fig)
    return out


def markdown(result: dict[str, Any], info: dict[str, Any], plots: list[str]) -> str:
    from benchmarks.harness import fmt, md_table

    dev = info.get("gpu") or info["cpu"]
    cuda = info["device"].startswith("cuda")
    lines = [f"# Scaling of transform and render ({dev}, {info['device']})", "",
             f"Warp {info['warp']}; scene `{result['scene']}`; one subprocess per size; input resident on the device "
             "before timing (upload listed apart). Transform = froxelize + classify (paper) + reduce "
             "(median-lambertian). Render: original view = capture camera nearest the centre; novel view = the "
             "array's reference camera. "
             + ("Times: CUDA events, median after a warm-up." if cuda else
                "Times: wall clock on Warp's CPU backend (one core); this 2-core machine may be shared, so "
                "timings are noisy."), ""]
    if plots:
        lines += [f"![scaling]({plots[0].split('/')[-1]})", ""]
    header = ["size", "cameras", "rays", "froxels", "kept %", "upload ms", "froxelize ms", "classify+reduce ms",
              "render full/orig ms", "render full/novel ms", "render red./orig ms", "render red./novel ms",
              "M rays/s (froxelize)", "peak MiB"]
    body = []
    for r in result["results"]:
        if "error" in r:
            body.append([r["size"], f"failed: {r['error']}"] + [""] * (len(header) - 2))
            continue
        rd = r["renders"]
        peak = r.get("peak_device_bytes") or r.get("peak_rss_bytes")
        body.append([r["size"], r["cameras"], f"{r['rays'] / 1e6:.2f} M", fmt(r["froxels"]), fmt(r["kept_percent"], 2),
                     fmt(r["upload_s"] * 1e3, 1), fmt(r["froxelize_s"] * 1e3, 2),
                     fmt((r["classify_s"] + r["reduce_s"]) * 1e3, 2),
                     fmt(rd["full/original"]["median_s"] * 1e3, 2), fmt(rd["full/novel"]["median_s"] * 1e3, 2),
                     fmt(rd["median-lambertian/original"]["median_s"] * 1e3, 2),
                     fmt(rd["median-lambertian/novel"]["median_s"] * 1e3, 2),
                     fmt(r["rays"] / r["froxelize_s"] / 1e6, 1), fmt(peak / 2**20 if peak else None, 0)])
    lines += md_table(header, body)
    lines += ["", "## Exponents (time ∝ x^b, least squares in log-log)", ""]
    ex_rows = []
    for key, label in (("vs_rays", "rays"), ("vs_cameras", "cameras (fixed resolution)")):
        e = result[key]["exponents"]
        ex_rows.append([label, ", ".join(result[key]["sizes"])] + [fmt(e.get(k), 2) for k in
                       ("froxelize", "classify+reduce", "transform", "render full/original", "render full/novel",
                        "render median-lambertian/original", "render median-lambertian/novel")])
    lines += md_table(["x", "sizes", "froxelize", "classify+reduce", "transform", "render full/orig",
                       "render full/novel", "render red./orig", "render red./novel"], ex_rows)
    rr = result["vs_resolution"]
    if rr["rows"]:
        lines += ["", f"## Render time vs output resolution (reference camera of {rr['base']})", ""]
        by = {}
        for r in rr["rows"]:
            by.setdefault((r["width"], r["height"]), {})[r["field"]] = r
        lines += md_table(["output", "pixels", "full ms", "median-lambertian ms", "coverage (full)"],
                          [[f"{w}×{h}", fmt(w * h), fmt(v["full"]["median_s"] * 1e3, 2),
                            fmt(v["median-lambertian"]["median_s"] * 1e3, 2), fmt(v["full"]["coverage"], 3)]
                           for (w, h), v in by.items()])
        lines += ["", "Exponent vs output pixels: " + ", ".join(f"{k} b = {fmt(v, 2)}" for k, v in rr["exponents"].items())
                  + ". Render cost is per froxel (splatting) plus per output pixel (clear, resolve): b < 1 means the "
                  "per-froxel part dominates."]
    lines += ["", "Render exponents vs rays mix two effects: more rays per view (higher capture resolution → "
              "larger original views) and more cameras; the camera and resolution series separate them."]
    return "\n".join(lines)


def write(result: dict[str, Any], device_name: str, name: str | None = None) -> int:
    from benchmarks.harness import write_plotted

    write_plotted("scaling", result, device_name, plot=plot, markdown=markdown, name=name)
    failed = [r for r in result["results"] if "error" in r]
    return 1 if failed else 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--rays-sizes", default=None)
    parser.add_argument("--camera-sizes", default=None)
    parser.add_argument("--resolution-base", default=None)
    parser.add_argument("--resolution-scales", default=None)
    parser.add_argument("--scene", default="classroom", choices=("classroom", "slanted-plane"))
    parser.add_argument("--repeats", type=int, default=None)
    parser.add_argument("--name", default=None)
    parser.add_argument("--one", default=None, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.one:
        scales = [float(x) for x in args.resolution_scales.split(",")] if args.resolution_scales else None
        print(json.dumps(run_one(args.one, args.device, args.repeats or 3, args.scene, scales)))
        return 0
    result = run(args.device, rays_sizes=args.rays_sizes, camera_sizes=args.camera_sizes,
                 resolution_base=args.resolution_base, resolution_scales=args.resolution_scales, scene=args.scene,
                 repeats=args.repeats)
    return write(result, args.device, args.name)


if __name__ == "__main__":
    sys.exit(main())
