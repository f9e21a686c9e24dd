"""Textures: an image of linear values (decoded once, with its mip pyramid) and how it is looked up.

A :class:`Texture` is made from a PNG or JPEG file (decoded with Pillow) or a NumPy array. Integer
codes are sRGB-encoded by default and decoded with the exact IEC 61966-2-1 curve
(:func:`srgb_to_linear`); float arrays are linear values. The native image is stored once and
shared by every texture made from it with :meth:`Texture.with_options`.

UV convention (OBJ/OpenGL): u to the right, v up, (0, 0) the image's bottom-left corner; row 0
of an array is the image's top row, so texel ``(r, c)`` of an H x W image is centred at
``u = (c + 0.5) / W``, ``v = 1 - (r + 0.5) / H``.
"""

from __future__ import annotations

import io
import os
import struct
import warnings
from collections.abc import Sequence
from functools import lru_cache

import numpy as np
from PIL import Image as _PIL
from PIL import UnidentifiedImageError

from . import _core
from ._validate import number, rgb

WRAPS = ("repeat", "clamp", "mirror")
FILTERS = ("nearest", "bilinear", "trilinear")
COLOR_SPACES = ("srgb", "linear")



class _DefaultSpace(str):
    """The default ``color_space``, ``"srgb"``, told apart by identity from an explicit ``"srgb"``
    (which float data refuses)."""


_DEFAULT_SPACE = _DefaultSpace("srgb")
_FLOAT32_MAX = float(np.finfo(np.float32).max)
_PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
#: What Pillow raises on corrupt or hostile PNG/JPEG bytes: OSError (truncated data, a broken
#: stream, UnidentifiedImageError), SyntaxError (bad PNG chunks), ValueError, EOFError and
#: struct.error (short headers), IndexError (an empty iCCP chunk; found by fuzz_texture.py),
#: DecompressionBombError (dimensions past Image.MAX_IMAGE_PIXELS).
_DECODE_ERRORS = (OSError, SyntaxError, ValueError, EOFError, struct.error, IndexError, _PIL.DecompressionBombError)


def srgb_to_linear(values: object) -> np.ndarray:
    """Linear values of sRGB-encoded ``values``, as float64 (the exact IEC 61966-2-1 curve).

    ``values`` is an array-like of uint8 codes (``c = code / 255``), uint16 codes
    (``c = code / 65535``) or floats (``c`` itself, sRGB-encoded, nominally in [0, 1]; outside it
    the curve is extended: linear below 0.04045, the power above). Each is decoded as
    ``c / 12.92`` where ``c <= 0.04045`` and ``((c + 0.055) / 1.055) ** 2.4`` elsewhere, in
    float64. Other integer dtypes raise TypeError (they do not say their bit depth).
    """
    arr = np.asarray(values)
    if arr.dtype == np.uint8 or arr.dtype == np.uint16:
        return _srgb_table(arr.dtype.itemsize)[arr]
    if arr.dtype.kind != "f":
        raise TypeError(
            f"values must be uint8 or uint16 sRGB codes or floats in [0, 1], got dtype {arr.dtype}"
        )
    return _srgb_curve(arr.astype(np.float64))


def _srgb_curve(c: np.ndarray) -> np.ndarray:
    with np.errstate(invalid="ignore"):  # NaN passes through
        return np.where(c <= 0.04045, c / 12.92, ((np.maximum(c, 0.04045) + 0.055) / 1.055) ** 2.4)


@lru_cache(maxsize=2)
def _srgb_table(itemsize: int) -> np.ndarray:
    """The decoded value of every 8-bit (256) or 16-bit (65536) code, float64, read-only."""
    top = 255 if itemsize == 1 else 65535
    table = _srgb_curve(np.arange(top + 1, dtype=np.float64) / top)
    table.setflags(write=False)
    return table


def _choice(name: str, value: object, allowed: tuple[str, ...]) -> str:
    names = ", ".join(repr(a) for a in allowed)
    if not isinstance(value, str):
        raise TypeError(f"{name} must be one of {names}, got {type(value).__name__} {value!r:.60}")
    if value not in allowed:
        raise ValueError(f"{name} must be one of {names}, got {value!r:.60}")
    return str(value)


def _pair(name: str, value: object) -> tuple[float, float]:
    if isinstance(value, np.ndarray):
        items = list(value.reshape(-1))
    elif isinstance(value, Sequence) and not isinstance(value, (str, bytes)):
        items = list(value)
    else:
        raise TypeError(f"{name} must be a pair of numbers, got {type(value).__name__} {value!r:.60}")
    if len(items) != 2:
        raise ValueError(f"{name} must have 2 components, got {len(items)}: {value!r:.60}")
    return (number(f"{name}[0]", items[0]), number(f"{name}[1]", items[1]))


