"""Plots the Blinn and Phong lobes at two shininess values with ``pt.brdf`` (README figure).

    python docs/brdf_lobes.py docs/brdf_lobes.png
"""

from __future__ import annotations

import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import phongtrace as pt  # noqa: E402


def lobe(model: str, shininess: float, theta_in_deg: float = 45.0) -> tuple[np.ndarray, np.ndarray]:
    """Reflected radiance f_r (N.L) in the plane of incidence, for w_out from -90 to 90 degrees."""
    m = pt.Material(diffuse=0.2, specular=0.8, shininess=shininess, specular_model=model)
    theta_in = np.radians(theta_in_deg)
    w_in = np.array([-np.sin(theta_in), 0.0, np.cos(theta_in)])
    theta = np.radians(np.linspace(-89.5, 89.5, 721))
    w_out = np.stack([np.sin(theta), np.zeros_like(theta), np.cos(theta)], -1)
    f = pt.brdf(m, w_in, w_out)[:, 0]
    return theta, f * w_in[2]


def main(path: str) -> None:
    fig, axes = plt.subplots(1, 2, subplot_kw={"projection": "polar"}, figsize=(9, 4.2))
    for ax, ns in zip(axes, (8.0, 64.0)):
        for model, style in (("blinn", "-"), ("phong", "--")):
            theta, value = lobe(model, ns)
            ax.plot(theta, value, style, label=f"{model}")
        ax.annotate("", xy=(0, 0), xytext=(np.radians(-45), 0.9), arrowprops={"arrowstyle": "->", "color": "gray"})
        ax.set_theta_zero_location("N")
        ax.set_theta_direction(-1)
        ax.set_thetamin(-90)
        ax.set_thetamax(90)
        ax.set_title(f"shininess {ns:g}: kd 0.2, ks 0.8, light from -45 deg (arrow)", fontsize=10)
        ax.legend(loc="lower left", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "brdf_lobes.png")
