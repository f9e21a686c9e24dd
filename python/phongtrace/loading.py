"""Scenes from model files: :func:`load` (OBJ natively; glTF, GLB, PLY, STL and OFF through trimesh)
and :func:`add_trimesh`, the trimesh scene graph as instances, behind ``Scene.from_trimesh``.

Colour conventions: trimesh keeps material colours as 8-bit codes of the file's numbers (MTL's
``Kd``, glTF's ``baseColorFactor``, both linear), so code ``c`` is the coefficient ``c / 255``;
texture images are sRGB-encoded (MTL maps, glTF's base colour and emissive textures) and decoded
by :class:`Texture`; vertex colours are decoded by ``Mesh.from_trimesh``.
"""

from __future__ import annotations

import os
import warnings
from typing import Any

import numpy as np

from .defaults import BACKGROUND, add_default_rig, frame_camera
from .material import Material
from .mesh import Mesh, load_obj
from .scene import Scene
from .texture import Texture, _codes

#: File suffixes :func:`load` reads: OBJ with phongtrace's own reader, the others through trimesh.
TRIMESH_SUFFIXES = (".glb", ".gltf", ".ply", ".stl", ".off")
SUFFIXES = (".obj", *TRIMESH_SUFFIXES)

#: What ``phongtrace render model.obj`` shows a model with (cli._load): the defaults' BACKGROUND, and
#: the default rig placed for the camera that frames the scene at its default 800x600. frame_camera
#: depends on the aspect ratio only, so every 4:3 framing sees the rig from the same place.
_RIG_VIEW = (800, 600)


def load(path: str | os.PathLike, lights: bool = True) -> Scene:
    """The scene of a model file, ready to render: ``pt.render(scene, pt.frame_camera(scene, w, h))``.

    ``.obj`` is read by :func:`load_obj` (its MTL materials and textures, warnings as there), one
    instance per object; ``.glb``, ``.gltf``, ``.ply``, ``.stl`` and ``.off`` by ``trimesh.load``
    and :meth:`Scene.from_trimesh` (the extra ``trimesh``), whose docstring says what is read.
    Scene files (``.json``, with a camera and lights) are :func:`load_scene`'s.

    With ``lights=True`` (the default) the scene is lit as ``phongtrace render model.obj`` lights
    a model: background (0.05, 0.05, 0.08) and :func:`add_default_rig` for
    ``frame_camera(scene, 800, 600)``, so a 4:3 ``frame_camera`` view renders the command's image.
    For another view, ``lights=False`` gives the meshes alone (no lights, black background): add
    lights, or call ``pt.add_default_rig(scene, camera)`` with your camera. Cameras and lights
    stored in glTF files are not read.

    Raises ValueError for a suffix not in :data:`SUFFIXES` and for a file without triangles
    (only points or lines), FileNotFoundError for a missing file, ImportError naming the extra
    when a trimesh format is asked for without trimesh installed.
    """
    if not isinstance(path, (str, os.PathLike)):
        raise TypeError(f"path must be a str or os.PathLike, got {type(path).__name__}")
    shown = os.fspath(path)
    if isinstance(shown, bytes):
        raise TypeError(f"path must be a str path, got a path of bytes {shown!r:.60}")
    suffix = os.path.splitext(shown)[1].lower()
    if suffix not in SUFFIXES:
        hint = "; .json scene files (with a camera) are read by pt.load_scene" if suffix == ".json" else ""
        raise ValueError(f"path must be a model file ending in one of {', '.join(SUFFIXES)}, got {shown!r}{hint}")
    if not os.path.exists(shown):
        raise FileNotFoundError(f"path: no such file: {shown}")
    if os.path.isdir(shown):
        raise IsADirectoryError(f"path: {shown} is a directory, not a model file")
    scene = Scene()
    if suffix == ".obj":
        for mesh, material in load_obj(shown):
            scene.add_mesh(mesh, material)
        if not scene.instances:
            raise ValueError(f"{shown} has no triangle geometry (no faces)")
    else:
        try:
            import trimesh
        except ImportError as exc:
            raise ImportError(f"loading {suffix} files needs trimesh: pip install phongtrace[trimesh] "
                              f"(or pip install trimesh); {shown}") from exc
        add_trimesh(scene, trimesh.load(shown), shown)
    if lights:
        scene.background = BACKGROUND
        add_default_rig(scene, frame_camera(scene, *_RIG_VIEW))
    return scene


