"""Hard cases, one named test each: the exact documented value or bound, not just "no exception".

Geometry: watertightness (zero escaping rays), scale and distance invariance, degenerate
triangles. Shading: every guard the README lists under "Guarded values".
"""

from __future__ import annotations

import numpy as np
import pytest

import phongtrace as pt
from conftest import SPOT, icosphere

ALL = ["color", "depth", "normal", "instance_id", "primitive_id"]


def one_pixel_camera(eye=(0.0, 0.0, 3.0), target=(0.0, 0.0, 0.0)) -> pt.Camera:
    """A 1x1 camera: its single ray is exactly ``normalize(target - eye)``."""
    return pt.Camera(eye=eye, target=target, fov=10.0, width=1, height=1)


def corner_triangle() -> pt.Mesh:
    """Vertex 0 at the origin, so a ray along -z from (0, 0, 3) hits exactly (0, 0, 0)."""
    return pt.Mesh([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]], [[0, 1, 2]])


def single(mesh: pt.Mesh, material: pt.Material, *lights, camera=None, outputs=("color",)) -> pt.Frame:
    scene = pt.Scene()
    scene.add_mesh(mesh, material)
    for light in lights:
        scene.add_light(light)
    return pt.render(scene, camera or one_pixel_camera(), outputs=list(outputs))


M = pt.Material(emissive=(0.01, 0.02, 0.03), ambient=(0.1, 0.2, 0.3), diffuse=0.5, specular=0.25, shininess=8.0)
BASE = np.array(M.emissive) + np.array(M.ambient) * 0.5  # ke + ka Ia with Ia = 0.5
AMBIENT = pt.AmbientLight(0.5)


# ---------------------------------------------------------------- geometry


def _closed_meshes():
    (spot, _), = pt.load_obj(SPOT)
    return {"spot": spot, "icosphere": icosphere(3)}


@pytest.mark.parametrize("name", ["spot", "icosphere"])
@pytest.mark.parametrize("placement", ["unit", "translated_1e5", "scaled_1e-4"])
@pytest.mark.parametrize("inside", [False, True])
def test_no_ray_escapes_a_closed_mesh(name, placement, inside):
    mesh = _closed_meshes()[name]
    lo, hi = mesh.bounds()
    centre = (lo + hi) / 2
    scale, shift = {"unit": (1.0, 0.0), "translated_1e5": (1.0, 1e5), "scaled_1e-4": (1e-4, 0.0)}[placement]
    m = np.diag([scale, scale, scale, 1.0])
    m[:3, 3] = shift
    scene = pt.Scene()
    scene.add_mesh(mesh, transform=m)
    world_centre = centre * scale + shift
    if inside:
        # The icosphere's centre is inside it; the spot mesh's body centre is inside its torso.
        eye = world_centre if name == "icosphere" else (np.array([0.0, 0.0, 0.2]) * scale + shift)
        target = eye + np.array([0.3, -0.2, 1.0]) * scale
        fov = 120.0
    else:
        radius = np.linalg.norm(hi - lo) / 2 * scale
        eye = world_centre + np.array([0.4, 0.3, 1.0]) / np.linalg.norm([0.4, 0.3, 1.0]) * 3 * radius
        target, fov = world_centre, 30.0
    # Odd and even sizes put pixel centres on many shared edges and vertices of the mesh.
    for w, h in ((97, 89), (128, 128)):
        camera = pt.Camera(eye=eye, target=target, fov=fov, width=w, height=h)
        f = pt.render(scene, camera, outputs=["instance_id", "depth"])
        if inside:
            escaped = int(np.sum(f.instance_id < 0))
        else:
            # From outside, a ray escapes when it enters the mesh's silhouette and hits nothing;
            # compare against the silhouette of a render of the same mesh with the
            # fastest-built BVH (different tree, same watertight test): identical coverage.
            other = pt.Scene(bvh="fastest")
            other.add_mesh(mesh, transform=m)
            g = pt.render(other, camera, outputs=["instance_id"])
            escaped = int(np.sum((f.instance_id < 0) != (g.instance_id < 0)))
            assert np.mean(f.instance_id >= 0) > 0.05
        assert escaped == 0, f"{escaped} rays escaped"
        assert np.all(f.depth[f.instance_id >= 0] > 0)


