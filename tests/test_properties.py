"""Property-based tests over random scenes, cameras, lights and materials, extreme values included:
every output finite, 0 <= color <= the analytic bound, unit normals on hits, depth > 0 or inf."""

from __future__ import annotations

import numpy as np
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

import phongtrace as pt
from conftest import icosphere

F32_MAX = float(np.finfo(np.float32).max)
SPHERE = icosphere(1)

coord = st.floats(-10, 10, allow_nan=False, width=32)
vec = st.tuples(coord, coord, coord)
extreme = st.one_of(st.floats(0, 10), st.sampled_from([0.0, 1e-30, 1e-12, 1e6, 1e30]))
rgb = st.tuples(extreme, extreme, extreme)
unit_interval = st.floats(0, 1)
nonzero_vec = vec.filter(lambda v: np.linalg.norm(v) > 1e-3)


@st.composite
def materials(draw):
    return pt.Material(
        emissive=draw(st.tuples(unit_interval, unit_interval, unit_interval)),
        ambient=draw(st.tuples(unit_interval, unit_interval, unit_interval)),
        diffuse=draw(st.tuples(unit_interval, unit_interval, unit_interval)),
        specular=draw(st.tuples(unit_interval, unit_interval, unit_interval)),
        shininess=draw(st.one_of(st.floats(0, 200), st.sampled_from([0.0, 1.0, 1e4]))),
        specular_model=draw(st.sampled_from(["blinn", "phong"])),
        reflectivity=draw(st.one_of(st.just(0.0), st.tuples(unit_interval, unit_interval, unit_interval))),
    )


attenuation = st.one_of(
    st.tuples(st.floats(0, 2), st.floats(0, 2), st.floats(0, 2)),
    st.sampled_from([(0.0, 0.0, 0.0), (1.0, 0.0, 0.0), (0.0, 0.0, 1.0), (1e-30, 0.0, 0.0)]),
)


@st.composite
def lights(draw):
    kind = draw(st.sampled_from(["ambient", "directional", "point", "spot"]))
    intensity = draw(rgb)
    if kind == "ambient":
        return pt.AmbientLight(intensity)
    shadows = draw(st.booleans())
    if kind == "directional":
        return pt.DirectionalLight(draw(nonzero_vec), intensity, cast_shadows=shadows)
    if kind == "point":
        return pt.PointLight(draw(vec), intensity, draw(attenuation), cast_shadows=shadows)
    return pt.SpotLight(draw(vec), draw(nonzero_vec), intensity, cutoff=draw(st.floats(0, 180)),
                        exponent=draw(st.one_of(st.floats(0, 100), st.just(0.0))), attenuation=draw(attenuation),
                        cast_shadows=shadows)


@st.composite
def transforms(draw):
    a = np.array(draw(st.lists(st.floats(-3, 3), min_size=9, max_size=9))).reshape(3, 3)
    assume(abs(np.linalg.det(a)) > 1e-2 * max(np.abs(a).max(), 1e-300) ** 3)
    m = np.eye(4)
    m[:3, :3] = a
    m[:3, 3] = draw(vec)
    scale = draw(st.sampled_from([1.0, 1.0, 1e-4, 1e4]))
    shift = draw(st.sampled_from([0.0, 0.0, 1e5]))
    place = np.diag([scale, scale, scale, 1.0])
    place[:3, 3] = shift
    return place @ m, scale, shift


@st.composite
def scenes(draw):
    scene = pt.Scene(bvh=draw(st.sampled_from(["fastest", "fast", "slow"])))
    scene.background = draw(st.tuples(unit_interval, unit_interval, unit_interval))
    m, scale, shift = draw(transforms())
    scene.add_mesh(SPHERE, draw(materials()), transform=m)
    tri = np.array(draw(st.lists(vec, min_size=3, max_size=3)), dtype=np.float64)
    scene.add_mesh(pt.Mesh(tri * scale + shift, [[0, 1, 2]]), draw(materials()))
    for light in draw(st.lists(lights(), min_size=0, max_size=4)):
        if hasattr(light, "position"):
            light = type(light)(**{**light.__dict__, "position": np.array(light.position) * scale + shift})
        scene.add_light(light)
    eye = np.array(draw(nonzero_vec)) * 2
    try:
        camera = pt.Camera(eye=eye * scale + shift, target=(m[:3, 3]), up=draw(nonzero_vec),
                           fov=draw(st.floats(1, 179)), width=draw(st.integers(1, 12)), height=draw(st.integers(1, 9)))
    except ValueError:  # up parallel to the view, or eye on the target: not a valid camera
        assume(False)
    return scene, camera, draw(st.integers(0, 3))


