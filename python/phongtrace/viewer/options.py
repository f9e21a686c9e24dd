"""A view request: the camera and render options the page (or ``GET /render``) asks for, read
from query strings or JSON and checked against the viewer's limits before anything renders.

Every option has one name in both forms: ``eye=x,y,z`` in a query is ``"eye": [x, y, z]`` in a
socket message. Unknown names, repeated names and malformed values are refused with a message
that names the option, what it expects and what it got.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from .. import _core
from ..camera import Camera
from ..render import LAYOUTS, OUTPUTS, PRECISIONS, SAMPLERS
from ..scene import BVH_PRESETS
from ..texture import FILTERS

#: The largest image the viewer renders: 4K UHD, 3840 x 2160 pixels, at most 4096 per side.
MAX_PIXELS = 3840 * 2160
MAX_SIDE = 4096
#: The most samples per pixel a view asks for (64 s for 640x360 of the default scene on 2 cores).
MAX_SPP = 1024
#: The largest coordinate of a camera: beyond it float32 rays have no digits left for the scene.
MAX_COORDINATE = 1e15
#: Image formats of the socket's frames: lossless PNG, or JPEG (quality 90) for previews.
FORMATS = ("png", "jpeg")


class OptionError(ValueError):
    """A request option the viewer refuses; the message is shown to the client."""


@dataclass(frozen=True)
class ViewRequest:
    """What to render: a look-at camera and the options ``pt.render`` takes, plus the scene's
    lights' shadows, the texture filter, the BVH preset and which output to show."""

    eye: tuple[float, float, float]
    target: tuple[float, float, float]
    up: tuple[float, float, float]
    fov: float
    width: int
    height: int
    spp: int = 1
    seed: int = 0
    #: Per light, whether it casts shadows; ``None`` keeps the scene's own.
    shadows: tuple[bool, ...] | None = None
    max_depth: int = 1
    sampler: str = "stratified"
    tolerance: float | None = None
    precision: str = "f32"
    layout: str = "bvh2"
    bvh: str | None = None
    light_cutoff: float = 0.0
    #: The texture filter of every texture; ``None`` keeps each texture's own.
    filter: str | None = None
    #: The output shown: ``"color"``, a term, ``"light:<i>"`` or any of ``OUTPUTS`` in false colour.
    output: str = "color"
    format: str = "png"

    def camera(self, width: int | None = None, height: int | None = None) -> Camera:
        """The look-at camera, at another size if given (a preview keeps the field of view)."""
        try:
            return Camera(self.eye, self.target, self.up, self.fov, width or self.width, height or self.height)
        except (TypeError, ValueError) as exc:
            raise OptionError(f"camera: {exc}") from None

    def with_spp(self, spp: int, tolerance: float | None) -> ViewRequest:
        """The same view at another sample budget (the steps of progressive refinement)."""
        return replace(self, spp=spp, tolerance=tolerance)


def _number(name: str, value: object) -> float:
    if isinstance(value, str):
        try:
            value = float(value)
        except ValueError:
            raise OptionError(f"{name} must be a number, got {value[:40]!r}") from None
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise OptionError(f"{name} must be a number, got {type(value).__name__} {str(value)[:40]}")
    value = float(value)
    if not math.isfinite(value):
        raise OptionError(f"{name} must be finite, got {value}")
    return value


def _integer(name: str, value: object, lo: int, hi: int) -> int:
    number = _number(name, value)
    if number != int(number):
        raise OptionError(f"{name} must be a whole number, got {number:g}")
    if not lo <= number <= hi:
        raise OptionError(f"{name} must be in [{lo}, {hi}], got {number:g}")
    return int(number)


def _vector(name: str, value: object) -> tuple[float, float, float]:
    parts = value.split(",") if isinstance(value, str) else value
    if not isinstance(parts, (list, tuple)) or len(parts) != 3:
        raise OptionError(f"{name} must be three numbers x,y,z, got {str(value)[:60]!r}")
    x, y, z = (_number(f"{name}[{i}]", p) for i, p in enumerate(parts))
    if max(abs(x), abs(y), abs(z)) > MAX_COORDINATE:
        raise OptionError(f"{name} must be within {MAX_COORDINATE:g} of the origin, got {(x, y, z)}")
    return (x, y, z)


