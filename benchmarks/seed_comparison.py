"""froxwarp against the seed paper's own design on one CPU core, in one process, on the same light fields.

The seed design (:mod:`benchmarks.seed_design`: numba typed-dict transform, nearest-froxel render) and
froxwarp run interleaved — seed, froxwarp, seed, … — ``repeats`` times each (median reported), after one
untimed warm-up of each (numba's compile / cache load, Warp's module load), with the process pinned to
one core and numba on one thread (Warp's CPU kernels are single-threaded). Scenes:

``hci``        an HCI-style 9×9 × 512² light field, numpy-made (:func:`benchmarks.common.hci_like_lightfield`:
               shifted sensors, f = 100 mm / 35 mm, 5 cm baseline, 70 % background at 1e11 m) — rendering
               81 views with pyrender would take longer than the benchmark itself
``classroom``  the 4×4 classroom (:mod:`froxwarp.scenes`, pyrender), paper size 1920×1200 by default

Per scene: transform (seed vs plain ``froxelize(lf)`` vs ``froxelize(upload(lf))`` with its workspace
reused); render of one original view (camera (rows/4, cols/4), off the reference) at the light field's
size: the seed render of its froxels vs froxwarp's ``mode="points"`` (one pixel per froxel, hard z-buffer, 3 × 3
crack fill; also without the fill) and ``mode="froxels"`` (one splat per froxel, hard z-buffer) of the
one-ray-per-froxel field (``reduce(field, "mean-all")``), the same modes of the full field, and the default render
of the full field; SSIM against the captured view. The same for a novel view halfway to the
next capture camera (time only: no captured image; the seed design renders that camera too). A per-stage
profile of every froxwarp render (``time_stages=True``). Ratios are seed time / froxwarp time for
the transform (> 1: froxwarp faster) and froxwarp time / seed time for renders (> 1: froxwarp slower).
Also a per-stage profile of one ``froxelize(lf, time_stages=True)`` and its hash-table record.

    python -m benchmarks.seed_comparison                       # both scenes → results/seed_comparison_cpu.*
    python -m benchmarks.seed_comparison --scenes hci --repeats 3
    python -m benchmarks.run --suite seed
"""

from __future__ import annotations

import argparse
import contextlib
import gc
import os
import statistics
import sys
import time
from collections.abc import Callable, Iterator
from typing import Any

import numpy as np

__all__ = ["run", "markdown", "write", "pin_one_core", "DEFAULT_SIZES"]

DEFAULT_SIZES = {"hci": "9x9x512x512", "classroom": "4x4x1920x1200"}


@contextlib.contextmanager
def pin_one_core() -> Iterator[int | None]:
    """Pin this process to one CPU core (the last one it may use) while the block runs, then restore its
    affinity; yields the core, or None where affinity is not supported."""
    try:
        before = os.sched_getaffinity(0)
        core = max(before)
        os.sched_setaffinity(0, {core})
    except (AttributeError, OSError):
        yield None
        return
    try:
        yield core
    finally:
        os.sched_setaffinity(0, before)


def _interleaved(fns: dict[str, Callable[[], Any]], repeats: int) -> tuple[dict[str, dict[str, Any]], dict[str, Any]]:
    """Run every function once untimed, then ``repeats`` rounds of all of them in turn; per name the
    median / min / all seconds, and each one's last result."""
    last = {name: fn() for name, fn in fns.items()}
    times: dict[str, list[float]] = {name: [] for name in fns}
    for _ in range(repeats):
        for name, fn in fns.items():
            last[name] = None
            gc.collect()
            t0 = time.perf_counter()
            last[name] = fn()
            times[name].append(time.perf_counter() - t0)
    return ({name: {"median_s": statistics.median(t), "min_s": min(t), "times_s": t} for name, t in times.items()},
            last)