def _placed_image(mesh: pt.Mesh, scale: float, shift: float) -> pt.Frame:
    m = np.diag([scale, scale, scale, 1.0])
    m[:3, 3] = shift
    scene = pt.Scene()
    scene.add_mesh(mesh, M, transform=m)
    scene.add_light(AMBIENT)
    scene.add_light(pt.DirectionalLight(direction=(-0.3, -1.0, -0.5), intensity=0.8))
    scene.add_light(pt.PointLight(position=np.array([1.0, 2.0, 2.0]) * scale + shift, intensity=0.9,
                                  attenuation=(1.0, 0.0, 0.0)))
    eye = np.array([0.6, 0.5, 2.8]) * scale + shift
    target = np.array([0.0, 0.1, 0.2]) * scale + shift
    camera = pt.Camera(eye=eye, target=target, fov=40.0, width=96, height=72)
    return pt.render(scene, camera, outputs=ALL)


@pytest.mark.parametrize("scale, shift", [(1.0, 1e5), (1.0, 1e6), (1e-4, 0.0), (1e-4, 1e3)])
def test_far_and_tiny_geometry_render_like_unit_scale(scale, shift):
    (spot, _), = pt.load_obj(SPOT)
    mesh = spot.with_smooth_normals()
    ref = _placed_image(mesh, 1.0, 0.0)
    got = _placed_image(mesh, scale, shift)
    # Render space is centred on the geometry, so only the rounding of the placement differs.
    # Measured: no pixel changes hit/miss or triangle, colour within 2e-5, depth within 2e-6 rel.
    np.testing.assert_array_equal(got.instance_id, ref.instance_id)
    same = got.primitive_id == ref.primitive_id
    assert np.mean(same) > 0.999
    np.testing.assert_allclose(got.color, ref.color, atol=2e-5)
    hit = ref.instance_id >= 0
    np.testing.assert_allclose(got.depth[hit] / scale, ref.depth[hit], rtol=2e-6)
    np.testing.assert_allclose(got.normal, ref.normal, atol=2e-5)


def test_degenerate_triangles_are_never_hit_and_never_nan():
    v = np.array([[0, 0, 0], [1, 0, 0], [2, 0, 0], [0, 1, 0], [0, 1, 0]], dtype=float)
    faces = [[0, 1, 2], [0, 0, 0], [3, 4, 3], [1, 1, 3]]  # collinear, a point, repeated vertices
    scene = pt.Scene()
    scene.add_mesh(pt.Mesh(v, faces), M)
    scene.add_light(AMBIENT)
    f = pt.render(scene, pt.Camera(eye=(0.5, 0.3, 2.0), target=(0.5, 0.3, 0.0), width=33, height=33), outputs=ALL)
    assert np.all(f.instance_id == -1) and np.all(np.isfinite(f.color)) and np.all(np.isinf(f.depth))


# ---------------------------------------------------------------- shading guards


def test_n_dot_l_exactly_zero_gives_no_direct_light():
    # A directional light travelling along the surface: N.L = 0 exactly, so B = 0.
    f = single(corner_triangle(), M, AMBIENT, pt.DirectionalLight(direction=(1.0, 0.0, 0.0), intensity=5.0))
    np.testing.assert_allclose(f.color[0, 0], BASE, rtol=1e-6)


def test_n_dot_l_slightly_negative_gives_no_direct_light():
    f = single(corner_triangle(), M, AMBIENT, pt.DirectionalLight(direction=(1.0, 0.0, 1e-7), intensity=5.0))
    np.testing.assert_allclose(f.color[0, 0], BASE, rtol=1e-6)


def test_interpolated_normal_facing_away_is_flipped_to_the_viewer():
    # Geometric normal +z faces the camera; the supplied normals point to -z (away): they are
    # flipped into the geometric normal's hemisphere.
    mesh = pt.Mesh(corner_triangle().vertices, [[0, 1, 2]], normals=[[0, 0, -1]] * 3)
    light = pt.DirectionalLight(direction=(0.0, 0.0, -1.0), intensity=1.0)
    f = single(mesh, M, AMBIENT, light, outputs=["color", "normal"])
    np.testing.assert_allclose(f.normal[0, 0], (0.0, 0.0, 1.0))
    # Flipped to +z: lit head-on, N.L = 1, N.H = 1.
    np.testing.assert_allclose(f.color[0, 0], BASE + 0.5 + 0.25, rtol=1e-6)


