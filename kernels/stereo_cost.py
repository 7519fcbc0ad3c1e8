"""Plane-sweep matching cost of a planar camera array over the froxel raster's depth slices.

The sweep tests, for every pixel ``(u, v)`` of a reference camera ``r``, the inverse depths
``w_d = w0 + d · dw`` (``d = 0 … K − 1``); ``dw`` is a whole number of native froxel slices (one pixel of
disparity across the largest baseline B, :mod:`froxwarp.grid`), so the sweep *is* the raster's depth
axis. On a planar array with parallel axes the point ``(u, v, 1/w)`` lands in camera ``c`` at
:func:`froxwarp.kernels.depth_consistency.project`.

Per view the cost compares the reference colour with the view's colour there (bilinear) on the display
scale 0–1, each camera scaled by its exposure gain: ``(1 − α) · min(|ΔRGB|₁ / 3, τ_c) / τ_c +
α · min(|Δ∇L|₁, τ_g) / τ_g`` (truncated absolute differences of colour and of the luminance gradient:
the gradient term ignores an exposure offset, the truncation caps what one occluded or specular view
can add). A cost lies in [0, 1].

Occlusion: a point hidden from part of the array is seen by the cameras on the other side. Each view
belongs to the half-arrays (left / right / top / bottom of ``r``, bit mask) it lies in; the pixel's cost
is the mean over all views unless a half that saw it has a mean lower by more than ``occlusion_margin``,
then the lowest such half's mean plus the margin (``occlusion = 0``: the mean over all views): a point every
camera sees keeps the precision of the whole array. A half (or,
without occlusion handling, the whole set) counts only where at least ``min_seen`` of its views saw the
point inside their image: at a large disparity the few views that still do would otherwise match by chance.
``nearest = 1`` is the plain sweep: colour only, nearest pixel, no gains.

Volumes are ``(B, H, W, K)`` float32, flat: index ``((b · H + v) · W + u) · K + d``.
"""

from typing import Any

import warp as wp

wp.set_module_options({"enable_backward": False})

from .depth_consistency import project  # noqa: E402
from .display import srgb_encode  # noqa: E402

#: Cost of a pixel/slice no view could test (outside every other image).
UNSEEN_COST = wp.constant(wp.float32(1.0))


@wp.struct
class Sweep:
    """Constants of one sweep launch."""

    width: wp.int32
    height: wp.int32
    num_slices: wp.int32
    w0: wp.float32
    dw: wp.float32
    alpha: wp.float32
    tau_color: wp.float32
    tau_grad: wp.float32
    occlusion: wp.int32
    nearest: wp.int32
    prior_weight: wp.float32
    prior_slices: wp.float32
    min_seen: wp.float32
    occlusion_margin: wp.float32
    centred: wp.int32
    subdiv: wp.int32


@wp.struct
class Cameras:
    """Per-camera intrinsics (fx, fy, cx, cy), centres (x, y) in metres, exposure gains, and each
    reference camera's matching views as CSR lists (``view_start[r] … view_start[r + 1]``)."""

    intr: wp.array(dtype=wp.vec4)
    xy: wp.array(dtype=wp.vec2)
    gain: wp.array(dtype=wp.float32)
    view_start: wp.array(dtype=wp.int32)
    view_camera: wp.array(dtype=wp.int32)
    view_halves: wp.array(dtype=wp.int32)


@wp.func
def luminance(c: wp.vec3) -> wp.float32:
    """Rec. 709 luma of a display-scale colour."""
    return wp.float32(0.2126) * c[0] + wp.float32(0.7152) * c[1] + wp.float32(0.0722) * c[2]


@wp.func
def view_pixel(t: wp.int32, width: wp.int32, height: wp.int32) -> wp.vec3i:
    """(camera, u, v) of flat index ``t`` = camera · H · W + v · W + u."""
    plane = width * height
    cam = t / plane
    pix = t - cam * plane
    v = pix / width
    return wp.vec3i(cam, pix - v * width, v)


