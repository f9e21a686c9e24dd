"""The viewer's server without a browser: GET /render against pt.render + save, the token, hostile
queries and socket messages, newest-request-only, renders stopped when superseded or abandoned,
the scene file of a view, the command, and the pixels the page is sent."""

from __future__ import annotations

import asyncio
import dataclasses
import inspect
import io
import json
import signal
import subprocess
import sys
import threading
import time
from urllib.parse import urlencode

import numpy as np
import pytest
from aiohttp import ClientSession, ClientTimeout, WSMsgType
from PIL import Image

import phongtrace as pt
from conftest import ROOT
from phongtrace.viewer import image, options, session
from phongtrace.viewer.latest import Latest
from phongtrace.viewer.server import Viewer

EYE, TARGET = (2.3, 1.1, -2.6), (0.0, 0.0, 0.1)
VIEW = {"eye": "2.3,1.1,-2.6", "target": "0,0,0.1", "up": "0,1,0", "fov": "35", "width": "160", "height": "90"}


@pytest.fixture(scope="module")
def viewer():
    scene, camera = pt.default_scene(160, 90)
    running = Viewer(session.ViewScene(scene, camera)).start()
    yield running
    running.close()


def base(viewer: Viewer) -> str:
    return f"http://127.0.0.1:{viewer.port}"


def get(viewer: Viewer, path: str, query: dict | None = None, token: bool = True) -> tuple[int, dict, bytes]:
    """Status, headers and body of one GET (a fresh client each time, as a browser tab would be)."""
    query = dict(query or {})
    if token:
        query["token"] = viewer.token

    async def fetch():
        async with ClientSession() as client:
            async with client.get(f"{base(viewer)}{path}?{urlencode(query)}") as response:
                return response.status, dict(response.headers), await response.read()

    return asyncio.run(fetch())


def shadows_scene(on: bool) -> tuple[pt.Scene, pt.Camera]:
    scene, camera = pt.default_scene(160, 90)
    scene.lights = [dataclasses.replace(light, cast_shadows=on) if hasattr(light, "cast_shadows") else light
                    for light in scene.lights]
    return scene, camera


@pytest.mark.parametrize("shadows", [0, 1])
def test_render_png_is_render_and_save_byte_for_byte(viewer, tmp_path, shadows):
    query = {**VIEW, "width": "320", "height": "180", "spp": "4", "shadows": str(shadows), "max_depth": "2"}
    status, headers, body = get(viewer, "/render", query)
    assert status == 200 and headers["Content-Type"] == "image/png"
    scene, _ = shadows_scene(bool(shadows))
    camera = pt.Camera(EYE, TARGET, (0, 1, 0), 35, 320, 180)
    frame = pt.render(scene, camera, spp=4, max_depth=2)
    frame.save(tmp_path / "expected.png")
    assert body == (tmp_path / "expected.png").read_bytes()
    stats = json.loads(headers["X-Phongtrace-Stats"])
    for key in ("rays", "camera_rays", "shadow_rays", "reflection_rays", "samples", "effects"):
        assert stats[key] == frame.stats[key], key
    assert (stats["shadow_rays"] > 0) == bool(shadows)


def test_every_route_needs_the_token(viewer):
    for path in ("/", "/viewer.js", "/viewer.css", "/render", "/scene.json", "/ws", "/nothing"):
        assert get(viewer, path, VIEW, token=False)[0] == 403, path
        assert get(viewer, path, {**VIEW, "token": "wrong"}, token=False)[0] == 403, path
    status, _, body = get(viewer, "/")
    assert status == 200 and viewer.token.encode() in body and b"viewer.js" in body


def test_no_url_reads_a_file(viewer):
    for path in ("/../../../etc/passwd", "/static/viewer.js", "/index.html", "/%2e%2e/%2e%2e/etc/passwd",
                 "/data/spot.obj"):
        status, _, body = get(viewer, path)
        assert status == 404 and b"root:" not in body, path
    assert get(viewer, "/viewer.js")[0] == 200


