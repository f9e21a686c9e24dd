"""The README's "Coming from OpenCV, OpenGL, PyTorch3D, pyrender, Mitsuba" conversions, checked
against NumPy transcriptions of the peers' own code (PyTorch3D and pyrender cannot be installed
here): each ``_p3d_*`` / ``_pyrender_*`` function below is the named function of that library,
line for line, with the file it comes from. Open3D and OpenCV are checked in tests/test_cameras.py.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import phongtrace as pt
from conftest import quad

CV_POSE = pt.Camera((0.8, -0.6, 4.0), (0.1, 0.2, 0.0)).world_from_camera  # an OpenCV world_from_camera
XY_FLIP = np.array([-1.0, -1.0, 1.0])  # PyTorch3D's and Mitsuba's camera axes (left, up, forward) vs OpenCV's
K_OFF = np.array([[70.0, 0.0, 21.3], [0.0, 55.0, 12.8], [0.0, 0.0, 1.0]])


def pose_from_pytorch3d(R: np.ndarray, T: np.ndarray) -> np.ndarray:
    """The README's conversion: PyTorch3D's ``R, T`` (``X_cam = X_world @ R + T``) -> our OpenCV pose."""
    pose = np.eye(4)
    pose[:3, :3] = R * XY_FLIP
    pose[:3, 3] = -R @ T
    return pose


def _p3d_look_at_view_transform(eye, at, up):
    """pytorch3d/renderer/cameras.py ``look_at_rotation`` and ``look_at_view_transform`` (one camera)."""
    z = (np.subtract(at, eye)) / np.linalg.norm(np.subtract(at, eye))
    x = np.cross(up, z)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    R = np.stack([x, y, z], axis=0).T
    T = -R.T @ np.asarray(eye, float)
    return R, T


def _p3d_cameras_from_opencv_projection(R, tvec, K, height, width):
    """pytorch3d/renderer/camera_conversions.py ``_cameras_from_opencv_projection`` (one camera):
    R, T, focal length and principal point in PyTorch3D's NDC."""
    scale = min(width, height) / 2.0
    c0 = np.array([width, height]) / 2.0
    focal = np.array([K[0, 0], K[1, 1]]) / scale
    p0 = -(K[:2, 2] - c0) / scale
    R_p3d = R.T.copy()
    T_p3d = tvec.copy()
    R_p3d[:, :2] *= -1
    T_p3d[:2] *= -1
    return R_p3d, T_p3d, focal, p0


def _p3d_pix_to_non_square_ndc(i, s1, s2):
    """pytorch3d/csrc/rasterize_points/rasterization_utils.h ``PixToNonSquareNdc``."""
    ndc_range = 2.0 * s1 / s2 if s1 > s2 else 2.0
    offset = ndc_range / 2.0
    return -offset + (ndc_range * i + offset) / s1


def _p3d_pixel_rays(width, height, focal, p0, R, T):
    """World directions of the rasteriser's pixel centres (rasterize_meshes_cpu.cpp: column xi
    samples ``PixToNonSquareNdc(W - 1 - xi, W, H)``, row yi ``PixToNonSquareNdc(H - 1 - yi, H, W)``)
    through ``PerspectiveCameras`` in NDC (``_get_sfm_calibration_matrix``: ``x_ndc = fx X/Z + px``)."""
    xi, yi = np.meshgrid(np.arange(width), np.arange(height))
    x_ndc = _p3d_pix_to_non_square_ndc(width - 1 - xi, width, height)
    y_ndc = _p3d_pix_to_non_square_ndc(height - 1 - yi, height, width)
    d_cam = np.stack([(x_ndc - p0[0]) / focal[0], (y_ndc - p0[1]) / focal[1], np.ones_like(x_ndc)], -1)
    d = d_cam @ R.T  # row vectors: X_cam = X_world @ R + T, so a direction's world form is d_cam @ R^T
    return d / np.linalg.norm(d, axis=-1, keepdims=True)


def test_pytorch3d_look_at_pose_is_our_look_at_pose():
    eye, at, up = (1.0, 2.0, 5.0), (0.2, 0.1, -0.3), (0.1, 1.0, 0.0)
    R, T = _p3d_look_at_view_transform(eye, at, up)
    np.testing.assert_allclose(pose_from_pytorch3d(R, T), pt.Camera(eye, at, up).world_from_camera, atol=1e-12)


@pytest.mark.parametrize("width, height", [(43, 27), (27, 43)])
def test_pytorch3d_cameras_from_opencv_projection_is_half_a_pixel_from_opencv(width, height):
    cam = pt.Camera.from_intrinsics(K_OFF, width, height, pose=CV_POSE)
    w2c = cam.camera_from_world
    R, T, focal, p0 = _p3d_cameras_from_opencv_projection(w2c[:3, :3], w2c[:3, 3], K_OFF, height, width)
    np.testing.assert_allclose(pose_from_pytorch3d(R, T), cam.world_from_camera, atol=1e-12)
    # Its rasteriser samples pixel (i, j) at K's (j + 0.5, i + 0.5): our K with cx, cy - 0.5.
    shifted = pt.Camera.from_intrinsics(K_OFF - [[0, 0, 0.5], [0, 0, 0.5], [0, 0, 0]], width, height,
                                        pose=cam.world_from_camera)
    want = _p3d_pixel_rays(width, height, focal, p0, R, T)
    np.testing.assert_allclose(shifted.ray_directions(), want, atol=1e-12)
    assert np.abs(cam.ray_directions() - want).max() > 1e-3


