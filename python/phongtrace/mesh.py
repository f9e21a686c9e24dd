"""Triangle meshes in object coordinates, and OBJ loading."""

from __future__ import annotations

import math
import os
import warnings

import numpy as np

from . import _core
from ._validate import array, number
from .material import Material


class Mesh:
    """An immutable triangle mesh: ``vertices`` (N, 3) floats, ``faces`` (M, 3) vertex indices,
    optional per-vertex ``normals`` (N, 3), texture coordinates ``uvs`` (N, 2) and linear RGB
    ``colors`` (N, 3).

    With normals, shading interpolates them with barycentrics and renormalises (smooth shading);
    without, it uses each triangle's geometric normal (flat shading). ``uvs`` place textures
    (:class:`Texture`; OBJ/OpenGL convention: u to the right, v up, (0, 0) the image's bottom-left
    corner); a position with several texture coordinates (a UV seam) is given as several vertices.
    ``colors`` multiply the material's diffuse coefficient, interpolated with the barycentrics.
    Arrays of any real dtype and memory layout are accepted and copied to float32 / int64 where
    needed. Faces of zero area are kept in the mesh but never hit.
    """

    __slots__ = ("_native", "_vertices", "_faces", "_normals", "_uvs", "_colors")

    def __init__(self, vertices: object, faces: object, normals: object | None = None, uvs: object | None = None,
                 colors: object | None = None) -> None:
        v = array("vertices", vertices, columns=3, kinds="fiu", dtype=np.float32)
        f = array("faces", faces, columns=3, kinds="iu", dtype=np.int64)
        # Unusable normals (zero, NaN) are allowed: shading falls back to the geometric normal there.
        n = _per_vertex("normals", normals, v, 3, finite=False)
        uv = _per_vertex("uvs", uvs, v, 2)
        c = _per_vertex("colors", colors, v, 3)
        if c is not None and np.any(c < 0):
            raise ValueError(f"colors must be linear RGB >= 0, got a minimum of {c.min():g}")
        self._native = _core.Mesh(v, f, n, uv, c)
        for a in (v, f, n, uv, c):
            if a is not None:
                a.setflags(write=False)
        self._vertices, self._faces, self._normals, self._uvs, self._colors = v, f, n, uv, c

    @property
    def vertices(self) -> np.ndarray:
        """(N, 3) float32 vertex positions (read-only)."""
        return self._vertices

    @property
    def faces(self) -> np.ndarray:
        """(M, 3) int64 vertex indices (read-only)."""
        return self._faces

    @property
    def normals(self) -> np.ndarray | None:
        """(N, 3) float32 vertex normals, or None for flat shading (read-only)."""
        return self._normals

    @property
    def uvs(self) -> np.ndarray | None:
        """(N, 2) float32 texture coordinates, or None (read-only)."""
        return self._uvs

    @property
    def colors(self) -> np.ndarray | None:
        """(N, 3) float32 linear RGB vertex colours, or None (read-only)."""
        return self._colors

    @property
    def triangle_count(self) -> int:
        """Number of triangles."""
        return len(self._faces)

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """The (min, max) corners of the vertices' bounding box, float64."""
        if not len(self._vertices):
            raise ValueError("bounds of an empty mesh (no vertices) are undefined")
        used = self._vertices[np.unique(self._faces)] if len(self._faces) else self._vertices
        return used.min(axis=0).astype(np.float64), used.max(axis=0).astype(np.float64)

    def with_smooth_normals(self, crease_deg: float | None = None) -> Mesh:
        """A copy with area-weighted vertex normals: each face adds its normal times its area.

        Without ``crease_deg`` every vertex gets the average over all faces at its position
        (vertices at the same position share one normal, so UV seams do not show), and the
        vertices and faces are unchanged.

        With ``crease_deg`` (degrees in [0, 180]), the normal at a face's corner averages only
        the faces at that position whose normals are within ``crease_deg`` of this face's (the
        angle itself counts as within), so edges sharper than the crease stay sharp. A vertex
        whose corners then get different normals is split: the copies keep its position bit
        for bit, and its uv and colour. A cube stays faceted at 30 (24 vertices), a finely
        tessellated sphere is smooth, and 180 gives the average without crease. Zero-area faces
        add nothing and take their position's full average.

        Cost: linear in the corners where all faces at a position are within half the crease of
        their mean normal; elsewhere, the sum over those positions of (faces there)^2 face
        pairs. A 1M-triangle UV sphere takes 1.3 s at 30 degrees (0.65 s without crease), a
        1M-triangle grid of random bumps, every position compared pair by pair, 4.9 s.
        """
        f = self._faces
        v = self._vertices.astype(np.float64)
        key = _position_keys(self._vertices)
        face_n = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
        # Area-weighted sum per position, in corner order: corner 0 of every face, then 1, then 2.
        corner_key = key[f.T.reshape(-1)]
        full = _sums(corner_key, np.tile(face_n, (3, 1)), int(key.max()) + 1 if len(key) else 0)
        if crease_deg is None:
            return Mesh(self._vertices, f, _unit(full[key]), self._uvs, self._colors)
        crease = number("crease_deg", crease_deg)
        if not 0 <= crease <= 180:
            raise ValueError(f"crease_deg must be in [0, 180] degrees, got {crease}")
        return self._creased(key, face_n, full, crease)

    def _creased(self, key: np.ndarray, face_n: np.ndarray, full: np.ndarray, crease: float) -> Mesh:
        """``with_smooth_normals(crease)`` given the position keys, the face normals (times twice
        the area) and their sums per position."""
        f = self._faces
        nv = len(self._vertices)
        corner_v = f.reshape(-1)  # corner c belongs to face c // 3
        corner_f = np.repeat(np.arange(len(f)), 3)
        corner_k = key[corner_v]
        unit_f = _unit(face_n)
        flat = ~np.any(unit_f, axis=1)  # zero-area faces: no direction to compare
        # Positions where every face is within crease/2 of the mean normal U: any two are then
        # within the crease of each other (angle(a, b) <= angle(a, U) + angle(U, b)), so every
        # corner there takes the full average. Only the other positions compare face pairs.
        slack = 1e-12  # "within" includes the crease angle itself, despite rounding in the dots
        mean = _unit(full)
        if crease >= 180:
            rough = np.zeros(len(full), bool)
        else:
            dots = np.einsum("ij,ij->i", unit_f[corner_f], mean[corner_k])
            near = (dots >= math.cos(math.radians(crease / 2)) - slack) | flat[corner_f]
            rough = np.bincount(corner_k[~near], minlength=len(full)) > 0
        normals = _unit(full[key]).astype(np.float32)
        faces = corner_v.copy()
        extra = np.zeros(0, np.int64)
        corners = np.flatnonzero(rough[corner_k])
        if len(corners):
            cos_t = math.cos(math.radians(crease)) - slack
            corners = corners[np.argsort(corner_k[corners], kind="stable")]
            sums = _pair_sums(corners, corner_f[corners], corner_k[corners], face_n, unit_f, flat, cos_t)
            n32 = _unit(sums).astype(np.float32)
            # One vertex per (vertex, normal) pair: the first pair of each vertex keeps its index,
            # the others become copies appended after the existing vertices.
            vertex = corner_v[corners]
            bits = n32.view(np.int32)
            vbits = nv.bit_length()  # the key's top bits are the vertex, so runs come vertex by vertex
            pair_key = (vertex.astype(np.uint64) << np.uint64(64 - vbits)) | (_hash(bits) >> np.uint64(vbits))
            order, start = _runs(pair_key, np.column_stack([vertex, bits]))
            v_sorted = vertex[order]
            heads = np.flatnonzero(start)
            keeps = np.r_[True, v_sorted[heads[1:]] != v_sorted[heads[:-1]]]
            head_v = v_sorted[heads]
            index = np.where(keeps, head_v, nv + np.cumsum(~keeps) - 1)
            faces[corners[order]] = index[np.cumsum(start) - 1]
            head_n = n32[order[heads]]
            normals[head_v[keeps]] = head_n[keeps]
            extra = head_v[~keeps]
            normals = np.concatenate([normals, head_n[~keeps]])

        def carried(a: np.ndarray | None) -> np.ndarray | None:
            return None if a is None else np.concatenate([a, a[extra]])

        return Mesh(carried(self._vertices), faces.reshape(-1, 3), normals, carried(self._uvs),
                    carried(self._colors))

    @classmethod
    def from_trimesh(cls, mesh: object, normals: bool = True) -> Mesh:
        """A Mesh from a ``trimesh.Trimesh`` or any object with ``vertices`` (N, 3) and ``faces``
        (M, 3) arrays (Open3D-style wrappers, a ``SimpleNamespace``...).

        Duck-typed, so trimesh is not needed. The object's ``vertex_normals`` (N, 3), when it has
        them and ``normals`` is true, give smooth shading; otherwise shading is flat. From
        ``visual`` (trimesh's), ``uv`` (N, 2) become the texture coordinates and
        ``vertex_colors`` (N, 3 or 4, 8-bit sRGB; alpha dropped) the linear vertex colours. The
        texture image itself is not read: pass it to :class:`Texture` and the material.
        """
        missing = [name for name in ("vertices", "faces") if not hasattr(mesh, name)]
        if missing:
            raise TypeError(
                f"mesh must have .vertices and .faces arrays (like trimesh.Trimesh), "
                f"{type(mesh).__name__} has no .{missing[0]}"
            )
        n = getattr(mesh, "vertex_normals", None) if normals else None
        visual = getattr(mesh, "visual", None)
        uv = getattr(visual, "uv", None)
        colors = None
        # trimesh's ColorVisuals always answers vertex_colors (a default grey): only take colours
        # the mesh was given (kind "vertex").
        if getattr(visual, "kind", "vertex") == "vertex" and getattr(visual, "vertex_colors", None) is not None:
            from .texture import srgb_to_linear

            codes = np.asarray(visual.vertex_colors)
            if codes.ndim != 2 or codes.shape[1] not in (3, 4) or codes.dtype != np.uint8:
                raise ValueError(f"mesh.visual.vertex_colors must be (N, 3) or (N, 4) uint8 sRGB, got "
                                 f"{codes.dtype} {codes.shape}")
            colors = srgb_to_linear(codes[:, :3])
        return cls(mesh.vertices, mesh.faces, n, uv, colors)

    def __reduce__(self) -> tuple:
        # The native handle does not pickle; the arrays do, and the constructor rebuilds it.
        return (Mesh, (self._vertices, self._faces, self._normals, self._uvs, self._colors))

    def __repr__(self) -> str:
        kind = "smooth" if self._normals is not None else "flat"
        extra = "".join(f", {name}" for name, a in (("uvs", self._uvs), ("colors", self._colors)) if a is not None)
        return f"Mesh({len(self._vertices)} vertices, {len(self._faces)} triangles, {kind}{extra})"



