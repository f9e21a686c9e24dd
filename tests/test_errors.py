"""Bad input raises TypeError or ValueError naming the argument; nothing crashes."""

from __future__ import annotations

import types

import numpy as np
import pytest

import phongtrace as pt
from conftest import quad
from phongtrace.render import _native_args

TRI = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])


@pytest.mark.parametrize(
    "kwargs, exc, words",
    [
        ({"vertices": np.zeros((5, 2))}, ValueError, r"vertices must have shape \(N, 3\), got \(5, 2\)"),
        ({"vertices": [["a", "b", "c"]] * 3}, TypeError, "vertices must hold real numbers"),
        ({"faces": [[0, 1]]}, ValueError, r"faces must have shape \(N, 3\)"),
        ({"faces": [[0.0, 1.0, 2.0]]}, TypeError, "faces must hold integers"),
        ({"faces": [[0, 1, 3]]}, ValueError, "face 0 uses vertex 3, but the mesh has 3 vertices"),
        ({"faces": [[0, -1, 2]]}, ValueError, "faces.*vertex -1"),
        ({"vertices": TRI + np.nan}, ValueError, "vertices must be finite"),
        ({"vertices": TRI + np.inf}, ValueError, "vertices must be finite"),
        ({"normals": np.ones((2, 3))}, ValueError, "normals must have one row per vertex"),
    ],
)
def test_mesh_errors(kwargs, exc, words):
    args = {"vertices": TRI, "faces": [[0, 1, 2]], **kwargs}
    with pytest.raises(exc, match=words):
        pt.Mesh(**args)


def test_mesh_accepts_non_contiguous_and_other_dtypes():
    big = np.zeros((3, 6), dtype=np.float64)
    big[:, ::2] = TRI
    m = pt.Mesh(big[:, ::2], np.array([[0, 1, 2]], dtype=np.uint16))
    np.testing.assert_array_equal(m.vertices, TRI.astype(np.float32))
    assert m.vertices.flags.c_contiguous and m.faces.dtype == np.int64


@pytest.mark.parametrize(
    "kwargs, exc, words",
    [
        ({"fov": 0}, ValueError, r"fov must be in \(0, 180\)"),
        ({"fov": 180}, ValueError, "fov"),
        ({"fov": "wide"}, TypeError, "fov must be a real number"),
        ({"width": 0}, ValueError, "width must be >= 1"),
        ({"height": 2.5}, TypeError, "height must be an integer"),
        ({"width": 1 << 20, "height": 1 << 20}, ValueError, "width x height"),
        ({"eye": (0, 0, 0), "target": (0, 0, 0)}, ValueError, "target must differ from eye"),
        ({"up": (0, 0, 1), "eye": (0, 0, 5)}, ValueError, "up must not be parallel"),
        ({"eye": (0, float("nan"), 5)}, ValueError, r"eye\[1\] must be finite"),
        ({"target": (1, 2)}, ValueError, "target must have 3 components"),
        ({"up": "y"}, TypeError, "up must be a sequence"),
    ],
)
def test_camera_errors(kwargs, exc, words):
    with pytest.raises(exc, match=words):
        pt.Camera(**kwargs)


@pytest.mark.parametrize(
    "make, exc, words",
    [
        (lambda: pt.PointLight((0, 0, 1), attenuation=(-1, 0, 0)), ValueError, "attenuation must be >= 0"),
        (lambda: pt.PointLight((0, 0, float("inf"))), ValueError, r"position\[2\] must be finite"),
        (lambda: pt.DirectionalLight(direction=(0, 0, 0)), ValueError, "direction must not be the zero"),
        (lambda: pt.SpotLight((0, 0, 1), (0, 0, -1), cutoff=181), ValueError, "cutoff"),
        (lambda: pt.SpotLight((0, 0, 1), (0, 0, -1), exponent=-2), ValueError, "exponent"),
        (lambda: pt.AmbientLight(intensity=-1), ValueError, "intensity must be >= 0"),
        (lambda: pt.AmbientLight(intensity="bright"), TypeError, "intensity must be a sequence"),
    ],
)
def test_light_errors(make, exc, words):
    with pytest.raises(exc, match=words):
        make()


