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


def test_malformed_mtl_line_never_crashes(tmp_path):
    # tobj panics on `Kd 0.5 0.5`; the loader must turn that into an exception or a warning.
    (tmp_path / "s.mtl").write_text("newmtl a\nKd 0.5 0.5\n")
    (tmp_path / "s.obj").write_text("mtllib s.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nusemtl a\nf 1 2 3\n")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            pt.load_obj(tmp_path / "s.obj")
        except ValueError as exc:
            assert "s.obj" in str(exc)
        else:
            assert any("s.obj" in str(w.message) for w in caught)
