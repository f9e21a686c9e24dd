"""Fuzzer for ``phongtrace.Texture``: image files (PNG, JPEG) and arrays in, a texture or an error out.

Each input is one ``pt.Texture(data, ...)`` call. ``data`` is drawn from five generators: a small
valid image written by Pillow (PNG in modes 1, L, LA, P, RGB, RGBA, I;16, or JPEG in L, RGB,
CMYK; "clean", it must load); the same bytes mutated (bit flips, truncation, inserted, deleted and
overwritten bytes, splices of two images, and PNG chunks rewritten with a valid CRC so that the
header fields themselves, width, height, bit depth, colour type, reach the decoder); random bytes;
an odd path (missing, a directory, an embedded NUL, empty); and a NumPy array of a random shape,
dtype (the four accepted, float16, ints, bool, complex, object, strings, structured, big-endian),
layout and values (NaN, inf, negative, beyond float32, subnormal), or a non-array. The options
(``color_space``, ``wrap``, ``filter``, ``scale``, ``uv_scale``, ``uv_offset``) are valid or, now
and then, wild.

Oracle: the call returns a Texture or raises TypeError, ValueError or OSError whose message names
the argument at fault (``data`` and, for a file, its path; or a wild option); a clean call must
succeed. A texture has shape (H, W, C) with C 1 or 3, its array's H and W, level-0 texels equal
to the decoded input for valid arrays, and samples (N, 3) finite and >= 0 at any uv, also
non-finite ones; ``with_options`` and a pickle round trip give the same samples. Anything else
(another exception type, a Pillow exception escaping, a panic, a crash, a hang) is a failure.

    nice -n 19 python fuzz/fuzz_texture.py --duration 600
"""

from __future__ import annotations

import io
import math
import pickle
import struct
import sys
import zlib
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _harness  # noqa: E402
from _harness import Violation  # noqa: E402
from PIL import Image  # noqa: E402

import phongtrace as pt  # noqa: E402
from phongtrace.texture import srgb_to_linear  # noqa: E402

NAME = "texture"
PNG_MODES = ("1", "L", "LA", "P", "RGB", "RGBA", "I;16")
JPEG_MODES = ("L", "RGB", "CMYK")
OPTIONS = ("color_space", "wrap", "filter", "scale", "uv_scale", "uv_offset")
INTERESTING = (0, 1, 0x7F, 0x80, 0xFF, 0xFE, 0x10, 0x08)


# ---------------------------------------------------------------------------------------------
# Files


def _image(rng, npr, fmt: str) -> tuple[bytes, str]:
    """A small valid image file written by Pillow, and its mode."""
    h, w = rng.choice((1, 1, 2, 3, 5, 8, 16, 33)), rng.choice((1, 2, 3, 4, 7, 16, 31))
    mode = rng.choice(PNG_MODES if fmt == "PNG" else JPEG_MODES)
    if mode == "I;16":
        img = Image.fromarray(npr.integers(0, 65536, (h, w), dtype=np.uint16))
    elif mode == "1":
        img = Image.fromarray(npr.integers(0, 2, (h, w), dtype=np.uint8) > 0)
    else:
        rgba = npr.integers(0, 256, (h, w, 4), dtype=np.uint8)
        if mode == "P":
            img = Image.fromarray(rgba[..., :3]).quantize(rng.choice((2, 16, 256)))
        elif mode == "CMYK":
            img = Image.fromarray(rgba[..., :3]).convert("CMYK")
        else:
            channels = {"L": 1, "LA": 2, "RGB": 3, "RGBA": 4}[mode]
            img = Image.fromarray(rgba[..., 0] if channels == 1 else rgba[..., :channels])
    buf = io.BytesIO()
    if fmt == "PNG":
        img.save(buf, format="PNG", compress_level=rng.choice((0, 1, 6, 9)))
    else:
        img.save(buf, format="JPEG", quality=rng.choice((5, 50, 95)), progressive=rng.random() < 0.3)
    return buf.getvalue(), mode


def _png_chunks(data: bytes) -> list[tuple[bytes, bytes]] | None:
    """The (type, body) chunks of a PNG, or None if it does not parse."""
    if not data.startswith(b"\x89PNG\r\n\x1a\n"):
        return None
    chunks, at = [], 8
    while at + 8 <= len(data):
        (length,) = struct.unpack(">I", data[at : at + 4])
        kind, body = data[at + 4 : at + 8], data[at + 8 : at + 8 + length]
        chunks.append((kind, body))
        at += 12 + length
    return chunks