def test_interpolated_normal_past_the_silhouette_falls_back_to_the_geometric_one():
    # The supplied normal is in the geometric normal's hemisphere (+z) but faces away from this
    # viewer (a smooth mesh's silhouette): shading uses the geometric normal +z instead.
    tilted = np.array([-0.9, 0.0, 0.3]) / np.linalg.norm([-0.9, 0.0, 0.3])
    mesh = pt.Mesh(corner_triangle().vertices, [[0, 1, 2]], normals=[tilted] * 3)
    camera = one_pixel_camera(eye=(3.3, 0.3, 1.0), target=(0.3, 0.3, 0.0))  # V.tilted < 0
    f = single(mesh, M, AMBIENT, pt.DirectionalLight((0.0, 0.0, -1.0)), camera=camera, outputs=["normal"])
    np.testing.assert_allclose(f.normal[0, 0], (0.0, 0.0, 1.0), atol=1e-7)


def test_negative_n_dot_h_is_clamped_before_the_power():
    # Light grazing from +x, viewer from -x side: N.L > 0 but N.H < 0 is impossible for unit
    # vectors above the surface; test the Phong lobe instead, where R.V < 0 happens.
    m = pt.Material(ambient=0.0, diffuse=0.0, specular=1.0, shininess=3.0, specular_model="phong")
    light = pt.DirectionalLight(direction=(-1.0, 0.0, -1.0), intensity=1.0)  # L = (1, 0, 1)/sqrt 2
    # V = L: R = (-1, 0, 1)/sqrt2 is perpendicular to V, R.V = 0 exactly.
    cam = one_pixel_camera(eye=(3.3, 0.3, 3.0), target=(0.3, 0.3, 0.0))
    f = single(corner_triangle(), m, light, camera=cam, outputs=["color", "instance_id"])
    assert f.instance_id[0, 0] == 0 and f.color[0, 0, 0] == 0.0
    cam2 = one_pixel_camera(eye=(3.3, 0.3, 1.0), target=(0.3, 0.3, 0.0))  # R.V < 0
    f2 = single(corner_triangle(), m, light, camera=cam2, outputs=["color", "instance_id"])
    assert f2.instance_id[0, 0] == 0 and f2.color[0, 0, 0] == 0.0
    assert np.all(pt.brdf(m, (1.0, 0.0, 1.0), (1.0, 0.0, 0.2)) == 0.0)


def test_light_opposite_the_viewer_has_no_halfway_vector():
    # L == -V: H = normalize(0) is undefined. Such a light is behind the surface (B = 0),
    # and the lobe evaluates to 0 rather than NaN.
    light = pt.DirectionalLight(direction=(0.0, 0.0, 1.0), intensity=1.0)  # L = -z, V = +z
    f = single(corner_triangle(), M, AMBIENT, light)
    np.testing.assert_allclose(f.color[0, 0], BASE, rtol=1e-6)
    assert np.all(np.isfinite(pt.brdf(M, (0.0, 0.0, -1.0), (0.0, 0.0, 1.0))))


def test_shininess_zero_gives_ks_wherever_lit():
    # 0^0 = 1 by definition here: a constant lobe.
    m = pt.Material(ambient=0.0, diffuse=0.0, specular=0.4, shininess=0.0)
    light = pt.DirectionalLight(direction=(-1.0, 0.0, -0.01), intensity=1.0)  # grazing, N.H small
    f = single(corner_triangle(), m, light)
    np.testing.assert_allclose(f.color[0, 0], 0.4, rtol=1e-6)


def test_shininess_1e4_underflows_to_exact_zero():
    m = pt.Material(ambient=0.0, diffuse=0.0, specular=1.0, shininess=1e4)
    # Light 0.275 rad off the normal: N.H = cos(0.1375) = 0.99056, and 0.99056^1e4 = 1e-41 is a
    # subnormal float32, flushed to exactly 0.
    off_peak = pt.DirectionalLight(direction=(-np.tan(0.275), 0.0, -1.0), intensity=1.0)
    assert 0 < np.float32(np.cos(0.1375)) ** np.float32(1e4) < np.finfo(np.float32).tiny
    assert single(corner_triangle(), m, off_peak).color[0, 0, 0] == 0.0
    peak = pt.DirectionalLight(direction=(0.0, 0.0, -1.0), intensity=1.0)  # N.H = 1 exactly
    assert single(corner_triangle(), m, peak).color[0, 0, 0] == 1.0
    # Values below the smallest normal float are flushed to 0, never subnormal.
    lobe = pt.brdf(m, np.array([[np.sin(a), 0, np.cos(a)] for a in np.linspace(0.05, 1.5, 50)]), (0, 0, 1))
    assert np.all((lobe == 0) | (lobe >= np.finfo(np.float32).tiny))


