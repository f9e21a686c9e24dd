"""Byte-level fuzzer for ``phongtrace.load_obj`` (the native tobj-based OBJ/MTL loader).

Each input is an OBJ file plus up to two MTL files it may reference with ``mtllib``, and the
texture files those name. Inputs come from five generators: a structured grammar of
``v vn vt f o g s usemtl mtllib l p`` lines with random field counts, odd numbers (nan, inf, 1e39,
400 digits), odd indices (0, negative, past the end, 2^32) and truncated lines; the same grammar
restricted to valid files ("clean"), whose triangle count and positions are known; mutations of
small meshes cut from ``/work/shared/scenes`` (bit flips, token swaps, splices, truncation,
invalid UTF-8); raw random bytes; and "maps": a valid textured OBJ whose MTL has
``map_Ka map_Kd map_Ks map_Ke map_Ns`` lines with random options (known, unknown, missing or extra
arguments, huge and NaN ``-s``/``-o`` values), file names (a valid PNG, a grey one, garbage bytes,
missing, with spaces, Windows separators, absolute, a folder) and odd constants (negative, NaN,
1e39).

Oracle: ``load_obj`` returns a non-empty list of ``(Mesh, Material)`` with finite float32
vertices, int64 faces in range, normals ``None`` or one float32 row per vertex, and finite
non-negative material coefficients (or a Texture with a finite, non-negative scale, one channel
for shininess); or it raises ValueError. A clean file (and a "maps" one) must load, with the
expected number of triangles and only declared positions; a clean ``map_*`` line naming an image
that is present must give a Texture. Anything else (OSError for a readable file, another exception
type, a panic, a crash, a hang) is a failure.

    nice -n 19 python fuzz/fuzz_loader.py --duration 600
"""

from __future__ import annotations

import math
import os
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _harness  # noqa: E402
from _harness import Violation  # noqa: E402

import phongtrace as pt  # noqa: E402

NAME = "loader"
SCENES = Path(os.environ.get("PHONGTRACE_SHARED_SCENES", Path(__file__).resolve().parents[2] / "shared" / "scenes"))
MTL_NAMES = ("m.mtl", "extra.mtl")

# Numbers that parsers get wrong: specials, float32 overflow and underflow, odd syntax.
ODD_NUMBERS = (
    "0", "-0", "1", "-1", "0.5", "1e-45", "1e-50", "3.4028235e38", "3.4028236e38", "1e38", "-1e39",
    "1e308", "1e309", "-1e309", "nan", "NaN", "-nan", "inf", "-inf", "Infinity", "+1", ".5", "5.",
    "1e", "e5", "0x1p3", "1_0", "--1", "1e+", "1,5", "9" * 400, "-" + "9" * 60, "1" + "0" * 39,
)  # fmt: skip
ODD_INDICES = (
    "0", "-0", "2147483647", "2147483648", "-2147483648", "-2147483649", "4294967295", "4294967296",
    "4294967297", "9223372036854775808", "18446744073709551616", "-18446744073709551616", "1.5",
    "a", "", "1e3", "nan", "+1", "--1", "0x1", "1a",
)  # fmt: skip
KEYWORDS = ("v", "vn", "vt", "vp", "f", "o", "g", "s", "usemtl", "mtllib", "l", "p", "#", "", "xyz", "F", "V")
MTL_KEYS = ("Ka", "Kd", "Ks", "Ke", "Ns", "Ni", "d", "Tr", "illum", "map_Kd", "map_Ks", "map_Ka", "map_Ke", "map_Ns",
            "map_d", "norm", "bump", "Tf")  # fmt: skip
