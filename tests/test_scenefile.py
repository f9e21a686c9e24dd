"""Scene files: exact round trips, the shipped examples from the command line, and errors that
name the file and the key."""

from __future__ import annotations

import copy
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import phongtrace as pt
from conftest import ROOT, SPOT, bumpy_patch

EXAMPLES = sorted((ROOT / "examples").glob("*.json"))
ALL = ["color", "depth", "normal", "instance_id", "primitive_id"]


def assert_same_frames(a: pt.Frame, b: pt.Frame, names: list[str] = ALL) -> None:
    for name in names:
        assert np.array_equal(getattr(a, name), getattr(b, name)), name


def mixed_scene() -> tuple[pt.Scene, pt.Camera]:
    """Every light type, a Phong and a Blinn material, an inline smooth mesh and transforms."""
    scene = pt.Scene(bvh="medium")
    scene.background = (0.1, -0.02, 0.3)  # negative backgrounds are allowed
    patch = bumpy_patch(5)
    scene.add_mesh(patch, pt.Material(specular_model="phong", shininess=17.3), transform=np.diag([1.5, 1.0, 0.7, 1.0]))
    rot = np.eye(4)
    rot[:3, :3] = [[0.6, -0.8, 0.0], [0.8, 0.6, 0.0], [0.0, 0.0, 1.0]]
    rot[:3, 3] = [0.1 / 3, 0.2, -0.3]
    scene.add_mesh(patch, pt.Material.preset("metal", (0.9, 0.7, 0.1)), transform=rot)
    scene.add_light(pt.AmbientLight((0.1, 0.2, 0.3)))
    scene.add_light(pt.DirectionalLight((0.3, -1, -0.2), 0.7))
    scene.add_light(pt.PointLight((1, 2, 3), (0.5, 0.4, 0.3), attenuation=(1, 0.1, 0.01)))
    scene.add_light(pt.SpotLight((0, 0, 3), (0, 0.1, -1), 0.9, cutoff=33.3, exponent=3.3))
    camera = pt.Camera(eye=(0.3, 0.4, 3.7), target=(0, 0, 0.1), fov=41.7, width=48, height=36)
    return scene, camera


def test_round_trip_renders_the_identical_image(tmp_path):
    scene, camera = mixed_scene()
    path = tmp_path / "mixed.json"
    pt.save_scene(path, scene, camera, spp=3, seed=11)
    loaded = pt.load_scene(path)
    assert (loaded.spp, loaded.seed, loaded.camera, loaded.scene.bvh) == (3, 11, camera, "medium")
    assert loaded.scene.background == scene.background and loaded.scene.lights == scene.lights
    expected = pt.render(scene, camera, spp=3, seed=11, outputs=ALL)
    assert_same_frames(loaded.render(outputs=ALL), expected)
    # The instanced mesh is written once and shared again after loading.
    doc = json.loads(path.read_text())
    assert len(doc["meshes"]) == 1 and len(doc["instances"]) == 2
    (m0, _, _), (m1, _, _) = loaded.scene.instances
    assert m0 is m1
    # Saving what was loaded writes the same file again.
    again = tmp_path / "again.json"
    loaded.save(again)
    assert again.read_text() == path.read_text()


def test_default_scene_round_trip_keeps_the_obj_reference(tmp_path):
    example = pt.load_scene(ROOT / "examples" / "spot_studio.json")
    sub = tmp_path / "elsewhere" / "deeper"
    sub.mkdir(parents=True)
    example.save(sub / "copy.json")
    doc = json.loads((sub / "copy.json").read_text())
    assert doc["meshes"]["spot"]["obj"].endswith("python/phongtrace/data/spot.obj")
    assert (sub / doc["meshes"]["spot"]["obj"]).resolve() == SPOT.resolve()
    assert len((sub / "copy.json").read_text()) < 10_000  # a reference, not 3k inline vertices
    assert_same_frames(pt.load_scene(sub / "copy.json").render(outputs=ALL), example.render(outputs=ALL))
    # And it is the built-in default scene, texture and shadow included, written as a file.
    scene, camera = pt.default_scene(640, 480)
    assert_same_frames(pt.render(scene, camera, outputs=ALL, spp=2), example.render(outputs=ALL))


def test_load_scene_unpacks_to_scene_and_camera():
    scene, camera = pt.load_scene(ROOT / "examples" / "boxes.json")
    assert isinstance(scene, pt.Scene) and isinstance(camera, pt.Camera)
    assert scene.bvh == "medium" and len(scene.instances) == 4


