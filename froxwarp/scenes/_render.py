"""Rendering :class:`~froxwarp.scenes.Scene` objects for camera arrays with pyrender (EGL, no MSAA).

Facts this module relies on (see ``shared/NOTES-fixtures.md``):

* pyrender always renders with 4× MSAA, which mixes two surfaces' colours at edges while the depth is
  one sample's; :func:`disable_msaa` patches the multisample storage call to 0 samples.
* pyrender poses are OpenGL camera-to-world (looks down −z, +y up): ``T_wc_cv @ diag(1, −1, −1, 1)``;
  ``IntrinsicsCamera`` takes the OpenCV principal point plus half a pixel.
* Depth is planar z in metres; pyrender returns 0 for background, converted here to ``inf``.
* Colour output is 8-bit sRGB-like (pyrender encodes ``linear ** (1/2.2)``).
"""

from __future__ import annotations

import os
import weakref
from collections.abc import Sequence

os.environ.setdefault("PYOPENGL_PLATFORM", "egl")
os.environ.setdefault("PYGLET_HEADLESS", "true")

import numpy as np  # noqa: E402
import pyrender  # noqa: E402
import pyrender.renderer  # noqa: E402
from tqdm.auto import tqdm  # noqa: E402

from ..cameras import Camera, CameraArray  # noqa: E402
from ._scene import Scene  # noqa: E402

__all__ = ["ImageTooLarge", "ViewRenderer", "disable_msaa", "msaa_disabled", "opengl_pose", "render_scene"]

#: Near and far clip planes in metres. Depth quantisation error is ~z²·2⁻²⁴/znear (6 µm at 6 m).
ZNEAR = 0.1
ZFAR = 100.0
#: pyrender's output encoding: display = linear ** (1 / GAMMA).
GAMMA = 2.2
_CV_TO_GL = np.diag([1.0, -1.0, -1.0, 1.0])


def disable_msaa() -> None:
    """Make pyrender allocate single-sample framebuffers (idempotent; affects renderers made afterwards).

    The patched function keeps pyrender's own as its ``original`` attribute.
    """
    current = pyrender.renderer.glRenderbufferStorageMultisample
    if getattr(current, "_froxwarp_no_msaa", False):
        return

    def storage_without_msaa(target, samples, internalformat, width, height):
        return current(target, 0, internalformat, width, height)

    storage_without_msaa._froxwarp_no_msaa = True
    storage_without_msaa.original = current
    pyrender.renderer.glRenderbufferStorageMultisample = storage_without_msaa


def msaa_disabled() -> bool:
    """True when :func:`disable_msaa` is in effect."""
    return bool(getattr(pyrender.renderer.glRenderbufferStorageMultisample, "_froxwarp_no_msaa", False))


def opengl_pose(camera: Camera) -> np.ndarray:
    """pyrender (OpenGL) camera-to-world pose of an OpenCV camera."""
    pose = np.eye(4)
    pose[:3, :3] = camera.rotation
    pose[:3, 3] = camera.position
    return pose @ _CV_TO_GL


