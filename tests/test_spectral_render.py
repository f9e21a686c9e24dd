"""Spectral rendering through ``pt.render``: the ColorChecker through the renderer against
colour-science, every shading path (eight hits in lanes, one hit with per-term outputs, mirrors,
lobes beyond Blinn-Phong), the ``xyz`` output, RGB scenes left on their kernels, metamerism, and
the errors."""

from __future__ import annotations

import warnings

import colour
import numpy as np
import pytest

import phongtrace as pt
from conftest import quad
from phongtrace.spectrum import SRGB_FROM_XYZ, XYZ_FROM_SRGB, Spectrum, illuminant

CMFS = colour.MSDS_CMFS["CIE 1931 2 Degree Standard Observer"]


def _patch_scene(diffuse: object, light: object) -> tuple[pt.Scene, pt.Camera]:
    """A Lambertian square facing the camera, lit head-on (N.L = 1) by a directional light."""
    scene = pt.Scene()
    scene.add_mesh(quad(1.0), pt.Material(diffuse=diffuse, ambient=0, specular=0))
    scene.add_light(pt.DirectionalLight(direction=(0, 0, -1), intensity=light))
    return scene, pt.Camera(eye=(0, 0, 3), target=(0, 0, 0), fov=20, width=8, height=8)


@pytest.mark.parametrize("name", ["D65", "A"])
def test_colorchecker_through_the_renderer_matches_colour_science(name):
    """The issue's check, through ``pt.render``: each ColorChecker patch as a Lambertian patch at
    normal incidence equals ``XYZ_to_sRGB(sd_to_XYZ(patch, cmfs, illuminant) / 100,
    apply_cctf_encoding=False)`` within 1e-3 at 470 wavelengths (colour-science's defaults, the
    expression verbatim; see tests/test_spectrum.py for the like-for-like integral)."""
    worst = 0.0
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # colour-science says it extrapolates the patch's ends
        for patch in colour.SDS_COLOURCHECKERS["ColorChecker N Ohta"].values():
            scene, camera = _patch_scene(Spectrum(patch.wavelengths, patch.values), illuminant(name))
            frame = pt.render(scene, camera, wavelengths=470)
            got = frame.color[4, 4].astype(np.float64)
            assert np.all(frame.color == frame.color[4, 4])  # flat, head-on: every pixel alike
            xyz = colour.sd_to_XYZ(patch, CMFS, colour.SDS_ILLUMINANTS[name]) / 100
            want = colour.XYZ_to_sRGB(xyz, apply_cctf_encoding=False)
            worst = max(worst, float(np.abs(got - want).max()))
    assert worst < 1e-3, worst


def _lit_scene(material: pt.Material, light_intensity: object, ambient: object = 0.2) -> tuple[pt.Scene, pt.Camera]:
    """A sphere over a mirror floor under a spot, a point, a directional and an ambient light."""
    scene = pt.Scene()
    scene.add_mesh(pt.uv_sphere(radius=0.8, segments=40, rings=20), material)
    floor = pt.Material(diffuse=(0.3, 0.4, 0.5), specular=0.2, reflectivity=0.3)
    scene.add_mesh(quad(3.0), floor, transform=np.array(
        [[1, 0, 0, 0], [0, 0, 1, -0.8], [0, -1, 0, 0], [0, 0, 0, 1]], dtype=float))
    scene.add_light(pt.SpotLight(position=(2, 3, 2), direction=(-2, -3, -2), intensity=light_intensity,
                                 cutoff=40, exponent=4, attenuation=(1, 0, 0.05)))
    scene.add_light(pt.PointLight(position=(-2, 2, 3), intensity=illuminant("A"), scale=0.7,
                                  attenuation=(1, 0.1, 0.0)))
    scene.add_light(pt.DirectionalLight(direction=(0, -1, -1), intensity=(0.3, 0.3, 0.35)))
    scene.add_light(pt.AmbientLight(intensity=ambient))
    return scene, pt.Camera(eye=(0, 0.5, 4), target=(0, 0, 0), fov=45, width=48, height=36)


