"""Materials: the coefficients of the Blinn-Phong (or Phong) model, and the BRDF they define."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Union

import numpy as np

from . import _core
from ._validate import float_array, number, rgb
from .spectrum import Spectrum
from .texture import Texture

RGB = tuple[float, float, float]
#: A coefficient: a constant (grey or RGB), a spectrum, or a texture in its place.
Coefficient = Union[RGB, Spectrum, Texture]

#: The coefficients a texture may replace.
TEXTURABLE = ("emissive", "ambient", "diffuse", "specular", "shininess")

#: The diffuse lobes: ``kd (N.L)``, Oren-Nayar's rough surface, Gooch's cool-to-warm tones.
DIFFUSE_MODELS = ("lambert", "oren_nayar", "gooch")
#: The specular lobes: Blinn's ``(N.H)^ns``, Phong's ``(R.V)^ns``, the GGX microfacet lobe.
SPECULAR_MODELS = ("blinn", "phong", "ggx")
#: Each model parameter, the argument that selects its model, and that model.
_PARAMETER_OF = {
    "roughness": ("specular_model", "ggx"),
    "sigma": ("diffuse_model", "oren_nayar"),
    "b": ("diffuse_model", "gooch"),
    "y": ("diffuse_model", "gooch"),
    "alpha": ("diffuse_model", "gooch"),
    "beta": ("diffuse_model", "gooch"),
}
#: A model parameter's value when its model is selected and the parameter is not given (Gooch's
#: are the paper's).
MODEL_DEFAULTS = {"roughness": 0.5, "sigma": 0.3, "b": 0.4, "y": 0.4, "alpha": 0.2, "beta": 0.6}

#: Presets for :meth:`Material.preset`, as multiples of the colour passed in (``"white"`` = 1, 1, 1).
#: ``kd + ks <= 1`` per channel for any colour in [0, 1], and ``ka = 0.1 * colour``.
PRESETS: dict[str, dict[str, object]] = {
    # A metal reflects its own colour in the highlight, and little diffusely.
    "metal": {"ambient": 0.1, "diffuse": 0.2, "specular": 0.8, "specular_tint": True, "shininess": 128.0},
    # Plastic: coloured diffuse body, white (uncoloured) highlight.
    "plastic": {"ambient": 0.1, "diffuse": 0.6, "specular": 0.3, "specular_tint": False, "shininess": 32.0},
    # Matte and planet surfaces: Lambertian only.
    "matte": {"ambient": 0.1, "diffuse": 0.9, "specular": 0.0, "specular_tint": False, "shininess": 1.0},
    # The lecture's planet: its diffuse colour varies over the surface (pass a Texture as colour).
    "planet": {"ambient": 0.1, "diffuse": 0.9, "specular": 0.0, "specular_tint": False, "shininess": 1.0},
}


def _coefficient(name: str, value: object) -> Coefficient:
    """A constant RGB coefficient, or a :class:`Spectrum` or :class:`Texture` in its place."""
    if isinstance(value, (Spectrum, Texture)):
        return value
    return rgb(name, value)


@dataclass(frozen=True)
class Material:
    """Reflection coefficients of a surface; scalars are grey, triples are RGB.

    ``I = emissive + ambient * Ia + sum over lights of
    fspot * fatten * I_light * [diffuse (N.L) + specular spec^shininess]`` where ``N.L > 0``, with
    ``spec = N.H`` (``specular_model="blinn"``) or ``R.V`` (``"phong"``).

    ``reflectivity`` (``kr``, in [0, 1]) makes a mirror: the colour becomes
    ``(1 - kr) * local + kr * reflected``, where ``reflected`` is what the mirror ray sees
    (the background if it escapes or once ``max_depth`` bounces are used up).

    Any of ``emissive``, ``ambient``, ``diffuse`` and ``specular`` may be a :class:`Texture`
    (one or three channels) instead of a constant, and ``shininess`` a one-channel Texture: the
    coefficient at a point is then the texture's value at the mesh's ``uvs`` there, times the
    texture's ``scale``. A mesh's vertex ``colors`` multiply ``diffuse``, textured or not. A
    textured material on a mesh without ``uvs`` reads its textures at uv (0, 0).

    Lobes beyond the textbook model (each is compiled into the kernel only when a scene uses it):

    - ``diffuse_model="oren_nayar"`` with ``sigma`` (radians, the slope deviation of the surface's
      facets; default 0.3): ``kd (N.L) (A + B max(0, cos(phi_i - phi_r)) sin(a) tan(b))``
      (Oren and Nayar 1994), ``A = 1 - 0.5 s^2/(s^2 + 0.33)``, ``B = 0.45 s^2/(s^2 + 0.09)``;
      ``sigma=0`` is Lambert's.
    - ``diffuse_model="gooch"`` with ``b``, ``y``, ``alpha``, ``beta`` (Gooch et al. 1998, named as
      in the paper; defaults 0.4, 0.4, 0.2, 0.6): ``I [t k_warm + (1 - t) k_cool]`` with
      ``k_cool = (0, 0, b) + alpha kd``, ``k_warm = (y, y, 0) + beta kd``, ``t = (1 + N.L)/2``. The
      warm tone faces the light (the reading of Real-Time Rendering and most implementations),
      and the term lights both sides of the surface; where a shadow ray is blocked, ``t = 0``.
    - ``specular_model="ggx"`` with ``roughness`` (GGX ``alpha``, in (0, 1]; default 0.5):
      ``F D G / (4 (N.L)(N.V))`` with the GGX (Trowbridge-Reitz) ``D``, the separable Smith
      ``G = G1(L) G1(V)`` and Schlick's ``F`` with ``F0 = specular``; ``shininess`` is not read.

    A model's parameters are an error with another model selected.

    Any colour coefficient (``emissive``, ``ambient``, ``diffuse``, ``specular``, ``reflectivity``) may
    be a :class:`Spectrum`: the scene then renders spectrally (see :func:`phongtrace.spectrum.tables`).
    """

    emissive: Coefficient = (0.0, 0.0, 0.0)
    ambient: Coefficient = (0.1, 0.1, 0.1)
    diffuse: Coefficient = (0.7, 0.7, 0.7)
    specular: Coefficient = (0.2, 0.2, 0.2)
    shininess: float | Texture = 32.0
    specular_model: str = "blinn"
    reflectivity: RGB | Spectrum = (0.0, 0.0, 0.0)
    diffuse_model: str = "lambert"
    roughness: float | None = None
    sigma: float | None = None
    b: float | None = None
    y: float | None = None
    alpha: float | None = None
    beta: float | None = None

    def __init__(
        self,
        emissive: object = 0.0,
        ambient: object = 0.1,
        diffuse: object = 0.7,
        specular: object = 0.2,
        shininess: object = 32.0,
        specular_model: str = "blinn",
        reflectivity: object = 0.0,
        diffuse_model: str = "lambert",
        roughness: object = None,
        sigma: object = None,
        b: object = None,
        y: object = None,
        alpha: object = None,
        beta: object = None,
    ) -> None:
        set_ = object.__setattr__
        set_(self, "emissive", _coefficient("emissive", emissive))
        set_(self, "ambient", _coefficient("ambient", ambient))
        set_(self, "diffuse", _coefficient("diffuse", diffuse))
        set_(self, "specular", _coefficient("specular", specular))
        if isinstance(shininess, Texture):
            if shininess.channels != 1:
                raise ValueError(f"shininess takes a one-channel texture, got {shininess.channels} channels "
                                 f"(decode a grey image, or pass one channel of the array)")
            set_(self, "shininess", shininess)
        else:
            ns = number("shininess", shininess)
            if ns < 0:
                raise ValueError(f"shininess must be >= 0, got {ns}")
            set_(self, "shininess", ns)
        if not isinstance(specular_model, str):
            raise TypeError(f"specular_model must be a str, got {type(specular_model).__name__}")
        if specular_model not in SPECULAR_MODELS:
            raise ValueError(f'specular_model must be "blinn", "phong" or "ggx", got {specular_model!r}')
        set_(self, "specular_model", specular_model)
        if not isinstance(diffuse_model, str):
            raise TypeError(f"diffuse_model must be a str, got {type(diffuse_model).__name__}")
        if diffuse_model not in DIFFUSE_MODELS:
            raise ValueError(f'diffuse_model must be "lambert", "oren_nayar" or "gooch", got {diffuse_model!r}')
        set_(self, "diffuse_model", diffuse_model)
        given = {"roughness": roughness, "sigma": sigma, "b": b, "y": y, "alpha": alpha, "beta": beta}
        for name, value in given.items():
            model_key, model = _PARAMETER_OF[name]
            selected = specular_model if model_key == "specular_model" else diffuse_model
            if value is None:
                set_(self, name, MODEL_DEFAULTS[name] if selected == model else None)
                continue
            if selected != model:
                raise ValueError(f'{name} is a parameter of {model_key}="{model}", but the material has '
                                 f'{model_key}="{selected}" (got {name}={value!r})')
            v = number(name, value)
            if name == "roughness" and not 0 < v <= 1:
                raise ValueError(f"roughness must be in (0, 1] (GGX alpha), got {v}")
            if v < 0:
                raise ValueError(f"{name} must be >= 0, got {v}")
            set_(self, name, v)
        if isinstance(reflectivity, Spectrum):
            if reflectivity.values.max() > 1:
                raise ValueError(f"reflectivity must be in [0, 1], got a spectrum up to {reflectivity.values.max()}")
            set_(self, "reflectivity", reflectivity)
        else:
            kr = rgb("reflectivity", reflectivity)
            if max(kr) > 1:
                raise ValueError(f"reflectivity must be in [0, 1], got {kr}")
            set_(self, "reflectivity", kr)

    @property
    def textured(self) -> list[str]:
        """The names of the coefficients given as textures."""
        return [name for name in TEXTURABLE if isinstance(getattr(self, name), Texture)]

    @classmethod
    def preset(cls, name: str, color: object = (1.0, 1.0, 1.0), **overrides: object) -> Material:
        """A textbook starting point: ``"metal"``, ``"plastic"``, ``"matte"`` or ``"planet"``.

        ``color`` (RGB in [0, 1], or a :class:`Texture` whose values are) tints the ambient and
        diffuse terms, and the specular term of metals; see :data:`PRESETS` for the factors. A
        texture is shared, not copied: each term gets it with its factor as ``scale``. The
        lecture's planet is ``Material.preset("planet", pt.Texture("earth.png"))``. Keyword
        ``overrides`` replace any field.
        """
        if name not in PRESETS:
            raise ValueError(f"preset name must be one of {sorted(PRESETS)}, got {name!r}")
        p = PRESETS[name]

        def tinted(factor: float, tint: bool = True) -> object:
            if isinstance(color, Texture) and tint:
                return color.with_options(scale=tuple(factor * np.array(color.scale)))
            return tuple(factor * (c if tint else np.ones(3)))

        c = np.ones(3)
        if not isinstance(color, Texture):
            c = np.array(rgb("color", color))
            if c.max() > 1:
                raise ValueError(f"color must be in [0, 1], got {tuple(c)}")
        fields: dict[str, object] = {
            "ambient": tinted(float(p["ambient"])),  # type: ignore[arg-type]
            "diffuse": tinted(float(p["diffuse"])),  # type: ignore[arg-type]
            "specular": tinted(float(p["specular"]), bool(p["specular_tint"])),  # type: ignore[arg-type]
            "shininess": p["shininess"],
        }
        fields.update(overrides)
        return cls(**fields)  # type: ignore[arg-type]


def _directions(name: str, value: object) -> np.ndarray:
    arr = float_array(name, value)
    if arr.shape[-1:] != (3,):
        raise ValueError(f"{name} must have shape (..., 3), got {arr.shape}")
    norm = np.linalg.norm(arr, axis=-1, keepdims=True)
    if not np.all(np.isfinite(arr)) or np.any(norm == 0):
        raise ValueError(f"{name} must be finite, non-zero directions")
    return arr / norm


def brdf(material: Material, w_in: object, w_out: object, normal: object = (0.0, 0.0, 1.0)) -> np.ndarray:
    """The material as a BRDF, ``f_r(w_in -> w_out)``, for arrays of directions.

    ``w_in`` points from the surface toward the light, ``w_out`` toward the viewer (both are
    normalised here); shapes ``(..., 3)`` broadcast together with ``normal``. Returns RGB of shape
    ``(..., 3)``: the diffuse lobe plus the specular lobe of the material's models, divided by
    ``N.L`` (Blinn-Phong: ``[kd (N.L) + ks spec^ns] / (N.L)``; GGX: ``F D G / (4 (N.L)(N.V))``), so
    ``f_r * (N.L) * I`` is exactly what the renderer adds for a light of intensity ``I``; zero where
    either direction is on or below the surface. There is no ``1/pi`` in the Lambert and
    Blinn-Phong lobes: this is the textbook local model (GGX's ``D`` has its own ``1/pi``). Gooch's
    tones also light ``N.L <= 0``, which no BRDF times ``N.L`` can say: there this returns 0 too.
    """
    if not isinstance(material, Material):
        raise TypeError(f"material must be a Material, got {type(material).__name__}")
    if material.textured:
        raise ValueError(f"brdf takes a material of constants; this one's {material.textured} are textures "
                         f"(pass Material(diffuse=texture.sample(uv)[0], ...) for the value at one point)")
    spectra = [name for name in ("emissive", "ambient", "diffuse", "specular", "reflectivity")
               if isinstance(getattr(material, name), Spectrum)]
    if spectra:
        raise ValueError(f"brdf takes RGB coefficients; this material's {spectra} are spectra "
                         f"(pass phongtrace.spectrum.rgb_view(material) for their sRGB)")
    arrays = _directions("w_in", w_in), _directions("w_out", w_out), _directions("normal", normal)
    try:
        wi, wo, n = np.broadcast_arrays(*arrays)
    except ValueError:
        shapes = ", ".join(f"{name} {a.shape}" for name, a in zip(("w_in", "w_out", "normal"), arrays))
        raise ValueError(f"w_in, w_out and normal must broadcast together, got shapes {shapes}") from None
    shape = wi.shape
    flat = [np.ascontiguousarray(a.reshape(-1, 3)) for a in (wi, wo, n)]
    out = _core.brdf(material, *flat)
    return out.reshape(shape)
