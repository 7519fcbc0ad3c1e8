"""Froxel-transform benchmark: rays/s, time per stage, peak memory and bytes per ray vs ray count.

Each size runs in its own subprocess (so peak memory is per size). The input is the analytic
slanted-plane light field (exact depth, lambertian texture, background rows), or, with ``--scene
classroom``, the pyrender classroom. Times exclude the host→device upload (the light field is made
resident first with :func:`froxwarp.transform.upload`); the upload is reported separately.

    python -m benchmarks.transform_bench --device cpu
    python -m benchmarks.transform_bench --device cuda --sizes 4x4x480x300,4x4x1920x1200,8x8x1920x1200
    python -m benchmarks.transform_bench --merge a/transform_cuda.json b/transform_cuda.json  # one size per call
"""

from __future__ import annotations

import argparse
import json
import re
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

DEFAULT_SIZES = {
    "cpu": "4x4x320x200,4x4x640x400,4x4x960x600,4x4x1920x1200,8x8x1920x1200",
    "cuda": "4x4x320x200,4x4x640x400,4x4x960x600,4x4x1920x1200,8x8x960x600,8x8x1920x1200",
}


def _parse_size(text: str) -> tuple[int, int, int, int]:
    rows, cols, w, h = (int(x) for x in text.lower().split("x"))
    return rows, cols, w, h


def run_one(size: str, device_name: str, repeats: int, scene: str) -> dict:
    """Time one size in this process (called in a subprocess by :func:`main`)."""
    import warp as wp

    wp.config.log_level = 30
    import froxwarp as fw
    from benchmarks.common import slanted_plane_lightfield
    from benchmarks.harness import peak_rss_bytes
    from froxwarp.transform import upload

    rows, cols, w, h = _parse_size(size)
    if scene == "classroom":
        from froxwarp.scenes import render_classroom

        lf = render_classroom(rows=rows, cols=cols, width=w, height=h).lightfield
    else:
        lf = slanted_plane_lightfield(rows, cols, w, h)
    lf.invalid_counts()  # validation bookkeeping, cached on the light field
    device = wp.get_device(device_name)
    rss_before = peak_rss_bytes()
    t0 = time.perf_counter()
    resident = upload(lf, device)
    wp.synchronize_device(device)
    upload_s = time.perf_counter() - t0
    totals = _time_transforms(resident, repeats)
    if device.is_cuda:
        activity = _profile_activities(fw.froxelize, resident)
        host = _profile_host(fw.froxelize, resident)
        ablations = _ablations(resident, repeats)
        arrival = _arrival_order(resident)
        last = fw.froxelize(resident)
        pieces = _library_pieces(last, resident.workspace(resident.native_grid).capacity, repeats)
        del last
    staged = fw.froxelize(resident, time_stages=True)
    staged.check_invariants()
    peak_rss = peak_rss_bytes()
    out = {
        "size": size, "rays": lf.num_rays, "input_bytes": lf.nbytes, "froxels": staged.num_froxels,
        "rays_per_froxel": staged.num_rays / staged.num_froxels, "field_bytes": staged.nbytes,
        "bytes_per_ray": staged.bytes_per_ray, "upload_s": upload_s,
        "total_s_median": statistics.median(totals), "total_s_min": min(totals), "repeats": repeats,
        "rays_per_s": lf.num_rays / statistics.median(totals),
        "stages_s": staged.info["timings"], "hash_capacity": staged.info["hash_capacity"],
    }
    if device.is_cuda:
        out["activities_ms"] = activity
        out["host_profile_ms"] = host
        out["ablations_ms"] = ablations
        out["arrival_order"] = arrival
        out["library_pieces_ms"] = pieces
        out["peak_device_bytes"] = int(wp.get_mempool_used_mem_high(device))
    else:
        out["peak_rss_bytes"] = int(peak_rss)
        out["rss_before_transform_bytes"] = int(rss_before)
    return out


