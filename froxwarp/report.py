"""The demo report: a self-contained folder with ``index.html``, PNG figures and images, and ``report.json``.

:func:`write_report` turns the report dictionary that ``froxwarp demo`` builds (the same data it writes to
``report.json``) into one static HTML page: inline CSS, no JavaScript, every image a PNG referenced by a
relative path inside the folder, so the folder can be moved, zipped or served as it is.

Helpers for the images: :func:`difference_image` (amplified absolute difference as a colour map) and
:func:`save_colorbar` (its legend), :func:`relpath` and :func:`slug` for file names.
"""

from __future__ import annotations

import datetime
import html
import math
import os
import re
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["DIFF_CMAP", "difference_image", "relpath", "save_colorbar", "slug", "write_report"]

#: Matplotlib colour map of the difference images.
DIFF_CMAP = "inferno"


# -- small helpers ------------------------------------------------------------------------------------
def relpath(path: str | os.PathLike, root: str | os.PathLike) -> str:
    """``path`` relative to ``root`` with forward slashes (for ``src`` attributes)."""
    return Path(os.path.relpath(Path(path), Path(root))).as_posix()


def slug(name: str) -> str:
    """A file-name-safe version of ``name`` (``"froxels (full)"`` → ``"froxels_full"``)."""
    return re.sub(r"[^a-z0-9]+", "_", name.lower()).strip("_") or "x"


def difference_image(rendered: np.ndarray, reference: np.ndarray, *, gain: float = 4.0) -> np.ndarray:
    """Amplified absolute difference of two colour images as an RGB uint8 colour-map image.

    Per pixel: the mean over the channels of ``|rendered − reference|`` on the 8-bit scale, times
    ``gain``, mapped through :data:`DIFF_CMAP` (black = identical, yellow-white = ≥ 255/gain levels).
    Images are uint8 (0–255) or float (0–1).
    """
    import matplotlib

    a = _as_float01(rendered)
    b = _as_float01(reference)
    if a.shape != b.shape:
        raise ValueError(f"difference_image: shapes differ, {a.shape} vs {b.shape}")
    d = np.abs(a - b).mean(axis=-1) * float(gain)
    rgba = matplotlib.colormaps[DIFF_CMAP](np.clip(d, 0.0, 1.0))
    return np.clip(np.rint(rgba[..., :3] * 255.0), 0, 255).astype(np.uint8)


def _as_float01(image: np.ndarray) -> np.ndarray:
    image = np.asarray(image)
    if image.dtype == np.uint8:
        return image.astype(np.float32) / 255.0
    return np.clip(image.astype(np.float32), 0.0, None)


def save_colorbar(path: str | os.PathLike, *, gain: float = 4.0) -> Path:
    """The legend of :func:`difference_image`: a horizontal colour bar from 0 to 255/gain 8-bit levels."""
    import matplotlib
    from matplotlib.figure import Figure

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig = Figure(figsize=(4.2, 0.62), dpi=100, layout="constrained")
    ax = fig.add_subplot()
    norm = matplotlib.colors.Normalize(vmin=0.0, vmax=255.0 / gain)
    cb = fig.colorbar(matplotlib.cm.ScalarMappable(norm=norm, cmap=DIFF_CMAP), cax=ax, orientation="horizontal")
    cb.set_label(f"|render − reference|, 8-bit levels (×{gain:g}; saturates at {255.0 / gain:.0f})", fontsize=8)
    cb.ax.tick_params(labelsize=7)
    fig.savefig(path, format="png")
    return path


# -- formatting ---------------------------------------------------------------------------------------
def _e(value: Any) -> str:
    return html.escape(str(value), quote=True)


def _num(value: Any, digits: int = 4) -> str:
    if value is None:
        return "–"
    if isinstance(value, (int, np.integer)) and not isinstance(value, bool):
        return f"{int(value):,}"
    try:
        v = float(value)
    except (TypeError, ValueError):
        return _e(value)
    if math.isnan(v):
        return "–"
    if math.isinf(v):
        return "∞"
    return f"{v:.{digits}f}"


#: PSNR (dB) from which a render counts as lossless: an RMS error below 1e-5 of the range, far below one 8-bit level.
LOSSLESS_PSNR_DB = 100.0


def _psnr(value: Any) -> str:
    if value is None:
        return "∞"  # JSON null: identical images
    v = float(value)
    if math.isinf(v):
        return "∞"
    return f"{v:.0f} dB (lossless)" if v >= LOSSLESS_PSNR_DB else f"{v:.2f} dB"


def _pct(value: Any, digits: int = 2) -> str:
    return "–" if value is None else f"{100.0 * float(value):.{digits}f} %"


def _ms(seconds: Any) -> str:
    if seconds is None:
        return "–"
    s = float(seconds)
    return f"{s * 1e3:.1f} ms" if s < 1.0 else f"{s:.2f} s"


