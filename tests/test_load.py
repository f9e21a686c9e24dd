"""pt.load and Scene.from_trimesh: trimesh scenes built here, written to GLB/PLY/OFF/STL, loaded and
rendered; the instances, materials, textures and transforms checked in the outputs."""

from __future__ import annotations

import subprocess
import sys
import warnings

import numpy as np
import pytest
import trimesh  # in the test extra: never skipped there
from PIL import Image
from trimesh.transformations import scale_matrix, translation_matrix
from trimesh.visual import TextureVisuals
from trimesh.visual.material import PBRMaterial, SimpleMaterial

import phongtrace as pt
from conftest import SPOT
from phongtrace.texture import srgb_to_linear

RED = (204, 26, 26, 255)  # PBR baseColorFactor codes: linear (0.8, 0.102, 0.102)
GREEN = (20, 200, 40, 255)  # SimpleMaterial diffuse codes
OUTPUTS = ["albedo", "instance_id", "position", "normal", "depth", "uv"]


def two_boxes() -> trimesh.Scene:
    """A red PBR box at x = -1.5 and a half-size green SimpleMaterial box at x = +1.5."""
    red = trimesh.creation.box()
    red.visual = TextureVisuals(material=PBRMaterial(baseColorFactor=RED))
    green = trimesh.creation.box()
    green.visual = TextureVisuals(material=SimpleMaterial(diffuse=GREEN, ambient=(10, 20, 30, 255),
                                                          specular=(50, 60, 70, 255), glossiness=12.0))
    s = trimesh.Scene()
    s.add_geometry(red, node_name="red", geom_name="red_box", transform=translation_matrix([-1.5, 0, 0]))
    s.add_geometry(green, node_name="green", geom_name="green_box",
                   transform=translation_matrix([1.5, 0, 0]) @ scale_matrix(0.5))
    return s


def front_view(width: int = 96, height: int = 48) -> pt.Camera:
    return pt.Camera(eye=(0, 1.5, 7), target=(0, 0, 0), fov=40, width=width, height=height)


def instance_at(scene: pt.Scene, x: float) -> int:
    """The id of the one instance whose transform moves the origin to x."""
    found = [i for i, (_, _, t) in enumerate(scene.instances) if np.isclose(t[0, 3], x)]
    assert len(found) == 1, [t[:3, 3] for _, _, t in scene.instances]
    return found[0]


def check_boxes(scene: pt.Scene, green_rgb: tuple) -> None:
    """Both boxes render where their transforms put them, in their material's albedo."""
    frame = pt.render(scene, front_view(), outputs=OUTPUTS)
    red, green = instance_at(scene, -1.5), instance_at(scene, 1.5)
    for iid, x_range, rgb in ((red, (-2.0, -1.0), np.array(RED[:3]) / 255),
                              (green, (1.25, 1.75), np.asarray(green_rgb))):
        hit = frame.instance_id == iid
        assert hit.sum() > 30
        x = frame.position[hit][:, 0]
        assert x.min() >= x_range[0] - 1e-5 and x.max() <= x_range[1] + 1e-5
        assert x.max() - x.min() > 0.8 * (x_range[1] - x_range[0])  # the whole box front, not a sliver
        np.testing.assert_allclose(frame.albedo[hit], np.broadcast_to(rgb, (hit.sum(), 3)), atol=1e-6)
    # The red box is on the left of the image, the green one on the right.
    columns = np.nonzero(frame.instance_id == red)[1], np.nonzero(frame.instance_id == green)[1]
    assert columns[0].max() < frame.instance_id.shape[1] / 2 < columns[1].min()


def test_from_trimesh_places_each_node_with_its_material():
    s = two_boxes()
    scene = pt.Scene.from_trimesh(s)
    assert len(scene.instances) == 2 and scene.lights == [] and scene.triangle_count == 24
    for node in ("red", "green"):
        world_from_object, _ = s.graph[node]
        x = world_from_object[0, 3]
        np.testing.assert_array_equal(scene.instances[instance_at(scene, x)][2], world_from_object)
    check_boxes(scene, np.array(GREEN[:3]) / 255)
    # SimpleMaterial: Ka, Ks and glossiness as ambient, specular, shininess; PBR: ambient 0.1 x base.
    green = scene.instances[instance_at(scene, 1.5)][1]
    assert green.ambient == pytest.approx(np.array([10, 20, 30]) / 255)
    assert green.specular == pytest.approx(np.array([50, 60, 70]) / 255) and green.shininess == 12.0
    red = scene.instances[instance_at(scene, -1.5)][1]
    assert red.ambient == pytest.approx(0.1 * np.array(RED[:3]) / 255)


