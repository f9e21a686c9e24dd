"""Accuracy against time: error falls with samples on the default and a thin-geometry scene, the
report's measures, the texture filters on the checkerboard, and ``accuracy_report`` /
``phongtrace accuracy`` end to end on tiny scenes."""

from __future__ import annotations

import csv
import math
import subprocess
import sys

import numpy as np
import pytest
from PIL import Image

import phongtrace as pt
from phongtrace.accuracy import errors, filtered, translated
from phongtrace.checkerboard import checkerboard_scene
from phongtrace.report import pareto


def thin_bars(width: int = 64, height: int = 48) -> tuple[pt.Scene, pt.Camera]:
    """Eleven bars 0.02 wide, slanted 20 degrees, in front of a backdrop: edges thinner than a pixel."""
    angle = math.radians(20)
    along = np.array([math.sin(angle), math.cos(angle), 0.0])
    across = np.array([math.cos(angle), -math.sin(angle), 0.0])
    vertices, faces = [], []
    for i, x in enumerate(np.linspace(-1.0, 1.0, 11)):
        centre = np.array([x, 0.0, 0.0])
        corners = [centre + sa * 1.2 * along + sc * 0.01 * across for sa, sc in ((-1, -1), (-1, 1), (1, 1), (1, -1))]
        vertices += corners
        faces += [[4 * i, 4 * i + 1, 4 * i + 2], [4 * i, 4 * i + 2, 4 * i + 3]]
    scene = pt.Scene()
    scene.background = (0.05, 0.05, 0.08)
    scene.add_mesh(pt.Mesh(np.array(vertices), np.array(faces)), pt.Material.preset("plastic", (0.9, 0.8, 0.2)))
    backdrop = pt.Mesh(np.array([[-3, -3, -1], [3, -3, -1], [3, 3, -1], [-3, 3, -1.0]]), [[0, 1, 2], [0, 2, 3]])
    scene.add_mesh(backdrop, pt.Material.preset("matte", (0.2, 0.3, 0.6)))
    scene.add_light(pt.AmbientLight(0.2))
    scene.add_light(pt.DirectionalLight(direction=(0.3, -0.2, -1.0), intensity=0.9))
    return scene, pt.Camera(eye=(0, 0, 3), target=(0, 0, 0), fov=45.0, width=width, height=height)


def rmse_by_spp(scene: pt.Scene, camera: pt.Camera, spps=(1, 4, 16, 64), reference_spp: int = 256) -> list[float]:
    reference = pt.render(scene, camera, spp=reference_spp, seed=1).color
    return [errors(pt.render(scene, camera, spp=n, seed=0).color, reference, 1 / 255)["rmse"] for n in spps]


@pytest.mark.parametrize("make", [lambda: pt.default_scene(64, 48), thin_bars], ids=["default", "thin_bars"])
def test_rmse_falls_monotonically_over_spp(make):
    rmse = rmse_by_spp(*make())
    assert all(a > b for a, b in zip(rmse, rmse[1:])), rmse
    assert rmse[-1] < rmse[0] / 4  # not a plateau: 64 samples are far better than one


@pytest.mark.parametrize("make", [lambda: pt.default_scene(48, 36), thin_bars], ids=["default", "thin_bars"])
def test_bvh_preset_never_changes_a_pixel(make):
    scene, camera = make()
    outputs = ["color", "depth", "normal", "instance_id", "primitive_id"]
    frames = {}
    for preset in pt.BVH_PRESETS:
        scene.bvh = preset
        frames[preset] = pt.render(scene, camera, spp=4, outputs=outputs, seed=2)
        assert frames[preset].stats["build_s"] > 0  # each preset built its own tree
    for preset, frame in frames.items():
        for name in outputs:
            assert np.array_equal(frame[name], frames["fast"][name]), (preset, name)


