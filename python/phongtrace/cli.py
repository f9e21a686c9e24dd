"""The command line: ``phongtrace render [MODEL.obj | SCENE.json] [-o out.png] [--width W --height H --spp N]``
(and the scene, camera and output flags ``phongtrace render --help`` lists),
``phongtrace turntable [MODEL.obj | SCENE.json] [-o spin.gif] [--frames N]`` and
``phongtrace accuracy [MODEL.obj | SCENE.json] [-o DIR] [--rows LABEL,...]`` and
``phongtrace view [MODEL.obj | SCENE.json] [--host 127.0.0.1] [--port 0] [--no-browser]``."""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import shlex
import sys
import time

import numpy as np

from . import __version__
from .accuracy import ACCURACY_SETTINGS, accuracy_report
from .batch import turntable
from .camera import Camera, OrthographicCamera
from .defaults import BACKGROUND, DEFAULT_SPP, add_default_rig, default_scene, frame_camera
from .loading import SUFFIXES, load
from .material import PRESETS, Material
from .render import OUTPUTS, render
from .scene import Scene
from .scenefile import load_camera, load_scene
from .texture import Texture


class _ProgressLine:
    """A one-line progress display on stderr, shown only on a terminal and after 0.5 s."""

    def __init__(self, stream=sys.stderr) -> None:
        self.stream = stream
        self.start = time.perf_counter()
        self.shown = False

    def __call__(self, done: int, total: int) -> None:
        if not self.stream.isatty() or time.perf_counter() - self.start < 0.5:
            return
        self.stream.write(f"\rrendering {100 * done / max(total, 1):5.1f}% ({done}/{total} rows)")
        self.stream.flush()
        self.shown = True

    def close(self) -> None:
        if self.shown:
            self.stream.write("\r" + " " * 48 + "\r")
            self.stream.flush()


#: The default image size of ``phongtrace accuracy`` (and of its texture rows' checkerboard): the
#: default scene's full report then takes about 1 minute on a 2-core machine shared with other
#: jobs, 9 s of it the texture rows (the 2-minute budget of issue 4).
ACCURACY_SIZE = (480, 360)


#: The page size ``phongtrace view`` starts at (16:9, as most screens).
VIEW_SIZE = (640, 360)


#: The crease angle of ``--smooth`` without a value: Blender's auto-smooth default, which keeps a
#: box's edges and a teapot's rim sharp and smooths tessellated curves.
SMOOTH_DEG = 30.0
#: The per-pixel sample budget of ``--tolerance`` without ``--spp`` (unless the scene file asks more).
TOLERANCE_SPP = 64
#: Outputs an EXR does not hold (integers): ``--outputs-format exr`` refuses them.
_INTEGER_OUTPUTS = ("instance_id", "primitive_id", "sample_count")
_CAMERA_FILE_KEYS = ("K", "pose", "convention", "width", "height")


class _FlagError(Exception):
    """A flag that cannot apply to what was loaded: reported as argparse reports a bad flag."""


