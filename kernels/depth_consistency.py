"""Cross-view depth consistency of a planar camera array (one thread per ray).

A ray ``(camera a, pixel (u, v))`` with planar depth ``z`` (inverse depth ``w = 1/z``) is a scene point;
on a planar array with parallel optical axes the point keeps its planar depth in every camera ``b`` and
lands at ::

    u_b = fx_b / fx_a · (u − cx_a) + cx_b + fx_b · (x_a − x_b) · w
    v_b = fy_b / fy_a · (v − cy_a) + cy_b + fy_b · (y_a − y_b) · w

Camera ``b``'s own inverse depth ``w_b`` there is compared in **slices** of the froxel raster
(``slices_per_w = f_ref · B / s_dep``, so one slice is one pixel of disparity across the baseline B):
``Δ = (w_b − w) · slices_per_w``.

* ``|Δ| ≤ tol``: **agree** (b sees the same surface point);
* ``Δ > tol``: **occluded** (b sees something nearer in front of the point: no evidence either way);
* ``Δ < −tol``: **contradict** (b sees something *farther* through the place where this ray claims a
  surface: had the point been there, b would see it).

The vote reads the 2×2 pixels around ``(u_b, v_b)`` and keeps the one closest to ``w`` (a point on a
depth edge is not contradicted by sampling the other side of the edge); values gathered for a median
are read at the nearest pixel. Neighbours outside the image or with invalid depth do not vote.

Ray status (``STATUS_*``): consistent (``agree ≥ min_agree``, or every vote agrees),
contradicted (a contradiction and fewer than ``min_agree`` agreements), occluded (only occlusion votes:
a disocclusion strip, or a depth pushed too far back), no votes, invalid input, and rebinned (repaired).
"""

import warp as wp

wp.set_module_options({"enable_backward": False})

from .select import segment_median  # noqa: E402

STATUS_CONSISTENT = wp.constant(0)
STATUS_CONTRADICTED = wp.constant(1)
STATUS_OCCLUDED = wp.constant(2)
STATUS_NO_VOTES = wp.constant(3)
STATUS_INVALID = wp.constant(4)
STATUS_REBINNED = wp.constant(5)

MODE_FLAG = wp.constant(0)
MODE_REBIN = wp.constant(1)
MODE_DENOISE = wp.constant(2)


@wp.struct
class ArrayParams:
    """Image size, camera count and raster constants shared by every ray of a launch."""

    width: wp.int32
    height: wp.int32
    num_cameras: wp.int32
    num_neighbours: wp.int32
    slices_per_w: wp.float32
    tolerance: wp.float32
    min_agree: wp.int32


@wp.struct
class Views:
    """The light field's depth (all frames, flat), its raster and camera constants, and each camera's
    nearest neighbours (N, K): what every check reads."""

    depth: wp.array(dtype=wp.float32)
    params: ArrayParams
    intr: wp.array(dtype=wp.vec4)
    xy: wp.array(dtype=wp.vec2)
    neighbours: wp.array2d(dtype=wp.int32)


@wp.func
def inverse_depth(z: wp.float32) -> wp.float32:
    """1/z for valid depth (0 for z = inf), −1 for invalid depth (NaN, −inf, ≤ 0)."""
    if z > wp.float32(0.0):
        return wp.float32(1.0) / z
    return wp.float32(-1.0)


@wp.func
def depth_of(w: wp.float32) -> wp.float32:
    """Planar depth in metres of inverse depth ``w`` (inf for w ≤ 0)."""
    if w > wp.float32(0.0):
        return wp.float32(1.0) / w
    return wp.float32(wp.inf)


@wp.func
def project(intr_a: wp.vec4, xy_a: wp.vec2, intr_b: wp.vec4, xy_b: wp.vec2, u: wp.float32, v: wp.float32,
            w: wp.float32) -> wp.vec2:
    """Pixel in camera b of the point seen by camera a at pixel (u, v) with inverse depth w."""
    ub = intr_b[0] / intr_a[0] * (u - intr_a[2]) + intr_b[2] + intr_b[0] * (xy_a[0] - xy_b[0]) * w
    vb = intr_b[1] / intr_a[1] * (v - intr_a[3]) + intr_b[3] + intr_b[1] * (xy_a[1] - xy_b[1]) * w
    return wp.vec2(ub, vb)


