"""Shared helpers for the benchmark scripts: analytic light fields, machine description, result files."""

from __future__ import annotations

import datetime
import json
import subprocess
from pathlib import Path

import numpy as np

import froxwarp as fw
from froxwarp._device import describe_machine

RESULTS = Path(__file__).resolve().parent / "results"


def slanted_plane_lightfield(rows: int, cols: int, width: int, height: int, *, spacing: float = 0.07,
                             fov_deg: float = 60.0, seed: int = 0) -> fw.LightField:
    """An exact analytic light field: a textured plane ``z = z0 + a·X + b·Y`` (lambertian, 2–6 m deep)
    in front of an infinitely far background in the top rows of every view.

    Each camera's depth and colour come from intersecting its pixel rays with the plane, so every
    scene point is consistent across cameras (colour 0–255 uint8, planar depth in metres).
    """
    fx = fw.cameras.focal_from_hfov(width, fov_deg)
    cams = fw.CameraArray(rows, cols, spacing=spacing, width=width, height=height, fx=fx)
    z0, a, b = 3.5, 0.45, -0.3
    rng = np.random.default_rng(seed)
    freqs = rng.uniform(2.0, 9.0, (3, 2))
    phases = rng.uniform(0, 2 * np.pi, 3)
    color = np.empty((len(cams), height, width, 3), np.uint8)
    depth = np.empty((len(cams), height, width), np.float32)
    v, u = np.mgrid[0:height, 0:width].astype(np.float64)
    for k in range(len(cams)):
        cx, cy = cams.cx[k], cams.cy[k]
        xc, yc = cams.positions[k, :2]
        dx, dy = (u - cx) / fx, (v - cy) / fx
        z = (z0 + a * xc + b * yc) / (1.0 - a * dx - b * dy)
        X, Y = xc + dx * z, yc + dy * z
        for ch in range(3):
            color[k, ..., ch] = (127.5 + 120 * np.sin(freqs[ch, 0] * X + freqs[ch, 1] * Y + phases[ch])).astype(np.uint8)
        z = z.astype(np.float32)
        z[v < height * 0.15] = np.inf
        depth[k] = z
    return fw.LightField(cams, color, depth, name=f"slanted-plane {rows}x{cols} {width}x{height}")


def git_commit() -> str | None:
    """The checkout's commit (short hash, ``+dirty`` with uncommitted changes to tracked files), or None.
    ``FROXWARP_COMMIT`` overrides it: the GPU machine gets a copy of the working tree without its history."""
    import os

    if os.environ.get("FROXWARP_COMMIT"):
        return os.environ["FROXWARP_COMMIT"]
    root = Path(__file__).resolve().parent.parent
    try:
        head = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=root, capture_output=True, text=True)
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=root,
                               capture_output=True, text=True)
    except OSError:
        return None
    if head.returncode != 0:
        return None
    return head.stdout.strip() + ("+dirty" if dirty.stdout.strip() else "")


def machine(device: str) -> dict:
    """Description of the machine, device and commit that produced a result."""
    return {**describe_machine(device), "commit": git_commit()}


def write_result(name: str, payload: dict, markdown: str) -> tuple[Path, Path]:
    """Write ``results/<name>.json`` and ``results/<name>.md``; returns both paths."""
    RESULTS.mkdir(parents=True, exist_ok=True)
    payload = {"date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"), **payload}
    jp, mp = RESULTS / f"{name}.json", RESULTS / f"{name}.md"
    jp.write_text(json.dumps(payload, indent=2, default=float) + "\n")
    mp.write_text(markdown.rstrip() + "\n")
    return jp, mp


def load_result(name: str, folder: Path | None = None) -> dict | None:
    """``<folder>/<name>.json`` (default folder: the results), or None when it is missing or unreadable."""
    path = (folder or RESULTS) / f"{name}.json"
    if not path.exists():
        return None
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return None


