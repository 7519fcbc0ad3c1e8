"""Procedural, tileable textures made with numpy (deterministic from a seed).

Every generator returns an ``(size, size, 3)`` uint8 image, sRGB-encoded (pyrender linearises base-colour
textures), that tiles seamlessly (all noise is periodic), so it can be repeated across a surface with
``REPEAT`` wrapping. Contrast is kept moderate: enough structure for stereo and froxel statistics,
no pure black or white.
"""

from __future__ import annotations

import numpy as np

from ..color import to_uint8

__all__ = [
    "blackboard",
    "brick",
    "fabric",
    "floor_tiles",
    "globe",
    "plaster",
    "sector_disk",
    "wood",
]


def _rng(seed: int, salt: str) -> np.random.Generator:
    """A generator that depends on the scene seed and on which texture is being made."""
    return np.random.default_rng([int(seed), *salt.encode()])


def _value_noise(size: int, cells: int, rng: np.random.Generator) -> np.ndarray:
    """Periodic value noise in [0, 1], shape (size, size): a random ``cells × cells`` lattice, smoothstep-interpolated."""
    lattice = rng.random((cells, cells))
    coord = np.arange(size) * (cells / size)
    i0 = np.floor(coord).astype(np.int64)
    f = coord - i0
    f = f * f * (3.0 - 2.0 * f)
    i0 %= cells
    i1 = (i0 + 1) % cells
    rows0 = lattice[i0][:, i0] * (1 - f)[None, :] + lattice[i0][:, i1] * f[None, :]
    rows1 = lattice[i1][:, i0] * (1 - f)[None, :] + lattice[i1][:, i1] * f[None, :]
    return rows0 * (1 - f)[:, None] + rows1 * f[:, None]


def _fractal_noise(size: int, rng: np.random.Generator, *, base_cells: int = 4, octaves: int = 5) -> np.ndarray:
    """Periodic fractal (fBm) value noise normalised to [0, 1], shape (size, size)."""
    total = np.zeros((size, size))
    amplitude, norm = 1.0, 0.0
    for octave in range(octaves):
        cells = min(base_cells * 2**octave, size)
        total += amplitude * _value_noise(size, cells, rng)
        norm += amplitude
        amplitude *= 0.5
    total /= norm
    lo, hi = total.min(), total.max()
    return (total - lo) / max(hi - lo, 1e-12)


def plaster(seed: int, *, size: int = 256, tint=(0.82, 0.80, 0.74), contrast: float = 0.08) -> np.ndarray:
    """Painted plaster: a flat tint modulated by low-contrast fractal noise (±``contrast``)."""
    n = _fractal_noise(size, _rng(seed, f"plaster{tint}"), base_cells=8, octaves=5)
    shade = 1.0 + contrast * (n - 0.5) * 2.0
    return to_uint8(np.asarray(tint)[None, None, :] * shade[..., None])


def brick(seed: int, *, size: int = 512, courses: int = 8, bricks_per_course: int = 4) -> np.ndarray:
    """Running-bond brick wall: per-brick colour variation, light mortar joints, speckle noise.

    One texture tile holds ``courses`` rows of ``bricks_per_course`` bricks (map it to e.g. 0.6 m so a
    brick is 15 cm × 7.5 cm).
    """
    rng = _rng(seed, "brick")
    v, u = np.mgrid[0:size, 0:size] / size
    row = np.floor(v * courses).astype(np.int64)
    shifted = u * bricks_per_course + 0.5 * (row % 2)
    col = np.floor(shifted).astype(np.int64) % bricks_per_course
    fu = shifted - np.floor(shifted)
    fv = v * courses - row
    mortar_u, mortar_v = 0.05, 0.1
    is_mortar = (fu < mortar_u) | (fv < mortar_v)
    brick_tone = rng.uniform(0.82, 1.12, size=(courses, bricks_per_course))
    brick_hue = rng.uniform(-0.04, 0.04, size=(courses, bricks_per_course))
    base = np.array([0.62, 0.33, 0.24])
    tone = brick_tone[row, col]
    hue = brick_hue[row, col]
    speck = _fractal_noise(size, rng, base_cells=16, octaves=4)
    color = base[None, None, :] * (tone * (0.9 + 0.2 * speck))[..., None]
    color[..., 1] += hue
    mortar = np.array([0.74, 0.71, 0.66])[None, None, :] * (0.92 + 0.16 * speck)[..., None]
    color = np.where(is_mortar[..., None], mortar, color)
    return to_uint8(color)


def floor_tiles(seed: int, *, size: int = 512, tiles: int = 4) -> np.ndarray:
    """Checkerboard of two stone tones with thin grout and mottled noise (``tiles × tiles`` per tile)."""
    rng = _rng(seed, "floor")
    v, u = np.mgrid[0:size, 0:size] / size * tiles
    iu, iv = np.floor(u).astype(np.int64), np.floor(v).astype(np.int64)
    fu, fv = u - iu, v - iv
    checker = (iu + iv) % 2
    tone_a, tone_b = np.array([0.72, 0.66, 0.56]), np.array([0.50, 0.50, 0.52])
    base = np.where(checker[..., None] == 0, tone_a, tone_b)
    per_tile = rng.uniform(0.92, 1.08, size=(tiles, tiles))[iv % tiles, iu % tiles]
    mottle = _fractal_noise(size, rng, base_cells=8, octaves=5)
    color = base * (per_tile * (0.88 + 0.24 * mottle))[..., None]
    grout = (fu < 0.03) | (fv < 0.03)
    color = np.where(grout[..., None], np.array([0.35, 0.34, 0.32]), color)
    return to_uint8(color)


