"""Loads every OBJ file under a folder with ``phongtrace.load_obj`` and tallies what happened.

A new user's first test of the loader: point it at a corpus of real exporters' files (pybullet's
``pybullet_data``, a ShapeNet folder, a Downloads directory) and see what is refused and what is
warned about. Each file is loaded in this process with every warning recorded. A file is
*loaded* (with or without warnings) or *refused* (OSError or ValueError, the documented errors);
anything else raised is a *fault* of the loader.

    python fuzz/corpus_check.py /work/pybullet_data [--list-warnings] [--json out.json]

Prints the counts, every refused file with its message, and a tally of warning kinds (each
warning's text with the file names, quoted names and numbers taken out). Exits 1 if any file is
refused or faulted, 0 otherwise.
"""

from __future__ import annotations

import argparse
import collections
import json
import re
import sys
import time
import traceback
import warnings
from pathlib import Path

import phongtrace as pt

# What a warning says once the names and numbers of one file are taken out, e.g.
# 'X.mtl: material "M": Ns -1.960784 is negative; using 0' -> 'material "*": Ns # is negative; using #'.
_QUOTED = re.compile(r"\"[^\"]*\"|'[^']*'")
_PATH = re.compile(r"(?:[\w.+~-]*/)+[\w.+ ~-]*\.\w+|[\w.+~-]+\.(?:obj|mtl|png|jpe?g|tga|gif|bmp)\b", re.IGNORECASE)
_NUMBER = re.compile(r"[-+]?(?:\d+\.?\d*(?:e[-+]?\d+)?|nan|inf)\b", re.IGNORECASE)


def kind_of(message: str) -> str:
    """The warning's text with paths, quoted names and numbers replaced by placeholders."""
    text = _QUOTED.sub('"*"', message)
    text = _PATH.sub("FILE", text)
    return _NUMBER.sub("#", text)


def check(root: Path) -> dict:
    """Loads every ``*.obj`` under ``root`` (case-insensitive suffix), sorted; returns the tallies."""
    files = sorted(p for p in root.rglob("*") if p.suffix.lower() == ".obj" and p.is_file())
    loaded, refused, faults = [], [], []
    warned = 0
    kinds: collections.Counter[str] = collections.Counter()
    examples: dict[str, str] = {}
    start = time.perf_counter()
    for path in files:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            try:
                meshes = pt.load_obj(path)
            except (OSError, ValueError) as exc:
                refused.append((str(path.relative_to(root)), f"{type(exc).__name__}: {exc}"))
                continue
            except Exception as exc:  # noqa: BLE001 - any other type is the finding this tool reports
                faults.append((str(path.relative_to(root)), "".join(traceback.format_exception_only(exc)).strip()))
                continue
        loaded.append((str(path.relative_to(root)), sum(m.triangle_count for m, _ in meshes)))
        if caught:
            warned += 1
        for w in caught:
            kind = kind_of(str(w.message))
            kinds[kind] += 1
            examples.setdefault(kind, str(w.message))
    return {
        "root": str(root),
        "files": len(files),
        "loaded": len(loaded),
        "loaded_with_warnings": warned,
        "refused": refused,
        "faults": faults,
        "warning_kinds": [{"count": n, "kind": k, "example": examples[k]} for k, n in kinds.most_common()],
        "triangles": sum(n for _, n in loaded),
        "seconds": round(time.perf_counter() - start, 1),
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("root", type=Path, help="folder searched recursively for .obj files")
    parser.add_argument("--json", type=Path, help="also write the full tallies here")
    parser.add_argument("--examples", action="store_true", help="print one full warning per kind")
    args = parser.parse_args(argv)
    if not args.root.is_dir():
        parser.error(f"{args.root} is not a folder")
    r = check(args.root)
    print(f"{r['files']} OBJ files under {r['root']}: {r['loaded']} loaded ({r['loaded_with_warnings']} with "
          f"warnings), {len(r['refused'])} refused, {len(r['faults'])} faults; {r['triangles']:,} triangles "
          f"in {r['seconds']} s")
    for title, rows in (("refused", r["refused"]), ("faults (not OSError/ValueError)", r["faults"])):
        if rows:
            print(f"\n{title}:")
            for name, message in rows:
                print(f"  {name}\n    {message}")
    if r["warning_kinds"]:
        print("\nwarnings by kind:")
        for row in r["warning_kinds"]:
            print(f"  {row['count']:6d}  {row['kind']}")
            if args.examples:
                print(f"          e.g. {row['example']}")
    if args.json:
        args.json.write_text(json.dumps(r, indent=2))
    return 1 if r["refused"] or r["faults"] else 0


if __name__ == "__main__":
    sys.exit(main())
