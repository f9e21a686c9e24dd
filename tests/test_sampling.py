"""Pixel sampling: stratified vs random placement, and adaptive sampling under a budget."""

from __future__ import annotations

import numpy as np
import pytest

import phongtrace as pt
from conftest import quad


def edge_scene(width: int = 48, height: int = 48) -> tuple[pt.Scene, pt.Camera]:
    """A bright slanted square on black: every pixel its edges cross is part covered."""
    scene = pt.Scene()
    turn = np.deg2rad(17.0)
    c, s = np.cos(turn), np.sin(turn)
    spin = np.array([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]])
    scene.add_mesh(quad(0.6), pt.Material(ambient=1.0, diffuse=0.0, specular=0.0), transform=spin)
    scene.add_light(pt.AmbientLight(1.0))
    return scene, pt.Camera(eye=(0, 0, 3), target=(0, 0, 0), fov=30, width=width, height=height)


def rmse(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.sqrt(np.mean((a.astype(np.float64) - b) ** 2)))


@pytest.fixture(scope="module")
def edge_reference() -> np.ndarray:
    scene, camera = edge_scene()
    return pt.render(scene, camera, spp=4096, seed=12345).color.astype(np.float64)


def test_stratified_beats_random_at_equal_spp(edge_reference):
    scene, camera = edge_scene()
    for spp in (4, 16, 64):
        errors = {
            sampler: np.mean([rmse(pt.render(scene, camera, spp=spp, seed=seed, sampler=sampler).color,
                                   edge_reference) for seed in (1, 2, 3)])
            for sampler in pt.SAMPLERS
        }
        assert errors["stratified"] < 0.8 * errors["random"], (spp, errors)


def test_random_sampler_is_deterministic_and_not_the_stratified_pattern():
    scene, camera = edge_scene(16, 16)
    a = pt.render(scene, camera, spp=8, seed=4, sampler="random").color
    b = pt.render(scene, camera, spp=8, seed=4, sampler="random", threads=1).color
    strat = pt.render(scene, camera, spp=8, seed=4).color
    assert np.array_equal(a, b)
    assert not np.array_equal(a, strat)
    # At one sample both take the exact pixel centre.
    assert np.array_equal(pt.render(scene, camera, sampler="random").color, pt.render(scene, camera).color)


def test_uniform_sampling_counts_every_sample():
    scene, camera = edge_scene(20, 12)
    f = pt.render(scene, camera, spp=9, outputs=["color", "sample_count"])
    assert f.sample_count.dtype == np.int32 and f.sample_count.shape == (12, 20)
    assert (f.sample_count == 9).all()
    assert f.stats["samples"] == 9 * 20 * 12
    assert f.outputs == ["color", "sample_count"] and f["sample_count"] is f.sample_count


def test_adaptive_spends_the_budget_only_where_samples_disagree():
    scene, camera = edge_scene()
    uniform = pt.render(scene, camera, spp=64, seed=3).color
    f = pt.render(scene, camera, spp=64, seed=3, tolerance=0.05, outputs=["color", "sample_count"])
    counts = f.sample_count
    # Flat inside and outside the square: the 8 base samples (n-rooks of the 8 x 8 pattern).
    assert set(np.unique(counts)) == {8, 64}
    assert counts[0, 0] == 8 and counts[24, 24] == 8
    assert f.stats["samples"] == counts.sum() < 0.5 * 64 * counts.size
    refined = counts == 64
    # Refined pixels take exactly the uniform render's samples (the sum's order differs).
    np.testing.assert_allclose(f.color[refined], uniform[refined], atol=2e-6)
    # Every pixel the square's edge crosses was refined.
    partial = (uniform.max(axis=2) > 0.02) & (uniform.min(axis=2) < 0.98)
    assert refined[partial].all()


def test_adaptive_matches_uniform_error_with_a_third_of_the_samples():
    # At the default scene's own size edges are rarer still (320x240: a quarter of the samples).
    scene, camera = pt.default_scene(200, 150)
    ref = pt.render(scene, camera, spp=512, seed=77).color.astype(np.float64)
    uniform = pt.render(scene, camera, spp=64, seed=1)
    adaptive = pt.render(scene, camera, spp=64, seed=1, tolerance=0.02)
    assert adaptive.stats["samples"] <= uniform.stats["samples"] / 3
    assert rmse(adaptive.color, ref) <= 1.02 * rmse(uniform.color, ref)


def test_adaptive_with_zero_tolerance_is_the_uniform_image():
    scene, camera = pt.default_scene(40, 30)
    uniform = pt.render(scene, camera, spp=16, seed=2, outputs=["color", "diffuse", "light:1"])
    adaptive = pt.render(scene, camera, spp=16, seed=2, tolerance=0.0, outputs=["color", "diffuse", "light:1"])
    for name in ("color", "diffuse", "light:1"):
        np.testing.assert_allclose(adaptive[name], uniform[name], atol=2e-6)


def test_adaptive_is_the_same_for_any_thread_count():
    scene, camera = pt.default_scene(64, 40)
    a = pt.render(scene, camera, spp=16, tolerance=0.05, threads=1, outputs=["color", "sample_count", "depth"])
    b = pt.render(scene, camera, spp=16, tolerance=0.05, threads=2, outputs=["color", "sample_count", "depth"])
    assert np.array_equal(a.color, b.color) and np.array_equal(a.sample_count, b.sample_count)
    assert np.array_equal(a.depth, b.depth)
    assert "adaptive sampling" in a.stats["effects"]


def test_small_budgets_are_taken_whole():
    # Fewer than 16 samples cannot be split into a stratified base and a rest: all are taken.
    scene, camera = edge_scene(16, 16)
    f = pt.render(scene, camera, spp=8, tolerance=0.1, outputs=["sample_count"])
    assert (f.sample_count == 8).all()


@pytest.mark.parametrize(
    ("kwargs", "error", "match"),
    [
        ({"spp": 16, "tolerance": -0.1}, ValueError, "tolerance must be >= 0"),
        ({"spp": 16, "tolerance": float("nan")}, ValueError, "tolerance must be finite"),
        ({"spp": 16, "tolerance": "0.1"}, TypeError, "tolerance must be a real number"),
        ({"spp": 1, "tolerance": 0.1}, ValueError, "tolerance needs a sample budget spp >= 2"),
        ({"spp": 4, "sampler": "sobol"}, ValueError, "sampler must be one of"),
        ({"spp": 4, "sampler": None}, ValueError, "sampler must be one of"),
    ],
)
def test_bad_sampling_arguments_name_the_argument(kwargs, error, match):
    scene, camera = edge_scene(4, 4)
    with pytest.raises(error, match=match):
        pt.render(scene, camera, **kwargs)


def test_explain_describes_the_sampling():
    scene, camera = edge_scene(4, 4)
    info = {name: (on, why) for name, on, why in pt.explain(scene, camera, spp=64, tolerance=0.1)}
    assert info["adaptive sampling"] == (
        True, "8 samples per pixel, up to 64 where they or their neighbours differ by more than 0.1")
    assert info["supersampling"] == (True, "spp = 64 (stratified)")
    assert pt.explain(scene, camera)[-2][1] is False
