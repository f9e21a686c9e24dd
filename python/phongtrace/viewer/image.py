"""What the viewer shows of a frame: 8-bit pixels of the colour (the codes ``Frame.to_srgb8``
gives, from a lookup table) or of any other output in false colour, and their PNG or JPEG bytes.

The colour's codes come from a table over the bits of the float32 values: for values in [0, 1]
the bit patterns are ordered as the values, and the code is a non-decreasing function of them, so
the table stores the code at the start of each bucket of 2^13 patterns and the one pattern in
the bucket where the code steps up (no bucket holds two steps; ``_table`` checks). The core looks
the codes up (``_core.codes_by_table``, in parallel): 1.1 ms at 640x360, against 7.1 ms for the
same lookup in NumPy (:func:`srgb8_numpy`) and 21 ms for ``to_srgb8`` (numpy's float32 pow). The
codes equal ``to_srgb8``'s for every float32 in [0, 1] (checked exhaustively once; a test checks
the values around each step).
"""

from __future__ import annotations

import io
from functools import lru_cache

import numpy as np

from .. import _core
from ..frame import Frame, _srgb_encode

_ONE = 0x3F800000  # the bits of float32 1.0
_POSITIVE_INF = 0x7F800000
_SHIFT = 13


def _code(bits: np.ndarray) -> np.ndarray:
    """``to_srgb8``'s code of the float32 values with these bits (in [0, 1])."""
    c = bits.astype(np.uint32).view(np.float32)
    return np.round(_srgb_encode(c) * 255.0).astype(np.uint8)


@lru_cache(maxsize=1)
def _table() -> tuple[np.ndarray, np.ndarray]:
    """Per bucket of bit patterns: its first code, and the first pattern whose code is one more
    (past the bucket when the code does not step inside it)."""
    buckets = (_ONE >> _SHIFT) + 1
    starts = np.arange(buckets, dtype=np.int64) << _SHIFT
    first = _code(starts)
    last = _code(np.minimum(starts + (1 << _SHIFT) - 1, _ONE))
    step = np.full(buckets, (buckets << _SHIFT) + 1, dtype=np.int64)
    stepping = np.flatnonzero(last != first)
    if np.any(last[stepping] - first[stepping] != 1):
        raise AssertionError("an sRGB code steps twice inside one bucket of the lookup table")
    # Bisect each stepping bucket for its first pattern of the higher code.
    lo, hi = starts[stepping], np.minimum(starts[stepping] + (1 << _SHIFT) - 1, _ONE)
    while np.any(lo < hi):
        mid = (lo + hi) // 2
        up = _code(mid) != first[stepping]
        hi, lo = np.where(up, mid, hi), np.where(up, lo, mid + 1)
    step[stepping] = lo
    return first, step.astype(np.uint32)


def srgb8(linear: np.ndarray) -> np.ndarray:
    """The (H, W, 3) uint8 codes ``Frame.to_srgb8`` gives for float32 linear values: clamped to
    [0, 1] (NaN as 0), sRGB-encoded, rounded; the table's lookup runs in the core, in parallel
    (:func:`srgb8_numpy` is the same lookup in NumPy)."""
    first, step = _table()
    linear = np.ascontiguousarray(linear, dtype=np.float32)
    if linear.ndim != 3:
        return srgb8_numpy(linear)
    return _core.codes_by_table(linear, first, step, _SHIFT)


def srgb8_numpy(linear: np.ndarray) -> np.ndarray:
    """:func:`srgb8` in NumPy."""
    first, step = _table()
    bits = np.ascontiguousarray(linear, dtype=np.float32).view(np.uint32)
    # NaNs and negative values (sign bit set) have patterns above +inf's; they clamp to 0.
    clamped = np.where(bits > _POSITIVE_INF, 0, np.minimum(bits, _ONE)).astype(np.uint32)
    bucket = clamped >> _SHIFT
    return first[bucket] + (clamped >= step[bucket]).astype(np.uint8)


def _grey(values: np.ndarray, valid: np.ndarray, near_bright: bool = False) -> np.ndarray:
    """Values scaled from their finite range to 0..255 grey; invalid pixels black."""
    out = np.zeros(values.shape, np.float64)
    if valid.any():
        lo, hi = float(values[valid].min()), float(values[valid].max())
        scaled = (values[valid] - lo) / (hi - lo) if hi > lo else np.ones(int(valid.sum()))
        out[valid] = 1.0 - 0.85 * scaled if near_bright else 0.15 + 0.85 * scaled
    return np.repeat(np.round(out * 255).astype(np.uint8)[..., None], 3, axis=2)


def _ids(ids: np.ndarray) -> np.ndarray:
    """A distinct colour per id (a multiplicative hash of it); -1 (a miss) black."""
    h = (ids.astype(np.int64) + 1) * 2654435761 % (1 << 32)
    rgb = np.stack([(h >> 8) & 255, (h >> 16) & 255, (h >> 24) & 255], axis=-1)
    rgb = 64 + (rgb * 191) // 255
    rgb[ids < 0] = 0
    return rgb.astype(np.uint8)


def false_color(frame: Frame, output: str) -> np.ndarray:
    """(H, W, 3) uint8 pixels of ``frame[output]``: colours (the terms, albedo) as sRGB, depths
    as grey (near bright), normals as ``0.5 n + 0.5``, ids hashed to colours, coverage, sample
    counts and positions scaled to their range."""
    values = frame[output]
    if output in ("depth", "depth_z"):
        return _grey(values, np.isfinite(values), near_bright=True)
    if output in ("normal", "normal_camera"):
        return np.round(np.clip(0.5 * values + 0.5, 0, 1) * 255).astype(np.uint8)
    if output in ("instance_id", "primitive_id"):
        return _ids(values)
    if output in ("alpha", "sample_count"):
        return _grey(values.astype(np.float64), np.ones(values.shape, bool))
    if output == "uv":
        uv = np.nan_to_num(values % 1.0, nan=0.0)
        return np.round(np.dstack([uv, np.zeros(uv.shape[:2])]) * 255).astype(np.uint8)
    if output == "position":
        out = np.zeros(values.shape, np.uint8)
        for axis in range(3):
            out[..., axis] = _grey(values[..., axis], np.isfinite(values[..., axis]))[..., 0]
        return out
    return srgb8(values)  # color, the per-term and per-light outputs, albedo: linear RGB


def encode(pixels: np.ndarray, fmt: str) -> bytes:
    """PNG (lossless, Pillow's defaults as ``Frame.save``) or JPEG (quality 90) bytes."""
    from PIL import Image

    buffer = io.BytesIO()
    if fmt == "jpeg":
        Image.fromarray(pixels, mode="RGB").save(buffer, format="JPEG", quality=90)
    else:
        Image.fromarray(pixels, mode="RGB").save(buffer, format="PNG")
    return buffer.getvalue()
