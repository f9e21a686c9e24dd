"""Spectral colour: spectra, the CIE tables, RGB upsampling, and the per-(material, light) colours of a render.

The lecture's model is linear in every spectrum (``ke``, ``ka``, ``kd``, ``ks``, the lights), and every
geometric factor (N.L, the specular lobe, fatten, fspot, shadows) is the same at every wavelength. So a
spectral image is, exactly per pixel, a sum of geometric weights times per-(material, light) colours,
each a quadrature over wavelength samples (:func:`tables`); the kernels stay RGB.

Conventions:

- A :class:`Spectrum` is piecewise linear between its samples and zero outside them.
- Colour is CIE 1931 2-degree XYZ, then linear sRGB (primaries and D65 white of IEC 61966-2-1, no
  chromatic adaptation): ``rgb = SRGB_FROM_XYZ @ xyz``.
- Luminance is measured in units where the equal-energy spectrum ``E(lambda) = 1`` has luminance 1:
  ``Y(S) = integral(S ybar) / integral(ybar)``.
- A colour of a spectrum (:meth:`Spectrum.xyz`) sums over the CIE's 1 nm grid 360-830 nm, as CIE 015
  and colour-science's ``"Integration"`` method do; a render sums over :func:`wavelength_samples`.
- RGB upsampling is Smits's method (B. Smits, "An RGB-to-spectrum conversion for reflectances", Journal
  of Graphics Tools 4(4), 1999) with our own fit of its seven basis spectra (``data/smits_bases.csv``,
  fitted by ``tools/fit_smits_bases.py``). An illuminant is its reflectance upsampling times D65 scaled
  to luminance 1 (as pbrt-v4 multiplies its reflectance model by the colour space's illuminant).
"""

from __future__ import annotations

import math
from dataclasses import fields, is_dataclass, replace
from functools import lru_cache
from importlib import resources
from typing import Any

import numpy as np

from ._validate import FLOAT32_MAX, float_array, integer, number, rgb
from .texture import Texture

#: The wavelength range of the colour matching functions, and of a render's samples, in nm.
LAMBDA_MIN_NM, LAMBDA_MAX_NM = 360.0, 830.0

#: The wavelength samples a spectral render takes when not told: 1 nm bins, where the ColorChecker's
#: colours are within 5.2e-5 of colour-science's 1 nm sums (tests/test_spectrum.py). The tables cost
#: materials x lights x samples once per render, never per pixel.
DEFAULT_WAVELENGTHS = 470

#: The kinds of colour a spectrum has (:meth:`Spectrum.xyz`) and the kinds it is upsampled as.
COLOUR_KINDS = ("reflectance", "illuminant", "emission")
UPSAMPLE_KINDS = ("reflectance", "illuminant")

#: The Material coefficients that are colours (and may be spectra); ``emissive`` is light, the others reflect.
COLOUR_FIELDS = ("emissive", "ambient", "diffuse", "specular", "reflectivity")


def _read_only(array: np.ndarray) -> np.ndarray:
    array.setflags(write=False)
    return array


def _npm(primaries: tuple, white: tuple) -> np.ndarray:
    """The normalised primary matrix (RGB -> XYZ) as colour-science computes it (SMPTE RP 177)."""
    xy = np.array(primaries, dtype=np.float64)
    columns = np.transpose(np.hstack([xy, 1 - xy.sum(axis=1, keepdims=True)]))  # x, y, z of each primary
    x, y = white
    white_xyz = np.array([x / y, 1.0, (1 - x - y) / y])
    return columns * (np.linalg.inv(columns) @ white_xyz)


#: Linear sRGB -> CIE XYZ, from the sRGB primaries and D65 white point (IEC 61966-2-1).
XYZ_FROM_SRGB = _read_only(_npm(((0.64, 0.33), (0.30, 0.60), (0.15, 0.06)), (0.3127, 0.3290)))
#: CIE XYZ -> linear sRGB (no chromatic adaptation).
SRGB_FROM_XYZ = _read_only(np.linalg.inv(XYZ_FROM_SRGB))


def _data_table(name: str) -> np.ndarray:
    path = resources.files("phongtrace") / "data" / name
    with resources.as_file(path) as p:
        return np.loadtxt(p, delimiter=",", skiprows=1, dtype=np.float64)


