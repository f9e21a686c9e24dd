"""precision="f64": the double-precision reference mode against the float64 NumPy reference,
and what float32 costs beside it (near the origin and far from it)."""

from __future__ import annotations

import numpy as np
import pytest

import phongtrace as pt
import reference
from conftest import bumpy_patch, icosphere, quad
from test_render_analytic import CAMERA, MATERIAL, quad_scene

ALL = ["color", "depth", "normal", "instance_id", "primitive_id"]
LIGHTS = [
    pt.AmbientLight(0.2),
    pt.DirectionalLight(direction=(0.2, -0.3, -1.0), intensity=0.5),
    pt.PointLight(position=(-0.5, 0.5, 1.0), intensity=1.0, attenuation=(1.0, 0.2, 0.1)),
    pt.SpotLight(position=(0.5, -0.2, 1.5), direction=(-0.3, 0.1, -1.0), intensity=(1.0, 0.5, 0.2),
                 cutoff=35.0, exponent=2.0),
]


def translated(offset: np.ndarray, scene_fn, camera: pt.Camera) -> tuple[pt.Scene, pt.Camera]:
    """The scene ``scene_fn(move)`` built with every position moved by ``offset``, and the camera."""
    move = np.eye(4)
    move[:3, 3] = offset
    cam = pt.Camera(eye=tuple(np.add(camera.eye, offset)), target=tuple(np.add(camera.target, offset)),
                    up=camera.up, fov=camera.fov, width=camera.width, height=camera.height)
    return scene_fn(move, offset), cam


def all_lights_scene(move: np.ndarray, offset: np.ndarray) -> pt.Scene:
    scene = pt.Scene()
    scene.background = (0.1, 0.2, 0.3)
    scene.add_mesh(quad(), MATERIAL, transform=move)
    rot = np.eye(4)
    rot[:3, :3] = np.diag([0.4, 0.7, 0.3])
    rot[:3, 3] = [0.3, 0.1, 0.4]
    scene.add_mesh(bumpy_patch(), pt.Material(diffuse=0.6, specular=0.5, shininess=30.0,
                                              specular_model="phong"), transform=move @ rot)
    for light in LIGHTS:
        if isinstance(light, (pt.PointLight, pt.SpotLight)):
            kw = {k: getattr(light, k) for k in ("intensity", "attenuation")}
            if isinstance(light, pt.SpotLight):
                kw |= {"direction": light.direction, "cutoff": light.cutoff, "exponent": light.exponent}
                light = pt.SpotLight(position=tuple(np.add(light.position, offset)), **kw)
            else:
                light = pt.PointLight(position=tuple(np.add(light.position, offset)), **kw)
        scene.add_light(light)
    return scene


def agree(got: pt.Frame, ref: dict, tol: float) -> None:
    """Same hits away from triangle edges; colour, depth and normal within ``tol`` there."""
    away = ref["margin"] > 1e-9
    same = got.instance_id == ref["instance_id"]
    assert same[away].all()
    ok = same & away
    hit = ok & (ref["instance_id"] >= 0)
    assert hit.sum() > 100
    np.testing.assert_allclose(got.color[ok], ref["color"][ok], rtol=tol, atol=tol)
    np.testing.assert_allclose(got.depth[hit], ref["depth"][hit], rtol=tol)
    np.testing.assert_allclose(got.normal[ok], ref["normal"][ok], rtol=tol, atol=tol)
    np.testing.assert_array_equal(got.primitive_id[hit], ref["primitive_id"][hit])


@pytest.mark.parametrize("offset", [(0.0, 0.0, 0.0), (1e5, -2e5, 3e4)])
def test_f64_agrees_with_the_float64_reference_to_1e9(offset):
    scene, camera = translated(np.array(offset), all_lights_scene, CAMERA)
    got = pt.render(scene, camera, outputs=ALL, precision="f64")
    assert got.color.dtype == np.float64 and got.depth.dtype == np.float64 and got.normal.dtype == np.float64
    assert got.stats["precision"] == "f64"
    agree(got, reference.render(scene, camera, exact=True), 1e-9)


