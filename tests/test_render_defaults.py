"""Render defaults per mode: ``mode="froxels"`` is the paper's hard z-buffer unless ``soft_depth`` is given."""

import numpy as np
from render_scenes import layered_planes, lightfield_of, small_array

import froxwarp as fw
from froxwarp.rendering import Renderer


def test_froxels_mode_defaults_to_the_hard_z_buffer():
    cams = small_array()
    field = fw.froxelize(lightfield_of(cams, layered_planes()), device="cpu")
    renderer = Renderer(field)
    target = fw.Camera.look_at((0.02, 0.01, -0.05), (0.0, 0.0, 3.0), width=40, height=30, fx=36.0)
    fast = renderer.render(target, mode="froxels")
    hard = renderer.render(target, mode="froxels", soft_depth=None)
    soft = renderer.render(target, mode="froxels", soft_depth=2.0)
    assert fast.info["soft_depth"] is None and soft.info["soft_depth"] == 2.0
    np.testing.assert_array_equal(fast.color, hard.color)
    assert not np.array_equal(fast.color, soft.color)  # the soft test does change this view
    rays = renderer.render(target)  # mode="rays" keeps the soft depth test by default
    assert rays.info["soft_depth"] == 2.0
    np.testing.assert_array_equal(rays.color, renderer.render(target, soft_depth=2.0).color)