BAD_QUERIES = [
    ({"eye": "nan,1,1"}, "eye[0] must be finite"),
    ({"eye": "1,1"}, "eye must be three numbers"),
    ({"eye": "1e300,0,0"}, "eye must be within"),
    ({"target": "a,b,c"}, "target[0] must be a number"),
    ({"fov": "inf"}, "fov must be finite"),
    ({"fov": "180"}, "fov must be in (0, 180)"),
    ({"width": "5000"}, "width must be in [1, 4096]"),
    ({"width": "4096", "height": "4096"}, "at most 8294400 pixels"),
    ({"width": "0"}, "width must be in [1, 4096]"),
    ({"width": "12.5"}, "width must be a whole number"),
    ({"spp": "100000"}, "spp must be in [1, 1024]"),
    ({"spp": "-1"}, "spp must be in [1, 1024]"),
    ({"max_depth": "99"}, "max_depth must be in [0, 16]"),
    ({"shadows": "2"}, "shadows must be 0 or 1"),
    ({"shadows": "1,0"}, "one 0/1 per light (4 lights)"),
    ({"shadows": "1,1,1,1"}, "light 0 is ambient"),
    ({"sampler": "sobol"}, "sampler must be one of"),
    ({"precision": "f16"}, "precision must be one of"),
    ({"layout": "grid"}, "layout must be one of"),
    ({"bvh": "best"}, "bvh must be one of"),
    ({"output": "light:4"}, "output must be one of"),
    ({"output": "../../etc/passwd"}, "output must be one of"),
    ({"filter": "cubic"}, "filter must be one of"),
    ({"colour": "1"}, "unknown option 'colour'"),
    ({"target": "2.3,1.1,-2.6"}, "target must differ from eye"),
    ({"up": "-2.3,-1.1,2.7"}, "up must not be parallel"),
    ({"tolerance": "0.01"}, "tolerance needs a sample budget spp >= 2"),  # pt.render's own message
    ({"precision": "f64", "light_cutoff": "0.01"}, "light_cutoff applies to precision"),
    ({"light_cutoff": "-1"}, "light_cutoff must be a finite number >= 0"),
]


@pytest.mark.parametrize(("change", "message"), BAD_QUERIES)
def test_a_bad_query_gets_a_message(viewer, change, message):
    status, _, body = get(viewer, "/render", {**VIEW, **change})
    assert status == 400 and message in body.decode(), body.decode()


def test_bad_queries_leave_the_server_serving(viewer):
    for query in ({"eye": "1,2"}, {}, {**VIEW, "width": "\x00"}, {**VIEW, "eye": "0x1p3,0,0"}):
        assert get(viewer, "/render", query)[0] == 400
    repeated = f"{base(viewer)}/render?{urlencode(VIEW)}&spp=1&spp=2&token={viewer.token}"

    async def twice():
        async with ClientSession() as client, client.get(repeated) as response:
            return response.status, await response.text()

    status, text = asyncio.run(twice())
    assert status == 400 and "'spp' is given 2 times" in text
    # A camera far out (the scene is a dot or nothing) renders, then the server goes on.
    far = {**VIEW, "eye": "1e14,1e14,-1e14", "target": "0,0,0"}
    assert get(viewer, "/render", far)[0] == 200
    assert get(viewer, "/render", VIEW)[0] == 200


# --- the socket ---


async def _socket(viewer: Viewer):
    client = ClientSession()
    ws = await client.ws_connect(f"{base(viewer)}/ws?token={viewer.token}")
    hello = await ws.receive_json()
    assert hello["type"] == "hello"
    return client, ws, hello


def view_message(ident: int, moving: bool = False, preview: float = 0.5, **params) -> str:
    values = {"eye": list(EYE), "target": list(TARGET), "fov": 35, "width": 160, "height": 90, **params}
    return json.dumps({"type": "view", "id": ident, "moving": moving, "preview": preview, "params": values})


async def _frames(ws, until, timeout: float = 30.0) -> list[dict]:
    """Frame headers (each followed by its image) and errors, until ``until(message)`` holds."""
    got = []
    deadline = time.monotonic() + timeout
    while True:
        message = await asyncio.wait_for(ws.receive(), deadline - time.monotonic())
        assert message.type == WSMsgType.TEXT, message
        header = json.loads(message.data)
        if header["type"] == "frame":
            picture = await asyncio.wait_for(ws.receive(), deadline - time.monotonic())
            assert picture.type == WSMsgType.BINARY
            header["bytes"] = len(picture.data)
        got.append(header)
        if until(header):
            return got


