"""How well a classification matches the truth: per-material confusion and balanced accuracy.

Ground truth comes from per-pixel labels (a scene's material ids, Blender's Object Index pass: the light
field's ``labels``, summarised per froxel by the transform as ``majority_label`` / ``label_purity``),
optionally restricted by a clean reference render (:func:`view_dependence_reference`). The binary task
scored is "is this froxel's surface view-dependent?" (:class:`MaterialConfusion`).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import warp as wp

from .classification import CLASS_NAMES, Classification, FroxelClass, classify
from .field import FroxelField
from .kernels import labels as _label_k

__all__ = ["MaterialConfusion", "froxel_materials", "material_confusion", "view_dependence_reference"]


@dataclasses.dataclass
class MaterialConfusion:
    """Per-material class counts and the binary view-(in)dependence score of one classification.

    The binary task: is a froxel's surface **view-dependent**? Ground truth: the kind of the froxel's
    majority material (the most frequent material id among its rays, looked up at each ray's frame,
    camera and pixel): ``view_dependent`` kinds (default glossy, metal) are positives,
    ``view_independent`` kinds (default diffuse) negatives; other kinds (emissive, background) and
    froxels whose majority share is below ``min_purity`` are not scored. Prediction: LAMBERTIAN →
    view-independent; OUTLIER and NON_LAMBERTIAN → view-dependent (an outlier froxel cannot be kept as
    one colour either); UNDETERMINED froxels (< 2 rays) are not scored and counted in ``undetermined``.

    A material label is not the whole truth for a rasterised render: a glossy or metal surface changes
    colour with the view only inside its highlights (with point lights and no environment map, most
    of a metal rail is as view-independent as a wall). With ``view_dependent_truth`` (per froxel,
    e.g. :func:`view_dependence_reference` of a noise- and texture-free render of the same scene) the
    positives are only the view-dependent-kind froxels that really change colour across their rays;
    the others are not scored and counted in ``view_independent_positives``. Negatives stay all
    froxels of view-independent kinds, unless ``truth_for_negatives`` also leaves out those the truth
    calls view-dependent (counted in ``view_dependent_negatives``).

    ``tpr`` = TP / (TP + FN) (view-dependent froxels found), ``tnr`` = TN / (TN + FP) (diffuse
    froxels called lambertian), ``balanced_accuracy`` = (tpr + tnr) / 2: 0.5 for a constant answer,
    1.0 for a perfect one, independent of how many froxels each side has. ``*_rays`` weight every
    froxel by its ray count instead of 1.
    """

    label: str
    view_dependent: tuple[str, ...]
    view_independent: tuple[str, ...]
    min_purity: float
    materials: list[dict[str, Any]]
    kinds: dict[str, dict[str, int]]
    tp: int
    fn: int
    tn: int
    fp: int
    undetermined: int
    unscored: int
    view_independent_positives: int
    view_dependent_negatives: int
    tpr: float
    tnr: float
    balanced_accuracy: float
    tpr_rays: float
    tnr_rays: float
    balanced_accuracy_rays: float

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    def table(self) -> str:
        """Per-material rows as a markdown table (froxels and % per class)."""
        head = "| material | kind | froxels | " + " | ".join(CLASS_NAMES) + " |"
        rows = [head, "|" + "---|" * (3 + len(CLASS_NAMES))]
        for m in self.materials:
            tot = max(1, m["froxels"])
            rows.append(f"| {m['name']} | {m['kind']} | {m['froxels']} | "
                        + " | ".join(f"{100.0 * m['classes'][c] / tot:.1f} %" for c in CLASS_NAMES) + " |")
        return "\n".join(rows)


def view_dependence_reference(
    reference: FroxelField, field: FroxelField | None = None, *, std_threshold: float = 2.0
) -> np.ndarray:
    """Per-froxel "really view-dependent" flags from a clean reference field.

    ``reference`` is the same scene and cameras rendered without noise and without textures (same
    depth, hence the same froxels): what still differs between its rays is view-dependent shading
    (or a mix of surfaces). A froxel is view-dependent when the paper's rule at ``std_threshold``
    calls it OUTLIER or NON_LAMBERTIAN there. Pass ``field`` to check that the froxels match.
    """
    if field is not None and (reference.num_froxels != field.num_froxels
                              or not np.array_equal(reference.numpy("keys"), field.numpy("keys"))):
        raise ValueError("reference and field do not have the same froxels (render them with the same depth)")
    c = classify(reference, method="paper", std_threshold=std_threshold, assign=False)
    return c.numpy() >= FroxelClass.OUTLIER


def froxel_materials(field: FroxelField, material_ids: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(majority material id, its share of the froxel's rays) per froxel, by a Warp kernel.

    ``material_ids`` is (T, N, H, W) (or (N, H, W) for 4D) integer ids per frame, camera and pixel; without
    it, the field's own label summary (``majority_label``, ``label_purity``, from the light field's
    labels) is returned.
    """
    if material_ids is None:
        if not field.has_labels:
            raise ValueError("the field has no labels (its light field had none): pass material_ids")
        return field.numpy("majority_label"), field.numpy("label_purity")
    ids = np.asarray(material_ids)
    if ids.ndim == 3:
        ids = ids[None]
    want = (field.num_frames, field.cameras.num_cameras, field.cameras.height, field.cameras.width)
    if ids.shape != want:
        raise ValueError(f"material_ids must have shape (T, N, H, W) = {want}, got {ids.shape}")
    if ids.dtype not in (np.uint8, np.uint16, np.int32):
        if ids.size and (ids.min() < np.iinfo(np.int32).min or ids.max() > np.iinfo(np.int32).max):
            raise ValueError("material ids do not fit int32")
        ids = ids.astype(np.int32)
    wdtype = {np.dtype(np.uint8): wp.uint8, np.dtype(np.uint16): wp.uint16, np.dtype(np.int32): wp.int32}[ids.dtype]
    dev = field.device
    material = field.per_froxel(wp.int32)
    purity = field.per_froxel(wp.float32)
    scratch = field.per_ray(wp.int32)
    # froxels are sorted by key, time slice first: each frame's froxels are one contiguous range
    bounds = np.searchsorted(field.froxel_frame(), np.arange(field.num_frames + 1))
    for frame, (a, b) in enumerate(zip(bounds[:-1], bounds[1:])):
        if b > a:
            wp.launch(_label_k.majority_label, dim=int(b - a),
                      inputs=[field.offsets[a : b + 1], field.ray_camera, field.ray_pixel,
                              wp.array(np.ascontiguousarray(ids[frame]), dtype=wdtype, device=dev), scratch, 0],
                      outputs=[material[a:b], purity[a:b]], device=dev)
    return material.numpy(), purity.numpy()


