"""load_obj: the public test meshes with their materials, and clean errors for bad files."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import phongtrace as pt
from conftest import SPOT, shared_scene


def test_spot_shipped_in_the_package():
    (mesh, material), = pt.load_obj(SPOT)
    assert mesh.triangle_count == 5856
    assert mesh.normals is None  # the file has texture coordinates but no normals
    assert material == pt.Material()


@pytest.mark.parametrize(
    "name, triangles, has_normals",
    [("stanford-bunny.obj", 69451, False), ("stanford-bunny-vn.obj", 69451, True),
     ("spot_triangulated.obj", 5856, False), ("teapot.obj", 6320, False)],
)
def test_shared_meshes_load(name, triangles, has_normals):
    meshes = pt.load_obj(shared_scene(name))
    assert sum(m.triangle_count for m, _ in meshes) == triangles
    assert all((m.normals is not None) == has_normals for m, _ in meshes)
    for m, _ in meshes:
        assert np.all(np.isfinite(m.vertices)) and m.faces.min() >= 0 and m.faces.max() < len(m.vertices)


def test_cornell_box_materials_from_mtl():
    meshes = pt.load_obj(shared_scene("cornell_box.obj"))
    # Nine `o` groups, but `front_wall` (the blue one) has no faces: eight meshes, 18 quads.
    assert len(meshes) == 8
    assert sum(m.triangle_count for m, _ in meshes) == 36
    diffuse = [mat.diffuse for _, mat in meshes]
    assert diffuse.count((1.0, 1.0, 1.0)) == 6 and (1.0, 0.0, 0.0) in diffuse and (0.0, 1.0, 0.0) in diffuse
    light = [mat for _, mat in meshes if mat.ambient == (20.0, 20.0, 20.0)]
    assert len(light) == 1 and light[0].specular == (0.0, 0.0, 0.0)
    # The box renders: framed automatically, every wall visible.
    scene = pt.Scene()
    for mesh, mat in meshes:
        scene.add_mesh(mesh, mat)
    camera = pt.Camera(eye=(278, 273, -800), target=(278, 273, 0), fov=39, width=32, height=32)
    scene.add_light(pt.AmbientLight(0.05))
    scene.add_light(pt.PointLight(position=(278, 540, 280), intensity=1.0, attenuation=(0, 0, 0)))
    f = pt.render(scene, camera, outputs=["color", "instance_id"])
    assert len(np.unique(f.instance_id)) >= 6
    assert np.all(np.isfinite(f.color))


def test_materials_with_all_fields(tmp_path):
    (tmp_path / "m.mtl").write_text("newmtl glow\nKa 0.1 0.2 0.3\nKd 0.4 0.5 0.6\nKs 0.7 0.8 0.9\nKe 1 0.5 0\nNs 77\n")
    (tmp_path / "m.obj").write_text("mtllib m.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nusemtl glow\nf 1 2 3\n")
    (_, mat), = pt.load_obj(tmp_path / "m.obj")
    assert mat.ambient == pytest.approx((0.1, 0.2, 0.3))
    assert mat.diffuse == pytest.approx((0.4, 0.5, 0.6))
    assert mat.specular == pytest.approx((0.7, 0.8, 0.9))
    assert mat.emissive == pytest.approx((1.0, 0.5, 0.0))
    assert mat.shininess == 77.0


def test_missing_file_raises_oserror(tmp_path):
    with pytest.raises(OSError, match="nope.obj"):
        pt.load_obj(tmp_path / "nope.obj")


def test_directory_raises_oserror(tmp_path):
    with pytest.raises(OSError):
        pt.load_obj(tmp_path)


def test_missing_mtl_warns_and_uses_defaults(tmp_path):
    (tmp_path / "a.obj").write_text("mtllib gone.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nusemtl x\nf 1 2 3\n")
    with pytest.warns(UserWarning, match="materials not loaded"):
        (_, mat), = pt.load_obj(tmp_path / "a.obj")
    assert mat == pt.Material()


@pytest.mark.parametrize(
    "text",
    [
        b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 7\n",  # index out of range
        b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 -9\n",  # negative index out of range
        b"v 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n",  # too few coordinates
        b"v 0 0 nan\nv 1 0 0\nv 0 1 0\nf 1 2 3\n",  # NaN vertex
        b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3 x\n",  # garbage index
        b"\xff\xfe\x00\x13\x37\nf \x00\x01\n",  # binary garbage
        b"# only a comment\n",  # no triangles
        b"v 0 0 0\nv 1 0 0\nv 0 1",  # truncated
    ],
)
def test_malformed_obj_raises_valueerror(tmp_path, text):
    p = tmp_path / "bad.obj"
    p.write_bytes(text)
    with pytest.raises(ValueError, match="bad.obj"):
        pt.load_obj(p)


def test_malformed_mtl_line_is_dropped_with_a_warning_naming_file_line_and_material(tmp_path):
    # tobj panics on `Kd 0.5 0.5`; the loader drops that line and keeps the rest of the material.
    (tmp_path / "s.mtl").write_text("newmtl a\nKd 0.5 0.5\nKs 0.1 0.2 0.3\n")
    (tmp_path / "s.obj").write_text("mtllib s.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nusemtl a\nf 1 2 3\n")
    with pytest.warns(UserWarning, match=r's\.mtl: line 2 \(material "a"\): "Kd 0\.5 0\.5" not understood'):
        (_, mat), = pt.load_obj(tmp_path / "s.obj")
    assert mat.specular == pytest.approx((0.1, 0.2, 0.3)) and mat.diffuse == pytest.approx(pt.Material().diffuse)


def test_one_value_colour_in_mtl_is_grey(tmp_path):
    # MTL allows `Kd r` (g = b = r); tobj panics on it.
    (tmp_path / "g.mtl").write_text("newmtl a\nKd 0.25\n")
    (tmp_path / "g.obj").write_text("mtllib g.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nusemtl a\nf 1 2 3\n")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        (_, mat), = pt.load_obj(tmp_path / "g.obj")
    assert mat.diffuse == (0.25, 0.25, 0.25)


# ---------------------------------------------------------------------------------------------
# Texture coordinates, seams and vertex colours (issue 13)

SEAM = (
    "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\n"
    "vt 0 0\nvt 0.5 0\nvt 0.5 1\nvt 0.5 0\nvt 1 1\nvt 1 0\n"
    "f 1/1 2/2 3/3\nf 1/4 3/5 4/6\n"
)


def test_vt_read_and_seams_split(tmp_path):
    # Positions 1 and 3 each have two texture coordinates: four positions, six vertices.
    (tmp_path / "seam.obj").write_text(SEAM)
    (mesh, _), = pt.load_obj(tmp_path / "seam.obj")
    assert mesh.vertices.shape == (6, 3) and mesh.uvs.shape == (6, 2) and mesh.uvs.dtype == np.float32
    corners = [(tuple(mesh.vertices[i]), tuple(mesh.uvs[i])) for i in mesh.faces.ravel()]
    assert corners == [((0, 0, 0), (0, 0)), ((1, 0, 0), (0.5, 0)), ((1, 1, 0), (0.5, 1)),
                       ((0, 0, 0), (0.5, 0)), ((1, 1, 0), (1, 1)), ((0, 1, 0), (1, 0))]


def test_shared_spot_seams_split():
    mesh, _ = pt.load_obj(shared_scene("spot_triangulated.obj"))[0]
    # 2,930 positions and 3,225 vt; every (v, vt) pair a face uses is one vertex.
    assert len(mesh.vertices) == 3225 and mesh.uvs.shape == (3225, 2)
    assert len(np.unique(mesh.vertices, axis=0)) == 2930


def test_vt_on_some_faces_only_warns_and_leaves_uvs_out(tmp_path):
    (tmp_path / "p.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nvt 0 0\nf 1 2 3\nf 2/1 4/1 3/1\n")
    with pytest.warns(UserWarning, match="texture coordinates for only some vertices"):
        (mesh, _), = pt.load_obj(tmp_path / "p.obj")
    assert mesh.uvs is None and mesh.triangle_count == 2


def _srgb(c):
    c = np.asarray(c, dtype=np.float64)
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


def test_vertex_colours_decoded_from_srgb(tmp_path):
    (tmp_path / "c.obj").write_text("v 0 0 0 1 0.5 0\nv 1 0 0 0.2 0.04 0.9\nv 0 1 0 0 0 0\nf 1 2 3\n")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        (mesh, _), = pt.load_obj(tmp_path / "c.obj")
    expected = _srgb([[1, 0.5, 0], [0.2, 0.04, 0.9], [0, 0, 0]])
    np.testing.assert_allclose(mesh.colors, expected, rtol=1e-6)
    assert mesh.colors.dtype == np.float32 and mesh.uvs is None


def test_vertex_colours_outside_0_1_clamped_with_one_warning(tmp_path):
    (tmp_path / "c.obj").write_text("v 0 0 0 1.5 0 0\nv 1 0 0 -0.2 0 0\nv 0 1 0 0 255 0\nf 1 2 3\n")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        (mesh, _), = pt.load_obj(tmp_path / "c.obj")
    assert [str(w.message) for w in caught] == [f"{tmp_path / 'c.obj'}: 3 vertex colour values outside [0, 1] "
                                                "(or NaN); clamped"]
    np.testing.assert_array_equal(mesh.colors, [[1, 0, 0], [0, 0, 0], [0, 1, 0]])


def test_vertex_colours_on_some_vertices_only_are_ignored(tmp_path):
    (tmp_path / "c.obj").write_text("v 0 0 0 1 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    with pytest.warns(UserWarning, match="vertex colours on only 1 of 3 vertices; colours ignored"):
        (mesh, _), = pt.load_obj(tmp_path / "c.obj")
    assert mesh.colors is None and mesh.triangle_count == 1


# ---------------------------------------------------------------------------------------------
# What real exporters write: clamped or skipped with a warning, not refused (issue 13)


def test_blender_negative_ns_loads_with_one_warning(tmp_path):
    # Blender's MTL exporter writes `Ns -1.960784` for rough materials (every Franka Panda mesh in
    # pybullet_data); two objects use the material, and the warning is given once.
    (tmp_path / "link.mtl").write_text("# Blender MTL File\nnewmtl Shell_003\nNs -1.960784\nKa 1 1 1\n"
                                       "Kd 0.8 0.8 0.8\nKs 0.5 0.5 0.5\nillum 2\n")
    (tmp_path / "link.obj").write_text("mtllib link.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\no a\nusemtl Shell_003\n"
                                       "f 1 2 3\no b\nusemtl Shell_003\nf 3 2 1\n")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        meshes = pt.load_obj(tmp_path / "link.obj")
    assert [str(w.message) for w in caught] == [
        f'{tmp_path / "link.mtl"}: material "Shell_003": Ns -1.960784 is negative; using 0']
    assert [mat.shininess for _, mat in meshes] == [0.0, 0.0]
    assert meshes[0][1].diffuse == pytest.approx((0.8, 0.8, 0.8))


@pytest.mark.parametrize("line, field, expected", [
    ("Kd -0.5 0.2 0.3", "Kd", (0.0, 0.2, 0.3)),
    ("Ka nan 0 0", "Ka", (0.1, 0.0, 0.0)),
    ("Ks 1e39 0 0", "Ks", (0.2, 0.0, 0.0)),
    ("Ke -1 -1 -1", "Ke", (0.0, 0.0, 0.0)),
])
def test_out_of_range_mtl_colours_clamped_with_a_warning(tmp_path, line, field, expected):
    (tmp_path / "m.mtl").write_text(f"newmtl odd\n{line}\n")
    (tmp_path / "m.obj").write_text("mtllib m.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nusemtl odd\nf 1 2 3\n")
    with pytest.warns(UserWarning, match=rf'm\.mtl: material "odd": {field} .* has negative or non-finite'):
        (_, mat), = pt.load_obj(tmp_path / "m.obj")
    name = {"Kd": "diffuse", "Ka": "ambient", "Ks": "specular", "Ke": "emissive"}[field]
    assert getattr(mat, name) == pytest.approx(expected)


def test_nan_vertex_skips_its_faces_and_loads_the_rest(tmp_path):
    # One object of pybullet's random_urdfs/168 has NaN positions; the file was refused whole.
    (tmp_path / "n.obj").write_text("o good\nv 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nf 1 2 3\nf 2 4 3\n"
                                    "o bad\nv nan nan nan\nv 2 0 0\nv 2 1 0\nf 5 6 7\nf 6 7 2\nf 1 2 5\n")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        meshes = pt.load_obj(tmp_path / "n.obj")
    assert [m.triangle_count for m, _ in meshes] == [2, 1]
    assert np.isfinite(meshes[1][0].vertices).all() and len(meshes[1][0].vertices) == 3
    assert [str(w.message) for w in caught] == [
        f'{tmp_path / "n.obj"}: object "bad": skipped 2 of 3 faces that use non-finite vertex positions; '
        "rendering the other 1"]


def test_object_with_only_nan_faces_is_dropped_with_a_warning(tmp_path):
    (tmp_path / "n.obj").write_text("o good\nv 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\no bad\nv inf 0 0\nf 4 2 3\n")
    with pytest.warns(UserWarning, match='object "bad": skipped 1 of 1 faces .*; no faces left; object dropped'):
        meshes = pt.load_obj(tmp_path / "n.obj")
    assert len(meshes) == 1


@pytest.mark.parametrize("text, line", [
    ("v 0 0 0\nv 1 0 0\n# comment\nv 0 one 0\nf 1 2 3\n", "line 4: v 0 one 0"),
    ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\nf 1 2 7\n", "line 5: f 1 2 7"),
    ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3 x\n", "line 4: f 1 2 3 x"),
    ("v 0 0 0\nvt 0 0\nv 1 0 0\nv 0 1 0\nf 1/1 2/1 3/2\n", "line 5: f 1/1 2/1 3/2"),
    ("v 0 0 0\nv 1 0 0\nv 0 1 0\nvn 0 0\nf 1 2 3\n", "line 4: vn 0 0"),
    ("v 0 0 0\nv 1 0 0 0\nv 0 1 0\nf 1 2 3\n", "line 2: v 1 0 0 0"),
])
def test_a_bad_line_is_named_with_its_number(tmp_path, text, line):
    p = tmp_path / "bad.obj"
    p.write_text(text)
    with pytest.raises(ValueError) as exc:
        pt.load_obj(p)
    assert str(p) in str(exc.value) and line in str(exc.value), exc.value


# ---------------------------------------------------------------------------------------------
# MTL texture maps (issue 13)



QUAD = "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\n"


def _png(path, mode, size, value):
    from PIL import Image

    path.parent.mkdir(parents=True, exist_ok=True)
    Image.new(mode, size, value).save(path)
    return path


def _load_quiet(path):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        result = pt.load_obj(path)
    return result, [str(w.message) for w in caught]


def test_each_map_is_read_with_its_constant_as_scale_and_its_path_relative_to_the_mtl(tmp_path):
    # The MTL sits in a sub-folder; its maps are relative to it, not to the OBJ.
    tex = tmp_path / "materials" / "tex"
    for name in ("kd.png", "ka.png", "ks.png", "ke.png"):
        _png(tex / name, "RGB", (4, 2), (255, 128, 0))
    _png(tex / "ns.png", "L", (2, 2), 76)
    (tmp_path / "materials" / "m.mtl").write_text(
        "newmtl all\nKd 0.5 0.25 1\nKa 0.1\nKs 0.3 0.3 0.3\nNs 64\n"
        "map_Kd tex/kd.png\nmap_Ka tex/ka.png\nmap_Ks tex/ks.png\nmap_Ke tex/ke.png\nmap_Ns tex/ns.png\n")
    (tmp_path / "m.obj").write_text("mtllib materials/m.mtl\n" + QUAD + "usemtl all\nf 1/1 2/2 3/3 4/4\n")
    ((mesh, mat),), caught = _load_quiet(tmp_path / "m.obj")
    assert caught == []
    assert mesh.uvs is not None
    expected = {"diffuse": ("kd.png", (0.5, 0.25, 1.0)), "ambient": ("ka.png", (0.1, 0.1, 0.1)),
                "specular": ("ks.png", (0.3, 0.3, 0.3)), "emissive": ("ke.png", (1.0, 1.0, 1.0)),
                "shininess": ("ns.png", (64.0, 64.0, 64.0))}
    for field, (name, scale) in expected.items():
        texture = getattr(mat, field)
        assert isinstance(texture, pt.Texture), field
        assert texture.path == str(tex / name) and texture.scale == pytest.approx(scale), field
    assert mat.diffuse.color_space == "srgb" and mat.diffuse.channels == 3
    # map_Ns: one channel, codes / 255 without the sRGB curve.
    assert mat.shininess.channels == 1 and mat.shininess.color_space == "linear"
    np.testing.assert_allclose(mat.shininess.sample([[0.5, 0.5]]), [[64 * 76 / 255] * 3], rtol=1e-5)


def test_an_rgb_shininess_map_is_read_as_grey(tmp_path):
    _png(tmp_path / "ns.png", "RGB", (2, 2), (255, 0, 0))
    (tmp_path / "m.mtl").write_text("newmtl a\nmap_Ns ns.png\n")
    (tmp_path / "m.obj").write_text("mtllib m.mtl\n" + QUAD + "usemtl a\nf 1/1 2/2 3/3\n")
    ((_, mat),), caught = _load_quiet(tmp_path / "m.obj")
    assert caught == [] and mat.shininess.channels == 1
    # Pillow's mode "L" (ITU-R 601 luma): 0.299 * 255 -> code 76, read as 76 / 255.
    np.testing.assert_allclose(mat.shininess.sample([[0.5, 0.5]]), [[76 / 255] * 3], rtol=1e-5)


def test_s_o_and_clamp_options_are_honoured_and_names_may_have_spaces(tmp_path):
    _png(tmp_path / "wood grain.png", "RGB", (2, 2), (10, 20, 30))
    (tmp_path / "m.mtl").write_text("newmtl a\nmap_Kd -s 2 3 1 -o 0.5 0.25 -clamp on wood grain.png\n")
    (tmp_path / "m.obj").write_text("mtllib m.mtl\n" + QUAD + "usemtl a\nf 1/1 2/2 3/3\n")
    ((_, mat),), caught = _load_quiet(tmp_path / "m.obj")
    assert caught == []
    t = mat.diffuse
    assert (t.uv_scale, t.uv_offset, t.wrap) == ((2.0, 3.0), (0.5, 0.25), "clamp")
    assert t.path == str(tmp_path / "wood grain.png")


def test_an_unsupported_map_option_is_skipped_with_one_warning(tmp_path):
    _png(tmp_path / "t.png", "RGB", (1, 1), (10, 20, 30))
    (tmp_path / "m.mtl").write_text("newmtl a\nmap_Kd -bm 0.5 -imfchan r t.png\nnewmtl b\nmap_Kd -bm 2 t.png\n")
    (tmp_path / "m.obj").write_text("mtllib m.mtl\n" + QUAD + "usemtl a\nf 1/1 2/2 3/3\nusemtl b\nf 1/1 3/3 4/4\n")
    meshes, caught = _load_quiet(tmp_path / "m.obj")
    assert all(isinstance(mat.diffuse, pt.Texture) for _, mat in meshes)
    mtl = tmp_path / "m.mtl"
    assert sorted(caught) == [f'{mtl}: material "a" (and 1 other materials): map option -bm is not supported; ignored',
                              f'{mtl}: material "a": map option -imfchan is not supported; ignored']


@pytest.mark.parametrize("content", [None, b"not an image"])
def test_a_missing_or_unreadable_texture_warns_with_its_path_and_renders_the_constant(tmp_path, content):
    if content is not None:
        (tmp_path / "gone.png").write_bytes(content)
    (tmp_path / "m.mtl").write_text("newmtl a\nKd 0.2 0.4 0.6\nmap_Kd gone.png\n")
    (tmp_path / "m.obj").write_text("mtllib m.mtl\n" + QUAD + "usemtl a\nf 1/1 2/2 3/3 4/4\n")
    ((mesh, mat),), caught = _load_quiet(tmp_path / "m.obj")
    assert mat.diffuse == pytest.approx((0.2, 0.4, 0.6))
    assert len(caught) == 1 and str(tmp_path / "gone.png") in caught[0] and "material 'a'" in caught[0], caught
    # It renders, with the constant.
    scene = pt.Scene()
    scene.add_mesh(mesh, mat)
    scene.add_light(pt.AmbientLight(1.0))
    camera = pt.Camera(eye=(0.5, 0.5, 2), target=(0.5, 0.5, 0), fov=10, width=2, height=2)
    frame = pt.render(scene, camera)
    np.testing.assert_allclose(frame.color, np.broadcast_to(mat.ambient, frame.color.shape), rtol=1e-6)


def test_two_materials_with_the_same_map_share_one_image(tmp_path):
    _png(tmp_path / "t.png", "RGB", (2, 2), (10, 20, 30))
    (tmp_path / "m.mtl").write_text("newmtl a\nKd 1 1 1\nmap_Kd t.png\nnewmtl b\nKd 0.5 0.5 0.5\nmap_Kd -s 2 2 t.png\n"
                                    "map_Ka t.png\n")
    (tmp_path / "m.obj").write_text("mtllib m.mtl\n" + QUAD + "usemtl a\nf 1/1 2/2 3/3\nusemtl b\nf 1/1 3/3 4/4\n")
    ((_, mat_a), (_, mat_b)), caught = _load_quiet(tmp_path / "m.obj")
    assert caught == []
    assert mat_a.diffuse._image is mat_b.diffuse._image is mat_b.ambient._image
    assert (mat_a.diffuse.scale, mat_b.diffuse.scale) == ((1.0, 1.0, 1.0), (0.5, 0.5, 0.5))
    assert (mat_a.diffuse.uv_scale, mat_b.diffuse.uv_scale) == ((1.0, 1.0), (2.0, 2.0))


def test_a_textured_material_on_an_object_without_vt_warns(tmp_path):
    _png(tmp_path / "t.png", "RGB", (1, 1), (10, 20, 30))
    (tmp_path / "m.mtl").write_text("newmtl a\nmap_Kd t.png\n")
    (tmp_path / "m.obj").write_text("mtllib m.mtl\no plain\nv 0 0 0\nv 1 0 0\nv 0 1 0\nusemtl a\nf 1 2 3\n")
    ((mesh, mat),), caught = _load_quiet(tmp_path / "m.obj")
    assert mesh.uvs is None and isinstance(mat.diffuse, pt.Texture)
    assert caught == [f"{tmp_path / 'm.obj'}: object 'plain' has no texture coordinates (vt); the textures of "
                      "material 'a' are sampled at uv (0, 0)"]
