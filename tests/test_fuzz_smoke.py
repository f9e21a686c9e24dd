"""A few seconds of the fuzz campaigns in ``fuzz/``, and the failures they found, minimised.

The smoke tests run the campaigns' own generators and oracles for a small, fixed set of
hypothesis examples (``derandomize``), in this process. The regression tests below them are the
minimal reproducers of what the campaigns found (see ``fuzz/README.md``); each states the
behaviour the bad-input rules of issue 3 ask for.
"""

from __future__ import annotations

import importlib
import sys
import warnings

import numpy as np
import pytest
from hypothesis import HealthCheck, Phase, given, settings
from hypothesis import strategies as st

import phongtrace as pt
from conftest import ROOT

sys.path.insert(0, str(ROOT / "fuzz"))
fuzz_loader = importlib.import_module("fuzz_loader")
fuzz_api = importlib.import_module("fuzz_api")
fuzz_texture = importlib.import_module("fuzz_texture")
_harness = importlib.import_module("_harness")

SMOKE = settings(
    max_examples=60,
    deadline=None,
    derandomize=True,
    database=None,
    phases=[Phase.explicit, Phase.generate],  # no shrinking: the campaign's minimiser is a person
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
)


def _run(target, case, workdir=None):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            target.check(case, workdir)
        except _harness.Violation as v:
            pytest.fail(f"{v.signature}\n{v.detail}\ninput:\n{target.describe(case)[:4000]}")


@SMOKE
@given(rng=st.randoms(use_true_random=False))
def test_fuzz_loader_smoke(rng, tmp_path):
    case = fuzz_loader.generate(rng)
    fuzz_loader.write(case, tmp_path)
    _run(fuzz_loader, case, tmp_path)


@SMOKE
@given(rng=st.randoms(use_true_random=False))
def test_fuzz_api_smoke(rng):
    _run(fuzz_api, fuzz_api.generate(rng))


@SMOKE
@given(rng=st.randoms(use_true_random=False))
def test_fuzz_texture_smoke(rng, tmp_path):
    case = fuzz_texture.generate(rng)
    fuzz_texture.write(case, tmp_path)
    _run(fuzz_texture, case, tmp_path)


# ---------------------------------------------------------------------------------------------
# Regressions found by the campaigns (fuzz/README.md has the write-up)


def _names(exc: pytest.ExceptionInfo, name: str) -> None:
    assert isinstance(exc.value, (TypeError, ValueError)), repr(exc.value)
    assert name in str(exc.value), f"message does not name {name!r}: {exc.value}"


def _quad_scene() -> pt.Scene:
    scene = pt.Scene()
    v = np.array([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]], float)
    scene.add_mesh(pt.Mesh(v, [[0, 1, 2], [0, 2, 3]]))
    scene.add_light(pt.DirectionalLight(direction=(0, 0, -1)))
    return scene


CAMERA = pt.Camera(eye=(0.3, 0.2, 5.0), target=(0, 0, 0), width=4, height=4)
TOP = pt.Camera(eye=(0, 0, 5.0), target=(0, 0, 0), width=1, height=1)  # its one ray hits the origin


def test_obj_with_faces_with_and_without_normals_loads(tmp_path):
    # Legal OBJ: one face references a normal, the other does not. Found: ValueError
    # "normals must have one normal per vertex (6 x 3), got 9 floats".
    path = tmp_path / "mixed.obj"
    path.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nvn 0 0 1\nf 1 2 3\nf 1//1 2//1 3//1\n")
    meshes = pt.load_obj(path)
    assert sum(m.triangle_count for m, _ in meshes) == 2