# ---------------------------------------------------------------------------------------------
# Decoding: a file or an array -> linear float32 (H, W, C), C in {1, 3}


def _read_file(path: str) -> np.ndarray:
    """The codes of a PNG or JPEG file, (H, W) or (H, W, 3) uint8/uint16."""
    try:
        with open(path, "rb") as fh:
            raw = fh.read()
    except FileNotFoundError:
        raise FileNotFoundError(f"data: no such file: {path}") from None
    except IsADirectoryError:
        raise IsADirectoryError(f"data: {path} is a directory, not an image file") from None
    except ValueError as exc:  # an embedded NUL byte
        raise ValueError(f"data: cannot open image file {path!r}: {exc}") from None
    except OSError as exc:
        raise OSError(f"data: cannot open image file {path}: {exc.strerror or exc}") from None
    try:
        with _PIL.open(io.BytesIO(raw), formats=("PNG", "JPEG")) as img:
            img.load()
            codes = _codes(img)
    except UnidentifiedImageError:
        raise ValueError(f"data: cannot decode image file {path}: not a PNG or JPEG file") from None
    except _DECODE_ERRORS as exc:
        raise ValueError(f"data: cannot decode image file {path}: {type(exc).__name__}: {exc}") from None
    if raw.startswith(_PNG_SIGNATURE) and len(raw) > 25 and raw[24] == 16 and raw[25] in (2, 6):
        # IHDR bit depth 16 with colour type RGB or RGBA: Pillow has no 16-bit RGB mode.
        warnings.warn(f"data: {path} is a 16-bit RGB PNG; Pillow reads it at 8 bits per channel", stacklevel=3)
    return codes


def _codes(img: _PIL.Image) -> np.ndarray:
    """The pixel codes of a decoded Pillow image: grey (H, W) or RGB (H, W, 3), alpha dropped."""
    if img.mode.startswith("I;16"):  # 16-bit grey PNG (either byte order)
        return np.asarray(img).astype(np.uint16)
    if img.mode == "I":  # 32-bit grey, as older Pillows give 16-bit PNGs
        a = np.asarray(img)
        if a.size and (a.min() < 0 or a.max() > 65535):
            raise ValueError(f"grey values beyond 16 bits ({a.min()}..{a.max()})")
        return a.astype(np.uint16)
    if img.mode in ("1", "L", "LA", "La"):
        return np.asarray(img.convert("L"))
    return np.asarray(img.convert("RGB"))  # RGB, RGBA, P (palette), PA, CMYK, YCbCr...


def _linear(arr: np.ndarray, color_space: str, explicit: bool) -> np.ndarray:
    """Checked linear float32 texels (H, W, C), C in {1, 3}, from an array of codes or values."""
    kind, size = arr.dtype.kind, arr.dtype.itemsize
    if not (kind == "u" and size in (1, 2)) and not (kind == "f" and size in (4, 8)):
        raise TypeError(f"data must have dtype uint8, uint16, float32 or float64, got {arr.dtype}")
    if arr.ndim not in (2, 3) or (arr.ndim == 3 and arr.shape[2] not in (1, 3, 4)):
        raise ValueError(f"data must have shape (H, W), (H, W, 1), (H, W, 3) or (H, W, 4), got {arr.shape}")
    if arr.shape[0] == 0 or arr.shape[1] == 0:
        raise ValueError(f"data must have at least one texel, got shape {arr.shape}")
    if arr.ndim == 2:
        arr = arr[:, :, None]
    arr = arr[:, :, :3]  # alpha dropped
    if kind == "u":
        codes = arr.astype(np.dtype(f"u{size}"))  # native byte order for the table lookup
        if color_space == "srgb":
            values = srgb_to_linear(codes)
        else:
            values = codes / (255.0 if size == 1 else 65535.0)
        return np.ascontiguousarray(values, dtype=np.float32)
    if color_space == "srgb" and explicit:
        raise ValueError(
            "color_space='srgb' is for integer codes: float data is taken as linear values; "
            "pass color_space='linear', or uint8/uint16 sRGB codes"
        )
    values = arr.astype(np.float64)
    bad = ~(np.isfinite(values) & (values >= 0) & (values <= _FLOAT32_MAX))
    if bad.any():
        r, c, k = (int(i) for i in np.argwhere(bad)[0])
        v = values[r, c, k]
        why = "finite" if not np.isfinite(v) else (">= 0" if v < 0 else "within float32 range")
        raise ValueError(
            f"data must hold linear values that are finite, >= 0 and within float32 range; "
            f"texel (row {r}, column {c}) channel {k} is {float(v)!r} (not {why})"
        )
    return np.ascontiguousarray(values, dtype=np.float32)


