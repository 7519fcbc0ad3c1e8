"""SSIM and PSNR on the Warp device, for benchmark sweeps that score many full-size renders.

Same definition as :mod:`froxwarp.metrics` (scikit-image's reference): 7×7 uniform window with
``reflect`` borders (edge pixel repeated, as ``scipy.ndimage.uniform_filter``), sample covariance
(N/(N−1)), K1 = 0.01, K2 = 0.03, data range 1, mean of the SSIM map after cropping 3 pixels at each
border, averaged over RGB; PSNR = 10·log10(1/MSE). Everything in float64; both images are clipped to
[0, 1]. The render stays on the device (``RenderResult.color_array``); references are uploaded once.
The row sums that make the mean are added in a fixed order, so results are deterministic.

``froxwarp.metrics`` computes on the host with scipy (about 3 s for one 1920×1200 image here); this
does the same on the GPU in milliseconds. :class:`DeviceQuality` can cross-check a few images against
``froxwarp.metrics`` and records the largest difference.
"""

from __future__ import annotations

import numpy as np
import warp as wp

wp.set_module_options({"enable_backward": False})

__all__ = ["DeviceQuality"]

_R = wp.constant(3)  # window radius (7×7)


@wp.func
def _reflect(i: int, n: int) -> int:
    # scipy 'reflect' (half-sample symmetric): -1 → 0, -2 → 1, n → n-1, n+1 → n-2 (radius < n)
    if i < 0:
        return -i - 1
    if i >= n:
        return 2 * n - i - 1
    return i


@wp.func
def _clip01(v: wp.vec3) -> wp.vec3d:
    return wp.vec3d(wp.float64(wp.clamp(v[0], 0.0, 1.0)), wp.float64(wp.clamp(v[1], 0.0, 1.0)),
                    wp.float64(wp.clamp(v[2], 0.0, 1.0)))


@wp.func
def _ref01(c: wp.vec3ub) -> wp.vec3d:
    s = wp.float32(255.0)
    return wp.vec3d(wp.float64(wp.float32(c[0]) / s), wp.float64(wp.float32(c[1]) / s),
                    wp.float64(wp.float32(c[2]) / s))


@wp.kernel
def _rows(img: wp.array2d(dtype=wp.vec3), ref: wp.array2d(dtype=wp.vec3ub),
          sx: wp.array2d(dtype=wp.vec3d), sy: wp.array2d(dtype=wp.vec3d), sxx: wp.array2d(dtype=wp.vec3d),
          syy: wp.array2d(dtype=wp.vec3d), sxy: wp.array2d(dtype=wp.vec3d)):
    i, j = wp.tid()
    w = img.shape[1]
    ax = wp.vec3d()
    ay = wp.vec3d()
    axx = wp.vec3d()
    ayy = wp.vec3d()
    axy = wp.vec3d()
    for d in range(-_R, _R + 1):
        jj = _reflect(j + d, w)
        x = _clip01(img[i, jj])
        y = _ref01(ref[i, jj])
        ax += x
        ay += y
        axx += wp.cw_mul(x, x)
        ayy += wp.cw_mul(y, y)
        axy += wp.cw_mul(x, y)
    sx[i, j] = ax
    sy[i, j] = ay
    sxx[i, j] = axx
    syy[i, j] = ayy
    sxy[i, j] = axy


@wp.func
def _ssim1(ux: wp.float64, uy: wp.float64, uxx: wp.float64, uyy: wp.float64, uxy: wp.float64) -> wp.float64:
    cov = wp.float64(49.0) / wp.float64(48.0)  # float64 division: literals are emitted as float32
    vx = cov * (uxx - ux * ux)
    vy = cov * (uyy - uy * uy)
    vxy = cov * (uxy - ux * uy)
    c1 = wp.float64(1.0) / wp.float64(10000.0)  # (0.01 · 1)²
    c2 = wp.float64(9.0) / wp.float64(10000.0)  # (0.03 · 1)²
    return ((wp.float64(2.0) * ux * uy + c1) * (wp.float64(2.0) * vxy + c2)) / (
        (ux * ux + uy * uy + c1) * (vx + vy + c2))


