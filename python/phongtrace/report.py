"""The files of an accuracy report (see :mod:`phongtrace.accuracy`): the CSV and Markdown
tables, the log-log plot of error against time with its Pareto front, the error images and the
texture rows' images side by side."""

from __future__ import annotations

import csv
import math
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from .scene import Scene

if TYPE_CHECKING:
    from .accuracy import AccuracyReport

#: The CSV columns, in order (also the keys of each row dict).
COLUMNS = (
    "label", "kind", "spp", "sampler", "tolerance", "precision", "bvh", "layout", "far", "filter", "samples", "time_s",
    "build_s", "total_1_s", "total_100_s", "rmse", "max_abs", "psnr_db", "over_threshold", "identical",
    "light_cutoff", "lights_per_tile", "cutoff_bound", "wavelengths",
)


#: The error shown black in the error images (their scale is logarithmic from here to the largest error).
ERROR_FLOOR = 1e-4


def pareto(points: list[tuple[float, float]]) -> list[int]:
    """Indices of the points ``(time, error)`` no other point beats in both (the Pareto front), by time."""
    order = sorted(range(len(points)), key=lambda i: (points[i][0], points[i][1]))
    front, best = [], math.inf
    for i in order:
        if points[i][1] < best:
            front.append(i)
            best = points[i][1]
    return front


def write_csv(path: Path, rows: list[dict]) -> None:
    with open(path, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=COLUMNS)
        writer.writeheader()
        for row in rows:
            writer.writerow({k: ("" if row[k] is None else row[k]) for k in COLUMNS})


def _slug(label: str) -> str:
    return "".join(c if c.isalnum() else "_" for c in label).strip("_")


def _false_colour(value: np.ndarray) -> np.ndarray:
    """Values in [0, 1] to a black-red-yellow-white ramp ("hot"), as uint8 RGB."""
    v = np.clip(value, 0, 1)[..., None]
    rgb = np.clip(v * 3 - np.array([0.0, 1.0, 2.0]), 0, 1)
    return np.round(rgb * 255).astype(np.uint8)


def error_images(out: Path, rows: list[dict], images: dict[str, np.ndarray], reference: np.ndarray,
                  worst: int) -> dict[str, Path]:
    """PNGs of the largest channel error per pixel of the ``worst`` rows by RMSE, on one log scale:
    black is :data:`ERROR_FLOOR` or less, white the largest error among them."""
    from PIL import Image

    # Rows with the same samples (spp 1 in f32, in f64, far away) have nearly the same error image:
    # show one of each such group, the plain sampling row where there is one.
    groups: dict[tuple, list[dict]] = {}
    for r in rows:
        if r["rmse"] > 0 and r["kind"] != "bvh":
            groups.setdefault((r["spp"], r["sampler"], r["tolerance"], r.get("filter"), r.get("light_cutoff")),
                              []).append(r)
    ranked = sorted(groups.values(), key=lambda g: -max(r["rmse"] for r in g))[:worst]
    chosen = [next((r for r in g if r["kind"] == "sampling"), g[0]) for g in ranked]
    maps = {r["label"]: np.abs(images[r["label"]].astype(np.float64) - reference).max(axis=-1) for r in chosen}
    # A log scale: the silhouettes' errors near 0.5 and the shading noise near 1e-3 both show.
    top = math.log10(max(max((m.max() for m in maps.values()), default=0.0), ERROR_FLOOR * 10))
    paths = {}
    for label, m in maps.items():
        path = out / f"error_{_slug(label)}.png"
        level = (np.log10(np.maximum(m, ERROR_FLOOR)) - math.log10(ERROR_FLOOR)) / (top - math.log10(ERROR_FLOOR))
        Image.fromarray(_false_colour(level), mode="RGB").save(path)
        paths[label] = path
    return paths


