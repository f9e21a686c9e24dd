"""Lights. Directions are the way light travels; intensities are scalars (white), RGB or a Spectrum.

``scale`` (>= 0, default 1) multiplies the intensity. An RGB intensity is stored already multiplied
(``scale`` then reads 1.0); a :class:`Spectrum` intensity is stored as given and normalised to luminance
1 when rendered (its XYZ is ``integral(S cmf) / integral(S ybar)``), times ``scale``.

``cast_shadows=True`` (off by default, as in the local illumination model) traces an occlusion
ray from each lit point toward the light: to infinity for directional lights, to the light's
position for point and spot lights.

The native core reads a light's attributes directly; the class attribute ``_kind`` names its kind."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar, Union

import numpy as np

from ._validate import number, rgb, vec3
from .spectrum import Spectrum

RGB = tuple[float, float, float]
Intensity = Union[RGB, Spectrum]
_ZERO = (0.0, 0.0, 0.0)


def _attenuation(value: object) -> RGB:
    a = vec3("attenuation", value)
    if min(a) < 0:
        raise ValueError(f"attenuation must be >= 0 (a, b, c of 1/(a + b r + c r^2)), got {a}")
    return a


def _scale(value: object) -> float:
    k = number("scale", value)
    if k < 0:
        raise ValueError(f"scale must be >= 0, got {k}")
    return k


def _intensity(value: object, scale: object) -> tuple[Intensity, float]:
    """The intensity and scale to store: a Spectrum and its scale as given, an RGB already scaled (and 1.0)."""
    if isinstance(value, Spectrum):
        return value, _scale(scale)
    i = rgb("intensity", value)
    k = _scale(scale)
    return (i if k == 1.0 else rgb("intensity", tuple(k * c for c in i))), 1.0


def _flag(name: str, value: object) -> bool:
    if not isinstance(value, (bool, np.bool_)):
        raise TypeError(f"{name} must be True or False, got {type(value).__name__} {value!r}")
    return bool(value)


def _direction(value: object) -> RGB:
    d = vec3("direction", value)
    if d == _ZERO:
        raise ValueError("direction must not be the zero vector, got (0.0, 0.0, 0.0)")
    return d


@dataclass(frozen=True, init=False)
class AmbientLight:
    """Uniform light from everywhere; every ambient intensity adds to ``Ia``."""

    _kind: ClassVar[str] = "ambient"

    intensity: Intensity
    scale: float

    def __init__(self, intensity: object = 0.1, scale: object = 1.0) -> None:
        i, k = _intensity(intensity, scale)
        object.__setattr__(self, "intensity", i)
        object.__setattr__(self, "scale", k)


@dataclass(frozen=True, init=False)
class DirectionalLight:
    """Parallel light travelling along ``direction`` (so ``L = -normalize(direction)``)."""

    _kind: ClassVar[str] = "directional"

    direction: RGB
    intensity: Intensity

    cast_shadows: bool
    scale: float

    def __init__(self, direction: object = (0.0, -1.0, 0.0), intensity: object = 1.0,
                 cast_shadows: bool = False, scale: object = 1.0) -> None:
        object.__setattr__(self, "direction", _direction(direction))
        i, k = _intensity(intensity, scale)
        object.__setattr__(self, "intensity", i)
        object.__setattr__(self, "cast_shadows", _flag("cast_shadows", cast_shadows))
        object.__setattr__(self, "scale", k)


@dataclass(frozen=True, init=False)
class PointLight:
    """Light from ``position`` in all directions, ``fatten = 1/(a + b r + c r^2)``.

    ``attenuation=(0, 0, 0)`` means no attenuation.
    """

    _kind: ClassVar[str] = "point"

    position: RGB
    intensity: Intensity
    attenuation: RGB

    cast_shadows: bool
    scale: float

    def __init__(self, position: object, intensity: object = 1.0, attenuation: object = (1.0, 0.0, 0.0),
                 cast_shadows: bool = False, scale: object = 1.0) -> None:
        object.__setattr__(self, "position", vec3("position", position))
        i, k = _intensity(intensity, scale)
        object.__setattr__(self, "intensity", i)
        object.__setattr__(self, "attenuation", _attenuation(attenuation))
        object.__setattr__(self, "cast_shadows", _flag("cast_shadows", cast_shadows))
        object.__setattr__(self, "scale", k)


@dataclass(frozen=True, init=False)
class SpotLight:
    """A point light limited to a cone around ``direction``: ``fspot = ((-L).S)^exponent``
    where ``(-L).S >= cos(cutoff)``, else no light. ``cutoff`` is the half-angle in degrees."""

    _kind: ClassVar[str] = "spot"

    position: RGB
    direction: RGB
    intensity: Intensity
    cutoff: float
    exponent: float
    attenuation: RGB
    cast_shadows: bool
    scale: float

    def __init__(
        self,
        position: object,
        direction: object,
        intensity: object = 1.0,
        cutoff: object = 30.0,
        exponent: object = 8.0,
        attenuation: object = (1.0, 0.0, 0.0),
        cast_shadows: bool = False,
        scale: object = 1.0,
    ) -> None:
        cut = number("cutoff", cutoff)
        if not 0 <= cut <= 180:
            raise ValueError(f"cutoff must be in [0, 180] degrees, got {cut}")
        exp = number("exponent", exponent)
        if exp < 0:
            raise ValueError(f"exponent must be >= 0, got {exp}")
        set_ = object.__setattr__
        set_(self, "position", vec3("position", position))
        set_(self, "direction", _direction(direction))
        i, k = _intensity(intensity, scale)
        set_(self, "intensity", i)
        set_(self, "cutoff", cut)
        set_(self, "exponent", exp)
        set_(self, "attenuation", _attenuation(attenuation))
        set_(self, "cast_shadows", _flag("cast_shadows", cast_shadows))
        set_(self, "scale", k)


Light = (AmbientLight, DirectionalLight, PointLight, SpotLight)