def test_scene_and_render_errors():
    scene = pt.Scene()
    with pytest.raises(TypeError, match="mesh must be a phongtrace.Mesh"):
        scene.add_mesh(TRI)
    with pytest.raises(ValueError, match=r"transform must have shape \(4, 4\)"):
        scene.add_mesh(quad(), transform=np.eye(3))
    with pytest.raises(ValueError, match="transform must be affine"):
        scene.add_mesh(quad(), transform=np.ones((4, 4)))
    singular = np.diag([1.0, 0.0, 1.0, 1.0])
    with pytest.raises(ValueError, match="transform must be invertible"):
        scene.add_mesh(quad(), transform=singular)
    with pytest.raises(ValueError, match="transform must be finite"):
        scene.add_mesh(quad(), transform=np.full((4, 4), np.nan))
    with pytest.raises(TypeError, match="light must be one of"):
        scene.add_light("sun")
    with pytest.raises(ValueError, match="bvh must be one of"):
        pt.Scene(bvh="best")
    scene.add_mesh(quad())
    cam = pt.Camera(width=4, height=4)
    with pytest.raises(ValueError, match="outputs must be"):
        pt.render(scene, cam, outputs=["colour"])
    with pytest.raises(ValueError, match="outputs must be"):
        pt.render(scene, cam, outputs=[])
    with pytest.raises(ValueError, match="spp must be >= 1"):
        pt.render(scene, cam, spp=0)
    with pytest.raises(TypeError, match="spp must be an integer"):
        pt.render(scene, cam, spp=1.5)
    with pytest.raises(ValueError, match="threads must be >= 1"):
        pt.render(scene, cam, threads=0)
    with pytest.raises(TypeError, match="camera must be a phongtrace.Camera"):
        pt.render(scene, "camera")
    with pytest.raises(ValueError, match="background"):
        scene.background = (0, float("nan"), 0)


def test_empty_scene_renders_background():
    scene = pt.Scene()
    scene.background = (0.5, 0.25, 0.0)
    f = pt.render(scene, pt.Camera(width=5, height=3), outputs=["color", "depth", "instance_id"])
    np.testing.assert_array_equal(f.color, np.broadcast_to((0.5, 0.25, 0.0), (3, 5, 3)).astype(np.float32))
    assert np.all(np.isinf(f.depth)) and np.all(f.instance_id == -1)


def test_a_camera_beside_far_geometry_keeps_the_direction_float32_cannot_place():
    # Eye and target 1e-9 apart are one float32 point in render space beside geometry 1e6
    # away; the camera's axes come from the world-space description, so the view is exact.
    scene = pt.Scene()
    scene.add_mesh(pt.Mesh([[1e6, -1, -1], [1e6, 1, -1], [1e6, 1, 1], [1e6, -1, 1]], [[0, 1, 2], [0, 2, 3]]))
    toward = pt.render(scene, pt.Camera(eye=(0, 0, 0), target=(1e-9, 0, 0), fov=1e-5, width=4, height=4),
                       outputs=["depth"])
    np.testing.assert_allclose(toward.depth, 1e6, rtol=1e-6)
    away = pt.render(scene, pt.Camera(eye=(1e-9, 0, 0), target=(0, 0, 0), fov=1e-5, width=4, height=4),
                     outputs=["depth"])
    assert np.isinf(away.depth).all()


def test_values_of_the_wrong_type_at_the_native_boundary_raise_type_error():
    # The package checks first; the native layer's own conversions raise TypeError, not ValueError.
    with pytest.raises(TypeError):
        pt._core.brdf("shiny", *[np.zeros((1, 3))] * 3)
    scene = pt.Scene()
    scene.add_mesh(quad())
    args = _native_args(scene, pt.Camera(width=4, height=4), 1, ["color"], 0, 1, None)
    with pytest.raises(TypeError, match="camera"):
        wide = types.SimpleNamespace(**{**vars(args["camera"]), "_projection": ("fov", ["wide"])})
        scene._native.render({**args, "camera": wide})
    with pytest.raises(ValueError, match='light: unknown kind "laser"'):
        scene._native.render({**args, "lights": [types.SimpleNamespace(_kind="laser", intensity=(1, 1, 1))]})