@pytest.mark.parametrize("example", EXAMPLES, ids=[p.stem for p in EXAMPLES])
def test_each_example_renders_from_the_cli(example, tmp_path):
    from PIL import Image

    out = tmp_path / "out.png"
    r = subprocess.run([sys.executable, "-m", "phongtrace", "render", str(example), "-o", str(out), "--width", "80",
                        "--height", "60"], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert f"scene file {example}" in r.stdout
    img = np.asarray(Image.open(out))
    assert img.shape == (60, 80, 3) and len(np.unique(img.reshape(-1, 3), axis=0)) > 50


def test_examples_ship_only_redistributable_meshes():
    for example in EXAMPLES:
        for mesh in json.loads(example.read_text())["meshes"].values():
            shipped = "obj" in mesh and (example.parent / mesh["obj"]).resolve() == SPOT.resolve()
            assert "vertices" in mesh or "sphere" in mesh or shipped, example


def test_cli_reports_a_malformed_scene_file(tmp_path):
    doc = json.loads((ROOT / "examples" / "spot_studio.json").read_text())
    doc["lights"][3]["cutoff"] = 200
    (tmp_path / "spot.obj").write_bytes(SPOT.read_bytes())
    doc["meshes"]["spot"]["obj"] = "spot.obj"
    doc["materials"]["cow"]["color"]["texture"] = str(SPOT.parent / "spot_texture.png")
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(doc))
    r = subprocess.run([sys.executable, "-m", "phongtrace", "render", str(bad), "-o", str(tmp_path / "x.png")],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert f"{bad}: lights[3].cutoff: must be in [0, 180] degrees, got 200.0" in r.stderr


def small_doc() -> dict:
    return {
        "format": "phongtrace.scene",
        "version": 1,
        "camera": {"eye": [0, 0, 3], "width": 8, "height": 6},
        "materials": {"red": {"diffuse": [0.8, 0.1, 0.1]}},
        "meshes": {"tri": {"vertices": [[-1, -1, 0], [1, -1, 0], [0, 1, 0]], "faces": [[0, 1, 2]]}},
        "instances": [{"mesh": "tri", "material": "red"}],
        "lights": [{"type": "ambient", "intensity": 0.2}, {"type": "point", "position": [0, 0, 2]},
                   {"type": "spot", "position": [0, 0, 2], "direction": [0, 0, -1]}],
    }


def test_small_document_loads_and_renders(tmp_path):
    path = tmp_path / "s.json"
    path.write_text(json.dumps(small_doc()))
    frame = pt.load_scene(path).render(outputs=["instance_id"])
    assert frame.instance_id[3, 4] == 0 and frame.instance_id[0, 0] == -1


def edit(doc: dict, change: str) -> None:
    exec(change, {"d": doc})


MALFORMED = [
    ('d["lights"][2]["cutoff"] = 200', "lights[2].cutoff: must be in [0, 180] degrees, got 200.0"),
    ('d["lights"][1]["intensity"] = [1, "x", 1]', "lights[1].intensity[1]: must be a real number, got str 'x'"),
    ('d["lights"][0]["type"] = "area"', "lights[0].type: must be one of ['ambient', 'directional', 'point', 'spot']"),
    ('d["lights"][1]["postion"] = [0, 0, 1]', "lights[1].postion: unknown key; expected one of"),
    ('d["lights"] = {}', "lights: must be an array, got an object"),
    ('d["camera"]["fov"] = 190', "camera.fov: must be in (0, 180) degrees, got 190.0"),
    ('d["camera"]["width"] = 1.5', "camera.width: must be an integer, got float 1.5"),
    ('d["materials"]["red"]["shininess"] = -1', "materials.red.shininess: must be >= 0, got -1.0"),
    ('d["materials"]["red"]["preset"] = "velvet"', "materials.red: preset name must be one of"),
    ('d["meshes"]["tri"]["faces"] = [[0, 1, 5]]', "meshes.tri.faces: face 0 uses vertex 5, but the mesh has 3"),
    ('d["meshes"]["tri"]["vertices"] = [[0, 0], [1, 0], [0, 1]]', "meshes.tri.vertices: must have shape (N, 3)"),
    ('del d["meshes"]["tri"]["faces"]', 'meshes.tri: needs "obj" (a path), "sphere" or inline "vertices" and "faces"'),
    ('d["instances"][0]["mesh"] = "quad"', "instances[0].mesh: no mesh named 'quad' in meshes (have ['tri'])"),
    ('d["instances"][0]["material"] = "blue"', "instances[0].material: no material named 'blue'"),
    ('d["instances"][0]["transform"] = [[1, 0, 0], [0, 1, 0]]', "instances[0].transform: must be 4 rows of 4"),
    ('d["instances"][0]["transform"] = [[1, 0, 0, 0]] * 4', "instances[0].transform: must be affine"),
    ('d["instances"][0]["scale"] = [1, 0, 1]', "instances[0].scale: must be non-zero on every axis"),
    ('d["instances"][0]["rotate"] = {"axis": [0, 0, 0], "degrees": 3}', "instances[0].rotate.axis: must not be"),
    ('d["instances"][0]["translate"] = [1, 2]', "instances[0].translate: must be 3 numbers, got [1, 2]"),
    ('d["version"] = 2', "version: 2 is newer than this phongtrace reads (1)"),
    ('d["format"] = "other"', "format: must be 'phongtrace.scene', got 'other'"),
    ('del d["format"]', "(top level): missing required key 'format'"),
    ('d["bvh"] = "best"', "bvh: must be one of"),
    ('d["background"] = [0, 0]', "background: must have 3 components"),
    ('d["render"] = {"spp": 0}', "render.spp: must be >= 1, got 0"),
    ('d["extra"] = 1', "extra: unknown key; expected one of"),
]


@pytest.mark.parametrize("change, message", MALFORMED, ids=[m[1].split(":")[0] for m in MALFORMED])
def test_malformed_file_names_the_file_and_the_key(tmp_path, change, message):
    doc = small_doc()
    edit(doc, change)
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(doc))
    with pytest.raises(ValueError) as info:
        pt.load_scene(path)
    assert str(info.value).startswith(f"{path}: ")
    assert message in str(info.value)