@wp.kernel
def prepare_views(
    color: wp.array(dtype=Any),
    scale: wp.float32,
    linear: wp.int32,
    rgb: wp.array(dtype=wp.vec3),
    lum: wp.array(dtype=wp.float32),
):
    """Display-scale colour (0–1, sRGB-encoded when ``linear``, clipped at 1) and its luminance of every
    pixel of one frame (thread = camera · H · W + v · W + u; ``color`` is the flat (N · H · W · 3) frame)."""
    t = wp.tid()
    c = wp.vec3(wp.float32(color[3 * t]), wp.float32(color[3 * t + 1]), wp.float32(color[3 * t + 2])) * scale
    if linear != 0:
        c = wp.vec3(srgb_encode(wp.max(c[0], 0.0)), srgb_encode(wp.max(c[1], 0.0)),
                    srgb_encode(wp.max(c[2], 0.0)))
    c = wp.vec3(wp.min(c[0], 1.0), wp.min(c[1], 1.0), wp.min(c[2], 1.0))
    rgb[t] = c
    lum[t] = luminance(c)


@wp.kernel
def blur(rgb: wp.array(dtype=wp.vec3), width: wp.int32, height: wp.int32, taps: wp.array(dtype=wp.float32),
         along_columns: wp.int32, out: wp.array(dtype=wp.vec3), lum: wp.array(dtype=wp.float32)):
    """One pass of a separable Gaussian (``taps``: the 2r + 1 normalised weights; edge pixels repeated) along
    rows or columns of every view; writes the blurred colour and its luminance (thread = camera · H · W + pixel)."""
    t = wp.tid()
    p = view_pixel(t, width, height)
    u = p[1]
    v = p[2]
    base = p[0] * width * height
    r = (taps.shape[0] - 1) / 2
    acc = wp.vec3(0.0)
    for i in range(-r, r + 1):
        x = u
        y = v
        if along_columns != 0:
            y = wp.clamp(v + i, 0, height - 1)
        else:
            x = wp.clamp(u + i, 0, width - 1)
        acc += rgb[base + y * width + x] * taps[i + r]
    out[t] = acc
    lum[t] = luminance(acc)


@wp.kernel
def noise_laplacian(lum: wp.array(dtype=wp.float32), width: wp.int32, height: wp.int32, stride: wp.int32,
                    out: wp.array(dtype=wp.float32)):
    """|I * N| of Immerkær's noise mask N = [[1, −2, 1], [−2, 4, −2], [1, −2, 1]] at every ``stride``-th
    pixel of the frame (thread i: pixel i · stride; −1 on the border); σ ≈ 1.4826 · median / 6."""
    i_out = wp.tid()
    i = i_out * stride
    p = view_pixel(i, width, height)
    u = p[1]
    v = p[2]
    if u < 1 or v < 1 or u >= width - 1 or v >= height - 1:
        out[i_out] = wp.float32(-1.0)
        return
    corners = lum[i - width - 1] + lum[i - width + 1] + lum[i + width - 1] + lum[i + width + 1]
    sides = lum[i - width] + lum[i + width] + lum[i - 1] + lum[i + 1]
    out[i_out] = wp.abs(corners - wp.float32(2.0) * sides + wp.float32(4.0) * lum[i])


@wp.kernel
def gradients(lum: wp.array(dtype=wp.float32), width: wp.int32, height: wp.int32, grad: wp.array(dtype=wp.vec2)):
    """Central-difference luminance gradient (half the difference of the neighbours; one-sided at the border)."""
    t = wp.tid()
    p = view_pixel(t, width, height)
    u = p[1]
    v = p[2]
    base = p[0] * width * height
    ul = wp.max(u - 1, 0)
    ur = wp.min(u + 1, width - 1)
    vu = wp.max(v - 1, 0)
    vd = wp.min(v + 1, height - 1)
    gx = (lum[base + v * width + ur] - lum[base + v * width + ul]) / wp.float32(wp.max(ur - ul, 1))
    gy = (lum[base + vd * width + u] - lum[base + vu * width + u]) / wp.float32(wp.max(vd - vu, 1))
    grad[t] = wp.vec2(gx, gy)


