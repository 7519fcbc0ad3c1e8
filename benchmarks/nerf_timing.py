"""NeRF render time for one frame, next to froxwarp's render of the same frame, in one process.

The network is the original NeRF (Mildenhall et al. 2020) in PyTorch, as its reference code builds it:

* positional encoding γ(p) = (p, sin 2^k p, cos 2^k p), k = 0 … L−1, with L = 10 for positions (63
  inputs) and L = 4 for view directions (27 inputs);
* an 8-layer, 256-wide ReLU MLP on γ(x) with γ(x) concatenated again to the input of layer 6 (the skip
  after layer 5, ``skips=[4]`` in the reference code); density σ from the layer-8 output; a 256-wide
  feature, concatenated with γ(d), through one 128-wide ReLU layer to RGB (sigmoid);
* hierarchical sampling: 64 stratified samples through the coarse network, 128 more drawn by inverse
  transform sampling from the coarse weights, and the fine network (same architecture, own weights) on
  all 64 + 128 = 192 sorted samples: **256 network queries per ray**;
* volume rendering of colour, depth and opacity (alpha compositing, as ``raw2outputs``).

The weights are random (PyTorch's default initialisation, seed 0): only the time is measured, and the
cost of a forward pass does not depend on the weight values. Rays are cast from the same pinhole camera
froxwarp renders; near/far bounds come from the scene's depth range. Rays are processed in chunks
under ``torch.no_grad()``. The main row is full fp32 (TF32 off); TF32 matmuls and bf16 autocast are
extra rows, labelled as such. On CUDA the frame is timed with ``torch.cuda.Event`` after a warm-up chunk.

Published figure: "on an NVIDIA V100, this takes approximately 30 seconds per frame" (Mildenhall et al.,
quoted in the froxel paper; their frames are the NeRF data sets' own sizes, e.g. 800×800 or 1008×756).

    python -m benchmarks.nerf_timing --device cpu --size 4x4x64x40
    python -m benchmarks.nerf_timing --device cuda --size 4x4x1920x1200
"""

from __future__ import annotations

import argparse
import sys
import time
from typing import Any

import numpy as np

PUBLISHED = {
    "seconds_per_frame": 30.0,
    "gpu": "NVIDIA V100",
    "source": "Mildenhall et al. 2020 (NeRF), as quoted in the froxel paper: 'on an NVIDIA V100, this takes "
              "approximately 30 seconds per frame'",
}
N_COARSE, N_FINE = 64, 128
QUERIES_PER_RAY = N_COARSE + (N_COARSE + N_FINE)  # coarse network on 64, fine network on 64 + 128


def _torch():
    try:
        import torch
    except ImportError as exc:  # pragma: no cover - exercised where torch is missing
        raise RuntimeError("the NeRF comparison needs PyTorch (pip install torch)") from exc
    return torch


