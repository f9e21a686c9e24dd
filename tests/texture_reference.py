"""A slow, independent NumPy implementation of texture lookups, to test the native one against.

It works on the infinite extended image directly (integer texel indices wrapped per mode) rather
than reducing coordinates to [0, 1] first as the native code does, and builds the mip pyramid by
upsampling each axis by the new size and averaging blocks (an exact box filter for odd sizes
too), where the native code sums integer-overlap weights. Conventions as in phongtrace.texture:
u right, v up, (0, 0) the bottom-left corner, row 0 the top row.
"""

from __future__ import annotations

import numpy as np


def wrap_index(i: np.ndarray, n: int, wrap: str) -> np.ndarray:
    """Texel indices of the extended row (any integers, as floats) -> stored indices 0..n-1."""
    if wrap == "repeat":
        k = np.mod(i, n)
    elif wrap == "clamp":
        k = np.clip(i, 0, n - 1)
    elif wrap == "mirror":
        m = np.mod(i, 2 * n)
        k = np.where(m >= n, 2 * n - 1 - m, m)
    else:
        raise ValueError(wrap)
    return k.astype(np.int64)


def halve(level: np.ndarray) -> np.ndarray:
    """The next mip level of an (H, W, C) float64 level: sizes max(n // 2, 1), box filtered."""
    out = level
    for axis in (0, 1):
        n = out.shape[axis]
        m = max(n // 2, 1)
        # Each texel repeated m times gives n * m samples; new texel i is the mean of block i of n.
        up = np.repeat(np.moveaxis(out, axis, 0), m, axis=0)
        blocks = up.reshape((m, n) + up.shape[1:]).mean(axis=1)
        out = np.moveaxis(blocks, 0, axis)
    return out


def pyramid(image: np.ndarray) -> list[np.ndarray]:
    """All mip levels of an (H, W, C) image, float64, down to 1x1."""
    levels = [np.asarray(image, dtype=np.float64)]
    while levels[-1].shape[0] > 1 or levels[-1].shape[1] > 1:
        levels.append(halve(levels[-1]))
    return levels


def nearest(level: np.ndarray, u: np.ndarray, v: np.ndarray, wrap: str) -> np.ndarray:
    """The texel whose cell [c, c + 1) x [r, r + 1) contains (u W, (1 - v) H)."""
    h, w = level.shape[:2]
    c = wrap_index(np.floor(u * w), w, wrap)
    r = wrap_index(np.floor((1.0 - v) * h), h, wrap)
    return level[r, c]


def bilinear(level: np.ndarray, u: np.ndarray, v: np.ndarray, wrap: str) -> np.ndarray:
    """Interpolation between the 4 texel centres around (x, y) = (u W - 0.5, (1 - v) H - 0.5)."""
    h, w = level.shape[:2]
    x, y = u * w - 0.5, (1.0 - v) * h - 0.5
    x0, y0 = np.floor(x), np.floor(y)
    fx, fy = (x - x0)[:, None], (y - y0)[:, None]
    c0, c1 = wrap_index(x0, w, wrap), wrap_index(x0 + 1, w, wrap)
    r0, r1 = wrap_index(y0, h, wrap), wrap_index(y0 + 1, h, wrap)
    top = level[r0, c0] * (1 - fx) + level[r0, c1] * fx
    bottom = level[r1, c0] * (1 - fx) + level[r1, c1] * fx
    return top * (1 - fy) + bottom * fy


def sample(
    image: np.ndarray,
    uv: np.ndarray,
    *,
    wrap: str,
    filter: str,
    footprint: np.ndarray | None = None,
    scale=(1.0, 1.0, 1.0),
    uv_scale=(1.0, 1.0),
    uv_offset=(0.0, 0.0),
) -> np.ndarray:
    """RGB values (N, 3) at rows of uv (N, 2) of an (H, W, C) linear image, as Texture.sample."""
    uv = np.array(uv, dtype=np.float64)
    uv[~np.isfinite(uv).all(axis=1)] = 0.0  # a non-finite uv is looked up at (0, 0)
    u = uv[:, 0] * uv_scale[0] + uv_offset[0]
    v = uv[:, 1] * uv_scale[1] + uv_offset[1]
    levels = pyramid(image)
    if filter == "nearest":
        out = nearest(levels[0], u, v, wrap)
    elif filter == "bilinear":
        out = bilinear(levels[0], u, v, wrap)
    else:
        h, w = image.shape[:2]
        fp = np.full(len(uv), -np.inf) if footprint is None else np.asarray(footprint, dtype=np.float64)
        with np.errstate(divide="ignore", invalid="ignore"):
            lam = fp + 0.5 * np.log2(w * h) + 0.5 * np.log2(abs(uv_scale[0] * uv_scale[1]))
        lam = np.where(np.isnan(lam), 0.0, np.clip(lam, 0.0, len(levels) - 1))
        out = np.empty((len(uv), image.shape[2]))
        for i in range(len(uv)):
            fine = int(np.floor(lam[i]))
            t = lam[i] - fine
            a = bilinear(levels[fine], u[i : i + 1], v[i : i + 1], wrap)[0]
            b = bilinear(levels[min(fine + 1, len(levels) - 1)], u[i : i + 1], v[i : i + 1], wrap)[0]
            out[i] = (1 - t) * a + t * b
    if out.shape[1] == 1:
        out = np.repeat(out, 3, axis=1)
    return out * np.asarray(scale, dtype=np.float64)