def _png_join(chunks: list[tuple[bytes, bytes]]) -> bytes:
    """A PNG of these chunks, each with its correct length and CRC."""
    out = [b"\x89PNG\r\n\x1a\n"]
    for kind, body in chunks:
        out.append(struct.pack(">I", len(body)) + kind + body + struct.pack(">I", zlib.crc32(kind + body)))
    return b"".join(out)


def _rewrite_png(rng, data: bytes) -> bytes:
    """A structural change with valid CRCs: header fields, chunk order, a dropped, repeated or
    re-compressed chunk, an odd palette or transparency chunk."""
    chunks = _png_chunks(data)
    if not chunks:
        return data
    r = rng.random()
    if r < 0.4 and chunks[0][0] == b"IHDR" and len(chunks[0][1]) == 13:
        w, h, depth, colour, comp, filt, inter = struct.unpack(">IIBBBBB", chunks[0][1])
        field = rng.randrange(7)
        odd = rng.choice((0, 1, 2, 3, 4, 5, 6, 7, 8, 16, 255, 2**16, 2**31 - 1, 2**32 - 1))
        values = [w, h, depth, colour, comp, filt, inter]
        values[field] = odd if field < 2 else odd & 0xFF
        chunks[0] = (b"IHDR", struct.pack(">IIBBBBB", *values))
    elif r < 0.55:
        i = rng.randrange(len(chunks))
        del chunks[i]
    elif r < 0.7:
        i = rng.randrange(len(chunks))
        chunks.insert(rng.randrange(len(chunks) + 1), chunks[i])
    elif r < 0.8:  # the image data re-compressed after a change, so zlib accepts it
        idat = b"".join(body for kind, body in chunks if kind == b"IDAT")
        try:
            raw = bytearray(zlib.decompress(idat))
        except zlib.error:
            return _png_join(chunks)
        if raw:
            for _ in range(rng.choice((1, 3, 20))):
                raw[rng.randrange(len(raw))] = rng.randrange(256)
        if rng.random() < 0.3:
            raw = raw[: rng.randrange(len(raw) + 1)] if rng.random() < 0.5 else raw + rng.randbytes(50)
        chunks = [c for c in chunks if c[0] != b"IDAT"]
        chunks.insert(min(1, len(chunks)), (b"IDAT", zlib.compress(bytes(raw))))
    else:
        kind = rng.choice((b"PLTE", b"tRNS", b"gAMA", b"iCCP", b"zTXt", b"sBIT", b"pHYs"))
        body = rng.randbytes(rng.choice((0, 1, 3, 6, 13, 768, 1000)))
        chunks.insert(min(1 + rng.randrange(2), len(chunks)), (kind, body))
    return _png_join(chunks)


def _mutate(rng, data: bytes, rounds: int) -> bytes:
    out = bytearray(data)
    for _ in range(rounds):
        r = rng.random()
        if not out:
            out += rng.randbytes(rng.randint(1, 16))
        elif r < 0.3:
            i = rng.randrange(len(out))
            out[i] ^= 1 << rng.randrange(8)
        elif r < 0.45:
            out[rng.randrange(len(out))] = rng.choice(INTERESTING)
        elif r < 0.6:
            del out[rng.randrange(len(out)) :]
        elif r < 0.75:
            i = rng.randrange(len(out) + 1)
            out[i:i] = rng.randbytes(rng.choice((1, 4, 16, 100)))
        elif r < 0.9:
            i = rng.randrange(len(out))
            del out[i : i + rng.choice((1, 4, 16, 100))]
        else:
            i = rng.randrange(len(out))
            n = rng.choice((1, 2, 4))
            out[i : i + n] = rng.randbytes(n)
    return bytes(out)


# ---------------------------------------------------------------------------------------------
# Arrays and options

VALID_DTYPES = ("u1", "u2", "f4", "f8", ">u2", ">f4", "<f8")
WILD_DTYPES = ("f2", "i1", "i4", "i8", "u4", "u8", "bool", "complex64", "object", "U3", "S2", "g", "datetime64[s]")


