"""phongtrace: Blinn-Phong ray tracing of triangle meshes, with NumPy arrays out.

>>> import phongtrace as pt
>>> scene, camera = pt.default_scene(64, 48)
>>> pt.render(scene, camera).color.shape
(48, 64, 3)
"""

from importlib.metadata import PackageNotFoundError, version

from .accuracy import ACCURACY_SETTINGS, AccuracyReport, Setting, accuracy_report
from .batch import View, orbit_cameras, render_many, render_view, turntable
from .camera import Camera, OrthographicCamera
from .defaults import add_default_rig, default_scene, frame_camera
from .light import AmbientLight, DirectionalLight, PointLight, SpotLight
from .loading import load
from .manylights import many_lights_scene
from .material import PRESETS, Material, brdf
from .mesh import Mesh, load_obj
from .render import LAYOUTS, OUTPUTS, PRECISIONS, SAMPLERS, TERMS, Frame, explain, render
from .scene import BVH_PRESETS, Scene
from .scenefile import SceneFile, load_scene, save_scene
from .shapes import uv_sphere
from .spectrum import Spectrum, illuminant
from .texture import Texture
from .viewer import view

try:
    __version__ = version("phongtrace")
except PackageNotFoundError:  # running from a source tree without an install
    __version__ = "0.0.0"

__all__ = [
    "BVH_PRESETS",
    "ACCURACY_SETTINGS",
    "LAYOUTS",
    "OUTPUTS",
    "PRECISIONS",
    "SAMPLERS",
    "TERMS",
    "PRESETS",
    "AccuracyReport",
    "AmbientLight",
    "Camera",
    "DirectionalLight",
    "Frame",
    "Material",
    "Mesh",
    "OrthographicCamera",
    "PointLight",
    "Scene",
    "SceneFile",
    "Setting",
    "Spectrum",
    "SpotLight",
    "Texture",
    "View",
    "__version__",
    "accuracy_report",
    "add_default_rig",
    "brdf",
    "default_scene",
    "explain",
    "frame_camera",
    "illuminant",
    "load",
    "load_obj",
    "load_scene",
    "many_lights_scene",
    "orbit_cameras",
    "render",
    "render_many",
    "render_view",
    "save_scene",
    "turntable",
    "uv_sphere",
    "view",
]
