"""Two builds of phongtrace side by side: the same frames, alternated, in one command.

Each build runs in its own long-lived process (a venv's python with that build installed); the
driver asks them in turn, ``--rounds`` times per case, alternating which goes first, and each
answer is the fastest of ``--repeat`` renders. Alternating at this grain cancels the slow drifts of
a shared machine that make two criterion runs minutes apart differ by 10-20%.

    python benches/bench_ab.py /path/to/before/bin/python /path/to/after/bin/python --rounds 15

Prints a Markdown table: per case the median and the minimum over rounds, and after/before.
Cases: the benchmark bunny at 1080p (``bench_scene.py``), plain (lanes), per-term outputs and a
mirror (one hit at a time), three shadow-casting lights, 4 spp, and ``spots200``: its ambient light
and 200 narrow spot lights (6-degree half-angle cones on a dome, aimed at random points of its box:
the scene of the criterion ``lights`` group, same generator), the many-lights case of issue 17
that a build before light selection shades at every hit. ``shadows_directional``, ``shadows_point``
and ``shadows_spot`` (not run unless named in ``--cases``) have only that one light casting.
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
from pathlib import Path

CASES = ("plain", "terms", "shadows", "mirror", "spp4", "spots200")

WORKER = r"""
import dataclasses, math, sys, time
import numpy as np
sys.path.insert(0, sys.argv[1])
import phongtrace as pt
from bench_scene import load_bench
threads, repeat = int(sys.argv[2]), int(sys.argv[3])


# The ambient light of `scene` and `n` spots, placed as benches/lights.rs places them (its xorshift64*).
def spots(scene, n=200, cutoff=6.0):
    mask, state = (1 << 64) - 1, [0x5907_0000 + n]

    def next_():
        x = state[0]
        x ^= x >> 12
        x ^= (x << 25) & mask
        x ^= x >> 27
        state[0] = x
        return (((x * 0x2545_F491_4F6C_DD1D) & mask) >> 11) / float(1 << 53)

    lo, hi = (np.asarray(b, dtype=float) for b in scene.bounds())
    centre, radius = (lo + hi) / 2, float(np.linalg.norm(hi - lo))
    scene.lights = [l for l in scene.lights if isinstance(l, pt.AmbientLight)]
    for _ in range(n):
        azimuth, height = next_() * math.tau, 0.2 + 0.8 * next_()
        flat = math.sqrt(1 - height * height)
        at = centre + radius * np.array([flat * math.cos(azimuth), height, flat * math.sin(azimuth)])
        aim = lo + (hi - lo) * np.array([next_(), next_(), next_()])
        scene.add_light(pt.SpotLight(at, aim - at, 2.0, cutoff=cutoff, exponent=2.0,
                                     attenuation=(1.0, 0.0, 0.1)))
    return scene


s, c, _ = load_bench("bunny")
narrow = spots(load_bench("bunny")[0])
shadowed, _, _ = load_bench("bunny")
shadowed.lights = [dataclasses.replace(l, cast_shadows=True) if hasattr(l, "cast_shadows") else l
                   for l in shadowed.lights]
def casting(kind):
    scene, _, _ = load_bench("bunny")
    scene.lights = [dataclasses.replace(l, cast_shadows=True)
                    if type(l).__name__.lower() == kind + "light" else l for l in scene.lights]
    return scene


alone = {kind: casting(kind) for kind in ("directional", "point", "spot")}
mirror, _, _ = load_bench("bunny")
mirror.set_material(0, pt.Material(diffuse=0.6, specular=0.3, reflectivity=0.3))
cases = {
    "plain": lambda: pt.render(s, c, threads=threads),
    "terms": lambda: pt.render(s, c, threads=threads, outputs=["color", "diffuse"]),
    "shadows": lambda: pt.render(shadowed, c, threads=threads),
    "mirror": lambda: pt.render(mirror, c, threads=threads, max_depth=1),
    "spp4": lambda: pt.render(s, c, threads=threads, spp=4),
    "spots200": lambda: pt.render(narrow, c, threads=threads),
}
for kind, scene in alone.items():
    cases["shadows_" + kind] = lambda scene=scene: pt.render(scene, c, threads=threads)
for f in cases.values():
    f()
print("ready", flush=True)
for line in sys.stdin:
    f = cases[line.strip()]
    times = []
    for _ in range(repeat):
        t = time.perf_counter(); f(); times.append(time.perf_counter() - t)
    print(min(times), flush=True)
"""


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("before", help="python of the environment with the baseline build")
    ap.add_argument("after", help="python of the environment with the build to compare")
    ap.add_argument("--rounds", type=int, default=15)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--cases", default=",".join(CASES))
    a = ap.parse_args(argv)
    here = str(Path(__file__).resolve().parent)
    procs = {}
    for side in ("before", "after"):
        procs[side] = subprocess.Popen(
            [getattr(a, side), "-c", WORKER, here, str(a.threads), str(a.repeat)],
            stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
        if procs[side].stdout.readline().strip() != "ready":
            print(f"{side}: the worker did not start", file=sys.stderr)
            return 1
    cases = [c for c in a.cases.split(",") if c]
    times: dict[tuple[str, str], list[float]] = {}
    for case in cases:
        for r in range(a.rounds):
            for side in ("before", "after") if r % 2 == 0 else ("after", "before"):
                p = procs[side]
                p.stdin.write(case + "\n")
                p.stdin.flush()
                times.setdefault((case, side), []).append(float(p.stdout.readline()))
    for p in procs.values():
        p.stdin.close()
        p.wait()
    print(f"{a.rounds} alternated rounds, min of {a.repeat} renders each, {a.threads} threads, bunny 1080p")
    print()
    print("| case | before median ms | after median ms | after/before | before min ms | after min ms | after/before |")
    print("|---|---|---|---|---|---|---|")
    for case in cases:
        b, f = times[(case, "before")], times[(case, "after")]
        mb, mf = statistics.median(b), statistics.median(f)
        print(f"| {case} | {mb * 1e3:.2f} | {mf * 1e3:.2f} | {mf / mb:.3f} | {min(b) * 1e3:.2f} | "
              f"{min(f) * 1e3:.2f} | {min(f) / min(b):.3f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