def _table(head: Sequence[str], rows: Iterable[Sequence[str]], *, cls: str = "") -> str:
    """An HTML table; cells are already-escaped HTML."""
    th = "".join(f"<th>{h}</th>" for h in head)
    body = "".join("<tr>" + "".join(f"<td>{c}</td>" for c in row) + "</tr>" for row in rows)
    return f'<div class="scroll"><table class="{cls}"><thead><tr>{th}</tr></thead><tbody>{body}</tbody></table></div>'


def _img(src: str | None, alt: str, *, caption: str | None = None, cls: str = "") -> str:
    if not src:
        return f'<figure class="{cls} missing"><div class="placeholder">{_e(alt)}: not available</div></figure>'
    cap = f"<figcaption>{caption}</figcaption>" if caption else ""
    return f'<figure class="{cls}"><img src="{_e(src)}" alt="{_e(alt)}">{cap}</figure>'


_CSS = """
:root { --fg:#1d2330; --muted:#5d6675; --line:#dfe3ea; --bg:#f6f7f9; --card:#fff; --accent:#2f6fb1; }
* { box-sizing: border-box; }
body { margin:0; font:15px/1.5 system-ui,-apple-system,"Segoe UI",Roboto,Helvetica,Arial,sans-serif;
       color:var(--fg); background:var(--bg); }
header { background:#1f2a3a; color:#fff; padding:22px 0 18px; }
header h1 { margin:0 0 4px; font-size:24px; font-weight:650; }
header p { margin:0; color:#c9d3e1; }
main, .wrap { max-width:1180px; margin:0 auto; padding:0 20px; }
section { background:var(--card); border:1px solid var(--line); border-radius:8px; margin:18px 0; padding:16px 20px; }
h2 { font-size:19px; margin:0 0 10px; }
h3 { font-size:15px; margin:16px 0 8px; }
p.note, .note { color:var(--muted); font-size:13px; margin:6px 0; }
nav { font-size:13px; margin-top:10px; }
nav a { color:#c9d3e1; margin-right:14px; text-decoration:none; }
a { color:var(--accent); }
.kpis { display:grid; grid-template-columns:repeat(4,1fr); gap:10px; }
@media (max-width: 800px) { .kpis { grid-template-columns:repeat(2,1fr); } }
.kpi { border:1px solid var(--line); border-radius:6px; padding:8px 12px; background:#fbfcfd; }
.kpi b { display:block; font-size:20px; font-weight:650; }
.kpi span { color:var(--muted); font-size:12px; }
table { border-collapse:collapse; width:100%; font-size:13.5px; margin:6px 0 4px; }
th, td { border-bottom:1px solid var(--line); padding:5px 8px; text-align:right; white-space:nowrap; }
th { background:#f0f2f6; font-weight:600; }
th:first-child, td:first-child { text-align:left; }
tbody tr:nth-child(even) { background:#fafbfc; }
table.kv td:first-child { color:var(--muted); width:40%; }
table.kv td { text-align:left; white-space:normal; }
figure { margin:0; }
figure img { display:block; width:100%; height:auto; border:1px solid var(--line); border-radius:3px;
             background:#eee; }
figcaption { font-size:12px; color:var(--muted); margin-top:3px; }
.scroll { overflow-x:auto; }
.thumbs { display:grid; gap:6px; max-width:900px; }
.thumbs figcaption { text-align:center; }
.figs { display:grid; grid-template-columns:repeat(auto-fit,minmax(340px,1fr)); gap:14px; align-items:start; }
.narrow { max-width:560px; }
.wide { max-width:920px; }
.pair { display:grid; grid-template-columns:repeat(auto-fit,minmax(250px,1fr)); gap:12px; }
.modes { display:grid; grid-template-columns:repeat(auto-fit,minmax(260px,1fr)); gap:14px; }
.mode { border:1px solid var(--line); border-radius:6px; padding:8px; background:#fbfcfd; }
.mode h3 { margin:0 0 6px; font-size:14px; }
.mode .stack { display:grid; gap:6px; }
.colorbar { max-width:420px; margin:8px 0 0; }
.colorbar img { border:0; background:none; }
.warn { background:#fff7e0; border:1px solid #f0d58a; border-radius:6px; padding:6px 10px; font-size:13px;
        margin:8px 0; }
.placeholder { padding:30px 10px; text-align:center; color:var(--muted); border:1px dashed var(--line); }
footer { color:var(--muted); font-size:12px; padding:10px 0 30px; }
code { font-size:12.5px; background:#f0f2f6; padding:1px 4px; border-radius:3px; }
"""


