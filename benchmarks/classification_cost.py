"""Cost of the classification methods per million froxels on a large field: paper, robust, aware and model.

The classroom scene (pyrender) at ``--size``, with Gaussian noise of ``--noise`` levels added to its 8-bit
colour (so that the noise-aware methods have noise to measure), froxelized once; each method is classified
``--repeats`` times after one warm call (the first call compiles its kernels) and the median wall time,
synchronised, is reported with the class counts.

    python -m benchmarks.classification_cost --device cpu                              # 4x4x640x400
    python -m benchmarks.classification_cost --device cuda --size 4x4x1920x1200

Writes ``results/classification_cost_<cpu|cuda>.{json,md}``.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import warp as wp

import froxwarp as fw

from .common import machine, write_result
from .harness import device_of, fmt, load_scene, md_table, parse_size

METHODS = ("paper", "robust", "aware", "model")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--size", default="4x4x640x400", help="ROWSxCOLSxWIDTHxHEIGHT of the classroom capture")
    ap.add_argument("--noise", type=float, default=2.0, help="Gaussian noise added to the colour (8-bit levels)")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--name", default=None)
    args = ap.parse_args(argv)
    dev = device_of(args.device)
    rows, cols, width, height = parse_size(args.size)
    lf, _ = load_scene("classroom", rows, cols, width, height)
    rng = np.random.default_rng(0)
    color = np.clip(np.rint(lf.color.astype(np.float32) + rng.normal(0, args.noise, lf.color.shape)), 0, 255)
    lf = fw.LightField(lf.cameras, color.astype(np.uint8), lf.depth)
    field = fw.froxelize(lf, device=dev)
    rows_out = {}
    for method in METHODS:
        fw.classify(field, method=method)
        times = []
        for _ in range(args.repeats):
            wp.synchronize_device(dev)
            t0 = time.perf_counter()
            c = fw.classify(field, method=method)
            wp.synchronize_device(dev)
            times.append(time.perf_counter() - t0)
        seconds = float(np.median(times))
        rows_out[method] = {"seconds": seconds, "seconds_per_million_froxels": seconds * 1e6 / field.num_froxels,
                            "counts": c.counts}
        print(f"{method:8s} {seconds:.3f} s  {seconds * 1e6 / field.num_froxels:.2f} s per M froxels  {c.counts}",
              flush=True)
    payload = {"machine": machine(str(dev)), "size": args.size, "noise": args.noise, "repeats": args.repeats,
               "froxels": field.num_froxels, "rays": field.num_rays, "methods": rows_out}
    name = args.name or f"classification_cost_{'cuda' if dev.is_cuda else 'cpu'}"
    write_result(name, payload, markdown(payload))
    return 0


def markdown(payload: dict) -> str:
    m = payload["machine"]
    where = (f"{m.get('gpu') or m['device_name']} (Warp CUDA backend)" if m["device"].startswith("cuda")
             else f"{m['cpu']} (Warp CPU backend, one core per launch)")
    lines = ["# Classification cost per million froxels", "",
             f"`python -m benchmarks.classification_cost --device {m['device']} --size {payload['size']}` — {where}, "
             f"commit {m['commit']}.", "",
             f"Classroom {payload['size']} (8-bit colour + Gaussian noise σ = {payload['noise']} levels): "
             f"{payload['froxels']:,} froxels, {payload['rays']:,} rays; median of {payload['repeats']} warm calls, "
             "each the whole `fw.classify` (the noise estimate of `aware` and `model` included).", ""]
    rows = [[k, fmt(r["seconds"], 3), fmt(r["seconds_per_million_froxels"], 2),
             ", ".join(f"{n} {v:,}" for n, v in r["counts"].items())] for k, r in payload["methods"].items()]
    lines += md_table(["method", "s", "s per M froxels", "classes"], rows) + [""]
    return "\n".join(lines)


if __name__ == "__main__":
    raise SystemExit(main())
