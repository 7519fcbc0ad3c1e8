"""Rays kept against leave-one-out quality of ``median-lambertian`` with the ``model`` classes against ``aware``'s
at an equal ray budget, on a Cycles capture (8-bit sRGB, as a PNG would hold it).

Each held-out camera is removed, the other views are froxelized, classified (``model`` at its defaults;
``aware`` at the τσ that keeps the same number of rays, found by bisection, and at its default τσ = 2), reduced
with ``median-lambertian`` (lambertian froxels → their median ray, the rest keep their rays) and rendered at the
held-out camera; SSIM and PSNR (dB) on the 0–1 sRGB display values against its capture.

    python -m benchmarks.model_tradeoff [--scene lab] [--holdouts 5,10] [--device cpu]

Writes ``results/model_tradeoff_<scene>_<cpu|cuda>.{json,md}``.
"""

from __future__ import annotations

import argparse

import numpy as np

from froxwarp.classification import classify
from froxwarp.evaluate import leave_one_out
from froxwarp.io import read_capture
from froxwarp.reduction import reduce

from .common import machine, write_result
from .cycles_classification import encoded
from .harness import fmt, md_table


def loo(lf, holdouts, device, classify_kwargs) -> dict:
    """Leave-one-out of ``median-lambertian`` reduced fields classified with ``classify_kwargs``."""
    rays, kept_share = [], []

    def reducer(field):
        c = classify(field, **classify_kwargs)
        red = reduce(field, "median-lambertian", classification=c)
        rays.append(red.num_rays)
        kept_share.append(red.num_rays / max(1, field.num_rays))
        return red

    ev = leave_one_out(lf, cameras=holdouts, reduce=reducer, device=device, baseline=False)["froxwarp"]
    ssim = [s.ssim for s in ev.scores]
    psnr = [s.psnr for s in ev.scores]
    return {"classify": {k: v for k, v in classify_kwargs.items()}, "rays": int(np.mean(rays)),
            "rays_kept": float(np.mean(kept_share)), "ssim": float(np.mean(ssim)), "psnr": float(np.mean(psnr)),
            "per_camera": [{"camera": int(k), "ssim": float(a), "psnr": float(b)}
                           for k, a, b in zip(holdouts, ssim, psnr)]}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scene", default="lab", choices=("lab", "room", "texture"))
    ap.add_argument("--variant", default="noisy256")
    ap.add_argument("--holdouts", default="5,10", help="held-out cameras")
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--name", default=None)
    args = ap.parse_args(argv)
    from .blender_lab import lab_folder

    holdouts = [int(k) for k in args.holdouts.split(",") if k]
    lf = encoded(read_capture(lab_folder(args.variant, scene=args.scene)), "8-bit sRGB")
    rows = {"model": loo(lf, holdouts, args.device, {"method": "model"})}
    rows["aware (τσ = 2)"] = loo(lf, holdouts, args.device, {"method": "aware"})
    target = rows["model"]["rays"]
    lo, hi = 0.0, 16.0  # aware's τσ: more rays kept at a lower τσ
    best = None
    for _ in range(9):
        mid = 0.5 * (lo + hi)
        r = loo(lf, holdouts, args.device, {"method": "aware", "std_threshold": mid})
        if best is None or abs(r["rays"] - target) < abs(best["rays"] - target):
            best = r
        if r["rays"] > target:
            lo = mid
        else:
            hi = mid
        if abs(r["rays"] - target) <= 0.005 * target:
            break
    rows["aware at model's ray budget"] = best
    name = args.name or f"model_tradeoff_{args.scene}_{'cuda' if args.device.startswith('cuda') else 'cpu'}"
    payload = {"machine": machine(args.device), "scene": args.scene, "variant": args.variant, "holdouts": holdouts,
               "rays_full": int(lf.num_rays * (lf.num_cameras - 1) / lf.num_cameras), "rows": rows}
    write_result(name, payload, markdown(payload))
    for k, r in rows.items():
        print(f"{k:32s} rays {r['rays']:8d} ({r['rays_kept']:.3f})  SSIM {r['ssim']:.4f}  PSNR {r['psnr']:.2f}")
    return 0


def markdown(payload: dict) -> str:
    m = payload["machine"]
    where = (f"{m.get('gpu') or m['device_name']} (Warp CUDA backend)" if m["device"].startswith("cuda")
             else f"{m['cpu']} (Warp CPU backend)")
    lines = [f"# median-lambertian with the model classes against aware at equal ray budget ({payload['scene']})", "",
             f"`python -m benchmarks.model_tradeoff --scene {payload['scene']} --holdouts "
             f"{','.join(map(str, payload['holdouts']))} --device {m['device']}` — {where}, commit {m['commit']}.", "",
             f"Cycles `{payload['scene']}` scene, `{payload['variant']}` render as 8-bit sRGB; leave-one-out at cameras "
             f"{payload['holdouts']} (the field of the other 15 views, {payload['rays_full']:,} rays); SSIM / PSNR on "
             "the 0–1 sRGB display values. `aware at model's ray budget`: aware's τσ bisected until it keeps the "
             "rays model keeps (within 0.5 % or 9 steps).", ""]
    rows = [[k, f"{r['classify']}", f"{r['rays']:,}", fmt(r["rays_kept"]), fmt(r["ssim"], 4), fmt(r["psnr"], 2)]
            for k, r in payload["rows"].items()]
    lines += md_table(["classes", "classify", "rays kept", "share", "SSIM", "PSNR (dB)"], rows) + [""]
    return "\n".join(lines)


if __name__ == "__main__":
    raise SystemExit(main())
