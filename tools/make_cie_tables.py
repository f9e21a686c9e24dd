"""Write the CIE tables that phongtrace ships (python/phongtrace/data/cie_*.csv); run once, offline.

    python tools/make_cie_tables.py CIE_std_illum_D65.csv

- ``cie_1931_2deg.csv``: the CIE 1931 2-degree colour matching functions at 1 nm over 360-830 nm,
  from colour-science's ``MSDS_CMFS["CIE 1931 2 Degree Standard Observer"]`` (the CIE's published
  table, CIE 015:2018 / ISO 11664-1).
- ``cie_d65.csv``: CIE standard illuminant D65 at 1 nm over 360-830 nm, the rows of the CIE's own
  file ``CIE_std_illum_D65.csv`` (https://files.cie.co.at/CIE_std_illum_D65.csv, doi
  10.25039/CIE.DS.hjfjmt59), given as the argument and checked by its MD5. colour-science ships D65
  at 5 nm to 780 nm only; the 1 nm file goes to 830 nm. Its values at every 5 nm from 360 to 780 nm
  are checked to equal colour-science's table.

Illuminant A is not tabulated: phongtrace computes it from its defining formula (CIE 015:2018).
Needs colour-science (a test extra), never at run time.
"""

from __future__ import annotations

import hashlib
import sys
from pathlib import Path

import colour
import numpy as np

DATA = Path(__file__).resolve().parent.parent / "python" / "phongtrace" / "data"
#: The MD5 of the CIE's file as published (CRLF line ends, no header).
D65_MD5 = "03d4eb9b837c60671627c946fb534deb"


def write_cmfs() -> None:
    cmfs = colour.MSDS_CMFS["CIE 1931 2 Degree Standard Observer"]
    wl = cmfs.wavelengths
    assert wl[0] == 360 and wl[-1] == 830 and np.all(np.diff(wl) == 1), cmfs.shape
    lines = ["wavelength_nm,xbar,ybar,zbar"]
    for w, row in zip(wl, cmfs.values):
        lines.append(f"{int(w)}," + ",".join(format(v, ".10g") for v in row))
    (DATA / "cie_1931_2deg.csv").write_text("\n".join(lines) + "\n")
    back = np.loadtxt(DATA / "cie_1931_2deg.csv", delimiter=",", skiprows=1)
    assert np.array_equal(back[:, 0], wl) and np.allclose(back[:, 1:], cmfs.values, rtol=1e-12, atol=0)


def write_d65(cie_file: Path) -> None:
    raw = cie_file.read_bytes()
    digest = hashlib.md5(raw).hexdigest()
    if digest != D65_MD5:
        sys.exit(f"{cie_file}: MD5 {digest}, expected {D65_MD5} (the CIE's CSV as published)")
    rows = [line.split(",") for line in raw.decode("ascii").split()]
    kept = [(int(w), v) for w, v in rows if 360 <= int(w) <= 830]
    assert [w for w, _ in kept] == list(range(360, 831))
    table = colour.SDS_ILLUMINANTS["D65"]
    for w, v in kept:
        if w % 5 == 0 and w <= 780:
            assert float(v) == table[w], (w, v, table[w])
    lines = ["wavelength_nm,D65"] + [f"{w},{v}" for w, v in kept]
    (DATA / "cie_d65.csv").write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    if len(sys.argv) != 2:
        sys.exit(__doc__)
    print(f"colour-science {colour.__version__}")
    write_cmfs()
    write_d65(Path(sys.argv[1]))
