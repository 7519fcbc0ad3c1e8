"""Unstructured-lumigraph (ULR) camera weights: how much each capture camera's rays count for a target ray.

For the point ``s`` where a target ray crosses the array plane, the ``K`` nearest capture cameras (by
distance ``d_i`` in the plane) get ``w_i = max(0, 1 − d_i / d_K) / d_i`` normalised, ``d_K`` being the
(K+1)-th nearest distance, so a weight falls to zero as its camera leaves the K nearest (blends are
continuous in the target pose). Where the K nearest all tie with the threshold the nearest share equal
weights; a target on a camera's ray (distance ≤ eps) takes that camera alone. Distances tie within
:func:`tie_limit` (float32 rounding of one geometric distance). Used per froxel by the splatting kernels
and, through :func:`weights_at_point` / :func:`weights_of_distances`, by the host (the renderer's
global weights, the DIBR baseline's choice of views).
"""

import warp as wp

from .project import vec5

wp.set_module_options({"enable_backward": False})

_NO_SCORE = wp.constant(1.0e30)


@wp.func
def distance_squared(cxy: wp.vec2, s: wp.vec2) -> wp.float32:
    return (cxy[0] - s[0]) * (cxy[0] - s[0]) + (cxy[1] - s[1]) * (cxy[1] - s[1])


@wp.func
def tie_limit(d: wp.float32) -> wp.float32:
    """Distances up to this count as equal to d (float32 rounding of the same geometric distance)."""
    return d * wp.float32(1.0001) + wp.float32(1.0e-7)


@wp.func
def insert_nearest(d: vec5, dc: wp.float32) -> vec5:
    """``d`` (the five smallest distances so far, ascending) with ``dc`` taken in."""
    if dc < d[4]:
        j = int(4)
        while j > 0:
            if d[j - 1] > dc:
                d[j] = d[j - 1]
                j -= 1
            else:
                break
        d[j] = dc
    return d


@wp.func
def threshold_of_nearest(d: vec5, k: wp.int32) -> wp.vec3:
    """(threshold = (K+1)-th nearest distance, Σ ULR weights of the K nearest, nearest distance) from the
    five nearest distances ``d`` (ascending, ``_NO_SCORE`` where fewer cameras exist); a negative Σ = −(number
    of cameras tied with the nearest) where the K nearest all tie with the threshold."""
    thr = d[k]
    wsum = wp.float32(0.0)
    ties = wp.float32(0.0)
    for i in range(k):
        if d[i] < _NO_SCORE:
            wsum += wp.max(wp.float32(1.0) - d[i] / thr, wp.float32(0.0)) / wp.max(d[i], wp.float32(1.0e-30))
    for i in range(5):
        if d[i] <= tie_limit(d[0]):
            ties += wp.float32(1.0)
    if wsum <= wp.float32(0.0):
        wsum = -ties  # the K nearest tie with the threshold: equal weights on the nearest (see ulr_weight)
    return wp.vec3(thr, wsum, d[0])


@wp.func
def ulr_threshold(camera_xy: wp.array(dtype=wp.vec2), s: wp.vec2, k: wp.int32) -> wp.vec3:
    """:func:`threshold_of_nearest` of all capture cameras' distances to the array-plane point s."""
    d = vec5(_NO_SCORE, _NO_SCORE, _NO_SCORE, _NO_SCORE, _NO_SCORE)
    for c in range(camera_xy.shape[0]):
        d = insert_nearest(d, wp.sqrt(distance_squared(camera_xy[c], s)))
    return threshold_of_nearest(d, k)


@wp.func
def ulr_weight(d: wp.float32, g: wp.vec3, eps: wp.float32) -> wp.float32:
    """Normalised unstructured-lumigraph weight of a camera at distance d (see :func:`ulr_threshold`); a
    target on a camera's ray (nearest distance ≤ eps) weights that camera alone."""
    if g[2] <= eps:
        if d <= eps:
            return wp.float32(1.0)
        return wp.float32(0.0)
    if g[1] < wp.float32(0.0):  # the K nearest tie with the threshold: equal weights on the nearest
        if d <= tie_limit(g[2]):
            return wp.float32(-1.0) / g[1]
        return wp.float32(0.0)
    return wp.max(wp.float32(1.0) - d / g[0], wp.float32(0.0)) / d / g[1]


@wp.kernel
def weights_of_distances(
    distances: wp.array(dtype=wp.float32),
    k: wp.int32,
    eps: wp.float32,
    global_weights: wp.array(dtype=wp.vec3),
    weights: wp.array(dtype=wp.float32),
):
    """One thread: ``global_weights[0]`` = :func:`threshold_of_nearest` of the given camera distances, and
    ``weights[c]`` each camera's normalised :func:`ulr_weight` (zero outside the K nearest)."""
    d = vec5(_NO_SCORE, _NO_SCORE, _NO_SCORE, _NO_SCORE, _NO_SCORE)
    for c in range(distances.shape[0]):
        d = insert_nearest(d, distances[c])
    g = threshold_of_nearest(d, k)
    global_weights[0] = g
    for c in range(distances.shape[0]):
        weights[c] = ulr_weight(distances[c], g, eps)


@wp.kernel
def weights_at_point(
    camera_xy: wp.array(dtype=wp.vec2),
    s: wp.vec2,
    k: wp.int32,
    eps: wp.float32,
    global_weights: wp.array(dtype=wp.vec3),
    weights: wp.array(dtype=wp.float32),
):
    """One thread: as :func:`weights_of_distances`, for the cameras' distances to the array-plane point s
    (the splatting kernels' own rule for a target in the array plane)."""
    g = ulr_threshold(camera_xy, s, k)
    global_weights[0] = g
    for c in range(camera_xy.shape[0]):
        weights[c] = ulr_weight(wp.sqrt(distance_squared(camera_xy[c], s)), g, eps)