@wp.kernel
def _cols(img: wp.array2d(dtype=wp.vec3), ref: wp.array2d(dtype=wp.vec3ub),
          sx: wp.array2d(dtype=wp.vec3d), sy: wp.array2d(dtype=wp.vec3d), sxx: wp.array2d(dtype=wp.vec3d),
          syy: wp.array2d(dtype=wp.vec3d), sxy: wp.array2d(dtype=wp.vec3d), mask: wp.array2d(dtype=wp.uint8),
          use_mask: int, ssim_map: wp.array2d(dtype=wp.vec3d), ssim_n: wp.array2d(dtype=wp.float64),
          sq_map: wp.array2d(dtype=wp.vec3d), sq_n: wp.array2d(dtype=wp.float64)):
    # per pixel: the SSIM map inside the crop and the squared error (zero where masked out)
    i, j = wp.tid()
    h = img.shape[0]
    w = img.shape[1]
    valid = True
    if use_mask != 0:  # never index the 1×1 placeholder passed when there is no mask
        if mask[i, j] == wp.uint8(0):
            valid = False
    s = wp.vec3d()
    n = wp.float64(0.0)
    sq = wp.vec3d()
    nsq = wp.float64(0.0)
    if valid:
        dxy = _clip01(img[i, j]) - _ref01(ref[i, j])
        sq = wp.cw_mul(dxy, dxy)
        nsq = wp.float64(1.0)
    if valid and i >= _R and i < h - _R and j >= _R and j < w - _R:
        inv = wp.float64(1.0) / wp.float64(49.0)
        ux = wp.vec3d()
        uy = wp.vec3d()
        uxx = wp.vec3d()
        uyy = wp.vec3d()
        uxy = wp.vec3d()
        for d in range(-_R, _R + 1):
            ii = _reflect(i + d, h)
            ux += sx[ii, j]
            uy += sy[ii, j]
            uxx += sxx[ii, j]
            uyy += syy[ii, j]
            uxy += sxy[ii, j]
        ux = ux * inv
        uy = uy * inv
        uxx = uxx * inv
        uyy = uyy * inv
        uxy = uxy * inv
        for c in range(3):
            s[c] = _ssim1(ux[c], uy[c], uxx[c], uyy[c], uxy[c])
        n = wp.float64(1.0)
    ssim_map[i, j] = s
    ssim_n[i, j] = n
    sq_map[i, j] = sq
    sq_n[i, j] = nsq


@wp.kernel
def _column_sums(ssim_map: wp.array2d(dtype=wp.vec3d), ssim_n: wp.array2d(dtype=wp.float64),
                 sq_map: wp.array2d(dtype=wp.vec3d), sq_n: wp.array2d(dtype=wp.float64),
                 s_out: wp.array(dtype=wp.vec3d), n_out: wp.array(dtype=wp.float64), q_out: wp.array(dtype=wp.vec3d),
                 nq_out: wp.array(dtype=wp.float64)):
    # one thread per column, rows added in order (deterministic; neighbouring threads read neighbouring memory)
    j = wp.tid()
    s = wp.vec3d()
    n = wp.float64(0.0)
    q = wp.vec3d()
    nq = wp.float64(0.0)
    for i in range(ssim_map.shape[0]):
        s += ssim_map[i, j]
        n += ssim_n[i, j]
        q += sq_map[i, j]
        nq += sq_n[i, j]
    s_out[j] = s
    n_out[j] = n
    q_out[j] = q
    nq_out[j] = nq


