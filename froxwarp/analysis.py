"""Fristograms and class distributions: how the rays of a light field are spread over its froxels.

* :func:`fristogram` — froxels by the number of distinct cameras that see them (paper fig. 5:
  histogram and CDF, empty froxels omitted since a FroxelField stores none), or by rays per froxel.
* :func:`class_distribution` — froxels of each surface class by rays per froxel (paper fig. 6).
* :func:`example_froxels` — one well-observed froxel of each class (for the ray chart, fig. 2).

Data objects hold plain numpy arrays and serialise with ``to_dict()`` (JSON-ready); the figures are in
:mod:`froxwarp.plots`. The counts are host-side bookkeeping over per-froxel integers.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from .classification import CLASS_NAMES, Classification, FroxelClass
from .field import FroxelField

__all__ = ["ClassDistribution", "Fristogram", "class_distribution", "example_froxels", "fristogram"]

_QUANTITIES = ("cameras", "rays")


@dataclasses.dataclass
class Fristogram:
    """Distribution of froxels over a per-froxel count (distinct cameras, or rays).

    Attributes:
        quantity: ``"cameras"`` (distinct cameras per froxel) or ``"rays"`` (rays per froxel).
        values: the count values 1 … max (every value, also those no froxel has).
        froxels: froxels with each value.
        rays: rays held by those froxels.
        fraction: froxels / all froxels; cdf: cumulative fraction (fraction of froxels with ≤ value).
        num_froxels, num_rays: totals; num_cameras: cameras of the array (the largest possible
            camera count); label: free text (scene name).
    """

    quantity: str
    values: np.ndarray
    froxels: np.ndarray
    rays: np.ndarray
    fraction: np.ndarray
    cdf: np.ndarray
    num_froxels: int
    num_rays: int
    num_cameras: int
    label: str = ""

    @property
    def mean(self) -> float:
        return float((self.values * self.froxels).sum() / max(1, self.num_froxels))

    @property
    def median(self) -> int:
        """Smallest value whose CDF reaches 1/2."""
        if self.num_froxels == 0:
            return 0
        return int(self.values[np.searchsorted(self.cdf, 0.5)])

    def fraction_at_least(self, value: int) -> float:
        """Fraction of froxels with count ≥ ``value``."""
        return float(self.froxels[self.values >= value].sum() / max(1, self.num_froxels))

    def fraction_seen_by_all(self) -> float:
        """Fraction of froxels seen by every camera (quantity ``cameras``; the paper: over half)."""
        if self.quantity != "cameras":
            raise ValueError("fraction_seen_by_all applies to the camera fristogram")
        return self.fraction_at_least(self.num_cameras)

    def to_dict(self) -> dict[str, Any]:
        d = {
            "quantity": self.quantity,
            "label": self.label,
            "num_froxels": self.num_froxels,
            "num_rays": self.num_rays,
            "num_cameras": self.num_cameras,
            "mean": self.mean,
            "median": self.median,
            "values": self.values.tolist(),
            "froxels": self.froxels.tolist(),
            "rays": self.rays.tolist(),
            "fraction": self.fraction.tolist(),
            "cdf": self.cdf.tolist(),
        }
        if self.quantity == "cameras":
            d["fraction_seen_by_all"] = self.fraction_seen_by_all()
        return d

    def __repr__(self) -> str:
        return (f"Fristogram({self.quantity}, {self.num_froxels} froxels, values 1..{int(self.values.max(initial=0))}, "
                f"median {self.median}{', ' + self.label if self.label else ''})")


def fristogram(field: FroxelField, quantity: str = "cameras", *, label: str = "") -> Fristogram:
    """Froxels of ``field`` by distinct cameras (``"cameras"``) or by rays per froxel (``"rays"``).

    For a reduced field, ``cameras`` still counts the cameras that saw the froxel before reduction and
    ``rays`` the rays it keeps.
    """
    if quantity not in _QUANTITIES:
        raise ValueError(f"quantity must be one of {_QUANTITIES}, got {quantity!r}")
    per = field.numpy("camera_counts" if quantity == "cameras" else "counts").astype(np.int64)
    counts = field.numpy("counts").astype(np.int64)
    top = int(per.max(initial=0))
    if quantity == "cameras":
        top = max(top, field.cameras.num_cameras)
    froxels = np.bincount(per, minlength=top + 1)[1:]
    rays = np.bincount(per, weights=counts, minlength=top + 1)[1:].astype(np.int64)
    total = int(froxels.sum())
    fraction = froxels / max(1, total)
    return Fristogram(
        quantity=quantity, values=np.arange(1, top + 1), froxels=froxels, rays=rays, fraction=fraction,
        cdf=np.cumsum(fraction), num_froxels=total, num_rays=int(counts.sum()),
        num_cameras=field.cameras.num_cameras, label=label,
    )


@dataclasses.dataclass
class ClassDistribution:
    """Froxels per class over rays per froxel (paper fig. 6).

    Attributes:
        values: rays per froxel 1 … max.
        froxels: (len(values), 4) froxels of each :class:`FroxelClass` (columns in class order).
        method: the classification method; label: free text.
    """

    values: np.ndarray
    froxels: np.ndarray
    method: str = ""
    label: str = ""

    @property
    def totals(self) -> dict[str, int]:
        return {CLASS_NAMES[c]: int(self.froxels[:, c].sum()) for c in FroxelClass}

    def to_dict(self) -> dict[str, Any]:
        return {
            "method": self.method,
            "label": self.label,
            "values": self.values.tolist(),
            "classes": list(CLASS_NAMES),
            "froxels": {CLASS_NAMES[c]: self.froxels[:, c].tolist() for c in FroxelClass},
            "totals": self.totals,
        }


def class_distribution(
    field: FroxelField, classification: Classification | np.ndarray | None = None, *, label: str = ""
) -> ClassDistribution:
    """Froxels of each class by rays per froxel (uses ``field.classes`` when no classification is given)."""
    method = ""
    if classification is None:
        if field.classes is None:
            raise ValueError("field is not classified: pass a classification or run classify() first")
        cls = field.classes.numpy()
    elif isinstance(classification, Classification):
        cls, method = classification.numpy(), classification.method
    else:
        cls = np.asarray(classification)
    counts = field.numpy("counts").astype(np.int64)
    top = int(counts.max(initial=0))
    table = np.zeros((top, len(FroxelClass)), dtype=np.int64)
    for c in FroxelClass:
        sel = cls == c
        table[:, c] = np.bincount(counts[sel], minlength=top + 1)[1:]
    return ClassDistribution(values=np.arange(1, top + 1), froxels=table, method=method, label=label)


def example_froxels(
    field: FroxelField, classification: Classification | np.ndarray, *, classes=None, spread_quantile: float = 0.75
) -> dict[str, int]:
    """One well-observed froxel id per class, for the ray chart (paper fig. 2).

    Among the froxels of the class seen by the most distinct cameras (then: with the most rays), take
    the one whose colour spread is nearest the ``spread_quantile`` quantile of theirs (a clear but
    typical example rather than the most extreme one); ties go to the lowest id. Froxels whose mean
    colour is clipped (a channel at ≥ 250 of 255 or ≤ 5, where the ray chart's channels pile up at the
    border) are passed over while the class has others. Classes without a froxel are left out.
    ``classes`` restricts the classes (default lambertian, non-lambertian, outlier).
    """
    cls = classification.numpy() if isinstance(classification, Classification) else np.asarray(classification)
    wanted = classes or (FroxelClass.LAMBERTIAN, FroxelClass.NON_LAMBERTIAN, FroxelClass.OUTLIER)
    cams = field.numpy("camera_counts").astype(np.int64)
    counts = field.numpy("counts").astype(np.int64)
    spread = field.numpy("spread").max(axis=1).astype(np.float64)
    mean = field.numpy("mean_color").astype(np.float64) * 255.0
    clipped = (mean >= 250.0).any(axis=1) | (mean <= 5.0).any(axis=1)
    out = {}
    for c in wanted:
        ids = np.flatnonzero(cls == int(c))
        if ids.size == 0:
            continue
        if not clipped[ids].all():
            ids = ids[~clipped[ids]]
        ids = ids[cams[ids] == cams[ids].max()]
        ids = ids[counts[ids] == counts[ids].max()]
        target = np.quantile(spread[ids], spread_quantile)
        out[CLASS_NAMES[int(c)]] = int(ids[np.argmin(np.abs(spread[ids] - target))])
    return out