def sample_images(out: Path, counts: dict[str, np.ndarray], settings: list) -> dict[str, Path]:
    """PNGs of the samples each pixel took, of the adaptive rows: black 0, white the row's spp."""
    from PIL import Image

    spp = {s.label: s.spp for s in settings}
    paths = {}
    for label, count in counts.items():
        path = out / f"samples_{_slug(label)}.png"
        level = np.clip(np.asarray(count, np.float64) / spp[label], 0, 1)
        Image.fromarray(np.round(level * 255).astype(np.uint8), mode="L").save(path)
        paths[label] = path
    return paths


def strip_image(path: Path, images: list[np.ndarray]) -> Path:
    """A PNG of ``images`` (uint8 RGB, one height) side by side, 4 black pixels between them."""
    from PIL import Image

    h = images[0].shape[0]
    gap = np.zeros((h, 4, 3), np.uint8)
    parts = [part for image in images for part in (gap, image)][1:]
    Image.fromarray(np.concatenate(parts, axis=1), mode="RGB").save(path)
    return path


def plot(path: Path, rows: list[dict], reference_label: str) -> Path:
    """RMSE against time, log-log; the Pareto front as a line; BVH rows as grey crosses."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    points = [r for r in rows if r["rmse"] > 0 and r["kind"] != "bvh"]
    bvh = [r for r in rows if r["rmse"] > 0 and r["kind"] == "bvh"]
    fig, ax = plt.subplots(figsize=(8, 5.5), dpi=100)
    styles = {"stratified": ("o", "C0", "uniform stratified"), "random": ("s", "C1", "random sampler"),
              "adaptive": ("D", "C3", "adaptive"), "precision": ("^", "C4", "f64 / far from the origin")}
    for r in points:
        group = "adaptive" if r["tolerance"] is not None else "precision" if r["kind"] == "precision" else r["sampler"]
        marker, colour, name = styles.get(group, ("o", "C5", group))
        ax.scatter(r["time_s"], r["rmse"], marker=marker, color=colour, zorder=3, label=name)
    if bvh:
        ax.scatter([r["time_s"] for r in bvh], [r["rmse"] for r in bvh], marker="x", color="grey",
                   label="BVH presets (same image, time only)", zorder=2)
    front = [points[i] for i in pareto([(r["time_s"], r["rmse"]) for r in points])]
    if front:
        ax.plot([r["time_s"] for r in front], [r["rmse"] for r in front], color="C2", lw=1.5, zorder=1,
                label="Pareto front (nothing is both faster and more accurate)")
    ax.set_xscale("log")
    ax.set_yscale("log")
    shown = [r["time_s"] for r in points + bvh]
    if shown:
        ax.set_xlim(min(shown) / 1.5, max(shown) * 3)  # room for the labels right of the slowest point
    ax.set_xlabel("render time per frame, s (median, BVH built)")
    ax.set_ylabel(f"RMSE against {reference_label.removeprefix('reference: ')}")
    ax.grid(True, which="both", alpha=0.3)
    handles, names = ax.get_legend_handles_labels()
    unique = dict(zip(names, handles))  # one legend entry per group
    ax.legend(unique.values(), unique.keys(), fontsize=8, loc="best")
    fig.tight_layout()
    _label(fig, ax, points)
    fig.savefig(path)
    plt.close(fig)
    return path


def _label(fig, ax, points: list[dict]) -> None:
    """Labels each point beside it, moving a label down (then to the left) until it overlaps no
    marker and no label placed before it: points with the same error (spp 1 in f32, f64, far away)
    stay readable."""
    from matplotlib.transforms import Bbox

    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    centres = ax.transData.transform([(r["time_s"], r["rmse"]) for r in points])
    placed = [Bbox.from_extents(x - 5, y - 5, x + 5, y + 5) for x, y in centres]  # the markers
    for r in sorted(points, key=lambda r: (-r["rmse"], r["time_s"])):
        for dx, dy in [(5, 4 - 10 * k) for k in range(6)] + [(-5, 4 - 10 * k) for k in range(6)]:
            text = ax.annotate(r["label"], (r["time_s"], r["rmse"]), textcoords="offset points", xytext=(dx, dy),
                               fontsize=8, ha="left" if dx > 0 else "right")
            box = text.get_window_extent(renderer)
            if not any(box.overlaps(other) for other in placed):
                break
            text.remove()
        else:
            text = ax.annotate(r["label"], (r["time_s"], r["rmse"]), textcoords="offset points", xytext=(5, 4),
                               fontsize=8)
            box = text.get_window_extent(renderer)
        placed.append(box)


def _fmt(value: object, digits: int = 3) -> str:
    """A table cell: ``digits`` significant figures, "-" for None, yes/NO for a check."""
    if value is None:
        return "-"
    if isinstance(value, bool):
        return "yes" if value else "NO"
    if isinstance(value, float):
        return "inf" if math.isinf(value) else f"{value:.{digits}g}"
    return str(value)


def markdown(report: AccuracyReport, scene: Scene, width: int, height: int, threshold: float, repeat: int,
              command: str | None, elapsed: float, out: Path) -> str:
    ref = report.reference
    scene_rows = [r for r in report.rows if r["kind"] not in ("texture", "cutoff", "spectral")]
    lines = ["# Accuracy and time", ""]
    if scene_rows:
        lines += [
            f"Scene: {scene.triangle_count} triangles, {len(scene.lights)} lights, {width}x{height}. "
            f"Machine: {report.machine}. phongtrace {_version()}.",
            f"Reference: {ref['label'].removeprefix('reference: ')} ({ref['time_s']:.3f} s)"
            + (f", {ref['note']}" if ref["note"] else "") + ".",
        ]
    else:
        lines.append(f"Machine: {report.machine}. phongtrace {_version()}.")
    lines.append(f"Times: median of {repeat} renders with the BVH built; build: median of {repeat} fresh builds. "
                 f"Over threshold: share of pixels with a channel error over {threshold:.4g}.")
    if command:
        lines += ["", f"Command: `{command}` ({elapsed:.0f} s in all)"]
    if scene_rows:
        lines += ["", "| setting | samples | time s | RMSE | max abs | PSNR dB | over threshold |",
                  "|---|---|---|---|---|---|---|"]
    for r in scene_rows:
        if r["kind"] != "bvh":
            lines.append(f"| {r['label']} | {r['samples']} | {_fmt(r['time_s'])} | {_fmt(r['rmse'])} | "
                         f"{_fmt(r['max_abs'])} | {r['psnr_db']:.1f} | {100 * r['over_threshold']:.1f}% |")
    lines += _adaptive_lines(scene_rows)
    bvh = [r for r in scene_rows if r["kind"] == "bvh"]
    if bvh:
        cheapest = min(bvh, key=lambda r: r["build_s"])
        lines += ["", "BVH presets and camera-ray layouts (the image must not change; a slower build pays off "
                  f"once its faster frames have saved its extra build time over {cheapest['label']}, the quickest "
                  "build):", "",
                  "| setting | spp | build s | frame s | 1 frame s | 100 frames s | pays off after | image identical |",
                  "|---|---|---|---|---|---|---|---|"]
        for r in bvh:
            lines.append(f"| {r['label']} | {r['spp']} | {_fmt(r['build_s'])} | {_fmt(r['time_s'])} | "
                         f"{_fmt(r['total_1_s'])} | {_fmt(r['total_100_s'])} | {_break_even(r, cheapest)} | "
                         f"{_fmt(r['identical'])} |")
        best1 = min(bvh, key=lambda r: r["total_1_s"])
        best100 = min(bvh, key=lambda r: r["total_100_s"])
        lines += ["", f"Quickest in all for 1 frame: {best1['label']}; for 100 frames: {best100['label']}."]
    if report.precision_pairs:
        lines += ["", "Arithmetic at equal samples (the same scene; `far` is translated by "
                  f"{_fmt(report.far_offset)} on every axis):", "",
                  "| setting | against | RMSE | max abs |", "|---|---|---|---|"]
        for p in report.precision_pairs:
            lines.append(f"| {p['label']} | {p['against']} | {_fmt(p['rmse'])} | {_fmt(p['max_abs'])} |")
    if report.skipped:
        lines += ["", "Skipped:"] + [f"- {label}: {why}" for label, why in report.skipped]
    lines += [""]
    if "plot" in report.paths:
        lines.append(f"Plot: ![RMSE against time]({report.paths['plot'].name})")
    else:
        lines.append(f"Plot skipped: {report.plot_skipped}.")
    lines += _error_lines(report, scene_rows, "Error images of the worst settings")
    maps = [(k.removeprefix("samples:"), p) for k, p in report.paths.items() if k.startswith("samples:")]
    if maps:
        lines += ["", "Samples per pixel of the adaptive rows (black 0, white the row's spp): "
                  + ", ".join(f"[{label}]({p.name})" for label, p in maps)]
    lines += _texture_section(report)
    lines += _cutoff_section(report)
    lines += _spectral_section(report)
    return "\n".join(lines) + "\n"


def _error_lines(report: AccuracyReport, rows: list[dict], title: str) -> list[str]:
    """The links to the error images of ``rows``, with their common scale."""
    shown = [r for r in rows if f"error:{r['label']}" in report.paths]
    if not shown:
        return []
    top = max(r["max_abs"] for r in shown)
    return ["", f"{title} (largest channel error per pixel, log scale: black {ERROR_FLOOR:g} or less, white the "
            f"largest among them, {top:.3g}): "
            + ", ".join(f"[{r['label']}]({report.paths['error:' + r['label']].name})" for r in shown)]


def _texture_section(report: AccuracyReport) -> list[str]:
    """The texture rows' table, their time and error against the nearest-filter row, and their images."""
    rows = [r for r in report.rows if r["kind"] == "texture"]
    t = report.texture_reference
    if not rows or t is None:
        return []
    what = report.texture_scene
    if what == "the checkerboard scene":
        what += " (`phongtrace.checkerboard`: a plane of one-unit checks to the horizon, seen from 1 unit above)"
    lines = ["", "## Texture filters", "",
             f"Scene: {what}, {t['triangles']} triangles, {t['lights']} light{'s' if t['lights'] != 1 else ''}, "
             f"{t['width']}x{t['height']}; every texture looked up with the row's filter.",
             f"Reference: {t['label'].removeprefix('reference: ')} ({t['time_s']:.3f} s): the texels as stored, "
             "integrated over each pixel's box by the stratified samples.", "",
             "| setting | filter | samples | time s | RMSE | max abs | PSNR dB | over threshold |",
             "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['label']} | {r['filter']} | {r['samples']} | {_fmt(r['time_s'])} | {_fmt(r['rmse'])} | "
                     f"{_fmt(r['max_abs'])} | {r['psnr_db']:.1f} | {100 * r['over_threshold']:.1f}% |")
    base = next((r for r in rows if r["filter"] == "nearest" and r["spp"] == 1), None)
    if base is not None and base["rmse"] > 0:
        lines += ["", f"Against {base['label']} (one texel per sample, no filtering):", ""]
        lines += [f"- {r['label']}: RMSE {r['rmse'] / base['rmse']:.2f}x, in {r['time_s'] / base['time_s']:.2f}x "
                  "the time" for r in rows if r is not base]
    if "textures" in report.paths:
        names = [t["label"].removeprefix("reference: "), *(r["label"] for r in rows)]
        lines += ["", f"Images, left to right: {', '.join(names)}: "
                  f"![the texture rows]({report.paths['textures'].name})"]
    lines += _error_lines(report, rows, "Error images")
    return lines