@wp.kernel
def camera_statistics(lum: wp.array(dtype=wp.float32), width: wp.int32, height: wp.int32,
                      sums: wp.array(dtype=wp.float64)):
    """Per camera: Σ L, Σ L², and the number of clipped pixels (L ≤ 1/255 or ≥ 254/255); thread = (camera, row)."""
    cam, v = wp.tid()
    base = (cam * height + v) * width
    s = wp.float64(0.0)
    s2 = wp.float64(0.0)
    clipped = wp.float64(0.0)
    for u in range(width):
        x = lum[base + u]
        s += wp.float64(x)
        s2 += wp.float64(x) * wp.float64(x)
        if x <= wp.float32(1.0 / 255.0) or x >= wp.float32(254.0 / 255.0):
            clipped += wp.float64(1.0)
    wp.atomic_add(sums, 3 * cam, s)
    wp.atomic_add(sums, 3 * cam + 1, s2)
    wp.atomic_add(sums, 3 * cam + 2, clipped)


@wp.func
def bilinear(values: wp.array(dtype=Any), base: wp.int32, width: wp.int32, x: wp.float32, y: wp.float32,
             x0: wp.int32, y0: wp.int32):
    """Bilinear sample at (x, y) of view ``base`` (x0 = ⌊x⌋, y0 = ⌊y⌋; the last row / column repeated)."""
    fx = x - wp.float32(x0)
    fy = y - wp.float32(y0)
    x1 = wp.min(x0 + 1, width - 1)
    i0 = base + y0 * width
    i1 = i0 + width
    if fy == wp.float32(0.0):
        i1 = i0
    top = values[i0 + x0] * (wp.float32(1.0) - fx) + values[i0 + x1] * fx
    bottom = values[i1 + x0] * (wp.float32(1.0) - fx) + values[i1 + x1] * fx
    return top * (wp.float32(1.0) - fy) + bottom * fy


@wp.func
def view_cost(s: Sweep, ref_rgb: wp.vec3, ref_grad: wp.vec2, rgb: wp.array(dtype=wp.vec3),
              grad: wp.array(dtype=wp.vec2), base: wp.int32, gain: wp.float32, x: wp.float32, y: wp.float32) -> wp.float32:
    """Cost of one view sampled at (x, y), in [0, 1]; −1 when (x, y) lies outside its image."""
    w = s.width
    h = s.height
    if s.nearest != 0:
        xi = wp.int32(wp.floor(x + wp.float32(0.5)))
        yi = wp.int32(wp.floor(y + wp.float32(0.5)))
        if xi < 0 or yi < 0 or xi >= w or yi >= h:
            return wp.float32(-1.0)
        d = rgb[base + yi * w + xi] - ref_rgb
        ad = (wp.abs(d[0]) + wp.abs(d[1]) + wp.abs(d[2])) / wp.float32(3.0)
        return wp.min(ad, s.tau_color) / s.tau_color
    if x < wp.float32(0.0) or y < wp.float32(0.0) or x > wp.float32(w - 1) or y > wp.float32(h - 1):
        return wp.float32(-1.0)
    x0 = wp.min(wp.int32(x), w - 1)
    y0 = wp.min(wp.int32(y), h - 1)
    c = bilinear(rgb, base, w, x, y, x0, y0) * gain - ref_rgb
    g = bilinear(grad, base, w, x, y, x0, y0) * gain - ref_grad
    ad = (wp.abs(c[0]) + wp.abs(c[1]) + wp.abs(c[2])) / wp.float32(3.0)
    gd = wp.abs(g[0]) + wp.abs(g[1])
    return ((wp.float32(1.0) - s.alpha) * wp.min(ad, s.tau_color) / s.tau_color
            + s.alpha * wp.min(gd, s.tau_grad) / s.tau_grad)