# -- the page -----------------------------------------------------------------------------------------
def write_report(folder: str | os.PathLike, report: dict[str, Any], *, filename: str = "index.html") -> Path:
    """Write ``folder/index.html`` from the demo's report dictionary; returns its path.

    Every image path in ``report["images"]`` is relative to ``folder``; a missing entry is shown as a
    placeholder instead of a broken image.
    """
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    sections = [
        _section_summary(report),
        _section_inputs(report),
        _section_froxels(report),
        _section_classes(report),
        _section_ray_charts(report),
        _section_reduction(report),
        _section_novel(report),
        _section_depth(report),
        _section_video(report),
        _section_environment(report),
    ]
    title = report.get("title", "froxwarp report")
    scene = report.get("scene", {})
    cams = scene.get("cameras", {})
    env = report.get("environment", {})
    subtitle = (f"{cams.get('rows', '?')}×{cams.get('cols', '?')} cameras at {scene.get('width', '?')}×"
                f"{scene.get('height', '?')} px · {env.get('device', '?')} · Warp {env.get('warp', '?')} · "
                f"{_ms(report.get('total_seconds'))} in all")
    nav = "".join(f'<a href="#{a}">{t}</a>' for a, t in (
        ("summary", "Summary"), ("inputs", "Input views"), ("froxels", "Fristogram"), ("classes", "Classes"),
        ("raycharts", "Ray charts"), ("reduction", "Reduction"), ("novel", "Novel views"))
        + ((("depth", "Estimated depth"),) if report.get("depth_estimate") else ())
        + ((("video", "Video"),) if report.get("video") else ()) + (("env", "Environment"),))
    generated = datetime.datetime.now().astimezone().strftime("%Y-%m-%d %H:%M %Z")
    page = f"""<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<title>{_e(title)}</title>
<style>{_CSS}</style>
</head>
<body>
<header><div class="wrap"><h1>{_e(title)}</h1><p>{_e(subtitle)}</p><nav>{nav}</nav></div></header>
<main>
{''.join(sections)}
</main>
<footer><div class="wrap">Generated by froxwarp {_e(env.get('froxwarp', ''))} on {_e(generated)} ·
<code>{_e(report.get('command', 'froxwarp demo'))}</code> · all numbers in <a href="report.json">report.json</a>
</div></footer>
</body>
</html>
"""
    path = folder / filename
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(page, encoding="utf-8")
    os.replace(tmp, path)
    return path


def _section_summary(r: dict) -> str:
    field = r.get("field", {})
    scene = r.get("scene", {})
    rt = r.get("round_trip", {})
    kpis = [
        (_num(scene.get("rays")), "captured rays"),
        (f'{_num(field.get("froxels"))}', f'froxels ({_num(field.get("rays_per_froxel"), 2)} rays each on average)'),
    ]
    fr = r.get("fristogram", {})
    if "fraction_seen_by_all" in fr:
        kpis.append((_pct(fr["fraction_seen_by_all"], 1), "froxels seen by all cameras"))
    counts = r.get("classification", {}).get("counts", {})
    if counts:
        total = max(1, sum(counts.values()))
        kpis.append((_pct(counts.get("lambertian", 0) / total, 1), "lambertian froxels"))
    if "adaptive" in rt:
        a = rt["adaptive"]
        kpis.append((_pct(a.get("kept_fraction_of_capture")), "rays kept (adaptive)"))
        kpis.append((_num(a.get("ssim_mean")), "SSIM (adaptive, mean)"))
    loo = r.get("leave_one_out", {}).get("methods", {})
    if "froxels (full)" in loo and "DIBR (4 views)" in loo:
        kpis.append((f'{_num(loo["froxels (full)"].get("ssim"), 3)} / {_num(loo["DIBR (4 views)"].get("ssim"), 3)}',
                     "leave-one-out SSIM: froxels / DIBR"))
    kpis.append((_ms(r.get("total_seconds")), "demo wall time"))
    cards = "".join(f'<div class="kpi"><b>{v}</b><span>{_e(k)}</span></div>' for v, k in kpis)
    g = r.get("grid", {})
    text = (f"The light field of {_e(scene.get('name', 'the scene'))} ({_num(scene.get('rays'))} rays, "
            f"baseline {_num(scene.get('baseline_m'), 3)} m) was turned into {_num(field.get('froxels'))} froxels "
            f"on the native raster: one reference pixel laterally, one pixel of disparity across the baseline in "
            f"depth (at 3 m a froxel is {_num(1000 * g.get('froxel_width_at_3m_m', float('nan')), 1)} mm wide and "
            f"{_num(1000 * g.get('froxel_depth_at_3m_m', float('nan')), 0)} mm deep; everything beyond "
            f"{_num(g.get('disparity_limit_depth_m'), 1)} m falls into one slice).")
    return f'<section id="summary"><h2>Summary</h2><div class="kpis">{cards}</div><p class="note">{text}</p></section>'


