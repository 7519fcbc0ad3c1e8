"""View synthesis from a :class:`~froxwarp.field.FroxelField` by splatting (paper section 2).

A view is rendered by selecting the froxels of the requested time window, projecting their rays onto
the target's sensor and resolving visibility with a deterministic z-buffer, all in Warp kernels
(:mod:`froxwarp.kernels.splat`, :mod:`froxwarp.kernels.project`). Works for any pinhole target: the
capture cameras themselves, novel positions in and outside the array plane, other orientations,
intrinsics and resolutions. CPU and CUDA give the same images (integer atomics only).

Stages (``RenderResult.timings`` when ``time_stages=True``):

``select``   time window → contiguous froxel range (keys are sorted time-major; cached per window).
``clear``    reset the z-buffer (and the soft-blend accumulator).
``splat``    one thread per froxel: choose the rays to show, project them, ``atomic_min`` packed
             (flags | depth | id) keys over each footprint.
``soft``     soft depth test: the same kernel again; every splat within ``soft_depth`` depth slices of a
             pixel's front surface adds its colour with a tent weight (int64 fixed point, deterministic).
``resolve``  key → colour, planar depth, coverage mask.
``holes``    optional background-biased disocclusion filling (mask value 2).

Design decisions (see also the kernel docstrings):

* **Modes.** ``mode="rays"`` (default, quality): every ray of the chosen cameras is its own splat at
  its exact scene point (recorded pixel and depth, back-projected), weighted by its camera's
  unstructured-lumigraph weight for the target (the K = ``blend`` capture cameras nearest to where the
  target ray crosses the array plane); with the soft depth test this is a proper reconstruction filter
  (linear interpolation between samples). Froxels that none of these cameras sees (disocclusions) draw
  their own nearest cameras' rays as a *fallback* layer that only shows where the weighted cameras leave
  a hole — the froxels know what the nearest views miss. ``mode="froxels"`` (fast, the paper's scheme):
  one splat per froxel at the weighted mean of its K nearest cameras' scene points with their weighted
  mean colour (view-dependent); with the same soft depth test by default (measured on the glossy planes of
  ``tests/test_render_floors.py``: leave-one-out 31.7 dB soft vs 30.4 dB with ``soft_depth=None``, the paper's
  hard z-buffer — one splat pass instead of two, the faster choice).
* **Points** (``mode="points"``, the fastest preview, :mod:`froxwarp.kernels.splat_points`): each froxel is one
  point, its ray centroid with the mean colour of its rays (one-ray froxels: their ray's colour), drawn to the one
  target pixel nearest its projection under a hard z-buffer (nearest wins, ties to the lower froxel id); an empty
  pixel then takes the front-most of its drawn 3 × 3 neighbours (mask 2; ``Renderer.point_fill``). No footprint,
  no soft depth test, no camera weights, no own rays: on the HCI-style 9×9 × 512² scene's one-ray field about a
  third of froxel mode's time at nearly its SSIM (docs/DEVELOPING.md). Time windows as the other modes.
* **Geometry.** Points live in reference coordinates ``(u_ref, v_ref, w = 1/z)``; one 3×4 matrix maps
  the homogeneous ``(u_ref, v_ref, 1, w)`` to the target's pixel, so background froxels (w = 0) project
  as directions with no ``inf`` arithmetic.
* **Half-pixel convention.** Pixel centres are integers; a splat of half-size r at c covers the pixels p
  with c − r ≤ p < c + r. A real ray projected into its own camera lands exactly on its pixel centre. A
  reduced froxel (synthetic rays only) sits at its ray centroid (``anchor="centroid"``, default) or its
  lateral cell centre (``anchor="cell"``, reference pixel ``(i, j)·s_lat``; cells are centred on reference
  pixel centres) at the centroid's inverse depth; with ``anchor="cell"`` a fronto-parallel surface at an
  original camera shows, at every pixel, exactly the colour of that pixel's froxel.
* **Footprint.** The projected lateral cell (froxel mode, synthetic rays) or capture pixel (ray mode),
  never smaller than one target pixel: a closer or higher-resolution target gets larger splats, not holes.
  A ``footprint_margin`` ring (default ½ pixel) around it fills sampling cracks at lower priority than
  any footprint proper, so it never fattens silhouettes.
* **Own rays.** When the target coincides with capture camera ``c`` (same pose, intrinsics and size),
  ``c``'s recorded rays are written to their own pixels with priority over every splat (``own_rays``):
  the camera's measurement of its pixel is the ground truth, so a full field's round trip (the
  back-transform to the two-plane parameterisation, :func:`to_lightfield`) is exact.
* **Time (5D).** ``time`` is in frames of the recording (a window of a streamed video starts at its
  ``first_frame``); the selected slice is ``t = floor((time − first_frame) · n_sub)``. With
  ``hold=True`` (default) the window is the last ``n_sub`` slices ending at ``t`` (clamped to the
  recording), i.e. every camera group's *latest* capture at or before ``time`` (before a group's first
  trigger: its first capture) — sample-and-hold for the columns that did not trigger at that sub-frame.
  ``hold="latest"`` (default) renders slice ``t`` first and lets the held slices fill only the pixels it
  leaves uncovered: a moving object is drawn where the latest cameras saw it, without the trail of the
  groups' older positions. ``hold=True`` draws the whole held window alike; ``hold=False`` renders slice
  ``t`` alone (only the cameras that triggered then). Synchronous capture (one slice per frame): all equal.
  A 5D-reduced field's window layer (points static over the window, stored once:
  :func:`froxwarp.temporal_reduction.reduce_temporal`) is drawn at every time.

The package, in the order of the data flow (each module imports only the ones before it):

``result``     :class:`RenderResult`, the mask values, the projection and colour views every stage shares.
``paths``      the path table: which member of the splat kernel family draws which froxels of which field for
               which target (:data:`~froxwarp.rendering.paths.SPLAT_PATHS`), and the kernels specialised for a
               field's colour type (:class:`~froxwarp.rendering.paths.SplatKernels`).
``tables``     a field's tables made once per renderer: froxel lists, own-ray lists, camera groups and ranking.
``buffers``    a renderer's scratch: z-buffer, soft sums, froxel colours, pooled output images.
``points``     ``mode="points"``.
``renderer``   :class:`Renderer`: time windows, the target's view, the splat passes the table names, the resolve.
``views``      :func:`render`, :func:`render_views`, :func:`to_lightfield`, :func:`capture_time`.
"""

from .paths import FALLBACK_WEIGHT, SPLAT_PATHS, SplatPath, splat_paths
from .renderer import Renderer
from .result import FILLED, HOLE, MODES, SPLATTED, RenderResult, color_rows, homogeneous_projection, ulr_weights
from .views import capture_time, render, render_views, to_lightfield

__all__ = [
    "FALLBACK_WEIGHT",
    "FILLED",
    "HOLE",
    "MODES",
    "SPLATTED",
    "SPLAT_PATHS",
    "RenderResult",
    "Renderer",
    "SplatPath",
    "capture_time",
    "color_rows",
    "homogeneous_projection",
    "render",
    "render_views",
    "splat_paths",
    "to_lightfield",
    "ulr_weights",
]
