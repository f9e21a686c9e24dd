"""The scene: mesh instances with materials and transforms, lights, and a background."""

from __future__ import annotations

import contextlib
import threading
from collections.abc import Iterator

import numpy as np

from . import _core
from ._validate import FLOAT32_MAX, float_array, integer, rgb
from .light import Light
from .material import Material
from .mesh import Mesh

#: BVH build presets, fastest build first; they change build and trace time, never the image.
BVH_PRESETS = ("fastest", "very_fast", "fast", "medium", "slow", "very_slow")


def _transform(value: object) -> np.ndarray:
    if value is None:
        return np.eye(4)
    m = float_array("transform", value)
    if m.shape != (4, 4):
        raise ValueError(f"transform must have shape (4, 4), got {m.shape}")
    if not np.all(np.isfinite(m)):
        raise ValueError("transform must be finite, got NaN or inf entries")
    if np.abs(m).max() > FLOAT32_MAX:
        raise ValueError(f"transform entries must be at most {FLOAT32_MAX:.4g} in magnitude, got {np.abs(m).max():g}")
    if not np.array_equal(m[3], [0, 0, 0, 1]):
        raise ValueError(f"transform must be affine with last row [0, 0, 0, 1], got {m[3].tolist()}")
    return m


class Scene:
    """Meshes placed in the world, lights and a background colour.

    The BVH is built on the first render and reused until meshes are added; lights, materials,
    the background and the camera can change freely without a rebuild.

    Any number of threads may render one scene at once (the GIL is released while rendering),
    each getting the image a render alone gives. A render reads the lights, materials and
    background as they are when it starts; :meth:`add_mesh` called while renders of the scene
    run waits until they have finished (renders asked for meanwhile start after it), and raises
    RuntimeError if called from inside one of them (a ``progress`` callback), which would wait
    for itself.
    """

    def __init__(self, bvh: str = "fast") -> None:
        self.bvh = bvh
        self._native = _core.Scene()
        self._meshes: list[Mesh] = []
        self._materials: list[Material] = []
        self._transforms: list[np.ndarray] = []
        self.lights: list = []
        self._background = (0.0, 0.0, 0.0)
        self._init_guard()

    def _init_guard(self) -> None:
        # Renders running, per thread id, and meshes waiting to be added (they go first).
        self._changes = threading.Condition()
        self._renders: dict[int, int] = {}
        self._waiting = 0

    @contextlib.contextmanager
    def _rendering(self) -> Iterator[None]:
        """Counts a render of this scene as running for the ``with`` block (see the class doc)."""
        me = threading.get_ident()
        with self._changes:
            # A nested render (from a progress callback) must not wait for a mesh that waits for it.
            self._changes.wait_for(lambda: not self._waiting or me in self._renders)
            self._renders[me] = self._renders.get(me, 0) + 1
        try:
            yield
        finally:
            with self._changes:
                self._renders[me] -= 1
                if not self._renders[me]:
                    del self._renders[me]
                self._changes.notify_all()

    @property
    def bvh(self) -> str:
        """The BVH build preset (see :data:`BVH_PRESETS`); changing it rebuilds on the next render."""
        return self._bvh

    @bvh.setter
    def bvh(self, value: str) -> None:
        if not isinstance(value, str):
            raise TypeError(f"bvh must be a str, one of {BVH_PRESETS}, got {type(value).__name__}")
        if value not in BVH_PRESETS:
            raise ValueError(f"bvh must be one of {BVH_PRESETS}, got {value!r}")
        self._bvh = value

    @property
    def background(self) -> tuple[float, float, float]:
        """RGB of pixels whose ray hits nothing."""
        return self._background

    @background.setter
    def background(self, value: object) -> None:
        self._background = rgb("background", value, nonnegative=False)

    @classmethod
    def from_trimesh(cls, trimesh_scene_or_mesh: object) -> Scene:
        """A scene of the triangle geometry of a ``trimesh.Scene`` (or one ``trimesh.Trimesh``).

        Every scene-graph node with geometry becomes an instance with the node's world transform,
        in ``graph.nodes_geometry`` order; a geometry used by several nodes is one :class:`Mesh`
        (stored once). Meshes go through :meth:`Mesh.from_trimesh` (uvs, vertex colours; vertex
        normals only when the file or the caller gave them, else flat shading). Materials:
        ``SimpleMaterial`` ambient, diffuse, specular and glossiness (shininess), its image as a
        diffuse :class:`Texture` times the diffuse colour; ``PBRMaterial`` base colour (factor
        times ``baseColorTexture``) as diffuse and 0.1 x it as ambient, and its emissive factor
        and texture; metallic, roughness and other maps are not read. 8-bit colour codes are
        ``code / 255``; images are sRGB. A geometry without a material gets ``Material()``.

        Points and paths are skipped with a warning naming them; ValueError if nothing is left.
        The scene has no lights (trimesh's are not read): add some, or
        ``pt.add_default_rig(scene, camera)``; :func:`phongtrace.load` adds that rig.
        """
        # loading builds on Scene (and defaults, which imports this module): imported when called.
        from .loading import add_trimesh

        scene = cls()
        add_trimesh(scene, trimesh_scene_or_mesh, "trimesh_scene_or_mesh")
        return scene

    def add_mesh(self, mesh: Mesh, material: Material | None = None, transform: object = None) -> int:
        """Places ``mesh`` in the world by the 4x4 affine ``transform`` (object -> world, acting
        on column vectors); returns the instance id reported in ``frame.instance_id``."""
        if not isinstance(mesh, Mesh):
            raise TypeError(f"mesh must be a phongtrace.Mesh, got {type(mesh).__name__}")
        if material is None:
            material = Material()
        if not isinstance(material, Material):
            raise TypeError(f"material must be a phongtrace.Material, got {type(material).__name__}")
        m = _transform(transform)
        with self._changes:
            if threading.get_ident() in self._renders:
                raise RuntimeError("add_mesh cannot be called while this thread renders the scene (from a progress "
                                   "callback): it waits for the scene's renders to finish, so it would wait for itself")
            self._waiting += 1
            try:
                self._changes.wait_for(lambda: not self._renders)
            finally:
                self._waiting -= 1
                self._changes.notify_all()
            iid = self._native.add_instance(mesh._native, m.tolist())
            self._meshes.append(mesh)
            self._materials.append(material)
            self._transforms.append(m)
        return iid

    def add_light(self, light: object) -> int:
        """Adds a light; returns its index in ``scene.lights``."""
        if not isinstance(light, Light):
            raise TypeError(f"light must be one of {[c.__name__ for c in Light]}, got {type(light).__name__}")
        self.lights.append(light)
        return len(self.lights) - 1

    def set_material(self, instance_id: int, material: Material) -> None:
        """Replaces the material of one instance (no BVH rebuild)."""
        if not isinstance(material, Material):
            raise TypeError(f"material must be a phongtrace.Material, got {type(material).__name__}")
        count = len(self._materials)
        index = integer("instance_id", instance_id, minimum=0)
        if index >= count:
            raise ValueError(f"instance_id must be an id add_mesh returned (0..{count - 1}), got {index}")
        self._materials[index] = material

    @property
    def instances(self) -> list[tuple[Mesh, Material, np.ndarray]]:
        """``(mesh, material, transform)`` per instance id."""
        return list(zip(self._meshes, self._materials, [t.copy() for t in self._transforms]))

    @property
    def triangle_count(self) -> int:
        """Triangles over all instances."""
        return sum(m.triangle_count for m in self._meshes)

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """World-space (min, max) of every instance's transformed bounding box."""
        if not self._meshes:
            raise ValueError("the scene has no meshes")
        corners = []
        for mesh, t in zip(self._meshes, self._transforms):
            lo, hi = mesh.bounds()
            box = np.array([[x, y, z, 1.0] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
            corners.append((box @ t.T)[:, :3])
        pts = np.concatenate(corners)
        return pts.min(axis=0), pts.max(axis=0)

    def __getstate__(self) -> dict:
        # The native handle (and its BVH) does not pickle: keep the Python-side description and
        # rebuild the native instances from it; the BVH is then built lazily on the first render.
        # The render bookkeeping (a lock) stays behind too.
        skip = ("_native", "_changes", "_renders", "_waiting")
        return {k: v for k, v in self.__dict__.items() if k not in skip}

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self._init_guard()
        self._native = _core.Scene()
        for mesh, transform in zip(self._meshes, self._transforms):
            self._native.add_instance(mesh._native, transform.tolist())

    def __repr__(self) -> str:
        return (
            f"Scene({len(self._meshes)} instances, {self.triangle_count} triangles, "
            f"{len(self.lights)} lights, bvh={self.bvh!r})"
        )
