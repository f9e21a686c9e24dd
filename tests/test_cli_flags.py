"""The render command's scene, camera and output flags, each checked against the library call it
stands for: --smooth, --shadows, --preset, --tolerance, --eye/--target/--up/--fov, --outputs (.npy
or one EXR, whose A and Z channels are alpha and depth_z) and their errors (exit status 2)."""

from __future__ import annotations

import dataclasses
import json
import subprocess
import sys

import numpy as np
import pytest
from PIL import Image

import phongtrace as pt
from conftest import icosphere
from phongtrace.cli import SMOOTH_DEG, TOLERANCE_SPP, main

W, H = 64, 48


def write_obj(path, *objects: tuple[str, pt.Mesh, str | None]) -> None:
    """An OBJ of ``v`` and ``f`` lines only (no normals: the faceted file a user brings), one
    ``o`` per object, ``usemtl`` for those given a material name (from ``<stem>.mtl``)."""
    lines = [f"mtllib {path.stem}.mtl"] if any(m for _, _, m in objects) else []
    base = 1
    for name, mesh, material in objects:
        lines.append(f"o {name}")
        lines += [f"v {x!r} {y!r} {z!r}" for x, y, z in mesh.vertices.astype(float).tolist()]
        if material:
            lines.append(f"usemtl {material}")
        lines += ["f " + " ".join(str(i) for i in face) for face in (mesh.faces + base).tolist()]
        base += len(mesh.vertices)
    path.write_text("\n".join(lines) + "\n")


def box(lo, hi) -> pt.Mesh:
    """An axis-aligned box, 8 shared vertices, faces wound outward."""
    v = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    f = [[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1],
         [2, 3, 7], [2, 7, 6], [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]]
    return pt.Mesh(v, f)


def flat(mesh: pt.Mesh) -> pt.Mesh:
    """The mesh as a file without vn gives it: positions and faces only."""
    return pt.Mesh(mesh.vertices, mesh.faces)


def cli_scene(meshes, width=W, height=H) -> tuple[pt.Scene, pt.Camera]:
    """What ``phongtrace render model.obj`` renders: the OBJ's meshes, framed, under the default rig."""
    scene = pt.Scene()
    scene.background = (0.05, 0.05, 0.08)
    for mesh, material in meshes:
        scene.add_mesh(mesh, material)
    camera = pt.frame_camera(scene, width, height)
    pt.add_default_rig(scene, camera)
    return scene, camera


def run(tmp_path, *args: str, out: str = "out.png") -> dict[str, np.ndarray]:
    """Runs ``phongtrace render ... -o tmp_path/out`` in this process; returns the .npy files beside the image."""
    path = tmp_path / out
    assert main(["render", *args, "-o", str(path), "--width", str(W), "--height", str(H)]) == 0
    return {p.name[len(path.stem) + 1:-4]: np.load(p) for p in tmp_path.glob(f"{path.stem}.*.npy")}


def refused(capsys, *args: str) -> str:
    """Runs the command and returns stderr, checking it stopped as argparse stops on a bad flag."""
    with pytest.raises(SystemExit) as stop:
        main(list(args))
    assert stop.value.code == 2
    err = capsys.readouterr().err
    assert "usage: phongtrace" in err and "Traceback" not in err
    return err


@pytest.fixture()
def sphere_obj(tmp_path):
    path = tmp_path / "ball.obj"
    write_obj(path, ("ball", icosphere(2), None))
    return path


