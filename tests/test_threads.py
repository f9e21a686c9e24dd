"""Threads: the image does not depend on the thread count, the GIL is released, Ctrl-C stops,
and one scene renders on many Python threads at once."""

from __future__ import annotations

import os
import signal
import threading
import time
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest

import phongtrace as pt

ALL = ["color", "depth", "normal", "instance_id", "primitive_id"]


def test_image_identical_for_one_and_two_threads():
    scene, camera = pt.default_scene(161, 97)  # sizes that do not divide into 8x8 tiles
    one = pt.render(scene, camera, spp=4, outputs=ALL, threads=1, seed=3)
    two = pt.render(scene, camera, spp=4, outputs=ALL, threads=2, seed=3)
    assert one.stats["threads"] == 1 and two.stats["threads"] == 2
    for name in ALL:
        np.testing.assert_array_equal(getattr(one, name), getattr(two, name), err_msg=name)


def test_gil_is_released_while_rendering():
    scene, camera = pt.default_scene(320, 240)
    pt.render(scene, camera)  # build the BVH first: the window below covers rendering only
    window: dict[str, float] = {}

    def work() -> None:
        window["start"] = time.perf_counter()
        pt.render(scene, camera, spp=64, threads=1)
        window["end"] = time.perf_counter()

    worker = threading.Thread(target=work)
    ticks: list[float] = []
    worker.start()
    while worker.is_alive():
        ticks.append(time.perf_counter())
    worker.join()
    # Python code on this thread kept running during the render (skip the first and last 20 ms).
    inside = [t for t in ticks if window["start"] + 0.02 < t < window["end"] - 0.02]
    assert window["end"] - window["start"] > 0.1, "render too short to tell"
    assert len(inside) > 1000


def test_progress_is_reported_and_reaches_the_end():
    scene, camera = pt.default_scene(200, 160)
    calls: list[tuple[int, int]] = []
    pt.render(scene, camera, spp=64, threads=1, progress=lambda done, total: calls.append((done, total)))
    assert calls, "a render of several tenths of a second reports progress"
    done = [d for d, _ in calls]
    assert done == sorted(done) and all(t == 160 for _, t in calls) and done[-1] <= 160


def test_exception_in_progress_callback_stops_the_render():
    scene, camera = pt.default_scene(200, 160)

    def boom(done: int, total: int) -> None:
        raise RuntimeError("stop here")

    with pytest.raises(RuntimeError, match="stop here"):
        pt.render(scene, camera, spp=256, progress=boom)


def test_ctrl_c_interrupts_a_long_render():
    scene, camera = pt.default_scene(1600, 1200)
    pt.render(pt.default_scene(8, 8)[0], pt.Camera(width=8, height=8))  # warm up
    timer = threading.Timer(0.3, os.kill, (os.getpid(), signal.SIGINT))
    start = time.perf_counter()
    timer.start()
    with pytest.raises(KeyboardInterrupt):
        pt.render(scene, camera, spp=1024)  # about two billion rays: minutes if not interrupted
    elapsed = time.perf_counter() - start
    timer.cancel()
    assert elapsed < 5.0
    # The scene is still usable afterwards.
    assert pt.render(scene, pt.Camera(width=8, height=8)).color.shape == (8, 8, 3)


def _views(scene: pt.Scene) -> list[dict]:
    """Eight different renders of one scene: cameras, samples, outputs, arithmetic."""
    cameras = pt.orbit_cameras(scene, 4, 64, 48)
    return [
        {"camera": cameras[0]},
        {"camera": cameras[1], "spp": 4, "seed": 5},
        {"camera": cameras[2], "outputs": ALL},
        {"camera": cameras[3], "outputs": ["color", "diffuse", "light:1"]},
        {"camera": cameras[0], "spp": 8, "tolerance": 0.05},
        {"camera": cameras[1], "precision": "f64"},
        {"camera": cameras[2], "layout": "cwbvh", "outputs": ["color", "depth"]},
        {"camera": cameras[3], "spp": 2, "max_depth": 0},
    ]


def _render(scene: pt.Scene, view: dict, **extra) -> pt.Frame:
    options = {k: v for k, v in view.items() if k != "camera"}
    return pt.render(scene, view["camera"], threads=1, **options, **extra)


