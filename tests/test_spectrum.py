"""Spectral colour (phongtrace.spectrum): spectra, the CIE tables, Smits upsampling, light normalisation,
and the per-(material, light) colour tables checked against colour-science on the ColorChecker."""

from __future__ import annotations

import itertools
import pickle
import warnings

import colour
import numpy as np
import pytest
from colour import SpectralShape
from colour.algebra import LinearInterpolator

import phongtrace as pt
from conftest import quad
from phongtrace import spectrum as sp
from phongtrace.spectrum import Spectrum, illuminant, is_spectral, rgb_view, tables, wavelength_samples

CMFS = colour.MSDS_CMFS["CIE 1931 2 Degree Standard Observer"]
GRID_1NM = SpectralShape(360, 830, 1)
#: The measured largest round-trip error of from_rgb over [0, 1]^3: the white basis (the constant 1)
#: has sRGB (1.00016, 0.99998, 0.99976) under the D65 table, so an error of up to 2.41e-4 * min(rgb).
ROUND_TRIP = 2.5e-4


def patches() -> dict:
    return dict(colour.SDS_COLOURCHECKERS["ColorChecker N Ohta"])


def srgb_derived() -> colour.RGB_Colourspace:
    """colour-science's sRGB with its matrices derived from the primaries and white, as ours are."""
    cs = colour.RGB_COLOURSPACES["sRGB"].copy()
    cs.use_derived_matrix_XYZ_to_RGB = True
    cs.use_derived_matrix_RGB_to_XYZ = True
    return cs


def lambertian_colour(patch: colour.SpectralDistribution, light: pt.DirectionalLight, n: int) -> np.ndarray:
    """A Lambertian patch's colour per unit N.L: the ``diffuse`` table of one material and one light."""
    m = pt.Material(diffuse=Spectrum(patch.wavelengths, patch.values), ambient=0, specular=0)
    return tables([m], [light], n)["diffuse"][0, 0].astype(np.float64)


# --- Spectrum: validation -------------------------------------------------------------------------

@pytest.mark.parametrize("wl, values, message", [
    ([400, 450, 480, 510, 500], [1, 1, 1, 1, 1], "wavelengths_nm must be strictly increasing, got 500.0 after 510.0 "
                                                 "at index 4"),
    ([400, 400], [1, 1], "wavelengths_nm must be strictly increasing, got 400.0 after 400.0 at index 1"),
    ([400, np.nan, 600], [1, 1, 1], "wavelengths_nm must be finite, got nan at index 1"),
    ([400, 500, np.inf], [1, 1, 1], "wavelengths_nm must be finite, got inf at index 2"),
    ([400, 500, 600], [1, -0.5, 1], r"values must be >= 0, got -0.5 at index 1"),
    ([400, 500, 600], [1, 1, np.nan], "values must be finite, got nan at index 2"),
    ([400, 500, 600], [1, 1], "values must have one value per wavelength: 3 wavelengths_nm, got 2 values"),
    ([500], [1], "wavelengths_nm must have at least 2 samples, got 1"),
    ([[400, 500]], [1, 1], r"wavelengths_nm must be a 1-D array, got shape \(1, 2\)"),
    ([400, 500], [[1, 1]], r"values must be a 1-D array, got shape \(1, 2\)"),
    ([900, 1000], [1, 1], "wavelengths_nm must overlap 360-830 nm .*, got 900-1000 nm"),
    ([200, 360], [1, 1], "wavelengths_nm must overlap 360-830 nm .*, got 200-360 nm"),
    ([400, 500], [1, 1e39], "values must be at most"),
])
def test_spectrum_refuses_bad_input_naming_the_argument(wl, values, message):
    with pytest.raises(ValueError, match=message):
        Spectrum(wl, values)


def test_spectrum_refuses_non_numbers_with_a_type_error():
    with pytest.raises(TypeError, match="wavelengths_nm must hold real numbers"):
        Spectrum(["a", "b"], [1, 1])
    with pytest.raises(TypeError, match="values must hold real numbers"):
        Spectrum([400, 500], [None, 1])


def test_spectrum_accepts_a_range_that_only_partly_overlaps_the_visible():
    s = Spectrum([300, 400], [1, 1])
    assert s(350) == 1.0 and s(401) == 0.0


# --- Spectrum: evaluation and value semantics -----------------------------------------------------

