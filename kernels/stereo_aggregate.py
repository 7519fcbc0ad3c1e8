"""Cost aggregation and slice selection of the plane sweep (:mod:`froxwarp.kernels.stereo_cost`).

* :func:`sgm_path` — one path of semi-global matching (Hirschmüller, PAMI 2008) along rows or columns,
  added to the aggregated volume::

      L(p, d) = C(p, d) + min(L(p−r, d), L(p−r, d±1) + P1, min_k L(p−r, k) + P2(p)) − min_k L(p−r, k)

  with the edge-aware penalty ``P2(p) = max(P1, P2 / (1 + |ΔL| / edge))`` (``ΔL``: the reference
  luminance step from the previous pixel), so a depth jump is cheap where the colour jumps too.
  One block per (camera of the batch, scan line) walks the line, its threads sharing the slices;
  ``scratch`` holds two rows of K values per line.
* :func:`box_filter` — a (2r + 1)-tap box mean of the volume along rows or columns (the cheap,
  edge-blind alternative).
* :func:`select_slices` — winner-take-all slice, the sub-slice parabola through its neighbours, and a
  confidence from the matching cost's gap to its best outside ±2 slices.
* :func:`refine_slices` — the fine sweep's winner (``subdiv`` steps per slice around the coarse winner):
  its cost aggregated over a colour-weighted window of the neighbours on the same surface, then a
  parabola. A parabola through coarse slices alone is biased towards whole slices (one pixel of
  disparity across the largest baseline), which the HCI scores at 0.03 px and 0.01 px see.

Volumes are ``(B, H, W, K)`` float32 flat, as the sweep writes them.
"""

import warp as wp

wp.set_module_options({"enable_backward": False})

from .stereo_cost import luminance  # noqa: E402

#: Directions of :func:`sgm_path` and :func:`box_filter`.
ALONG_ROWS_FORWARD = wp.constant(0)
ALONG_ROWS_BACKWARD = wp.constant(1)
ALONG_COLUMNS_FORWARD = wp.constant(2)
ALONG_COLUMNS_BACKWARD = wp.constant(3)


@wp.struct
class Volume:
    """Shape of a cost volume: batch cameras, image size, slices."""

    batch: wp.int32
    width: wp.int32
    height: wp.int32
    num_slices: wp.int32


@wp.kernel
def sgm_path(
    vol: Volume,
    direction: wp.int32,
    p1: wp.float32,
    p2: wp.float32,
    edge: wp.float32,
    refs: wp.array(dtype=wp.int32),
    rgb: wp.array(dtype=wp.vec3),
    cost: wp.array(dtype=wp.float32),
    scratch: wp.array(dtype=wp.float32),
    first_path: wp.int32,
    lanes: wp.int32,
    total: wp.array(dtype=wp.float32),
):
    """Adds one SGM path's L to ``total`` (or writes it, ``first_path`` = 1).

    Launched tiled (``wp.launch_tiled``, ``block_dim = lanes``): one block per (b, line) walks the line, its
    ``lanes`` threads sharing the slices (thread ``lane`` takes d = lane, lane + lanes, …) and the minimum
    over the slices of each step (``wp.tile_min``, which also orders the steps' scratch writes and reads).
    ``lanes`` is 1 on the CPU (Warp runs one thread per block there), 32 on CUDA."""
    b, line, lane = wp.tid()
    w = vol.width
    h = vol.height
    k = vol.num_slices
    length = w
    lines = h
    if direction >= ALONG_COLUMNS_FORWARD:
        length = h
        lines = w
    if line >= lines:
        return  # the whole block: every lane has this line
    plane = w * h
    ref_base = refs[b] * plane
    thread = b * wp.max(w, h) + line
    prev = thread * 2 * k
    cur = prev + k
    prev_min = wp.float32(0.0)
    prev_lum = wp.float32(0.0)
    for step in range(length):
        pos = step
        if direction == ALONG_ROWS_BACKWARD or direction == ALONG_COLUMNS_BACKWARD:
            pos = length - 1 - step
        u = pos
        v = line
        if direction >= ALONG_COLUMNS_FORWARD:
            u = line
            v = pos
        pixel = (b * h + v) * w + u
        lum = luminance(rgb[ref_base + v * w + u])
        base = pixel * k
        pen2 = wp.max(p1, p2 / (wp.float32(1.0) + wp.abs(lum - prev_lum) / edge))
        jump = prev_min + pen2
        own_min = wp.float32(wp.inf)
        for d in range(lane, k, lanes):
            value = cost[base + d]
            if step > 0:
                best = scratch[prev + d]
                if d > 0:
                    best = wp.min(best, scratch[prev + d - 1] + p1)
                if d + 1 < k:
                    best = wp.min(best, scratch[prev + d + 1] + p1)
                best = wp.min(best, jump)
                value = value + best - prev_min
            scratch[cur + d] = value
            own_min = wp.min(own_min, value)
            if first_path != 0:
                total[base + d] = value
            else:
                total[base + d] = total[base + d] + value
        step_min = wp.tile_min(wp.tile(own_min))
        # the row just written becomes the previous one
        swap = prev
        prev = cur
        cur = swap
        prev_min = step_min[0]
        prev_lum = lum


