"""The command line: ``phongtrace render [MODEL.obj] [-o out.png] [--width W --height H --spp N]``."""

from __future__ import annotations

import argparse
import sys
import time

from . import __version__
from .defaults import add_default_rig, default_scene, frame_camera
from .mesh import load_obj
from .render import render
from .scene import Scene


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


def _positive(text: str) -> int:
    value = int(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1, got {value}")
    return value


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="phongtrace", description="Blinn-Phong ray tracing of triangle meshes.")
    parser.add_argument("--version", action="version", version=f"phongtrace {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)
    r = sub.add_parser("render", help="render the built-in scene or an OBJ file to PNG")
    r.add_argument("model", nargs="?", help="OBJ file (default: the built-in scene)")
    r.add_argument("-o", "--output", default="phongtrace.png", help="PNG path (default: %(default)s)")
    r.add_argument("--width", type=_positive, default=800)
    r.add_argument("--height", type=_positive, default=600)
    r.add_argument("--spp", type=_positive, default=1, help="samples per pixel (default: %(default)s)")
    r.add_argument("--threads", type=_positive, default=None, help="worker threads (default: one per core)")
    r.add_argument("--bvh", default="fast", help="BVH build preset (default: %(default)s)")
    return parser


def _render(args: argparse.Namespace) -> int:
    t0 = time.perf_counter()
    if args.model is None:
        scene, camera = default_scene(args.width, args.height)
        what = "built-in scene (Spot cow)"
    else:
        scene = Scene()
        scene.background = (0.05, 0.05, 0.08)
        for mesh, material in load_obj(args.model):
            scene.add_mesh(mesh, material)
        camera = frame_camera(scene, args.width, args.height)
        add_default_rig(scene, camera)
        what = args.model
    scene.bvh = args.bvh
    load_s = time.perf_counter() - t0
    progress = _ProgressLine()
    try:
        frame = render(scene, camera, spp=args.spp, threads=args.threads, progress=progress)
    finally:
        progress.close()
    frame.save(args.output)
    s = frame.stats
    print(f"wrote {args.output} ({camera.width}x{camera.height}, spp {args.spp}) from {what}")
    print(
        f"  load {load_s:.3f} s | BVH build {s['build_s']:.3f} s ({s['triangles']} triangles) | "
        f"render {s['render_s']:.3f} s on {s['threads']} threads "
        f"(trace {s['trace_s']:.3f} s + shade {s['shade_s']:.3f} s, summed over threads) | "
        f"{s['rays'] / max(s['render_s'], 1e-9) / 1e6:.1f} Mrays/s"
    )
    return 0


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``phongtrace`` command."""
    args = _parser().parse_args(argv)
    try:
        if args.command == "render":
            return _render(args)
    except (OSError, ValueError, TypeError) as exc:
        print(f"phongtrace: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("phongtrace: interrupted", file=sys.stderr)
        return 130
    return 1


if __name__ == "__main__":
    sys.exit(main())