def test_spectrum_is_piecewise_linear_and_zero_outside():
    s = Spectrum([400, 500, 700], [1.0, 3.0, 0.0])
    assert s(400) == 1.0 and s(500) == 3.0 and s(700) == 0.0
    assert s(450) == pytest.approx(2.0) and s(600) == pytest.approx(1.5) and s(425) == pytest.approx(1.5)
    assert s(399.999) == 0.0 and s(700.001) == 0.0 and s(360) == 0.0 and s(830) == 0.0
    out = s(np.array([[350.0, 450.0], [650.0, 900.0]]))
    assert isinstance(out, np.ndarray) and out.shape == (2, 2)
    np.testing.assert_allclose(out, [[0.0, 2.0], [0.75, 0.0]])
    assert isinstance(s(450), float)


def test_spectrum_is_immutable_hashable_picklable():
    s = Spectrum([400, 500, 600], [0.1, 0.5, 0.2])
    assert not s.values.flags.writeable and not s.wavelengths_nm.flags.writeable
    with pytest.raises(ValueError):
        s.values[0] = 2.0
    with pytest.raises(AttributeError, match="immutable"):
        s._values = np.zeros(3)  # type: ignore[misc]
    back = pickle.loads(pickle.dumps(s))
    assert back == s and hash(back) == hash(s) and not back.values.flags.writeable
    assert s != Spectrum([400, 500, 600], [0.1, 0.5, 0.3]) and s != Spectrum([400, 500, 601], [0.1, 0.5, 0.2])
    assert Spectrum([400.0, 500.0], [-0.0, 1.0]) == Spectrum([400, 500], [0, 1])
    assert hash(Spectrum([400.0, 500.0], [-0.0, 1.0])) == hash(Spectrum([400, 500], [0, 1]))
    # The input array is copied: changing it later changes nothing.
    values = np.array([1.0, 2.0])
    t = Spectrum([400, 500], values)
    values[0] = 9.0
    assert t(400) == 1.0


def test_spectrum_repr_and_scaling():
    s = Spectrum([400, 500], [0.5, 1.0])
    assert repr(s) == "Spectrum([400.0, 500.0], [0.5, 1.0])"
    assert "471 samples over 360-830 nm" in repr(illuminant("D65"))
    assert 2 * s == Spectrum([400, 500], [1.0, 2.0]) == s * 2.0
    with pytest.raises(ValueError, match="factor >= 0, got -1.0"):
        s * -1.0
    with pytest.raises(TypeError):
        s * "2"  # type: ignore[operator]
    with pytest.raises(TypeError):
        s * s  # type: ignore[operator]


# --- CIE data, illuminants and matrices ------------------------------------------------------------

def test_shipped_cie_tables_equal_colour_sciences():
    wl, cmf, d65 = sp._cie()
    np.testing.assert_array_equal(wl, np.arange(360, 831))
    np.testing.assert_allclose(cmf, CMFS.values, rtol=1e-12, atol=0)
    table = colour.SDS_ILLUMINANTS["D65"]  # 5 nm, 300-780 nm
    at5 = np.arange(360, 781, 5)
    np.testing.assert_array_equal(d65[at5 - 360], table[at5])
    assert d65[-1] == 60.3125  # the CIE's 1 nm table at 830 nm


def test_illuminants_by_name():
    for name in ("D65", "d65", "A", "a", "E", "e"):
        assert illuminant(name)(560) == pytest.approx(100.0, abs=1e-9)
    assert pt.illuminant("A") is illuminant("a") and pt.Spectrum is Spectrum
    a = colour.sd_CIE_standard_illuminant_A(GRID_1NM)
    np.testing.assert_allclose(illuminant("A").values, a.values, rtol=1e-12)
    assert illuminant("E")(360) == illuminant("E")(830) == illuminant("E")(600) == 100.0
    with pytest.raises(ValueError, match=r"unknown illuminant 'D50': known are \['A', 'D65', 'E'\]"):
        illuminant("D50")
    with pytest.raises(TypeError, match="illuminant name must be a str"):
        illuminant(65)  # type: ignore[arg-type]


