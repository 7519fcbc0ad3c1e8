"""Synthetic light-field fixtures rendered with pyrender: the classroom scene (4D and 5D), a depth oracle.

Importing this package sets ``PYOPENGL_PLATFORM=egl`` and ``PYGLET_HEADLESS=true`` (unless already set)
before pyrender is imported, so rendering works headless. Rendering disables pyrender's MSAA.

Main entry points:

* :func:`render_classroom` / :func:`render_classroom_video` → :class:`SceneRender` (light field,
  per-pixel material ids and kinds, capture times, scene triangles), cached on disk under
  ``$FROXWARP_CACHE`` or ``~/.cache/froxwarp/scenes``;
* :func:`oracle_depth` / :class:`RaycastOracle`: exact planar depth by Warp ray-casting.
"""

import os

os.environ.setdefault("PYOPENGL_PLATFORM", "egl")
os.environ.setdefault("PYGLET_HEADLESS", "true")

from ._cache import cache_dir  # noqa: E402
from ._geometry import MeshData  # noqa: E402
from ._render import ViewRenderer, disable_msaa, msaa_disabled, render_camera, render_scene  # noqa: E402
from ._scene import MATERIAL_KINDS, Light, MaterialInfo, MaterialSpec, Scene, SceneMeshes, SceneObject  # noqa: E402
from .classroom import SCENE_VERSION, classroom_scene  # noqa: E402
from .fixtures import SceneRender, default_camera_array, render_classroom, render_classroom_video  # noqa: E402
from .oracle import RaycastOracle, oracle_depth  # noqa: E402

__all__ = [
    "MATERIAL_KINDS",
    "SCENE_VERSION",
    "Light",
    "MaterialInfo",
    "MaterialSpec",
    "MeshData",
    "RaycastOracle",
    "Scene",
    "SceneMeshes",
    "SceneObject",
    "SceneRender",
    "ViewRenderer",
    "cache_dir",
    "render_camera",
    "classroom_scene",
    "default_camera_array",
    "disable_msaa",
    "msaa_disabled",
    "oracle_depth",
    "render_classroom",
    "render_classroom_video",
    "render_scene",
]
