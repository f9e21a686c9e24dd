"""Whole ``pt.render`` calls of the benchmark bunny (1920x1080, its three lights) in each shading
model and spectrally, in the same process, rows alternated: what a user pays from Python for a
lobe or for spectra, colour tables included (the criterion ``models`` group times the core alone).

    python benches/bench_models.py [--rounds 5] [--threads 2] [--smoke]

Prints one line per row: the median seconds and the ratio to Blinn-Phong in RGB. ``--smoke``
renders each row once on a sphere at 160x90 without the peers' files (what CI runs: the script
works; no timing).
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_scene import load_bench  # noqa: E402

import phongtrace as pt  # noqa: E402


def rows(scene: pt.Scene) -> dict[str, tuple[pt.Scene, dict]]:
    """The row name, its scene and its render keywords."""
    base = scene.instances[0][1]

    def with_material(**changes: object) -> pt.Scene:
        out = pt.Scene(bvh=scene.bvh)
        out.background = scene.background
        for mesh, _, transform in scene.instances:
            fields = {k: getattr(base, k) for k in ("emissive", "ambient", "diffuse", "specular", "shininess")}
            out.add_mesh(mesh, pt.Material(**{**fields, **changes}), transform)
        for light in scene.lights:
            out.add_light(light)
        return out

    spectral = pt.accuracy.spectral_scene(scene)
    return {
        "blinn": (scene, {}),
        "ggx": (with_material(specular_model="ggx", roughness=0.3), {}),
        "oren_nayar": (with_material(diffuse_model="oren_nayar", sigma=0.3), {}),
        "gooch": (with_material(diffuse_model="gooch"), {}),
        f"spectral, {pt.spectrum.DEFAULT_WAVELENGTHS} wavelengths (D65/A lights)": (spectral, {}),
        "spectral, 32 wavelengths": (spectral, {"wavelengths": 32}),
        "RGB scene rendered spectrally": (scene, {"wavelengths": pt.spectrum.DEFAULT_WAVELENGTHS}),
    }


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--rounds", type=int, default=5)
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--smoke", action="store_true")
    args = p.parse_args(argv)
    if args.smoke:
        scene = pt.Scene()
        scene.add_mesh(pt.uv_sphere(), pt.Material(specular=0.3))
        scene.add_light(pt.AmbientLight(0.1))
        scene.add_light(pt.DirectionalLight((-1, -1, -1), 0.8))
        scene.add_light(pt.SpotLight((2, 2, 2), (-1, -1, -1), (0.9, 0.8, 0.7), cutoff=30))
        camera = pt.Camera(eye=(0, 0, 4), target=(0, 0, 0), fov=40, width=160, height=90)
    else:
        scene, camera, _ = load_bench("bunny")
    table = rows(scene)
    times: dict[str, list[float]] = {name: [] for name in table}
    for s, kwargs in table.values():  # warm-up: the BVHs built
        pt.render(s, camera, threads=args.threads, **kwargs)
    for r in range(1 if args.smoke else args.rounds):
        order = list(table.items()) if r % 2 == 0 else list(reversed(table.items()))
        for name, (s, kwargs) in order:
            start = time.perf_counter()
            pt.render(s, camera, threads=args.threads, **kwargs)
            times[name].append(time.perf_counter() - start)
    base = statistics.median(times["blinn"])
    what = "smoke sphere" if args.smoke else "benchmark bunny"
    print(f"{what} {camera.width}x{camera.height}, {args.threads} threads, "
          f"{1 if args.smoke else args.rounds} rounds, median of whole pt.render calls")
    for name, ts in times.items():
        m = statistics.median(ts)
        print(f"  {name:48} {m * 1e3:8.1f} ms  {m / base:5.2f}x")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
