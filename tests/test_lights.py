"""Many lights: each tile shades the lights that can reach it, ``light_cutoff`` skips faint ones
and reports a bound of what it skipped, and bad cutoffs are refused by name. (That the exact
selection leaves the image unchanged bit for bit, on every shading path, is tested in the core:
``rust/render/lights_tests.rs`` renders with the selection on and off.)"""

from __future__ import annotations

import math

import numpy as np
import pytest

import phongtrace as pt
from phongtrace.manylights import many_lights_scene, scene_bounds


def _base(width: int = 96, height: int = 72) -> tuple[pt.Scene, pt.Camera]:
    return pt.default_scene(width, height)


def _spots(scene: pt.Scene, n: int, seed: int, cutoff: float = 4.0) -> pt.Scene:
    """``scene``'s geometry under ``n`` narrow spots aimed at random points of its box."""
    lo, hi = scene_bounds(scene)
    rng = np.random.default_rng(seed)
    lit = pt.Scene()
    lit.background = scene.background
    for mesh, material, transform in scene.instances:
        lit.add_mesh(mesh, material, transform)
    lit.add_light(pt.AmbientLight((0.1,) * 3))
    centre, radius = (lo + hi) / 2, float(np.linalg.norm(hi - lo))
    for _ in range(n):
        d = rng.normal(size=3)
        d[1] = abs(d[1]) + 0.3
        at = centre + radius * d / np.linalg.norm(d)
        aim = rng.uniform(lo, hi)
        lit.add_light(pt.SpotLight(tuple(at), tuple(aim - at), (1.5,) * 3, cutoff=cutoff, exponent=2.0,
                                   attenuation=(1.0, 0.0, 0.05)))
    return lit


def test_stats_report_lights_per_tile_and_a_zero_bound_without_cutoff():
    scene, camera = _base()
    frame = pt.render(scene, camera)
    shaded = [light for light in scene.lights if not isinstance(light, pt.AmbientLight)]
    assert 0 < frame.stats["lights_per_tile"] <= len(shaded)
    assert frame.stats["cutoff_bound"] == 0.0
    reference = pt.render(scene, camera, precision="f64")
    assert reference.stats["lights_per_tile"] == len(shaded)  # the f64 reference shades every light


def test_narrow_spots_are_shaded_only_where_their_cones_fall():
    scene, camera = _base()
    lit = _spots(scene, 60, seed=3)
    frame = pt.render(lit, camera)
    assert frame.stats["lights_per_tile"] < 0.5 * 60
    # Each spot still lights what it reaches: the spots together light far more than ambient.
    dark = pt.render(_spots(scene, 0, seed=3), camera)
    assert frame.color.sum() > 1.5 * dark.color.sum()


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_the_cutoff_error_never_passes_its_bound(seed):
    scene, camera = _base()
    lit = many_lights_scene(scene, 300, seed=seed, total=30.0, attenuation=(1.0, 0.0, 2.0 + 20 * seed))
    exact = pt.render(lit, camera, spp=2, seed=seed)
    last_bound, last_lights = 0.0, exact.stats["lights_per_tile"]
    for eps in (1e-4, 1e-3, 1 / 255, 0.02):
        cut = pt.render(lit, camera, spp=2, seed=seed, light_cutoff=eps)
        error = np.abs(cut.color.astype(np.float64) - exact.color).max()
        bound = cut.stats["cutoff_bound"]
        # The bound covers the skipped terms; 1e-6 relative allows the float sum's own rounding.
        assert error <= bound + 1e-6 * np.abs(exact.color).max(), (eps, error, bound)
        assert bound >= last_bound and cut.stats["lights_per_tile"] <= last_lights
        last_bound, last_lights = bound, cut.stats["lights_per_tile"]
    assert last_bound > 0 and last_lights < exact.stats["lights_per_tile"]