def _choice(name: str, value: object, allowed: tuple[str, ...]) -> str:
    if not isinstance(value, str) or value not in allowed:
        raise OptionError(f"{name} must be one of {', '.join(allowed)}, got {str(value)[:40]!r}")
    return value


def _flag(name: str, value: object) -> bool:
    if value in (True, 1, "1", "true"):
        return True
    if value in (False, 0, "0", "false"):
        return False
    raise OptionError(f"{name} must be 0 or 1, got {str(value)[:40]!r}")


def _shadows(value: object, casters: tuple[bool, ...]) -> tuple[bool, ...]:
    """``0`` or ``1`` for every light that can cast, or one 0/1 per light (``"1,0,1,0"`` in a
    query, a list in JSON)."""
    if isinstance(value, str) and "," not in value or isinstance(value, (bool, int)):
        on = _flag("shadows", value)
        return tuple(on and can for can in casters)
    parts = value.split(",") if isinstance(value, str) else value
    if not isinstance(parts, (list, tuple)) or len(parts) != len(casters):
        got = f"{len(parts)} values" if isinstance(parts, (list, tuple)) else type(parts).__name__
        raise OptionError(f"shadows must be 0, 1 or one 0/1 per light ({len(casters)} lights), got {got}")
    flags = tuple(_flag(f"shadows[{i}]", p) for i, p in enumerate(parts))
    refused = [i for i, (on, can) in enumerate(zip(flags, casters)) if on and not can]
    if refused:
        raise OptionError(f"shadows: light {refused[0]} is ambient and casts no shadow")
    return flags


def parse(values: dict[str, object], casters: tuple[bool, ...], ignore: tuple[str, ...] = ("token",)) -> ViewRequest:
    """The request these options describe, for a scene whose lights can cast shadows as
    ``casters`` says (ambient lights cannot). ``values`` maps option names to query strings
    or JSON values; the camera (``eye target up fov width height``) is required."""
    known = ViewRequest.__dataclass_fields__
    unknown = sorted(k for k in values if k not in known and k not in ignore)
    if unknown:
        raise OptionError(f"unknown option {unknown[0][:40]!r}; the options are {', '.join(known)}")
    missing = [k for k in ("eye", "target", "fov", "width", "height") if k not in values]
    if missing:
        raise OptionError(f"missing option {missing[0]!r} (a view needs eye, target, fov, width and height)")
    width = _integer("width", values["width"], 1, MAX_SIDE)
    height = _integer("height", values["height"], 1, MAX_SIDE)
    if width * height > MAX_PIXELS:
        raise OptionError(f"width x height must be at most {MAX_PIXELS} pixels (3840 x 2160), got {width} x {height}")
    fov = _number("fov", values["fov"])
    if not 0 < fov < 180:
        raise OptionError(f"fov must be in (0, 180) degrees, got {fov:g}")
    lights = len(casters)
    got = values.get
    tolerance = got("tolerance")
    request = ViewRequest(
        eye=_vector("eye", values["eye"]),
        target=_vector("target", values["target"]),
        up=_vector("up", got("up", (0.0, 1.0, 0.0))),
        fov=fov,
        width=width,
        height=height,
        spp=_integer("spp", got("spp", 1), 1, MAX_SPP),
        seed=_integer("seed", got("seed", 0), 0, 2**32 - 1),
        shadows=None if got("shadows") is None else _shadows(got("shadows"), casters),
        max_depth=_integer("max_depth", got("max_depth", 1), 0, _core.MAX_DEPTH),
        sampler=_choice("sampler", got("sampler", "stratified"), SAMPLERS),
        tolerance=None if tolerance in (None, "") else _number("tolerance", tolerance),
        precision=_choice("precision", got("precision", "f32"), PRECISIONS),
        layout=_choice("layout", got("layout", "bvh2"), LAYOUTS),
        bvh=None if got("bvh") in (None, "") else _choice("bvh", got("bvh"), BVH_PRESETS),
        light_cutoff=_number("light_cutoff", got("light_cutoff", 0.0)),
        filter=None if got("filter") in (None, "") else _choice("filter", got("filter"), FILTERS),
        output=_choice("output", got("output", "color"), (*OUTPUTS, *(f"light:{i}" for i in range(lights)))),
        format=_choice("format", got("format", "png"), FORMATS),
    )
    request.camera()  # eye == target, or up along the view: refused now, with the camera's message
    return request
