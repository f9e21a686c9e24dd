"""Cameras as datasets describe them (issue 14): intrinsics K and a pose in OpenCV's or OpenGL's
axes, and orthographic cameras, in every path; checked against independent code (OpenCV's
``projectPoints``, Open3D's ``create_rays_pinhole``) and against the look-at cameras they equal."""

from __future__ import annotations

import ctypes
import pickle

import cv2
import libusb_package
import numpy as np
import pytest

import phongtrace as pt
from conftest import SPOT, quad

# Open3D's wheel links libusb-1.0, which libusb-package ships: loaded first, it satisfies the link.
ctypes.CDLL(str(libusb_package.get_library_path()), mode=ctypes.RTLD_GLOBAL)
import open3d as o3d  # noqa: E402

OUTPUTS = ["color", "depth", "depth_z", "normal", "albedo", "alpha", "instance_id"]
GL = np.diag([1.0, -1.0, -1.0, 1.0])


def rotation(axis: np.ndarray, angle: float) -> np.ndarray:
    """Rodrigues' rotation matrix about a unit ``axis``."""
    x, y, z = axis / np.linalg.norm(axis)
    k = np.array([[0, -z, y], [z, 0, -x], [-y, x, 0]])
    return np.eye(3) + np.sin(angle) * k + (1 - np.cos(angle)) * k @ k


def pose_looking_at(eye: np.ndarray, target: np.ndarray, roll: float = 0.3) -> np.ndarray:
    """An OpenCV world-from-camera pose at ``eye`` with its z axis toward ``target``, rolled."""
    z = (target - eye) / np.linalg.norm(target - eye)
    x = np.cross(z, [0.0, 1.0, 0.0])
    x /= np.linalg.norm(x)
    r = np.stack([x, np.cross(z, x), z], axis=1) @ rotation(np.array([0.0, 0.0, 1.0]), roll)
    m = np.eye(4)
    m[:3, :3], m[:3, 3] = r, eye
    return m


def backdrop_scene() -> pt.Scene:
    """A quad far bigger than any view here, in z = 0, and a lit sphere in front of it."""
    scene = pt.Scene()
    scene.add_mesh(quad(50.0), pt.Material(diffuse=(0.6, 0.6, 0.6)))
    sphere = pt.uv_sphere(0.6, 24, 12)
    scene.add_mesh(sphere, pt.Material(diffuse=(0.8, 0.3, 0.2), specular=(0.5, 0.5, 0.5), shininess=40),
                   transform=np.eye(4) + np.eye(4, k=3) * [[0], [0], [0.7], [0]])
    scene.add_light(pt.AmbientLight(intensity=0.1))
    scene.add_light(pt.PointLight(position=(2.0, 3.0, 4.0), intensity=0.9, cast_shadows=True))
    return scene


K_OFF_CENTRE = np.array([[70.0, 0.0, 21.3], [0.0, 55.0, 12.8], [0.0, 0.0, 1.0]])
POSE = pose_looking_at(np.array([0.8, -0.6, 4.0]), np.array([0.1, 0.2, 0.0]))


# --- the look-at camera a K camera equals ------------------------------------------------------


@pytest.mark.parametrize("convention", ["opencv", "opengl"])
@pytest.mark.parametrize("kw", [{}, {"spp": 4}, {"spp": 8, "tolerance": 0.01}, {"layout": "cwbvh"},
                                {"outputs": ["color", "diffuse", "light:1"]}, {"precision": "f64"}])
def test_a_k_camera_equal_to_a_look_at_camera_renders_bit_identically(convention, kw):
    scene, look = pt.default_scene(96, 72)
    pose = look.world_from_camera @ (GL if convention == "opengl" else np.eye(4))
    k = pt.Camera.from_intrinsics(look.K, 96, 72, pose=pose, convention=convention)
    np.testing.assert_array_equal(k.world_from_camera, pose)
    kw = {"outputs": OUTPUTS, **kw}
    if kw.get("precision") == "f64":
        kw["outputs"] = ["color", "depth", "depth_z", "normal"]
    a, b = pt.render(scene, look, **kw), pt.render(scene, k, **kw)
    assert a.outputs == b.outputs
    for name in a.outputs:
        np.testing.assert_array_equal(a[name], b[name], err_msg=name)


