"""Image-space passes shared by the froxel renderer and the DIBR baseline: disocclusion hole filling."""

import warp as wp

wp.set_module_options({"enable_backward": False})

vec8i = wp.types.vector(length=8, dtype=wp.int32)
_DX = wp.constant(vec8i(1, -1, 0, 0, 1, 1, -1, -1))
_DY = wp.constant(vec8i(0, 0, 1, -1, 1, -1, 1, -1))


@wp.kernel
def fill_holes(
    color: wp.array2d(dtype=wp.vec3),
    depth: wp.array2d(dtype=wp.float32),
    mask: wp.array2d(dtype=wp.uint8),
    radius: wp.int32,
    depth_tolerance: wp.float32,
    out_color: wp.array2d(dtype=wp.vec3),
    out_depth: wp.array2d(dtype=wp.float32),
    out_mask: wp.array2d(dtype=wp.uint8),
):
    """Background-biased fill of uncovered pixels (disocclusions).

    For a hole, walk the 8 compass directions up to ``radius`` pixels to the first covered pixel. A
    disocclusion shows what lies *behind* the occluder, so only the farthest of the found surfaces (depth
    within ``depth_tolerance`` relative of the farthest) is used: its colours averaged with weight
    1/distance. The filled pixel gets that depth and mask 2. Reads only splatted pixels (one pass, no
    dependence on thread order).
    """
    y, x = wp.tid()
    out_color[y, x] = color[y, x]
    out_depth[y, x] = depth[y, x]
    out_mask[y, x] = mask[y, x]
    if mask[y, x] != wp.uint8(0):
        return
    height = mask.shape[0]
    width = mask.shape[1]
    dx = _DX  # bound once: constants referenced inside branches and loops are re-bound by Warp's codegen
    dy = _DY
    farthest = wp.float32(-1.0)
    for d in range(8):
        for s in range(1, radius + 1):
            xx = x + dx[d] * s
            yy = y + dy[d] * s
            if xx < 0 or xx >= width or yy < 0 or yy >= height:
                break
            if mask[yy, xx] == wp.uint8(1):
                farthest = wp.max(farthest, depth[yy, xx])
                break
    if farthest < wp.float32(0.0):
        return
    limit = farthest * (wp.float32(1.0) - depth_tolerance)
    acc = wp.vec3(0.0, 0.0, 0.0)
    wsum = wp.float32(0.0)
    for d in range(8):
        for s in range(1, radius + 1):
            xx = x + dx[d] * s
            yy = y + dy[d] * s
            if xx < 0 or xx >= width or yy < 0 or yy >= height:
                break
            if mask[yy, xx] == wp.uint8(1):
                if depth[yy, xx] >= limit:
                    dist = wp.float32(s)
                    if dx[d] != 0 and dy[d] != 0:
                        dist = dist * wp.float32(1.41421356)
                    acc += color[yy, xx] / dist
                    wsum += wp.float32(1.0) / dist
                break
    out_color[y, x] = acc / wsum
    out_depth[y, x] = farthest
    out_mask[y, x] = wp.uint8(2)
