"""Textures: sRGB decoding, files against arrays, the filters against an independent NumPy
implementation (texture_reference.py), texel centres, every error's message, pickling and sharing."""

from __future__ import annotations

import copy
import math
import os
import pickle
import struct
import zlib

import numpy as np
import pytest
import texture_reference as ref
from PIL import Image

import phongtrace as pt
from phongtrace import _core
from phongtrace.texture import srgb_to_linear

WRAPS = ("repeat", "clamp", "mirror")
FILTERS = ("nearest", "bilinear", "trilinear")


def srgb_formula(c: float) -> float:
    """IEC 61966-2-1, written out once more for the test."""
    return c / 12.92 if c <= 0.04045 else math.pow((c + 0.055) / 1.055, 2.4)


def texels(texture: pt.Texture) -> np.ndarray:
    """Level 0 of a texture's native image, (H, W, C) float32."""
    return texture._image.level(0)


# ---------------------------------------------------------------------------------------------
# sRGB


def test_srgb_decoding_of_every_uint8_code_is_the_standard_formula():
    codes = np.arange(256, dtype=np.uint8)
    want = np.array([srgb_formula(k / 255) for k in range(256)])
    np.testing.assert_allclose(srgb_to_linear(codes), want, rtol=1e-15, atol=0)
    tex = pt.Texture(codes.reshape(1, 256))
    assert np.array_equal(texels(tex)[0, :, 0], want.astype(np.float32))
    lin = pt.Texture(codes.reshape(16, 16), color_space="linear")
    assert np.array_equal(texels(lin).reshape(-1), (np.arange(256) / 255).astype(np.float32))


def test_srgb_decoding_matches_colour_science():
    import colour  # colour-science, in the test extra: never skipped there
    x = np.arange(256) / 255
    np.testing.assert_allclose(srgb_to_linear(np.arange(256, dtype=np.uint8)), colour.cctf_decoding(x, "sRGB"),
                               rtol=1e-12, atol=1e-15)
    codes = np.arange(0, 65536, 97, dtype=np.uint16)
    np.testing.assert_allclose(srgb_to_linear(codes), colour.cctf_decoding(codes / 65535, "sRGB"), rtol=1e-12,
                               atol=1e-15)


def test_srgb_decoding_of_uint16_codes():
    # Around the breakpoint 0.04045 * 65535 = 2650.9, the ends, and a random sample.
    rng = np.random.default_rng(5)
    codes = np.concatenate([[0, 1, 2, 2649, 2650, 2651, 2652, 32767, 32768, 65534, 65535],
                            rng.integers(0, 65536, 500)]).astype(np.uint16)
    want = np.array([srgb_formula(int(k) / 65535) for k in codes])
    np.testing.assert_allclose(srgb_to_linear(codes), want, rtol=1e-15, atol=0)
    tex = pt.Texture(codes.reshape(1, -1))
    assert np.array_equal(texels(tex)[0, :, 0], want.astype(np.float32))
    big_endian = codes.astype(">u2").reshape(1, -1)
    assert np.array_equal(texels(pt.Texture(big_endian)), texels(tex))
    lin = pt.Texture(codes.reshape(1, -1), color_space="linear")
    assert np.array_equal(texels(lin)[0, :, 0], (codes / 65535).astype(np.float32))


def test_srgb_to_linear_of_floats_and_its_errors():
    x = np.linspace(0, 1, 101)
    np.testing.assert_allclose(srgb_to_linear(x), [srgb_formula(c) for c in x], rtol=1e-15)
    assert srgb_to_linear(np.float32(1.0)) == 1.0
    for bad in (np.array([1, 2], dtype=np.int64), np.array([True]), [1, 2]):
        with pytest.raises(TypeError, match="uint8 or uint16"):
            srgb_to_linear(bad)


# ---------------------------------------------------------------------------------------------
# Files and arrays


