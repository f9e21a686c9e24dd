"""The built-in scene (textured cow, a shadow from the key light), framing and the rig for OBJ
files, and the UV sphere of shapes.py that planets are wrapped on."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import phongtrace as pt
from conftest import ROOT, SPOT
from phongtrace.defaults import DEFAULT_SPP


def effects(scene: pt.Scene, camera: pt.Camera) -> dict[str, bool]:
    return {name: on for name, on, _ in pt.explain(scene, camera, spp=DEFAULT_SPP)}


def test_default_scene_is_textured_and_the_key_light_casts_shadows():
    scene, camera = pt.default_scene(64, 48)
    on = effects(scene, camera)
    assert on["textures"] and on["shadows"] and on["supersampling"]
    cow, floor = (material for _, material, _ in scene.instances)
    assert cow.textured == ["ambient", "diffuse"] and cow.diffuse.path.endswith("spot_texture.png")
    assert cow.ambient is not cow.diffuse and cow.ambient._image is cow.diffuse._image  # one decoded image
    assert floor.textured == []
    casters = [light for light in scene.lights if getattr(light, "cast_shadows", False)]
    assert [type(light) for light in casters] == [pt.DirectionalLight]
    frame = pt.render(scene, camera, spp=DEFAULT_SPP, outputs=["color", "albedo"])
    assert np.all(np.isfinite(frame.color)) and frame.stats["textures"] == 1


def test_the_shadow_darkens_the_floor_under_the_cow():
    scene, camera = pt.default_scene(160, 120)
    shadowed = pt.render(scene, camera, outputs=["color", "instance_id"])
    scene.lights = [dataclasses.replace(light, cast_shadows=False) if hasattr(light, "cast_shadows") else light
                    for light in scene.lights]
    assert not effects(scene, camera)["shadows"]
    lit = pt.render(scene, camera, outputs=["color"])
    floor = shadowed.instance_id == 1
    drop = (lit.color - shadowed.color).sum(-1)
    assert drop.min() >= 0  # a shadow only darkens
    darker = floor & (drop > 0.1 * lit.color.sum(-1))
    # A readable shadow: a few hundred floor pixels of 19,200, in the lower left of the image.
    assert darker.sum() > 300
    rows, cols = np.nonzero(darker)
    assert rows.mean() > 60 and cols.mean() < 80


def test_the_default_scene_is_the_same_in_every_call():
    (a, ca), (b, cb) = pt.default_scene(32, 24), pt.default_scene(32, 24)
    assert ca == cb and a.lights == b.lights
    assert a.instances[0][1].diffuse._image is b.instances[0][1].diffuse._image  # decoded once per process
    assert np.array_equal(pt.render(a, ca, spp=2).color, pt.render(b, cb, spp=2).color)


def test_frame_camera_and_rig_still_light_an_obj_file():
    scene = pt.Scene()
    for mesh, material in pt.load_obj(SPOT):
        scene.add_mesh(mesh, material)
    camera = pt.frame_camera(scene, 64, 48)
    pt.add_default_rig(scene, camera)
    assert len(scene.lights) == 4
    hit = np.isfinite(pt.render(scene, camera, outputs=["depth"]).depth)
    assert 0.1 < hit.mean() < 0.9 and not hit[0].any() and not hit[-1].any()


# --- uv_sphere ---------------------------------------------------------------------------------


def test_uv_sphere_counts_normals_and_uv_ranges():
    n, m = 12, 7
    sphere = pt.uv_sphere(2.5, segments=n, rings=m)
    assert len(sphere.vertices) == 2 * n + (m - 1) * (n + 1)
    assert sphere.triangle_count == 2 * n * (m - 1)
    assert np.allclose(np.linalg.norm(sphere.normals, axis=1), 1, atol=1e-6)
    assert np.allclose(sphere.vertices, 2.5 * sphere.normals, atol=1e-6)
    assert sphere.uvs.min() == 0 and sphere.uvs.max() == 1
    # Every triangle winds counter-clockwise seen from outside and has an area.
    v = sphere.vertices.astype(np.float64)[sphere.faces]
    cross = np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0])
    assert np.all(np.einsum("ij,ij->i", cross, v.mean(1)) > 0)
    # Poles: one vertex per segment, u at the segment's middle.
    north = sphere.uvs[sphere.vertices[:, 1] == 2.5]
    assert np.allclose(np.sort(north[:, 0]), (np.arange(n) + 0.5) / n) and np.all(north[:, 1] == 1)
    # The seam: u = 0 and u = 1 at the same positions, bit for bit.
    seam0, seam1 = sphere.uvs[:, 0] == 0, sphere.uvs[:, 0] == 1
    assert seam0.sum() == seam1.sum() == m - 1
    assert np.array_equal(sphere.vertices[seam0], sphere.vertices[seam1])


def test_uv_sphere_latitude_and_longitude_follow_the_docstring():
    sphere = pt.uv_sphere(segments=8, rings=4)
    lon = np.degrees(np.arctan2(sphere.normals[:, 0], sphere.normals[:, 2]))
    lat = np.degrees(np.arcsin(np.clip(sphere.normals[:, 1], -1, 1)))
    inner = np.abs(lat) < 89
    u = np.where(np.isclose(lon, 180, atol=1e-4) & (sphere.uvs[:, 0] < 0.5), -180, lon)[inner]
    assert np.allclose(sphere.uvs[inner, 0], (u + 180) / 360, atol=1e-6)
    assert np.allclose(sphere.uvs[:, 1], (lat + 90) / 180, atol=1e-6)


def planet(texture: pt.Texture) -> pt.Scene:
    scene = pt.Scene()
    scene.add_mesh(pt.uv_sphere(), pt.Material(ambient=0, diffuse=texture, specular=0, emissive=0))
    scene.add_light(pt.DirectionalLight((0, 0, -1)))
    return scene


@pytest.mark.parametrize("lon, lat", [(5, 5), (95, -5), (-135, 35), (45, -55), (175, 15), (-175, 75)])
def test_a_known_longitude_and_latitude_reads_its_texel(lon, lat):
    # An 18 x 36 map of 10-degree cells, each its own colour: the cell's column is the longitude
    # from -180 at the left, its row the latitude from +90 at the top. (lon, lat) is a cell's centre.
    rows, cols = np.mgrid[0:18, 0:36]
    codes = np.stack([rows * 14, cols * 7, np.full_like(rows, 128)], -1).astype(np.uint8)
    texture = pt.Texture(codes, color_space="linear", filter="nearest")
    lo, la = np.radians(lon), np.radians(lat)
    point = np.array([np.cos(la) * np.sin(lo), np.sin(la), np.cos(la) * np.cos(lo)])
    camera = pt.Camera(eye=tuple(3 * point), target=(0, 0, 0), fov=2.0, width=5, height=5)
    frame = pt.render(planet(texture), camera, outputs=["uv", "albedo"])
    assert frame.uv[2, 2] == pytest.approx([(lon + 180) / 360, (lat + 90) / 180], abs=1e-3)
    row, col = (90 - lat) // 10, (lon + 180) // 10
    assert frame.albedo[2, 2] == pytest.approx(codes[row, col] / 255, abs=1e-6)


def test_greenwich_on_the_equator_faces_plus_z_in_the_shipped_earth_map():
    texture = pt.Texture(ROOT / "examples" / "earth_natural_earth_720x360.png")
    camera = pt.Camera(eye=(0, 0, 3), target=(0, 0, 0), fov=1.0, width=3, height=3)
    frame = pt.render(planet(texture), camera, outputs=["uv", "albedo"])
    assert frame.uv[1, 1] == pytest.approx([0.5, 0.5], abs=1e-4)
    assert frame.albedo[1, 1] == pytest.approx(texture.sample(frame.uv[1, 1])[0], abs=1e-6)
    # Longitude 0, latitude 0 is in the Gulf of Guinea: the map's centre texels are water.
    red, _, blue = frame.albedo[1, 1]
    assert blue > 2 * red


@pytest.mark.parametrize("eye", [(0, 0, -3), (0.3, 0, -3), (0, 2.9, -0.5), (3, 0, 0)],
                         ids=["seam", "beside the seam", "seam near the pole", "quarter meridian"])
def test_no_crack_at_the_seam(eye):
    # Every pixel inside the silhouette hits the sphere: no background shows through the seam.
    camera = pt.Camera(eye=eye, target=(0, 0, 0), fov=45.0, width=97, height=97)
    hit = np.isfinite(pt.render(planet(pt.Texture(np.ones((2, 2)), color_space="linear")), camera,
                                outputs=["depth"]).depth)
    for row in hit:
        cols = np.nonzero(row)[0]
        if len(cols):
            assert row[cols[0]:cols[-1] + 1].all()
    assert hit.sum() > 0.25 * hit.size


@pytest.mark.parametrize("kwargs, error, message", [
    ({"radius": 0}, ValueError, "radius must be > 0, got 0.0"),
    ({"radius": "1"}, TypeError, "radius must be a real number"),
    ({"radius": float("nan")}, ValueError, "radius must be finite"),
    ({"segments": 2}, ValueError, "segments must be >= 3, got 2"),
    ({"segments": 4.0}, TypeError, "segments must be an integer"),
    ({"rings": 1}, ValueError, "rings must be >= 2, got 1"),
    ({"rings": True}, TypeError, "rings must be an integer"),
])
def test_uv_sphere_names_bad_arguments(kwargs, error, message):
    with pytest.raises(error, match=message.replace("(", r"\(").replace(")", r"\)")):
        pt.uv_sphere(**kwargs)
