"""The classroom-like default scene (in the spirit of the paper's Blender classroom).

World frame: OpenCV axes (x right, y down, z forward), metres. The camera array sits in the plane z = 0,
1.1 m above the floor (floor at y = +1.1, ceiling at y = −1.6), looking into a 4 m wide room whose
back wall stands at z = 6 m. Contents:

* lambertian (roughness 1) textured walls, floor and ceiling: brick (left), painted plaster (right,
  back), stone tiles (floor); a blackboard; a square plaster pillar at mid depth;
* nine student desks with glossy wooden tops (roughness 0.3) on thin metal legs (metallic 1), and
  fabric chairs whose backs hide parts of the desks and floor;
* a glossy globe on the teacher's desk and a colour disk with eight sectors on a stand (both move in
  the animated variant: the disk spins at :data:`DISK_REV_PER_S`, the globe slides along x and spins);
* near occluders: a thin vertical pole (hides scene points from whole camera columns) and a horizontal
  metal rail (hides points from whole camera rows);
* windows through which rays hit nothing (background, depth ``inf``), with a metal mullion;
* glints: small chrome tiles tilted so that a ceiling light's mirror reflection reaches only a few
  cameras of the default 4×4 array, and two small emissive indicator LEDs;
* lights: four ceiling point lights, a desk lamp on the teacher's desk (low, so its highlights land on
  the desk tops), a directional light shining from the back wall towards the cameras (its highlights
  land on the front desks). No shadows, reflections or environment lighting (pyrender has none).

The geometry is fixed; the seed changes the textures and the chair colours.
"""

from __future__ import annotations

import functools

import numpy as np

from . import _textures as tex
from ._geometry import MeshData, box, cylinder, sphere
from ._scene import Light, MaterialSpec, Scene, SceneObject

__all__ = [
    "DISK_REV_PER_S",
    "GLOBE_AMPLITUDE_M",
    "GLOBE_PERIOD_S",
    "GLOBE_SPIN_RAD_PER_S",
    "SCENE_VERSION",
    "classroom_scene",
]

#: Part of the fixture-cache key: bump it whenever the scene or the renderer changes what a given
#: parameter set renders, or stale cached fixtures will be returned.
SCENE_VERSION = 1

#: Colour-disk spin in revolutions per second (15° per frame at 24 fps).
DISK_REV_PER_S = 1.0
#: Globe motion: x(t) = x0 + amplitude · sin(2π t / period), in metres and seconds.
GLOBE_AMPLITUDE_M = 0.3
GLOBE_PERIOD_S = 2.0
#: Globe spin about the vertical axis in radians per second.
GLOBE_SPIN_RAD_PER_S = np.pi / 2

FLOOR_Y = 1.1  # floor height below the cameras (y down), metres
CEILING_Y = -1.6
ROOM_X = 2.0  # half width
BACK_Z = 6.0
FRONT_Z = -0.5
WALL = 0.1  # wall thickness

#: The desk lamp on the teacher's desk (a point light) and the four ceiling point lights, metres.
_DESK_LAMP = np.array([0.75, -0.22, 5.25])
_CEILING_LIGHTS = [np.array([x, CEILING_Y + 0.45, z]) for x in (-1.0, 1.0) for z in (2.2, 4.5)]
#: Glints: (tile centre, light it mirrors, camera of the default 4×4, 70 mm array it reflects the light into).
_GLINTS = [
    (np.array([-0.25, 0.28, 3.0]), _CEILING_LIGHTS[0], np.array([-0.105, -0.105, 0.0])),
    (np.array([0.95, 0.28, 3.0]), _CEILING_LIGHTS[2], np.array([0.105, 0.035, 0.0])),
    (np.array([-0.95, 0.28, 4.15]), _CEILING_LIGHTS[0], np.array([-0.035, 0.105, 0.0])),
]
#: Glint tiles: edge length (metres), roughness and reflectance (metal F0) (the light's reflection reaches
#: only a few cameras).
GLINT_SIZE = 0.03
GLINT_ROUGHNESS = 0.04
GLINT_REFLECTANCE = 0.1


