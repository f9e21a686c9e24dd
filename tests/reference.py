"""A slow, independent float64 NumPy renderer for tiny scenes (the idea of tiktoken's
``_educational.py``): the same conventions and equation as the README, written from the
README and not from the Rust code. Möller-Trumbore against every triangle, no BVH."""

from __future__ import annotations

import numpy as np
import texture_reference

import phongtrace as pt

#: The coefficients a texture may replace, in the order the renderer resolves them.
_SLOTS = ("emissive", "ambient", "diffuse", "specular", "shininess")


def world_triangles(scene: pt.Scene, exact: bool = False):
    """Per-instance world-space triangles (T, 3, 3), vertex normals (T, 3, 3) or None, ids.
    ``exact`` keeps the float64 world vertices (the ``precision="f64"`` renderer's geometry)."""
    out = []
    for iid, (mesh, material, m) in enumerate(scene.instances):
        v = mesh.vertices.astype(np.float64) @ m[:3, :3].T + m[:3, 3]
        if not exact:
            # World vertices rounded to float32 as the fast renderer does, so geometry matches.
            v = v.astype(np.float32).astype(np.float64)
        f = mesh.faces
        normals = None
        if mesh.normals is not None:
            n = mesh.normals.astype(np.float64) @ np.linalg.inv(m[:3, :3])  # rows: (A^-T n)^T
            length = np.linalg.norm(n, axis=1, keepdims=True)
            n = np.where(length > 0, n / np.where(length > 0, length, 1), 0)
            normals = n[f]
        out.append((iid, v[f], normals, material))
    return out


def intersect(origin, dirs, tris):
    """Closest hit of every ray (P, 3) against triangles (T, 3, 3): t, u, v, index (or -1)."""
    p = len(dirs)
    best_t = np.full(p, np.inf)
    best_u = np.zeros(p)
    best_v = np.zeros(p)
    best_i = np.full(p, -1)
    for i, (a, b, c) in enumerate(tris):
        e1, e2 = b - a, c - a
        if np.linalg.norm(np.cross(e1, e2)) == 0:
            continue
        pv = np.cross(dirs, e2)
        det = pv @ e1
        ok = np.abs(det) > 1e-300
        inv = np.where(ok, 1 / np.where(ok, det, 1), 0)
        tv = origin - a
        u = (pv @ tv) * inv
        qv = np.cross(tv, e1)
        v = (qv @ dirs.T).T * inv if qv.ndim == 2 else (dirs @ qv) * inv
        t = (qv @ e2) * inv
        hit = ok & (u >= 0) & (v >= 0) & (u + v <= 1) & (t > 0) & (t < best_t)
        best_t = np.where(hit, t, best_t)
        best_u = np.where(hit, u, best_u)
        best_v = np.where(hit, v, best_v)
        best_i = np.where(hit, i, best_i)
    return best_t, best_u, best_v, best_i


def edge_margin(u, v):
    """Smallest barycentric coordinate: how close a hit is to its triangle's boundary."""
    return np.minimum(np.minimum(u, v), 1 - u - v)


def footprint(uvs, tri, dirs, width):
    """log2 of a ray cone's width in uv units at hits on faces with texture coordinates uvs
    (P, 3, 2) and world vertices tri (P, 3, 3), for unit ray directions dirs and cone widths
    width (P,): 0.5 log2(uv area / world area) + log2(width) - log2|N_g . d| (Akenine-Moller et
    al., Ray Tracing Gems ch. 20)."""
    e1, e2 = uvs[:, 1] - uvs[:, 0], uvs[:, 2] - uvs[:, 0]
    t_a = np.abs(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0])
    cross = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    p_a = np.linalg.norm(cross, axis=1)
    cos = np.abs(np.sum(cross * dirs, axis=1)) / p_a
    with np.errstate(divide="ignore"):
        return 0.5 * np.log2(t_a / p_a) + np.log2(width) - np.log2(cos)