MAP_KEYS = ("map_Ka", "map_Kd", "map_Ks", "map_Ke", "map_Ns")
MAP_SLOTS = dict(zip(MAP_KEYS, ("ambient", "diffuse", "specular", "emissive", "shininess")))
# The texture files a "maps" input may name; those in TEXTURE_BYTES may be written beside it.
TEXTURE_NAMES = ("tex.png", "grey.png", "my tex.png", "bad.png", "empty.png", "sub/t.png", "gone.png", "folder")
MAP_OPTIONS = ("-s", "-o", "-t", "-clamp", "-bm", "-blendu", "-blendv", "-boost", "-cc", "-imfchan", "-mm",
               "-texres", "-type", "-x", "-", "--s")  # fmt: skip


def _png(mode: str, size: tuple[int, int], value) -> bytes:
    import io

    from PIL import Image

    buf = io.BytesIO()
    Image.new(mode, size, value).save(buf, format="PNG")
    return buf.getvalue()


TEXTURE_BYTES = {
    "tex.png": _png("RGB", (4, 2), (200, 100, 50)),
    "grey.png": _png("L", (2, 2), 128),
    "my tex.png": _png("RGB", (1, 1), (0, 255, 0)),
    "sub/t.png": _png("RGBA", (3, 3), (10, 20, 30, 40)),
    "bad.png": b"\x89PNG\r\n\x1a\n garbage, not an image",
    "empty.png": b"",
}
INTERESTING_BYTES = b"\x00\xff\n\r \t/-#\\.e\x80\xc3\xef\xbb\xbf"


@dataclass
class Case:
    """One loader input: the OBJ bytes, the MTL files present, and (for clean files) expectations."""

    kind: str
    obj: bytes
    mtls: dict = field(default_factory=dict)
    path_kind: str = "file"  # "file", or an unreadable/odd path the loader must refuse
    expect_triangles: int | None = None
    expect_positions: np.ndarray | None = None
    textures: tuple = ()  # names from TEXTURE_NAMES written beside the OBJ
    expect_textures: tuple = ()  # (material name, slot) that must come back as a Texture
    expect_materials: tuple = ()  # the material name of each result, for expect_textures


# ---------------------------------------------------------------------------------------------
# Seeds: small meshes cut from the shared scenes (first K vertices and the faces that use only them)


def _cut(path: Path, k: int, max_faces: int) -> bytes:
    if not path.exists():
        return b""
    counts = {"v": 0, "vn": 0, "vt": 0}
    out, faces = [], 0
    with path.open("rb") as fh:
        for raw in fh:
            line = raw.decode("utf-8", "replace").strip()
            key = line.split(" ", 1)[0]
            if key in counts:
                counts[key] += 1
                if counts[key] <= k:
                    out.append(line)
            elif key == "f":
                refs = [int(x) for part in line.split()[1:] for x in part.split("/") if x]
                if all(0 < r <= k for r in refs):
                    out.append(line)
                    faces += 1
                    if faces >= max_faces:
                        break
            elif key in ("o", "g", "mtllib", "usemtl", "#", "s"):
                out.append(line)
    return ("\n".join(out) + "\n").encode()


def _load_seeds() -> tuple[list[bytes], bytes]:
    seeds = []
    cornell = SCENES / "cornell_box.obj"
    if cornell.exists():
        seeds.append(cornell.read_bytes().replace(b"cornell_box.mtl", b"m.mtl"))
    for name in ("teapot.obj", "spot_triangulated.obj", "stanford-bunny-vn.obj"):
        cut = _cut(SCENES / name, 40, 40)
        if cut:
            seeds.append(cut)
    seeds.append(
        b"mtllib m.mtl\no quad\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvn 0 0 1\nvt 0 0\nvt 1 0\nvt 1 1\n"
        b"usemtl red\nf 1/1/1 2/2/1 3/3/1 4/1/1\ng tri\ns off\nf -4 -3 -2\n"
    )
    mtl = (SCENES / "cornell_box.mtl").read_bytes() if (SCENES / "cornell_box.mtl").exists() else b""
    mtl += b"newmtl red\nKa 0.1 0 0\nKd 0.8 0 0\nKs 0.2 0.2 0.2\nNs 16\nKe 0 0 1\nd 1\nillum 2\n"
    mtl += (b"map_Kd -s 2 2 1 -o 0.5 0.5 -clamp on tex.png\nmap_Ka -bm 0.5 my tex.png\nmap_Ke gone.png\n"
            b"map_Ns -imfchan l grey.png\nmap_Ks sub\\t.png\n")
    return seeds, mtl


