"""Instancing: a mesh added several times is stored once, and renders as separate copies would."""

from __future__ import annotations

import numpy as np
import pytest

import phongtrace as pt
from phongtrace.defaults import frame_camera

OUTPUTS = ["color", "depth", "normal", "instance_id", "primitive_id"]


def _placed(offset: float, size: float) -> list[np.ndarray]:
    """Plain, mirrored, non-uniformly scaled and rotated placements, `offset` from the origin."""
    def affine(linear: np.ndarray, shift: tuple[float, float, float]) -> np.ndarray:
        m = np.eye(4)
        m[:3, :3] = linear * size
        m[:3, 3] = np.array(shift) * size + offset
        return m

    c, s = np.cos(0.7), np.sin(0.7)
    return [
        affine(np.eye(3), (0.0, 0.0, 0.0)),
        affine(np.diag([-1.0, 1.0, 1.0]), (1.3, 0.0, -0.4)),
        affine(np.diag([1.4, 0.6, 0.9]), (-1.2, 0.1, 0.3)),
        affine(np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]]), (0.2, 0.3, -1.4)),
    ]


def _herd(shared: bool, offset: float, size: float) -> tuple[pt.Scene, pt.Camera]:
    """Four cows and two floor tiles; `shared`: one Mesh object per model, else a copy per
    instance (every mesh placed once: the flattened layout)."""
    base, _ = pt.default_scene(8, 8)
    (cow, _, _), (floor, _, _) = base.instances
    scene = pt.Scene()
    scene.background = (0.05, 0.05, 0.08)
    mirror = pt.Material.preset("metal", (0.9, 0.9, 0.9), reflectivity=0.6)
    # A wall behind the herd, the one mesh placed once: the layout is hybrid (a flat BVH and
    # the instances' one) and the flat triangles' numbers are remapped.
    wall = pt.Mesh([[-2.5, -1, -2.6], [2.5, -1, -2.6], [2.5, 2, -2.6], [-2.5, 2, -2.6]], [[0, 1, 2], [0, 2, 3]])
    t = np.diag([size, size, size, 1.0])
    t[:3, 3] = offset
    scene.add_mesh(wall, pt.Material.preset("matte", (0.5, 0.6, 0.5)), transform=t)
    for i, t in enumerate(_placed(offset, size)):
        mesh = cow if shared else pt.Mesh(cow.vertices, cow.faces, cow.normals)
        scene.add_mesh(mesh, mirror if i == 1 else pt.Material.preset("plastic", (0.8, 0.5, 0.3)), transform=t)
    # Two tiles side by side, the second a little lower (no coplanar overlap) and a dim mirror.
    for x, y, kr in ((-1.0, -0.75, 0.0), (1.01, -0.77, 0.3)):
        t = np.diag([size, size, size, 1.0])
        t[:3, 3] = np.array([x, y, 0.0]) * size + offset
        mesh = floor if shared else pt.Mesh(floor.vertices, floor.faces, floor.normals)
        scene.add_mesh(mesh, pt.Material.preset("matte", (0.6, 0.65, 0.7), reflectivity=kr), transform=t)
    scene.add_light(pt.AmbientLight(0.1))
    scene.add_light(pt.DirectionalLight(direction=(-0.4, -1.0, -0.3), intensity=0.6, cast_shadows=True))
    scene.add_light(pt.PointLight(position=np.array([1.0, 2.0, 2.0]) * size + offset, intensity=0.8,
                                  attenuation=(1.0, 0.0, 0.0), cast_shadows=True))
    return scene, frame_camera(scene, 96, 72)


