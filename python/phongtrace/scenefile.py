"""Scene files: a versioned JSON description of meshes, materials, instances, lights, camera and
render options, read by :func:`load_scene` and written by :func:`save_scene`.

Why JSON rather than TOML: the standard library reads *and writes* it on every Python we support
(3.9+; TOML needs ``tomli`` to read below 3.11 and ``tomli-w`` to write at all), and ``json``
writes a float as its shortest round-tripping ``repr``, so ``save -> load`` gives back the same
float32 vertices and float64 parameters bit for bit, hence the identical image. The format is
described key by key in the README ("Scene files"); ``version`` grows when a key changes meaning.

A material coefficient may be a texture, ``{"texture": "maps/earth.png", "wrap": ...}`` (the
arguments of :class:`Texture`), and a mesh a formula, ``{"sphere": {"radius": 1}}``
(:func:`uv_sphere`); image and OBJ paths are relative to the scene file. Textures are written
back as their image paths, so a texture made from an array cannot be saved.

Errors in a file raise ValueError naming the file, the key and the problem
(``scene.json: lights[2].cutoff: must be in [0, 180] degrees, got 200.0``); a file that cannot
be read (the scene file, or an OBJ or image it names) raises OSError.
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any, Callable, NoReturn

import numpy as np

from .camera import Camera, OrthographicCamera
from .defaults import frame_camera
from .light import AmbientLight, DirectionalLight, PointLight, SpotLight
from .material import TEXTURABLE, Material
from .mesh import Mesh, load_obj
from .render import Frame, render
from .scene import Scene
from .shapes import uv_sphere
from .spectrum import Spectrum
from .texture import COLOR_SPACES, Texture

#: The value of the ``format`` key of every scene file.
FORMAT = "phongtrace.scene"
#: The newest format version this release reads and the one it writes.
VERSION = 1

_LIGHTS: dict[str, type] = {
    "ambient": AmbientLight,
    "directional": DirectionalLight,
    "point": PointLight,
    "spot": SpotLight,
}
# Read from the classes, so a field added to Material or a light is read and written too.
_MATERIAL_KEYS = tuple(f.name for f in fields(Material))
#: The keys of each form of a ``camera`` entry: look-at, intrinsics with a pose, orthographic.
_CAMERA_KEYS = ("eye", "target", "up", "fov", "width", "height")
_INTRINSICS_KEYS = ("K", "pose", "convention", "width", "height")
_ORTHOGRAPHIC_KEYS = ("eye", "target", "up", "view_height", "width", "height")
#: The options of a texture entry besides its path, with the values a written file leaves out.
_TEXTURE_DEFAULTS: dict[str, Any] = {"color_space": "srgb", "wrap": "repeat", "filter": "bilinear",
                                     "scale": (1.0, 1.0, 1.0), "uv_scale": (1.0, 1.0), "uv_offset": (0.0, 0.0)}
_SPHERE_KEYS = ("radius", "segments", "rings")
_INLINE_KEYS = ("vertices", "faces", "normals", "uvs", "colors")


@dataclass
class SceneFile:
    """What a scene file holds: the scene, its camera and its render options.

    Unpacks as ``scene, camera = pt.load_scene(path)``. ``sources`` remembers which meshes came
    from which OBJ file (or sphere formula), so that :meth:`save` writes references to them again
    rather than inline arrays; ``material_names`` keeps the materials' names.
    """

    scene: Scene
    camera: Camera
    spp: int = 1
    seed: int = 0
    path: Path | None = None
    sources: list[tuple[Mesh, str, dict]] = field(default_factory=list, repr=False)
    material_names: dict[Material, str] = field(default_factory=dict, repr=False)

    def __iter__(self):
        """Yields ``scene`` then ``camera``."""
        return iter((self.scene, self.camera))

    def render(self, outputs: Any = ("color",), **kwargs: Any) -> Frame:
        """Renders the scene through its camera with the file's ``spp`` and ``seed``."""
        kwargs.setdefault("spp", self.spp)
        kwargs.setdefault("seed", self.seed)
        return render(self.scene, self.camera, outputs=outputs, **kwargs)

    def save(self, path: str | os.PathLike) -> None:
        """Writes this scene file to ``path`` (OBJ references are rewritten relative to it)."""
        save_scene(path, self.scene, self.camera, spp=self.spp, seed=self.seed, sources=self.sources,
                   material_names=self.material_names)