def _array(rng, npr) -> tuple[object, bool]:
    """A value for ``data``, and whether it is valid (the call must succeed)."""
    r = rng.random()
    if r < 0.08:
        wild = (None, 0, 1.5, b"\x89PNG", [[0.5]], [[1, 2], [3, 4]], {"a": 1}, object(), (1, 2), range(3))
        return rng.choice(wild), False
    h, w = rng.choice((1, 1, 2, 3, 4, 7, 16, 64)), rng.choice((1, 2, 3, 5, 8, 17))
    shape: tuple = rng.choice(((h, w), (h, w, 1), (h, w, 3), (h, w, 4)))
    valid = True
    if rng.random() < 0.15:
        shape = rng.choice(((), (h,), (0, w), (h, 0, 3), (0, 0), (h, w, 2), (h, w, 5), (h, w, 3, 1), (1, 1, 1, 1)))
        valid = False
    dtype = rng.choice(VALID_DTYPES)
    if rng.random() < 0.15:
        dtype, valid = rng.choice(WILD_DTYPES), False
    if dtype in ("object", "U3", "S2", "datetime64[s]"):
        return np.zeros(shape, dtype=dtype), False
    kind = np.dtype(dtype).kind
    if kind == "u":
        top = np.iinfo(np.dtype(dtype)).max
        a = npr.integers(0, int(top) + 1, shape, dtype=np.uint64).astype(dtype)
    elif kind == "f":
        a = (npr.random(shape) * rng.choice((1.0, 1e-3, 100.0, 1e30))).astype(dtype)
        if a.size and rng.random() < 0.2:
            bad = rng.choice((np.nan, np.inf, -np.inf, -1.0, -1e-30, 1e39, 1e300, 5e-324, -0.0))
            if np.dtype(dtype).itemsize < 8 and bad in (1e39, 1e300):
                bad = np.inf  # what a float32 array would hold
            kept = a[..., :3] if a.ndim == 3 else a  # alpha is dropped unchecked
            kept.flat[rng.randrange(kept.size)] = bad
            valid = valid and (bad in (5e-324, -0.0))
    else:
        a = npr.integers(-5, 300, shape).astype(dtype)
    form = rng.randrange(5)
    if form == 0 and a.ndim >= 2:
        a = np.asfortranarray(a)
    elif form == 1 and a.ndim >= 2:
        big = np.zeros((a.shape[0] * 2, a.shape[1] * 3) + a.shape[2:], dtype=a.dtype)
        big[::2, ::3] = a
        a = big[::2, ::3]
    elif form == 2 and a.ndim >= 2:
        a = a[::-1]
    return a, valid


def _options(rng, npr) -> tuple[dict, set]:
    """Keyword options and the names of those made wild."""
    opts: dict = {}
    if rng.random() < 0.7:
        opts["color_space"] = rng.choice(("srgb", "linear"))
    opts["wrap"] = rng.choice(("repeat", "clamp", "mirror"))
    opts["filter"] = rng.choice(("nearest", "bilinear", "trilinear"))
    opts["scale"] = rng.choice((1.0, 0.0, 0.5, 2, (0.2, 0.7, 1.0), np.float32(3.0), 1e30, np.array([1.0, 0.5, 0.25])))
    opts["uv_scale"] = rng.choice(((1.0, 1.0), (2, 3), (-1.0, 0.5), (0.0, 0.0), (1e-8, 1e8), [4.0, 4.0]))
    opts["uv_offset"] = rng.choice(((0.0, 0.0), (0.5, -0.25), (1e6, -1e6), np.array([0.1, 0.2])))
    wild = set()
    p = rng.choice((0.0, 0.0, 0.05, 0.2))
    wild_values = (
        None, "", "REPEAT", "cubic", "sRGB", 2j, -1.0, math.nan, math.inf, 1e39, 10**400, (1.0,), (1.0, 2.0, 3.0, 4.0),
        (math.nan, 1.0), (1.0, -1.0, 1.0), "ab", b"xy", [None, 1.0], object(), np.array(["a", "b"]), np.zeros((2, 2)),
        True, (1j, 0), {"u": 1},
    )  # fmt: skip
    for name in OPTIONS:
        if rng.random() < p:
            opts[name] = rng.choice(wild_values)
            wild.add(name)
    return opts, wild