def _section_inputs(r: dict) -> str:
    scene = r.get("scene", {})
    cols = scene.get("cameras", {}).get("cols", 4)
    thumbs = r.get("images", {}).get("inputs", [])
    items = "".join(_img(t["png"], f"camera {t['camera']}", caption=f"cam {t['camera']} (row {t['row']}, col "
                                                                       f"{t['col']})") for t in thumbs)
    mats = scene.get("materials", {})
    mat_text = ", ".join(f"{v} {k}" for k, v in mats.items()) if mats else ""
    return (f'<section id="inputs"><h2>Scene and input views</h2>'
            f'<p class="note">The classroom scene rendered with pyrender for a planar '
            f'{scene.get("cameras", {}).get("rows")}×{cols} array ({_num(scene.get("spacing_m"), 3)} m spacing, '
            f'{_num(scene.get("hfov_deg"), 0)}° field of view, seed {_e(scene.get("seed"))}, sensor noise σ = {_num(scene.get("noise_sigma"), 1)}): colour '
            f'and planar depth per camera. Objects: {_e(mat_text)}. Camera k = row · cols + col.</p>'
            f'<div class="thumbs" style="grid-template-columns:repeat({int(cols)},1fr)">{items}</div></section>')


def _section_froxels(r: dict) -> str:
    figs = r.get("images", {}).get("figures", {})
    fr = r.get("fristogram", {})
    frr = r.get("fristogram_rays", {})
    text = (f"Of {_num(fr.get('num_froxels'))} froxels, {_pct(fr.get('fraction_seen_by_all'), 1)} are seen by all "
            f"{_e(fr.get('num_cameras'))} cameras; the median froxel is seen by {_e(fr.get('median'))} cameras "
            f"(mean {_num(fr.get('mean'), 2)}) and holds {_e(frr.get('median'))} rays "
            f"(mean {_num(frr.get('mean'), 2)}).")
    if fr.get("froxels") is not None and fr.get("froxels") == frr.get("froxels") and \
            fr.get("values") == frr.get("values"):
        text += (" The two histograms are identical here: no camera puts more than one ray into a froxel, so every "
                 "froxel holds exactly one ray per camera that sees it. They part where a camera's neighbouring "
                 "pixels share a froxel (a coarser raster, surfaces at grazing angles).")
    body = (_img(figs.get("fristogram"), "fristogram", caption="Fristogram: froxels by distinct cameras (histogram "
                                                                "and cumulative fraction, paper fig. 5)")
            + _img(figs.get("fristogram_rays"), "rays per froxel", caption="Froxels by rays per froxel"))
    return (f'<section id="froxels"><h2>Fristogram</h2><p class="note">{text}</p><div class="figs">{body}</div>'
            "</section>")


def _section_classes(r: dict) -> str:
    figs = r.get("images", {}).get("figures", {})
    c = r.get("classification", {})
    counts = c.get("counts", {})
    rays = c.get("ray_counts", {})
    total = max(1, sum(counts.values()))
    total_rays = max(1, sum(rays.values()))
    rows = [[_e(k), _num(v), _pct(v / total, 1), _num(rays.get(k, 0)), _pct(rays.get(k, 0) / total_rays, 1)]
            for k, v in counts.items()]
    table = _table(["class", "froxels", "share", "rays", "share of rays"], rows)
    warnings = "".join(f'<div class="warn">{_e(w)}</div>' for w in c.get("warnings", []))
    conf = r.get("material_confusion", {})
    conf_rows = []
    for method, m in conf.items():
        cc = m.get("counts", {})
        conf_rows.append([f"{_e(method)}{' (used)' if method == c.get('method') else ''}",
                          _num(cc.get("lambertian")), _num(cc.get("outlier")), _num(cc.get("non-lambertian")),
                          _num(m.get("tpr"), 3), _num(m.get("tnr"), 3), _num(m.get("balanced_accuracy"), 3),
                          _num(m.get("balanced_accuracy_rays"), 3)])
    conf_table = ""
    if conf_rows:
        conf_table = ("<h3>Accuracy against the scene's materials</h3>"
                      '<p class="note">Ground truth: the majority material of each froxel\'s rays. View-dependent '
                      "(glossy, metal) froxels should not be lambertian (TPR), diffuse ones should (TNR); balanced "
                      "accuracy = (TPR + TNR) / 2, 0.5 for a constant answer; the last column weights froxels by "
                      "their rays.</p>"
                      + _table(["method", "lambertian", "outlier", "non-lambertian", "TPR", "TNR", "balanced acc.",
                                "balanced acc. (rays)"], conf_rows))
        degrees = conf.get("model", {}).get("degree_counts")
        if degrees:
            names = {"-1": "no direction model", "0": "constant", "1": "linear in the direction",
                     "2": "quadratic in the direction", "3": "none of them fits"}
            conf_table += ('<p class="note">Method <code>model</code> chose per froxel the colour model its rays '
                           "support (the SH degree the Gaussian export uses): "
                           + ", ".join(f"{_e(names.get(k, k))} {_num(v)}" for k, v in degrees.items()) + ".</p>")
    text = (f"Method <code>{_e(c.get('method'))}</code>, τσ = {_num(c.get('std_threshold'), 1)}, "
            f"τz = {_num(c.get('z_threshold'), 1)} (8-bit scale): lambertian if the colour spread σ ≤ τσ, "
            "outlier "
            "if only a few rays lie beyond τz and the rest pass, non-lambertian otherwise, undetermined with "
            "fewer than 2 rays.")
    fig = _img(figs.get("class_distribution"), "class distribution",
               caption="Froxels of each class by rays per froxel (paper fig. 6)")
    mat_fig = ""
    if figs.get("material_classes"):
        mat_fig = _img(figs["material_classes"], "classes per material kind",
                       caption="Class shares of the froxels of each material kind, per classification method")
    return (f'<section id="classes"><h2>Class distribution</h2><p class="note">{text}</p>{warnings}'
            f'<div class="figs">{fig}<div>{table}</div></div>{conf_table}{mat_fig}</section>')