def test_error_measures_have_their_closed_forms():
    reference = np.zeros((2, 5, 3))
    image = reference.copy()
    image[0, 0] = (0.1, 0.0, 0.0)
    image[1, 4] = (0.0, 0.0, -0.002)
    e = errors(image, reference, threshold=0.001)
    assert e["rmse"] == pytest.approx(math.sqrt((0.1**2 + 0.002**2) / 30))
    assert e["max_abs"] == pytest.approx(0.1)
    assert e["psnr_db"] == pytest.approx(-20 * math.log10(e["rmse"]))
    assert e["over_threshold"] == pytest.approx(2 / 10)  # pixels, not channels
    assert errors(reference, reference, 0.0)["psnr_db"] == math.inf


def test_pareto_front_keeps_only_undominated_points():
    points = [(1.0, 0.5), (2.0, 0.6), (2.0, 0.2), (4.0, 0.1), (3.0, 0.3), (0.5, 1.0)]
    assert pareto(points) == [5, 0, 2, 3]  # by time; (2, 0.6) and (3, 0.3) are beaten


def test_far_scene_is_the_same_image_far_from_the_origin():
    scene, camera = pt.default_scene(48, 36)
    far, far_camera = translated(scene, camera, 1e5)
    np.testing.assert_allclose(far.bounds()[0], scene.bounds()[0] + 1e5)
    assert far_camera.eye == pytest.approx(np.add(camera.eye, 1e5))
    assert far.lights[2].position == pytest.approx(np.add(scene.lights[2].position, 1e5))
    near_image = pt.render(scene, camera).color
    far_image = pt.render(far, far_camera).color
    assert np.abs(far_image - near_image).max() < 1e-3


def tiny_settings() -> list:
    return [pt.Setting("spp 1"), {"label": "spp 4", "spp": 4}, pt.Setting("spp 64", 64),
            pt.Setting("far f32 spp 1", far=True), pt.Setting("bvh fastest", bvh="fastest"),
            pt.Setting("bvh very_slow", bvh="very_slow"), pt.Setting("cwbvh", layout="cwbvh")]


def test_report_rows_are_sane_and_files_exist(tmp_path):
    scene, camera = thin_bars(32, 24)
    lines = []
    report = pt.accuracy_report(scene, camera, tiny_settings(), out_dir=tmp_path, reference_spp=128, repeat=2,
                                progress=lines.append)
    rows = {r["label"]: r for r in report.rows}
    assert scene.bvh == "fast"  # the presets were tried on copies
    assert list(rows) == [s["label"] if isinstance(s, dict) else s.label for s in tiny_settings()]
    assert rows["spp 64"]["rmse"] < rows["spp 4"]["rmse"] < rows["spp 1"]["rmse"]
    assert all(rows[k]["samples"] == rows[k]["spp"] * 32 * 24 for k in ("spp 1", "spp 4", "spp 64"))
    assert rows["bvh fastest"]["identical"] is True and rows["bvh very_slow"]["identical"] is True
    assert rows["cwbvh"]["identical"] is True and rows["cwbvh"]["kind"] == "bvh"
    assert rows["bvh fastest"]["rmse"] == rows["spp 1"]["rmse"]  # the preset changes time only
    assert rows["spp 1"]["identical"] is None
    for r in report.rows:
        assert r["time_s"] > 0 and r["build_s"] > 0 and r["total_100_s"] > r["total_1_s"] > r["time_s"]
        assert 0 <= r["over_threshold"] <= 1 and r["max_abs"] >= r["rmse"] > 0
    assert len(lines) == 1 + len(rows) + 1  # the reference, one line per row, the second timing round
    assert lines[-1] == "timing round 2/2 of all rows" and "image identical to fast's" in lines[-2]
    # The files: the CSV parses back to the rows, the images are images.
    with open(report.paths["csv"]) as f:
        parsed = list(csv.DictReader(f))
    assert [p["label"] for p in parsed] == list(rows)
    assert float(parsed[2]["rmse"]) == pytest.approx(rows["spp 64"]["rmse"])
    assert report.paths["markdown"].read_text() == report.markdown
    assert "| spp 64 | 49152 |" in report.markdown and "| bvh very_slow | 1 |" in report.markdown
    assert "| cwbvh | 1 |" in report.markdown
    assert Image.open(report.paths["plot"]).size[0] > 100
    errs = [p for k, p in report.paths.items() if k.startswith("error:")]
    assert len(errs) == 3 and all(Image.open(p).size == (32, 24) for p in errs)
    assert "error:spp 1" in report.paths and "error:far f32 spp 1" not in report.paths  # worst per sample group
    # The far scene against the same samples at the origin, in the arithmetic table.
    assert [(p["label"], p["against"]) for p in report.precision_pairs] == [("far f32 spp 1", "spp 1")]
    assert report.precision_pairs[0]["max_abs"] < 1e-3


