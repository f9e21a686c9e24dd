"""The native core of phongtrace (Rust, PyO3): validated meshes, the scene with its BVH, the
renderer, OBJ loading and the BRDF.

This is the private layer under the public package: it takes plain tuples that the Python
classes have already checked (``Camera._args()``, ``Material._args()``, ``light._args()``) and
checks them again. Use :mod:`phongtrace` instead.
"""

from collections.abc import Callable, Sequence
from os import PathLike
from typing import Any, TypedDict, final

import numpy as np
import numpy.typing as npt

__all__ = ["MAX_DEPTH", "MAX_SPP", "OUTPUTS", "Mesh", "Scene", "brdf", "load_obj"]

_Rgb = tuple[float, float, float]
#: ``(emissive, ambient, diffuse, specular, shininess, specular_model, reflectivity)``.
_MaterialArgs = tuple[_Rgb, _Rgb, _Rgb, _Rgb, float, str, _Rgb]
#: ``(kind, intensity, position, direction, attenuation, cutoff_deg, exponent, cast_shadows)``.
_LightArgs = tuple[str, _Rgb, _Rgb, _Rgb, _Rgb, float, float, bool]
#: ``(eye, target, up, fov_deg, width, height)``.
_CameraArgs = tuple[_Rgb, _Rgb, _Rgb, float, int, int]

class _RenderArgs(TypedDict):
    """A render's validated arguments, one key each (built by ``phongtrace.render``)."""

    camera: _CameraArgs
    lights: Sequence[_LightArgs]
    materials: Sequence[_MaterialArgs]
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
#: One OBJ object: ``(name, vertices, faces, normals or None, material tuple or None)``.
_Loaded = tuple[
    str,
    npt.NDArray[np.float32],
    npt.NDArray[np.int64],
    npt.NDArray[np.float32] | None,
    _MaterialArgs | None,
]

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
    ) -> Mesh:
        """Checks shapes and indices (ValueError naming the face and vertex) and copies the arrays."""
    @property
    def vertex_count(self) -> int:
        """Number of vertices."""
    @property
    def triangle_count(self) -> int:
        """Number of triangles."""

@final
class Scene:
    """The scene's geometry: instances of meshes, and the BVH built over them on demand."""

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
    """Loads an OBJ file (and its MTL); returns the objects and a list of warnings."""

def brdf(
    material: _MaterialArgs,
    w_in: npt.NDArray[np.float64],
    w_out: npt.NDArray[np.float64],
    normal: npt.NDArray[np.float64],
) -> npt.NDArray[np.float64]:
    """Evaluates the BRDF for rows of directions: ``(N, 3)`` arrays in, ``(N, 3)`` RGB out."""
