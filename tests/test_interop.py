"""Interop: meshes from trimesh and from any object with arrays; frames out to Pillow, Jupyter,
.npy/.npz and EXR; everything a batch ships to a worker pickles."""

from __future__ import annotations

import io
import pickle
import types

import numpy as np
import pytest
from PIL import Image

import phongtrace as pt
from conftest import SPOT, icosphere, quad

ALL = ["color", "depth", "normal", "instance_id", "primitive_id"]


def write_obj(path, mesh: pt.Mesh) -> None:
    """An OBJ with ``v``, ``vn`` and ``f a//a``; float32 values written as their exact shortest repr."""
    lines = [f"v {x!r} {y!r} {z!r}" for x, y, z in mesh.vertices.astype(float).tolist()]
    lines += [f"vn {x!r} {y!r} {z!r}" for x, y, z in mesh.normals.astype(float).tolist()]
    lines += ["f " + " ".join(f"{i}//{i}" for i in face) for face in (mesh.faces + 1).tolist()]
    path.write_text("\n".join(lines) + "\n")


def look(mesh: pt.Mesh) -> pt.Frame:
    scene = pt.Scene()
    scene.add_mesh(mesh, pt.Material.preset("plastic", (0.8, 0.3, 0.2)), transform=np.diag([1.0, 0.8, 1.2, 1.0]))
    scene.add_light(pt.AmbientLight(0.1))
    scene.add_light(pt.PointLight((2, 3, 4)))
    scene.add_light(pt.DirectionalLight((-1, -0.5, -1), 0.4))
    return pt.render(scene, pt.Camera(eye=(0.5, 0.8, 3.5), width=96, height=72), outputs=ALL)


def test_trimesh_plain_object_and_obj_render_identically(tmp_path):
    import trimesh  # in the test extra: never skipped there
    sphere = icosphere(2)
    write_obj(tmp_path / "sphere.obj", sphere)
    (from_obj, _), = pt.load_obj(tmp_path / "sphere.obj")
    tm = trimesh.load(tmp_path / "sphere.obj", process=False)
    from_trimesh = pt.Mesh.from_trimesh(tm)
    plain = types.SimpleNamespace(vertices=sphere.vertices.astype(np.float64), faces=sphere.faces.astype(np.int32),
                                  vertex_normals=sphere.normals)
    from_plain = pt.Mesh.from_trimesh(plain)
    expected = look(from_obj)
    assert (expected.instance_id == 0).mean() > 0.2
    for mesh in (from_trimesh, from_plain, sphere):
        frame = look(mesh)
        for name in ALL:
            assert np.array_equal(getattr(frame, name), getattr(expected, name)), name


def test_trimesh_in_memory_and_flat_option():
    import trimesh
    box = trimesh.creation.box(extents=(1, 2, 3))
    smooth = pt.Mesh.from_trimesh(box)
    flat = pt.Mesh.from_trimesh(box, normals=False)
    assert smooth.normals is not None and flat.normals is None
    assert np.array_equal(flat.faces, box.faces) and np.allclose(flat.vertices, box.vertices)


def test_from_trimesh_needs_vertices_and_faces():
    with pytest.raises(TypeError, match=r"must have \.vertices and \.faces arrays .* SimpleNamespace has no .faces"):
        pt.Mesh.from_trimesh(types.SimpleNamespace(vertices=np.zeros((3, 3))))
    with pytest.raises(ValueError, match=r"faces must have shape \(N, 3\), got \(1, 4\)"):
        pt.Mesh.from_trimesh(types.SimpleNamespace(vertices=np.zeros((4, 3)), faces=[[0, 1, 2, 3]]))


def frame() -> pt.Frame:
    scene, camera = pt.default_scene(64, 48)
    return pt.render(scene, camera, outputs=ALL)


