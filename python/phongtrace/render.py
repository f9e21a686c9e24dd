"""``render()`` and ``explain()``; the :class:`Frame` a render returns is in ``frame.py``."""

from __future__ import annotations

from collections.abc import Callable, Iterable
from contextlib import AbstractContextManager

import numpy as np

from . import _core
from ._validate import integer, number
from .camera import Camera
from .frame import Frame
from .scene import Scene

#: Outputs made from a core output after the render, each with the one it needs: the shading
#: normal rotated into the camera frame (in the camera's convention; zeros stay zeros on a miss).
_DERIVED = {"normal_camera": "normal"}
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

    ``max_depth`` bounds the mirror bounces followed for materials with ``reflectivity > 0``
    (0 turns reflections off). Per-term outputs (:data:`TERMS` and ``"light:<index>"``) are
    computed only when requested; ``frame.stats["effects"]`` lists what was simulated and
    :func:`explain` says why.
    """
    with _rendering(scene):
        args = _native_args(scene, camera, spp, outputs, seed, max_depth, threads, sampler, tolerance, precision,
                            layout, light_cutoff)
        arrays = scene._native.render(args, progress=_progress(progress))
    arrays["background"] = args["background"]
    return Frame(_derive(arrays, args["asked"], camera))


def _derive(arrays: dict, asked: list[str], camera: Camera) -> dict:
    """Adds the derived outputs asked for to a native render's arrays, and drops what the core
    computed only for them."""
    if "normal_camera" in asked:
        rotation = camera.world_from_camera[:3, :3]
        normal = arrays["normal"]
        arrays["normal_camera"] = (normal.astype(np.float64) @ rotation).astype(normal.dtype)
        if "normal" not in asked:
            del arrays["normal"]
    return arrays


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
                 precision: object = "f32", layout: object = "bvh2", light_cutoff: object = 0.0) -> dict:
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
    return {
        "camera": camera,
        "lights": list(scene.lights),
        "materials": list(scene._materials),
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
            threads: int | None = None, light_cutoff: float = 0.0,
            frame: Frame | None = None) -> list[tuple[str, bool, str]]:
    """What a :func:`render` with these arguments would simulate: ``(effect, on, why)`` per effect,
    e.g. ``("spot lights", False, "the scene has 0 spot lights (cone test)")``. Renders nothing
    (the BVH is built if it was not). Given the ``frame`` such a render returned, the light rows
    also say what it measured: the lights shaded per tile and the cutoff's error bound."""
    with _rendering(scene):
        args = _native_args(scene, camera, spp, outputs, seed, max_depth, threads, sampler, tolerance,
                            light_cutoff=light_cutoff)
        rows = scene._native.explain(args)
    if frame is None:
        return rows
    if not isinstance(frame, Frame):
        raise TypeError(f"frame must be a phongtrace.Frame or None, got {type(frame).__name__}")
    measured = {
        "light culling": f"; measured: {frame.stats['lights_per_tile']:.2f} lights per tile",
        "light cutoff": f"; measured: cutoff_bound = {frame.stats['cutoff_bound']:.3g}",
    }
    return [(name, on, why + measured.get(name, "")) for name, on, why in rows]