def _section_ray_charts(r: dict) -> str:
    figs = r.get("images", {}).get("figures", {})
    ex = r.get("example_froxels", {})
    text = ("The rays of one well-observed froxel per class (paper fig. 2): each ray's colour by capture camera. "
            "Example froxels: " + ", ".join(f"{_e(k)} #{_e(v)}" for k, v in ex.items()) + ".")
    return (f'<section id="raycharts"><h2>Froxel ray charts</h2><p class="note">{text}</p>'
            f'{_img(figs.get("ray_charts"), "ray charts", cls="wide")}</section>')


def _section_reduction(r: dict) -> str:
    rt = r.get("round_trip", {})
    images = r.get("images", {})
    renders = images.get("renders", {})
    captured = r.get("scene", {}).get("rays")
    rows = []
    for name, m in rt.items():
        rows.append([_e(name), _num(m.get("rays")), _pct(m.get("kept_fraction_of_capture")),
                     _num(m.get("ssim_mean")), _num(m.get("ssim_min")), _psnr(m.get("psnr_mean")),
                     _psnr(m.get("psnr_min")), _ms(m.get("reduce_seconds")), _ms(m.get("render_seconds_per_view"))])
    table = _table(["mode", "rays kept", "of captured", "SSIM mean", "SSIM min", "PSNR mean", "PSNR min", "reduce",
                    "render / view"], rows)
    view = r.get("scene", {}).get("view")
    gain = r.get("diff_gain", 4)
    cards = [f'<div class="mode"><h3>input (camera {_e(view)})</h3><div class="stack">'
             f'{_img(images.get("renders_input"), "input view", caption="captured view")}</div></div>']
    for name, im in renders.items():
        m = rt.get(name, {})
        per = {p["camera"]: p for p in m.get("per_view", [])}.get(view, {})
        cap = (f"{_num(m.get('rays'))} rays ({_pct(m.get('kept_fraction_of_capture'), 1)}) · SSIM "
               f"{_num(per.get('ssim'))} · PSNR {_psnr(per.get('psnr'))}")
        cards.append(f'<div class="mode"><h3>{_e(name)}</h3><div class="stack">'
                     f'{_img(im.get("render"), name + " render", caption=cap)}'
                     f'{_img(im.get("diff"), name + " difference", caption=f"|render − input| × {gain:g}")}'
                     "</div></div>")
    bar = _img(images.get("colorbar"), "difference colour bar", cls="colorbar")
    text = (f"Every original view is rendered back from the full froxel field and from each reduced field "
            f"(splatting, the capture cameras nearest to the target blended) and compared with the captured "
            f"view ({_num(captured)} captured rays; SSIM and PSNR over all views, PSNR ∞ = identical, "
            f"“lossless” = above {LOSSLESS_PSNR_DB:.0f} dB: only float rounding, far below one 8-bit level). "
            "mean-all / median-all keep one ray per froxel (paper fig. 7c), median-lambertian one ray for "
            "lambertian froxels and all others (fig. 7d), adaptive also reduces outlier froxels to their inlier "
            "median plus the outlier rays.")
    text += _same_rows_note(r)
    text += (" For comparison, the paper's classroom (4×4 cameras at 1920×1200, 36,864,000 rays) kept 8.64 % of "
             "the rays at SSIM 0.964 with one ray per froxel and 28.4 % at SSIM 0.984 with lambertian froxels "
             "reduced (τσ = 2, τz = 4).")
    red_fig = _img(images.get("figures", {}).get("reduction"), "rays kept per mode",
                   caption="Rays kept per reduction mode (% of the captured rays) and mean SSIM", cls="narrow")
    return (f'<section id="reduction"><h2>Reduction and round trip</h2><p class="note">{text}</p>{table}{red_fig}'
            f'<h3>Renders of camera {_e(view)} and difference images</h3><div class="modes">{"".join(cards)}</div>'
            f"{bar}</section>")


