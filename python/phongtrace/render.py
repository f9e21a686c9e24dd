"""``render()`` and ``explain()``; the :class:`Frame` a render returns is in ``frame.py``."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Iterable
from contextlib import AbstractContextManager

import numpy as np

from . import _core, spectrum
from ._validate import integer, number
from .camera import Camera
from .frame import Frame
from .scene import Scene
from .spectrum import DEFAULT_WAVELENGTHS, XYZ_FROM_SRGB
from .texture import Texture

#: Outputs made from a core output after the render, each with the one it needs: the shading
#: normal rotated into the camera frame (in the camera's convention; zeros stay zeros on a miss).
_DERIVED = {"normal_camera": "normal", "xyz": "color"}
#: Output names ``render`` accepts, besides ``"light:<index>"`` (one light's contribution).
OUTPUTS = (*_core.OUTPUTS, *_DERIVED)
#: The most worker threads a render accepts.
MAX_THREADS = 1024
#: How ``render(layout=...)`` traces camera rays: packets over a binary BVH, or single rays over
#: the compressed 8-wide BVH (the same hits either way).
LAYOUTS = ("bvh2", "cwbvh")
#: Arithmetic ``render(precision=...)`` accepts: the fast float32 path, or the float64 reference.
PRECISIONS = ("f32", "f64")
#: Sample placements ``render(sampler=...)`` accepts.
SAMPLERS = ("stratified", "random")
#: The per-term outputs among them: with ``"light:<index>"`` they sum exactly to ``color``.
TERMS = ("emissive", "ambient", "diffuse", "specular", "reflected")


def render(
    scene: Scene,
    camera: Camera,
    spp: int = 1,
    outputs: Iterable[str] = ("color",),
    *,
    seed: int = 0,
    sampler: str = "stratified",
    tolerance: float | None = None,
    precision: str = "f32",
    layout: str = "bvh2",
    max_depth: int = 1,
    threads: int | None = None,
    progress: Callable[[int, int], object] | None = None,
    light_cutoff: float = 0.0,
    wavelengths: int | None = None,
) -> Frame:
    """Ray traces ``scene`` through ``camera`` and returns a :class:`Frame`.

    ``spp=1`` traces one ray through each pixel centre; ``spp=N`` averages N stratified
    (correlated multi-jittered) samples with a box filter, deterministic for a given ``seed``
    whatever the thread count. ``sampler="random"`` places them independently instead (the
    unstratified baseline, for comparison).

    Adaptive sampling: with ``tolerance=t``, ``spp`` is a budget. Every pixel first takes
    ``max(4, spp // 8)`` samples; only pixels where those differ by more than ``t`` in some
    colour channel (silhouettes, shadow and spot edges, highlights) take the rest.
    ``frame.stats["samples"]`` counts the samples taken and the ``"sample_count"`` output gives
    them per pixel.

    ``precision="f64"`` is the exact reference mode: geometry, rays, intersection and shading in
    double precision (a separate, slower path), returning float64 ``color``, ``depth`` and
    ``normal``; per-term outputs and ``tolerance`` are not available there, and
    ``stats["trace_s"]`` is the whole render's time.

    ``layout`` picks how camera and shadow rays are traced, never what they hit: ``"bvh2"``
    (default) in packets over a binary BVH (an 8x8 tile's camera rays together, then its shadow
    rays toward each light together), ``"cwbvh"`` one at a time over the compressed 8-wide BVH
    that reflection rays always use (about 3.7x slower on the bunny at 1080p).
    Only the ``outputs`` named are computed (see :data:`OUTPUTS`). ``threads`` sets the worker
    count (``None`` = one per core); the image is the same for any count. ``progress`` is called
    as ``progress(rows_done, rows_total)`` about 20 times a second. The GIL is released while
    rendering, and Ctrl-C stops the render with KeyboardInterrupt.

    Lights: each 8x8 tile shades only the lights that can reach its hits (a spot cone that
    misses them, a light behind every hit's hemisphere, or a light on materials with no ``kd``
    and ``ks`` is left out, which changes nothing). ``light_cutoff=eps > 0`` also skips, per
    tile, each light whose largest possible term there is below ``eps``;
    ``frame.stats["cutoff_bound"]`` is the largest sum of what was skipped at a tile (an upper
    bound of any pixel's error in every channel of the colour) and
    ``frame.stats["lights_per_tile"]`` the mean number of lights a tile shaded. The f64
    reference shades every light (``light_cutoff`` must be 0 there).

    Spectral colour: a scene whose materials or lights hold a :class:`Spectrum` renders
    spectrally, its RGB coefficients upsampled (Smits 1999, see :meth:`Spectrum.from_rgb`); any
    other scene renders in RGB unless ``wavelengths`` is given. ``wavelengths=N`` (default
    :data:`DEFAULT_WAVELENGTHS`) is the number of stratified wavelength samples over 360-830 nm
    (the midpoints of N equal bins). The model is linear in every spectrum and its geometric
    factors do not depend on the wavelength, so each material's colour under each light is
    integrated once per render (CIE 1931 2-degree matching functions -> XYZ -> linear sRGB, D65
    white, no chromatic adaptation) and the kernels sum them per pixel: the wavelength count
    costs time only before the loop, and every per-term output still sums to ``color``. The
    ``"xyz"`` output gives CIE XYZ (any render's colour, converted). Textures and vertex colours
    are RGB: their colour at each hit is upsampled there (the Smits bases under each light,
    integrated beforehand, weighted per hit). Mirrors blend in RGB (``reflectivity`` as a Spectrum
    is its RGB under D65); ``precision="f64"`` renders spectrally too (f64 geometry and shading
    over the same f32 colour tables); ``light_cutoff`` is RGB-only for now and raises an error in a
    spectral render.

    ``max_depth`` bounds the mirror bounces followed for materials with ``reflectivity > 0``
    (0 turns reflections off). Per-term outputs (:data:`TERMS` and ``"light:<index>"``) are
    computed only when requested; ``frame.stats["effects"]`` lists what was simulated and
    :func:`explain` says why.
    """
    with _rendering(scene):
        args = _native_args(scene, camera, spp, outputs, seed, max_depth, threads, sampler, tolerance, precision,
                            layout, light_cutoff, wavelengths)
        arrays = scene._native.render(args, progress=_progress(progress))
    arrays["background"] = args["background"]
    return Frame(_derive(arrays, args["asked"], camera))


def _derive(arrays: dict, asked: list[str], camera: Camera) -> dict:
    """Adds the derived outputs asked for to a native render's arrays, and drops what the core
    computed only for them."""
    if "xyz" in asked:
        color = arrays["color"]
        arrays["xyz"] = (color.astype(np.float64) @ XYZ_FROM_SRGB.T).astype(color.dtype)
        if "color" not in asked:
            del arrays["color"]
    if "normal_camera" in asked:
        rotation = camera.world_from_camera[:3, :3]
        normal = arrays["normal"]
        arrays["normal_camera"] = (normal.astype(np.float64) @ rotation).astype(normal.dtype)
        if "normal" not in asked:
            del arrays["normal"]
    return arrays


def _spectral(materials: list, lights: list, count: int) -> tuple[tuple[list, list, list], list, list]:
    """The core's spectral table and RGB stand-ins of ``materials`` and ``lights``.

    The table holds, per material and scene light, the colours of ``kd I`` and ``ks I``
    integrated over ``count`` wavelengths (for an ambient light, ``ka Ia`` and 0), each light's
    own colour, each material's emissive colour and the Smits bases under each light
    (:func:`spectrum.tables`). The stand-ins are what the core validates, culls and resolves
    textures with: textures as given, ``kd`` and ``ks`` as RGB colours (what vertex colours
    multiply, and what exact light culling tests for zero), ``kr`` in RGB, and lights of
    intensity 1 (the pairs already hold each light's colour)."""
    t = spectrum.tables(materials, lights, count)
    direct = [i for i, light in enumerate(lights) if light._kind != "ambient"]
    ambient = [i for i, light in enumerate(lights) if light._kind == "ambient"]
    pairs = np.zeros((len(materials), len(lights), 6), np.float32)
    pairs[:, direct, :3] = t["diffuse"]
    pairs[:, direct, 3:] = t["specular"]
    pairs[:, ambient, :3] = t["ambient"]
    stand_ins = []
    for i, m in enumerate(materials):
        kd, ks = (np.abs(pairs[i, direct, k:k + 3]).max(axis=0, initial=0.0) for k in (0, 3))
        rgb = spectrum.rgb_view(m)
        # A textured colour stays a texture: the core reads it per hit and upsamples it there.
        keep = {name: getattr(rgb, name) for name in ("emissive", "ambient", "diffuse", "specular")
                if isinstance(getattr(rgb, name), Texture)}
        # kd is its colour (vertex colours multiply it per hit, then upsample the product); where
        # that colour clips to black but the pairs are not 0, their largest magnitude (exact light
        # culling only asks whether kd and ks are 0).
        stand_ins.append(dataclasses.replace(rgb, **{
            "emissive": (0.0, 0.0, 0.0), "ambient": (0.0, 0.0, 0.0),
            "diffuse": _nonzero(rgb.diffuse, kd), "specular": _nonzero(rgb.specular, ks),
            "reflectivity": tuple(map(float, t["reflectivity"][i])), **keep}))
    lights_ = [dataclasses.replace(spectrum.rgb_view(light), intensity=(1.0, 1.0, 1.0)) for light in lights]
    table = (pairs.ravel().tolist(), t["light_colors"].ravel().tolist(), t["emissive"].ravel().tolist(),
             t["bases"].ravel().tolist())
    return table, stand_ins, lights_


def _nonzero(colour: object, pairs: np.ndarray) -> tuple[float, float, float]:
    """``colour`` (an RGB triple), or ``pairs`` where it is black and they are not."""
    c = np.asarray(colour, dtype=np.float64) if not isinstance(colour, Texture) else np.zeros(3)
    return tuple(map(float, pairs if c.max() <= 0 < pairs.max() else c))  # type: ignore[return-value]


def _rendering(scene: object) -> AbstractContextManager[None]:
    """``scene._rendering()``: a mesh added meanwhile waits until the render has finished."""
    if not isinstance(scene, Scene):
        raise TypeError(f"scene must be a phongtrace.Scene, got {type(scene).__name__}")
    return scene._rendering()


def _progress(progress: object) -> object:
    if progress is not None and not callable(progress):
        raise TypeError(f"progress must be callable or None, got {type(progress).__name__}")
    return progress


def _native_args(scene: object, camera: object, spp: object, outputs: object, seed: object, max_depth: object,
                 threads: object, sampler: object = "stratified", tolerance: object = None,
                 precision: object = "f32", layout: object = "bvh2", light_cutoff: object = 0.0,
                 wavelengths: object = None) -> dict:
    """Validates render arguments and returns the native call's argument dict (the camera, lights
    and materials as they are: the native core reads their attributes)."""
    if not isinstance(scene, Scene):
        raise TypeError(f"scene must be a phongtrace.Scene, got {type(scene).__name__}")
    if not isinstance(camera, Camera):
        raise TypeError(f"camera must be a phongtrace.Camera, got {type(camera).__name__}")
    spp = integer("spp", spp, minimum=1)
    if spp > _core.MAX_SPP:
        raise ValueError(f"spp must be at most {_core.MAX_SPP}, got {spp}")
    if isinstance(outputs, np.ndarray):
        outputs = outputs.tolist()  # a 0-d array becomes its one element
    if isinstance(outputs, str):
        outputs = (outputs,)
    if not isinstance(outputs, Iterable):
        raise TypeError(f"outputs must be a list of output names, got {type(outputs).__name__} {outputs!r}")
    names = list(outputs)
    if not all(isinstance(n, str) for n in names):
        raise TypeError(f"outputs must be a list of output names (str), got {names!r}")
    lights = len(scene.lights)
    valid = set(OUTPUTS) | {f"light:{i}" for i in range(lights)}
    unknown = [n for n in names if n not in valid]
    if unknown or not names:
        raise ValueError(
            f"outputs must be a non-empty list of {list(OUTPUTS)} or 'light:<index>' with index < {lights}, got {names}"
        )
    seed = integer("seed", seed, minimum=0)
    depth = integer("max_depth", max_depth, minimum=0)
    if depth > _core.MAX_DEPTH:
        raise ValueError(f"max_depth must be at most {_core.MAX_DEPTH}, got {depth}")
    nthreads = 0 if threads is None else integer("threads", threads, minimum=1, maximum=MAX_THREADS)
    if not isinstance(sampler, str) or sampler not in SAMPLERS:
        raise ValueError(f"sampler must be one of {SAMPLERS}, got {sampler!r}")
    if not isinstance(layout, str) or layout not in LAYOUTS:
        raise ValueError(f"layout must be one of {LAYOUTS}, got {layout!r}")
    if not isinstance(precision, str) or precision not in PRECISIONS:
        raise ValueError(f"precision must be one of {PRECISIONS}, got {precision!r}")
    if tolerance is not None:
        tolerance = number("tolerance", tolerance)
        if tolerance < 0:
            raise ValueError(f"tolerance must be >= 0, got {tolerance}")
        if spp < 2:
            raise ValueError(f"tolerance needs a sample budget spp >= 2 to adapt, got spp={spp}")
    cutoff = number("light_cutoff", light_cutoff)
    if not (np.isfinite(cutoff) and cutoff >= 0):
        raise ValueError(f"light_cutoff must be a finite number >= 0, got {light_cutoff!r}")
    if cutoff > 0 and precision == "f64":
        raise ValueError('light_cutoff applies to precision="f32"; the f64 reference shades every light at every hit')
    native = [n for n in names if n not in _DERIVED]
    native += [need for n, need in _DERIVED.items() if n in names and need not in native]
    lights_, materials = list(scene.lights), list(scene._materials)
    table = None
    if wavelengths is not None or spectrum.is_spectral(materials, lights_):
        count = DEFAULT_WAVELENGTHS if wavelengths is None else integer("wavelengths", wavelengths, minimum=1)
        if cutoff > 0:
            raise ValueError("light_cutoff applies to RGB renders for now; a spectral render shades every light "
                             "that can reach a tile (exact culling)")
        table, materials, lights_ = _spectral(materials, lights_, count)
    else:
        count = None
    return {
        "wavelengths": count,
        "camera": camera,
        "lights": lights_,
        "materials": materials,
        "spectral": table,
        "background": scene.background,
        "outputs": native,
        "asked": names,
        "spp": spp,
        "seed": seed % (1 << 64),
        "sampler": sampler,
        "tolerance": tolerance,
        "precision": precision,
        "layout": layout,
        "light_cutoff": cutoff,
        "max_depth": depth,
        "threads": nthreads,
        "bvh": scene.bvh,
    }


def explain(scene: Scene, camera: Camera, spp: int = 1, outputs: Iterable[str] = ("color",), *, seed: int = 0,
            sampler: str = "stratified", tolerance: float | None = None, max_depth: int = 1,
            threads: int | None = None, light_cutoff: float = 0.0, wavelengths: int | None = None,
            frame: Frame | None = None) -> list[tuple[str, bool, str]]:
    """What a :func:`render` with these arguments would simulate: ``(effect, on, why)`` per effect,
    e.g. ``("spot lights", False, "the scene has 0 spot lights (cone test)")``. Renders nothing
    (the BVH is built if it was not). Given the ``frame`` such a render returned, the light rows
    also say what it measured: the lights shaded per tile and the cutoff's error bound."""
    with _rendering(scene):
        args = _native_args(scene, camera, spp, outputs, seed, max_depth, threads, sampler, tolerance,
                            light_cutoff=light_cutoff, wavelengths=wavelengths)
        rows = scene._native.explain(args)
    if args["wavelengths"] is not None:
        count = args["wavelengths"]
        rows = [(name, on, why + f"; {count} wavelength samples over 360-830 nm" if name == "spectral" else why)
                for name, on, why in rows]
    if frame is None:
        return rows
    if not isinstance(frame, Frame):
        raise TypeError(f"frame must be a phongtrace.Frame or None, got {type(frame).__name__}")
    measured = {
        "light culling": f"; measured: {frame.stats['lights_per_tile']:.2f} lights per tile",
        "light cutoff": f"; measured: cutoff_bound = {frame.stats['cutoff_bound']:.3g}",
    }
    return [(name, on, why + measured.get(name, "")) for name, on, why in rows]