def test_help_lists_every_flag_with_its_help():
    r = subprocess.run([sys.executable, "-m", "phongtrace", "render", "--help"], capture_output=True, text=True,
                       timeout=60)
    assert r.returncode == 0
    for flag in ("--smooth [CREASE_DEG]", "--shadows", "--preset", "--tolerance T", "--eye X,Y,Z", "--target X,Y,Z",
                 "--up X,Y,Z", "--fov DEG", "--camera FILE", "--outputs NAME,...", "--outputs-format {npy,exr}"):
        assert f"  {flag}" in r.stdout, flag
    for name in [*pt.PRESETS, *pt.OUTPUTS, "light:<index>", f"default {SMOOTH_DEG:g}", f"budget {TOLERANCE_SPP}"]:
        assert name in r.stdout, name
    from phongtrace.cli import _parser

    commands = _parser()._subparsers._group_actions[0].choices
    for command in ("render", "turntable"):
        for action in commands[command]._actions:
            assert action.help, (command, action.dest)
        assert {"smooth", "shadows", "preset"} <= {a.dest for a in commands[command]._actions}


def test_smooth_gives_a_faceted_obj_the_normals_of_with_smooth_normals(tmp_path, sphere_obj):
    ball = flat(icosphere(2))
    faceted = run(tmp_path, str(sphere_obj), "--outputs", "color,normal,position", out="faceted.png")
    # The model's path right after --smooth is the model, not the angle.
    smooth = run(tmp_path, "--smooth", str(sphere_obj), "--outputs", "color,normal,position", out="smooth.png")
    scene, camera = cli_scene([(ball.with_smooth_normals(SMOOTH_DEG), pt.Material())])
    want = pt.render(scene, camera, outputs=["color", "normal", "position"])
    for name in ("color", "normal", "position"):
        assert np.array_equal(smooth[name], want[name], equal_nan=True), name
    assert not np.array_equal(smooth["color"], faceted["color"])
    # Smooth normals point away from the centre; facet normals only roughly.
    hit = np.isfinite(smooth["position"][..., 0])
    radial = smooth["position"][hit] / np.linalg.norm(smooth["position"][hit], axis=1, keepdims=True)
    smooth_err = np.degrees(np.arccos(np.clip(np.sum(smooth["normal"][hit] * radial, 1), -1, 1)))
    facet_err = np.degrees(np.arccos(np.clip(np.sum(faceted["normal"][hit] * radial, 1), -1, 1)))
    assert np.median(smooth_err) < 1.0 < np.median(facet_err)
    assert len(np.unique(faceted["normal"][hit], axis=0)) <= 320 < len(np.unique(smooth["normal"][hit], axis=0))


def test_smooth_angle_keeps_a_box_faceted_and_reaches_scene_files(tmp_path):
    cube = box((-1, -1, -1), (1, 1, 1))
    write_obj(tmp_path / "box.obj", ("box", cube, None))
    plain = run(tmp_path, str(tmp_path / "box.obj"), "--outputs", "normal", out="plain.png")
    kept = run(tmp_path, str(tmp_path / "box.obj"), "--smooth", "--outputs", "normal", out="kept.png")
    rounded = run(tmp_path, str(tmp_path / "box.obj"), "--smooth", "180", "--outputs", "normal", out="round.png")
    assert np.array_equal(kept["normal"], plain["normal"])  # 90-degree edges stay sharp at 30
    assert not np.allclose(rounded["normal"], plain["normal"], atol=0.1)
    # A scene file's mesh without normals is smoothed too.
    scene = pt.Scene()
    scene.add_mesh(flat(icosphere(1)), pt.Material.preset("plastic", (0.8, 0.4, 0.2)))
    scene.add_light(pt.PointLight((2, 3, 4)))
    camera = pt.Camera(eye=(0, 0.5, 3), width=W, height=H)
    pt.save_scene(tmp_path / "s.json", scene, camera)
    got = run(tmp_path, str(tmp_path / "s.json"), "--smooth", "25", "--outputs", "color", out="s.png")
    smoothed = pt.Scene()
    smoothed.add_mesh(flat(icosphere(1)).with_smooth_normals(25), pt.Material.preset("plastic", (0.8, 0.4, 0.2)))
    smoothed.lights = list(scene.lights)
    assert np.array_equal(got["color"], pt.render(smoothed, camera).color)
    assert not np.array_equal(got["color"], pt.render(scene, camera).color)


