"""Every term of the equation, each light type, both specular models, transforms, camera
conventions and every output, against the independent float64 reference (tests/reference.py)."""

from __future__ import annotations

import numpy as np
import pytest

import phongtrace as pt
import reference
from conftest import bumpy_patch, quad

ALL = ["color", "depth", "normal", "instance_id", "primitive_id"]
RTOL = 1e-4


def compare(scene: pt.Scene, camera: pt.Camera, *, atol: float = 1e-6) -> dict:
    """Renders with phongtrace and the reference; asserts agreement; returns both."""
    got = pt.render(scene, camera, outputs=ALL)
    ref = reference.render(scene, camera)
    # Pixels whose ray passes within 1e-4 (barycentric) of a triangle boundary may legitimately
    # fall on either side in float32; only those may disagree about what was hit.
    same_hit = got.instance_id == ref["instance_id"]
    near_edge = ref["margin"] < 1e-4
    assert np.all(same_hit | near_edge), "hit/miss differs away from edges"
    # Shading is continuous across shared edges, so every pixel that hit the same instance is
    # compared, even where the two renderers picked different triangles of it at an edge.
    ok = same_hit
    assert ok.mean() > 0.95
    hit = ok & (ref["instance_id"] >= 0)
    np.testing.assert_allclose(got.color[ok], ref["color"][ok], rtol=RTOL, atol=atol)
    np.testing.assert_allclose(got.depth[hit], ref["depth"][hit], rtol=RTOL)
    np.testing.assert_allclose(got.normal[ok], ref["normal"][ok], rtol=RTOL, atol=1e-5)
    np.testing.assert_array_equal(got.primitive_id[hit & ~near_edge], ref["primitive_id"][hit & ~near_edge])
    miss = ref["instance_id"] < 0
    assert np.all(np.isinf(got.depth[miss & same_hit]))
    return {"got": got, "ref": ref}


def quad_scene(material: pt.Material, *lights, background=(0.1, 0.2, 0.3)) -> pt.Scene:
    scene = pt.Scene()
    scene.background = background
    scene.add_mesh(quad(), material)
    for light in lights:
        scene.add_light(light)
    return scene


CAMERA = pt.Camera(eye=(0.3, -0.4, 3.0), target=(0.0, 0.0, 0.0), fov=50.0, width=40, height=30)
MATERIAL = pt.Material(emissive=(0.01, 0.02, 0.03), ambient=(0.2, 0.3, 0.4), diffuse=(0.6, 0.5, 0.4),
                       specular=(0.3, 0.35, 0.4), shininess=24.0)


def test_emissive_and_ambient_only():
    scene = quad_scene(MATERIAL, pt.AmbientLight((0.5, 0.25, 1.0)), pt.AmbientLight(0.1))
    r = compare(scene, CAMERA)
    # ke + ka * (sum of ambient intensities), exactly, at the centre pixel.
    want = np.array([0.01, 0.02, 0.03]) + np.array([0.2, 0.3, 0.4]) * np.array([0.6, 0.35, 1.1])
    np.testing.assert_allclose(r["got"].color[15, 20], want, rtol=1e-6)


@pytest.mark.parametrize("model", ["blinn", "phong"])
def test_directional_light(model):
    m = pt.Material(ambient=0.0, diffuse=(0.6, 0.5, 0.4), specular=0.5, shininess=16.0, specular_model=model)
    scene = quad_scene(m, pt.DirectionalLight(direction=(-0.3, 0.2, -1.0), intensity=(1.0, 0.8, 0.6)))
    compare(scene, CAMERA)


@pytest.mark.parametrize("model", ["blinn", "phong"])
def test_point_light_with_attenuation(model):
    m = pt.Material(diffuse=0.7, specular=0.4, shininess=40.0, specular_model=model)
    light = pt.PointLight(position=(0.4, 0.3, 1.2), intensity=(2.0, 1.5, 1.0), attenuation=(0.5, 0.3, 0.2))
    compare(quad_scene(m, light), CAMERA)