def generate(rng) -> dict:
    """One input: a file (clean, mutated, rewritten, random bytes), an odd path, or an array."""
    npr = np.random.default_rng(rng.getrandbits(64))
    opts, wild = _options(rng, npr)
    r = rng.random()
    case: dict = {"options": opts, "wild": wild, "file": None, "array": None, "path_kind": "file"}
    if r < 0.55:
        fmt = rng.choice(("PNG", "PNG", "JPEG"))
        data, mode = _image(rng, npr, fmt)
        kind = "clean"
        s = rng.random()
        if s < 0.2 and fmt == "PNG":
            data, kind = _rewrite_png(rng, data), "rewritten"
        elif s < 0.45:
            other, _ = _image(rng, npr, rng.choice(("PNG", "JPEG")))
            if rng.random() < 0.2:  # splice two images
                data = data[: rng.randrange(len(data) + 1)] + other[rng.randrange(len(other) + 1) :]
            data, kind = _mutate(rng, data, rng.choice((1, 1, 2, 3, 8, 30))), "mutated"
        elif s < 0.55 and fmt == "PNG":
            data, kind = _mutate(rng, _rewrite_png(rng, data), rng.choice((0, 1, 2))), "rewritten"
        name = rng.choice(("input.png", "input.jpg", "input.jpeg", "input", "input.gif"))
        case.update(kind=kind, file=data, name=name, fmt=fmt, mode=mode)
    elif r < 0.62:
        data = rng.randbytes(rng.choice((0, 1, 8, 64, 512)))
        if rng.random() < 0.5:
            data = rng.choice((b"\x89PNG\r\n\x1a\n", b"\xff\xd8\xff\xe0", b"\xff\xd8")) + data
        case.update(kind="bytes", file=data, name=rng.choice(("input.png", "input.jpg")), fmt="?", mode="?")
    elif r < 0.66:
        case.update(kind="path", path_kind=rng.choice(("missing", "directory", "nul", "empty", "bytes")))
    else:
        a, valid = _array(rng, npr)
        case.update(kind="array" if valid else "wild array", array=a)
        space = opts.get("color_space")
        if valid and a.dtype.kind == "f" and isinstance(space, str) and space == "srgb":
            wild.add("color_space")  # float data is linear: an explicit "srgb" is refused
    return case


def write(case: dict, workdir: Path) -> None:
    """Writes the file of a file case (the loader reads it from disk)."""
    if case["file"] is not None:
        (workdir / case["name"]).write_bytes(case["file"])


def describe(case: dict) -> str:
    """The input as Python reprs (bytes and arrays abbreviated)."""
    lines = [f"kind={case['kind']!r} path_kind={case['path_kind']!r} wild={sorted(case['wild'])}"]
    lines.append(f"options={case['options']!r}")
    if case["file"] is not None:
        lines.append(f"name={case['name']!r} fmt={case['fmt']} mode={case['mode']} bytes={len(case['file'])}")
        lines.append(f"file={case['file']!r}")
    if case["array"] is not None:
        a = case["array"]
        with np.printoptions(threshold=60, precision=17):
            extra = f" dtype={a.dtype} shape={a.shape} strides={a.strides}" if isinstance(a, np.ndarray) else ""
            lines.append(f"array={a!r}{extra}")
    return "\n".join(lines)


# ---------------------------------------------------------------------------------------------
# Oracle


def _data(case: dict, workdir: Path | None):
    """The ``data`` argument, and the path string a file error must name (or None)."""
    if case["kind"] == "path":
        base = workdir or Path("/nonexistent-phongtrace-fuzz")
        return {
            "missing": (base / "no-such-file.png", str(base / "no-such-file.png")),
            "directory": (base, str(base)),
            "nul": (str(base / "a\0b.png"), "data"),
            "empty": ("", None),
            "bytes": (b"/tmp/x.png", None),
        }[case["path_kind"]]
    if case["file"] is not None:
        path = workdir / case["name"]
        return path, str(path)
    return case["array"], None


def _expected_texels(a: np.ndarray, color_space: str) -> np.ndarray:
    """Level 0 of a valid array's texture, decoded independently of texture.py's checks."""
    a = a if a.ndim == 3 else a[:, :, None]
    a = a[:, :, :3]
    if a.dtype.kind == "f":
        return a.astype(np.float32)
    if color_space == "linear":
        return (a / float(np.iinfo(a.dtype).max)).astype(np.float32)
    return srgb_to_linear(a.astype(a.dtype.newbyteorder("="))).astype(np.float32)