def test_shadows_make_every_light_cast_and_darken_the_floor(tmp_path):
    floor = box((-3, -0.1, -3), (3, 0, 3))
    block = box((-0.5, 0.8, -0.5), (0.5, 1.3, 0.5))  # floats above the floor: its shadows are in view
    write_obj(tmp_path / "table.obj", ("floor", floor, None), ("block", block, None))
    lit = run(tmp_path, str(tmp_path / "table.obj"), "--outputs", "color", out="lit.png")["color"]
    shaded = run(tmp_path, str(tmp_path / "table.obj"), "--shadows", "--outputs", "color", out="shaded.png")["color"]
    scene, camera = cli_scene([(floor, pt.Material()), (block, pt.Material())])
    assert sum(isinstance(light, pt.AmbientLight) for light in scene.lights) == 1
    scene.lights = [light if isinstance(light, pt.AmbientLight) else dataclasses.replace(light, cast_shadows=True)
                    for light in scene.lights]
    assert np.array_equal(shaded, pt.render(scene, camera).color)
    assert np.all(shaded <= lit + 1e-6)
    assert (lit - shaded).max() > 0.2 and np.count_nonzero(np.any(lit - shaded > 0.05, axis=-1)) >= 15


def test_eye_target_up_and_fov_move_the_camera_as_pt_camera_does(tmp_path, sphere_obj):
    ball = flat(icosphere(2))
    args = ["--eye", "3,2,-4", "--target", "0,0.2,0", "--up", "0,1,0.1", "--fov", "30", "--outputs", "color,depth"]
    moved = run(tmp_path, str(sphere_obj), *args, out="moved.png")
    default = run(tmp_path, str(sphere_obj), "--outputs", "color", out="default.png")
    scene, auto = cli_scene([(ball, pt.Material())])  # the lights stay where the framing put them
    camera = pt.Camera(eye=(3, 2, -4), target=(0, 0.2, 0), up=(0, 1, 0.1), fov=30, width=W, height=H)
    want = pt.render(scene, camera, outputs=["color", "depth"])
    assert np.array_equal(moved["color"], want.color) and np.array_equal(moved["depth"], want.depth)
    assert not np.array_equal(moved["color"], default["color"])
    # --fov alone keeps the framed eye and target: a narrower view of the same place.
    zoomed = run(tmp_path, str(sphere_obj), "--fov", "20", "--outputs", "color", out="zoom.png")
    near = pt.Camera(eye=auto.eye, target=auto.target, up=auto.up, fov=20, width=W, height=H)
    assert np.array_equal(zoomed["color"], pt.render(scene, near).color)
    # The image itself is the colour output, sRGB-encoded.
    assert np.array_equal(np.asarray(Image.open(tmp_path / "moved.png")), want.to_srgb8())


def test_outputs_are_written_beside_the_image_as_render_gives_them(tmp_path, sphere_obj):
    names = ["depth_z", "normal", "alpha", "position", "albedo", "instance_id", "sample_count", "diffuse", "light:1"]
    got = run(tmp_path, str(sphere_obj), "--spp", "4", "--outputs", ",".join(names))
    assert sorted(got) == sorted(n.replace(":", "_") for n in names)
    scene, camera = cli_scene([(flat(icosphere(2)), pt.Material())])
    want = pt.render(scene, camera, spp=4, outputs=["color", *names])
    for name in names:
        a, b = got[name.replace(":", "_")], want[name]
        assert a.dtype == b.dtype and np.array_equal(a, b, equal_nan=True), name
    assert 0 < want.alpha.mean() < 1 and np.isinf(want.depth_z).any()  # misses and edges are in the picture


