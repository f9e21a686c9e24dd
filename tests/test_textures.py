"""Textures and vertex colours in the renderer (issue 13): texel-exact lookups, every path
(lanes, the one-hit path of per-term outputs and mirrors, f64) against the independent
reference, the uv and albedo outputs, seams, and what a scene without them runs."""

from __future__ import annotations

import math
from importlib import resources

import numpy as np
import pytest

import phongtrace as pt
import reference

RTOL = 1e-4


def square(size: float = 1.0, uvs=None, colors=None) -> pt.Mesh:
    """The square [-size, size]^2 in z = 0 with uvs over [0, 1]^2 (u along x, v along y)."""
    s = size
    v = np.array([[-s, -s, 0], [s, -s, 0], [s, s, 0], [-s, s, 0]], dtype=np.float64)
    uv = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], dtype=np.float64) if uvs is None else uvs
    return pt.Mesh(v, [[0, 1, 2], [0, 2, 3]], uvs=uv, colors=colors)


def facing_camera(n: int) -> pt.Camera:
    """An n x n image of exactly the square [-1, 1]^2 from +z: pixel (r, c)'s centre ray meets
    the square at uv ((c + 0.5) / n, 1 - (r + 0.5) / n), the centre of texel (r, c)."""
    fov = 40.0
    distance = 1 / math.tan(math.radians(fov) / 2)
    return pt.Camera(eye=(0, 0, distance), target=(0, 0, 0), fov=fov, width=n, height=n)


def random_texture(rng, h, w, channels=3, **options) -> pt.Texture:
    data = rng.random((h, w, channels) if channels > 1 else (h, w)).astype(np.float32)
    return pt.Texture(data, color_space="linear", **options)


def emissive_only(texture: pt.Texture) -> pt.Material:
    return pt.Material(emissive=texture, ambient=0.0, diffuse=0.0, specular=0.0)


@pytest.mark.parametrize("path", ["lanes", "terms", "f64"])
def test_nearest_reproduces_texels_where_pixel_centres_fall_on_texel_centres(path):
    rng = np.random.default_rng(1)
    tex = random_texture(rng, 8, 8, filter="nearest")
    scene = pt.Scene()
    scene.add_mesh(square(), emissive_only(tex))
    camera = facing_camera(8)
    outputs = ["color", "emissive"] if path == "terms" else ["color"]
    precision = "f64" if path == "f64" else "f32"
    frame = pt.render(scene, camera, outputs=outputs, precision=precision)
    texels = tex._image.level(0)
    np.testing.assert_array_equal(frame.color, texels.astype(frame.color.dtype))
    if path == "terms":
        np.testing.assert_array_equal(frame["emissive"], texels)
    assert "textures" in frame.stats["effects"]


def test_bilinear_on_texel_centres_is_the_texel():
    rng = np.random.default_rng(2)
    tex = random_texture(rng, 16, 16, filter="bilinear")
    scene = pt.Scene()
    scene.add_mesh(square(), emissive_only(tex))
    frame = pt.render(scene, facing_camera(16))
    np.testing.assert_allclose(frame.color, tex._image.level(0), rtol=1e-5, atol=1e-6)


def lit_scene(material: pt.Material, mesh: pt.Mesh) -> pt.Scene:
    scene = pt.Scene()
    scene.background = (0.1, 0.2, 0.3)
    scene.add_mesh(mesh, material)
    scene.add_light(pt.AmbientLight(0.2))
    scene.add_light(pt.DirectionalLight(direction=(-0.3, -0.2, -1.0), intensity=0.8))
    scene.add_light(pt.PointLight(position=(0.5, 0.8, 1.5), intensity=(1.0, 0.9, 0.7), attenuation=(1, 0.1, 0.05)))
    return scene


def compare(scene, camera, **kw):
    """phongtrace against the reference at pixel centres: colour, uv and albedo to 1e-4."""
    outputs = ["color", "uv", "albedo", "instance_id"]
    got = pt.render(scene, camera, outputs=outputs, **kw)
    ref = reference.render(scene, camera, exact=kw.get("precision") == "f64")
    ok = (got.instance_id == ref["instance_id"]) & (ref["margin"] > 1e-4)
    assert ok.mean() > 0.9
    hit = ok & (ref["instance_id"] >= 0)
    assert hit.sum() > 100
    np.testing.assert_allclose(got.color[ok], ref["color"][ok], rtol=RTOL, atol=1e-6)
    np.testing.assert_allclose(got.albedo[ok], ref["albedo"][ok], rtol=RTOL, atol=1e-6)
    np.testing.assert_allclose(got.uv[hit], ref["uv"][hit], rtol=RTOL, atol=1e-6)
    assert np.all(np.isnan(got.uv[~(ref["instance_id"] >= 0) & ok]))
    return got, ref