def _png_rgb16(path, codes: np.ndarray) -> None:
    """A 16-bit RGB PNG, written by hand (Pillow cannot write one)."""
    h, w, _ = codes.shape

    def chunk(kind: bytes, body: bytes) -> bytes:
        return struct.pack(">I", len(body)) + kind + body + struct.pack(">I", zlib.crc32(kind + body))

    rows = b"".join(b"\x00" + codes[r].astype(">u2").tobytes() for r in range(h))
    ihdr = struct.pack(">IIBBBBB", w, h, 16, 2, 0, 0, 0)
    body = chunk(b"IHDR", ihdr) + chunk(b"IDAT", zlib.compress(rows)) + chunk(b"IEND", b"")
    path.write_bytes(b"\x89PNG\r\n\x1a\n" + body)


@pytest.mark.parametrize("mode", ["RGB", "RGBA", "L", "LA", "P", "I;16", "1"])
def test_a_png_file_gives_the_same_texture_as_its_array(tmp_path, mode):
    rng = np.random.default_rng(1)
    rgba = rng.integers(0, 256, (5, 7, 4), dtype=np.uint8)
    if mode == "I;16":
        img = Image.fromarray(rng.integers(0, 65536, (5, 7), dtype=np.uint16))
        array = np.asarray(img)
    elif mode in ("RGB", "RGBA"):
        img = Image.fromarray(rgba[..., : len(mode)])
        array = rgba[..., : len(mode)]
    elif mode in ("L", "LA"):
        img = Image.fromarray(rgba[..., 0] if mode == "L" else rgba[..., :2])
        array = rgba[..., 0]
    elif mode == "P":
        img = Image.fromarray(rgba[..., :3]).quantize(16)
        array = np.asarray(img.convert("RGB"))
    else:
        img = Image.fromarray(rgba[..., 0] > 127)
        array = np.where(rgba[..., 0] > 127, 255, 0).astype(np.uint8)
    assert img.mode == mode
    path = tmp_path / f"t_{mode.replace(';', '')}.png"
    img.save(path)
    for space in ("srgb", "linear"):
        from_file = pt.Texture(path, color_space=space)
        from_array = pt.Texture(array, color_space=space)
        assert from_file.shape == from_array.shape == (5, 7, 1 if array.ndim == 2 else 3)
        assert np.array_equal(texels(from_file), texels(from_array))
    assert from_file.path == str(path) and from_array.path is None
    assert pt.Texture(str(path)).path == str(path)


def test_a_jpeg_file_is_what_pillow_decodes(tmp_path):
    rng = np.random.default_rng(2)
    path = tmp_path / "t.jpg"
    Image.fromarray(rng.integers(0, 256, (16, 24, 3), dtype=np.uint8)).save(path, quality=90)
    assert np.array_equal(texels(pt.Texture(path)), texels(pt.Texture(np.asarray(Image.open(path)))))
    grey = tmp_path / "g.jpeg"
    Image.fromarray(rng.integers(0, 256, (9, 4), dtype=np.uint8)).save(grey)
    assert pt.Texture(grey).shape == (9, 4, 1)


def test_a_16_bit_rgb_png_warns_that_pillow_reads_8_bits(tmp_path):
    codes = np.random.default_rng(3).integers(0, 65536, (3, 4, 3), dtype=np.uint16)
    path = tmp_path / "rgb16.png"
    _png_rgb16(path, codes)
    with pytest.warns(UserWarning, match="16-bit RGB PNG"):
        tex = pt.Texture(path, color_space="linear")
    assert np.array_equal(texels(tex), ((codes >> 8) / 255).astype(np.float32))


def test_arrays_of_every_accepted_form():
    rng = np.random.default_rng(4)
    values = rng.random((4, 6, 3)).astype(np.float32)
    base = texels(pt.Texture(values))
    assert np.array_equal(base, values)
    assert np.array_equal(texels(pt.Texture(values.astype(np.float64))), base)  # float64 converted
    assert np.array_equal(texels(pt.Texture(np.asfortranarray(values))), base)
    assert np.array_equal(texels(pt.Texture(np.dstack([values, np.zeros((4, 6))]))), base)  # alpha dropped
    assert pt.Texture(values[..., :1]).shape == (4, 6, 1)
    assert pt.Texture(values[..., 0]).channels == 1
    strided = np.zeros((8, 12, 3), np.float32)
    strided[::2, ::2] = values
    assert np.array_equal(texels(pt.Texture(strided[::2, ::2])), base)


