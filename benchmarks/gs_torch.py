"""Pure-torch pieces of the 3DGS training benchmark (``benchmarks/gs_train.py``) that gsplat has only in CUDA.

* :func:`rasterize` — a differentiable splatting rasterizer with gsplat's ``rasterization`` interface and
  returns (``render_colors [C, H, W, 3]``, ``render_alphas [C, H, W, 1]``, ``info`` with ``means2d``, ``radii``,
  ``width``, ``height``, ``n_cameras``, ``gaussian_ids``: what gsplat's ``DefaultStrategy`` reads). The
  projection, covariances and spherical harmonics are gsplat's own reference torch implementations
  (``gsplat.cuda._torch_impl``: ``_quat_scale_to_covar_preci``, ``_fully_fused_projection``,
  ``_spherical_harmonics``); gsplat 1.5.3's torch ``_rasterization`` still calls CUDA for the tile
  intersection and needs nerfacc, so the compositing is written here: per band of 16 image rows, the
  Gaussians whose 3.33σ box meets the band, sorted by depth, ``alpha = min(0.999, o · exp(−σ))`` dropped below
  1/255 or where ``σ < 0``, front-to-back ``T = Π(1 − alpha)`` stopped where ``T`` would fall to 1e-4 — gsplat's
  per-pixel rules, with pixel centres at ``+0.5`` as gsplat has them. Dense per band: for the CPU tests and
  small scenes only (memory grows with band pixels × Gaussians in the band).
* :func:`ssim` — SSIM with the 11-pixel Gaussian window (σ = 1.5) and ``padding="valid"``, as
  ``fused_ssim`` computes it in gsplat's ``simple_trainer.py``.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F

__all__ = ["exponential_gamma", "gaussian_sh0", "log_nearest_scale", "rasterize", "ssim"]

#: Image rows composited together on the CPU.
BAND = 16
ALPHA_MIN = 1.0 / 255.0
ALPHA_MAX = 0.999
T_MIN = 1e-4


def rasterize(means, quats, scales, opacities, colors, viewmats, Ks, width: int, height: int, *,
              sh_degree: int | None = None, near_plane: float = 0.01, far_plane: float = 1e10, eps2d: float = 0.3,
              backgrounds=None, **_ignored):
    """Render C cameras (``viewmats`` [C, 4, 4] world→camera, ``Ks`` [C, 3, 3]) of N Gaussians (activated
    ``scales``, ``opacities``; ``colors`` [N, K, 3] SH coefficients with ``sh_degree``, or [N, 3] colours)."""
    from gsplat.cuda._torch_impl import _fully_fused_projection, _quat_scale_to_covar_preci, _spherical_harmonics

    C = viewmats.shape[0]
    covars, _ = _quat_scale_to_covar_preci(quats, scales, True, False, triu=False)
    radii, means2d, depths, conics, _ = _fully_fused_projection(
        means, covars, viewmats, Ks, width, height, eps2d=eps2d, near_plane=near_plane, far_plane=far_plane)
    if sh_degree is None:
        rgb = colors[None].expand(C, -1, -1)
    else:
        campos = torch.linalg.inv(viewmats)[:, :3, 3]
        dirs = means[None] - campos[:, None]
        rgb = _spherical_harmonics(sh_degree, dirs, colors[None].expand(C, -1, -1, -1))
        rgb = torch.clamp_min(rgb + 0.5, 0.0)
    images, alphas = [], []
    for c in range(C):
        image, alpha = _composite(means2d[c], conics[c], rgb[c], opacities, depths[c], radii[c], width, height)
        if backgrounds is not None:
            image = image + (1.0 - alpha) * backgrounds[c]
        images.append(image)
        alphas.append(alpha)
    info = {"means2d": means2d, "radii": radii, "depths": depths, "conics": conics, "width": width,
            "height": height, "n_cameras": C, "gaussian_ids": None}
    return torch.stack(images), torch.stack(alphas), info


def _composite(means2d, conics, rgb, opacities, depths, radii, width, height):
    device = means2d.device
    visible = torch.nonzero((radii > 0).all(dim=-1)).squeeze(1)
    visible = visible[torch.argsort(depths[visible])]
    m2, con, col, op, r = means2d[visible], conics[visible], rgb[visible], opacities[visible], radii[visible]
    px = torch.arange(width, device=device, dtype=means2d.dtype) + 0.5
    rows_img, rows_alpha = [], []
    for y0 in range(0, height, BAND):
        y1 = min(height, y0 + BAND)
        inside = ((m2[:, 1] + r[:, 1]) > y0) & ((m2[:, 1] - r[:, 1]) < y1)
        sel = torch.nonzero(inside).squeeze(1)
        n_rows = y1 - y0
        if sel.numel() == 0:
            rows_img.append(torch.zeros(n_rows, width, 3, device=device, dtype=means2d.dtype))
            rows_alpha.append(torch.zeros(n_rows, width, 1, device=device, dtype=means2d.dtype))
            continue
        py = torch.arange(y0, y1, device=device, dtype=means2d.dtype) + 0.5
        yy, xx = torch.meshgrid(py, px, indexing="ij")
        dx = xx.reshape(-1, 1) - m2[sel, 0][None]  # [P, M]
        dy = yy.reshape(-1, 1) - m2[sel, 1][None]
        a, b, cc = con[sel, 0][None], con[sel, 1][None], con[sel, 2][None]
        sigma = 0.5 * (a * dx * dx + cc * dy * dy) + b * dx * dy
        alpha = torch.clamp_max(op[sel][None] * torch.exp(-sigma), ALPHA_MAX)
        alpha = torch.where((sigma >= 0) & (alpha >= ALPHA_MIN), alpha, torch.zeros_like(alpha))
        t_incl = torch.cumprod(1.0 - alpha, dim=1)
        t_excl = torch.cat([torch.ones_like(t_incl[:, :1]), t_incl[:, :-1]], dim=1)
        weight = alpha * t_excl * (t_incl > T_MIN)
        rows_img.append((weight @ col[sel]).reshape(n_rows, width, 3))
        rows_alpha.append(weight.sum(dim=1).reshape(n_rows, width, 1))
    return torch.cat(rows_img), torch.cat(rows_alpha)


def _gaussian_window(size: int = 11, sigma: float = 1.5, *, device=None, dtype=torch.float32):
    x = torch.arange(size, device=device, dtype=dtype) - (size - 1) / 2.0
    g = torch.exp(-(x * x) / (2.0 * sigma * sigma))
    g = g / g.sum()
    return (g[:, None] * g[None, :])[None, None]


def ssim(x, y):
    """Mean SSIM of images ``x``, ``y`` [B, 3, H, W] (0–1), 11-pixel Gaussian window, σ = 1.5, valid padding."""
    channels = x.shape[1]
    w = _gaussian_window(device=x.device, dtype=x.dtype).expand(channels, 1, -1, -1)
    mu_x = F.conv2d(x, w, groups=channels)
    mu_y = F.conv2d(y, w, groups=channels)
    sxx = F.conv2d(x * x, w, groups=channels) - mu_x * mu_x
    syy = F.conv2d(y * y, w, groups=channels) - mu_y * mu_y
    sxy = F.conv2d(x * y, w, groups=channels) - mu_x * mu_y
    c1, c2 = 0.01 ** 2, 0.03 ** 2
    num = (2 * mu_x * mu_y + c1) * (2 * sxy + c2)
    den = (mu_x * mu_x + mu_y * mu_y + c1) * (sxx + syy + c2)
    return (num / den).mean()


def gaussian_sh0(rgb):
    """3DGS's ``rgb_to_sh``: the DC coefficient of a 0–1 colour."""
    return (rgb - 0.5) / 0.28209479177387814


def log_nearest_scale(points, k: int = 3):
    """simple_trainer's initial scales: log of the RMS distance to the ``k`` nearest neighbours (isotropic)."""
    import numpy as np
    from scipy.spatial import cKDTree

    pts = np.asarray(points, dtype=np.float64)
    if len(pts) <= 1:
        return torch.zeros(len(pts), 3)
    dist, _ = cKDTree(pts).query(pts, k=min(k + 1, len(pts)))
    d = np.sqrt(np.mean(dist[:, 1:] ** 2, axis=1))
    d = np.maximum(d, 1e-7)
    return torch.from_numpy(np.log(d)).float()[:, None].repeat(1, 3)


def exponential_gamma(steps: int) -> float:
    """simple_trainer's means learning-rate decay: × 0.01 over ``steps``."""
    return 0.01 ** (1.0 / max(1, steps)) if steps > 0 else 1.0

