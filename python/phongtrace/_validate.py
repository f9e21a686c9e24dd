"""Argument checks shared by the public classes.

Every public constructor validates at the boundary and raises ``TypeError`` (wrong kind of value)
or ``ValueError`` (right kind, bad value), naming the argument, the expected form and what it got.
The native core checks again; these checks exist so the messages speak of Python values.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Sequence

import numpy as np


def _describe(value: object) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


#: The core computes in float32: larger magnitudes are refused at the boundary.
FLOAT32_MAX = float(np.finfo(np.float32).max)


def number(name: str, value: object, *, finite: bool = True) -> float:
    """A real number (not bool), finite and within float32 range unless ``finite=False``."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real):
        raise TypeError(f"{name} must be a real number, got {type(value).__name__} {_describe(value)}")
    try:
        result = float(value)
    except OverflowError:
        raise ValueError(f"{name} must be finite, got an integer too large for a float: {_describe(value)}") from None
    if finite and not math.isfinite(result):
        raise ValueError(f"{name} must be finite, got {result}")
    if finite and abs(result) > FLOAT32_MAX:
        raise ValueError(f"{name} must be at most {FLOAT32_MAX:.4g} in magnitude (float32), got {result:g}")
    return result


def vec3(name: str, value: object) -> tuple[float, float, float]:
    """Three finite real numbers."""
    if isinstance(value, (str, bytes)) or not isinstance(value, (Sequence, np.ndarray)):
        raise TypeError(f"{name} must be a sequence of 3 numbers, got {type(value).__name__} {_describe(value)}")
    items = list(np.asarray(value).reshape(-1)) if isinstance(value, np.ndarray) else list(value)
    if len(items) != 3:
        raise ValueError(f"{name} must have 3 components, got {len(items)}: {_describe(value)}")
    x, y, z = (number(f"{name}[{i}]", v) for i, v in enumerate(items))
    return (x, y, z)


def rgb(name: str, value: object, *, nonnegative: bool = True) -> tuple[float, float, float]:
    """A scalar (grey) or an RGB triple of finite numbers, >= 0 unless told otherwise."""
    if isinstance(value, numbers.Real) and not isinstance(value, bool):
        v = number(name, value)
        triple = (v, v, v)
    else:
        triple = vec3(name, value)
    if nonnegative and min(triple) < 0:
        raise ValueError(f"{name} must be >= 0, got {triple}")
    return triple


def integer(name: str, value: object, *, minimum: int | None = None, maximum: int | None = None) -> int:
    """An integer (not bool), in ``[minimum, maximum]``."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Integral):
        raise TypeError(f"{name} must be an integer, got {type(value).__name__} {_describe(value)}")
    result = int(value)
    if minimum is not None and result < minimum:
        raise ValueError(f"{name} must be >= {minimum}, got {result}")
    if maximum is not None and result > maximum:
        raise ValueError(f"{name} must be <= {maximum}, got {result}")
    return result


def array(name: str, value: object, *, columns: int, kinds: str, dtype: type) -> np.ndarray:
    """An (N, columns) array of the given numpy kinds, as a C-contiguous copy of ``dtype`` if needed."""
    try:
        arr = np.asarray(value)
    except (TypeError, ValueError, OverflowError) as exc:  # ragged or odd input
        raise TypeError(f"{name} must be an array of shape (N, {columns}), got {type(value).__name__}") from exc
    if arr.dtype.kind not in kinds:
        want = {"iu": "integers", "fiu": "real numbers"}.get(kinds, kinds)
        raise TypeError(f"{name} must hold {want}, got dtype {arr.dtype}")
    if arr.ndim != 2 or arr.shape[1] != columns:
        raise ValueError(f"{name} must have shape (N, {columns}), got {tuple(arr.shape)}")
    return np.ascontiguousarray(arr, dtype=dtype)


def float_array(name: str, value: object) -> np.ndarray:
    """Any array-like of real numbers as float64 (TypeError naming ``name`` otherwise)."""
    try:
        arr = np.asarray(value)
    except (TypeError, ValueError, OverflowError) as exc:
        raise TypeError(f"{name} must be an array of numbers, got {type(value).__name__} {_describe(value)}") from exc
    if arr.dtype.kind not in "fiu":
        raise TypeError(f"{name} must hold real numbers, got dtype {arr.dtype}: {_describe(value)}")
    try:
        return arr.astype(np.float64)
    except OverflowError as exc:
        raise ValueError(f"{name} must be finite, got integers too large for a float") from exc
