"""What accuracy costs in time: :func:`accuracy_report` renders a scene at each :class:`Setting`,
measures the error of each image against a high-sample reference and the time it took, and writes
a Markdown and CSV table, a log-log plot of error against time and the error images of the worst
settings.

The texture rows (:attr:`Setting.filter`) render a scene of their own, by default
:func:`~phongtrace.checkerboard.checkerboard_scene` (a plane of checks to the horizon: minified
textures, which is where the filters differ), with every texture's filter replaced, against a
reference of their own: ``nearest`` at the reference's samples, the box-filtered pixel integral
of the texels as stored.

Errors are on linear RGB as rendered (not clamped), in float64: RMSE over every channel of every
pixel, the largest absolute channel error, PSNR for a peak of 1 and the share of pixels whose
largest channel error is over ``threshold``. Times are medians of ``repeat`` renders with the BVH
already built; the build is timed apart (median of ``repeat`` fresh builds).
"""

from __future__ import annotations

import dataclasses
import math
import os
import pickle
import statistics
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import report as files
from .camera import Camera
from .checkerboard import checkerboard_scene
from .light import DirectionalLight
from .manylights import many_lights_scene
from .render import OUTPUTS, Frame, render
from .report import COLUMNS, pareto
from .scene import BVH_PRESETS, Scene
from .texture import FILTERS

#: How far :attr:`Setting.far` rows move the scene, camera and lights (along x, y and z).
FAR_OFFSET = 1e5


@dataclass(frozen=True)
class Setting:
    """One row of the report: the render options it uses.

    ``bvh=None`` keeps the scene's BVH preset. ``far=True`` renders the same scene, camera and
    lights translated by ``far_offset`` on every axis: the image is the same in exact arithmetic,
    so its error shows what float32 loses far from the origin. ``filter`` (``"nearest"``,
    ``"bilinear"`` or ``"trilinear"``) makes a texture row: every texture of the texture scene
    looked up with that filter (:func:`filtered`); None keeps the scene's own. ``light_cutoff``
    makes a cutoff row: the many-lights scene rendered with ``render(light_cutoff=...)`` (0: the
    exact render, the rows' reference and time baseline).
    """

    label: str
    spp: int = 1
    sampler: str = "stratified"
    tolerance: float | None = None
    precision: str = "f32"
    bvh: str | None = None
    far: bool = False
    layout: str = "bvh2"
    filter: str | None = None
    light_cutoff: float | None = None
    wavelengths: int | None = None

    def knobs(self) -> dict[str, object]:
        """The render keyword arguments this row sets beyond ``spp`` (only those off their default)."""
        knobs: dict[str, object] = {}
        if self.sampler != "stratified":
            knobs["sampler"] = self.sampler
        if self.tolerance is not None:
            knobs["tolerance"] = self.tolerance
        if self.precision != "f32":
            knobs["precision"] = self.precision
        if self.layout != "bvh2":
            knobs["layout"] = self.layout
        if self.light_cutoff:
            knobs["light_cutoff"] = self.light_cutoff
        if self.wavelengths is not None:
            knobs["wavelengths"] = self.wavelengths
        return knobs

    @property
    def kind(self) -> str:
        """Which part of the report the row belongs to: ``"texture"``, ``"cutoff"``, ``"spectral"``,
        ``"bvh"``, ``"precision"`` or ``"sampling"``."""
        if self.filter is not None:
            return "texture"
        if self.wavelengths is not None:
            return "spectral"
        if self.light_cutoff is not None:
            return "cutoff"
        if self.bvh is not None or self.layout != "bvh2":
            return "bvh"
        if self.precision != "f32" or self.far:
            return "precision"
        return "sampling"