def _check_texture(case: dict, tex: pt.Texture, rng_seed: int) -> None:
    h, w, c = tex.shape
    if c not in (1, 3) or h < 1 or w < 1 or tex.channels != c:
        raise Violation("texture: bad shape", f"{tex.shape}")
    a = case["array"]
    if isinstance(a, np.ndarray) and case["kind"] == "array":
        if (h, w) != a.shape[:2]:
            raise Violation("texture: shape differs from the array", f"{tex.shape} vs {a.shape}")
        space = case["options"].get("color_space", "srgb")
        if not np.array_equal(tex._image.level(0), _expected_texels(a, space)):
            raise Violation("texture: texels differ from the decoded array", describe(case)[:300])
    npr = np.random.default_rng(rng_seed)
    uv = np.concatenate([npr.uniform(-3, 4, (16, 2)), [[np.nan, 0], [np.inf, -np.inf], [1e300, -1e300], [0, 1]]])
    footprint = np.concatenate([npr.uniform(-20, 5, 16), [np.nan, np.inf, -np.inf, 0.0]])
    values = tex.sample(uv, footprint)
    if values.shape != (len(uv), 3) or values.dtype != np.float64:
        raise Violation("sample: bad shape or dtype", f"{values.shape} {values.dtype}")
    if not (np.isfinite(values).all() and (values >= 0).all()):
        raise Violation("sample: not finite >= 0", f"{values[~(np.isfinite(values) & (values >= 0))][:4]}")
    twin = tex.with_options(wrap=tex.wrap)
    if twin._image is not tex._image or not np.array_equal(twin.sample(uv, footprint), values):
        raise Violation("with_options: image not shared or samples differ", repr(tex))
    back = pickle.loads(pickle.dumps(tex))
    if not np.array_equal(back.sample(uv, footprint), values) or back.shape != tex.shape:
        raise Violation("pickle: round trip changes the texture", repr(tex))


def check(case: dict, workdir: Path | None = None) -> str:
    """Makes the texture and applies the oracle; raises Violation on a failure, else names the outcome."""
    if workdir is None and (case["file"] is not None or case["path_kind"] != "file"):
        import tempfile

        workdir = Path(tempfile.mkdtemp(prefix="phongtrace-fuzz-texture-"))
        write(case, workdir)
    data, path = _data(case, workdir)
    wild = set(case["wild"])
    data_ok = case["kind"] in ("clean", "array")
    try:
        tex = pt.Texture(data, **case["options"])
    except (KeyboardInterrupt, SystemExit):
        raise
    except (TypeError, ValueError, OSError) as exc:
        message = str(exc)
        detail = f"{type(exc).__name__}: {message}"
        if not message:
            raise Violation(_harness.signature_of("empty message", exc), detail) from None
        if data_ok and not wild:
            raise Violation(_harness.signature_of(f"{case['kind']}: valid input rejected", exc), detail) from None
        names = set(wild) | ({"data"} if not data_ok else set())
        if not any(n in message for n in names):
            raise Violation(_harness.signature_of("message names no argument at fault", exc), detail) from None
        if isinstance(exc, OSError) and case["kind"] not in ("path",):
            raise Violation(_harness.signature_of("OSError for a readable file or an array", exc), detail) from None
        if path is not None and "data" in message and not wild and path not in message:
            raise Violation(_harness.signature_of("file error does not name the path", exc), detail) from None
        return f"{case['kind']}: {type(exc).__name__}"
    except BaseException as exc:  # a PanicException derives from BaseException
        raise Violation(_harness.signature_of("wrong exception type", exc), repr(exc)) from None
    if wild:
        raise Violation("wild option accepted", f"{sorted(wild)}: {case['options']!r}")
    if case["kind"] in ("path", "wild array"):
        raise Violation(f"{case['kind']} accepted", describe(case)[:500])
    _check_texture(case, tex, len(case.get("file") or b"") + 7)
    return f"{case['kind']}: texture"


if __name__ == "__main__":
    sys.exit(_harness.main(sys.modules[__name__], __file__))
