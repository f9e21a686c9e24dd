"""A fixed set of renders saved to one .npz, and two such files compared: the check that a
change leaves images bit-identical (or says by how much they moved).

    python benches/identity.py save before.npz        # with the baseline build installed
    python benches/identity.py save after.npz         # with the changed build
    python benches/identity.py compare before.npz after.npz

Cases: the default scene (1 and 4 spp, shadows, per-term outputs, f64), the benchmark bunny at
1080p, the mixed-material scene of ``tests/test_lanes.py`` (lanes, per-term outputs, f64, with and
without shadows, 1 and 4 spp, mirrors), adaptive sampling (colour, sample counts, auxiliary
outputs, per-term and per-light outputs) and auxiliary outputs alone.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))
sys.path.insert(0, str(ROOT / "benches"))


def shadowed(scene):
    scene.lights = [dataclasses.replace(light, cast_shadows=True) if hasattr(light, "cast_shadows") else light
                    for light in scene.lights]
    return scene


def cases() -> dict[str, np.ndarray]:
    import test_lanes
    from bench_scene import load_bench

    import phongtrace as pt
    from phongtrace.defaults import default_scene

    out = {}
    s, c = default_scene(640, 480)
    out["default_color"] = pt.render(s, c).color
    out["default_spp4"] = pt.render(s, c, spp=4).color
    f = pt.render(s, c, outputs=["color", "diffuse", "specular"])
    out["default_terms"] = np.stack([f["color"], f["diffuse"], f["specular"]])
    out["default_shadow"] = pt.render(shadowed(s), c).color
    s, c = default_scene(160, 120)
    out["default_f64"] = pt.render(s, c, precision="f64", spp=2).color
    bunny, camera, _ = load_bench("bunny")
    out["bunny_color"] = pt.render(bunny, camera).color
    for shadows in (False, True):
        for spp in (1, 4):
            s, c = test_lanes.mixed_scene(shadows)
            key = f"{shadows}_{spp}"
            out[f"mixed_{key}"] = pt.render(s, c, spp=spp).color
            f = pt.render(s, c, spp=spp, outputs=["color", "diffuse", "specular", "light:2"])
            out[f"mixed_terms_{key}"] = np.stack([f["color"], f["diffuse"], f["specular"], f["light:2"]])
            out[f"mixed_f64_{key}"] = pt.render(s, c, spp=spp, precision="f64").color
    s, c = test_lanes.mixed_scene(True)
    s.set_material(5, pt.Material(diffuse=0.3, specular=0.1, reflectivity=0.5))
    out["mixed_mirror"] = pt.render(s, c, spp=2, max_depth=3).color
    out["mixed_mirror_f64"] = pt.render(s, c, spp=2, max_depth=3, precision="f64").color
    s, c = default_scene(320, 240)
    f = pt.render(s, c, spp=16, tolerance=0.02, outputs=["color", "sample_count", "depth", "diffuse"])
    for name in ("color", "sample_count", "depth", "diffuse"):
        out[f"adaptive_{name}"] = f[name]
    f = pt.render(s, c, spp=9, tolerance=0.01, outputs=["color", "normal", "instance_id"])
    out["adaptive9_color"], out["adaptive9_normal"] = f["color"], f["normal"]
    f = pt.render(s, c, spp=4, outputs=["depth", "primitive_id"])
    out["aux_only_depth"], out["aux_only_primitive"] = f["depth"], f["primitive_id"]
    s, c = test_lanes.mixed_scene(True)
    f = pt.render(s, c, spp=16, tolerance=0.05, outputs=["color", "light:3", "sample_count"])
    out["mixed_adaptive"], out["mixed_adaptive_light3"] = f["color"], f["light:3"]
    out["mixed_adaptive_count"] = f["sample_count"]
    return out


def compare(a_path: str, b_path: str) -> int:
    a, b = np.load(a_path), np.load(b_path)
    moved = 0
    for key in a.files:
        x, y = a[key], b[key]
        if x.shape != y.shape:
            print(f"{key:24s} shape {x.shape} -> {y.shape}")
            moved += 1
            continue
        if np.array_equal(x, y, equal_nan=True):
            print(f"{key:24s} identical")
            continue
        moved += 1
        finite = np.isfinite(x) & np.isfinite(y)
        rel = np.max(np.abs(x[finite] - y[finite]) / np.maximum(np.abs(x[finite]), 1e-3)) if finite.any() else np.inf
        print(f"{key:24s} differs: max relative {rel:.3g}, {int(np.sum(x != y))} values")
    print(f"{len(a.files) - moved} of {len(a.files)} identical")
    return 0


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = ap.add_subparsers(dest="command", required=True)
    save = sub.add_parser("save", help="render the cases into an .npz")
    save.add_argument("path")
    cmp = sub.add_parser("compare", help="compare two saved files")
    cmp.add_argument("before")
    cmp.add_argument("after")
    a = ap.parse_args(argv)
    if a.command == "save":
        out = cases()
        np.savez(a.path, **out)
        print(f"saved {len(out)} cases to {a.path}")
        return 0
    return compare(a.before, a.after)


if __name__ == "__main__":
    sys.exit(main())
