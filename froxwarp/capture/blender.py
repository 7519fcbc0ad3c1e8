"""Render a planar camera array in Blender and write a froxwarp capture folder.

Two ways to run it (standard library + ``bpy`` + ``mathutils`` only, and :mod:`froxwarp.capture.plan` beside it, so it runs
in Blender's bundled Python without froxwarp installed):

* inside Blender::

      blender -b scene.blend -P froxwarp/capture/blender.py -- --rows 4 --cols 4 --baseline 0.05 \\
          --hfov-deg 40 --width 320 --height 200 --frames 1-3 --trigger-offsets columns \\
          --samples 64 --object-index --out DIR

  (only the arguments after ``--`` are read);
* with the PyPI ``bpy`` module (``pip install bpy``)::

      from froxwarp.capture.blender import capture
      sidecar = capture("scene.blend", rows=4, cols=4, baseline=0.05, hfov_deg=40, out="DIR")

  or ``python -m froxwarp.capture.blender --scene scene.blend --rows 4 ...``.

Geometry (froxwarp conventions, see the README): the array's frame is OpenCV — x right, y down,
z forward — with the array centre at the origin and the array in the plane z = 0. Camera
``k = row · cols + col``; rows run top → bottom and columns left → right **in the cameras' image
orientation**, so camera (row, col) sits at ``((col − (cols−1)/2)·bx, (row − (rows−1)/2)·by, 0)`` metres.
Blender's camera frame looks down −Z with +Y up, so the OpenCV axes of a camera are Blender's
(+X, −Y, −Z): a froxwarp offset (x, y, 0) is the Blender world offset ``R · (x, −y, 0)`` where ``R`` is
the array's (Blender camera-to-world) rotation. All cameras share that rotation (parallel optical axes),
taken from a reference camera (the scene camera or ``--camera``) or aimed at ``--target`` from the
array centre (the reference camera's location or ``--center``).

Intrinsics: square pixels, focal length ``fx`` in pixels (``--fx``, ``--hfov-deg`` or the reference
camera's lens through its sensor fit), principal point at the image centre, ``((W−1)/2, (H−1)/2)`` with
pixel centres at integers — Blender samples pixel i over [i, i+1) of a raster whose optical axis is at
W/2, which is (W−1)/2 in froxwarp's integer-centre coordinates.

Per camera and frame one multilayer EXR (Blender 5 writes it as a multi-part file: ``ViewLayer.Combined``
R,G,B,A half, ``ViewLayer.Depth`` Z float = **planar** depth in Blender units (= metres; unit scale 1 is
required), background ≈ 1e10, ``ViewLayer.Object Index`` X when ``--object-index``), at
``frameFFFF/camKKK.exr``, then ``cameras.json`` (format ``froxwarp.capture`` version 1, see
docs/CAPTURE_FORMAT.md). Camera k of frame t is rendered at scene time t + trigger_offset_k frames.
"""

from __future__ import annotations

import json
import math
import os
import sys
import time
from collections.abc import Sequence

#: The Blender side; the planning functions (parse_frames, trigger_offsets, …) are froxwarp.capture.plan's,
#: imported here for the script's own use.
__all__ = ["capture", "main"]

try:  # as part of the froxwarp package
    from .plan import (
        BACKGROUND_M, FORMAT, SIDECAR, VERSION, CaptureError, array_offsets, array_world_positions,
        check_int, fx_from_blender, fx_from_hfov, lens_for_fx, parse_args, parse_frames, parse_vector, planned_views,
        parse_spacing, script_argv, trigger_offsets,
    )
except ImportError:  # run by Blender as a file (`blender -P blender.py`): plan.py lies beside it
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    from plan import (  # noqa: I001
        BACKGROUND_M, FORMAT, SIDECAR, VERSION, CaptureError, array_offsets, array_world_positions,
        check_int, fx_from_blender, fx_from_hfov, lens_for_fx, parse_args, parse_frames, parse_vector, planned_views,
        parse_spacing, script_argv, trigger_offsets,
    )

_pattern_offsets = trigger_offsets  # capture() has an argument of the same name

