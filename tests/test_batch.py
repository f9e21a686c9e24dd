"""Batches in this process: render_many equals render frame by frame, builds the BVH once,
applies per-frame variations without touching the scene, and turntables write GIF and MP4."""

from __future__ import annotations

import numpy as np
import pytest
from PIL import Image

import phongtrace as pt

ALL = ["color", "depth", "normal", "instance_id", "primitive_id"]


@pytest.fixture
def scene_and_cameras():
    scene, _ = pt.default_scene()
    return scene, pt.orbit_cameras(scene, 6, 48, 36, elevation=25.0)


def test_render_many_equals_render_and_builds_once(scene_and_cameras):
    scene, cameras = scene_and_cameras
    frames = pt.render_many(scene, cameras, spp=2, outputs=ALL, seed=5, progress=False)
    assert [f.stats["bvh_reused"] for f in frames] == [False] + [True] * 5
    fresh, _ = pt.default_scene()
    for camera, frame in zip(cameras, frames):
        single = pt.render(fresh, camera, spp=2, outputs=ALL, seed=5)
        for name in ALL:
            assert np.array_equal(getattr(frame, name), getattr(single, name)), name
    # The orbit keeps the whole scene in view and actually turns.
    assert all((f.instance_id[[0, -1], :] == -1).all() for f in frames)
    assert not np.array_equal(frames[0].color, frames[3].color)


def test_views_change_lights_materials_and_background_for_one_frame(scene_and_cameras):
    scene, cameras = scene_and_cameras
    red = pt.Material.preset("metal", (0.9, 0.1, 0.1))
    lamp = [pt.DirectionalLight((0, -1, 0), 2.0)]
    views = [pt.View(cameras[0]), pt.View(cameras[0], lights=lamp), pt.View(cameras[0], materials={0: red}),
             pt.View(cameras[0], background=(1, 0, 1))]
    before = (list(scene.lights), scene.instances[0][1], scene.background)
    frames = pt.render_many(scene, views, progress=False)
    assert (scene.lights, scene.instances[0][1], scene.background) == before  # the scene is left as it was
    assert sum(not f.stats["bvh_reused"] for f in frames) == 1

    def changed(edit) -> np.ndarray:
        s, _ = pt.default_scene()
        edit(s)
        return pt.render(s, cameras[0]).color

    assert np.array_equal(frames[0].color, changed(lambda s: None))
    assert np.array_equal(frames[1].color, changed(lambda s: setattr(s, "lights", list(lamp))))
    assert np.array_equal(frames[2].color, changed(lambda s: s.set_material(0, red)))
    assert np.array_equal(frames[3].color, changed(lambda s: setattr(s, "background", (1, 0, 1))))


def test_a_failing_frame_leaves_the_scene_as_it_was(scene_and_cameras):
    scene, cameras = scene_and_cameras
    before = (list(scene.lights), scene.instances[1][1])
    with pytest.raises(ValueError, match="spp must be >= 1"):
        pt.render_many(scene, [pt.View(cameras[0], lights=[], materials={1: pt.Material()})], spp=0)
    assert (scene.lights, scene.instances[1][1]) == before
    with pytest.raises(ValueError, match=r"materials: no instance id 7, the scene has ids 0\.\.1"):
        pt.render_many(scene, [pt.View(cameras[0], materials={7: pt.Material()})])


def test_progress_callable_and_quiet_when_not_a_terminal(scene_and_cameras, capsys):
    scene, cameras = scene_and_cameras
    calls = []
    pt.render_many(scene, cameras, progress=lambda done, total: calls.append((done, total)))
    assert calls == [(i, 6) for i in range(1, 7)]
    pt.render_many(scene, cameras)  # stderr is captured, so not a terminal: no bar
    assert capsys.readouterr().err == ""
    pt.render_many(scene, cameras[:2], progress=True)  # forced on: finishes with the total
    assert "2/2" in capsys.readouterr().err


def test_render_many_checks_its_arguments(scene_and_cameras):
    scene, cameras = scene_and_cameras
    with pytest.raises(TypeError, match=r"views\[1\] must be a phongtrace.Camera or phongtrace.View, got str"):
        pt.render_many(scene, [cameras[0], "front"])
    with pytest.raises(TypeError, match="scene must be a phongtrace.Scene"):
        pt.render_many(cameras, cameras)
    with pytest.raises(TypeError, match=r"lights\[0\] must be a phongtrace light"):
        pt.View(cameras[0], lights=["sun"])
    with pytest.raises(TypeError, match=r"materials\[0\] must be a phongtrace.Material"):
        pt.View(cameras[0], materials={0: "red"})
    assert pt.render_many(scene, []) == []


def test_turntable_writes_an_animated_gif(tmp_path):
    scene, _ = pt.default_scene()
    frames = pt.turntable(scene, tmp_path / "spin.gif", frames=5, width=40, height=30, progress=False)
    with Image.open(tmp_path / "spin.gif") as gif:
        assert gif.n_frames == 5 and gif.size == (40, 30) and gif.info["loop"] == 0
    assert len(frames) == 5


def test_turntable_writes_an_mp4_through_imageio(tmp_path):
    import imageio.v2 as imageio  # the video extra, in the test extra: never skipped there

    scene, _ = pt.default_scene()
    pt.turntable(scene, tmp_path / "spin.mp4", frames=6, width=64, height=48, fps=6, progress=False)
    with imageio.get_reader(tmp_path / "spin.mp4") as video:
        shots = [frame for frame in video]
    assert len(shots) == 6 and shots[0].shape == (48, 64, 3)


def test_cli_turntable(tmp_path):
    from phongtrace.cli import main

    out = tmp_path / "t.gif"
    assert main(["turntable", "-o", str(out), "--frames", "3", "--width", "32", "--height", "24"]) == 0
    with Image.open(out) as gif:
        assert gif.n_frames == 3
