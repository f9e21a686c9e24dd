"""A frame's arrays out to other tools: Pillow images, PNG bytes for Jupyter, ``.npy``/``.npz`` and EXR.

The colour output is linear RGB, not clamped. 8-bit exports (PIL, PNG) clamp to [0, 1] and
sRGB-encode; the float exports (``.npy``, ``.npz``, EXR) keep the linear values bit for bit.
"""

from __future__ import annotations

import io
import os
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from PIL import Image

    from .render import Frame

#: The output names, in the order the exports write them.
_NAMES = ("color", "depth", "normal", "instance_id", "primitive_id")


def to_pil(frame: Frame) -> Image.Image:
    """The colour as an 8-bit sRGB ``PIL.Image`` (clamped to [0, 1])."""
    from PIL import Image

    return Image.fromarray(frame.to_srgb8())


def png_bytes(frame: Frame) -> bytes:
    """The colour as 8-bit sRGB PNG bytes."""
    buffer = io.BytesIO()
    to_pil(frame).save(buffer, format="PNG")
    return buffer.getvalue()


def arrays(frame: Frame) -> dict[str, np.ndarray]:
    """The outputs the frame holds, by name (per-term outputs, if any, after the fixed ones)."""
    fixed = {name: getattr(frame, name) for name in _NAMES if getattr(frame, name) is not None}
    return {**fixed, **getattr(frame, "terms", {})}


def save_npz(frame: Frame, path: str | os.PathLike, compressed: bool = True) -> None:
    """Writes every output the frame holds to one ``.npz`` (``np.load(path)["depth"]``...)."""
    save = np.savez_compressed if compressed else np.savez
    save(os.fspath(path), **arrays(frame))


def save_npy(frame: Frame, path: str | os.PathLike, output: str = "color") -> None:
    """Writes one output as a ``.npy`` array."""
    if output not in _NAMES:
        raise ValueError(f"output must be one of {list(_NAMES)}, got {output!r}")
    value = getattr(frame, output)
    if value is None:
        raise ValueError(f"this frame has no {output} output; render with outputs=[{output!r}, ...]")
    np.save(os.fspath(path), value)


def save_exr(frame: Frame, path: str | os.PathLike) -> None:
    """Writes the float outputs to an OpenEXR file (32-bit float channels, ZIP compression).

    Channels: ``R G B`` (linear colour), ``Z`` (depth, ``inf`` on a miss) and ``N.X N.Y N.Z``
    (normal), for the outputs the frame holds. Needs the ``openexr`` package (extra ``exr``).
    """
    try:
        import OpenEXR
    except ImportError as exc:
        raise ImportError("save_exr needs the openexr package: pip install 'phongtrace[exr]'") from exc
    channels: dict[str, np.ndarray] = {}
    if frame.color is not None:
        channels["RGB"] = np.ascontiguousarray(frame.color, dtype=np.float32)
    if frame.depth is not None:
        channels["Z"] = np.ascontiguousarray(frame.depth, dtype=np.float32)
    if frame.normal is not None:
        for i, axis in enumerate("XYZ"):
            channels[f"N.{axis}"] = np.ascontiguousarray(frame.normal[..., i], dtype=np.float32)
    if not channels:
        raise ValueError("this frame has no float output (color, depth or normal) to write")
    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}
    with OpenEXR.File(header, channels) as f:
        f.write(os.fspath(path))