@wp.kernel
def box_filter(vol: Volume, direction: wp.int32, radius: wp.int32, src: wp.array(dtype=wp.float32),
               dst: wp.array(dtype=wp.float32)):
    """Mean of the (2 · radius + 1) pixels around each pixel along rows (direction 0) or columns (2),
    clipped at the border; thread = (b, v, u)."""
    b, v, u = wp.tid()
    w = vol.width
    h = vol.height
    k = vol.num_slices
    out = ((b * h + v) * w + u) * k
    lo = wp.int32(0)
    hi = wp.int32(0)
    if direction == ALONG_ROWS_FORWARD:
        lo = wp.max(u - radius, 0)
        hi = wp.min(u + radius, w - 1)
    else:
        lo = wp.max(v - radius, 0)
        hi = wp.min(v + radius, h - 1)
    inv = wp.float32(1.0) / wp.float32(hi - lo + 1)
    for d in range(k):
        acc = wp.float32(0.0)
        for q in range(lo, hi + 1):
            if direction == ALONG_ROWS_FORWARD:
                acc += src[((b * h + v) * w + q) * k + d]
            else:
                acc += src[((b * h + q) * w + u) * k + d]
        dst[out + d] = acc * inv


@wp.kernel
def select_slices(
    vol: Volume,
    refs: wp.array(dtype=wp.int32),
    total: wp.array(dtype=wp.float32),
    raw: wp.array(dtype=wp.float32),
    flat: wp.float32,
    refine: wp.int32,
    w0: wp.float32,
    dw: wp.float32,
    infinity_w: wp.float32,
    far_bound: wp.int32,
    frame_depth: wp.array(dtype=wp.float32),
    frame_conf: wp.array(dtype=wp.float32),
    frame_slice: wp.array(dtype=wp.float32),
):
    """Best slice of every pixel, refined to a sub-slice by the parabola through its neighbours.

    Writes, at camera ``refs[b]`` of the frame arrays (N · H · W): planar depth (``inf`` where the
    inverse depth is ≤ ``infinity_w``; NaN where the best slice is the nearest one — the surface may lie
    nearer than the sweep, so the slice is a bound, not an estimate — and, with ``far_bound``, where it is
    the farthest one of a sweep that stops short of infinity), the confidence
    ``(R₂ − R₁) / max(R₂, flat)`` in [0, 1] of the matching cost ``raw`` (``R₁`` at the best slice of
    ``total``, ``R₂`` the lowest outside ±2 slices of it: a plain region, whose costs are all low, gets ~0)
    and the continuous sweep slice (−1 where NaN).
    """
    b, v, u = wp.tid()
    w = vol.width
    h = vol.height
    k = vol.num_slices
    base = ((b * h + v) * w + u) * k
    best = wp.int32(0)
    c1 = wp.float32(wp.inf)
    for d in range(k):
        value = total[base + d]
        if value < c1:
            c1 = value
            best = d
    # confidence from the matching cost itself (not the aggregated one, whose minimum in a plain region is
    # only the smoothness penalties carried in from its borders)
    r1 = raw[base + best]
    r2 = wp.float32(wp.inf)
    for d in range(k):
        if d < best - 2 or d > best + 2:
            r2 = wp.min(r2, raw[base + d])
    conf = wp.float32(1.0)
    if r2 < wp.float32(wp.inf):
        conf = wp.clamp((r2 - r1) / wp.max(r2, flat), 0.0, 1.0)
    offset = wp.float32(0.0)
    if refine != 0 and best > 0 and best < k - 1:
        cm = total[base + best - 1]
        cp = total[base + best + 1]
        denom = cm - wp.float32(2.0) * c1 + cp
        if denom > wp.float32(1e-12):
            offset = wp.clamp(wp.float32(0.5) * (cm - cp) / denom, -0.5, 0.5)
    out = refs[b] * w * h + v * w + u
    if (best == k - 1 or (far_bound != 0 and best == 0)) and k > 1:
        frame_depth[out] = wp.float32(wp.nan)
        frame_conf[out] = wp.float32(0.0)
        frame_slice[out] = wp.float32(-1.0)
        return
    slice_f = wp.float32(best) + offset
    wd = w0 + slice_f * dw
    depth = wp.float32(wp.inf)
    if wd > infinity_w:
        depth = wp.float32(1.0) / wd
    frame_depth[out] = depth
    frame_conf[out] = conf
    frame_slice[out] = slice_f


#: Most fine steps per slice :func:`refine_slices` takes (its window sums live in a fixed-size vector).
MAX_SUBDIVISIONS = 4
_WINDOW = 2 * MAX_SUBDIVISIONS + 3
window_vec = wp.types.vector(length=_WINDOW, dtype=wp.float32)