@pytest.mark.parametrize("kind", ["point", "spot"])
def test_light_exactly_at_the_shading_point_contributes_nothing(kind):
    # The ray hits (0, 0, 0) exactly; a light there has r = 0 and no direction.
    light = (pt.PointLight(position=(0.0, 0.0, 0.0), intensity=10.0) if kind == "point"
             else pt.SpotLight(position=(0.0, 0.0, 0.0), direction=(0.0, 0.0, -1.0), intensity=10.0))
    f = single(corner_triangle(), M, AMBIENT, light, outputs=["color", "depth"])
    assert f.depth[0, 0] == 3.0
    np.testing.assert_allclose(f.color[0, 0], BASE, rtol=1e-6)


def test_zero_attenuation_means_no_attenuation():
    light = pt.PointLight(position=(0.0, 0.0, 2.0), intensity=0.7, attenuation=(0.0, 0.0, 0.0))
    f = single(corner_triangle(), M, AMBIENT, light)
    np.testing.assert_allclose(f.color[0, 0], BASE + 0.7 * (0.5 + 0.25), rtol=1e-6)


def test_spot_just_inside_and_just_outside_the_cone():
    # Spot at (0, 0, 1) pointing down; the hit point (0, 0, 0)... moved off-axis by tilting S.
    hit_angle = 20.0
    tilt = np.radians(hit_angle)
    s_dir = (np.sin(tilt), 0.0, -np.cos(tilt))  # the axis is 20 degrees from the line to the point
    inside = pt.SpotLight(position=(0.0, 0.0, 1.0), direction=s_dir, intensity=1.0, cutoff=hit_angle + 1e-3,
                          exponent=2.0)
    outside = pt.SpotLight(position=(0.0, 0.0, 1.0), direction=s_dir, intensity=1.0, cutoff=hit_angle - 1e-3,
                           exponent=2.0)
    cos2 = np.cos(tilt) ** 2
    np.testing.assert_allclose(single(corner_triangle(), M, AMBIENT, inside).color[0, 0],
                               BASE + cos2 * (0.5 + 0.25), rtol=1e-5)
    np.testing.assert_allclose(single(corner_triangle(), M, AMBIENT, outside).color[0, 0], BASE, rtol=1e-6)


def test_spot_cutoff_zero_lights_only_its_axis():
    on_axis = pt.SpotLight(position=(0.0, 0.0, 1.0), direction=(0.0, 0.0, -1.0), intensity=1.0, cutoff=0.0)
    np.testing.assert_allclose(single(corner_triangle(), M, AMBIENT, on_axis).color[0, 0],
                               BASE + 0.5 + 0.25, rtol=1e-6)
    off = pt.SpotLight(position=(0.0, 0.0, 1.0), direction=(1e-3, 0.0, -1.0), intensity=1.0, cutoff=0.0)
    np.testing.assert_allclose(single(corner_triangle(), M, AMBIENT, off).color[0, 0], BASE, rtol=1e-6)


def test_spot_cutoff_90_lights_the_half_space():
    # cutoff 90: every point in front of the light's plane is inside; fspot = cos^e.
    spot = pt.SpotLight(position=(-1.0, 0.0, 1.0), direction=(1.0, 0.0, 0.0), intensity=1.0, cutoff=90.0,
                        exponent=1.0, attenuation=(0.0, 0.0, 0.0))
    # L = (-1, 0, 1)/sqrt2, (-L).S = 1/sqrt2, N.L = 1/sqrt2, N.H = cos(22.5 deg).
    ndh = np.cos(np.pi / 8)
    want = BASE + (1 / np.sqrt(2)) * (0.5 / np.sqrt(2) + 0.25 * ndh**8)
    np.testing.assert_allclose(single(corner_triangle(), M, AMBIENT, spot).color[0, 0], want, rtol=1e-5)
    behind = pt.SpotLight(position=(1.0, 0.0, 1.0), direction=(1.0, 0.0, 0.0), intensity=1.0, cutoff=90.0)
    np.testing.assert_allclose(single(corner_triangle(), M, AMBIENT, behind).color[0, 0], BASE, rtol=1e-6)