SEEDS, SEED_MTL = _load_seeds()


# ---------------------------------------------------------------------------------------------
# Grammar


def _number(rng, bad: float = 0.0) -> str:
    """A decimal number; with probability ``bad`` an odd one (special, out of float32 range, bad syntax)."""
    if rng.random() < bad:
        return rng.choice(ODD_NUMBERS)
    if rng.random() < 0.1:
        return str(rng.randint(-5, 5))
    value = rng.uniform(-10, 10) * 10 ** rng.choice((0, 0, 0, 1, 3, -3, 5))
    return repr(round(value, rng.randint(0, 6)))


def _index(rng, n: int, bad: float) -> str:
    if n > 0 and rng.random() >= bad:
        return str(rng.randint(1, n)) if rng.random() < 0.8 else str(-rng.randint(1, n))
    return rng.choice(ODD_INDICES + (str(n + 1), str(-n - 1)))


def _face(rng, nv: int, nvt: int, nvn: int, bad: float) -> str:
    count = rng.choice((0, 1, 2, 30)) if rng.random() < bad else rng.choice((3, 3, 3, 4, 4, 5, 8))
    # A face uses one form, and only the kinds of index the file has so far (unless odd).
    forms = ["v", "v"] + ["v/t"] * (nvt > 0) + ["v//n"] * (nvn > 0) + ["v/t/n"] * (nvt > 0 and nvn > 0)
    form = rng.choice(("mixed", "odd", "v/t", "v//n", "v/t/n")) if rng.random() < bad else rng.choice(forms)
    refs = []
    for _ in range(count):
        f = rng.choice(("v", "v/t", "v//n", "v/t/n")) if form == "mixed" else form
        if f == "odd":
            refs.append(rng.choice(("/", "//", "1/", "/1", "1//", "1/2/3/4", "1///2", "1/ 2", _index(rng, nv, bad))))
        else:
            ref = _index(rng, nv, bad)
            if "t" in f:
                ref += "/" + _index(rng, nvt, bad)
            if f == "v//n":
                ref += "//" + _index(rng, nvn, bad)
            elif "n" in f:
                ref += "/" + _index(rng, nvn, bad)
            refs.append(ref)
    return "f " + " ".join(refs)


