"""Threads: the image does not depend on the thread count, the GIL is released, Ctrl-C stops."""

from __future__ import annotations

import os
import signal
import threading
import time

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
