"""Fuzzer for phongtrace's Python constructors and ``render``.

Each input is a tiny scene described as plain data: meshes, materials (and presets), the four
light kinds, a Scene (BVH preset, background), instances with transforms, ``set_material``
calls, a camera (at most 16 x 16 pixels), a render call and a ``brdf`` call. Every argument is
drawn either from a *valid* distribution (extreme but legal: intensities up to 1e30, transforms
scaling by 1e-4..1e4 and translating by 1e6, shininess 1e4, NaN or zero vertex normals,
non-contiguous arrays of any real dtype) or is *wild* (None, str, bytes, bool, lists of the wrong
length, numpy arrays of odd dtypes and shapes, nan, inf, 1e308, 10**400, negative, huge ints).

Oracle, per call: it succeeds, or raises TypeError or ValueError (or a subclass) whose message
names one of the wild arguments of that call (or an argument tied to it by a documented rule:
``eye``/``target``/``up``, ``vertices``/``faces``/``normals``); a call whose arguments are all
valid must succeed. A render must return finite outputs of the documented shapes and dtypes:
colour >= 0 on hits and equal to the background on misses, depth > 0 or inf, unit normals on
hits and zeros on misses, ids in range and -1 exactly on misses. Anything else (another exception
type such as OverflowError or IndexError, a ``pyo3_runtime.PanicException``, a crash, a hang) is
a failure.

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


def wild(rng, npr, kind: str = "any"):
    """A value of the wrong type or an out-of-range value; ``kind`` adds near misses of that kind."""
    r = rng.random()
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


# ---------------------------------------------------------------------------------------------
# Cases


def _maybe_wild(rng, npr, args: dict, kinds: dict, p: float) -> set:
    """Replaces each argument by a wild value with probability ``p``; returns the names replaced."""
    replaced = set()
    for name, kind in kinds.items():
        if rng.random() < p:
            value = wild(rng, npr, kind)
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
    cam = v_camera(rng, npr, target, scale)
    case["camera"] = {"args": cam, "wild": _maybe_wild(rng, npr, cam, CAMERA_KINDS, p)}
    outputs = rng.sample(pt.OUTPUTS, rng.randint(1, len(pt.OUTPUTS)))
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


def _check_frame(run: _Run, frame, names, camera, scene, meshes_by_instance, spp: int) -> None:
    h, w = camera.height, camera.width
    tag = "all-valid" if not run.accepted_wild else "wild accepted"
    detail = f"accepted wild values: {run.accepted_wild}"
    wanted = {names} if isinstance(names, str) else set(names)
    for name, shape, dtype in (
        ("color", (h, w, 3), np.float32),
        ("depth", (h, w), np.float32),
        ("normal", (h, w, 3), np.float32),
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
    for inst in case["instances"]:
        args, w = dict(inst["args"]), inst["wild"]
        args["mesh"] = _resolve(args["mesh"], meshes, "mesh", w)
        args["material"] = _resolve(args["material"], materials, "material", w)
        if args["mesh"] is None and "mesh" not in w:
            continue  # its Mesh call was (rightly) refused
        if "material" not in w and args["material"] is None and inst["args"]["material"] is not None:
            continue
        iid = run.call("Scene.add_mesh", scene.add_mesh, args, w)
        if iid is not None:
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
    camera = run.call("Camera", pt.Camera, case["camera"]["args"], case["camera"]["wild"])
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
                run.call("Scene.set_material", scene.set_material, a, w)
        if renders:
            frame = run.call("render", pt.render, {"scene": scene, "camera": camera, **args}, r["wild"])
            if frame is not None:
                rendered += 1
                _check_frame(run, frame, args["outputs"], camera, scene, by_instance, int(spp))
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