# ---------------------------------------------------------------------------------------------
# Filters against the reference


IMAGES = [(5, 7, 3), (8, 4, 1), (1, 1, 3), (1, 6, 1), (13, 2, 3), (16, 16, 1)]


def _uvs(rng, h, w, edges: bool, n=400):
    """Random uvs in and around [0, 1], texel centres, and (with ``edges``) cell edges k / W, k / H."""
    random = rng.uniform(-2.5, 3.5, (n, 2))
    r, c = rng.integers(0, h, 60), rng.integers(0, w, 60)
    centres = np.stack([(c + 0.5) / w, 1 - (r + 0.5) / h], axis=1)
    on_edges = np.stack([rng.integers(-w, 2 * w + 1, 60) / w, rng.integers(-h, 2 * h + 1, 60) / h], axis=1)
    return np.concatenate([random, centres] + [on_edges] * edges + [[[0, 0], [1, 1], [0, 1], [1, 0]]])


@pytest.mark.parametrize("shape", IMAGES, ids=lambda s: "x".join(map(str, s)))
@pytest.mark.parametrize("wrap", WRAPS)
@pytest.mark.parametrize("filter", FILTERS)
def test_filters_match_the_reference(shape, wrap, filter):
    rng = np.random.default_rng(abs(hash((shape, wrap, filter))) % 2**32)
    image = rng.random(shape).astype(np.float32)
    h, w, _ = shape
    # Nearest is discontinuous at cell edges: test them where k / W is exact (W a power of 2), so
    # that both implementations see the same point; bilinear at every size.
    uv = _uvs(rng, h, w, edges=filter != "nearest" or (w & (w - 1) == 0 and h & (h - 1) == 0))
    footprint = np.concatenate([rng.uniform(-12, 2, len(uv) - 3), [-np.inf, np.inf, 0.0]])
    for uv_scale, uv_offset, scale in [((1.0, 1.0), (0.0, 0.0), (1.0, 1.0, 1.0)),
                                       ((2.0, -0.5), (0.25, 3.0), (0.5, 2.0, 1.0))]:
        tex = pt.Texture(image, color_space="linear", wrap=wrap, filter=filter, scale=scale,
                         uv_scale=uv_scale, uv_offset=uv_offset)
        got = tex.sample(uv, footprint)
        want = ref.sample(image, uv, wrap=wrap, filter=filter, footprint=footprint, scale=scale,
                          uv_scale=uv_scale, uv_offset=uv_offset)
        if filter == "nearest" and uv_scale != (1.0, 1.0):
            # Cell edges moved by an inexact transform may round to either side: compare off edges.
            x, y = (uv[:, 0] * uv_scale[0] + uv_offset[0]) * w, (1 - (uv[:, 1] * uv_scale[1] + uv_offset[1])) * h
            keep = (np.abs(x - np.round(x)) > 1e-9) & (np.abs(y - np.round(y)) > 1e-9)
            got, want = got[keep], want[keep]
        # Bilinear weights are rounded to 2^-32 (texture.rs, snap): an absolute 1e-9 floor for values near 0.
        np.testing.assert_allclose(got, want, rtol=1e-6, atol=1e-9)


@pytest.mark.parametrize("shape", IMAGES + [(3, 3, 1), (7, 5, 3), (2, 9, 1)], ids=lambda s: "x".join(map(str, s)))
def test_the_mip_pyramid_matches_the_reference(shape):
    image = np.random.default_rng(6).random(shape).astype(np.float32)
    native = pt.Texture(image, filter="trilinear")._image
    levels = ref.pyramid(image)
    assert native.levels == len(levels)
    for i, want in enumerate(levels):
        np.testing.assert_allclose(native.level(i), want, rtol=1e-6)
    assert native.nbytes == sum(level.size for level in levels) * 4
    np.testing.assert_allclose(levels[-1].reshape(-1), image.reshape(-1, shape[2]).mean(axis=0), rtol=1e-6)