def material_confusion(
    field: FroxelField,
    classes: Classification | wp.array | np.ndarray | None,
    scene_render: Any = None,
    *,
    material_ids: np.ndarray | None = None,
    materials: Mapping[int, Any] | None = None,
    view_dependent: Sequence[str] = ("glossy", "metal"),
    view_independent: Sequence[str] = ("diffuse",),
    min_purity: float = 0.0,
    label: str | None = None,
    froxel_material: tuple[np.ndarray, np.ndarray] | None = None,
    view_dependent_truth: np.ndarray | None = None,
    truth_for_negatives: bool = False,
) -> MaterialConfusion:
    """Per-material confusion and balanced accuracy of a classification (see :class:`MaterialConfusion`).

    Args:
        field: the classified (full) field.
        classes: a :class:`Classification`, per-froxel classes, or None for ``field.classes``.
        scene_render: anything with ``material_ids`` (T, N, H, W) and ``materials`` {id: info with
            ``.name`` and ``.kind``} (``froxwarp.scenes`` renders); or pass both keywords instead. A field
            froxelized from a light field with labels needs only ``materials`` (its labels are the ids).
        min_purity: score only froxels whose majority material holds at least this share of their rays.
        froxel_material: a precomputed :func:`froxel_materials` result (to score several
            classifications of one field without repeating the lookup).
        view_dependent_truth: optional bool per froxel: which froxels really are view-dependent
            (restricts the positives, see :class:`MaterialConfusion`).
        truth_for_negatives: with ``view_dependent_truth``, also leave out of the negatives the froxels
            of view-independent kinds that the truth calls view-dependent (a diffuse froxel whose clean
            rays still differ — a shadow edge, an occlusion boundary — is not a clean lambertian
            example either way); they are counted in ``view_dependent_negatives``.
    """
    if classes is None:
        if field.classes is None:
            raise ValueError("field is not classified: pass classes or run classify() first")
        classes = field.classes
    if isinstance(classes, Classification):
        label = label or classes.method
        cls_np = classes.numpy()
    elif isinstance(classes, wp.array):
        cls_np = classes.numpy()
    else:
        cls_np = np.asarray(classes)
    if cls_np.shape != (field.num_froxels,):
        raise ValueError(f"classes must have one entry per froxel ({field.num_froxels}), got shape {cls_np.shape}")
    if scene_render is not None:
        material_ids = scene_render.material_ids if material_ids is None else material_ids
        materials = scene_render.materials if materials is None else materials
    if materials is None or (material_ids is None and froxel_material is None and not field.has_labels):
        raise ValueError("material_confusion needs materials and material ids (a scene render, both keywords, or a "
                         "field froxelized from a light field with labels)")
    mat, purity = froxel_material if froxel_material is not None else froxel_materials(field, material_ids)
    counts = field.numpy("counts").astype(np.int64)
    kind_of = {int(i): getattr(info, "kind", None) or info["kind"] for i, info in materials.items()}
    name_of = {int(i): getattr(info, "name", None) or info["name"] for i, info in materials.items()}
    n_cls = len(FroxelClass)

    ids_present = np.unique(mat[mat >= 0])
    per_mat = []
    kinds: dict[str, dict[str, int]] = {}
    for mid in ids_present:
        sel = mat == mid
        hist = np.bincount(cls_np[sel], minlength=n_cls)
        kind = kind_of.get(int(mid), "unknown")
        entry = {"id": int(mid), "name": name_of.get(int(mid), f"material {mid}"), "kind": kind,
                 "froxels": int(sel.sum()), "rays": int(counts[sel].sum()),
                 "classes": {CLASS_NAMES[c]: int(hist[c]) for c in range(n_cls)}}
        per_mat.append(entry)
        k = kinds.setdefault(kind, {CLASS_NAMES[c]: 0 for c in range(n_cls)})
        for c in range(n_cls):
            k[CLASS_NAMES[c]] += int(hist[c])

    top = int(max(ids_present.max(initial=0), max(kind_of, default=0))) + 2
    lut_pos = np.zeros(top, dtype=bool)  # index: material id + 1 (id −1 = no real ray → index 0)
    lut_neg = np.zeros(top, dtype=bool)
    for mid, kind in kind_of.items():
        if 0 <= mid < top - 1:
            lut_pos[mid + 1] = kind in view_dependent
            lut_neg[mid + 1] = kind in view_independent
    is_pos = lut_pos[mat + 1]
    is_neg = lut_neg[mat + 1]
    pure = purity >= min_purity
    vi_pos = np.zeros(is_pos.shape, dtype=bool)
    vd_neg = np.zeros(is_pos.shape, dtype=bool)
    if view_dependent_truth is not None:
        truth = np.asarray(view_dependent_truth, dtype=bool)
        if truth.shape != is_pos.shape:
            raise ValueError(f"view_dependent_truth must have one entry per froxel ({is_pos.size}), got {truth.shape}")
        vi_pos = is_pos & ~truth
        if truth_for_negatives:
            vd_neg = is_neg & truth
            is_neg = is_neg & ~truth
        is_pos = is_pos & truth
    determined = cls_np != FroxelClass.UNDETERMINED
    scored = (is_pos | is_neg) & pure & determined
    pred_pos = cls_np >= FroxelClass.OUTLIER

    def rates(weights):
        tp = float(weights[scored & is_pos & pred_pos].sum())
        fn = float(weights[scored & is_pos & ~pred_pos].sum())
        tn = float(weights[scored & is_neg & ~pred_pos].sum())
        fp = float(weights[scored & is_neg & pred_pos].sum())
        tpr = tp / (tp + fn) if tp + fn else float("nan")
        tnr = tn / (tn + fp) if tn + fp else float("nan")
        return tp, fn, tn, fp, tpr, tnr

    tp, fn, tn, fp, tpr, tnr = rates(np.ones(cls_np.shape, dtype=np.float64))
    _, _, _, _, tpr_r, tnr_r = rates(counts.astype(np.float64))
    return MaterialConfusion(
        label=label or "classification",
        view_dependent=tuple(view_dependent), view_independent=tuple(view_independent), min_purity=float(min_purity),
        materials=per_mat, kinds=kinds, tp=int(tp), fn=int(fn), tn=int(tn), fp=int(fp),
        undetermined=int(((is_pos | is_neg) & pure & ~determined).sum()),
        unscored=int((~scored).sum()),
        view_independent_positives=int((vi_pos & pure & determined).sum()),
        view_dependent_negatives=int((vd_neg & pure & determined).sum()),
        tpr=tpr, tnr=tnr, balanced_accuracy=0.5 * (tpr + tnr),
        tpr_rays=tpr_r, tnr_rays=tnr_r, balanced_accuracy_rays=0.5 * (tpr_r + tnr_r),
    )