# ---------------------------------------------------------------------------------------------------
# Blender side
# ---------------------------------------------------------------------------------------------------
class _Settings:
    """Sets Blender properties and puts the old values back afterwards (in the order they were set)."""

    def __init__(self):
        self._old: list[tuple[object, str, object]] = []
        self._first: list[tuple[object, str, object]] = []

    def remember(self, owner, attr: str) -> None:
        """Record the current value without changing it; remembered values are restored last, in the
        order remembered (for coupled settings such as media_type → file_format → color_depth)."""
        self._first.append((owner, attr, getattr(owner, attr)))

    def set(self, owner, attr: str, value) -> None:
        old = getattr(owner, attr)  # scalars, enums, object references (no vector properties are set)
        self._old.append((owner, attr, old))
        setattr(owner, attr, value)

    def restore(self) -> None:
        remembered = {(id(o), a) for o, a, _ in self._first}
        for owner, attr, old in reversed(self._old):  # undo in reverse order
            try:
                setattr(owner, attr, old)
            except (AttributeError, TypeError, ValueError, ReferenceError) as exc:
                if (id(owner), attr) not in remembered:
                    print(f"froxwarp capture: warning: could not restore {attr}: {exc}", file=sys.stderr)
        for owner, attr, old in self._first:
            try:
                setattr(owner, attr, old)
            except (AttributeError, TypeError, ValueError, ReferenceError) as exc:
                print(f"froxwarp capture: warning: could not restore {attr}: {exc}", file=sys.stderr)
        self._old.clear()
        self._first.clear()


def _materials(scene) -> dict:
    """Object index → name(s) and kind (custom property ``froxwarp_kind`` on the object, else 'unknown')."""
    table: dict[str, dict] = {"0": {"name": "background", "kind": "background", "objects": []}}
    for obj in scene.objects:
        if obj.type not in {"MESH", "CURVE", "SURFACE", "META", "FONT", "VOLUME", "CURVES", "POINTCLOUD"}:
            continue
        if obj.hide_render:
            continue
        idx = str(int(obj.pass_index))
        if idx == "0":
            table["0"]["objects"].append(obj.name)
            continue
        kind = str(obj.get("froxwarp_kind", "unknown"))
        entry = table.setdefault(idx, {"name": obj.name, "kind": kind, "objects": []})
        entry["objects"].append(obj.name)
        if entry["kind"] != kind:
            entry["kind"] = "mixed"
    for entry in table.values():
        entry["objects"].sort()
    return dict(sorted(table.items(), key=lambda kv: int(kv[0])))


def _check_engine(scene, engine: str) -> None:
    """Raise CaptureError unless ``engine`` can be set (engines of add-ons are not in the RNA enum)."""
    old = scene.render.engine
    try:
        scene.render.engine = engine
    except TypeError:
        raise CaptureError(f"engine: {engine!r} is not a render engine of this Blender") from None
    finally:
        scene.render.engine = old