def _positive(text: str) -> int:
    value = int(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1, got {value}")
    return value


def _real(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}")
    return value


def _vector(text: str) -> tuple[float, float, float]:
    parts = text.split(",")
    try:
        values = tuple(float(p) for p in parts)
    except ValueError:
        values = ()
    if len(values) != 3 or not all(math.isfinite(v) for v in values):
        raise argparse.ArgumentTypeError(f"expected three comma-separated numbers X,Y,Z, got {text!r}")
    return values  # type: ignore[return-value]


def _fov(text: str) -> float:
    value = _real(text)
    if not 0 < value < 180:
        raise argparse.ArgumentTypeError(f"must be in (0, 180) degrees, got {value:g}")
    return value


def _tolerance(text: str) -> float:
    value = _real(text)
    if value < 0:
        raise argparse.ArgumentTypeError(f"must be >= 0, got {value:g}")
    return value


def _crease(text: str) -> float:
    value = _real(text)
    if not 0 <= value <= 180:
        raise argparse.ArgumentTypeError(f"must be in [0, 180] degrees, got {value:g}")
    return value


def _output_names(text: str) -> list[str]:
    names = list(dict.fromkeys(n.strip() for n in text.split(",") if n.strip()))
    unknown = [n for n in names if n not in OUTPUTS and not (n.startswith("light:") and n[6:].isdigit())]
    if unknown or not names:
        raise argparse.ArgumentTypeError(f"expected comma-separated names of {', '.join(OUTPUTS)} or light:<index>, "
                                         f"got {', '.join(unknown) or repr(text)}")
    return names


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="phongtrace", description="Blinn-Phong ray tracing of triangle meshes.")
    parser.add_argument("--version", action="version", version=f"phongtrace {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)
    r = sub.add_parser("render", help="render the built-in scene, a model file or a scene file to PNG")
    t = sub.add_parser("turntable", help="render a full turn around a scene as an animated GIF (or MP4)")
    a = sub.add_parser("accuracy", help="measure error against a reference and time for each accuracy setting")
    for p, output, size in ((r, "phongtrace.png", "800x600"), (t, "turntable.gif", "320x240"),
                            (a, "accuracy", f"{ACCURACY_SIZE[0]}x{ACCURACY_SIZE[1]}")):
        p.add_argument("model", nargs="?", help=f"model file ({', '.join(SUFFIXES)}; all but .obj need the trimesh "
                       "extra) or .json scene file (default: the built-in scene)")
        p.add_argument("-o", "--output", default=output, help="output path (default: %(default)s)")
        p.add_argument("--width", type=_positive, default=None, help=f"default: the scene file's, else {size[:3]}")
        p.add_argument("--height", type=_positive, default=None, help=f"default: the scene file's, else {size[4:]}")
        p.add_argument("--threads", type=_positive, default=None, help="worker threads (default: one per core)")
        p.add_argument("--bvh", default=None, help="BVH build preset (default: the file's, else fast)")
    for p in (r, t):  # the accuracy report sets spp per row
        p.add_argument("--spp", type=_positive, default=None,
                       help=f"samples per pixel (default: the file's, {DEFAULT_SPP} for the built-in scene, else 1)")
    for p in (r, t):
        p.add_argument("--smooth", nargs="?", const=SMOOTH_DEG, default=None, metavar="CREASE_DEG",
                       help=f"give meshes without normals (an OBJ without vn) smooth vertex normals, edges sharper "
                            f"than CREASE_DEG kept sharp (default {SMOOTH_DEG:g}; 180 smooths every edge)")
        p.add_argument("--shadows", action="store_true", help="every point, spot and directional light casts shadows")
        p.add_argument("--preset", choices=sorted(PRESETS), default=None,
                       help="material preset for every object of a model file, tinted by its diffuse colour "
                            "or texture (white without a material)")
    r.add_argument("--tolerance", type=_tolerance, default=None, metavar="T",
                   help=f"adaptive sampling: only pixels whose first samples differ by more than T take the whole "
                        f"--spp budget (default budget {TOLERANCE_SPP}, or the scene file's spp if larger)")
    r.add_argument("--eye", type=_vector, default=None, metavar="X,Y,Z",
                   help="camera position (default: the scene file's camera, else the auto-framed one's; the "
                        "lights stay where they were)")
    r.add_argument("--target", type=_vector, default=None, metavar="X,Y,Z", help="point the camera looks at")
    r.add_argument("--up", type=_vector, default=None, metavar="X,Y,Z", help="camera up direction")
    r.add_argument("--fov", type=_fov, default=None, metavar="DEG",
                   help="vertical field of view in degrees (the eye stays: a smaller one zooms in)")
    r.add_argument("--camera", default=None, metavar="FILE",
                   help='camera from a JSON file {"K": 3x3 intrinsics in pixels, "pose": 4x4 world_from_camera, '
                        '"convention": "opencv" or "opengl", "width": W, "height": H} (pose, convention optional; '
                        "any form of a scene file's camera); --width/--height give a K without a size its size, "
                        "else resize the camera")
    r.add_argument("--outputs", type=_output_names, default=[], metavar="NAME,...",
                   help=f"also write these outputs beside the image as <stem>.<name>.npy: {', '.join(OUTPUTS)}, "
                        f"light:<index> (written light_<index>)")
    r.add_argument("--outputs-format", choices=("npy", "exr"), default="npy",
                   help="npy: one file per output; exr: colour and the outputs in one <stem>.exr (float outputs; "
                        "alpha as A, depth_z as Z)")
    t.add_argument("--frames", type=_positive, default=36, help="frames in the turn (default: %(default)s)")
    t.add_argument("--fps", type=float, default=12.0, help="frames per second (default: %(default)s)")
    labels = ", ".join(s.label for s in ACCURACY_SETTINGS)
    a.add_argument("--rows", default=None, help=f"comma-separated row labels (default: all of {labels})")
    a.add_argument("--reference-spp", type=_positive, default=256,
                   help="samples per pixel of the reference (default: %(default)s)")
    a.add_argument("--repeat", type=_positive, default=3, help="timed renders per row, median (default: %(default)s)")
    a.add_argument("--threshold", type=float, default=1 / 255, help="error threshold per channel (default: 1/255)")
    a.add_argument("--no-plot", action="store_true", help="write the tables and error images only")
    a.set_defaults(spp=None, smooth=None, shadows=False, preset=None)
    v = sub.add_parser("view", help="an interactive viewer in the browser (needs the viewer extra)")
    v.add_argument("model", nargs="?", help=f"model file ({', '.join(SUFFIXES)}) or .json scene file (default: the "
                   "built-in scene)")
    v.add_argument("--host", default="127.0.0.1", help="address to listen on (default: %(default)s, this machine "
                   "only; use an SSH tunnel for a remote one)")
    v.add_argument("--port", type=int, default=0, help="port (default: 0, a free one)")
    v.add_argument("--no-browser", action="store_true", help="print the URL only, do not open a browser")
    v.set_defaults(width=None, height=None, spp=None, smooth=None, shadows=False, preset=None, bvh=None)
    for p in (r, t, a, v):
        p.set_defaults(subparser=p)
    return parser


def _load(args: argparse.Namespace, width: int, height: int) -> tuple[Scene, Camera, int, str]:
    """The scene, camera, spp and a description of what was loaded, with the options applied."""
    spp = 1
    is_obj = args.model is not None and not args.model.lower().endswith(".json")
    if args.preset is not None and not is_obj:
        raise _FlagError("argument --preset: applies to a model file; a scene file and the built-in scene name "
                         "their own materials")
    if args.model is None:
        scene, camera = default_scene(args.width or width, args.height or height)
        spp = DEFAULT_SPP
        what = "built-in scene (Spot cow)"
    elif not is_obj:
        loaded = load_scene(args.model)
        scene, camera, spp = loaded.scene, loaded.camera, loaded.spp
        if args.width or args.height:
            camera = camera.with_size(args.width or camera.width, args.height or camera.height)
        what = f"scene file {args.model}"
    else:
        scene = load(args.model, lights=False)
        scene.background = BACKGROUND
        if args.preset is not None:
            for i, (_, material, _) in enumerate(scene.instances):
                scene.set_material(i, _preset(args.preset, material))
        camera = frame_camera(scene, args.width or width, args.height or height)
        add_default_rig(scene, camera)
        what = args.model
    if args.smooth is not None:
        scene = _smoothed(scene, args.smooth)
    if args.shadows:
        scene.lights = [dataclasses.replace(light, cast_shadows=True) if hasattr(light, "cast_shadows") else light
                        for light in scene.lights]
    if args.bvh is not None:
        scene.bvh = args.bvh
    changes = [f"preset {args.preset}" if args.preset else "",
               f"smooth normals (crease {args.smooth:g} deg)" if args.smooth is not None else "",
               "shadows" if args.shadows else ""]
    if any(changes):
        what += f" with {', '.join(c for c in changes if c)}"
    return scene, camera, args.spp or spp, what


def _preset(name: str, material: Material) -> Material:
    """``Material.preset(name)`` tinted by the material's diffuse colour or texture; white for an
    object without a material (``load_obj`` gives those ``Material()``)."""
    diffuse = material.diffuse
    if material == Material():
        color: object = (1.0, 1.0, 1.0)
    elif isinstance(diffuse, Texture):
        color = diffuse
    else:
        color = tuple(min(c, 1.0) for c in diffuse)  # an MTL Kd above 1 is clamped to the presets' range
    return Material.preset(name, color)


def _smoothed(scene: Scene, crease_deg: float) -> Scene:
    """The scene with ``with_smooth_normals(crease_deg)`` in place of each mesh without normals (a
    mesh shared by several instances stays shared); meshes with normals keep theirs."""
    out = Scene(scene.bvh)
    out.background = scene.background
    out.lights = list(scene.lights)
    smooth: dict[int, object] = {}
    for mesh, material, transform in scene.instances:
        if mesh.normals is None:
            if id(mesh) not in smooth:
                smooth[id(mesh)] = mesh.with_smooth_normals(crease_deg)
            mesh = smooth[id(mesh)]
        out.add_mesh(mesh, material, transform)
    return out


def _view(args: argparse.Namespace, camera: Camera) -> Camera:
    """The camera with ``--camera`` or ``--eye --target --up --fov`` applied."""
    moved = {k: getattr(args, k) for k in ("eye", "target", "up", "fov") if getattr(args, k) is not None}
    if args.camera is not None:
        if moved:
            raise _FlagError(f"argument --camera: gives the whole camera; drop --{' --'.join(moved)}")
        return _camera_file(args.camera, args.width, args.height)
    if not moved:
        return camera
    flags = f"--{'/--'.join(moved)}"
    if isinstance(camera, OrthographicCamera) or camera._intrinsics is not None:
        raise _FlagError(f"argument {flags}: change a look-at camera, and the scene file's is "
                         f"{'orthographic' if isinstance(camera, OrthographicCamera) else 'given by K and a pose'} "
                         f"(edit the file, or give --camera)")
    values = {k: getattr(camera, k) for k in ("eye", "target", "up", "fov")} | moved
    try:
        return Camera(**values, width=camera.width, height=camera.height)
    except ValueError as exc:
        raise _FlagError(f"argument {flags}: {exc}") from None


def _camera_file(path: str, width: int | None, height: int | None) -> Camera:
    """The camera of a JSON file in any form of a scene file's ``camera`` (:func:`load_camera`).
    A K without a size is in the pixels of ``--width --height``; otherwise they resize the camera
    (``with_size``: a K scales with the image)."""
    try:
        with open(path, encoding="utf-8") as f:
            doc = json.load(f)
    except json.JSONDecodeError as exc:
        raise _FlagError(f"argument --camera: {path} is not JSON: {exc}") from None
    entry = doc.get("camera", doc) if isinstance(doc, dict) else doc
    try:
        if isinstance(entry, dict) and "K" in entry and not {"width", "height"} <= set(entry):
            unknown = sorted(set(entry) - set(_CAMERA_FILE_KEYS))
            if unknown:
                raise _FlagError(f"argument --camera: {path}: unknown keys {unknown}; a K camera takes "
                                 f"{list(_CAMERA_FILE_KEYS)}")
            w, h = width or entry.get("width"), height or entry.get("height")
            if w is None or h is None:
                raise _FlagError(f'argument --camera: {path} gives K without "width" and "height"; add them or pass '
                                 f"--width and --height")
            try:
                return Camera.from_intrinsics(entry["K"], w, h, pose=entry.get("pose"),
                                              convention=entry.get("convention", "opencv"))
            except (TypeError, ValueError) as exc:
                raise _FlagError(f"argument --camera: {path}: {exc}") from None
        camera = load_camera(path)
    except ValueError as exc:  # load_camera's messages name the file and the key
        raise _FlagError(f"argument --camera: {exc}") from None
    if width or height:
        camera = camera.with_size(width or camera.width, height or camera.height)
    return camera


def _render(args: argparse.Namespace) -> int:
    t0 = time.perf_counter()
    scene, camera, spp, what = _load(args, 800, 600)
    camera = _view(args, camera)
    if args.tolerance is not None and args.spp is None:
        spp = max(spp, TOLERANCE_SPP)
    if args.tolerance is not None and spp < 2:
        raise _FlagError(f"argument --tolerance: adapts a budget of samples per pixel, so it needs --spp >= 2, "
                         f"got {spp}")
    lights = len(scene.lights)
    bad = [n for n in args.outputs if n.startswith("light:") and int(n[6:]) >= lights]
    if bad:
        raise _FlagError(f"argument --outputs: the scene has {lights} lights (light:0..light:{lights - 1}), "
                         f"got {', '.join(bad)}")
    files = _output_files(args)
    load_s = time.perf_counter() - t0
    progress = _ProgressLine()
    try:
        frame = render(scene, camera, spp=spp, outputs=["color", *(n for n in args.outputs if n != "color")],
                       tolerance=args.tolerance, threads=args.threads, progress=progress)
    finally:
        progress.close()
    frame.save(args.output)
    if args.outputs_format == "exr":
        frame.save_exr(files[0])
    else:
        for name, path in zip(args.outputs, files):
            np.save(path, frame[name])
    s = frame.stats
    print(f"wrote {args.output} ({camera.width}x{camera.height}, spp {spp}) from {what}")
    if files:
        print(f"wrote {', '.join(files)}")
    print(
        f"  load {load_s:.3f} s | BVH build {s['build_s']:.3f} s ({s['triangles']} triangles) | "
        f"render {s['render_s']:.3f} s on {s['threads']} threads "
        f"(trace {s['trace_s']:.3f} s + shade {s['shade_s']:.3f} s, summed over threads) | "
        f"{s['rays'] / max(s['render_s'], 1e-9) / 1e6:.1f} Mrays/s"
    )
    return 0


def _output_files(args: argparse.Namespace) -> list[str]:
    """The paths ``--outputs`` writes beside the image: ``<stem>.<name>.npy`` each, or one ``<stem>.exr``."""
    stem = os.path.splitext(args.output)[0]
    if args.outputs_format == "exr":
        ints = [n for n in args.outputs if n in _INTEGER_OUTPUTS]
        if ints:
            raise _FlagError(f"argument --outputs-format: an EXR holds float outputs; {', '.join(ints)} "
                             f"{'is an integer output' if len(ints) == 1 else 'are integer outputs'} (write "
                             f"{'it' if len(ints) == 1 else 'them'} with --outputs-format npy)")
        files = [f"{stem}.exr"]
    else:
        files = [f"{stem}.{name.replace(':', '_')}.npy" for name in args.outputs]
    if os.path.abspath(args.output) in map(os.path.abspath, files):
        raise _FlagError(f"argument --outputs: {args.output} would be both the image and an output; pick another -o")
    return files


def _turntable(args: argparse.Namespace) -> int:
    scene, camera, spp, what = _load(args, 320, 240)
    t0 = time.perf_counter()
    turntable(scene, args.output, args.frames, camera.width, camera.height, fps=args.fps, spp=spp,
              threads=args.threads)
    elapsed = time.perf_counter() - t0
    print(f"wrote {args.output} ({args.frames} frames, {camera.width}x{camera.height}, spp {spp}) from {what} "
          f"in {elapsed:.2f} s ({elapsed / args.frames:.3f} s per frame)")
    return 0


def _accuracy(args: argparse.Namespace, argv: list[str]) -> int:
    scene, camera, _, what = _load(args, *ACCURACY_SIZE)
    settings = list(ACCURACY_SETTINGS)
    if args.rows is not None:
        wanted = [label.strip() for label in args.rows.split(",") if label.strip()]
        known = {s.label: s for s in settings}
        unknown = [label for label in wanted if label not in known]
        if unknown or not wanted:
            raise ValueError(f"--rows must name rows of {list(known)}, got {unknown or wanted}")
        settings = [known[label] for label in wanted]
    print(f"accuracy report of {what} ({camera.width}x{camera.height}, {len(settings)} rows)", file=sys.stderr)
    report = accuracy_report(
        scene, camera, settings, out_dir=args.output, reference_spp=args.reference_spp, repeat=args.repeat,
        threshold=args.threshold, threads=args.threads, plot=not args.no_plot,
        command=shlex.join(["phongtrace", *argv]), progress=lambda line: print(line, file=sys.stderr, flush=True),
    )
    print(report.markdown)
    for name, path in report.paths.items():
        print(f"wrote {name}: {path}")
    return 0


def _view_command(args: argparse.Namespace) -> int:
    from .viewer import view

    if args.model is not None and args.model.lower().endswith(".json"):
        scene: object = load_scene(args.model)  # a SceneFile: saving the view refers to its OBJ files again
        camera = None
    else:
        scene, camera, _, _ = _load(args, *VIEW_SIZE)
    view(scene, camera, host=args.host, port=args.port, no_browser=args.no_browser)
    return 0


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``phongtrace`` command."""
    argv = sys.argv[1:] if argv is None else argv
    args = _parser().parse_args(argv)
    _smooth_or_model(args)
    try:
        if args.command == "render":
            return _render(args)
        if args.command == "turntable":
            return _turntable(args)
        if args.command == "accuracy":
            return _accuracy(args, argv)
        if args.command == "view":
            return _view_command(args)
    except _FlagError as exc:
        args.subparser.error(str(exc))  # exits with status 2, after the usage line
    except (OSError, ValueError, TypeError, ImportError) as exc:
        print(f"phongtrace: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("phongtrace: interrupted", file=sys.stderr)
        return 130
    return 1


def _smooth_or_model(args: argparse.Namespace) -> None:
    """``--smooth`` takes an optional angle, so in ``render --smooth teapot.obj`` argparse hands it
    the model's path: that path is then the model, and the angle the default."""
    value = args.smooth
    if not isinstance(value, str):
        return
    try:
        args.smooth = _crease(value)
    except argparse.ArgumentTypeError as exc:
        try:
            float(value)
        except ValueError:
            if args.model is None:
                args.model, args.smooth = value, SMOOTH_DEG
                return
        args.subparser.error(f"argument --smooth: {exc}")


if __name__ == "__main__":
    sys.exit(main())
