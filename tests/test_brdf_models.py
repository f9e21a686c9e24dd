"""The lobes beyond Blinn-Phong (Oren-Nayar, Gooch, GGX): closed forms, Mitsuba 3's GGX, limits,
errors, and the renderer adding exactly ``brdf * (N.L) * I``."""

from __future__ import annotations

import numpy as np
import pytest

import phongtrace as pt


def _directions(n: int, seed: int, min_z: float = 0.02) -> np.ndarray:
    """``n`` random unit directions in the upper hemisphere (z >= min_z)."""
    rng = np.random.default_rng(seed)
    d = rng.normal(size=(4 * n, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    d[:, 2] = np.abs(d[:, 2])
    d = d[d[:, 2] >= min_z][:n]
    assert len(d) == n
    return d


def _ggx_reference(wi: np.ndarray, wo: np.ndarray, alpha: float, f0: float) -> np.ndarray:
    """``F D G / (4 cos_i cos_o)`` written from the formulas (Walter et al. 2007), in f64."""
    h = wi + wo
    h /= np.linalg.norm(h, axis=1, keepdims=True)
    a2 = alpha * alpha
    nh = h[:, 2]
    d = a2 / (np.pi * (nh * nh * (a2 - 1) + 1) ** 2)

    def g1(v: np.ndarray) -> np.ndarray:
        c = v[:, 2]
        tan2 = (1 - c * c) / (c * c)
        return 2 / (1 + np.sqrt(1 + a2 * tan2))

    f = f0 + (1 - f0) * (1 - np.sum(wi * h, axis=1)) ** 5
    return f * d * g1(wi) * g1(wo) / (4 * wi[:, 2] * wo[:, 2])


@pytest.mark.parametrize("alpha", [0.05, 0.2, 0.5, 1.0])
def test_ggx_equals_its_formula(alpha):
    # Directions the core reads in f32: the reference takes the same rounded ones.
    wi, wo = (_directions(400, s).astype(np.float32).astype(np.float64) for s in (1, 2))
    m = pt.Material(ambient=0, diffuse=0, specular=0.04, specular_model="ggx", roughness=alpha)
    got = pt.brdf(m, wi, wo)[:, 0]
    want = _ggx_reference(wi, wo, alpha, 0.04)
    np.testing.assert_allclose(got, want, rtol=2e-5, atol=0)


@pytest.mark.parametrize("alpha", [0.1, 0.3, 0.6, 1.0])
def test_ggx_equals_mitsuba_roughconductor(alpha):
    """Mitsuba 3's ``roughconductor`` (material "none": F = 1, so ks = 1 here) on a grid of
    directions; its ``eval`` includes the cosine toward the light."""
    import mitsuba as mi  # the test extra installs it (scalar variants need no LLVM)

    mi.set_variant("scalar_rgb")
    bsdf = mi.load_dict({"type": "roughconductor", "material": "none", "distribution": "ggx", "alpha": alpha})
    ctx = mi.BSDFContext()
    thetas = np.radians([5.0, 20.0, 40.0, 60.0, 75.0, 85.0])
    phis = np.radians([0.0, 45.0, 100.0, 180.0, 270.0])
    rows = []
    for ti in thetas:
        for to in thetas:
            for phi in phis:
                wi = np.array([np.sin(ti), 0.0, np.cos(ti)])
                wo = np.array([np.sin(to) * np.cos(phi), np.sin(to) * np.sin(phi), np.cos(to)])
                rows.append((wi, wo))
    wi = np.array([r[0] for r in rows])
    wo = np.array([r[1] for r in rows])
    ours = pt.brdf(pt.Material(ambient=0, diffuse=0, specular=1.0, specular_model="ggx", roughness=alpha),
                   wo, wi)[:, 0] * wo[:, 2]
    theirs = []
    for a, b in zip(wi, wo):
        si = mi.SurfaceInteraction3f()
        si.sh_frame = mi.Frame3f(mi.Vector3f(0, 0, 1))
        si.wi = mi.Vector3f(*a)
        theirs.append(bsdf.eval(ctx, si, mi.Vector3f(*b))[0])
    theirs = np.array(theirs, dtype=np.float64)
    assert np.all(theirs > 0)
    rel = np.abs(ours - theirs) / theirs
    assert rel.max() < 1e-4, f"largest relative difference {rel.max():.2e} at {np.argmax(rel)}"


def test_ggx_stays_finite_near_roughness_zero_and_at_grazing_angles():
    grazing = np.array([[np.sin(t), 0.0, np.cos(t)] for t in np.radians([89.0, 89.9, 89.999])])
    mirror = grazing * [-1, 1, 1]
    for alpha in (1e-7, 1e-4, 1e-2, 1.0):
        m = pt.Material(diffuse=0, specular=1.0, specular_model="ggx", roughness=alpha)
        f = pt.brdf(m, np.vstack([grazing, [[0, 0, 1]]]), np.vstack([mirror, [[0, 0, 1]]]))
        assert np.all(np.isfinite(f)) and np.all(f >= 0)
    # The mirror peak of a very smooth surface is large and finite.
    peak = pt.brdf(pt.Material(diffuse=0, specular=1.0, specular_model="ggx", roughness=1e-7), [0, 0, 1], [0, 0, 1])
    assert np.all(np.isfinite(peak)) and peak[0] > 1e10


def _oren_nayar_reference(wi, wo, sigma, kd):
    """The qualitative Oren-Nayar model with angles: ``kd (A + B max(0, cos(phi_i - phi_o)) sin a tan b)``."""
    s2 = sigma * sigma
    a = 1 - 0.5 * s2 / (s2 + 0.33)
    b = 0.45 * s2 / (s2 + 0.09)
    ti, to = np.arccos(wi[:, 2]), np.arccos(wo[:, 2])
    cos_phi = np.cos(np.arctan2(wi[:, 1], wi[:, 0]) - np.arctan2(wo[:, 1], wo[:, 0]))
    alpha, beta = np.maximum(ti, to), np.minimum(ti, to)
    return kd * (a + b * np.maximum(0, cos_phi) * np.sin(alpha) * np.tan(beta))


@pytest.mark.parametrize("sigma", [0.1, 0.35, 1.0])
def test_oren_nayar_equals_its_angle_form(sigma):
    wi, wo = _directions(300, 3, min_z=0.05), _directions(300, 4, min_z=0.05)
    m = pt.Material(diffuse=0.6, specular=0, diffuse_model="oren_nayar", sigma=sigma)
    np.testing.assert_allclose(pt.brdf(m, wi, wo)[:, 1], _oren_nayar_reference(wi, wo, sigma, 0.6), rtol=1e-5)


def test_oren_nayar_at_sigma_zero_is_lambert():
    wi, wo = _directions(200, 5), _directions(200, 6)
    on = pt.Material(diffuse=(0.5, 0.3, 0.2), specular=0, diffuse_model="oren_nayar", sigma=0.0)
    lambert = pt.Material(diffuse=(0.5, 0.3, 0.2), specular=0)
    np.testing.assert_array_equal(pt.brdf(on, wi, wo), pt.brdf(lambert, wi, wo))
    scene, camera = _sphere_scene(on)
    a = pt.render(scene, camera).color
    scene.set_material(0, lambert)
    np.testing.assert_array_equal(a, pt.render(scene, camera).color)


def test_gooch_blends_cool_to_warm_on_both_sides():
    kd = np.array([0.5, 0.2, 0.1])
    m = pt.Material(ambient=0, diffuse=kd, specular=0, diffuse_model="gooch", b=0.4, y=0.3, alpha=0.2, beta=0.6)
    wi = _directions(50, 7)
    wo = np.tile([0.0, 0.0, 1.0], (50, 1))
    t = (1 + wi[:, 2:3]) / 2
    cool = np.array([0, 0, 0.4]) + 0.2 * kd
    warm = np.array([0.3, 0.3, 0]) + 0.6 * kd
    np.testing.assert_allclose(pt.brdf(m, wi, wo) * wi[:, 2:3], t * warm + (1 - t) * cool, rtol=1e-5)
    # Rendered: a sphere lit from +x is warm there and cool (not black) on its far side.
    scene, camera = _sphere_scene(m, light=(-1.0, 0.0, 0.0))
    c = pt.render(scene, camera).color
    h, w, _ = c.shape
    lit, dark = c[h // 2, int(w * 0.62)], c[h // 2, int(w * 0.38)]
    assert lit[0] > lit[2] and dark[2] > dark[0] > 0


def _sphere_scene(material: pt.Material, light=(-1.0, -1.0, -1.0)) -> tuple[pt.Scene, pt.Camera]:
    scene = pt.Scene()
    scene.add_mesh(pt.uv_sphere(radius=1.0, segments=48, rings=24), material)
    scene.add_light(pt.DirectionalLight(direction=light, intensity=1.0))
    scene.add_light(pt.AmbientLight(0.1))
    return scene, pt.Camera(eye=(0, 0, 4), target=(0, 0, 0), fov=40, width=64, height=48)


@pytest.mark.parametrize("kwargs", [
    {"specular_model": "ggx", "roughness": 0.3},
    {"diffuse_model": "oren_nayar", "sigma": 0.5},
    {"diffuse_model": "gooch"},
    {"diffuse_model": "oren_nayar", "specular_model": "ggx"},
])
def test_renderer_adds_brdf_times_cosine_and_terms_sum_to_color(kwargs):
    m = pt.Material(ambient=0.05, diffuse=(0.6, 0.4, 0.3), specular=0.3, **kwargs)
    scene, camera = _sphere_scene(m)
    frame = pt.render(scene, camera, outputs=["color", "normal", "emissive", "ambient", "diffuse", "specular",
                                               "light:0", "light:1"])
    total = frame["emissive"] + frame["ambient"] + frame["diffuse"] + frame["specular"]
    np.testing.assert_allclose(total, frame.color, rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(frame["light:0"] + frame["light:1"], frame.color, rtol=1e-5, atol=1e-6)
    # The colour-only kernel (eight hits in lanes) equals the per-term one (one hit at a time).
    np.testing.assert_allclose(pt.render(scene, camera).color, frame.color, rtol=1e-5, atol=1e-6)
    # One pixel against pt.brdf: I * brdf(L, V, N) * (N.L) + ka Ia.
    h, w = 24, 32
    n = frame.normal[h, w].astype(np.float64)
    v = -camera.ray_directions()[h, w]
    to_light = np.array([1.0, 1.0, 1.0]) / np.sqrt(3)
    want = pt.brdf(m, to_light, v, n) * max(float(n @ to_light), 0.0) + 0.05 * 0.1
    if m.diffuse_model != "gooch" or n @ to_light > 0:
        np.testing.assert_allclose(frame.color[h, w], want, rtol=2e-3, atol=2e-4)


def test_explain_and_effects_name_the_models():
    scene, camera = _sphere_scene(pt.Material(specular_model="ggx", roughness=0.2))
    rows = {name: (on, why) for name, on, why in pt.explain(scene, camera)}
    assert rows["brdf models"][0] and "ggx on 1 of 1" in rows["brdf models"][1]
    assert "brdf models" in pt.render(scene, camera).stats["effects"]
    scene.set_material(0, pt.Material())
    rows = {name: (on, why) for name, on, why in pt.explain(scene, camera)}
    assert not rows["brdf models"][0]
    assert "brdf models" not in pt.render(scene, camera).stats["effects"]


@pytest.mark.parametrize("kwargs, message", [
    ({"specular_model": "cook"}, "specular_model"),
    ({"diffuse_model": "minnaert"}, "diffuse_model"),
    ({"specular_model": "ggx", "roughness": 0.0}, "roughness"),
    ({"specular_model": "ggx", "roughness": 1.5}, "roughness"),
    ({"specular_model": "ggx", "roughness": float("nan")}, "roughness"),
    ({"roughness": 0.3}, "roughness"),
    ({"sigma": 0.3}, "sigma"),
    ({"diffuse_model": "oren_nayar", "sigma": -0.1}, "sigma"),
    ({"b": 0.4}, "b"),
    ({"diffuse_model": "gooch", "beta": float("inf")}, "beta"),
    ({"diffuse_model": "oren_nayar", "alpha": 0.2}, "alpha"),
])
def test_bad_model_arguments_name_the_argument(kwargs, message):
    with pytest.raises(ValueError, match=message):
        pt.Material(**kwargs)


@pytest.mark.parametrize("kwargs", [
    {"specular_model": "ggx", "roughness": 0.3},
    {"diffuse_model": "oren_nayar", "sigma": 0.5},
    {"diffuse_model": "gooch"},
])
def test_f64_reference_shades_every_lobe_like_f32(kwargs):
    """The f64 reference mode runs the same lobes (model.rs over f64): f32 is within its rounding."""
    scene, camera = _sphere_scene(pt.Material(diffuse=(0.6, 0.4, 0.3), specular=0.3, **kwargs))
    f32 = pt.render(scene, camera).color
    f64 = pt.render(scene, camera, precision="f64").color
    assert f64.dtype == np.float64 and f64.max() > 0.1
    np.testing.assert_allclose(f32, f64, rtol=1e-4, atol=1e-5)


def test_scene_files_keep_the_models(tmp_path):
    m = pt.Material(diffuse_model="gooch", b=0.5, specular_model="ggx", roughness=0.25)
    scene, camera = _sphere_scene(m)
    path = tmp_path / "s.json"
    pt.save_scene(path, scene, camera)
    loaded, _ = pt.load_scene(path)
    assert loaded.instances[0][1] == m