def test_trilinear_with_footprint_none_or_minus_infinity_is_bilinear():
    image = np.random.default_rng(7).random((6, 10, 3)).astype(np.float32)
    uv = np.random.default_rng(8).uniform(-1, 2, (200, 2))
    bilinear = pt.Texture(image, filter="bilinear").sample(uv)
    trilinear = pt.Texture(image, filter="trilinear")
    assert np.array_equal(trilinear.sample(uv), bilinear)
    assert np.array_equal(trilinear.sample(uv, -np.inf), bilinear)
    assert np.array_equal(trilinear.sample(uv, np.full(200, -30.0)), bilinear)


@pytest.mark.parametrize("shape", [(3, 7, 3), (5, 49, 1), (4, 4, 3), (1, 3, 1), (10, 1, 3)])
@pytest.mark.parametrize("wrap", WRAPS)
@pytest.mark.parametrize("filter", ["nearest", "bilinear"])
def test_texel_centres_return_the_texel_exactly(shape, wrap, filter):
    image = np.random.default_rng(9).random(shape).astype(np.float32)
    h, w, _ = shape
    r, c = np.meshgrid(np.arange(h), np.arange(w), indexing="ij")
    uv = np.stack([(c.reshape(-1) + 0.5) / w, 1 - (r.reshape(-1) + 0.5) / h], axis=1)
    got = pt.Texture(image, wrap=wrap, filter=filter).sample(uv)
    want = np.broadcast_to(image.reshape(h * w, -1).astype(np.float64), (h * w, 3))
    assert np.array_equal(got, want)


def test_non_finite_uv_is_looked_up_at_the_origin():
    tex = pt.Texture(np.random.default_rng(10).random((4, 5, 3)).astype(np.float32), filter="trilinear")
    origin = tex.sample([0.0, 0.0], 0.5)
    for uv in ([np.nan, 0.5], [0.5, np.inf], [-np.inf, np.nan]):
        assert np.array_equal(tex.sample(uv, 0.5), origin)
    assert np.isfinite(tex.sample([[1e308, -1e308], [5e-324, 1 - 1e-17]], [np.nan, 1e300])).all()


# ---------------------------------------------------------------------------------------------
# Errors: each names its argument (and the path, for files)


@pytest.mark.parametrize(
    "data, exc, words",
    [
        ([[0.5, 0.5]], TypeError, ["data", "numpy array", "list"]),
        (7, TypeError, ["data", "int"]),
        (None, TypeError, ["data", "NoneType"]),
        (b"file.png", TypeError, ["data", "bytes"]),
        (np.zeros((2, 2), np.float16), TypeError, ["data", "uint8, uint16, float32 or float64", "float16"]),
        (np.zeros((2, 2), np.int32), TypeError, ["data", "int32"]),
        (np.zeros((2, 2), np.int64), TypeError, ["data", "int64"]),
        (np.zeros((2, 2), bool), TypeError, ["data", "bool"]),
        (np.zeros((2, 2), object), TypeError, ["data", "object"]),
        (np.zeros((2, 2), complex), TypeError, ["data", "complex"]),
        (np.zeros(5, np.uint8), ValueError, ["data", "shape", "(5,)"]),
        (np.zeros((2, 2, 2), np.uint8), ValueError, ["data", "(2, 2, 2)"]),
        (np.zeros((2, 2, 5), np.float32), ValueError, ["data", "(2, 2, 5)"]),
        (np.zeros((2, 2, 3, 1), np.float32), ValueError, ["data", "(2, 2, 3, 1)"]),
        (np.zeros((0, 3), np.uint8), ValueError, ["data", "at least one texel", "(0, 3)"]),
        (np.zeros((3, 0, 3), np.float32), ValueError, ["data", "(3, 0, 3)"]),
        (np.array([[0.5, np.nan]], np.float32), ValueError, ["data", "row 0, column 1", "nan", "finite"]),
        (np.array([[0.5], [np.inf]]), ValueError, ["data", "row 1, column 0", "inf"]),
        (np.array([[[0, 0, -0.25]]], np.float32), ValueError, ["data", "channel 2", "-0.25", ">= 0"]),
        (np.array([[1e39]]), ValueError, ["data", "float32 range", "1e+39"]),
    ],
)
def test_bad_data_names_data(data, exc, words):
    with pytest.raises(exc) as info:
        pt.Texture(data)
    assert type(info.value) is exc
    for word in words:
        assert word in str(info.value), f"{word!r} not in {info.value}"