@wp.func
def sample(depth: wp.array(dtype=wp.float32), base: wp.int32, p: ArrayParams, uv: wp.vec2, w: wp.float32) -> wp.vec3:
    """(best, nearest, found) inverse depths of view ``base`` at ``uv``: ``best`` of the 2×2 pixels the
    closest to ``w``, ``nearest`` at the rounded pixel (−1 when invalid); found = 0 outside the image or
    with no valid pixel."""
    width = p.width
    height = p.height
    half = wp.float32(0.5)
    if not (uv[0] >= -half and uv[0] < wp.float32(width) - half and uv[1] >= -half
            and uv[1] < wp.float32(height) - half):
        return wp.vec3(-1.0, -1.0, 0.0)
    u0 = wp.int32(wp.floor(uv[0]))
    v0 = wp.int32(wp.floor(uv[1]))
    un = wp.int32(wp.floor(uv[0] + half))
    vn = wp.int32(wp.floor(uv[1] + half))
    nearest = inverse_depth(depth[base + vn * width + un])
    best = wp.float32(-1.0)
    best_gap = wp.float32(wp.inf)
    for dv in range(2):
        for du in range(2):
            uu = wp.clamp(u0 + du, 0, width - 1)
            vv = wp.clamp(v0 + dv, 0, height - 1)
            wb = inverse_depth(depth[base + vv * width + uu])
            if wb >= wp.float32(0.0):
                gap = wp.abs(wb - w)
                if gap < best_gap:
                    best_gap = gap
                    best = wb
    if best < wp.float32(0.0):
        return wp.vec3(-1.0, nearest, 0.0)
    return wp.vec3(best, nearest, 1.0)


@wp.func
def neighbour_sample(views: Views, frame_base: wp.int32, cam: wp.int32, j: wp.int32, u: wp.float32, v: wp.float32,
                     w: wp.float32) -> wp.vec3:
    """:func:`sample` of neighbour ``j`` of camera ``cam`` where it sees the point (u, v, 1/z = w)."""
    b = views.neighbours[cam, j]
    uv = project(views.intr[cam], views.xy[cam], views.intr[b], views.xy[b], u, v, w)
    p = views.params
    return sample(views.depth, frame_base + b * p.width * p.height, p, uv, w)


@wp.func
def votes(views: Views, frame_base: wp.int32, cam: wp.int32, u: wp.float32, v: wp.float32, w: wp.float32,
          scratch: wp.array(dtype=wp.float32), lo: wp.int32, gather: wp.int32) -> wp.vec4i:
    """(agree, occluded, contradict, gathered) votes of ``cam``'s neighbours on inverse depth ``w``.

    ``gather`` = 1: write the nearest-pixel values that agree within tolerance to ``scratch[lo:]``;
    2: write every neighbour's nearest-pixel value (for a consensus); 0: write nothing.
    """
    agree = wp.int32(0)
    occluded = wp.int32(0)
    contradict = wp.int32(0)
    n = wp.int32(0)
    p = views.params
    tol = p.tolerance
    spw = p.slices_per_w
    for j in range(p.num_neighbours):
        s = neighbour_sample(views, frame_base, cam, j, u, v, w)
        if s[2] > wp.float32(0.0):
            delta = (s[0] - w) * spw
            if wp.abs(delta) <= tol:
                agree += 1
            elif delta > tol:
                occluded += 1
            else:
                contradict += 1
        if s[1] >= wp.float32(0.0):
            if gather == 2 or (gather == 1 and wp.abs(s[1] - w) * spw <= tol):
                scratch[lo + n] = s[1]
                n += 1
    return wp.vec4i(agree, occluded, contradict, n)


@wp.func
def ray_of_thread(t: wp.int32, p: ArrayParams):
    """(camera, u, v) of ray ``t = camera · H · W + v · W + u`` of a frame (pixel centres at integers)."""
    plane = p.width * p.height
    cam = t / plane
    pix = t - cam * plane
    vi = pix / p.width
    return cam, wp.float32(pix - vi * p.width), wp.float32(vi)


@wp.func
def status_of(agree: wp.int32, occluded: wp.int32, contradict: wp.int32, min_agree: wp.int32) -> wp.int32:
    if agree >= min_agree or (agree >= 1 and occluded == 0 and contradict == 0):
        return STATUS_CONSISTENT
    if contradict > 0:
        return STATUS_CONTRADICTED
    if occluded > 0:
        return STATUS_OCCLUDED
    return STATUS_NO_VOTES


