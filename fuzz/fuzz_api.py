"""Fuzzer for phongtrace's Python constructors and ``render``.

Each input is a tiny scene described as plain data: meshes, materials (and presets), the four
light kinds, a Scene (BVH preset, background), instances with transforms, ``set_material``
calls, a camera (at most 16 x 16 pixels), a render call and a ``brdf`` call. Every argument is
drawn either from a *valid* distribution (extreme but legal: intensities up to 1e30, transforms
scaling by 1e-4..1e4 and translating by 1e6, shininess 1e4, NaN or zero vertex normals,
non-contiguous arrays of any real dtype) or is *wild* (None, str, bytes, bool, lists of the wrong
length, numpy arrays of odd dtypes and shapes, nan, inf, 1e308, 10**400, negative, huge ints).

The camera is one of three kinds: look-at ``Camera``, ``Camera.from_intrinsics`` (plausible fx,
fy, an off-centre principal point, a pose from a random unit quaternion with the eye placed to
see the scene, OpenCV or OpenGL axes, K and pose as lists, float32, integer or Fortran arrays) or
``OrthographicCamera`` (``view_height`` about the scene's size). Their wild values are near
misses of the valid ones: K of the wrong shape, fx zero, negative, NaN or 1e300, skew, a bad
last row, the transpose; poses scaled or sheared just above and below the 1e-6 tolerance,
reflected, with a bad last row, NaN or an eye beyond float32; unknown conventions; view_height
0, negative, inf, 1e300, 1e-300; points of odd shapes for ``camera.project``.

Oracle, per call: it succeeds, or raises TypeError or ValueError (or a subclass) whose message
names one of the wild arguments of that call (or an argument tied to it by a documented rule:
``eye``/``target``/``up``, ``vertices``/``faces``/``normals``); a call whose arguments are all
valid must succeed. A render must return finite outputs of the documented shapes and dtypes:
colour >= 0 on hits and equal to the background on misses, depth > 0 or inf, unit normals on
hits and zeros on misses, ids in range and -1 exactly on misses. Anything else (another exception
type such as OverflowError or IndexError, a ``pyo3_runtime.PanicException``, a crash, a hang) is
a failure.

Camera oracles: an accepted camera reads back (``K`` and ``world_from_camera`` equal to the K and
pose given, a look-at camera's axes as documented), its image plane fits float32, and
``project(eye + t ray_directions())`` is each pixel's centre ``(j, i)`` in f64; ``project`` gives
``(N, 2)`` float64, NaN exactly behind the camera. In a frame: ``depth_z`` > 0 or inf on exactly
the misses, ``<= depth`` (perspective) or ``== depth`` (orthographic); ``position`` finite on hits
and NaN on misses; ``alpha`` in [0, 1] (1 on hits and 0 on misses at 1 spp); ``normal_camera``
unit on hits, zero on misses, the normal in the camera's axes and facing the camera. At 1 spp,
``project(position)`` lands on the pixel centre (1e-2 px plus a float32 rounding bound, see
``_check_projection``), and every pixel's hit or miss and depth agree with an f64 ray-triangle
reference wherever float32 rounding cannot change the answer (``_reference``).

    nice -n 19 python fuzz/fuzz_api.py --duration 600
"""

from __future__ import annotations

import math
import re
import sys
from decimal import Decimal
from fractions import Fraction
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _harness  # noqa: E402
from _harness import Violation  # noqa: E402

import phongtrace as pt  # noqa: E402

NAME = "api"
MAX_PIXELS = 16 * 16  # renders larger than this are skipped (the camera is still constructed)
MAX_SPP = 8
TIED = ({"eye", "target", "up"}, {"vertices", "faces", "normals", "uvs", "colors"})


class Sentinel(Exception):
    """Raised by a fuzzed ``progress`` callback; render must let it through unchanged."""


# ---------------------------------------------------------------------------------------------
# Wild values


def _odd_array(rng, npr, shape_hint=(3,)):
    kind = rng.randrange(10)
    shape = rng.choice(((3,), (1, 3), (3, 1), (0,), (0, 3), (2, 3), (4, 4), (), (3, 3, 3), shape_hint))
    if kind == 0:
        return np.zeros(shape, dtype=rng.choice(("bool", "complex64", "U3", "datetime64[s]", "object", "S2")))
    if kind == 1:
        return np.full(shape, rng.choice((np.nan, np.inf, -np.inf, 1e308, -1e39, 0.0)))
    if kind == 2:
        dt = np.dtype([("x", "f4"), ("y", "f4"), ("z", "f4")])
        return np.zeros(rng.choice(((1,), (3,))), dtype=dt)
    if kind == 3:
        return np.ma.masked_array(npr.normal(size=shape), mask=True) if shape else np.ma.masked
    if kind == 4:
        return np.array([1, "a", None], dtype=object)
    return npr.normal(size=shape).astype(rng.choice(("f2", "f4", "f8", "i1", "u8", "i8", "g")))


def wild(rng, npr, kind: str = "any", base=None):
    """A value of the wrong type or an out-of-range value; ``kind`` adds near misses of that kind
    (of ``base``, the valid value it replaces, for the camera's K and pose)."""
    r = rng.random()
    if kind in CAMERA_WILD and r < 0.7:
        return CAMERA_WILD[kind](rng, npr, base)
    if kind in ("vec3", "dir", "rgb") and r < 0.5:
        base = [float(x) for x in npr.normal(size=3)]
        i = rng.randrange(3)
        options = (
            base[:2], base + [1.0], [], [base], [None, 1, 2], ["1", "2", "3"], np.array(base)[:, None],
            [np.nan] + base[1:], [np.inf] + base[1:], [1e308] + base[1:], [10**400, 0, 0], [True, 0, 0],
            [complex(1, 1), 0, 0], np.array(base, dtype="f2") * 1e4, {1.0, 2.0, 3.0}, (0.0, 0.0, 0.0),
            [-1.0, -2.0, -3.0], base[:i] + [1e39] + base[i + 1 :], np.full(3, 3.5e38), [1e-320] * 3, "abc",
        )  # fmt: skip
        return rng.choice(options)
    if kind == "array" and r < 0.6:
        return _odd_array(rng, npr, (4, 3))
    if kind == "int" and r < 0.5:
        return rng.choice((0, -1, -(2**63), 2**64, 2**64 + 1, 10**400, 1.5, 2.0, "2", True, False, np.float64(2)))
    if kind == "real" and r < 0.5:
        return rng.choice((-1.0, -1e-300, 1e308, -1e308, 1e39, 10**400, -(10**400), np.nan, np.inf, -np.inf, 180.0001))
    options = (
        None, True, False, 0, 1, -1, 2**31, 2**63, 2**64, 10**400, -(10**400), 0.0, -0.0, 1e-320, 1e308,
        -1e308, 1e39, 3.4028235e38, math.nan, math.inf, -math.inf, "", "abc", "1.0", b"xyz", [], [1],
        [1, 2], [1, 2, 3, 4], [[1, 2, 3]], ["a", "b", "c"], [None] * 3, {"a": 1}, object(), complex(1, 2),
        Fraction(1, 3), Decimal("1.5"), np.float32("nan"), np.int64(5), np.bool_(True), np.uint64(2**64 - 1),
        range(3), iter([1, 2, 3]), memoryview(b"abc"), _odd_array(rng, npr),
    )  # fmt: skip
    return rng.choice(options)