def test_srgb_matrices_are_derived_from_the_primaries_like_colour_sciences():
    cs = srgb_derived()
    np.testing.assert_allclose(sp.SRGB_FROM_XYZ, cs.matrix_XYZ_to_RGB, rtol=0, atol=1e-12)
    np.testing.assert_allclose(sp.XYZ_FROM_SRGB, cs.matrix_RGB_to_XYZ, rtol=0, atol=1e-12)
    # The nominal D65 white point (0.3127, 0.3290) at Y = 1 is sRGB white.
    white = np.array([0.3127 / 0.3290, 1.0, (1 - 0.3127 - 0.3290) / 0.3290])
    np.testing.assert_allclose(sp.SRGB_FROM_XYZ @ white, [1, 1, 1], atol=1e-14)
    assert not sp.SRGB_FROM_XYZ.flags.writeable


def test_spectrum_xyz_matches_colour_integration():
    # D65 itself as an illuminant (Y = 1) and a patch as a reflectance under D65, on the 1 nm grid.
    d65 = colour.SDS_ILLUMINANTS["D65"].copy().align(GRID_1NM)  # linear (its interpolator); constant past 780
    np.testing.assert_allclose(illuminant("D65").xyz("illuminant"), [0.95047, 1.0, 1.08883], atol=1e-5)
    patch = patches()["dark skin"]
    ours = Spectrum(patch.wavelengths, patch.values).xyz("reflectance")
    r = patch.copy().interpolate(SpectralShape(380, 780, 1), interpolator=LinearInterpolator)
    r = r.extrapolate(GRID_1NM, extrapolator_kwargs={"method": "Constant", "left": 0, "right": 0})
    np.testing.assert_allclose(ours, colour.sd_to_XYZ(r, CMFS, d65, method="Integration") / 100, atol=1e-6)
    # Emission: the equal-energy spectrum of value 1 has luminance 1.
    assert Spectrum([360, 830], [1.0, 1.0]).xyz("emission")[1] == pytest.approx(1.0, abs=1e-12)
    with pytest.raises(ValueError, match=r"kind must be one of \['reflectance', 'illuminant', 'emission'\]"):
        illuminant("E").xyz("light")


# --- Smits upsampling ------------------------------------------------------------------------------

def test_smits_bases_are_in_unit_range_with_their_corners_as_srgb():
    wl, bases = sp._smits()
    assert bases.min() >= 0 and bases.max() <= 1 and wl[0] == 360 and wl[-1] == 830
    corners = [(1, 1, 1), (0, 1, 1), (1, 0, 1), (1, 1, 0), (1, 0, 0), (0, 1, 0), (0, 0, 1)]
    for j, corner in enumerate(corners):
        c = Spectrum(wl, bases[:, j]).rgb()
        np.testing.assert_allclose(c, corner, atol=ROUND_TRIP if j == 0 else 1e-9)
    np.testing.assert_array_equal(bases[:, 0], 1.0)  # white is the constant 1


@pytest.mark.parametrize("rgb, expected", [
    # (r, g, b) -> (weights of white, cyan, magenta, yellow, red, green, blue), one case per ordering.
    ((0.2, 0.5, 0.9), (0.2, 0.3, 0, 0, 0, 0, 0.4)),  # r <= g <= b
    ((0.2, 0.9, 0.5), (0.2, 0.3, 0, 0, 0, 0.4, 0)),  # r <= b < g
    ((0.5, 0.2, 0.9), (0.2, 0, 0.3, 0, 0, 0, 0.4)),  # g <= r <= b
    ((0.9, 0.2, 0.5), (0.2, 0, 0.3, 0, 0.4, 0, 0)),  # g <= b < r
    ((0.5, 0.9, 0.2), (0.2, 0, 0, 0.3, 0, 0.4, 0)),  # b <= r <= g
    ((0.9, 0.5, 0.2), (0.2, 0, 0, 0.3, 0.4, 0, 0)),  # b <= g < r
])
def test_from_rgb_is_smits_combination(rgb, expected):
    wl, bases = sp._smits()
    s = Spectrum.from_rgb(rgb)
    np.testing.assert_array_equal(s.wavelengths_nm, wl)
    np.testing.assert_allclose(s.values, bases @ np.array(expected), atol=1e-15)