def _grammar_obj(rng) -> tuple[bytes, list[str]]:
    """Random line kinds, field counts, numbers, indices and truncations; each odd choice is made
    with probability ``bad`` (drawn per file, so some files are nearly valid and some are junk)."""
    lines, names = [], []
    nv = nvt = nvn = 0
    bad = rng.choice((0.0, 0.01, 0.03, 0.1, 0.3))
    colours = rng.random() < 0.1  # vertex colours (6 fields) on every v line, or on none
    for _ in range(rng.randint(1, 40)):
        key = rng.choice(("v", "v", "v", "v", "vn", "vt", "f", "f", "f", "o", "g", "usemtl", "mtllib", "s"))
        if rng.random() < bad:
            key = "other"
        if key in ("v", "vn", "vt"):
            fields = {"vt": 2}.get(key, 3)
            if rng.random() < bad:
                fields = rng.choice((0, 1, 2, 4, 6, 7))
            elif key == "v" and colours:
                fields = 6
            line = key + " " + " ".join(_number(rng, bad) for _ in range(fields))
            nv, nvt, nvn = nv + (key == "v"), nvt + (key == "vt"), nvn + (key == "vn")
        elif key == "f" and (nv or rng.random() < bad):
            line = _face(rng, nv, nvt, nvn, bad)
        elif key == "f":
            line = "v " + " ".join(_number(rng) for _ in range(6 if colours else 3))
            nv += 1
        elif key in ("o", "g"):
            line = key + rng.choice(("", " a", " b c", " " + "x" * 300, " \u00e9", " o"))
        elif key == "usemtl":
            line = "usemtl" + rng.choice(("", " red", " white", " light", " nope", " red extra", " \x01"))
        elif key == "mtllib":
            line = "mtllib" + rng.choice(("", " m.mtl", " missing.mtl", " m.mtl extra.mtl", " .", " sub/x.mtl"))
            names.append(line)
        elif key == "s":
            line = "s " + rng.choice(("1", "off", "0", "2"))
        else:
            line = rng.choice(KEYWORDS) + " " + " ".join(_number(rng, bad) for _ in range(rng.randint(0, 4)))
        if rng.random() < bad / 2:
            line = line[: rng.randint(0, len(line))]  # truncated line
        if rng.random() < bad / 3:
            line += " \\"  # line continuation
        lines.append(line)
    end = "\r\n" if rng.random() < 0.1 else ("\r" if rng.random() < 0.05 else "\n")  # "\r" alone: old Mac
    text = end.join(lines) + (end if rng.random() < 0.8 else "")
    return text.encode("utf-8", "surrogatepass"), names


def _clean_obj(rng) -> tuple[bytes, int, np.ndarray]:
    """A valid OBJ file, with the number of triangles and the positions it declares."""
    lines = ["mtllib m.mtl"] if rng.random() < 0.5 else []
    positions, triangles, nv, nvt, nvn = [], 0, 0, 0, 0
    for _ in range(rng.randint(3, 25)):
        key = rng.choice(("v", "v", "v", "vn", "vt", "f", "f", "o", "g", "usemtl"))
        if key == "v":
            p = [float(_number(rng)) for _ in range(3)]
            positions.append(p)
            lines.append("v " + " ".join(repr(x) for x in p))
            nv += 1
        elif key == "vn":
            lines.append("vn " + " ".join(_number(rng) for _ in range(3)))
            nvn += 1
        elif key == "vt":
            lines.append("vt " + " ".join(repr(round(rng.random(), 4)) for _ in range(2)))
            nvt += 1
        elif key == "f" and nv >= 1:
            count = rng.choice((3, 3, 4, 5))
            form = rng.choice(("v",) + (("v/t",) if nvt else ()) + (("v//n",) if nvn else ()))
            refs = []
            for _ in range(count):
                i = rng.randint(1, nv)
                ref = str(i) if rng.random() < 0.8 else str(i - nv - 1)  # relative index -k
                if form == "v/t":
                    ref += f"/{rng.randint(1, nvt)}"
                elif form == "v//n":
                    ref += f"//{rng.randint(1, nvn)}"
                refs.append(ref)
            lines.append("f " + " ".join(refs))
            triangles += count - 2
        elif key in ("o", "g"):
            lines.append(f"{key} part{rng.randint(0, 3)}")
        elif key == "usemtl":
            lines.append("usemtl " + rng.choice(("red", "white", "light")))
    if triangles == 0:
        lines += ["v 0 0 0", "v 1 0 0", "v 0 1 0", "f -3 -2 -1"]
        positions += [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]
        triangles = 1
    return ("\n".join(lines) + "\n").encode(), triangles, np.array(positions, dtype=np.float32)


def _mtl(rng, clean: bool) -> bytes:
    lines = []
    for _ in range(rng.randint(1, 4)):
        lines.append("newmtl " + rng.choice(("red", "white", "light", "", "a b")) if not clean else "newmtl red")
        for _ in range(rng.randint(0, 6)):
            key = rng.choice(MTL_KEYS)
            if clean:
                key = rng.choice(("Ka", "Kd", "Ks", "Ke", "Ns"))
                n = 1 if key == "Ns" else 3
                lines.append(key + " " + " ".join(repr(round(rng.uniform(0, 1), 3)) for _ in range(n)))
            else:
                n = rng.choice((3, 3, 1, 2, 4, 0))
                lines.append(key + " " + " ".join(_number(rng, 0.3) for _ in range(n)))
    return ("\n".join(lines) + "\n").encode()