def _assert_same(a: pt.Frame, b: pt.Frame) -> None:
    assert a.outputs == b.outputs
    for name in a.outputs:
        np.testing.assert_array_equal(a[name], b[name], err_msg=name)


def test_eight_threads_rendering_one_scene_get_the_serial_images():
    views = _views(pt.default_scene(8, 8)[0])
    serial = [_render(pt.default_scene(8, 8)[0], v) for v in views]
    scene = pt.default_scene(8, 8)[0]  # its BVH not built yet: the first render builds it for all
    with ThreadPoolExecutor(8) as pool:
        frames = list(pool.map(lambda v: _render(scene, v), views * 2))
    for view, frame in zip(views * 2, frames):
        _assert_same(frame, serial[views.index(view)])
    assert sum(not f.stats["bvh_reused"] for f in frames if f.stats["precision"] == "f32") == 1


def test_add_mesh_during_renders_waits_for_them():
    scene, camera = pt.default_scene(200, 160)
    pt.render(scene, camera)  # the BVH is built: the renders below are all rendering
    before = pt.render(scene, camera, spp=64, threads=1)
    started = [threading.Event() for _ in range(8)]
    reported = [0.0] * 8  # when each render last reported progress

    def work(i: int) -> pt.Frame:
        def progress(done: int, total: int) -> None:
            reported[i] = time.perf_counter()
            started[i].set()

        return pt.render(scene, camera, spp=64, threads=1, progress=progress)

    count = len(scene.instances)
    triangle = pt.Mesh([[-9, -9, -1], [9, -9, -1], [0, 9, -1]], [[0, 1, 2]])
    with ThreadPoolExecutor(8) as pool:
        futures = [pool.submit(work, i) for i in range(8)]
        assert all(e.wait(20) for e in started), "every render reports progress while it runs"
        iid = scene.add_mesh(triangle)
        added = time.perf_counter()
    assert added >= max(reported)  # add_mesh returned only once every render had stopped reporting
    for f in futures:
        _assert_same(f.result(), before)
    # Renders after it see the new triangle behind the cow.
    assert iid == count and iid in pt.render(scene, camera, outputs=["instance_id"]).instance_id


def test_lights_and_materials_change_while_renders_run():
    # A render reads the scene's lights and materials once, when it starts: changing them from
    # another thread meanwhile neither fails nor changes that render's image.
    scene, camera = pt.default_scene(200, 160)
    before = pt.render(scene, camera, spp=64, threads=1)
    started = [threading.Event() for _ in range(8)]

    def work(i: int) -> pt.Frame:
        return pt.render(scene, camera, spp=64, threads=1, progress=lambda done, total: started[i].set())

    with ThreadPoolExecutor(8) as pool:
        futures = [pool.submit(work, i) for i in range(8)]
        assert all(e.wait(20) for e in started)
        scene.add_light(pt.PointLight((0.0, 3.0, 3.0), 2.0))
        scene.set_material(0, pt.Material(diffuse=(0.9, 0.1, 0.1)))
    for f in futures:
        _assert_same(f.result(), before)
    after = pt.render(scene, camera, spp=64, threads=1)
    assert not np.array_equal(after.color, before.color)


def test_add_mesh_from_inside_a_render_raises_instead_of_waiting_for_itself():
    scene, camera = pt.default_scene(200, 160)
    pt.render(scene, camera)
    triangle = pt.Mesh([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 2]])

    def add(done: int, total: int) -> None:
        scene.add_mesh(triangle)

    count = len(scene.instances)
    with pytest.raises(RuntimeError, match="add_mesh cannot be called while this thread renders the scene"):
        pt.render(scene, camera, spp=64, threads=1, progress=add)
    assert len(scene.instances) == count
    # A render from inside a render (a progress callback) runs; a mesh added later still goes in.
    inner: list[pt.Frame] = []
    pt.render(scene, camera, spp=64, threads=1,
              progress=lambda d, t: inner.append(pt.render(scene, pt.Camera(width=4, height=4))) if not inner else None)
    assert inner and inner[0].color.shape == (4, 4, 3)
    assert scene.add_mesh(triangle) == count
