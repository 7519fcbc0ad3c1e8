"""Renderer-independent scene description: objects with materials and motion, lights, world triangles.

World frame: OpenCV axes (x right, y down, z forward), metres; time in seconds.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence

import numpy as np

from ._geometry import MeshData

__all__ = ["Light", "MATERIAL_KINDS", "MaterialInfo", "MaterialSpec", "Scene", "SceneMeshes", "SceneObject"]

#: Material kinds a material id can have (``background`` is id 0: rays that hit nothing).
MATERIAL_KINDS = ("background", "diffuse", "glossy", "metal", "emissive")


@dataclasses.dataclass(frozen=True)
class MaterialInfo:
    """What a material id in :attr:`SceneRender.material_ids` stands for.

    Attributes:
        name: the scene object (e.g. ``"desk_top_1_2"``).
        kind: one of :data:`MATERIAL_KINDS`: ``diffuse`` (near-lambertian, roughness 1), ``glossy``
            (dielectric with a sharp view-dependent highlight), ``metal`` (metallic = 1, low roughness),
            ``emissive`` (self-lit, view-independent) or ``background``.
    """

    name: str
    kind: str

    def __post_init__(self):
        if self.kind not in MATERIAL_KINDS:
            raise ValueError(f"material kind must be one of {MATERIAL_KINDS}, got {self.kind!r}")


@dataclasses.dataclass(frozen=True)
class MaterialSpec:
    """A pyrender ``MetallicRoughnessMaterial`` in renderer-independent form.

    Attributes:
        kind: see :class:`MaterialInfo`.
        base_color: linear RGB multiplier in [0, 1] (multiplies the texture, if any).
        metallic, roughness: glTF metallic-roughness factors in [0, 1].
        emissive: linear RGB emission (pyrender applies the factor squared; 1.0 stays 1.0).
        texture: a zero-argument callable returning an sRGB uint8 (h, w, 3) base-colour texture, or None.
    """

    kind: str
    base_color: tuple[float, float, float] = (1.0, 1.0, 1.0)
    metallic: float = 0.0
    roughness: float = 1.0
    emissive: tuple[float, float, float] = (0.0, 0.0, 0.0)
    texture: Callable[[], np.ndarray] | None = None


@dataclasses.dataclass(frozen=True)
class SceneObject:
    """One rigid object with one material.

    Attributes:
        name: unique name (becomes :attr:`MaterialInfo.name`).
        mesh: triangles in object coordinates (metres).
        material: its material.
        motion: ``time (s) → 4×4 object-to-world transform``; None for a static object (identity).
    """

    name: str
    mesh: MeshData
    material: MaterialSpec
    motion: Callable[[float], np.ndarray] | None = None

    def pose(self, time: float) -> np.ndarray:
        """Object-to-world 4×4 transform at ``time`` seconds."""
        return np.eye(4) if self.motion is None else np.asarray(self.motion(float(time)), dtype=np.float64)


@dataclasses.dataclass(frozen=True)
class Light:
    """A point or directional light.

    Attributes:
        kind: ``"point"`` or ``"directional"``.
        color: linear RGB in [0, 1].
        intensity: pyrender intensity (point: candela-like, radiance falls as 1/d²; directional: lux-like).
        position: world metres (point lights).
        direction: world direction the light travels in (directional lights).
    """

    kind: str
    color: tuple[float, float, float]
    intensity: float
    position: tuple[float, float, float] = (0.0, 0.0, 0.0)
    direction: tuple[float, float, float] = (0.0, 0.0, 1.0)


@dataclasses.dataclass(frozen=True)
class SceneMeshes:
    """All scene triangles in world coordinates at one time, for the ray-cast depth oracle.

    Attributes:
        vertices: (V, 3) float32 world positions in metres.
        faces: (F, 3) int32 vertex indices (counter-clockwise seen from outside).
        face_material_ids: (F,) uint16 material id of each triangle (1-based, 0 = background).
    """

    vertices: np.ndarray
    faces: np.ndarray
    face_material_ids: np.ndarray


@dataclasses.dataclass(frozen=True)
class Scene:
    """Objects, lights and background; object ``i`` has material id ``i + 1``.

    Attributes:
        name: scene label.
        objects: the rigid objects.
        lights: the lights.
        ambient: ambient light level (linear, added as ``base_colour · ambient``).
        background: linear RGB of rays that hit nothing (their depth is ``inf``).
    """

    name: str
    objects: Sequence[SceneObject]
    lights: Sequence[Light]
    ambient: float = 0.0
    background: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def __post_init__(self):
        names = [o.name for o in self.objects]
        if len(set(names)) != len(names):
            raise ValueError("scene object names must be unique")
        if len(self.objects) >= 65535:
            raise ValueError("a scene holds at most 65534 objects (uint16 material ids)")

    @property
    def materials(self) -> dict[int, MaterialInfo]:
        """Material id → :class:`MaterialInfo`, including ``0: background``."""
        out = {0: MaterialInfo("background", "background")}
        for i, obj in enumerate(self.objects):
            out[i + 1] = MaterialInfo(obj.name, obj.material.kind)
        return out

    @property
    def is_static(self) -> bool:
        return all(o.motion is None for o in self.objects)

    def meshes(self, time: float = 0.0) -> SceneMeshes:
        """All triangles in world coordinates at ``time`` seconds."""
        verts, faces, ids = [], [], []
        offset = 0
        for i, obj in enumerate(self.objects):
            m = obj.mesh.transformed(obj.pose(time))
            verts.append(m.positions)
            faces.append(m.faces.astype(np.int64) + offset)
            ids.append(np.full(len(m.faces), i + 1, dtype=np.uint16))
            offset += len(m.positions)
        return SceneMeshes(
            vertices=np.concatenate(verts).astype(np.float32),
            faces=np.concatenate(faces).astype(np.int32),
            face_material_ids=np.concatenate(ids),
        )
