"""A froxel's CSR segment and the outlier flags of its rays, for the one-thread-per-froxel kernels.

Shared by classification (which sets ``ray_outlier``) and reduction (which reads it): froxel ``f``
owns CSR positions ``[offsets[f], offsets[f + 1])`` and only its thread touches their flags.
"""

import warp as wp

wp.set_module_options({"enable_backward": False})


@wp.func
def segment(offsets: wp.array(dtype=wp.int32), f: wp.int32):
    """``(begin, end)`` of froxel ``f``'s rays."""
    return offsets[f], offsets[f + 1]


@wp.func
def included(ray_outlier: wp.array(dtype=wp.uint8), q: wp.int32, skip_flagged: wp.bool) -> wp.bool:
    """Whether ray ``q`` counts: every ray, or with ``skip_flagged`` only the rays not flagged as outliers."""
    return not skip_flagged or ray_outlier[q] == wp.uint8(0)


@wp.func
def flagged_count(ray_outlier: wp.array(dtype=wp.uint8), begin: wp.int32, end: wp.int32) -> wp.int32:
    k = wp.int32(0)
    for q in range(begin, end):
        if ray_outlier[q] != wp.uint8(0):
            k += 1
    return k


@wp.func
def clear_flags(ray_outlier: wp.array(dtype=wp.uint8), begin: wp.int32, end: wp.int32):
    for q in range(begin, end):
        ray_outlier[q] = wp.uint8(0)
