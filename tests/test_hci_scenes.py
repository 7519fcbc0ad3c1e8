"""HCI-layout Blender scenes (froxwarp.capture.hci_scenes): scoring regions always, rendering with bpy.

The render test needs ``bpy`` in this interpreter or in the one ``$FROXWARP_BPY_PYTHON`` names (bpy pins
numpy 1.26, so it usually lives in its own environment; CI has neither and skips it).
"""

from __future__ import annotations

import importlib.util
import os

import numpy as np
import pytest

import froxwarp as fw
from froxwarp.capture import hci_scenes as hs

HAVE_BPY = importlib.util.find_spec("bpy") is not None or bool(os.environ.get("FROXWARP_BPY_PYTHON"))
needs_bpy = pytest.mark.skipif(not HAVE_BPY, reason="bpy is not installed here and FROXWARP_BPY_PYTHON is not set")


def _box_scene():
    """2 cameras of 40×30 px: a wall at 3 m, a box at 1.5 m (columns 10–19), sky (inf) in the top 5 rows."""
    cams = fw.CameraArray(1, 2, spacing=0.05, width=40, height=30, fx=60.0)
    depth = np.full((1, 2, 30, 40), 3.0, np.float32)
    depth[..., 10:20] = 1.5
    depth[..., :5, :] = np.inf
    labels = np.ones((1, 2, 30, 40), np.int32)
    labels[..., 10:20] = 2
    labels[..., :5, :] = 0
    lf = fw.LightField(cams, np.zeros((1, 2, 30, 40, 3), np.uint8), depth)
    return lf, labels


def test_region_masks_edges_and_kinds():
    lf, labels = _box_scene()
    m = hs.region_masks(lf, labels, {0: "background", 1: "diffuse", 2: "glass"}, edge_radius=1)
    assert set(m) == {"edges", "non_edges", "textured", "glass"}  # diffuse counts as textured by default
    e = m["edges"][0, 0]
    # disparity 60·0.05·(1/1.5 − 1/3) = 1 px at the box sides (> 0.2): columns 9, 10 and 19, 20, ± 1 px
    assert e[15, 8:12].all() and e[15, 18:22].all() and not e[15, 12:18].any() and not e[15, 23:].any()
    assert e[5:7, 30].all() and not e[8, 30]       # the sky's border (rows 4 | 5), dilated by one row
    fg = np.isfinite(lf.depth)
    assert not (m["edges"] & ~fg).any() and np.array_equal(m["edges"] | m["non_edges"], fg)
    assert np.array_equal(m["glass"], (labels == 2) & fg) and np.array_equal(m["textured"], (labels == 1) & fg)
    # other aliases: kinds under their own names; labels of another shape are an error
    m2 = hs.region_masks(lf, labels, {0: "background", 1: "diffuse", 2: "metal"}, alias={"metal": "specular"})
    assert set(m2) == {"edges", "non_edges", "specular", "diffuse"}
    with pytest.raises(ValueError, match="shape"):
        hs.region_masks(lf, labels[:, :1], {1: "diffuse"})
    # no labels: edges only
    assert set(hs.region_masks(lf, None, {})) == {"edges", "non_edges"}


def test_a_slanted_plane_has_no_edges():
    """A smooth slant (disparity changing 0.01 px per pixel) is not a depth edge."""
    from benchmarks.common import slanted_plane_lightfield

    lf = slanted_plane_lightfield(2, 2, 64, 48)
    m = hs.region_masks(lf, None, {})
    rows = np.flatnonzero(np.isfinite(lf.depth[0, 0, :, 0]))
    assert not m["edges"][0, 0, rows[0] + 3:].any()        # only the sky border is an edge


def test_unknown_scene_and_settings_fail_in_one_line(tmp_path):
    with pytest.raises(ValueError, match="unknown HCI scene 'nope'"):
        hs.hci_scene_folder("nope", tmp_path)
    with pytest.raises(TypeError, match="unknown HCI scene settings"):
        hs.hci_scene_folder("textured", tmp_path, fov=3)


@needs_bpy
def test_render_a_tiny_scene_and_read_it_back(tmp_path):
    scene = hs.load_hci_scene("textureless", tmp_path, rows=2, cols=2, size=32, samples=4)
    lf = scene.lightfield
    assert lf.shape == (1, 4, 32, 32) and lf.color.dtype == np.uint8 and lf.color_encoding == "srgb"
    assert (scene.folder / "parameters.cfg").is_file() and (scene.folder / "gt_disp_lowres_Cam003.pfm").is_file()
    assert scene.kinds == {0: "background", 1: "textured", 2: "textureless", 3: "textureless"}
    assert scene.labels.shape == lf.depth.shape
    # the wall is a plane at y = 2.8 m facing the array: planar depth 2.8 m wherever it is seen
    wall = scene.labels == 1
    assert wall.sum() > 100 and np.allclose(lf.depth[wall], 2.8, atol=2e-3)
    m = scene.region_masks()
    assert m["textureless"].sum() > 50 and m["edges"].any()
    # cached: a second call renders nothing and returns the same folder
    again = hs.hci_scene_folder("textureless", tmp_path, rows=2, cols=2, size=32, samples=4)
    assert again == scene.folder