def _map_line(rng, key: str) -> tuple[str, str | None]:
    """One ``map_*`` statement, and the texture file it names if the line is clean (known options
    with good values, a readable image) so that the loader must give a Texture for it."""
    clean = rng.random() < 0.4
    words = []
    for _ in range(rng.randint(0, 3) if clean else rng.choice((0, 0, 1, 2, 3, 5))):
        option = rng.choice(("-s", "-o", "-clamp", "-bm", "-mm", "-blendu")) if clean else rng.choice(MAP_OPTIONS)
        words.append(option)
        if option in ("-s", "-o", "-t"):
            n = rng.randint(1, 3) if clean else rng.choice((0, 1, 2, 3, 4))
            odd = (lambda: _number(rng, 0.7)) if not clean and rng.random() < 0.5 else None
            words += [odd() if odd else repr(round(rng.uniform(-4, 4), 3)) for _ in range(n)]
        elif option == "-clamp":
            words.append(rng.choice(("on", "off")) if clean else rng.choice(("on", "off", "1", "", "ON")))
        elif option == "-mm":
            words += ["0", "1"] if clean else [_number(rng, 0.5) for _ in range(rng.randint(0, 3))]
        elif clean:
            words.append(rng.choice(("0.5", "off", "r")))
        else:
            words += [_number(rng, 0.5) for _ in range(rng.randint(0, 2))]
    if clean:
        written = rng.choice(("tex.png", "grey.png", "my tex.png", "sub/t.png", "sub\\t.png"))
        name = written.replace("\\", "/")
    else:
        written = rng.choice(TEXTURE_NAMES + ("", " ", "C:\\Users\\me\\tex.png", "/nonexistent/a.png", "..",
                                              ".", "a\x00b.png", "\u00e9.png", "x" * 300))
        name = None
    return " ".join([key, *words, written]), name


def _maps_case(rng) -> Case:
    """A valid OBJ with texture coordinates on every face, its three materials used in turn, and an
    MTL file with random constants and ``map_*`` lines; the texture files mostly present."""
    obj, tris, pos = _clean_obj(rng)
    names = ("red", "white", "light")
    head = [f"vt {rng.random():.3f} {rng.random():.3f}" for _ in range(4)]
    body, used = [], []
    for line in obj.decode().split("\n"):
        if line.startswith("f "):
            if not body or rng.random() < 0.3:
                used.append(rng.choice(names))
                body.append("usemtl " + used[-1])
            refs = [r.split("/")[0] for r in line.split()[1:]]
            body.append("f " + " ".join(f"{r}/{rng.randint(1, 4)}" for r in refs))
        elif line.startswith(("v ", "vn ")):
            head.append(line)
    present = tuple(n for n in TEXTURE_NAMES if n in TEXTURE_BYTES and rng.random() < 0.9) + ("folder",)
    mtl, expect = [], []
    for name in names:
        mtl.append(f"newmtl {name}")
        for key in rng.sample(("Ka", "Kd", "Ks", "Ke", "Ns"), rng.randint(0, 5)):
            n = 1 if key == "Ns" else rng.choice((1, 3, 3))
            odd = rng.random() < 0.2
            mtl.append(key + " " + " ".join(rng.choice(("-1.960784", "nan", "1e39", "-0.5", "inf")) if odd
                                            else repr(round(rng.uniform(0, 2), 3)) for _ in range(n)))
        for key in rng.sample(MAP_KEYS, rng.randint(0, 5)):
            line, file = _map_line(rng, key)
            mtl.append(line)
            if rng.random() < 0.1:  # a second, broken line for the slot (the last one wins)
                mtl.append(key + " " + rng.choice(("", "-s", "-o 1 2 3 4 5", "-clamp", "nan nan.png")))
            elif file in present:
                expect.append((name, MAP_SLOTS[key]))
    # tobj makes one object per run of faces with one material: the results come in this order.
    runs = tuple(m for k, m in enumerate(used) if k == 0 or used[k - 1] != m)
    text = "\n".join(["mtllib m.mtl", *head, *body]) + "\n"
    return Case("maps", text.encode(), {"m.mtl": ("\n".join(mtl) + "\n").encode()}, expect_triangles=tris,
                expect_positions=pos, textures=present, expect_textures=tuple(expect), expect_materials=runs)


