"""Scenes with many lights: a scene's geometry under ``n`` point lights spread over it, as street
lighting, light strings and datasets that randomise dozens of lights are. Each light reaches a small
part of the image before its term falls below 1/255, which is where ``render(light_cutoff=...)``
saves time (the accuracy report's cutoff rows render this scene).
"""

from __future__ import annotations

import numpy as np

from ._validate import integer, number, vec3
from .light import AmbientLight, PointLight
from .scene import Scene


def scene_bounds(scene: Scene) -> tuple[np.ndarray, np.ndarray]:
    """The world-space box of every instance's vertices."""
    lo, hi = np.full(3, np.inf), np.full(3, -np.inf)
    for mesh, _, transform in scene.instances:
        v = np.asarray(mesh.vertices, np.float64)
        if len(v) == 0:
            continue
        w = v @ np.asarray(transform, np.float64)[:3, :3].T + np.asarray(transform, np.float64)[:3, 3]
        lo, hi = np.minimum(lo, w.min(axis=0)), np.maximum(hi, w.max(axis=0))
    if not np.all(lo <= hi):
        raise ValueError("the scene has no geometry to spread lights over")
    return lo, hi


#: The diagonal of the scene :func:`many_lights_scene`'s default attenuation is ``(1, 0, 40)`` for
#: (about the benchmark bunny's).
REFERENCE_DIAGONAL = 2.5


def many_lights_scene(scene: Scene, n: int = 1000, *, total: float = 50.0, attenuation: object | None = None,
                      grow: float = 0.25, ambient: float = 0.1, seed: int = 0) -> Scene:
    """A copy of ``scene`` (its meshes, materials and background) lit by an ambient light of
    ``ambient`` and ``n`` white point lights placed uniformly at random (``seed``) in the scene's
    box grown by ``grow`` times its size on every side, each of intensity ``total / n`` (the same
    total for any ``n``) and ``attenuation`` (world units; by default ``(1, 0, 40 (2.5 / d)^2)``
    for a box of diagonal ``d``: ``(1, 0, 40)`` for the benchmark bunny, and the same picture for
    a scene scaled up or down)."""
    n = integer("n", n, minimum=1)
    total = number("total", total)
    grow = number("grow", grow)
    ambient = number("ambient", ambient)
    if total <= 0 or grow < 0 or ambient < 0:
        raise ValueError(f"total must be > 0, grow and ambient >= 0, got {total}, {grow} and {ambient}")
    lo, hi = scene_bounds(scene)
    if attenuation is None:
        diagonal = float(np.linalg.norm(hi - lo))
        attenuation = (1.0, 0.0, 40.0 * (REFERENCE_DIAGONAL / diagonal) ** 2 if diagonal > 0 else 40.0)
    a, b, c = vec3("attenuation", attenuation)
    margin = (hi - lo) * grow
    rng = np.random.default_rng(integer("seed", seed, minimum=0))
    positions = rng.uniform(lo - margin, hi + margin, size=(n, 3))
    lit = Scene(bvh=scene.bvh)
    lit.background = scene.background
    for mesh, material, transform in scene.instances:
        lit.add_mesh(mesh, material, transform)
    if ambient > 0:
        lit.add_light(AmbientLight((ambient,) * 3))
    for p in positions:
        lit.add_light(PointLight(tuple(p), (total / n,) * 3, (a, b, c)))
    return lit


__all__ = ["REFERENCE_DIAGONAL", "many_lights_scene", "scene_bounds"]