#: The rows of the default report: uniform stratified spp, the random sampler at equal spp,
#: adaptive sampling, float64 at spp 1, the scene far from the origin, every BVH preset, and each
#: texture filter at spp 1 (with nearest at spp 16: what supersampling alone needs), and the light
#: cutoff on the many-lights scene (exact, then 1e-4, 1e-3 and 1/255).
ACCURACY_SETTINGS: tuple[Setting, ...] = (
    *(Setting(f"spp {n}", n) for n in (1, 4, 16, 64)),
    *(Setting(f"random spp {n}", n, sampler="random") for n in (4, 16, 64)),
    *(Setting(f"adaptive 64, tol {t}", 64, tolerance=t) for t in (0.1, 0.05, 0.02)),
    Setting("f64 spp 1", 1, precision="f64"),
    Setting("far f32 spp 1", 1, far=True),
    Setting("far f64 spp 1", 1, precision="f64", far=True),
    *(Setting(f"bvh {p}", 1, bvh=p) for p in BVH_PRESETS),
    Setting("cwbvh, single rays", 1, layout="cwbvh"),
    *(Setting(f"{f} spp 1", 1, filter=f) for f in FILTERS),
    Setting("nearest spp 16", 16, filter="nearest"),
    Setting("lights exact", 1, light_cutoff=0.0),
    *(Setting(f"light cutoff {label}", 1, light_cutoff=c) for label, c in (("1e-4", 1e-4), ("1e-3", 1e-3),
                                                                         ("1/255", 1 / 255))),
    *(Setting(f"wavelengths {n}", 1, wavelengths=n) for n in (4, 8, 16, 32, 64, 128)),
)
#: The wavelength count of the spectral rows' reference: 1 nm bins over 360-830 nm.
WAVELENGTHS_REFERENCE = 470


def spectral_scene(scene: Scene) -> Scene:
    """``scene`` with spectral lights, what the wavelength rows render: each directional and ambient
    light's intensity becomes D65 and each point and spot light's illuminant A, scaled to the
    luminance of its RGB intensity. Meshes and materials are shared (the render upsamples RGB
    colours, textures and vertex colours included)."""
    from .spectrum import XYZ_FROM_SRGB, Spectrum, illuminant

    out = Scene(bvh=scene.bvh)
    out.background = scene.background
    for mesh, material, transform in scene.instances:
        out.add_mesh(mesh, material, transform)
    for light in scene.lights:
        if isinstance(light.intensity, Spectrum):
            out.add_light(light)
            continue
        luminance = float(XYZ_FROM_SRGB[1] @ np.asarray(light.intensity, dtype=np.float64))
        name = "A" if light._kind in ("point", "spot") else "D65"
        out.add_light(dataclasses.replace(light, intensity=illuminant(name), scale=max(luminance, 0.0)))
    return out
#: Point lights of the cutoff rows' scene (:func:`~phongtrace.manylights.many_lights_scene`).
CUTOFF_LIGHTS = 1000


@dataclass
class AccuracyReport:
    """What :func:`accuracy_report` measured and wrote.

    ``rows`` holds one dict per setting rendered (the :data:`COLUMNS`); ``reference`` describes the
    reference image; ``skipped`` is empty (every setting renders; kept for old callers);
    ``paths`` maps ``"markdown"``, ``"csv"``, ``"plot"``, ``"error:<label>"`` and (adaptive rows)
    ``"samples:<label>"`` to the files written, and for texture rows ``"textures"`` (the reference
    and each texture row side by side); ``plot_skipped`` says why there is no plot, if there is
    none. ``texture_reference`` describes the texture rows' reference (None without texture rows)
    and ``texture_scene`` says which scene they rendered. ``lights_reference`` describes the cutoff
    rows' scene and reference (None without cutoff rows), ``spectral_reference`` the wavelength
    rows' (None without them).
    """

    rows: list[dict]
    reference: dict
    skipped: list[tuple[str, str]]
    paths: dict[str, Path]
    markdown: str
    plot_skipped: str | None = None
    machine: str = ""
    precision_pairs: list[dict] = field(default_factory=list)
    far_offset: float = FAR_OFFSET
    texture_reference: dict | None = None
    texture_scene: str = ""
    lights_reference: dict | None = None
    spectral_reference: dict | None = None


