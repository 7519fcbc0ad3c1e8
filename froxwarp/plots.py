"""Paper-quality matplotlib figures for the froxel analysis (PNG + SVG via :func:`save_figure`).

* :func:`plot_fristogram` — froxels by distinct cameras (or rays), histogram + CDF (paper fig. 5).
* :func:`plot_class_distribution` — surface classes over rays per froxel (paper fig. 6).
* :func:`plot_froxel_rays` — the rays of single froxels by camera (paper fig. 2).
* :func:`plot_accuracy` — balanced accuracy over sensor noise, per classification method.
* :func:`plot_material_classes` — class shares per material kind.
* :func:`plot_reduction` — rays kept (and SSIM, where measured) per reduction mode.
* :func:`plot_rate_distortion` — SSIM over rays kept, one curve per mode (a threshold sweep).

Every function returns a :class:`matplotlib.figure.Figure` made without pyplot: nothing is shown on
screen, the user's matplotlib backend is left as it is, and a figure is freed when no longer referenced. The
video figures (:mod:`froxwarp.video_plots`) are drawn with the same :func:`paper_style`, :func:`subplots` and
palettes (:data:`CLASS_COLORS`, :data:`SERIES_COLORS`).
"""

from __future__ import annotations

import contextlib
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import matplotlib
import numpy as np
from matplotlib.figure import Figure
from matplotlib.patches import Rectangle
from matplotlib.ticker import FuncFormatter, MaxNLocator

from .accuracy import MaterialConfusion
from .analysis import ClassDistribution, Fristogram
from .classification import CLASS_NAMES, Classification, FroxelClass
from .field import FroxelField

__all__ = [
    "CLASS_COLORS",
    "SERIES_COLORS",
    "paper_style",
    "plot_accuracy",
    "plot_class_distribution",
    "plot_fristogram",
    "plot_froxel_rays",
    "plot_material_classes",
    "plot_rate_distortion",
    "plot_reduction",
    "save_figure",
    "save_plot",
    "subplots",
    "write_stats_figures",
]

#: One colour per class, in class order (colour-blind-safe palette).
CLASS_COLORS = ("#9e9e9e", "#4c72b0", "#dd8452", "#c44e52")
_CHANNEL_COLORS = ("#d62728", "#2ca02c", "#1f77b4")
#: One colour per data series (methods, scenes), cycled in order.
SERIES_COLORS = ("#4c72b0", "#dd8452", "#55a868", "#c44e52", "#8172b3", "#937860")

_STYLE = {
    "font.family": "DejaVu Sans",
    "font.size": 8.5,
    "axes.titlesize": 9,
    "axes.labelsize": 8.5,
    "legend.fontsize": 7.5,
    "xtick.labelsize": 7.5,
    "ytick.labelsize": 7.5,
    "axes.spines.top": False,
    "axes.spines.right": False,
    "axes.linewidth": 0.7,
    "xtick.major.width": 0.7,
    "ytick.major.width": 0.7,
    "legend.frameon": False,
    "savefig.bbox": "tight",
    "savefig.pad_inches": 0.03,
    "svg.fonttype": "none",
}


@contextlib.contextmanager
def paper_style():
    """The rcParams all figures here are drawn with (usable for your own figures too)."""
    with matplotlib.rc_context(_STYLE):
        yield


def subplots(*args, figsize: tuple[float, float], **kwargs):
    """(figure, axes) like ``pyplot.subplots``, without pyplot's global state."""
    fig = Figure(figsize=figsize)
    return fig, fig.subplots(*args, **kwargs)