def test_a_look_at_camera_reads_back_its_k_and_pose():
    cam = pt.Camera(eye=(1.0, 2.0, 3.0), target=(0.0, 0.5, 0.0), up=(0.0, 1.0, 0.0), fov=40.0, width=64, height=48)
    f = 24 / np.tan(np.radians(20))
    np.testing.assert_allclose(cam.K, [[f, 0, 31.5], [0, f, 23.5], [0, 0, 1]], rtol=1e-15)
    pose = cam.world_from_camera
    forward = -np.array([1.0, 1.5, 3.0]) / np.linalg.norm([1.0, 1.5, 3.0])
    np.testing.assert_allclose(pose[:3, 2], forward, atol=1e-15)
    np.testing.assert_allclose(pose[:3, 3], cam.eye)
    assert pose[1, 1] < 0  # OpenCV's y axis points down the image: against world up
    np.testing.assert_allclose(pose[:3, :3].T @ pose[:3, :3], np.eye(3), atol=1e-15)
    np.testing.assert_allclose(cam.camera_from_world @ pose, np.eye(4), atol=1e-15)
    # The target projects to the image centre.
    np.testing.assert_allclose(cam.project([cam.target]), [[31.5, 23.5]], atol=1e-12)


def test_a_k_camera_from_a_look_at_k_keeps_its_description():
    look = pt.Camera(eye=(0.0, 0.0, 3.0), fov=50.0, width=40, height=30)
    k = pt.Camera.from_intrinsics(look.K, 40, 30, pose=look.world_from_camera)
    np.testing.assert_allclose(k.fov, 50.0, rtol=1e-12)
    np.testing.assert_allclose(k.target, np.array(k.eye) + look.world_from_camera[:3, 2])
    np.testing.assert_allclose(k.up, (0.0, 1.0, 0.0), atol=1e-15)
    assert "from_intrinsics" in repr(k) and "fx=" in repr(k)


# --- independent code ----------------------------------------------------------------------------


@pytest.mark.parametrize("convention", ["opencv", "opengl"])
def test_ray_directions_equal_open3d_create_rays_pinhole(convention):
    width, height = 43, 27
    pose = POSE @ (GL if convention == "opengl" else np.eye(4))
    cam = pt.Camera.from_intrinsics(K_OFF_CENTRE, width, height, pose=pose, convention=convention)
    # Open3D puts pixel centres at (j + 0.5, i + 0.5) of its K: the same rays need cx, cy + 0.5.
    k_o3d = K_OFF_CENTRE + [[0, 0, 0.5], [0, 0, 0.5], [0, 0, 0]]
    # Its extrinsic is OpenCV's camera_from_world: ours, flipped back from OpenGL's axes.
    extrinsic = (GL if convention == "opengl" else np.eye(4)) @ cam.camera_from_world
    np.testing.assert_allclose(extrinsic, np.linalg.inv(POSE), atol=1e-12)
    rays = o3d.t.geometry.RaycastingScene.create_rays_pinhole(
        o3d.core.Tensor(k_o3d), o3d.core.Tensor(extrinsic), width, height).numpy()
    np.testing.assert_allclose(rays[..., :3], np.broadcast_to(POSE[:3, 3], (height, width, 3)), atol=1e-12)
    want = rays[..., 3:] / np.linalg.norm(rays[..., 3:], axis=-1, keepdims=True)
    np.testing.assert_allclose(cam.ray_directions(), want, atol=1e-6)
    # The renderer's own rays: f64 hit positions on the backdrop, seen from the eye.
    frame = pt.render(backdrop_scene(), cam, outputs=["position"], precision="f64")
    seen = frame.position - POSE[:3, 3]
    assert np.isfinite(seen).all()
    np.testing.assert_allclose(seen / np.linalg.norm(seen, axis=-1, keepdims=True), want, atol=1e-6)


@pytest.mark.parametrize("convention", ["opencv", "opengl"])
def test_project_equals_cv2_project_points(convention):
    cam = pt.Camera.from_intrinsics(K_OFF_CENTRE, 43, 27, pose=POSE @ (GL if convention == "opengl" else np.eye(4)),
                                    convention=convention)
    # The Spot cow's vertices, placed in front of the camera.
    mesh = pt.load_obj(SPOT)[0][0]
    points = mesh.vertices.astype(np.float64) * 0.8 + [0.1, 0.2, 0.0]
    assert np.all(np.linalg.inv(POSE)[2, :3] @ points.T + np.linalg.inv(POSE)[2, 3] > 0.5)
    extrinsic = np.linalg.inv(POSE)  # OpenCV's camera_from_world
    rvec, _ = cv2.Rodrigues(extrinsic[:3, :3])
    want, _ = cv2.projectPoints(points, rvec, extrinsic[:3, 3], K_OFF_CENTRE, None)
    np.testing.assert_allclose(cam.project(points), want[:, 0, :], atol=1e-6)