def test_from_rgb_round_trips_within_the_white_bound():
    g = np.linspace(0, 1, 11)
    worst = worst_no_white = worst_illuminant = 0.0
    for c in itertools.product(g, g, g):
        s = Spectrum.from_rgb(c)
        assert s.values.min() >= 0 and s.values.max() <= 1 + 1e-12
        err = np.abs(s.rgb() - c).max()
        worst = max(worst, err)
        if min(c) == 0:  # no white in the mix: the fitted bases are exact
            worst_no_white = max(worst_no_white, err)
        si = Spectrum.from_rgb(c, kind="illuminant")
        assert si.values.min() >= 0
        worst_illuminant = max(worst_illuminant, np.abs(si.rgb("emission") - c).max())
    assert worst <= ROUND_TRIP and worst_illuminant <= ROUND_TRIP
    assert worst_no_white < 1e-9
    # Linear within an ordering, so values above 1 work too (the bound scales with the smallest channel).
    big = np.array([3.0, 1.0, 2.0])
    assert np.abs(Spectrum.from_rgb(big).rgb() - big).max() <= ROUND_TRIP * big.min()
    assert Spectrum.from_rgb(0.5) == Spectrum.from_rgb((0.5, 0.5, 0.5))


def test_illuminant_upsampling_is_the_reflectance_times_unit_d65():
    c = (0.3, 0.6, 0.2)
    wl = np.arange(360.0, 831.0)
    d65 = illuminant("D65")
    unit = d65(wl) / d65.xyz("emission")[1]
    np.testing.assert_allclose(Spectrum.from_rgb(c, "illuminant")(wl), Spectrum.from_rgb(c)(wl) * unit, rtol=1e-12)
    assert Spectrum.from_rgb(1.0, "illuminant").xyz("emission")[1] == pytest.approx(1.0, abs=1e-12)


@pytest.mark.parametrize("value, error, message", [
    ((0.1, -0.2, 0.3), ValueError, r"rgb must be >= 0"),
    ((0.1, np.nan, 0.3), ValueError, r"rgb\[1\] must be finite"),
    ((0.1, 0.2), ValueError, "rgb must have 3 components, got 2"),
    ("red", TypeError, "rgb must be a sequence of 3 numbers"),
])
def test_from_rgb_refuses_bad_rgb(value, error, message):
    with pytest.raises(error, match=message):
        Spectrum.from_rgb(value)


def test_from_rgb_refuses_an_unknown_kind():
    with pytest.raises(ValueError, match=r"kind must be one of \['reflectance', 'illuminant'\], got 'emission'"):
        Spectrum.from_rgb(0.5, kind="emission")
    with pytest.raises(TypeError, match="kind must be a str"):
        Spectrum.from_rgb(0.5, kind=1)  # type: ignore[arg-type]


# --- Wavelength samples ----------------------------------------------------------------------------

def test_wavelength_samples_are_bin_midpoints():
    wl, w = wavelength_samples(4)
    np.testing.assert_allclose(wl, [418.75, 536.25, 653.75, 771.25])
    np.testing.assert_allclose(w, 117.5)
    wl, w = wavelength_samples(1)
    assert wl.tolist() == [595.0] and w.tolist() == [470.0]
    for bad, error in ((0, ValueError), (-3, ValueError), (2.5, TypeError), (True, TypeError), ("8", TypeError)):
        with pytest.raises(error, match="wavelengths must"):
            wavelength_samples(bad)


# --- Lights and materials --------------------------------------------------------------------------

def test_a_spectral_light_is_normalised_to_luminance_one_times_scale():
    white = pt.Material(diffuse=Spectrum([360, 830], [1.0, 1.0]), ambient=0, specular=0)
    y_of = sp.XYZ_FROM_SRGB[1]
    for n in (1, 7, 47, 470):
        for scale in (1.0, 2.5):
            for light in (pt.DirectionalLight(intensity=illuminant("A"), scale=scale),
                          pt.PointLight((0, 0, 1), intensity=Spectrum([500, 600], [3, 7]), scale=scale)):
                d = tables([white], [light], n)["diffuse"][0, 0].astype(np.float64)
                assert y_of @ d == pytest.approx(scale, rel=1e-6), (n, light)
    # Its XYZ is integral(S cmf) / integral(S ybar) (here against colour-science's 1 nm sum).
    d = tables([white], [pt.DirectionalLight(intensity=illuminant("A"))], 470)["diffuse"][0, 0]
    a = colour.sd_CIE_standard_illuminant_A(GRID_1NM)
    xyz = colour.sd_to_XYZ(a, CMFS, method="Integration", k=1.0)
    np.testing.assert_allclose(sp.XYZ_FROM_SRGB @ d, xyz / xyz[1], atol=1e-4)