def save_figure(fig: Figure, path: str | Path, *, formats: Sequence[str] = ("png", "svg"), dpi: int = 200) -> list[Path]:
    """Save ``fig`` as ``path.png`` and ``path.svg`` (suffix of ``path`` ignored); returns the paths."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    out = []
    with paper_style():
        for fmt in formats:
            target = path.with_suffix("." + fmt)
            fig.savefig(target, dpi=dpi)
            out.append(target)
    return out


def save_plot(fig: Figure, path: str | Path, *, dpi: int = 150) -> Path:
    """Save ``fig`` as one PNG at ``path``; returns the path."""
    (png,) = save_figure(fig, path, formats=("png",), dpi=dpi)
    return png


def write_stats_figures(out_dir: str | Path, field: FroxelField, fristogram_cameras: Fristogram,
                        fristogram_rays: Fristogram, distribution: ClassDistribution, classification: Classification,
                        examples: Mapping[str, int], *, dpi: int = 150) -> dict[str, Path]:
    """The fristogram, rays-per-froxel, class-distribution and (with ``examples``) ray-chart figures as PNGs
    in ``out_dir``; returns ``{name: path}``."""
    makers = {
        "fristogram": lambda: plot_fristogram(fristogram_cameras),
        "fristogram_rays": lambda: plot_fristogram(fristogram_rays, title="Froxels by rays per froxel"),
        "class_distribution": lambda: plot_class_distribution(distribution),
    }
    if examples:
        makers["ray_charts"] = lambda: plot_froxel_rays(field, examples, classification=classification)
    return {name: save_plot(make(), Path(out_dir) / f"{name}.png", dpi=dpi) for name, make in makers.items()}


def plot_fristogram(
    fristograms: Fristogram | Sequence[Fristogram],
    *,
    title: str | None = None,
    max_value: int | None = None,
    width: float = 3.4,
) -> Figure:
    """Bars: share of froxels per count value (left axis); lines: the CDF (right axis). Paper fig. 5.

    Several fristograms (e.g. scenes or grid scales) are drawn side by side in one axes. For
    ``rays`` the x range ends at ``max_value`` (default: the 99.5 % quantile), the rest is summed into
    the last bar ("≥").
    """
    items = [fristograms] if isinstance(fristograms, Fristogram) else list(fristograms)
    if not items:
        raise ValueError("no fristogram to plot")
    quantity = items[0].quantity
    with paper_style():
        fig, ax = subplots(figsize=(width, width * 0.68))
        ax2 = ax.twinx()
        ax2.spines["right"].set_visible(True)
        if max_value is None:
            if quantity == "cameras":
                max_value = max(int(f.values.max(initial=1)) for f in items)
            else:
                max_value = max(int(f.values[min(np.searchsorted(f.cdf, 0.995), f.values.size - 1)]) for f in items)
        n = len(items)
        bar_w = 0.8 / n
        for s, f in enumerate(items):
            vals = f.values[f.values <= max_value]
            frac = f.fraction[f.values <= max_value].copy()
            if frac.size and f.values.size > vals.size:
                frac[-1] += f.fraction[f.values > max_value].sum()
            color = SERIES_COLORS[s % len(SERIES_COLORS)]
            label = f.label or None
            ax.bar(vals + (s - (n - 1) / 2) * bar_w, 100 * frac, width=bar_w, color=color, alpha=0.85,
                   label=label, linewidth=0)
            cdf = np.cumsum(frac)
            ax2.step(vals, 100 * cdf, where="mid", color=color if n > 1 else "#222222", lw=1.3,
                     label=f"CDF{' ' + f.label if f.label else ''}")
        ax.set_xlabel("distinct cameras per froxel" if quantity == "cameras" else "rays per froxel")
        ax.set_ylabel("froxels [%]")
        ax2.set_ylabel("cumulative froxels [%]")
        ax2.set_ylim(0, 102)
        ax.set_xlim(0.4, max_value + 0.6)
        if quantity == "cameras" and max_value <= 32:
            ax.set_xticks(np.arange(1, max_value + 1, 1 if max_value <= 16 else 2))
        if quantity == "rays":
            ax.xaxis.set_major_locator(MaxNLocator(integer=True))
        if quantity == "rays" and items[0].values.size > max_value:
            labels = ax.get_xticks()
            ax.set_xticks([t for t in labels if 1 <= t < max_value] + [max_value])
            ax.set_xticklabels([f"{int(t)}" for t in ax.get_xticks()[:-1]] + [f"≥{max_value}"])
        ax.grid(axis="y", lw=0.4, alpha=0.4)
        handles, labels = [], []
        for a in (ax, ax2):
            h, lab = a.get_legend_handles_labels()
            handles += h
            labels += lab
        if handles:
            ax.legend(handles, labels, loc="upper left")
        total = sum(f.num_froxels for f in items)
        ax.set_title(title or (f"Fristogram ({total:,} non-empty froxels)" if n == 1 else "Fristogram"))
        fig.tight_layout()
    return fig


def _thousands(value: float, _pos=None) -> str:
    if abs(value) >= 1e6:
        return f"{value / 1e6:g}M"
    if abs(value) >= 1e3:
        return f"{value / 1e3:g}k"
    return f"{value:g}"


def plot_class_distribution(
    distribution: ClassDistribution,
    *,
    title: str | None = None,
    max_rays: int | None = None,
    width: float = 3.4,
) -> Figure:
    """Surface classes over rays per froxel (paper fig. 6): stacked froxel counts (top) and the class
    shares of each rays-per-froxel value (bottom). The x range ends at ``max_rays`` (default: where
    99.9 % of the froxels are covered)."""
    d = distribution
    if max_rays is None:
        tot = d.froxels.sum(axis=1)
        cdf = np.cumsum(tot) / max(1, tot.sum())
        max_rays = int(d.values[min(np.searchsorted(cdf, 0.999), d.values.size - 1)]) if d.values.size else 1
    keep = d.values <= max_rays
    x = d.values[keep]
    table = d.froxels[keep].astype(np.float64)
    share = 100.0 * table / np.maximum(table.sum(axis=1, keepdims=True), 1.0)
    with paper_style():
        fig, (ax, ax2) = subplots(2, 1, figsize=(width, width * 1.05), sharex=True,
                                      gridspec_kw={"height_ratios": [1.3, 1.0], "hspace": 0.12})
        bottom = np.zeros(x.size)
        bottom2 = np.zeros(x.size)
        for c in FroxelClass:
            ax.bar(x, table[:, c], bottom=bottom, width=0.85, color=CLASS_COLORS[c], label=CLASS_NAMES[c], lw=0)
            ax2.bar(x, share[:, c], bottom=bottom2, width=0.85, color=CLASS_COLORS[c], lw=0)
            bottom += table[:, c]
            bottom2 += share[:, c]
        ax.set_ylabel("froxels")
        ax.yaxis.set_major_formatter(FuncFormatter(_thousands))
        ax.grid(axis="y", lw=0.4, alpha=0.4)
        ax2.set_ylabel("share [%]")
        ax2.set_ylim(0, 100)
        ax2.set_xlabel("rays per froxel")
        ax2.set_xlim(0.4, max_rays + 0.6)
        step = 1 if max_rays <= 20 else (2 if max_rays <= 40 else max(5, round(max_rays / 10 / 5) * 5))
        ax2.set_xticks(np.arange(step if step > 1 else 1, max_rays + 1, step))
        ax.legend(loc="lower left", bbox_to_anchor=(0.0, 1.0), ncol=4, handlelength=1.0, columnspacing=0.8)
        method = f" ({d.method})" if d.method else ""
        ax.set_title(title or f"Surface classes over rays per froxel{method}", pad=18)
    return fig


def _camera_grid(field: FroxelField, rays: Mapping[str, np.ndarray]) -> np.ndarray:
    """(rows, cols, 3) colour of each camera's first ray in the froxel (NaN where none)."""
    cams = field.cameras
    grid = np.full((cams.rows, cams.cols, 3), np.nan)
    for color, cam in zip(rays["color"][::-1], rays["camera"][::-1]):  # first ray of a camera wins
        if cam >= 0:
            r, c = divmod(int(cam), cams.cols)
            grid[r, c] = color
    return grid


