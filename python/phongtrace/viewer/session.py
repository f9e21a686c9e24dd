"""The scene a viewer shows, and what one request makes of it: the frame, its image, its
``explain()`` rows and cost, the PNG of ``GET /render``, the scene file of the current view.

Requests change the scene's lights (shadows), materials (texture filter) and BVH preset before
they render, so every method that renders or saves runs on the viewer's one render thread
(``server.Viewer`` owns it): the scene is never changed while another thread renders it.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import tempfile
import threading
import time
from dataclasses import dataclass
from pathlib import Path

from .. import _core
from ..camera import Camera, OrthographicCamera
from ..defaults import frame_camera
from ..frame import Frame, png_bytes
from ..light import AmbientLight
from ..material import TEXTURABLE, Material
from ..render import LAYOUTS, OUTPUTS, PRECISIONS, SAMPLERS, TERMS, _native_args, explain, render
from ..scene import BVH_PRESETS, Scene
from ..scenefile import SceneFile, _dump, save_scene
from ..texture import FILTERS, Texture
from . import options
from .image import encode, false_color
from .latest import Superseded, stop_when
from .options import OptionError, ViewRequest

#: Samples per pixel of the steps of progressive refinement (each a whole render at that budget,
#: so each frame shown is exactly ``pt.render``'s at its spp), up to the request's own spp.
REFINEMENT_SPP = (1, 4, 16, 64, 256)
#: The field of view given to a scene file's orthographic camera, which the look-at page cannot show.
ORTHOGRAPHIC_FOV = 35.0


@dataclass
class Drawn:
    """One rendered step for the page: the frame, its stats and explain() rows."""

    request: ViewRequest
    frame: Frame
    stats: dict
    explain: list


def refinement(request: ViewRequest) -> list[ViewRequest]:
    """The renders that refine a still view: 1, 4, 16... samples per pixel below its spp, then
    the request itself (the steps before it without ``tolerance``, which needs a budget)."""
    steps = [request.with_spp(spp, None) for spp in REFINEMENT_SPP if spp < request.spp]
    return [*steps, request]


def preview(request: ViewRequest, scale: float) -> ViewRequest:
    """The frame shown while the camera moves: ``scale`` of the size, one sample, JPEG."""
    width, height = max(1, round(request.width * scale)), max(1, round(request.height * scale))
    return dataclasses.replace(request.with_spp(1, None), width=width, height=height, format="jpeg")


def encode_for_page(drawn: Drawn) -> tuple[bytes, float]:
    """The image bytes of a drawn step (its output, in its format) and the milliseconds they took.
    Reads only the frame, so it runs off the render thread, beside the next render."""
    t0 = time.perf_counter()
    image = encode(false_color(drawn.frame, drawn.request.output), drawn.request.format)
    return image, 1e3 * (time.perf_counter() - t0)


def _json_safe(value: object) -> object:
    """Stats as JSON the browser parses: non-finite floats become null."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, (list, tuple)):
        return [_json_safe(v) for v in value]
    if isinstance(value, dict):
        return {k: _json_safe(v) for k, v in value.items()}
    return value


def _look_at(camera: Camera, scene: Scene) -> tuple[Camera, str]:
    """A look-at camera for the page (it orbits a target), and a note when the given camera was
    another kind: a K camera keeps its eye and axis, aimed at the point of the axis nearest the
    scene's centre; an orthographic one gets :data:`ORTHOGRAPHIC_FOV`."""
    if camera._intrinsics is None and not isinstance(camera, OrthographicCamera):
        return camera, ""
    lo, hi = scene.bounds()
    eye = [float(c) for c in camera.eye]
    forward = [t - e for t, e in zip(camera.target, eye)]
    norm = math.sqrt(sum(f * f for f in forward)) or 1.0
    forward = [f / norm for f in forward]
    reach = sum(((a + b) / 2 - e) * f for a, b, e, f in zip(lo, hi, eye, forward))
    target = [e + f * max(reach, 1e-3) for e, f in zip(eye, forward)]
    fov = ORTHOGRAPHIC_FOV if isinstance(camera, OrthographicCamera) else camera.fov
    kind = "orthographic" if isinstance(camera, OrthographicCamera) else "K and pose"
    look = Camera(eye, target, camera.up, fov, camera.width, camera.height)
    return look, f"the scene's {kind} camera is shown as a look-at camera with fov {fov:.4g}"


