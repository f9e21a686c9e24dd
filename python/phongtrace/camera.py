"""The pinhole camera.

Conventions: right-handed world; ``forward = normalize(target - eye)``,
``right = normalize(forward x up)``, ``true_up = right x forward``; ``fov`` is the vertical field
of view in degrees. Row 0 of every output is the top of the image. Pixel (row i, column j) at
``spp=1`` gets the ray through ``x = (2(j+0.5)/W - 1) tan(fov/2) W/H``,
``y = (1 - 2(i+0.5)/H) tan(fov/2)``: ``dir = normalize(forward + x right + y true_up)``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ._validate import integer, number, vec3

_MAX_SIDE = 1 << 15
_MAX_PIXELS = 1 << 28


@dataclass(frozen=True, init=False)
class Camera:
    """A pinhole camera at ``eye`` looking at ``target``."""

    eye: tuple[float, float, float]
    target: tuple[float, float, float]
    up: tuple[float, float, float]
    fov: float
    width: int
    height: int

    def __init__(
        self,
        eye: object = (0.0, 0.0, 5.0),
        target: object = (0.0, 0.0, 0.0),
        up: object = (0.0, 1.0, 0.0),
        fov: object = 45.0,
        width: object = 640,
        height: object = 480,
    ) -> None:
        e, t, u = vec3("eye", eye), vec3("target", target), vec3("up", up)
        f = number("fov", fov)
        if not 0 < f < 180:
            raise ValueError(f"fov must be in (0, 180) degrees, got {f}")
        w = integer("width", width, minimum=1)
        h = integer("height", height, minimum=1)
        if w > _MAX_SIDE or h > _MAX_SIDE or w * h > _MAX_PIXELS:
            raise ValueError(
                f"width x height must be at most {_MAX_SIDE} per side and {_MAX_PIXELS} pixels, got {w} x {h}"
            )
        view = np.subtract(t, e)
        if not np.any(view):
            raise ValueError(f"target must differ from eye, both are {e}")
        side = np.cross(view / np.linalg.norm(view), u)
        if np.linalg.norm(side) <= 1e-6 * max(np.linalg.norm(u), 1e-300):
            raise ValueError(f"up must not be parallel to the view direction {tuple(view)}, got {u}")
        for name, value in (("eye", e), ("target", t), ("up", u), ("fov", f), ("width", w), ("height", h)):
            object.__setattr__(self, name, value)

    def ray_directions(self) -> np.ndarray:
        """The unit pixel-centre ray directions, ``(height, width, 3)`` float64 (for checks and plots)."""
        eye, target, up = (np.array(v) for v in (self.eye, self.target, self.up))
        forward = (target - eye) / np.linalg.norm(target - eye)
        right = np.cross(forward, up)
        right /= np.linalg.norm(right)
        true_up = np.cross(right, forward)
        th = np.tan(np.radians(self.fov) / 2)
        xs = (2 * (np.arange(self.width) + 0.5) / self.width - 1) * th * self.width / self.height
        ys = (1 - 2 * (np.arange(self.height) + 0.5) / self.height) * th
        d = forward + xs[None, :, None] * right + ys[:, None, None] * true_up
        return d / np.linalg.norm(d, axis=-1, keepdims=True)
