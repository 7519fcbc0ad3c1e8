"""PSNR and SSIM agree with scikit-image's reference values; masks exclude pixels without valid depth."""

import numpy as np
import pytest
from skimage.metrics import peak_signal_noise_ratio, structural_similarity

from froxwarp import metrics


def image_pair(seed, shape=(37, 53, 3), dtype=np.float64, scale=1.0):
    rng = np.random.default_rng(seed)
    yy, xx = np.mgrid[0 : shape[0], 0 : shape[1]]
    base = 0.5 + 0.3 * np.sin(xx / 5.0 + seed)[..., None] * np.cos(yy / 7.0)[..., None]
    base = np.broadcast_to(base, shape[:2] + (1,)) if len(shape) == 3 else base[..., 0]
    a = np.clip(base + 0.05 * rng.standard_normal(shape), 0, 1)
    b = np.clip(a + 0.08 * rng.standard_normal(shape), 0, 1)
    if dtype == np.uint8:
        return (np.rint(a * 255)).astype(np.uint8), (np.rint(b * 255)).astype(np.uint8)
    return (a * scale).astype(dtype), (b * scale).astype(dtype)


@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("scale", [1.0, 255.0])
def test_float_images_match_skimage(seed, scale):
    a, b = image_pair(seed, scale=scale)
    ref_s = structural_similarity(a, b, channel_axis=-1, data_range=scale)
    ref_p = peak_signal_noise_ratio(a, b, data_range=scale)
    assert abs(metrics.ssim(a, b, data_range=scale) - ref_s) < 1e-6
    assert abs(metrics.psnr(a, b, data_range=scale) - ref_p) < 1e-6


def test_float32_inputs_match_skimage_in_float64():
    """scikit-image computes float32 input in float32; froxwarp always uses float64, which equals
    scikit-image on the same values cast to float64 and is within float32 rounding of its float32 result."""
    a, b = image_pair(3, dtype=np.float32)
    a64, b64 = a.astype(np.float64), b.astype(np.float64)
    ours = metrics.ssim(a, b)
    assert abs(ours - structural_similarity(a64, b64, channel_axis=-1, data_range=1.0)) < 1e-6
    assert abs(ours - structural_similarity(a, b, channel_axis=-1, data_range=1.0)) < 1e-5
    assert abs(metrics.psnr(a, b) - peak_signal_noise_ratio(a64, b64, data_range=1.0)) < 1e-6


def test_uint8_images_default_to_255():
    a, b = image_pair(4, dtype=np.uint8)
    assert abs(metrics.ssim(a, b) - structural_similarity(a, b, channel_axis=-1)) < 1e-6
    assert abs(metrics.psnr(a, b) - peak_signal_noise_ratio(a, b)) < 1e-6


def test_grayscale_and_window_size():
    a, b = image_pair(5, shape=(40, 30))
    assert abs(metrics.ssim(a, b) - structural_similarity(a, b, data_range=1.0)) < 1e-6
    assert abs(metrics.ssim(a, b, win_size=11) - structural_similarity(a, b, data_range=1.0, win_size=11)) < 1e-6
    _, full = structural_similarity(a, b, data_range=1.0, full=True)
    np.testing.assert_allclose(metrics.ssim_map(a, b), full, atol=1e-12)


def test_identical_images():
    a, _ = image_pair(6)
    assert metrics.psnr(a, a) == float("inf")
    assert metrics.ssim(a, a) == pytest.approx(1.0, abs=1e-12)


def test_masks():
    a, b = image_pair(7)
    h, w = a.shape[:2]
    everything = np.ones((h, w), bool)
    assert metrics.psnr(a, b, mask=everything) == pytest.approx(metrics.psnr(a, b), abs=1e-12)
    assert metrics.ssim(a, b, mask=everything) == pytest.approx(metrics.ssim(a, b), abs=1e-12)
    mask = np.zeros((h, w), bool)
    mask[5:30, 10:40] = True
    # PSNR: the MSE over valid pixels only
    ref = peak_signal_noise_ratio(a[mask], b[mask], data_range=1.0)
    assert abs(metrics.psnr(a, b, mask=mask) - ref) < 1e-6
    # SSIM: the mean of scikit-image's SSIM map over valid pixels inside the crop
    _, full = structural_similarity(a, b, channel_axis=-1, data_range=1.0, full=True)
    crop = np.zeros((h, w), bool)
    crop[3:-3, 3:-3] = True
    ref = np.mean([full[..., c][mask & crop].mean() for c in range(3)])
    assert abs(metrics.ssim(a, b, mask=mask) - ref) < 1e-6
    # corrupting masked-out pixels changes nothing
    c = b.copy()
    c[~mask] = 1.0 - c[~mask]
    assert metrics.psnr(a, c, mask=mask) == pytest.approx(metrics.psnr(a, b, mask=mask), abs=1e-12)


def test_valid_depth_mask():
    d = np.array([[1.0, np.inf, np.nan], [0.0, -1.0, -np.inf]], np.float32)
    np.testing.assert_array_equal(metrics.valid_depth_mask(d), [[True, True, False], [False, False, False]])


def test_errors():
    a, b = image_pair(8)
    with pytest.raises(ValueError, match="shape"):
        metrics.psnr(a, b[:-1])
    with pytest.raises(ValueError, match="no pixel"):
        metrics.psnr(a, b, mask=np.zeros(a.shape[:2], bool))
    with pytest.raises(ValueError, match="mask must have shape"):
        metrics.ssim(a, b, mask=np.ones((3, 3), bool))
    with pytest.raises(ValueError, match="data_range"):
        metrics.psnr(a.astype(np.uint16), b.astype(np.uint16))
    with pytest.raises(ValueError, match="window"):
        metrics.ssim(a[:5, :5], b[:5, :5])