@pytest.mark.parametrize("kwargs", [
    {},
    {"specular_model": "phong", "shininess": 12.0},
    {"specular_model": "ggx", "roughness": 0.3},
    {"diffuse_model": "oren_nayar", "sigma": 0.6},
    {"diffuse_model": "gooch"},
])
def test_every_path_sums_its_terms_to_the_colour(kwargs):
    kd = Spectrum([380, 500, 600, 700], [0.1, 0.7, 0.3, 0.8])
    m = pt.Material(diffuse=kd, specular=Spectrum([400, 700], [0.2, 0.6]), ambient=kd * 0.5,
                    emissive=Spectrum([400, 500, 800], [0.0, 0.05, 0.0]), **kwargs)
    scene, camera = _lit_scene(m, illuminant("D65"), ambient=illuminant("E"))
    outputs = ["color", "emissive", "ambient", "diffuse", "specular", "reflected",
               *(f"light:{i}" for i in range(4))]
    frame = pt.render(scene, camera, outputs=outputs, max_depth=2)
    assert "spectral" in frame.stats["effects"]
    total = sum(frame[t] for t in ("emissive", "ambient", "diffuse", "specular", "reflected"))
    np.testing.assert_allclose(total, frame.color, rtol=1e-5, atol=1e-6)
    per_light = sum(frame[f"light:{i}"] for i in range(4)) + frame["emissive"] + frame["reflected"]
    np.testing.assert_allclose(per_light, frame.color, rtol=1e-5, atol=1e-6)
    # The colour-only render takes the eight-lane kernel (no mirrors): the same colours as the
    # per-term kernel of the one-hit path without mirrors.
    lanes = pt.render(scene, camera, max_depth=0).color
    one_hit = pt.render(scene, camera, outputs=["color", "diffuse"], max_depth=0).color
    np.testing.assert_allclose(lanes, one_hit, rtol=1e-5, atol=1e-6)
    assert np.all(np.isfinite(frame.color)) and frame.color.max() > 0.05


def test_spectral_equals_the_per_wavelength_sum_it_stands_for():
    """One pixel checked against the model evaluated wavelength by wavelength in NumPy: a
    Lambertian patch under a point light with attenuation, ``sum_k w_k kd(l_k) S(l_k) fatten
    (N.L) cmf(l_k)`` -> XYZ -> sRGB."""
    kd = Spectrum([360, 450, 550, 650, 830], [0.9, 0.1, 0.6, 0.2, 0.5])
    scene = pt.Scene()
    scene.add_mesh(quad(1.0), pt.Material(diffuse=kd, ambient=0, specular=0))
    scene.add_light(pt.PointLight(position=(0.3, 0.2, 2.0), intensity=illuminant("A"), scale=2.0,
                                  attenuation=(1, 0, 0.5)))
    camera = pt.Camera(eye=(0, 0, 3), target=(0, 0, 0), fov=20, width=8, height=8)
    frame = pt.render(scene, camera, outputs=["color", "position"], wavelengths=47)
    p = frame.position[3, 5].astype(np.float64)
    to_light = np.array([0.3, 0.2, 2.0]) - p
    r = np.linalg.norm(to_light)
    geometric = (to_light[2] / r) / (1 + 0.5 * r * r)  # N.L * fatten
    wl, w = pt.spectrum.wavelength_samples(47)
    cmf = np.stack([np.interp(wl, CMFS.wavelengths, CMFS.values[:, c]) for c in range(3)], -1)
    s = illuminant("A")(wl)
    s = 2.0 * s / np.sum(w * s * cmf[:, 1])
    xyz = np.sum((w * kd(wl) * s * geometric)[:, None] * cmf, axis=0)
    np.testing.assert_allclose(frame.color[3, 5], SRGB_FROM_XYZ @ xyz, rtol=2e-5, atol=1e-7)


