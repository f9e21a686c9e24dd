"""A slow, independent float64 NumPy renderer for tiny scenes (the idea of tiktoken's
``_educational.py``): the same conventions and equation as the README, written from the
README and not from the Rust code. Möller-Trumbore against every triangle, no BVH."""

from __future__ import annotations

import numpy as np

import phongtrace as pt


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


def shade_point(material: pt.Material, lights, x, n, view):
    """The README equation at points x (P, 3) with unit normals n and unit view vectors."""
    ke, ka, kd, ks = (np.array(getattr(material, k)) for k in ("emissive", "ambient", "diffuse", "specular"))
    ns = material.shininess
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
        spec = np.maximum(spec, 0) ** ns
        term = kd * np.maximum(ndl, 0)[:, None] + ks * spec[:, None]
        lit = (ndl > 0) * factor
        color += lit[:, None] * np.array(light.intensity) * term
    return color


def render(scene: pt.Scene, camera: pt.Camera, exact: bool = False):
    """Reference outputs: color, depth, normal, instance_id, primitive_id, and the edge margin.
    ``exact``: float64 world geometry (see ``world_triangles``)."""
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
    normal = np.zeros((len(dirs), 3))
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
        color[sel] = shade_point(material, scene.lights, x, n, view)
        normal[sel] = n
    margin = np.where(hit, edge_margin(u, v), np.inf)
    return {
        "color": color.reshape(h, w, 3),
        "depth": depth.reshape(h, w),
        "normal": normal.reshape(h, w, 3),
        "instance_id": inst.reshape(h, w),
        "primitive_id": prim.reshape(h, w),
        "margin": margin.reshape(h, w),
    }