def test_to_pil_and_repr_png_are_the_srgb8_image():
    f = frame()
    pil = f.to_pil()
    assert pil.mode == "RGB" and pil.size == (64, 48)
    assert np.array_equal(np.asarray(pil), f.to_srgb8())
    png = f._repr_png_()
    assert png[:8] == b"\x89PNG\r\n\x1a\n"
    assert np.array_equal(np.asarray(Image.open(io.BytesIO(png))), f.to_srgb8())
    no_color = pt.render(*pt.default_scene(8, 6), outputs=["depth"])
    assert no_color._repr_png_() is None
    with pytest.raises(ValueError, match="no color output"):
        no_color.to_pil()


def test_frame_and_its_exports_are_one_module_still_importable_by_their_old_names():
    from phongtrace import export, frame
    from phongtrace.render import Frame

    assert pt.Frame is Frame is frame.Frame
    for name in ("to_pil", "png_bytes", "arrays", "save_npz", "save_npy", "save_exr"):
        assert getattr(export, name) is getattr(frame, name)


def test_npz_and_npy_keep_float_outputs_exactly(tmp_path):
    f = frame()
    f.save_npz(tmp_path / "f.npz")
    with np.load(tmp_path / "f.npz") as data:
        assert sorted(data) == sorted(ALL)
        for name in ALL:
            assert np.array_equal(data[name], getattr(f, name)) and data[name].dtype == getattr(f, name).dtype
    f.save_npy(tmp_path / "depth.npy", "depth")
    assert np.array_equal(np.load(tmp_path / "depth.npy"), f.depth)
    with pytest.raises(ValueError, match="output must be one of"):
        f.save_npy(tmp_path / "x.npy", "albedo")
    with pytest.raises(ValueError, match="no normal output"):
        pt.render(*pt.default_scene(8, 6)).save_npy(tmp_path / "x.npy", "normal")


def test_exr_holds_color_depth_and_normal(tmp_path):
    import OpenEXR as openexr
    f = frame()
    f.save_exr(tmp_path / "f.exr")
    with openexr.File(str(tmp_path / "f.exr"), separate_channels=True) as exr:
        channels = {name: c.pixels for name, c in exr.channels().items()}
    assert sorted(channels) == ["B", "G", "N.X", "N.Y", "N.Z", "R", "Z"]
    for i, c in enumerate("RGB"):
        assert np.array_equal(channels[c], f.color[..., i])
    assert np.array_equal(channels["Z"], f.depth)  # inf on a miss survives
    assert np.array_equal(channels["N.Z"], f.normal[..., 2])


def test_everything_a_batch_ships_pickles():
    scene, camera = pt.default_scene(48, 36)
    expected = pt.render(scene, camera, outputs=ALL)
    back = pickle.loads(pickle.dumps(scene))
    assert not back._native.is_built  # the BVH is rebuilt lazily, on the first render
    assert_frames = pt.render(back, pickle.loads(pickle.dumps(camera)), outputs=ALL)
    for name in ALL:
        assert np.array_equal(getattr(assert_frames, name), getattr(expected, name)), name
    view = pt.View(camera, materials={0: pt.Material()})
    for value in [*scene.lights, pt.Material.preset("metal", 0.5), camera, view]:
        assert pickle.loads(pickle.dumps(value)) == value
    # Shared meshes stay shared, and a mesh keeps its arrays bit for bit.
    mesh = pt.load_obj(SPOT)[0][0]
    twice = pt.Scene()
    twice.add_mesh(mesh)
    twice.add_mesh(mesh, transform=np.diag([2.0, 2.0, 2.0, 1.0]))
    (a, _, _), (b, _, t) = pickle.loads(pickle.dumps(twice)).instances
    assert a is b and np.array_equal(a.vertices, mesh.vertices) and np.array_equal(t, np.diag([2.0, 2.0, 2.0, 1.0]))
    flat = pickle.loads(pickle.dumps(quad()))
    assert flat.normals is None and not flat.vertices.flags.writeable
    restored = pickle.loads(pickle.dumps(expected))
    assert np.array_equal(restored.color, expected.color) and restored.stats == expected.stats
