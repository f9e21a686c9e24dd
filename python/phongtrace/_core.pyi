"""The native core of phongtrace (Rust, PyO3): validated meshes, the scene with its BVH, the
renderer, OBJ loading and the BRDF.

This is the private layer under the public package: it takes the package's own objects, already
checked (``Camera``, the lights, ``Material``), reads their attributes, and checks the values again.
Use :mod:`phongtrace` instead.
"""

from collections.abc import Callable, Sequence
from os import PathLike
from pathlib import Path
from typing import Any, Protocol, TypedDict, final

import numpy as np
import numpy.typing as npt

__all__ = ["MAX_DEPTH", "MAX_SPP", "OUTPUTS", "Image", "Mesh", "Scene", "Texture", "brdf", "camera_frame",
           "codes_by_table", "load_obj"]

_Rgb = tuple[float, float, float]

class _Camera(Protocol):
    """What is read of a ``phongtrace.Camera``."""

    @property
    def eye(self) -> _Rgb: ...
    @property
    def _orientation(self) -> tuple[str, Sequence[float]]:
        """``("look_at", target + up)`` or ``("axes", right + down + forward)``."""
    @property
    def _projection(self) -> tuple[str, Sequence[float]]:
        """``("fov", [fov])``, ``("intrinsics", [fx, fy, cx, cy])`` or ``("orthographic", [view_height])``."""
    @property
    def width(self) -> int: ...
    @property
    def height(self) -> int: ...

class _Light(Protocol):
    """What is read of a phongtrace light: ``_kind`` (``"ambient"``, ``"directional"``,
    ``"point"`` or ``"spot"``), ``intensity``, and those of ``position``, ``direction``,
    ``attenuation``, ``cutoff``, ``exponent`` and ``cast_shadows`` its kind has."""

    @property
    def _kind(self) -> str: ...
    @property
    def intensity(self) -> _Rgb: ...

class _Material(Protocol):
    """What is read of a ``phongtrace.Material``."""

    @property
    def emissive(self) -> _Rgb: ...
    @property
    def ambient(self) -> _Rgb: ...
    @property
    def diffuse(self) -> _Rgb: ...
    @property
    def specular(self) -> _Rgb: ...
    @property
    def shininess(self) -> float: ...
    @property
    def specular_model(self) -> str: ...
    @property
    def reflectivity(self) -> _Rgb: ...

class _MaterialDict(TypedDict):
    """An OBJ object's material, as ``phongtrace.Material(**d)`` takes it."""

    emissive: _Rgb
    ambient: _Rgb
    diffuse: _Rgb
    specular: _Rgb
    shininess: float
    specular_model: str
    reflectivity: _Rgb

class _RenderArgs(TypedDict):
    """A render's validated arguments, one key each (built by ``phongtrace.render``)."""

    camera: _Camera
    lights: Sequence[_Light]
    materials: Sequence[_Material]
    background: _Rgb
    outputs: Sequence[str]
    spp: int
    seed: int
    sampler: str
    tolerance: float | None
    max_depth: int
    threads: int
    bvh: str
    precision: str
    layout: str

class _LoadedMap(TypedDict):
    """One texture map of an OBJ object's material (an MTL ``map_*`` line)."""

    slot: str  # the material field: emissive, ambient, diffuse, specular or shininess
    path: Path  # resolved relative to the MTL file; it may not exist
    scale: _Rgb  # the MTL constant it multiplies (Kd for map_Kd...), 1 where the file gives none
    uv_scale: tuple[float, float]  # -s u v
    uv_offset: tuple[float, float]  # -o u v
    wrap: str  # "repeat", or "clamp" for -clamp on

class _Loaded(TypedDict):
    """One OBJ object."""

    name: str
    vertices: npt.NDArray[np.float32]
    faces: npt.NDArray[np.int64]
    normals: npt.NDArray[np.float32] | None
    uvs: npt.NDArray[np.float32] | None
    colors: npt.NDArray[np.float32] | None
    material: _MaterialDict | None
    material_name: str | None
    maps: list[_LoadedMap]

#: The largest samples-per-pixel count a render accepts.
MAX_SPP: int
#: The largest mirror-reflection depth a render accepts.
MAX_DEPTH: int
#: The fixed output names a render accepts (besides ``light:<index>``): color, depth, normal,
#: instance_id, primitive_id, and the per-term emissive, ambient, diffuse, specular, reflected.
OUTPUTS: list[str]

@final
class Mesh:
    """A validated mesh in object space, shared by every instance of it."""

    def __new__(
        cls,
        vertices: npt.NDArray[np.float32],
        faces: npt.NDArray[np.int64],
        normals: npt.NDArray[np.float32] | None = None,
        uvs: npt.NDArray[np.float32] | None = None,
        colors: npt.NDArray[np.float32] | None = None,
    ) -> Mesh:
        """Checks shapes and indices (ValueError naming the face and vertex) and copies the arrays."""
    @property
    def vertex_count(self) -> int:
        """Number of vertices."""
    @property
    def triangle_count(self) -> int:
        """Number of triangles."""