@pytest.mark.parametrize("bad", ["zero", "nan", "non_unit"])
def test_unusable_or_non_unit_vertex_normals(bad):
    flat = single(corner_triangle(), M, AMBIENT, pt.DirectionalLight(direction=(-0.3, -0.2, -1.0)),
                  camera=pt.Camera(eye=(0.3, 0.3, 2.0), target=(0.3, 0.3, 0.0), width=9, height=9),
                  outputs=["color", "normal"])
    normals = {"zero": np.zeros((3, 3)), "nan": np.full((3, 3), np.nan), "non_unit": np.array([[0, 0, 5.0]] * 3)}[bad]
    mesh = pt.Mesh(corner_triangle().vertices, [[0, 1, 2]], normals=normals)
    got = single(mesh, M, AMBIENT, pt.DirectionalLight(direction=(-0.3, -0.2, -1.0)),
                 camera=pt.Camera(eye=(0.3, 0.3, 2.0), target=(0.3, 0.3, 0.0), width=9, height=9),
                 outputs=["color", "normal"])
    # Unusable normals fall back to the geometric normal; non-unit ones are renormalised:
    # all three give exactly the flat-shaded image.
    np.testing.assert_array_equal(got.color, flat.color)
    np.testing.assert_array_equal(got.normal, flat.normal)


def test_intensities_of_1e30_stay_finite_and_exact():
    light = pt.DirectionalLight(direction=(0.0, 0.0, -1.0), intensity=1e30)
    f = single(corner_triangle(), M, pt.AmbientLight(1e30), light)
    want = np.array(M.emissive) + np.array(M.ambient) * 1e30 + 1e30 * 0.75
    np.testing.assert_allclose(f.color[0, 0], want, rtol=1e-6)
    # Beyond float32: saturates at the largest float32 instead of inf or NaN.
    near = pt.PointLight(position=(0.0, 0.0, 1e-20), intensity=1e30, attenuation=(0.0, 0.0, 1.0))
    f = single(corner_triangle(), pt.Material(diffuse=1.0, specular=0.0), near)
    assert f.color[0, 0, 0] == np.finfo(np.float32).max


def test_camera_inside_a_closed_mesh_sees_its_inside():
    scene = pt.Scene()
    scene.add_mesh(icosphere(2), M)
    scene.add_light(AMBIENT)
    scene.add_light(pt.PointLight(position=(0.0, 0.0, 0.0), intensity=1.0))
    f = pt.render(scene, pt.Camera(eye=(0.1, 0.0, 0.0), target=(1.0, 0.2, 0.3), fov=150, width=64, height=48),
                  outputs=ALL)
    assert np.all(f.instance_id == 0)
    assert np.all((f.depth > 0) & (f.depth < 1.2))
    # Two-sided: the normal faces the viewer (inward), so the light at the centre lights it.
    d = pt.Camera(eye=(0.1, 0.0, 0.0), target=(1.0, 0.2, 0.3), fov=150, width=64, height=48).ray_directions()
    assert np.all(np.sum(f.normal * d, axis=-1) < 0)
    assert np.all(f.color > BASE.min())


@pytest.mark.parametrize("outputs", [["color"], ["color", "emissive"]])
@pytest.mark.parametrize("spp", [2, 4])
def test_saturated_samples_average_to_a_saturated_pixel_not_inf(spp, outputs):
    # Each sample saturates at the largest float32; their sum must too (it was inf above 1 spp).
    big = np.finfo(np.float32).max
    scene = pt.Scene()
    scene.add_mesh(corner_triangle(), pt.Material(emissive=big * 0.9, ambient=0.0, diffuse=0.0, specular=0.0))
    scene.background = (big * 0.9, 0.0, 0.0)
    f = pt.render(scene, pt.Camera(eye=(0.2, 0.2, 3.0), target=(0.2, 0.2, 0.0), fov=60.0, width=4, height=4),
                  spp=spp, outputs=outputs)
    assert np.isfinite(f.color).all()
    assert f.color[..., 0].min() >= np.float32(big * 0.9)
    for name in outputs[1:]:
        assert np.isfinite(f[name]).all()


def test_a_texel_times_a_huge_scale_saturates_instead_of_inf():
    # 2.0 x 3e38 is beyond float32: the coefficient saturates, and so does the colour.
    big = float(np.finfo(np.float32).max)
    tex = pt.Texture(np.full((2, 2, 3), 2.0, np.float32), color_space="linear", scale=big)
    mesh = pt.Mesh(corner_triangle().vertices, corner_triangle().faces, uvs=np.zeros((3, 2)))
    for slot in ("emissive", "ambient", "diffuse", "specular"):
        m = pt.Material(**{slot: tex})
        f = single(mesh, m, AMBIENT, pt.DirectionalLight(direction=(0.0, 0.0, -1.0)), outputs=("color", "albedo"))
        assert np.isfinite(f.color).all() and np.isfinite(f.albedo).all(), slot
        assert f.color.max() >= 1e38, slot  # saturated coefficient (times Ia = 0.5 for ambient)
        if slot == "diffuse":
            assert f.albedo.max() == np.finfo(np.float32).max