def test_the_socket_says_hello_and_refines(viewer):
    async def run():
        client, ws, hello = await _socket(viewer)
        assert [light["kind"] for light in hello["lights"]] == ["ambient", "directional", "point", "spot"]
        assert hello["filters"] == ["nearest", "bilinear", "trilinear"] and hello["camera"]["fov"] == 35
        await ws.send_str(view_message(1, spp=16))
        frames = await _frames(ws, lambda m: m.get("final"))
        await client.close()
        return frames

    frames = asyncio.run(run())
    assert [(f["id"], f["spp"], f["final"]) for f in frames] == [(1, 1, False), (1, 4, False), (1, 16, True)]
    assert frames[-1]["stats"]["samples"] == 16 * 160 * 90 and frames[-1]["mime"] == "image/png"
    assert ["shadows", True, "1 of 3 lights cast shadows"] in frames[-1]["explain"]


BAD_MESSAGES = [
    ("not json", "message is not JSON"),
    ("[1, 2]", "a message must be a JSON object"),
    ('{"type": "render"}', "a message must be a JSON object"),
    ('{"type": "view", "id": 1, "params": {}, "colour": 1}', "unknown message key 'colour'"),
    ('{"type": "view", "id": "1", "params": {}}', "id must be an integer"),
    ('{"type": "view", "id": 1}', "params must be a JSON object"),
    ('{"type": "view", "id": 1, "params": {}}', "missing option 'eye'"),
    ('{"type": "view", "id": 1, "moving": "yes", "params": {}}', "moving must be true or false"),
    ('{"type": "view", "id": 1, "preview": 5, "params": {}}', "preview must be a number in"),
    (view_message(1, eye=[float("nan"), 0, 0]), "eye[0] must be finite"),
    (view_message(1, eye=[1e308, 0, 0]), "eye must be within"),
    (view_message(1, width=4000, height=4000), "at most 8294400 pixels"),
    (view_message(1, shadows=[True]), "one 0/1 per light"),
    (view_message(1, bogus=True), "unknown option 'bogus'"),
    (view_message(1, spp=2, tolerance=-1), "tolerance must be >= 0"),
]


def test_bad_socket_messages_get_errors_and_the_socket_goes_on(viewer):
    async def run():
        client, ws, _ = await _socket(viewer)
        answers = []
        for text, _ in BAD_MESSAGES:
            await ws.send_str(text)
            answers.append(await ws.receive_json(timeout=10))
        await ws.send_bytes(b"\x00\x01")
        answers.append(await ws.receive_json(timeout=10))
        await ws.send_str(view_message(7))
        frames = await _frames(ws, lambda m: m.get("final"))
        await client.close()
        return answers, frames

    answers, frames = asyncio.run(run())
    for (text, message), answer in zip(BAD_MESSAGES, answers):
        assert answer["type"] == "error" and message in answer["message"], (text, answer)
    assert answers[-1]["message"] == "messages must be JSON text"
    assert frames[-1]["id"] == 7 and frames[-1]["type"] == "frame"


def test_200_camera_events_in_a_second_render_the_newest(viewer):
    async def run():
        client, ws, _ = await _socket(viewer)
        start = time.monotonic()
        for i in range(1, 201):
            angle = i / 200 * np.pi
            eye = [3.5 * np.sin(angle), 1.1, -3.5 * np.cos(angle)]
            # Full-size previews at 640x360 take about 50 ms: several events come during each.
            await ws.send_str(view_message(i, moving=i < 200, preview=1.0, eye=eye, spp=4, width=640, height=360))
            await asyncio.sleep(max(0.0, start + i / 200 - time.monotonic()))
        sent_s = time.monotonic() - start
        frames = await _frames(ws, lambda m: m.get("id") == 200 and m.get("final"))
        await client.close()
        return sent_s, frames

    sent_s, frames = asyncio.run(run())
    assert sent_s < 1.5
    ids = [f["id"] for f in frames]
    assert all(f["type"] == "frame" for f in frames) and ids == sorted(ids)
    # No queue of stale frames: far fewer renders than events, and the last is the newest event's.
    assert len(set(ids)) < 100, len(set(ids))
    assert frames[-1]["replaced"] + frames[-1]["cancelled"] >= 200 - len(set(ids)) - 1
    assert [(f["spp"], f["final"]) for f in frames if f["id"] == 200] == [(1, False), (4, True)]


