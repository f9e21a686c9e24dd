"""BVH build presets change build and trace time, never a pixel (issue: accuracy vs time)."""

from __future__ import annotations

import numpy as np
import pytest

import phongtrace as pt
from conftest import SPOT

PRESETS = ("fastest", "very_fast", "fast", "medium", "slow", "very_slow")
OUTPUTS = ["color", "depth", "normal", "instance_id", "primitive_id"]


def grid(n: int = 8) -> pt.Mesh:
    """The square [-1, 1]^2 in z = 0 cut into n x n cells of two triangles: many shared edges
    and vertices lie exactly on the axes."""
    xs = np.linspace(-1.0, 1.0, n + 1)
    x, y = np.meshgrid(xs, xs, indexing="xy")
    v = np.stack([x, y, np.zeros_like(x)], -1).reshape(-1, 3)
    faces = []
    for i in range(n):
        for j in range(n):
            a = i * (n + 1) + j
            faces += [[a, a + 1, a + n + 2], [a, a + n + 2, a + n + 1]]
    return pt.Mesh(v, np.array(faces))


def render_with(preset: str, build, camera: pt.Camera, **kw) -> pt.Frame:
    scene = build()
    scene.bvh = preset
    return pt.render(scene, camera, outputs=OUTPUTS, **kw)


def grid_scene() -> pt.Scene:
    scene = pt.Scene()
    scene.add_mesh(grid(), pt.Material(diffuse=0.8, specular=0.3))
    # Rotated copies share the axes' edges at other angles; a mirrored one flips the winding.
    for turn, flip in ((0.3, 1.0), (1.1, -1.0)):
        c, s = np.cos(turn), np.sin(turn)
        m = np.array([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, flip, 0.5 * turn], [0, 0, 0, 1.0]])
        scene.add_mesh(grid(6), pt.Material(diffuse=(0.2, 0.7, 0.3)), transform=m)
    scene.add_light(pt.AmbientLight(0.1))
    scene.add_light(pt.PointLight(position=(0.3, 0.2, 2.0), intensity=2.0, cast_shadows=True))
    return scene


def test_presets_never_change_a_pixel_where_rays_hit_shared_edges_and_vertices():
    # Odd sizes: the centre column, row and pixel rays run exactly along the axes, through the
    # grid's shared edges and its central vertex (ties between triangles at equal distance).
    camera = pt.Camera(eye=(0.0, 0.0, 3.0), target=(0.0, 0.0, 0.0), up=(0, 1, 0), fov=45, width=33, height=25)
    frames = [render_with(p, grid_scene, camera) for p in PRESETS]
    assert frames[0].primitive_id[12, 16] >= 0
    for preset, f in zip(PRESETS[1:], frames[1:]):
        for name in OUTPUTS:
            assert np.array_equal(f[name], frames[0][name]), (preset, name)


@pytest.mark.parametrize("spp", [1, 4])
def test_presets_never_change_a_pixel_on_a_real_mesh(spp):
    camera = pt.Camera(eye=(1.5, 1.0, 2.5), target=(0.0, 0.3, 0.0), fov=35, width=80, height=60)

    def build():
        scene = pt.Scene()
        for mesh, material in pt.load_obj(SPOT):
            scene.add_mesh(mesh, material)
        scene.add_light(pt.DirectionalLight((-0.4, -1.0, -0.3)))
        return scene

    frames = [render_with(p, build, camera, spp=spp) for p in PRESETS]
    for preset, f in zip(PRESETS[1:], frames[1:]):
        for name in OUTPUTS:
            assert np.array_equal(f[name], frames[0][name]), (preset, name)


@pytest.mark.parametrize("spp", [1, 4])
def test_camera_ray_layouts_give_the_same_image(spp):
    # Packets over the binary tree and single rays over the CWBVH: same hits, so same pixels.
    camera = pt.Camera(eye=(0.0, 0.0, 3.0), target=(0.0, 0.0, 0.0), up=(0, 1, 0), fov=45, width=33, height=25)
    packets = pt.render(grid_scene(), camera, spp=spp, outputs=OUTPUTS)
    single = pt.render(grid_scene(), camera, spp=spp, outputs=OUTPUTS, layout="cwbvh")
    for name in OUTPUTS:
        assert np.array_equal(single[name], packets[name]), name
    with pytest.raises(ValueError, match="layout must be one of"):
        pt.render(grid_scene(), camera, layout="bvh4")
