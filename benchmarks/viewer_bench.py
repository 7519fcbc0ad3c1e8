"""What the viewer renders while a browser camera moves and once it rests (sizes and seconds), per scene size.

    python -m benchmarks.viewer_bench --device cpu --sizes 4x4x320x200 --canvas 1280x800

For each classroom size and shown field (full, adaptive) a viewer serves a headless viser client
(:class:`froxwarp.viewer.client.HeadlessClient`) whose camera flies a short path at ``--rate`` reports per
second (as a browser does while dragging) and then rests. Recorded from the viewer's render log: the size the
pacer picked while moving and its render seconds, frames delivered per second while moving, the refined view's
size and seconds, and the pacer's fitted model (fixed seconds + seconds per megapixel). Results:
``benchmarks/results/viewer_<device>.{json,md}``.
"""

from __future__ import annotations

import argparse
import json
import platform
import time
from pathlib import Path

import numpy as np
import warp as wp

wp.config.log_level = 30

RESULTS = Path(__file__).resolve().parent / "results"


def _size(text: str) -> tuple[int, int, int, int]:
    r, c, w, h = (int(v) for v in text.lower().split("x"))
    return r, c, w, h


def run_one(lf, device: str, field_mode: str, canvas: tuple[int, int], rate: float, moves: int) -> dict:
    from froxwarp.viewer import ViewerOptions, view
    from froxwarp.viewer.client import HeadlessClient

    viewer = view(lf, port=0, device=device, field=field_mode, options=ViewerOptions(settle_seconds=0.3))
    client = HeadlessClient(viewer.port, width=canvas[0], height=canvas[1])
    try:
        viewer.frame(refined=True, timeout=300)
        start = len(viewer.render_log)
        first_refined = next(r for r in viewer.render_log if r["refined"])
        t0 = time.monotonic()
        for i in range(moves):  # an orbit-like path in front of the array
            a = 2 * np.pi * i / moves
            client.move((0.05 * np.cos(a), 0.03 * np.sin(a), -0.05 + 0.02 * np.sin(2 * a)), look_at=(0.0, 0.0, 3.0))
            time.sleep(max(0.0, t0 + (i + 1) / rate - time.monotonic()))
        moving_seconds = time.monotonic() - t0
        viewer.frame(refined=True, after=viewer.frame().sequence, timeout=300)
        log = viewer.render_log[start:]
        moving = [r for r in log if not r["refined"]]
        refined = [r for r in log if r["refined"]]
        return {
            "field": field_mode, "canvas": list(canvas), "froxels": viewer.content.shown.num_froxels,
            "rays": viewer.content.shown.num_rays,
            "moving": {"frames": len(moving), "frames_per_second": len(moving) / moving_seconds,
                       "sizes": sorted({(r["width"], r["height"]) for r in moving}),
                       "median_seconds": float(np.median([r["seconds"] for r in moving])) if moving else None,
                       "median_frame_seconds": float(np.median([r["frame_seconds"] for r in moving])) if moving
                       else None},
            "refined": {"frames": len(refined), "size": [refined[-1]["width"], refined[-1]["height"]] if refined
                        else None, "seconds": refined[-1]["seconds"] if refined else None,
                        "frame_seconds": refined[-1]["frame_seconds"] if refined else None,
                        "mode": refined[-1]["mode"] if refined else None,
                        "first_seconds": first_refined["seconds"], "first_mode": first_refined["mode"]},
            "models": viewer.pacer.describe(), "errors": viewer.errors,
        }
    finally:
        client.close()
        viewer.stop()