@wp.kernel
def sweep_cost(
    s: Sweep,
    cams: Cameras,
    refs: wp.array(dtype=wp.int32),
    rgb: wp.array(dtype=wp.vec3),
    grad: wp.array(dtype=wp.vec2),
    prior: wp.array(dtype=wp.float32),
    centre: wp.array(dtype=wp.float32),
    cost: wp.array(dtype=wp.float32),
):
    """Cost of every slice of every pixel of the batch's reference cameras (thread = (b, v, u)).

    ``prior`` (B · H · W): a previous estimate's sweep slice per pixel (< 0: none); with
    ``prior_weight`` > 0 a slice ``d`` pays ``prior_weight · min(|d − prior|, prior_slices) / prior_slices``.

    With ``centred`` (the fine sweep of the refinement) slice ``d`` of pixel p is the inverse depth
    ``w0 + (c_p + (d − (K − 1) / 2) / subdiv) · dw``, ``c_p`` the rounded coarse slice ``centre[p]``
    (``centre`` is the frame's (N · H · W) slice array, < 0: no estimate, every slice costs the maximum).
    """
    b, v, u = wp.tid()
    r = refs[b]
    w = s.width
    h = s.height
    plane = w * h
    ref_base = r * plane
    ref_rgb = rgb[ref_base + v * w + u] * cams.gain[r]
    ref_grad = grad[ref_base + v * w + u] * cams.gain[r]
    intr_r = cams.intr[r]
    xy_r = cams.xy[r]
    first = cams.view_start[r]
    last = cams.view_start[r + 1]
    pixel = (b * h + v) * w + u
    out = pixel * s.num_slices
    p = prior[pixel]
    w_first = s.w0
    w_step = s.dw
    if s.centred != 0:
        c_p = centre[r * plane + v * w + u]
        if c_p < wp.float32(0.0):
            for d in range(s.num_slices):
                cost[out + d] = UNSEEN_COST
            return
        half = wp.float32(s.num_slices - 1) * wp.float32(0.5)
        w_step = s.dw / wp.float32(s.subdiv)
        w_first = s.w0 + wp.floor(c_p + wp.float32(0.5)) * s.dw - half * w_step
    uf = wp.float32(u)
    vf = wp.float32(v)
    members = wp.vec4(0.0)
    for j in range(first, last):
        halves = cams.view_halves[j]
        for k in range(4):
            if (halves >> k) & 1 == 1:
                members[k] = members[k] + wp.float32(1.0)
    num_views = wp.float32(last - first)
    for d in range(s.num_slices):
        wd = w_first + wp.float32(d) * w_step
        sums = wp.vec4(0.0)
        counts = wp.vec4(0.0)
        total = wp.float32(0.0)
        n = wp.float32(0.0)
        for j in range(first, last):
            c = cams.view_camera[j]
            uv = project(intr_r, xy_r, cams.intr[c], cams.xy[c], uf, vf, wd)
            vc = view_cost(s, ref_rgb, ref_grad, rgb, grad, c * plane, cams.gain[c], uv[0], uv[1])
            if vc >= wp.float32(0.0):
                total += vc
                n += wp.float32(1.0)
                halves = cams.view_halves[j]
                for k in range(4):
                    if (halves >> k) & 1 == 1:
                        sums[k] = sums[k] + vc
                        counts[k] = counts[k] + wp.float32(1.0)
        value = UNSEEN_COST
        if n > wp.float32(0.0) and n >= s.min_seen * num_views:
            value = total / n
        if s.occlusion != 0:
            for k in range(4):
                if counts[k] > wp.float32(0.0) and counts[k] >= s.min_seen * members[k]:
                    value = wp.min(value, sums[k] / counts[k] + s.occlusion_margin)
        if p >= wp.float32(0.0) and s.prior_weight > wp.float32(0.0):
            value += s.prior_weight * wp.min(wp.abs(wp.float32(d) - p), s.prior_slices) / s.prior_slices
        cost[out + d] = value
