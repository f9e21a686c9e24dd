"""Plots the lobe of every shading model with ``pt.brdf`` (README figure): Blinn and Phong at two
shininess values, GGX at two roughnesses, and the diffuse models (Lambert, Oren-Nayar, Gooch).

    python docs/brdf_lobes.py docs/brdf_lobes.png

Each curve is the reflected radiance ``f_r (N.L)`` for a light 45 degrees off the normal, in the
plane of incidence, for views from -90 to 90 degrees: what the renderer adds for a unit light.
"""

from __future__ import annotations

import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import phongtrace as pt  # noqa: E402

THETA_IN_DEG = 45.0


def lobe(material: pt.Material, theta_in_deg: float = THETA_IN_DEG) -> tuple[np.ndarray, np.ndarray]:
    """Reflected radiance f_r (N.L) in the plane of incidence, for w_out from -90 to 90 degrees."""
    theta_in = np.radians(theta_in_deg)
    w_in = np.array([-np.sin(theta_in), 0.0, np.cos(theta_in)])
    theta = np.radians(np.linspace(-89.5, 89.5, 721))
    w_out = np.stack([np.sin(theta), np.zeros_like(theta), np.cos(theta)], -1)
    f = pt.brdf(material, w_in, w_out)[:, 0]
    return theta, f * w_in[2]


def panels() -> list[tuple[str, list[tuple[str, str, pt.Material]]]]:
    """Each panel's title and its curves: (label, line style, material)."""
    glossy = {"diffuse": 0.2, "specular": 0.8}
    matte = {"diffuse": 0.8, "specular": 0.0}
    return [
        (f"shininess {ns:g}: kd 0.2, ks 0.8", [
            (model, style, pt.Material(**glossy, shininess=ns, specular_model=model))
            for model, style in (("blinn", "-"), ("phong", "--"))
        ]) for ns in (8.0, 64.0)
    ] + [
        ("ggx: kd 0.2, ks (F0) 0.8", [
            (f"roughness {r:g}", style, pt.Material(**glossy, specular_model="ggx", roughness=r))
            for r, style in ((0.2, "-"), (0.5, "--"))
        ]),
        ("diffuse models: kd 0.8", [
            ("lambert", "-", pt.Material(**matte)),
            ("oren_nayar sigma 0.5", "--", pt.Material(**matte, diffuse_model="oren_nayar", sigma=0.5)),
            ("oren_nayar sigma 1.0", "-.", pt.Material(**matte, diffuse_model="oren_nayar", sigma=1.0)),
            ("gooch (paper's b y alpha beta)", ":", pt.Material(**matte, diffuse_model="gooch")),
        ]),
    ]


def main(path: str) -> None:
    chosen = panels()
    fig, axes = plt.subplots(2, 2, subplot_kw={"projection": "polar"}, figsize=(9, 8.4))
    for ax, (title, curves) in zip(axes.ravel(), chosen):
        for label, style, material in curves:
            theta, value = lobe(material)
            ax.plot(theta, value, style, label=label)
        top = ax.get_ylim()[1]
        ax.annotate("", xy=(0, 0), xytext=(np.radians(-THETA_IN_DEG), 0.9 * top),
                    arrowprops={"arrowstyle": "->", "color": "gray"})
        ax.set_theta_zero_location("N")
        ax.set_theta_direction(-1)
        ax.set_thetamin(-90)
        ax.set_thetamax(90)
        ax.set_title(f"{title}; light from -45 deg (arrow)", fontsize=9)
        ax.legend(loc="lower left", fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=100)


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "brdf_lobes.png")