# ---------------------------------------------------------------------------------------------
# Mutation


def _mutate(rng, data: bytes, rounds: int) -> bytes:
    buf = bytearray(data)
    for _ in range(rounds):
        op = rng.randrange(9)
        pos = rng.randint(0, len(buf))
        if op == 0 and buf:  # flip a bit
            i = rng.randrange(len(buf))
            buf[i] ^= 1 << rng.randrange(8)
        elif op == 1 and buf:  # set an interesting byte
            buf[rng.randrange(len(buf))] = rng.choice(INTERESTING_BYTES)
        elif op == 2:  # insert a token
            token = rng.choice((rng.choice(ODD_NUMBERS), rng.choice(ODD_INDICES), rng.choice(KEYWORDS)))
            buf[pos:pos] = (" " + token + rng.choice((" ", "\n", ""))).encode()
        elif op == 3:  # delete a range
            buf[pos : pos + rng.randint(1, 64)] = b""
        elif op == 4 and buf:  # duplicate a range
            a = rng.randrange(len(buf))
            buf[pos:pos] = buf[a : a + rng.randint(1, 200)]
        elif op == 5:  # truncate
            del buf[pos:]
        elif op == 6:  # replace a number with an odd one
            lo, hi = buf.find(b" ", pos), -1
            if lo >= 0:
                hi = min((j for j in (buf.find(b" ", lo + 1), buf.find(b"\n", lo + 1)) if j >= 0), default=len(buf))
                buf[lo + 1 : hi] = rng.choice(ODD_NUMBERS + ODD_INDICES).encode()
        elif op == 7:  # invalid UTF-8 or control bytes
            buf[pos:pos] = rng.choice((b"\xff\xfe", b"\xc3", b"\xed\xa0\x80", b"\x00", b"\x1b[0m", b"\xef\xbb\xbf"))
        else:  # splice a grammar line
            line, _ = _grammar_obj(rng)
            buf[pos:pos] = b"\n" + line.split(b"\n")[0] + b"\n"
    return bytes(buf)


def generate(rng) -> Case:
    """One input: grammar, clean, mutated seed, raw bytes, or an odd path."""
    r = rng.random()
    if r < 0.12:
        return _maps_case(rng)
    if r < 0.35:
        obj, _ = _grammar_obj(rng)
        mtls = {n: _mtl(rng, False) for n in MTL_NAMES if rng.random() < 0.6}
        return Case("grammar", obj, mtls)
    if r < 0.55:
        obj, tris, pos = _clean_obj(rng)
        return Case("clean", obj, {"m.mtl": _mtl(rng, True)}, expect_triangles=tris, expect_positions=pos)
    if r < 0.88:
        seed = rng.choice(SEEDS)
        if rng.random() < 0.2:  # splice two seeds
            other = rng.choice(SEEDS)
            seed = seed[: rng.randint(0, len(seed))] + other[rng.randint(0, len(other)) :]
        obj = _mutate(rng, seed, rng.choice((1, 1, 2, 3, 5, 10, 30)))
        mtl = _mutate(rng, SEED_MTL, rng.choice((0, 1, 3, 10))) if rng.random() < 0.8 else _mtl(rng, False)
        return Case("mutated", obj, {"m.mtl": mtl})
    if r < 0.98:
        obj = rng.randbytes(rng.choice((0, 1, 2, 8, 64, 512, 4096)))
        if rng.random() < 0.5:  # random bytes after a valid prefix
            obj = b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n" + obj
        return Case("bytes", obj, {"m.mtl": rng.randbytes(rng.choice((0, 16, 256)))} if rng.random() < 0.5 else {})
    return Case("path", b"", path_kind=rng.choice(("missing", "directory", "nul", "empty", "bytes", "int", "none")))