def _wild_k(rng, npr, base):
    """A near miss of ``base`` (a valid K): wrong shape, bad focal lengths, skew, a bad last row,
    non-finite or huge entries, odd dtypes. Some are legal but absurd (fx = 1e300, cx = 1e20)."""
    try:
        k = np.array(base, dtype=float).reshape(3, 3)
    except (TypeError, ValueError):
        k = np.array([[10.0, 0.0, 3.5], [0.0, 10.0, 3.5], [0.0, 0.0, 1.0]])
    r = rng.randrange(9)
    if r == 0:
        return rng.choice((np.hstack([k, np.zeros((3, 1))]), np.pad(k, ((0, 1), (0, 1))), k[:2, :2], k.reshape(-1),
                           k[:2], k[None], k.tolist()[:2], np.eye(4)[:3]))  # fmt: skip
    if r == 1:
        i = rng.randrange(2)
        k[i, i] = rng.choice((0.0, -0.0, -k[i, i], np.nan, np.inf, -np.inf, 1e300, 1e-300, 1e39, 3.5e38, 1e-46, 1e-30))
    elif r == 2:
        k[0, 1] = rng.choice((1e-12, 0.5, -3.0, np.nan, 1e-320))
    elif r == 3:
        if rng.random() < 0.5:
            k[1, 0] = rng.choice((1e-12, 1.0, np.nan))
        else:
            rows = ([0, 0, 2], [0, 0, 0], [1e-9, 0, 1], [0, 0, -1], [0, 0, 1 + 1e-15], [k[0, 2], k[1, 2], 1])
            k[2] = rng.choice(rows)
    elif r == 4:
        k[rng.randrange(2), 2] = rng.choice((np.nan, np.inf, -np.inf, 1e300, -1e300, 1e39, 1e20, -1e10))
    elif r == 5:
        k = k.T  # the transpose (row-vector convention)
    elif r == 6:
        k = k * rng.choice((2.0, -1.0, 0.0))
    elif r == 7:
        return rng.choice((k.astype(complex), k.astype(bool), k.astype("f2"), np.array(k.tolist(), dtype=object),
                           [[10**400, 0, 1], [0, 1, 1], [0, 0, 1]], [[None, 0, 1], [0, 1, 1], [0, 0, 1]],
                           k.astype("U8"), np.round(k).astype(np.int64), np.ma.masked_array(k, mask=True)))  # fmt: skip
    else:
        k[rng.randrange(3), rng.randrange(3)] = rng.choice((np.nan, np.inf, -np.inf))
    return k.tolist() if rng.random() < 0.3 else k


def _wild_pose(rng, npr, base):
    """A near miss of ``base`` (a valid pose): wrong shape, a scale or shear just above or below
    the 1e-6 tolerance, a reflection, a bad last row, non-finite or huge entries, odd dtypes."""
    try:
        m = np.array(base, dtype=float).reshape(4, 4)
    except (TypeError, ValueError):
        m = np.eye(4)
        m[:3, :3], m[:3, 3] = _rotation(npr), npr.normal(size=3)
    near = (1e-12, 3e-7, 5e-7, 9e-7, 1e-6, 1.1e-6, 2e-6, 1e-3, 0.5)
    sign = rng.choice((1.0, -1.0))
    r = rng.randrange(10)
    if r == 0:
        return rng.choice((m[:3], m[:3, :3], m.reshape(-1), m[None], m.T, m[:3].tolist()))
    if r == 1:  # a uniform scale
        m[:3, :3] *= 1 + sign * rng.choice(near)
    elif r == 2:  # one axis scaled
        m[:3, rng.randrange(3)] *= 1 + sign * rng.choice(near)
    elif r == 3:  # a shear
        i, j = rng.sample(range(3), 2)
        e = np.eye(3)
        e[i, j] = sign * rng.choice(near)
        m[:3, :3] = m[:3, :3] @ e
    elif r == 4:  # noise on every entry of the rotation
        m[:3, :3] += npr.normal(size=(3, 3)) * rng.choice((1e-8, 1e-7, 3e-7, 1e-6, 1e-5))
    elif r == 5:  # a reflection
        if rng.random() < 0.5:
            m[:3, rng.randrange(3)] *= -1
        else:
            m[:3, :3] *= -1
    elif r == 6:
        m[3] = rng.choice(([0, 0, 0, 2], [0, 0, 1e-9, 1], [0, 0, 0, 0], [1, 0, 0, 1], [0, 0, 0, -1], [0, 0, 0, np.nan]))
    elif r == 7:
        m[rng.randrange(3), rng.randrange(4)] = rng.choice((np.nan, np.inf, -np.inf))
    elif r == 8:  # the eye beyond float32 (a look-at eye there is refused), or absurdly near the origin
        m[rng.randrange(3), 3] = rng.choice((1e39, -1e39, 1e300, 3.5e38, 1e30, 1e-300))
    else:
        return rng.choice((m.astype(complex), m.astype("f2"), np.round(m).astype(np.int64), m.astype(bool),
                           np.array(m.tolist(), dtype=object), [[10**400, 0, 0, 0]] + m.tolist()[1:],
                           [[None] * 4] + m.tolist()[1:], "identity"))  # fmt: skip
    return m.tolist() if rng.random() < 0.3 else m


def _wild_convention(rng, npr, base):
    return rng.choice(("OpenCV", "opengl ", "gl", "colmap", "pytorch3d", "", None, 0, b"opencv", ["opencv"], "OPENGL"))


def _wild_view_height(rng, npr, base):
    return rng.choice((0, 0.0, -0.0, -1.0, -1e-300, np.inf, -np.inf, np.nan, 1e300, 1e-300, 1e39, 3.5e38, 10**400,
                       1e-46, "2", None, True, np.float32("nan"), [2.0], np.array([2.0]), complex(2, 0)))  # fmt: skip


def _wild_points(rng, npr, base):
    n = rng.randint(1, 5)
    return rng.choice((npr.normal(size=3), npr.normal(size=(n, 2)), npr.normal(size=(n, 4)), npr.normal(size=(2, n, 3)),
                       np.zeros(0), [], [[]], "abc", None, 5.0, [[1.0, 2.0, "a"]], np.zeros((n, 3), complex),
                       [[10**400, 0, 0]], np.full((n, 3), np.nan), np.full((n, 3), np.inf), np.zeros((n, 3), "U2"),
                       np.zeros((n, 3), "datetime64[s]"), [[1, 2, 3], [4, 5]], np.zeros((n, 3), bool)))  # fmt: skip


#: Near misses for the camera arguments whose wild values depend on a valid one.
CAMERA_WILD = {"K": _wild_k, "pose": _wild_pose, "convention": _wild_convention,
               "view_height": _wild_view_height, "points": _wild_points}  # fmt: skip


# ---------------------------------------------------------------------------------------------
# Valid values (extreme but legal)


def _log_uniform(rng, lo: float, hi: float) -> float:
    return math.exp(rng.uniform(math.log(lo), math.log(hi)))


def _layout(rng, a: np.ndarray, dtypes) -> object:
    """The same values in another legal form: dtype, Fortran order, a strided view, a list."""
    k = rng.randrange(6)
    if k == 0:
        return a.astype(rng.choice(dtypes))
    if k == 1:
        return np.asfortranarray(a)
    if k == 2:
        big = np.zeros((a.shape[0] * 2, a.shape[1] * 2), dtype=a.dtype)
        big[::2, ::2] = a
        return big[::2, ::2]  # non-contiguous in both axes
    if k == 3 and a.size:  # (an empty list would lose the shape and the dtype)
        return a.tolist()
    return a


def v_vec(rng, npr, scale: float = 1.0, centre=(0.0, 0.0, 0.0)):
    v = np.asarray(centre) + npr.normal(size=3) * scale
    form = rng.randrange(4)
    return tuple(float(x) for x in v) if form < 2 else (list(v) if form == 2 else v.astype(np.float64))


def v_dir(rng, npr):
    r = rng.random()
    if r < 0.2:  # an axis, so exact cone boundaries and grazing cases come up
        d = [0.0, 0.0, 0.0]
        d[rng.randrange(3)] = rng.choice((-1.0, 1.0)) * rng.choice((1.0, 1e-3, 1e3))
        return tuple(d)
    d = npr.normal(size=3)
    return tuple(float(x) for x in d / max(np.linalg.norm(d), 1e-3))


def v_rgb(rng, npr, hi: float):
    r = rng.random()
    if r < 0.3:
        return rng.choice((0.0, 1.0, 0.5, hi, 0))
    if r < 0.5:
        return _log_uniform(rng, 1e-6, hi)
    if r < 0.6:
        return np.float32(rng.uniform(0, min(hi, 10)))
    return tuple(rng.choice((0.0, rng.uniform(0, min(hi, 10)), _log_uniform(rng, 1e-6, hi))) for _ in range(3))


