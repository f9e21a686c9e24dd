"""Batches: many views of one scene, in this process or on a Dask cluster, and turntables.

The scene's BVH is built on the first frame and reused by every later one (lights, materials and
the background change without a rebuild), so a batch costs one build plus a steady time per
frame. With ``client=`` (a ``dask.distributed.Client``) the scene is scattered once to every
worker (``broadcast=True``), so each worker unpickles it once and builds its BVH once, on its
first frame; each frame is then one small task (the view in, the Frame out). Dask reruns the tasks
of a worker that dies, so a lost worker costs only its frames.
"""

from __future__ import annotations

import math
import os
import sys
import threading
import time
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Callable, Union

import numpy as np

from ._validate import rgb
from .camera import Camera
from .light import Light
from .material import Material
from .render import Frame, render
from .scene import Scene

# One view at a time per process: a View is applied by swapping the scene's lights, materials and
# background for the frame, so two views rendering at once would see each other's. Each render
# already uses every core, so this costs nothing.
_RENDER_LOCK = threading.Lock()


@dataclass(frozen=True)
class View:
    """One frame of a batch: a camera and, optionally, lights, materials or a background that
    replace the scene's for this frame only (no BVH rebuild).

    ``lights`` replaces all of the scene's lights; ``materials`` maps instance ids to the
    material each gets; ``background`` is an RGB triple.
    """

    camera: Camera
    lights: Sequence[Any] | None = None
    materials: Mapping[int, Material] | None = None
    background: Any = None

    def __post_init__(self) -> None:
        if not isinstance(self.camera, Camera):
            raise TypeError(f"camera must be a phongtrace.Camera, got {type(self.camera).__name__}")
        if self.lights is not None:
            lights = tuple(self.lights)
            for i, light in enumerate(lights):
                if not isinstance(light, Light):
                    raise TypeError(f"lights[{i}] must be a phongtrace light, got {type(light).__name__}")
            object.__setattr__(self, "lights", lights)
        if self.materials is not None:
            for iid, material in self.materials.items():
                if not isinstance(material, Material):
                    raise TypeError(f"materials[{iid!r}] must be a phongtrace.Material, got {type(material).__name__}")
            object.__setattr__(self, "materials", dict(self.materials))
        if self.background is not None:
            object.__setattr__(self, "background", rgb("background", self.background, nonnegative=False))


ViewLike = Union[Camera, View]


def _as_view(item: object, index: int) -> View:
    if isinstance(item, View):
        return item
    if isinstance(item, Camera):
        return View(item)
    raise TypeError(f"views[{index}] must be a phongtrace.Camera or phongtrace.View, got {type(item).__name__}")


def render_view(scene: Scene, view: ViewLike, **options: Any) -> Frame:
    """Renders one :class:`View` (or camera) of ``scene``; ``options`` go to :func:`render`.

    The view's lights, materials and background are put in place for this frame and the scene's
    own are restored afterwards, also on error.
    """
    view = _as_view(view, 0)
    with _RENDER_LOCK:
        lights, background = scene.lights, scene.background
        instances = scene.instances if view.materials else []
        for iid in view.materials or {}:
            if not isinstance(iid, int) or not 0 <= iid < len(instances):
                raise ValueError(f"materials: no instance id {iid!r}, the scene has ids 0..{len(instances) - 1}")
        materials = {iid: instances[iid][1] for iid in view.materials or {}}
        try:
            if view.lights is not None:
                scene.lights = list(view.lights)
            if view.background is not None:
                scene.background = view.background
            for iid, material in (view.materials or {}).items():
                scene.set_material(iid, material)
            return render(scene, view.camera, **options)
        finally:
            scene.lights, scene.background = lights, background
            for iid, material in materials.items():
                scene.set_material(iid, material)


def _render_task(scene: Scene, view: View, options: dict) -> Frame:
    """What one Dask task runs: one frame, tagged with the worker that rendered it."""
    frame = render_view(scene, view, **options)
    try:
        from distributed import get_worker

        frame.stats["worker"] = get_worker().address
    except (ImportError, ValueError):  # not on a Dask worker
        pass
    return frame


class _Progress:
    """A progress bar on stderr for batches: tqdm if installed, else one plain line; only on a
    terminal (or when asked), and only for batches that take longer than a second."""

    def __init__(self, total: int, enabled: bool | None) -> None:
        self.total = total
        self.enabled = sys.stderr.isatty() if enabled is None else enabled
        self.start = time.perf_counter()
        self.bar: Any = None
        self.shown = False

    def __call__(self, done: int) -> None:
        if not self.enabled or (self.bar is None and time.perf_counter() - self.start < 1.0 and done < self.total):
            return
        if self.bar is None:
            try:
                from tqdm import tqdm

                self.bar = tqdm(total=self.total, unit="frame", desc="phongtrace", file=sys.stderr)
            except ImportError:
                self.bar = False
        if self.bar:
            self.bar.update(done - self.bar.n)
        else:
            sys.stderr.write(f"\rrendering {done}/{self.total} frames")
            sys.stderr.flush()
            self.shown = True

    def close(self) -> None:
        if self.bar:
            self.bar.close()
        elif self.shown:
            sys.stderr.write("\n")
            sys.stderr.flush()