# --- Reading ---------------------------------------------------------------------------------


class _Reader:
    """Walks a parsed file, turning every problem into ``ValueError("file: key: problem")``."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.name = os.fspath(path)
        # One decoded image per (file, colour space); other options share it (Texture.with_options).
        self.images: dict[tuple[Path, str], Texture] = {}

    def fail(self, key: str, problem: str) -> NoReturn:
        raise ValueError(f"{self.name}: {key}: {problem}")

    def table(self, value: object, key: str, allowed: tuple[str, ...], required: tuple[str, ...] = ()) -> dict:
        """``value`` as a JSON object with only ``allowed`` keys and every ``required`` one."""
        if not isinstance(value, dict):
            self.fail(key, f"must be an object {{...}}, got {_json_type(value)}")
        unknown = sorted(set(value) - set(allowed))
        if unknown:
            self.fail(f"{key}.{unknown[0]}" if key else unknown[0], f"unknown key; expected one of {list(allowed)}")
        for name in required:
            if name not in value:
                self.fail(key or "(top level)", f"missing required key {name!r}")
        return value

    def build(self, key: str, factory: Callable[..., Any], *args: Any, **kwargs: Any) -> Any:
        """``factory(*args, **kwargs)``, its TypeError/ValueError re-raised naming ``key``.

        Our constructors' messages start with the argument name (``cutoff must be ...``,
        ``intensity[1] must ...``, ``faces: face 3 uses ...``); that name becomes the last part
        of the key.
        """
        try:
            return factory(*args, **kwargs)
        except (TypeError, ValueError) as exc:
            message = str(exc)
            head, _, rest = message.partition(" ")
            head = head.rstrip(":")
            if rest and head.split("[")[0] in kwargs:
                raise ValueError(f"{self.name}: {key + '.' if key else ''}{head}: {rest}") from None
            raise ValueError(f"{self.name}: {key or '(top level)'}: {message}") from None

    def integer(self, value: object, key: str, minimum: int) -> int:
        if isinstance(value, bool) or not isinstance(value, int):
            self.fail(key, f"must be an integer, got {_json_type(value)} {value!r}")
        if value < minimum:
            self.fail(key, f"must be >= {minimum}, got {value}")
        return value


def _camera(r: _Reader, entry: object, key: str) -> Camera:
    """A ``camera`` entry: ``{"eye", "target", "up", "fov", "width", "height"}``,
    ``{"K", "pose", "convention", "width", "height"}`` or ``{"type": "orthographic", "eye",
    "target", "up", "view_height", "width", "height"}``."""
    if not isinstance(entry, dict):
        r.fail(key, f"must be an object {{...}}, got {_json_type(entry)}")
    kind = entry.get("type", "perspective")
    values = {k: v for k, v in entry.items() if k != "type"}
    if kind == "orthographic":
        r.table(entry, key, ("type", *_ORTHOGRAPHIC_KEYS), required=("view_height",))
        return r.build(key, OrthographicCamera, **values)
    if kind != "perspective":
        r.fail(f"{key}.type", f"must be 'perspective' (the default) or 'orthographic', got {kind!r}")
    if "K" in entry:
        r.table(entry, key, ("type", *_INTRINSICS_KEYS), required=("K", "width", "height"))
        return r.build(key, Camera.from_intrinsics, **values)
    r.table(entry, key, ("type", *_CAMERA_KEYS))
    return r.build(key, Camera, **values)


def load_camera(path: str | os.PathLike) -> Camera:
    """Reads a camera from a JSON file: a ``camera`` entry of a scene file (any of its three
    forms, e.g. ``{"K": [[...]], "pose": [[...]], "width": 640, "height": 480}``), alone or as
    the ``camera`` key of a scene file. Errors name the file and the key, as :func:`load_scene`."""
    path = Path(os.fspath(path))
    r = _Reader(path)
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError, RecursionError) as exc:
        raise ValueError(f"{r.name}: not a camera file: not valid JSON ({exc})") from None
    if isinstance(doc, dict) and "camera" in doc:
        return _camera(r, doc["camera"], "camera")
    return _camera(r, doc, "(top level)")


def _json_type(value: object) -> str:
    names = {dict: "an object", list: "an array", str: "a string", bool: "a boolean", type(None): "null"}
    return names.get(type(value), "a number" if isinstance(value, (int, float)) else type(value).__name__)


def load_scene(path: str | os.PathLike) -> SceneFile:
    """Reads a scene file; returns a :class:`SceneFile` (``scene, camera = load_scene(path)``).

    OBJ and image paths in the file are relative to the file's folder. Raises OSError when a file
    cannot be read and ValueError, naming the file and the key, when the content is wrong.
    """
    path = Path(os.fspath(path))
    r = _Reader(path)
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise ValueError(f"{r.name}: not a scene file: not UTF-8 text ({exc})") from None
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as exc:
        raise ValueError(f"{r.name}: not valid JSON: {exc}") from None
    except RecursionError:  # json nests by recursion: a file nested deeper than it goes is malformed
        raise ValueError(f"{r.name}: not a scene file: JSON nested too deeply to read") from None
    top = ("format", "version", "background", "bvh", "camera", "render", "materials", "meshes", "instances", "lights")
    r.table(doc, "", top, required=("format", "version"))
    if doc["format"] != FORMAT:
        r.fail("format", f"must be {FORMAT!r}, got {doc['format']!r}")
    version = r.integer(doc["version"], "version", 1)
    if version > VERSION:
        r.fail("version", f"{version} is newer than this phongtrace reads ({VERSION}); upgrade phongtrace")

    scene = r.build("", Scene, bvh=doc.get("bvh", "fast"))
    if "background" in doc:
        r.build("", lambda background: setattr(scene, "background", background), background=doc["background"])
    materials, names = _read_materials(r, doc.get("materials", {}))
    meshes, sources, obj_materials = _read_meshes(r, doc.get("meshes", {}))

    instances = doc.get("instances", [])
    if not isinstance(instances, list):
        r.fail("instances", f"must be an array, got {_json_type(instances)}")
    for i, entry in enumerate(instances):
        key = f"instances[{i}]"
        r.table(entry, key, ("mesh", "material", "transform", "translate", "rotate", "scale"), required=("mesh",))
        mesh_name = entry["mesh"]
        if mesh_name not in meshes:
            r.fail(f"{key}.mesh", f"no mesh named {mesh_name!r} in meshes (have {sorted(meshes)})")
        material = _instance_material(r, key, entry, materials, obj_materials.get(mesh_name))
        transform = _read_transform(r, key, entry)
        r.build(key, scene.add_mesh, meshes[mesh_name], material, transform=transform)

    lights = doc.get("lights", [])
    if not isinstance(lights, list):
        r.fail("lights", f"must be an array, got {_json_type(lights)}")
    for i, entry in enumerate(lights):
        key = f"lights[{i}]"
        if not isinstance(entry, dict) or entry.get("type") not in _LIGHTS:
            got = entry.get("type") if isinstance(entry, dict) else _json_type(entry)
            r.fail(f"{key}.type", f"must be one of {list(_LIGHTS)}, got {got!r}")
        cls = _LIGHTS[entry["type"]]
        allowed = tuple(f.name for f in fields(cls))
        r.table(entry, key, ("type", *allowed))
        scene.add_light(r.build(key, cls, **{k: v for k, v in entry.items() if k != "type"}))

    options = r.table(doc.get("render", {}), "render", ("spp", "seed"))
    spp = r.integer(options.get("spp", 1), "render.spp", 1)
    seed = r.integer(options.get("seed", 0), "render.seed", 0)
    if "camera" in doc:
        camera = _camera(r, doc["camera"], "camera")
    elif scene.triangle_count:
        camera = frame_camera(scene, 640, 480)
    else:
        r.fail("camera", "missing, and the scene has no meshes to frame a camera on")
    return SceneFile(scene, camera, spp, seed, path, sources, names)


def _read_materials(r: _Reader, table: object) -> tuple[dict[str, Material], dict[Material, str]]:
    if not isinstance(table, dict):
        r.fail("materials", f"must be an object of named materials, got {_json_type(table)}")
    materials = {name: _read_material(r, f"materials.{name}", entry) for name, entry in table.items()}
    return materials, {m: name for name, m in materials.items()}


def _read_material(r: _Reader, key: str, entry: object) -> Material:
    r.table(entry, key, ("preset", "color", *_MATERIAL_KEYS))
    assert isinstance(entry, dict)
    args = {k: _read_texture(r, f"{key}.{k}", v) if isinstance(v, dict) and k in (*TEXTURABLE, "color") else v
            for k, v in entry.items() if k != "preset"}
    if "preset" in entry:
        return r.build(key, Material.preset, **{"name": entry["preset"], **args})
    if "color" in entry:
        r.fail(f"{key}.color", 'only goes with "preset"')
    return r.build(key, Material, **args)


def _read_texture(r: _Reader, key: str, entry: dict) -> Texture:
    """``{"texture": path, ...options}``: the image decoded once per file and colour space."""
    r.table(entry, key, ("texture", *_TEXTURE_DEFAULTS), required=("texture",))
    if not isinstance(entry["texture"], str):
        r.fail(f"{key}.texture", f"must be a path string, got {_json_type(entry['texture'])}")
    path = (r.path.parent / entry["texture"]).resolve()
    options = {k: v for k, v in entry.items() if k not in ("texture", "color_space")}
    space = entry.get("color_space", _TEXTURE_DEFAULTS["color_space"])
    r.build(key, _check_space, color_space=space)
    shared = r.images.get((path, space))
    if shared is None:
        try:
            shared = Texture(path, color_space=space)
        except OSError as exc:
            raise OSError(f"{r.name}: {key}.texture: {_without_data(exc)}") from None
        except ValueError as exc:
            raise ValueError(f"{r.name}: {key}.texture: {_without_data(exc)}") from None
        r.images[(path, space)] = shared
    return r.build(key, shared.with_options, **options)


def _check_space(color_space: object) -> None:
    if not isinstance(color_space, str) or color_space not in COLOR_SPACES:
        raise ValueError(f"color_space must be one of {list(COLOR_SPACES)}, got {color_space!r:.60}")


def _without_data(exc: Exception) -> str:
    """A Texture's message without its ``data: `` head (the key says which texture)."""
    message = str(exc)
    return message[len("data: "):] if message.startswith("data: ") else message