def v_mesh(rng, npr) -> dict:
    kind = rng.randrange(6)
    if kind == 0:  # a quad
        v = np.array([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]], float)
        f = np.array([[0, 1, 2], [0, 2, 3]])
    elif kind == 1:  # a cube (closed)
        v = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float)
        f = np.array([[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1],
                      [2, 3, 7], [2, 7, 6], [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]])  # fmt: skip
    elif kind == 2:  # degenerate: zero area, collinear, repeated vertices
        v = np.array([[0, 0, 0], [1, 0, 0], [2, 0, 0], [0, 1, 0]], float)
        f = np.array([[0, 1, 2], [0, 0, 3], [3, 3, 3], [0, 1, 3]])
    elif kind == 3:  # empty
        v, f = np.zeros((rng.choice((0, 3)), 3)), np.zeros((0, 3), dtype=np.int64)
    else:  # a random soup
        nv = rng.randint(3, 20)
        v = npr.normal(size=(nv, 3))
        f = npr.integers(0, nv, size=(rng.randint(1, 12), 3))
    n = None
    r = rng.random()
    if r < 0.4:
        n = npr.normal(size=v.shape)
        if rng.random() < 0.3 and len(n):  # unusable normals: zero, NaN, huge
            n[rng.randrange(len(n))] = rng.choice((0.0, np.nan, 1e30, -np.inf))
    # Texture coordinates far outside [0, 1] (wrap modes) and vertex colours, sometimes.
    uv = npr.normal(size=(len(v), 2)) * rng.choice((1.0, 10.0, 1e6)) if rng.random() < 0.4 else None
    colors = npr.random((len(v), 3)) * rng.choice((1.0, 1e3)) if rng.random() < 0.3 else None
    return {
        "vertices": _layout(rng, v, ("f4", "f8", "f2", "i8", "g")) if kind != 4 else _layout(rng, v, ("f4", "f8")),
        "faces": _layout(rng, f, ("i4", "i8", "u4", "u8", "u2")),
        "normals": None if n is None else _layout(rng, n, ("f4", "f8")),
        "uvs": None if uv is None else _layout(rng, uv, ("f4", "f8")),
        "colors": None if colors is None else _layout(rng, colors, ("f4", "f8")),
    }


def v_texture(rng, npr, channels: int) -> pt.Texture:
    """A small valid texture with random options (its argument checks are fuzz_texture's)."""
    h, w = rng.choice((1, 2, 7, 16)), rng.choice((1, 3, 16))
    data = npr.random((h, w, 3) if channels == 3 else (h, w))
    if rng.random() < 0.5:
        data = (data * 255).astype(np.uint8)
        space = rng.choice(("srgb", "linear"))
    else:
        data, space = data.astype(np.float32) * rng.choice((1.0, 100.0)), "linear"
    return pt.Texture(data, color_space=space, wrap=rng.choice(("repeat", "clamp", "mirror")),
                      filter=rng.choice(("nearest", "bilinear", "trilinear")), scale=rng.choice((1.0, 0.5, 1e30)),
                      uv_scale=rng.choice(((1.0, 1.0), (8.0, -3.0), (1e-6, 1e6))))


def v_transform(rng, npr):
    r = rng.random()
    if r < 0.3:
        return None
    q = np.linalg.qr(npr.normal(size=(3, 3)))[0]
    scale = rng.choice((1.0, 1e-4, 1e4, _log_uniform(rng, 1e-3, 1e3)))
    s = np.diag([scale * rng.choice((1.0, 1.0, -1.0, rng.uniform(0.1, 10))) for _ in range(3)])
    m = np.eye(4)
    m[:3, :3] = q @ s
    m[:3, 3] = npr.normal(size=3) * rng.choice((0.0, 1.0, 1e5, 1e6))
    return _layout(rng, m, ("f4", "f8")) if rng.random() < 0.5 else m


def v_material(rng, npr) -> dict:
    if rng.random() < 0.2:
        name = rng.choice(sorted(pt.PRESETS))
        return {"preset": name, "color": rng.choice(((1.0, 1.0, 1.0), 0.5, (0.2, 0.7, 0.1), 0.0))}
    args = {
        "emissive": v_rgb(rng, npr, 1e30) if rng.random() < 0.2 else 0.0,
        "ambient": v_rgb(rng, npr, 10.0),
        "diffuse": v_rgb(rng, npr, 10.0),
        "specular": v_rgb(rng, npr, 10.0),
        "shininess": rng.choice((0.0, 1.0, 32.0, 1e4, _log_uniform(rng, 1e-3, 1e4))),
        "specular_model": rng.choice(("blinn", "phong")),
    }
    for slot in ("emissive", "ambient", "diffuse", "specular", "shininess"):
        if rng.random() < 0.15:
            args[slot] = v_texture(rng, npr, 1 if slot == "shininess" else rng.choice((1, 3)))
    return args


def v_attenuation(rng, npr):
    if rng.random() < 0.3:
        return (0.0, 0.0, 0.0)
    # Components 0 or >= 1e-3 keep 1/(a + b r + c r^2) <= 1e3, so products stay in float32 range.
    return tuple(rng.choice((0.0, 1.0, _log_uniform(rng, 1e-3, 1e3))) for _ in range(3))


def v_light(rng, npr, target, scale: float) -> dict:
    kind = rng.choice(("ambient", "directional", "point", "spot"))
    hi = rng.choice((1.0, 10.0, 1e30))
    args = {"intensity": v_rgb(rng, npr, hi)}
    if kind in ("point", "spot"):
        args["position"] = v_vec(rng, npr, 3 * scale, target) if rng.random() < 0.9 else tuple(target)
        args["attenuation"] = v_attenuation(rng, npr)
    if kind in ("directional", "spot"):
        args["direction"] = v_dir(rng, npr)
    if kind == "spot":
        args["cutoff"] = rng.choice((0.0, 90.0, 180.0, 30.0, rng.uniform(0, 180)))
        args["exponent"] = rng.choice((0.0, 1.0, 8.0, 1e4, rng.uniform(0, 100)))
    return {"kind": kind, **args}


def v_camera(rng, npr, target, scale: float) -> dict:
    t = np.asarray(target, float)
    r = rng.random()
    eye = t + npr.normal(size=3) * scale * (rng.choice((3.0, 0.3, 30.0)) if r < 0.9 else 1e-3)
    if np.array_equal(eye, t):
        eye = t + np.array([0.0, 0.0, scale * 3])
    view = t - eye
    up = npr.normal(size=3)
    up -= view * (up @ view) / (view @ view)  # perpendicular to the view, never parallel
    if not np.linalg.norm(up) > 1e-3 * np.linalg.norm(view) or not np.isfinite(up).all():
        up = np.cross(view, [1.0, 0.0, 0.0]) if abs(view[0]) < 0.9 * np.linalg.norm(view) else np.cross(view, [0, 1, 0])
    return {
        "eye": tuple(float(x) for x in eye),
        "target": tuple(float(x) for x in t),
        "up": tuple(float(x) for x in up),
        "fov": rng.choice((45.0, 1e-3, 179.9, rng.uniform(1, 170))),
        "width": rng.randint(1, 16),
        "height": rng.randint(1, 16),
    }


def _rotation(npr) -> np.ndarray:
    """The rotation of a random unit quaternion (uniform over rotations)."""
    q = npr.normal(size=4)
    w, x, y, z = q / np.linalg.norm(q)
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])  # fmt: skip


def v_intrinsics(rng, npr, target, scale: float) -> dict:
    """``Camera.from_intrinsics`` arguments: plausible focal lengths, an off-centre principal point
    (sometimes outside the image), a random rotation, the eye placed so the principal ray meets
    ``target``."""
    w, h = rng.randint(1, 16), rng.randint(1, 16)
    fov = rng.choice((60.0, rng.uniform(5, 150), 1.0, 170.0))
    fx = (h / 2) / math.tan(math.radians(fov) / 2)
    fy = fx * rng.choice((1.0, 1.0, rng.uniform(0.5, 2.0)))
    cx, cy = ((n / 2 - 0.5) + rng.choice((0.0, npr.normal() * n * 0.3, rng.uniform(-n, n), -0.5 * n - 3))
              for n in (w, h))  # fmt: skip
    k = np.array([[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]])
    form = rng.randrange(6)
    if form == 0:
        k_arg = k.tolist()
    elif form == 1:
        k_arg = k.astype(np.float32)
    elif form == 2 and round(fx) >= 1 and round(fy) >= 1:
        k_arg = np.round(k).astype(rng.choice(("i8", "i4", "u2")))  # integer pixels, as some datasets store K
    elif form == 3:
        k_arg = np.asfortranarray(k)
    else:
        k_arg = k
    args = {"K": k_arg, "width": w, "height": h}
    convention = rng.choice(("opencv", "opengl"))
    if rng.random() < 0.1:  # no pose: the identity, the eye at the origin looking along +z (or -z)
        if convention == "opengl" or rng.random() < 0.5:
            args["convention"] = convention
        return args
    r = _rotation(npr)
    forward = r[:, 2] if convention == "opencv" else -r[:, 2]
    m = np.eye(4)
    m[:3, :3] = r
    m[:3, 3] = np.asarray(target, float) - forward * scale * rng.choice((3.0, 0.3, 30.0))
    # Rounded to float32 (a pose read from a float32 file) stays rigid within the 1e-6 tolerance.
    args["pose"] = rng.choice((m, m, m.tolist(), m.astype(np.float32)))
    if convention == "opengl" or rng.random() < 0.5:
        args["convention"] = convention
    return args


