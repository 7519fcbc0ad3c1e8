"""Gaussian-splatting render time (gsplat) for one frame, next to froxwarp's render, in one process.

One Gaussian per froxel of the full native field, so gsplat draws as many primitives as froxwarp splats
froxels: mean = the froxel's centroid (background froxels, which have no finite depth, at ``FAR_M``
along their direction), isotropic scale = half the froxel's lateral width at its depth (eq. 1:
``s_lat · z / f_px``, i.e. a footprint of about one reference pixel, as froxwarp's splats), identity
rotation, opacity 1, colour = the froxel's mean colour (RGB, no spherical harmonics). The view is the
same target camera froxwarp renders (``gsplat.rasterization`` with the OpenCV world-to-camera matrix and
K; ``render_mode="RGB+ED"`` since froxwarp also returns depth; defaults otherwise: packed, classic
rasterisation, 16-pixel tiles, eps2d 0.3).

gsplat compiles its CUDA sources on first use (torch JIT, cached under ``TORCH_EXTENSIONS_DIR``); that
first call is timed separately and excluded. Timed calls: CUDA events around ``rasterization`` after
warm-up, Gaussians already on the GPU. gsplat needs CUDA: on the CPU this script only builds the
Gaussians and checks them (count, finite, where their centres project) and reports gsplat as skipped.

    python -m benchmarks.gsplat_timing --device cuda --size 4x4x1920x1200
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

#: Distance (metres) at which background froxels (beyond the disparity limit, w = 0) are placed.
FAR_M = 1000.0
REPO = Path(__file__).resolve().parents[1]


def gaussians_from_field(field, *, far: float = FAR_M) -> dict[str, np.ndarray]:
    """Per-froxel Gaussian parameters (float32 numpy): means (N, 3) m, quats (N, 4) wxyz, scales (N, 3) m,
    opacities (N,), colors (N, 3) 0–1."""
    grid = field.grid
    c = field.numpy("centroid_ref").astype(np.float64)
    u, v, w = c[:, 0], c[:, 1], c[:, 2]
    with np.errstate(divide="ignore"):
        z = np.where(w > 0, 1.0 / np.maximum(w, 1e-30), far)
    z = np.minimum(z, far)
    x = grid.x_ref + (u - grid.cx_ref) / grid.fx_ref * z
    y = grid.y_ref + (v - grid.cy_ref) / grid.fy_ref * z
    n = field.num_froxels
    sigma = 0.5 * grid.lateral_scale * z / grid.fx_ref
    quats = np.zeros((n, 4), np.float32)
    quats[:, 0] = 1.0
    return {
        "means": np.stack([x, y, z], -1).astype(np.float32),
        "quats": quats,
        "scales": np.repeat(sigma[:, None], 3, axis=1).astype(np.float32),
        "opacities": np.ones(n, np.float32),
        "colors": np.clip(field.numpy("mean_color"), 0.0, 1.0).astype(np.float32),
    }


def projection_check(g: dict[str, np.ndarray], camera) -> dict[str, float]:
    """Where the Gaussian centres land in ``camera``: the fraction in front of it and inside the image, and
    the fraction of image pixels that hold at least one centre (a coverage lower bound)."""
    p_cam = (g["means"].astype(np.float64) - camera.position) @ np.asarray(camera.rotation)
    front = p_cam[:, 2] > 1e-3
    uu = camera.fx * p_cam[front, 0] / p_cam[front, 2] + camera.cx
    vv = camera.fy * p_cam[front, 1] / p_cam[front, 2] + camera.cy
    ui, vi = np.rint(uu).astype(np.int64), np.rint(vv).astype(np.int64)
    inside = (ui >= 0) & (ui < camera.width) & (vi >= 0) & (vi < camera.height)
    hit = np.zeros(camera.height * camera.width, bool)
    hit[vi[inside] * camera.width + ui[inside]] = True
    n = max(1, g["means"].shape[0])
    return {"in_front": float(front.sum() / n), "inside_image": float(inside.sum() / n),
            "pixels_with_a_centre": float(hit.mean())}


def _prepare_build_env() -> None:
    os.environ.setdefault("TORCH_EXTENSIONS_DIR", str(REPO / "build" / "torch_extensions"))
    os.environ.setdefault("MAX_JOBS", str(max(1, min(16, os.cpu_count() or 1))))


def run(ctx, *, repeats: int = 20, warmup: int = 3) -> dict[str, Any]:
    """gsplat timing of ``ctx``'s frame (:class:`benchmarks.harness.FrameContext`) next to froxwarp."""
    field = ctx.fields["full"]
    g = gaussians_from_field(field)
    out: dict[str, Any] = {
        "gaussians": int(g["means"].shape[0]),
        "gaussian_setup": "one per froxel of the full native field: centroid mean (background at "
                          f"{FAR_M:g} m), isotropic scale = half the froxel width at its depth, identity rotation, "
                          "opacity 1, mean colour (RGB, no SH)",
        "scale_m": {"min": float(g["scales"][:, 0].min()) if len(g["scales"]) else 0.0, "median": float(np.median(g["scales"][:, 0])),
                    "max": float(g["scales"][:, 0].max()) if len(g["scales"]) else 0.0},
        "projection_check": projection_check(g, ctx.target),
        "render_mode": "RGB+ED",
    }
    fx = ctx.froxwarp_times()
    out["froxwarp"] = fx
    if not ctx.device.is_cuda:
        out["skipped"] = "gsplat needs a CUDA device; the CPU run only builds and checks the Gaussians"
        return out
    _prepare_build_env()
    import torch

    t0 = time.perf_counter()
    try:
        import gsplat
        from gsplat import rasterization
    except Exception as exc:  # noqa: BLE001 - report any import failure in the results
        out["skipped"] = f"gsplat import failed: {type(exc).__name__}: {exc}"
        return out
    out["gsplat"] = gsplat.__version__
    out["torch"] = torch.__version__
    dev = "cuda:0"
    tg = {k: torch.from_numpy(v).to(dev) for k, v in g.items()}
    cam = ctx.target
    viewmat = np.eye(4)
    viewmat[:3, :3] = np.asarray(cam.rotation).T
    viewmat[:3, 3] = -np.asarray(cam.rotation).T @ cam.position
    viewmats = torch.tensor(viewmat[None], dtype=torch.float32, device=dev)
    Ks = torch.tensor(cam.K[None], dtype=torch.float32, device=dev)

    def call():
        return rasterization(tg["means"], tg["quats"], tg["scales"], tg["opacities"], tg["colors"], viewmats, Ks,
                             cam.width, cam.height, render_mode="RGB+ED")

    try:
        colors, alphas, meta = call()
        torch.cuda.synchronize()
    except Exception as exc:  # noqa: BLE001 - a JIT build failure is a result, not a crash of the suite
        out["skipped"] = f"gsplat first call failed (CUDA JIT build?): {type(exc).__name__}: {str(exc)[-1500:]}"
        return out
    out["first_call_s_including_jit_build"] = time.perf_counter() - t0
    for _ in range(warmup):
        call()
    torch.cuda.synchronize()
    times = []
    for _ in range(repeats):
        start, end = torch.cuda.Event(enable_timing=True), torch.cuda.Event(enable_timing=True)
        start.record()
        colors, alphas, meta = call()
        end.record()
        torch.cuda.synchronize()
        times.append(start.elapsed_time(end) / 1000.0)
    img = colors[0, ..., :3].clamp(0, 1).float().cpu().numpy()
    alpha = alphas[0, ..., 0].float().cpu().numpy()
    out["timing"] = {"median_s": statistics.median(times), "min_s": min(times), "repeats": repeats, "warmup": warmup}
    out["coverage_alpha_gt_0.5"] = float((alpha > 0.5).mean())
    # agreement with froxwarp's one-splat-per-froxel render of the same view (sanity check, not a score)
    from froxwarp.rendering import Renderer

    ref = Renderer(field).render(cam, mode="froxels")
    both = (ref.mask > 0) & (alpha > 0.5)
    if both.any():
        out["mean_abs_diff_vs_froxwarp_8bit"] = float(np.abs(img[both] - np.clip(ref.color[both], 0, 1)).mean() * 255)
    out["ratio_gsplat_over_froxwarp"] = {k: out["timing"]["median_s"] / v["median_s"] for k, v in fx.items()}
    n_isect = meta.get("isect_ids")
    if n_isect is not None:
        out["tile_intersections"] = int(n_isect.numel())
    print(f"  gsplat: {out['timing']['median_s'] * 1e3:.2f} ms for {out['gaussians']:,} Gaussians "
          f"(first call incl. JIT build {out['first_call_s_including_jit_build']:.1f} s)", flush=True)
    return out