def _read_meshes(r: _Reader, table: object) -> tuple[dict[str, Mesh], list, dict[str, Material]]:
    if not isinstance(table, dict):
        r.fail("meshes", f"must be an object of named meshes, got {_json_type(table)}")
    meshes: dict[str, Mesh] = {}
    sources: list[tuple[Mesh, str, dict]] = []
    obj_materials: dict[str, Material] = {}
    loaded: dict[Path, list[tuple[Mesh, Material]]] = {}
    for name, entry in table.items():
        key = f"meshes.{name}"
        r.table(entry, key, ("obj", "object", "smooth_normals", "sphere", *_INLINE_KEYS))
        if "sphere" in entry:
            extra = sorted(set(entry) - {"sphere"})
            if extra:
                r.fail(f"{key}.{extra[0]}", 'does not go with "sphere" (a sphere is its own vertices, smooth normals '
                                            'and uvs)')
            params = r.table(entry["sphere"], f"{key}.sphere", _SPHERE_KEYS)
            mesh = r.build(f"{key}.sphere", uv_sphere, **params)
            sources.append((mesh, name, {"sphere": dict(params)}))
        elif "obj" in entry:
            extra = sorted(set(entry) & set(_INLINE_KEYS))
            if extra:
                r.fail(f"{key}.{extra[0]}", 'give either "obj" or inline "vertices" and "faces", not both')
            if not isinstance(entry["obj"], str):
                r.fail(f"{key}.obj", f"must be a path string, got {_json_type(entry['obj'])}")
            obj_path = (r.path.parent / entry["obj"]).resolve()
            if obj_path not in loaded:
                try:
                    loaded[obj_path] = load_obj(obj_path)
                except OSError as exc:
                    raise OSError(f"{r.name}: {key}.obj: {exc}") from None
                except ValueError as exc:
                    raise ValueError(f"{r.name}: {key}.obj: {exc}") from None
            objects = loaded[obj_path]
            if "object" in entry:
                index = r.integer(entry["object"], f"{key}.object", 0)
                if index >= len(objects):
                    r.fail(f"{key}.object", f"{entry['obj']} holds {len(objects)} objects, got index {index}")
            elif len(objects) != 1:
                r.fail(key, f'{entry["obj"]} holds {len(objects)} objects; say which with "object": 0..')
            else:
                index = 0
            mesh, obj_material = objects[index]
            smooth = entry.get("smooth_normals", False)
            if not isinstance(smooth, bool):
                r.fail(f"{key}.smooth_normals", f"must be true or false, got {smooth!r}")
            if smooth:
                mesh = mesh.with_smooth_normals()
            spec = {"obj": obj_path, "object": index, "smooth_normals": smooth}
            sources.append((mesh, name, spec))
            obj_materials[name] = obj_material
        else:
            if "vertices" not in entry or "faces" not in entry:
                r.fail(key, 'needs "obj" (a path), "sphere" or inline "vertices" and "faces"')
            if "object" in entry or "smooth_normals" in entry:
                bad = "object" if "object" in entry else "smooth_normals"
                r.fail(f"{key}.{bad}", 'only goes with "obj"')
            mesh = r.build(key, Mesh, **{k: entry.get(k) for k in _INLINE_KEYS})
            sources.append((mesh, name, {}))
        meshes[name] = mesh
    return meshes, sources, obj_materials


