"""The dataset outputs of issue 14 that need no new camera: planar depth, world position and
coverage alpha, on every path (lanes, per-term one-hit path, f64), against closed forms."""

from __future__ import annotations

import numpy as np
import pytest

import phongtrace as pt
from conftest import quad

CAMERA = pt.Camera(eye=(0.4, -0.3, 3.0), target=(0.1, 0.0, 0.0), fov=60.0, width=40, height=30)


def scene_with(mesh: pt.Mesh) -> pt.Scene:
    scene = pt.Scene()
    scene.background = (0.2, 0.3, 0.4)
    scene.add_mesh(mesh, pt.Material())
    scene.add_light(pt.DirectionalLight(direction=(0.0, 0.0, -1.0)))
    return scene


def axis(camera: pt.Camera) -> np.ndarray:
    f = np.array(camera.target, float) - np.array(camera.eye, float)
    return f / np.linalg.norm(f)


@pytest.mark.parametrize("path", [{}, {"outputs_extra": ["diffuse"]}, {"precision": "f64"}])
def test_depth_z_is_depth_times_the_cosine_to_the_axis_and_position_is_on_the_ray(path):
    extra = path.pop("outputs_extra", [])
    scene = scene_with(quad(1.5))
    frame = pt.render(scene, CAMERA, outputs=["depth", "depth_z", "position", "color", *extra], **path)
    dirs = CAMERA.ray_directions()
    hit = np.isfinite(frame.depth)
    assert 0.2 < hit.mean() < 1.0
    cos = dirs @ axis(CAMERA)
    np.testing.assert_allclose(frame.depth_z[hit], (frame.depth * cos)[hit], rtol=1e-6)
    assert np.all(np.isinf(frame.depth_z[~hit]))
    want = np.array(CAMERA.eye) + frame.depth[..., None].astype(np.float64) * dirs
    np.testing.assert_allclose(frame.position[hit], want[hit], rtol=1e-5, atol=1e-5)
    assert np.all(np.isnan(frame.position[~hit]))
    # The quad lies in z = 0.
    np.testing.assert_allclose(frame.position[hit][:, 2], 0.0, atol=1e-5)


def test_planar_depth_of_a_plane_facing_the_camera_is_constant():
    cam = pt.Camera(eye=(0.0, 0.0, 2.0), target=(0.0, 0.0, 0.0), fov=50.0, width=24, height=18)
    frame = pt.render(scene_with(quad(3.0)), cam, outputs=["depth", "depth_z"])
    np.testing.assert_allclose(frame.depth_z, 2.0, rtol=1e-6)
    assert frame.depth.max() > 2.2  # the ray length grows toward the corners; planar depth does not


@pytest.mark.parametrize("precision", ["f32", "f64"])
def test_alpha_is_zero_or_one_at_one_sample(precision):
    frame = pt.render(scene_with(quad(1.5)), CAMERA, outputs=["alpha", "instance_id"], precision=precision)
    np.testing.assert_array_equal(frame.alpha, (frame.instance_id >= 0).astype(frame.alpha.dtype))


@pytest.mark.parametrize("kw", [{}, {"outputs_extra": ["specular"]}, {"precision": "f64"}, {"tolerance": 0.0}])
def test_alpha_along_a_straight_edge_is_the_covered_area(kw):
    # A half-plane x <= x0 seen head on: each pixel column's covered share is exact.
    extra = kw.pop("outputs_extra", [])
    n, spp = 16, 64
    cam = pt.Camera(eye=(0.0, 0.0, 1.0), target=(0.0, 0.0, 0.0), fov=90.0, width=n, height=n)
    # The image spans x in [-1, 1] at z = 0: pixel column c covers [c, c + 1] * 2 / n - 1.
    x0 = 0.3 * 2 / n - 1 + 5 * 2 / n  # 30% into column 5
    v = np.array([[-5, -5, 0], [x0, -5, 0], [x0, 5, 0], [-5, 5, 0]], dtype=float)
    scene = scene_with(pt.Mesh(v, [[0, 1, 2], [0, 2, 3]]))
    frame = pt.render(scene, cam, spp=spp, outputs=["alpha", *extra], **kw)
    np.testing.assert_array_equal(frame.alpha[:, :5], 1.0)
    np.testing.assert_array_equal(frame.alpha[:, 6:], 0.0)
    # Stratified samples: 8 x 8 per pixel, so the share is a multiple of 1/8 within one stratum.
    np.testing.assert_allclose(frame.alpha[:, 5], 0.3, atol=1 / 8)
    assert abs(frame.alpha[:, 5].mean() - 0.3) < 0.05


def test_alpha_png_and_only_what_is_asked(tmp_path):
    scene = scene_with(quad(1.5))
    frame = pt.render(scene, CAMERA, spp=4, outputs=["color", "alpha"])
    assert frame.depth_z is None and frame.position is None
    frame.save(tmp_path / "a.png", alpha=True)
    from PIL import Image

    img = Image.open(tmp_path / "a.png")
    assert img.mode == "RGBA"
    a = np.asarray(img)[..., 3]
    np.testing.assert_array_equal(a, np.round(frame.alpha * 255).astype(np.uint8))
    with pytest.raises(ValueError, match="needs the alpha output"):
        pt.render(scene, CAMERA).save(tmp_path / "b.png", alpha=True)
    alone = pt.render(scene, CAMERA, spp=4, outputs=["alpha"])
    np.testing.assert_array_equal(alone.alpha, frame.alpha)


def test_an_rgba_png_holds_the_geometrys_colour_without_the_background(tmp_path):
    # A flat emissive quad on a blue background: every covered pixel's straight colour is the
    # quad's, at the edges too (where `color` blends in the background), and EXR's RGB is
    # premultiplied (the quad's colour times alpha).
    from PIL import Image

    scene = pt.Scene()
    scene.background = (0.1, 0.2, 0.9)
    scene.add_mesh(quad(0.7), pt.Material(emissive=(0.5, 0.25, 0.05), ambient=0.0, diffuse=0.0, specular=0.0))
    frame = pt.render(scene, CAMERA, spp=16, outputs=["color", "alpha"])
    edge = (frame.alpha > 0.1) & (frame.alpha < 0.9)
    assert edge.sum() > 20
    frame.save(tmp_path / "quad.png", alpha=True)
    rgba = np.asarray(Image.open(tmp_path / "quad.png"))
    quad_srgb = pt.Frame({"stats": {}, "color": np.array([[[0.5, 0.25, 0.05]]], np.float32)}).to_srgb8()[0, 0]
    covered = frame.alpha > 0.05
    assert np.abs(rgba[covered, :3].astype(int) - quad_srgb).max() <= 1
    assert np.all(rgba[frame.alpha == 0] == 0)
    np.testing.assert_allclose(frame.premultiplied()[edge], frame.alpha[edge, None] * [0.5, 0.25, 0.05], atol=1e-6)
