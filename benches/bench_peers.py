"""phongtrace beside the renderers a Python user picks today, on the peers' benchmark scene.

Runs phongtrace in this process and each peer script from ``../shared/peers`` (when its venv
exists under ``$PEERS``, default ``/tmp/peers``; ``bash ../shared/peers/setup_peers.sh`` makes
them) in the same command, checks that the images agree, and prints one table with ratios.

    python benches/bench_peers.py --variant bunny --threads 2 --repeat 5
    python benches/bench_peers.py --peers embreex            # phongtrace and one peer
    python benches/bench_peers.py --shadows --threads 2 --repeat 5

Times are seconds in process. ``first frame`` = BVH build + trace + shade + arrays, from a fresh
scene; ``steady frame`` = median of ``--repeat`` renders with the BVH built (peers: ray generation
+ median trace + median shade); ``Mrays/s`` = camera rays / steady frame for every row (the
peers' own trace-only rate is in the last column).

``--shadows``: the scene's three non-ambient lights cast shadows. phongtrace's shadow cost is
(shadowed frame - unshadowed frame), medians of ``--repeat`` renders taken in alternating order,
and its shadow-ray rate is ``stats["shadow_rays"]`` / that cost; the Open3D peer's rate is its
``test_occlusions`` on the same rays (one per lit hit and light), its NumPy/tensor copies included.
The peer writes no image, so agreement is checked on counts: shadow rays (within 3%), and occluded
rays (phongtrace's: the pixels each casting light alone darkens, one ray per pixel and light).
The peer decides N.L > 0 with the geometric normal, phongtrace with the shading normal (the light
term's) and sends the ray out on the light's side of the geometric normal, so about 8% more of its
rays leave at the shadow terminator and are blocked: occluded counts are held to 10%.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_scene import PEERS_DIR, load_bench  # noqa: E402

import phongtrace as pt  # noqa: E402

PEERS = Path(os.environ.get("PEERS", "/tmp/peers"))
PEER_RUNS = {
    "embreex": ("venv-embree", ["peer_embree.py", "--api", "embreex"]),
    "open3d": ("venv-o3d", ["peer_open3d.py"]),
    "mitsuba-aov": ("venv-mitsuba", ["peer_mitsuba.py", "--mi-variant", "llvm_ad_rgb", "--mode", "aov"]),
    "mitsuba-depth": ("venv-mitsuba", ["peer_mitsuba.py", "--mi-variant", "llvm_ad_rgb", "--mode", "depth"]),
    "llvmpipe": ("venv-gl", ["peer_moderngl.py"]),
}
SHADED = {"embreex", "open3d", "llvmpipe"}  # peers whose image is the same Blinn-Phong shading
SHADOW_RUNS = {"open3d": ("venv-o3d", ["peer_open3d_shadows.py"])}  # --shadows: occlusion rays only


def run_phongtrace(variant: str, threads: int, repeat: int) -> tuple[dict, np.ndarray]:
    t0 = time.perf_counter()
    scene, camera, _ = load_bench(variant)
    load = time.perf_counter() - t0
    t0 = time.perf_counter()
    frame = pt.render(scene, camera, threads=threads)
    first = time.perf_counter() - t0
    build = frame.stats["build_s"]
    steady, trace, shade = [], [], []
    for _ in range(repeat):
        t0 = time.perf_counter()
        f = pt.render(scene, camera, threads=threads)
        steady.append(time.perf_counter() - t0)
        trace.append(f.stats["trace_s"] / f.stats["threads"])
        shade.append(f.stats["shade_s"] / f.stats["threads"])
    rays = camera.width * camera.height
    import resource

    rec = {
        "peer": "phongtrace", "load": load, "build": build, "first": first, "steady": float(np.median(steady)),
        "trace": float(np.median(trace)), "shade": float(np.median(shade)),
        "peak_rss_mib": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, "rays": rays,
    }
    return rec, frame.color


def casting(lights: list, only: int | None = None) -> list:
    """``lights`` with every non-ambient light (or just ``lights[only]``) casting shadows."""
    return [dataclasses.replace(light, cast_shadows=True)
            if not isinstance(light, pt.AmbientLight) and only in (None, i) else light
            for i, light in enumerate(lights)]


def run_phongtrace_shadows(variant: str, threads: int, repeat: int) -> dict:
    """Shadowed and unshadowed frames of one scene (BVH built once), medians in alternating order."""
    scene, camera, _ = load_bench(variant)
    plain = list(scene.lights)
    lit = casting(plain)

    def render(lights: list) -> tuple[float, pt.Frame]:
        scene.lights = lights
        t0 = time.perf_counter()
        f = pt.render(scene, camera, threads=threads)
        return time.perf_counter() - t0, f

    _, unshadowed = render(plain)  # builds the BVH
    _, shadowed = render(lit)
    # Occluded rays: each casting light alone darkens exactly the pixels whose ray toward it is blocked.
    occluded = sum(int((render(casting(plain, i))[1].color != unshadowed.color).any(-1).sum())
                   for i, light in enumerate(plain) if not isinstance(light, pt.AmbientLight))
    times: dict[str, list[float]] = {"off": [], "on": []}
    for k in range(repeat):
        for key in (("off", "on") if k % 2 == 0 else ("on", "off")):
            times[key].append(render(lit if key == "on" else plain)[0])
    on, off = float(np.median(times["on"])), float(np.median(times["off"]))
    rays = shadowed.stats["shadow_rays"]
    return {"peer": "phongtrace", "on": on, "off": off, "shadow": on - off, "shadow_rays": rays,
            "occluded": occluded, "mrays": rays / (on - off) / 1e6 if on > off else float("nan"),
            "shadowed_pixels": int((shadowed.color != unshadowed.color).any(-1).sum())}


def run_script(venv: str, args: list[str], variant: str, threads: int,
               repeat: int) -> tuple[dict | None, np.ndarray | None, str]:
    """One peer script's JSON record and saved image (None if it wrote none), or why it did not run."""
    python = PEERS / venv / "bin" / "python"
    if not python.exists():
        return None, None, f"{python} missing (run setup_peers.sh)"
    with tempfile.TemporaryDirectory() as tmp:
        npy = Path(tmp) / "img.npy"
        cmd = [str(python), str(PEERS_DIR / args[0]), *args[1:], "--variant", variant, "--threads", str(threads),
               "--repeat", str(repeat), "--no-png", "--save-npy", str(npy)]
        r = subprocess.run(cmd, capture_output=True, text=True, timeout=1800, cwd=PEERS_DIR)
        if r.returncode != 0:
            return None, None, r.stderr.strip().splitlines()[-1] if r.stderr.strip() else f"exit {r.returncode}"
        rec = json.loads([line for line in r.stdout.splitlines() if line.startswith("{")][-1])
        img = np.load(npy) if npy.exists() else None
    return rec, img, ""