@pytest.mark.parametrize("model", ["blinn", "phong"])
def test_spot_light_cone_and_falloff(model):
    m = pt.Material(diffuse=0.8, specular=0.3, shininess=8.0, specular_model=model)
    light = pt.SpotLight(position=(0.0, 0.0, 2.0), direction=(0.1, 0.0, -1.0), intensity=3.0, cutoff=20.0,
                         exponent=5.0, attenuation=(1.0, 0.0, 0.1))
    r = compare(quad_scene(m, light, background=0.0), CAMERA)
    color = r["got"].color
    # The cone is narrower than the quad: some hit pixels receive nothing but ambient.
    hit = r["got"].instance_id >= 0
    ambient = 0.1 * 0.0 + 0.0  # no ambient light in this scene: ka * Ia = 0
    assert np.sum(hit & np.all(color == ambient, axis=-1)) > 50
    assert np.sum(hit & np.all(color > 0.05, axis=-1)) > 20


def test_all_lights_together():
    lights = [
        pt.AmbientLight(0.2),
        pt.DirectionalLight(direction=(0.2, -0.3, -1.0), intensity=0.5),
        pt.PointLight(position=(-0.5, 0.5, 1.0), intensity=1.0, attenuation=(1.0, 0.2, 0.1)),
        pt.SpotLight(position=(0.5, -0.2, 1.5), direction=(-0.3, 0.1, -1.0), intensity=(1.0, 0.5, 0.2),
                     cutoff=35.0, exponent=2.0),
    ]
    compare(quad_scene(MATERIAL, *lights), CAMERA)


def test_light_below_the_surface_contributes_nothing():
    # The camera is above (+z); the light shines from below: B_i = 0 on the visible side.
    scene = quad_scene(MATERIAL, pt.DirectionalLight(direction=(0.0, 0.0, 1.0), intensity=5.0))
    got = pt.render(scene, CAMERA).color
    np.testing.assert_allclose(got[15, 20], MATERIAL.emissive, rtol=1e-6)


def test_smooth_normals_under_non_uniform_scale_rotation_and_translation():
    c, s = np.cos(0.4), np.sin(0.4)
    rot = np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])
    m = np.eye(4)
    m[:3, :3] = rot @ np.diag([1.5, 0.6, 2.0])
    m[:3, 3] = (0.2, -0.1, -0.3)
    scene = pt.Scene()
    scene.add_mesh(bumpy_patch(), MATERIAL, transform=m)
    scene.add_light(pt.AmbientLight(0.1))
    scene.add_light(pt.DirectionalLight(direction=(-0.2, -0.5, -1.0), intensity=0.8))
    scene.add_light(pt.PointLight(position=(1.0, 1.0, 2.0), intensity=1.5, attenuation=(1.0, 0.1, 0.0)))
    camera = pt.Camera(eye=(0.5, 0.8, 3.5), target=(0.0, 0.0, 0.0), fov=45.0, width=48, height=36)
    r = compare(scene, camera)
    # The normal output is unit length on hits and zero on misses.
    hit = r["got"].instance_id >= 0
    np.testing.assert_allclose(np.linalg.norm(r["got"].normal[hit], axis=-1), 1.0, rtol=1e-5)
    assert np.all(r["got"].normal[~hit] == 0)


def test_flat_shading_uses_the_geometric_normal_facing_the_viewer():
    # Two-sided lighting: the quad is seen from below (-z), its geometric normal is flipped to -z.
    scene = quad_scene(MATERIAL, pt.DirectionalLight(direction=(0.0, 0.0, 1.0), intensity=1.0))
    camera = pt.Camera(eye=(0.0, 0.0, -3.0), target=(0.0, 0.0, 0.0), width=8, height=8)
    r = compare(scene, camera)
    np.testing.assert_allclose(r["got"].normal[4, 4], (0.0, 0.0, -1.0), atol=1e-7)


