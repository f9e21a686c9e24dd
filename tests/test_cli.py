"""The command line, run as a user would: as a subprocess, to real PNG files."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
from PIL import Image

from conftest import SPOT


def run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "phongtrace", *args], capture_output=True, text=True, timeout=120)


def test_default_scene_to_png(tmp_path):
    out = tmp_path / "default.png"
    r = run("render", "-o", str(out), "--width", "120", "--height", "90")
    assert r.returncode == 0, r.stderr
    assert str(out) in r.stdout and "BVH build" in r.stdout and "trace" in r.stdout
    assert "(120x90, spp 4) from built-in scene" in r.stdout  # anti-aliased unless --spp says otherwise
    img = np.asarray(Image.open(out))
    assert img.shape == (90, 120, 3) and img.dtype == np.uint8
    assert len(np.unique(img.reshape(-1, 3), axis=0)) > 100  # a lit scene, not a flat fill


def test_obj_file_is_framed_and_lit(tmp_path):
    out = tmp_path / "spot.png"
    r = run("render", str(SPOT), "-o", str(out), "--width", "64", "--height", "48", "--spp", "2")
    assert r.returncode == 0, r.stderr
    img = np.asarray(Image.open(out)).astype(int)
    background = np.array([round(255 * c) for c in (0.2462, 0.2462, 0.3058)])  # sRGB of (0.05, 0.05, 0.08)
    covered = np.any(np.abs(img - background) > 2, axis=-1)
    # Framing: the model fills a good part of the image but does not touch all of its borders.
    assert 0.1 < covered.mean() < 0.9
    assert not covered[0].all() and not covered[-1].all()


def test_console_script_entry_point_and_errors(tmp_path):
    r = run("render", str(tmp_path / "missing.obj"), "-o", str(tmp_path / "x.png"))
    assert r.returncode == 2 and "missing.obj" in r.stderr and "Traceback" not in r.stderr
    r = run("render", "--width", "0")
    assert r.returncode == 2 and "width" in r.stderr
    r = run("--version")
    assert r.returncode == 0 and r.stdout.startswith("phongtrace ")