def test_xyz_output_is_the_colour_in_xyz():
    scene, camera = _patch_scene(Spectrum([400, 700], [0.2, 0.8]), illuminant("D65"))
    frame = pt.render(scene, camera, outputs=["color", "xyz"])
    np.testing.assert_allclose(frame["xyz"], frame.color.astype(np.float64) @ XYZ_FROM_SRGB.T, rtol=1e-6)
    # A white reflector under D65 of luminance 1 has Y = 1; an RGB render has the output too.
    scene, camera = _patch_scene(Spectrum([360, 830], [1.0, 1.0]), illuminant("D65"))
    assert abs(pt.render(scene, camera, outputs=["xyz"])["xyz"][4, 4, 1] - 1.0) < 1e-4
    rgb_scene, _ = _patch_scene((0.5, 0.5, 0.5), 1.0)
    assert pt.render(rgb_scene, camera, outputs=["xyz"])["xyz"].shape == (8, 8, 3)


def test_rgb_scenes_stay_on_the_rgb_kernels():
    scene, camera = _lit_scene(pt.Material(diffuse=(0.6, 0.3, 0.2)), (1.0, 0.9, 0.8))
    scene.set_material(0, pt.Material(diffuse=(0.6, 0.3, 0.2)))
    # The point light's intensity is a Spectrum in _lit_scene: replace it by RGB for this test.
    rgb = pt.Scene()
    for mesh, material, transform in scene.instances:
        rgb.add_mesh(mesh, material, transform)
    for light in scene.lights:
        rgb.add_light(pt.spectrum.rgb_view(light))
    frame = pt.render(rgb, camera)
    assert "spectral" not in frame.stats["effects"]
    rows = {name: on for name, on, _ in pt.explain(rgb, camera)}
    assert not rows["spectral"]
    # Asked for, the same RGB scene renders spectrally (its colours upsampled): close, not equal.
    spectral = pt.render(rgb, camera, wavelengths=94)
    assert "spectral" in spectral.stats["effects"]
    assert 0 < np.abs(spectral.color - frame.color).max() < 0.05
    why = {name: why for name, _, why in pt.explain(rgb, camera, wavelengths=94)}["spectral"]
    assert "94 wavelength samples" in why


def test_metamers_match_under_d65_and_differ_under_a():
    """Two reflectances with one colour under D65 (a metameric black added to one) render alike
    under D65 and apart under illuminant A, which RGB rendering cannot show: their RGB under D65,
    the only colour an RGB renderer has, is the same."""
    first = Spectrum([360, 450, 520, 600, 680, 830], [0.3, 0.45, 0.6, 0.5, 0.4, 0.35])
    second = pt.spectrum.metamer(first)
    assert np.abs(first(np.arange(400, 700)) - second(np.arange(400, 700))).max() > 0.1
    d65_a = pt.render(*_patch_scene(first, illuminant("D65")), wavelengths=470).color[4, 4]
    d65_b = pt.render(*_patch_scene(second, illuminant("D65")), wavelengths=470).color[4, 4]
    a_a = pt.render(*_patch_scene(first, illuminant("A")), wavelengths=470).color[4, 4]
    a_b = pt.render(*_patch_scene(second, illuminant("A")), wavelengths=470).color[4, 4]
    assert np.abs(d65_a - d65_b).max() < 2e-3
    assert np.abs(a_a - a_b).max() > 0.02
    np.testing.assert_allclose(first.rgb("reflectance"), second.rgb("reflectance"), atol=2e-3)


def test_spectral_errors_name_their_argument(tmp_path):
    kd = Spectrum([400, 700], [0.2, 0.8])
    scene, camera = _patch_scene(kd, illuminant("D65"))
    for bad in (0, -3, 2.5, "many"):
        with pytest.raises((ValueError, TypeError), match="wavelengths"):
            pt.render(scene, camera, wavelengths=bad)
    with pytest.raises(ValueError, match="light_cutoff"):
        pt.render(scene, camera, light_cutoff=1e-3)
    with pytest.raises(ValueError, match="illuminant"):
        illuminant("D50x")