def test_exr_output_holds_alpha_as_a_and_planar_depth_as_z(tmp_path, sphere_obj):
    import OpenEXR as openexr  # in the test extra

    main(["render", str(sphere_obj), "-o", str(tmp_path / "img.png"), "--width", str(W), "--height", str(H),
          "--spp", "4", "--outputs", "depth_z,alpha,depth,normal", "--outputs-format", "exr"])
    assert not list(tmp_path.glob("*.npy"))
    with openexr.File(str(tmp_path / "img.exr"), separate_channels=True) as exr:
        channels = {name: c.pixels for name, c in exr.channels().items()}
    assert sorted(channels) == ["A", "B", "G", "N.X", "N.Y", "N.Z", "R", "Z", "depth"]
    scene, camera = cli_scene([(flat(icosphere(2)), pt.Material())])
    want = pt.render(scene, camera, spp=4, outputs=["color", "depth_z", "alpha", "depth", "normal"])
    assert np.array_equal(channels["A"], want.alpha) and 0 < want.alpha.mean() < 1
    assert np.array_equal(channels["Z"], want.depth_z) and np.isinf(channels["Z"]).any()
    assert np.array_equal(channels["depth"], want.depth) and not np.array_equal(want.depth, want.depth_z)
    # With A, RGB is premultiplied, as EXR expects: the colour without the background's share.
    premultiplied = want.color - (1 - want.alpha[..., None]) * np.float32(want.background)
    for i, c in enumerate("RGB"):
        assert np.array_equal(channels[c], want.premultiplied()[..., i])
        np.testing.assert_allclose(channels[c], premultiplied[..., i], atol=1e-7)
    assert np.all(channels["R"][want.alpha == 0] == 0) and want.background != (0.0, 0.0, 0.0)


def test_save_exr_writes_every_float_output(tmp_path):
    """Frame.save_exr itself (frame.py): alpha as A, depth_z as Z and the ray distance as depth,
    the vector outputs as layers, terms by name; integer outputs are left to .npy/.npz."""
    import OpenEXR as openexr

    scene, camera = pt.default_scene(40, 30)
    names = ["color", "alpha", "depth_z", "depth", "normal", "position", "albedo", "uv", "specular", "light:2",
             "primitive_id", "sample_count"]
    frame = pt.render(scene, camera, spp=2, outputs=names)
    frame.save_exr(tmp_path / "all.exr")
    with openexr.File(str(tmp_path / "all.exr"), separate_channels=True) as exr:
        channels = {name: c.pixels for name, c in exr.channels().items()}
    want = {"R": frame.premultiplied()[..., 0], "A": frame.alpha, "Z": frame.depth_z, "depth": frame.depth}
    for layer, output, components in (("N", "normal", "XYZ"), ("P", "position", "XYZ"), ("albedo", "albedo", "RGB"),
                                      ("uv", "uv", "UV"), ("specular", "specular", "RGB"),
                                      ("light_2", "light:2", "RGB")):
        want |= {f"{layer}.{c}": frame[output][..., i] for i, c in enumerate(components)}
    assert set(want) | {"G", "B"} == set(channels)
    for name, value in want.items():
        assert np.array_equal(channels[name], value, equal_nan=True), name
    # Without depth_z, Z stays the ray distance.
    pt.render(scene, camera, outputs=["color", "depth"]).save_exr(tmp_path / "d.exr")
    with openexr.File(str(tmp_path / "d.exr"), separate_channels=True) as exr:
        assert np.array_equal(exr.channels()["Z"].pixels, frame.depth) and "depth" not in exr.channels()


