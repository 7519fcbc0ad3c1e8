"""Image-space passes shared by the froxel renderer and the DIBR baseline: the rendered view's arrays,
disocclusion hole filling."""

import warp as wp

wp.set_module_options({"enable_backward": False})

vec8i = wp.types.vector(length=8, dtype=wp.int32)
_DX = wp.constant(vec8i(1, -1, 0, 0, 1, 1, -1, -1))
_DY = wp.constant(vec8i(0, 0, 1, -1, 1, -1, 1, -1))


@wp.struct
class ImageArrays:
    """A rendered view (H, W): colour on the source's 0–1 scale, planar depth in metres (inf: uncovered or
    background) and the coverage mask (0 hole, 1 splatted, 2 hole-filled)."""

    color: wp.array2d(dtype=wp.vec3)
    depth: wp.array2d(dtype=wp.float32)
    mask: wp.array2d(dtype=wp.uint8)


@wp.struct
class FlatImage:
    """The same arrays as :class:`ImageArrays`, viewed flat (pixel index ``y · W + x``): per-pixel passes launch
    one dimension and skip the 2D index arithmetic."""

    color: wp.array(dtype=wp.vec3)
    depth: wp.array(dtype=wp.float32)
    mask: wp.array(dtype=wp.uint8)


@wp.kernel
def composite_over(front: ImageArrays, back: ImageArrays, out: ImageArrays):
    """``front`` where it is splatted (mask 1), else ``back`` (a render of the latest time slice over the held
    capture's)."""
    y, x = wp.tid()
    if front.mask[y, x] == wp.uint8(1):
        out.color[y, x] = front.color[y, x]
        out.depth[y, x] = front.depth[y, x]
        out.mask[y, x] = front.mask[y, x]
    else:
        out.color[y, x] = back.color[y, x]
        out.depth[y, x] = back.depth[y, x]
        out.mask[y, x] = back.mask[y, x]


@wp.func
def first_covered(
    mask: wp.array2d(dtype=wp.uint8), x: wp.int32, y: wp.int32, dx: wp.int32, dy: wp.int32, radius: wp.int32
) -> wp.int32:
    """Steps s ≤ ``radius`` from (x, y) along (dx, dy) to the first splatted pixel (mask 1) inside the image;
    0 when there is none."""
    height = mask.shape[0]
    width = mask.shape[1]
    for s in range(1, radius + 1):
        xx = x + dx * s
        yy = y + dy * s
        if xx < 0 or xx >= width or yy < 0 or yy >= height:
            return 0
        if mask[yy, xx] == wp.uint8(1):
            return s
    return 0


@wp.kernel
def fill_holes(image: ImageArrays, radius: wp.int32, depth_tolerance: wp.float32, out: ImageArrays):
    """Background-biased fill of uncovered pixels (disocclusions).

    For a hole, walk the 8 compass directions up to ``radius`` pixels to the first covered pixel. A
    disocclusion shows what lies *behind* the occluder, so only the farthest of the found surfaces (depth
    within ``depth_tolerance`` relative of the farthest) is used: its colours averaged with weight
    1/distance. The filled pixel gets that depth and mask 2. Reads only splatted pixels (one pass, no
    dependence on thread order).
    """
    y, x = wp.tid()
    color = image.color
    depth = image.depth
    mask = image.mask
    out.color[y, x] = color[y, x]
    out.depth[y, x] = depth[y, x]
    out.mask[y, x] = mask[y, x]
    if mask[y, x] != wp.uint8(0):
        return
    dx = _DX  # bound once: constants referenced inside branches and loops are re-bound by Warp's codegen
    dy = _DY
    farthest = wp.float32(-1.0)
    for d in range(8):
        s = first_covered(mask, x, y, dx[d], dy[d], radius)
        if s > 0:
            farthest = wp.max(farthest, depth[y + dy[d] * s, x + dx[d] * s])
    if farthest < wp.float32(0.0):
        return
    limit = farthest * (wp.float32(1.0) - depth_tolerance)
    acc = wp.vec3(0.0, 0.0, 0.0)
    wsum = wp.float32(0.0)
    for d in range(8):
        s = first_covered(mask, x, y, dx[d], dy[d], radius)
        if s > 0:
            yy = y + dy[d] * s
            xx = x + dx[d] * s
            if depth[yy, xx] >= limit:
                dist = wp.float32(s)
                if dx[d] != 0 and dy[d] != 0:
                    dist = dist * wp.float32(1.41421356)
                acc += color[yy, xx] / dist
                wsum += wp.float32(1.0) / dist
    out.color[y, x] = acc / wsum
    out.depth[y, x] = farthest
    out.mask[y, x] = wp.uint8(2)