def test_float_data_with_an_explicit_srgb_color_space_is_refused():
    values = np.full((2, 2, 3), 0.5, np.float32)
    with pytest.raises(ValueError, match="color_space='srgb' is for integer codes: float data is taken as linear"):
        pt.Texture(values, color_space="srgb")
    assert pt.Texture(values).color_space == "srgb"  # the default: float data is linear
    assert np.array_equal(texels(pt.Texture(values)), values)
    assert pt.Texture(values, color_space="linear").color_space == "linear"


def _corrupt_files(tmp_path):
    rng = np.random.default_rng(11)
    img = Image.fromarray(rng.integers(0, 256, (8, 8, 3), dtype=np.uint8))
    png, jpg, gif = tmp_path / "ok.png", tmp_path / "ok.jpg", tmp_path / "anim.gif"
    img.save(png)
    img.save(jpg)
    img.save(gif)
    files = {
        "garbage.png": rng.integers(0, 256, 300, dtype=np.uint8).tobytes(),
        "empty.png": b"",
        "truncated.png": png.read_bytes()[:60],
        "truncated.jpg": jpg.read_bytes()[:200],
        "header_only.jpg": jpg.read_bytes()[:2],
        "bad_crc.png": png.read_bytes()[:29] + b"\x00\x00\x00\x00" + png.read_bytes()[33:],  # IHDR's CRC
        "huge.png": png.read_bytes()[:16] + struct.pack(">II", 2**31 - 1, 2**31 - 1) + png.read_bytes()[24:],
        "text.png": b"hello, not an image\n",
        "anim.gif": gif.read_bytes(),
    }
    for name, raw in files.items():
        (tmp_path / name).write_bytes(raw)
    return list(files)


def test_undecodable_files_raise_value_error_naming_data_and_the_path(tmp_path):
    for name in _corrupt_files(tmp_path):
        path = tmp_path / name
        with pytest.raises(ValueError) as info:
            pt.Texture(path)
        message = str(info.value)
        assert message.startswith(f"data: cannot decode image file {path}"), message


def test_files_that_cannot_be_opened_raise_os_error_naming_the_path(tmp_path):
    missing = tmp_path / "nope.png"
    with pytest.raises(FileNotFoundError, match=f"data: no such file: {missing}"):
        pt.Texture(missing)
    with pytest.raises(IsADirectoryError, match=f"data: {tmp_path} is a directory"):
        pt.Texture(tmp_path)
    with pytest.raises(ValueError, match="data: cannot open image file"):
        pt.Texture(str(tmp_path / "a\0b.png"))
    if os.geteuid() != 0:  # root reads anything
        locked = tmp_path / "locked.png"
        Image.new("RGB", (2, 2)).save(locked)
        locked.chmod(0)
        with pytest.raises(PermissionError, match=f"data: cannot open image file {locked}"):
            pt.Texture(locked)


