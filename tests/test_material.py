"""Material presets and pt.brdf against the renderer."""

from __future__ import annotations

import numpy as np
import pytest

import phongtrace as pt
from conftest import quad


@pytest.mark.parametrize("name", sorted(pt.PRESETS))
@pytest.mark.parametrize("color", [(1.0, 1.0, 1.0), (0.9, 0.2, 0.1), (0.0, 0.5, 1.0)])
def test_presets_keep_energy_and_small_ambient(name, color):
    m = pt.Material.preset(name, color)
    total = np.add(m.diffuse, m.specular)
    assert np.all(total <= 1.0 + 1e-12)
    assert max(m.ambient) <= 0.1 + 1e-12


def test_preset_values_are_as_documented():
    c = (0.8, 0.6, 0.2)
    metal = pt.Material.preset("metal", c)
    np.testing.assert_allclose(metal.diffuse, 0.2 * np.array(c))
    np.testing.assert_allclose(metal.specular, 0.8 * np.array(c))
    assert metal.shininess == 128.0
    plastic = pt.Material.preset("plastic", c)
    np.testing.assert_allclose(plastic.diffuse, 0.6 * np.array(c))
    assert plastic.specular == (0.3, 0.3, 0.3) and plastic.shininess == 32.0
    for name in ("matte", "planet"):
        assert pt.Material.preset(name, c).specular == (0.0, 0.0, 0.0)
    assert pt.Material.preset("plastic", c, shininess=5.0).shininess == 5.0


def test_preset_rejects_unknown_names_and_colours_above_one():
    with pytest.raises(ValueError, match="preset name"):
        pt.Material.preset("velvet")
    with pytest.raises(ValueError, match="color"):
        pt.Material.preset("metal", (2.0, 0.0, 0.0))


def _closed_form(m: pt.Material, wi, wo, n):
    wi, wo, n = (np.asarray(x, float) / np.linalg.norm(x) for x in (wi, wo, n))
    ndl = n @ wi
    if m.specular_model == "blinn":
        h = (wi + wo) / np.linalg.norm(wi + wo)
        spec = max(n @ h, 0.0) ** m.shininess
    else:
        spec = max((2 * ndl * n - wi) @ wo, 0.0) ** m.shininess
    return (np.array(m.diffuse) * ndl + np.array(m.specular) * spec) / ndl


@pytest.mark.parametrize("model", ["blinn", "phong"])
def test_brdf_closed_form_and_broadcasting(model):
    m = pt.Material(diffuse=(0.5, 0.4, 0.3), specular=0.4, shininess=12.0, specular_model=model)
    wi = np.array([[0.3, 0.1, 1.0], [-0.5, 0.2, 0.7], [0.0, 0.9, 0.2]])
    wo = np.array([0.1, -0.2, 1.0])
    got = pt.brdf(m, wi, wo)
    assert got.shape == (3, 3)
    for k in range(3):
        np.testing.assert_allclose(got[k], _closed_form(m, wi[k], wo, (0, 0, 1)), rtol=1e-5)
    grid = pt.brdf(m, np.zeros((4, 5, 3)) + wi[0], wo)
    assert grid.shape == (4, 5, 3)


def test_brdf_is_zero_below_the_surface():
    m = pt.Material(diffuse=0.5, specular=0.5)
    below = np.array([[0.2, 0.1, -0.5], [1.0, 0.0, 0.0]])  # under and exactly on the surface
    assert np.all(pt.brdf(m, below, (0, 0, 1)) == 0)
    assert np.all(pt.brdf(m, (0, 0, 1), below) == 0)
    tilted = (0.0, 1.0, 1.0)
    assert np.all(pt.brdf(m, (0.0, -1.0, 0.2), (0.0, 0.0, 1.0), normal=tilted) == 0)


@pytest.mark.parametrize("model", ["blinn", "phong"])
def test_brdf_agrees_with_the_renderer(model):
    m = pt.Material(ambient=0.0, diffuse=(0.6, 0.5, 0.4), specular=(0.5, 0.4, 0.3), shininess=20.0,
                    specular_model=model)
    direction = np.array([-0.4, 0.3, -1.0])  # light travels this way: w_in = -direction
    intensity = np.array([1.2, 1.0, 0.8])
    scene = pt.Scene()
    scene.add_mesh(quad(), m)
    scene.add_light(pt.DirectionalLight(direction=direction, intensity=intensity))
    camera = pt.Camera(eye=(0.5, -0.3, 2.5), target=(0, 0, 0), width=16, height=12)
    f = pt.render(scene, camera, outputs=["color", "depth"])
    d = camera.ray_directions()
    hit = np.isfinite(f.depth)
    w_out = -d[hit]
    w_in = -direction / np.linalg.norm(direction)
    cos_in = w_in[2]
    want = pt.brdf(m, w_in, w_out) * cos_in * intensity
    np.testing.assert_allclose(f.color[hit], want, rtol=1e-4, atol=1e-7)


def test_material_validation_names_the_field():
    with pytest.raises(ValueError, match="diffuse"):
        pt.Material(diffuse=-0.1)
    with pytest.raises(ValueError, match="shininess"):
        pt.Material(shininess=-1)
    with pytest.raises(TypeError, match="specular"):
        pt.Material(specular="shiny")
    with pytest.raises(ValueError, match="specular_model"):
        pt.Material(specular_model="cook-torrance")
    with pytest.raises(ValueError, match="emissive"):
        pt.Material(emissive=(1.0, float("nan"), 0.0))