@pytest.mark.parametrize(
    "make, name",
    [
        (lambda: pt.Camera(fov=10**400), "fov"),
        (lambda: pt.Camera(eye=(10**400, 0, 0)), "eye"),
        (lambda: pt.Material(shininess=10**400), "shininess"),
        (lambda: pt.Material(diffuse=10**400), "diffuse"),
        (lambda: pt.Material.preset("metal", color=(10**400, 0, 0)), "color"),
        (lambda: pt.AmbientLight(intensity=10**400), "intensity"),
        (lambda: pt.DirectionalLight(direction=(0, -(10**400), 0)), "direction"),
        (lambda: pt.PointLight(position=(0, 0, 10**400)), "position"),
        (lambda: pt.SpotLight(position=(0, 0, 1), direction=(0, 0, -1), cutoff=10**400), "cutoff"),
        (lambda: setattr(pt.Scene(), "background", (10**400, 0, 0)), "background"),
        (lambda: pt.Scene().add_mesh(pt.Mesh(np.eye(3), [[0, 1, 2]]), transform=[[10**400, 0, 0, 0]] * 4), "transform"),
        (lambda: pt.brdf(pt.Material(shininess=10**400), (0, 0, 1), (0, 0, 1)), "shininess"),
    ],
)
def test_int_too_large_for_float_raises_value_error(make, name):
    # Found: OverflowError "int too large to convert to float" from float(10**400).
    with pytest.raises(Exception) as exc:
        make()
    _names(exc, name)


def test_render_threads_too_large_raises_value_error():
    # Found: OverflowError "int too big to convert" (threads goes to a usize unchecked). Values
    # that fit a usize but are absurd (2**63) try to start that many threads: see fuzz/README.md.
    with pytest.raises(Exception) as exc:
        pt.render(_quad_scene(), CAMERA, threads=2**64)
    _names(exc, "threads")


@pytest.mark.parametrize("outputs", [None, 5, 1.5])
def test_render_outputs_not_iterable_names_outputs(outputs):
    # Found: TypeError "'NoneType' object is not iterable", naming nothing.
    with pytest.raises(Exception) as exc:
        pt.render(_quad_scene(), CAMERA, outputs=outputs)
    _names(exc, "outputs")


@pytest.mark.parametrize("instance_id", [1, -2, 2**70, "0", 0.0, None])
def test_set_material_bad_instance_id_names_instance_id(instance_id):
    # Found: IndexError "list assignment index out of range" / "cannot fit 'int' into an
    # index-sized integer", and TypeError "list indices must be integers or slices, not str".
    scene = _quad_scene()
    with pytest.raises(Exception) as exc:
        scene.set_material(instance_id, pt.Material())
    _names(exc, "instance_id")


def test_scene_bvh_array_names_bvh():
    # Found: ValueError "The truth value of an array with more than one element is ambiguous".
    with pytest.raises(Exception) as exc:
        pt.Scene(bvh=np.array(["fast", "fast"]))
    _names(exc, "bvh")


@pytest.mark.parametrize("w_in", ["abc", [None, 1, 2], (1j, 0, 0), [b"x", 0, 0]])
def test_brdf_bad_direction_names_argument(w_in):
    # Found: ValueError "could not convert string to float: 'abc'", TypeError "float() argument
    # must be a string or a real number, not 'NoneType'", naming nothing.
    with pytest.raises(Exception) as exc:
        pt.brdf(pt.Material(), w_in, (0, 0, 1))
    _names(exc, "w_in")


def test_bvh_build_with_huge_coordinates_does_not_panic():
    # Found: pyo3_runtime.PanicException "index out of bounds: the len is 21 but the index is
    # 262" in obvhs::cwbvh::bvh2_to_cwbvh (two instances of one triangle ~1e20 across; its area
    # overflows float32). At 1f57777 it raises "ValueError: target must differ from eye" instead,
    # which blames the camera. Refusing such vertices with a ValueError naming them is a fix.
    v = np.array([[0, 0, 0], [0, 0, 1e20], [1e20, 0, 0]])
    try:
        mesh = pt.Mesh(v, [[0, 1, 2]])
        scene = pt.Scene()
        scene.add_mesh(mesh)
        scene.add_mesh(mesh)
        frame = pt.render(scene, CAMERA, outputs=["depth"])
    except ValueError as exc:
        # Refusing the vertices, or (render space is float32 centred on the geometry) a camera
        # too close to place beside geometry this large, with that reason: both acceptable.
        assert "vertices" in str(exc) or ("eye" in str(exc) and "float32" in str(exc)), exc
    else:
        assert not np.isnan(frame.depth).any()


