"""Shading eight hits at once (rust/shade.rs) against the one-hit-at-a-time path.

Kernels without per-term outputs or reflections shade in SIMD lanes; asking for a term output
takes the scalar path over the same hits. The two differ only in how the powers are computed
(a polynomial log2/exp2 against powf), so colours agree to a few float32 ulps; and the AVX2
and portable copies of the lanes agree bit for bit.
"""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest

import phongtrace as pt
from conftest import icosphere, quad


def mixed_scene(shadows: bool) -> tuple[pt.Scene, pt.Camera]:
    """Spheres with Blinn, Phong, matte, constant-lobe (ns = 0) and very sharp materials side by
    side (so one batch of eight mixes them), under every light type; one point light sits on a
    sphere's surface (r = 0 there) and a spot's cone edge crosses the floor."""
    scene = pt.Scene()
    materials = [
        pt.Material(diffuse=(0.8, 0.3, 0.2), specular=0.5, shininess=64.0),
        pt.Material(diffuse=0.4, specular=(0.2, 0.9, 0.4), shininess=12.0, specular_model="phong"),
        pt.Material(diffuse=0.9, specular=0.0, shininess=1.0),
        pt.Material(diffuse=0.5, specular=0.3, shininess=0.0),
        pt.Material(emissive=(0.05, 0.0, 0.1), diffuse=0.6, specular=1.0, shininess=4000.0),
    ]
    for i, m in enumerate(materials):
        x = -2.0 + i
        scene.add_mesh(icosphere(3), m, transform=np.array(
            [[0.45, 0, 0, x], [0, 0.45, 0, 0], [0, 0, 0.45, 0], [0, 0, 0, 1.0]]))
    scene.add_mesh(quad(4.0, -0.5), pt.Material(diffuse=0.7, specular=0.2, shininess=8.0))
    scene.add_light(pt.AmbientLight(0.1))
    scene.add_light(pt.DirectionalLight((-0.3, -0.5, -1.0), 0.6, cast_shadows=shadows))
    scene.add_light(pt.PointLight((1.0, 1.5, 2.0), (1.2, 1.0, 0.8), attenuation=(1.0, 0.2, 0.1),
                                  cast_shadows=shadows))
    scene.add_light(pt.PointLight((0.0, 0.0, 0.45), 0.3, attenuation=(0.0, 0.0, 1.0)))
    scene.add_light(pt.SpotLight((0.0, 3.0, 2.0), (0.0, -1.0, -0.8), (0.9, 0.9, 1.5), cutoff=25.0,
                                 exponent=8.0, attenuation=(1.0, 0.0, 0.05), cast_shadows=shadows))
    scene.add_light(pt.SpotLight((-2.0, 2.0, 1.0), (0.5, -1.0, -0.4), 0.5, cutoff=60.0, exponent=0.0))
    camera = pt.Camera(eye=(0.0, 1.2, 5.0), target=(0.0, 0.0, 0.0), fov=50.0, width=96, height=64)
    return scene, camera


@pytest.mark.parametrize("shadows", [False, True])
@pytest.mark.parametrize("spp", [1, 4])
def test_lane_shading_matches_the_scalar_path(shadows, spp):
    scene, camera = mixed_scene(shadows)
    lanes = pt.render(scene, camera, spp=spp, outputs=["color", "instance_id"])
    scalar = pt.render(scene, camera, spp=spp, outputs=["color", "instance_id", "diffuse"])
    hit = lanes.instance_id >= 0
    assert hit.mean() > 0.5 and len(np.unique(lanes.instance_id[hit])) == 6
    assert lanes.stats["shadow_rays"] == scalar.stats["shadow_rays"]
    assert (lanes.stats["shadow_rays"] > 0) == shadows
    # Lit, highlighted and shadowed pixels all occur.
    assert lanes.color.max() > 1.0 and (lanes.color[hit] < 0.2).any()
    np.testing.assert_allclose(lanes.color, scalar.color, rtol=2e-6, atol=1e-7)


def test_avx2_and_portable_lanes_give_the_same_image(tmp_path):
    script = (
        "import sys, numpy as np; sys.path.insert(0, sys.argv[2]); import test_lanes as t, phongtrace as pt\n"
        "s, c = t.mixed_scene(True)\n"
        "np.save(sys.argv[1], pt.render(s, c, spp=2).color)\n"
    )
    here = os.path.dirname(__file__)
    images = []
    for simd in ("auto", "portable"):
        out = tmp_path / f"{simd}.npy"
        env = dict(os.environ, PHONGTRACE_SIMD=simd)
        r = subprocess.run([sys.executable, "-c", script, str(out), here], env=env, capture_output=True,
                           text=True, timeout=300)
        assert r.returncode == 0, r.stderr
        images.append(np.load(out))
    assert np.array_equal(images[0], images[1])