@final
class Image:
    """Linear float32 texels with their mip pyramid, shared by every texture that uses them.

    Row 0 is the image's top row. The pyramid halves both sizes (rounded down, at least 1) by
    box-filtering linear values, down to 1x1; it is built with the GIL released.
    """

    def __new__(cls, data: npt.NDArray[np.float32]) -> Image:
        """``data``: float32 (H, W, C) with C 1 or 3, or (H, W) for C = 1; values finite and >= 0
        (ValueError naming the texel otherwise; TypeError for another dtype or rank). Copied."""
    @property
    def width(self) -> int:
        """Width in texels."""
    @property
    def height(self) -> int:
        """Height in texels."""
    @property
    def channels(self) -> int:
        """Values per texel: 1 or 3."""
    @property
    def levels(self) -> int:
        """Number of mip levels, the image included."""
    @property
    def nbytes(self) -> int:
        """Bytes held by all levels."""
    def level(self, index: int) -> npt.NDArray[np.float32]:
        """Mip level ``index`` (0 = the image) as a new (H, W, C) float32 array."""

@final
class Texture:
    """An image with how it is looked up: wrap mode, filter, RGB factor and uv transform."""

    def __new__(
        cls,
        image: Image,
        wrap: str,
        filter: str,
        scale: tuple[float, float, float],
        uv_scale: tuple[float, float],
        uv_offset: tuple[float, float],
    ) -> Texture:
        """``wrap``: ``"repeat"``, ``"clamp"`` or ``"mirror"``; ``filter``: ``"nearest"``,
        ``"bilinear"`` or ``"trilinear"`` (ValueError naming the argument otherwise); ``scale``
        finite and >= 0, ``uv_scale`` and ``uv_offset`` finite. The image is shared, not copied."""
    @property
    def channels(self) -> int:
        """Values per texel of the image: 1 or 3."""
    def sample(
        self, uv: npt.NDArray[np.float64], footprint: npt.NDArray[np.float64]
    ) -> npt.NDArray[np.float64]:
        """The filtered values at rows of uv, ``(N, 2)``, with footprints ``(N,)`` (log2 of the
        pixel's footprint width in uv units; -inf = level 0): ``(N, 3)`` RGB times ``scale``."""

@final
class Scene:
    """The scene's geometry: instances of meshes, and the BVH built over them on demand.

    Safe to use from many threads: renders share the built BVH read-only; an instance added
    while renders run is in the next render's geometry, not theirs.
    """

    def __new__(cls) -> Scene:
        """An empty scene."""
    def add_instance(self, mesh: Mesh, transform: Sequence[Sequence[float]]) -> int:
        """Adds an instance of ``mesh`` placed by the row-major 4x4 ``transform``; returns its id."""
    @property
    def instance_count(self) -> int:
        """Number of instances."""
    @property
    def is_built(self) -> bool:
        """True when a BVH is built and current."""
    def build(self, bvh: str = "fast", threads: int = 0) -> float:
        """Builds the BVH now if it is missing or was built with another preset; returns seconds."""
    def explain(self, args: _RenderArgs) -> list[tuple[str, bool, str]]:
        """Each effect and whether a render with these arguments would simulate it, with the
        reason: ``(name, on, why)`` (builds the BVH if needed, renders nothing)."""
    def render(
        self,
        args: _RenderArgs,
        progress: Callable[[int, int], object] | None = None,
    ) -> dict[str, Any]:
        """Renders; returns a dict of NumPy arrays (the outputs asked for) plus ``"stats"``.

        ``threads=0`` means one per core. The GIL is released while the BVH builds and the image
        renders; ``progress(rows_done, rows_total)`` is called about 20 times a second and
        Ctrl-C raises KeyboardInterrupt.
        """

def load_obj(path: str | PathLike[str]) -> tuple[list[_Loaded], list[str]]:
    """Loads an OBJ file (and its MTL); returns the objects and a list of warnings.

    Each object has one vertex per (position, vt, vn) triple its faces use; ``uvs`` and
    ``colors`` (linear, decoded from the file's sRGB) when every vertex has them; its material's
    values clamped into range and its ``map_*`` lines described, not read. OSError for a file
    that cannot be read, ValueError naming the file and line for a malformed one.
    """

def camera_frame(
    camera: _Camera,
) -> tuple[tuple[float, float, float, float] | None, tuple[tuple[float, float, float], ...]]:
    """A camera's intrinsics ``(fx, fy, cx, cy)`` (None when orthographic) and its OpenCV axes
    ``(right, down, forward)`` in world space, as the core computes them."""

def codes_by_table(
    linear: npt.NDArray[np.float32],
    first: npt.NDArray[np.uint8],
    step: npt.NDArray[np.uint32],
    shift: int,
) -> npt.NDArray[np.uint8]:
    """``(H, W, C)`` float32 linear values as 8-bit codes through a table over their float bits:
    per bucket of ``2**shift`` bit patterns its first code and the pattern where the code steps
    up (``phongtrace.viewer.image`` builds it). Releases the GIL."""

def brdf(
    material: _Material,
    w_in: npt.NDArray[np.float64],
    w_out: npt.NDArray[np.float64],
    normal: npt.NDArray[np.float64],
) -> npt.NDArray[np.float64]:
    """Evaluates the BRDF for rows of directions: ``(N, 3)`` arrays in, ``(N, 3)`` RGB out."""