def plot_froxel_rays(
    field: FroxelField,
    froxels: Mapping[str, int] | Sequence[int],
    *,
    classification: Classification | None = None,
    std_threshold: float | None = None,
    title: str | None = None,
    width: float = 7.0,
) -> Figure:
    """The rays of a few froxels by camera (paper fig. 2), one column per froxel.

    Top: the camera array as a grid of swatches, each the colour of that camera's ray (hatched: the
    camera does not see the froxel). Bottom: the 8-bit value of every ray per channel over the camera
    index, with the froxel mean and the ±τσ band; outlier rays (from ``classification``) are ringed.
    """
    items = list(froxels.items()) if isinstance(froxels, Mapping) else [(f"froxel {f}", f) for f in froxels]
    if not items:
        raise ValueError("no froxel to plot")
    tau = std_threshold if std_threshold is not None else (
        classification.std_threshold if classification is not None else 2.0)
    cls_np = classification.numpy() if classification is not None else (
        field.classes.numpy() if field.classes is not None else None)
    flags = classification.ray_outlier.numpy() if classification is not None else None
    offsets = field.numpy("offsets")
    cams = field.cameras
    with paper_style():
        ncol = len(items)
        legend: dict[str, Any] = {}
        fig = Figure(figsize=(width, 3.9))
        gs = fig.add_gridspec(2, ncol, height_ratios=[1.0, 1.15], hspace=0.42, wspace=0.32)
        for col, (label, f) in enumerate(items):
            rays = field.froxel_rays(int(f))
            rgb = np.clip(rays["color"], 0.0, 1.0)
            ax = fig.add_subplot(gs[0, col])
            grid = _camera_grid(field, {"color": rgb, "camera": rays["camera"]})
            for r in range(cams.rows):
                for cc in range(cams.cols):
                    seen = not np.isnan(grid[r, cc, 0])
                    ax.add_patch(Rectangle((cc - 0.46, r - 0.46), 0.92, 0.92, lw=0.5, zorder=1,
                                           facecolor=grid[r, cc] if seen else "white",
                                           edgecolor="#666666" if seen else "#bbbbbb", hatch=None if seen else "////"))
            ax.set_xlim(-0.5, cams.cols - 0.5)
            ax.set_ylim(cams.rows - 0.5, -0.5)
            ax.set_aspect("equal")
            ax.set_xticks(range(cams.cols))
            ax.set_yticks(range(cams.rows))
            ax.set_xticks(np.arange(-0.5, cams.cols), minor=True)
            ax.set_yticks(np.arange(-0.5, cams.rows), minor=True)
            ax.tick_params(which="both", length=0)
            ax.set_xlabel("array column s", labelpad=1)
            if col == 0:
                ax.set_ylabel("array row t")
            for side in ("top", "right"):
                ax.spines[side].set_visible(True)
            name = CLASS_NAMES[int(cls_np[f])] if cls_np is not None else ""
            v8 = rays["color"].astype(np.float64) * 255.0
            spread = v8.std(axis=0).max()
            ax.set_title(f"{label}\n{name + ', ' if name and name != label else ''}{v8.shape[0]} rays, "
                         f"σ = {spread:.1f}")

            ax = fig.add_subplot(gs[1, col])
            x = np.arange(v8.shape[0])
            mean = v8.mean(axis=0)
            for ch in range(3):
                ax.axhspan(mean[ch] - tau, mean[ch] + tau, color=_CHANNEL_COLORS[ch], alpha=0.12, lw=0)
                ax.axhline(mean[ch], color=_CHANNEL_COLORS[ch], lw=0.6, alpha=0.6)
                ax.plot(x, v8[:, ch], "o", ms=3.2, color=_CHANNEL_COLORS[ch], mec="none", label="RGB"[ch])
            if flags is not None:
                out = flags[int(offsets[f]) : int(offsets[f + 1])].astype(bool)
                if out.any():
                    for ch in range(3):
                        ax.plot(x[out], v8[out, ch], "o", ms=7, mfc="none", mec="black", mew=0.8,
                                label="outlier ray" if ch == 0 else None)
            ax.set_xlabel("ray (ordered by camera)")
            if col == 0:
                ax.set_ylabel("colour value (8-bit)")
            if v8.shape[0] <= 20:
                ax.set_xticks(x)
                ax.set_xticklabels([str(c) for c in rays["camera"]], fontsize=6)
                ax.set_xlabel("camera")
            lo, hi = v8.min(), v8.max()
            pad = max(4.0 * tau, 0.08 * (hi - lo))
            ax.set_ylim(lo - pad, hi + pad)
            for h, lab in zip(*ax.get_legend_handles_labels()):
                legend.setdefault(lab, h)
        legend.setdefault(f"mean ± τσ ({tau:g})", Rectangle((0, 0), 1, 1, color="#888888", alpha=0.3, lw=0))
        fig.legend(list(legend.values()), list(legend.keys()), loc="lower center", ncol=len(legend),
                   bbox_to_anchor=(0.5, -0.04))
        if title:
            fig.suptitle(title, y=1.02)
    return fig