@pytest.mark.parametrize("model", ["blinn", "phong"])
def test_f64_every_light_type_and_model(model):
    m = pt.Material(emissive=0.01, ambient=0.2, diffuse=(0.6, 0.5, 0.4), specular=0.4, shininess=17.5,
                    specular_model=model)
    for light in LIGHTS[1:]:
        scene = quad_scene(m, pt.AmbientLight(0.1), light)
        agree(pt.render(scene, CAMERA, outputs=ALL, precision="f64"), reference.render(scene, CAMERA, exact=True),
              1e-9)


def test_f32_error_is_visible_far_from_the_origin_and_f64_is_not():
    near_scene, near_cam = translated(np.zeros(3), all_lights_scene, CAMERA)
    far_scene, far_cam = translated(np.array([3e6, 0.0, 0.0]), all_lights_scene, CAMERA)
    errors = {}
    for name, scene, cam in (("near", near_scene, near_cam), ("far", far_scene, far_cam)):
        ref = reference.render(scene, cam, exact=True)
        ok = ref["margin"] > 1e-4
        for precision in ("f32", "f64"):
            got = pt.render(scene, cam, outputs=ALL, precision=precision)
            ok_same = ok & (got.instance_id == ref["instance_id"])
            errors[name, precision] = np.abs(got.color[ok_same] - ref["color"][ok_same]).max()
    assert errors["near", "f64"] < 1e-12 and errors["far", "f64"] < 1e-9
    assert errors["near", "f32"] < 1e-5
    # Render space keeps f32 relative to the model, but the world vertices themselves are
    # float32-rounded at 3e6 (steps of 0.25): f32's error grows there, f64's does not.
    assert errors["far", "f32"] > 100 * errors["far", "f64"]


def test_f64_shadows_and_mirror_match_f32_closely():
    scene = pt.Scene()
    scene.add_mesh(quad(2.0), pt.Material(diffuse=0.7, reflectivity=0.3))
    move = np.eye(4)
    move[:3, 3] = [0, 0, 0.6]
    scene.add_mesh(icosphere(2), pt.Material(diffuse=(0.8, 0.2, 0.1), specular=0.5),
                   transform=move @ np.diag([0.3, 0.3, 0.3, 1.0]))
    scene.add_light(pt.AmbientLight(0.1))
    scene.add_light(pt.PointLight(position=(0.5, 0.4, 2.5), intensity=1.5, cast_shadows=True))
    cam = pt.Camera(eye=(0.0, -3.0, 2.5), target=(0, 0, 0.3), fov=40, width=64, height=48)
    f32 = pt.render(scene, cam, spp=4, outputs=["color", "instance_id"])
    f64 = pt.render(scene, cam, spp=4, outputs=["color", "instance_id"], precision="f64")
    assert f64.stats["shadow_rays"] > 0 and f64.stats["reflection_rays"] > 0
    assert f64.stats["shadow_rays"] == pytest.approx(f32.stats["shadow_rays"], rel=0.01)
    same = np.abs(f64.color - f32.color).max(axis=2) < 1e-4
    # Only pixels on silhouettes and shadow edges, where f32 rounding picks the other side, differ.
    assert same.mean() > 0.97
    assert np.array_equal(f64.instance_id, f32.instance_id) or (f64.instance_id != f32.instance_id).mean() < 0.01


def test_f64_outputs_and_refusals():
    scene = quad_scene(MATERIAL, pt.AmbientLight(0.3))
    f = pt.render(scene, CAMERA, spp=4, outputs=["color", "sample_count"], precision="f64")
    assert (f.sample_count == 4).all() and f.stats["samples"] == 4 * CAMERA.width * CAMERA.height
    with pytest.raises(ValueError, match="per-term outputs are not available with precision=\"f64\""):
        pt.render(scene, CAMERA, outputs=["diffuse"], precision="f64")
    with pytest.raises(ValueError, match="tolerance must not be given with precision=\"f64\""):
        pt.render(scene, CAMERA, spp=16, tolerance=0.1, precision="f64")
    with pytest.raises(ValueError, match="precision must be one of"):
        pt.render(scene, CAMERA, precision="f16")
    # Adding geometry after an f64 render rebuilds its geometry too.
    scene.add_mesh(quad(0.2, z=0.5), pt.Material(ambient=1.0))
    g = pt.render(scene, CAMERA, outputs=["instance_id"], precision="f64")
    assert (g.instance_id == 1).any()