# ---------------------------------------------------------------------------------------------


class Texture:
    """An image of linear values and how it is looked up, for a material's colour.

    ``data`` is a path (str or os.PathLike) to a PNG or JPEG file, or a NumPy array of shape
    (H, W), (H, W, 1), (H, W, 3) or (H, W, 4) (alpha is dropped), of dtype uint8, uint16, float32
    or float64; row 0 is the top of the image. Integer codes (and files) are decoded with the sRGB
    curve when ``color_space="srgb"`` (the default) or divided by 255 / 65535 when ``"linear"``.
    Float arrays are linear values, finite, >= 0 and within float32 range, whatever the default
    says; passing ``color_space="srgb"`` explicitly with one raises ValueError.

    ``wrap`` is ``"repeat"``, ``"clamp"`` or ``"mirror"``; ``filter`` ``"nearest"``,
    ``"bilinear"`` or ``"trilinear"`` (mip-mapped, level from the ray cone's footprint).
    ``scale`` (grey or RGB, >= 0) multiplies every sample (MTL's ``Kd`` times ``map_Kd``);
    ``uv' = uv * uv_scale + uv_offset`` before the lookup (MTL's ``-s`` and ``-o``).

    Raises TypeError for a value of the wrong kind, ValueError for a bad value or an undecodable
    file, OSError (FileNotFoundError, IsADirectoryError) for a file that cannot be opened; every
    message starts with the argument's name, and names the path for files. Compared and hashed by
    identity.
    """

    __slots__ = ("_native", "_image", "_color_space", "_path", "_wrap", "_filter", "_scale", "_uv_scale", "_uv_offset")

    def __init__(
        self,
        data: object,
        color_space: str = _DEFAULT_SPACE,
        wrap: str = "repeat",
        filter: str = "bilinear",
        scale: object = 1.0,
        *,
        uv_scale: object = (1.0, 1.0),
        uv_offset: object = (0.0, 0.0),
    ) -> None:
        explicit = color_space is not _DEFAULT_SPACE
        space = "srgb" if not explicit else _choice("color_space", color_space, COLOR_SPACES)
        options = _options(wrap, filter, scale, uv_scale, uv_offset)
        if isinstance(data, (str, os.PathLike)):
            path = os.fspath(data)
            if isinstance(path, bytes):
                raise TypeError(f"data must be a str path, got a path of bytes {path!r:.60}")
            texels = _linear(_read_file(path), space, explicit)
        elif isinstance(data, np.ndarray):
            path = None
            texels = _linear(np.asarray(data), space, explicit)
        else:
            raise TypeError(
                f"data must be a path (str or os.PathLike) to a PNG or JPEG file or a numpy array, "
                f"got {type(data).__name__}"
            )
        image = _core.Image(texels)
        self._init(image, space, path, options)

    def _init(self, image: _core.Image, color_space: str, path: str | None, options: tuple) -> None:
        set_ = object.__setattr__
        set_(self, "_image", image)
        set_(self, "_color_space", color_space)
        set_(self, "_path", path)
        wrap, filter, scale, uv_scale, uv_offset = options
        for name, value in zip(("_wrap", "_filter", "_scale", "_uv_scale", "_uv_offset"), options):
            set_(self, name, value)
        set_(self, "_native", _core.Texture(image, wrap, filter, scale, uv_scale, uv_offset))

    def __setattr__(self, name: str, value: object) -> None:
        raise AttributeError(f"Texture is immutable; use with_options() for other options (setting {name!r})")

    def with_options(self, **options: object) -> Texture:
        """A texture sharing this one's decoded image (no copy) with other ``wrap``, ``filter``,
        ``scale``, ``uv_scale`` or ``uv_offset``."""
        known = ("wrap", "filter", "scale", "uv_scale", "uv_offset")
        unknown = sorted(set(options) - set(known))
        if unknown:
            raise TypeError(f"with_options() got unknown option {unknown[0]!r}; options are {', '.join(known)}")
        current = dict(zip(known, (self._wrap, self._filter, self._scale, self._uv_scale, self._uv_offset)))
        current.update(options)
        new = object.__new__(Texture)
        new._init(self._image, self._color_space, self._path, _options(*(current[k] for k in known)))
        return new

    def sample(self, uv: object, footprint: object = None) -> np.ndarray:
        """The filtered values at rows of ``uv`` ((N, 2), or one (2,) pair), times ``scale``: (N, 3)
        float64. ``footprint`` ((N,) or a scalar) is log2 of the pixel's footprint width in uv
        units, read by ``filter="trilinear"`` only; None (or -inf) is the full-resolution level."""
        try:
            points = np.asarray(uv, dtype=np.float64)
        except (TypeError, ValueError, OverflowError) as exc:
            raise TypeError(f"uv must be an array of numbers of shape (N, 2), got {type(uv).__name__}") from exc
        if points.ndim == 1 and points.shape == (2,):
            points = points[None, :]
        if points.ndim != 2 or points.shape[1] != 2:
            raise ValueError(f"uv must have shape (N, 2), got {points.shape}")
        if footprint is None:
            widths = np.full(len(points), -np.inf)
        else:
            try:
                widths = np.broadcast_to(np.asarray(footprint, dtype=np.float64), (len(points),))
            except (TypeError, ValueError, OverflowError) as exc:
                raise ValueError(f"footprint must be a number or an array of shape ({len(points)},)") from exc
        return self._native.sample(np.ascontiguousarray(points), np.ascontiguousarray(widths))

    @property
    def shape(self) -> tuple[int, int, int]:
        """(H, W, C) of the image, C = 1 (grey) or 3 (RGB)."""
        return (self._image.height, self._image.width, self._image.channels)

    @property
    def channels(self) -> int:
        """1 (grey) or 3 (RGB)."""
        return int(self._image.channels)

    @property
    def color_space(self) -> str:
        """How integer codes were decoded: ``"srgb"`` or ``"linear"``."""
        return self._color_space

    @property
    def wrap(self) -> str:
        """``"repeat"``, ``"clamp"`` or ``"mirror"``."""
        return self._wrap

    @property
    def filter(self) -> str:
        """``"nearest"``, ``"bilinear"`` or ``"trilinear"``."""
        return self._filter

    @property
    def scale(self) -> tuple[float, float, float]:
        """The RGB factor of every sample."""
        return self._scale

    @property
    def uv_scale(self) -> tuple[float, float]:
        """``uv' = uv * uv_scale + uv_offset``."""
        return self._uv_scale

    @property
    def uv_offset(self) -> tuple[float, float]:
        """``uv' = uv * uv_scale + uv_offset``."""
        return self._uv_offset

    @property
    def path(self) -> str | None:
        """The file the image was read from, or None for an array."""
        return self._path

    @property
    def nbytes(self) -> int:
        """Bytes held by the image and its mip levels (shared by every texture made with with_options)."""
        return int(self._image.nbytes)

    def __copy__(self) -> Texture:
        return self  # immutable: a copy would only duplicate the texels

    def __deepcopy__(self, memo: dict) -> Texture:
        return self

    def __reduce__(self) -> tuple:
        # The native objects do not pickle: keep the decoded linear texels and rebuild from them.
        texels = self._image.level(0)
        options = (self._wrap, self._filter, self._scale, self._uv_scale, self._uv_offset)
        return (_unpickle, (texels, self._color_space, self._path, options))

    def __repr__(self) -> str:
        h, w, c = self.shape
        source = repr(self._path) if self._path is not None else "array"
        scale = self._scale[0] if len(set(self._scale)) == 1 else self._scale
        return (
            f"Texture({source}, {w}x{h} {'grey' if c == 1 else 'RGB'}, {self._color_space}, wrap={self._wrap!r}, "
            f"filter={self._filter!r}, scale={scale}, uv_scale={self._uv_scale}, uv_offset={self._uv_offset})"
        )


def _options(wrap: object, filter: object, scale: object, uv_scale: object, uv_offset: object) -> tuple:
    return (
        _choice("wrap", wrap, WRAPS),
        _choice("filter", filter, FILTERS),
        rgb("scale", scale),
        _pair("uv_scale", uv_scale),
        _pair("uv_offset", uv_offset),
    )


def _unpickle(texels: np.ndarray, color_space: str, path: str | None, options: tuple) -> Texture:
    """A pickled texture rebuilt from its linear texels (the source's color_space and path kept)."""
    texture = object.__new__(Texture)
    texture._init(_core.Image(np.ascontiguousarray(texels, dtype=np.float32)), color_space, path, _options(*options))
    return texture
