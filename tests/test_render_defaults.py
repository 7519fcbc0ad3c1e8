"""Render defaults per mode: both modes use the soft depth test unless ``soft_depth=None`` asks for the paper's
hard z-buffer (documented in froxwarp.rendering; the soft test measures ~1 dB higher leave-one-out PSNR)."""

import numpy as np
from render_scenes import layered_planes, lightfield_of, small_array

import froxwarp as fw
from froxwarp.rendering import Renderer


def test_both_modes_default_to_the_soft_depth_test_and_none_is_the_hard_z_buffer():
    cams = small_array()
    field = fw.froxelize(lightfield_of(cams, layered_planes()), device="cpu")
    renderer = Renderer(field)
    target = fw.Camera.look_at((0.02, 0.01, -0.05), (0.0, 0.0, 3.0), width=40, height=30, fx=36.0)
    default = renderer.render(target, mode="froxels")
    hard = renderer.render(target, mode="froxels", soft_depth=None)
    soft = renderer.render(target, mode="froxels", soft_depth=2.0)
    assert default.info["soft_depth"] == 2.0 and hard.info["soft_depth"] is None
    np.testing.assert_array_equal(default.color, soft.color)
    assert not np.array_equal(hard.color, soft.color)  # the soft test does change this view
    rays = renderer.render(target)
    assert rays.info["soft_depth"] == 2.0
    np.testing.assert_array_equal(rays.color, renderer.render(target, soft_depth=2.0).color)