def v_orthographic(rng, npr, target, scale: float) -> dict:
    """``OrthographicCamera`` arguments: a look-at view spanning about the scene's size."""
    args = v_camera(rng, npr, target, scale)
    del args["fov"]
    args["view_height"] = scale * rng.choice((2.0, 4.0, _log_uniform(rng, 0.1, 10.0), 1e-3, 1e3))
    return args


def v_points(rng, npr, target, scale: float):
    """Points for ``camera.project``: (N, 3) around the target, in any legal form."""
    n = rng.choice((0, 1, 4, 9))
    p = np.asarray(target, float) + npr.normal(size=(n, 3)) * scale * rng.choice((1.0, 10.0))
    return _layout(rng, p, ("f4", "f8", "i8")) if n else np.zeros((0, 3))


# ---------------------------------------------------------------------------------------------
# Cases


def _maybe_wild(rng, npr, args: dict, kinds: dict, p: float) -> set:
    """Replaces each argument by a wild value with probability ``p``; returns the names replaced."""
    replaced = set()
    for name, kind in kinds.items():
        if rng.random() < p:
            value = wild(rng, npr, kind, args.get(name))
            if name == "threads" and isinstance(value, (int, np.integer)) and not isinstance(value, bool) and value > 2:
                # Never ask for more than 2 real threads on a shared machine: render(threads=2**63)
                # tries to start them all (a finding, see README.md); 2**64 takes the overflow path.
                value = 2**64
            args[name] = value
            replaced.add(name)
    return replaced


MESH_KINDS = {"vertices": "array", "faces": "array", "normals": "array", "uvs": "array", "colors": "array"}
MATERIAL_KINDS = {
    "emissive": "rgb", "ambient": "rgb", "diffuse": "rgb", "specular": "rgb", "shininess": "real",
    "specular_model": "any",
}  # fmt: skip
LIGHT_KINDS = {
    "intensity": "rgb", "position": "vec3", "direction": "dir", "attenuation": "vec3", "cutoff": "real",
    "exponent": "real",
}  # fmt: skip
CAMERA_KINDS = {"eye": "vec3", "target": "vec3", "up": "vec3", "fov": "real", "width": "int", "height": "int"}
INTRINSICS_KINDS = {"K": "K", "width": "int", "height": "int", "pose": "pose", "convention": "convention"}
ORTHOGRAPHIC_KINDS = {**{k: v for k, v in CAMERA_KINDS.items() if k != "fov"}, "view_height": "view_height"}
#: The three camera constructors: (label, constructor, valid arguments, argument kinds).
CAMERAS = {
    "look_at": ("Camera", pt.Camera, v_camera, CAMERA_KINDS),
    "intrinsics": ("Camera.from_intrinsics", pt.Camera.from_intrinsics, v_intrinsics, INTRINSICS_KINDS),
    "orthographic": ("OrthographicCamera", pt.OrthographicCamera, v_orthographic, ORTHOGRAPHIC_KINDS),
}
RENDER_KINDS = {"spp": "int", "outputs": "any", "seed": "int", "threads": "int", "progress": "any"}


def generate(rng) -> dict:
    """One input: a scene description with some arguments made wild."""
    npr = np.random.default_rng(rng.getrandbits(64))
    p = rng.choice((0.0, 0.02, 0.05, 0.1, 0.3))  # 0: an all-valid case
    case: dict = {"meshes": [], "materials": [], "lights": [], "instances": [], "set_material": []}
    for _ in range(rng.choice((0, 1, 1, 1, 2, 3))):
        args = v_mesh(rng, npr)
        case["meshes"].append({"args": args, "wild": _maybe_wild(rng, npr, args, MESH_KINDS, p)})
    for _ in range(rng.randint(0, 3)):
        args = v_material(rng, npr)
        kinds = {"color": "rgb"} if "preset" in args else MATERIAL_KINDS
        case["materials"].append({"args": args, "wild": _maybe_wild(rng, npr, args, kinds, p)})
    transforms = []
    for _ in range(rng.randint(0, 3) if case["meshes"] else 0):
        t = v_transform(rng, npr)
        args = {
            "mesh": rng.randrange(len(case["meshes"])),
            "material": rng.randrange(len(case["materials"])) if case["materials"] and rng.random() < 0.8 else None,
            "transform": t,
        }
        w = _maybe_wild(rng, npr, args, {"mesh": "any", "material": "any", "transform": "array"}, p)
        case["instances"].append({"args": args, "wild": w})
        transforms.append(t)
    # Aim the camera and lights at the first instance, at its scale.
    target, scale = np.zeros(3), 1.0
    if transforms and isinstance(transforms[0], np.ndarray):
        m = np.asarray(transforms[0], float)
        target, scale = m[:3, 3], max(float(np.abs(np.linalg.det(m[:3, :3]))) ** (1 / 3), 1e-30)
    for _ in range(rng.randint(0, 4)):
        args = v_light(rng, npr, target, scale)
        kinds = {k: v for k, v in LIGHT_KINDS.items() if k in args}
        case["lights"].append({"args": args, "wild": _maybe_wild(rng, npr, args, kinds, p)})
    if rng.random() < 4 * p:
        case["lights"].append({"args": {"kind": "object", "light": wild(rng, npr)}, "wild": {"light"}})
    scene = {"bvh": rng.choice(pt.BVH_PRESETS), "background": v_vec(rng, npr, 1.0)}
    case["scene"] = {"args": scene, "wild": _maybe_wild(rng, npr, scene, {"bvh": "any", "background": "rgb"}, p)}
    for _ in range(rng.choice((0, 0, 1)) if case["instances"] else 0):
        args = {
            "instance_id": rng.randrange(len(case["instances"])),
            "material": rng.randrange(len(case["materials"])) if case["materials"] else None,
        }
        w = _maybe_wild(rng, npr, args, {"instance_id": "int", "material": "any"}, 2 * p)
        case["set_material"].append({"args": args, "wild": w})
    kind = rng.choice(sorted(CAMERAS))
    _, _, valid, kinds = CAMERAS[kind]
    cam = valid(rng, npr, target, scale)
    case["camera"] = {"kind": kind, "args": cam, "wild": _maybe_wild(rng, npr, cam, {k: v for k, v in kinds.items()
                                                                                     if k in cam}, p)}
    points = {"points": v_points(rng, npr, target, scale)}
    case["camera"]["project"] = {"args": points, "wild": _maybe_wild(rng, npr, points, {"points": "points"}, 2 * p)}
    outputs = rng.sample(pt.OUTPUTS, rng.randint(1, len(pt.OUTPUTS)))
    if "position" not in outputs and rng.random() < 0.4:  # more hits to project back (at 1 spp)
        outputs.append("position")
    render = {
        "spp": rng.choice((1, 1, 2, 3, 4, MAX_SPP)),
        "outputs": rng.choice((outputs, tuple(outputs), outputs[0], list(pt.OUTPUTS))),
        "seed": rng.choice((0, 1, 2**64 - 1, 2**64 + 5, rng.getrandbits(64))),
        "threads": rng.choice((None, 1, 2)),
        "progress": rng.choice((None, None, "count", "raise")),
    }
    case["render"] = {"args": render, "wild": _maybe_wild(rng, npr, render, RENDER_KINDS, p)}
    case["second_render"] = rng.random() < 0.2
    if rng.random() < 0.3:
        shape = rng.choice(((3,), (5, 3), (2, 2, 3)))
        args = {
            "material": rng.randrange(len(case["materials"])) if case["materials"] else None,
            "w_in": npr.normal(size=shape),
            "w_out": npr.normal(size=shape),
            "normal": rng.choice(((0.0, 0.0, 1.0), npr.normal(size=3))),
        }
        kinds = {"material": "any", "w_in": "dir", "w_out": "dir", "normal": "dir"}
        case["brdf"] = {"args": args, "wild": _maybe_wild(rng, npr, args, kinds, p)}
    return case