def test_load_glb_keeps_instances_materials_and_transforms(tmp_path):
    s = two_boxes()
    s.export(tmp_path / "boxes.glb")
    scene = pt.load(tmp_path / "boxes.glb")
    assert len(scene.instances) == 2
    # GLB stores materials as PBR: the SimpleMaterial's diffuse became the base colour factor.
    check_boxes(scene, np.array(GREEN[:3]) / 255)
    # Lit as `phongtrace render` lights an OBJ: the default rig and background.
    assert [type(light).__name__ for light in scene.lights] == ["AmbientLight", "DirectionalLight", "PointLight",
                                                                 "SpotLight"]
    assert scene.background == (0.05, 0.05, 0.08)
    assert pt.load(tmp_path / "boxes.glb", lights=False).lights == []


@pytest.mark.parametrize("through_glb", [False, True])
def test_a_geometry_used_by_two_nodes_is_one_mesh_with_two_instances(tmp_path, through_glb):
    s = trimesh.Scene()
    box = trimesh.creation.box()
    box.visual = TextureVisuals(material=PBRMaterial(baseColorFactor=RED))
    s.add_geometry(box, node_name="left", geom_name="box", transform=translation_matrix([-1.5, 0, 0]))
    s.graph.update(frame_to="right", frame_from=s.graph.base_frame, matrix=translation_matrix([1.5, 0, 0]),
                   geometry="box")
    assert len(s.geometry) == 1 and len(s.graph.nodes_geometry) == 2
    if through_glb:
        s.export(tmp_path / "shared.glb")
        scene = pt.load(tmp_path / "shared.glb")
    else:
        scene = pt.Scene.from_trimesh(s)
    (mesh_a, mat_a, _), (mesh_b, mat_b, _) = scene.instances
    assert mesh_a is mesh_b and mat_a is mat_b
    frame = pt.render(scene, front_view(), outputs=OUTPUTS)
    for x in (-1.5, 1.5):
        hit = frame.instance_id == instance_at(scene, x)
        assert hit.sum() > 30
        assert np.all(np.abs(frame.position[hit][:, 0] - x) <= 0.5 + 1e-5)
        np.testing.assert_allclose(frame.albedo[hit], np.broadcast_to(np.array(RED[:3]) / 255, (hit.sum(), 3)),
                                   atol=1e-6)


def quad_texture() -> np.ndarray:
    """4x4 sRGB codes in 2x2 blocks: top red, green; bottom blue, white (row 0 is the image's top)."""
    blocks = np.array([[[255, 0, 0], [0, 255, 0]], [[0, 0, 255], [255, 255, 255]]], dtype=np.uint8)
    return blocks.repeat(2, axis=0).repeat(2, axis=1)


def textured_quad(material: object) -> trimesh.Trimesh:
    """The unit square in z = 0 with uvs equal to its x, y (OBJ convention: v up)."""
    v = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], dtype=float)
    uv = v[:, :2].copy()
    return trimesh.Trimesh(v, [[0, 1, 2], [0, 2, 3]], process=False, visual=TextureVisuals(uv=uv, material=material))


@pytest.mark.parametrize("kind", ["pbr_glb", "simple_in_memory"])
def test_textured_quad_albedo_is_its_texture(tmp_path, kind):
    image = Image.fromarray(quad_texture())
    if kind == "pbr_glb":
        textured_quad(PBRMaterial(baseColorTexture=image)).export(tmp_path / "quad.glb")
        scene = pt.load(tmp_path / "quad.glb")
    else:
        scene = pt.Scene.from_trimesh(textured_quad(SimpleMaterial(image=image, diffuse=(255, 255, 255, 255))))
    (mesh, material, _), = scene.instances
    assert isinstance(material.diffuse, pt.Texture) and material.diffuse.shape == (4, 4, 3)
    camera = pt.Camera(eye=(0.5, 0.5, 2.0), target=(0.5, 0.5, 0.0), fov=30, width=64, height=64)
    frame = pt.render(scene, camera, outputs=OUTPUTS)
    hit = frame.instance_id == 0
    assert hit.mean() > 0.5
    # The rendered uv is the surface point's (x, y), and the albedo the texture there.
    np.testing.assert_allclose(frame.uv[hit], frame.position[hit][:, :2], atol=1e-5)
    np.testing.assert_allclose(frame.albedo[hit], material.diffuse.sample(frame.uv[hit]), atol=1e-5)
    # Within a texel of each quadrant's centre the bilinear lookup reads one block: its colour
    # exactly, the image's top row at the top of the quad (v up survives glTF's v-down storage).
    linear = srgb_to_linear(quad_texture())
    for (x, y), texel in (((0.25, 0.75), (0, 0)), ((0.75, 0.75), (0, 3)), ((0.25, 0.25), (3, 0)),
                          ((0.75, 0.25), (3, 3))):
        near = hit & (np.abs(frame.position[..., :2] - (x, y)).max(axis=-1) < 0.12)
        assert near.any()
        np.testing.assert_allclose(frame.albedo[near], np.broadcast_to(linear[texel], (near.sum(), 3)), atol=1e-6)