def test_invalid_json_and_missing_files(tmp_path):
    path = tmp_path / "broken.json"
    path.write_text('{"format": "phongtrace.scene", "version": 1,,}')
    with pytest.raises(ValueError, match=r"broken\.json: not valid JSON: .* line 1 column"):
        pt.load_scene(path)
    with pytest.raises(OSError):
        pt.load_scene(tmp_path / "absent.json")
    doc = small_doc()
    doc["meshes"]["tri"] = {"obj": "models/absent.obj"}
    path.write_text(json.dumps(doc))
    with pytest.raises(OSError, match=r"broken\.json: meshes\.tri\.obj: .*absent\.obj"):
        pt.load_scene(path)


@pytest.mark.parametrize("depth", [100_000, 960])
def test_deeply_nested_files_are_malformed_not_a_crash(tmp_path, depth):
    # json reads nesting by recursion: too deep fails in json itself, just under its limit where
    # the value is checked.
    path = tmp_path / "deep.json"
    doc = small_doc()
    doc["lights"][1]["position"] = "NESTED"
    path.write_text(json.dumps(doc).replace('"NESTED"', "[" * depth + "]" * depth))
    with pytest.raises(ValueError) as info:
        pt.load_scene(path)
    assert str(info.value).startswith(f"{path}: ")


def test_a_file_that_is_not_text_is_malformed(tmp_path):
    path = tmp_path / "binary.json"
    path.write_bytes(b'{"format": "\xff\xfe"}')
    with pytest.raises(ValueError, match=r"binary\.json: not a scene file: not UTF-8 text"):
        pt.load_scene(path)


def test_obj_meshes_take_their_mtl_material_unless_given(tmp_path):
    (tmp_path / "m.mtl").write_text("newmtl red\nKd 0.9 0.1 0.1\nKs 0 0 0\n")
    (tmp_path / "m.obj").write_text("mtllib m.mtl\nv -1 -1 0\nv 1 -1 0\nv 0 1 0\nusemtl red\nf 1 2 3\n")
    doc = small_doc()
    doc["meshes"] = {"tri": {"obj": "m.obj"}}
    doc["instances"] = [{"mesh": "tri"}, {"mesh": "tri", "material": {"preset": "matte", "color": 0.5}}]
    (tmp_path / "s.json").write_text(json.dumps(doc))
    (_, from_mtl, _), (_, inline, _) = pt.load_scene(tmp_path / "s.json").scene.instances
    assert from_mtl.diffuse == pytest.approx((0.9, 0.1, 0.1)) and inline == pt.Material.preset("matte", 0.5)


