#!/usr/bin/env bash
# Wheel check: `maturin build --release` makes one abi3 wheel; it installs with pip into a fresh
# venv whose PATH has no cargo or rustc (binary packages only, so nothing can compile), and the
# installed `phongtrace` renders the default scene to a PNG from outside the source tree.
# Needs Python 3 with venv, Rust for the build step, and the package registries.
set -euo pipefail
cd "$(dirname "$0")/.."
work=$(mktemp -d "${TMPDIR:-/tmp}/phongtrace-wheel.XXXXXX")
trap 'rm -rf "$work"' EXIT
export PIP_DISABLE_PIP_VERSION_CHECK=1

echo "== build the wheel"
python3 -m venv "$work/build"
"$work/build/bin/python" -m pip install --quiet "maturin>=1.7,<2"
"$work/build/bin/maturin" build --release --quiet --out "$work/dist"
wheels=("$work"/dist/phongtrace-*.whl)
test "${#wheels[@]}" -eq 1
wheel=${wheels[0]}
case "$(basename "$wheel")" in
    *-cp39-abi3-*.whl) echo "   $(basename "$wheel") (abi3, CPython >= 3.9)" ;;
    *) echo "not an abi3 wheel: $wheel" >&2; exit 1 ;;
esac
"$work/build/bin/python" - "$wheel" <<'PY'
import sys, zipfile
names = zipfile.ZipFile(sys.argv[1]).namelist()
for want in ("phongtrace/_core.pyi", "phongtrace/py.typed", "phongtrace/data/spot.obj", "phongtrace/__init__.py",
             "phongtrace/viewer/static/index.html", "phongtrace/viewer/static/viewer.js",
             "phongtrace/viewer/static/viewer.css"):
    assert want in names, f"{want} missing from the wheel"
assert any(n.startswith("phongtrace/_core.") and n.endswith(".so") for n in names), "no native module"
PY

echo "== install it where there is no Rust"
no_rust_path=""
IFS=: read -r -a dirs <<< "$PATH"
for d in "${dirs[@]}"; do
    [ -n "$d" ] && [ ! -e "$d/cargo" ] && [ ! -e "$d/rustc" ] && no_rust_path="${no_rust_path:+$no_rust_path:}$d"
done
python=$(command -v python3)
env -i HOME="$HOME" PIP_DISABLE_PIP_VERSION_CHECK=1 PATH="$no_rust_path" "$python" -m venv "$work/clean"
cd "$work"
env -i HOME="$HOME" PIP_DISABLE_PIP_VERSION_CHECK=1 PATH="$work/clean/bin:$no_rust_path" bash -euo pipefail -c '
    if command -v cargo || command -v rustc; then echo "Rust is still on PATH" >&2; exit 1; fi
    python -m pip install --quiet --only-binary=:all: "'"$wheel"'"
    phongtrace render -o default.png --width 320 --height 240
    python -c "
import numpy as np, phongtrace as pt
from PIL import Image
assert pt.__file__.startswith(\"'"$work"'/clean/\"), pt.__file__
img = np.asarray(Image.open(\"default.png\"))
assert img.shape == (240, 320, 3) and len(np.unique(img.reshape(-1, 3), axis=0)) > 100
print(\"   rendered\", img.shape, \"from\", pt.__file__)
"
'
echo "== wheel check passed"
