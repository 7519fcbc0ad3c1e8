"""The render's path table: which member of the splat kernel family draws which froxels, for which target and field.

A renderer sorts a field's froxels once into lists (:data:`FROXEL_LISTS`: froxels of several rays, of one ray, and
the one-ray froxels of a synthetic and of a real ray). For every list :func:`splat_paths` picks the first row of
:data:`SPLAT_PATHS` whose mode and conditions hold for the render; a list without a row is drawn by another one's row
(froxel mode draws every one-ray froxel alike; ray mode splits them). The conditions:

``fast``     ``Renderer.fast_paths`` on (the shortcuts that give the plain path's images bit for bit);
``plain``    ``Renderer.fast_paths`` off (the general kernels only: the reference the fast paths are tested against);
``grouped``  a target in the array plane, a field whose multi-ray froxels hold no synthetic ray and ≤ 128 cameras
             (``kernels/splat_groups.py``: candidates ranked by camera group);
``affine``   the target's projection has third row (0, 0, 1, 0) (in the array plane, facing +z: every capture
             camera): the lean kernels compiled without the projective path.

The kernels are one family (``kernels/splat.py``, ``splat_fast.py``, ``splat_groups.py``) built from the shared
pieces of ``kernels/splat_pieces.py`` (a ray's point and colour, a splat's projection, the draw of a splat, a froxel, a
group's rays, the fallback layer) and ``kernels/project.py`` (footprint, z-test, weight, blend, accumulate); the lean variants are compile-time
specialisations of one factory (``splat_fast.one_ray_kernel``, keys per variant). Before the table's splats, a target
that is a capture camera with rays enough to cover it draws them first (``own rays``, fast only); after them the resolve
(``splat_resolve.resolve_kernel``, specialised for the soft pass). ``mode="points"`` has its own two kernels
(``splat_points.zbuffer_points_kernel``: affine or not).
"""

from __future__ import annotations

import dataclasses
import functools

import warp as wp

from ..kernels import splat as splat_kernels
from ..kernels import splat_fast as fast_kernels
from ..kernels import splat_groups as group_kernels
from ..kernels import splat_points as point_kernels
from ..kernels import splat_resolve as resolve_kernels

__all__ = ["FALLBACK_WEIGHT", "FROXEL_LISTS", "ONE_RAY_CHUNK", "POINT_CHUNK", "SPLAT_PATHS", "SplatKernels",
           "SplatPath", "chunk_launches", "keys_are_rays", "splat_paths"]

#: The renderer's froxel lists, in drawing order (``Renderer``'s lists have this order).
FROXEL_LISTS = ("multi-ray", "one-ray", "one-ray synthetic", "one-ray real")
#: Weight factor of rays drawn only where none of the target's nearest cameras sees a froxel.
FALLBACK_WEIGHT = 1e-3
#: One-ray froxels per thread of the lean (chunked) splat kernels on the CPU (CUDA: one).
ONE_RAY_CHUNK = 1024
#: Froxels (and pixels) per thread of the points kernels on the CPU (CUDA: one).
POINT_CHUNK = 4096


@dataclasses.dataclass(frozen=True)
class SplatPath:
    """One row of the path table."""

    froxels: str  #: the froxel list it draws (:data:`FROXEL_LISTS`)
    mode: str  #: ``"rays"``, ``"froxels"`` or ``"any"``
    when: frozenset[str]  #: conditions that must all hold (module docstring)
    kernel: str  #: the family member (an attribute of :class:`SplatKernels`)
    chunked: bool  #: lean: chunks of froxels per thread, the pass compiled in; else one thread a froxel
    inputs: str  #: the kernel's extra inputs: ``""``, ``"camera order"`` or ``"groups"``
    what: str  #: what it draws


def _row(froxels, mode, when, kernel, chunked, inputs, what) -> SplatPath:
    return SplatPath(froxels, mode, frozenset(when), kernel, chunked, inputs, what)


#: The path table (rows tried in order per froxel list; the first that holds draws the list).
SPLAT_PATHS = (
    _row("multi-ray", "rays", ("fast", "grouped"), "rays_grouped", False, "groups",
         "the target's weighted cameras' rays found through each froxel's camera mask, then its fallback layer"),
    _row("multi-ray", "froxels", ("fast", "grouped"), "froxels_grouped", False, "groups",
         "one splat a froxel from its five candidates of lowest camera rank"),
    _row("multi-ray", "any", (), "general", False, "camera order",
         "candidates ranked per froxel from its rays (any target; froxels holding synthetic rays)"),
    _row("one-ray", "froxels", ("fast",), "one_ray", True, "",
         "a cell splat of weight 1 a froxel, keys carrying ray ids where no multi-ray froxel is drawn"),
    _row("one-ray", "any", ("plain",), "single", False, "", "the general one-ray kernel"),
    _row("one-ray synthetic", "rays", ("fast", "affine"), "one_ray_synthetic_affine", True, "",
         "cell splats of weight 1 compiled without the ray's camera, own rays and the projective path"),
    _row("one-ray synthetic", "rays", ("fast",), "one_ray", True, "", "cell splats of weight 1"),
    _row("one-ray real", "rays", ("fast",), "single", False, "",
         "the ray at its scene point with its pixel's footprint and its camera's weight (or as a fallback)"),
)