def _same_rows_note(r: dict) -> str:
    """Why median-lambertian and adaptive keep the same rays, when they do: no froxel is an outlier."""
    rt = r.get("round_trip", {})
    a, b = rt.get("median-lambertian"), rt.get("adaptive")
    c = r.get("classification", {})
    if not a or not b or a.get("rays") != b.get("rays") or c.get("counts", {}).get("outlier", 0):
        return ""
    why = [w for w in c.get("warnings", []) if "unreachable" in w]
    return (" <b>median-lambertian and adaptive are identical here</b>: adaptive differs only on outlier froxels, "
            "and no froxel was classified outlier"
            + (f" (the warning under Class distribution: {_e(why[0])})" if why else "") + ".")


def _section_novel(r: dict) -> str:
    loo = r.get("leave_one_out", {})
    images = r.get("images", {})
    li = images.get("leave_one_out", {})
    gain = r.get("diff_gain", 4)
    parts = []
    if loo:
        rows = [[_e(n), _num(m.get("ssim")), _psnr(m.get("psnr")), _pct(m.get("coverage"), 1), _num(m.get("rays")),
                 _ms(m.get("render_seconds"))] for n, m in loo.get("methods", {}).items()]
        parts.append(f"<h3>Leave-one-out: camera {_e(loo.get('camera'))}</h3>"
                     '<p class="note">The light field without this camera is froxelized (or, for DIBR, its 4 nearest '
                     "remaining views are forward-warped with their depth) and the missing view is rendered and "
                     "compared with the captured one.</p>"
                     + _table(["method", "SSIM", "PSNR", "coverage", "rays used", "render"], rows))
        cards = [f'<div class="mode"><h3>captured (held out)</h3><div class="stack">'
                 f'{_img(li.get("truth"), "held-out view")}</div></div>']
        for name, im in li.get("methods", {}).items():
            m = loo.get("methods", {}).get(name, {})
            cap = f"SSIM {_num(m.get('ssim'))} · PSNR {_psnr(m.get('psnr'))}"
            cards.append(f'<div class="mode"><h3>{_e(name)}</h3><div class="stack">'
                         f'{_img(im.get("render"), name, caption=cap)}'
                         f'{_img(im.get("diff"), name + " difference", caption=f"|render − captured| × {gain:g}")}'
                         "</div></div>")
        parts.append(f'<div class="modes">{"".join(cards)}</div>')
    nv = r.get("novel_views", {}).get("poses", {})
    ni = images.get("novel", {})
    for pose, entry in nv.items():
        im = ni.get(pose, {})
        pos = ", ".join(f"{v:.2f}" for v in entry.get("position", []))
        gt = entry.get("ground_truth")
        look = entry.get("look_at")
        look_text = ", looking at " + ", ".join(f"{v:.1f}" for v in look) if look else ""
        head = f"<h3>Novel pose: {_e(pose)} (position {pos} m{look_text})</h3>"
        note = ("Ground truth rendered by pyrender at the same pose." if gt else
                "No capture camera and no ground truth here: the pose moves into the room and turns, so "
                "disocclusions appear as holes (black).")
        rows = [[_e(n), _num(m.get("ssim")), _psnr(m.get("psnr")) if "psnr" in m else "–", _pct(m.get("coverage"), 1)]
                for n, m in entry.get("methods", {}).items()]
        cards = []
        if im.get("truth"):
            cards.append(f'<div class="mode"><h3>ground truth</h3><div class="stack">{_img(im["truth"], "truth")}'
                         "</div></div>")
        for name, mi in im.get("methods", {}).items():
            m = entry.get("methods", {}).get(name, {})
            cap = f"SSIM {_num(m.get('ssim'))} · PSNR {_psnr(m.get('psnr'))}" if "ssim" in m else \
                f"coverage {_pct(m.get('coverage'), 1)}"
            diff = _img(mi["diff"], name + " difference", caption=f"|render − truth| × {gain:g}") if mi.get("diff") \
                else ""
            cards.append(f'<div class="mode"><h3>{_e(name)}</h3><div class="stack">'
                         f'{_img(mi.get("render"), name, caption=cap)}{diff}</div></div>')
        parts.append(head + f'<p class="note">{note}</p>'
                     + (_table(["method", "SSIM", "PSNR", "coverage"], rows) if gt else "")
                     + f'<div class="modes">{"".join(cards)}</div>')
    return f'<section id="novel"><h2>Novel views</h2>{"".join(parts)}</section>'


