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
    """The checkout's commit (short hash, ``+dirty`` with uncommitted changes to tracked files), or None."""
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