def test_projected_hit_points_land_on_their_pixel_centres():
    cam = pt.Camera.from_intrinsics(K_OFF_CENTRE, 43, 27, pose=POSE)
    frame = pt.render(backdrop_scene(), cam, outputs=["position"], precision="f64")
    uv = cam.project(frame.position.reshape(-1, 3)).reshape(27, 43, 2)
    j, i = np.meshgrid(np.arange(43), np.arange(27))
    np.testing.assert_allclose(uv[..., 0], j, atol=1e-6)
    np.testing.assert_allclose(uv[..., 1], i, atol=1e-6)


@pytest.mark.parametrize("precision", ["f32", "f64"])
def test_depth_z_is_depth_times_the_cosine_to_the_axis_for_an_off_centre_k(precision):
    cam = pt.Camera.from_intrinsics(K_OFF_CENTRE, 43, 27, pose=POSE)
    frame = pt.render(backdrop_scene(), cam, outputs=["depth", "depth_z"], precision=precision)
    cos = cam.ray_directions() @ POSE[:3, 2]
    np.testing.assert_allclose(frame.depth_z, frame.depth * cos, rtol=1e-6)


def test_back_projected_planar_depth_is_flat():
    # A wall facing the camera: depth_z is one number, and K^-1 [u, v, 1] depth_z lies on the wall.
    cam = pt.Camera.from_intrinsics(K_OFF_CENTRE, 43, 27, pose=pose_looking_at(np.array([0.0, 0.0, 3.0]),
                                                                              np.zeros(3), roll=0.0))
    scene = pt.Scene()
    scene.add_mesh(quad(50.0))
    frame = pt.render(scene, cam, outputs=["depth_z"])
    np.testing.assert_allclose(frame.depth_z, 3.0, rtol=1e-6)


def test_normal_camera_is_the_normal_in_the_cameras_axes():
    for convention, flip in (("opencv", np.eye(4)), ("opengl", GL)):
        cam = pt.Camera.from_intrinsics(K_OFF_CENTRE, 43, 27, pose=POSE @ flip, convention=convention)
        frame = pt.render(backdrop_scene(), cam, outputs=["normal", "normal_camera"])
        want = frame.normal.astype(np.float64) @ (POSE @ flip)[:3, :3]
        np.testing.assert_allclose(frame.normal_camera, want, atol=1e-6)
        # The backdrop faces the camera: -z (OpenCV) or +z (OpenGL) in the camera frame.
        sign = -1 if convention == "opencv" else 1
        assert (np.sign(frame.normal_camera[0, 0, 2]) == sign) and frame.normal_camera.dtype == np.float32
    alone = pt.render(backdrop_scene(), cam, outputs=["normal_camera"])
    assert alone.normal is None and alone.outputs == ["normal_camera"]


# --- orthographic ---------------------------------------------------------------------------------


def test_orthographic_rays_are_parallel_and_start_on_the_eye_plane():
    cam = pt.OrthographicCamera(eye=(0.3, 0.2, 5.0), target=(0.3, 0.2, 0.0), up=(0.0, 1.0, 0.0), view_height=3.0,
                                width=30, height=20)
    frame = pt.render(backdrop_scene(), cam, outputs=["depth", "depth_z", "position"], precision="f64")
    origins = frame.position + frame.depth[..., None] * np.array([0.0, 0.0, 1.0])
    np.testing.assert_allclose(origins, cam.ray_origins(), atol=1e-12)
    np.testing.assert_allclose(origins[..., 2], 5.0, atol=1e-12)
    # Pixel (row i, column j) is centred 0.15 (j - 14.5) right and 0.15 (9.5 - i) up of the eye.
    np.testing.assert_allclose(origins[0, 0, :2], [0.3 - 0.15 * 14.5, 0.2 + 0.15 * 9.5], atol=1e-12)
    np.testing.assert_array_equal(frame.depth, frame.depth_z)
    uv = cam.project(frame.position.reshape(-1, 3)).reshape(20, 30, 2)
    np.testing.assert_allclose(uv[0, 0], [0.0, 0.0], atol=1e-9)
    np.testing.assert_allclose(uv[19, 29], [29.0, 19.0], atol=1e-9)