def capture(
    scene=None,
    *,
    rows: int,
    cols: int,
    baseline: float | Sequence[float],
    out: str | os.PathLike,
    fx: float | None = None,
    hfov_deg: float | None = None,
    width: int | None = None,
    height: int | None = None,
    frames: str | int | Sequence[int] | None = None,
    trigger_offsets: str | Sequence[float] | None = "sync",
    samples: int | None = None,
    engine: str = "CYCLES",
    device: str | None = None,
    overwrite: bool = False,
    object_index: bool = False,
    denoise: bool = False,
    color_depth: str = "16",
    target: str | None = None,
    center: Sequence[float] | None = None,
    camera: str | None = None,
    view_layer: str | None = None,
    seed: int = 0,
    quiet: bool = False,
) -> str:
    """Render a planar camera array into ``out`` and return the path of its ``cameras.json``.

    Args:
        scene: a ``bpy.types.Scene``, a path to a ``.blend`` file (opened, replacing the loaded file),
            or None for ``bpy.context.scene``.
        rows, cols: array size; camera k = row · cols + col, rows top → bottom, columns left → right in
            the image orientation.
        baseline: distance between neighbouring cameras in metres, one value or (x, y); written as the
            sidecar's ``cameras.spacing``.
        out: output folder (created); existing files in it are an error unless ``overwrite``.
        fx, hfov_deg: focal length in pixels or horizontal field of view in degrees (at most one);
            default: the reference camera's lens.
        width, height: image size in pixels (default: the scene's resolution × percentage).
        frames: Blender frame numbers (``"1-3"``, a list, an int); default: the current frame.
        trigger_offsets: ``sync``, ``columns``, ``rows``, ``checkerboard`` or rows · cols offsets in
            [0, 1) frames; camera k of frame t renders at scene time t + offset_k (Blender subframe).
        samples: render samples per pixel (Cycles ``samples`` / EEVEE ``taa_render_samples``).
        engine: render engine; ``CYCLES`` (default) writes planar depth in its Z pass.
        device: Cycles ``CPU`` or ``GPU`` (default: the scene's).
        object_index: also write the Object Index pass (``labels`` in the sidecar).
        denoise: denoise the colour (Cycles, OpenImageDenoise); otherwise denoising is switched off.
        color_depth: ``"16"`` (half) or ``"32"`` (float) colour; depth and index are always float.
        target: name of an object the array looks at (from the array centre, world +Z up).
        center: array centre in Blender world metres (default: the reference camera's location).
        camera: reference camera object name (default: the scene camera); its rotation orients the array
            unless ``target`` is given, and its lens gives ``fx`` unless ``fx``/``hfov_deg`` is given.
        view_layer: view layer to render (default: the first); others are switched off meanwhile.
        seed: Cycles seed of camera 0 of the first frame; view i (frame-major) uses ``seed + i`` so that
            noise is independent between cameras.
        quiet: no progress lines on stdout.

    Scene settings that were changed are restored and the array camera is removed afterwards.
    """
    rows = check_int(rows, "rows")
    cols = check_int(cols, "cols")
    n = rows * cols
    spacing = parse_spacing(baseline)
    offsets = _pattern_offsets(trigger_offsets, rows, cols)
    if fx is not None and hfov_deg is not None:
        raise CaptureError(f"fx={fx}, hfov_deg={hfov_deg}: give the focal length one way only")
    if fx is not None and (not math.isfinite(float(fx)) or fx <= 0):
        raise CaptureError(f"fx: must be a positive focal length in pixels, got {fx!r}")
    if samples is not None:
        check_int(samples, "samples")
    if color_depth not in ("16", "32"):
        raise CaptureError(f"color_depth: must be '16' or '32', got {color_depth!r}")
    if device not in (None, "CPU", "GPU"):
        raise CaptureError(f"device: must be CPU or GPU, got {device!r}")
    if center is not None:
        center = parse_vector(center, 3, "center")
    out = os.path.abspath(os.fspath(out))
    if width is not None:
        check_int(width, "width")
    if height is not None:
        check_int(height, "height")
    if hfov_deg is not None:
        fx_from_hfov(float(hfov_deg), 1)  # range check
    if frames is not None:
        frames = parse_frames(frames)

    import bpy  # only now: the checks above need no Blender
    from mathutils import Matrix, Vector


    if isinstance(scene, (str, os.PathLike)):
        path = os.fspath(scene)
        if not os.path.isfile(path):
            raise CaptureError(f"scene: {path!r} is not a file")
        bpy.ops.wm.open_mainfile(filepath=path)
        scene = bpy.context.scene
    elif scene is None:
        scene = bpy.context.scene
    if not isinstance(scene, bpy.types.Scene):
        raise CaptureError(f"scene: expected a bpy Scene, a .blend path or None, got {type(scene).__name__}")
    if abs(scene.unit_settings.scale_length - 1.0) > 1e-9:
        raise CaptureError(
            f"scene {scene.name!r}: unit scale is {scene.unit_settings.scale_length}; set it to 1 so Blender units are metres"
        )
    _check_engine(scene, engine)

    ref = None
    if camera is not None:
        ref = scene.objects.get(camera)
        if ref is None or ref.type != "CAMERA":
            raise CaptureError(f"camera: no camera object named {camera!r} in scene {scene.name!r}")
    elif scene.camera is not None and scene.camera.type == "CAMERA":
        ref = scene.camera
    if ref is None and center is None:
        raise CaptureError(f"scene {scene.name!r} has no camera: pass --camera, or --center (and --target)")
    if ref is None and target is None:
        raise CaptureError("no reference camera for the viewing direction: pass --target with --center")
    target_obj = None
    if target is not None:
        target_obj = scene.objects.get(target)
        if target_obj is None:
            raise CaptureError(f"target: no object named {target!r} in scene {scene.name!r}")
    if ref is not None and ref.data.type != "PERSP":
        raise CaptureError(f"camera {ref.name!r}: lens type {ref.data.type} is not perspective")

    r = scene.render
    W = check_int(width, "width") if width is not None else int(round(r.resolution_x * r.resolution_percentage / 100))
    H = check_int(height, "height") if height is not None else int(round(r.resolution_y * r.resolution_percentage / 100))
    if hfov_deg is not None:
        fx = fx_from_hfov(float(hfov_deg), W)
    elif fx is None:
        if ref is None:
            raise CaptureError("no reference camera to take the lens from: pass --fx or --hfov-deg")
        d = ref.data
        fx = fx_from_blender(d.lens, d.sensor_width, d.sensor_height, d.sensor_fit, W, H,
                             pixel_aspect_x=r.pixel_aspect_x, pixel_aspect_y=r.pixel_aspect_y)
    fx = float(fx)
    frames = [scene.frame_current] if frames is None else frames
    views = planned_views(out, frames, n, overwrite)
    layers = list(scene.view_layers)
    vl = layers[0] if view_layer is None else scene.view_layers.get(view_layer)
    if vl is None:
        raise CaptureError(f"view_layer: no view layer {view_layer!r}; the scene has {[v.name for v in layers]}")

    sensor_w = ref.data.sensor_width if ref is not None else 36.0
    cam_data = bpy.data.cameras.new("froxwarp_array")
    cam_data.type = "PERSP"
    cam_data.sensor_fit = "HORIZONTAL"
    cam_data.sensor_width = sensor_w
    cam_data.lens = lens_for_fx(fx, W, sensor_w)
    cam_data.shift_x = cam_data.shift_y = 0.0
    cam_data.dof.use_dof = False
    cam_data.clip_start = ref.data.clip_start if ref is not None else 0.01
    cam_data.clip_end = ref.data.clip_end if ref is not None else 1000.0
    cam_obj = bpy.data.objects.new("froxwarp_array", cam_data)
    scene.collection.objects.link(cam_obj)

    st = _Settings()
    frame0, subframe0 = scene.frame_current, scene.frame_subframe
    t_start = time.perf_counter()
    per_view: list[float] = []
    poses: list[list[list[list[float]]]] = []
    try:
        st.set(scene, "camera", cam_obj)
        st.set(r, "engine", engine)
        st.set(r, "resolution_x", W)
        st.set(r, "resolution_y", H)
        st.set(r, "resolution_percentage", 100)
        st.set(r, "pixel_aspect_x", 1.0)
        st.set(r, "pixel_aspect_y", 1.0)
        st.set(r, "use_border", False)
        st.set(r, "use_file_extension", True)
        st.set(r, "use_multiview", False)
        img = r.image_settings
        for attr in ("media_type", "file_format", "color_depth", "exr_codec"):  # restored in this order
            st.remember(img, attr)
        st.set(img, "media_type", "MULTI_LAYER_IMAGE")
        st.set(img, "file_format", "OPEN_EXR_MULTILAYER")
        st.set(img, "color_depth", color_depth)
        st.set(img, "exr_codec", "ZIP")
        for other in layers:
            st.set(other, "use", other == vl)
        st.set(vl, "use_pass_combined", True)
        st.set(vl, "use_pass_z", True)
        st.set(vl, "use_pass_object_index", bool(object_index))
        if engine == "CYCLES":
            cy = scene.cycles
            if samples is not None:
                st.set(cy, "samples", samples)
            if device is not None:
                st.set(cy, "device", device)
            st.set(cy, "use_denoising", bool(denoise))
            if denoise:
                st.set(cy, "denoiser", "OPENIMAGEDENOISE")
            st.set(cy, "use_animated_seed", False)
            used_samples = cy.samples
        elif samples is not None and hasattr(scene, "eevee"):
            st.set(scene.eevee, "taa_render_samples", samples)
            used_samples = samples
        else:
            used_samples = getattr(getattr(scene, "eevee", None), "taa_render_samples", None)
        os.makedirs(out, exist_ok=True)
        layout = array_offsets(rows, cols, spacing)
        cv_to_blender = Matrix(((1, 0, 0), (0, -1, 0), (0, 0, -1)))
        i_view = 0
        for t, frame in enumerate(frames):
            os.makedirs(os.path.join(out, f"frame{frame:04d}"), exist_ok=True)
            poses.append([])
            for k in range(n):
                scene.frame_set(frame, subframe=offsets[k])
                if ref is not None:
                    loc, rot_q, _ = ref.matrix_world.decompose()
                    rot = rot_q.to_matrix()
                else:
                    loc, rot = None, None
                if center is not None:
                    loc = Vector(center)
                if target_obj is not None:
                    direction = target_obj.matrix_world.translation - loc
                    if direction.length < 1e-9:
                        raise CaptureError(f"target: {target!r} sits at the array centre")
                    rot = direction.to_track_quat("-Z", "Y").to_matrix()
                pos = array_world_positions(tuple(loc), [tuple(row) for row in rot], [layout[k]])[0]
                cam_obj.matrix_world = Matrix.LocRotScale(Vector(pos), rot, None)
                array_to_world = Matrix.LocRotScale(loc, rot @ cv_to_blender, None)
                poses[-1].append([[round(v, 12) for v in row] for row in array_to_world])
                if engine == "CYCLES":
                    scene.cycles.seed = seed + i_view
                r.filepath = os.path.join(out, views[t][k])
                t0 = time.perf_counter()
                bpy.ops.render.render(write_still=True, scene=scene.name)
                per_view.append(time.perf_counter() - t0)
                if not os.path.isfile(r.filepath):
                    raise CaptureError(f"Blender did not write {r.filepath}")
                i_view += 1
                if not quiet:
                    print(f"froxwarp capture: frame {frame} (+{offsets[k]:.3g}) camera {k + 1}/{n}: "
                          f"{per_view[-1]:.2f} s -> {views[t][k]}", flush=True)
        if engine == "CYCLES":
            cy_info = {"samples": used_samples, "device": scene.cycles.device, "denoise": bool(denoise),
                       "seed": f"{seed} + view number (frame-major)",
                       "adaptive_sampling": bool(scene.cycles.use_adaptive_sampling),
                       "max_bounces": int(scene.cycles.max_bounces),
                       "filter_width_px": float(scene.cycles.filter_width)}
        else:
            cy_info = {"samples": used_samples}
        motion_blur = bool(r.use_motion_blur)
        linear_space = getattr(getattr(img, "linear_colorspace_settings", None), "name", None)
        fps = r.fps / r.fps_base
    finally:
        seconds = time.perf_counter() - t_start
        st.restore()
        scene.frame_set(frame0, subframe=subframe0)
        bpy.data.objects.remove(cam_obj)
        bpy.data.cameras.remove(cam_data)

    flat_poses = [p for row in poses for p in row]
    rig = ({"array_to_world": flat_poses[0]} if all(p == flat_poses[0] for p in flat_poses)
           else {"array_to_world_per_view": poses})
    layout = array_offsets(rows, cols, spacing)
    still = len(frames) == 1 and all(o == 0.0 for o in offsets)
    sidecar = {
        "format": FORMAT,
        "version": VERSION,
        "cameras": {
            "rows": rows, "cols": cols, "width": W, "height": H,
            "spacing": [spacing[0], spacing[1]],
            "fx": fx, "fy": fx, "cx": (W - 1) / 2.0, "cy": (H - 1) / 2.0,
            "positions": [list(p) for p in layout],
            "trigger_offsets": offsets,
            "pixel_pitch_m": sensor_w / 1000.0 / W,
            "focal_length_m": lens_for_fx(fx, W, sensor_w) / 1000.0,
        },
        "frame_rate": None if still else fps,
        "frames": frames,
        "views": views,
        "color_encoding": "linear",
        "depth": {"kind": "planar", "channel": None, "background_m": BACKGROUND_M},
        "labels": {"pass": "object_index", "channel": None} if object_index else None,
        "generator": {
            "name": "froxwarp.capture.blender",
            "blender": bpy.app.version_string,
            "scene": os.path.basename(bpy.data.filepath) if bpy.data.filepath else scene.name,
            "scene_name": scene.name,
            "view_layer": vl.name,
            "engine": engine,
            **cy_info,
            "color_depth_bits": int(color_depth),
            "linear_colorspace": linear_space,
            "motion_blur": motion_blur,
            "reference_camera": ref.name if ref is not None else None,
            "target": target,
            "scene_fps": fps,
            "seconds": round(seconds, 3),
            "seconds_per_view": round(sum(per_view) / len(per_view), 3) if per_view else None,
            "cpu_count": os.cpu_count(),
            "materials": _materials(scene),
            "array_frame": "OpenCV (x right, y down, z forward), origin at the array centre, metres",
            **rig,
        },
    }
    path = os.path.join(out, SIDECAR)
    tmp = path + ".tmp"
    with open(tmp, "w", encoding="utf-8") as fh:
        json.dump(sidecar, fh, indent=1)
        fh.write("\n")
    os.replace(tmp, path)
    if not quiet:
        print(f"froxwarp capture: {len(frames) * n} views in {seconds:.1f} s -> {path}", flush=True)
    return path


def main(argv: Sequence[str] | None = None) -> int:
    """Command-line entry (inside Blender or with PyPI bpy); errors are one line on stderr, exit code 2.

    ``argv``: the script's own arguments; default: those after ``--`` in ``sys.argv`` (all of
    ``sys.argv[1:]`` when run with PyPI bpy and no ``--``).
    """
    try:
        kw = parse_args(script_argv(sys.argv) if argv is None else list(argv))
        capture(kw.pop("scene"), **kw)
    except CaptureError as exc:
        print(f"froxwarp capture: error: {exc}", file=sys.stderr, flush=True)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