@np.errstate(over="ignore", invalid="ignore", divide="ignore")  # inf * 0 cases are masked by np.where
def global_bound(scene: pt.Scene) -> float:
    """The largest local colour any point can have: fatten <= 1/a (inf when a = 0)."""
    ia = sum((np.array(li.intensity) for li in scene.lights if isinstance(li, pt.AmbientLight)), np.zeros(3))
    worst = float(np.max(scene.background))
    for _, mat, _ in scene.instances:
        b = np.array(mat.emissive) + np.array(mat.ambient) * ia
        for li in scene.lights:
            if isinstance(li, pt.AmbientLight):
                continue
            fmax = 1.0 if isinstance(li, pt.DirectionalLight) else (
                np.inf if li.attenuation[0] == 0 else 1 / li.attenuation[0])
            term = np.array(li.intensity) * (np.array(mat.diffuse) + np.array(mat.specular))
            b = b + np.where(term == 0, 0.0, fmax * term)  # a light that adds nothing bounds nothing
        worst = max(worst, float(np.max(b)))
    return min(worst, F32_MAX)


@np.errstate(over="ignore", invalid="ignore", divide="ignore")
def bound(scene: pt.Scene, camera: pt.Camera, depth: np.ndarray, instance: np.ndarray, max_depth: int) -> np.ndarray:
    """ke + ka Ia + sum_i I_i fatten_i (kd + ks) per pixel, in float64 (fspot <= 1, lobes <= 1);
    for a mirror, (1 - kr) of that plus kr of the largest colour anything it reflects can have."""
    d = camera.ray_directions()
    x = np.array(camera.eye) + np.where(np.isfinite(depth), depth, 0)[..., None] * d
    out = np.zeros(depth.shape + (3,))
    ia = sum((np.array(li.intensity) for li in scene.lights if isinstance(li, pt.AmbientLight)), np.zeros(3))
    for iid, (_, mat, _) in enumerate(scene.instances):
        sel = instance == iid
        b = np.array(mat.emissive) + np.array(mat.ambient) * ia
        b = np.broadcast_to(b, out.shape).copy()
        kdks = np.array(mat.diffuse) + np.array(mat.specular)
        for li in scene.lights:
            if isinstance(li, pt.AmbientLight):
                continue
            if isinstance(li, pt.DirectionalLight):
                fatten = np.ones(depth.shape)
            else:
                r = np.linalg.norm(np.array(li.position) - x, axis=-1)
                # The hit point is known to float32 precision: take the nearest r it allows.
                r = np.maximum(r - 1e-5 * (np.abs(x).max(axis=-1) + np.abs(li.position).max() + 1), 0)
                a, bb, c = li.attenuation
                denom = a + bb * r + c * r * r
                with np.errstate(over="ignore", divide="ignore"):
                    inverse = 1 / np.where(denom > 0, denom, 1)
                # Where the nearest r allowed is 0 the renderer's r may still be tiny but positive,
                # so fatten is unbounded there (it saturates at the largest float32).
                fatten = np.where(denom > 0, inverse, np.inf) if (a, bb, c) != (0, 0, 0) else np.ones(depth.shape)
            intensity = np.array(li.intensity)
            with np.errstate(over="ignore", invalid="ignore"):
                scaled = np.where(intensity == 0, 0.0, fatten[..., None] * intensity)  # 0 * inf is 0 here
            b += np.minimum(scaled, F32_MAX) * kdks
        kr = np.array(mat.reflectivity)
        if max_depth > 0 and kr.max() > 0:
            b = (1 - kr) * b + kr * global_bound(scene)
        out[sel] = b[sel]
    return np.minimum(out, F32_MAX)


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(scenes())
def test_outputs_are_finite_bounded_and_unit(sc):
    scene, camera, max_depth = sc
    f = pt.render(scene, camera, outputs=["color", "depth", "normal", "instance_id", "primitive_id"],
                  max_depth=max_depth)
    assert np.all(np.isfinite(f.color)) and np.all(f.color >= 0)
    hit = f.instance_id >= 0
    assert np.all((f.depth > 0) | np.isinf(f.depth))
    assert np.all(np.isinf(f.depth[~hit])) and np.all(np.isfinite(f.depth[hit]))
    np.testing.assert_allclose(np.linalg.norm(f.normal[hit], axis=-1), 1.0, rtol=1e-5)
    assert np.all(f.normal[~hit] == 0)
    upper = bound(scene, camera, f.depth.astype(np.float64), f.instance_id, max_depth)
    over = f.color[hit] > upper[hit] * (1 + 1e-4) + 1e-6
    assert not np.any(over), (f.color[hit][over.any(-1)], upper[hit][over.any(-1)])
    np.testing.assert_array_equal(f.color[~hit], np.broadcast_to(np.float32(scene.background), f.color[~hit].shape))