CAMERA = pt.Camera(eye=(0.4, -0.5, 2.6), target=(0, 0, 0), fov=55.0, width=48, height=36)


@pytest.mark.parametrize("filter", ["nearest", "bilinear", "trilinear"])
@pytest.mark.parametrize("wrap", ["repeat", "clamp", "mirror"])
def test_textured_render_matches_the_reference(filter, wrap):
    rng = np.random.default_rng(3)
    # uvs beyond [0, 1] exercise the wrap modes; a 1-channel specular map and a shininess map too.
    uvs = np.array([[-0.4, -0.2], [1.6, -0.3], [1.3, 1.5], [-0.2, 1.2]])
    kd = random_texture(rng, 13, 21, wrap=wrap, filter=filter, scale=(0.9, 0.8, 0.7))
    ks = random_texture(rng, 8, 8, channels=1, wrap=wrap, filter=filter, scale=0.5)
    ns = random_texture(rng, 4, 4, channels=1, wrap=wrap, filter=filter, scale=40.0)
    material = pt.Material(ambient=kd.with_options(scale=0.2), diffuse=kd, specular=ks, shininess=ns)
    compare(lit_scene(material, square(uvs=uvs)), CAMERA)


@pytest.mark.parametrize("path", [{}, {"precision": "f64"}])
def test_vertex_colours_interpolate_with_the_barycentrics(path):
    colors = np.array([[1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 1, 1]], dtype=np.float64)
    material = pt.Material(diffuse=(0.5, 0.8, 1.0))
    got, ref = compare(lit_scene(material, square(colors=colors)), CAMERA, **path)
    # At the centre pixel's hit the albedo is kd times the barycentric blend of the colours.
    assert got.albedo[18, 24].min() >= 0


def test_vertex_colours_multiply_a_texture():
    rng = np.random.default_rng(4)
    colors = rng.random((4, 3))
    material = pt.Material(diffuse=random_texture(rng, 5, 7))
    compare(lit_scene(material, square(colors=colors)), CAMERA)


def test_mirrors_and_per_term_outputs_see_textures():
    rng = np.random.default_rng(5)
    tex = random_texture(rng, 9, 9)
    scene = lit_scene(pt.Material(diffuse=tex), square())
    # A mirror facing the textured square: what it reflects is textured too.
    mirror = pt.Material(diffuse=0.0, specular=0.0, ambient=0.0, reflectivity=1.0)
    v = np.array([[-3, -3, 3], [3, -3, 3], [3, 3, 3], [-3, 3, 3]], dtype=np.float64)
    scene.add_mesh(pt.Mesh(v, [[0, 1, 2], [0, 2, 3]]), mirror)
    camera = pt.Camera(eye=(0.2, 0.1, 1.5), target=(0, 0, 3), fov=60, width=24, height=24)
    lanes_off = pt.render(scene, camera, outputs=["color", "diffuse", "reflected"], max_depth=1)
    # The reflected term is the textured square as the one-hit path shades it; with a flat
    # white texture in its place it changes.
    flat = lit_scene(pt.Material(diffuse=1.0), square())
    flat.add_mesh(pt.Mesh(v, [[0, 1, 2], [0, 2, 3]]), mirror)
    untextured = pt.render(flat, camera, outputs=["color", "reflected"], max_depth=1)
    assert not np.allclose(lanes_off["reflected"], untextured["reflected"])
    np.testing.assert_allclose(lanes_off["reflected"], lanes_off.color, rtol=1e-6, atol=1e-7)


