"""The effect plan and the optional effects: shadows, mirror reflection, per-term outputs."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import phongtrace as pt
import reference
from conftest import icosphere, quad, shared_scene

AMB = pt.AmbientLight(0.2)


def test_no_secondary_rays_without_shadows_or_mirrors():
    scene, camera = pt.default_scene(64, 48)
    # The default scene's key light casts a shadow: without it, nothing traces a secondary ray.
    scene.lights = [dataclasses.replace(light, cast_shadows=False) if hasattr(light, "cast_shadows") else light
                    for light in scene.lights]
    f = pt.render(scene, camera)
    assert f.stats["shadow_rays"] == 0 and f.stats["reflection_rays"] == 0
    assert f.stats["camera_rays"] == 64 * 48 and f.stats["rays"] == 64 * 48
    assert "shadows" not in f.stats["effects"] and "reflections" not in f.stats["effects"]
    assert {"specular", "spot lights", "point lights", "directional lights", "smooth normals"} <= set(
        f.stats["effects"])


def test_explain_says_what_is_off_and_why():
    scene = pt.Scene()
    scene.add_mesh(quad(), pt.Material(specular=0.0))
    scene.add_light(pt.DirectionalLight((0, 0, -1)))
    info = {name: (on, why) for name, on, why in pt.explain(scene, pt.Camera(width=4, height=4))}
    assert info["spot lights"] == (False, "the scene has 0 spot lights (cone test)")
    assert info["specular"][0] is False and "0 of 1 materials" in info["specular"][1]
    assert info["shadows"] == (False, "0 of 1 lights cast shadows")
    assert info["directional lights"][0] is True
    assert info["smooth normals"][0] is False


def blocker_scene(shadows: bool) -> pt.Scene:
    scene = pt.Scene()
    scene.add_mesh(quad(4.0), pt.Material(ambient=0.3, diffuse=0.6, specular=0.2, shininess=10))
    m = np.eye(4)
    m[2, 3] = 1.0
    scene.add_mesh(quad(0.5), pt.Material(diffuse=0.5), transform=m)  # blocker, 1 above the floor
    scene.add_light(AMB)
    scene.add_light(pt.PointLight((0.2, 0.1, 3.0), intensity=1.5, attenuation=(1, 0, 0.05), cast_shadows=shadows))
    scene.add_light(pt.DirectionalLight((0.3, 0.2, -1.0), intensity=0.4))  # never shadowed
    return scene


def test_point_light_umbra_matches_float64_occlusion():
    camera = pt.Camera(eye=(0.0, -3.0, 6.0), target=(0.0, 0.0, 0.0), fov=50, width=120, height=90)
    lit_scene, shadowed_scene = blocker_scene(False), blocker_scene(True)
    outputs = ["color", "depth", "instance_id"]
    lit = pt.render(lit_scene, camera, outputs=outputs)
    got = pt.render(shadowed_scene, camera, outputs=outputs)
    assert got.stats["shadow_rays"] > 0
    # Independent float64 test: does the segment from the floor point to the light cross the
    # blocker square |x|, |y| <= 0.5 at z = 1?
    ref = reference.render(shadowed_scene, camera)
    floor = (ref["instance_id"] == 0) & (got.instance_id == 0)
    d = camera.ray_directions()
    x = np.array(camera.eye) + ref["depth"][..., None] * d
    light = np.array([0.2, 0.1, 3.0])
    with np.errstate(invalid="ignore", divide="ignore"):  # misses have infinite depth
        s = (1.0 - x[..., 2]) / (light[2] - x[..., 2])
    cross = x + s[..., None] * (light - x)
    inside = np.maximum(np.abs(cross[..., 0]), np.abs(cross[..., 1]))
    umbra = floor & (inside < 0.5 - 1e-4)
    clear = floor & (inside > 0.5 + 1e-4)
    assert umbra.sum() > 200 and clear.sum() > 2000
    # In the umbra: exactly the ambient and the directional light's terms.
    no_point = pt.Scene()
    no_point.add_mesh(quad(4.0), shadowed_scene.instances[0][1])
    no_point.add_light(AMB)
    no_point.add_light(pt.DirectionalLight((0.3, 0.2, -1.0), intensity=0.4))
    want_umbra = reference.render(no_point, camera)["color"]
    np.testing.assert_allclose(got.color[umbra], want_umbra[umbra], rtol=1e-4, atol=1e-6)
    # Outside it the point light is there in full: same as without shadows.
    np.testing.assert_allclose(got.color[clear], lit.color[clear], rtol=1e-6)
    np.testing.assert_allclose(got.color[clear], ref["color"][clear], rtol=1e-4, atol=1e-6)


@pytest.mark.parametrize("shift", [0.0, 1e5])
@pytest.mark.parametrize("smooth", [False, True])
def test_lit_convex_sphere_has_no_shadow_acne(shift, smooth):
    mesh = icosphere(4 if smooth else 3)
    if not smooth:
        mesh = pt.Mesh(mesh.vertices, mesh.faces)
    m = np.eye(4)
    m[:3, 3] = shift
    point = np.array([2.0, 1.5, 2.5]) + shift
    camera = pt.Camera(eye=np.array([0.5, 0.3, 3.5]) + shift, target=np.full(3, shift), width=96, height=96)
    scene = pt.Scene()
    scene.add_mesh(mesh, pt.Material(diffuse=0.8, specular=0.3), transform=m)
    scene.add_light(pt.DirectionalLight((-0.4, -0.5, -1.0), intensity=1.0, cast_shadows=True))
    scene.add_light(pt.PointLight(point, intensity=1.0, cast_shadows=True))
    f = pt.render(scene, camera, outputs=["normal", "depth", "light:0", "light:1"])
    assert f.stats["shadow_rays"] > 0
    x = np.array(camera.eye) + f.depth[..., None].astype(np.float64) * camera.ray_directions()
    to_point = point - x
    with np.errstate(invalid="ignore"):  # misses have infinite depth
        to_point /= np.linalg.norm(to_point, axis=-1, keepdims=True)
    to_sun = np.array([0.4, 0.5, 1.0]) / np.linalg.norm([0.4, 0.5, 1.0])
    for index, to_light in ((0, to_sun), (1, to_point)):
        lit = np.sum(f.normal * to_light, axis=-1) > 0.05
        acne = lit & (f[f"light:{index}"].sum(-1) == 0)
        assert lit.sum() > 1000
        assert acne.sum() == 0, f"light {index}: {acne.sum()} self-shadowed pixels"


def segment_hits(origin: np.ndarray, direction: np.ndarray, tris: np.ndarray) -> tuple[bool, bool]:
    """Float64 Moller-Trumbore of one ray against all triangles at once: (hit anything,
    hit only within 1e-6 of an edge) - the second marks a call too close to make."""
    a, b, c = tris[:, 0], tris[:, 1], tris[:, 2]
    e1, e2 = b - a, c - a
    p = np.cross(direction, e2)
    det = np.einsum("ij,ij->i", p, e1)
    ok = np.abs(det) > 1e-300
    inv = np.where(ok, 1 / np.where(ok, det, 1), 0)
    t_vec = origin - a
    u = np.einsum("ij,ij->i", p, t_vec) * inv
    q = np.cross(t_vec, e1)
    v = (q @ direction) * inv
    t = np.einsum("ij,ij->i", q, e2) * inv
    hit = ok & (u >= 0) & (v >= 0) & (u + v <= 1) & (t > 0)
    if not hit.any():
        return False, False
    margin = np.minimum(np.minimum(u, v), 1 - u - v)[hit]
    return True, bool(np.all(margin < 1e-6))


def test_bunny_shadows_agree_with_float64_occlusion():
    (bunny, _), = pt.load_obj(shared_scene("stanford-bunny.obj"))
    light_dir = np.array([-0.5, -1.0, -0.6])
    scene = pt.Scene()
    m = np.diag([10.0, 10.0, 10.0, 1.0])
    scene.add_mesh(bunny, pt.Material(diffuse=0.8, specular=0.0), transform=m)
    scene.add_light(pt.DirectionalLight(light_dir, intensity=1.0, cast_shadows=True))
    camera = pt.Camera(eye=(0.0, 1.0, 3.4), target=(0.0, 0.75, 0.0), fov=35, width=160, height=120)
    f = pt.render(scene, camera, outputs=["light:0", "depth", "instance_id", "normal"])
    hit = np.argwhere(f.instance_id == 0)
    rng = np.random.default_rng(5)
    sample = hit[rng.choice(len(hit), size=min(2000, len(hit)), replace=False)]
    L = -light_dir / np.linalg.norm(light_dir)
    tris = reference.world_triangles(scene)[0][1]
    d = camera.ray_directions()
    mismatches = 0
    checked = 0
    for i, j in sample:
        normal = f.normal[i, j].astype(np.float64)
        if normal @ L <= 0.02:
            continue  # unlit by N.L or too close to the terminator to call
        x = np.array(camera.eye) + float(f.depth[i, j]) * d[i, j]
        origin = x + 1e-4 * normal
        blocked, borderline = segment_hits(origin, L, tris)
        if borderline:
            continue
        checked += 1
        mismatches += blocked != (f["light:0"][i, j].sum() == 0)
    assert checked > 500
    assert mismatches <= 0.005 * checked, f"{mismatches} of {checked} disagree"


def test_mirror_plane_reflects_the_object_above_it():
    kr = 0.6
    scene = pt.Scene()
    scene.background = (0.0, 0.0, 0.0)
    mirror = pt.Material(emissive=(0.1, 0.1, 0.1), ambient=0.0, diffuse=0.0, specular=0.0, reflectivity=kr)
    scene.add_mesh(quad(3.0), mirror)
    m = np.eye(4)
    m[:3, 3] = (0.0, 0.0, 1.0)
    glow = pt.Material(emissive=(0.8, 0.2, 0.1), ambient=0.0, diffuse=0.0, specular=0.0)
    scene.add_mesh(quad(0.6), glow, transform=m)
    camera = pt.Camera(eye=(0.0, -2.5, 3.0), target=(0.0, 0.5, 0.0), fov=55, width=80, height=60)
    f = pt.render(scene, camera, outputs=["color", "instance_id", "depth", "reflected"])
    assert f.stats["reflection_rays"] > 0
    # One analytic bounce in float64: mirror the camera ray at z = 0 and hit the glowing square.
    d = camera.ray_directions()
    on_mirror = f.instance_id == 0
    with np.errstate(invalid="ignore"):  # misses have infinite depth
        x = np.array(camera.eye) + f.depth[..., None].astype(np.float64) * d
        r = d * np.array([1.0, 1.0, -1.0])
        s = (1.0 - x[..., 2]) / r[..., 2]
        y = x + s[..., None] * r
    inside = np.maximum(np.abs(y[..., 0]), np.abs(y[..., 1]))
    sees = on_mirror & (s > 0) & (inside < 0.6 - 1e-3)
    misses = on_mirror & ((s <= 0) | (inside > 0.6 + 1e-3))
    assert sees.sum() > 100 and misses.sum() > 100
    want = np.broadcast_to((1 - kr) * 0.1 + kr * np.array([0.8, 0.2, 0.1]), f.color[sees].shape)
    np.testing.assert_allclose(f.color[sees], want, rtol=1e-4)
    np.testing.assert_allclose(f.color[misses], np.full(f.color[misses].shape, (1 - kr) * 0.1), rtol=1e-4)
    np.testing.assert_allclose(f["reflected"][sees], want - (1 - kr) * 0.1, rtol=1e-4)
    # max_depth=0 turns mirrors off: no reflection rays, and the local colour alone.
    f0 = pt.render(scene, camera, outputs=["color", "instance_id"], max_depth=0)
    assert f0.stats["reflection_rays"] == 0
    np.testing.assert_allclose(f0.color[f0.instance_id == 0], 0.1, rtol=1e-6)


def mirror_room(shared: bool, lit: bool) -> tuple[pt.Scene, pt.Camera]:
    """The default scene with a mirror floor, a slightly mirrored cow and a mirror wall behind it
    facing the floor at an angle, so rays bounce between mirrors; the cow twice (one mesh stored
    once, as instances) when ``shared``. Unless ``lit``, every material has only emissive and
    ambient terms (the textured cow's ambient colour varies per hit)."""
    scene, camera = pt.default_scene(96, 72)
    cow, material, t = scene.instances[0]
    unlit = {} if lit else dict(diffuse=0.0, specular=0.0, emissive=0.05)
    scene.set_material(0, dataclasses.replace(material, reflectivity=(0.2, 0.25, 0.3), **unlit))
    floor = pt.Material.preset("matte", (0.5, 0.5, 0.6), reflectivity=0.5)
    scene.set_material(1, dataclasses.replace(floor, **unlit))
    wall = np.eye(4)
    wall[:3, :3] = [[1, 0, 0], [0, 0.3, -0.95], [0, 0.95, 0.3]]
    wall[:3, 3] = (0.0, 0.6, 1.6)
    mirror_wall = pt.Material(**{"diffuse": 0.2, "specular": 0.3, "reflectivity": 0.7, **unlit})
    scene.add_mesh(quad(2.0), mirror_wall, transform=wall)
    if shared:
        moved = t.copy()
        moved[:3, 3] += (-1.2, 0.0, 0.6)
        scene.add_mesh(cow, scene.instances[0][1], transform=moved)
    point = scene.lights[2]
    scene.lights[2] = pt.PointLight(point.position, point.intensity, point.attenuation, cast_shadows=True)
    return scene, camera


@pytest.mark.parametrize("layout", ["bvh2", "cwbvh"])
@pytest.mark.parametrize("shared", [False, True])
@pytest.mark.parametrize("spp", [1, 4])
@pytest.mark.parametrize("lit", [False, True])
def test_mirror_bounces_traced_in_packets_shade_as_one_hit_at_a_time(layout, shared, spp, lit):
    # A colour-only render shades in batches and traces each bounce's mirror rays of a tile
    # together; asking for a per-term output shades one hit at a time, each mirror ray alone.
    # They trace the same rays. Unlit, the colours are the same bit for bit; lit, the lanes'
    # light sum rounds differently from the one-hit path's in the last bit (as without mirrors).
    scene, camera = mirror_room(shared, lit)
    kw = dict(spp=spp, layout=layout, max_depth=3)
    batched = pt.render(scene, camera, outputs=["color", "depth"], **kw)
    one = pt.render(scene, camera, outputs=["color", "depth", "reflected"], **kw)
    assert batched.stats["reflection_rays"] > 0.5 * camera.width * camera.height * spp
    for rays in ("reflection_rays", "shadow_rays", "camera_rays"):
        assert batched.stats[rays] == one.stats[rays], rays
    assert (one["reflected"].max(axis=-1) > 0.02).mean() > 0.3
    np.testing.assert_array_equal(batched.depth, one.depth)
    if lit:
        np.testing.assert_allclose(batched.color, one.color, rtol=2e-6, atol=1e-7)
    else:
        np.testing.assert_array_equal(batched.color.view(np.uint32), one.color.view(np.uint32))
    # Deeper bounces change the image (rays do bounce between the mirrors).
    two = pt.render(scene, camera, outputs=["color"], spp=spp, layout=layout, max_depth=2)
    assert two.stats["reflection_rays"] < batched.stats["reflection_rays"]
    assert np.abs(two.color - batched.color).max() > 1e-3


@pytest.mark.parametrize("spp", [1, 4])
@pytest.mark.parametrize("mirror", [False, True])
def test_per_term_and_per_light_outputs_sum_to_color(spp, mirror):
    scene, camera = pt.default_scene(96, 72)
    if mirror:
        scene.set_material(1, pt.Material.preset("matte", (0.5, 0.5, 0.6), reflectivity=0.4))
        scene.lights[1] = pt.DirectionalLight(scene.lights[1].direction, 0.5, cast_shadows=True)
    lights = [f"light:{i}" for i in range(len(scene.lights))]
    terms = ["emissive", "ambient", "diffuse", "specular", "reflected"]
    f = pt.render(scene, camera, spp=spp, outputs=["color", *terms, *lights])
    total = sum(f[t] for t in terms)
    np.testing.assert_allclose(total, f.color, rtol=1e-5, atol=1e-7)
    by_light = f["emissive"] + f["reflected"] + sum(f[name] for name in lights)
    np.testing.assert_allclose(by_light, f.color, rtol=1e-5, atol=1e-7)
    assert np.all(f["specular"] >= 0) and f["specular"].max() > 0.01
    # Terms that were not requested are not computed, and colour is the same either way.
    plain = pt.render(scene, camera, spp=spp)
    np.testing.assert_allclose(plain.color, f.color, rtol=1e-6, atol=1e-7)
    assert plain.terms == {}


def test_unknown_light_output_names_the_range():
    scene, camera = pt.default_scene(8, 8)
    with pytest.raises(ValueError, match="light:<index>"):
        pt.render(scene, camera, outputs=["light:9"])
