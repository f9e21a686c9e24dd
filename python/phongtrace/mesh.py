"""Triangle meshes in object coordinates, and OBJ loading."""

from __future__ import annotations

import os
import warnings

import numpy as np

from . import _core
from ._validate import array
from .material import Material


class Mesh:
    """An immutable triangle mesh: ``vertices`` (N, 3) floats, ``faces`` (M, 3) vertex indices,
    optional per-vertex ``normals`` (N, 3).

    With normals, shading interpolates them with barycentrics and renormalises (smooth shading);
    without, it uses each triangle's geometric normal (flat shading). Arrays of any real dtype and
    memory layout are accepted and copied to float32 / int64 where needed. Faces of zero area are
    kept in the mesh but never hit.
    """

    __slots__ = ("_native", "_vertices", "_faces", "_normals")

    def __init__(self, vertices: object, faces: object, normals: object | None = None) -> None:
        v = array("vertices", vertices, columns=3, kinds="fiu", dtype=np.float32)
        f = array("faces", faces, columns=3, kinds="iu", dtype=np.int64)
        n = None if normals is None else array("normals", normals, columns=3, kinds="fiu", dtype=np.float32)
        if n is not None and len(n) != len(v):
            raise ValueError(f"normals must have one row per vertex, shape ({len(v)}, 3), got {n.shape}")
        self._native = _core.Mesh(v, f, n)
        for a in (v, f, n):
            if a is not None:
                a.setflags(write=False)
        self._vertices, self._faces, self._normals = v, f, n

    @property
    def vertices(self) -> np.ndarray:
        """(N, 3) float32 vertex positions (read-only)."""
        return self._vertices

    @property
    def faces(self) -> np.ndarray:
        """(M, 3) int64 vertex indices (read-only)."""
        return self._faces

    @property
    def normals(self) -> np.ndarray | None:
        """(N, 3) float32 vertex normals, or None for flat shading (read-only)."""
        return self._normals

    @property
    def triangle_count(self) -> int:
        """Number of triangles."""
        return len(self._faces)

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """The (min, max) corners of the vertices' bounding box, float64."""
        used = self._vertices[np.unique(self._faces)] if len(self._faces) else self._vertices
        return used.min(axis=0).astype(np.float64), used.max(axis=0).astype(np.float64)

    def with_smooth_normals(self) -> Mesh:
        """A copy with area-weighted vertex normals (vertices at the same position share one)."""
        v = self._vertices.astype(np.float64)
        _, key = np.unique(self._vertices, axis=0, return_inverse=True)
        key = key.reshape(-1)
        f = self._faces
        face_n = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
        acc = np.zeros((key.max() + 1, 3))
        for k in range(3):
            np.add.at(acc, key[f[:, k]], face_n)
        n = acc[key]
        length = np.linalg.norm(n, axis=1, keepdims=True)
        n = np.where(length > 0, n / np.where(length > 0, length, 1), 0.0)
        return Mesh(self._vertices, self._faces, n)

    @classmethod
    def from_trimesh(cls, mesh: object, normals: bool = True) -> Mesh:
        """A Mesh from a ``trimesh.Trimesh`` or any object with ``vertices`` (N, 3) and ``faces``
        (M, 3) arrays (Open3D-style wrappers, a ``SimpleNamespace``...).

        Duck-typed, so trimesh is not needed. The object's ``vertex_normals`` (N, 3), when it has
        them and ``normals`` is true, give smooth shading; otherwise shading is flat.
        """
        missing = [name for name in ("vertices", "faces") if not hasattr(mesh, name)]
        if missing:
            raise TypeError(
                f"mesh must have .vertices and .faces arrays (like trimesh.Trimesh), "
                f"{type(mesh).__name__} has no .{missing[0]}"
            )
        n = getattr(mesh, "vertex_normals", None) if normals else None
        return cls(mesh.vertices, mesh.faces, n)

    def __reduce__(self) -> tuple:
        # The native handle does not pickle; the arrays do, and the constructor rebuilds it.
        return (Mesh, (self._vertices, self._faces, self._normals))

    def __repr__(self) -> str:
        kind = "smooth" if self._normals is not None else "flat"
        return f"Mesh({len(self._vertices)} vertices, {len(self._faces)} triangles, {kind})"


def load_obj(path: str | os.PathLike) -> list[tuple[Mesh, Material]]:
    """Loads every object of an OBJ file with its MTL material.

    Polygons are triangulated; ``Ka Kd Ks Ke Ns`` map to ambient, diffuse, specular, emissive and
    shininess, and an object without a material gets ``Material()``. Raises OSError when the file
    cannot be read and ValueError when it is malformed; a missing MTL file only warns.
    """
    if not isinstance(path, (str, os.PathLike)):
        raise TypeError(f"path must be a str or os.PathLike, got {type(path).__name__}")
    objects, problems = _core.load_obj(os.fspath(path))
    for problem in problems:
        warnings.warn(problem, stacklevel=2)
    result = []
    for obj in objects:
        mat = obj["material"]
        material = Material() if mat is None else Material(**mat)
        result.append((Mesh(obj["vertices"], obj["faces"], obj["normals"]), material))
    return result
