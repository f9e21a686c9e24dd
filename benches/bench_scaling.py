"""How phongtrace's build time, frame time and peak memory grow with triangles, resolution,
threads and instances, beside Open3D and Mitsuba 3 on the large meshes.

Every case runs in a fresh subprocess, so its peak RSS (``VmHWM``) is its own: the Python
interpreter, NumPy, the mesh arrays, the BVH and the frame. Cases: the peers' benchmark scene
(``../shared/peers/scene_bench.json``) with the bunny (69,451 triangles), the 1M and the 4M knot at
1920x1080; the bunny at 854x480, 1920x1080 and 3840x2160; the bunny at 1 and 2 threads; one bunny,
1,000 instances of it (a 10x10x10 grid, one mesh stored once) and the same 1,000 flattened (a copy
of the mesh per instance, one BVH over all 69M triangles); 400 instances of the Spot cow (a 20x20
herd) and the same herd flattened. When the peers' venvs exist
(``$PEERS``, default ``/tmp/peers``), Open3D and Mitsuba 3 (``llvm_ad_rgb``, depth only) run on
the knots in the same command. Prints one Markdown table.

    python benches/bench_scaling.py                      # every case, 2 threads, medians of 3
    python benches/bench_scaling.py --smoke              # tiny scenes, seconds: CI checks it runs
    python benches/bench_scaling.py --only instances --no-peers   # one group

``build s`` = BVH build of a fresh scene (the native ``Scene.build``); ``frame s`` = median render with the
BVH built (trace + shade + arrays); ``trace s`` = camera-ray tracing within it (per thread);
``first s`` = build + first frame; in the instances group an instanced case is also compared with
its flattened twin, the row before it (``frame / flat``). Peers: their ``build``, ``trace``
(Open3D) or whole render (Mitsuba), and ``peak_rss_mib``.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
PEERS = Path(os.environ.get("PEERS", "/tmp/peers"))


def peak_rss_mib() -> float:
    """This process's peak resident set (VmHWM), MiB."""
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) / 1024
    import resource

    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def grid(shape: tuple[int, int, int], spacing: float) -> list[np.ndarray]:
    """Translations on a ``shape`` grid (x, y, z counts), centred on the origin."""
    axes = [(np.arange(n) - (n - 1) / 2) * spacing for n in shape]
    out = []
    for x in axes[0]:
        for y in axes[1]:
            for z in axes[2]:
                t = np.eye(4)
                t[:3, 3] = (x, y, z)
                out.append(t)
    return out


#: Grid shapes of the instanced cases: the bunny in a cube, the cow in a herd on the ground.
SHAPES = {1000: (10, 10, 10), 400: (20, 1, 20), 8: (2, 2, 2)}
SPOT = HERE.parent / "python" / "phongtrace" / "data" / "spot.obj"