@lru_cache(maxsize=1)
def _cie() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The CIE 1 nm grid 360-830, the 1931 2-degree CMFs on it (N, 3) and D65 on it (N,)."""
    cmf = _data_table("cie_1931_2deg.csv")
    d65 = _data_table("cie_d65.csv")
    if not np.array_equal(cmf[:, 0], d65[:, 0]):
        raise RuntimeError("the shipped CIE tables disagree on their wavelengths")
    return _read_only(cmf[:, 0].copy()), _read_only(cmf[:, 1:].copy()), _read_only(d65[:, 1].copy())


@lru_cache(maxsize=1)
def _smits() -> tuple[np.ndarray, np.ndarray]:
    """The wavelengths of the Smits bases and the bases (N, 7): white, cyan, magenta, yellow, red, green, blue."""
    table = _data_table("smits_bases.csv")
    return _read_only(table[:, 0].copy()), _read_only(table[:, 1:].copy())


class Spectrum:
    """A non-negative function of wavelength: piecewise linear between samples, zero outside them.

    ``Spectrum(wavelengths_nm, values)`` takes 1-D arrays of equal length (at least 2): wavelengths in nm,
    finite and strictly increasing, overlapping 360-830 nm; values finite and >= 0. It is immutable (its
    arrays are read-only), hashable and picklable; ``spectrum(wl)`` evaluates it, ``2.0 * spectrum``
    scales it. Any RGB coefficient of a :class:`Material` and any light's ``intensity`` may be a
    Spectrum; a scene holding one renders spectrally (see :func:`tables`).
    """

    __slots__ = ("_wavelengths", "_values")

    def __init__(self, wavelengths_nm: object, values: object) -> None:
        wl = float_array("wavelengths_nm", wavelengths_nm)
        vs = float_array("values", values)
        for name, arr in (("wavelengths_nm", wl), ("values", vs)):
            if arr.ndim != 1:
                raise ValueError(f"{name} must be a 1-D array, got shape {arr.shape}")
        if len(wl) < 2:
            raise ValueError(f"wavelengths_nm must have at least 2 samples, got {len(wl)}")
        if len(vs) != len(wl):
            raise ValueError(f"values must have one value per wavelength: {len(wl)} wavelengths_nm, "
                             f"got {len(vs)} values")
        bad = np.flatnonzero(~np.isfinite(wl))
        if bad.size:
            raise ValueError(f"wavelengths_nm must be finite, got {wl[bad[0]]} at index {bad[0]}")
        bad = np.flatnonzero(np.diff(wl) <= 0)
        if bad.size:
            i = bad[0] + 1
            raise ValueError(f"wavelengths_nm must be strictly increasing, got {wl[i]} after {wl[i - 1]} at index {i}")
        bad = np.flatnonzero(~np.isfinite(vs))
        if bad.size:
            raise ValueError(f"values must be finite, got {vs[bad[0]]} at index {bad[0]}")
        bad = np.flatnonzero(vs < 0)
        if bad.size:
            raise ValueError(f"values must be >= 0, got {vs[bad[0]]} at index {bad[0]}")
        if vs.max() > FLOAT32_MAX:
            raise ValueError(f"values must be at most {FLOAT32_MAX:.4g} (float32), got {vs.max():g}")
        if wl[-1] <= LAMBDA_MIN_NM or wl[0] >= LAMBDA_MAX_NM:
            raise ValueError(f"wavelengths_nm must overlap {LAMBDA_MIN_NM:g}-{LAMBDA_MAX_NM:g} nm (where the colour "
                             f"matching functions are), got {wl[0]:g}-{wl[-1]:g} nm")
        # + 0.0 turns -0.0 into 0.0, so equal spectra hash equal.
        object.__setattr__(self, "_wavelengths", _read_only(wl + 0.0))
        object.__setattr__(self, "_values", _read_only(vs + 0.0))

    @property
    def wavelengths_nm(self) -> np.ndarray:
        """The sample wavelengths in nm (read-only float64)."""
        return self._wavelengths

    @property
    def values(self) -> np.ndarray:
        """The values at :attr:`wavelengths_nm` (read-only float64)."""
        return self._values

    def __call__(self, wavelengths_nm: object) -> Any:
        """The spectrum at ``wavelengths_nm`` (a number or an array): linear between samples, 0 outside."""
        wl = float_array("wavelengths_nm", wavelengths_nm)
        out = np.interp(wl, self._wavelengths, self._values, left=0.0, right=0.0)
        return float(out) if out.ndim == 0 else out

    def __setattr__(self, name: str, value: object) -> None:
        raise AttributeError(f"Spectrum is immutable: cannot set {name}")

    def __delattr__(self, name: str) -> None:
        raise AttributeError(f"Spectrum is immutable: cannot delete {name}")

    def __reduce__(self) -> tuple:
        return (Spectrum, (self._wavelengths, self._values))

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Spectrum):
            return NotImplemented
        return np.array_equal(self._wavelengths, other._wavelengths) and np.array_equal(self._values, other._values)

    def __hash__(self) -> int:
        return hash((self._wavelengths.tobytes(), self._values.tobytes()))

    def __repr__(self) -> str:
        wl, vs = self._wavelengths, self._values
        if len(wl) <= 6:
            return f"Spectrum({[float(w) for w in wl]}, {[float(v) for v in vs]})"
        return f"Spectrum(<{len(wl)} samples over {wl[0]:g}-{wl[-1]:g} nm, values {vs.min():.4g} to {vs.max():.4g}>)"

    def __mul__(self, factor: object) -> Spectrum:
        """The spectrum times a number >= 0."""
        if isinstance(factor, Spectrum):
            return NotImplemented
        try:
            f = number("factor", factor)
        except TypeError:
            return NotImplemented
        if f < 0:
            raise ValueError(f"a spectrum is multiplied by a factor >= 0, got {f}")
        return Spectrum(self._wavelengths, self._values * f)

    __rmul__ = __mul__

    def xyz(self, kind: str = "reflectance") -> np.ndarray:
        """CIE 1931 XYZ of the spectrum, summed over the CIE's 1 nm grid 360-830 nm.

        ``kind="reflectance"``: the light it reflects under D65 of luminance 1 (a white reflector has Y = 1);
        ``"illuminant"``: as a light, normalised to luminance Y = 1 (what a light's ``intensity`` does);
        ``"emission"``: as emitted light, where the equal-energy spectrum E = 1 has Y = 1 (``emissive``).
        """
        kind = _kind("kind", kind, COLOUR_KINDS)
        wl, cmf, d65 = _cie()
        s = self(wl)
        if kind == "reflectance":
            return (s * d65) @ cmf / (d65 @ cmf[:, 1])
        xyz = s @ cmf
        if kind == "emission":
            return xyz / cmf[:, 1].sum()
        if xyz[1] <= 0:
            raise ValueError(f"{self!r} has zero luminance on the 1 nm grid, so it cannot be normalised as an "
                             f"illuminant (to luminance 1)")
        return xyz / xyz[1]

    def rgb(self, kind: str = "reflectance") -> np.ndarray:
        """Linear sRGB of the spectrum: ``SRGB_FROM_XYZ @ self.xyz(kind)`` (not clipped; see :meth:`xyz`)."""
        return SRGB_FROM_XYZ @ self.xyz(kind)

    @classmethod
    def from_rgb(cls, rgb: object, kind: str = "reflectance") -> Spectrum:
        """A smooth spectrum whose linear sRGB is ``rgb`` (a grey scalar or 3 values, finite, >= 0).

        Smits's method (Journal of Graphics Tools 4(4), 1999), with bases fitted for sRGB under D65:
        ``kind="reflectance"`` gives a reflectance with ``rgb()`` equal to ``rgb`` (values in [0, 1] for
        ``rgb`` in [0, 1]); ``"illuminant"`` that reflectance times D65 scaled to luminance 1, whose
        ``rgb("emission")`` is ``rgb``.
        """
        kind = _kind("kind", kind, UPSAMPLE_KINDS)
        weights = _smits_weights(_rgb_arg("rgb", rgb))
        if kind == "reflectance":
            wl, bases = _smits()
            return cls(wl, bases @ weights)
        wl = _cie()[0]
        return cls(wl, _illuminant_upsampling(weights[None, :], wl)[0])


def _kind(name: str, value: object, kinds: tuple[str, ...]) -> str:
    if not isinstance(value, str):
        raise TypeError(f"{name} must be a str, one of {list(kinds)}, got {type(value).__name__} {value!r}")
    if value not in kinds:
        raise ValueError(f"{name} must be one of {list(kinds)}, got {value!r}")
    return value


def _rgb_arg(name: str, value: object) -> np.ndarray:
    return np.array(rgb(name, value), dtype=np.float64)


# Smits's rule, in the order of the bases: white, cyan, magenta, yellow, red, green, blue.
_W, _C, _M, _Y, _R, _G, _B = range(7)


def _smits_weights(c: np.ndarray) -> np.ndarray:
    """The weights of the seven bases for one RGB (Smits 1999): white for the smallest channel, then the
    complement of the smallest and the largest primary; linear within each channel ordering."""
    r, g, b = (float(v) for v in c)
    w = np.zeros(7)
    if r <= g and r <= b:  # s = r W + (g <= b ? (g - r) C + (b - g) B : (b - r) C + (g - b) G)
        w[_W] = r
        if g <= b:
            w[_C], w[_B] = g - r, b - g
        else:
            w[_C], w[_G] = b - r, g - b
    elif g <= r and g <= b:  # s = g W + (r <= b ? (r - g) M + (b - r) B : (b - g) M + (r - b) R)
        w[_W] = g
        if r <= b:
            w[_M], w[_B] = r - g, b - r
        else:
            w[_M], w[_R] = b - g, r - b
    else:  # b smallest: s = b W + (r <= g ? (r - b) Y + (g - r) G : (g - b) Y + (r - g) R)
        w[_W] = b
        if r <= g:
            w[_Y], w[_G] = r - b, g - r
        else:
            w[_Y], w[_R] = g - b, r - g
    return w


def _bases_at(wl: np.ndarray) -> np.ndarray:
    """The seven Smits bases at ``wl``, (7, N)."""
    grid, bases = _smits()
    return np.stack([np.interp(wl, grid, bases[:, j], left=0.0, right=0.0) for j in range(7)])


def _d65_unit_at(wl: np.ndarray) -> np.ndarray:
    """D65 scaled to luminance 1 (``integral(D65 ybar) = integral(ybar)`` on the 1 nm grid), at ``wl``."""
    grid, cmf, d65 = _cie()
    return np.interp(wl, grid, d65, left=0.0, right=0.0) * (cmf[:, 1].sum() / (d65 @ cmf[:, 1]))


def _illuminant_upsampling(weights: np.ndarray, wl: np.ndarray) -> np.ndarray:
    """Smits illuminants (M, N) for basis weights (M, 7): the reflectance upsampling times unit D65."""
    return (weights @ _bases_at(wl)) * _d65_unit_at(wl)


def illuminant(name: str) -> Spectrum:
    """A CIE standard illuminant as published, relative to 100 at 560 nm, over 360-830 nm.

    ``"D65"`` (the CIE's 1 nm table), ``"A"`` (from its defining Planck formula, CIE 015:2018:
    ``100 (560/l)^5 (exp(1.435e7/(2848*560)) - 1) / (exp(1.435e7/(2848 l)) - 1)``, at every nm), ``"E"``
    (equal energy, 100). Case-insensitive. As a light's ``intensity`` it is normalised to luminance 1.
    """
    if not isinstance(name, str):
        raise TypeError(f"illuminant name must be a str, got {type(name).__name__} {name!r}")
    spectrum = _illuminants().get(name.upper())
    if spectrum is None:
        raise ValueError(f"unknown illuminant {name!r}: known are {sorted(_illuminants())}")
    return spectrum


@lru_cache(maxsize=1)
def _illuminants() -> dict[str, Spectrum]:
    wl, _, d65 = _cie()
    c2 = 1.435e7  # nm K, the value in the definition of illuminant A
    a = 100.0 * (560.0 / wl) ** 5 * math.expm1(c2 / (2848.0 * 560.0)) / np.expm1(c2 / (2848.0 * wl))
    return {
        "A": Spectrum(wl, a),
        "D65": Spectrum(wl, d65),
        "E": Spectrum([LAMBDA_MIN_NM, LAMBDA_MAX_NM], [100.0, 100.0]),
    }


def wavelength_samples(n: object) -> tuple[np.ndarray, np.ndarray]:
    """``n`` stratified wavelength samples over 360-830 nm and their quadrature weights, in nm.

    The midpoints of ``n`` equal bins, each weighted by the bin width (the deterministic midpoint rule):
    ``sum_k w_k f(l_k)`` approximates ``integral f dl``.
    """
    count = integer("wavelengths", n, minimum=1)
    width = (LAMBDA_MAX_NM - LAMBDA_MIN_NM) / count
    wl = LAMBDA_MIN_NM + width * (np.arange(count) + 0.5)
    return wl, np.full(count, width)


def _cmf_at(wl: np.ndarray) -> np.ndarray:
    grid, cmf, _ = _cie()
    return np.stack([np.interp(wl, grid, cmf[:, j], left=0.0, right=0.0) for j in range(3)], axis=1)


def is_spectral(materials: list, lights: list) -> bool:
    """True when any material's colour coefficient or any light's intensity is a :class:`Spectrum`."""
    return any(isinstance(getattr(m, f), Spectrum) for m in materials for f in COLOUR_FIELDS) or any(
        isinstance(light.intensity, Spectrum) for light in lights)


def _untextured(value: object) -> object:
    """A colour coefficient for the tables: a texture's pairs are made per hit by the core (from the
    bases), so its table entry is 0."""
    return (0.0, 0.0, 0.0) if isinstance(value, Texture) else value


def _spectra(values: list, wl: np.ndarray, kind: str) -> np.ndarray:
    """Spectra (M, N) at ``wl`` of coefficients that are Spectra (as given) or RGB, upsampled as ``kind``
    (a reflectance, or an illuminant in the luminance units of E)."""
    out = np.empty((len(values), len(wl)))
    rgb_rows = [i for i, v in enumerate(values) if not isinstance(v, Spectrum)]
    if rgb_rows:
        weights = np.stack([_smits_weights(np.asarray(values[i], dtype=np.float64)) for i in rgb_rows])
        out[rgb_rows] = _illuminant_upsampling(weights, wl) if kind == "illuminant" else weights @ _bases_at(wl)
    for i, v in enumerate(values):
        if isinstance(v, Spectrum):
            out[i] = v(wl)
    return out


def _unit_light(i: int, light: Any, wl: np.ndarray, wybar: np.ndarray) -> np.ndarray:
    """A light's spectrum at ``wl`` in the render's units: ``scale * S / (sum_k w_k S ybar)`` for a Spectrum
    (luminance 1 at these samples), ``scale * upsampling / (sum_k w_k ybar)`` for RGB (D65 of luminance 1 for
    white)."""
    scale = float(light.scale)
    if isinstance(light.intensity, Spectrum):
        s = light.intensity(wl)
        luminance = s @ wybar
        if scale == 0:
            return np.zeros_like(wl)
        if luminance <= 0:
            raise ValueError(f"lights[{i}].intensity has zero luminance at the {len(wl)} wavelength samples, and a "
                             f"light's spectrum is normalised to luminance 1: give it visible light, or more "
                             f"wavelengths")
        return s * (scale / luminance)
    weights = _smits_weights(np.asarray(light.intensity, dtype=np.float64))
    return _illuminant_upsampling(weights[None, :], wl)[0] * (scale / wybar.sum())


def _reflectivity_rgb(value: object) -> tuple[float, float, float]:
    """``kr`` as RGB: a Spectrum's colour as a reflectance under D65, clipped to [0, 1] (mirrors blend in RGB)."""
    if isinstance(value, Spectrum):
        c = np.clip(value.rgb("reflectance"), 0.0, 1.0)
        return (float(c[0]), float(c[1]), float(c[2]))
    return tuple(float(v) for v in value)  # type: ignore[return-value]


