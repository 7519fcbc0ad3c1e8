"""Froxels as 3D Gaussian splats: one Gaussian per froxel, colour as spherical harmonics fitted to its rays.

:func:`froxels_to_gaussians` turns a field into a :class:`GaussianScene` — "model only what a scene requires":
lambertian, outlier and undetermined froxels get SH degree 0 (one colour), non-lambertian froxels the highest
degree ``≤ max_degree`` their distinct camera directions can determine ((d + 1)² ≤ cameras), fitted by
least squares over the rays' directions (:mod:`froxwarp.kernels.sh`, the 3DGS basis and order); with a
``classify(method="model")`` result each froxel gets the degree that classification chose (its ``degree``:
0 constant, 1 / 2 linear / quadratic in the direction, 3 none fits; −1 falls back to the class rule). Colours are on
the 0–1 display scale (sRGB; linear sources are encoded), as 3DGS trains on images.

Geometry, in froxwarp's world frame (metres; x right, y down, z forward, the array in the plane z = 0):

* mean: the froxel centroid (mean scene point of its rays);
* scales (standard deviations): ``sigma_scale`` × the froxel's lateral size ``s_lat · z / f`` in x and y, and ×
  its depth extent in z (capped at ``10 ×`` the lateral size where the extent grows without bound);
* rotation: the Gaussian's z axis (its depth extent) along the reference camera's ray through the mean — a
  froxel is a frustum cell, deep along that ray — and its x, y axes turned with it (:func:`ray_quaternions`);
  opacity ``opacity`` (default 0.99).

:func:`write_3dgs_ply` / :func:`read_3dgs_ply` speak the original 3DGS PLY layout that gsplat's tools and the
common splat viewers read: ``x y z nx ny nz f_dc_0..2 f_rest_0..(3·(K−1)−1) opacity scale_0..2 rot_0..3``
(float32, binary little endian), ``f_rest`` channel-major (all of red's higher coefficients, then green's,
then blue's), opacity as a logit, scales as natural logs, rotation as a unit quaternion ``(w, x, y, z)``.
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import warp as wp

from ._launch import display_of
from .classification import Classification, FroxelClass, classify
from .field import FroxelField
from .kernels import sh as _k

__all__ = ["GaussianScene", "froxels_to_gaussians", "ply_size", "ray_quaternions", "read_3dgs_ply", "sh_degree_report",
           "split_by_degree", "write_3dgs_ply"]

#: The SH constant of degree 0 (``colour = SH_C0 · f_dc + 0.5``).
SH_C0 = 0.28209479177387814


@dataclasses.dataclass(eq=False)
class GaussianScene:
    """Gaussians in froxwarp's world frame (see the module docstring).

    Attributes:
        means: (G, 3) float32 metres. scales: (G, 3) float32 standard deviations in metres. quats: (G, 4)
        float32 unit quaternions (w, x, y, z). opacities: (G,) float32 in (0, 1). sh: (G, K, 3) float32 SH
        coefficients, K = (degree + 1)²; a Gaussian of a lower degree has zeros beyond its (d + 1)².
        degree: the scene's SH degree. froxel: (G,) int32 source froxel (−1 when read from a file);
        froxel_degree: (G,) int32 fitted degree; fit_rms: (G,) float32 residual RMS of the fit (0–1 scale).
    """

    means: np.ndarray
    scales: np.ndarray
    quats: np.ndarray
    opacities: np.ndarray
    sh: np.ndarray
    degree: int
    froxel: np.ndarray
    froxel_degree: np.ndarray
    fit_rms: np.ndarray

    def __len__(self) -> int:
        return int(self.means.shape[0])

    def colors(self, directions: np.ndarray | None = None) -> np.ndarray:
        """(G, 3) colour (0–1, clipped at 0 as 3DGS does) seen along unit ``directions`` (G, 3); default: the DC
        term alone (the view-independent colour)."""
        if directions is None:
            return np.maximum(self.sh[:, 0] * SH_C0 + 0.5, 0.0)
        basis = sh_basis_numpy(np.asarray(directions, dtype=np.float64))[:, : self.sh.shape[1]]
        return np.maximum(np.einsum("gk,gkc->gc", basis, self.sh.astype(np.float64)) + 0.5, 0.0)


def froxels_to_gaussians(
    field: FroxelField,
    classification: Classification | None = None,
    *,
    max_degree: int = 3,
    degree: int | None = None,
    ridge: float = 1e-3,
    opacity: float = 0.99,
    sigma_scale: float = 0.5,
    include_background: bool = False,
) -> GaussianScene:
    """One Gaussian per froxel of ``field`` (module docstring).

    Args:
        field: a full or reduced field (a reduced field's synthetic rays carry no direction: its summarised
            froxels get degree 0).
        classification: the froxel classes choosing each degree; default ``field.classes``, else
            ``classify(field)`` (the paper's rule) for a full field.
        max_degree: highest SH degree (0–3).
        degree: fit every froxel at this degree (capped by its distinct cameras) instead of by class — for
            measuring fit error against degree (:func:`sh_degree_report`); no classification is needed then.
        ridge: Tikhonov weight on the view-dependent coefficients (relative to the ray count); 0 = plain
            least squares.
        opacity: every Gaussian's opacity, in (0, 1).
        sigma_scale: standard deviation as a fraction of the froxel's extent.
        include_background: keep froxels at infinite depth (placed at twice the farthest finite depth).
    """
    if not 0 <= int(max_degree) <= 3:
        raise ValueError(f"max_degree must be 0..3, got {max_degree}")
    if degree is not None and not 0 <= int(degree) <= 3:
        raise ValueError(f"degree must be 0..3, got {degree}")
    if not 0.0 < opacity < 1.0:
        raise ValueError(f"opacity must be in (0, 1), got {opacity}")
    if not (np.isfinite(ridge) and ridge >= 0):
        raise ValueError(f"ridge must be a finite number >= 0, got {ridge}")
    if not sigma_scale > 0:
        raise ValueError(f"sigma_scale must be > 0, got {sigma_scale}")
    classes = _classes(field, classification) if degree is None else None  # a fixed degree needs no classes
    cams = field.numpy("camera_counts")
    feasible = np.floor(np.sqrt(np.maximum(cams, 1))).astype(np.int32) - 1  # (d + 1)² ≤ distinct cameras
    if degree is None:
        wanted = np.where(classes == int(FroxelClass.NON_LAMBERTIAN), int(max_degree), 0)
        if classification is not None and classification.degree is not None:  # method="model" chose the model
            chosen = classification.degree.numpy()
            wanted = np.where(chosen >= 0, np.minimum(chosen, int(max_degree)), wanted)
    else:
        wanted = np.full(field.num_froxels, int(degree))
    if field.reduction is not None:  # summarised froxels hold a synthetic ray first: no direction to fit
        wanted = np.where(field.numpy("ray_camera")[field.numpy("offsets")[:-1]] < 0, 0, wanted)
    per_froxel = np.minimum(wanted, np.minimum(feasible, 3)).astype(np.int32)
    coeffs, rms = _fit(field, per_froxel, float(ridge))

    grid = field.grid
    centroid = field.numpy("centroid_ref").astype(np.float64)
    finite = centroid[:, 2] > 0
    keep = np.ones(field.num_froxels, bool) if include_background else finite
    w = centroid[:, 2].copy()
    if include_background and (~finite).any():
        far = 2.0 / w[finite].min() if finite.any() else grid.disparity_limit_depth
        w[~finite] = 1.0 / far
    means = grid.ref_to_world(centroid[:, 0], centroid[:, 1], w)
    z = means[:, 2]
    lateral = grid.froxel_width(z)
    extent = np.minimum(grid.froxel_depth(z), 10.0 * lateral)
    scales = sigma_scale * np.stack([lateral, lateral * grid.fy_ref / grid.fx_ref, extent], axis=1)
    top = int(per_froxel[keep].max(initial=0)) if degree is None else int(degree)
    top = max(top, 0)
    k = (top + 1) ** 2
    g = int(keep.sum())
    return GaussianScene(
        means=means[keep].astype(np.float32), scales=scales[keep].astype(np.float32),
        quats=ray_quaternions(means[keep], (grid.x_ref, grid.y_ref, 0.0)).astype(np.float32),
        opacities=np.full(g, opacity, np.float32), sh=coeffs[keep, :k].astype(np.float32), degree=top,
        froxel=np.flatnonzero(keep).astype(np.int32), froxel_degree=per_froxel[keep], fit_rms=rms[keep],
    )


def _classes(field: FroxelField, classification: Classification | None) -> np.ndarray:
    if classification is not None:
        if classification.num_froxels != field.num_froxels:
            raise ValueError(f"classification has {classification.num_froxels} froxels, the field {field.num_froxels}")
        return classification.classes.numpy()
    if field.classes is not None:
        return field.classes.numpy()
    if field.reduction is not None:
        raise ValueError("a reduced field without classes: pass the classification of its full field")
    return classify(field).classes.numpy()


def _fit(field: FroxelField, degrees: np.ndarray, ridge: float) -> tuple[np.ndarray, np.ndarray]:
    """The fit_sh kernel: (F, 16, 3) coefficients and (F,) residual RMS."""
    dev = field.device
    cams = field.cameras
    geometry = _k.RayGeometry()
    for name in ("fx", "fy", "cx", "cy"):
        setattr(geometry, name, wp.array(np.asarray(getattr(cams, name), np.float64), dtype=wp.float64, device=dev))
    coeffs = wp.zeros((max(1, field.num_froxels), _k.MAX_COEFFS, 3), dtype=wp.float32, device=dev)
    rms = wp.zeros(max(1, field.num_froxels), dtype=wp.float32, device=dev)
    if field.num_froxels:
        wp.launch(_k.fit_sh, dim=field.num_froxels,
                  inputs=[field.offsets, field.ray_color, field.ray_camera, field.ray_pixel, display_of(field), geometry,
                          wp.array(degrees, dtype=wp.int32, device=dev), wp.float64(ridge)], outputs=[coeffs, rms],
                  device=dev)
    return coeffs.numpy()[: field.num_froxels], rms.numpy()[: field.num_froxels]


def sh_degree_report(field: FroxelField, classification: Classification | None = None, *,
                     degrees: Sequence[int] = (0, 1, 2, 3), ridge: float = 1e-3) -> list[dict[str, Any]]:
    """Fit error and file size per SH degree: every froxel at each degree (capped by its cameras), plus the
    class-chosen degrees (``"by class"``). RMS on the 0–1 scale over all and over non-lambertian froxels."""
    classes = _classes(field, classification)
    non_lambertian = classes == int(FroxelClass.NON_LAMBERTIAN)
    rows = []
    for label, kwargs in [*((str(d), {"degree": d}) for d in degrees), ("by class", {"max_degree": max(degrees)})]:
        scene = froxels_to_gaussians(field, classification, ridge=ridge, **kwargs)
        nl = non_lambertian[scene.froxel]
        split = sum(ply_size(len(part), d) for d, part in split_by_degree(scene).items())
        rows.append({"degree": label, "gaussians": len(scene), "ply_bytes": ply_size(len(scene), scene.degree),
                     "ply_bytes_split_by_degree": split,
                     "rms": float(np.sqrt(np.mean(scene.fit_rms.astype(np.float64) ** 2))),
                     "rms_non_lambertian": float(np.sqrt(np.mean(scene.fit_rms[nl].astype(np.float64) ** 2)))
                     if nl.any() else None,
                     "degree_histogram": np.bincount(scene.froxel_degree, minlength=4).tolist()})
    return rows


def split_by_degree(scene: GaussianScene) -> dict[int, GaussianScene]:
    """The scene as one scene per fitted degree, each storing only its (d + 1)² coefficients (a 3DGS PLY has
    one degree for all its Gaussians: split, the lambertian majority is stored at degree 0)."""
    out = {}
    for d in np.unique(scene.froxel_degree):
        sel = scene.froxel_degree == d
        k = (int(d) + 1) ** 2
        out[int(d)] = dataclasses.replace(
            scene, means=scene.means[sel], scales=scene.scales[sel], quats=scene.quats[sel],
            opacities=scene.opacities[sel], sh=scene.sh[sel, :k], degree=int(d), froxel=scene.froxel[sel],
            froxel_degree=scene.froxel_degree[sel], fit_rms=scene.fit_rms[sel])
    return out


# -- the 3DGS PLY ------------------------------------------------------------------------------------------
def _properties(degree: int) -> list[str]:
    rest = 3 * ((degree + 1) ** 2 - 1)
    return (["x", "y", "z", "nx", "ny", "nz", "f_dc_0", "f_dc_1", "f_dc_2"] + [f"f_rest_{i}" for i in range(rest)]
            + ["opacity", "scale_0", "scale_1", "scale_2", "rot_0", "rot_1", "rot_2", "rot_3"])


def _header(count: int, degree: int) -> bytes:
    lines = ["ply", "format binary_little_endian 1.0", "comment froxwarp froxels as 3D Gaussians (world: x right, "
             "y down, z forward, metres)", f"element vertex {count}"]
    lines += [f"property float {name}" for name in _properties(degree)] + ["end_header"]
    return ("\n".join(lines) + "\n").encode("ascii")


def ply_size(count: int, degree: int) -> int:
    """Bytes of the 3DGS PLY of ``count`` Gaussians of SH degree ``degree``."""
    return len(_header(count, degree)) + 4 * count * len(_properties(degree))


def ray_quaternions(points: np.ndarray, origin: Sequence[float]) -> np.ndarray:
    """Unit quaternions (w, x, y, z) of the shortest rotation taking +z onto the direction from ``origin`` to
    each point (metres; points in front, z > origin's z): q = normalise(1 + d_z, −d_y, d_x, 0). (G, 4) float64."""
    d = np.asarray(points, dtype=np.float64) - np.asarray(origin, dtype=np.float64)
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    q = np.stack([1.0 + d[:, 2], -d[:, 1], d[:, 0], np.zeros(len(d))], axis=1)
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def write_3dgs_ply(path: str | os.PathLike, scene: GaussianScene) -> int:
    """Write ``scene`` as a 3DGS PLY (module docstring), atomically; returns the bytes written."""
    from .io.store import atomic_write

    k = scene.sh.shape[1]
    if k != (scene.degree + 1) ** 2:
        raise ValueError(f"sh has {k} coefficients per channel; degree {scene.degree} needs {(scene.degree + 1) ** 2}")
    g = len(scene)
    data = np.empty((g, len(_properties(scene.degree))), dtype="<f4")
    data[:, 0:3] = scene.means
    data[:, 3:6] = 0.0
    data[:, 6:9] = scene.sh[:, 0]
    rest = 3 * (k - 1)
    data[:, 9:9 + rest] = np.transpose(scene.sh[:, 1:], (0, 2, 1)).reshape(g, rest)  # channel-major
    o = 9 + rest
    data[:, o] = np.log(scene.opacities / (1.0 - scene.opacities))
    data[:, o + 1:o + 4] = np.log(scene.scales)
    data[:, o + 4:o + 8] = scene.quats
    with atomic_write(path) as fh:
        fh.write(_header(g, scene.degree))
        fh.write(data.tobytes())
    return ply_size(g, scene.degree)


def read_3dgs_ply(path: str | os.PathLike) -> GaussianScene:
    """Read a 3DGS PLY (binary little endian, float properties; extra properties are ignored)."""
    from .io import FormatError

    path = Path(path)
    with open(path, "rb") as fh:
        raw = fh.read()
    end = raw.find(b"end_header\n")
    if not raw.startswith(b"ply\n") or end < 0:
        raise FormatError(f"{path}: not a PLY file (no 'ply' magic or no end_header)")
    header = raw[:end].decode("ascii", errors="replace").splitlines()
    if "format binary_little_endian 1.0" not in header:
        raise FormatError(f"{path}: only binary_little_endian PLY is read")
    count, names = None, []
    for line in header:
        parts = line.split()
        if parts[:2] == ["element", "vertex"]:
            count = int(parts[2])
        elif parts[:1] == ["element"] and count is not None:
            raise FormatError(f"{path}: a 3DGS PLY holds only the vertex element, found {line!r}")
        elif parts[:1] == ["property"]:
            if parts[1] != "float":
                raise FormatError(f"{path}: property {parts[-1]} is {parts[1]}; the 3DGS layout is float32")
            names.append(parts[2])
    missing = [n for n in ("x", "y", "z", "f_dc_0", "f_dc_1", "f_dc_2", "opacity", "scale_0", "rot_0") if n not in names]
    if count is None or missing:
        raise FormatError(f"{path}: not a 3DGS PLY (missing {missing or ['element vertex']})")
    body = raw[end + len(b"end_header\n"):]
    if len(body) != 4 * count * len(names):
        raise FormatError(f"{path}: holds {len(body)} data bytes; {count} vertices of {len(names)} floats need "
                          f"{4 * count * len(names)}")
    data = np.frombuffer(body, dtype="<f4").reshape(count, len(names))
    col = {n: i for i, n in enumerate(names)}
    rest = sorted((n for n in names if n.startswith("f_rest_")), key=lambda n: int(n.split("_")[-1]))
    k = len(rest) // 3 + 1
    degree = int(round(np.sqrt(k))) - 1
    if (degree + 1) ** 2 != k:
        raise FormatError(f"{path}: {len(rest)} f_rest properties is no SH degree")
    sh = np.empty((count, k, 3), np.float32)
    sh[:, 0] = data[:, [col["f_dc_0"], col["f_dc_1"], col["f_dc_2"]]]
    if k > 1:
        sh[:, 1:] = np.transpose(data[:, [col[n] for n in rest]].reshape(count, 3, k - 1), (0, 2, 1))
    logit = data[:, col["opacity"]].astype(np.float64)
    return GaussianScene(
        means=data[:, [col["x"], col["y"], col["z"]]].copy(),
        scales=np.exp(data[:, [col[f"scale_{i}"] for i in range(3)]]).astype(np.float32),
        quats=data[:, [col[f"rot_{i}"] for i in range(4)]].copy(),
        opacities=(1.0 / (1.0 + np.exp(-logit))).astype(np.float32), sh=sh, degree=degree,
        froxel=np.full(count, -1, np.int32), froxel_degree=np.full(count, degree, np.int32),
        fit_rms=np.full(count, np.nan, np.float32),
    )


def sh_basis_numpy(d: np.ndarray) -> np.ndarray:
    """(…, 16) SH basis of unit directions (…, 3), the kernels' :func:`froxwarp.kernels.sh.sh_basis` in numpy."""
    x, y, z = d[..., 0], d[..., 1], d[..., 2]
    xx, yy, zz = x * x, y * y, z * z
    c2, c3 = _k.SH_C2, _k.SH_C3
    c1 = 0.4886025119029199
    return np.stack([
        np.full_like(x, SH_C0), -c1 * y, c1 * z, -c1 * x,
        c2[0] * x * y, c2[1] * y * z, c2[2] * (2 * zz - xx - yy), c2[3] * x * z, c2[4] * (xx - yy),
        c3[0] * y * (3 * xx - yy), c3[1] * x * y * z, c3[2] * y * (4 * zz - xx - yy),
        c3[3] * z * (2 * zz - 3 * xx - 3 * yy), c3[4] * x * (4 * zz - xx - yy), c3[5] * z * (xx - yy),
        c3[6] * x * (xx - 3 * yy),
    ], axis=-1)