def markdown(result: dict[str, Any], info: dict[str, Any], frame: dict[str, Any]) -> str:
    from benchmarks.harness import fmt, md_table

    dev = info.get("gpu") or info["cpu"]
    lines = [f"# gsplat vs froxwarp, one {frame['width']}×{frame['height']} frame ({dev}, {info['device']})", "",
             f"Both in one process on the same device (Warp {info['warp']}"
             + (f", gsplat {result['gsplat']}, torch {result['torch']}" if "gsplat" in result else "")
             + f"). Frame: {frame['describe']}.", "",
             f"Gaussians: {fmt(result['gaussians'])}, {result['gaussian_setup']}; render mode "
             f"{result['render_mode']}. Scale (m): min {result['scale_m']['min']:.2e}, median "
             f"{result['scale_m']['median']:.2e}, max {result['scale_m']['max']:.2e}.", ""]
    pc = result["projection_check"]
    lines += [f"Centres in front of the target: {100 * pc['in_front']:.1f} %, inside the image "
              f"{100 * pc['inside_image']:.1f} %; pixels holding a centre: {100 * pc['pixels_with_a_centre']:.1f} %.",
              ""]
    fx = result["froxwarp"]
    if "timing" in result:
        t = result["timing"]
        lines += [f"gsplat rasterization: **{t['median_s'] * 1e3:.2f} ms** median of {t['repeats']} "
                  f"(min {t['min_s'] * 1e3:.2f} ms) after {t['warmup']} warm-ups; first call including the CUDA "
                  f"JIT build: {result['first_call_s_including_jit_build']:.1f} s (excluded).",
                  f"Coverage (alpha > 0.5): {100 * result['coverage_alpha_gt_0.5']:.1f} %"
                  + (f"; mean |gsplat − froxwarp (one splat per froxel)| on pixels both cover: "
                     f"{result['mean_abs_diff_vs_froxwarp_8bit']:.1f} / 255" if "mean_abs_diff_vs_froxwarp_8bit"
                     in result else "") + ".", ""]
    else:
        lines += [f"gsplat: skipped — {result.get('skipped')}.", ""]
    rows = [[k, fmt(v["froxels"]), fmt(v["rays"]), fmt(v["median_s"] * 1e3, 2),
             fmt(result["ratio_gsplat_over_froxwarp"][k], 2) if "ratio_gsplat_over_froxwarp" in result else "–"]
            for k, v in fx.items()]
    lines += md_table(["froxwarp field", "froxels", "rays", "froxwarp ms", "gsplat / froxwarp"], rows)
    lines += ["", "Ratio > 1: froxwarp is faster. Both times exclude uploads (data already on the device)."]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--size", default=None, help="ROWSxCOLSxWIDTHxHEIGHT of the scene and frame")
    parser.add_argument("--repeats", type=int, default=20)
    args = parser.parse_args(argv)
    from benchmarks.harness import FrameContext, write_frame_result

    ctx = FrameContext.create(args.device, args.size)
    result = run(ctx, repeats=args.repeats)
    return write_frame_result("gsplat", ctx, result, markdown)


if __name__ == "__main__":
    sys.exit(main())
