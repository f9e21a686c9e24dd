"""Shadow rays in packets (issue 15): a tile's occlusion rays toward each light are traced
together (layout="bvh2", the default) and give the image that single rays give
(layout="cwbvh", whose camera rays hit the same triangles), bit for bit."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import phongtrace as pt
from conftest import SPOT, icosphere, quad


def shadowed(instances: bool) -> tuple[pt.Scene, pt.Camera]:
    """Spheres over a floor under a point, a spot and a directional light that all cast; with
    ``instances`` one sphere mesh is shared by several instances (the BVH over instances)."""
    scene = pt.Scene()
    scene.add_mesh(quad(4.0), pt.Material(diffuse=(0.7, 0.7, 0.7)),
                   transform=np.array([[1, 0, 0, 0], [0, 0, 1, -1], [0, -1, 0, 0], [0, 0, 0, 1.0]]))
    sphere = icosphere(3)
    for i, x in enumerate((-1.2, 0.0, 1.2)):
        t = np.eye(4)
        t[:3, 3] = (x, -0.4 + 0.3 * i, 0.2 * i)
        mesh = sphere if instances else pt.Mesh(sphere.vertices.copy(), sphere.faces.copy(), sphere.normals)
        scene.add_mesh(mesh, pt.Material(diffuse=(0.8, 0.4, 0.2), specular=0.3, shininess=30),
                       transform=t @ np.diag([0.5, 0.5, 0.5, 1.0]))
    scene.add_light(pt.AmbientLight(0.05))
    scene.add_light(pt.PointLight(position=(1.5, 2.5, 2.0), intensity=0.8, cast_shadows=True))
    scene.add_light(pt.SpotLight(position=(-2.0, 3.0, 1.0), direction=(0.5, -1.0, -0.3), cutoff=35, exponent=4,
                                 intensity=0.7, cast_shadows=True))
    scene.add_light(pt.DirectionalLight(direction=(0.3, -1.0, -0.4), intensity=0.5, cast_shadows=True))
    camera = pt.Camera(eye=(0.5, 1.5, 5.0), target=(0.0, -0.5, 0.0), fov=45, width=96, height=72)
    return scene, camera


@pytest.mark.parametrize("instances", [False, True], ids=["flat", "instanced"])
@pytest.mark.parametrize("spp", [1, 4])
def test_shadow_packets_give_the_single_ray_image_bit_for_bit(instances, spp):
    scene, camera = shadowed(instances)
    packets = pt.render(scene, camera, spp=spp, outputs=["color", "alpha"])
    single = pt.render(scene, camera, spp=spp, outputs=["color", "alpha"], layout="cwbvh")
    np.testing.assert_array_equal(packets.color, single.color)
    assert packets.stats["shadow_rays"] == single.stats["shadow_rays"] > 0
    # Shadows are there: the floor under the spheres is darker than with no light casting.
    scene.lights = [dataclasses.replace(light, cast_shadows=False) if hasattr(light, "cast_shadows") else light
                    for light in scene.lights]
    lit = pt.render(scene, camera, spp=spp)
    assert (packets.color < lit.color - 0.05).any()


def test_shadow_packets_on_a_real_mesh_with_adaptive_sampling():
    scene = pt.Scene()
    (cow, material), *_ = pt.load_obj(SPOT)
    scene.add_mesh(cow, material)
    scene.add_mesh(quad(3.0), pt.Material(), transform=np.array(
        [[1, 0, 0, 0], [0, 0, 1, -0.74], [0, -1, 0, 0], [0, 0, 0, 1.0]]))
    scene.add_light(pt.PointLight(position=(1.0, 2.0, 1.5), cast_shadows=True))
    scene.add_light(pt.DirectionalLight(direction=(-0.4, -1.0, -0.2), intensity=0.5, cast_shadows=True))
    camera = pt.Camera(eye=(2.0, 1.0, 2.6), target=(0.0, 0.0, 0.0), fov=40, width=80, height=60)
    kw = {"spp": 8, "tolerance": 0.02}
    np.testing.assert_array_equal(pt.render(scene, camera, **kw).color,
                                  pt.render(scene, camera, layout="cwbvh", **kw).color)