def coefficients(material: pt.Material, mesh: pt.Mesh, faces, uu, vv, lod):
    """The material's (ke, ka, kd, ks, ns) at hits on ``faces`` of ``mesh`` with barycentrics
    (uu, vv) (P, 1) and footprints lod (P,): textures at the interpolated uv (at (0, 0) without
    uvs), vertex colours times kd; constants broadcast to (P, 3) and ns to (P,)."""
    p = len(faces)
    bary = [1 - uu - vv, uu, vv]
    f = mesh.faces[faces]

    def interpolate(per_vertex):
        values = per_vertex.astype(np.float64)[f]
        return sum(w * values[:, i] for i, w in enumerate(bary))

    uv = np.zeros((p, 2)) if mesh.uvs is None else interpolate(mesh.uvs)
    out = []
    for name in _SLOTS:
        value = getattr(material, name)
        if isinstance(value, pt.Texture):
            texels = value._image.level(0).astype(np.float64)
            got = texture_reference.sample(texels, uv, wrap=value.wrap, filter=value.filter, footprint=lod,
                                           scale=value.scale, uv_scale=value.uv_scale, uv_offset=value.uv_offset)
            out.append(got[:, 0] if name == "shininess" else got)
        elif name == "shininess":
            out.append(np.full(p, float(value)))
        else:
            out.append(np.broadcast_to(np.array(value, dtype=np.float64), (p, 3)).copy())
    if mesh.colors is not None:
        out[2] = out[2] * interpolate(mesh.colors)
    return out


def uv_at(mesh: pt.Mesh, faces, uu, vv):
    """Interpolated texture coordinates (P, 2), NaN for a mesh without them."""
    if mesh.uvs is None:
        return np.full((len(faces), 2), np.nan)
    t = mesh.uvs.astype(np.float64)[mesh.faces[faces]]
    return (1 - uu - vv) * t[:, 0] + uu * t[:, 1] + vv * t[:, 2]


def shade_point(material: pt.Material, lights, x, n, view, varied=None):
    """The README equation at points x (P, 3) with unit normals n and unit view vectors;
    ``varied`` gives per-point (ke, ka, kd, ks, ns) (``coefficients``) in place of the material's."""
    if varied is None:
        ke, ka, kd, ks = (np.array(getattr(material, k)) for k in ("emissive", "ambient", "diffuse", "specular"))
        ns = material.shininess
    else:
        ke, ka, kd, ks, ns = varied
        ns = ns[:, None] if np.ndim(ns) else ns
    ia = sum((np.array(light.intensity) for light in lights if isinstance(light, pt.AmbientLight)), np.zeros(3))
    color = np.broadcast_to(ke + ka * ia, x.shape).copy()
    for light in lights:
        if isinstance(light, pt.AmbientLight):
            continue
        if isinstance(light, pt.DirectionalLight):
            d = np.array(light.direction)
            L = np.broadcast_to(-d / np.linalg.norm(d), x.shape)
            factor = np.ones(len(x))
        else:
            delta = np.array(light.position) - x
            r = np.linalg.norm(delta, axis=1)
            L = delta / r[:, None]
            a, b, c = light.attenuation
            denom = a + b * r + c * r * r
            factor = 1 / denom if (a, b, c) != (0, 0, 0) else np.ones(len(x))
            if isinstance(light, pt.SpotLight):
                s = np.array(light.direction) / np.linalg.norm(light.direction)
                cos = -(L @ s)
                inside = cos >= np.cos(np.radians(light.cutoff))
                factor = np.where(inside, factor * np.maximum(cos, 0) ** light.exponent, 0)
        ndl = np.sum(n * L, axis=1)
        if material.specular_model == "blinn":
            h = L + view
            h /= np.linalg.norm(h, axis=1, keepdims=True)
            spec = np.sum(n * h, axis=1)
        else:
            r_ = 2 * ndl[:, None] * n - L
            spec = np.sum(r_ * view, axis=1)
        spec = np.maximum(spec, 0)[:, None] ** ns
        term = kd * np.maximum(ndl, 0)[:, None] + ks * spec
        lit = (ndl > 0) * factor
        color += lit[:, None] * np.array(light.intensity) * term
    return color