def tables(materials: list, lights: list, n: object) -> dict[str, np.ndarray]:
    """The per-(material, light) linear sRGB colours of a spectral render with ``n`` wavelength samples.

    ``materials`` holds one :class:`Material` per instance, ``lights`` the scene's lights. With the samples
    ``l_k, w_k`` of :func:`wavelength_samples`, the colour matching functions ``cmf`` and
    ``M = SRGB_FROM_XYZ``, and each light's spectrum ``S^_l`` in render units (a Spectrum intensity
    normalised to luminance 1 at these samples, an RGB one upsampled as an illuminant, so white is D65 of
    luminance 1; both times the light's ``scale``), float32 C-contiguous arrays:

    - ``"diffuse"`` (M, L, 3): ``M @ sum_k w_k kd_m(l_k) S^_l(l_k) cmf(l_k)``, what ``kd I`` is per unit of
      N.L * fatten * fspot; L counts the lights that are not ambient, in list order.
    - ``"specular"`` (M, L, 3): the same with ``ks``.
    - ``"base"`` (M, 3): ``RGB(ke_m) + sum over ambient lights a of M @ sum_k w_k ka_m S^_a cmf``, with
      ``RGB(ke) = M @ sum_k w_k ke cmf / sum_k w_k ybar`` (luminance units where E = 1 has luminance 1).
    - ``"reflectivity"`` (M, 3): ``kr`` in RGB (a Spectrum's colour as a reflectance under D65, clipped to
      [0, 1]): mirrors blend in RGB.

    and the parts, for kernels that want them: ``"emissive"`` (M, 3) ``RGB(ke)``; ``"ambient"`` (M, A, 3)
    each ambient light's ``ka Ia`` (A counts the ambient lights, in list order; ``base`` is ``emissive``
    plus their sum); ``"light_colors"`` (number of lights, 3) every light's own colour
    ``M @ sum_k w_k S^_l cmf`` in list order (what a Fresnel or Gooch term multiplies).

    RGB reflectances (``ka``, ``kd``, ``ks``) are upsampled as reflectances, an RGB ``ke`` as an
    illuminant (:meth:`Spectrum.from_rgb`). A textured coefficient's entries are 0: the core makes its
    colours per hit from ``"bases"`` (number of lights, 7, 3), each of the seven Smits bases (white,
    cyan, magenta, yellow, red, green, blue) under each light, weighted by the texel's upsampling.
    """
    wl, weights = wavelength_samples(n)
    wcmf = weights[:, None] * _cmf_at(wl)  # (N, 3): the quadrature weight folded into the CMFs
    wybar = wcmf[:, 1]
    unit = np.array([_unit_light(i, light, wl, wybar) for i, light in enumerate(lights)]).reshape(len(lights), len(wl))
    is_ambient = np.array([light._kind == "ambient" for light in lights], dtype=bool)
    ambient, direct = unit[is_ambient], unit[~is_ambient]

    # Unique materials once (many instances share one), then spread back to instances.
    unique: dict[int, int] = {}
    order = [unique.setdefault(id(m), len(unique)) for m in materials]
    firsts = list({id(m): m for m in materials}.values())
    m_xyz = np.asarray(SRGB_FROM_XYZ).T  # row vectors: xyz @ M^T = (M @ xyz)^T

    kd = _spectra([_untextured(m.diffuse) for m in firsts], wl, "reflectance")
    ks = _spectra([_untextured(m.specular) for m in firsts], wl, "reflectance")
    ka = _spectra([_untextured(m.ambient) for m in firsts], wl, "reflectance")
    ke = _spectra([_untextured(m.emissive) for m in firsts], wl, "illuminant")

    # XYZ per (material, light): sum_k k[m, k] S^[l, k] wcmf[k, :], then sRGB.
    def pairs(k: np.ndarray, s: np.ndarray) -> np.ndarray:
        return (np.einsum("mk,lk,kc->mlc", k, s, wcmf, optimize=True) @ m_xyz).reshape(len(k), len(s), 3)

    emissive = (ke @ wcmf / wybar.sum()) @ m_xyz
    per_ambient = pairs(ka, ambient)
    out = {
        "base": emissive + per_ambient.sum(axis=1),
        "diffuse": pairs(kd, direct),
        "specular": pairs(ks, direct),
        "reflectivity": np.array([_reflectivity_rgb(m.reflectivity) for m in firsts]).reshape(len(firsts), 3),
        "emissive": emissive.reshape(len(firsts), 3),
        "ambient": per_ambient,
    }
    idx = np.array(order, dtype=np.intp)
    result = {name: np.ascontiguousarray(arr[idx], dtype=np.float32) for name, arr in out.items()}
    result["light_colors"] = np.ascontiguousarray(((unit @ wcmf) @ m_xyz).reshape(len(lights), 3), dtype=np.float32)
    # Each Smits basis under each light: what a colour known only per hit (a texel, a vertex colour)
    # becomes under it, as the weights of its upsampling times these.
    bases = np.einsum("bk,lk,kc->lbc", _bases_at(wl), unit, wcmf, optimize=True) @ m_xyz
    result["bases"] = np.ascontiguousarray(bases.reshape(len(lights), 7, 3), dtype=np.float32)
    return result


