"""Reading and writing light fields: PFM maps, OpenEXR views (froxwarp and Blender layouts), HCI folders.

* :mod:`froxwarp.io.pfm` — portable float maps (HCI depth and disparity).
* :mod:`froxwarp.io.exr` — one OpenEXR file per camera and frame (lossless), Blender render layouts
  (single-part and multi-part files).
* :mod:`froxwarp.io.capture` — a capture folder: EXR or PNG / JPEG views (depth optional) plus a ``cameras.json`` sidecar
  (``docs/CAPTURE_FORMAT.md``), and the camera-array JSON file.
* :mod:`froxwarp.io.hci` — the HCI 4D light-field benchmark folder layout (read and write).
* :mod:`froxwarp.io.store` — froxwarp's own versioned ``.froxel`` / ``.lightfield`` files (lossless, atomic).
* :mod:`froxwarp.io.zarr_store` — a light-field video's reduced windows in a chunked Zarr v3 store (what
  :mod:`froxwarp.distributed` writes; imported on its own: it needs zarr).
* :mod:`froxwarp.io.ply` — froxels as a PLY point cloud (MeshLab, CloudCompare).
* :mod:`froxwarp.io.discover` — read whatever a path holds (format sniffing: what the ``froxwarp`` command reads).
* :mod:`froxwarp.io.images` — PNG and EXR image files (renders, difference images).

Every reader raises :class:`FormatError` (a ``ValueError``) naming the file and what is wrong when its
input is broken, and ``FileNotFoundError`` naming the missing file when one is absent.
"""

import re as _re


class FormatError(ValueError):
    """A light-field file or folder is malformed; the message names the file and what is wrong.

    The message is always one line: line breaks (e.g. in a wrapped parser error) become single spaces.
    """

    def __init__(self, message: str):
        super().__init__(_re.sub(r"\s*\n\s*", " ", str(message)).strip())


# The submodules import FormatError from this package, so they are imported after it is defined.
from .exr import read_exr_lightfield, write_exr_lightfield  # noqa: E402
from .exr_views import ExrView, lightfield_from_exr_views, read_exr_passes, read_exr_view  # noqa: E402
from .capture import CAPTURE_FORMAT, CAPTURE_VERSION, read_cameras_json, read_capture, write_capture  # noqa: E402
from .hci import depth_to_disparity, disparity_to_depth, read_hci, write_hci  # noqa: E402
from .pfm import background_to_inf, read_pfm, write_pfm  # noqa: E402
from .ply import export_ply  # noqa: E402
from .store import (  # noqa: E402
    FIELD_FORMAT,
    FORMAT_VERSION,
    LIGHTFIELD_FORMAT,
    atomic_write,
    load_field,
    lightfield_frame_count,
    load_lightfield,
    save_field,
    save_lightfield,
)
from .discover import (  # noqa: E402
    is_field_file, lightfield_frame_count_any, load_field_any, load_lightfield_any, store_format)
from .images import save_exr_image, save_png  # noqa: E402

__all__ = [
    "FormatError",
    "read_pfm",
    "write_pfm",
    "background_to_inf",
    "write_exr_lightfield",
    "read_exr_lightfield",
    "read_exr_view",
    "read_exr_passes",
    "ExrView",
    "lightfield_from_exr_views",
    "read_capture",
    "write_capture",
    "read_cameras_json",
    "CAPTURE_FORMAT",
    "CAPTURE_VERSION",
    "read_hci",
    "write_hci",
    "depth_to_disparity",
    "disparity_to_depth",
    "save_field",
    "load_field",
    "save_lightfield",
    "load_lightfield",
    "lightfield_frame_count",
    "atomic_write",
    "FORMAT_VERSION",
    "FIELD_FORMAT",
    "LIGHTFIELD_FORMAT",
    "export_ply",
    "is_field_file",
    "load_field_any",
    "load_lightfield_any",
    "lightfield_frame_count_any",
    "store_format",
    "save_png",
    "save_exr_image",
]