def _instance_material(r: _Reader, key: str, entry: dict, materials: dict, obj_material: Material | None) -> Material:
    value = entry.get("material")
    if value is None:
        return obj_material or Material()
    if isinstance(value, str):
        if value not in materials:
            r.fail(f"{key}.material", f"no material named {value!r} in materials (have {sorted(materials)})")
        return materials[value]
    return _read_material(r, f"{key}.material", value)


def _read_transform(r: _Reader, key: str, entry: dict) -> np.ndarray | None:
    """The 4x4 ``transform``, or ``translate @ rotate @ scale`` from the shorthand keys."""
    shorthand = [k for k in ("translate", "rotate", "scale") if k in entry]
    if "transform" in entry:
        if shorthand:
            r.fail(f"{key}.{shorthand[0]}", 'give either "transform" or translate/rotate/scale, not both')
        return r.build(key, _matrix, transform=entry["transform"])
    if not shorthand:
        return None
    m = np.eye(4)
    if "translate" in entry:
        m[:3, 3] = r.build(key, lambda translate: _vector("translate", translate), translate=entry["translate"])
    if "rotate" in entry:
        rot = r.table(entry["rotate"], f"{key}.rotate", ("axis", "degrees"), required=("axis", "degrees"))
        m[:3, :3] = r.build(f"{key}.rotate", _rotation, axis=rot["axis"], degrees=rot["degrees"])
    if "scale" in entry:
        s = entry["scale"]
        s = [s] * 3 if isinstance(s, (int, float)) and not isinstance(s, bool) else s
        scale = r.build(key, lambda scale: _vector("scale", scale), scale=s)
        if np.any(scale == 0):
            r.fail(f"{key}.scale", f"must be non-zero on every axis, got {entry['scale']!r}")
        m[:3, :3] = m[:3, :3] * scale
    return m


