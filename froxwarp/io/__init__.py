"""Reading and writing light fields: PFM maps, OpenEXR views (froxwarp and Blender layouts), HCI folders.

* :mod:`froxwarp.io.pfm` — portable float maps (HCI depth and disparity).
* :mod:`froxwarp.io.exr` — one OpenEXR file per camera and frame (lossless), Blender render layouts.
* :mod:`froxwarp.io.hci` — the HCI 4D light-field benchmark folder layout (read and write).

Every reader raises :class:`FormatError` (a ``ValueError``) naming the file and what is wrong when its
input is broken, and ``FileNotFoundError`` naming the missing file when one is absent.
"""


class FormatError(ValueError):
    """A light-field file or folder is malformed; the message names the file and what is wrong."""


# The submodules import FormatError from this package, so they are imported after it is defined.
from .exr import lightfield_from_exr_views, read_exr_lightfield, read_exr_view, write_exr_lightfield  # noqa: E402
from .hci import depth_to_disparity, disparity_to_depth, read_hci, write_hci  # noqa: E402
from .pfm import background_to_inf, read_pfm, write_pfm  # noqa: E402

__all__ = [
    "FormatError",
    "read_pfm",
    "write_pfm",
    "background_to_inf",
    "write_exr_lightfield",
    "read_exr_lightfield",
    "read_exr_view",
    "lightfield_from_exr_views",
    "read_hci",
    "write_hci",
    "depth_to_disparity",
    "disparity_to_depth",
]
