"""Mesh.with_smooth_normals: the area-weighted average at each position, and with a crease angle the
average over the faces within the crease, vertices split where their corners' normals differ."""

from __future__ import annotations

import math

import numpy as np
import pytest

import phongtrace as pt
from conftest import SPOT, icosphere
from phongtrace import mesh as mesh_module

CUBE_VERTICES = np.array([[x, y, z] for x in (-1.0, 1.0) for y in (-1.0, 1.0) for z in (-1.0, 1.0)])
# Two triangles per side, wound counter-clockwise seen from outside.
CUBE_FACES = np.array([[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1],
                       [2, 3, 7], [2, 7, 6], [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]])


def cube(**kwargs) -> pt.Mesh:
    return pt.Mesh(CUBE_VERTICES, CUBE_FACES, **kwargs)


def face_normals(mesh: pt.Mesh) -> np.ndarray:
    v = mesh.vertices.astype(np.float64)
    f = mesh.faces
    n = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    return n / np.linalg.norm(n, axis=1, keepdims=True)


def creased_reference(mesh: pt.Mesh, crease_deg: float) -> np.ndarray:
    """(M, 3, 3): the normal at every face corner, one corner at a time in Python: the unit sum of
    the area-weighted normals of the faces at that corner's position within the crease of its face."""
    v = mesh.vertices.astype(np.float64)
    f = mesh.faces
    area_n = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    length = np.linalg.norm(area_n, axis=1)
    unit = area_n / np.where(length > 0, length, 1)[:, None]
    at: dict[bytes, list[int]] = {}
    for face, corners in enumerate(f):
        for c in corners:
            at.setdefault(mesh.vertices[c].tobytes(), []).append(face)
    cos_t = math.cos(math.radians(crease_deg))
    out = np.zeros((len(f), 3, 3))
    for face, corners in enumerate(f):
        for k, c in enumerate(corners):
            total = np.zeros(3)
            for other in at[mesh.vertices[c].tobytes()]:
                if length[face] == 0 or length[other] == 0 or unit[face] @ unit[other] >= cos_t - 1e-12:
                    total += area_n[other]
            out[face, k] = total / (np.linalg.norm(total) or 1)
    return out


def random_meshes() -> list[pt.Mesh]:
    """Small meshes on a coarse lattice (many shared positions, sharp and shallow angles, repeated
    and zero-area faces) with uvs and colours, some vertices duplicated at the same position."""
    rng = np.random.default_rng(7)
    meshes = []
    for _ in range(5):
        v = rng.integers(0, 3, (30, 3)) * 0.5 + rng.normal(size=(30, 3)) * (rng.random((30, 1)) < 0.3)
        meshes.append(pt.Mesh(v, rng.integers(0, 30, (80, 3)), uvs=rng.random((30, 2)), colors=rng.random((30, 3))))
    return meshes


def test_a_cube_at_30_degrees_keeps_its_face_normals_exactly():
    for crease in (30, 0, 89.9):
        smooth = cube().with_smooth_normals(crease)
        assert len(smooth.vertices) == 24 and len(smooth.faces) == 12
        assert np.array_equal(smooth.vertices[smooth.faces], CUBE_VERTICES[CUBE_FACES])  # same corners, same order
        want = np.repeat(face_normals(cube())[:, None], 3, axis=1)
        assert np.array_equal(smooth.normals[smooth.faces], want)
    # From 90 degrees (the cube's edges count as within) the corners share one normal, leaning
    # toward all three sides (area-weighted: the side with both triangles at the corner weighs double).
    plain = cube().with_smooth_normals()
    assert np.all(np.abs(plain.normals) > 0.4)
    for crease in (90, 180):
        smooth = cube().with_smooth_normals(crease)
        assert len(smooth.vertices) == 8 and np.array_equal(smooth.normals, plain.normals)


def test_a_faceted_uv_sphere_gets_radial_normals_without_splits():
    sphere = pt.uv_sphere(1.0, 48, 24)
    faceted = pt.Mesh(sphere.vertices, sphere.faces, uvs=sphere.uvs)  # what an OBJ without vn gives
    smooth = faceted.with_smooth_normals(30)
    assert len(smooth.vertices) == len(sphere.vertices)  # nothing split: every angle is < 30 degrees
    assert np.array_equal(smooth.faces, sphere.faces) and np.array_equal(smooth.uvs, sphere.uvs)
    radial = sphere.vertices / np.linalg.norm(sphere.vertices, axis=1, keepdims=True)
    error = np.degrees(np.arccos(np.clip(np.sum(smooth.normals * radial, axis=1), -1, 1)))
    facets = np.degrees(np.arccos(np.clip(np.sum(face_normals(faceted)[:, None] * radial[sphere.faces], -1), -1, 1)))
    assert facets.max() > 3.5  # the faces are 7.5 degrees apart...
    latitude = np.degrees(np.arcsin(np.clip(radial[:, 1], -1, 1)))
    assert error[np.abs(latitude) < 70].max() < 0.5  # ...their average is radial within half a degree
    assert error.max() < 1.5  # (area weighting leans toward the bigger faces beside the pole fans)
    # The seam column, duplicated in the sphere, gets the same normal on both sides.
    assert np.array_equal(smooth.normals, faceted.with_smooth_normals().normals)