def _matrix(transform: object) -> np.ndarray:
    if not isinstance(transform, list):
        raise TypeError(f"transform must be an array of 4 rows of 4 numbers, got {_json_type(transform)}")
    m = np.array(transform, dtype=object)
    if m.shape != (4, 4) or not all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in m.flat):
        raise ValueError(f"transform must be 4 rows of 4 numbers, got {json.dumps(transform)[:60]}")
    return np.array(transform, dtype=np.float64)


def _vector(name: str, value: object) -> np.ndarray:
    ok = isinstance(value, list) and len(value) == 3
    if not ok or not all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in value):  # type: ignore[union-attr]
        raise ValueError(f"{name} must be 3 numbers, got {json.dumps(value)[:60]}")
    v = np.array(value, dtype=np.float64)
    if not np.all(np.isfinite(v)):
        raise ValueError(f"{name} must be finite, got {value}")
    return v


def _rotation(axis: object, degrees: object) -> np.ndarray:
    """Rodrigues: ``R = I + sin(t) K + (1 - cos(t)) K^2`` for the unit axis ``k``."""
    k = _vector("axis", axis)
    norm = float(np.linalg.norm(k))
    if norm == 0:
        raise ValueError("axis must not be the zero vector")
    if isinstance(degrees, bool) or not isinstance(degrees, (int, float)) or not math.isfinite(degrees):
        raise ValueError(f"degrees must be a finite number, got {degrees!r}")
    k = k / norm
    cross = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    t = math.radians(degrees)
    return np.eye(3) + math.sin(t) * cross + (1 - math.cos(t)) * cross @ cross


