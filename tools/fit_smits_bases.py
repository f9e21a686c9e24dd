"""Fit the seven basis spectra of Smits's RGB upsampling for linear sRGB under D65; run once, offline.

    python tools/fit_smits_bases.py        # writes python/phongtrace/data/smits_bases.csv

B. Smits, "An RGB-to-spectrum conversion for reflectances", Journal of Graphics Tools 4(4), 1999,
builds a reflectance from seven bases (white, cyan, magenta, yellow, red, green, blue). Ours are
fitted the way he describes, on a 5 nm grid over 360-830 nm (piecewise linear between): each is the
smoothest spectrum (least sum of squared differences of neighbouring samples) with values in [0, 1]
whose linear sRGB as a reflectance under D65 (``Spectrum.rgb("reflectance")``, the CIE 1 nm sum) is
exactly its corner of the RGB cube.

White is the constant 1: a reflectance <= 1 with luminance 1 under D65 must be 1 wherever ybar > 0,
so no other white exists; its sRGB is (1.00016, 0.99998, 0.99976), not exactly (1, 1, 1), because the
D65 table's white point (0.31272, 0.32903) is not quite sRGB's nominal (0.3127, 0.3290).

Each fit is a small quadratic programme: SLSQP finds the active bounds, then the KKT system on the
free samples is solved exactly, and the result is checked (bounds, constraints, multipliers).
Needs scipy, never at run time.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from scipy.optimize import minimize

from phongtrace.spectrum import SRGB_FROM_XYZ, _cie

OUT = Path(__file__).resolve().parent.parent / "python" / "phongtrace" / "data" / "smits_bases.csv"
GRID = np.arange(360.0, 831.0, 5.0)
CORNERS = {
    "cyan": (0, 1, 1), "magenta": (1, 0, 1), "yellow": (1, 1, 0),
    "red": (1, 0, 0), "green": (0, 1, 0), "blue": (0, 0, 1),
}


def rgb_operator() -> np.ndarray:
    """The (3, len(GRID)) matrix from basis samples to ``Spectrum(GRID, b).rgb("reflectance")``."""
    wl, cmf, d65 = _cie()
    # Linear interpolation from the 5 nm grid to the 1 nm grid, one column per basis sample.
    interp = np.stack([np.interp(wl, GRID, np.eye(len(GRID))[j]) for j in range(len(GRID))], axis=1)
    return SRGB_FROM_XYZ @ (cmf * d65[:, None]).T @ interp / (d65 @ cmf[:, 1])


def fit(a: np.ndarray, target: np.ndarray) -> np.ndarray:
    n = a.shape[1]
    diff = np.diff(np.eye(n), axis=0)  # (n - 1, n): b[i + 1] - b[i]
    q = 2 * diff.T @ diff  # objective b^T (D^T D) b, gradient q b
    start = np.full(n, 0.5)
    result = minimize(lambda b: 0.5 * b @ q @ b, start, jac=lambda b: q @ b, method="SLSQP",
                      bounds=[(0.0, 1.0)] * n,
                      constraints=[{"type": "eq", "fun": lambda b: a @ b - target, "jac": lambda b: a}],
                      options={"maxiter": 1000, "ftol": 1e-14})
    assert result.success, result.message
    b = result.x
    # Polish: the bounds SLSQP found active stay fixed; the free samples solve the equality-constrained QP.
    lower, upper = b < 1e-6, b > 1 - 1e-6
    fixed = lower | upper
    value = np.where(upper, 1.0, 0.0)
    free = ~fixed
    k = a.shape[0]
    kkt = np.block([[q[np.ix_(free, free)], a[:, free].T], [a[:, free], np.zeros((k, k))]])
    rhs = np.concatenate([-q[np.ix_(free, fixed)] @ value[fixed], target - a[:, fixed] @ value[fixed]])
    sol = np.linalg.solve(kkt, rhs)
    b = value.copy()
    b[free] = sol[: free.sum()]
    mu = sol[free.sum():]
    assert b.min() > -1e-12 and b.max() < 1 + 1e-12, (b.min(), b.max())
    # Optimality: the multipliers of the fixed bounds must push outward (gradient of the Lagrangian).
    grad = q @ b + a.T @ mu
    assert np.all(grad[lower] >= -1e-9) and np.all(grad[upper] <= 1e-9), "a fixed bound is not optimal"
    return np.clip(b, 0.0, 1.0)


def main() -> None:
    a = rgb_operator()
    columns = {"white": np.ones(len(GRID))}
    for name, corner in CORNERS.items():
        columns[name] = fit(a, np.array(corner, dtype=float))
    lines = ["wavelength_nm," + ",".join(columns)]
    for i, w in enumerate(GRID):
        lines.append(f"{w:g}," + ",".join(format(c[i], ".12g") for c in columns.values()))
    OUT.write_text("\n".join(lines) + "\n")
    back = np.loadtxt(OUT, delimiter=",", skiprows=1)
    for j, name in enumerate(columns):
        target = np.array(CORNERS.get(name, (1, 1, 1)), dtype=float)
        err = np.abs(a @ back[:, j + 1] - target).max()
        print(f"{name:8s} rgb error {err:.2e}  min {back[:, j + 1].min():.3g} max {back[:, j + 1].max():.3g}")


if __name__ == "__main__":
    main()