_TEXTURES_ON_DISK: dict[Path, set] = {}  # workdir -> the texture files written there


def _write_textures(case: Case, workdir: Path) -> None:
    """Makes the texture files beside the OBJ those of ``case``, writing and removing only the
    ones that differ from the previous input's (rewriting all of them took 5 ms an input)."""
    want = set(case.textures) & set(TEXTURE_BYTES)
    have = _TEXTURES_ON_DISK.get(workdir)
    if have is None:  # first input of this process in this folder
        (workdir / "folder").mkdir(exist_ok=True)
        (workdir / "sub").mkdir(exist_ok=True)
        have = {name for name in TEXTURE_BYTES if (workdir / name).exists()}
    for name in have - want:
        (workdir / name).unlink(missing_ok=True)
    for name in want - have:
        (workdir / name).write_bytes(TEXTURE_BYTES[name])
    _TEXTURES_ON_DISK[workdir] = want


def write(case: Case, workdir: Path) -> None:
    """Writes the OBJ and MTL files of ``case`` (removing MTL files it does not have)."""
    (workdir / "input.obj").write_bytes(case.obj)
    _write_textures(case, workdir)
    for name in MTL_NAMES:
        p = workdir / name
        if name in case.mtls:
            p.write_bytes(case.mtls[name])
        elif p.exists():
            p.unlink()


def describe(case: Case) -> str:
    """The input as Python literals (enough to rebuild it)."""
    lines = [f"kind={case.kind!r} path_kind={case.path_kind!r}", f"obj={case.obj!r}"]
    lines += [f"{name}={data!r}" for name, data in case.mtls.items()]
    if case.expect_triangles is not None:
        lines.append(f"expect_triangles={case.expect_triangles}")
    if case.textures:
        lines.append(f"textures={case.textures!r} expect_textures={case.expect_textures!r} "
                     f"expect_materials={case.expect_materials!r}")
    return "\n".join(lines)


# ---------------------------------------------------------------------------------------------
# Oracle


def _path_for(case: Case, workdir: Path):
    return {
        "file": str(workdir / "input.obj"),
        "missing": str(workdir / "does-not-exist.obj"),
        "directory": str(workdir),
        "nul": str(workdir / "in\x00put.obj"),
        "empty": "",
        "bytes": os.fsencode(workdir / "input.obj"),
        "int": 3,
        "none": None,
    }[case.path_kind]