def _clipped(c: np.ndarray, upper: float = math.inf) -> tuple[float, float, float]:
    c = np.clip(c, 0.0, upper)
    return (float(c[0]), float(c[1]), float(c[2]))


def rgb_view(obj: Any) -> Any:
    """The material or light with every :class:`Spectrum` replaced by its linear sRGB (the object itself if none).

    A material's ``ambient``, ``diffuse``, ``specular`` become their colour as reflectances under D65,
    ``reflectivity`` too (clipped to [0, 1]), ``emissive`` its colour as emission; a light's Spectrum
    intensity becomes ``scale`` times its colour at luminance 1 (and ``scale`` 1). Negative components (a
    colour outside the sRGB gamut) are clipped to 0, since RGB coefficients are >= 0: this is what the native
    core reads; a spectral render's colours come from :func:`tables`, unclipped.
    """
    if getattr(type(obj), "_kind", None) in ("ambient", "directional", "point", "spot"):
        if not isinstance(obj.intensity, Spectrum):
            return obj
        c = obj.scale * obj.intensity.rgb("illuminant")
        return replace(obj, intensity=_clipped(c), scale=1.0)
    if not is_dataclass(obj) or not all(f in {x.name for x in fields(obj)} for f in COLOUR_FIELDS):
        raise TypeError(f"rgb_view takes a Material or a light, got {type(obj).__name__}")
    changes: dict[str, object] = {}
    for name in COLOUR_FIELDS:
        value = getattr(obj, name)
        if isinstance(value, Spectrum):
            if name == "emissive":
                changes[name] = _clipped(value.rgb("emission"))
            elif name == "reflectivity":
                changes[name] = _reflectivity_rgb(value)
            else:
                changes[name] = _clipped(value.rgb("reflectance"))
    return replace(obj, **changes) if changes else obj


