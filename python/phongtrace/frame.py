"""``Frame``, the arrays of one render, and its exports to other tools: Pillow images, PNG bytes
for Jupyter, ``.npy``/``.npz`` and EXR.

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

#: The outputs a Frame holds as attributes (the terms are in ``Frame.terms``).
_FIXED = ("color", "depth", "depth_z", "position", "normal", "normal_camera", "uv", "albedo", "alpha", "instance_id",
          "primitive_id", "sample_count")


def _srgb_encode(linear: np.ndarray) -> np.ndarray:
    """IEC 61966-2-1 sRGB transfer function on values already clamped to [0, 1]."""
    return np.where(linear <= 0.0031308, 12.92 * linear, 1.055 * np.power(linear, 1 / 2.4) - 0.055)


class Frame:
    """The arrays of one render; outputs that were not requested are ``None``.

    - ``color``: (H, W, 3) float32 linear RGB, not clamped (float64, as depth and normal, when
      rendered with ``precision="f64"``)
    - ``depth``: (H, W) float32 distance from the eye along the unit ray, ``inf`` on a miss
    - ``depth_z``: (H, W) float32 planar depth, the distance along the camera's viewing axis (what
      depth sensors report; ``depth * cos(angle to the axis)``), ``inf`` on a miss
    - ``position``: (H, W, 3) float32 world point of the hit, NaN on a miss
    - ``normal``: (H, W, 3) float32 world-space unit shading normal facing the viewer, zeros on a miss
    - ``uv``: (H, W, 2) float32 texture coordinates at the hit (OBJ convention, v up), NaN on a miss
      or on a mesh without ``uvs``
    - ``albedo``: (H, W, 3) float32 diffuse coefficient ``kd`` at the hit after textures and vertex
      colours, the background on a miss
    - ``alpha``: (H, W) float32 coverage: the fraction of the pixel's colour samples that hit
      geometry (0 or 1 at spp 1, anti-aliased above)
    - ``instance_id``: (H, W) int32 instance id, -1 on a miss
    - ``primitive_id``: (H, W) int32 face index within its mesh, -1 on a miss
    - ``sample_count``: (H, W) int32 colour samples taken per pixel (``spp`` unless adaptive)
    - ``terms``: the requested per-term outputs by name (``"emissive"``, ``"ambient"``,
      ``"diffuse"``, ``"specular"``, ``"reflected"``, ``"light:<index>"``), (H, W, 3) float32 each;
      ``frame["diffuse"]`` reads any output by name. The terms sum to ``color`` at every pixel
      (where a ray escapes, the background counts as ``emissive``)
    - ``stats``: seconds per phase (``build_s``, ``trace_s``, ``shade_s`` summed over threads,
      ``render_s`` wall clock), rays by kind (``camera_rays``, ``shadow_rays``,
      ``reflection_rays``), ``samples`` (colour samples taken), triangles, threads, ``textures``
      and ``texture_bytes`` (distinct images read and their memory with mip levels: an image
      shared by materials counts once), and ``effects``: what was simulated
    """

    def __init__(self, arrays: dict) -> None:
        self.stats: dict = arrays.pop("stats")
        #: The scene's background colour (what a sample that misses adds): ``color`` is
        #: ``alpha * c_hit + (1 - alpha) * background``.
        self.background: tuple[float, float, float] = tuple(arrays.pop("background", (0.0, 0.0, 0.0)))
        self.terms: dict[str, np.ndarray] = {k: v for k, v in arrays.items() if k not in _FIXED}
        self.color: np.ndarray | None = arrays.get("color")
        self.depth: np.ndarray | None = arrays.get("depth")
        self.depth_z: np.ndarray | None = arrays.get("depth_z")
        self.position: np.ndarray | None = arrays.get("position")
        self.normal: np.ndarray | None = arrays.get("normal")
        self.normal_camera: np.ndarray | None = arrays.get("normal_camera")
        self.alpha: np.ndarray | None = arrays.get("alpha")
        self.uv: np.ndarray | None = arrays.get("uv")
        self.albedo: np.ndarray | None = arrays.get("albedo")
        self.instance_id: np.ndarray | None = arrays.get("instance_id")
        self.primitive_id: np.ndarray | None = arrays.get("primitive_id")
        self.sample_count: np.ndarray | None = arrays.get("sample_count")

    def to_srgb8(self) -> np.ndarray:
        """Colour clamped to [0, 1], sRGB-encoded, as (H, W, 3) uint8."""
        if self.color is None:
            raise ValueError('this frame has no color output; render with outputs=["color", ...]')
        c = np.clip(np.nan_to_num(self.color, nan=0.0), 0.0, 1.0)
        return np.round(_srgb_encode(c) * 255.0).astype(np.uint8)

    def premultiplied(self) -> np.ndarray:
        """The colour over a transparent background: ``color - (1 - alpha) * background``, the
        render's colour without the background's share (``alpha * c_hit``, premultiplied
        alpha; the colour itself on a black background). Needs the ``alpha`` output."""
        if self.color is None or self.alpha is None:
            raise ValueError('premultiplied() needs the color and alpha outputs; render with '
                             'outputs=["color", "alpha"]')
        a = self.alpha[..., None].astype(np.float64)
        # The background as the render stored it (float32 on that path), so a miss gives 0 exactly.
        background = np.array(self.background, dtype=self.color.dtype).astype(np.float64)
        return (self.color - (1.0 - a) * background).astype(self.color.dtype)

    def save(self, path: str | os.PathLike, alpha: bool = False) -> None:
        """Writes the colour as an 8-bit sRGB PNG (clamped to [0, 1]). With ``alpha=True`` an RGBA
        PNG for compositing (render with ``outputs=["color", "alpha"]``): A is the ``alpha``
        output and RGB the colour of the geometry alone, ``premultiplied() / alpha`` (PNG's alpha
        is straight; the background's share is taken out, so edges carry no fringe of it)."""
        from PIL import Image

        if not alpha:
            Image.fromarray(self.to_srgb8(), mode="RGB").save(os.fspath(path), format="PNG")
            return
        if self.alpha is None:
            raise ValueError('save(alpha=True) needs the alpha output; render with outputs=["color", "alpha"]')
        a = np.clip(self.alpha, 0.0, 1.0)
        with np.errstate(divide="ignore", invalid="ignore"):
            straight = np.where(a[..., None] > 0, self.premultiplied() / a[..., None], 0.0)
        rgb = np.round(_srgb_encode(np.clip(np.nan_to_num(straight, nan=0.0), 0.0, 1.0)) * 255.0).astype(np.uint8)
        a8 = np.round(a * 255.0).astype(np.uint8)
        Image.fromarray(np.dstack([rgb, a8]), mode="RGBA").save(os.fspath(path), format="PNG")

    # The exports to other tools are the functions below; these are their entry points.
    def to_pil(self):  # -> PIL.Image.Image (Pillow is imported only when called)
        """Colour as an 8-bit sRGB ``PIL.Image`` (clamped to [0, 1])."""
        return to_pil(self)

    def _repr_png_(self) -> bytes | None:
        """PNG bytes of the colour, so a frame shows as an image in Jupyter (None without colour)."""
        return None if self.color is None else png_bytes(self)

    def save_npz(self, path: str | os.PathLike, compressed: bool = True) -> None:
        """Writes every output this frame holds, float and id, to one ``.npz`` file."""
        save_npz(self, path, compressed)

    def save_npy(self, path: str | os.PathLike, output: str = "color") -> None:
        """Writes one output (``"color"``, ``"depth"``...) as a ``.npy`` array."""
        save_npy(self, path, output)

    def save_exr(self, path: str | os.PathLike) -> None:
        """Writes the float outputs as float32 OpenEXR channels, alpha as ``A`` and planar depth as
        ``Z`` (see :func:`save_exr`; needs the ``exr`` extra)."""
        save_exr(self, path)

    def __getitem__(self, name: str) -> np.ndarray:
        """Any requested output by name, e.g. ``frame["depth"]`` or ``frame["light:0"]``."""
        if name in self.terms:
            return self.terms[name]
        value = getattr(self, name) if name in _FIXED else None
        if value is None:
            raise KeyError(f"{name!r} was not rendered; this frame has {self.outputs}")
        return value

    @property
    def outputs(self) -> list[str]:
        """The names of the outputs this frame holds."""
        fixed = [n for n in _FIXED if getattr(self, n) is not None]
        return fixed + list(self.terms)

    def __repr__(self) -> str:
        present = self.outputs
        shape = self[present[0]].shape[:2]
        return f"Frame({shape[1]}x{shape[0]}, outputs={present})"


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


#: The vector outputs besides colour: EXR layer name and component names.
_EXR_LAYERS = (("normal", "N", "XYZ"), ("position", "P", "XYZ"), ("albedo", "albedo", "RGB"), ("uv", "uv", "UV"))


def save_exr(frame: Frame, path: str | os.PathLike) -> None:
    """Writes the float outputs to an OpenEXR file (32-bit float channels, ZIP compression).

    Channels, for the outputs the frame holds: ``R G B`` (linear colour; premultiplied by
    ``A`` as EXR expects when the frame has alpha: :meth:`Frame.premultiplied`), ``A`` (alpha),
    ``Z`` (the planar ``depth_z`` when the frame has it, else the ray distance ``depth``; ``inf``
    on a miss), ``depth`` (the ray distance, when ``Z`` is ``depth_z``), ``N.X N.Y N.Z``
    (normal), ``P.X P.Y P.Z`` (position), ``albedo.R albedo.G albedo.B``, ``uv.U uv.V``, and
    ``<term>.R <term>.G <term>.B`` per term (``light:0`` as ``light_0``). The integer outputs
    (ids, ``sample_count``) are not written: save them with :meth:`Frame.save_npz`. Needs the
    ``openexr`` package (extra ``exr``).
    """
    try:
        import OpenEXR
    except ImportError as exc:
        raise ImportError("save_exr needs the openexr package: pip install 'phongtrace[exr]'") from exc

    def f32(a: np.ndarray) -> np.ndarray:
        return np.ascontiguousarray(a, dtype=np.float32)

    channels: dict[str, np.ndarray] = {}
    if frame.color is not None:
        channels["RGB"] = f32(frame.color if frame.alpha is None else frame.premultiplied())
    if frame.alpha is not None:
        channels["A"] = f32(frame.alpha)
    if frame.depth_z is not None:
        channels["Z"] = f32(frame.depth_z)
        if frame.depth is not None:
            channels["depth"] = f32(frame.depth)
    elif frame.depth is not None:
        channels["Z"] = f32(frame.depth)
    layers = [(getattr(frame, output), layer, components) for output, layer, components in _EXR_LAYERS]
    layers += [(value, name.replace(":", "_"), "RGB") for name, value in getattr(frame, "terms", {}).items()]
    for value, layer, components in layers:
        for i, component in enumerate(components if value is not None else ""):
            channels[f"{layer}.{component}"] = f32(value[..., i])
    if not channels:
        raise ValueError("this frame has no float output (color, alpha, depth, normal...) to write")
    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}
    with OpenEXR.File(header, channels) as f:
        f.write(os.fspath(path))