def scene_of(name: str, size: str):
    from benchmarks.common import hci_like_lightfield
    from benchmarks.harness import load_scene, parse_size

    rows, cols, w, h = parse_size(size)
    t0 = time.perf_counter()
    if name == "hci":
        if w != h:
            raise ValueError(f"the HCI-style scene has square views, got {size}")
        lf = hci_like_lightfield(rows, cols, w)
        how = "made by numpy (benchmarks.common.hci_like_lightfield)"
    elif name == "classroom":
        lf, _ = load_scene("classroom", rows, cols, w, h, memo=False)
        how = "rendered by pyrender (froxwarp.scenes.render_classroom, fixture cache)"
    else:
        raise ValueError(f"unknown scene {name!r}; choose hci or classroom")
    lf.invalid_counts()
    return lf, how, time.perf_counter() - t0


def render_configs(r_one, r_full, r_bare, camera, novel) -> dict[str, tuple]:
    """froxwarp's render rows: name → (renderer, camera, options) for the one-ray field's renderer ``r_one`` (and
    ``r_bare``, the same without the points' crack fill), the full field's ``r_full``, the capture view ``camera`` and
    the ``novel`` view (``benchmarks/render_cpu_time.py`` times the same rows by CPU time)."""
    return {
        'one ray per froxel, mode="points"': (r_one, camera, dict(mode="points")),
        'one ray per froxel, mode="points", no crack fill': (r_bare, camera, dict(mode="points")),
        'one ray per froxel, mode="froxels"': (r_one, camera, dict(mode="froxels", soft_depth=None)),
        'full field, mode="points"': (r_full, camera, dict(mode="points")),
        'full field, mode="froxels"': (r_full, camera, dict(mode="froxels", soft_depth=None)),
        "full field, default render": (r_full, camera, {}),
        'novel view: one ray per froxel, mode="points"': (r_one, novel, dict(mode="points")),
        'novel view: one ray per froxel, mode="froxels"': (r_one, novel, dict(mode="froxels", soft_depth=None)),
        'novel view: full field, mode="froxels"': (r_full, novel, dict(mode="froxels", soft_depth=None)),
        "novel view: full field, default render": (r_full, novel, {}),
    }