def add_trimesh(scene: Scene, obj: object, what: str) -> None:
    """Adds the triangle geometry of ``obj`` (a ``trimesh.Scene``, ``Trimesh`` or other trimesh
    geometry) to ``scene``: the work of :meth:`Scene.from_trimesh`, where the mapping is described.

    ``what`` names ``obj`` in warnings and errors (the argument's name, or the file's path).
    """
    if hasattr(obj, "graph") and hasattr(obj, "geometry"):  # trimesh.Scene
        geometry = obj.geometry
        # Node -> (world_from_object, geometry name): the node's transform composed from the root.
        placed = [obj.graph[node] for node in obj.graph.nodes_geometry]
    elif hasattr(obj, "vertices"):  # one geometry, in world coordinates
        geometry = {type(obj).__name__: obj}
        placed = [(np.eye(4), type(obj).__name__)]
    else:
        raise TypeError(f"{what} must be a trimesh.Scene or trimesh.Trimesh, got {type(obj).__name__}")
    converter = _Converter()
    skipped: dict[str, str] = {}
    added = 0
    for world_from_object, name in placed:
        g = geometry[name]
        if len(getattr(g, "faces", ())) == 0:  # PointCloud, Path2D/3D, or a Trimesh without faces
            skipped.setdefault(name, type(g).__name__)
            continue
        mesh, material = converter.convert(name, g)
        scene.add_mesh(mesh, material, world_from_object)
        added += 1
    listed = ", ".join(f"{kind} {name!r}" for name, kind in skipped.items())
    if not added:
        raise ValueError(f"{what} has no triangle geometry ({'only ' + listed if skipped else 'it is empty'})")
    # Both public callers (Scene.from_trimesh and load) call this function directly, so
    # stacklevel 3 points at the user's line.
    for name, kind in skipped.items():
        warnings.warn(f"{what}: {kind} {name!r} skipped: it has no triangles (phongtrace renders triangle "
                      f"meshes only)", stacklevel=3)
    for problem in converter.problems:
        warnings.warn(f"{what}: {problem}", stacklevel=3)


class _Converter:
    """trimesh geometry -> (Mesh, Material), each geometry, material and image converted once."""

    def __init__(self) -> None:
        self.problems: list[str] = []
        self._geometry: dict[str, tuple[Mesh, Material]] = {}
        # Keyed by id(); the trimesh object is kept in the value so its id is not reused.
        self._materials: dict[int, tuple[object, Material]] = {}
        self._images: dict[int, tuple[object, Texture]] = {}

    def convert(self, name: str, g: object) -> tuple[Mesh, Material]:
        """The Mesh and Material of geometry ``name``, shared by every node that uses it."""
        if name not in self._geometry:
            # trimesh computes vertex normals whenever asked (averaged over the faces at a vertex,
            # so a box would shade like a ball): take them only when the file or the caller gave
            # them, as trimesh's own PLY, OBJ and glTF exporters decide.
            given = "vertex_normals" in getattr(g, "_cache", ())
            mesh = Mesh.from_trimesh(g, normals=given)
            visual = getattr(g, "visual", None)
            if getattr(visual, "kind", None) == "face":
                self.problems.append(f"{name!r}: face colours are not read (vertex colours and materials are)")
            source = getattr(visual, "material", None)
            material = Material() if source is None else self._material(name, source)
            if material.textured and mesh.uvs is None:
                self.problems.append(f"{name!r} has no texture coordinates (uv); its textures are sampled at "
                                     f"uv (0, 0)")
            self._geometry[name] = (mesh, material)
        return self._geometry[name]

    def _material(self, name: str, source: object) -> Material:
        key = id(source)
        if key not in self._materials:
            self._materials[key] = (source, self._make_material(name, source))
        return self._materials[key][1]

    def _make_material(self, name: str, m: object) -> Material:
        from trimesh.visual.material import PBRMaterial, SimpleMaterial

        if isinstance(m, PBRMaterial):
            # glTF: base colour = baseColorFactor * baseColorTexture; ambient = 0.1 x it, as
            # Material.preset tints ka; emissive = emissiveFactor * emissiveTexture (factor 0 by
            # default). Metallic, roughness, normal and occlusion have no Blinn-Phong counterpart:
            # specular and shininess keep Material()'s.
            base = _factor(m.baseColorFactor, 1.0)
            glow = _factor(m.emissiveFactor, 0.0)
            return Material(
                emissive=self._texture(m.emissiveTexture if any(glow) else None, glow),
                ambient=self._texture(m.baseColorTexture, (0.1 * base[0], 0.1 * base[1], 0.1 * base[2])),
                diffuse=self._texture(m.baseColorTexture, base),
            )
        if isinstance(m, SimpleMaterial):
            # MTL as trimesh reads it: Ka, Kd, Ks, Ns (glossiness) and map_Kd (image) times Kd.
            return Material(
                ambient=_factor(m.ambient, 0.1),
                diffuse=self._texture(m.image, _factor(m.diffuse, 0.7)),
                specular=_factor(m.specular, 0.2),
                shininess=max(float(m.glossiness), 0.0),
            )
        self.problems.append(f"{name!r}: material {type(m).__name__} is not read; using Material()")
        return Material()

    def _texture(self, image: Any, scale: tuple[float, float, float]) -> object:
        """``scale`` itself without an image, else the image (decoded once) times ``scale``."""
        if image is None:
            return scale
        key = id(image)
        if key not in self._images:
            self._images[key] = (image, Texture(_codes(image)))
        return self._images[key][1].with_options(scale=scale)


def _factor(value: object, default: float) -> tuple[float, float, float]:
    """RGB of a trimesh colour: 8-bit codes / 255, floats as they are, ``default`` grey for None."""
    if value is None:
        return (default, default, default)
    a = np.atleast_1d(np.asarray(value))[:3]
    rgb = a / 255.0 if a.dtype.kind in "iu" else a.astype(np.float64)
    r, g, b = np.broadcast_to(rgb, (3,)) if len(rgb) == 1 else rgb
    return (float(r), float(g), float(b))