def encode_costs(lf, device: str, canvas: tuple[int, int]) -> dict[str, float]:
    """Seconds viser spends encoding a view of ``canvas`` size: the colour JPEG (quality 90), the depth PNG at
    full size and at the viewer's coarse size (``froxwarp.viewer.server.DEPTH_PIXELS``)."""
    import viser
    from viser._image_encoding import cv2_imencode_with_fallback

    import froxwarp as fw
    from froxwarp.viewer.server import DEPTH_PIXELS

    field = fw.froxelize(lf, device=device)
    ref = lf.cameras.reference
    cam = ref.scaled(canvas[0] / ref.width)
    res = fw.render(field, cam, mode="froxels")
    depth = np.where(np.isfinite(res.depth), res.depth, 1000.0).astype(np.float32)

    def png(d: np.ndarray) -> bytes:  # as viser's set_background_image encodes depth
        packed = np.clip(d * 100_000, 0, 2**24 - 1).astype(np.uint32).reshape(*d.shape, 1).view(np.uint8)
        return cv2_imencode_with_fallback("png", packed, jpeg_quality=None, channel_ordering="bgr")

    step = max(1, int(np.ceil(np.sqrt(depth.size / DEPTH_PIXELS))))
    coarse = np.ascontiguousarray(depth[step // 2::step, step // 2::step])
    image = res.color_uint8()
    jobs = {"jpeg_color": lambda: viser._scene_api._encode_image_binary(image, "jpeg", jpeg_quality=90),
            "png_depth_full": lambda: png(depth), "png_depth_coarse": lambda: png(coarse)}
    out = {"size": [cam.width, cam.height], "coarse_depth_size": [coarse.shape[1], coarse.shape[0]]}
    for name, job in jobs.items():
        job()
        t0 = time.perf_counter()
        for _ in range(3):
            job()
        out[name + "_seconds"] = (time.perf_counter() - t0) / 3
    return out


def main(argv=None) -> None:
    from froxwarp.scenes import render_classroom

    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--device", default="cpu")
    p.add_argument("--sizes", default="4x4x320x200", help="comma list of ROWSxCOLSxWIDTHxHEIGHT")
    p.add_argument("--canvas", default="1280x800", help="the browser canvas WxH (pixels)")
    p.add_argument("--rate", type=float, default=15.0, help="camera reports per second while moving")
    p.add_argument("--moves", type=int, default=45)
    p.add_argument("--out", default=None, help="results stem (default benchmarks/results/viewer_<device>)")
    args = p.parse_args(argv)
    canvas = tuple(int(v) for v in args.canvas.split("x"))
    rows, encoding = [], None
    for text in args.sizes.split(","):
        r, c, w, h = _size(text)
        lf = render_classroom(rows=r, cols=c, width=w, height=h, progress=False).lightfield
        if encoding is None:
            encoding = {"scene": text, **encode_costs(lf, args.device, canvas)}
        for mode in ("full", "adaptive"):
            row = {"scene": text, **run_one(lf, args.device, mode, canvas, args.rate, args.moves)}
            rows.append(row)
            print(json.dumps(row), flush=True)
    stem = Path(args.out) if args.out else RESULTS / f"viewer_{args.device.split(':')[0]}"
    machine = f"{platform.processor() or platform.machine()}, {__import__('os').cpu_count()} cores"
    stem.with_suffix(".json").write_text(json.dumps({"machine": machine, "device": args.device, "rows": rows,
                                                     "encoding": encoding}, indent=1, default=list) + "\n")
    lines = [f"# Viewer pacing ({args.device}; {machine})", "",
             f"`python -m benchmarks.viewer_bench --device {args.device} --sizes {args.sizes} --canvas {args.canvas}`"
             f" — a headless client moves its camera at {args.rate:g} reports/s for {args.moves} reports, then rests.",
             "Render ms: the splatting alone; frame ms: render + JPEG/PNG encoding + send (what the pacer budgets).",
             "", "| scene | field | rays | moving: sizes (px) | moving: render / frame ms | frames/s delivered | "
             "refined: size, mode | refined: render / frame ms | first refined view | moving model: fixed ms + ms/MP |",
             "|---|---|---:|---|---:|---:|---|---:|---|---|"]
    for row in rows:
        mv, rf = row["moving"], row["refined"]
        model = next((m for k, m in row["models"].items() if "froxels" in k), None)
        sizes = (f"{mv['sizes'][0][0]}×{mv['sizes'][0][1]} … {mv['sizes'][-1][0]}×{mv['sizes'][-1][1]}"
                 if len(mv["sizes"]) > 1 else f"{mv['sizes'][0][0]}×{mv['sizes'][0][1]}")
        fit = f"{model['fixed_seconds'] * 1e3:.1f} + {model['seconds_per_megapixel'] * 1e3:.1f}" if model else "–"
        lines.append(f"| {row['scene']} | {row['field']} | {row['rays']:,} | {sizes} | "
                     f"{mv['median_seconds'] * 1e3:.0f} / {mv['median_frame_seconds'] * 1e3:.0f} | "
                     f"{mv['frames_per_second']:.1f} | {rf['size'][0]}×{rf['size'][1]}, {rf['mode']} | "
                     f"{rf['seconds'] * 1e3:.0f} / {rf['frame_seconds'] * 1e3:.0f} | "
                     f"{rf['first_mode']}, {rf['first_seconds'] * 1e3:.0f} ms | {fit} |")
    e = encoding
    lines += ["", f"Encoding one {e['size'][0]}×{e['size'][1]} view ({e['scene']}, viser {_viser_version()}, "
              f"{'with' if _has_cv2() else 'without'} OpenCV): colour JPEG {e['jpeg_color_seconds'] * 1e3:.1f} ms, "
              f"depth PNG {e['png_depth_full_seconds'] * 1e3:.1f} ms at full size, "
              f"{e['png_depth_coarse_seconds'] * 1e3:.1f} ms at the viewer's coarse "
              f"{e['coarse_depth_size'][0]}×{e['coarse_depth_size'][1]}."]
    stem.with_suffix(".md").write_text("\n".join(lines) + "\n")
    print(stem.with_suffix(".md").read_text())


def _viser_version() -> str:
    import viser

    return viser.__version__


def _has_cv2() -> bool:
    try:
        import cv2  # noqa: F401
    except ImportError:
        return False
    return True


if __name__ == "__main__":
    main()