# --- Writing ---------------------------------------------------------------------------------


def save_scene(
    path: str | os.PathLike,
    scene: Scene,
    camera: Camera,
    *,
    spp: int = 1,
    seed: int = 0,
    sources: list[tuple[Mesh, str, dict]] | tuple = (),
    material_names: dict[Material, str] | None = None,
) -> None:
    """Writes ``scene``, ``camera`` and the render options as a scene file.

    Meshes that :func:`load_scene` read from an OBJ file or made as a sphere (given in
    ``sources``, as a :class:`SceneFile` holds them) are written as references to the file,
    relative to ``path``, or as the sphere's parameters; every other mesh is written inline, its
    float32 values exactly. Textures are written as the paths of their image files, relative to
    ``path``, with their options. Loading the file renders the identical image.

    Raises ValueError, naming the material and the coefficient, for a texture made from an array:
    it has no file to refer to (save the image with Pillow and make the texture from that file).
    """
    if not isinstance(scene, Scene):
        raise TypeError(f"scene must be a phongtrace.Scene, got {type(scene).__name__}")
    if not isinstance(camera, Camera):
        raise TypeError(f"camera must be a phongtrace.Camera, got {type(camera).__name__}")
    path = Path(os.fspath(path))
    material_names = dict(material_names or {})
    mesh_names: dict[int, str] = {}
    meshes: dict[str, dict] = {}
    materials: dict[str, dict] = {}
    instances = []
    known = {id(mesh): (name, spec) for mesh, name, spec in sources}
    for i, (mesh, material, transform) in enumerate(scene.instances):
        if id(mesh) not in mesh_names:
            name, spec = known.get(id(mesh), (f"mesh{len(meshes)}", {}))
            name = _unique(name, meshes)
            mesh_names[id(mesh)] = name
            meshes[name] = _mesh_entry(mesh, spec, path.parent)
        material_name = material_names.get(material)
        where = f"{path}: " + (f"material {material_name!r}" if material_name is not None
                               else f"the material of instances[{i}]")
        written = _material_entry(material, where, path.parent)
        if material_name is None or materials.get(material_name, written) != written:
            material_name = material_names[material] = _unique(f"material{len(materials)}", materials)
        materials[material_name] = written
        entry: dict[str, Any] = {"mesh": mesh_names[id(mesh)], "material": material_name}
        if not np.array_equal(transform, np.eye(4)):
            entry["transform"] = transform.tolist()
        instances.append(entry)
    doc = {
        "format": FORMAT,
        "version": VERSION,
        "background": list(scene.background),
        "bvh": scene.bvh,
        "camera": _camera_entry(camera),
        "render": {"spp": int(spp), "seed": int(seed)},
        "materials": materials,
        "meshes": meshes,
        "instances": instances,
        "lights": [_light_entry(light, f"{path}: lights[{i}]") for i, light in enumerate(scene.lights)],
    }
    path.write_text(_dump(doc) + "\n", encoding="utf-8")


def _unique(name: str, taken: dict) -> str:
    candidate, n = name, 1
    while candidate in taken:
        candidate, n = f"{name}_{n}", n + 1
    return candidate


def _relative(path: str | os.PathLike, folder: Path) -> str:
    """``path`` relative to ``folder``, with forward slashes."""
    try:
        rel = os.path.relpath(Path(path).resolve(), folder.resolve())
    except ValueError:  # another drive on Windows: no relative path exists
        rel = os.fspath(Path(path).resolve())
    return Path(rel).as_posix()