@pytest.mark.parametrize("suffix", [".ply", ".off", ".stl"])
def test_mesh_formats_load_flat_and_in_place(tmp_path, suffix):
    box = trimesh.creation.box(extents=(1.0, 2.0, 0.5))
    box.apply_translation((0.3, -0.2, 0.1))
    path = tmp_path / f"box{suffix}"
    box.export(path)
    scene = pt.load(path, lights=False)
    assert len(scene.instances) == 1 and scene.triangle_count == 12 and scene.lights == []
    lo, hi = scene.bounds()
    np.testing.assert_allclose(lo, (-0.2, -1.2, -0.15), atol=1e-6)
    np.testing.assert_allclose(hi, (0.8, 0.8, 0.35), atol=1e-6)
    camera = pt.Camera(eye=(0.3, -0.2, 5.0), target=(0.3, -0.2, 0.1), fov=20, width=33, height=33)
    frame = pt.render(scene, camera, outputs=OUTPUTS)
    # The centre ray meets the front face z = 0.35 after 4.65.
    assert frame.depth[16, 16] == pytest.approx(4.65, abs=1e-5)
    # Flat shading (the file has no vertex normals): every hit's normal is its face's, +z here.
    hit = frame.instance_id == 0
    assert hit.mean() > 0.2
    np.testing.assert_allclose(frame.normal[hit], np.broadcast_to((0, 0, 1), (hit.sum(), 3)), atol=1e-6)


def test_ply_vertex_colours_multiply_the_default_diffuse(tmp_path):
    box = trimesh.creation.box()
    box.visual.vertex_colors = np.tile([[200, 50, 10, 255]], (len(box.vertices), 1)).astype(np.uint8)
    box.export(tmp_path / "box.ply")
    scene = pt.load(tmp_path / "box.ply")
    frame = pt.render(scene, pt.frame_camera(scene, 32, 24), outputs=OUTPUTS)
    hit = frame.instance_id == 0
    assert hit.mean() > 0.2
    expected = 0.7 * srgb_to_linear(np.array([200, 50, 10], dtype=np.uint8))  # Material() diffuse 0.7
    np.testing.assert_allclose(frame.albedo[hit], np.broadcast_to(expected, (hit.sum(), 3)), atol=1e-5)