def machine() -> str:
    """This machine as the report states it: the CPU model from /proc/cpuinfo and the core count."""
    model = "unknown CPU"
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    model = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    return f"{model}, {cores} cores (nproc)"


def translated(scene: Scene, camera: Camera, offset: float) -> tuple[Scene, Camera]:
    """A copy of ``scene`` and ``camera`` with every instance, light and the camera moved by
    ``offset`` along x, y and z (an exact translation, applied by the instance transforms)."""
    shift = np.array([offset, offset, offset])
    moved = Scene(bvh=scene.bvh)
    moved.background = scene.background
    move = np.eye(4)
    move[:3, 3] = shift
    for mesh, material, transform in scene.instances:
        moved.add_mesh(mesh, material, move @ transform)
    for light in scene.lights:
        if hasattr(light, "position") and not isinstance(light, DirectionalLight):
            light = dataclasses.replace(light, position=tuple(np.add(light.position, shift)))
        moved.add_light(light)
    return moved, camera.translated(shift)


def filtered(scene: Scene, filter: str) -> Scene:
    """A new scene with ``scene``'s meshes, transforms, lights and background whose materials look
    every texture up with ``filter``: ``texture.with_options(filter=...)``, which shares the decoded
    image; ``scene`` and its textures are left as they were."""
    copy = Scene(bvh=scene.bvh)
    copy.background = scene.background
    for mesh, material, transform in scene.instances:
        maps = {name: getattr(material, name).with_options(filter=filter) for name in material.textured}
        copy.add_mesh(mesh, dataclasses.replace(material, **maps) if maps else material, transform)
    for light in scene.lights:
        copy.add_light(light)
    return copy


def has_textures(scene: Scene) -> bool:
    """Whether any material of ``scene`` has a coefficient given as a texture."""
    return any(material.textured for _, material, _ in scene.instances)


def errors(image: np.ndarray, reference: np.ndarray, threshold: float) -> dict[str, float]:
    """RMSE, max abs error, PSNR (peak 1) and the share of pixels over ``threshold`` of ``image``."""
    diff = np.asarray(image, np.float64) - np.asarray(reference, np.float64)
    rmse = float(np.sqrt(np.mean(diff * diff)))
    per_pixel = np.abs(diff).max(axis=-1)
    return {
        "rmse": rmse,
        "max_abs": float(per_pixel.max()),
        "psnr_db": math.inf if rmse == 0 else 20 * math.log10(1.0 / rmse),
        "over_threshold": float(np.mean(per_pixel > threshold)),
    }


class _Renderer:
    """Renders the rows of one scene of a report. Each BVH preset, texture filter (and the far
    scene) gets its own copy of the scene, built once, so rows can be timed in turns without
    rebuilding between them."""

    def __init__(self, scene: Scene, camera: Camera, seed: int, threads: int | None, repeat: int,
                 far_offset: float) -> None:
        self.preset = scene.bvh
        self.scenes = {(False, scene.bvh, None): (scene, camera)}
        self.seed, self.threads, self.repeat, self.far_offset = seed, threads, repeat, far_offset
        self.build_times: dict[tuple[bool, str], float] = {}

    def scene(self, far: bool, preset: str, filter: str | None = None) -> tuple[Scene, Camera]:
        """The scene (moved far from the origin, or not; its textures looked up with ``filter``,
        or its own) with ``preset``'s BVH built."""
        key = (far, preset, filter)
        if key not in self.scenes:
            base, camera = self.scenes[(False, self.preset, None)]
            if far:
                base, camera = translated(base, camera, self.far_offset)
            if filter is not None:
                base = filtered(base, filter)
            if base is self.scenes[(False, self.preset, None)][0]:
                base = pickle.loads(pickle.dumps(base))  # without the BVH (see Scene.__getstate__)
            base.bvh = preset
            self.scenes[key] = (base, camera)
        scene, camera = self.scenes[key]
        scene._native.build(preset, self.threads or 0)  # renders are timed with the BVH built
        return scene, camera

    def build_s(self, far: bool, preset: str) -> float:
        """Median seconds of ``repeat`` builds with ``preset`` on fresh copies of the scene."""
        key = (far, preset)
        if key not in self.build_times:
            scene, _ = self.scene(far, self.preset)
            times = []
            for _ in range(self.repeat):
                fresh = pickle.loads(pickle.dumps(scene))
                times.append(fresh._native.build(preset, self.threads or 0))
            self.build_times[key] = statistics.median(times)
        return self.build_times[key]

    def render(self, s: Setting, seed: int | None = None) -> tuple[Frame, float]:
        """The frame of setting ``s`` and its render seconds."""
        scene, camera = self.scene(s.far, s.bvh or self.preset, s.filter)
        # Adaptive rows also map where their samples went.
        outputs = ["color", "sample_count"] if s.tolerance is not None and "sample_count" in OUTPUTS else ["color"]
        start = time.perf_counter()
        frame = render(scene, camera, spp=s.spp, outputs=outputs, seed=self.seed if seed is None else seed,
                       threads=self.threads, **s.knobs())
        # A spectral row's time includes its colour tables, built in Python before the core renders.
        seconds = time.perf_counter() - start if s.wavelengths is not None else frame.stats["render_s"]
        return frame, seconds


