"""render_many against single renders: what a batch costs beyond the BVH builds it saves.

    python benches/bench_batch.py --frames 100 --width 320 --height 240 --repeat 3

The peers' bunny scene (Stanford bunny, 69,451 triangles, its lights and material) seen by
``--frames`` orbit cameras. ``singles`` renders each camera from a fresh copy of the scene, so
every frame builds its own BVH, as a loop of independent ``pt.render`` calls would; ``batch`` is
one ``pt.render_many`` over the same cameras (one build). The acceptance bound of issue 7 is

    batch <= 1.1 x (singles - builds saved),   builds saved = sum of the singles' builds - the batch's build

Times are wall seconds in process, medians of ``--repeat`` alternated runs. The images are
checked equal before anything is timed.
"""

from __future__ import annotations

import argparse
import pickle
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_scene import load_bench  # noqa: E402

import phongtrace as pt  # noqa: E402


def singles(scene: pt.Scene, cameras: list, threads: int | None) -> tuple[float, float, list]:
    """Wall time of one fresh-scene render per camera, and the BVH build time inside it."""
    fresh = [pickle.loads(pickle.dumps(scene)) for _ in cameras]  # unbuilt copies, made untimed
    total = builds = 0.0
    frames = []
    for s, camera in zip(fresh, cameras):
        t0 = time.perf_counter()
        frame = pt.render(s, camera, threads=threads)
        total += time.perf_counter() - t0
        builds += frame.stats["build_s"]
        frames.append(frame)
    return total, builds, frames


def batch(scene: pt.Scene, cameras: list, threads: int | None) -> tuple[float, float, list]:
    """Wall time of one render_many over every camera, from an unbuilt scene, and its one build."""
    s = pickle.loads(pickle.dumps(scene))
    t0 = time.perf_counter()
    frames = pt.render_many(s, cameras, threads=threads, progress=False)
    total = time.perf_counter() - t0
    return total, sum(f.stats["build_s"] for f in frames), frames


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--variant", default="bunny")
    parser.add_argument("--frames", type=int, default=100)
    parser.add_argument("--width", type=int, default=320)
    parser.add_argument("--height", type=int, default=240)
    parser.add_argument("--threads", type=int, default=None)
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()

    scene, _, _ = load_bench(args.variant)
    cameras = pt.orbit_cameras(scene, args.frames, args.width, args.height, elevation=15.0)

    # Correctness before timing: the batch gives exactly the single renders' images.
    _, _, one = singles(scene, cameras[:5], args.threads)
    _, _, many = batch(scene, cameras[:5], args.threads)
    assert all(np.array_equal(a.color, b.color) for a, b in zip(one, many)), "render_many differs from render"
    assert [f.stats["bvh_reused"] for f in many] == [False] + [True] * 4

    runs: dict[str, list] = {"singles": [], "single_builds": [], "batch": [], "batch_build": []}
    for _ in range(args.repeat):
        s_total, s_builds, _ = singles(scene, cameras, args.threads)
        b_total, b_build, _ = batch(scene, cameras, args.threads)
        runs["singles"].append(s_total)
        runs["single_builds"].append(s_builds)
        runs["batch"].append(b_total)
        runs["batch_build"].append(b_build)
    med = {k: statistics.median(v) for k, v in runs.items()}
    saved = med["single_builds"] - med["batch_build"]
    bound = med["singles"] - saved
    ratio = med["batch"] / bound
    n = args.frames
    print(f"{args.variant}: {scene.triangle_count} triangles, {n} frames at {args.width}x{args.height}, "
          f"threads={args.threads or 'all'}, medians of {args.repeat}")
    print(f"  singles  {med['singles']:.3f} s ({med['singles'] / n * 1e3:.2f} ms/frame), "
          f"of which BVH builds {med['single_builds']:.3f} s ({med['single_builds'] / n * 1e3:.2f} ms each)")
    print(f"  batch    {med['batch']:.3f} s ({med['batch'] / n * 1e3:.2f} ms/frame), "
          f"of which its one BVH build {med['batch_build']:.3f} s")
    print(f"  singles - builds saved = {bound:.3f} s; batch / that = {ratio:.3f} (bound 1.1)")
    rounded = {k: [round(x, 3) for x in v] for k, v in runs.items()}
    print(f"  every run: singles {rounded['singles']}, batch {rounded['batch']}")
    return 0 if ratio <= 1.1 else 1


if __name__ == "__main__":
    sys.exit(main())