@pytest.mark.parametrize("width, height", [(64, 48), (48, 64)])
def test_pytorch3d_fov_spans_the_shorter_side(width, height):
    fov = 60.0  # FoVPerspectiveCameras: degrees, aspect_ratio 1: x_ndc = X / (Z tan(fov/2)), y alike
    t = math.tan(math.radians(fov) / 2)
    R, T = _p3d_look_at_view_transform((0.5, 0.3, 3.0), (0, 0, 0), (0, 1, 0))
    want = _p3d_pixel_rays(width, height, np.array([1 / t, 1 / t]), np.zeros(2), R, T)
    fov_y = math.degrees(2 * math.atan(t * height / min(width, height)))
    ours = pt.Camera((0.5, 0.3, 3.0), (0, 0, 0), (0, 1, 0), fov_y, width, height)
    np.testing.assert_allclose(ours.ray_directions(), want, atol=1e-12)


def _pyrender_window(K_pyrender, width, height, points_gl):
    """pyrender/camera.py ``IntrinsicsCamera.get_projection_matrix`` (zfar None), then OpenGL's
    viewport (pixel centres at +0.5, rows from the bottom) and pyrender's ``np.flip(axis=0)``:
    (column, row from the top) coordinates whose pixel centres are at ``j + 0.5, i + 0.5``."""
    fx, fy, cx, cy = K_pyrender[0, 0], K_pyrender[1, 1], K_pyrender[0, 2], K_pyrender[1, 2]
    P = np.zeros((4, 4))
    P[0, 0], P[1, 1] = 2 * fx / width, 2 * fy / height
    P[0, 2], P[1, 2] = 1 - 2 * cx / width, 2 * cy / height - 1
    P[3, 2], P[2, 2], P[2, 3] = -1.0, -1.0, -2 * 0.05
    clip = np.c_[points_gl, np.ones(len(points_gl))] @ P.T
    ndc = clip[:, :2] / clip[:, 3:]
    x_w, y_w = (ndc[:, 0] + 1) / 2 * width, (ndc[:, 1] + 1) / 2 * height
    return np.stack([x_w, height - y_w], axis=1)


def test_pyrender_intrinsics_camera_is_k_plus_half_a_pixel_with_cy_from_the_top():
    width, height = 43, 27
    gl_pose = CV_POSE @ np.diag([1.0, -1.0, -1.0, 1.0])
    cam = pt.Camera.from_intrinsics(K_OFF, width, height, pose=gl_pose, convention="opengl")
    points = np.random.default_rng(1).uniform(-0.5, 0.5, (20, 3))
    points_gl = (np.c_[points, np.ones(20)] @ cam.camera_from_world.T)[:, :3]  # pyrender's camera frame
    window = _pyrender_window(K_OFF + [[0, 0, 0.5], [0, 0, 0.5], [0, 0, 0]], width, height, points_gl)
    np.testing.assert_allclose(window - 0.5, cam.project(points), atol=1e-9)


def test_pyrender_perspective_camera_yfov_is_our_fov():
    # PerspectiveCamera(yfov): P[0,0] = 1/(aspect tan(yfov/2)), P[1,1] = 1/tan(yfov/2), centred: K's
    # pixel matrix is fx = fy = (H/2)/tan(yfov/2) with the centre at W/2, H/2 (+0.5 convention).
    width, height, yfov = 64, 48, math.radians(40.0)
    f = height / 2 / math.tan(yfov / 2)
    k_pyrender = np.array([[f, 0, width / 2], [0, f, height / 2], [0, 0, 1]])
    np.testing.assert_allclose(pt.Camera(fov=math.degrees(yfov), width=width, height=height).K,
                               k_pyrender - [[0, 0, 0.5], [0, 0, 0.5], [0, 0, 0]], atol=1e-12)


def test_pyrender_lights_in_our_units():
    # mesh.frag's Lambert part for a point light of I candela: c_diff / pi * N.L * I / d^2 (its
    # (1 - F) Fresnel factor and GGX lobe aside); ours with intensity I / pi, attenuation (0, 0, 1).
    base, metallic, candela, position = np.array([0.8, 0.5, 0.2]), 0.2, 30.0, np.array([0.5, 0.7, 2.0])
    c_diff = base * (1 - 0.04) * (1 - metallic)
    scene = pt.Scene()
    scene.add_mesh(quad(2.0), pt.Material(ambient=0, diffuse=c_diff, specular=0))
    scene.add_light(pt.PointLight(position=position, intensity=candela / math.pi, attenuation=(0, 0, 1)))
    scene.add_light(pt.DirectionalLight(direction=(0.3, 0.2, -1.0), intensity=2.0 / math.pi))  # 2 lux
    frame = pt.render(scene, pt.Camera((0, 0, 3), (0, 0, 0), fov=50, width=32, height=24),
                      outputs=["color", "position"], precision="f64")
    to_light = position - frame.position
    d2 = (to_light**2).sum(-1)
    sun = -np.array([0.3, 0.2, -1.0]) / np.linalg.norm([0.3, 0.2, -1.0])
    want = c_diff / math.pi * ((to_light[..., 2] / np.sqrt(d2) * candela / d2)[..., None] + sun[2] * 2.0)
    np.testing.assert_allclose(frame.color, want, rtol=1e-9)