def test_an_rgb_light_is_its_upsampled_illuminant():
    white = pt.Material(diffuse=Spectrum([360, 830], [1.0, 1.0]), ambient=0, specular=0)
    d = tables([white], [pt.DirectionalLight(intensity=1.0)], 470)["diffuse"][0, 0]
    np.testing.assert_allclose(d, [1, 1, 1], atol=ROUND_TRIP + 1e-4)  # D65 of luminance 1
    doubled = tables([white], [pt.DirectionalLight(intensity=(1.0, 0.5, 0.2), scale=2.0)], 470)["diffuse"][0, 0]
    np.testing.assert_allclose(doubled, [2.0, 1.0, 0.4], atol=1e-3)


def test_light_scale():
    assert pt.DirectionalLight(intensity=0.5, scale=2) == pt.DirectionalLight(intensity=1.0)
    assert pt.AmbientLight(0.2, scale=0.5).intensity == (0.1, 0.1, 0.1)
    spot = pt.SpotLight((0, 0, 1), (0, 0, -1), intensity=illuminant("E"), scale=3.0)
    assert spot.intensity == illuminant("E") and spot.scale == 3.0
    assert pt.PointLight((0, 0, 1)).scale == 1.0
    for bad, error in ((-1.0, ValueError), (np.nan, ValueError), ("2", TypeError)):
        with pytest.raises(error, match="scale must"):
            pt.PointLight((0, 0, 1), scale=bad)
    dark = pt.DirectionalLight(intensity=Spectrum([360, 830], [0.0, 0.0]), scale=0.0)
    m = pt.Material(diffuse=illuminant("E") * 0.01)
    assert np.all(tables([m], [dark], 16)["diffuse"] == 0)


def test_a_light_without_visible_luminance_is_refused_naming_it():
    m = pt.Material(diffuse=Spectrum([360, 830], [1.0, 1.0]))
    lights = [pt.AmbientLight(0.1), pt.DirectionalLight(intensity=Spectrum([360, 830], [0.0, 0.0]))]
    with pytest.raises(ValueError, match=r"lights\[1\].intensity has zero luminance at the 16 wavelength samples"):
        tables([m], lights, 16)


def test_material_takes_spectra_for_every_colour_coefficient():
    s = Spectrum([400, 700], [0.2, 0.8])
    m = pt.Material(emissive=s, ambient=s, diffuse=s, specular=s, reflectivity=s)
    assert all(getattr(m, name) is s for name in sp.COLOUR_FIELDS)
    assert hash(m) == hash(pt.Material(emissive=s, ambient=s, diffuse=s, specular=s, reflectivity=s))
    with pytest.raises(ValueError, match="reflectivity must be in \\[0, 1\\], got a spectrum up to 1.5"):
        pt.Material(reflectivity=Spectrum([400, 700], [0.5, 1.5]))
    with pytest.raises(ValueError, match=r"brdf takes RGB coefficients; this material's \['diffuse'\] are spectra"):
        pt.brdf(pt.Material(diffuse=s), (0, 0, 1), (0, 0, 1))


def test_is_spectral():
    s = Spectrum([400, 700], [0.2, 0.8])
    plain = [pt.Material()], [pt.AmbientLight(), pt.DirectionalLight()]
    assert not is_spectral(*plain)
    assert is_spectral([pt.Material(), pt.Material(reflectivity=s)], plain[1])
    assert is_spectral(plain[0], [pt.AmbientLight(intensity=s)])


def test_rgb_view():
    s = Spectrum([400, 700], [0.2, 0.8])
    plain, light = pt.Material(diffuse=(0.5, 0.4, 0.3)), pt.PointLight((0, 0, 1), intensity=0.7)
    assert rgb_view(plain) is plain and rgb_view(light) is light
    m = pt.Material(emissive=illuminant("E") * 0.01, diffuse=s, reflectivity=s, shininess=7.0)
    v = rgb_view(m)
    assert type(v) is pt.Material and v.shininess == 7.0 and v.ambient == m.ambient
    np.testing.assert_allclose(v.diffuse, s.rgb("reflectance"))
    np.testing.assert_allclose(v.emissive, (illuminant("E") * 0.01).rgb("emission"))
    np.testing.assert_allclose(v.reflectivity, np.clip(s.rgb(), 0, 1))
    lv = rgb_view(pt.SpotLight((0, 0, 1), (0, 0, -1), intensity=illuminant("D65"), scale=2.0, cutoff=20.0))
    assert type(lv) is pt.SpotLight and lv.scale == 1.0 and lv.cutoff == 20.0
    np.testing.assert_allclose(lv.intensity, 2.0 * illuminant("D65").rgb("illuminant"))
    # A monochromatic red is outside the sRGB gamut: its negative components are clipped for the RGB core.
    narrow = rgb_view(pt.Material(diffuse=Spectrum([600, 610, 620], [0.0, 1.0, 0.0])))
    assert min(narrow.diffuse) == 0.0
    with pytest.raises(TypeError, match="rgb_view takes a Material or a light, got str"):
        rgb_view("diffuse")