def make_case(case: dict):
    """The scene and camera of one case (imported here: only the subprocess loads them)."""
    import phongtrace as pt

    sys.path.insert(0, str(HERE))
    flat = case.get("flat", False)

    def placed(mesh):
        """``mesh`` itself (one mesh stored once), or a copy of it per instance when flattened."""
        return pt.Mesh(mesh.vertices, mesh.faces, mesh.normals) if flat else mesh

    if case["scene"] == "smoke":
        scene, camera = pt.default_scene(case["width"], case["height"])
        if case.get("instances", 1) > 1:
            mesh, material, _ = scene.instances[0]
            for t in grid(SHAPES[8], 3.0):
                scene.add_mesh(placed(mesh), material, transform=t)
        return scene, camera
    from bench_scene import load_bench

    scene, camera, spec = load_bench("bunny" if case["scene"] == "spot" else case["scene"])
    n = case.get("instances", 1)
    if n > 1:
        # One mesh, placed on a grid; the camera frames the grid as defaults.frame_camera
        # does (computed here from one mesh's box, not from every instance's).
        mesh, material, t0 = scene.instances[0]
        if case["scene"] == "spot":
            ((mesh, _),), t0 = pt.load_obj(SPOT), np.eye(4)
        shape = SHAPES[n]
        lo, hi = mesh.bounds()
        corners = np.array([[x, y, z, 1.0] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
        placed_corners = (corners @ t0.T)[:, :3]
        size = float(np.max(placed_corners.max(axis=0) - placed_corners.min(axis=0)))
        centre = (placed_corners.max(axis=0) + placed_corners.min(axis=0)) / 2
        shift = np.eye(4)
        shift[:3, 3] = -centre
        lights = scene.lights
        scene = pt.Scene()
        scene.background = spec["background"]
        for t in grid(shape, 1.5 * size):
            scene.add_mesh(placed(mesh), material, transform=t @ shift @ t0)
        for light in lights:
            scene.add_light(light)
        radius = 1.5 * size * max(shape) * 0.75
        fov = 35.0
        direction = np.array([0.55, 0.4, 1.0]) / np.linalg.norm([0.55, 0.4, 1.0])
        eye = direction * radius / np.sin(np.radians(fov) / 2) * 1.05
        camera = pt.Camera(eye=eye, target=(0, 0, 0), fov=fov, width=case["width"], height=case["height"])
    else:
        camera = pt.Camera(eye=camera.eye, target=camera.target, up=camera.up, fov=camera.fov,
                           width=case["width"], height=case["height"])
    return scene, camera


def run_case(case: dict) -> dict:
    """Runs one case in this process; returns its record."""
    import phongtrace as pt

    scene, camera = make_case(case)
    threads, repeat = case["threads"], case["repeat"]
    t0 = time.perf_counter()
    build = scene._native.build(scene.bvh, threads)  # the native scene times its BVH build
    frame = pt.render(scene, camera, threads=threads)
    first = time.perf_counter() - t0
    assert frame.stats["bvh_reused"] and np.isfinite(frame.color).all()
    hits = int((frame.color != np.asarray(scene.background, np.float32)).any(axis=-1).sum())
    assert hits > 0, "the camera sees nothing"
    frames, traces = [], []
    for _ in range(repeat):
        t0 = time.perf_counter()
        f = pt.render(scene, camera, threads=threads)
        frames.append(time.perf_counter() - t0)
        traces.append(f.stats["trace_s"] / f.stats["threads"])
    return {
        "build": build, "first": first, "frame": float(np.median(frames)), "trace": float(np.median(traces)),
        "triangles": frame.stats["triangles"], "stored": frame.stats["bvh_triangles"],
        "rss": peak_rss_mib(),
    }


def in_subprocess(case: dict) -> dict:
    r = subprocess.run([sys.executable, __file__, "--case", json.dumps(case)], capture_output=True, text=True,
                       timeout=3600)
    if r.returncode != 0:
        raise RuntimeError(f"case {case} failed:\n{r.stderr}")
    return json.loads(r.stdout.strip().splitlines()[-1])


def run_peer(name: str, variant: str, threads: int, repeat: int) -> dict | None:
    venv, script, extra = {
        "Open3D": ("venv-o3d", "peer_open3d.py", []),
        "Mitsuba 3 depth": ("venv-mitsuba", "peer_mitsuba.py", ["--mi-variant", "llvm_ad_rgb", "--mode", "depth"]),
    }[name]
    python = PEERS / venv / "bin" / "python"
    from bench_scene import PEERS_DIR

    if not python.exists() or not (PEERS_DIR / script).exists():
        return None
    cmd = [str(python), str(PEERS_DIR / script), *extra, "--variant", variant, "--threads", str(threads),
           "--repeat", str(repeat), "--no-png"]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=1800, cwd=PEERS_DIR)
    if r.returncode != 0:
        return None
    rec = json.loads([line for line in r.stdout.splitlines() if line.startswith("{")][-1])
    return {"build": rec.get("build"), "trace": rec.get("trace", rec.get("render")), "rss": rec.get("peak_rss_mib")}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--smoke", action="store_true", help="tiny scenes, no peers: checks the bench runs")
    ap.add_argument("--no-peers", action="store_true")
    ap.add_argument("--only", choices=["triangles", "resolution", "threads", "instances"],
                    help="run one group of cases")
    ap.add_argument("--case", help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    if a.case:
        print(json.dumps(run_case(json.loads(a.case))))
        return 0
    sys.path.insert(0, str(HERE))
    t, r = a.threads, (1 if a.smoke else a.repeat)
    hd = {"width": 1920, "height": 1080}
    if a.smoke:
        groups = [
            ("instances", [dict(scene="smoke", width=64, height=48, threads=1, repeat=1, instances=n, flat=f)
                           for n, f in ((1, False), (8, True), (8, False))]),
        ]
    else:
        groups = [
            ("triangles", [dict(scene=s, **hd, threads=t, repeat=r) for s in ("bunny", "knot_1m", "knot_4m")]),
            ("resolution", [dict(scene="bunny", width=w, height=h, threads=t, repeat=r)
                            for w, h in ((854, 480), (1920, 1080), (3840, 2160))]),
            ("threads", [dict(scene="bunny", **hd, threads=n, repeat=r) for n in (1, 2)]),
            ("instances", [dict(scene=s, **hd, threads=t, repeat=r, instances=n, flat=f)
                           for s, n, f in (("bunny", 1, False), ("bunny", 1000, True), ("bunny", 1000, False),
                                           ("spot", 400, True), ("spot", 400, False))]),
        ]
    if a.only:
        groups = [g for g in groups if g[0] == a.only]
    print(f"## phongtrace scaling, medians of {r}, each case in a fresh process")
    print()
    print("| group | case | triangles (stored) | pixels | threads | build s | first s | frame s | trace s "
          "| peak RSS MiB | vs first row of group |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    ours = {}
    for group, cases in groups:
        base = flat = None
        for case in cases:
            rec = in_subprocess(case)
            name = case["scene"] + (f" x{case['instances']}" if case.get("instances", 1) > 1 else "")
            name += " flattened" if case.get("flat") else ""
            ours[(group, name)] = rec
            base = base or rec
            ratio = {"triangles": f"build {rec['build'] / base['build']:.1f}x, "
                                  f"frame {rec['frame'] / base['frame']:.1f}x",
                     "resolution": f"frame {rec['frame'] / base['frame']:.2f}x",
                     "threads": f"speed-up {base['frame'] / rec['frame']:.2f}x",
                     "instances": f"RSS {rec['rss'] / base['rss']:.2f}x"}[group]
            if group == "instances" and case.get("flat"):
                flat = rec
            elif group == "instances" and flat is not None:
                ratio += (f", frame / flat {rec['frame'] / flat['frame']:.2f}x, "
                          f"RSS / flat {rec['rss'] / flat['rss']:.2f}x")
                flat = None
            print(f"| {group} | {name} | {rec['triangles']:,} ({rec['stored']:,}) | {case['width']}x{case['height']} "
                  f"| {case['threads']} | {rec['build']:.3f} | {rec['first']:.3f} | {rec['frame']:.3f} "
                  f"| {rec['trace']:.3f} | {rec['rss']:.0f} | {ratio} |")
    if a.smoke or a.no_peers:
        return 0
    print()
    print("| peer | mesh | build s | trace s | peak RSS MiB | phongtrace build / peer | trace / peer | RSS / peer |")
    print("|---|---|---|---|---|---|---|---|")
    for variant in ("knot_1m", "knot_4m"):
        mine = ours[("triangles", variant)]
        for peer in ("Open3D", "Mitsuba 3 depth"):
            rec = run_peer(peer, variant, t, r)
            if rec is None:
                print(f"| {peer} | {variant} | skipped (no venv under {PEERS}) | | | | | |")
                continue
            print(f"| {peer} | {variant} | {rec['build']:.3f} | {rec['trace']:.3f} | {rec['rss']:.0f} "
                  f"| {mine['build'] / rec['build']:.2f}x | {mine['trace'] / rec['trace']:.2f}x "
                  f"| {mine['rss'] / rec['rss']:.2f}x |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