def run_peer(name: str, variant: str, threads: int, repeat: int) -> tuple[dict | None, np.ndarray | None, str]:
    rec, img, why = run_script(*PEER_RUNS[name], variant, threads, repeat)
    if rec is None:
        return None, None, why
    raygen = rec.get("raygen", 0.0)
    shade = rec.get("shade", 0.0)
    trace = rec.get("trace", rec.get("render", 0.0))
    rec2 = {
        "peer": name, "load": rec.get("load"), "build": rec.get("build"), "first": rec.get("frame"),
        "steady": raygen + trace + shade + rec.get("readback", 0.0), "trace": trace, "shade": shade,
        "peak_rss_mib": rec.get("peak_rss_mib"), "rays": rec["rays"], "peer_mrays": rec.get("mrays_per_s"),
    }
    return rec2, img, ""


def agreement(ours: np.ndarray, theirs: np.ndarray) -> str:
    theirs = np.asarray(theirs, dtype=np.float32).reshape(ours.shape)
    diff = np.abs(ours - theirs).max(axis=-1)
    return f"max |diff| {diff.max():.2e}, {np.mean(diff > 1e-3) * 100:.3f}% of pixels > 1e-3"


def within(ours: int, theirs: int, percent: float) -> str:
    gap = (ours - theirs) / theirs * 100
    return f"{gap:+.2f}% ({'within' if abs(gap) <= percent else 'OUTSIDE'} {percent:g}%)"


