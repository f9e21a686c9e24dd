"""The built-in default scene, automatic framing and the default light rig for OBJ files."""

from __future__ import annotations

import math
from functools import lru_cache
from importlib import resources

import numpy as np

from .camera import Camera
from .light import AmbientLight, DirectionalLight, PointLight, SpotLight
from .material import Material
from .mesh import Mesh, load_obj
from .scene import Scene
from .texture import Texture

#: Samples per pixel of ``phongtrace render`` without a file: a 2 x 2 stratified grid smooths the
#: cow's silhouette and the key light's shadow edge; 800x600 renders in about 0.2 s on 2 cores
#: (0.54 s for the whole command).
#: (A ``tolerance`` would not help: budgets below 16 are taken whole.)
DEFAULT_SPP = 4


def floor_quad(y: float, half: float) -> Mesh:
    """A square of side ``2 half`` in the plane ``y``, facing +y."""
    v = np.array([[-half, y, -half], [half, y, -half], [half, y, half], [-half, y, half]])
    return Mesh(v, [[0, 2, 1], [0, 3, 2]])


#: The background of the built-in scene and of a loaded model (``pt.load``, ``phongtrace render model.obj``).
BACKGROUND = (0.05, 0.05, 0.08)


def default_scene(width: int = 640, height: int = 480) -> tuple[Scene, Camera]:
    """Keenan Crane's Spot cow (public domain, shipped) with its texture, on a floor, under one light
    of every type; the key (directional) light casts a hard shadow.

    Render it with :data:`DEFAULT_SPP` samples per pixel for the anti-aliased image
    ``phongtrace render`` makes.
    """
    (cow, _), *_ = _shipped_obj("spot.obj")
    scene = Scene()
    scene.background = BACKGROUND
    # The OBJ names no MTL: its vt address spot_texture.png, as the diffuse (and ambient) colour.
    scene.add_mesh(cow.with_smooth_normals(), Material.preset("plastic", _spot_texture()))
    scene.add_mesh(floor_quad(-0.7368, 4.0), Material.preset("matte", (0.6, 0.65, 0.7)))
    scene.add_light(AmbientLight(0.15))
    # The key: from high up behind the cow and to the camera's right, so its shadow falls on the
    # floor in front of the cow, towards the camera's lower left, where nothing hides it.
    scene.add_light(DirectionalLight(direction=(0.8, -1.0, -0.3), intensity=0.7, cast_shadows=True))
    scene.add_light(PointLight(position=(2.0, 2.0, -2.5), intensity=(1.0, 0.9, 0.8), attenuation=(1.0, 0.05, 0.05)))
    scene.add_light(
        SpotLight(
            position=(-1.5, 2.5, -1.0),
            direction=(1.5, -2.6, 1.0),
            intensity=(0.6, 0.7, 1.2),
            cutoff=25.0,
            exponent=6.0,
        )
    )
    camera = Camera(eye=(2.3, 1.1, -2.6), target=(0.0, 0.0, 0.1), fov=35.0, width=width, height=height)
    return scene, camera


def _shipped_obj(name: str) -> list:
    path = resources.files("phongtrace") / "data" / name
    with resources.as_file(path) as p:
        return load_obj(p)


@lru_cache(maxsize=1)
def _spot_texture() -> Texture:
    """The shipped Spot texture, decoded once per process (a Texture is immutable, so it is shared)."""
    path = resources.files("phongtrace") / "data" / "spot_texture.png"
    with resources.as_file(path) as p:
        return Texture(p)


def frame_camera(scene: Scene, width: int, height: int, fov: float = 35.0) -> Camera:
    """A camera that sees the whole scene from the front-right and slightly above."""
    lo, hi = scene.bounds()
    centre = (lo + hi) / 2
    radius = max(float(np.linalg.norm(hi - lo)) / 2, 1e-6)
    # Fit the bounding sphere inside the narrower of the two fields of view.
    half = math.radians(fov) / 2
    half = min(half, math.atan(math.tan(half) * width / height))
    direction = np.array([0.55, 0.4, 1.0]) / np.linalg.norm([0.55, 0.4, 1.0])
    eye = centre + direction * radius / math.sin(half) * 1.05
    return Camera(eye=eye, target=centre, fov=fov, width=width, height=height)


def add_default_rig(scene: Scene, camera: Camera) -> None:
    """Ambient fill, a key directional light, a point light near the camera, and a top spot."""
    lo, hi = scene.bounds()
    centre = (lo + hi) / 2
    radius = max(float(np.linalg.norm(hi - lo)) / 2, 1e-6)
    eye = np.array(camera.eye)
    scene.add_light(AmbientLight(0.15))
    scene.add_light(DirectionalLight(direction=(-0.5, -1.0, -0.6), intensity=0.55))
    side = np.cross(centre - eye, camera.up)
    side = side / (np.linalg.norm(side) or 1.0)
    scene.add_light(PointLight(position=eye + side * radius + np.array(camera.up) * radius, intensity=0.45,
                               attenuation=(0.0, 0.0, 0.0)))
    top = centre + np.array([0.0, 3.0 * radius, 0.0])
    scene.add_light(SpotLight(position=top, direction=centre - top, intensity=0.35, cutoff=30.0, exponent=4.0))