@wp.kernel
def refine_slices(
    vol: Volume,
    refs: wp.array(dtype=wp.int32),
    fine: wp.array(dtype=wp.float32),
    rgb: wp.array(dtype=wp.vec3),
    radius: wp.int32,
    sigma: wp.float32,
    subdiv: wp.int32,
    w0: wp.float32,
    dw: wp.float32,
    infinity_w: wp.float32,
    num_coarse: wp.int32,
    coarse_slice: wp.array(dtype=wp.float32),
    frame_depth: wp.array(dtype=wp.float32),
    frame_slice: wp.array(dtype=wp.float32),
):
    """Sub-slice depth of every pixel with a coarse estimate from the fine volume (K = 2 · (2 · subdiv + 1) + 1
    slices centred on the rounded coarse slice; thread = (b, v, u)).

    The fine cost of the 2 · subdiv + 3 fine slices within one slice (and one more) of the coarse winner is
    averaged over the ``radius`` window, each neighbour q weighted by ``exp(−|ΔRGB|₁ / sigma)`` and taken at
    the same inverse depth in its own fine volume (its coarse slice within one of ours); then the best fine
    slice and the parabola through its neighbours. ``coarse_slice`` is a copy of the frame's slices before this
    launch (read by the neighbours); ``frame_slice`` / ``frame_depth`` are written.
    """
    b, v, u = wp.tid()
    w = vol.width
    h = vol.height
    k = vol.num_slices
    cam_base = refs[b] * w * h
    out = cam_base + v * w + u
    s_p = coarse_slice[out]
    if s_p < wp.float32(0.0):
        return
    c_p = wp.int32(wp.floor(s_p + wp.float32(0.5)))
    half = (k - 1) / 2
    first = half - subdiv - 1  # fine slice of window entry 0
    count = 2 * subdiv + 3
    ref = rgb[out]
    sums = window_vec()
    weight = wp.float32(0.0)
    for dv in range(-radius, radius + 1):
        y = v + dv
        if y < 0 or y >= h:
            continue
        for du in range(-radius, radius + 1):
            x = u + du
            if x < 0 or x >= w:
                continue
            s_q = coarse_slice[cam_base + y * w + x]
            if s_q < wp.float32(0.0):
                continue
            c_q = wp.int32(wp.floor(s_q + wp.float32(0.5)))
            if wp.abs(c_q - c_p) > 1:
                continue
            diff = rgb[cam_base + y * w + x] - ref
            wq = wp.exp(-(wp.abs(diff[0]) + wp.abs(diff[1]) + wp.abs(diff[2])) / sigma)
            base_q = ((b * h + y) * w + x) * k + first + subdiv * (c_p - c_q)
            for j in range(count):
                sums[j] = sums[j] + wq * fine[base_q + j]
            weight += wq
    if weight <= wp.float32(0.0):
        return
    best = wp.int32(1)
    c1 = sums[1]
    for j in range(2, count - 1):
        if sums[j] < c1:
            c1 = sums[j]
            best = j
    cm = sums[best - 1]
    cp = sums[best + 1]
    offset = wp.float32(0.0)
    denom = cm - wp.float32(2.0) * c1 + cp
    if denom > wp.float32(1e-12) * weight:
        offset = wp.clamp(wp.float32(0.5) * (cm - cp) / denom, -0.5, 0.5)
    slice_f = wp.float32(c_p) + (wp.float32(first + best - half) + offset) / wp.float32(subdiv)
    # within the sweep (its end slices are bounds) and not beyond infinity
    slice_f = wp.clamp(slice_f, wp.max(wp.float32(0.0), -w0 / dw), wp.float32(num_coarse - 1))
    wd = w0 + slice_f * dw
    depth = wp.float32(wp.inf)
    if wd > infinity_w:
        depth = wp.float32(1.0) / wd
    frame_depth[out] = depth
    frame_slice[out] = slice_f


@wp.kernel
def finalize(
    checked_depth: wp.array(dtype=wp.float32),
    min_confidence: wp.float32,
    camera_ok: wp.array(dtype=wp.int32),
    plane: wp.int32,
    near: wp.float32,
    far: wp.float32,
    frame_conf: wp.array(dtype=wp.float32),
    frame_depth: wp.array(dtype=wp.float32),
):
    """The frame's final depth: the consistency-checked depth, NaN where the confidence is below
    ``min_confidence``, the camera was excluded (``camera_ok`` 0: a blank view) or the depth lies outside
    [``near``, ``far``] metres (a range the user gave: the sweep's whole slices reach past it); confidence 0
    where NaN. Thread = camera · H · W + pixel (``plane`` = H · W)."""
    t = wp.tid()
    z = checked_depth[t]
    c = frame_conf[t]
    if camera_ok[t / plane] == 0 or c < min_confidence or wp.isnan(z) or z < near or z > far:
        z = wp.float32(wp.nan)
    if wp.isnan(z):
        c = wp.float32(0.0)
    frame_depth[t] = z
    frame_conf[t] = c