def test_the_cutoff_bound_holds_with_mirrors_and_shadows():
    scene, camera = _base()
    lit = many_lights_scene(scene, 120, seed=5, total=20.0, attenuation=(1.0, 0.0, 8.0))
    mirrored = pt.Scene()
    mirrored.background = lit.background
    for i, (mesh, material, transform) in enumerate(lit.instances):
        mirrored.add_mesh(mesh, pt.Material(diffuse=material.diffuse, reflectivity=0.4) if i == 0 else material,
                          transform)
    for i, light in enumerate(lit.lights):
        if isinstance(light, pt.PointLight) and i % 7 == 0:
            light = pt.PointLight(light.position, light.intensity, light.attenuation, cast_shadows=True)
        mirrored.add_light(light)
    exact = pt.render(mirrored, camera, max_depth=2)
    cut = pt.render(mirrored, camera, max_depth=2, light_cutoff=1 / 255)
    assert cut.stats["shadow_rays"] < exact.stats["shadow_rays"]
    error = np.abs(cut.color.astype(np.float64) - exact.color).max()
    assert 0 < error <= cut.stats["cutoff_bound"] + 1e-6 * np.abs(exact.color).max()


@pytest.mark.parametrize("bad", [-1e-3, math.nan, math.inf, -math.inf])
def test_bad_cutoffs_are_refused_by_name(bad):
    scene, camera = _base(16, 12)
    with pytest.raises(ValueError, match="light_cutoff"):
        pt.render(scene, camera, light_cutoff=bad)


def test_cutoff_types_and_the_f64_path():
    scene, camera = _base(16, 12)
    with pytest.raises(TypeError, match="light_cutoff"):
        pt.render(scene, camera, light_cutoff="0.01")
    with pytest.raises(ValueError, match="light_cutoff"):
        pt.render(scene, camera, precision="f64", light_cutoff=1e-3)
    pt.render(scene, camera, precision="f64", light_cutoff=0)  # 0 is every path's default


def test_explain_says_what_lights_cost():
    scene, camera = _base(32, 24)
    rows = {name: (on, why) for name, on, why in pt.explain(scene, camera)}
    assert rows["light culling"][0] and "tree" in rows["light culling"][1]
    assert rows["light cutoff"] == (False, "light_cutoff is 0")
    on, why = {n: (o, w) for n, o, w in pt.explain(scene, camera, light_cutoff=0.01)}["light cutoff"]
    assert on and "0.01" in why
    frame = pt.render(scene, camera, light_cutoff=0.01)
    measured = {n: w for n, _, w in pt.explain(scene, camera, light_cutoff=0.01, frame=frame)}
    assert f"{frame.stats['lights_per_tile']:.2f} lights per tile" in measured["light culling"]
    assert "cutoff_bound" in measured["light cutoff"]
    with pytest.raises(TypeError, match="frame"):
        pt.explain(scene, camera, frame="not a frame")


def test_many_lights_scene_spreads_the_total_over_its_lights():
    scene, _ = _base(16, 12)
    lit = many_lights_scene(scene, 40, total=8.0, seed=1)
    points = [light for light in lit.lights if isinstance(light, pt.PointLight)]
    assert len(points) == 40 and all(light.intensity == (0.2, 0.2, 0.2) for light in points)
    lo, hi = scene_bounds(scene)
    grown = (hi - lo) * 0.25
    p = np.array([light.position for light in points])
    assert np.all(p >= lo - grown - 1e-9) and np.all(p <= hi + grown + 1e-9)
    with pytest.raises(ValueError, match="total"):
        many_lights_scene(scene, 4, total=0.0)


def test_accuracy_report_cutoff_rows(tmp_path):
    scene, camera = _base(64, 48)
    settings = [pt.Setting("lights exact", light_cutoff=0.0), pt.Setting("cutoff 1e-3", light_cutoff=1e-3),
                pt.Setting("cutoff 1/255", light_cutoff=1 / 255)]
    lit = many_lights_scene(scene, 200, attenuation=(1.0, 0.0, 10.0))
    report = pt.accuracy_report(scene, camera, settings, out_dir=tmp_path, repeat=1, plot=False, lights_scene=lit)
    rows = {r["label"]: r for r in report.rows}
    assert rows["lights exact"]["max_abs"] == 0.0
    for label in ("cutoff 1e-3", "cutoff 1/255"):
        assert rows[label]["kind"] == "cutoff"
        assert 0 < rows[label]["max_abs"] <= rows[label]["cutoff_bound"] + 1e-6
        assert rows[label]["lights_per_tile"] < rows["lights exact"]["lights_per_tile"]
    assert "## Light cutoff" in report.markdown and "| NO |" not in report.markdown
    assert report.lights_reference["lights"] == len(lit.lights)