@functools.lru_cache(maxsize=None)
def splat_paths(mode: str, conditions: frozenset[str]) -> tuple[SplatPath | None, ...]:
    """Per froxel list (:data:`FROXEL_LISTS`) the row of :data:`SPLAT_PATHS` that draws it in a render of ``mode``
    under ``conditions`` (``fast`` or ``plain``, ``grouped``, ``affine``), None where no row draws it."""
    out = []
    for froxels in FROXEL_LISTS:
        rows = [p for p in SPLAT_PATHS if p.froxels == froxels and p.mode in (mode, "any") and p.when <= conditions]
        out.append(rows[0] if rows else None)
    return tuple(out)


def keys_are_rays(mode: str, paths: tuple[SplatPath | None, ...], multi_drawn: bool) -> bool:
    """Whether the z-buffer keys' ids are ray indices (the resolve reads ray colours; no colour stored per froxel):
    always in ray mode; in froxel mode where every froxel drawn is a one-ray froxel of a lean kernel (the ray's index
    grows with the render slot, so ties break alike)."""
    one_ray = paths[FROXEL_LISTS.index("one-ray")]
    return mode == "rays" or (one_ray is not None and one_ray.chunked and not multi_drawn)


class SplatKernels:
    """The family's kernels specialised once for a field's ray colour type (a generic launch infers and hashes the
    argument types on every call): the table's splat kernels, the resolves, and the points kernels."""

    def __init__(self, ray_rgb_dtype):
        colors = {"ray_color": wp.array(dtype=ray_rgb_dtype)}
        self.general = wp.overload(splat_kernels.splat_froxels, colors)
        self.single = wp.overload(splat_kernels.splat_single_ray_froxels, colors)
        self.froxels_grouped = wp.overload(group_kernels.splat_froxels_grouped, colors)
        self.rays_grouped = wp.overload(group_kernels.splat_rays_grouped, colors)
        one_ray = {key: wp.overload(k, colors) for key, k in fast_kernels.ONE_RAY_KERNELS.items()}
        #: chunked kernels per pass: (pass 0, pass 1)
        self.one_ray = (one_ray[(0, 0, 0)], one_ray[(1, 0, 0)])
        self.one_ray_synthetic_affine = (one_ray[(0, 1, 1)], one_ray[(1, 1, 1)])
        #: the resolve without (0) and with (1) the soft pass
        self.resolve = tuple(wp.overload(resolve_kernels.RESOLVE_KERNELS[soft], colors) for soft in (0, 1))
        self.point_colors = wp.overload(point_kernels.point_colors, colors)
        #: mode "points": (resolve, fill) of the froxels' mean colours [0] or, in a field of one-ray froxels, of the
        #: ray colours [1]
        self.points_resolve = [tuple(wp.overload(k, {"point_color": c}) for k in (point_kernels.resolve_points,
                                                                                 point_kernels.fill_points))
                               for c in (wp.array(dtype=wp.vec3), colors["ray_color"])]
        #: mode "points": the z-buffer kernel of any target [0] and of an affine one [1]
        self.points_zbuffer = point_kernels.ZBUFFER_POINTS

    def splat(self, path: SplatPath, pass_index: int):
        """The kernel of ``path`` for pass ``pass_index`` (0: z-buffer, 1: soft sums)."""
        kernel = getattr(self, path.kernel)
        return kernel[pass_index] if path.chunked else kernel


def chunk_launches(lo: int, hi: int, chunk: int) -> tuple[tuple[int, int, int], ...]:
    """The launches ``(first, threads, size)`` of a chunked kernel over the entries ``[lo, hi)``: whole chunks of
    ``chunk`` entries per thread, then the rest in one thread (CUDA: ``chunk`` 1, one entry per thread)."""
    full = (hi - lo) // chunk
    return tuple(c for c in ((lo, full, chunk), (lo + full * chunk, 1, hi - lo - full * chunk)) if c[1] and c[2])