def write(case: dict, workdir: Path) -> None:
    """Nothing to write: a crash's culprit is rebuilt from its seed and index by the supervisor."""


def describe(case: dict) -> str:
    """The input as Python reprs (numpy arrays abbreviated past 60 items)."""
    with np.printoptions(threshold=60, precision=17):
        return "\n".join(f"{k}: {v!r}" for k, v in case.items())


# ---------------------------------------------------------------------------------------------
# Oracle


def _names_in(message: str, names: set) -> bool:
    return any(re.search(rf"(?<![A-Za-z0-9_]){re.escape(n)}(?![A-Za-z0-9_])", message) for n in names)


class _Run:
    """Executes one case, recording which wild values were accepted."""

    def __init__(self) -> None:
        self.accepted_wild: list[str] = []
        self.refused = 0  # calls that raised an acceptable TypeError or ValueError

    def call(self, label: str, fn, args: dict, wild: set):
        """``fn(**args)``, or None when it raised an acceptable error; Violation otherwise."""
        try:
            result = fn(**args)
        except (KeyboardInterrupt, SystemExit):
            raise
        except Sentinel:
            if label == "render" and args.get("progress") is not None:
                return None
            raise
        except BaseException as exc:  # PanicException derives from BaseException
            detail = f"{label}({_short(args)}) wild={sorted(wild)}: {type(exc).__name__}: {exc}"
            if not isinstance(exc, (TypeError, ValueError)):
                raise Violation(_harness.signature_of(f"{label}: wrong exception type", exc), detail) from None
            if not wild:
                tag = "all-valid" if not self.accepted_wild else "wild accepted earlier"
                sig = _harness.signature_of(f"{label}: valid input rejected [{tag}]", exc)
                raise Violation(sig, f"{detail}; accepted wild values: {self.accepted_wild}") from None
            blame = set(wild)
            for group in TIED:
                if group & wild:
                    blame |= group
            if not _names_in(str(exc), blame):
                sig = _harness.signature_of(f"{label}: message names no wild argument", exc)
                raise Violation(sig, detail) from None
            self.refused += 1
            return None
        self.accepted_wild += [f"{label}.{n}={_short(args[n])}" for n in sorted(wild)]
        return result


def _short(value: object) -> str:
    with np.printoptions(threshold=12, precision=6):
        text = repr(value)
    return text if len(text) <= 300 else text[:297] + "..."


def _progress(mode):
    if not isinstance(mode, str):
        return mode  # a wild value
    if mode == "count":
        return lambda done, total: None
    if mode == "raise":

        def stop(done, total):
            raise Sentinel("stop")

        return stop
    return mode


def _tag(run: _Run) -> str:
    return "all-valid" if not run.accepted_wild else "wild accepted"


def _check_frame(run: _Run, frame, names, camera, scene, meshes_by_instance, spp: int, rotation) -> None:
    h, w = camera.height, camera.width
    tag = _tag(run)
    detail = f"accepted wild values: {run.accepted_wild}"
    wanted = {names} if isinstance(names, str) else set(names)
    for name, shape, dtype in (
        ("color", (h, w, 3), np.float32),
        ("depth", (h, w), np.float32),
        ("depth_z", (h, w), np.float32),
        ("position", (h, w, 3), np.float32),
        ("alpha", (h, w), np.float32),
        ("normal", (h, w, 3), np.float32),
        ("normal_camera", (h, w, 3), np.float32),
        ("uv", (h, w, 2), np.float32),
        ("albedo", (h, w, 3), np.float32),
        ("instance_id", (h, w), np.int32),
        ("primitive_id", (h, w), np.int32),
    ):
        a = getattr(frame, name)
        if (a is not None) != (name in wanted):
            raise Violation(f"render: output {name} presence", f"wanted {sorted(wanted)}")
        if a is not None and (a.shape != shape or a.dtype != dtype):
            raise Violation(f"render: output {name} shape/dtype", f"{a.shape} {a.dtype}, want {shape} {dtype}")
    miss = None
    if frame.depth is not None:
        d = frame.depth
        if np.isnan(d).any() or (d <= 0).any() or np.isneginf(d).any():
            raise Violation(f"render: depth not > 0 or inf [{tag}]", f"{d[~(d > 0)][:5]}; {detail}")
        miss = np.isinf(d)
    if frame.instance_id is not None:
        iid = frame.instance_id
        if iid.min() < -1 or iid.max() >= len(meshes_by_instance):
            raise Violation("render: instance_id out of range", f"{iid.min()}..{iid.max()}")
        if miss is not None and not np.array_equal(miss, iid == -1):
            raise Violation("render: instance_id -1 differs from depth inf", detail)
        miss = iid == -1 if miss is None else miss
        if frame.primitive_id is not None:
            pid = frame.primitive_id
            if not np.array_equal(pid == -1, iid == -1):
                raise Violation("render: primitive_id -1 differs from instance_id -1", detail)
            for k, mesh in enumerate(meshes_by_instance):
                sel = pid[iid == k]
                if sel.size and (sel.min() < 0 or sel.max() >= mesh.triangle_count):
                    raise Violation("render: primitive_id out of range", f"instance {k}: {sel.min()}..{sel.max()}")
    elif frame.primitive_id is not None:
        pid = frame.primitive_id
        if pid.min() < -1:
            raise Violation("render: primitive_id < -1", f"{pid.min()}")
        miss = pid == -1 if miss is None else miss
    if miss is None and frame.depth_z is not None:
        miss = np.isinf(frame.depth_z)
    if miss is None and frame.position is not None:
        miss = np.isnan(frame.position).all(axis=-1)
    if frame.color is not None:
        c = frame.color
        if not np.isfinite(c).all():
            what = "NaN" if np.isnan(c).any() else "inf"
            where = np.argwhere(~np.isfinite(c))[:3].tolist()
            raise Violation(f"render: color has {what} [{tag}]", f"at {where}; {detail}")
        low = np.minimum(np.float32(scene.background), 0)
        if (c < low * (1 + 1e-6)).any():  # the mean of spp samples may round 1 ulp below
            raise Violation(f"render: color < min(background, 0) [{tag}]", f"{c.min()}; {detail}")
        # Above 1 spp the auxiliary outputs come from the centre ray only, colour from all samples.
        if miss is not None and spp == 1:
            if (c[~miss] < 0).any():
                raise Violation(f"render: color < 0 on a hit [{tag}]", f"{c[~miss].min()}; {detail}")
            if miss.any() and np.any(c[miss] != np.float32(scene.background)):
                raise Violation("render: color on a miss is not the background", f"{c[miss][:2]} {scene.background}")
    if frame.uv is not None and miss is not None and not np.isnan(frame.uv[miss]).all():
        raise Violation("render: uv not NaN on a miss", detail)
    if frame.albedo is not None:
        a = frame.albedo
        if miss is not None:
            if not (np.isfinite(a[~miss]).all() and (a[~miss] >= 0).all()):
                raise Violation(f"render: albedo not finite >= 0 on a hit [{tag}]", detail)
            if np.any(a[miss] != np.float32(scene.background)):
                raise Violation("render: albedo on a miss is not the background", detail)
    if frame.normal is not None:
        n = frame.normal
        if not np.isfinite(n).all():
            raise Violation(f"render: normal not finite [{tag}]", detail)
        length = np.linalg.norm(n, axis=-1)
        if miss is not None:
            if np.any(np.abs(length[~miss] - 1) > 1e-3):
                raise Violation(f"render: normal not unit on a hit [{tag}]", f"{length[~miss].min()}; {detail}")
            if np.any(n[miss] != 0):
                raise Violation("render: normal not zero on a miss", detail)
    ref = _reference(camera, scene) if spp == 1 and miss is not None and scene.instances else None
    _check_camera_outputs(frame, camera, rotation, miss, spp, scene, ref, tag, detail)
    if ref is not None:
        _check_reference(frame, camera, ref, miss, tag, detail)