@pytest.mark.parametrize("kwargs", [{}, {"specular_model": "ggx", "roughness": 0.3}, {"diffuse_model": "gooch"}])
def test_f64_reference_renders_spectrally_like_f32(kwargs):
    """The f64 reference mode reads the same colour tables: f32 is within its rounding, with
    mirrors, shadows-free lights of every kind, textures upsampled per hit."""
    tex = pt.Texture(np.full((2, 2, 3), (0.2, 0.7, 0.4), np.float32), color_space="linear")
    m = pt.Material(diffuse=Spectrum([380, 500, 600, 700], [0.1, 0.7, 0.3, 0.8]), specular=0.3,
                    ambient=tex, **kwargs)
    scene, camera = _lit_scene(m, illuminant("D65"), ambient=illuminant("E"))
    f32 = pt.render(scene, camera, max_depth=2, wavelengths=94).color
    f64 = pt.render(scene, camera, max_depth=2, wavelengths=94, precision="f64").color
    assert f64.dtype == np.float64 and f64.max() > 0.05
    np.testing.assert_allclose(f32, f64, rtol=1e-4, atol=2e-5)


@pytest.mark.parametrize("slot", ["diffuse", "specular", "ambient", "colors"])
def test_textures_and_vertex_colours_are_upsampled_per_hit(slot):
    """A constant texture (or vertex colour) in a spectral scene renders as the same constant given
    as RGB: the per-hit upsampling (the Smits bases under each light, weighted by the texel)
    equals the table of the constant; every term still sums to the colour."""
    rgb = (0.2, 0.7, 0.4)
    tex = pt.Texture(np.full((2, 2, 3), rgb, np.float32), color_space="linear")
    plain = {"diffuse": 0.6, "specular": 0.3, "ambient": 0.2}
    base = dict(plain, specular_model="phong", shininess=8.0)
    if slot == "colors":
        textured, constant = pt.Material(**base), pt.Material(**dict(base, diffuse=tuple(0.6 * c for c in rgb)))
    else:
        textured, constant = pt.Material(**dict(base, **{slot: tex})), pt.Material(**dict(base, **{slot: rgb}))
    outputs = ["color", "emissive", "ambient", "diffuse", "specular", "reflected", *(f"light:{i}" for i in range(4))]
    frames = []
    for material in (textured, constant):
        scene, camera = _lit_scene(material, illuminant("D65"), ambient=illuminant("E"))
        if slot == "colors" and material is textured:
            mesh, m, transform = scene.instances[0]
            coloured = pt.Mesh(mesh.vertices, mesh.faces, mesh.normals, mesh.uvs,
                               colors=np.tile(rgb, (len(mesh.vertices), 1)))
            rebuilt = pt.Scene()
            rebuilt.add_mesh(coloured, m, transform)
            for mesh_, m_, t_ in scene.instances[1:]:
                rebuilt.add_mesh(mesh_, m_, t_)
            for light in scene.lights:
                rebuilt.add_light(light)
            scene = rebuilt
        frames.append(pt.render(scene, camera, outputs=outputs, max_depth=1, wavelengths=94))
        assert "spectral" in frames[-1].stats["effects"]
    np.testing.assert_allclose(frames[0].color, frames[1].color, rtol=2e-5, atol=2e-6)
    total = sum(frames[0][t] for t in ("emissive", "ambient", "diffuse", "specular", "reflected"))
    np.testing.assert_allclose(total, frames[0].color, rtol=1e-5, atol=1e-6)
    lanes = pt.render(scene, camera, max_depth=0, wavelengths=94).color
    one_hit = pt.render(scene, camera, outputs=["color", "diffuse"], max_depth=0, wavelengths=94).color
    np.testing.assert_allclose(lanes, one_hit, rtol=1e-5, atol=1e-6)