def test_rgb_view_renders_like_rgb():
    """The RGB view is a valid scene for the native core as it is today."""
    scene = pt.Scene()
    scene.add_mesh(quad(), rgb_view(pt.Material(diffuse=Spectrum.from_rgb((0.6, 0.3, 0.1)), ambient=0, specular=0)))
    scene.add_light(rgb_view(pt.DirectionalLight(direction=(0, 0, -1), intensity=illuminant("D65"))))
    cam = pt.Camera(eye=(0, 0, 3), target=(0, 0, 0), up=(0, 1, 0), fov=30.0, width=8, height=8)
    np.testing.assert_allclose(pt.render(scene, cam).color[4, 4], [0.6, 0.3, 0.1], atol=1e-3)


# --- tables ----------------------------------------------------------------------------------------

def test_tables_layout():
    s = Spectrum([400, 700], [0.2, 0.8])
    shared = pt.Material(diffuse=s, reflectivity=(0.1, 0.2, 0.3))
    materials = [shared, pt.Material(specular=0.5, reflectivity=s), shared]
    lights = [pt.PointLight((0, 0, 1)), pt.AmbientLight(0.2), pt.DirectionalLight(intensity=illuminant("A")),
              pt.AmbientLight(illuminant("E"), scale=0.1)]
    t = tables(materials, lights, 32)
    shapes = {"base": (3, 3), "diffuse": (3, 2, 3), "specular": (3, 2, 3), "reflectivity": (3, 3),
              "emissive": (3, 3), "ambient": (3, 2, 3), "light_colors": (4, 3), "bases": (4, 7, 3)}
    assert set(t) == set(shapes)
    for name, arr in t.items():
        assert arr.dtype == np.float32 and arr.flags.c_contiguous and arr.shape == shapes[name]
    np.testing.assert_array_equal(t["diffuse"][0], t["diffuse"][2])
    np.testing.assert_allclose(t["reflectivity"][0], (0.1, 0.2, 0.3), rtol=1e-7)
    np.testing.assert_allclose(t["reflectivity"][1], np.clip(s.rgb(), 0, 1), rtol=1e-6)
    # Light 0 of the table is the point light (white), light 1 the directional A, in list order.
    only_a = tables(materials, [lights[2]], 32)["diffuse"][:, 0]
    np.testing.assert_array_equal(t["diffuse"][:, 1], only_a)
    # Specular uses ks: the default 0.2 grey on material 0 and 0.5 on material 1.
    np.testing.assert_allclose(t["specular"][1], t["specular"][0] * 2.5, rtol=1e-5)
    # The ambient lights sum into base: ka (0.1 grey) times 0.2 white + 0.1 E at luminance 1.
    base_e = tables([pt.Material(emissive=0, ambient=1.0)], [pt.AmbientLight(illuminant("E"))], 32)["base"][0]
    base_w = tables([pt.Material(emissive=0, ambient=1.0)], [pt.AmbientLight(1.0)], 32)["base"][0]
    np.testing.assert_allclose(t["base"][1], 0.1 * (0.2 * base_w + 0.1 * base_e), rtol=1e-5)
    np.testing.assert_allclose(t["base"], t["emissive"] + t["ambient"].sum(axis=1), rtol=1e-6)
    # Each light's own colour: white RGB is D65 at luminance 1, a Spectrum has luminance scale.
    np.testing.assert_allclose(t["light_colors"][0], [1, 1, 1], atol=5e-3)
    assert sp.XYZ_FROM_SRGB[1] @ t["light_colors"][3].astype(np.float64) == pytest.approx(0.1, rel=1e-6)
    np.testing.assert_array_equal(t["light_colors"][2], tables([], [lights[2]], 32)["light_colors"][0])
    empty = tables([shared], [pt.AmbientLight(0.1)], 8)
    assert empty["diffuse"].shape == (1, 0, 3) and empty["specular"].shape == (1, 0, 3)