def plot_accuracy(
    rows: Sequence[Mapping[str, Any]],
    *,
    key: str = "balanced_accuracy",
    title: str | None = None,
    width: float = 3.4,
    target: float | None = 0.85,
) -> Figure:
    """Balanced accuracy over sensor noise σ, one line per (method, truth) pair.

    ``rows``: dicts with ``noise_sigma``, ``method``, ``truth`` (e.g. ``"reference"`` / ``"material"``)
    and ``key``.
    """
    with paper_style():
        fig, ax = subplots(figsize=(width, width * 0.72))
        series: dict[tuple[str, str], list[tuple[float, float]]] = {}
        for r in rows:
            series.setdefault((r["method"], r.get("truth", "")), []).append((float(r["noise_sigma"]), float(r[key])))
        methods = list(dict.fromkeys(m for m, _ in series))
        truths = list(dict.fromkeys(t for _, t in series))
        for (method, truth), pts in series.items():
            pts.sort()
            xs, ys = zip(*pts)
            ls = ("-", "--", ":")[truths.index(truth) % 3]
            ax.plot(xs, ys, ls, marker="o", ms=3.5, lw=1.3,
                    color=SERIES_COLORS[methods.index(method) % len(SERIES_COLORS)],
                    label=f"{method}{' / ' + truth if truth and len(truths) > 1 else ''}")
        if target is not None:
            ax.axhline(target, color="#888888", lw=0.7, ls=(0, (2, 2)))
            ax.text(ax.get_xlim()[1], target, f" {target:g}", va="center", fontsize=7, color="#666666")
        ax.axhline(0.5, color="#bbbbbb", lw=0.6)
        ax.set_ylim(0.45, 1.0)
        ax.set_xlabel("sensor noise σ (8-bit levels)")
        ax.set_ylabel("balanced accuracy")
        ax.grid(lw=0.4, alpha=0.4)
        ax.legend(loc="upper left", bbox_to_anchor=(1.08, 1.0))
        ax.set_title(title or "View-dependence classification accuracy")
        fig.tight_layout()
    return fig