def test_tolerance_adapts_the_spp_budget(tmp_path, sphere_obj, capsys):
    got = run(tmp_path, str(sphere_obj), "--tolerance", "0.02", "--spp", "32", "--outputs", "color,sample_count")
    scene, camera = cli_scene([(flat(icosphere(2)), pt.Material())])
    want = pt.render(scene, camera, spp=32, tolerance=0.02, outputs=["color", "sample_count"])
    assert np.array_equal(got["color"], want.color) and np.array_equal(got["sample_count"], want.sample_count)
    assert got["sample_count"].min() == 4 and got["sample_count"].max() == 32  # flat areas stop early
    capsys.readouterr()
    run(tmp_path, str(sphere_obj), "--tolerance", "0.02", out="budget.png")
    assert f"spp {TOLERANCE_SPP})" in capsys.readouterr().out


def test_preset_tints_by_each_objects_mtl_diffuse(tmp_path):
    (tmp_path / "pair.mtl").write_text("newmtl red\nKd 0.75 0.125 0.125\nKs 0.5 0.5 0.5\nNs 10\n")
    left, right = box((-1.5, 0, 0), (-0.5, 1, 1)), box((0.5, 0, 0), (1.5, 1, 1))
    # The object without usemtl comes first (OBJ's usemtl holds for the objects after it).
    write_obj(tmp_path / "pair.obj", ("left", left, None), ("right", right, "red"))
    got = run(tmp_path, str(tmp_path / "pair.obj"), "--preset", "metal", "--outputs", "color")
    white, red = pt.Material.preset("metal"), pt.Material.preset("metal", (0.75, 0.125, 0.125))
    scene, camera = cli_scene([(left, white), (right, red)])
    assert np.array_equal(got["color"], pt.render(scene, camera).color)
    plain = run(tmp_path, str(tmp_path / "pair.obj"), "--outputs", "color", out="plain.png")
    assert not np.array_equal(got["color"], plain["color"])


def test_turntable_takes_the_scene_flags(tmp_path, sphere_obj):
    def frames(*flags: str) -> list[np.ndarray]:
        out = tmp_path / f"spin{len(flags)}.gif"
        assert main(["turntable", str(sphere_obj), "-o", str(out), "--frames", "2", "--width", "32", "--height",
                     "24", *flags]) == 0
        with Image.open(out) as gif:
            shots = []
            for i in range(gif.n_frames):
                gif.seek(i)
                shots.append(np.asarray(gif.convert("RGB")))
        return shots

    plain, styled = frames(), frames("--smooth", "--shadows", "--preset", "metal")
    assert len(styled) == 2 and not np.array_equal(plain[0], styled[0])


@pytest.mark.parametrize("args, flag", [
    (["--smooth", "200"], "--smooth"),
    (["--smooth", "ball"], "--smooth"),  # a second model
    (["--eye", "1,2"], "--eye"),
    (["--eye", "a,b,c"], "--eye"),
    (["--target", "nan,0,0"], "--target"),
    (["--up", "0,1,0,0"], "--up"),
    (["--fov", "0"], "--fov"),
    (["--fov", "180"], "--fov"),
    (["--tolerance", "-1"], "--tolerance"),
    (["--tolerance", "0.1", "--spp", "1"], "--tolerance"),
    (["--preset", "shiny"], "--preset"),
    (["--outputs", "depth,bogus"], "--outputs"),
    (["--outputs", ""], "--outputs"),
    (["--outputs", "light:4"], "--outputs"),  # the default rig has lights 0..3
    (["--outputs", "depth_z,primitive_id", "--outputs-format", "exr"], "--outputs-format"),
    (["--outputs-format", "tiff"], "--outputs-format"),
    (["--eye", "1,1,1", "--target", "1,1,1"], "--eye/--target"),
    (["--up", "0.55,0.4,1"], "--up"),  # parallel to the framed view direction
    (["--camera", "cam.json", "--eye", "1,2,3"], "--camera"),
])
def test_bad_flags_stop_with_status_2_naming_the_flag(capsys, sphere_obj, tmp_path, args, flag):
    err = refused(capsys, "render", str(sphere_obj), "-o", str(tmp_path / "x.png"), "--width", "8", "--height", "8",
                  *args)
    assert f"argument {flag}" in err
    assert not (tmp_path / "x.png").exists()


