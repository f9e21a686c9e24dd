"""render_many on a real Dask cluster: two worker processes give exactly the local images, each
worker builds the BVH once, and killing a worker mid-batch costs only its frames."""

from __future__ import annotations

import os
import signal

import distributed  # the distributed extra is in the test extra: never skipped there
import numpy as np
import pytest

import phongtrace as pt


@pytest.fixture(scope="module")
def client():
    cluster = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
                                       silence_logs=50)
    with cluster, distributed.Client(cluster) as c:
        c.wait_for_workers(2, timeout=60)
        yield c


def batch(frames: int = 16, width: int = 96, height: int = 72):
    scene, _ = pt.default_scene()
    return scene, pt.orbit_cameras(scene, frames, width, height)


def test_cluster_renders_the_local_images_in_order(client):
    scene, cameras = batch()
    views = [pt.View(c, materials={0: pt.Material.preset("metal", (0.9, 0.6, 0.2))}) if i % 4 == 1 else c
             for i, c in enumerate(cameras)]
    local = pt.render_many(scene, views, spp=2, outputs=["color", "depth"], progress=False)
    remote = pt.render_many(scene, views, spp=2, outputs=["color", "depth"], client=client, progress=False)
    assert len(remote) == 16
    for a, b in zip(local, remote):
        assert np.array_equal(a.color, b.color) and np.array_equal(a.depth, b.depth)
    # The scene went to each worker once: one BVH build per worker, every other frame reused it.
    workers = {f.stats["worker"] for f in remote}
    builds = [f.stats["worker"] for f in remote if not f.stats["bvh_reused"]]
    assert workers <= set(client.scheduler_info()["workers"])
    assert len(builds) == len(set(builds)) <= 2


def test_a_worker_killed_mid_batch_costs_only_its_frames(client):
    # Heavy enough frames (about 0.1 s each on one core) that the batch is still running when the
    # worker dies.
    scene, cameras = batch(16, 200, 150)
    local = pt.render_many(scene, cameras, spp=16, progress=False)
    pids = client.run(os.getpid)
    killed = {}

    def kill_one(done: int, total: int) -> None:
        if done == 2 and not killed:
            busy = {w: keys for w, keys in client.processing().items() if keys and w in pids}
            victim = max(busy, key=lambda w: len(busy[w])) if busy else next(iter(pids))
            killed.update(worker=victim, held=busy.get(victim, ()), pending=total - done)
            os.kill(pids[victim], signal.SIGKILL)

    remote = pt.render_many(scene, cameras, spp=16, threads=1, client=client, progress=kill_one)
    assert killed and killed["pending"] > 0 and killed["held"]  # it died holding frames
    assert len(remote) == 16
    # Only frames finished before the kill can carry the dead worker's name; the rest were redone.
    assert sum(f.stats["worker"] == killed["worker"] for f in remote) <= 2
    for a, b in zip(local, remote):
        assert np.array_equal(a.color, b.color)
    # The nanny restarts the worker; the cluster is whole again for later tests.
    client.wait_for_workers(2, timeout=60)