def test_orthographic_f32_matches_f64_with_shadows_and_mirrors():
    scene = backdrop_scene()
    scene.set_material(1, pt.Material(diffuse=(0.2, 0.2, 0.2), reflectivity=(0.5, 0.5, 0.5)))
    cam = pt.OrthographicCamera(eye=(1.0, 1.5, 4.0), target=(0.0, 0.0, 0.5), view_height=2.5, width=48, height=36)
    a = pt.render(scene, cam, outputs=["color", "depth"], max_depth=2)
    b = pt.render(scene, cam, outputs=["color", "depth"], max_depth=2, precision="f64")
    assert a.stats["shadow_rays"] > 0 and a.stats["reflection_rays"] > 0
    hit = np.isfinite(b.depth)
    np.testing.assert_allclose(a.depth[hit], b.depth[hit], rtol=1e-5)
    assert np.mean(np.abs(a.color - b.color) > 1e-3) < 0.01  # only where f32 rounding flips a hit


@pytest.mark.parametrize("centre", [(0.03, -0.05), (0.61, 0.43), (-0.97, 0.0)])
def test_orthographic_tiles_that_see_nothing_are_skipped_but_edges_are_not(centre):
    # A small quad in a wide view, so most tiles see nothing and are skipped by the prism test:
    # the pixels whose centre ray hits are exactly those whose centre lies inside the quad.
    scene = pt.Scene()
    scene.add_mesh(quad(0.2))
    cam = pt.OrthographicCamera(eye=(*centre, 1.0), target=(*centre, 0.0), view_height=2.0, width=200, height=160)
    frame = pt.render(scene, cam, outputs=["instance_id"])
    s = 2.0 / 160
    x = centre[0] + (np.arange(200) + 0.5 - 100) * s
    y = centre[1] + (80 - np.arange(160) - 0.5) * s
    inside = (np.abs(x)[None, :] < 0.2) & (np.abs(y)[:, None] < 0.2)
    assert inside.sum() > 0
    np.testing.assert_array_equal(frame.instance_id >= 0, inside)


def test_orthographic_k_and_project_describe_the_view():
    cam = pt.OrthographicCamera(eye=(0.0, 0.0, 2.0), target=(0.0, 0.0, 0.0), view_height=4.0, width=40, height=20)
    np.testing.assert_allclose(cam.K, [[5.0, 0, 19.5], [0, 5.0, 9.5], [0, 0, 1]])
    np.testing.assert_allclose(cam.project([[1.0, 1.0, 0.0], [0.0, 0.0, -7.0]]), [[24.5, 4.5], [19.5, 9.5]])
    assert np.isnan(cam.project([[0.0, 0.0, 3.0]])).all()  # behind the eye plane


# --- every path: batches, pickling, scene files, copies ------------------------------------------


CAMERAS = [
    pt.Camera.from_intrinsics(K_OFF_CENTRE, 43, 27, pose=POSE),
    pt.Camera.from_intrinsics(K_OFF_CENTRE, 43, 27, pose=POSE @ GL, convention="opengl"),
    pt.OrthographicCamera(eye=(1.0, 1.5, 4.0), target=(0.0, 0.0, 0.5), view_height=2.5, width=40, height=30),
]


@pytest.mark.parametrize("camera", CAMERAS, ids=["K-opencv", "K-opengl", "orthographic"])
def test_render_many_pickling_and_scene_files_keep_the_camera(camera, tmp_path):
    scene = backdrop_scene()
    want = pt.render(scene, camera, outputs=["color", "depth"])
    (many,) = pt.render_many(scene, [camera], outputs=["color", "depth"], progress=False)
    np.testing.assert_array_equal(many.color, want.color)
    copy = pickle.loads(pickle.dumps(camera))
    assert copy == camera and type(copy) is type(camera)
    np.testing.assert_array_equal(pt.render(scene, copy).color, want.color)
    path = tmp_path / "scene.json"
    pt.save_scene(path, scene, camera)
    loaded = pt.load_scene(path)
    assert loaded.camera == camera
    np.testing.assert_array_equal(pt.render(loaded.scene, loaded.camera).color, want.color)
    assert pt.scenefile.load_camera(path) == camera


def test_render_many_on_dask_workers_keeps_a_k_camera():
    import distributed

    scene = backdrop_scene()
    with distributed.Client(processes=False, n_workers=1, threads_per_worker=1, dashboard_address=None) as client:
        (frame,) = pt.render_many(scene, CAMERAS[:1], client=client, progress=False)
    np.testing.assert_array_equal(frame.color, pt.render(scene, CAMERAS[0]).color)