def test_without_matplotlib_the_table_is_written_and_the_plot_skipped(tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "matplotlib", None)  # import matplotlib now raises ImportError
    scene, camera = thin_bars(16, 12)
    report = pt.accuracy_report(scene, camera, [pt.Setting("spp 1"), pt.Setting("spp 4", 4)], out_dir=tmp_path,
                                reference_spp=16, repeat=1)
    assert "plot" not in report.paths and not (tmp_path / "accuracy.png").exists()
    assert "matplotlib" in report.plot_skipped and "Plot skipped: matplotlib" in report.markdown
    assert report.paths["csv"].exists() and "| spp 4 |" in report.markdown


def test_bad_arguments_are_refused(tmp_path):
    scene, camera = thin_bars(8, 6)
    with pytest.raises(ValueError, match="labels must be unique"):
        pt.accuracy_report(scene, camera, [pt.Setting("a"), pt.Setting("a", 4)], out_dir=tmp_path)
    with pytest.raises(ValueError, match="repeat and reference_spp must be >= 1, got 0 and 256"):
        pt.accuracy_report(scene, camera, [pt.Setting("a")], out_dir=tmp_path, repeat=0)
    with pytest.raises(TypeError):
        pt.accuracy_report(scene, camera, [{"label": "a", "samples": 4}], out_dir=tmp_path)