EPS32 = float(np.finfo(np.float32).eps)
EPS64 = float(np.finfo(np.float64).eps)


def _look_at_axes(eye, target, up) -> np.ndarray:
    """The documented OpenCV axes of a look-at camera as the columns of a 3x3: forward =
    normalize(target - eye), right = normalize(forward x up), down = forward x right."""
    forward = np.subtract(target, eye)
    forward = forward / np.linalg.norm(forward)
    right = np.cross(forward, up)
    right = right / np.linalg.norm(right)
    return np.stack([right, np.cross(forward, right), forward], axis=1)


def _ray_error(camera, eps: float):
    """How far a pixel-centre ray built in arithmetic of unit roundoff ``eps`` can stray, per pixel:
    ``(px_per_radian, angle)`` for a perspective camera (the angle bounds the rounding of
    ``top_left + x du + y dv``; one radian moves ``f |d|^2`` pixels at the pixel whose unnormalised
    direction is ``d``), ``(px_per_unit, None)`` for an orthographic one (rays are parallel)."""
    k = camera.K
    fx, fy, cx, cy = k[0, 0], k[1, 1], k[0, 2], k[1, 2]
    if isinstance(camera, pt.OrthographicCamera):
        return fx, None
    w, h = camera.width, camera.height
    u = (np.arange(w)[None, :] - cx) / fx
    v = (np.arange(h)[:, None] - cy) / fy
    n2 = 1 + u * u + v * v
    span = math.sqrt(1 + ((0.5 + cx) / fx) ** 2 + ((0.5 + cy) / fy) ** 2) + w / fx + h / fy
    return max(fx, fy) * n2, 16 * eps * span / np.sqrt(n2)


def _skew(camera) -> float:
    """How far ``R^T`` is from inverting the camera's rotation ``R`` (bounds the relative error)."""
    r = camera._frame()[1]
    return 3 * float(np.abs(r.T @ r - np.eye(3)).max())


def _pixel_tolerance(camera, eps: float, e_pos, depth, select=Ellipsis):
    """Pixels a point known to ``e_pos`` world units, at ``depth`` along its pixel-centre ray, can
    project away from that pixel's centre (the pixels ``select`` picks) when the ray is built with
    unit roundoff ``eps``. ``project`` inverts the rotation by its transpose, so a pose that is
    rigid only within the 1e-6 tolerance (a float32 pose) moves a point by ``|R^T R - I|`` of its
    camera-frame coordinates."""
    scale, angle = _ray_error(camera, eps)
    skew = _skew(camera)
    if angle is None:  # orthographic: origins and the axis rounded, then the point
        vh = camera.view_height
        e_origin = 16 * eps * vh * (camera.width + camera.height) / camera.height
        return scale * (e_pos + e_origin + (16 * eps + skew) * (depth + vh * (camera.width + camera.height)))
    with np.errstate(divide="ignore", invalid="ignore"):
        return scale[select] * (angle[select] + skew + e_pos / depth)


def _check_camera(run: _Run, camera, c: dict, tag: str) -> np.ndarray:
    """Read-backs of an accepted camera (K, pose, axes) and ``project`` against the camera's own
    f64 rays; returns the camera's rotation (world from camera, in its convention)."""
    args, wild = c["args"], c["wild"]
    try:
        k, pose = camera.K, camera.world_from_camera
        d = camera.ray_directions()
        ortho = isinstance(camera, pt.OrthographicCamera)
        origins = camera.ray_origins() if ortho else np.broadcast_to(np.array(camera.eye), d.shape)
    except BaseException as exc:  # an accepted camera must read back
        raise Violation(_harness.signature_of(f"camera read-back raised [{tag}]", exc), repr(exc)) from None
    if c["kind"] == "intrinsics":
        if "K" not in wild and not np.array_equal(k, np.asarray(args["K"], dtype=np.float64)):
            raise Violation("Camera.K differs from the K given", f"{k.tolist()} vs {args['K']!r}")
        given = np.eye(4) if args.get("pose") is None else np.asarray(args["pose"], dtype=np.float64)
        if "pose" not in wild and not np.array_equal(pose, given):
            raise Violation("Camera.world_from_camera differs from the pose given", f"{pose.tolist()}")
        rotation = given[:3, :3] if "pose" not in wild else pose[:3, :3]
    else:
        rotation = _look_at_axes(camera.eye, camera.target, camera.up)
        if np.abs(pose[:3, :3] - rotation).max() > 1e-9:
            raise Violation("Camera.world_from_camera is not the documented look-at basis", f"{pose.tolist()}")
    if not (np.isfinite(d).all() and np.isfinite(origins).all()):
        raise Violation(f"Camera.ray_directions/ray_origins not finite [{tag}]", f"{camera!r}")
    if not ortho:
        # The core stores the image plane (K^-1 in the camera's axes) in float32: a K it cannot hold
        # renders NaN rays, an image of misses whatever the scene (rust/scene/camera.rs).
        fx, fy, cx, cy = k[0, 0], k[1, 1], k[0, 2], k[1, 2]
        with np.errstate(over="ignore"):
            plane = np.array([1 / fx, 1 / fy, (0.5 + cx) / fx, (0.5 + cy) / fy], dtype=np.float32)
        if not np.isfinite(plane).all():
            raise Violation(f"Camera accepted whose float32 image plane overflows [{tag}]",
                            f"1/fx, 1/fy, (0.5 + cx)/fx, (0.5 + cy)/fy = {plane.tolist()}; {camera!r}")
    # project(origin + t direction) is the pixel's centre (u, v) = (j, i), in f64 (t as large as the
    # eye, so that the difference from the eye keeps its digits).
    h, w = camera.height, camera.width
    t = max(1.0, float(np.linalg.norm(camera.eye)))
    uv = camera.project((origins + t * d).reshape(-1, 3)).reshape(h, w, 2)
    jj, ii = np.meshgrid(np.arange(w), np.arange(h))
    err = np.hypot(uv[..., 0] - jj, uv[..., 1] - ii)
    e_pos = 16 * EPS64 * (np.linalg.norm(origins, axis=-1) + t)
    tol = 1e-6 + _pixel_tolerance(camera, EPS64, e_pos, t)
    axial = t * np.abs(d @ camera._frame()[1][:, 2])
    behind = e_pos + _skew(camera) * t >= axial  # within rounding of the eye plane: any pixel, or NaN
    bad = ~((err <= tol) | behind)
    if bad.any():
        where = tuple(np.argwhere(bad)[0])
        raise Violation(f"Camera.project(ray) is not its pixel centre [{tag}]",
                        f"pixel {where}: {uv[where].tolist()} (error {err[where]:.3g} px, tolerance {tol[where]:.3g}); "
                        f"{camera!r}")  # fmt: skip
    # project of any points: (N, 2) float64, NaN exactly behind the camera (and nowhere else).
    p = c["project"]
    uv = run.call("Camera.project", camera.project, p["args"], p["wild"])
    if uv is not None and "points" not in p["wild"]:
        pts = np.asarray(p["args"]["points"], dtype=np.float64).reshape(-1, 3)
        if not (isinstance(uv, np.ndarray) and uv.shape == (len(pts), 2) and uv.dtype == np.float64):
            raise Violation("Camera.project: wrong shape/dtype", f"{getattr(uv, 'shape', None)} for {len(pts)} points")
        z = (pts - np.array(camera.eye)) @ camera._frame()[1][:, 2]  # along the viewing axis
        near = np.abs(z) <= 1e-9 * (np.linalg.norm(pts, axis=1) + np.linalg.norm(camera.eye))
        behind = (z < 0) if ortho else (z <= 0)
        if np.any((np.isnan(uv).any(axis=1) != behind)[~near]):
            raise Violation("Camera.project: NaN not exactly behind the camera", f"z={z.tolist()} uv={uv.tolist()}")
    return rotation