def test_180_degrees_is_the_average_without_crease():
    spot = pt.load_obj(SPOT)[0][0]
    for mesh in [spot, icosphere(2), cube(), *random_meshes()]:
        plain, at_180 = mesh.with_smooth_normals(), mesh.with_smooth_normals(180)
        for name in ("vertices", "faces", "normals", "uvs", "colors"):
            a, b = getattr(plain, name), getattr(at_180, name)
            assert (a is None and b is None) or np.array_equal(a, b), name


def test_no_crease_is_the_area_weighted_average_per_position():
    """The formula with_smooth_normals() has always had, written out with np.add.at."""
    for mesh in [pt.load_obj(SPOT)[0][0], *random_meshes()]:
        v = mesh.vertices.astype(np.float64)
        _, key = np.unique(mesh.vertices, axis=0, return_inverse=True)
        key = key.reshape(-1)
        f = mesh.faces
        face_n = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
        acc = np.zeros((key.max() + 1, 3))
        for k in range(3):
            np.add.at(acc, key[f[:, k]], face_n)
        n = acc[key]
        length = np.linalg.norm(n, axis=1, keepdims=True)
        want = np.where(length > 0, n / np.where(length > 0, length, 1), 0.0).astype(np.float32)
        got = mesh.with_smooth_normals()
        assert np.array_equal(got.normals, want)
        assert got.faces is mesh.faces or np.array_equal(got.faces, mesh.faces)
    # -0.0 and 0.0 are one position.
    v = np.array([[0.0, 0, 0], [-0.0, 0, 0], [1, 0, 0], [0, 1, 0], [0, -0.0, 1]])
    mesh = pt.Mesh(v, [[0, 2, 3], [1, 4, 2], [1, 3, 4]]).with_smooth_normals()
    assert np.array_equal(mesh.normals[0], mesh.normals[1])


@pytest.mark.parametrize("crease", [0, 10, 30, 60, 90, 150])
def test_creased_normals_equal_the_corner_by_corner_reference(crease):
    for mesh in random_meshes():
        smooth = mesh.with_smooth_normals(crease)
        np.testing.assert_allclose(smooth.normals[smooth.faces], creased_reference(mesh, crease), atol=2e-6)


def test_split_vertices_carry_their_position_uv_and_colour():
    rng = np.random.default_rng(3)
    uvs, colors = rng.random((8, 2)), rng.random((8, 3))
    for mesh in [cube(uvs=uvs, colors=colors), *random_meshes()]:
        smooth = mesh.with_smooth_normals(30)
        for name in ("vertices", "uvs", "colors"):
            assert np.array_equal(getattr(smooth, name)[smooth.faces], getattr(mesh, name)[mesh.faces]), name
        # Vertices are only split where the normals differ: no two vertices share vertex data and normal.
        rows = np.hstack([smooth.vertices, smooth.normals, smooth.uvs, smooth.colors])
        assert len(np.unique(rows, axis=0)) == len(rows)
        # The original vertices keep their indices; the copies come after them.
        assert np.array_equal(smooth.vertices[: len(mesh.vertices)], mesh.vertices)
    split = cube(uvs=uvs, colors=colors).with_smooth_normals(30)
    assert len(split.vertices) == 24
    assert np.array_equal(split.colors[split.faces], colors.astype(np.float32)[CUBE_FACES])


def test_a_hash_collision_gives_the_same_normals(monkeypatch):
    """Positions and (vertex, normal) pairs are grouped by a 64-bit hash of their bits; when two
    different rows share a hash, the rows themselves are sorted. Every row colliding takes that path."""
    meshes = [cube(), pt.load_obj(SPOT)[0][0], *random_meshes()]
    want = [(m.with_smooth_normals(), m.with_smooth_normals(30)) for m in meshes]
    monkeypatch.setattr(mesh_module, "_hash", lambda bits: np.zeros(len(bits), np.uint64))
    for mesh, (plain, creased) in zip(meshes, want):
        assert np.array_equal(mesh.with_smooth_normals().normals, plain.normals)
        again = mesh.with_smooth_normals(30)
        assert np.array_equal(again.normals[again.faces], creased.normals[creased.faces])
        assert len(again.vertices) == len(creased.vertices)


@pytest.mark.parametrize("bad", [-1, 180.5, float("nan"), float("inf")])
def test_bad_crease_values_are_refused_naming_the_argument(bad):
    with pytest.raises(ValueError, match="crease_deg"):
        cube().with_smooth_normals(bad)


@pytest.mark.parametrize("bad", ["30", True, [30]])
def test_crease_of_the_wrong_type_is_refused(bad):
    with pytest.raises(TypeError, match="crease_deg must be a real number"):
        cube().with_smooth_normals(bad)
