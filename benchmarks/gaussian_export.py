"""Froxels exported as 3D Gaussians: file size and SH fit error per degree, and the export's time.

``python -m benchmarks.gaussian_export --device cpu`` (also ``python -m benchmarks.run --suite gaussians``):
the classroom (4×4 by default) froxelized and classified (aware), then exported with every froxel at SH
degree 0, 1, 2, 3 (each capped by the froxel's distinct cameras) and with the class-chosen degrees (degree 0
unless non-lambertian) — the residual RMS of the fit over the rays (0–1 display scale), over all and over the
non-lambertian froxels, the 3DGS PLY's size, and the seconds of fit + write. Results:
``benchmarks/results/gaussians_<cpu|cuda>.json`` / ``.md``.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path
from typing import Any


def run(device: str = "cpu", *, size: str = "4x4x640x400", ridge: float = 1e-3) -> dict[str, Any]:
    import warp as wp

    import froxwarp as fw
    from froxwarp.gaussians import froxels_to_gaussians, sh_degree_report, write_3dgs_ply
    from froxwarp.scenes import render_classroom

    rows, cols, width, height = (int(x) for x in size.split("x"))
    lf = render_classroom(rows=rows, cols=cols, width=width, height=height, progress=False).lightfield
    field = fw.froxelize(lf, device=device)
    classes = fw.classify(field, method="aware")
    report = sh_degree_report(field, classes, ridge=ridge)
    wp.synchronize_device(field.device)  # the kernels are compiled: time the transform for context
    t0 = time.perf_counter()
    fw.froxelize(lf, device=device)
    wp.synchronize_device(field.device)
    transform_seconds = time.perf_counter() - t0
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        scene = froxels_to_gaussians(field, classes, ridge=ridge)
        fit_seconds = time.perf_counter() - t0
        t0 = time.perf_counter()
        size_bytes = write_3dgs_ply(Path(tmp) / "scene.ply", scene)
        write_seconds = time.perf_counter() - t0
    return {"inputs": {"size": size, "ridge": ridge, "classify": "aware"}, "froxels": field.num_froxels,
            "rays": field.num_rays, "classes": classes.counts, "degrees": report,
            "by_class": {"gaussians": len(scene), "sh_degree": scene.degree, "ply_bytes": size_bytes,
                         "fit_seconds": fit_seconds, "write_seconds": write_seconds},
            "transform_seconds": transform_seconds}


def markdown(res: dict[str, Any], info: dict[str, Any]) -> str:
    i = res["inputs"]
    lines = [f"# Froxels as 3D Gaussians ({info.get('gpu') or info['cpu']}, {info['device']})", "",
             f"Commit {info.get('commit')}, Warp {info.get('warp')}. The classroom, {i['size']}: {res['froxels']:,} "
             f"froxels of {res['rays']:,} rays, classified `{i['classify']}` ({', '.join(f'{k} {v:,}' for k, v in res['classes'].items())}); "
             f"SH ridge {i['ridge']}. Command: `python -m benchmarks.gaussian_export --device "
             + ("cuda" if "cuda" in info["device"] else "cpu") + "`.", "",
             "| SH degree | Gaussians | PLY (MiB) | PLYs split by degree (MiB) | fit RMS, all (0–1) | fit RMS, non-lambertian | froxels at degree 0 / 1 / 2 / 3 |",
             "|---|---:|---:|---:|---:|---:|---|"]
    for r in res["degrees"]:
        nl = "—" if r["rms_non_lambertian"] is None else f"{r['rms_non_lambertian']:.4f}"
        lines.append(f"| {r['degree']} | {r['gaussians']:,} | {r['ply_bytes'] / 2**20:.1f} | "
                     f"{r['ply_bytes_split_by_degree'] / 2**20:.1f} | {r['rms']:.4f} | {nl} | "
                     f"{' / '.join(f'{n:,}' for n in r['degree_histogram'])} |")
    b = res["by_class"]
    lines += ["", f"Export by class: fit {b['fit_seconds']:.2f} s, PLY write {b['write_seconds']:.2f} s "
              f"({b['ply_bytes'] / 2**20:.1f} MiB, SH degree {b['sh_degree']} in the file); the transform itself "
              f"takes {res['transform_seconds']:.2f} s on this device."]
    return "\n".join(lines)


def write(res: dict[str, Any], device: str) -> None:
    from benchmarks.common import machine, write_result

    info = machine(device)
    write_result(f"gaussians_{'cuda' if 'cuda' in device else 'cpu'}", {"machine": info, **res}, markdown(res, info))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--size", default="4x4x640x400")
    parser.add_argument("--ridge", type=float, default=1e-3)
    args = parser.parse_args(argv)
    device = "cuda:0" if "cuda" in args.device else "cpu"
    res = run(device, size=args.size, ridge=args.ridge)
    write(res, device)
    from benchmarks.common import machine

    print(markdown(res, machine(device)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