def wood(seed: int, *, size: int = 512, tint=(0.62, 0.42, 0.26)) -> np.ndarray:
    """Wood grain along u: distorted growth rings, ring contrast about ±15 %."""
    rng = _rng(seed, f"wood{tint}")
    v, u = np.mgrid[0:size, 0:size] / size
    warp_field = _fractal_noise(size, rng, base_cells=4, octaves=4)
    fine = _fractal_noise(size, rng, base_cells=32, octaves=3)
    rings = 0.5 + 0.5 * np.sin(2.0 * np.pi * (6.0 * v + 1.5 * warp_field))
    shade = 0.85 + 0.22 * rings + 0.08 * (fine - 0.5)
    return to_uint8(np.asarray(tint)[None, None, :] * shade[..., None])


def blackboard(seed: int, *, size: int = 512) -> np.ndarray:
    """Dark green board with chalk smudges and a few chalk strokes (horizontal lines of 'writing')."""
    rng = _rng(seed, "blackboard")
    v, u = np.mgrid[0:size, 0:size] / size
    smudge = _fractal_noise(size, rng, base_cells=4, octaves=6)
    color = np.array([0.16, 0.28, 0.22])[None, None, :] * (0.85 + 0.5 * smudge)[..., None]
    chalk = np.zeros((size, size), dtype=bool)
    for line in range(5):
        v0 = 0.15 + 0.15 * line
        u0, u1 = rng.uniform(0.05, 0.2), rng.uniform(0.5, 0.95)
        wave = v0 + 0.02 * np.sin(2 * np.pi * (u * rng.uniform(8, 14) + rng.random()))
        chalk |= (np.abs(v - wave) < 0.006) & (u > u0) & (u < u1)
    color = np.where(chalk[..., None], np.array([0.82, 0.84, 0.80]), color)
    return to_uint8(color)


def fabric(seed: int, *, size: int = 256, tint=(0.25, 0.33, 0.55)) -> np.ndarray:
    """Woven fabric: a fine cross-hatch plus soft noise around ``tint``."""
    rng = _rng(seed, f"fabric{tint}")
    v, u = np.mgrid[0:size, 0:size] / size
    weave = 0.5 + 0.25 * (np.sin(2 * np.pi * 32 * u) + np.sin(2 * np.pi * 32 * v))
    soft = _fractal_noise(size, rng, base_cells=4, octaves=4)
    shade = 0.85 + 0.15 * weave + 0.12 * (soft - 0.5)
    return to_uint8(np.asarray(tint)[None, None, :] * shade[..., None])


def globe(seed: int, *, size: int = 512) -> np.ndarray:
    """Equirectangular globe map: blue oceans, green/brown continents from thresholded fractal noise.

    Longitude runs along u (periodic), latitude along v; polar caps are white.
    """
    rng = _rng(seed, "globe")
    n = _fractal_noise(size, rng, base_cells=4, octaves=6)
    v = np.arange(size)[:, None] / size
    land = n > 0.55
    ocean = np.array([0.12, 0.30, 0.62])[None, None, :] * (0.85 + 0.3 * n)[..., None]
    lowland = np.array([0.25, 0.52, 0.22])
    highland = np.array([0.58, 0.48, 0.30])
    mix = np.clip((n - 0.55) / 0.3, 0.0, 1.0)[..., None]
    land_color = lowland * (1 - mix) + highland * mix
    color = np.where(land[..., None], land_color, ocean)
    polar = (v < 0.06) | (v > 0.94)
    color = np.where(np.broadcast_to(polar, (size, size))[..., None], np.array([0.9, 0.92, 0.95]), color)
    return to_uint8(color)


def sector_disk(seed: int, *, size: int = 512, sectors: int = 8) -> np.ndarray:
    """A colour wheel for a disk whose front cap maps ``uv = 0.5 + 0.5·(x, y)/radius``.

    ``sectors`` saturated colours of equal angle (order shuffled by the seed), a thin dark rim and hub.
    """
    rng = _rng(seed, "sectors")
    palette = np.array(
        [
            [0.85, 0.15, 0.12], [0.95, 0.62, 0.10], [0.92, 0.88, 0.15], [0.25, 0.70, 0.20],
            [0.12, 0.62, 0.70], [0.15, 0.25, 0.80], [0.55, 0.20, 0.70], [0.90, 0.45, 0.65],
        ]
    )
    palette = palette[rng.permutation(len(palette))]
    v, u = (np.mgrid[0:size, 0:size] + 0.5) / size
    x, y = 2 * u - 1, 2 * v - 1
    angle = np.mod(np.arctan2(y, x), 2 * np.pi)
    sector = np.floor(angle / (2 * np.pi) * sectors).astype(np.int64) % sectors
    color = palette[sector % len(palette)]
    r = np.hypot(x, y)
    dark = (r > 0.94) | (r < 0.08)
    color = np.where(dark[..., None], np.array([0.12, 0.12, 0.12]), color)
    return to_uint8(color)