def run_scene(name: str, size: str, *, repeats: int = 5) -> dict[str, Any]:
    """The comparison on one scene (module docstring)."""
    import froxwarp as fw
    from benchmarks import seed_design as sd
    from froxwarp.rendering import Renderer

    lf, how, scene_s = scene_of(name, size)
    rows, cols = lf.cameras.rows, lf.cameras.cols
    view = (rows // 4) * cols + cols // 4
    camera = lf.cameras[view]
    reference = lf.color_float(0, view)
    print(f"  {name} {size}: {lf.num_rays:,} rays, {100 * (lf.depth > 1e10).mean():.1f} % background "
          f"({scene_s:.1f} s to make); view {view}", flush=True)

    resident = fw.upload(lf, "cpu")
    transforms, last = _interleaved({
        "seed design": lambda: sd.seed_transform(lf),
        "froxelize(lf)": lambda: fw.froxelize(lf, device="cpu"),
        "froxelize(upload(lf)), workspace reused": lambda: fw.froxelize(resident),
    }, repeats)
    seed_field, field = last["seed design"], last["froxelize(lf)"]
    if seed_field.num_froxels != field.num_froxels:
        raise AssertionError(f"seed design has {seed_field.num_froxels} froxels, froxwarp {field.num_froxels}")
    hash_plain = dict(field.info)
    for k, v in transforms.items():
        print(f"    transform {k:>42}: {v['median_s']:8.3f} s", flush=True)
    staged = fw.froxelize(lf, device="cpu", time_stages=True)
    resident.release()
    del last

    one_ray = fw.reduce(field, "mean-all")
    r_one, r_full = Renderer(one_ray), Renderer(field)
    # froxwarp's renders: (renderer, camera, options); the novel view (halfway to the next capture camera, in
    # the array plane) has no captured image: time only, against the seed design's render of the same camera
    novel = camera.with_(position=(lf.cameras[view].position + lf.cameras[view + 1].position) / 2)
    r_bare = Renderer(one_ray)
    r_bare.point_fill = False  # the points render without its crack fill (SSIM with and without)
    configs = render_configs(r_one, r_full, r_bare, camera, novel)
    fns = {"seed design": lambda: sd.seed_render(seed_field, camera),
           "seed design, novel view": lambda: sd.seed_render(seed_field, novel)}
    for k, (ren, cam, opts) in configs.items():
        fns[k] = lambda ren=ren, cam=cam, opts=opts: ren.render(cam, **opts).color
    renders, images = _interleaved(fns, repeats)
    for k, v in renders.items():
        if not k.startswith("novel") and "novel" not in k:
            v["ssim"] = float(fw.ssim(reference, np.clip(images[k], 0.0, 1.0), data_range=1.0))
        print(f"    render {k:>46}: {v['median_s'] * 1e3:9.2f} ms" + (f", SSIM {v['ssim']:.4f}" if "ssim" in v else ""),
              flush=True)
    # one staged render per configuration (the median of three): where the time goes
    render_stages, render_info = {}, {}
    for k, (ren, cam, opts) in configs.items():
        runs = [ren.render(cam, time_stages=True, **opts) for _ in range(3)]
        render_stages[k] = {st: statistics.median(r.timings[st] for r in runs) for st in runs[0].timings}
        render_info[k] = {"own_rays_cover": runs[0].info["own_rays_cover"], "froxels": runs[0].info["froxels"]}
    seed_t, seed_r = transforms["seed design"]["median_s"], renders["seed design"]["median_s"]
    seed_novel = renders["seed design, novel view"]["median_s"]
    return {
        "scene": name, "size": size, "made_by": how, "scene_s": scene_s, "rays": lf.num_rays,
        "background_percent": float(100 * (lf.depth > 1e10).mean()), "froxels": field.num_froxels,
        "one_ray_froxels": one_ray.num_froxels, "view": view, "render_size": [camera.width, camera.height],
        "transform": transforms, "render": renders,
        "transform_speedup_over_seed": {k: seed_t / v["median_s"] for k, v in transforms.items() if k != "seed design"},
        "render_time_over_seed": {k: v["median_s"] / (seed_novel if k.startswith("novel") else seed_r)
                                  for k, v in renders.items() if not k.startswith("seed design")},
        "render_stages_s": render_stages, "render_info": render_info,
        "hash_table": hash_plain, "stages_s": staged.info["timings"], "stages_hash_table": {
            k: v for k, v in staged.info.items() if k != "timings"},
    }


def run(device_name: str = "cpu", *, scenes: str = "hci,classroom", hci_size: str | None = None,
        classroom_size: str | None = None, repeats: int = 5) -> dict[str, Any]:
    """Both scenes (or those named) on one core of the CPU; ``device_name`` must be the CPU."""
    from benchmarks import seed_design as sd

    if device_name != "cpu":
        raise ValueError("the seed-design comparison runs on the CPU (the seed design is a CPU design)")
    if not sd.HAS_NUMBA:
        raise RuntimeError("the seed-design baseline needs numba: pip install numba (or pip install -e '.[bench]')")
    import warp as wp

    sd.use_one_thread()
    wp.init()
    sizes = {"hci": hci_size or DEFAULT_SIZES["hci"], "classroom": classroom_size or DEFAULT_SIZES["classroom"]}
    with pin_one_core() as core:
        t0 = time.perf_counter()
        sd.warm_up()
        warm = time.perf_counter() - t0
        results = [run_scene(s.strip(), sizes[s.strip()], repeats=repeats) for s in scenes.split(",") if s.strip()]
    import numba

    return {"pinned_core": core, "numba": numba.__version__, "numba_threads": numba.get_num_threads(),
            "numba_warm_up_s": warm, "repeats": repeats, "scenes": results}


def markdown(result: dict[str, Any], info: dict[str, Any]) -> str:
    from benchmarks.harness import md_table

    lines = [f"# froxwarp vs the seed paper's design, one CPU core ({info['cpu']})", "",
             f"Commit {info.get('commit')}, Warp {info['warp']}, numba {result['numba']} "
             f"({result['numba_threads']} thread), process pinned to core {result['pinned_core']} of "
             f"{info.get('cpu_count')}; median of {result['repeats']} interleaved runs (seed, froxwarp, … in turn, "
             "after one untimed warm-up each) in one process on the same light field. The seed design: "
             "`benchmarks/seed_design.py` (numba typed-dict transform, nearest-froxel render). This machine is "
             "shared, so CPU timings are noisy.", ""]
    for s in result["scenes"]:
        T, R = s["transform"], s["render"]
        sp, sr = s["transform_speedup_over_seed"], s["render_time_over_seed"]
        seed_t, seed_r = T["seed design"], R["seed design"]
        lines += [f"## {s['scene']} {s['size']}", "",
                  f"{s['rays']:,} rays ({s['background_percent']:.1f} % background), {s['froxels']:,} froxels; "
                  f"light field {s['made_by']}. Render: original view {s['view']} at {s['render_size'][0]}×"
                  f"{s['render_size'][1]}, SSIM against the captured view (full-field renders of an original view "
                  "write that camera's own rays to their pixels, hence SSIM 1).", ""]
        rows = [[f"transform, {k}", f"{seed_t['median_s']:.3f} s", f"{v['median_s']:.3f} s",
                 f"{sp[k]:.2f}× faster" if sp[k] >= 1 else f"{1 / sp[k]:.2f}× slower"]
                for k, v in T.items() if k != "seed design"]
        seed_n = R.get("seed design, novel view")
        for k, v in R.items():
            if k.startswith("seed design"):
                continue
            if k.startswith("novel"):
                seed_cell, mine = f"{seed_n['median_s'] * 1e3:.1f} ms", f"{v['median_s'] * 1e3:.1f} ms"
            else:
                seed_cell = f"{seed_r['median_s'] * 1e3:.1f} ms (SSIM {seed_r['ssim']:.4f})"
                mine = f"{v['median_s'] * 1e3:.1f} ms (SSIM {v['ssim']:.4f})"
            rows.append([f"render, {k}", seed_cell, mine, f"{sr[k]:.2f}× slower" if sr[k] >= 1 else f"{1 / sr[k]:.2f}× faster"])
        lines += md_table(["one CPU core, median", "seed design", "froxwarp", "froxwarp vs seed"], rows) + [""]
        if s.get("render_stages_s"):
            names = sorted({st for d in s["render_stages_s"].values() for st in d if st != "total"},
                           key=["select", "clear", "own", "splat", "soft", "resolve", "holes"].index)
            srows = [[k, *(f"{1e3 * d.get(st, 0.0):.2f}" for st in names), f"{1e3 * d['total']:.2f}",
                      "yes" if s["render_info"][k]["own_rays_cover"] else "no"]
                     for k, d in s["render_stages_s"].items()]
            lines += [f"Render stages (ms, `render(..., time_stages=True)`, median of 3 after the timed runs; `own`: the "
                      "target camera's own rays drawn first; where they cover every pixel no splat can show and the splat "
                      "passes are skipped):", ""]
            lines += md_table(["render", *names, "total", "own rays cover the view"], srows) + [""]
        st = s["stages_s"]
        total = sum(st.values())
        lines += ["Stages of one `froxelize(lf, time_stages=True)` (seconds, share): " + ", ".join(
            f"{k} {v:.3f} ({100 * v / total:.0f} %)" for k, v in st.items() if v >= 5e-4) + ".",
                  f"Hash table of the plain calls: {s['hash_table']}.", ""]
    return "\n".join(lines)


def write(result: dict[str, Any], name: str = "seed_comparison_cpu") -> int:
    from benchmarks.common import machine, write_result

    info = machine("cpu")
    jp, mp = write_result(name, {"machine": info, **result}, markdown(result, info))
    print(f"wrote {jp} and {mp}")
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--scenes", default="hci,classroom", help="comma list of hci, classroom")
    parser.add_argument("--hci-size", default=None, help=f"ROWSxCOLSxSIZExSIZE (default {DEFAULT_SIZES['hci']})")
    parser.add_argument("--classroom-size", default=None, help=f"default {DEFAULT_SIZES['classroom']}")
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--name", default="seed_comparison_cpu", help="result file name (in benchmarks/results)")
    args = parser.parse_args(argv)
    t0 = time.perf_counter()
    result = run("cpu", scenes=args.scenes, hci_size=args.hci_size, classroom_size=args.classroom_size,
                 repeats=args.repeats)
    result["seconds"] = time.perf_counter() - t0
    return write(result, args.name)


if __name__ == "__main__":
    sys.exit(main())