def _check_result(case: Case, result: object) -> None:
    if not isinstance(result, list) or not result:
        raise Violation("result: not a non-empty list", repr(result)[:300])
    for k, item in enumerate(result):
        if not (isinstance(item, tuple) and len(item) == 2):
            raise Violation("result: item not a pair", repr(item)[:300])
        mesh, mat = item
        if not isinstance(mesh, pt.Mesh) or not isinstance(mat, pt.Material):
            raise Violation("result: item not (Mesh, Material)", repr(item)[:300])
        v, f, n = mesh.vertices, mesh.faces, mesh.normals
        if v.dtype != np.float32 or v.ndim != 2 or v.shape[1] != 3:
            raise Violation("result: vertices dtype/shape", f"object {k}: {v.dtype} {v.shape}")
        if not np.all(np.isfinite(v)):
            raise Violation("result: non-finite vertices", f"object {k}: {v[~np.isfinite(v).all(1)][:3]}")
        if f.dtype != np.int64 or f.ndim != 2 or f.shape[1] != 3 or len(f) == 0:
            raise Violation("result: faces dtype/shape", f"object {k}: {f.dtype} {f.shape}")
        if f.min() < 0 or f.max() >= len(v):
            raise Violation("result: face index out of range", f"object {k}: range {f.min()}..{f.max()}, {len(v)} v")
        # Non-finite supplied normals are allowed: shading falls back to the geometric normal.
        if n is not None and (n.dtype != np.float32 or n.shape != v.shape):
            raise Violation("result: normals dtype/shape", f"object {k}: {n.dtype} {n.shape} vs {v.shape}")
        for name in ("emissive", "ambient", "diffuse", "specular", "shininess"):
            value = getattr(mat, name)
            if isinstance(value, pt.Texture):
                if not all(math.isfinite(x) and x >= 0 for x in value.scale):
                    raise Violation(f"result: texture {name} scale not finite >= 0", repr(value.scale))
                if name == "shininess" and value.channels != 1:
                    raise Violation("result: shininess texture not one channel", repr(value))
                continue
            value = (value,) if name == "shininess" else value
            if not all(math.isfinite(x) and x >= 0 for x in value):
                raise Violation(f"result: material {name} not finite >= 0", repr(value))
        if case.expect_materials and k < len(case.expect_materials):
            material = case.expect_materials[k]
            for slot in (s for m, s in case.expect_textures if m == material):
                if not isinstance(getattr(mat, slot), pt.Texture):
                    raise Violation("maps: clean map_* line gave no Texture", f"material {material} {slot}")
    if case.expect_materials and len(result) != len(case.expect_materials):
        raise Violation("maps: wrong object count", f"expected {len(case.expect_materials)}, got {len(result)}")
    if case.expect_triangles is not None:
        got = sum(len(m.faces) for m, _ in result)
        if got != case.expect_triangles:
            raise Violation("clean: wrong triangle count", f"expected {case.expect_triangles}, got {got}")
        loaded = np.concatenate([m.vertices[np.unique(m.faces)] for m, _ in result])
        declared = case.expect_positions
        gap = np.abs(loaded[:, None, :] - declared[None, :, :]).max(-1).min(1)
        tol = 1e-6 * np.maximum(1.0, np.abs(loaded).max(-1))
        if np.any(gap > tol):
            raise Violation("clean: a loaded position was never declared", f"{loaded[gap > tol][:3]}")


def check(case: Case, workdir: Path) -> str:
    """Loads the input and applies the oracle; raises Violation on a failure, else names the outcome."""
    path = _path_for(case, workdir)
    try:
        result = pt.load_obj(path)
    except ValueError as exc:
        if case.kind in ("clean", "maps"):
            raise Violation(_harness.signature_of(f"{case.kind} file rejected", exc), str(exc)) from None
        if case.path_kind in ("int", "none", "bytes"):
            raise Violation(_harness.signature_of("non-path accepted as a path", exc), str(exc)) from None
        return f"{case.kind}: ValueError"
    except OSError as exc:
        if case.path_kind in ("missing", "directory", "nul", "empty"):
            return "path: OSError"
        raise Violation(_harness.signature_of("OSError for a readable file", exc), str(exc)) from None
    except TypeError as exc:
        if case.path_kind in ("int", "none", "bytes"):
            return "path: TypeError"
        raise Violation(_harness.signature_of("wrong exception type", exc), str(exc)) from None
    except (KeyboardInterrupt, SystemExit):
        raise
    except BaseException as exc:  # a PanicException derives from BaseException
        raise Violation(_harness.signature_of("wrong exception type", exc), repr(exc)) from None
    if case.path_kind != "file":
        raise Violation(f"odd path {case.path_kind} accepted", repr(path))
    _check_result(case, result)
    return f"{case.kind}: loaded"


if __name__ == "__main__":
    sys.exit(_harness.main(sys.modules[__name__], __file__))
