"""PSNR and SSIM agree with scikit-image's reference values; masks exclude pixels without valid depth."""

import numpy as np
import pytest
import warp as wp
from devices import HAS_CPU, each_device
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


# -- the Warp SSIM against scikit-image on many kinds of images ------------------------------------------
def structured(kind, shape, rng):
    """Test images of ``shape`` (H, W[, C]) on 0–1: noise, a checkerboard, a ramp, a constant, sparse spikes."""
    h, w = shape[:2]
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float64)
    if kind == "noise":
        img = rng.random(shape)
    elif kind == "checker":
        img = ((yy // 2 + xx // 3) % 2)[..., None] * np.ones(shape[2:] or (1,))
    elif kind == "ramp":
        img = (xx / max(1, w - 1) * 0.7 + yy / max(1, h - 1) * 0.3)[..., None] * np.linspace(0.5, 1.0, (shape[2:] or (1,))[0])
    elif kind == "constant":
        img = np.full(shape, 0.25)
    else:  # spikes
        img = (rng.random(shape) > 0.97).astype(np.float64)
    return img.reshape(shape)


SHAPES = [(7, 7), (7, 9, 3), (8, 7), (11, 13, 3), (31, 17, 3), (64, 48, 3), (20, 23, 2), (9, 40, 4)]
KINDS = ["noise", "checker", "ramp", "constant", "spikes"]


@pytest.mark.parametrize("shape", SHAPES, ids=lambda s: "x".join(map(str, s)))
@pytest.mark.parametrize("kind", KINDS)
def test_warp_ssim_matches_skimage_on_random_and_structured_images(shape, kind):
    rng = np.random.default_rng(len(shape) * 100 + shape[0] * shape[1])
    a = structured(kind, shape, rng)
    b = np.clip(a + 0.1 * rng.standard_normal(shape), 0, 1)
    axis = -1 if len(shape) == 3 else None
    for x, y in ((a, b), (a, a), (b, structured("noise", shape, rng))):
        want, full = structural_similarity(x, y, channel_axis=axis, data_range=1.0, full=True)
        assert abs(metrics.ssim(x, y, data_range=1.0) - want) < 1e-12
        np.testing.assert_allclose(metrics.ssim_map(x, y, data_range=1.0), full, rtol=0, atol=1e-12)


@pytest.mark.parametrize("shape", [(7, 7, 3), (12, 19, 3), (45, 33)], ids=lambda s: "x".join(map(str, s)))
def test_uint8_and_hdr_images_match_skimage(shape):
    rng = np.random.default_rng(9)
    a = np.rint(255 * structured("ramp", shape, rng) * 0.8 + 20 * rng.random(shape)).astype(np.uint8)
    b = np.clip(a.astype(int) + rng.integers(-30, 30, shape), 0, 255).astype(np.uint8)
    axis = -1 if len(shape) == 3 else None
    assert abs(metrics.ssim(a, b) - structural_similarity(a, b, channel_axis=axis)) < 1e-12
    hdr_a = 40.0 * rng.random(shape) ** 3  # scene-referred radiance, far above 1
    hdr_b = hdr_a * (1 + 0.2 * rng.standard_normal(shape))
    for data_range in (1.0, 40.0):
        want = structural_similarity(hdr_a, hdr_b, channel_axis=axis, data_range=data_range)
        assert abs(metrics.ssim(hdr_a, hdr_b, data_range=data_range) - want) < 1e-12


@pytest.mark.parametrize("kind", KINDS)
def test_ssim_bounds(kind):
    rng = np.random.default_rng(3)
    a = structured(kind, (15, 18, 3), rng)
    assert metrics.ssim(a, a) == pytest.approx(1.0, abs=1e-12)
    np.testing.assert_allclose(metrics.ssim_map(a, a), 1.0, rtol=0, atol=1e-12)
    s = metrics.ssim_map(a, 1.0 - a)
    assert np.all(s <= 1.0 + 1e-12) and np.all(s >= -1.0 - 1e-12)


def windowed_ssim_oracle(x, y, data_range, win, *, first=0, size=None):
    """SSIM map of 2-D images from explicit windows over a symmetric pad (scipy's ``reflect``): the window of
    pixel (i, j) covers rows ``i − r + first : i − r + first + size`` (and the same columns) (``first = 0, size = win`` is right)."""
    size = win if size is None else size
    r = (win - 1) // 2
    h, w = x.shape

    def mean(v):
        p = np.pad(v, r + 1, mode="symmetric")  # one spare pixel each side for the planted bugs
        windows = np.lib.stride_tricks.sliding_window_view(p, (size, size))
        return windows[1 + first : 1 + first + h, 1 + first : 1 + first + w].mean(axis=(-1, -2))

    n = win * win
    ux, uy = mean(x), mean(y)
    vx = n / (n - 1) * (mean(x * x) - ux * ux)
    vy = n / (n - 1) * (mean(y * y) - uy * uy)
    vxy = n / (n - 1) * (mean(x * y) - ux * uy)
    c1, c2 = (0.01 * data_range) ** 2, (0.03 * data_range) ** 2
    return (2 * ux * uy + c1) * (2 * vxy + c2) / ((ux * ux + uy * uy + c1) * (vx + vy + c2))


def test_planted_window_bugs_are_caught():
    """The independent oracle agrees with the kernels to 1e-12; the same oracle with a window one pixel too
    small, too large or shifted by one (the bugs a window sum can have) misses by orders of magnitude more."""
    rng = np.random.default_rng(11)
    x = structured("noise", (13, 16), rng)
    y = np.clip(x + 0.2 * rng.standard_normal(x.shape), 0, 1)
    ours = metrics.ssim_map(x, y, data_range=1.0)
    np.testing.assert_allclose(ours, windowed_ssim_oracle(x, y, 1.0, 7), rtol=0, atol=1e-12)
    for bug in ({"size": 6}, {"size": 8, "first": -1}, {"first": 1}, {"first": -1}):
        wrong = windowed_ssim_oracle(x, y, 1.0, 7, **bug)
        assert np.abs(ours - wrong).max() > 1e-3, bug


@each_device
def test_warp_ssim_on_device_arrays(device):
    rng = np.random.default_rng(12)
    a = structured("ramp", (24, 30, 3), rng)
    b = np.clip(a + 0.05 * rng.standard_normal(a.shape), 0, 1)
    mask = np.ones(a.shape[:2], bool)
    mask[:9, :11] = False
    q = metrics.WarpSSIM(a.shape, device=device, data_range=1.0)
    x, y = (wp.array(v, dtype=wp.float64, device=device) for v in (a, b))
    for m in (None, mask):
        score = q.score(x, y, mask=None if m is None else wp.array(m.astype(np.uint8), dtype=wp.uint8, device=device))
        assert score.ssim == pytest.approx(metrics.ssim(a, b, mask=m, device="cpu" if HAS_CPU else device), abs=1e-12)
        assert score.psnr == pytest.approx(metrics.psnr(a, b, mask=m), rel=1e-12)
        assert score.pixels == (a.shape[0] * a.shape[1] if m is None else m.sum())
    np.testing.assert_allclose(q.map(x, y).numpy(), metrics.ssim_map(a, b), rtol=0, atol=1e-12)
    with pytest.raises(ValueError, match="float64 array of shape"):
        q.score(wp.array(a.astype(np.float32), dtype=wp.float32, device=device), y)