def test_a_translated_k_camera_renders_the_translated_scene_alike():
    from phongtrace.accuracy import translated

    scene = backdrop_scene()
    moved_scene, moved = translated(scene, CAMERAS[0], 100.0)
    np.testing.assert_allclose(moved.world_from_camera[:3, 3], POSE[:3, 3] + 100.0)
    np.testing.assert_array_equal(moved.world_from_camera[:3, :3], POSE[:3, :3])
    a, b = pt.render(scene, CAMERAS[0]), pt.render(moved_scene, moved)
    assert np.abs(a.color - b.color).max() < 1e-3


def test_with_size_scales_k_about_pixel_centres():
    cam = pt.Camera.from_intrinsics(K_OFF_CENTRE, 43, 27, pose=POSE)
    big = cam.with_size(86, 54)
    np.testing.assert_allclose(big.K, [[140.0, 0, 43.1], [0, 110.0, 26.1], [0, 0, 1]])
    # A world point projects to the same place in image units: (u + 0.5) / W.
    p = np.array([[0.3, 0.1, 0.2]])
    np.testing.assert_allclose((big.project(p) + 0.5) / [86, 54], (cam.project(p) + 0.5) / [43, 27])
    look = pt.Camera(fov=30.0, width=10, height=10).with_size(20, 30)
    assert (look.fov, look.width, look.height) == (30.0, 20, 30)


def test_scene_file_camera_forms_and_their_errors(tmp_path):
    path = tmp_path / "cam.json"
    path.write_text('{"K": [[100, 0, 20], [0, 100, 15], [0, 0, 1]], "width": 40, "height": 30, '
                    '"pose": [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, -3], [0, 0, 0, 1]]}')
    cam = pt.scenefile.load_camera(path)
    np.testing.assert_allclose(cam.K[0], [100, 0, 20])
    assert cam.eye == (0.0, 0.0, -3.0) and cam.convention == "opencv"
    path.write_text('{"camera": {"type": "orthographic", "eye": [0, 0, 3], "view_height": 2, "width": 8, '
                    '"height": 8}}')
    assert isinstance(pt.scenefile.load_camera(path), pt.OrthographicCamera)
    for text, message in [
        ('{"K": [[100, 0, 20], [0, 100, 15]], "width": 40, "height": 30}', r"camera.K: must be a 3x3"),
        ('{"K": [[1, 0, 0], [0, 1, 0], [0, 0, 1]], "width": 4}', r"missing required key 'height'"),
        ('{"type": "fisheye", "eye": [0, 0, 1]}', r"camera.type: must be 'perspective'"),
        ('{"type": "orthographic", "eye": [0, 0, 3], "view_height": 0, "width": 8, "height": 8}',
         r"camera.view_height: must be a finite number > 0"),
        ('{"K": [[1, 0, 0], [0, 1, 0], [0, 0, 1]], "width": 4, "height": 4, "convention": "directx"}',
         r"camera.convention: must be one of"),
    ]:
        path.write_text('{"format": "phongtrace.scene", "version": 1, "camera": ' + text + "}")
        with pytest.raises(ValueError, match=message):
            pt.load_scene(path)


# --- bad input ------------------------------------------------------------------------------------


@pytest.mark.parametrize("K, message", [
    (np.eye(2), r"K must be a 3x3 matrix, got shape \(2, 2\)"),
    ([[0, 0, 1], [0, 1, 1], [0, 0, 1]], r"K must have fx = K\[0, 0\] > 0"),
    ([[1, 0, 1], [0, -1, 1], [0, 0, 1]], r"fy=-1"),
    ([[1, 0, np.nan], [0, 1, 1], [0, 0, 1]], r"K must be finite"),
    ([[1, 0.2, 1], [0, 1, 1], [0, 0, 1]], r"K must have zero skew K\[0, 1\], got 0.2"),
    ([[1, 0, 1], [0, 1, 1], [0, 0, 2]], r"K must be \[\[fx, 0, cx\]"),
    ("K", r"K must hold real numbers"),
])
def test_bad_k_is_named(K, message):
    with pytest.raises((ValueError, TypeError), match=message):
        pt.Camera.from_intrinsics(K, 8, 8)


def _pose_with(r: np.ndarray | None = None, bottom: list | None = None) -> np.ndarray:
    m = np.eye(4)
    if r is not None:
        m[:3, :3] = r
    if bottom is not None:
        m[3] = bottom
    return m