def _check_camera_outputs(frame, camera, rotation, miss, spp: int, scene, ref, tag: str, detail: str) -> None:
    """depth_z, position, alpha and normal_camera against depth, the hits and the camera."""
    ortho = isinstance(camera, pt.OrthographicCamera)
    hit = None if miss is None else ~miss
    if frame.depth_z is not None:
        z = frame.depth_z
        if np.isnan(z).any() or (z <= 0).any():
            raise Violation(f"render: depth_z not > 0 or inf [{tag}]", f"{z[~(z > 0)][:5]}; {detail}")
        if miss is not None and not np.array_equal(np.isinf(z), miss):
            raise Violation(f"render: depth_z inf differs from the misses [{tag}]", detail)
        if frame.depth is not None and hit is not None and hit.any():
            dz, d = z[hit].astype(np.float64), frame.depth[hit].astype(np.float64)
            if ortho and np.any(np.abs(dz - d) > 4 * EPS32 * d):
                raise Violation(f"render: orthographic depth_z != depth [{tag}]", f"{dz[:3]} {d[:3]}; {detail}")
            if not ortho and np.any(dz > d):
                # depth_z = depth cos <= depth; an excess of an ulp or two is rounding (its own kind).
                bad = dz > d
                rounding = np.all(dz[bad] <= d[bad] * (1 + 2 * EPS32))
                size = "by float32 rounding (<= 2 ulp)" if rounding else "(more than 2 ulp)"
                raise Violation(f"render: depth_z > depth {size} [{tag}]", f"{dz[bad][:3]} > {d[bad][:3]}; {detail}")
    if frame.position is not None:
        pos = frame.position
        if hit is not None and not (np.isfinite(pos[hit]).all() and np.isnan(pos[miss]).all()):
            raise Violation(f"render: position not finite on hits and NaN on misses [{tag}]", detail)
    if frame.alpha is not None:
        a = frame.alpha
        if not (np.isfinite(a).all() and (a >= 0).all() and (a <= 1).all()):
            raise Violation(f"render: alpha not in [0, 1] [{tag}]", f"{a.min()}..{a.max()}; {detail}")
        if spp == 1 and miss is not None and not np.array_equal(a, (~miss).astype(np.float32)):
            raise Violation(f"render: alpha at 1 spp is not 1 on hits and 0 on misses [{tag}]", detail)
    if frame.normal_camera is not None:
        n = frame.normal_camera
        if not np.isfinite(n).all():
            raise Violation(f"render: normal_camera not finite [{tag}]", detail)
        if miss is not None:
            length = np.linalg.norm(n, axis=-1)
            if np.any(np.abs(length[hit] - 1) > 1e-3):
                raise Violation(f"render: normal_camera not unit on a hit [{tag}]", f"{length[hit].min()}; {detail}")
            if np.any(n[miss] != 0):
                raise Violation("render: normal_camera not zero on a miss", detail)
        if frame.normal is not None:
            want = frame.normal.astype(np.float64) @ rotation
            if np.abs(n - want).max(initial=0) > 1e-4:
                raise Violation(f"render: normal_camera is not the normal in the camera's axes [{tag}]",
                                f"max error {np.abs(n - want).max():.3g}; {detail}")
        # The normal faces the viewer: in the camera frame too, n . ray <= 0 (grazing hits round).
        ray = camera.ray_directions() @ rotation
        if hit is not None and np.any(np.sum(n * ray, axis=-1)[hit] > 1e-3):
            raise Violation(f"render: normal_camera faces away from the camera [{tag}]", detail)
    if spp == 1 and frame.position is not None and hit is not None and hit.any():
        _check_projection(frame, camera, hit, scene, ref, tag, detail)


def _triangles(scene) -> np.ndarray:
    """Every instance's triangles in world space, (T, 3, 3) float64."""
    tris = [(mesh.vertices.astype(np.float64) @ m[:3, :3].T + m[:3, 3])[mesh.faces] for mesh, _, m in scene.instances]
    return np.concatenate(tris) if tris else np.zeros((0, 3, 3))


def _scene_extent(scene) -> tuple[np.ndarray, float]:
    """The centre and diagonal of the triangles' bounds (render space is centred there). Not
    ``Scene.bounds()``: it raises numpy's ValueError for a mesh without faces (a finding)."""
    pts = _triangles(scene).reshape(-1, 3)
    if not len(pts):
        return np.zeros(3), 0.0
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    return (lo + hi) / 2, float(np.linalg.norm(hi - lo))


def _check_projection(frame, camera, hit, scene, ref, tag: str, detail: str) -> None:
    """At 1 spp, ``camera.project(position)`` at a hit is the pixel's centre ``(j, i)``: within
    1e-2 px, plus what float32 rounding allows. The position is float32 (rounded relative to its
    magnitude, the eye's distance from the scene and the scene's size: render space is centred on
    the scene) and the ray is built in float32, so a narrow field of view or a camera far from a
    tiny scene moves the hit by more than 1e-2 px; the bound is ``_pixel_tolerance``'s. The hit point
    is interpolated from the vertices, whose rounding moves it by 1 / |cos| more on an oblique
    triangle (``slant``, from the f64 reference)."""
    ii, jj = np.nonzero(hit)
    pos = frame.position[hit].astype(np.float64)
    uv = camera.project(pos)
    centre, extent = _scene_extent(scene)
    rel = pos - np.array(camera.eye)
    axial = np.abs(rel @ camera._frame()[1][:, 2])  # from the eye plane
    dist = axial if isinstance(camera, pt.OrthographicCamera) else np.linalg.norm(rel, axis=1)  # along the ray
    e_pos = 32 * EPS32 * (np.linalg.norm(pos, axis=1) + extent + np.linalg.norm(np.subtract(camera.eye, centre)) + dist)
    e_pos = e_pos * (ref["slant"][hit] if ref is not None else 1e3)
    tol = 1e-2 + _pixel_tolerance(camera, EPS32, e_pos, dist, hit)
    err = np.hypot(uv[:, 0] - jj, uv[:, 1] - ii)
    behind = e_pos + _skew(camera) * dist >= axial  # within rounding of the eye plane: any pixel, or NaN
    bad = ~((err <= tol) | behind)
    if bad.any():
        k = int(np.argmax(bad))
        raise Violation(f"render: project(position) is not the pixel centre [{tag}]",
                        f"pixel ({ii[k]}, {jj[k]}) projects to {uv[k].tolist()} (error {err[k]:.3g} px, tolerance "
                        f"{tol[k]:.3g}); {detail}")  # fmt: skip


def _reference(camera, scene) -> dict:
    """The f64 pixel-centre rays of the camera's own description (``ray_directions``,
    ``ray_origins``) against every triangle, per pixel: ``sure_hit`` (the crossing is inside a
    triangle by more than float32 rounding can move it), ``sure_miss`` (outside every triangle by
    as much), the nearest sure hit's distance ``t_hit`` and its ``margin``, the nearest distance any
    triangle not surely missed allows ``t_any``, and ``slant``, 1 / |cos| of the most oblique such
    triangle (rounding in a hit point grows with it). Zero-area triangles are never hit (documented)."""
    h, w = camera.height, camera.width
    d = camera.ray_directions().reshape(-1, 3)
    ortho = isinstance(camera, pt.OrthographicCamera)
    o = camera.ray_origins().reshape(-1, 3) if ortho else np.broadcast_to(np.array(camera.eye), d.shape)
    tri = _triangles(scene)
    if not len(tri):
        inf = np.full((h, w), np.inf)
        return {"sure_hit": np.zeros((h, w), bool), "sure_miss": np.ones((h, w), bool), "t_hit": inf, "t_any": inf,
                "margin": np.zeros((h, w)), "slant": np.ones((h, w))}  # fmt: skip
    centre, extent = _scene_extent(scene)
    a, b, c = tri[:, 0], tri[:, 1], tri[:, 2]
    with np.errstate(all="ignore"):
        n = np.cross(b - a, c - a)
        area2 = np.linalg.norm(n, axis=1)
        nhat = n / area2[:, None]
        nd = d @ nhat.T  # (rays, triangles): the cosine
        t = (np.sum(a * nhat, axis=1)[None, :] - o @ nhat.T) / nd
        p = o[:, None, :] + t[..., None] * d[:, None, :]
        # Signed distance of the crossing from each edge's line, in the plane (> 0 inside).
        inside = np.full(t.shape, np.inf)
        for q0, q1 in ((a, b), (b, c), (c, a)):
            e = q1 - q0
            dist = np.sum(np.cross(e[None], p - q0[None]) * nhat[None], axis=-1) / np.linalg.norm(e, axis=1)[None]
            inside = np.minimum(inside, dist)
        _, angle = _ray_error(camera, EPS32)
        angle = 16 * EPS32 if angle is None else angle.reshape(-1)[:, None]
        e_origin = 0.0 if not ortho else 16 * EPS32 * camera.view_height * (w + h) / h
        slant = 1 / np.maximum(np.abs(nd), 1e-3)
        margin = slant * (32 * EPS32 * (extent + np.linalg.norm(o - centre, axis=1)[:, None] + np.abs(t))
                          + np.abs(t) * angle + e_origin)  # fmt: skip
        grazing = np.abs(nd) < 1e-3
        hit = (t > margin) & (inside > margin) & ~grazing
        missed = (t < -margin) | (inside < -margin) | (area2 == 0)[None, :]
        nearest = np.argmin(np.where(hit, t, np.inf), axis=1)
        ref = {
            "sure_hit": hit.any(axis=1),
            "sure_miss": missed.all(axis=1),
            "t_hit": np.where(hit, t, np.inf).min(axis=1),
            "margin": np.take_along_axis(margin, nearest[:, None], axis=1)[:, 0],
            "t_any": np.where(missed, np.inf, np.maximum(t - margin, 0)).min(axis=1),
            "slant": np.where(missed, 1.0, np.nan_to_num(slant, nan=1e3)).max(axis=1),
        }
    return {k: v.reshape(h, w) for k, v in ref.items()}