def shadows(variant: str, threads: int, repeat: int, peers: list[str]) -> int:
    ours = run_phongtrace_shadows(variant, threads, repeat)
    rows, notes = [ours], []
    for name in peers:
        rec, _, why = run_script(*SHADOW_RUNS[name], variant, threads, repeat)
        if rec is None:
            notes.append(f"{name}: skipped ({why})")
            continue
        occluded = round(rec["occluded"] * rec["shadow_rays"])
        rows.append({"peer": f"{name} test_occlusions", "on": None, "off": None, "shadow": rec["shadow"],
                     "shadow_rays": rec["shadow_rays"], "occluded": occluded, "mrays": rec["shadow_mrays_per_s"]})
        notes.append(f"{name} shadow rays vs phongtrace: {ours['shadow_rays']} vs {rec['shadow_rays']}, "
                     f"{within(ours['shadow_rays'], rec['shadow_rays'], 3)}")
        notes.append(f"{name} occluded rays vs phongtrace: {ours['occluded']} vs {occluded}, "
                     f"{within(ours['occluded'], occluded, 10)}; the peer writes no image, so pixels are not compared")
    notes.append(f"phongtrace shadowed pixels (any light blocked): {ours['shadowed_pixels']}")
    print(f"## {variant}, three shadow-casting lights, {threads} threads, medians of {repeat}")
    print()
    print("| renderer | shadowed frame s | unshadowed frame s | shadowed / unshadowed | shadow s | shadow rays"
          " | occluded | shadow Mrays/s | phongtrace Mrays/s / this |")
    print("|---|---|---|---|---|---|---|---|---|")
    fmt = lambda x: "-" if x is None else f"{x:.4f}"  # noqa: E731
    for r in rows:
        ratio = "-" if r["off"] is None else f"{r['on'] / r['off']:.2f}x"
        print(f"| {r['peer']} | {fmt(r['on'])} | {fmt(r['off'])} | {ratio} | {fmt(r['shadow'])} | "
              f"{r['shadow_rays']} | {r['occluded'] / r['shadow_rays'] * 100:.2f}% | {r['mrays']:.1f} | "
              f"{ours['mrays'] / r['mrays']:.2f}x |")
    print()
    for n in notes:
        print(f"- {n}")
    return 0


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--variant", default="bunny", choices=["bunny", "knot_1m", "knot_4m"])
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--peers", default=None, help="comma-separated subset of " + ",".join(PEER_RUNS)
                    + " (with --shadows: of " + ",".join(SHADOW_RUNS) + "); default all")
    ap.add_argument("--shadows", action="store_true", help="shadow-ray throughput instead of the frame table")
    a = ap.parse_args(argv)
    if a.shadows:
        return shadows(a.variant, a.threads, a.repeat, [p for p in (a.peers or ",".join(SHADOW_RUNS)).split(",") if p])
    ours, image = run_phongtrace(a.variant, a.threads, a.repeat)
    rows = [ours]
    notes = []
    for name in [p for p in (a.peers or ",".join(PEER_RUNS)).split(",") if p]:
        rec, img, why = run_peer(name, a.variant, a.threads, a.repeat)
        if rec is None:
            notes.append(f"{name}: skipped ({why})")
            continue
        rows.append(rec)
        if img is not None and name in SHADED:
            notes.append(f"{name} image vs phongtrace: {agreement(image, img)}")
    print(f"## {a.variant}, {ours['rays']} camera rays, {a.threads} threads, medians of {a.repeat}")
    print()
    print("| renderer | build s | first frame s | steady frame s | Mrays/s (frame) | steady / phongtrace"
          " | peak RSS MiB | peer trace-only Mrays/s |")
    print("|---|---|---|---|---|---|---|---|")
    for r in rows:
        mr = r["rays"] / r["steady"] / 1e6 if r["steady"] else float("nan")
        ratio = r["steady"] / ours["steady"]
        fmt = lambda x: "-" if x is None else f"{x:.4f}"  # noqa: E731
        print(f"| {r['peer']} | {fmt(r['build'])} | {fmt(r['first'])} | {fmt(r['steady'])} | {mr:.1f} | "
              f"{ratio:.2f}x | {r['peak_rss_mib']:.0f} | {r.get('peer_mrays', '-')} |")
    print()
    for n in notes:
        print(f"- {n}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