def hci_like_lightfield(rows: int = 9, cols: int = 9, size: int = 512, *, background_fraction: float = 0.7,
                        background_depth: float = 1e11, baseline: float = 0.05, focus_distance: float = 3.5,
                        seed: int = 0) -> fw.LightField:
    """An exact analytic light field in the HCI benchmark's layout: ``rows × cols`` views of ``size²``
    pixels, 8-bit colour, f = 100 mm on a 35 mm sensor, sensors shifted so that ``focus_distance`` metres
    has zero disparity, ``baseline`` metres between neighbours (numpy-made, no renderer).

    The scene: a textured ground plane from 4.6 m (its far edge) to ~3.2 m (the bottom of the view) that
    fills the bottom ``1 − background_fraction`` of the centre view, a slanted textured box face at 2.0–2.3 m
    standing on it (occluding it), and background at planar depth ``background_depth`` metres (HCI stores
    1e11; ``inf`` is the same froxel slice) everywhere else. At the defaults (9×9 × 512², 5 cm) it has
    21.2 M rays, 70 % background and about 489 k froxels. Depth and colour come from intersecting each camera's
    pixel rays with the surfaces, so every scene point is consistent across the views.
    """
    fx = 100.0 * size / 35.0
    k = np.arange(rows * cols)
    xs = (k % cols - (cols - 1) / 2.0) * baseline
    ys = (k // cols - (rows - 1) / 2.0) * baseline
    c0 = (size - 1) / 2.0
    cams = fw.CameraArray(rows, cols, spacing=baseline, width=size, height=size, fx=fx,
                          cx=c0 + fx * xs / focus_distance, cy=c0 + fx * ys / focus_distance)
    rng = np.random.default_rng(seed)
    freqs = rng.uniform(6.0, 30.0, (2, 3, 2))
    phases = rng.uniform(0, 2 * np.pi, (2, 3))
    # ground plane z = z_top + slope·(Y − Y_top) (Y down), its far edge on the centre view's row fraction·size
    z_top, slope = 4.6, -6.0  # z falls towards the bottom of the image
    Y_top = (background_fraction * size - c0) / fx * z_top
    color = np.empty((len(cams), size, size, 3), np.uint8)
    depth = np.empty((len(cams), size, size), np.float32)
    v, u = np.mgrid[0:size, 0:size].astype(np.float64)
    for c in range(len(cams)):
        dx, dy = (u - cams.cx[c]) / fx, (v - cams.cy[c]) / fx
        # plane z = z_top + slope·(Y − Y_top), Y = ys[c] + dy·z  →  z (1 − slope·dy) = z_top + slope(ys − Y_top)
        zp = (z_top + slope * (ys[c] - Y_top)) / (1.0 - slope * dy)
        Yp = ys[c] + dy * zp
        plane = (zp > 0) & (Yp >= Y_top)
        # box face: z = 2.0 + 0.3·(X + 0.2)/0.4 on X ∈ [−0.2, 0.2], Y ∈ [Y_top − 0.1, Y_top + 0.35]
        sx = 0.3 / 0.4
        zb = (2.0 + sx * (xs[c] + 0.2)) / (1.0 - sx * dx)
        Xb, Yb = xs[c] + dx * zb, ys[c] + dy * zb
        box = (np.abs(Xb) <= 0.2) & (Yb >= Y_top - 0.1) & (Yb <= Y_top + 0.35)
        z = np.full((size, size), background_depth, np.float64)
        rgb = np.empty((size, size, 3))
        X = xs[c] + dx * zp
        for ch in range(3):
            rgb[..., ch] = 127.5 + 110 * np.sin(freqs[0, ch, 0] * X + freqs[0, ch, 1] * Yp + phases[0, ch])
        z = np.where(plane, zp, z)
        box_rgb = np.stack([127.5 + 110 * np.sin(freqs[1, ch, 0] * Xb + freqs[1, ch, 1] * Yb + phases[1, ch])
                            for ch in range(3)], axis=-1)
        rgb = np.where(box[..., None], box_rgb, rgb)
        z = np.where(box, zb, z)
        sky = ~(plane | box)
        rgb[sky] = (np.array([200.0, 215.0, 235.0]) - 40.0 * (v[sky] / size)[:, None])
        color[c] = np.clip(rgb, 0, 255).astype(np.uint8)
        depth[c] = z.astype(np.float32)
    return fw.LightField(cams, color, depth, name=f"hci-like {rows}x{cols} {size}x{size}")