def test_a_newer_request_stops_the_render_in_flight(viewer):
    async def run():
        client, ws, _ = await _socket(viewer)
        # Steps 1, 4, 16, 64 at 1280x720: the spp-16 step takes about a second on 2 cores.
        await ws.send_str(view_message(1, spp=64, width=1280, height=720))
        first = await _frames(ws, lambda m: m.get("spp") == 4)
        await asyncio.sleep(0.1)  # the spp-16 render is under way
        asked = time.monotonic()
        await ws.send_str(view_message(2, spp=16))
        frames = await _frames(ws, lambda m: m.get("final"))
        await client.close()
        return first, frames, time.monotonic() - asked

    first, frames, waited = asyncio.run(run())
    assert [f["id"] for f in first] == [1, 1]
    assert [f["id"] for f in frames] == [2, 2, 2] and frames[-1]["cancelled"] == 1
    assert waited < 3.0, waited


def test_a_client_gone_mid_render_stops_its_render(viewer):
    before = viewer.cancelled

    async def socket_gone():
        client, ws, _ = await _socket(viewer)
        await ws.send_str(view_message(1, spp=256, width=1920, height=1080))
        await _frames(ws, lambda m: m.get("spp") == 1)
        await client.close()  # mid-render of the spp-4 step

    async def http_gone():
        query = {**VIEW, "width": "1920", "height": "1080", "spp": "256", "token": viewer.token}
        async with ClientSession(timeout=ClientTimeout(total=0.5)) as client:
            with pytest.raises(asyncio.TimeoutError):
                await client.get(f"{base(viewer)}/render?{urlencode(query)}")

    asyncio.run(socket_gone())
    asyncio.run(http_gone())
    deadline = time.monotonic() + 10
    while viewer.cancelled < before + 2 and time.monotonic() < deadline:
        time.sleep(0.05)
    assert viewer.cancelled == before + 2
    started = time.monotonic()
    assert get(viewer, "/render", VIEW)[0] == 200  # the render thread is free again at once
    assert time.monotonic() - started < 3.0


def test_the_scene_file_of_a_view_renders_the_view(viewer, tmp_path):
    query = {**VIEW, "spp": "2", "shadows": "0,1,1,0", "filter": "nearest", "bvh": "medium"}
    status, headers, body = get(viewer, "/scene.json", query)
    assert status == 200 and "attachment" in headers["Content-Disposition"]
    elsewhere = tmp_path / "downloads" / "view.json"
    elsewhere.parent.mkdir()
    elsewhere.write_bytes(body)
    loaded = pt.load_scene(elsewhere)
    assert loaded.spp == 2 and loaded.scene.bvh == "medium"
    assert [getattr(light, "cast_shadows", False) for light in loaded.scene.lights] == [False, True, True, False]
    assert loaded.scene.instances[0][1].diffuse.filter == "nearest"
    status, _, png = get(viewer, "/render", query)
    loaded.render().save(tmp_path / "loaded.png")
    assert png == (tmp_path / "loaded.png").read_bytes()


# --- the parts ---


def test_latest_keeps_only_the_newest_and_stops_the_one_in_flight():
    async def run():
        latest: Latest = Latest()
        latest.put("a")
        first, flight_a = await latest.take()
        latest.put("b")
        latest.put("c")
        newest, flight_c = await latest.take()
        return first, flight_a.is_set(), newest, flight_c.is_set(), latest.replaced, latest.waiting

    assert asyncio.run(run()) == ("a", True, "c", False, 1, False)


def test_a_preview_in_flight_finishes_unless_a_still_view_comes():
    async def run():
        latest: Latest = Latest()
        latest.put("moving 1", preview=True)
        _, flight = await latest.take()
        latest.put("moving 2", preview=True)
        kept = not flight.is_set()
        latest.put("still", preview=False)
        return kept, flight.is_set(), await latest.take()

    kept, stopped, (newest, _) = asyncio.run(run())
    assert kept and stopped and newest == "still"


