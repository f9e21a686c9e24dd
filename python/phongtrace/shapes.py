"""Meshes made from formulas: the UV sphere a planet's equirectangular texture wraps."""

from __future__ import annotations

import numpy as np

from ._validate import integer, number
from .mesh import Mesh


def uv_sphere(radius: float = 1.0, segments: int = 64, rings: int = 32) -> Mesh:
    """A sphere centred on the origin with smooth unit normals and uvs for an equirectangular map.

    ``segments`` (>= 3) divide the longitude, ``rings`` (>= 2) the latitude. +y is north; longitude
    0 faces +z and longitude +90 deg (east) faces +x, so seen from outside with north up, east is
    to the right. A point at longitude ``lon`` and latitude ``lat`` (degrees) is
    ``radius * (cos lat sin lon, sin lat, cos lat cos lon)`` with
    ``u = (lon + 180) / 360`` and ``v = (lat + 90) / 180``: an image whose column runs over the
    longitude from -180 deg at its left edge and whose row 0 is latitude +90 deg (plate carrée, as
    Natural Earth and NASA's Blue Marble are) lands the right way round (OBJ convention: v up,
    row 0 of the image at v = 1).

    The seam at longitude +-180 deg is a duplicated column of vertices (u = 0 and u = 1, at the
    same positions bit for bit, so the surface stays watertight), and each pole is one vertex per
    segment with u at the segment's middle, so the texture does not smear towards the poles.
    ``2 segments + (rings - 1)(segments + 1)`` vertices, ``2 segments (rings - 1)`` triangles,
    counter-clockwise seen from outside.
    """
    r = number("radius", radius)
    if r <= 0:
        raise ValueError(f"radius must be > 0, got {r}")
    n = integer("segments", segments, minimum=3)
    m = integer("rings", rings, minimum=2)

    # Inner rings j = 1 .. m-1 (latitude 90 - 180 j / m), columns i = 0 .. n (the last one the seam).
    lat = np.radians(90.0 - 180.0 * np.arange(1, m) / m)[:, None]
    lon = np.radians(-180.0 + 360.0 * np.arange(n + 1) / n)[None, :]
    unit = np.stack(np.broadcast_arrays(np.cos(lat) * np.sin(lon), np.sin(lat), np.cos(lat) * np.cos(lon)), -1)
    # cos(pi / 2) is 6e-17, not 0: snap such round-off to 0 so the quarter meridians lie exactly on
    # the axis planes (a column at z = 6e-17 left rays in the plane z = 0 missing every triangle).
    unit[np.abs(unit) < 1e-12] = 0.0
    unit[:, n] = unit[:, 0]  # sin(+-pi) differ in the last bits: make the seam columns identical
    ring_uv = np.stack(np.broadcast_arrays(np.arange(n + 1) / n, 1.0 - np.arange(1, m)[:, None] / m), -1)

    # Poles: one vertex per segment, u at the segment's middle.
    pole_u = (np.arange(n) + 0.5) / n
    north = np.tile([0.0, 1.0, 0.0], (n, 1))
    south = np.tile([0.0, -1.0, 0.0], (n, 1))
    normals = np.concatenate([north, unit.reshape(-1, 3), south])
    uvs = np.concatenate([np.stack([pole_u, np.ones(n)], -1), ring_uv.reshape(-1, 2),
                          np.stack([pole_u, np.zeros(n)], -1)])

    # Index of inner ring j (1-based) column i; the south pole's vertices follow the last ring.
    def ring(j: int) -> np.ndarray:
        return n + (j - 1) * (n + 1) + np.arange(n + 1)

    i = np.arange(n)
    first, last = ring(1), ring(m - 1)
    south_start = n + (m - 1) * (n + 1)
    faces = [np.stack([i, first[i], first[i + 1]], -1)]  # north cap, (pole, west, east)
    for j in range(1, m - 1):
        a, b = ring(j), ring(j + 1)  # a above b
        faces.append(np.stack([a[i], b[i], b[i + 1]], -1))
        faces.append(np.stack([a[i], b[i + 1], a[i + 1]], -1))
    faces.append(np.stack([last[i], south_start + i, last[i + 1]], -1))  # south cap
    return Mesh(normals * r, np.concatenate(faces), normals, uvs)
