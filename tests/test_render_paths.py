"""Every path of the render (the rows of :data:`froxwarp.rendering.paths.SPLAT_PATHS`, own rays first, the resolves,
points) gives, on the CPU, bit for bit the images it gave when ``tests/render_path_digests.json`` was written, and the
table is what the renderer reads: a render reports the rows it took (``RenderResult.info["paths"]``).

The splat kernels are one family built from shared pieces (``kernels/project.py``: footprint, z-test, weight, blend,
accumulate); the fast paths are tested against the plain ones (``test_render_fast_paths.py``), which share those
pieces, so a bug planted in a piece changes both alike. These digests catch it on every path that uses the piece
(``python tests/planted_bugs.py Z1 W1 FP1 …``). After a change meant to alter images, write them again:
``python tests/test_render_paths.py --write`` (CPU; the digests are this backend's, FMA contraction included).
"""

from __future__ import annotations

import functools
import hashlib
import json
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))

from test_render import novel_targets, planes_field, planes_scene  # noqa: E402

import froxwarp as fw  # noqa: E402
from froxwarp.reduction import reduce  # noqa: E402
from froxwarp.rendering import SPLAT_PATHS, Renderer, splat_paths  # noqa: E402

DIGESTS = Path(__file__).resolve().parent / "render_path_digests.json"

HARD = {"soft_depth": None}
#: path → the renders that take it: (field, fast paths, target, options), soft and hard where both apply
CASES = {
    "own rays": [("full", True, 5, {}), ("full", True, 10, {"mode": "froxels"})],
    "multi-ray: rays_grouped": [("full", True, "between two cameras", {}), ("full", True, "between four cameras", HARD),
                                ("full", True, "rotated", {})],
    "multi-ray: froxels_grouped": [("full", True, "between two cameras", {"mode": "froxels"}),
                                   ("full", True, "between four cameras", {"mode": "froxels", **HARD}),
                                   ("full", True, "higher resolution", {"mode": "froxels"})],
    "multi-ray: general": [("full", True, "in front of the array", {}), ("full", True, "in front of the array",
                                                                         {"mode": "froxels", **HARD}),
                           ("adaptive", True, "between two cameras", {}), ("full", False, "rotated", {})],
    "one-ray: one_ray": [("mean-all", True, "between two cameras", {"mode": "froxels"}),
                         ("mean-all", True, "in front of the array", {"mode": "froxels", **HARD})],
    "one-ray: single": [("mean-all", False, "between two cameras", {"mode": "froxels"}),
                        ("median-lambertian", False, 5, {"own_rays": False, **HARD})],
    "one-ray synthetic: one_ray_synthetic_affine": [("median-lambertian", True, 5, {"own_rays": False}),
                                                    ("median-lambertian", True, "between two cameras", HARD),
                                                    ("mean-all", True, "higher resolution", {})],
    "one-ray synthetic: one_ray": [("median-lambertian", True, "rotated", {}),
                                   ("median-lambertian", True, "in front of the array", HARD)],
    "one-ray real: single": [("median-lambertian", True, "between four cameras", {}),
                             ("median-lambertian", True, "outside the array", HARD)],
    "points affine": [("mean-all", True, 5, {"mode": "points"}), ("full", True, "between two cameras",
                                                                  {"mode": "points"})],
    "points": [("mean-all", True, "rotated", {"mode": "points"}), ("full", True, "in front of the array",
                                                                    {"mode": "points"})],
}


@functools.lru_cache(maxsize=None)
def _fields(device: str = "cpu") -> dict[str, fw.FroxelField]:
    full = planes_field(device)
    cls = fw.classify(full)
    return {"full": full, "mean-all": reduce(full, "mean-all"),
            "median-lambertian": reduce(full, "median-lambertian", classification=cls),
            "adaptive": reduce(full, "adaptive", classification=cls)}


def _target(name):
    cams = planes_scene()[0]
    return cams[name] if isinstance(name, int) else novel_targets(cams)[name]


def path_renders(path: str, device: str = "cpu") -> list:
    """``path``'s renders on ``device`` (``benchmarks/device_agreement.py`` compares CUDA's with the CPU's)."""
    out = []
    for field_name, fast, target, options in CASES[path]:
        r = Renderer(_fields(device)[field_name])
        r.fast_paths = fast
        out.append(r.render(_target(target), **options))
    return out


def render_path(path: str) -> tuple[str, set[str]]:
    """The digest of ``path``'s renders (colour, depth and mask bytes of each, in order) and the paths they took."""
    h = hashlib.sha256()
    taken: set[str] = set()
    for res in path_renders(path):
        taken.update(res.info.get("paths", ()))
        for a in (res.color, res.depth, res.mask):
            h.update(np.ascontiguousarray(a).tobytes())
    return h.hexdigest(), taken


@pytest.mark.parametrize("path", list(CASES), ids=[p.replace(": ", "-").replace(" ", "_") for p in CASES])
def test_each_render_path_gives_its_recorded_images(path):
    digest, taken = render_path(path)
    assert path in taken, f"the cases of {path!r} took {sorted(taken)}"
    assert digest == json.loads(DIGESTS.read_text())[path], f"{path}: images changed"


def test_the_path_table_has_a_row_for_every_list_and_the_cases_cover_it():
    rows = {f"{p.froxels}: {p.kernel}" for p in SPLAT_PATHS}
    assert rows <= set(CASES)  # every row of the table has renders above
    for mode in ("rays", "froxels"):
        for conditions in (("fast",), ("fast", "grouped"), ("fast", "affine"), ("fast", "grouped", "affine"), ("plain",)):
            paths = splat_paths(mode, frozenset(conditions))
            assert paths[0] is not None  # multi-ray froxels are always drawn by some row
            assert paths[1] is not None or (paths[2] is not None and paths[3] is not None)  # and every one-ray froxel


if __name__ == "__main__" and "--write" in sys.argv:
    DIGESTS.write_text(json.dumps({p: render_path(p)[0] for p in CASES}, indent=1) + "\n")
    print(f"wrote {DIGESTS}")