@pytest.mark.parametrize(("offset", "size"), [(0.0, 1.0), (1e5, 1.0), (1e6, 1e-4)])
def test_shared_meshes_render_as_separate_copies(offset: float, size: float) -> None:
    shared = pt.render(*_herd(True, offset, size), outputs=OUTPUTS, max_depth=2)
    copies = pt.render(*_herd(False, offset, size), outputs=OUTPUTS, max_depth=2)
    # Stored once: the cow's and the floor's triangles, whatever the number of instances.
    assert shared.stats["triangles"] == copies.stats["triangles"] == 2 + 4 * 5856 + 2 * 2
    assert copies.stats["bvh_triangles"] == 2 + 4 * 5856 + 2 * 2
    assert shared.stats["bvh_triangles"] == 2 + 5856 + 2
    # Every instance is seen, shadows and mirror rays are traced.
    assert set(np.unique(copies.instance_id)) == {-1, 0, 1, 2, 3, 4, 5, 6}
    assert copies.stats["shadow_rays"] > 1000 and copies.stats["reflection_rays"] > 200
    assert shared.stats["shadow_rays"] == copies.stats["shadow_rays"]
    assert shared.stats["reflection_rays"] == copies.stats["reflection_rays"]
    np.testing.assert_array_equal(shared.instance_id, copies.instance_id)
    np.testing.assert_array_equal(shared.primitive_id, copies.primitive_id)
    np.testing.assert_allclose(shared.color, copies.color, rtol=0, atol=1e-5)
    np.testing.assert_allclose(shared.normal, copies.normal, rtol=0, atol=1e-5)
    hit = np.isfinite(copies.depth)
    np.testing.assert_array_equal(np.isfinite(shared.depth), hit)
    np.testing.assert_allclose(shared.depth[hit], copies.depth[hit], rtol=1e-5)


def test_a_thousand_instances_store_one_mesh() -> None:
    base, _ = pt.default_scene(8, 8)
    (cow, material, _), _ = base.instances
    scene = pt.Scene()
    for i in range(1000):
        t = np.eye(4)
        t[:3, 3] = (i % 10 * 2.0, i // 10 % 10 * 2.0, i // 100 * 2.0)
        scene.add_mesh(cow, material, transform=t)
    scene.add_light(pt.AmbientLight(0.5))
    frame = pt.render(scene, frame_camera(scene, 64, 48), outputs=["instance_id"])
    assert frame.stats["triangles"] == 1000 * 5856
    assert frame.stats["bvh_triangles"] == 5856
    # The grid is seen, many instances of it (the front faces of the cube at least).
    assert len(np.unique(frame.instance_id)) > 100


@pytest.mark.parametrize(("offset", "size"), [(0.0, 1.0), (1e6, 1e-4)])
@pytest.mark.parametrize("spp", [1, 4])
def test_packets_through_instances_give_the_single_ray_image_bit_for_bit(offset: float, size: float,
                                                                         spp: int) -> None:
    # Camera rays of a tile descend the tree over instances together (layout="bvh2", the
    # default) or one at a time (layout="cwbvh"): the same hits, so every output is the same.
    # A second copy of a cow exactly on the first makes every hit on it a tie, which the lower
    # instance must win in both.
    scene, camera = _herd(True, offset, size)
    mesh, material, t = scene.instances[2]
    scene.add_mesh(mesh, material, transform=t)
    kw = {"outputs": OUTPUTS, "max_depth": 2, "spp": spp}
    packets = pt.render(scene, camera, **kw)
    single = pt.render(scene, camera, layout="cwbvh", **kw)
    for name in OUTPUTS:
        np.testing.assert_array_equal(getattr(packets, name), getattr(single, name), err_msg=name)
    assert set(np.unique(packets.instance_id)) == {-1, 0, 1, 2, 3, 4, 5, 6}
    assert packets.stats["shadow_rays"] == single.stats["shadow_rays"] > 1000


def test_packets_through_a_thousand_instances_give_the_single_ray_image() -> None:
    base, _ = pt.default_scene(8, 8)
    (cow, material, _), _ = base.instances
    scene = pt.Scene()
    rng = np.random.default_rng(3)
    for i in range(1000):
        # Rotated and scaled copies on a jittered grid, overlapping their neighbours' boxes.
        c, s = np.cos(i * 0.37), np.sin(i * 0.37)
        t = np.diag([1.0, 1.0, 1.0, 1.0])
        t[:3, :3] = np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]]) * rng.uniform(0.8, 1.6)
        t[:3, 3] = np.array([i % 10, i // 10 % 10, i // 100]) * 1.6 + rng.uniform(-0.3, 0.3, 3)
        scene.add_mesh(cow, material, transform=t)
    scene.add_light(pt.AmbientLight(0.3))
    scene.add_light(pt.DirectionalLight(direction=(-0.3, -1.0, -0.5), intensity=0.7))
    camera = frame_camera(scene, 96, 64)
    outputs = ["color", "depth", "instance_id", "primitive_id"]
    packets = pt.render(scene, camera, outputs=outputs)
    single = pt.render(scene, camera, outputs=outputs, layout="cwbvh")
    for name in outputs:
        np.testing.assert_array_equal(getattr(packets, name), getattr(single, name), err_msg=name)
    assert len(np.unique(packets.instance_id)) > 100
