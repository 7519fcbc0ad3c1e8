"""The render rows of the seed and paper suites (same scenes, fields, cameras and options), timed by the render
thread's CPU time (``time.thread_time``: Warp's CPU launches run on the calling thread, so time the thread spent
descheduled on a shared machine does not count), min and median of N repeats interleaved across rows.

    python benchmarks/render_cpu_time.py LABEL OUT.json N     # from a checkout root (PYTHONPATH=that checkout)

Used for issue 28's old-against-new check beside the suites' wall times (``benchmarks/side_by_side.py`` reads both).
"""
import sys, os, json, time
sys.path.insert(0, os.getcwd())
import numpy as np
import froxwarp as fw
from froxwarp.rendering import Renderer
from benchmarks.seed_comparison import render_configs, scene_of
label, out_path, n = sys.argv[1], sys.argv[2], int(sys.argv[3])
rows = {}
for name, size in (("hci", "9x9x512x512"), ("classroom", "4x4x1920x1200")):
    lf, _, _ = scene_of(name, size)
    view = (lf.cameras.rows // 4) * lf.cameras.cols + lf.cameras.cols // 4
    camera = lf.cameras[view]
    novel = camera.with_(position=(lf.cameras[view].position + lf.cameras[view + 1].position) / 2)
    field = fw.froxelize(lf, device="cpu")
    one = fw.reduce(field, "mean-all")
    r_one, r_full, r_bare = Renderer(one), Renderer(field), Renderer(one)
    r_bare.point_fill = False
    cfg = render_configs(r_one, r_full, r_bare, camera, novel)
    if name == "classroom":  # the paper suite's fields: default render of camera 5 and of the reference camera
        cls = fw.classify(field)
        for mode in ("median-lambertian", "adaptive"):
            r = Renderer(fw.reduce(field, mode, classification=cls))
            cfg[f"paper {mode}, original view"] = (r, lf.cameras[5], {})
            cfg[f"paper {mode}, novel view"] = (r, lf.cameras.reference, {})
        cfg["paper mean-all, original view"] = (r_one, lf.cameras[5], {})
        cfg["paper mean-all, novel view"] = (r_one, lf.cameras.reference, {})
        cfg["paper full field, original view"] = (r_full, lf.cameras[5], {})
    for k, (r, c, o) in cfg.items():
        r.render(c, **o)  # warm-up
    ts = {k: [] for k in cfg}
    for _ in range(n):
        for k, (r, c, o) in cfg.items():
            t = time.thread_time(); r.render(c, **o); ts[k].append(time.thread_time() - t)
    for k, v in ts.items():
        rows[f"{name}: {k}"] = {"min_s": float(np.min(v)), "median_s": float(np.median(v)), "times_s": v}
    del field, one, r_one, r_full, r_bare, cfg, lf
from benchmarks.common import machine  # noqa: E402

json.dump({"label": label, "machine": machine("cpu"), "rows": rows}, open(out_path, "w"), indent=1)
print(label, "done", {k: round(v["min_s"] * 1e3, 1) for k, v in rows.items()})