def metamer(reflectance: Spectrum, under: Spectrum | None = None, *, wiggles: float = 3.0) -> Spectrum:
    """A different reflectance with the same colour as ``reflectance`` under the illuminant ``under``
    (default D65): ``reflectance`` plus the largest multiple of a metameric black that keeps it in [0, 1].

    A metameric black ``b`` is a spectrum whose colour under ``under`` is zero: here a sine of ``wiggles``
    periods over 360-830 nm with its projection onto the three functions ``under * cmf`` removed, so
    ``sum_k w_k b(l_k) under(l_k) cmf(l_k) = 0`` exactly at the 470 samples of 1 nm bins (the wavelength count
    of ``DEFAULT_WAVELENGTHS``) and nearly so at other counts. Under another illuminant the two differ: the
    metamerism an RGB renderer, which knows one colour per material, cannot show. Returns a Spectrum
    sampled at those 470 wavelengths.
    """
    if not isinstance(reflectance, Spectrum):
        raise TypeError(f"reflectance must be a Spectrum, got {type(reflectance).__name__}")
    light = illuminant("D65") if under is None else under
    if not isinstance(light, Spectrum):
        raise TypeError(f"under must be a Spectrum or None, got {type(light).__name__}")
    periods = number("wiggles", wiggles)
    if not (math.isfinite(periods) and periods > 0):
        raise ValueError(f"wiggles must be a finite number > 0, got {wiggles!r}")
    wl, weights = wavelength_samples(DEFAULT_WAVELENGTHS)
    r = reflectance(wl)
    a = (weights * light(wl))[:, None] * _cmf_at(wl)  # (N, 3): b -> its XYZ is b @ a
    bump = np.sin(2 * np.pi * periods * (wl - LAMBDA_MIN_NM) / (LAMBDA_MAX_NM - LAMBDA_MIN_NM))
    black = bump - a @ np.linalg.solve(a.T @ a, a.T @ bump)
    # The largest t with 0 <= r + t b <= 1 wherever b pulls either way.
    up = np.where(black > 0, (1 - r) / np.where(black > 0, black, 1), np.inf).min()
    down = np.where(black < 0, r / np.where(black < 0, -black, 1), np.inf).min()
    t = max(0.0, min(up, down))
    if not (t > 0 and np.isfinite(t)):
        raise ValueError("reflectance leaves no room for a metamer: it is 0 or 1 where the metameric black "
                         "needs room (try another wiggles)")
    return Spectrum(wl, np.clip(r + t * black, 0.0, 1.0))
