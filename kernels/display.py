"""Ray colours on the 8-bit sRGB display scale the classification thresholds are defined on.

Display-encoded (sRGB) sources are read as ``value · 255 / color_scale`` (``Display.to8``, exact for
uint8); linear sources through the sRGB transfer curve (IEC 61966-2-1), continued as its power law above
1 so that HDR values stay ordered instead of clipping (``froxwarp.color`` has the numpy twin).
"""

from typing import Any

import warp as wp

wp.set_module_options({"enable_backward": False})


@wp.struct
class Display:
    """How stored ray colours map to the 8-bit sRGB display scale (0–255) of the thresholds."""

    to8: wp.float64  # 255 / color_scale: a display-encoded stored value → 8-bit scale (exact for uint8)
    to_unit: wp.float64  # 1 / color_scale: a linear stored value → 0–1
    linear: wp.int32  # 1: linear radiance, sRGB-encoded (extended above 1) before scaling to 255


@wp.func
def srgb_encode(x: Any):
    """The sRGB transfer function (IEC 61966-2-1) of a linear value ≥ 0, continued as its power law above 1
    (in the precision of ``x``: float64 here, float32 for the depth sweep's views)."""
    if x <= type(x)(0.0031308):
        return type(x)(12.92) * x
    return type(x)(1.055) * wp.pow(x, type(x)(1.0 / 2.4)) - type(x)(0.055)


@wp.func
def encode_display(v: wp.vec3d, linear: wp.int32) -> wp.vec3d:
    """A 0–1 colour on the 8-bit display scale (sRGB-encoded first when ``linear``)."""
    if linear != 0:
        return wp.vec3d(srgb_encode(v[0]), srgb_encode(v[1]), srgb_encode(v[2])) * wp.float64(255.0)
    return v * wp.float64(255.0)


@wp.func
def ray_value(ray_color: wp.array2d(dtype=Any), q: wp.int32, display: Display) -> wp.vec3d:
    raw = wp.vec3d(wp.float64(ray_color[q, 0]), wp.float64(ray_color[q, 1]), wp.float64(ray_color[q, 2]))
    if display.linear != 0:
        return encode_display(raw * display.to_unit, 1)
    return raw * display.to8