@pytest.mark.parametrize("size", [1e5, 1e10, 1e19])
def test_large_triangle_in_view_is_hit_and_lit(size):
    # The triangle spans +-size in z = 0 and the camera is 5 units away. At f6c18ea, +-1e10 is hit
    # but gets a zero normal and black colour (|cross|^2 overflows float32), and +-1e19 gives NaN
    # depths. At 1f57777 (render space scaled to the geometry) every ray misses from +-1e5 to
    # +-1e10, and +-1e19 raises "target must differ from eye". +-1e4 is fine at both commits.
    v = np.array([[-size, -size, 0], [size, -size, 0], [0, size, 0]])
    scene = pt.Scene()
    try:
        scene.add_mesh(pt.Mesh(v, [[0, 1, 2]]))
    except ValueError as exc:  # refusing vertices this large is acceptable too
        assert "vertices" in str(exc)
        return
    scene.add_light(pt.DirectionalLight(direction=(0, 0, -1)))
    # Since the camera's axes come from its world-space description (79c5edf), even 5 units
    # from a triangle 1e19 across (eye and target one float32 point in render space) renders.
    frame = pt.render(scene, CAMERA, outputs=["color", "depth", "normal"])
    assert np.isfinite(frame.depth).all(), f"depths {np.unique(frame.depth)}"
    np.testing.assert_allclose(np.linalg.norm(frame.normal, axis=-1), 1.0, atol=1e-5)
    assert (frame.color > 0.5).all()


@pytest.mark.parametrize(
    "change, name",
    [
        (lambda s, c: s.add_light(pt.PointLight(position=(0, 0, 3), intensity=1e308)), "intensity"),
        (lambda s, c: s.add_light(pt.AmbientLight(intensity=1e39)), "intensity"),
        (lambda s, c: s.add_light(pt.PointLight(position=(3.5e38, 3.5e38, 3.5e38))), "position"),
        (lambda s, c: setattr(s, "background", (1e39, 0, 0)), "background"),
        (lambda s, c: pt.Camera(eye=(3.5e38, 3.5e38, 3.5e38), width=4, height=4), "eye"),
        # All valid: 1e30 (an issue-3 hard case) times 1/(c r^2) for a light 1e-5 above the point seen.
        (lambda s, c: (s.add_light(pt.PointLight((0, 0, 1e-5), 1e30, (0, 0, 1))), TOP)[1], "intensity"),
    ],
)
def test_values_beyond_float32_are_refused_or_render_finite(change, name):
    # Found: values finite in float64 but not in float32 pass validation, then the float32 core
    # renders inf colour (intensity 1e308, background 1e39), NaN colour (light at 3.5e38) or
    # NaN depth (eye at 3.5e38); valid values multiply past float32 (1e30 intensity close to a
    # light with quadratic attenuation). Either a ValueError naming the argument or a finite image.
    scene = _quad_scene()
    try:
        camera = change(scene, CAMERA)
        camera = camera if isinstance(camera, pt.Camera) else CAMERA
        frame = pt.render(scene, camera, outputs=["color", "depth"])
    except ValueError as exc:
        assert name in str(exc), exc
    else:
        assert np.isfinite(frame.color).all()
        assert not np.isnan(frame.depth).any() and (frame.depth > 0).all()