def render_many(
    scene: Scene,
    views: Iterable[ViewLike],
    spp: int = 1,
    outputs: Iterable[str] = ("color",),
    *,
    seed: int = 0,
    threads: int | None = None,
    progress: bool | Callable[[int, int], object] | None = None,
    client: Any = None,
) -> list[Frame]:
    """Renders ``scene`` through each of ``views`` (cameras or :class:`View`s); returns the
    frames in the order of ``views``.

    The BVH is built once, on the first frame. ``spp``, ``outputs``, ``seed`` and ``threads`` are
    those of :func:`render`, the same for every frame, so each frame is exactly what ``render``
    gives. ``progress``: ``None`` shows a bar on stderr when it is a terminal, ``True``/``False``
    force it on or off, and a callable is called as ``progress(frames_done, frames_total)``.

    ``client``: a ``dask.distributed.Client``; the frames are then rendered on its workers (the
    scene is sent once to each), and a worker lost mid-batch costs only the frames it held, which
    Dask renders again elsewhere. Without a client the frames render here, one after another.
    """
    if not isinstance(scene, Scene):
        raise TypeError(f"scene must be a phongtrace.Scene, got {type(scene).__name__}")
    items = [_as_view(v, i) for i, v in enumerate(views)]
    options = {"spp": spp, "outputs": tuple([outputs] if isinstance(outputs, str) else outputs), "seed": seed,
               "threads": threads}
    report: Callable[[int], object]
    bar = None
    if callable(progress):
        total = len(items)

        def report(done: int) -> object:
            return progress(done, total)  # type: ignore[operator]
    else:
        bar = _Progress(len(items), progress)
        report = bar
    try:
        if client is None:
            frames = []
            for view in items:
                frames.append(render_view(scene, view, **options))
                report(len(frames))
            return frames
        return _render_on(client, scene, items, options, report)
    finally:
        if bar is not None:
            bar.close()


def _render_on(client: Any, scene: Scene, views: list[View], options: dict, report: Callable[[int], object]) -> list:
    from distributed import as_completed

    if not views:
        return []
    # hash=False: tokenizing the scene would pickle it once more just to name it.
    scene_future = client.scatter(scene, broadcast=True, hash=False)
    futures = client.map(_render_task, [scene_future] * len(views), views, [options] * len(views), pure=False)
    try:
        for done, _ in enumerate(as_completed(futures), start=1):
            report(done)
        return client.gather(futures)
    finally:
        client.cancel([*futures, scene_future])


def orbit_cameras(
    scene: Scene,
    frames: int = 36,
    width: int = 320,
    height: int = 240,
    *,
    fov: float = 35.0,
    elevation: float = 20.0,
    start: float = 0.0,
    up: Sequence[float] = (0.0, 1.0, 0.0),
) -> list[Camera]:
    """``frames`` cameras circling the scene's bounding sphere about the ``up`` axis through its
    centre, ``elevation`` degrees above the horizon, starting at azimuth ``start`` degrees; the
    whole scene stays in view."""
    lo, hi = scene.bounds()
    centre = (lo + hi) / 2
    radius = max(float(np.linalg.norm(hi - lo)) / 2, 1e-6)
    half = math.radians(fov) / 2
    half = min(half, math.atan(math.tan(half) * width / height))
    distance = radius / math.sin(half) * 1.05
    u = np.asarray(up, dtype=np.float64)
    u = u / np.linalg.norm(u)
    # An orthonormal basis (a, b) of the plane perpendicular to up.
    a = np.cross(u, [1.0, 0.0, 0.0] if abs(u[0]) < 0.9 else [0.0, 0.0, 1.0])
    a /= np.linalg.norm(a)
    b = np.cross(a, u)
    el = math.radians(elevation)
    cameras = []
    for k in range(frames):
        az = math.radians(start + 360.0 * k / frames)
        direction = math.cos(el) * (math.cos(az) * b + math.sin(az) * a) + math.sin(el) * u
        cameras.append(Camera(eye=centre + distance * direction, target=centre, up=tuple(u), fov=fov,
                              width=width, height=height))
    return cameras


def turntable(
    scene: Scene,
    path: str | os.PathLike,
    frames: int = 36,
    width: int = 320,
    height: int = 240,
    *,
    fps: float = 12.0,
    spp: int = 1,
    elevation: float = 20.0,
    threads: int | None = None,
    client: Any = None,
    progress: bool | Callable[[int, int], object] | None = None,
) -> list[Frame]:
    """Renders a full turn around the scene (see :func:`orbit_cameras`) and writes it as an
    animated GIF (``.gif``, through Pillow) or a video (``.mp4`` etc., through imageio and
    imageio-ffmpeg: the ``video`` extra). Returns the frames."""
    target = os.fspath(path)
    is_gif = target.lower().endswith(".gif")
    if not is_gif:
        try:
            import imageio.v2 as imageio
        except ImportError as exc:
            raise ImportError(f"writing {target} needs imageio: pip install 'phongtrace[video]'") from exc
    cameras = orbit_cameras(scene, frames, width, height, elevation=elevation)
    result = render_many(scene, cameras, spp=spp, threads=threads, client=client, progress=progress)
    images = [f.to_srgb8() for f in result]
    if is_gif:
        first, *rest = [f.to_pil() for f in result]
        first.save(target, save_all=True, append_images=rest, duration=round(1000 / fps), loop=0)
    else:
        imageio.mimwrite(target, images, fps=fps)
    return result