def test_tables_emission():
    e = pt.Material(emissive=Spectrum([360, 830], [1.0, 1.0]), ambient=0, diffuse=0, specular=0)
    for n in (1, 16, 470):
        base = tables([e], [], n)["base"][0].astype(np.float64)
        assert sp.XYZ_FROM_SRGB[1] @ base == pytest.approx(1.0, rel=1e-6)  # E of value 1 has luminance 1
    rgb = pt.Material(emissive=(0.3, 0.2, 0.1), ambient=0)
    np.testing.assert_allclose(tables([rgb], [], 470)["base"][0], (0.3, 0.2, 0.1), atol=1e-3)


def test_tables_ambient():
    white = Spectrum([360, 830], [1.0, 1.0])
    base = tables([pt.Material(emissive=0, ambient=white)], [pt.AmbientLight(illuminant("A"), scale=0.3)], 47)["base"]
    assert sp.XYZ_FROM_SRGB[1] @ base[0].astype(np.float64) == pytest.approx(0.3, rel=1e-6)
    lights = [pt.AmbientLight(0.25), pt.DirectionalLight(), pt.AmbientLight((0.25, 0.0, 0.5))]
    base = tables([pt.Material(emissive=0, ambient=white)], lights, 470)["base"][0]
    np.testing.assert_allclose(base, (0.5, 0.25, 0.75), atol=1e-3)  # the ambient intensities sum


def test_tables_give_the_bases_a_textured_colour_is_made_of():
    """A textured coefficient has no table entry (0): its colour under each light is its texel's
    Smits weights times ``bases``, which for a constant texel equals the table of that constant."""
    tex = pt.Texture(np.full((2, 2, 3), 0.5, dtype=np.float32))
    lights = [pt.DirectionalLight(intensity=illuminant("A")), pt.AmbientLight(illuminant("D65"))]
    t = tables([pt.Material(), pt.Material(specular=tex)], lights, 47)
    assert np.all(t["specular"][1] == 0) and t["bases"].shape == (2, 7, 3)
    rgb = np.array([0.2, 0.7, 0.4])
    plain = tables([pt.Material(specular=tuple(rgb))], lights, 47)["specular"][0, 0]
    np.testing.assert_allclose(sp._smits_weights(rgb) @ t["bases"][0], plain, rtol=1e-5, atol=1e-7)


def test_scene_files_refuse_spectra_and_keep_rgb_lights_as_they_were(tmp_path):
    cam = pt.Camera(eye=(0, 0, 3), target=(0, 0, 0), up=(0, 1, 0), fov=30.0, width=8, height=8)
    scene = pt.Scene()
    scene.add_mesh(quad(), pt.Material(diffuse=(0.5, 0.5, 0.5)))
    scene.add_light(pt.DirectionalLight(direction=(0, 0, -1), intensity=0.5, scale=2.0))
    pt.save_scene(tmp_path / "rgb.json", scene, cam)
    assert '"scale"' not in (tmp_path / "rgb.json").read_text()
    assert pt.load_scene(tmp_path / "rgb.json").scene.lights[0] == pt.DirectionalLight((0, 0, -1), 1.0)
    scene.add_light(pt.AmbientLight(illuminant("D65")))
    with pytest.raises(ValueError, match=r"lights\[1\].intensity is a Spectrum, and spectra are not yet in the scene"):
        pt.save_scene(tmp_path / "spectral.json", scene, cam)
    scene = pt.Scene()
    scene.add_mesh(quad(), pt.Material(diffuse=illuminant("E") * 0.005))
    with pytest.raises(ValueError, match="diffuse is a Spectrum, and spectra are not yet in the scene file format"):
        pt.save_scene(tmp_path / "spectral.json", scene, cam)


# --- The ColorChecker against colour-science ------------------------------------------------------

#: colour-science's own illuminant SDs on the 1 nm grid: its D65 (5 nm to 780 nm) interpolated linearly,
#: as the CIE's 1 nm table is, and held constant past 780 nm (only the normalisation sees that: under
#: 1e-6 relative); its A from the defining formula.
def colour_illuminant(name: str) -> colour.SpectralDistribution:
    if name == "A":
        return colour.sd_CIE_standard_illuminant_A(GRID_1NM)
    return colour.SDS_ILLUMINANTS[name].copy().align(GRID_1NM)