def test_flags_that_do_not_fit_what_is_loaded_are_refused(capsys, tmp_path, sphere_obj):
    assert "argument --preset" in refused(capsys, "render", "--preset", "metal", "-o", str(tmp_path / "x.png"))
    pt.save_scene(tmp_path / "s.json", *pt.default_scene(8, 6))
    assert "argument --preset" in refused(capsys, "render", str(tmp_path / "s.json"), "--preset", "matte")
    err = refused(capsys, "render", str(sphere_obj), "-o", str(tmp_path / "x.exr"), "--outputs", "depth",
                  "--outputs-format", "exr")
    assert "both the image and an output" in err
    assert "argument --preset" in refused(capsys, "turntable", "--preset", "metal")
    # Run as a user would: the same message and status from the installed command.
    r = subprocess.run([sys.executable, "-m", "phongtrace", "render", "--eye", "1,2"], capture_output=True, text=True,
                       timeout=60)
    assert r.returncode == 2 and "argument --eye: expected three comma-separated numbers" in r.stderr


def look_at_pose(eye, target, up=(0.0, 1.0, 0.0)) -> np.ndarray:
    """world_from_camera of an OpenCV camera (x right, y down, z forward) at ``eye`` facing ``target``."""
    eye, target, up = (np.asarray(v, float) for v in (eye, target, up))
    forward = (target - eye) / np.linalg.norm(target - eye)
    right = np.cross(forward, up)
    right /= np.linalg.norm(right)
    pose = np.eye(4)
    pose[:3, :3] = np.column_stack([right, np.cross(forward, right), forward])
    pose[:3, 3] = eye
    return pose


#: A 30-degree vertical field of view, principal point at the image centre (OpenCV pixel centres).
FY = (H / 2) / np.tan(np.radians(30) / 2)
K = [[FY, 0.0, W / 2 - 0.5], [0.0, FY, H / 2 - 0.5], [0.0, 0.0, 1.0]]


def test_camera_file_renders_as_camera_from_intrinsics(tmp_path, sphere_obj):
    pose = look_at_pose((3, 2, -4), (0, 0.2, 0))
    (tmp_path / "cam.json").write_text(json.dumps({"K": K, "pose": pose.tolist(), "width": W, "height": H}))
    got = run(tmp_path, str(sphere_obj), "--camera", str(tmp_path / "cam.json"), "--outputs", "color,depth")
    scene, _ = cli_scene([(flat(icosphere(2)), pt.Material())])
    want = pt.render(scene, pt.Camera.from_intrinsics(K, W, H, pose=pose), outputs=["color", "depth"])
    assert np.array_equal(got["color"], want.color) and np.array_equal(got["depth"], want.depth)
    # K and pose of the look-at camera there: the look-at camera's view.
    look = pt.render(scene, pt.Camera(eye=(3, 2, -4), target=(0, 0.2, 0), fov=30, width=W, height=H),
                     outputs=["color", "depth"])
    assert np.array_equal(np.isfinite(look.depth), np.isfinite(want.depth)) and np.isfinite(look.depth).mean() > 0.1
    assert np.allclose(look.color, want.color, atol=1e-4)
    # An OpenGL pose (y up, z back) of the same camera, and a K without a size given --width/--height.
    gl = pose @ np.diag([1.0, -1.0, -1.0, 1.0])
    (tmp_path / "gl.json").write_text(json.dumps({"K": K, "pose": gl.tolist(), "convention": "opengl"}))
    same = run(tmp_path, str(sphere_obj), "--camera", str(tmp_path / "gl.json"), "--outputs", "color", out="gl.png")
    assert np.array_equal(same["color"], pt.render(scene, pt.Camera.from_intrinsics(K, W, H, gl, "opengl")).color)
    assert np.allclose(same["color"], want.color, atol=1e-5)