def _time_transforms(resident, repeats: int, **options) -> list[float]:
    """Seconds per transform after a warm-up (compiles / loads kernels, touches memory): CUDA events on
    a GPU, wall time on the CPU (:func:`benchmarks.harness.timed`)."""
    import froxwarp as fw

    from .harness import timed

    return timed(lambda: fw.froxelize(resident, **options), resident.device, repeats=repeats, warmup=1)[1]["times_s"]


def _ablations(resident, repeats: int) -> dict[str, float]:
    """Median ms of the transform with one design choice changed: threads in camera-major ray order
    (instead of rows interleaved across cameras), the other segment sorts (froxelize.SEGMENT_SORTS), and
    hash tables of 1/2 and 1/4 the default slots."""
    from froxwarp.transform import SEGMENT_SORTS

    grid = resident.native_grid
    out = {"default": statistics.median(_time_transforms(resident, repeats)) * 1e3}
    capacity = resident.workspace(grid).capacity
    default_sort = resident.workspace(grid).segment_sort
    variants = {"camera-major threads": {"thread_order": "camera"}}
    variants.update({f"segment sort: {name}": {"segment_sort": name} for name in SEGMENT_SORTS if name != default_sort})
    for label, options in variants.items():
        resident.release()
        out[label] = statistics.median(_time_transforms(resident, repeats, **options)) * 1e3
    for div in (2, 4):
        resident.release()
        out[f"hash table /{div} ({capacity // div} slots)"] = statistics.median(
            _time_transforms(resident, repeats, hash_capacity=capacity // div)) * 1e3
    resident.release()
    return out


def _arrival_order(resident) -> dict[str, float]:
    """How far from canonical the insert's arrival order leaves the froxels' rays (what the segment sort
    has to undo), from the last frame's scratch arrays of a fresh transform: the fraction of froxels
    whose rays are not in ray-index order, and of rays that follow a larger ray index in their froxel."""
    import warp as wp

    import froxwarp as fw
    from froxwarp.kernels import csr

    @wp.kernel
    def descents(local_offsets: wp.array(dtype=wp.int32), order: wp.array(dtype=wp.int32),
                 totals: wp.array(dtype=wp.int64)):
        f = wp.tid()
        n = wp.int64(0)
        for q in range(local_offsets[f] + 1, local_offsets[f + 1]):
            if order[q - 1] > order[q]:
                n += wp.int64(1)
        if n > wp.int64(0):
            wp.atomic_add(totals, 0, wp.int64(1))
            wp.atomic_add(totals, 1, n)

    if resident.lightfield.num_frames != 1:  # the scratch arrays hold only the last frame
        return {}
    field = fw.froxelize(resident)
    ws = resident.workspace(resident.native_grid)
    froxels = field.num_froxels
    order = wp.empty(ws.ray_slot.shape[0], dtype=wp.int32, device=resident.device)
    offsets = wp.empty(froxels + 1, dtype=wp.int32, device=resident.device)  # the scatter's cursors, set again
    wp.launch(csr.place_segments, dim=froxels + 1, inputs=[ws.sort_slots[:froxels], ws.local_offsets, 0],
              outputs=[ws.slot_base, offsets], device=resident.device)
    wp.launch(csr.scatter_rays, dim=ws.run_threads, inputs=[ws.params, ws.chunk, ws.ray_slot, ws.slot_base],
              outputs=[order], device=resident.device)
    totals = wp.zeros(2, dtype=wp.int64, device=resident.device)
    wp.launch(descents, dim=froxels, inputs=[ws.local_offsets, order], outputs=[totals], device=resident.device)
    unsorted, rays_out_of_order = (int(x) for x in totals.numpy())
    return {"froxels_unsorted_fraction": unsorted / max(1, froxels),
            "rays_after_a_larger_fraction": rays_out_of_order / max(1, field.num_rays)}


def _library_pieces(field, capacity: int, repeats: int) -> dict[str, float]:
    """Median ms of the Warp library calls inside a transform that the activity profile cannot see: the
    radix sort of the froxel keys (all 63 key bits and only the bits that vary) and the tally scan."""
    import warp as wp

    from .harness import timed as timed_run

    def timed(fn) -> float:
        """Median milliseconds of ``fn`` on the field's device (one warm-up)."""
        return timed_run(fn, field.device, repeats=repeats, warmup=1)[1]["median_s"] * 1e3

    n = field.num_froxels
    keys_np = field.numpy("keys")
    span_bits = int(keys_np[-1] - keys_np[0]).bit_length() if n else 0
    keys = wp.empty(2 * n, dtype=wp.uint64, device=field.device)
    vals = wp.empty(2 * n, dtype=wp.int32, device=field.device)
    reversed_keys = wp.array(keys_np[::-1].copy(), dtype=wp.uint64, device=field.device)

    def sort(end_bit):
        wp.copy(keys, reversed_keys, count=n)
        wp.utils.radix_sort_pairs(keys, vals, n, 0, end_bit)

    tally = wp.zeros(capacity, dtype=wp.vec2i, device=field.device)
    return {"copy of the keys (subtract from the sorts)": timed(lambda: wp.copy(keys, reversed_keys, count=n)),
            "radix sort, 63 key bits": timed(lambda: sort(63)),
            f"radix sort, {span_bits} bits (key span)": timed(lambda: sort(max(1, span_bits))),
            f"tally scan ({capacity} vec2i)": timed(lambda: wp.utils.array_scan(tally, tally, inclusive=True))}


def _profile_activities(transform, resident) -> dict[str, list]:
    """GPU time per kernel / memcpy / memset of one transform (CUPTI activity records via Warp).

    Returns ``{activity: [count, total ms]}``, longest first; ``"(busy)"`` is their sum, to compare
    with the wall time (the difference is launch gaps and host synchronisation).
    """
    import warp as wp

    wp.timing_begin()
    field = transform(resident)
    records = wp.timing_end()
    del field
    totals: dict[str, list] = {}
    for rec in records:
        name = re.sub(r"_[0-9a-f]{6,}_cuda_kernel_forward$", "", rec.name)
        entry = totals.setdefault(name, [0, 0.0])
        entry[0] += 1
        entry[1] += rec.elapsed
    ordered = dict(sorted(totals.items(), key=lambda kv: -kv[1][1]))
    ordered["(busy)"] = [sum(v[0] for v in totals.values()), sum(v[1] for v in totals.values())]
    return ordered


def _profile_host(transform, resident, calls: int = 5) -> list[list]:
    """Host (Python) time per call of the functions that spend most of it, ``[[function, calls/transform,
    own ms/transform, cumulative ms/transform], ...]`` (cProfile; the waits for the GPU show up in the
    functions that read back)."""
    import cProfile
    import pstats

    profiler = cProfile.Profile()
    profiler.enable()
    for _ in range(calls):
        transform(resident)
    profiler.disable()
    stats = pstats.Stats(profiler).stats
    rows = [[f"{pstats.func_std_string(fn)}", nc / calls, tt * 1e3 / calls, ct * 1e3 / calls]
            for fn, (_cc, nc, tt, ct, _callers) in stats.items()]
    return sorted(rows, key=lambda r: -r[2])[:15]


def _fit_exponent(rows: list[dict]) -> float | None:
    """Least-squares slope of log time vs log rays over the sizes that ran (None below two sizes)."""
    ok = [r for r in rows if "error" not in r]
    if len(ok) < 2:
        return None
    return float(np.polyfit(np.log([r["rays"] for r in ok]), np.log([r["total_s_median"] for r in ok]), 1)[0])


def _markdown(info: dict, scene: str, repeats: int, rows: list[dict], fit: float | None) -> str:
    """The result file's markdown: table per size, ``fit`` (:func:`_fit_exponent`), ablations, arrival
    order, library pieces, profile."""
    ok = [r for r in rows if "error" not in r]
    order = ["insert", "compact", "csr", "gather", "stats", "concat", "check"]
    stage_names = sorted({k for r in ok for k in r["stages_s"]} - {"upload"},
                         key=lambda k: order.index(k) if k in order else len(order))
    md = [f"# Froxel transform benchmark ({info.get('gpu') or info['cpu']}, {info['device']})", "",
          f"Warp {info['warp']}, scene `{scene}`, median of {repeats} runs after a warm-up; input already "
          "resident on the device (upload listed separately). Peak memory: "
          + ("device mempool high-water mark." if info["device"] != "cpu" else "process max RSS (includes the input)."), "",
          "| input | rays | froxels | rays/froxel | total ms | M rays/s | B/ray (field) | peak MiB | upload ms | "
          + " | ".join(f"{s} ms" for s in stage_names) + " |",
          "|" + "---|" * (9 + len(stage_names))]
    for r in ok:
        peak = r.get("peak_device_bytes", r.get("peak_rss_bytes", 0)) / 2**20
        md.append(
            f"| {r['size']} | {r['rays']/1e6:.2f} M | {r['froxels']/1e6:.3f} M | {r['rays_per_froxel']:.2f} | "
            f"{r['total_s_median']*1e3:.2f} | {r['rays_per_s']/1e6:.1f} | {r['bytes_per_ray']:.1f} | {peak:.0f} | "
            f"{r['upload_s']*1e3:.1f} | " + " | ".join(f"{r['stages_s'].get(s, 0)*1e3:.2f}" for s in stage_names) + " |"
        )
    for r in rows:
        if "error" in r:
            md.append(f"| {r['size']} | failed: {r['error']} |")
    if fit is not None:
        md += ["", f"Cost vs rays: time ∝ rays^{fit:.3f} (least-squares fit in log-log over all sizes)."]
    md += ["", "Stage times come from a separate run that synchronises after each stage; totals do not."]
    ablated = [r for r in ok if r.get("ablations_ms")]
    if ablated:
        names = list(ablated[0]["ablations_ms"])
        md += ["", "Ablations (median ms, same runs' settings, one design choice changed at a time):", "",
               "| input | " + " | ".join(names) + " |", "|" + "---|" * (len(names) + 1)]
        md += [f"| {r['size']} | " + " | ".join(f"{r['ablations_ms'].get(n, float('nan')):.2f}" for n in names) + " |"
               for r in ablated]
    arrived = [r for r in ok if r.get("arrival_order")]
    if arrived:
        md += ["", "Arrival order the segment sort undoes (fraction of froxels whose rays the insert left out of "
               "ray-index order; fraction of rays that follow a larger index in their froxel):", ""]
        md += [f"- {r['size']}: " + ", ".join(f"{k} {v:.4f}" for k, v in r["arrival_order"].items()) for r in arrived]
    pieced = [r for r in ok if r.get("library_pieces_ms")]
    if pieced:
        md += ["", "Library calls inside the transform, timed alone (median ms, CUDA events):", ""]
        md += [f"- {r['size']}: " + ", ".join(f"{k} {v:.3f}" for k, v in r["library_pieces_ms"].items()) for r in pieced]
    profiled = [r for r in ok if r.get("activities_ms")]
    if profiled:
        md += ["", "GPU time per kernel of one transform (CUPTI activity records through `wp.timing_begin`; "
               "CUB's sort and scans are not recorded; `(busy)` = their sum):", ""]
        for r in profiled:
            md.append(f"- {r['size']}: " + ", ".join(f"{k.replace('forward kernel ', '')} {v[1]:.3f}"
                                                   for k, v in r["activities_ms"].items()))
    return "\n".join(md)


def _merge(paths: list[str], name: str) -> int:
    """Combine result files of one machine and scene (e.g. one size per GPU call) into ``<name>``."""
    from benchmarks.common import load_result, write_result

    def label(info: dict) -> str:
        return f"{info.get('gpu') or info['cpu']} ({info['device']})"

    parts = []
    for path in paths:
        part = load_result(Path(path).stem, Path(path).parent)
        if part is None:
            raise SystemExit(f"{path}: no readable result file")
        parts.append(part)
    first = parts[0]
    for path, part in zip(paths, parts):
        for field in ("scene", "repeats"):
            if part[field] != first[field]:
                raise SystemExit(f"{path}: {field} {part[field]!r} differs from {paths[0]}'s {first[field]!r}")
        if label(part["machine"]) != label(first["machine"]):
            raise SystemExit(f"{path}: measured on {label(part['machine'])}, not on {label(first['machine'])} "
                             f"like {paths[0]}")
    rows = sorted((r for part in parts for r in part["results"]), key=lambda r: r.get("rays", 0))
    fit = _fit_exponent(rows)
    jp, mp = write_result(name, {"machine": first["machine"], "scene": first["scene"], "repeats": first["repeats"],
                                 "exponent": fit, "results": rows, "merged_from": [part.get("date") for part in parts]},
                          _markdown(first["machine"], first["scene"], first["repeats"], rows, fit))
    print(f"wrote {jp} and {mp}")
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--device", default="cpu", help="Warp device: cpu or cuda (default cpu)")
    parser.add_argument("--sizes", default=None, help="comma list of ROWSxCOLSxWIDTHxHEIGHT")
    parser.add_argument("--repeats", type=int, default=None, help="timed runs per size (default cpu 3, cuda 20)")
    parser.add_argument("--scene", choices=("slanted-plane", "classroom"), default="slanted-plane")
    parser.add_argument("--name", default=None, help="result file stem (default transform_<device>)")
    parser.add_argument("--merge", nargs="+", metavar="JSON", default=None,
                        help="combine result files of one machine (e.g. one size per GPU call) into --name")
    parser.add_argument("--one", default=None, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.merge:
        return _merge(args.merge, args.name or "transform_cuda")
    device = "cuda:0" if args.device.startswith("cuda") else "cpu"
    repeats = args.repeats or (20 if device != "cpu" else 3)
    if args.one:
        print(json.dumps(run_one(args.one, device, repeats, args.scene)))
        return 0

    from benchmarks.common import machine, write_result

    sizes = (args.sizes or DEFAULT_SIZES["cuda" if device != "cpu" else "cpu"]).split(",")
    rows = []
    for size in sizes:
        proc = subprocess.run(
            [sys.executable, "-m", "benchmarks.transform_bench", "--one", size, "--device", device,
             "--repeats", str(repeats), "--scene", args.scene],
            capture_output=True, text=True,
        )
        if proc.returncode != 0:
            print(f"{size}: failed\n{proc.stderr[-2000:]}", file=sys.stderr)
            rows.append({"size": size, "error": proc.stderr.strip().splitlines()[-1] if proc.stderr else "failed"})
            continue
        row = json.loads(proc.stdout.strip().splitlines()[-1])
        rows.append(row)
        print(f"{size:>16} {row['rays']/1e6:8.2f} M rays  {row['total_s_median']*1e3:10.2f} ms  "
              f"{row['rays_per_s']/1e6:8.2f} M rays/s  {row['bytes_per_ray']:.1f} B/ray", flush=True)
        for activity, (count, ms) in row.get("activities_ms", {}).items():
            print(f"{'':>18}{ms:9.3f} ms  {count:4d}x  {activity}")
        for name, ms in row.get("ablations_ms", {}).items():
            print(f"{'':>18}ablation {ms:9.3f} ms  {name}")
        for name, x in row.get("arrival_order", {}).items():
            print(f"{'':>18}arrival  {x:9.4f}     {name}")
        for name, ms in row.get("library_pieces_ms", {}).items():
            print(f"{'':>18}library  {ms:9.3f} ms  {name}")
        for name, calls, own, cum in row.get("host_profile_ms", [])[:8]:
            print(f"{'':>18}host {own:8.3f} ms own {cum:8.3f} ms cum {calls:5.1f}x  {name[-90:]}")
    info = machine(device)
    fit = _fit_exponent(rows)
    name = args.name or f"transform_{'cuda' if device != 'cpu' else 'cpu'}"
    jp, mp = write_result(name, {"machine": info, "scene": args.scene, "repeats": repeats, "exponent": fit,
                                 "results": rows}, _markdown(info, args.scene, repeats, rows, fit))
    print(f"wrote {jp} and {mp}")
    return 0 if all("error" not in r for r in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