def test_terms_path_equals_lane_path_on_textures():
    rng = np.random.default_rng(6)
    material = pt.Material(diffuse=random_texture(rng, 11, 11, filter="trilinear"),
                           specular=random_texture(rng, 3, 3, channels=1))
    scene = lit_scene(material, square(uvs=rng.random((4, 2)) * 3))
    lanes = pt.render(scene, CAMERA, spp=4)
    one_hit = pt.render(scene, CAMERA, spp=4, outputs=["color", "diffuse"])
    np.testing.assert_allclose(lanes.color, one_hit.color, rtol=2e-6, atol=1e-7)


def test_f64_matches_f32_on_textures():
    rng = np.random.default_rng(7)
    material = pt.Material(diffuse=random_texture(rng, 32, 32, filter="trilinear"))
    scene = lit_scene(material, square(uvs=rng.random((4, 2)) * 4))
    fast = pt.render(scene, CAMERA, outputs=["color", "uv", "albedo"])
    exact = pt.render(scene, CAMERA, outputs=["color", "uv", "albedo"], precision="f64")
    hit = ~np.isnan(fast.uv[..., 0])
    np.testing.assert_allclose(fast.uv[hit], exact.uv[hit], atol=1e-5)
    np.testing.assert_allclose(fast.color, exact.color, rtol=1e-3, atol=1e-5)


def test_uv_and_albedo_outputs_on_misses_and_meshes_without_uvs():
    scene = lit_scene(pt.Material(diffuse=(0.3, 0.4, 0.5)), pt.Mesh(square().vertices, square().faces))
    scene.background = (0.7, 0.6, 0.5)
    frame = pt.render(scene, CAMERA, outputs=["uv", "albedo", "instance_id"])
    miss = frame.instance_id < 0
    assert miss.any() and (~miss).any()
    assert np.all(np.isnan(frame.uv))  # no uvs anywhere
    np.testing.assert_array_equal(frame.albedo[miss], np.broadcast_to(np.float32([0.7, 0.6, 0.5]), (miss.sum(), 3)))
    np.testing.assert_array_equal(frame.albedo[~miss], np.broadcast_to(np.float32([0.3, 0.4, 0.5]), ((~miss).sum(), 3)))


@pytest.mark.parametrize("precision", ["f32", "f64"])
def test_uv_output_without_any_texture(precision):
    # The mesh has uvs but nothing is textured: the uv output still interpolates them.
    scene = lit_scene(pt.Material(), square(uvs=np.array([[0, 0], [2, 0], [2, 3], [0, 3]], dtype=float)))
    got = pt.render(scene, CAMERA, outputs=["uv", "instance_id"], precision=precision)
    assert "textures" not in got.stats["effects"]
    ref = reference.render(scene, CAMERA)
    hit = (got.instance_id >= 0) & (ref["margin"] > 1e-4)
    np.testing.assert_allclose(got.uv[hit], ref["uv"][hit], rtol=RTOL, atol=1e-6)


def test_a_scene_without_textures_runs_no_texture_kernel_and_explain_lists_what_is_textured():
    plain = lit_scene(pt.Material(), square())
    frame = pt.render(plain, CAMERA)
    assert "textures" not in frame.stats["effects"]
    assert frame.stats["textures"] == 0
    row = {name: (on, why) for name, on, why in pt.explain(plain, CAMERA)}["textures"]
    assert row[0] is False and "no material has a texture" in row[1]
    rng = np.random.default_rng(8)
    textured = lit_scene(pt.Material(diffuse=random_texture(rng, 4, 6, filter="trilinear")), square())
    on, why = {name: (on, why) for name, on, why in pt.explain(textured, CAMERA)}["textures"]
    assert on and "instance 0: diffuse 6x4 trilinear" in why
    colored = lit_scene(pt.Material(diffuse=random_texture(rng, 2, 2)), square(colors=np.ones((4, 3))))
    on, why = {name: (on, why) for name, on, why in pt.explain(colored, CAMERA)}["textures"]
    assert on and why == "instance 0: diffuse 2x2 bilinear, vertex colours"


def test_a_texture_used_by_many_materials_and_instances_is_stored_once():
    rng = np.random.default_rng(9)
    tex = random_texture(rng, 64, 64)
    scene = lit_scene(pt.Material(diffuse=tex), square())
    for k in range(3):
        t = np.eye(4)
        t[0, 3] = 2.5 * (k + 1)
        scene.add_mesh(square(), pt.Material.preset("planet", tex), t)
    frame = pt.render(scene, CAMERA)
    assert frame.stats["textures"] == 1
    assert frame.stats["texture_bytes"] == tex.nbytes