def test_refinement_and_preview_steps():
    request = options.parse({"eye": "0,0,5", "target": "0,0,0", "fov": 40, "width": 640, "height": 360, "spp": 64,
                             "tolerance": 0.01}, (False,))
    steps = session.refinement(request)
    assert [(s.spp, s.tolerance) for s in steps] == [(1, None), (4, None), (16, None), (64, 0.01)]
    small = session.preview(request, 0.25)
    assert (small.width, small.height, small.spp, small.tolerance, small.format) == (160, 90, 1, None, "jpeg")


def test_srgb8_is_to_srgb8():
    rng = np.random.default_rng(3)
    values = [rng.uniform(-0.5, 1.5, 300_000), rng.uniform(0, 0.01, 100_000), [np.nan, -np.nan, np.inf, -np.inf,
              0.0, -0.0, 1.0, 1e-45, 0.0031308, 0.04045, np.nextafter(1, 0)]]
    # Every pattern within 64 of each step of the table, where a wrong bisection would show.
    first, step = image._table()
    steps = step[step <= image._ONE].astype(np.int64)
    near = (steps[:, None] + np.arange(-64, 65)).reshape(-1)
    values.append(np.clip(near, 0, image._ONE).astype(np.uint32).view(np.float32))
    x = np.concatenate([np.asarray(v, dtype=np.float32) for v in values])
    x = x[: len(x) // 3 * 3].reshape(-1, 1, 3)
    frame = pt.Frame({"stats": {}, "color": x})
    assert np.array_equal(image.srgb8(x), frame.to_srgb8())
    assert np.array_equal(image.srgb8_numpy(x), frame.to_srgb8())
    assert len(steps) == 255
    # The core's lookup on an image's shape and on a strided view (copied first).
    picture = x[: 360 * 400].reshape(360, 400, 3)
    assert np.array_equal(image.srgb8(picture), pt.Frame({"stats": {}, "color": picture}).to_srgb8())
    assert np.array_equal(image.srgb8(picture[::2, ::3]), image.srgb8_numpy(picture[::2, ::3]))


def test_the_cores_table_lookup_refuses_a_short_table():
    first, step = image._table()
    with pytest.raises(ValueError, match="first"):
        pt._core.codes_by_table(np.zeros((1, 1, 3), np.float32), first[:100], step[:100], image._SHIFT)


def test_every_output_is_shown():
    scene, camera = pt.default_scene(64, 36)
    shown_scene = session.ViewScene(scene, camera)
    names = [*pt.OUTPUTS, *(f"light:{i}" for i in range(len(scene.lights)))]
    for name in names:
        request = shown_scene.parse({"eye": list(EYE), "target": list(TARGET), "fov": 35, "width": 64,
                                     "height": 36, "output": name})
        image, _ = session.encode_for_page(shown_scene.draw(request, threading.Event()))
        assert Image.open(io.BytesIO(image)).size == (64, 36), name


def test_view_has_the_issues_signature():
    parameters = inspect.signature(pt.view).parameters
    assert list(parameters)[:2] == ["scene", "camera"] and parameters["camera"].default is None
    assert (parameters["host"].default, parameters["port"].default, parameters["no_browser"].default) == \
        ("127.0.0.1", 0, False)


def test_the_command_prints_the_url_first_and_stops_on_ctrl_c():
    # The installed package, as a user runs it (the source tree has no built core after `pip install .`).
    process = subprocess.Popen([sys.executable, "-m", "phongtrace", "view", str(ROOT / "examples" / "boxes.json"),
                                "--no-browser", "--port", "0"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                               text=True)
    try:
        url = process.stdout.readline().strip()
        assert url.startswith("http://127.0.0.1:") and "/?token=" in url

        async def page():
            async with ClientSession() as client:
                async with client.get(url) as ok, client.get(url.split("?")[0]) as refused:
                    return ok.status, refused.status

        assert asyncio.run(page()) == (200, 403)
        process.send_signal(signal.SIGINT)
        assert process.wait(timeout=20) == 0
        err = process.stderr.read()
        assert "Traceback" not in err and "stopped" in err
    finally:
        process.kill()
        process.wait()