def plot_material_classes(
    confusions: Sequence[MaterialConfusion],
    *,
    kinds: Sequence[str] = ("diffuse", "glossy", "metal", "emissive"),
    titles: Sequence[str] | None = None,
    width: float = 7.0,
) -> Figure:
    """Horizontal stacked bars: class shares of the froxels of each material kind, one panel per
    classification."""
    n = len(confusions)
    with paper_style():
        fig, axes = subplots(1, n, figsize=(width, 0.45 + 0.32 * len(kinds)), sharey=True, squeeze=False)
        for i, (ax, conf) in enumerate(zip(axes[0], confusions)):
            present = [k for k in kinds if k in conf.kinds]
            for y, kind in enumerate(present):
                tot = max(1, sum(conf.kinds[kind].values()))
                left = 0.0
                for c in FroxelClass:
                    w = 100.0 * conf.kinds[kind][CLASS_NAMES[c]] / tot
                    ax.barh(y, w, left=left, color=CLASS_COLORS[c], height=0.7, lw=0,
                            label=CLASS_NAMES[c] if y == 0 else None)
                    left += w
            ax.set_yticks(range(len(present)))
            ax.set_yticklabels(present)
            ax.invert_yaxis()
            ax.set_xlim(0, 100)
            ax.set_xlabel("froxels [%]")
            ax.set_title(titles[i] if titles else f"{conf.label} (BA {conf.balanced_accuracy:.2f})")
        axes[0][-1].legend(loc="upper left", bbox_to_anchor=(1.01, 1.0))
        fig.tight_layout()
    return fig