def _cutoff_section(report: AccuracyReport) -> list[str]:
    """The light-cutoff rows' table: lights shaded per tile, time, the error against the exact
    render and the bound the render reported for it."""
    rows = [r for r in report.rows if r["kind"] == "cutoff"]
    ref = report.lights_reference
    if not rows or ref is None:
        return []
    lines = ["", "## Light cutoff", "",
             f"Scene: the scene's geometry under {ref['lights']} lights (`phongtrace.manylights.many_lights_scene`: "
             "an ambient light and point lights spread over its box, the same total intensity for any count), "
             f"{ref['triangles']} triangles. Reference: the exact render ({ref['time_s']:.3f} s, "
             f"{ref['lights_per_tile']:.1f} lights per tile after exact culling). Every light the cutoff skips "
             "at a tile adds its largest possible term there to the tile's bound; the bound must hold.", "",
             "| setting | light_cutoff | lights per tile | time s | max abs error | bound | bound holds | RMSE |",
             "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        holds = r["max_abs"] <= r["cutoff_bound"] * (1 + 1e-6) + 1e-6
        lines.append(f"| {r['label']} | {_fmt(r['light_cutoff'])} | {r['lights_per_tile']:.1f} | "
                     f"{_fmt(r['time_s'])} | {_fmt(r['max_abs'])} | {_fmt(r['cutoff_bound'])} | {_fmt(holds)} | "
                     f"{_fmt(r['rmse'])} |")
    lines += _error_lines(report, rows, "Error images")
    return lines


def _spectral_section(report: AccuracyReport) -> list[str]:
    """The wavelength rows' table: the count, time and error against 1 nm bins."""
    rows = [r for r in report.rows if r["kind"] == "spectral"]
    ref = report.spectral_reference
    if not rows or ref is None:
        return []
    lines = ["", "## Wavelengths", "",
             "Scene: the scene with its directional and ambient lights as D65 and its point and spot lights as "
             "illuminant A (`phongtrace.accuracy.spectral_scene`, each at its RGB intensity's luminance; RGB "
             f"colours and textures upsampled). Reference: {ref['wavelengths']} wavelength samples (1 nm bins, "
             f"{ref['time_s']:.3f} s; the same scene in RGB, each light its colour: {ref['rgb_time_s']:.3f} s). "
             "Times are the whole `render` call: the colour tables are built before the loop, so the count costs "
             "little.", "",
             "| setting | wavelengths | time s | max abs error | RMSE | PSNR dB | over threshold |",
             "|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['label']} | {r['wavelengths']} | {_fmt(r['time_s'])} | {_fmt(r['max_abs'])} | "
                     f"{_fmt(r['rmse'])} | {_fmt(r['psnr_db'])} | {_fmt(r['over_threshold'])} |")
    lines += _error_lines(report, rows, "Error images")
    return lines


def _break_even(row: dict, cheapest: dict) -> str:
    """Frames after which ``row``'s preset beats the quickest-building one in build + frames."""
    if row is cheapest:
        return "-"
    saved = cheapest["time_s"] - row["time_s"]
    if saved <= 0:
        return "never"
    frames = max(math.ceil((row["build_s"] - cheapest["build_s"]) / saved), 1)
    return "1 frame" if frames == 1 else f"{frames} frames"


def _adaptive_lines(rows: list[dict]) -> list[str]:
    """Each adaptive row against the uniform row of the same spp: its RMSE, time and samples as ratios."""
    uniform = {r["spp"]: r for r in rows
               if r["tolerance"] is None and r["kind"] == "sampling" and r["sampler"] == "stratified"}
    lines = []
    for r in rows:
        u = uniform.get(r["spp"])
        if r["tolerance"] is None or u is None or u["rmse"] == 0:
            continue
        lines.append(f"- {r['label']}: RMSE {r['rmse'] / u['rmse']:.2f}x that of {u['label']}, in "
                     f"{r['time_s'] / u['time_s']:.2f}x its time with {r['samples'] / u['samples']:.2f}x its samples")
    return ["", "Adaptive sampling against uniform sampling at the same spp:", "", *lines] if lines else []


def _version() -> str:
    from . import __version__

    return __version__