def test_planet_preset_shares_its_texture():
    rng = np.random.default_rng(10)
    tex = random_texture(rng, 8, 16)
    m = pt.Material.preset("planet", tex)
    assert m.textured == ["ambient", "diffuse"]
    assert m.diffuse._image is tex._image and m.ambient._image is tex._image
    np.testing.assert_allclose(m.diffuse.scale, 0.9)
    np.testing.assert_allclose(m.ambient.scale, 0.1)
    assert m.specular == (0.0, 0.0, 0.0)


def test_uv_seams_of_the_spot_cow_show_no_crack():
    with resources.as_file(resources.files("phongtrace") / "data" / "spot.obj") as p:
        (cow, _), *_ = pt.load_obj(p)
    assert cow.uvs is not None
    # Weld positions within 1e-5: the seam vertices (split for their uvs) become one each.
    key = np.round(cow.vertices.astype(np.float64) / 1e-5).astype(np.int64)
    _, first, inverse = np.unique(key, axis=0, return_index=True, return_inverse=True)
    inverse = inverse.reshape(-1)
    welded = pt.Mesh(cow.vertices[first], inverse[cow.faces])
    assert len(welded.vertices) < len(cow.vertices)  # there are seams
    seam_vertex = np.bincount(inverse, minlength=len(first))[inverse] > 1
    camera = pt.Camera(eye=(2.0, 0.8, -2.4), target=(0, 0, 0.1), fov=35, width=160, height=120)
    outputs = ["color", "depth", "instance_id", "primitive_id"]
    frames = []
    for mesh in (pt.Mesh(cow.vertices, cow.faces), welded):
        scene = lit_scene(pt.Material(), mesh)
        frames.append(pt.render(scene, camera, outputs=outputs))
    split, weld = frames
    seam_faces = seam_vertex[cow.faces].any(axis=1)
    on_seam = (split.primitive_id >= 0) & seam_faces[np.maximum(split.primitive_id, 0)]
    assert on_seam.sum() > 100
    np.testing.assert_array_equal(split.instance_id, weld.instance_id)
    np.testing.assert_array_equal(split.color[on_seam], weld.color[on_seam])
    np.testing.assert_array_equal(split.depth, weld.depth)


def test_mesh_attribute_errors_name_the_argument():
    v = square().vertices
    f = square().faces
    with pytest.raises(ValueError, match="uvs must have one row per vertex"):
        pt.Mesh(v, f, uvs=np.zeros((3, 2)))
    with pytest.raises(ValueError, match=r"uvs must have shape \(N, 2\)"):
        pt.Mesh(v, f, uvs=np.zeros((4, 3)))
    with pytest.raises(ValueError, match="uvs must be finite, row 2"):
        pt.Mesh(v, f, uvs=np.array([[0, 0], [1, 0], [np.nan, 1], [0, 1]]))
    with pytest.raises(ValueError, match="colors must have one row per vertex"):
        pt.Mesh(v, f, colors=np.ones((5, 3)))
    with pytest.raises(ValueError, match="colors must be finite"):
        pt.Mesh(v, f, colors=np.full((4, 3), np.inf))
    with pytest.raises(ValueError, match="colors must be linear RGB >= 0"):
        pt.Mesh(v, f, colors=-np.ones((4, 3)))
    with pytest.raises(TypeError, match="colors must hold real numbers"):
        pt.Mesh(v, f, colors=np.array([["a"] * 3] * 4))
    rgb = pt.Texture(np.ones((2, 2, 3), np.float32), color_space="linear")
    with pytest.raises(ValueError, match="shininess takes a one-channel texture"):
        pt.Material(shininess=rgb)
    with pytest.raises(ValueError, match="brdf takes a material of constants"):
        pt.brdf(pt.Material(diffuse=rgb), (0, 0, 1), (0, 0, 1))


def test_textured_meshes_pickle_and_render_the_same():
    import pickle

    rng = np.random.default_rng(11)
    scene = lit_scene(pt.Material(diffuse=random_texture(rng, 5, 5)), square(colors=rng.random((4, 3))))
    again = pickle.loads(pickle.dumps(scene))
    np.testing.assert_array_equal(pt.render(scene, CAMERA).color, pt.render(again, CAMERA).color)
