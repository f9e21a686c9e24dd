"""The command line: ``phongtrace render [MODEL.obj | SCENE.json] [-o out.png] [--width W --height H --spp N]``,
``phongtrace turntable [MODEL.obj | SCENE.json] [-o spin.gif] [--frames N]`` and
``phongtrace accuracy [MODEL.obj | SCENE.json] [-o DIR] [--rows LABEL,...]``."""

from __future__ import annotations

import argparse
import shlex
import sys
import time

from . import __version__
from .accuracy import ACCURACY_SETTINGS, accuracy_report
from .batch import turntable
from .camera import Camera
from .defaults import DEFAULT_SPP, add_default_rig, default_scene, frame_camera
from .mesh import load_obj
from .render import render
from .scene import Scene
from .scenefile import load_scene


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


def _positive(text: str) -> int:
    value = int(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1, got {value}")
    return value


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="phongtrace", description="Blinn-Phong ray tracing of triangle meshes.")
    parser.add_argument("--version", action="version", version=f"phongtrace {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)
    r = sub.add_parser("render", help="render the built-in scene, an OBJ file or a scene file to PNG")
    t = sub.add_parser("turntable", help="render a full turn around a scene as an animated GIF (or MP4)")
    a = sub.add_parser("accuracy", help="measure error against a reference and time for each accuracy setting")
    for p, output, size in ((r, "phongtrace.png", "800x600"), (t, "turntable.gif", "320x240"),
                            (a, "accuracy", f"{ACCURACY_SIZE[0]}x{ACCURACY_SIZE[1]}")):
        p.add_argument("model", nargs="?", help="OBJ file or .json scene file (default: the built-in scene)")
        p.add_argument("-o", "--output", default=output, help="output path (default: %(default)s)")
        p.add_argument("--width", type=_positive, default=None, help=f"default: the scene file's, else {size[:3]}")
        p.add_argument("--height", type=_positive, default=None, help=f"default: the scene file's, else {size[4:]}")
        p.add_argument("--threads", type=_positive, default=None, help="worker threads (default: one per core)")
        p.add_argument("--bvh", default=None, help="BVH build preset (default: the file's, else fast)")
    for p in (r, t):  # the accuracy report sets spp per row
        p.add_argument("--spp", type=_positive, default=None,
                       help=f"samples per pixel (default: the file's, {DEFAULT_SPP} for the built-in scene, else 1)")
    t.add_argument("--frames", type=_positive, default=36, help="frames in the turn (default: %(default)s)")
    t.add_argument("--fps", type=float, default=12.0, help="frames per second (default: %(default)s)")
    labels = ", ".join(s.label for s in ACCURACY_SETTINGS)
    a.add_argument("--rows", default=None, help=f"comma-separated row labels (default: all of {labels})")
    a.add_argument("--reference-spp", type=_positive, default=256,
                   help="samples per pixel of the reference (default: %(default)s)")
    a.add_argument("--repeat", type=_positive, default=3, help="timed renders per row, median (default: %(default)s)")
    a.add_argument("--threshold", type=float, default=1 / 255, help="error threshold per channel (default: 1/255)")
    a.add_argument("--no-plot", action="store_true", help="write the tables and error images only")
    a.set_defaults(spp=None)
    return parser


def _load(args: argparse.Namespace, width: int, height: int) -> tuple[Scene, Camera, int, str]:
    """The scene, camera, spp and a description of what was loaded, with the options applied."""
    spp = 1
    if args.model is None:
        scene, camera = default_scene(args.width or width, args.height or height)
        spp = DEFAULT_SPP
        what = "built-in scene (Spot cow)"
    elif args.model.lower().endswith(".json"):
        loaded = load_scene(args.model)
        scene, camera, spp = loaded.scene, loaded.camera, loaded.spp
        if args.width or args.height:
            w, h = args.width or camera.width, args.height or camera.height
            camera = Camera(camera.eye, camera.target, camera.up, camera.fov, w, h)
        what = f"scene file {args.model}"
    else:
        scene = Scene()
        scene.background = (0.05, 0.05, 0.08)
        for mesh, material in load_obj(args.model):
            scene.add_mesh(mesh, material)
        camera = frame_camera(scene, args.width or width, args.height or height)
        add_default_rig(scene, camera)
        what = args.model
    if args.bvh is not None:
        scene.bvh = args.bvh
    return scene, camera, args.spp or spp, what


def _render(args: argparse.Namespace) -> int:
    t0 = time.perf_counter()
    scene, camera, spp, what = _load(args, 800, 600)
    load_s = time.perf_counter() - t0
    progress = _ProgressLine()
    try:
        frame = render(scene, camera, spp=spp, threads=args.threads, progress=progress)
    finally:
        progress.close()
    frame.save(args.output)
    s = frame.stats
    print(f"wrote {args.output} ({camera.width}x{camera.height}, spp {spp}) from {what}")
    print(
        f"  load {load_s:.3f} s | BVH build {s['build_s']:.3f} s ({s['triangles']} triangles) | "
        f"render {s['render_s']:.3f} s on {s['threads']} threads "
        f"(trace {s['trace_s']:.3f} s + shade {s['shade_s']:.3f} s, summed over threads) | "
        f"{s['rays'] / max(s['render_s'], 1e-9) / 1e6:.1f} Mrays/s"
    )
    return 0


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


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``phongtrace`` command."""
    argv = sys.argv[1:] if argv is None else argv
    args = _parser().parse_args(argv)
    try:
        if args.command == "render":
            return _render(args)
        if args.command == "turntable":
            return _turntable(args)
        if args.command == "accuracy":
            return _accuracy(args, argv)
    except (OSError, ValueError, TypeError, ImportError) as exc:
        print(f"phongtrace: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("phongtrace: interrupted", file=sys.stderr)
        return 130
    return 1


if __name__ == "__main__":
    sys.exit(main())