@pytest.mark.parametrize(
    "kwargs, exc, words",
    [
        ({"wrap": "tile"}, ValueError, ["wrap", "'repeat', 'clamp', 'mirror'", "'tile'"]),
        ({"wrap": 1}, TypeError, ["wrap", "int"]),
        ({"filter": "linear"}, ValueError, ["filter", "'nearest', 'bilinear', 'trilinear'"]),
        ({"filter": None}, TypeError, ["filter"]),
        ({"color_space": "sRGB"}, ValueError, ["color_space", "'srgb', 'linear'"]),
        ({"color_space": 0}, TypeError, ["color_space"]),
        ({"scale": -1.0}, ValueError, ["scale", ">= 0"]),
        ({"scale": (1.0, np.nan, 1.0)}, ValueError, ["scale", "finite"]),
        ({"scale": (1.0, 1.0)}, ValueError, ["scale", "3 components"]),
        ({"scale": "red"}, TypeError, ["scale"]),
        ({"scale": 1e39}, ValueError, ["scale", "float32"]),
        ({"uv_scale": (1.0, np.inf)}, ValueError, ["uv_scale[1]", "finite"]),
        ({"uv_scale": 2.0}, TypeError, ["uv_scale", "pair"]),
        ({"uv_offset": (1.0, 2.0, 3.0)}, ValueError, ["uv_offset", "2 components"]),
        ({"uv_offset": "ab"}, TypeError, ["uv_offset"]),
        ({"uv_offset": (None, 0.0)}, TypeError, ["uv_offset[0]"]),
    ],
)
def test_bad_options_name_the_option(kwargs, exc, words):
    with pytest.raises(exc) as info:
        pt.Texture(np.zeros((2, 2), np.uint8), **kwargs)
    for word in words:
        assert word in str(info.value), f"{word!r} not in {info.value}"


def test_with_options_refuses_unknown_and_bad_options():
    tex = pt.Texture(np.zeros((2, 2), np.uint8))
    with pytest.raises(TypeError, match="with_options\\(\\) got unknown option 'color_space'"):
        tex.with_options(color_space="linear")
    with pytest.raises(ValueError, match="wrap must be one of"):
        tex.with_options(wrap="tile")


def test_sample_checks_its_arguments():
    tex = pt.Texture(np.zeros((2, 2), np.uint8))
    with pytest.raises(ValueError, match=r"uv must have shape \(N, 2\), got \(3, 3\)"):
        tex.sample(np.zeros((3, 3)))
    with pytest.raises(TypeError, match="uv must be an array"):
        tex.sample("ab")
    with pytest.raises(ValueError, match="footprint must be"):
        tex.sample(np.zeros((3, 2)), [1.0, 2.0])


def test_the_native_classes_check_again():
    with pytest.raises(TypeError, match="data must be a float32 array"):
        _core.Image(np.zeros((2, 2), np.float64))
    with pytest.raises(ValueError, match="texture must have 1 or 3 channels, got 2"):
        _core.Image(np.zeros((2, 2, 2), np.float32))
    with pytest.raises(ValueError, match="texture must hold finite values >= 0, texel \\(row 1, column 0\\)"):
        _core.Image(np.array([[0.0], [-1.0]], np.float32))
    image = _core.Image(np.zeros((2, 3), np.float32))
    assert (image.width, image.height, image.channels, image.levels) == (3, 2, 1, 2)
    with pytest.raises(ValueError, match="index must be below 2"):
        image.level(2)
    ok = dict(wrap="repeat", filter="nearest", scale=(1.0, 1.0, 1.0), uv_scale=(1.0, 1.0), uv_offset=(0.0, 0.0))
    assert _core.Texture(image, **ok).channels == 1
    for key, value, words in [
        ("wrap", "tile", "wrap must be one of 'repeat', 'clamp' or 'mirror', got \"tile\""),
        ("filter", "cubic", "filter must be one of 'nearest', 'bilinear' or 'trilinear'"),
        ("scale", (1.0, -1.0, 1.0), "scale must be >= 0"),
        ("scale", (1.0, np.nan, 1.0), "scale must be finite"),
        ("uv_scale", (np.inf, 1.0), "uv_scale must be finite"),
        ("uv_offset", (0.0, np.nan), "uv_offset must be finite"),
    ]:
        with pytest.raises(ValueError) as info:
            _core.Texture(image, **{**ok, key: value})
        assert words in str(info.value)
    tex = _core.Texture(image, **ok)
    with pytest.raises(ValueError, match=r"footprint must have shape \(2,\), got \(3,\)"):
        tex.sample(np.zeros((2, 2)), np.zeros(3))