def test_camera_file_takes_every_scene_file_camera_form_and_resizes(tmp_path, sphere_obj):
    scene, _ = cli_scene([(flat(icosphere(2)), pt.Material())])
    ortho = {"type": "orthographic", "eye": [0, 0, 5], "target": [0, 0, 0], "view_height": 3, "width": 32,
             "height": 24}
    (tmp_path / "ortho.json").write_text(json.dumps({"camera": ortho}))  # as a scene file holds it
    got = run(tmp_path, str(sphere_obj), "--camera", str(tmp_path / "ortho.json"), "--outputs", "color,depth")
    camera = pt.OrthographicCamera((0, 0, 5), (0, 0, 0), view_height=3, width=32, height=24).with_size(W, H)
    want = pt.render(scene, camera, outputs=["color", "depth"])
    assert np.array_equal(got["color"], want.color) and np.array_equal(got["depth"], want.depth)
    # A K file with a size, rendered at another: the K scales with the image (Camera.with_size).
    (tmp_path / "k.json").write_text(json.dumps({"K": K, "pose": look_at_pose((0, 1, 4), (0, 0, 0)).tolist(),
                                                 "width": W, "height": H}))
    assert main(["render", str(sphere_obj), "-o", str(tmp_path / "big.png"), "--camera", str(tmp_path / "k.json"),
                 "--width", str(2 * W), "--height", str(2 * H), "--outputs", "color"]) == 0
    big = pt.Camera.from_intrinsics(K, W, H, pose=look_at_pose((0, 1, 4), (0, 0, 0))).with_size(2 * W, 2 * H)
    assert np.array_equal(np.load(tmp_path / "big.color.npy"), pt.render(scene, big).color)


def test_a_scene_files_k_camera_resizes_and_refuses_look_at_flags(tmp_path, capsys):
    scene = pt.Scene()
    scene.add_mesh(icosphere(1))
    scene.add_light(pt.PointLight((2, 3, 4)))
    camera = pt.Camera.from_intrinsics(K, W, H, pose=look_at_pose((0, 1, 4), (0, 0, 0)))
    pt.save_scene(tmp_path / "k.json", scene, camera)
    assert main(["render", str(tmp_path / "k.json"), "-o", str(tmp_path / "half.png"), "--width", str(W // 2),
                 "--height", str(H // 2), "--outputs", "color"]) == 0
    half = camera.with_size(W // 2, H // 2)
    assert np.array_equal(np.load(tmp_path / "half.color.npy"), pt.render(scene, half).color)
    err = refused(capsys, "render", str(tmp_path / "k.json"), "--eye", "1,2,3")
    assert "argument --eye: change a look-at camera" in err and "given by K and a pose" in err


@pytest.mark.parametrize("doc, message", [
    ('{"K": [[10, 0, 4], [0, 10, 3], [0, 0, 1]]}', 'K without "width" and "height"'),
    ('{"K": [[10, 0, 4], [0, 10, 3], [0, 0, 1]], "width": 8, "fov": 30}', "unknown keys ['fov']"),
    ('{"K": [[10, 0], [0, 10]], "width": 8, "height": 6}', "K: must be a 3x3 matrix"),
    ('{"K": [[10, 0, 4], [0, 10, 3], [0, 0, 1]], "pose": [[2, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]],'
     ' "width": 8, "height": 6}', "pose: must be rigid"),
    ('{"eye": [0, 0, 5], "view": 3}', "view"),
    ("[1, 2", "not JSON"),
])
def test_bad_camera_files_stop_with_status_2(capsys, tmp_path, sphere_obj, doc, message):
    (tmp_path / "cam.json").write_text(doc)
    err = refused(capsys, "render", str(sphere_obj), "-o", str(tmp_path / "x.png"), "--camera",
                  str(tmp_path / "cam.json"))
    assert "argument --camera" in err and message in err and "cam.json" in err
