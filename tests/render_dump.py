"""Every render path's CPU images in one npz, and two such files compared (issue 28's bit-identity check of a refactor):

    python tests/render_dump.py OUT.npz                 # from a checkout root (PYTHONPATH=that checkout)
    python tests/render_dump.py --compare A.npz B.npz   # exit 1 unless every array is identical

The planes fields (full, mean-all, median-lambertian, adaptive; uint8 and float32 colours), a 9×9 array (the grouped
kernels' both mask halves), targets at the borders and a sub-framed video, each fast and plain, in every mode and a set
of options: 3948 arrays. Not collected by pytest."""
import sys, os, time
sys.path.insert(0, os.path.join(os.getcwd(), "tests"))
import numpy as np
import warp as wp
wp.config.log_level = 30
import froxwarp as fw
from froxwarp.rendering import Renderer
from froxwarp.reduction import reduce
from froxwarp.raster import RasterOptions
from render_scenes import lightfield_of, layered_planes, small_array
from test_render import novel_targets, planes_field, planes_scene, subframed_video

def compare(a_path: str, b_path: str) -> int:
    a, b = np.load(a_path), np.load(b_path)
    ka, kb = set(a.files), set(b.files)
    if ka != kb:
        print(f"different arrays: {sorted(ka ^ kb)[:5]}")
        return 1
    bad = [k for k in sorted(ka) if not np.array_equal(a[k], b[k], equal_nan=True)]
    print(f"{len(ka) - len(bad)} of {len(ka)} arrays identical" + (f"; differ: {bad[:20]}" if bad else ""))
    return 1 if bad else 0


if len(sys.argv) == 4 and sys.argv[1] == "--compare":
    sys.exit(compare(sys.argv[2], sys.argv[3]))

t0 = time.time()
out = {}
OPTIONS = [{}, {"mode": "froxels"}, {"mode": "froxels", "soft_depth": None}, {"soft_depth": None, "own_rays": False},
           {"anchor": "cell", "blend": 2}, {"own_rays": False}, {"mode": "froxels", "blend": 1},
           {"raster": RasterOptions(fill_holes=True)}, {"raster": RasterOptions(footprint_margin=0.0, filter_scale=3.0)},
           {"mode": "points"}]

def put(tag, res):
    out[tag + "/color"] = res.color.copy(); out[tag + "/depth"] = res.depth.copy(); out[tag + "/mask"] = res.mask.copy()

def run(name, field, targets, options_list, both=True):
    for fast in ((True, False) if both else (True,)):
        r = Renderer(field); r.fast_paths = fast
        for oi, opts in enumerate(options_list):
            for ti, cam in enumerate(targets):
                put(f"{name}/f{int(fast)}/o{oi}/t{ti}", r.render(cam, **opts))
        if fast:
            r.point_fill = False
            for ti, cam in enumerate(targets):
                put(f"{name}/nofill/t{ti}", r.render(cam, mode="points"))

cams = planes_scene()[0]
full = planes_field()
cls = fw.classify(full)
fields = {"full": full, "mean-all": reduce(full, "mean-all"),
          "median-lambertian": reduce(full, "median-lambertian", classification=cls),
          "adaptive": reduce(full, "adaptive", classification=cls)}
targets = [cams[0], cams[5], cams[10], *novel_targets(cams).values()]
for name, f in fields.items():
    run(name, f, targets, OPTIONS)
print("planes", time.time() - t0, flush=True)
# float32 colours
lf = planes_scene()[2]
lf32 = fw.LightField(lf.cameras, lf.color.astype(np.float32) / 255.0, lf.depth, name="f32")
f32 = fw.froxelize(lf32, device="cpu")
run("f32", f32, targets[:4], OPTIONS[:5])
run("f32-ml", reduce(f32, "median-lambertian", classification=fw.classify(f32)), targets[:4], OPTIONS[:5])
# 9x9 grouped (> 64 cameras)
c9 = small_array(9, 9, width=24, height=18, fx=24.0)
f9 = fw.froxelize(lightfield_of(c9, layered_planes()), device="cpu")
mid = (c9[40].position + c9[41].position + c9[49].position + c9[50].position) / 4
t9 = [c9[70], c9[40].with_(position=mid), c9[13].with_(position=(c9[13].position + c9[14].position) / 2),
      c9[40].with_(position=mid, fx=40.0, fy=40.0), c9[40].with_(position=mid + [0.0, 0.0, 0.2])]
run("nine", f9, t9, OPTIONS)
run("nine-adaptive", reduce(f9, "adaptive", classification=fw.classify(f9)), t9, OPTIONS[:5])
print("nine", time.time() - t0, flush=True)
# borders
c3 = small_array(3, 3, width=40, height=30, fx=40.0)
f3 = fw.froxelize(lightfield_of(c3, layered_planes()), device="cpu")
t3 = [c3[4].with_(position=p) for p in ([0.6, 0.0, 0.0], [0.0, -0.5, 0.0], [0.3, 0.2, 0.4], [-0.2, 0.1, -0.3])]
run("border", f3, t3, OPTIONS)
# video
vlf = subframed_video()
vf = fw.froxelize(vlf, device="cpu")
for fast in (True, False):
    r = Renderer(vf); r.fast_paths = fast
    for time_ in (0.0, 0.5, 1.2, 2.5):
        for k in (0, 3, len(vlf.cameras) - 1):
            for hold in ("latest", True, False):
                for oi, opts in enumerate([{}, {"mode": "froxels"}, {"mode": "points"}]):
                    put(f"video/f{int(fast)}/{time_}/{k}/{hold}/o{oi}", r.render(vlf.cameras[k], time=time_, hold=hold, **opts))
print("video", time.time() - t0, flush=True)
np.savez_compressed(sys.argv[1], **out)
print(len(out), "arrays", time.time() - t0)