def _section_depth(r: dict) -> str:
    """Depth estimated from the colour alone against the true depth: maps, HCI scores, what it does downstream."""
    d = r.get("depth_estimate")
    if not d:
        return ""
    images = r.get("images", {}).get("depth", {})
    sc = d.get("scores", {})
    info = d.get("info", {})
    ds = d.get("downstream", {})
    gain = r.get("diff_gain", 4)
    near, far = (info.get("depth_range_m") or [None, None])[:2]
    far_text = "∞" if far is None else _num(far, 2) + " m"
    text = (f"The same light field with its depth thrown away: depth estimated from the colour alone "
            f"(<code>froxwarp.estimate_depth</code>, views <code>{_e(d.get('views'))}</code>: "
            f"{_num(info.get('views_per_camera_mean'), 1)} matching views per camera, {_num(info.get('num_slices'))} "
            f"slices from {_num(near, 2)} m to {far_text}, {_ms(info.get('seconds'))} on "
            f"{_e(info.get('device'))}), {_pct(d.get('valid_fraction'), 1)} of the rays estimated (the rest NaN: "
            f"unreliable, not binned), {_pct(d.get('background_fraction'), 1)} background (∞; true depth: "
            f"{_pct(d.get('true_background_fraction'), 1)}).")
    warns = "".join(f'<div class="warn">{_e(w)}</div>' for w in d.get("warnings", []))
    fig = _img(images.get("maps"), "estimated and true depth",
               caption=f"Camera {_e(sc.get('view'))}. Top: true and estimated depth (colours uniform in 1/depth, "
                       f"magenta = no estimate) and the disparity error in pixels between adjacent views (blue: "
                       f"estimate too far, red: too near; saturates at ±{_num(d.get('error_range_px'), 2)} px; "
                       "black = no estimate). Bottom: the class of each ray's froxel with true and with estimated "
                       "depth (black: no ray), and the estimate's confidence.", cls="wide")
    names = [("badpix_0.07", "BadPix(0.07)"), ("badpix_0.03", "BadPix(0.03)"), ("badpix_0.01", "BadPix(0.01)")]
    rows = []
    for label, key in (("centre view (camera " + _e(sc.get("view")) + ")", "centre_view"),
                       ("mean over all views", "mean_over_views")):
        s = sc.get(key, {})
        rows.append([label] + [_num(s.get(k), 2) + " %" for k, _ in names]
                    + [_num(s.get("mse_x100"), 3), _num(s.get("median_abs_error_px"), 3),
                       _num(s.get("coverage"), 1) + " %"])
    scores = _table(["", *(n for _, n in names), "MSE × 100", "median |error| (px)", "estimated"], rows)
    score_note = (f"The HCI 4D light-field benchmark's scores (Honauer et al. 2016): disparity error in pixels between "
                  f"adjacent views ({_num(sc.get('pitch_m'), 3)} m pitch, f = {_num(sc.get('focal_px'), 1)} px), "
                  "BadPix(t) = share of pixels with |error| > t (a pixel without an estimate counts as bad), "
                  f"MSE × 100 over the estimated pixels; {_e(sc.get('boundary_px'))} px along the border left out.")

    def pair_row(label, p, fmt):
        return [label, fmt(p.get("true")), fmt(p.get("estimated"))]

    agree = ds.get("class_agreement", {})
    mats = ds.get("material_balanced_accuracy", {})
    down = [pair_row("froxels", ds.get("froxels", {}), _num), pair_row("rays binned", ds.get("rays_binned", {}), _num),
            pair_row("balanced accuracy against the materials", mats, lambda v: _num(v, 3))]
    for name, p in ds.get("rays_kept", {}).items():
        if name != "full":
            down.append(pair_row(f"rays kept: {_e(name)}", p, _pct))
    for name, p in ds.get("view_ssim", {}).items():
        down.append(pair_row(f"SSIM of camera {_e(sc.get('view'))}: {_e(name)}", p, _num))
    loo = ds.get("leave_one_out", {})
    for name, p in loo.items():
        down.append([f"leave-one-out SSIM: {_e(name)}", _num(p["true"].get("ssim")), _num(p["estimated"].get("ssim"))])
        down.append([f"leave-one-out PSNR: {_e(name)}", _psnr(p["true"].get("psnr")),
                     _psnr(p["estimated"].get("psnr"))])
    down_table = _table(["", "true depth", "estimated depth"], down)
    down_note = (f"The same pipeline with each depth. Classes of the rays: {_pct(agree.get('same_class'), 1)} of the "
                 f"{_num(agree.get('rays_compared'))} rays binned in both fields are in a froxel of the same class "
                 f"({_pct(agree.get('same_class_determined'), 1)} of those determined in both). Rays kept are shares "
                 "of the captured rays. The original view is scored against the captured colour where the true depth "
                 "is valid. Leave-one-out: camera " + _e(d.get("leave_one_out", {}).get("camera")) + " is held out and "
                 "the depth of the others is estimated without it; DIBR warps its 4 nearest remaining views with "
                 "the same depth.")
    conf = agree.get("confusion", {})
    if conf:
        cols = list(next(iter(conf.values())).keys())
        conf_rows = [[_e(t)] + [_num(v) for v in row.values()] for t, row in conf.items()]
        conf_table = ("<h3>Rays by class: true depth (rows) × estimated depth (columns)</h3>"
                      + _table(["true ↓ · estimated →", *(_e(c) for c in cols)], conf_rows))
    else:
        conf_table = ""
    li = images.get("leave_one_out", {})
    loo_rows = d.get("leave_one_out", {}).get("methods", {})
    cards = []
    for name, im in li.items():
        m = loo_rows.get(name, {})
        cap = f"SSIM {_num(m.get('ssim'))} · PSNR {_psnr(m.get('psnr'))}"
        cards.append(f'<div class="mode"><h3>{_e(name)}, estimated depth</h3><div class="stack">'
                     f'{_img(im.get("render"), name, caption=cap)}'
                     f'{_img(im.get("diff"), name + " difference", caption=f"|render − captured| × {gain:g}")}'
                     "</div></div>")
    loo_note = d.get("leave_one_out", {}).get("note")
    loo_cards = (f"<h3>Leave-one-out with estimated depth: camera {_e(d.get('leave_one_out', {}).get('camera'))}</h3>"
                 + (f'<div class="warn">{_e(loo_note)}</div>' if loo_note else "")
                 + f'<div class="modes">{"".join(cards)}</div>') if cards else ""
    return (f'<section id="depth"><h2>Estimated depth</h2><p class="note">{text}</p>{warns}{fig}'
            f'<h3>Depth scores against the true depth</h3><p class="note">{score_note}</p>{scores}'
            f'<h3>Downstream: true vs estimated depth</h3><p class="note">{down_note}</p>{down_table}{conf_table}'
            f"{loo_cards}</section>")