def test_scene_without_camera_is_framed(tmp_path):
    doc = small_doc()
    del doc["camera"]
    (tmp_path / "s.json").write_text(json.dumps(doc))
    camera = pt.load_scene(tmp_path / "s.json").camera
    assert (camera.width, camera.height) == (640, 480)


def test_save_rejects_wrong_types(tmp_path):
    scene, camera = mixed_scene()
    with pytest.raises(TypeError, match="camera must be a phongtrace.Camera"):
        pt.save_scene(tmp_path / "x.json", scene, None)  # type: ignore[arg-type]
    with pytest.raises(TypeError, match="scene must be a phongtrace.Scene"):
        pt.save_scene(tmp_path / "x.json", copy.copy(camera), camera)  # type: ignore[arg-type]


# --- Textures, uvs and colours, spheres -------------------------------------------------------


def write_png(path, codes) -> None:
    from PIL import Image

    path.parent.mkdir(parents=True, exist_ok=True)
    Image.fromarray(np.asarray(codes, dtype=np.uint8)).save(path)


CHECKER = [[[255, 0, 0], [0, 255, 0]], [[0, 0, 255], [255, 255, 255]]]  # 2 x 2: red green / blue white


def textured_doc() -> dict:
    doc = small_doc()
    doc["materials"]["red"] = {"ambient": {"texture": "maps/checker.png", "scale": 0.1},
                               "diffuse": {"texture": "maps/checker.png", "filter": "nearest", "wrap": "clamp",
                                           "scale": [0.9, 0.8, 0.7], "uv_scale": [2, 1], "uv_offset": [-0.5, 0]},
                               "specular": 0}
    doc["meshes"]["tri"].update(uvs=[[0, 0], [1, 0], [0.5, 1]], colors=[[1, 1, 1], [0.5, 0.5, 0.5], [1, 0.9, 0.8]])
    doc["meshes"]["ball"] = {"sphere": {"radius": 0.3, "segments": 16, "rings": 8}}
    doc["instances"].append({"mesh": "ball", "material": "red", "translate": [0.6, 0.4, 0.5]})
    return doc


@pytest.fixture
def textured_file(tmp_path):
    folder = tmp_path / "scenes"
    write_png(folder / "maps" / "checker.png", CHECKER)
    path = folder / "textured.json"
    path.write_text(json.dumps(textured_doc()))
    return path