# ---------------------------------------------------------------------------------------------
# Attributes, sharing, pickling


def test_attributes_and_repr(tmp_path):
    path = tmp_path / "wood.png"
    Image.fromarray(np.zeros((4, 8, 3), np.uint8)).save(path)
    tex = pt.Texture(path, wrap="mirror", filter="trilinear", scale=(0.5, 0.25, 1.0), uv_scale=(2, 3),
                     uv_offset=(0.5, 0))
    assert tex.shape == (4, 8, 3) and tex.channels == 3
    assert (tex.color_space, tex.wrap, tex.filter) == ("srgb", "mirror", "trilinear")
    assert tex.scale == (0.5, 0.25, 1.0) and tex.uv_scale == (2.0, 3.0) and tex.uv_offset == (0.5, 0.0)
    assert tex.path == str(path)
    assert tex.nbytes == (32 + 8 + 2 + 1) * 3 * 4
    assert str(path) in repr(tex) and "8x4 RGB" in repr(tex) and "trilinear" in repr(tex)
    assert isinstance(tex._native, _core.Texture) and isinstance(tex._image, _core.Image)
    with pytest.raises(AttributeError):
        tex.wrap = "clamp"
    grey = pt.Texture(np.zeros((2, 2), np.uint8), scale=2)
    assert grey.scale == (2.0, 2.0, 2.0) and "2x2 grey" in repr(grey)


def test_equality_and_hash_are_by_identity():
    data = np.zeros((2, 2), np.uint8)
    a, b = pt.Texture(data), pt.Texture(data)
    assert a == a and a != b and hash(a) != hash(b)
    assert len({a, b, a}) == 2
    assert copy.copy(a) is a and copy.deepcopy(a) is a  # immutable: copies would duplicate the texels


def test_with_options_shares_the_image():
    tex = pt.Texture(np.random.default_rng(12).random((4, 4, 3)).astype(np.float32))
    other = tex.with_options(wrap="clamp", filter="nearest", scale=2.0, uv_scale=(2, 2), uv_offset=(0.1, 0.2))
    assert other._image is tex._image and other.nbytes == tex.nbytes
    assert (other.wrap, other.filter, other.scale, other.uv_scale, other.uv_offset) == (
        "clamp", "nearest", (2.0, 2.0, 2.0), (2.0, 2.0), (0.1, 0.2))
    assert (tex.wrap, tex.filter, tex.scale) == ("repeat", "bilinear", (1.0, 1.0, 1.0))  # unchanged
    assert tex.with_options()._image is tex._image
    uv = [[0.3, 0.6]]
    np.testing.assert_allclose(other.sample(uv), 2 * tex.with_options(wrap="clamp", filter="nearest",
                                                                      uv_scale=(2, 2), uv_offset=(0.1, 0.2)).sample(uv))


def test_pickle_round_trip(tmp_path):
    path = tmp_path / "t.png"
    Image.fromarray(np.random.default_rng(13).integers(0, 256, (6, 5, 3), dtype=np.uint8)).save(path)
    tex = pt.Texture(path, wrap="mirror", filter="trilinear", scale=(1, 0.5, 2), uv_scale=(3, 1), uv_offset=(0, 0.5))
    back = pickle.loads(pickle.dumps(tex))
    assert back is not tex and isinstance(back, pt.Texture)
    for name in ("shape", "color_space", "wrap", "filter", "scale", "uv_scale", "uv_offset", "path", "nbytes"):
        assert getattr(back, name) == getattr(tex, name), name
    assert np.array_equal(texels(back), texels(tex))
    uv = np.random.default_rng(14).uniform(-1, 2, (50, 2))
    assert np.array_equal(back.sample(uv, -3.0), tex.sample(uv, -3.0))