def _section_video(r: dict) -> str:
    v = r.get("video")
    if not v:
        return ""
    imgs = r.get("images", {}).get("video", {})
    sub = v["subframing"]
    text = (f"The animated classroom over {v['frames']} frames at {v['frame_rate']:g} fps, captured with column-"
            f"group sub-framing and streamed in windows of {v['window']} frames. Scene points: "
            + ", ".join(f"{_e(k)} {n:,}" for k, n in v["points"].items())
            + f". Rays: {v['rays']:,} captured, {v['rays_4d']:,} after the 4D reduction frame by frame, "
            f"{v['rays_5d']:,} after the 5D reduction (static points stored once per window). Original views at "
            f"every frame: SSIM min {_num(v['ssim_original_views']['min'])}, mean "
            f"{_num(v['ssim_original_views']['mean'])}.")
    rows = [(_e(p), _num(sub[p]["centroid_px"], 2), _num(sub[p]["iou"], 3)) for p in ("sync", "columns") if p in sub]
    table = _table(("capture", "globe centroid error (px)", "IoU"), rows)
    figs = "".join(_img(imgs.get(k), k, caption=c) for k, c in (
        ("timelines", "Ray colour per camera over time (paper fig. 9)"),
        ("comparison", "The same sub-frame time, synchronous vs sub-framed capture (paper fig. 10)")))
    note = (f"The moving globe seen from the array centre at {len(sub['times'])} sub-frame times, against "
            "pyrender's truth (lower error is better).")
    return (f'<section id="video"><h2>Light-field video</h2><p class="note">{text}</p><p class="note">{note}</p>'
            f'{table}<div class="figs">{figs}</div></section>')


def _section_environment(r: dict) -> str:
    env = r.get("environment", {})
    timings = r.get("timings", {})
    env_rows = [[_e(k), _e(v)] for k, v in env.items()]
    t_rows = [[_e(k), _ms(v)] for k, v in timings.items()]
    t_rows.append(["<b>total (wall)</b>", f"<b>{_ms(r.get('total_seconds'))}</b>"])
    note = ("Stage times include the first-use compilation (or cache load) of the Warp kernels; "
            "<code>froxwarp bench</code> times warm runs.")
    return (f'<section id="env"><h2>Environment and timings</h2><div class="figs">'
            f'<div>{_table(["", ""], env_rows, cls="kv")}</div>'
            f'<div>{_table(["stage", "seconds"], t_rows)}<p class="note">{note}</p></div></div></section>')