def test_texture_paths_are_relative_to_the_scene_file(textured_file, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # not the scene file's folder
    loaded = pt.load_scene(textured_file)
    (tri, material, _), (ball, same, _) = loaded.scene.instances
    assert same is material and material.textured == ["ambient", "diffuse"]
    kd, ka = material.diffuse, material.ambient
    assert Path(kd.path) == textured_file.parent / "maps" / "checker.png"
    assert (kd.filter, kd.wrap, kd.scale, kd.uv_scale, kd.uv_offset) == (
        "nearest", "clamp", (0.9, 0.8, 0.7), (2.0, 1.0), (-0.5, 0.0))
    assert (ka.filter, ka.wrap, ka.scale, ka.color_space) == ("bilinear", "repeat", (0.1, 0.1, 0.1), "srgb")
    assert ka._image is kd._image  # one file, one decoded image
    assert tri.uvs.tolist() == [[0, 0], [1, 0], [0.5, 1]] and tri.colors[1].tolist() == [0.5, 0.5, 0.5]
    assert ball.triangle_count == 2 * 16 * 7 and ball.uvs is not None
    frame = loaded.render(outputs=["color", "albedo"])
    assert np.all(np.isfinite(frame.color)) and frame.stats["textures"] == 1


def test_textured_round_trip_gives_the_same_image(textured_file, tmp_path):
    loaded = pt.load_scene(textured_file)
    elsewhere = tmp_path / "out" / "deeper"
    elsewhere.mkdir(parents=True)
    loaded.save(elsewhere / "copy.json")
    doc = json.loads((elsewhere / "copy.json").read_text())
    red = doc["materials"]["red"]
    assert red["diffuse"] == {"texture": "../../scenes/maps/checker.png", "filter": "nearest", "wrap": "clamp",
                              "scale": [0.9, 0.8, 0.7], "uv_scale": [2.0, 1.0], "uv_offset": [-0.5, 0.0]}
    assert red["ambient"] == {"texture": "../../scenes/maps/checker.png", "scale": [0.1, 0.1, 0.1]}
    assert doc["meshes"]["ball"] == {"sphere": {"radius": 0.3, "segments": 16, "rings": 8}}
    assert "uvs" in doc["meshes"]["tri"] and "colors" in doc["meshes"]["tri"]
    again = pt.load_scene(elsewhere / "copy.json")
    outputs = [*ALL, "uv", "albedo"]
    a, b = loaded.render(outputs=outputs), again.render(outputs=outputs)
    assert_same_frames(a, b, [name for name in outputs if name != "uv"])
    assert np.array_equal(a.uv, b.uv, equal_nan=True)
    again.save(elsewhere / "again.json")
    assert (elsewhere / "again.json").read_text() == (elsewhere / "copy.json").read_text()


def test_an_obj_with_mtl_textures_saves_them_as_paths(tmp_path):
    write_png(tmp_path / "models" / "wood.png", CHECKER)
    (tmp_path / "models" / "m.mtl").write_text("newmtl wood\nKd 0.8 0.8 0.8\nmap_Kd wood.png\n")
    (tmp_path / "models" / "m.obj").write_text("mtllib m.mtl\nv -1 -1 0\nv 1 -1 0\nv 0 1 0\nvt 0 0\nvt 1 0\n"
                                               "vt 0.5 1\nusemtl wood\nf 1/1 2/2 3/3\n")
    doc = small_doc()
    doc["meshes"] = {"tri": {"obj": "models/m.obj"}}
    doc["instances"] = [{"mesh": "tri"}]
    (tmp_path / "s.json").write_text(json.dumps(doc))
    loaded = pt.load_scene(tmp_path / "s.json")
    loaded.save(tmp_path / "copy.json")
    (written,) = json.loads((tmp_path / "copy.json").read_text())["materials"].values()
    assert written["diffuse"] == {"texture": "models/wood.png", "scale": [float(np.float32(0.8))] * 3}  # MTL's Kd
    outputs = ["color", "albedo"]
    assert_same_frames(pt.load_scene(tmp_path / "copy.json").render(outputs=outputs), loaded.render(outputs=outputs),
                       outputs)


def test_saving_a_texture_made_from_an_array_names_the_material_and_the_slot(tmp_path):
    scene, camera = mixed_scene()
    scene.set_material(1, pt.Material(specular=pt.Texture(np.ones((2, 2, 3)), color_space="linear")))
    with pytest.raises(ValueError, match=r"x\.json: the material of instances\[1\]: specular is a texture made "
                                         r"from an array.* pass its path to pt\.Texture"):
        pt.save_scene(tmp_path / "x.json", scene, camera)
    named = pt.SceneFile(scene, camera, material_names={scene.instances[1][1]: "skin"})
    with pytest.raises(ValueError, match=r"x\.json: material 'skin': specular is a texture made from an array"):
        named.save(tmp_path / "x.json")
    assert not (tmp_path / "x.json").exists()  # nothing half-written


TEXTURE_ERRORS = [
    ('d["materials"]["red"]["diffuse"]["wrp"] = "clamp"', "materials.red.diffuse.wrp: unknown key; expected one of"),
    ('d["materials"]["red"]["diffuse"]["wrap"] = "tile"', "materials.red.diffuse.wrap: must be one of 'repeat'"),
    ('d["materials"]["red"]["diffuse"]["filter"] = 3', "materials.red.diffuse.filter: must be one of"),
    ('d["materials"]["red"]["diffuse"]["texture"] = 3', "materials.red.diffuse.texture: must be a path string, got "
                                                        "a number"),
    ('d["materials"]["red"]["diffuse"]["color_space"] = "rgb"', "materials.red.diffuse.color_space: must be one of "
                                                                "['srgb', 'linear'], got 'rgb'"),
    ('d["materials"]["red"]["diffuse"]["scale"] = -1', "materials.red.diffuse.scale: must be >= 0"),
    ('d["materials"]["red"]["diffuse"]["uv_scale"] = [1]', "materials.red.diffuse.uv_scale: must have 2 components"),
    ('d["materials"]["red"]["diffuse"]["uv_offset"] = [0, "x"]', "materials.red.diffuse.uv_offset[1]: must be a real "
                                                                 "number"),
    ('del d["materials"]["red"]["diffuse"]["texture"]', "materials.red.diffuse: missing required key 'texture'"),
    ('d["materials"]["red"]["shininess"] = {"texture": "maps/checker.png"}', "materials.red.shininess: takes a "
                                                                             "one-channel texture, got 3 channels"),
    ('d["materials"]["red"] = {"preset": "planet", "color": {"texture": "maps/checker.png", "wrap": 1}}',
     "materials.red.color.wrap: must be one of"),
    ('d["meshes"]["tri"]["uvs"] = [[0, 0], [1, 0]]', "meshes.tri.uvs: must have one row per vertex"),
    ('d["meshes"]["tri"]["colors"][0] = [1, -1, 1]', "meshes.tri.colors: must be linear RGB >= 0"),
    ('d["meshes"]["ball"]["sphere"]["segments"] = 2', "meshes.ball.sphere.segments: must be >= 3, got 2"),
    ('d["meshes"]["ball"]["sphere"]["radius"] = "1"', "meshes.ball.sphere.radius: must be a real number"),
    ('d["meshes"]["ball"]["sphere"]["radiu"] = 1', "meshes.ball.sphere.radiu: unknown key; expected one of"),
    ('d["meshes"]["ball"]["sphere"] = 1', "meshes.ball.sphere: must be an object {...}, got a number"),
    ('d["meshes"]["ball"]["faces"] = [[0, 1, 2]]', 'meshes.ball.faces: does not go with "sphere"'),
]


@pytest.mark.parametrize("change, message", TEXTURE_ERRORS, ids=[m[1].split(":")[0] for m in TEXTURE_ERRORS])
def test_bad_textures_uvs_and_spheres_name_the_file_and_the_key(textured_file, change, message):
    doc = textured_doc()
    edit(doc, change)
    textured_file.write_text(json.dumps(doc))
    with pytest.raises(ValueError) as info:
        pt.load_scene(textured_file)
    assert str(info.value).startswith(f"{textured_file}: ")
    assert message in str(info.value)


def test_missing_or_broken_image_files(textured_file):
    doc = textured_doc()
    doc["materials"]["red"]["diffuse"]["texture"] = "maps/absent.png"
    textured_file.write_text(json.dumps(doc))
    with pytest.raises(OSError, match=r"textured\.json: materials\.red\.diffuse\.texture: no such file: .*absent\.png"):
        pt.load_scene(textured_file)
    (textured_file.parent / "maps" / "broken.png").write_bytes(b"not a png")
    doc["materials"]["red"]["diffuse"]["texture"] = "maps/broken.png"
    textured_file.write_text(json.dumps(doc))
    with pytest.raises(ValueError, match=r"textured\.json: materials\.red\.diffuse\.texture: cannot decode image "
                                         r"file .*broken\.png"):
        pt.load_scene(textured_file)


def test_planet_example_is_the_earth_on_a_uv_sphere_under_a_sun():
    loaded = pt.load_scene(ROOT / "examples" / "planet.json")
    ((globe, earth, _),) = loaded.scene.instances
    assert globe.triangle_count == 2 * 128 * 63 and loaded.scene.background == (0.0, 0.0, 0.0)
    assert earth.textured == ["ambient", "diffuse"] and earth.specular == (0.0, 0.0, 0.0)
    assert earth.ambient.scale == pytest.approx((0.1,) * 3) and earth.diffuse.scale == pytest.approx((0.9,) * 3)
    assert Path(earth.diffuse.path).name == "earth_natural_earth_720x360.png"
    assert {type(light) for light in loaded.scene.lights} == {pt.AmbientLight, pt.DirectionalLight}
    camera = pt.Camera(loaded.camera.eye, loaded.camera.target, loaded.camera.up, loaded.camera.fov, 64, 48)
    frame = pt.render(loaded.scene, camera, outputs=["color", "albedo", "uv"])
    assert np.all(np.isfinite(frame.color)) and np.all(frame.color[0, 0] == 0)
    # The camera looks at longitude 12 E, latitude 22 N: the Sahara, sandy (red over blue).
    lon, lat = 360 * frame.uv[24, 32, 0] - 180, 180 * frame.uv[24, 32, 1] - 90
    assert lon == pytest.approx(12, abs=3) and lat == pytest.approx(22, abs=3)
    red, _, blue = frame.albedo[24, 32]
    assert red > blue
