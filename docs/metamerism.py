"""Draws the README's metamerism figure: two spheres whose reflectances differ but whose colours
match under D65, rendered spectrally under D65 and under illuminant A, and in RGB.

    python docs/metamerism.py docs/images/metamerism.png

The right sphere's reflectance is ``pt.spectrum.metamer`` of the left one's: the left one plus a
metameric black of D65. An RGB renderer knows one colour per material (its colour under D65), so
it draws the two alike under any light; spectrally they part under A.
"""

from __future__ import annotations

import sys

import numpy as np
from PIL import Image

import phongtrace as pt

#: The left sphere's reflectance: a smooth, muted green-grey.
LEFT = pt.Spectrum([360, 450, 520, 600, 680, 830], [0.3, 0.45, 0.6, 0.5, 0.4, 0.35])


def spheres(left: object, right: object, light: object) -> tuple[pt.Scene, pt.Camera]:
    """Two spheres side by side under one light from the camera's upper left, with a little ambient."""
    scene = pt.Scene(bvh="very_fast")
    for x, kd in ((-1.1, left), (1.1, right)):
        scene.add_mesh(pt.uv_sphere(radius=1.0, segments=64, rings=32),
                       pt.Material(diffuse=kd, ambient=kd, specular=0.0), transform=np.array(
                           [[1, 0, 0, x], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]], dtype=float))
    scene.add_light(pt.DirectionalLight(direction=(1, -1, -2), intensity=light))
    scene.add_light(pt.AmbientLight(intensity=light, scale=0.15) if isinstance(light, pt.Spectrum)
                    else pt.AmbientLight(intensity=0.15))
    return scene, pt.Camera(eye=(0, 0, 7), target=(0, 0, 0), fov=30, width=320, height=180)


def main(path: str) -> None:
    right = pt.spectrum.metamer(LEFT)
    panels = []
    for light in (pt.illuminant("D65"), pt.illuminant("A")):
        panels.append(pt.render(*spheres(LEFT, right, light)).to_srgb8())
    # RGB: each material is its colour under D65; the light is white (what an RGB renderer has).
    rgb = [tuple(float(c) for c in np.clip(s.rgb("reflectance"), 0, 1)) for s in (LEFT, right)]
    panels.append(pt.render(*spheres(*rgb, 1.0)).to_srgb8())
    gap = np.full((panels[0].shape[0], 6, 3), 255, np.uint8)
    row = np.concatenate([panels[0], gap, panels[1], gap, panels[2]], axis=1)
    Image.fromarray(row).save(path)


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "metamerism.png")