COLLINEAR_CASES = [
    # Found at f6c18ea: one collinear triangle, rotated; NaN normal at pixel (4, 2), depth 53.77.
    (
        [[0, 1, 2]],
        [
            [-0.01549588525426771, 0.46044073366914257, 0.8875551860692432, -1.0415720882242998],
            [-0.9324650184306733, 0.3137655917654576, -0.17905346359999968, 1.1716299758397504],
            [-0.3609277863275017, -0.8303887548626212, 0.4244828016002945, 0.11778773917389217],
            [0.0, 0.0, 0.0, 1.0],
        ],
        np.float64,
        {
            "eye": (-29.59293826912174, 21.09770086810901, -40.86280669309675),
            "target": (-1.0415720882242998, 1.1716299758397504, 0.11778773917389217),
            "up": (-0.5621760403962547, -1.4489238359962888, -0.3128423407149187),
            "fov": 0.001,
            "width": 5,
            "height": 9,
        },
    ),
    # Found at 1f57777: the same triangle beside a real one, scaled by ~5e-4; NaN normal at
    # pixel (1, 1) on primitive 0 (the collinear one), depth 0.0135, every preset and spp.
    (
        [[0, 1, 2], [0, 1, 3]],
        [
            [-2.23059862e-04, -9.29363887e-05, -2.80794920e-05, -1.15050352e00],
            [-5.18976187e-04, 3.67511711e-05, -8.06265307e-05, 2.40193233e-01],
            [-4.74911911e-04, 3.48990011e-06, 1.01295955e-04, 1.72241151e-01],
            [0.0, 0.0, 0.0, 1.0],
        ],
        np.float32,
        {
            "eye": (-1.157657804240162, 0.24233323350568486, 0.18353570289846444),
            "up": (1.1103341768258388, 0.08664744027804626, 0.6868997768246256),
            "target": (-1.1505035161972046, 0.2401932328939438, 0.17224115133285522),
            "width": 3,
            "height": 3,
        },
    ),
]


@pytest.mark.parametrize("faces, transform, dtype, camera", COLLINEAR_CASES)
def test_collinear_triangle_is_never_hit_with_a_nan_normal(faces, transform, dtype, camera):
    # Found (all arguments valid): the zero-area triangle (0,0,0) (1,0,0) (2,0,0), transformed, is
    # hit and its normal output is NaN. The README says zero-area triangles are never hit.
    world_from_object = np.array(transform, dtype=dtype)
    scene = pt.Scene()
    mesh = pt.Mesh([[0.0, 0, 0], [1, 0, 0], [2, 0, 0], [0, 1, 0]], faces)
    scene.add_mesh(mesh, transform=world_from_object)
    scene.add_light(pt.AmbientLight(1.0))
    camera = pt.Camera(**camera)
    frame = pt.render(scene, camera, outputs=["color", "depth", "normal"])
    assert np.isfinite(frame.normal).all(), f"NaN normal at {np.argwhere(~np.isfinite(frame.normal).all(-1)).tolist()}"
    assert np.isfinite(frame.color).all()


def test_outputs_as_a_numpy_array_are_accepted_and_bad_ones_name_the_argument():
    # Found: outputs=np.array("color") (0-d) raised "iteration over a 0-d array".
    scene, camera = pt.default_scene(4, 4)
    assert pt.render(scene, camera, outputs=np.array("depth")).outputs == ["depth"]
    assert pt.render(scene, camera, outputs=np.array(["color", "depth"])).outputs == ["color", "depth"]
    with pytest.raises(TypeError, match="outputs must be a list of output names"):
        pt.render(scene, camera, outputs=np.array(3))


def test_brdf_arrays_that_do_not_broadcast_name_the_arguments():
    # Found: numpy's "shape mismatch" message named none of w_in, w_out, normal.
    with pytest.raises(ValueError, match=r"w_in, w_out and normal must broadcast together, got shapes "
                                         r"w_in \(3, 3\), w_out \(2, 3\), normal \(3,\)"):
        pt.brdf(pt.Material(), np.ones((3, 3)), np.ones((2, 3)), (0.0, 0.0, 1.0))


def test_png_with_an_empty_iccp_chunk_names_data_and_the_path(tmp_path):
    # Found by fuzz_texture.py: Pillow's iCCP reader raised IndexError "index out of range" on a
    # chunk of length 0 (CRC valid), and it escaped pt.Texture.
    png = (
        b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR\x00\x00\x00\x01\x00\x00\x00\x01\x08\x06\x00\x00\x00\x1f\x15\xc4\x89"
        b"\x00\x00\x00\rIDATx\x01c\xb8X\xf0\xe0\x19\x00\x07?\x03\x08\xeb<\xd5\r"
        b"\x00\x00\x00\x00iCCP\xa5\x89\x19>\x00\x00\x00\x00IEND\xaeB`\x82"
    )
    path = tmp_path / "empty_iccp.png"
    path.write_bytes(png)
    with pytest.raises(ValueError, match=f"data: cannot decode image file {path}"):
        pt.Texture(path)