def plot_reduction(rows: Sequence[Mapping[str, Any]], *, title: str | None = None, width: float = 3.4) -> Figure:
    """Rays kept (% of the capture) per reduction mode, printed on the bars; the SSIM, where given, under
    the mode's name (one label per bar: neighbouring labels never collide).

    ``rows``: dicts with ``mode``, ``kept_percent`` and optionally ``ssim``.
    """
    with paper_style():
        fig, ax = subplots(figsize=(width, width * 0.7))
        names = [r["mode"] + (f"\nSSIM {r['ssim']:.3f}" if r.get("ssim") is not None else "") for r in rows]
        vals = [float(r["kept_percent"]) for r in rows]
        bars = ax.bar(range(len(rows)), vals, color=[SERIES_COLORS[i % len(SERIES_COLORS)] for i in range(len(rows))],
                      lw=0)
        for b in bars:
            ax.text(b.get_x() + b.get_width() / 2, b.get_height(), f"{b.get_height():.1f} %", ha="center",
                    va="bottom", fontsize=6.5)
        ax.set_xticks(range(len(rows)))
        ax.set_xticklabels(names, rotation=30, ha="right", rotation_mode="anchor", fontsize=6.5)
        ax.set_ylabel("rays kept [% of capture]")
        ax.set_ylim(0, max(vals + [1.0]) * 1.25)
        ax.grid(axis="y", lw=0.4, alpha=0.4)
        ax.set_title(title or "Ray reduction")
        fig.tight_layout()
    return fig


def plot_rate_distortion(
    rows: Sequence[Mapping[str, Any]],
    *,
    reference: Sequence[tuple[float, float, str]] = (),
    title: str | None = None,
    width: float = 3.4,
) -> Figure:
    """SSIM over rays kept (% of the capture): one curve per ``series`` (points labelled with their
    ``std_threshold``), plus ``reference`` points (percent, SSIM, label), e.g. the paper's."""
    with paper_style():
        fig, ax = subplots(figsize=(width, width * 0.75))
        names = list(dict.fromkeys(r["series"] for r in rows))
        for i, name in enumerate(names):
            pts = sorted((float(r["kept_percent"]), float(r["ssim"]), r.get("std_threshold")) for r in rows
                         if r["series"] == name)
            xs, ys, taus = zip(*pts)
            color = SERIES_COLORS[i % len(SERIES_COLORS)]
            ax.plot(xs, ys, "-o" if len(pts) > 1 else "s", color=color, ms=3.5, lw=1.2, label=name)
            if len(pts) > 1 and i == 0:
                for x, y, t in pts:
                    if t is not None:
                        ax.annotate(f"{t:g}", (x, y), textcoords="offset points", xytext=(3, -8), fontsize=6,
                                    color=color)
        for x, y, label in reference:
            ax.plot([x], [y], "k*", ms=6)
            ax.annotate(label, (x, y), textcoords="offset points", xytext=(-4, 5), ha="right", fontsize=6.5)
        ax.set_xlabel("rays kept [% of capture]")
        ax.set_ylabel("SSIM of the original views")
        ax.grid(lw=0.4, alpha=0.4)
        ax.legend(loc="lower right")
        ax.set_title(title or "Rays kept vs. image quality (labels: τσ)")
        fig.tight_layout()
    return fig