def render(scene: pt.Scene, camera: pt.Camera, exact: bool = False, spp: int = 1):
    """Reference outputs: color, depth, normal, uv, albedo, instance_id, primitive_id, and the
    edge margin, from pixel-centre rays. ``exact``: float64 world geometry (see
    ``world_triangles``); ``spp`` only narrows the ray cones of trilinear filtering (each
    sample's cone is the pixel's over sqrt(spp), as in the renderer)."""
    h, w = camera.height, camera.width
    dirs = camera.ray_directions().reshape(-1, 3)
    eye = np.array(camera.eye)
    insts = world_triangles(scene, exact)
    all_tris = np.concatenate([t for _, t, _, _ in insts])
    owner = np.concatenate([np.full(len(t), iid) for iid, t, _, _ in insts])
    first = np.concatenate([np.arange(len(t)) for _, t, _, _ in insts])
    t, u, v, idx = intersect(eye, dirs, all_tris)
    hit = idx >= 0
    color = np.broadcast_to(np.array(scene.background), (len(dirs), 3)).copy()
    albedo = color.copy()
    uv = np.full((len(dirs), 2), np.nan)
    normal = np.zeros((len(dirs), 3))
    # A pixel's angle at the image centre: its ray cone's spread.
    spread = 2 * np.tan(np.radians(camera.fov) / 2) / h / np.sqrt(spp)
    depth = np.where(hit, t, np.inf)
    inst = np.where(hit, owner[idx], -1)
    prim = np.where(hit, first[idx], -1)
    for iid, tris, normals, material in insts:
        sel = np.nonzero(hit & (inst == iid))[0]
        if len(sel) == 0:
            continue
        k = prim[sel]
        tri = tris[k]
        uu, vv = u[sel][:, None], v[sel][:, None]
        x = (1 - uu - vv) * tri[:, 0] + uu * tri[:, 1] + vv * tri[:, 2]
        view = -dirs[sel]
        ng = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
        ng /= np.linalg.norm(ng, axis=1, keepdims=True)
        ng = np.where(np.sum(ng * view, axis=1, keepdims=True) < 0, -ng, ng)
        if normals is None:
            n = ng
        else:
            nv = normals[k]
            n = (1 - uu - vv) * nv[:, 0] + uu * nv[:, 1] + vv * nv[:, 2]
            n /= np.linalg.norm(n, axis=1, keepdims=True)
            # Into the (viewer-facing) geometric normal's hemisphere; where it still faces away
            # from the viewer, the geometric normal (README, "Normals").
            n = np.where(np.sum(n * ng, axis=1, keepdims=True) < 0, -n, n)
            n = np.where(np.sum(n * view, axis=1, keepdims=True) > 0, n, ng)
        mesh = scene.instances[iid][0]
        lod = np.full(len(sel), -np.inf)
        if mesh.uvs is not None:
            uvs = mesh.uvs.astype(np.float64)[mesh.faces[k]]
            lod = footprint(uvs, tri, dirs[sel], spread * t[sel])
        varied = coefficients(material, mesh, k, uu, vv, lod)
        color[sel] = shade_point(material, scene.lights, x, n, view, varied)
        albedo[sel] = varied[2]
        uv[sel] = uv_at(mesh, k, uu, vv)
        normal[sel] = n
    margin = np.where(hit, edge_margin(u, v), np.inf)
    return {
        "color": color.reshape(h, w, 3),
        "depth": depth.reshape(h, w),
        "normal": normal.reshape(h, w, 3),
        "uv": uv.reshape(h, w, 2),
        "albedo": albedo.reshape(h, w, 3),
        "instance_id": inst.reshape(h, w),
        "primitive_id": prim.reshape(h, w),
        "margin": margin.reshape(h, w),
    }