@wp.kernel
def check_rays(
    views: Views,
    frame: wp.int32,
    mode: wp.int32,
    flag_occluded: wp.int32,
    iterations: wp.int32,
    scratch: wp.array(dtype=wp.float32),
    out_depth: wp.array(dtype=wp.float32),
    out_status: wp.array(dtype=wp.uint8),
    out_votes: wp.array(dtype=wp.vec3ub),
):
    """Votes, status and repaired depth of every ray of one frame (thread = camera · H · W + v · W + u).

    ``views.depth`` / ``out_*`` hold all frames (T · N · H · W); ``scratch`` holds N · H · W · (K + 1) floats.
    ``mode``: flag (inconsistent → NaN), rebin (inconsistent → verified cross-view consensus, else
    NaN), denoise (rebin, and every consistent ray → median of its own and the agreeing neighbours'
    inverse depths). Occluded-only rays are never rebinned (their neighbours' consensus is the occluder,
    which verifies as well as a true surface would); they become NaN only with ``flag_occluded``.
    """
    t = wp.tid()
    p = views.params
    frame_base = frame * p.num_cameras * p.width * p.height
    q = frame_base + t
    cam, u, v = ray_of_thread(t, p)
    z = views.depth[q]
    w = inverse_depth(z)
    nan = wp.float32(wp.nan)
    if w < wp.float32(0.0):
        out_depth[q] = z
        out_status[q] = wp.uint8(STATUS_INVALID)
        out_votes[q] = wp.vec3ub(wp.uint8(0), wp.uint8(0), wp.uint8(0))
        return
    lo = t * (p.num_neighbours + 1)
    gather = wp.int32(0)
    if mode == MODE_DENOISE:
        gather = 1
    c = votes(views, frame_base, cam, u, v, w, scratch, lo + 1, gather)
    out_votes[q] = wp.vec3ub(wp.uint8(c[0]), wp.uint8(c[1]), wp.uint8(c[2]))
    status = status_of(c[0], c[1], c[2], p.min_agree)
    if status == STATUS_CONSISTENT or status == STATUS_NO_VOTES:
        out_status[q] = wp.uint8(status)
        if mode == MODE_DENOISE and c[3] > 0:
            scratch[lo] = w
            out_depth[q] = depth_of(wp.float32(segment_median(scratch, lo, c[3] + 1)))
        else:
            out_depth[q] = z
        return
    flag = status == STATUS_CONTRADICTED or flag_occluded != 0
    if mode != MODE_FLAG and status == STATUS_CONTRADICTED:
        # consensus: median of the neighbours' nearest values at the current estimate, repeated
        wc = w
        for it in range(iterations):
            g = votes(views, frame_base, cam, u, v, wc, scratch, lo, 2)
            if g[3] > 0:
                wc = wp.float32(segment_median(scratch, lo, g[3]))
        gather2 = wp.int32(0)
        if mode == MODE_DENOISE:
            gather2 = 1
        check = votes(views, frame_base, cam, u, v, wc, scratch, lo + 1, gather2)
        if check[0] >= p.min_agree:
            out_status[q] = wp.uint8(STATUS_REBINNED)
            if mode == MODE_DENOISE and check[3] > 0:
                scratch[lo] = wc
                out_depth[q] = depth_of(wp.float32(segment_median(scratch, lo, check[3] + 1)))
            else:
                out_depth[q] = depth_of(wc)
            return
    out_status[q] = wp.uint8(status)
    if flag:
        out_depth[q] = nan
    else:
        out_depth[q] = z


@wp.kernel
def disagreement_histogram(
    views: Views,
    frame: wp.int32,
    stride: wp.int32,
    bin_width: wp.float32,
    hist: wp.array(dtype=wp.int64),
):
    """Histogram of |Δ| in slices between each sampled ray (every ``stride``-th of the frame) and its
    neighbours' nearest-pixel inverse depth; the last bin holds everything beyond the range."""
    t = wp.tid() * stride
    p = views.params
    plane = p.width * p.height
    if t >= p.num_cameras * plane:
        return
    frame_base = frame * p.num_cameras * plane
    cam, u, v = ray_of_thread(t, p)
    w = inverse_depth(views.depth[frame_base + t])
    if w < wp.float32(0.0):
        return
    bins = hist.shape[0]
    for j in range(p.num_neighbours):
        s = neighbour_sample(views, frame_base, cam, j, u, v, w)
        if s[1] >= wp.float32(0.0):
            x = wp.abs(s[1] - w) * p.slices_per_w / bin_width
            k = bins - 1
            if x < wp.float32(bins - 1):
                k = wp.int32(x)
            wp.atomic_add(hist, k, wp.int64(1))


@wp.kernel
def status_tally(status: wp.array(dtype=wp.uint8), n: wp.int32, threads: wp.int32, out: wp.array(dtype=wp.int64)):
    """Rays per status (6 counters), grid-stride over ``n`` rays with ``threads`` threads."""
    t = wp.tid()
    c0 = wp.int64(0)
    c1 = wp.int64(0)
    c2 = wp.int64(0)
    c3 = wp.int64(0)
    c4 = wp.int64(0)
    c5 = wp.int64(0)
    i = t
    while i < n:
        s = wp.int32(status[i])
        if s == 0:
            c0 += wp.int64(1)
        elif s == 1:
            c1 += wp.int64(1)
        elif s == 2:
            c2 += wp.int64(1)
        elif s == 3:
            c3 += wp.int64(1)
        elif s == 4:
            c4 += wp.int64(1)
        else:
            c5 += wp.int64(1)
        i += threads
    wp.atomic_add(out, 0, c0)
    wp.atomic_add(out, 1, c1)
    wp.atomic_add(out, 2, c2)
    wp.atomic_add(out, 3, c3)
    wp.atomic_add(out, 4, c4)
    wp.atomic_add(out, 5, c5)