def test_cli_writes_the_report_of_a_tiny_scene(tmp_path):
    out = tmp_path / "acc"
    rows = "spp 1,spp 4,spp 64,bvh fastest,bvh slow"
    r = subprocess.run([sys.executable, "-m", "phongtrace", "accuracy", "-o", str(out), "--width", "40", "--height",
                        "30", "--rows", rows, "--reference-spp", "128", "--repeat", "1"],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert "| setting | samples | time s | RMSE |" in r.stdout and f"wrote csv: {out / 'accuracy.csv'}" in r.stdout
    assert r.stderr.count("\nrow ") == 5 and "image identical" in r.stderr
    with open(out / "accuracy.csv") as f:
        parsed = {p["label"]: p for p in csv.DictReader(f)}
    assert list(parsed) == rows.split(",")
    assert float(parsed["spp 64"]["rmse"]) < float(parsed["spp 4"]["rmse"]) < float(parsed["spp 1"]["rmse"])
    assert parsed["bvh slow"]["identical"] == "True" and int(parsed["spp 4"]["samples"]) == 4 * 40 * 30
    assert (out / "accuracy.md").exists() and (out / "accuracy.png").exists()
    r = subprocess.run([sys.executable, "-m", "phongtrace", "accuracy", "--rows", "spp 3"], capture_output=True,
                       text=True, timeout=60)
    assert r.returncode == 2 and "--rows must name rows of" in r.stderr and "'spp 3'" in r.stderr


def edge_scene(width: int = 40, height: int = 30) -> tuple[pt.Scene, pt.Camera, np.ndarray]:
    """A white emissive half-plane with a slanted edge on black, facing the camera, and its exact
    pixel coverage (a 64 x 64 grid per pixel of the README's pixel-ray formula, in float64)."""
    # Inside where 0.8 x + 0.6 y > 0.1 on the plane z = 0 (one huge triangle: only this edge is in view).
    a, b, c = 0.8, 0.6, 0.1
    far = 1e3
    p0 = np.array([c * a, c * b, 0]) + far * np.array([-b, a, 0])
    p1 = np.array([c * a, c * b, 0]) - far * np.array([-b, a, 0])
    p2 = np.array([c * a, c * b, 0]) + far * np.array([a, b, 0])
    scene = pt.Scene()
    scene.add_mesh(pt.Mesh(np.array([p0, p1, p2]), [[0, 1, 2]]), pt.Material(emissive=1.0, ambient=0.0, diffuse=0.0,
                                                                              specular=0.0))
    camera = pt.Camera(eye=(0, 0, 2), target=(0, 0, 0), fov=40.0, width=width, height=height)
    n = 64
    sub = (np.arange(n) + 0.5) / n
    j = (np.arange(width)[:, None] + sub[None, :]).ravel()
    i = (np.arange(height)[:, None] + sub[None, :]).ravel()
    tan = math.tan(math.radians(40.0) / 2)
    x = (2 * j / width - 1) * tan * width / height * 2.0  # the ray from z = 2 meets z = 0 at 2 (x, y)
    y = (1 - 2 * i / height) * tan * 2.0
    inside = (a * x[None, :] + b * y[:, None] > c).astype(np.float64)
    coverage = inside.reshape(height, n, width, n).mean(axis=(1, 3))
    return scene, camera, np.repeat(coverage[..., None], 3, axis=-1)


@pytest.mark.parametrize("spp", [4, 16, 64])
def test_stratified_beats_random_sampling_at_equal_spp(spp):
    scene, camera, exact = edge_scene()
    stratified = errors(pt.render(scene, camera, spp=spp, seed=3).color, exact, 1 / 255)["rmse"]
    random = [errors(pt.render(scene, camera, spp=spp, seed=s, sampler="random").color, exact, 1 / 255)["rmse"]
              for s in (3, 4, 5)]
    assert stratified < min(random), (stratified, random)


def test_edge_scene_reference_is_the_renderers_limit():
    # The exact coverage is what many stratified samples converge to (guards the scene's own maths).
    scene, camera, exact = edge_scene()
    assert errors(pt.render(scene, camera, spp=1024, seed=0).color, exact, 1 / 255)["rmse"] < 0.004


def test_report_rows_of_the_random_sampler_and_adaptive_sampling(tmp_path):
    scene, camera = thin_bars(32, 24)
    settings = [pt.Setting("spp 1"), pt.Setting("spp 64", 64), pt.Setting("random spp 64", 64, sampler="random"),
                pt.Setting("adaptive 64", 64, tolerance=0.02)]
    report = pt.accuracy_report(scene, camera, settings, out_dir=tmp_path, reference_spp=256, repeat=1)
    assert report.skipped == []
    rows = {r["label"]: r for r in report.rows}
    pixels = 32 * 24
    assert pixels < rows["adaptive 64"]["samples"] < 64 * pixels  # extra samples only where they disagree
    assert rows["adaptive 64"]["rmse"] < rows["spp 1"]["rmse"]
    assert rows["spp 64"]["rmse"] < rows["random spp 64"]["rmse"]
    counts = np.asarray(Image.open(report.paths["samples:adaptive 64"]))
    assert counts.shape == (24, 32) and counts.min() < counts.max() == 255  # some pixels took all 64
    assert "adaptive 64: RMSE" in report.markdown and "x that of spp 64" in report.markdown


def test_report_rows_of_f64_and_the_far_scene(tmp_path):
    scene, camera = thin_bars(32, 24)
    settings = [pt.Setting("spp 1"), pt.Setting("f64 spp 1", precision="f64"),
                pt.Setting("far f32 spp 1", far=True), pt.Setting("far f64 spp 1", precision="f64", far=True)]
    report = pt.accuracy_report(scene, camera, settings, out_dir=tmp_path, reference_spp=256, repeat=1)
    assert report.skipped == [] and report.reference["precision"] == "f64" and report.reference["note"] == ""
    assert report.reference["label"] == "reference: f64 spp 256" and "Skipped" not in report.markdown
    rows = {r["label"]: r for r in report.rows}
    assert rows["f64 spp 1"]["rmse"] == pytest.approx(rows["spp 1"]["rmse"], rel=1e-3)  # same samples
    pairs = {p["label"]: p for p in report.precision_pairs}
    assert {k: p["against"] for k, p in pairs.items()} == {
        "spp 1": "f64 spp 1", "far f32 spp 1": "f64 spp 1", "far f64 spp 1": "f64 spp 1"}
    assert 0 < pairs["spp 1"]["max_abs"] < 1e-5  # float32 rounding, and nothing more
    assert pairs["far f64 spp 1"]["max_abs"] < 1e-9


TEXTURE_ROWS = ("nearest spp 1", "bilinear spp 1", "trilinear spp 1")


def test_default_rows_have_each_filter_at_spp_1():
    rows = {s.label: s for s in pt.ACCURACY_SETTINGS if s.kind == "texture"}
    assert set(TEXTURE_ROWS) <= set(rows)
    assert [(rows[k].filter, rows[k].spp) for k in TEXTURE_ROWS] == [(f, 1) for f in ("nearest", "bilinear",
                                                                                      "trilinear")]
    assert pt.Setting("x", filter="trilinear").knobs() == {}  # a scene change, not a render argument


def test_trilinear_does_not_alias_on_the_checkerboard(tmp_path):
    # 48 x 36 (0.3 s in all). Measured there: RMSE nearest 0.161, bilinear 0.153, trilinear 0.061
    # (0.38x and 0.40x; 0.38x to 0.45x from 32 x 24 to 160 x 120).
    lines = []
    settings = [s for s in pt.ACCURACY_SETTINGS if s.kind == "texture"]
    report = pt.accuracy_report(*thin_bars(48, 36), settings, out_dir=tmp_path, reference_spp=256, repeat=1,
                                progress=lines.append)
    rows = {r["label"]: r for r in report.rows}
    assert all(rows[k]["kind"] == "texture" and rows[k]["samples"] == 48 * 36 for k in TEXTURE_ROWS)
    nearest, bilinear, trilinear = (rows[k]["rmse"] for k in TEXTURE_ROWS)
    assert trilinear < 0.5 * nearest and trilinear < 0.5 * bilinear, (nearest, bilinear, trilinear)
    assert rows["trilinear spp 1"]["max_abs"] < 0.7 * rows["nearest spp 1"]["max_abs"]
    # Only the texture reference is rendered (no row needs the scene's own), on the checkerboard.
    assert report.reference == {} and report.texture_scene == "the checkerboard scene"
    assert report.texture_reference["label"] == "reference: f64 nearest spp 256"
    assert lines[0].startswith("reference   reference: f64 nearest spp 256") and len(lines) == 1 + len(settings) + 1
    assert report.plot_skipped == "only texture rows" and "plot" not in report.paths
    # The files: the CSV says each row's filter; one error image per row; the rows side by side.
    with open(report.paths["csv"]) as f:
        parsed = {p["label"]: p for p in csv.DictReader(f)}
    assert parsed["bilinear spp 1"]["filter"] == "bilinear" and parsed["bilinear spp 1"]["kind"] == "texture"
    assert all(Image.open(report.paths[f"error:{k}"]).size == (48, 36) for k in rows)
    assert Image.open(report.paths["textures"]).size == ((48 + 4) * (1 + len(rows)) - 4, 36)
    assert "## Texture filters" in report.markdown and "| trilinear spp 1 | trilinear | 1728 |" in report.markdown
    assert "- trilinear spp 1: RMSE 0.3" in report.markdown and "Plot skipped: only texture rows." in report.markdown


def test_trilinear_converges_to_the_mean_grey_where_the_reference_does():
    scene, camera = checkerboard_scene(48, 36)
    grey = scene.background[0]  # the checks' mean radiance, and the sky's
    reference = pt.render(filtered(scene, "nearest"), camera, spp=256, seed=1, precision="f64").color
    # The sky, and the plane where the checks are far below a pixel: 49% of the pixels. There
    # nearest and bilinear are up to 0.34 off the grey (single texels), trilinear up to 0.045.
    far = np.abs(reference - grey).max(axis=-1) < 0.05
    assert 0.3 < far.mean() < 0.7
    deviation = {f: np.abs(pt.render(filtered(scene, f), camera).color - grey).max(axis=-1)[far].max()
                 for f in ("nearest", "bilinear", "trilinear")}
    assert deviation["nearest"] > 0.3 and deviation["bilinear"] > 0.3  # single texels: light or dark checks
    assert deviation["trilinear"] < 0.1, deviation


def test_filter_knob_shares_the_image_and_leaves_the_scene_alone(tmp_path):
    scene, camera = checkerboard_scene(24, 18, filter="bilinear")
    (mesh, material, _), = scene.instances
    texture = material.diffuse
    copy = filtered(scene, "nearest")
    (copy_mesh, copy_material, _), = copy.instances
    assert copy_material.diffuse.filter == "nearest" and copy_mesh is mesh
    assert copy_material.diffuse._image is texture._image  # with_options: the decoded image is shared
    assert copy.background == scene.background and copy.lights == scene.lights
    report = pt.accuracy_report(scene, camera, [pt.Setting("spp 1"), pt.Setting("trilinear", filter="trilinear")],
                                out_dir=tmp_path, reference_spp=16, repeat=1, texture_scene=(scene, camera))
    assert report.texture_scene == "this scene" and report.reference["label"] == "reference: f64 spp 16"
    (_, after, _), = scene.instances
    assert after is material and after.diffuse is texture and texture.filter == "bilinear"
    # spp 1 renders the scene's own filter, bilinear: the same image as a plain render.
    rows = {r["label"]: r for r in report.rows}
    assert rows["spp 1"]["kind"] == "sampling" and rows["trilinear"]["kind"] == "texture"
    assert "| trilinear | trilinear | 432 |" in report.markdown and "| spp 1 | 432 |" in report.markdown
    assert "error:spp 1" in report.paths and "error:trilinear" in report.paths


def test_texture_rows_need_a_texture(tmp_path):
    with pytest.raises(ValueError, match="texture rows need a texture_scene with a texture"):
        pt.accuracy_report(*thin_bars(8, 6), [pt.Setting("t", filter="nearest")], out_dir=tmp_path,
                           texture_scene=thin_bars(8, 6))


def test_cli_texture_rows_render_the_checkerboard(tmp_path):
    out = tmp_path / "acc"
    r = subprocess.run([sys.executable, "-m", "phongtrace", "accuracy", "-o", str(out), "--width", "40", "--height",
                        "30", "--rows", "spp 1,nearest spp 1,trilinear spp 1", "--reference-spp", "64", "--repeat",
                        "1"], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert "## Texture filters" in r.stdout and "the checkerboard scene" in r.stdout and "wrote textures:" in r.stdout
    with open(out / "accuracy.csv") as f:
        parsed = {p["label"]: p for p in csv.DictReader(f)}
    assert [parsed[k]["kind"] for k in parsed] == ["sampling", "texture", "texture"]
    assert float(parsed["trilinear spp 1"]["rmse"]) < 0.5 * float(parsed["nearest spp 1"]["rmse"])


def test_wavelength_rows_converge_to_the_1nm_reference(tmp_path):
    """The wavelength rows render the scene with D65 and illuminant A lights at each count against
    470 samples (1 nm bins). Measured on the default scene at 320 x 240: max error 1.02 at 4
    samples, 0.0055 at 16, 0.0012 at 32, 1.7e-4 at 128."""
    scene, camera = pt.default_scene(64, 48)
    settings = [s for s in pt.ACCURACY_SETTINGS if s.kind == "spectral"]
    assert [s.wavelengths for s in settings] == [4, 8, 16, 32, 64, 128]
    report = pt.accuracy_report(scene, camera, settings, out_dir=tmp_path, repeat=1, plot=False)
    rows = {r["wavelengths"]: r for r in report.rows}
    assert report.spectral_reference["wavelengths"] == 470 and report.reference == {}
    assert rows[4]["max_abs"] > 0.1 > rows[16]["max_abs"] > rows[64]["max_abs"]
    assert rows[128]["max_abs"] < 1e-3 and all(r["time_s"] > 0 for r in rows.values())
    assert "## Wavelengths" in report.markdown and "| wavelengths 32 | 32 |" in report.markdown
    assert report.spectral_reference["rgb_time_s"] > 0
    # The rows' scene: lights as spectra, the same meshes and (textured) materials.
    spectral = pt.accuracy.spectral_scene(scene)
    assert all(isinstance(light.intensity, pt.Spectrum) for light in spectral.lights)
    assert [m for _, m, _ in spectral.instances] == [m for _, m, _ in scene.instances]