def like_ours(patch: colour.SpectralDistribution, shape: SpectralShape) -> colour.SpectralDistribution:
    """The same function our Spectrum is: linear between the patch's samples, zero outside them."""
    inner = SpectralShape(patch.shape.start, patch.shape.end, shape.interval)
    r = patch.copy().interpolate(inner, interpolator=LinearInterpolator)
    return r.extrapolate(shape, extrapolator_kwargs={"method": "Constant", "left": 0, "right": 0})


@pytest.mark.parametrize("name", ["D65", "A"])
def test_colorchecker_matches_colour_science(name):
    """The issue's check, like for like: each of the 24 ColorChecker N Ohta patches as a Lambertian
    reflector under D65 and A at normal incidence, against ``sd_to_XYZ(..., method="Integration") / 100``
    -> linear sRGB with no chromatic adaptation. colour-science's default method (ASTM E308, weighting
    factors at the patch's 5 nm) holds a patch's end values constant outside its 380-780 nm; here
    colour-science integrates the function our Spectrum is (linear, zero outside) on the CIE 1 nm grid.
    Measured at N = 470: 5.2e-5 (D65), 4.6e-5 (A), the difference between the CIE's 1 nm sum and our
    integral of the piecewise-linear model."""
    cs = srgb_derived()
    ill = colour_illuminant(name)
    light = pt.DirectionalLight(direction=(0, 0, -1), intensity=illuminant(name))
    worst = 0.0
    for patch in patches().values():
        xyz = colour.sd_to_XYZ(like_ours(patch, GRID_1NM), CMFS, ill, method="Integration") / 100
        ref = colour.XYZ_to_RGB(xyz, cs, illuminant=cs.whitepoint, chromatic_adaptation_transform=None,
                                apply_cctf_encoding=False)
        worst = max(worst, np.abs(lambertian_colour(patch, light, 470) - ref).max())
    assert worst < 1e-3


@pytest.mark.parametrize("name", ["D65", "A"])
def test_colorchecker_literal_colour_call(name):
    """The issue's expression verbatim: ``XYZ_to_sRGB(sd_to_XYZ(patch, cmfs, illuminant) / 100,
    apply_cctf_encoding=False)``, colour-science's defaults (ASTM E308 with the patch's ends extrapolated,
    the IEC's 4-decimal matrix). Those account for the measured 5.5e-4 (D65), 4.2e-4 (A) at N = 470."""
    light = pt.DirectionalLight(direction=(0, 0, -1), intensity=illuminant(name))
    worst = 0.0
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # colour-science warns that it extrapolates the patch
        for patch in patches().values():
            xyz = colour.sd_to_XYZ(patch, CMFS, colour.SDS_ILLUMINANTS[name]) / 100
            ref = colour.XYZ_to_sRGB(xyz, apply_cctf_encoding=False)
            worst = max(worst, np.abs(lambertian_colour(patch, light, 470) - ref).max())
    assert worst < 1e-3


@pytest.mark.parametrize("name", ["D65", "A"])
def test_tables_are_the_integral_of_the_piecewise_linear_model(name):
    """On a 0.125 nm grid colour-science's sum is close to the exact integral of the piecewise-linear
    functions, which the midpoint rule converges to: measured 7.9e-7 (D65), 2.4e-6 (A, whose formula
    colour-science evaluates between our 1 nm samples) at N = 4700."""
    fine = SpectralShape(360, 830, 0.125)
    cmfs = CMFS.copy().interpolate(fine, interpolator=LinearInterpolator)
    if name == "A":
        ill = colour.sd_CIE_standard_illuminant_A(fine)
    else:
        ill = colour_illuminant(name).interpolate(fine, interpolator=LinearInterpolator)
    cs = srgb_derived()
    light = pt.DirectionalLight(direction=(0, 0, -1), intensity=illuminant(name))
    worst = 0.0
    for patch in patches().values():
        xyz = colour.sd_to_XYZ(like_ours(patch, fine), cmfs, ill, method="Integration") / 100
        ref = colour.XYZ_to_RGB(xyz, cs, illuminant=cs.whitepoint, chromatic_adaptation_transform=None,
                                apply_cctf_encoding=False)
        worst = max(worst, np.abs(lambertian_colour(patch, light, 4700) - ref).max())
    assert worst < 1e-5
