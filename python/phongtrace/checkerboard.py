"""The checkerboard scene of the accuracy report's texture rows: a textured plane receding to the
horizon from a low camera, so that the distant checks are far smaller than a pixel.

At one sample per pixel a ``nearest`` or ``bilinear`` lookup there takes one texel of the many
under the pixel and aliases into moire; ``trilinear`` reads the mip level of the pixel's
footprint and converges toward the checks' mean grey, which is what the pixel integral is.
"""

from __future__ import annotations

import numpy as np

from .camera import Camera
from .light import DirectionalLight
from .material import Material
from .mesh import Mesh
from .scene import Scene
from .texture import Texture

#: Texels on a side of the texture, and texels on a side of one check (8 x 8 checks of 32 x 32
#: texels: a bilinear lookup near the camera blurs 1/32 of a check, not 1/8 as with 8-texel checks).
TEXELS, CHECK_TEXELS = 256, 32
#: Linear values of the light and the dark checks.
LIGHT, DARK = 0.8, 0.05


def checker_texels(texels: int = TEXELS, check: int = CHECK_TEXELS) -> np.ndarray:
    """A grey checkerboard, float32 (texels, texels) linear values: LIGHT where the check's row and
    column have the same parity, DARK elsewhere."""
    index = np.arange(texels) // check
    return np.where((index[:, None] + index[None, :]) % 2 == 0, LIGHT, DARK).astype(np.float32)


def checkerboard_scene(width: int = 480, height: int = 360, filter: str = "trilinear") -> tuple[Scene, Camera]:
    """A plane of one-unit checks 800 units deep seen from 1 unit above it, lit by one directional
    light; the texture filters with ``filter``.

    The background is the plane's mean radiance (the average check times the light's cosine): in
    the limit the horizon is then no edge at all, so the error left is the texture's, not the
    horizon's.
    """
    texture = Texture(checker_texels(), color_space="linear", filter=filter)  # repeats across the plane
    half = 400.0
    period = TEXELS / CHECK_TEXELS  # world units per repeat of the texture (one unit per check)
    v = np.array([[-half, 0.0, 2.0], [half, 0.0, 2.0], [half, 0.0, -2 * half], [-half, 0.0, -2 * half]])
    uvs = np.stack([v[:, 0] / period, -v[:, 2] / period], axis=1)
    light = DirectionalLight(direction=(0.3, -1.0, -0.4), intensity=1.0)
    # Diffuse only (no ambient, no highlight): the image is the texture times one cosine.
    cos = -light.direction[1] / float(np.linalg.norm(light.direction))  # N = +y
    scene = Scene()
    scene.background = ((LIGHT + DARK) / 2 * cos,) * 3
    scene.add_mesh(Mesh(v, [[0, 1, 2], [0, 2, 3]], uvs=uvs), Material(ambient=0.0, diffuse=texture, specular=0.0))
    scene.add_light(light)
    # Looking 30 degrees left of -z and 5.7 degrees down: the checks run diagonally to the pixels.
    camera = Camera(eye=(0.0, 1.0, 0.0), target=(-5.0, 0.0, -8.66), fov=40.0, width=width, height=height)
    return scene, camera


__all__ = ["checker_texels", "checkerboard_scene"]