def test_camera_conventions_row_zero_is_top_and_right_is_right():
    # A small quad above and to the right of the view axis lands in the top-right of the image.
    scene = pt.Scene()
    v = np.array([[0.5, 0.5, 0.0], [0.9, 0.5, 0.0], [0.9, 0.9, 0.0], [0.5, 0.9, 0.0]])
    scene.add_mesh(pt.Mesh(v, [[0, 1, 2], [0, 2, 3]]))
    scene.add_light(pt.AmbientLight(1.0))
    camera = pt.Camera(eye=(0, 0, 3), target=(0, 0, 0), fov=60, width=64, height=48)
    f = pt.render(scene, camera, outputs=["instance_id", "depth"])
    rows, cols = np.nonzero(f.instance_id == 0)
    assert rows.max() < 24 and cols.min() > 32
    # Depth is the distance along the unit ray: eye to plane z=0 over the cosine of the ray angle.
    d = camera.ray_directions()
    want = 3.0 / -d[..., 2]
    np.testing.assert_allclose(f.depth[rows, cols], want[rows, cols], rtol=1e-6)


def test_pixel_centre_formula_matches_the_readme():
    camera = pt.Camera(eye=(1.0, 2.0, 3.0), target=(-1.0, 0.5, -2.0), up=(0.1, 1.0, 0.0), fov=70.0,
                       width=7, height=5)
    d = camera.ray_directions()
    eye, target, up = (np.array(v) for v in (camera.eye, camera.target, camera.up))
    fwd = (target - eye) / np.linalg.norm(target - eye)
    right = np.cross(fwd, up) / np.linalg.norm(np.cross(fwd, up))
    true_up = np.cross(right, fwd)
    i, j = 1, 5  # row 1, column 5
    x = (2 * (j + 0.5) / 7 - 1) * np.tan(np.radians(35)) * 7 / 5
    y = (1 - 2 * (i + 0.5) / 5) * np.tan(np.radians(35))
    want = fwd + x * right + y * true_up
    np.testing.assert_allclose(d[i, j], want / np.linalg.norm(want), rtol=1e-12)
    # And the renderer uses it: a large plane across the view gives depth = distance along d.
    scene = pt.Scene()
    plane = quad(50.0)
    m = np.eye(4)
    m[:3, 3] = target - 2 * fwd  # a plane z' through a point behind the target
    scene.add_mesh(plane, transform=m)
    depth = pt.render(scene, camera, outputs=["depth"]).depth
    z0 = m[2, 3]
    want_t = (z0 - eye[2]) / d[..., 2]
    np.testing.assert_allclose(depth, want_t, rtol=1e-5)


def test_instance_and_primitive_ids_and_miss_values():
    scene = pt.Scene()
    scene.background = (0.25, 0.5, 0.75)
    left, right = np.eye(4), np.eye(4)
    left[0, 3], right[0, 3] = -1.2, 1.2
    a = scene.add_mesh(quad(0.5), transform=left)
    b = scene.add_mesh(bumpy_patch(4), transform=right @ np.diag([0.5, 0.5, 0.5, 1.0]))
    assert (a, b) == (0, 1)
    camera = pt.Camera(eye=(0, 0, 4), target=(0, 0, 0), fov=50, width=60, height=30)
    r = compare(scene, camera)
    got = r["got"]
    assert set(np.unique(got.instance_id)) == {-1, 0, 1}
    assert got.primitive_id[got.instance_id == 0].max() <= 1
    assert got.primitive_id[got.instance_id == 1].max() <= 31
    miss = got.instance_id == -1
    assert np.all(got.primitive_id[miss] == -1)
    np.testing.assert_array_equal(got.color[miss], np.broadcast_to((0.25, 0.5, 0.75), got.color[miss].shape))
    assert got.color.dtype == np.float32 and got.depth.dtype == np.float32
    assert got.instance_id.dtype == np.int32 and got.primitive_id.dtype == np.int32
    assert got.color.shape == (30, 60, 3) and got.normal.shape == (30, 60, 3) and got.depth.shape == (30, 60)


def test_only_requested_outputs_are_returned():
    scene = quad_scene(MATERIAL, pt.AmbientLight(1.0))
    f = pt.render(scene, CAMERA, outputs=["depth"])
    assert f.color is None and f.normal is None and f.instance_id is None and f.depth is not None
    with pytest.raises(ValueError, match="no color output"):
        f.to_srgb8()


def test_color_is_not_clamped():
    scene = quad_scene(pt.Material(emissive=3.0), pt.AmbientLight(0.0))
    assert pt.render(scene, CAMERA).color[15, 20, 0] == pytest.approx(3.0)