def test_load_obj_is_the_scene_phongtrace_render_shows(tmp_path):
    out = tmp_path / "cli.png"
    r = subprocess.run([sys.executable, "-m", "phongtrace", "render", str(SPOT), "-o", str(out), "--width", "80",
                        "--height", "60", "--spp", "1"], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    scene = pt.load(SPOT)
    assert len(scene.instances) == len(pt.load_obj(SPOT)) and len(scene.lights) == 4
    # The rig is placed for an 800x600 view; an 80x60 frame_camera is the same view.
    ours = pt.render(scene, pt.frame_camera(scene, 80, 60), spp=1).to_srgb8()
    assert np.array_equal(ours, np.asarray(Image.open(out)))
    bare = pt.load(SPOT, lights=False)
    assert bare.lights == [] and bare.background == (0.0, 0.0, 0.0)


@pytest.mark.parametrize("suffix", [".glb", ".ply"])
def test_phongtrace_render_reads_every_model_format_as_pt_load(tmp_path, suffix):
    path = tmp_path / f"boxes{suffix}"
    two_boxes().export(path) if suffix == ".glb" else trimesh.creation.box(extents=(1, 2, 3)).export(path)
    out = tmp_path / "cli.png"
    r = subprocess.run([sys.executable, "-m", "phongtrace", "render", str(path), "-o", str(out), "--width", "80",
                        "--height", "60", "--spp", "1"], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    scene = pt.load(path)
    ours = pt.render(scene, pt.frame_camera(scene, 80, 60), spp=1).to_srgb8()
    assert np.array_equal(ours, np.asarray(Image.open(out)))


def test_from_trimesh_of_one_trimesh_is_one_instance_at_identity():
    box = trimesh.creation.box(extents=(1, 2, 3))
    scene = pt.Scene.from_trimesh(box)
    (mesh, material, transform), = scene.instances
    np.testing.assert_array_equal(transform, np.eye(4))
    np.testing.assert_allclose(mesh.bounds()[1], (0.5, 1.0, 1.5))
    assert mesh.normals is None  # trimesh would average normals on request: flat, as the box is
    assert material == pt.Material()


def test_non_triangle_geometry_is_skipped_with_a_warning_naming_it():
    s = two_boxes()
    s.add_geometry(trimesh.PointCloud(np.zeros((4, 3))), node_name="dots", geom_name="dots")
    s.add_geometry(trimesh.load_path(np.array([[0.0, 0, 0], [1, 1, 1]])), node_name="line", geom_name="line")
    with pytest.warns(UserWarning) as caught:
        scene = pt.Scene.from_trimesh(s)
    messages = sorted(str(w.message) for w in caught)
    assert messages == [
        "trimesh_scene_or_mesh: Path3D 'line' skipped: it has no triangles (phongtrace renders triangle meshes only)",
        "trimesh_scene_or_mesh: PointCloud 'dots' skipped: it has no triangles (phongtrace renders triangle meshes "
        "only)",
    ]
    assert caught[0].filename == __file__  # the warning points at the caller's line
    assert len(scene.instances) == 2


def test_an_empty_scene_raises():
    with pytest.raises(ValueError, match=r"^trimesh_scene_or_mesh has no triangle geometry \(it is empty\)$"):
        pt.Scene.from_trimesh(trimesh.Scene())


def test_a_points_only_scene_raises_naming_the_points(tmp_path):
    s = trimesh.Scene()
    s.add_geometry(trimesh.PointCloud(np.random.default_rng(0).random((10, 3))), node_name="p", geom_name="scan")
    with pytest.raises(ValueError, match=r"^trimesh_scene_or_mesh has no triangle geometry \(only PointCloud "
                                         r"'scan'\)$"):
        pt.Scene.from_trimesh(s)
    path = tmp_path / "scan.ply"
    trimesh.PointCloud(np.random.default_rng(0).random((10, 3))).export(path)
    with pytest.raises(ValueError, match=rf"^{path} has no triangle geometry \(only PointCloud"):
        pt.load(path)


def test_materials_the_model_cannot_show_fully_warn():
    box = trimesh.creation.box()
    box.visual = TextureVisuals(material=PBRMaterial(baseColorTexture=Image.fromarray(quad_texture())))
    with pytest.warns(UserWarning, match=r"'geometry_0' has no texture coordinates \(uv\); its textures are sampled "
                                         r"at uv \(0, 0\)"):
        pt.Scene.from_trimesh(trimesh.Scene(box))
    painted = trimesh.creation.box()
    painted.visual.face_colors = (10, 200, 10, 255)
    with pytest.warns(UserWarning, match=r"face colours are not read"):
        pt.Scene.from_trimesh(painted)


def test_from_trimesh_rejects_what_is_not_trimesh():
    with pytest.raises(TypeError, match=r"^trimesh_scene_or_mesh must be a trimesh.Scene or trimesh.Trimesh, got "
                                        r"dict$"):
        pt.Scene.from_trimesh({})


def test_load_errors_name_the_path(tmp_path):
    unknown = tmp_path / "model.xyz"
    unknown.write_text("0 0 0\n")
    with pytest.raises(ValueError, match=r"one of \.obj, \.glb, \.gltf, \.ply, \.stl, \.off, got '.*model\.xyz'$"):
        pt.load(unknown)
    with pytest.raises(ValueError, match=r"\.json scene files \(with a camera\) are read by pt\.load_scene"):
        pt.load(tmp_path / "scene.json")
    with pytest.raises(FileNotFoundError, match=rf"^path: no such file: {tmp_path / 'missing.glb'}$"):
        pt.load(tmp_path / "missing.glb")
    (tmp_path / "folder.ply").mkdir()
    with pytest.raises(IsADirectoryError, match="folder.ply is a directory, not a model file"):
        pt.load(tmp_path / "folder.ply")
    with pytest.raises(TypeError, match="path must be a str or os.PathLike, got int"):
        pt.load(3)


def test_load_without_trimesh_names_the_extra(tmp_path, monkeypatch):
    box = trimesh.creation.box()
    box.export(tmp_path / "box.stl")
    monkeypatch.setitem(sys.modules, "trimesh", None)  # `import trimesh` now raises ImportError
    with pytest.raises(ImportError, match=r"needs trimesh: pip install phongtrace\[trimesh\]"):
        pt.load(tmp_path / "box.stl")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert len(pt.load(SPOT).instances) == 1  # OBJ needs no trimesh