def _position_keys(vertices: np.ndarray) -> np.ndarray:
    """(N,) int64: vertices with equal positions share a key (0, 1, ...)."""
    if not len(vertices):
        return np.zeros(0, np.int64)
    bits = (vertices + np.float32(0)).view(np.int32)  # -0.0 + 0 is +0.0: equal values, equal bits
    order, start = _runs(_hash(bits), bits)
    key = np.empty(len(vertices), np.int64)
    key[order] = np.cumsum(start) - 1
    return key


def _hash(bits: np.ndarray) -> np.ndarray:
    """(n,) uint64 mix of the (n, c) int32 rows (a multiply and xor-shift per column, as splitmix64)."""
    h = np.zeros(len(bits), np.uint64)
    for column in bits.T:
        h = (h ^ column.astype(np.uint32).astype(np.uint64)) * np.uint64(0x9E3779B97F4A7C15)
        h ^= h >> np.uint64(31)
    return h


def _runs(key: np.ndarray, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """An ``order`` of the rows in which equal rows are adjacent, and ``start`` marking where each
    run of equal rows begins in it. Sorts the uint64 ``key`` (equal rows have equal keys); if two
    different rows share a key (a hash collision) it sorts the rows themselves, column 0 first
    (for 3M rows of a vertex and a normal: 0.4 s for the key's argsort, 2.9 s for the lexsort)."""
    order = np.argsort(key, kind="stable")
    k, r = key[order], rows[order]
    same = k[1:] == k[:-1]
    if np.any(same & np.any(r[1:] != r[:-1], axis=1)):
        order = np.lexsort(rows.T[::-1])
        r = rows[order]
        same = np.all(r[1:] == r[:-1], axis=1)
    return order, np.r_[True, ~same]


def _sums(key: np.ndarray, values: np.ndarray, count: int) -> np.ndarray:
    """(count, 3) float64: the rows of ``values`` summed per ``key``, in their order."""
    return np.stack([np.bincount(key, weights=values[:, i], minlength=count) for i in range(3)], axis=1)


def _unit(n: np.ndarray) -> np.ndarray:
    """Rows scaled to unit length; zero rows stay zero."""
    length = np.linalg.norm(n, axis=1, keepdims=True)
    return np.where(length > 0, n / np.where(length > 0, length, 1), 0.0)


#: Face pairs compared at once by ``_pair_sums``: about 130 MB of temporaries.
_PAIR_CHUNK = 1 << 20


def _pair_sums(corners: np.ndarray, face: np.ndarray, position: np.ndarray, face_n: np.ndarray,
               unit_f: np.ndarray, flat: np.ndarray, cos_t: float) -> np.ndarray:
    """(len(corners), 3): for each corner (sorted by position), the sum of ``face_n`` over the
    corners at its position whose face normal has a cosine >= ``cos_t`` with its own face's
    (zero-area faces pass every test), summed in corner order so that corners comparing equal
    to the same faces get bit-identical sums."""
    start = np.flatnonzero(np.r_[True, position[1:] != position[:-1]])
    count = np.diff(np.r_[start, len(position)])
    group = np.repeat(np.arange(len(start)), count)
    m = count[group]  # each corner is compared with the m corners at its position
    ends = np.cumsum(m)
    out = np.zeros((len(corners), 3))
    lo = 0
    while lo < len(corners):
        # Whole corners per chunk (at least one), so each corner's sum runs in one bincount.
        hi = max(int(np.searchsorted(ends, (ends[lo - 1] if lo else 0) + _PAIR_CHUNK, "right")), lo + 1)
        mi = m[lo:hi]
        i = np.repeat(np.arange(lo, hi), mi)
        offset = np.arange(len(i)) - np.repeat(np.cumsum(mi) - mi, mi)
        j = start[group[i]] + offset
        fi, fj = face[i], face[j]
        ok = np.einsum("ij,ij->i", unit_f[fi], unit_f[fj]) >= cos_t
        ok |= flat[fi] | flat[fj]
        out[lo:hi] = _sums(i[ok] - lo, face_n[fj[ok]], hi - lo)
        lo = hi
    return out


def _per_vertex(name: str, value: object | None, vertices: np.ndarray, columns: int, *,
                finite: bool = True) -> np.ndarray | None:
    """An optional (N, columns) float32 array with one row per vertex, finite unless told otherwise."""
    if value is None:
        return None
    a = array(name, value, columns=columns, kinds="fiu", dtype=np.float32)
    if len(a) != len(vertices):
        raise ValueError(f"{name} must have one row per vertex, shape ({len(vertices)}, {columns}), got {a.shape}")
    if finite and not np.all(np.isfinite(a)):
        bad = int(np.argwhere(~np.isfinite(a))[0][0])
        raise ValueError(f"{name} must be finite, row {bad} is {a[bad].tolist()}")
    return a


def load_obj(path: str | os.PathLike) -> list[tuple[Mesh, Material]]:
    """Loads every object of an OBJ file with its MTL material and textures.

    Returns one ``(Mesh, Material)`` per OBJ object (``o``/``g``; an object using several
    materials gives one pair per material). Polygons are triangulated. Each face corner's
    (position, ``vt``, ``vn``) triple is one vertex, so a position with several texture coordinates
    (a UV seam) becomes several vertices and the mesh stays per-vertex. ``vt u v`` are kept as
    written (OBJ/OpenGL convention: u to the right, v up, (0, 0) the image's bottom-left corner).
    ``v x y z r g b`` colours are taken as sRGB-encoded values in [0, 1] (as MeshLab, Blender and
    trimesh write them) and decoded to linear RGB with the exact sRGB curve; values outside
    [0, 1] are clamped, with one warning per file.

    ``Ka Kd Ks Ke Ns`` map to ambient, diffuse, specular, emissive and shininess; an object without
    a material gets ``Material()``. ``map_Ka map_Kd map_Ks map_Ke map_Ns`` become
    :class:`Texture` values of those fields, with the constant as the texture's ``scale`` (1 when the
    file gives none). Paths are relative to the MTL file; ``-s u v`` and ``-o u v`` give the
    texture's ``uv_scale`` and ``uv_offset``, ``-clamp on`` its ``wrap="clamp"``, and other options
    are ignored with a warning. Colour maps are decoded as sRGB; ``map_Ns`` as grey (Pillow mode
    "L", codes / 255, linear). Each image file is decoded once, however many materials use it
    (they share the decoded image through :meth:`Texture.with_options`). Other maps (``bump``,
    ``map_d``...) are not read.

    Warnings (``warnings.warn``), and the file still loads: a missing MTL file; a texture file that
    is missing or unreadable (naming the path and the material; that field keeps its constant); a
    material with textures on an object without ``vt`` (sampled at uv (0, 0)); MTL values the model
    cannot take, clamped (negative ``Ka Kd Ks Ke Ns`` -> 0, non-finite -> the default; one warning
    per file, material and field); MTL lines that cannot be read (dropped); faces that use a
    non-finite vertex position (skipped, counted per object; an object left without faces is
    dropped); normals, ``vt`` or colours given for only some vertices of an object (left out).

    Raises OSError when the file cannot be read and ValueError when it is malformed, naming the
    file and the line.
    """
    if not isinstance(path, (str, os.PathLike)):
        raise TypeError(f"path must be a str or os.PathLike, got {type(path).__name__}")
    shown = os.fspath(path)
    objects, problems = _core.load_obj(shown)
    for problem in problems:
        warnings.warn(problem, stacklevel=2)
    textures = _Textures(shown)
    materials: dict[str, tuple[Material, bool]] = {}
    result = []
    for obj in objects:
        name = obj["material_name"]
        if obj["material"] is None:
            material, textured = Material(), False
        else:
            if name not in materials:
                fields = dict(obj["material"])
                made = {m["slot"]: textures.get(m, name) for m in obj["maps"]}
                made = {slot: texture for slot, texture in made.items() if texture is not None}
                materials[name] = (Material(**{**fields, **made}), bool(made))
            material, textured = materials[name]
        if textured and obj["uvs"] is None:
            warnings.warn(f"{shown}: object {obj['name']!r} has no texture coordinates (vt); the textures of "
                          f"material {name!r} are sampled at uv (0, 0)", stacklevel=2)
        mesh = Mesh(obj["vertices"], obj["faces"], obj["normals"], obj["uvs"], obj["colors"])
        result.append((mesh, material))
    return result


class _Textures:
    """The textures of one OBJ file's materials: each image file decoded once (grey for shininess),
    then shared by every material that uses it through ``with_options``."""

    def __init__(self, obj: str) -> None:
        self._obj = obj
        self._decoded: dict[tuple[str, bool], object] = {}  # a Texture, or why it failed
        self._warned: set[tuple[str, str]] = set()

    def get(self, m: dict, material: str) -> object | None:
        """The Texture for map ``m`` of ``material``, or None (with a warning) if it cannot be made."""
        from .texture import Texture

        path = os.fspath(m["path"])
        grey = m["slot"] == "shininess"
        key = (path, grey)
        if key not in self._decoded:
            self._decoded[key] = self._decode(path, grey)
        base = self._decoded[key]
        if isinstance(base, Texture):
            scale = m["scale"]
            try:
                return base.with_options(wrap=m["wrap"], scale=scale[0] if len(set(scale)) == 1 else scale,
                                         uv_scale=m["uv_scale"], uv_offset=m["uv_offset"])
            except ValueError as exc:
                base = exc
        if (path, material) not in self._warned:
            self._warned.add((path, material))
            why = str(base).removeprefix("data: ")
            why = why if path in why else f"{path}: {why}"
            warnings.warn(f"{self._obj}: material {material!r}: {m['slot']} texture not loaded ({why}); using the "
                          f"constant {m['slot']}", stacklevel=4)
        return None

    @staticmethod
    def _decode(path: str, grey: bool) -> object:
        """A Texture of the file (one channel, linear codes / 255, when ``grey``), or the error."""
        from .texture import Texture

        try:
            if not grey:
                return Texture(path)
            texture = Texture(path, color_space="linear")
            if texture.channels == 1:
                return texture
            # An RGB shininess map: its grey value, as Pillow's mode "L" gives it (ITU-R 601 luma).
            from PIL import Image

            with Image.open(path) as img:
                return Texture(np.asarray(img.convert("L")), color_space="linear")
        except (OSError, ValueError) as exc:
            return exc