@pytest.mark.parametrize("pose, message", [
    (np.eye(3), r"pose must be a 4x4 matrix"),
    (_pose_with(np.diag([2.0, 2.0, 2.0])), r"pose must be rigid .* \(a scale\)"),
    (_pose_with(np.array([[1.0, 0.3, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]) / [1.0, np.hypot(1, 0.3), 1.0]),
     r"pose must be rigid .* \(a shear\)"),
    (_pose_with(np.diag([1.0, 1.0, -1.0])), r"pose must be rigid .* \(a reflection"),
    (_pose_with(bottom=[0, 0, 1, 1]), r"pose must have last row \[0, 0, 0, 1\]"),
    (_pose_with(bottom=[0, 0, 0, np.inf]), r"pose must be finite"),
])
def test_bad_pose_is_named(pose, message):
    with pytest.raises(ValueError, match=message):
        pt.Camera.from_intrinsics(np.diag([10.0, 10.0, 1.0]), 8, 8, pose=pose)


def test_bad_convention_sizes_and_view_heights_are_named():
    k = np.diag([10.0, 10.0, 1.0])
    with pytest.raises(ValueError, match=r"convention must be one of \('opencv', 'opengl'\), got 'blender'"):
        pt.Camera.from_intrinsics(k, 8, 8, convention="blender")
    with pytest.raises(ValueError, match="width"):
        pt.Camera.from_intrinsics(k, 0, 8)
    for bad in (0.0, -1.0, float("inf"), float("nan")):
        with pytest.raises(ValueError, match="view_height must be (finite|a finite number > 0)"):
            pt.OrthographicCamera(view_height=bad)
    with pytest.raises(ValueError, match="points must have shape"):
        pt.Camera().project([1.0, 2.0, 3.0])


# --- found by fuzz/fuzz_api.py --------------------------------------------------------------------


def test_planar_depth_never_exceeds_the_ray_length():
    # A narrow view: the float32 cosine to the axis rounds to just above 1 at some pixels.
    scene = pt.Scene()
    scene.add_mesh(quad(9.0))
    cam = pt.Camera(eye=(3.91, 2.84, 2.89), target=(0.0, 0.0, 0.0), fov=0.001, width=5, height=3)
    frame = pt.render(scene, cam, outputs=["depth", "depth_z"])
    assert np.isfinite(frame.depth).all()
    assert np.all(frame.depth_z <= frame.depth)
    np.testing.assert_allclose(frame.depth_z, frame.depth, rtol=1e-6)


def test_cameras_the_core_would_refuse_are_refused_when_made():
    with pytest.raises(ValueError, match="target must differ from eye"):
        pt.Camera(eye=(1e6, 0, 0), target=(1e6 + 1e-7, 0, 0))
    with pytest.raises(ValueError, match="target must differ from eye"):
        pt.OrthographicCamera(eye=(1e6, 0, 0), target=(1e6 + 1e-7, 0, 0), view_height=1.0)
    for k in ([[1e-39, 0, 4], [0, 1e-39, 4], [0, 0, 1]], [[10, 0, 1e39], [0, 10, 4], [0, 0, 1]],
              [[0.2625, 0, 4.37], [0, 0.2625, -1e10], [0, 0, 1]]):
        with pytest.raises(ValueError, match="K must keep the image within"):
            pt.Camera.from_intrinsics(k, 8, 8)
    far = np.eye(4)
    far[:3, 3] = (1e39, 0, 0)
    with pytest.raises(ValueError, match=r"pose translation \(the eye\) must be at most"):
        pt.Camera.from_intrinsics(np.diag([10.0, 10.0, 1.0]), 8, 8, pose=far)


def test_a_pose_rigid_to_the_packages_tolerance_renders():
    pose = POSE.copy()
    pose[:3, :3] *= 1 + 5e-7  # inside the 1e-6 the package allows
    cam = pt.Camera.from_intrinsics(K_OFF_CENTRE, 43, 27, pose=pose)
    frame = pt.render(backdrop_scene(), cam, outputs=["depth"])
    assert np.isfinite(frame.depth).all()
    assert cam.world_from_camera.shape == (4, 4)


def test_brdf_at_grazing_light_and_empty_mesh_bounds():
    f = pt.brdf(pt.Material(specular=1.0), (0.0, 1.0, 1e-44), (0.0, 0.0, 1.0))
    assert np.isfinite(f).all()
    with pytest.raises(ValueError, match="empty mesh"):
        pt.Mesh(np.zeros((0, 3)), np.zeros((0, 3), dtype=int)).bounds()