def _translation(t) -> np.ndarray:
    m = np.eye(4)
    m[:3, 3] = t
    return m


def _rot_y(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    m = np.eye(4)
    m[0, 0], m[0, 2], m[2, 0], m[2, 2] = c, s, -s, c
    return m


def _rot_z(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    m = np.eye(4)
    m[0, 0], m[0, 1], m[1, 0], m[1, 1] = c, -s, s, c
    return m


def _facing(normal: np.ndarray) -> np.ndarray:
    """4×4 rotation taking the local −z axis to ``normal`` (unit)."""
    z = -normal / np.linalg.norm(normal)
    helper = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    m = np.eye(4)
    m[:3, :3] = np.stack([x, y, z], axis=1)
    return m


def _spec_texture(fn, seed: int, **kwargs):
    """A cached zero-argument texture callable (textures are made once per process and parameter set)."""
    return functools.partial(_cached_texture, fn.__name__, seed, tuple(sorted(kwargs.items())))


@functools.lru_cache(maxsize=64)
def _cached_texture(name: str, seed: int, kwargs: tuple) -> np.ndarray:
    img = getattr(tex, name)(seed, **dict(kwargs))
    img.setflags(write=False)
    return img


def _wall_panels(seed: int) -> list[SceneObject]:
    """Floor, ceiling, left/right/back walls (right and back walls with window openings)."""
    depth = BACK_Z - FRONT_Z + 2 * WALL
    zc = (BACK_Z + FRONT_Z) / 2
    height = FLOOR_Y - CEILING_Y
    yc = (FLOOR_Y + CEILING_Y) / 2
    plaster_right = MaterialSpec("diffuse", texture=_spec_texture(tex.plaster, seed, tint=(0.80, 0.76, 0.62)))
    plaster_back = MaterialSpec("diffuse", texture=_spec_texture(tex.plaster, seed, tint=(0.70, 0.76, 0.78)))
    objects = [
        SceneObject(
            "floor",
            box((0, FLOOR_Y + WALL / 2, zc), (2 * ROOM_X + 2 * WALL, WALL, depth), texture_scale=1.2),
            MaterialSpec("diffuse", texture=_spec_texture(tex.floor_tiles, seed)),
        ),
        SceneObject(
            "ceiling",
            box((0, CEILING_Y - WALL / 2, zc), (2 * ROOM_X + 2 * WALL, WALL, depth), texture_scale=1.5),
            MaterialSpec("diffuse", texture=_spec_texture(tex.plaster, seed, tint=(0.86, 0.86, 0.84))),
        ),
        SceneObject(
            "wall_left",
            box((-ROOM_X - WALL / 2, yc, zc), (WALL, height, depth), texture_scale=0.6),
            MaterialSpec("diffuse", texture=_spec_texture(tex.brick, seed)),
        ),
    ]
    # Right wall (x = +ROOM_X) with two windows: y in [-1.1, 0.1], z in [3.8, 4.8] and [5.1, 5.8].
    win_top, win_bottom = -1.1, 0.1
    xr = ROOM_X + WALL / 2
    pieces = [
        box((xr, (win_bottom + FLOOR_Y) / 2, zc), (WALL, FLOOR_Y - win_bottom, depth), texture_scale=1.0),
        box((xr, (CEILING_Y + win_top) / 2, zc), (WALL, win_top - CEILING_Y, depth), texture_scale=1.0),
    ]
    for z0, z1 in ((FRONT_Z - WALL, 3.8), (4.8, 5.1), (5.8, BACK_Z + WALL)):
        pieces.append(box((xr, (win_top + win_bottom) / 2, (z0 + z1) / 2), (WALL, win_bottom - win_top, z1 - z0), texture_scale=1.0))
    objects.append(SceneObject("wall_right", MeshData.concatenate(pieces), plaster_right))
    # Back wall (z = BACK_Z) with one window: x in [1.25, 1.85], y in [-1.25, -0.25].
    wx0, wx1, wy0, wy1 = 1.25, 1.85, -1.25, -0.25
    zb = BACK_Z + WALL / 2
    xl, xr_ = -ROOM_X - WALL, ROOM_X + WALL
    pieces = [
        box(((xl + wx0) / 2, yc, zb), (wx0 - xl, height, WALL), texture_scale=1.0),
        box(((wx1 + xr_) / 2, yc, zb), (xr_ - wx1, height, WALL), texture_scale=1.0),
        box(((wx0 + wx1) / 2, (CEILING_Y + wy0) / 2, zb), (wx1 - wx0, wy0 - CEILING_Y, WALL), texture_scale=1.0),
        box(((wx0 + wx1) / 2, (wy1 + FLOOR_Y) / 2, zb), (wx1 - wx0, FLOOR_Y - wy1, WALL), texture_scale=1.0),
    ]
    objects.append(SceneObject("wall_back", MeshData.concatenate(pieces), plaster_back))
    mullion = MeshData.concatenate(
        [
            box(((wx0 + wx1) / 2, (wy0 + wy1) / 2, zb), (0.03, wy1 - wy0, 0.06)),
            box(((wx0 + wx1) / 2, (wy0 + wy1) / 2, zb), (wx1 - wx0, 0.03, 0.06)),
        ]
    )
    objects.append(SceneObject("window_mullion", mullion, MaterialSpec("metal", (0.8, 0.8, 0.82), 1.0, 0.3)))
    objects.append(
        SceneObject(
            "blackboard",
            box((-0.2, -0.45, BACK_Z - 0.02), (2.2, 1.0, 0.04), texture_scale=2.2),
            MaterialSpec("diffuse", texture=_spec_texture(tex.blackboard, seed)),
        )
    )
    objects.append(
        SceneObject(
            "pillar",
            box((-1.55, yc, 2.6), (0.3, height, 0.3), texture_scale=1.0),
            MaterialSpec("diffuse", texture=_spec_texture(tex.plaster, seed, tint=(0.78, 0.74, 0.70))),
        )
    )
    for i, x in enumerate((-1.0, 1.0)):
        for j, z in enumerate((2.2, 4.5)):
            objects.append(
                SceneObject(
                    f"ceiling_lamp_{i}_{j}",
                    box((x, CEILING_Y + 0.015, z), (0.9, 0.03, 0.25)),
                    MaterialSpec("emissive", (1.0, 1.0, 1.0), emissive=(1.0, 0.98, 0.92)),
                )
            )
    return objects


def _furniture(seed: int) -> list[SceneObject]:
    """Student desks with glossy tops and metal legs, chairs, the teacher's desk."""
    rng = np.random.default_rng([int(seed), 7])
    objects = []
    desk_legs, chair_legs = [], []
    top_y = FLOOR_Y - 0.74
    for r, z in enumerate((2.0, 3.1, 4.2)):
        for c, x in enumerate((-1.2, 0.0, 1.2)):
            wood_tint = tuple(float(v) for v in np.array([0.62, 0.42, 0.26]) * rng.uniform(0.85, 1.1))
            objects.append(
                SceneObject(
                    f"desk_top_{r}_{c}",
                    box((x, top_y - 0.02, z), (0.9, 0.04, 0.55), texture_scale=0.9),
                    MaterialSpec("glossy", roughness=0.3, texture=_spec_texture(tex.wood, seed, tint=wood_tint)),
                )
            )
            for dx in (-0.4, 0.4):
                for dz in (-0.23, 0.23):
                    desk_legs.append(box((x + dx, (top_y + FLOOR_Y) / 2, z + dz), (0.03, FLOOR_Y - top_y, 0.03)))
            # Chair on the camera side of the desk, its back towards the cameras.
            cz = z - 0.5
            seat_y = FLOOR_Y - 0.45
            fabric_tint = tuple(float(v) for v in rng.uniform(0.2, 0.65, size=3))
            chair = MeshData.concatenate(
                [
                    box((x, seat_y - 0.015, cz), (0.42, 0.03, 0.4), texture_scale=0.5),
                    box((x, seat_y - 0.21, cz - 0.2), (0.42, 0.36, 0.025), texture_scale=0.5),
                ]
            )
            objects.append(
                SceneObject(
                    f"chair_{r}_{c}", chair, MaterialSpec("diffuse", texture=_spec_texture(tex.fabric, seed, tint=fabric_tint))
                )
            )
            for dx in (-0.19, 0.19):
                for dz in (-0.18, 0.18):
                    chair_legs.append(box((x + dx, (seat_y + FLOOR_Y) / 2, cz + dz), (0.022, FLOOR_Y - seat_y, 0.022)))
    # Teacher's desk near the blackboard.
    teacher_top = FLOOR_Y - 0.78
    objects.append(
        SceneObject(
            "teacher_desk",
            MeshData.concatenate(
                [
                    box((-0.4, teacher_top - 0.025, 5.25), (1.5, 0.05, 0.7), texture_scale=1.5),
                    box((-0.4, (teacher_top + FLOOR_Y) / 2, 5.55), (1.4, FLOOR_Y - teacher_top - 0.05, 0.04), texture_scale=1.5),
                ]
            ),
            MaterialSpec("glossy", roughness=0.3, texture=_spec_texture(tex.wood, seed, tint=(0.40, 0.26, 0.16))),
        )
    )
    for dx in (-1.1, 0.3):
        desk_legs.append(box((dx, (teacher_top + FLOOR_Y) / 2, 5.0), (0.04, FLOOR_Y - teacher_top, 0.04)))
    objects.append(SceneObject("desk_legs", MeshData.concatenate(desk_legs), MaterialSpec("metal", (0.85, 0.85, 0.88), 1.0, 0.2)))
    objects.append(SceneObject("chair_legs", MeshData.concatenate(chair_legs), MaterialSpec("metal", (0.7, 0.7, 0.72), 1.0, 0.3)))
    # Desk lamp body on the teacher's desk (the light itself is a point light just below its shade).
    pole_bottom, pole_top = teacher_top - 0.02, _DESK_LAMP[1] - 0.06
    objects.append(
        SceneObject(
            "desk_lamp",
            MeshData.concatenate(
                [
                    cylinder((_DESK_LAMP[0], teacher_top - 0.01, _DESK_LAMP[2]), 0.07, 0.02, axis=1),
                    cylinder((_DESK_LAMP[0], (pole_bottom + pole_top) / 2, _DESK_LAMP[2] + 0.02), 0.012, pole_bottom - pole_top, axis=1),
                    cylinder((_DESK_LAMP[0], pole_top, _DESK_LAMP[2] + 0.02), 0.06, 0.04, axis=1),
                ]
            ),
            MaterialSpec("metal", (0.55, 0.55, 0.58), 1.0, 0.35),
        )
    )
    return objects


def _moving_props(seed: int) -> list[SceneObject]:
    """The globe on the teacher's desk and the colour disk on its stand (both animated)."""
    teacher_top = FLOOR_Y - 0.78
    globe_r = 0.2
    globe_centre = np.array([-0.45, teacher_top - 0.12 - globe_r, 5.15])

    def globe_motion(t: float) -> np.ndarray:
        dx = GLOBE_AMPLITUDE_M * np.sin(2 * np.pi * t / GLOBE_PERIOD_S)
        return _translation(globe_centre + [dx, 0.0, 0.0]) @ _rot_y(GLOBE_SPIN_RAD_PER_S * t)

    def stand_motion(t: float) -> np.ndarray:
        dx = GLOBE_AMPLITUDE_M * np.sin(2 * np.pi * t / GLOBE_PERIOD_S)
        return _translation(globe_centre + [dx, 0.0, 0.0])

    stand = MeshData.concatenate(
        [
            cylinder((0, globe_r + 0.11, 0), 0.09, 0.02, axis=1),
            cylinder((0, globe_r + 0.05, 0), 0.015, 0.1, axis=1),
        ]
    )
    disk_centre = np.array([1.15, -0.45, 3.6])
    disk_r = 0.35

    def disk_motion(t: float) -> np.ndarray:
        return _translation(disk_centre) @ _rot_z(2 * np.pi * DISK_REV_PER_S * t)

    disk_pole_len = FLOOR_Y - disk_centre[1] - disk_r
    return [
        SceneObject(
            "globe",
            sphere((0, 0, 0), globe_r, segments=64, rings=32),
            MaterialSpec("glossy", roughness=0.35, texture=_spec_texture(tex.globe, seed)),
            globe_motion,
        ),
        SceneObject("globe_stand", stand, MaterialSpec("metal", (0.83, 0.69, 0.22), 1.0, 0.2), stand_motion),
        SceneObject(
            "color_disk",
            cylinder((0, 0, 0), disk_r, 0.02, axis=2, segments=96),
            MaterialSpec("diffuse", texture=_spec_texture(tex.sector_disk, seed)),
            disk_motion,
        ),
        SceneObject(
            "disk_stand",
            MeshData.concatenate(
                [
                    cylinder((disk_centre[0], FLOOR_Y - disk_pole_len / 2, disk_centre[2] + 0.03), 0.015, disk_pole_len, axis=1),
                    cylinder((disk_centre[0], FLOOR_Y - 0.01, disk_centre[2] + 0.03), 0.15, 0.02, axis=1),
                ]
            ),
            MaterialSpec("metal", (0.6, 0.6, 0.62), 1.0, 0.25),
        ),
    ]


def _occluders_and_glints() -> list[SceneObject]:
    """Near occluders (a vertical pole, a horizontal rail), chrome glint tiles, indicator LEDs."""
    objects = [
        SceneObject(
            "vertical_pole",
            box((0.32, (FLOOR_Y + CEILING_Y) / 2, 0.9), (0.045, FLOOR_Y - CEILING_Y, 0.045)),
            MaterialSpec("diffuse", (0.75, 0.22, 0.16)),
        ),
        SceneObject(
            "horizontal_rail",
            cylinder((-0.6, -0.18, 1.0), 0.018, 2.8, axis=0),
            MaterialSpec("metal", (0.9, 0.9, 0.92), 1.0, 0.2),
        ),
    ]
    for i, (centre, light, target) in enumerate(_GLINTS):
        to_light = light - centre
        to_camera = target - centre
        normal = to_light / np.linalg.norm(to_light) + to_camera / np.linalg.norm(to_camera)
        tile = box((0, 0, 0), (GLINT_SIZE, GLINT_SIZE, 0.003)).transformed(_translation(centre) @ _facing(normal / np.linalg.norm(normal)))
        objects.append(SceneObject(f"glint_{i}", tile, MaterialSpec("metal", (GLINT_REFLECTANCE,) * 3, 1.0, GLINT_ROUGHNESS)))
    leds = (((1.7, -0.05, BACK_Z - 0.02), (1.0, 0.1, 0.05)), ((-ROOM_X + 0.02, -0.3, 4.8), (0.1, 1.0, 0.2)))
    for i, (centre, colour) in enumerate(leds):
        objects.append(SceneObject(f"led_{i}", sphere(centre, 0.02, segments=16, rings=8), MaterialSpec("emissive", colour, emissive=colour)))
    return objects


def _lights() -> list[Light]:
    lights = [
Light("point", (1.0, 0.97, 0.9), 3.5, position=tuple(p)) for p in _CEILING_LIGHTS]
    lights.append(Light("point", (1.0, 0.9, 0.75), 6.0, position=tuple(_DESK_LAMP)))
    lights.append(Light("directional", (1.0, 0.97, 0.92), 3.0, direction=(-0.05, 0.18, -0.98)))
    return lights


def classroom_scene(seed: int = 0) -> Scene:
    """The classroom-like scene (see the module docstring); the seed changes textures and chair colours."""
    objects = _wall_panels(seed) + _furniture(seed) + _moving_props(seed) + _occluders_and_glints()
    return Scene(
        name=f"classroom(seed={seed})",
        objects=objects,
        lights=_lights(),
        ambient=0.25,
        background=(0.62, 0.76, 0.92),
    )
