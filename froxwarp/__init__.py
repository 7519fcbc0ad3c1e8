"""froxwarp: froxel-centred light-field analysis, ray reduction and view synthesis on NVIDIA Warp.

Data flow: :class:`LightField` → :func:`froxelize` → :class:`FroxelField` → classify → reduce → render.
"""

from .cameras import Camera, CameraArray
from .field import FroxelField
from .froxelize import froxelize
from .grid import FroxelGrid
from .lightfield import LightField

__version__ = "0.1.0"

__all__ = ["Camera", "CameraArray", "FroxelField", "FroxelGrid", "LightField", "froxelize", "__version__"]
