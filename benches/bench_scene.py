"""The peers' benchmark scene (``../shared/peers/scene_bench.json``) as a phongtrace scene."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

import phongtrace as pt

PEERS_DIR = Path(os.environ.get("PHONGTRACE_PEERS_DIR", Path(__file__).resolve().parents[2] / "shared" / "peers"))
GENERATED = Path(os.environ.get("PEERS", "/tmp/peers")) / "scenes"


def load_bench(variant: str = "bunny", path: Path | None = None) -> tuple[pt.Scene, pt.Camera, dict]:
    """The scene, camera and raw spec of one variant (``bunny``, ``knot_1m``, ``knot_4m``)."""
    path = path or PEERS_DIR / "scene_bench.json"
    spec = json.loads(Path(path).read_text())
    mesh_spec = dict(spec["mesh"])
    if variant != mesh_spec["name"]:
        mesh_spec.update(spec["variants"][variant])
    if mesh_spec.get("generated"):
        npz = GENERATED / (Path(mesh_spec["file"]).stem + ".npz")
        data = np.load(npz)
        meshes = [(pt.Mesh(data["V"], data["F"], data["N"]), None)]
    else:
        meshes = pt.load_obj(Path(path).parent / mesh_spec["file"])
    m = spec["material"]
    material = pt.Material(emissive=m["ke"], ambient=m["ka"], diffuse=m["kd"], specular=m["ks"], shininess=m["ns"])
    scene = pt.Scene()
    scene.background = spec["background"]
    for mesh, _ in meshes:
        scene.add_mesh(mesh, material, transform=np.array(mesh_spec["transform"]))
    scene.add_light(pt.AmbientLight(spec["ambient"]))
    for light in spec["lights"]:
        if light["type"] == "directional":
            scene.add_light(pt.DirectionalLight(light["direction"], light["intensity"]))
        elif light["type"] == "point":
            scene.add_light(pt.PointLight(light["position"], light["intensity"], light["attenuation"]))
        else:
            scene.add_light(pt.SpotLight(light["position"], light["direction"], light["intensity"],
                                         cutoff=light["cutoff_deg"], exponent=light["exponent"],
                                         attenuation=light["attenuation"]))
    c = spec["camera"]
    camera = pt.Camera(eye=c["eye"], target=c["look_at"], up=c["up"], fov=c["vfov_deg"], width=c["width"],
                       height=c["height"])
    return scene, camera, spec
