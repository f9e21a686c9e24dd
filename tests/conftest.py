"""Shared fixtures: small analytic meshes and the paths of the public test meshes."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

import phongtrace as pt

ROOT = Path(__file__).resolve().parent.parent
DATA = Path(__file__).resolve().parent / "data"
SPOT = ROOT / "python" / "phongtrace" / "data" / "spot.obj"
SHARED_SCENES = Path(os.environ.get("PHONGTRACE_SHARED_SCENES", ROOT.parent / "shared" / "scenes"))


def shared_scene(name: str) -> Path:
    """A mesh from ../shared/scenes; the test is skipped when that folder is not beside the checkout."""
    path = SHARED_SCENES / name
    if not path.exists():
        pytest.skip(f"{path} not present (the shared folder is not beside this checkout)")
    return path


def quad(size: float = 1.0, z: float = 0.0) -> pt.Mesh:
    """The square [-size, size]^2 in the plane z, two triangles, geometric normal +z."""
    s = size
    v = np.array([[-s, -s, z], [s, -s, z], [s, s, z], [-s, s, z]])
    return pt.Mesh(v, [[0, 1, 2], [0, 2, 3]])


def bumpy_patch(n: int = 6) -> pt.Mesh:
    """A curved grid z = 0.3 (x^2 - y^2) over [-1, 1]^2 with its analytic unit normals."""
    xs = np.linspace(-1, 1, n + 1)
    x, y = np.meshgrid(xs, xs, indexing="xy")
    z = 0.3 * (x**2 - y**2)
    v = np.stack([x, y, z], -1).reshape(-1, 3)
    normals = np.stack([-0.6 * x, 0.6 * y, np.ones_like(x)], -1).reshape(-1, 3)
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    faces = []
    for i in range(n):
        for j in range(n):
            a = i * (n + 1) + j
            faces += [[a, a + 1, a + n + 2], [a, a + n + 2, a + n + 1]]
    return pt.Mesh(v, np.array(faces), normals)


def icosphere(subdivisions: int = 2) -> pt.Mesh:
    """A closed unit icosphere (shared vertices, outward normals)."""
    t = (1 + 5**0.5) / 2
    v = [[-1, t, 0], [1, t, 0], [-1, -t, 0], [1, -t, 0], [0, -1, t], [0, 1, t],
         [0, -1, -t], [0, 1, -t], [t, 0, -1], [t, 0, 1], [-t, 0, -1], [-t, 0, 1]]
    f = [[0, 11, 5], [0, 5, 1], [0, 1, 7], [0, 7, 10], [0, 10, 11], [1, 5, 9], [5, 11, 4], [11, 10, 2],
         [10, 7, 6], [7, 1, 8], [3, 9, 4], [3, 4, 2], [3, 2, 6], [3, 6, 8], [3, 8, 9], [4, 9, 5],
         [2, 4, 11], [6, 2, 10], [8, 6, 7], [9, 8, 1]]
    verts = [np.array(p, float) / np.linalg.norm(p) for p in v]
    for _ in range(subdivisions):
        cache: dict[tuple[int, int], int] = {}

        def mid(a: int, b: int, cache: dict[tuple[int, int], int] = cache) -> int:
            key = (min(a, b), max(a, b))
            if key not in cache:
                m = verts[a] + verts[b]
                verts.append(m / np.linalg.norm(m))
                cache[key] = len(verts) - 1
            return cache[key]

        f = [
            tri
            for a, b, c in f
            for tri in ([a, mid(a, b), mid(c, a)], [b, mid(b, c), mid(a, b)],
                        [c, mid(c, a), mid(b, c)], [mid(a, b), mid(b, c), mid(c, a)])
        ]
    vv = np.array(verts)
    return pt.Mesh(vv, np.array(f), vv)


@pytest.fixture
def spot_path() -> Path:
    return SPOT