def _check_reference(frame, camera, ref: dict, miss, tag: str, detail: str) -> None:
    """At 1 spp: hits and misses, and the depth, against the f64 reference (``_reference``)."""
    sure_hit, sure_miss = ref["sure_hit"], ref["sure_miss"]
    if np.any(sure_hit & miss):
        i, j = np.argwhere(sure_hit & miss)[0]
        raise Violation(f"render: a miss where the f64 reference surely hits [{tag}]",
                        f"pixel ({i}, {j}) at distance {ref['t_hit'][i, j]:.6g}; {camera!r}; {detail}")
    if np.any(sure_miss & ~miss):
        i, j = np.argwhere(sure_miss & ~miss)[0]
        raise Violation(f"render: a hit where the f64 reference surely misses [{tag}]",
                        f"pixel ({i}, {j}); {camera!r}; {detail}")
    if frame.depth is not None:
        t_hit, t_any, margin = ref["t_hit"], ref["t_any"], ref["margin"]
        dep = frame.depth.astype(np.float64)
        check = sure_hit & ~miss
        bad = check & ((dep > t_hit + 2 * margin + 1e-6 * t_hit) | (dep < t_any - 1e-6 * t_any))
        if bad.any():
            i, j = np.argwhere(bad)[0]
            raise Violation(f"render: depth differs from the f64 reference [{tag}]",
                            f"pixel ({i}, {j}): {dep[i, j]:.9g}, nearest sure hit {t_hit[i, j]:.9g}, nearest "
                            f"candidate {t_any[i, j]:.9g}; {camera!r}; {detail}")  # fmt: skip


LIGHT_CLASSES = {
    "ambient": pt.AmbientLight,
    "directional": pt.DirectionalLight,
    "point": pt.PointLight,
    "spot": pt.SpotLight,
}


def _resolve(value, built: list, index_name: str, wild: set):
    """An argument given as an index into ``built`` (unless it was made wild)."""
    if index_name in wild or value is None:
        return value
    return built[value]


def check(case: dict, workdir: Path | None = None) -> str:
    """Builds and renders the case, applying the oracle to every call; raises Violation on a failure,
    else names the outcome: whether a frame was rendered and checked, and whether any call refused."""
    run = _Run()
    rendered = 0
    meshes = [run.call("Mesh", pt.Mesh, m["args"], m["wild"]) for m in case["meshes"]]
    materials = []
    for m in case["materials"]:
        args = dict(m["args"])
        if "preset" in args:
            name = args.pop("preset")
            preset = lambda name=name, **a: pt.Material.preset(name, **a)  # noqa: E731
            materials.append(run.call("Material.preset", preset, args, m["wild"]))
        else:
            materials.append(run.call("Material", pt.Material, args, m["wild"]))
    s = case["scene"]
    scene = run.call("Scene", pt.Scene, {"bvh": s["args"]["bvh"]}, s["wild"] & {"bvh"}) or pt.Scene()

    def set_background(background):
        scene.background = background

    run.call("Scene.background", set_background, {"background": s["args"]["background"]}, s["wild"] & {"background"})
    by_instance = []
    ids = []  # the instance id of each described instance, None where add_mesh was not called or refused
    for inst in case["instances"]:
        args, w = dict(inst["args"]), inst["wild"]
        args["mesh"] = _resolve(args["mesh"], meshes, "mesh", w)
        args["material"] = _resolve(args["material"], materials, "material", w)
        ids.append(None)
        if args["mesh"] is None and "mesh" not in w:
            continue  # its Mesh call was (rightly) refused
        if "material" not in w and args["material"] is None and inst["args"]["material"] is not None:
            continue
        iid = run.call("Scene.add_mesh", scene.add_mesh, args, w)
        if iid is not None:
            ids[-1] = iid
            if iid != len(by_instance):
                raise Violation("add_mesh: instance ids not consecutive", f"{iid} after {len(by_instance)}")
            by_instance.append(args["mesh"])
    for light in case["lights"]:
        args = dict(light["args"])
        kind = args.pop("kind")
        if kind == "object":
            run.call("Scene.add_light", scene.add_light, args, light["wild"])
            continue
        built = run.call(LIGHT_CLASSES[kind].__name__, LIGHT_CLASSES[kind], args, light["wild"])
        if built is not None:
            run.call("Scene.add_light", scene.add_light, {"light": built}, set())
    c = case["camera"]
    label, constructor, _, _ = CAMERAS[c.get("kind", "look_at")]
    camera = run.call(label, constructor, c["args"], c["wild"])
    rotation = None if camera is None else _check_camera(run, camera, c, _tag(run))
    r = case["render"]
    args = dict(r["args"])
    args["progress"] = _progress(args["progress"])
    renders = 1 + bool(case["second_render"])
    spp = args["spp"]
    small = not (isinstance(spp, (int, np.integer)) and not isinstance(spp, bool) and spp > MAX_SPP)
    if camera is None or camera.width * camera.height > MAX_PIXELS or not small:
        renders = 0
    for k in range(max(renders, 1)):
        if k == renders - 1 or renders == 0:  # material changes before the last render (BVH reused)
            for sm in case["set_material"]:
                a, w = dict(sm["args"]), sm["wild"]
                a["material"] = _resolve(a["material"], materials, "material", w)
                if a["material"] is None and "material" not in w:
                    continue
                if "instance_id" not in w:
                    a["instance_id"] = ids[a["instance_id"]]
                    if a["instance_id"] is None:
                        continue  # that instance was not added
                run.call("Scene.set_material", scene.set_material, a, w)
        if renders:
            frame = run.call("render", pt.render, {"scene": scene, "camera": camera, **args}, r["wild"])
            if frame is not None:
                rendered += 1
                _check_frame(run, frame, args["outputs"], camera, scene, by_instance, int(spp), rotation)
    if "brdf" in case:
        b = case["brdf"]
        args = dict(b["args"])
        args["material"] = _resolve(args["material"], materials, "material", b["wild"])
        if args["material"] is None and "material" not in b["wild"]:
            args["material"] = pt.Material()
        # brdf takes constant materials only (documented): a textured one is a refusal to expect.
        wild = b["wild"] | ({"material"} if getattr(args["material"], "textured", None) else set())
        out = run.call("brdf", pt.brdf, args, wild)
        if out is not None and (not np.isfinite(out).all() or (out < 0).any()):
            raise Violation("brdf: not finite >= 0", f"{out}; accepted wild: {run.accepted_wild}")
    return f"{'rendered' if rendered else 'no render'}, {'some calls refused' if run.refused else 'all calls accepted'}"


if __name__ == "__main__":
    sys.exit(_harness.main(sys.modules[__name__], __file__))