def _light_pose(position, direction) -> np.ndarray:
    """Pose whose translation is ``position`` and whose −z axis points along ``direction``."""
    pose = np.eye(4)
    pose[:3, 3] = position
    z = -np.asarray(direction, dtype=np.float64)
    z /= np.linalg.norm(z)
    helper = np.array([0.0, 1.0, 0.0]) if abs(z[1]) < 0.9 else np.array([1.0, 0.0, 0.0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    pose[:3, :3] = np.stack([x, np.cross(z, x), z], axis=1)
    return pose


class ViewRenderer:
    """One offscreen EGL renderer, reused for many views of pyrender scenes of one image size.

    Args:
        width, height: image size in pixels.

    MSAA is disabled before the renderer is made. Use as a context manager, or call :meth:`close`.
    """

    def __init__(self, width: int, height: int):
        disable_msaa()
        self.width, self.height = int(width), int(height)
        self._renderer = pyrender.OffscreenRenderer(self.width, self.height)
        limit = _max_image_side()
        if limit and max(self.width, self.height) > limit:
            self.close()
            raise ImageTooLarge(f"images of {self.width}x{self.height} px exceed this OpenGL's limit of {limit} px per "
                             "side (GL_MAX_RENDERBUFFER_SIZE); render smaller views (width, height x supersample)")
        self._camera_nodes: weakref.WeakKeyDictionary[pyrender.Scene, pyrender.Node] = weakref.WeakKeyDictionary()

    def render(
        self,
        scene: pyrender.Scene,
        camera: Camera,
        *,
        flags: int = pyrender.RenderFlags.NONE,
        seg_node_map: dict | None = None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Render one view.

        Args:
            scene: the pyrender scene (a camera node of this renderer is added to it on first use, then
                reused and made the scene's main camera).
            camera: the OpenCV camera; its image size must be the renderer's.
            flags: extra ``pyrender.RenderFlags`` (``OFFSCREEN`` is always added).
            seg_node_map: node → RGB (0–255 ints) for ``RenderFlags.SEG``.

        Returns:
            colour (H, W, 3) uint8 (a contiguous copy) and planar depth (H, W) float32 in metres,
            ``inf`` where nothing was hit.
        """
        if (camera.width, camera.height) != (self.width, self.height):
            raise ValueError(
                f"camera is {camera.width}x{camera.height} but the renderer is {self.width}x{self.height}"
            )
        node = self._camera_nodes.get(scene)
        if node is None:
            node = scene.add(pyrender.IntrinsicsCamera(1.0, 1.0, 0.0, 0.0, znear=ZNEAR, zfar=ZFAR))
            self._camera_nodes[scene] = node
        scene.main_camera_node = node
        cam = node.camera
        cam.fx, cam.fy = camera.fx, camera.fy
        cam.cx, cam.cy = camera.cx + 0.5, camera.cy + 0.5
        scene.set_pose(node, opengl_pose(camera))
        color, depth = self._renderer.render(scene, flags | pyrender.RenderFlags.OFFSCREEN, seg_node_map=seg_node_map)
        depth = np.where(depth > 0, depth, np.inf).astype(np.float32)
        return np.ascontiguousarray(color), depth

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.delete()
            self._renderer = None

    def __enter__(self) -> ViewRenderer:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


class ImageTooLarge(ValueError):
    """The views are larger than the OpenGL implementation renders offscreen."""


def _max_image_side() -> int | None:
    """GL_MAX_RENDERBUFFER_SIZE of the current OpenGL context (16384 on Mesa llvmpipe), None if unknown."""
    try:
        from OpenGL import GL

        return int(GL.glGetIntegerv(GL.GL_MAX_RENDERBUFFER_SIZE))
    except Exception:  # noqa: BLE001 - no context or an old driver: let the render itself report
        return None


class _PyrenderScene:
    """A :class:`Scene` instantiated in pyrender: one node per object (material id = index + 1)."""

    def __init__(self, scene: Scene):
        self.scene = scene
        self.pr = pyrender.Scene(bg_color=(*scene.background, 1.0), ambient_light=(scene.ambient,) * 3)
        self.nodes = []
        for obj in scene.objects:
            spec = obj.material
            material = pyrender.MetallicRoughnessMaterial(
                baseColorFactor=(*spec.base_color, 1.0),
                metallicFactor=spec.metallic,
                roughnessFactor=spec.roughness,
                emissiveFactor=spec.emissive,
                baseColorTexture=None if spec.texture is None else spec.texture(),
            )
            m = obj.mesh
            primitive = pyrender.Primitive(
                positions=m.positions, normals=m.normals, texcoord_0=m.uv, indices=m.faces, material=material
            )
            self.nodes.append(self.pr.add(pyrender.Mesh([primitive]), pose=obj.pose(0.0)))
        for light in scene.lights:
            if light.kind == "point":
                self.pr.add(pyrender.PointLight(color=light.color, intensity=light.intensity), pose=_light_pose(light.position, (0, 0, 1)))
            elif light.kind == "directional":
                self.pr.add(
                    pyrender.DirectionalLight(color=light.color, intensity=light.intensity),
                    pose=_light_pose((0, 0, 0), light.direction),
                )
            else:
                raise ValueError(f"unknown light kind {light.kind!r}")
        # Material id i + 1 encoded as 8-bit RGB: id = r + 256 g.
        self.seg_node_map = {node: ((i + 1) % 256, (i + 1) // 256, 0) for i, node in enumerate(self.nodes)}
        self._time = 0.0

    def set_time(self, time: float) -> None:
        """Move the animated objects to their poses at ``time`` seconds."""
        if self._time == time:
            return
        for obj, node in zip(self.scene.objects, self.nodes):
            if obj.motion is not None:
                self.pr.set_pose(node, obj.pose(time))
        self._time = time


def _reduce_supersampled(color, depth, ids, s: int):
    """Reduce an s×-supersampled view to pixels.

    Colour: box filter in linear light. Depth and material id: the median sample of each s×s block.
    For even s the two middle samples are combined only when they lie on the same object (harmonic
    mean, i.e. the mean inverse depth, which is exact at the pixel centre on a plane); otherwise the
    nearer one is taken. A silhouette pixel therefore gets one surface's depth and id, never a depth
    between two surfaces.
    """
    h, w = depth.shape[0] // s, depth.shape[1] // s
    lin = (color.astype(np.float32) / 255.0) ** GAMMA
    lin = lin.reshape(h, s, w, s, 3).mean(axis=(1, 3))
    out_color = np.clip(np.round(255.0 * lin ** (1.0 / GAMMA)), 0, 255).astype(np.uint8)
    blocks = depth.reshape(h, s, w, s).transpose(0, 2, 1, 3).reshape(h, w, s * s)
    id_blocks = ids.reshape(h, s, w, s).transpose(0, 2, 1, 3).reshape(h, w, s * s)
    order = np.argsort(blocks, axis=-1, kind="stable")
    n = s * s
    lo_idx, hi_idx = order[..., (n - 1) // 2 : (n - 1) // 2 + 1], order[..., n // 2 : n // 2 + 1]
    z_lo = np.take_along_axis(blocks, lo_idx, axis=-1)[..., 0].astype(np.float64)
    z_hi = np.take_along_axis(blocks, hi_idx, axis=-1)[..., 0].astype(np.float64)
    id_lo = np.take_along_axis(id_blocks, lo_idx, axis=-1)[..., 0]
    id_hi = np.take_along_axis(id_blocks, hi_idx, axis=-1)[..., 0]
    combine = (id_lo == id_hi) & np.isfinite(z_hi)
    with np.errstate(divide="ignore"):
        harmonic = 2.0 / (1.0 / z_lo + 1.0 / z_hi)
    out_depth = np.where(combine, harmonic, z_lo).astype(np.float32)
    return out_color, out_depth, id_lo


def _add_noise(color: np.ndarray, sigma: float, seed: int, frame: int, camera: int) -> np.ndarray:
    """Gaussian sensor noise of ``sigma`` (8-bit scale), deterministic per (seed, frame, camera), clipped."""
    rng = np.random.default_rng([int(seed), int(frame), int(camera), 0x5E45])
    noisy = color.astype(np.float32) + rng.normal(0.0, sigma, size=color.shape).astype(np.float32)
    return np.clip(np.round(noisy), 0, 255).astype(np.uint8)


def render_scene(
    scene: Scene,
    cameras: CameraArray,
    *,
    times: np.ndarray | None = None,
    supersample: int = 1,
    noise_sigma: float = 0.0,
    noise_seed: int = 0,
    progress: bool | None = None,
    first_frame: int = 0,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Render every (frame, camera) view of ``scene``.

    Args:
        scene: what to render.
        cameras: the camera array (one image size for all views).
        times: (T, N) capture time in seconds of each frame and camera (default: one frame at t = 0).
        supersample: render at this factor without MSAA and reduce (colour: box filter in linear
            light; depth and material id: median sample per block, see :func:`_reduce_supersampled`).
        noise_sigma: standard deviation of additive Gaussian sensor noise on the 8-bit scale (0 = none).
        noise_seed: seed of the noise (combined with frame and camera indices).
        first_frame: the recording frame of ``times[0]`` (seeds the noise of frame f as frame ``first_frame + f``).
        progress: show a tqdm bar (default: when there are more than 4 views).

    Returns:
        colour (T, N, H, W, 3) uint8, planar depth (T, N, H, W) float32 metres (``inf`` = background),
        material ids (T, N, H, W) uint16 (0 = background, object ``i`` = ``i + 1``).
    """
    s = int(supersample)
    if s < 1:
        raise ValueError(f"supersample must be a positive integer, got {supersample}")
    if noise_sigma < 0 or not np.isfinite(noise_sigma):
        raise ValueError(f"noise_sigma must be >= 0 (8-bit scale), got {noise_sigma}")
    n = len(cameras)
    times = np.zeros((1, n)) if times is None else np.asarray(times, dtype=np.float64)
    if times.ndim != 2 or times.shape[1] != n:
        raise ValueError(f"times must have shape (T, {n}), got {times.shape}")
    t_count, h, w = times.shape[0], cameras.height, cameras.width
    color = np.empty((t_count, n, h, w, 3), dtype=np.uint8)
    depth = np.empty((t_count, n, h, w), dtype=np.float32)
    ids = np.empty((t_count, n, h, w), dtype=np.uint16)
    pr_scene = _PyrenderScene(scene)
    views = [(f, c) for f in range(t_count) for c in range(n)]
    show = len(views) > 4 if progress is None else progress
    with ViewRenderer(w * s, h * s) as renderer:
        for f, c in tqdm(views, desc=f"rendering {scene.name}", unit="view", disable=not show, leave=False):
            cam = cameras[c] if s == 1 else cameras[c].scaled(s)
            pr_scene.set_time(float(times[f, c]))
            rgb, z = renderer.render(pr_scene.pr, cam)
            seg, _ = renderer.render(pr_scene.pr, cam, flags=pyrender.RenderFlags.SEG, seg_node_map=pr_scene.seg_node_map)
            mat = seg[..., 0].astype(np.uint16) + 256 * seg[..., 1].astype(np.uint16)
            if s > 1:
                rgb, z, mat = _reduce_supersampled(rgb, z, mat, s)
            if noise_sigma > 0:
                rgb = _add_noise(rgb, noise_sigma, noise_seed, first_frame + f, c)
            color[f, c], depth[f, c], ids[f, c] = rgb, z, mat
    return color, depth, ids


def render_camera(scene: Scene, camera: Camera, times: Sequence[float]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Render one camera (any pose and intrinsics) at each of ``times`` seconds: the ground truth of a novel
    view of an animation. Returns colour (T, H, W, 3) uint8, planar depth (T, H, W) float32 metres (``inf``:
    nothing hit) and material ids (T, H, W) uint16 (0 = background), as :func:`render_scene`."""
    count = len(times)
    color = np.empty((count, camera.height, camera.width, 3), dtype=np.uint8)
    depth = np.empty((count, camera.height, camera.width), dtype=np.float32)
    ids = np.empty((count, camera.height, camera.width), dtype=np.uint16)
    pr_scene = _PyrenderScene(scene)
    with ViewRenderer(camera.width, camera.height) as renderer:
        for a, t in enumerate(times):
            pr_scene.set_time(float(t))
            color[a], depth[a] = renderer.render(pr_scene.pr, camera)
            seg, _ = renderer.render(pr_scene.pr, camera, flags=pyrender.RenderFlags.SEG,
                                     seg_node_map=pr_scene.seg_node_map)
            ids[a] = seg[..., 0].astype(np.uint16) + 256 * seg[..., 1].astype(np.uint16)
    return color, depth, ids