class ViewScene:
    """A scene, its starting camera and render options, and its lights and materials as given
    (the requests' shadows and texture filters are applied to copies of them)."""

    def __init__(self, scene: Scene | SceneFile, camera: Camera | None = None, spp: int = 16) -> None:
        source = scene if isinstance(scene, SceneFile) else None
        if source is not None:
            scene, camera, spp = source.scene, camera or source.camera, max(spp, source.spp)
        if not isinstance(scene, Scene):
            raise TypeError(f"scene must be a phongtrace.Scene or SceneFile, got {type(scene).__name__}")
        if camera is None:
            camera = frame_camera(scene, 640, 360)
        if not isinstance(camera, Camera):
            raise TypeError(f"camera must be a phongtrace.Camera or None, got {type(camera).__name__}")
        self.scene = scene
        self.camera, self.camera_note = _look_at(camera, scene)
        self.spp = min(spp, options.MAX_SPP)
        self.sources = source.sources if source is not None else []
        self.material_names = source.material_names if source is not None else {}
        self.lights = list(scene.lights)
        self.materials = [material for _, material, _ in scene.instances]
        self.bvh = scene.bvh
        #: Which lights can cast shadows (every kind but ambient).
        self.casters = tuple(not isinstance(light, AmbientLight) for light in self.lights)
        self._filtered: dict[tuple[int, str | None], Material] = {}
        self._filter: str | None = None

    def describe(self) -> dict:
        """What the page builds its controls from: the lights, the outputs and every setting's choices."""
        textured = any(m.textured for m in self.materials)
        c = self.camera
        return {
            "type": "hello",
            "scene": repr(self.scene),
            "camera": {"eye": list(c.eye), "target": list(c.target), "up": list(c.up), "fov": c.fov,
                       "width": c.width, "height": c.height},
            "camera_note": self.camera_note,
            "spp": self.spp,
            "lights": [{"kind": light._kind, "cast_shadows": bool(getattr(light, "cast_shadows", False))}
                       for light in self.lights],
            "outputs": list(OUTPUTS),
            "terms": list(TERMS),
            "samplers": list(SAMPLERS),
            "layouts": list(LAYOUTS),
            "precisions": list(PRECISIONS),
            "bvh_presets": list(BVH_PRESETS),
            "bvh": self.bvh,
            "filters": list(FILTERS) if textured else [],
            "mirrors": any(max(m.reflectivity) > 0 for m in self.materials),
            "limits": {"max_pixels": options.MAX_PIXELS, "max_side": options.MAX_SIDE, "max_spp": options.MAX_SPP,
                       "max_depth": _core.MAX_DEPTH},
        }

    def parse(self, values: dict) -> ViewRequest:
        """A request for this scene from query or JSON values, refused now (with ``pt.render``'s
        message) if ``pt.render`` would refuse it, so no step of a refinement renders first."""
        request = options.parse(values, self.casters)
        try:
            _native_args(self.scene, request.camera(), request.spp, (request.output,), request.seed, request.max_depth,
                         None, request.sampler, request.tolerance, request.precision, request.layout,
                         request.light_cutoff)
        except (TypeError, ValueError) as exc:
            raise OptionError(str(exc)) from None
        return request

    # -- on the render thread only --

    def _material(self, index: int, filter: str | None) -> Material:
        material = self.materials[index]
        if filter is None or not material.textured:
            return material
        key = (index, filter)
        if key not in self._filtered:
            changes = {name: getattr(material, name).with_options(filter=filter) for name in TEXTURABLE
                       if isinstance(getattr(material, name), Texture)}
            self._filtered[key] = dataclasses.replace(material, **changes)
        return self._filtered[key]

    def _apply(self, request: ViewRequest) -> None:
        """Sets the scene's lights, materials and BVH preset for ``request``."""
        shadows = request.shadows
        self.scene.lights = self.lights if shadows is None else [
            dataclasses.replace(light, cast_shadows=on) if can else light
            for light, on, can in zip(self.lights, shadows, self.casters)]
        if request.filter != self._filter:
            for i in range(len(self.materials)):
                self.scene.set_material(i, self._material(i, request.filter))
            self._filter = request.filter
        self.scene.bvh = request.bvh or self.bvh

    def render(self, request: ViewRequest, flight: threading.Event) -> Frame:
        """``pt.render`` of the request; raises Superseded once ``flight`` is set, OptionError
        for options ``render`` refuses (its message)."""
        if flight.is_set():
            raise Superseded()
        self._apply(request)
        try:
            return render(self.scene, request.camera(), spp=request.spp, outputs=(request.output,),
                          seed=request.seed, sampler=request.sampler, tolerance=request.tolerance,
                          precision=request.precision, layout=request.layout, max_depth=request.max_depth,
                          progress=stop_when(flight), light_cutoff=request.light_cutoff)
        except (TypeError, ValueError) as exc:
            raise OptionError(str(exc)) from None

    def draw(self, request: ViewRequest, flight: threading.Event) -> Drawn:
        """The request rendered for the page, with its explain() rows and stats."""
        frame = self.render(request, flight)
        try:
            rows = explain(self.scene, request.camera(), request.spp, (request.output,), seed=request.seed,
                           sampler=request.sampler, tolerance=request.tolerance, max_depth=request.max_depth,
                           light_cutoff=request.light_cutoff, frame=frame)
        except (TypeError, ValueError) as exc:  # explain has no f64 path: say why rather than fail the frame
            rows = [("explain", False, str(exc))]
        return Drawn(request, frame, _json_safe(frame.stats), [list(r) for r in rows])

    def png(self, request: ViewRequest, flight: threading.Event) -> tuple[bytes, dict]:
        """``GET /render``: the PNG ``frame.save`` writes for the colour (the false-colour image
        for another ``output``), and the frame's stats."""
        frame = self.render(request, flight)
        pixels = png_bytes(frame) if request.output == "color" else encode(false_color(frame, request.output), "png")
        return pixels, _json_safe(frame.stats)

    def scene_file(self, request: ViewRequest) -> str:
        """The scene file of the current view: the scene with the request's shadows, texture
        filter and BVH preset, its camera, spp and seed. Model and texture files are referred to
        by absolute paths, so the file works wherever it is downloaded to."""
        self._apply(request)
        with tempfile.TemporaryDirectory() as folder:
            path = Path(folder).resolve() / "view.json"
            try:
                save_scene(path, self.scene, request.camera(), spp=request.spp, seed=request.seed,
                           sources=self.sources, material_names=self.material_names)
            except (TypeError, ValueError) as exc:
                raise OptionError(str(exc).replace(f"{path}: ", "")) from None
            doc = json.loads(path.read_text(encoding="utf-8"))
        absolute = lambda rel: os.path.normpath(os.path.join(path.parent, rel))  # noqa: E731
        for mesh in doc["meshes"].values():
            if "obj" in mesh:
                mesh["obj"] = absolute(mesh["obj"])
        for material in doc["materials"].values():
            for value in material.values():
                if isinstance(value, dict) and "texture" in value:
                    value["texture"] = absolute(value["texture"])
        return _dump(doc) + "\n"