def accuracy_report(
    scene: Scene,
    camera: Camera,
    settings: Iterable[Setting | dict] | None = None,
    *,
    out_dir: str | os.PathLike = "accuracy",
    reference_spp: int = 256,
    repeat: int = 3,
    threshold: float = 1 / 255,
    seed: int = 0,
    threads: int | None = None,
    far_offset: float = FAR_OFFSET,
    worst: int = 3,
    plot: bool = True,
    command: str | None = None,
    progress: Callable[[str], object] | None = None,
    texture_scene: tuple[Scene, Camera] | None = None,
    lights_scene: Scene | None = None,
) -> AccuracyReport:
    """Renders ``scene`` through ``camera`` at each setting (default :data:`ACCURACY_SETTINGS`; a
    setting may also be a dict of :class:`Setting` fields) and measures error against a reference
    and time. Writes ``accuracy.md``, ``accuracy.csv``, ``accuracy.png`` (with matplotlib, the
    ``plot`` extra; without it the report says the plot was skipped), ``error_<row>.png`` for
    the ``worst`` settings and ``samples_<row>.png`` for the adaptive ones into ``out_dir``, and
    returns an :class:`AccuracyReport`. Each row's time is the median of ``repeat`` renders, taken
    in rounds over all rows; ``scene`` is left as it was (the BVH presets are tried on copies).

    The reference is ``reference_spp`` stratified samples in float64 (``precision="f64"``).
    ``progress`` is called with one line of text per rendered row (the CLI prints it).

    Texture rows (``filter`` set) render ``texture_scene``, a scene and camera (pass ``(scene,
    camera)`` for the scene's own textures); by default
    :func:`~phongtrace.checkerboard.checkerboard_scene` at the camera's size. Their reference is
    the same but with ``filter="nearest"``: the stratified samples then integrate the texels as
    stored over the pixel's box. Texture rows also get an error image each and ``textures.png``,
    the reference and the rows side by side.

    Wavelength rows (``wavelengths`` set) render :func:`spectral_scene` of ``scene`` (its lights as
    D65 and illuminant A) with that many wavelength samples, against the same render with
    :data:`WAVELENGTHS_REFERENCE` (1 nm bins); their time is the whole ``render`` call, colour tables
    included.

    Cutoff rows (``light_cutoff`` set) render ``lights_scene`` through ``camera``, by default
    :func:`~phongtrace.manylights.many_lights_scene` of ``scene`` with :data:`CUTOFF_LIGHTS` point
    lights; their reference is the exact render at the same samples (``light_cutoff=0``), so their
    error is the cutoff's alone, shown beside the bound the render reported.
    """
    given = ACCURACY_SETTINGS if settings is None else settings
    rows_in = [s if isinstance(s, Setting) else Setting(**s) for s in given]
    labels = [s.label for s in rows_in]
    if len(set(labels)) != len(labels):
        raise ValueError(f"setting labels must be unique, got {labels}")
    if repeat < 1 or reference_spp < 1:
        raise ValueError(f"repeat and reference_spp must be >= 1, got {repeat} and {reference_spp}")
    if not threshold >= 0:
        raise ValueError(f"threshold must be >= 0, got {threshold}")
    say = progress or (lambda line: None)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    r = _Renderer(scene, camera, seed, threads, repeat, far_offset)
    # A seed apart from the rows' so the references' samples are not the rows' own samples.
    references: dict[str, np.ndarray] = {}  # by row kind group: "scene", "texture", "cutoff"
    reference: dict = {}
    if any(s.kind not in ("texture", "cutoff", "spectral") for s in rows_in):
        ref_setting = Setting(f"reference: f64 spp {reference_spp}", reference_spp, precision="f64")
        ref_frame, ref_s = r.render(ref_setting, seed=seed + 1)
        references["scene"] = ref_frame.color.astype(np.float64)
        reference = {"label": ref_setting.label, "spp": reference_spp, "precision": "f64", "time_s": ref_s,
                     "note": ""}
        say(f"reference   {ref_setting.label:28} {ref_s:8.3f} s")
    tr, texture_reference, texture_what, strips = r, None, "", {}
    if any(s.filter is not None for s in rows_in):
        if texture_scene is None:
            texture_scene = checkerboard_scene(camera.width, camera.height)
            texture_what = "the checkerboard scene"
        else:
            texture_what = "this scene" if texture_scene[0] is scene else "the given texture scene"
        if not has_textures(texture_scene[0]):
            raise ValueError("texture rows need a texture_scene with a texture, got one without")
        tr = _Renderer(*texture_scene, seed, threads, repeat, far_offset)
        tex_setting = Setting(f"reference: f64 nearest spp {reference_spp}", reference_spp, precision="f64",
                              filter="nearest")
        tex_frame, tex_s = tr.render(tex_setting, seed=seed + 1)
        references["texture"] = tex_frame.color.astype(np.float64)
        strips[tex_setting.label.removeprefix("reference: ")] = tex_frame.to_srgb8()
        tex_scene = texture_scene[0]
        texture_reference = {"label": tex_setting.label, "spp": reference_spp, "precision": "f64",
                             "filter": "nearest", "time_s": tex_s, "triangles": tex_scene.triangle_count,
                             "lights": len(tex_scene.lights), "width": texture_scene[1].width,
                             "height": texture_scene[1].height}
        say(f"reference   {tex_setting.label:28} {tex_s:8.3f} s  ({texture_what})")

    lr, lights_reference = r, None
    if any(s.light_cutoff is not None for s in rows_in):
        if lights_scene is None:
            lights_scene = many_lights_scene(scene, CUTOFF_LIGHTS)
        lr = _Renderer(lights_scene, camera, seed, threads, repeat, far_offset)
        exact_setting = Setting("reference: exact lights spp 1", 1, light_cutoff=0.0)
        exact_frame, exact_s = lr.render(exact_setting)
        references["cutoff"] = exact_frame.color.astype(np.float64)
        lights_reference = {"label": exact_setting.label, "time_s": exact_s, "lights": len(lights_scene.lights),
                            "triangles": lights_scene.triangle_count,
                            "lights_per_tile": exact_frame.stats["lights_per_tile"]}
        say(f"reference   {exact_setting.label:28} {exact_s:8.3f} s  ({len(lights_scene.lights)} lights)")

    sr, spectral_reference = r, None
    if any(s.kind == "spectral" for s in rows_in):
        sr = _Renderer(spectral_scene(scene), camera, seed, threads, repeat, far_offset)
        spectral_setting = Setting(f"reference: wavelengths {WAVELENGTHS_REFERENCE}", 1,
                                   wavelengths=WAVELENGTHS_REFERENCE)
        spectral_frame, spectral_s = sr.render(spectral_setting)
        references["spectral"] = spectral_frame.color.astype(np.float64)
        # The same scene in RGB (each light its colour), timed the same way: what spectral costs.
        from .spectrum import rgb_view

        rgb_scene = pickle.loads(pickle.dumps(sr.scenes[(False, sr.preset, None)][0]))
        rgb_scene.lights[:] = [rgb_view(light) for light in rgb_scene.lights]
        rgb_times = []
        for _ in range(repeat):
            start = time.perf_counter()
            render(rgb_scene, camera, seed=seed, threads=threads)
            rgb_times.append(time.perf_counter() - start)
        spectral_reference = {"label": spectral_setting.label, "time_s": spectral_s,
                              "wavelengths": WAVELENGTHS_REFERENCE, "rgb_time_s": statistics.median(rgb_times)}
        say(f"reference   {spectral_setting.label:28} {spectral_s:8.3f} s  (spectral lights)")

    def renderer(s: Setting) -> _Renderer:
        return {"texture": tr, "cutoff": lr, "spectral": sr}.get(s.kind, r)

    def reference_of(s: Setting) -> np.ndarray:
        return references[s.kind if s.kind in ("texture", "cutoff", "spectral") else "scene"]

    # The first round renders every row (its image, and its first time); the later rounds time
    # the rows again in the same order, so a change in the machine's load falls on all rows alike.
    images, counts, times, samples, identical, lit = {}, {}, {}, {}, {}, {}
    own_preset: dict[tuple, np.ndarray] = {}  # images with the scene's own preset, by the other options
    for i, s in enumerate(rows_in):
        frame, seconds = renderer(s).render(s)
        images[s.label], times[s.label], samples[s.label] = frame.color, [seconds], frame.stats["samples"]
        lit[s.label] = (frame.stats["lights_per_tile"], frame.stats["cutoff_bound"])
        if frame.sample_count is not None:
            counts[s.label] = frame.sample_count
        if s.filter is not None:
            strips[s.label] = frame.to_srgb8()
        # BVH rows (a preset, or the other camera-ray layout) must reproduce the image of the
        # scene's own preset and the default layout with the same other options.
        options = (s.spp, s.far, tuple(sorted((k, v) for k, v in s.knobs().items() if k != "layout")))
        if s.bvh in (None, r.preset) and s.layout == "bvh2" and s.filter is None:
            own_preset.setdefault(options, frame.color)
        check = ""
        if s.kind == "bvh":
            if options not in own_preset:
                own_preset[options] = r.render(dataclasses.replace(s, bvh=None, layout="bvh2"))[0].color
            identical[s.label] = bool(np.array_equal(frame.color, own_preset[options]))
            check = f"  image {'identical' if identical[s.label] else 'DIFFERS'} to {r.preset}'s"
        rmse = errors(frame.color, reference_of(s), threshold)["rmse"]
        say(f"row {i + 1:2}/{len(rows_in):<2} {s.label:28} {seconds:8.3f} s  RMSE {rmse:.3e}{check}")
    for round_ in range(2, repeat + 1):
        say(f"timing round {round_}/{repeat} of all rows")
        for s in rows_in:
            times[s.label].append(renderer(s).render(s)[1])

    rows = []
    for s in rows_in:
        rs = renderer(s)
        seconds = statistics.median(times[s.label])
        build_s = rs.build_s(s.far, s.bvh or rs.preset)
        rows.append({
            "label": s.label, "kind": s.kind, "spp": s.spp, "sampler": s.sampler, "tolerance": s.tolerance,
            "precision": s.precision, "bvh": s.bvh or rs.preset, "layout": s.layout, "far": s.far,
            "filter": s.filter, "samples": samples[s.label],
            "time_s": seconds, "build_s": build_s, "total_1_s": build_s + seconds,
            "total_100_s": build_s + 100 * seconds, **errors(images[s.label], reference_of(s), threshold),
            "identical": identical.get(s.label), "light_cutoff": s.light_cutoff,
            "lights_per_tile": lit[s.label][0], "cutoff_bound": lit[s.label][1], "wavelengths": s.wavelengths,
        })

    scene_rows = [row for row in rows if row["kind"] not in ("texture", "cutoff", "spectral")]
    spectral_rows = [row for row in rows if row["kind"] == "spectral"]
    texture_rows = [row for row in rows if row["kind"] == "texture"]
    cutoff_rows = [row for row in rows if row["kind"] == "cutoff"]
    pairs = _precision_pairs(scene_rows, images)
    paths: dict[str, Path] = {"csv": out / "accuracy.csv"}
    files.write_csv(paths["csv"], rows)
    if scene_rows:
        for label, path in files.error_images(out, scene_rows, images, references["scene"], worst).items():
            paths[f"error:{label}"] = path
    if texture_rows:
        # Every texture row's error, on one scale of their own.
        for label, path in files.error_images(out, texture_rows, images, references["texture"],
                                              len(texture_rows)).items():
            paths[f"error:{label}"] = path
        paths["textures"] = files.strip_image(out / "textures.png", list(strips.values()))
    if cutoff_rows:
        for label, path in files.error_images(out, cutoff_rows, images, references["cutoff"],
                                              len(cutoff_rows)).items():
            paths[f"error:{label}"] = path
    if spectral_rows:
        for label, path in files.error_images(out, spectral_rows, images, references["spectral"], worst).items():
            paths[f"error:{label}"] = path
    for label, path in files.sample_images(out, counts, rows_in).items():
        paths[f"samples:{label}"] = path
    plot_skipped = None
    if not scene_rows:
        plot_skipped = "only texture rows" if all(r["kind"] == "texture" for r in rows) else \
            "only texture, cutoff or wavelength rows"
    elif plot:
        try:
            paths["plot"] = files.plot(out / "accuracy.png", scene_rows, reference["label"])
        except ImportError:
            plot_skipped = "matplotlib is not installed (pip install 'phongtrace[plot]')"
    else:
        plot_skipped = "plot=False"
    if plot_skipped:
        say(f"plot skipped: {plot_skipped}")
    paths["markdown"] = out / "accuracy.md"
    info = machine()
    h, w = camera.height, camera.width
    report = AccuracyReport(rows, reference, [], paths, "", plot_skipped, info, pairs, far_offset,
                            texture_reference, texture_what, lights_reference, spectral_reference)
    report.markdown = files.markdown(report, scene, w, h, threshold, repeat, command, time.perf_counter() - t0, out)
    paths["markdown"].write_text(report.markdown)
    return report


def _precision_pairs(rows: list[dict], images: dict[str, np.ndarray]) -> list[dict]:
    """Each f32 or far row against the most exact origin row with the same samples (f64 if there is one)."""
    def samples(r: dict) -> tuple:
        return (r["spp"], r["sampler"], r["tolerance"])

    exact: dict[tuple, dict] = {}
    for r in rows:
        if r["kind"] != "bvh" and not r["far"] and (samples(r) not in exact or r["precision"] == "f64"):
            exact[samples(r)] = r
    pairs = []
    for r in rows:
        e = exact.get(samples(r))
        if r["kind"] == "bvh" or e is None or e is r or (not r["far"] and e["precision"] == r["precision"]):
            continue
        d = np.abs(images[r["label"]].astype(np.float64) - images[e["label"]].astype(np.float64))
        pairs.append({"label": r["label"], "against": e["label"], "rmse": float(np.sqrt(np.mean(d * d))),
                      "max_abs": float(d.max())})
    return pairs


__all__ = ["COLUMNS", "ACCURACY_SETTINGS", "CUTOFF_LIGHTS", "FAR_OFFSET", "AccuracyReport", "Setting",
           "accuracy_report", "errors", "filtered", "has_textures", "machine", "pareto", "translated"]
