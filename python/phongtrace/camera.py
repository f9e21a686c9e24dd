"""Cameras: a pinhole camera described by eye/target/fov or by intrinsics K and a pose, and an
orthographic camera.

Conventions (README "Conventions" and "Coming from OpenCV, OpenGL, PyTorch3D, pyrender,
Mitsuba"): right-handed world. A camera's frame has OpenCV's axes inside the core (x right,
y down, z forward); a look-at camera has ``forward = normalize(target - eye)``,
``right = normalize(forward x up)``, ``down = forward x right``. Row 0 of every output is the
top of the image, and pixel (row i, column j) has its centre at ``(u, v) = (j, i)`` in K's pixel
coordinates, as OpenCV's ``projectPoints``. A perspective ray through K's pixel ``(u, v)`` has
direction ``normalize(forward + (u - cx)/fx right + (v - cy)/fy down)``; a vertical field of
view ``fov`` is ``fx = fy = (H/2) / tan(fov/2)``, ``cx = W/2 - 0.5``, ``cy = H/2 - 0.5``, and
the core computes both descriptions with the same code, so a K camera equal to a look-at
camera renders the same image bit for bit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from . import _core
from ._validate import FLOAT32_MAX, float_array, integer, number, vec3

_MAX_SIDE = 1 << 15
_MAX_PIXELS = 1 << 28
#: Camera-frame conventions of ``Camera.from_intrinsics``: OpenCV's (x right, y down, z forward)
#: and OpenGL's (x right, y up, z back, the camera looking down -z).
CONVENTIONS = ("opencv", "opengl")
# How far a pose's rotation may be from orthonormal (float32 and text round-trips stay well inside).
_RIGID_TOLERANCE = 1e-6


def _size(width: object, height: object) -> tuple[int, int]:
    w = integer("width", width, minimum=1)
    h = integer("height", height, minimum=1)
    if w > _MAX_SIDE or h > _MAX_SIDE or w * h > _MAX_PIXELS:
        raise ValueError(
            f"width x height must be at most {_MAX_SIDE} per side and {_MAX_PIXELS} pixels, got {w} x {h}"
        )
    return w, h


def _look_at(eye: object, target: object, up: object) -> tuple[tuple, tuple, tuple]:
    e, t, u = vec3("eye", eye), vec3("target", target), vec3("up", up)
    view = np.subtract(t, e)
    # The core's test (rust/scene/camera.rs): closer than 1e-12 of the eye's magnitude is one point.
    if np.linalg.norm(view) <= 1e-12 * max(float(np.linalg.norm(e)), 1.0):
        raise ValueError(f"target must differ from eye, both are {e}")
    side = np.cross(view / np.linalg.norm(view), u)
    if np.linalg.norm(side) <= 1e-6 * max(np.linalg.norm(u), 1e-300):
        raise ValueError(f"up must not be parallel to the view direction {tuple(view)}, got {u}")
    return e, t, u


def _convention(convention: object) -> str:
    if not isinstance(convention, str) or convention not in CONVENTIONS:
        raise ValueError(f"convention must be one of {CONVENTIONS}, got {convention!r}")
    return convention


#: How far off its axis a K camera's image may reach, in focal lengths (89.994 degrees): beyond it a
#: float32 ray's cosine to the axis, and so its planar depth, has no correct digit left.
_MAX_OFF_AXIS = 1e4


def _intrinsics(K: object, width: int, height: int) -> tuple[float, float, float, float]:
    k = float_array("K", K)
    if k.shape != (3, 3):
        raise ValueError(f"K must be a 3x3 matrix, got shape {k.shape}")
    if not np.all(np.isfinite(k)):
        raise ValueError(f"K must be finite, got {k.tolist()}")
    fx, fy = k[0, 0], k[1, 1]
    if fx <= 0 or fy <= 0:
        raise ValueError(f"K must have fx = K[0, 0] > 0 and fy = K[1, 1] > 0, got fx={fx:g}, fy={fy:g}")
    if k[0, 1] != 0:
        raise ValueError(f"K must have zero skew K[0, 1], got {k[0, 1]:g} (skewed pixels are not supported)")
    if k[1, 0] != 0 or not np.array_equal(k[2], [0, 0, 1]):
        raise ValueError(f"K must be [[fx, 0, cx], [0, fy, cy], [0, 0, 1]], got {k.tolist()}")
    cx, cy = float(k[0, 2]), float(k[1, 2])
    with np.errstate(over="ignore"):
        reach = max(abs(-0.5 - cx), abs(width - 0.5 - cx)) / fx, max(abs(-0.5 - cy), abs(height - 0.5 - cy)) / fy
    if not max(reach) <= _MAX_OFF_AXIS:
        raise ValueError(f"K must keep the image within {_MAX_OFF_AXIS:g} focal lengths of its axis (float32 rays "
                         f"beyond are unusable), got fx={fx:g}, fy={fy:g}, cx={cx:g}, cy={cy:g} for {width}x{height}")
    return float(fx), float(fy), cx, cy


def _pose(pose: object, convention: str) -> tuple[tuple, tuple, tuple, tuple]:
    """The eye and the OpenCV axes (right, down, forward) of a world-from-camera pose."""
    if pose is None:
        m = np.eye(4)
    else:
        m = float_array("pose", pose)
        if m.shape != (4, 4):
            raise ValueError(f"pose must be a 4x4 matrix, got shape {m.shape}")
    if not np.all(np.isfinite(m)):
        raise ValueError(f"pose must be finite, got {m.tolist()}")
    if not np.array_equal(m[3], [0, 0, 0, 1]):
        raise ValueError(f"pose must have last row [0, 0, 0, 1], got {m[3].tolist()}")
    if np.abs(m[:3, 3]).max() > FLOAT32_MAX:
        raise ValueError(f"pose translation (the eye) must be at most {FLOAT32_MAX:.4g} in magnitude (float32), "
                         f"got {m[:3, 3].tolist()}")
    r = m[:3, :3]
    lengths = np.linalg.norm(r, axis=0)
    if np.abs(lengths - 1).max() > _RIGID_TOLERANCE:
        raise ValueError(f"pose must be rigid (rotation and translation), but its axes have lengths "
                         f"{lengths.tolist()} (a scale)")
    gram = r.T @ r
    if np.abs(gram - np.diag(np.diag(gram))).max() > _RIGID_TOLERANCE:
        raise ValueError(f"pose must be rigid (rotation and translation), but its axes are not orthogonal "
                         f"(a shear): R^T R = {gram.tolist()}")
    if np.linalg.det(r) < 0:
        raise ValueError("pose must be rigid (rotation and translation), but its rotation has determinant -1 "
                         "(a reflection: a left-handed camera frame)")
    x, y, z = (tuple(float(c) for c in r[:, i]) for i in range(3))
    if convention == "opengl":
        y, z = tuple(-c for c in y), tuple(-c for c in z)
    return tuple(float(c) for c in m[:3, 3]), x, y, z


@dataclass(frozen=True, init=False)
class Camera:
    """A pinhole camera: at ``eye`` looking at ``target`` with a vertical ``fov`` in degrees, or
    from intrinsics and a pose (:meth:`from_intrinsics`).

    Every camera reads back as a dataset describes it: :attr:`K`, :attr:`world_from_camera`,
    :attr:`camera_from_world` (in :attr:`convention`) and :meth:`project`.
    """

    eye: tuple[float, float, float]
    target: tuple[float, float, float]
    up: tuple[float, float, float]
    fov: float
    width: int
    height: int
    #: The camera-frame convention of :attr:`world_from_camera` and ``pose`` ("opencv" or "opengl").
    convention: str = "opencv"
    # Set by from_intrinsics: (fx, fy, cx, cy) and the OpenCV axes (right, down, forward).
    _intrinsics: tuple | None = field(default=None, repr=False)
    _axes: tuple | None = field(default=None, repr=False)

    def __init__(
        self,
        eye: object = (0.0, 0.0, 5.0),
        target: object = (0.0, 0.0, 0.0),
        up: object = (0.0, 1.0, 0.0),
        fov: object = 45.0,
        width: object = 640,
        height: object = 480,
    ) -> None:
        e, t, u = _look_at(eye, target, up)
        f = number("fov", fov)
        if not 0 < f < 180:
            raise ValueError(f"fov must be in (0, 180) degrees, got {f}")
        w, h = _size(width, height)
        self._set(eye=e, target=t, up=u, fov=f, width=w, height=h, convention="opencv", _intrinsics=None, _axes=None)

    def _set(self, **values: object) -> None:
        for name, value in values.items():
            object.__setattr__(self, name, value)

    @classmethod
    def from_intrinsics(cls, K: object, width: object, height: object, pose: object = None,
                        convention: str = "opencv") -> Camera:
        """A pinhole camera from a 3x3 intrinsics matrix and a 4x4 world-from-camera pose.

        ``K = [[fx, 0, cx], [0, fy, cy], [0, 0, 1]]`` in pixels (fx, fy > 0, any principal point,
        zero skew), with OpenCV's pixel centres: pixel (row i, column j) is centred at ``(j, i)``.
        ``pose`` is the rigid world-from-camera matrix (identity when None): its columns are the
        camera's axes in world space and its last column the eye. ``convention`` names the axes:
        ``"opencv"`` (x right, y down, z forward) or ``"opengl"`` (x right, y up, z back); K is
        the same pixel matrix for both. ``fov`` reads back as ``2 atan((H/2) / fy)``, exact for a
        centred principal point.
        """
        w, h = _size(width, height)
        fx, fy, cx, cy = _intrinsics(K, w, h)
        conv = _convention(convention)
        eye, right, down, forward = _pose(pose, conv)
        camera = object.__new__(cls)
        camera._set(eye=eye, target=tuple(np.add(eye, forward).tolist()), up=tuple(-c for c in down),
                    fov=math.degrees(2 * math.atan(0.5 * h / fy)), width=w, height=h, convention=conv,
                    _intrinsics=(fx, fy, cx, cy), _axes=(right, down, forward))
        return camera

    # -- what the core reads (rust/python/convert.rs `CameraArg`) --

    @property
    def _orientation(self) -> tuple[str, list[float]]:
        if self._axes is None:
            return "look_at", [*self.target, *self.up]
        return "axes", [c for axis in self._axes for c in axis]

    @property
    def _projection(self) -> tuple[str, list[float]]:
        if self._intrinsics is None:
            return "fov", [self.fov]
        return "intrinsics", list(self._intrinsics)

    def _frame(self) -> tuple[tuple | None, np.ndarray]:
        """The core's intrinsics (None if orthographic) and OpenCV axes as columns of a 3x3."""
        intrinsics, axes = _core.camera_frame(self)
        return intrinsics, np.array(axes, dtype=np.float64).T

    # -- read-back --

    @property
    def K(self) -> np.ndarray:  # noqa: N802 (the name datasets use)
        """The 3x3 intrinsics matrix in pixels (OpenCV's pixel centres), float64."""
        (fx, fy, cx, cy), _ = self._frame()
        return np.array([[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]])

    @property
    def world_from_camera(self) -> np.ndarray:
        """The 4x4 rigid pose: camera-frame points (in :attr:`convention`) to world points."""
        _, r = self._frame()
        if self.convention == "opengl":
            r = r * np.array([1.0, -1.0, -1.0])
        m = np.eye(4)
        m[:3, :3] = r
        m[:3, 3] = self.eye
        return m

    @property
    def camera_from_world(self) -> np.ndarray:
        """The inverse of :attr:`world_from_camera` (the extrinsic matrix ``[R | t]`` of OpenCV)."""
        pose = self.world_from_camera
        r, t = pose[:3, :3], pose[:3, 3]
        m = np.eye(4)
        m[:3, :3] = r.T
        m[:3, 3] = -r.T @ t
        return m

    def project(self, points: object) -> np.ndarray:
        """Pixel coordinates ``(N, 2)`` of world points ``(N, 3)``: ``(u, v)`` in K's pixels,
        as OpenCV's ``projectPoints`` without distortion (column ``u``, row ``v`` from the top,
        pixel (i, j) centred at ``(j, i)``). Points on or behind the camera plane give NaN."""
        p = float_array("points", points)
        if p.ndim != 2 or p.shape[1] != 3:
            raise ValueError(f"points must have shape (N, 3), got {p.shape}")
        intrinsics, r = self._frame()
        local = (p - np.array(self.eye)) @ r  # OpenCV camera-frame coordinates
        if intrinsics is None:
            return self._project_parallel(local)
        fx, fy, cx, cy = intrinsics
        z = local[:, 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            uv = np.stack([fx * (local[:, 0] / z) + cx, fy * (local[:, 1] / z) + cy], axis=1)
        uv[z <= 0] = np.nan
        return uv

    def _project_parallel(self, local: np.ndarray) -> np.ndarray:
        raise NotImplementedError  # only an orthographic camera has no intrinsics

    def ray_directions(self) -> np.ndarray:
        """The unit pixel-centre ray directions, ``(height, width, 3)`` float64 (for checks and plots)."""
        (fx, fy, cx, cy), r = self._frame()
        u = (np.arange(self.width) - cx) / fx
        v = (np.arange(self.height) - cy) / fy
        d = r[:, 2] + u[None, :, None] * r[:, 0] + v[:, None, None] * r[:, 1]
        return d / np.linalg.norm(d, axis=-1, keepdims=True)

    # -- copies --

    def translated(self, offset: object) -> Camera:
        """The same camera moved by ``offset`` (3 numbers) in world space."""
        shift = np.array(vec3("offset", offset))
        eye, target = tuple(np.add(self.eye, shift).tolist()), tuple(np.add(self.target, shift).tolist())
        return type(self)._moved(self, eye=eye, target=target)

    def with_size(self, width: object, height: object) -> Camera:
        """The same view at another image size: a look-at camera keeps its ``fov``; a K camera
        scales its intrinsics with the image (pixel centres kept: ``cx' = (cx + 0.5) W'/W - 0.5``)."""
        w, h = _size(width, height)
        if self._intrinsics is None:
            return type(self)._moved(self, width=w, height=h)
        fx, fy, cx, cy = self._intrinsics
        sx, sy = w / self.width, h / self.height
        scaled = (fx * sx, fy * sy, (cx + 0.5) * sx - 0.5, (cy + 0.5) * sy - 0.5)
        return type(self)._moved(self, width=w, height=h, _intrinsics=scaled,
                                 fov=math.degrees(2 * math.atan(0.5 * h / scaled[1])))

    @classmethod
    def _moved(cls, camera: Camera, **changes: object) -> Camera:
        copy = object.__new__(cls)
        copy._set(**{**camera.__dict__, **changes})
        return copy

    def __repr__(self) -> str:
        size = f"width={self.width}, height={self.height}"
        if self._intrinsics is None:
            return f"Camera(eye={self.eye}, target={self.target}, up={self.up}, fov={self.fov:g}, {size})"
        fx, fy, cx, cy = self._intrinsics
        return (f"Camera.from_intrinsics(fx={fx:g}, fy={fy:g}, cx={cx:g}, cy={cy:g}, {size}, eye={self.eye}, "
                f"convention={self.convention!r})")


@dataclass(frozen=True, init=False)
class OrthographicCamera(Camera):
    """A camera with parallel rays along ``target - eye``: the image spans ``view_height`` world
    units vertically (and ``view_height * width / height`` across), centred on the viewing axis
    through ``eye``. Rays start on the plane through ``eye`` normal to that axis, so geometry
    behind it is not seen. Same outputs and effects as :class:`Camera`; ``depth`` and
    ``depth_z`` are both the distance from that plane. :attr:`K` reads back as the affine map
    ``[u, v, 1] = K [x, y, 1]`` of camera-frame ``x, y`` to pixels (``fx = fy = height /
    view_height``, no division by depth), and :meth:`project` applies it.
    """

    view_height: float = 1.0

    def __init__(
        self,
        eye: object = (0.0, 0.0, 5.0),
        target: object = (0.0, 0.0, 0.0),
        up: object = (0.0, 1.0, 0.0),
        view_height: object = 2.0,
        width: object = 640,
        height: object = 480,
    ) -> None:
        e, t, u = _look_at(eye, target, up)
        v = number("view_height", view_height)
        if not (math.isfinite(v) and v > 0):
            raise ValueError(f"view_height must be a finite number > 0 (world units), got {v}")
        w, h = _size(width, height)
        self._set(eye=e, target=t, up=u, fov=None, view_height=v, width=w, height=h, convention="opencv",
                  _intrinsics=None, _axes=None)

    @property
    def _projection(self) -> tuple[str, list[float]]:
        return "orthographic", [self.view_height]

    @property
    def K(self) -> np.ndarray:  # noqa: N802
        """The affine 3x3 ``[u, v, 1] = K [x, y, 1]`` of camera-frame x, y (OpenCV axes) to pixels."""
        f = self.height / self.view_height
        return np.array([[f, 0.0, self.width / 2 - 0.5], [0.0, f, self.height / 2 - 0.5], [0.0, 0.0, 1.0]])

    def _project_parallel(self, local: np.ndarray) -> np.ndarray:
        k = self.K
        uv = local[:, :2] * k[0, 0] + k[:2, 2]
        uv[local[:, 2] < 0] = np.nan
        return uv

    def ray_directions(self) -> np.ndarray:
        """Every pixel's ray direction, ``(height, width, 3)``: the viewing axis."""
        _, r = self._frame()
        return np.broadcast_to(r[:, 2], (self.height, self.width, 3)).copy()

    def ray_origins(self) -> np.ndarray:
        """The pixel-centre ray origins, ``(height, width, 3)`` float64, on the plane through ``eye``."""
        _, r = self._frame()
        s = self.view_height / self.height
        x = (np.arange(self.width) + 0.5 - self.width / 2) * s
        y = (np.arange(self.height) + 0.5 - self.height / 2) * s
        return np.array(self.eye) + x[None, :, None] * r[:, 0] + y[:, None, None] * r[:, 1]

    def with_size(self, width: object, height: object) -> OrthographicCamera:
        """The same view at another image size (the same ``view_height``)."""
        w, h = _size(width, height)
        return type(self)._moved(self, width=w, height=h)

    def __repr__(self) -> str:
        return (f"OrthographicCamera(eye={self.eye}, target={self.target}, up={self.up}, "
                f"view_height={self.view_height:g}, width={self.width}, height={self.height})")