def build_nerf(torch_device: str = "cpu", *, seed: int = 0):
    """(coarse, fine) NeRF networks with random weights on ``torch_device``."""
    torch = _torch()
    nn = torch.nn

    class NeRF(nn.Module):
        """The original NeRF MLP (D = 8, W = 256, skip at layer 5, view-direction branch of 128)."""

        def __init__(self, depth: int = 8, width: int = 256, input_ch: int = 63, input_ch_views: int = 27,
                     skips: tuple[int, ...] = (4,)):
            super().__init__()
            self.skips = skips
            layers = [nn.Linear(input_ch, width)]
            for i in range(depth - 1):
                layers.append(nn.Linear(width + input_ch if i in skips else width, width))
            self.pts_linears = nn.ModuleList(layers)
            self.alpha_linear = nn.Linear(width, 1)
            self.feature_linear = nn.Linear(width, width)
            self.views_linear = nn.Linear(input_ch_views + width, width // 2)
            self.rgb_linear = nn.Linear(width // 2, 3)

        def forward(self, x, d):
            h = x
            for i, layer in enumerate(self.pts_linears):
                h = torch.relu(layer(h))
                if i in self.skips:
                    h = torch.cat([x, h], -1)
            sigma = self.alpha_linear(h)
            feature = self.feature_linear(h)
            h = torch.relu(self.views_linear(torch.cat([feature, d], -1)))
            rgb = self.rgb_linear(h)
            return torch.cat([rgb, sigma], -1)

    torch.manual_seed(seed)
    coarse = NeRF().to(torch_device).eval()
    fine = NeRF().to(torch_device).eval()
    return coarse, fine


def positional_encoding(x, num_freqs: int):
    """γ(x) = (x, sin(2^0 x), cos(2^0 x), …, sin(2^(L−1) x), cos(2^(L−1) x)), as the reference code."""
    torch = _torch()
    out = [x]
    for k in range(num_freqs):
        f = float(2.0**k)
        out += [torch.sin(x * f), torch.cos(x * f)]
    return torch.cat(out, -1)


def _raw2outputs(raw, z_vals, rays_d):
    torch = _torch()
    dists = z_vals[..., 1:] - z_vals[..., :-1]
    dists = torch.cat([dists, torch.full_like(dists[..., :1], 1e10)], -1) * torch.linalg.norm(rays_d, dim=-1,
                                                                                               keepdim=True)
    rgb = torch.sigmoid(raw[..., :3])
    alpha = 1.0 - torch.exp(-torch.relu(raw[..., 3]) * dists)
    trans = torch.cumprod(torch.cat([torch.ones_like(alpha[..., :1]), 1.0 - alpha + 1e-10], -1), -1)[..., :-1]
    weights = alpha * trans
    rgb_map = (weights[..., None] * rgb).sum(-2)
    depth_map = (weights * z_vals).sum(-1)
    acc_map = weights.sum(-1)
    return rgb_map, depth_map, acc_map, weights


def _sample_pdf(bins, weights, n_samples: int, generator, deterministic: bool):
    torch = _torch()
    weights = weights + 1e-5
    pdf = weights / weights.sum(-1, keepdim=True)
    cdf = torch.cat([torch.zeros_like(pdf[..., :1]), torch.cumsum(pdf, -1)], -1)
    if deterministic:
        u = torch.linspace(0.0, 1.0, n_samples, device=bins.device).expand(*cdf.shape[:-1], n_samples)
    else:
        u = torch.rand(*cdf.shape[:-1], n_samples, device=bins.device, generator=generator)
    u = u.contiguous()
    inds = torch.searchsorted(cdf, u, right=True)
    below = torch.clamp(inds - 1, min=0)
    above = torch.clamp(inds, max=cdf.shape[-1] - 1)
    cdf_g0, cdf_g1 = torch.gather(cdf, -1, below), torch.gather(cdf, -1, above)
    bins_g0, bins_g1 = torch.gather(bins, -1, below), torch.gather(bins, -1, above)
    denom = cdf_g1 - cdf_g0
    denom = torch.where(denom < 1e-5, torch.ones_like(denom), denom)
    t = (u - cdf_g0) / denom
    return bins_g0 + t * (bins_g1 - bins_g0)


def render_rays(coarse, fine, rays_o, rays_d, near: float, far: float, *, generator=None, perturb: bool = True):
    """Hierarchical volume rendering of a batch of rays: (rgb (R, 3), depth (R,), opacity (R,))."""
    torch = _torch()
    n = rays_o.shape[0]
    viewdirs = rays_d / torch.linalg.norm(rays_d, dim=-1, keepdim=True)
    d_enc = positional_encoding(viewdirs, 4)
    t = torch.linspace(0.0, 1.0, N_COARSE, device=rays_o.device)
    z_vals = (near * (1.0 - t) + far * t).expand(n, N_COARSE)
    if perturb:
        mids = 0.5 * (z_vals[..., 1:] + z_vals[..., :-1])
        upper = torch.cat([mids, z_vals[..., -1:]], -1)
        lower = torch.cat([z_vals[..., :1], mids], -1)
        z_vals = lower + (upper - lower) * torch.rand(z_vals.shape, device=rays_o.device, generator=generator)

    def query(model, z):
        pts = rays_o[:, None, :] + rays_d[:, None, :] * z[..., :, None]
        s = z.shape[-1]
        x = positional_encoding(pts.reshape(-1, 3), 10)
        d = d_enc[:, None, :].expand(n, s, d_enc.shape[-1]).reshape(-1, d_enc.shape[-1])
        return model(x, d).reshape(n, s, 4).float()

    raw = query(coarse, z_vals)
    _, _, _, weights = _raw2outputs(raw, z_vals, rays_d)
    z_mid = 0.5 * (z_vals[..., 1:] + z_vals[..., :-1])
    z_samples = _sample_pdf(z_mid, weights[..., 1:-1], N_FINE, generator, deterministic=not perturb).detach()
    z_all, _ = torch.sort(torch.cat([z_vals, z_samples], -1), -1)
    raw = query(fine, z_all)
    rgb, depth, acc, _ = _raw2outputs(raw, z_all, rays_d)
    return rgb, depth, acc


def camera_rays(camera, torch_device: str):
    """Origins and directions (planar: camera-space z = 1) of every pixel centre of ``camera``, (H·W, 3)."""
    torch = _torch()
    v, u = np.mgrid[0 : camera.height, 0 : camera.width].astype(np.float64)
    dirs_cam = np.stack([(u - camera.cx) / camera.fx, (v - camera.cy) / camera.fy, np.ones_like(u)], -1)
    dirs = dirs_cam.reshape(-1, 3) @ np.asarray(camera.rotation).T
    origins = np.broadcast_to(np.asarray(camera.position, np.float64), dirs.shape)
    return (torch.tensor(np.ascontiguousarray(origins), dtype=torch.float32, device=torch_device),
            torch.tensor(dirs, dtype=torch.float32, device=torch_device))


def time_frame(camera, *, near: float, far: float, torch_device: str = "cpu", chunk: int = 32768,
               precision: str = "fp32", warmup: bool = True, seed: int = 0) -> dict[str, Any]:
    """Render one frame of ``camera`` with the random-weight NeRF; returns seconds and counts.

    ``precision``: ``fp32`` (TF32 off), ``tf32`` (TF32 matmuls) or ``bf16`` (bf16 autocast; CUDA only).
    """
    torch = _torch()
    if precision not in ("fp32", "tf32", "bf16"):
        raise ValueError(f"precision must be fp32, tf32 or bf16, got {precision!r}")
    is_cuda = torch_device.startswith("cuda")
    old_tf32 = (torch.backends.cuda.matmul.allow_tf32, torch.backends.cudnn.allow_tf32)
    torch.backends.cuda.matmul.allow_tf32 = precision == "tf32"
    torch.backends.cudnn.allow_tf32 = precision == "tf32"
    try:
        coarse, fine = build_nerf(torch_device, seed=seed)
        rays_o, rays_d = camera_rays(camera, torch_device)
        n = rays_o.shape[0]
        gen = torch.Generator(device=torch_device)
        gen.manual_seed(seed)
        rgb_out = torch.empty((n, 3), dtype=torch.float32, device=torch_device)
        autocast = (torch.autocast("cuda", dtype=torch.bfloat16) if precision == "bf16" and is_cuda
                    else _nullcontext())
        with torch.no_grad(), autocast:
            if warmup:
                m = min(chunk, n)
                render_rays(coarse, fine, rays_o[:m], rays_d[:m], near, far, generator=gen)
            if is_cuda:
                torch.cuda.synchronize()
                torch.cuda.reset_peak_memory_stats()
                start, end = torch.cuda.Event(enable_timing=True), torch.cuda.Event(enable_timing=True)
                start.record()
            t0 = time.perf_counter()
            for i in range(0, n, chunk):
                rgb, _, _ = render_rays(coarse, fine, rays_o[i : i + chunk], rays_d[i : i + chunk], near, far,
                                        generator=gen)
                rgb_out[i : i + chunk] = rgb
            if is_cuda:
                end.record()
                torch.cuda.synchronize()
                seconds = start.elapsed_time(end) / 1000.0
            else:
                seconds = time.perf_counter() - t0
        finite = bool(torch.isfinite(rgb_out).all().item())
        out = {
            "precision": precision, "seconds": seconds, "rays": int(n), "width": camera.width,
            "height": camera.height, "queries_per_ray": QUERIES_PER_RAY, "queries": int(n) * QUERIES_PER_RAY,
            "queries_per_s": int(n) * QUERIES_PER_RAY / seconds, "chunk_rays": int(chunk),
            "near": float(near), "far": float(far), "output_finite": finite,
        }
        if is_cuda:
            out["peak_torch_bytes"] = int(torch.cuda.max_memory_allocated())
        return out
    finally:
        torch.backends.cuda.matmul.allow_tf32, torch.backends.cudnn.allow_tf32 = old_tf32


class _nullcontext:
    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False


def mlp_flops_per_query() -> int:
    """Multiply-adds ×2 of one NeRF network query (linear layers only)."""
    sizes = [(63, 256)] + [(256, 256)] * 4 + [(256 + 63, 256)] + [(256, 256)] * 2 + [(256, 1), (256, 256),
                                                                                    (256 + 27, 128), (128, 3)]
    return 2 * sum(a * b for a, b in sizes)


def scene_bounds(lightfield) -> tuple[float, float]:
    """(near, far) metres for the NeRF samples: the 1st and 99th percentile of the finite depths, widened."""
    d = np.asarray(lightfield.depth[0, :: max(1, lightfield.num_cameras // 4)], dtype=np.float32).ravel()
    d = d[np.isfinite(d) & (d > 0)]
    if d.size == 0:
        return 0.1, 10.0
    lo, hi = np.percentile(d[:: max(1, d.size // 200_000)], [1, 99])
    return float(max(1e-2, 0.8 * lo)), float(1.25 * hi)


def run(ctx, *, precisions=None, chunk: int | None = None) -> dict[str, Any]:
    """NeRF timing of ``ctx``'s frame next to froxwarp's render times from the same process.

    ``ctx`` is a :class:`benchmarks.harness.FrameContext` (made by ``benchmarks.run`` or by :func:`main`).
    """
    torch = _torch()
    is_cuda = ctx.device.is_cuda
    torch_device = "cuda:0" if is_cuda else "cpu"
    if is_cuda and not torch.cuda.is_available():
        raise RuntimeError("torch sees no CUDA device (a CPU build of torch?)")
    precisions = precisions or (["fp32", "tf32", "bf16"] if is_cuda else ["fp32"])
    chunk = chunk or (32768 if is_cuda else 1024)
    near, far = scene_bounds(ctx.lightfield)
    rows = []
    for p in precisions:
        r = time_frame(ctx.target, near=near, far=far, torch_device=torch_device, chunk=chunk, precision=p)
        rows.append(r)
        print(f"  NeRF {p:>5}: {r['seconds']:.3f} s for {r['width']}x{r['height']} "
              f"({r['queries']:,} queries, {r['queries_per_s'] / 1e6:.2f} M queries/s)", flush=True)
    fx = ctx.froxwarp_times()
    ratios = {}
    for r in rows:
        ratios[r["precision"]] = {name: r["seconds"] / t["median_s"] for name, t in fx.items()}
    return {
        "network": "original NeRF: 8x256 ReLU MLP, skip to layer 6 (after layer 5), PE L=10 (pos) / 4 (dir), "
                   "coarse 64 + fine 128 samples (fine net on 192), separate coarse/fine nets",
        "weights": "random (PyTorch default init, seed 0): timing only",
        "queries_per_ray": QUERIES_PER_RAY,
        "mlp_flops_per_query": mlp_flops_per_query(),
        "torch": torch.__version__,
        "torch_device": torch.cuda.get_device_name(0) if is_cuda else "cpu",
        "torch_threads": torch.get_num_threads(),
        "nerf": rows,
        "froxwarp": fx,
        "ratio_nerf_over_froxwarp": ratios,
        "published": PUBLISHED,
    }


def markdown(result: dict[str, Any], info: dict[str, Any], frame: dict[str, Any]) -> str:
    from benchmarks.harness import fmt, md_table

    dev = info.get("gpu") or info["cpu"]
    lines = [f"# NeRF vs froxwarp, one {frame['width']}×{frame['height']} frame ({dev}, {info['device']})", "",
             f"Both measured in one process on the same device: Warp {info['warp']}, torch {result['torch']} "
             f"({result['torch_device']}). Frame: {frame['describe']}.", "",
             f"NeRF: {result['network']}; {result['queries_per_ray']} network queries per ray; "
             f"{result['weights']}. Main row fp32 (TF32 off); other precisions are extra rows.", ""]
    fx = result["froxwarp"]
    header = ["NeRF precision", "rays", "queries", "NeRF s / frame", "M queries/s"] + \
        [f"× froxwarp {k}" for k in fx]
    rows = []
    for r in result["nerf"]:
        rows.append([r["precision"] + ("" if r["precision"] == "fp32" else " (extra)"), fmt(r["rays"]),
                     fmt(r["queries"]), fmt(r["seconds"], 3), fmt(r["queries_per_s"] / 1e6, 2)]
                    + [fmt(result["ratio_nerf_over_froxwarp"][r["precision"]][k], 0) for k in fx])
    lines += md_table(header, rows)
    full_px = 1920 * 1200
    main = next((r for r in result["nerf"] if r["precision"] == "fp32"), None)
    if main and main["rays"] < full_px:
        lines += ["", f"Extrapolated, not measured: at {main['seconds'] / main['rays'] * 1e3:.2f} ms per ray, a "
                  f"1920×1200 frame would take ~{main['seconds'] / main['rays'] * full_px:,.0f} s here (NeRF cost is "
                  "linear in rays)."]
    lines += ["", "froxwarp render of the same frame (median of repeats after a warm-up):", ""]
    lines += md_table(["field", "froxels", "rays", "render ms"],
                      [[k, fmt(v["froxels"]), fmt(v["rays"]), fmt(v["median_s"] * 1e3, 2)] for k, v in fx.items()])
    pub = result["published"]
    lines += ["", f"Published: ~{pub['seconds_per_frame']:.0f} s per frame on an {pub['gpu']} ({pub['source']}). "
              "Ratio = NeRF seconds / froxwarp seconds for the same frame on the same card."]
    if not info["device"].startswith("cuda"):
        lines += ["", "CPU run: a small frame, torch on the machine's cores, Warp on one core; timings are noisy "
                  "(other work may share the CPUs)."]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--size", default=None, help="ROWSxCOLSxWIDTHxHEIGHT of the scene and frame")
    parser.add_argument("--precisions", default=None, help="comma list of fp32,tf32,bf16")
    parser.add_argument("--chunk", type=int, default=None, help="rays per NeRF batch")
    args = parser.parse_args(argv)
    from benchmarks.harness import FrameContext, write_frame_result

    ctx = FrameContext.create(args.device, args.size)
    result = run(ctx, precisions=args.precisions.split(",") if args.precisions else None, chunk=args.chunk)
    return write_frame_result("nerf", ctx, result, markdown)


if __name__ == "__main__":
    sys.exit(main())