class DeviceQuality:
    """Scores renders against the views of one light field, on the light field's render device.

    Args:
        lightfield: the reference (uint8 colour; frame 0).
        device: the Warp device renders live on.
        use_masks: exclude reference pixels without a valid depth (as ``froxwarp.metrics`` with a mask);
            applied only to views that have such pixels.
    """

    def __init__(self, lightfield, device, *, use_masks: bool = True):
        if lightfield.color.dtype != np.uint8:
            raise ValueError("DeviceQuality needs an 8-bit light field")
        self.lightfield = lightfield
        self.device = device
        self.use_masks = use_masks
        self._refs: dict[int, tuple[wp.array, wp.array | None]] = {}
        h, w = lightfield.height, lightfield.width
        self._sums = [wp.empty((h, w), dtype=wp.vec3d, device=device) for _ in range(5)]
        self._maps = (wp.empty((h, w), dtype=wp.vec3d, device=device), wp.empty((h, w), dtype=wp.float64, device=device),
                      wp.empty((h, w), dtype=wp.vec3d, device=device), wp.empty((h, w), dtype=wp.float64, device=device))
        self._cols = (wp.empty(w, dtype=wp.vec3d, device=device), wp.empty(w, dtype=wp.float64, device=device),
                      wp.empty(w, dtype=wp.vec3d, device=device), wp.empty(w, dtype=wp.float64, device=device))
        self._no_mask = wp.zeros((1, 1), dtype=wp.uint8, device=device)
        self.max_abs_diff_vs_reference: float = 0.0
        self.checked = 0

    def _ref(self, camera: int):
        if camera not in self._refs:
            lf = self.lightfield
            ref = wp.array(np.ascontiguousarray(lf.color[0, camera]), dtype=wp.vec3ub, device=self.device)
            mask = None
            if self.use_masks:
                valid = lf.depth[0, camera] > 0
                if not valid.all():
                    mask = wp.array(valid.astype(np.uint8), dtype=wp.uint8, device=self.device)
            self._refs[camera] = (ref, mask)
        return self._refs[camera]

    def score(self, color: wp.array, camera: int, *, check: bool = False) -> dict[str, float]:
        """SSIM and PSNR of a render (``(H, W)`` vec3 Warp array, 0–1) against capture view ``camera``.

        With ``check``, also compute ``froxwarp.metrics`` on the host and record the difference.
        """
        ref, mask = self._ref(camera)
        if color.shape != ref.shape:
            raise ValueError(f"render is {color.shape}, reference view is {ref.shape}")
        dev = self.device
        wp.launch(_rows, dim=ref.shape, inputs=[color, ref], outputs=self._sums, device=dev)
        wp.launch(_cols, dim=ref.shape,
                  inputs=[color, ref, *self._sums, mask if mask is not None else self._no_mask, int(mask is not None)],
                  outputs=list(self._maps), device=dev)
        wp.launch(_column_sums, dim=ref.shape[1], inputs=list(self._maps), outputs=list(self._cols), device=dev)
        s_rows, n_rows, q_rows, nq_rows = (a.numpy() for a in self._cols)
        n = float(n_rows.sum())
        ssim = float(np.mean(s_rows.sum(axis=0) / n)) if n else float("nan")
        mse = float(q_rows.sum()) / (3.0 * float(nq_rows.sum()))
        psnr = float("inf") if mse == 0.0 else float(10.0 * np.log10(1.0 / mse))
        out = {"ssim": ssim, "psnr": psnr}
        if check:
            from froxwarp import metrics

            a = np.clip(color.numpy(), 0.0, 1.0)
            b = self.lightfield.color_float(0, camera)
            m = mask.numpy().astype(bool) if mask is not None else None
            ref_ssim = metrics.ssim(b, a, mask=m)
            ref_psnr = metrics.psnr(b, a, mask=m)
            diff = abs(ref_ssim - ssim)
            if np.isfinite(ref_psnr) and np.isfinite(psnr):
                diff = max(diff, abs(ref_psnr - psnr) / max(1.0, abs(ref_psnr)))
            self.max_abs_diff_vs_reference = max(self.max_abs_diff_vs_reference, diff)
            self.checked += 1
            out["reference_ssim"] = ref_ssim
        return out