def _mesh_entry(mesh: Mesh, spec: dict, folder: Path) -> dict:
    if "sphere" in spec:
        return {"sphere": dict(spec["sphere"])}
    if "obj" in spec:
        entry: dict[str, Any] = {"obj": _relative(spec["obj"], folder), "object": spec["object"]}
        if spec["smooth_normals"]:
            entry["smooth_normals"] = True
        return entry
    # float32 -> float64 is exact, and json writes the shortest repr that reads back to it.
    entry = {"vertices": mesh.vertices.astype(np.float64).tolist(), "faces": mesh.faces.tolist()}
    for name in ("normals", "uvs", "colors"):
        values = getattr(mesh, name)
        if values is not None:
            entry[name] = values.astype(np.float64).tolist()
    return entry


def _camera_entry(camera: Camera) -> dict:
    if isinstance(camera, OrthographicCamera):
        values = {"type": "orthographic", **{k: getattr(camera, k) for k in _ORTHOGRAPHIC_KEYS}}
    elif camera._intrinsics is not None:
        values = {"K": camera.K.tolist(), "pose": camera.world_from_camera.tolist(), "convention": camera.convention,
                  "width": camera.width, "height": camera.height}
    else:
        values = {k: getattr(camera, k) for k in _CAMERA_KEYS}
    return {k: list(v) if isinstance(v, tuple) else v for k, v in values.items()}


def _no_spectrum(value: object, where: str) -> None:
    if isinstance(value, Spectrum):
        raise ValueError(f"{where} is a Spectrum, and spectra are not yet in the scene file format (save the "
                         f"scene with RGB colours, e.g. phongtrace.spectrum.rgb_view of its materials and lights)")


def _material_entry(material: Material, where: str, folder: Path) -> dict:
    # A model parameter is None unless its model is selected: such keys are left out.
    values = {k: getattr(material, k) for k in _MATERIAL_KEYS if getattr(material, k) is not None}
    for k, v in values.items():
        _no_spectrum(v, f"{where}: {k}")
    return {k: _texture_entry(v, f"{where}: {k}", folder) if isinstance(v, Texture) else list(v) if isinstance(v, tuple)
            else v for k, v in values.items()}


def _texture_entry(texture: Texture, where: str, folder: Path) -> dict:
    """``{"texture": relative path, ...options that differ from the defaults}``."""
    if texture.path is None:
        raise ValueError(f"{where} is a texture made from an array, and a scene file refers to textures by their "
                         f"image files: save the image (e.g. with Pillow) and pass its path to pt.Texture")
    entry: dict[str, Any] = {"texture": _relative(texture.path, folder)}
    for option, default in _TEXTURE_DEFAULTS.items():
        value = getattr(texture, option)
        if value != default:
            entry[option] = list(value) if isinstance(value, tuple) else value
    return entry


def _light_entry(light: object, where: str) -> dict:
    kind = next(name for name, cls in _LIGHTS.items() if isinstance(light, cls))
    values = {f.name: getattr(light, f.name) for f in fields(light)}  # type: ignore[arg-type]
    _no_spectrum(values["intensity"], f"{where}.intensity")
    if values["scale"] == 1.0:  # an RGB light's scale is folded into its intensity
        del values["scale"]
    return {"type": kind, **{k: list(v) if isinstance(v, tuple) else v for k, v in values.items()}}


def _dump(value: Any, indent: str = "") -> str:
    """JSON with objects indented and arrays of numbers kept on one line (meshes stay readable)."""
    inner = indent + "  "
    if isinstance(value, dict):
        if not value:
            return "{}"
        items = [f"{inner}{json.dumps(k)}: {_dump(v, inner)}" for k, v in value.items()]
        return "{\n" + ",\n".join(items) + "\n" + indent + "}"
    if isinstance(value, list) and value and not all(isinstance(v, (int, float)) for v in value):
        # Rows of a matrix or a mesh, lights, instances: one item per line.
        return "[\n" + ",\n".join(inner + _dump(v, inner) for v in value) + "\n" + indent + "]"
    return json.dumps(value, allow_nan=False, separators=(", ", ": "))
