"""The viewer's server (aiohttp): the page, ``GET /render``, ``GET /scene.json`` and the
socket ``/ws`` that the page renders through, all behind a random token.

Routes (each needs ``?token=...``, else 403):

- ``/`` the page; ``/viewer.js`` and ``/viewer.css`` its script and style (package data, read
  once at start: no route maps a URL to a file).
- ``/render?eye=x,y,z&target=x,y,z&up=x,y,z&fov=F&width=W&height=H&spp=N&shadows=0|1&max_depth=D``
  (and the other options of :mod:`.options`): the PNG ``frame.save`` writes, with
  ``frame.stats`` as JSON in the ``X-Phongtrace-Stats`` header.
- ``/scene.json?...`` the same options: the current view as a scene file.
- ``/ws`` the socket. The server first sends ``{"type": "hello", ...}`` (lights, outputs and
  the settings' choices); the page sends ``{"type": "view", "id": n, "moving": bool,
  "preview": scale, "params": {...options}}``; each rendered step comes back as a text message
  ``{"type": "frame", "id", "spp", "moving", "final", "stats", "explain", ...}`` followed by a binary one,
  the image (``final``: the last step of a still view). Bad messages get ``{"type": "error",
  "id", "message"}`` and the socket stays open.

Renders run one at a time on one thread (the renderer uses every core; the scene's lights and
materials are set per request there); the event loop only parses, sends and stops renders.
"""

from __future__ import annotations

import asyncio
import json
import secrets
import sys
import threading
from concurrent.futures import ThreadPoolExecutor
from contextlib import suppress
from importlib import resources

from aiohttp import WSMsgType, web

from .latest import Latest, Superseded
from .options import OptionError
from .session import ViewScene, encode_for_page, preview, refinement

#: The largest socket message accepted (a view message is about 600 bytes).
MAX_MESSAGE = 64 * 1024
#: The preview sizes a moving camera may ask for, as a fraction of the chosen resolution.
PREVIEW_RANGE = (0.1, 1.0)
_STATIC = {"viewer.js": "application/javascript", "viewer.css": "text/css"}


def _static(name: str) -> str:
    return (resources.files("phongtrace.viewer") / "static" / name).read_text(encoding="utf-8")


class Viewer:
    """A viewer of one scene on ``host:port`` (port 0 picks a free one). :meth:`start` serves
    from a thread of its own and returns once :attr:`url` is known; :meth:`close` stops it."""

    def __init__(self, scene: ViewScene, host: str = "127.0.0.1", port: int = 0) -> None:
        self.scene = scene
        self.host = host
        self.port = port
        self.token = secrets.token_urlsafe(24)
        #: Renders stopped in flight (superseded on a socket, or their HTTP client gone).
        self.cancelled = 0
        self._files = {name: _static(name) for name in ("index.html", *_STATIC)}
        self._render_thread = ThreadPoolExecutor(max_workers=1, thread_name_prefix="phongtrace-view")
        self._encode_thread = ThreadPoolExecutor(max_workers=1, thread_name_prefix="phongtrace-view-encode")
        self._flights: set[threading.Event] = set()
        self._loop: asyncio.AbstractEventLoop | None = None
        self._runner: web.AppRunner | None = None
        self._thread: threading.Thread | None = None

    @property
    def url(self) -> str:
        """The page's address with the token."""
        host = f"[{self.host}]" if ":" in self.host else self.host
        return f"http://{host}:{self.port}/?token={self.token}"

    # -- life cycle --

    def start(self) -> Viewer:
        """Serves from a daemon thread; returns when the socket is bound (raises OSError if it cannot be)."""
        started = threading.Event()
        failure: list[BaseException] = []

        def run() -> None:
            loop = asyncio.new_event_loop()
            self._loop = loop
            try:
                loop.run_until_complete(self._open())
            except OSError as exc:
                failure.append(exc)
                started.set()
                return
            started.set()
            loop.run_forever()
            loop.run_until_complete(self._runner.cleanup())
            loop.close()

        self._thread = threading.Thread(target=run, name="phongtrace-view-server", daemon=True)
        self._thread.start()
        started.wait()
        if failure:
            raise failure[0]
        return self

    def close(self) -> None:
        """Stops the renders in flight and the server; returns when both have."""
        for flight in list(self._flights):
            flight.set()
        if self._loop is not None and self._thread is not None and self._thread.is_alive():
            self._loop.call_soon_threadsafe(self._loop.stop)
            self._thread.join()
        self._render_thread.shutdown(wait=True, cancel_futures=True)
        self._encode_thread.shutdown(wait=True, cancel_futures=True)

    async def _open(self) -> None:
        app = web.Application(middlewares=[self._check_token], client_max_size=MAX_MESSAGE)
        app.router.add_get("/", self._page)
        for name in _STATIC:
            app.router.add_get(f"/{name}", self._asset)
        app.router.add_get("/render", self._render_png)
        app.router.add_get("/scene.json", self._scene_file)
        app.router.add_get("/ws", self._socket)
        # handler_cancellation: a client that disconnects cancels its handler, which stops its render.
        self._runner = web.AppRunner(app, handler_cancellation=True, access_log=None)
        await self._runner.setup()
        site = web.TCPSite(self._runner, self.host, self.port)
        await site.start()
        self.port = site._server.sockets[0].getsockname()[1]

    # -- HTTP --

    @web.middleware
    async def _check_token(self, request: web.Request, handler):
        if not secrets.compare_digest(request.query.get("token", ""), self.token):
            return web.Response(status=403, text="403: this viewer needs the token of its URL (printed when it "
                                                 "started): ?token=...\n")
        return await handler(request)

    async def _page(self, request: web.Request) -> web.Response:
        html = self._files["index.html"].replace("__TOKEN__", self.token)
        return web.Response(text=html, content_type="text/html", headers={"Cache-Control": "no-store"})

    async def _asset(self, request: web.Request) -> web.Response:
        name = request.path.lstrip("/")
        return web.Response(text=self._files[name], content_type=_STATIC[name])

    def _query(self, request: web.Request):
        values = {}
        for key in request.query:
            got = request.query.getall(key)
            if len(got) > 1:
                raise OptionError(f"option {key[:40]!r} is given {len(got)} times")
            values[key] = got[0]
        return self.scene.parse(values)

    async def _on_render_thread(self, work, *args):
        """``work(*args, flight)`` on the render thread; a cancelled caller (a client gone) stops it."""
        flight = threading.Event()
        self._flights.add(flight)
        try:
            return await asyncio.get_running_loop().run_in_executor(self._render_thread, work, *args, flight)
        except asyncio.CancelledError:
            flight.set()
            self.cancelled += 1
            raise
        finally:
            self._flights.discard(flight)

    async def _render_png(self, request: web.Request) -> web.Response:
        try:
            png, stats = await self._on_render_thread(self.scene.png, self._query(request))
        except OptionError as exc:
            return web.Response(status=400, text=f"400: {exc}\n")
        except Superseded:  # the viewer is closing
            return web.Response(status=503, text="503: the viewer is stopping\n")
        return web.Response(body=png, content_type="image/png",
                            headers={"X-Phongtrace-Stats": json.dumps(stats), "Cache-Control": "no-store"})

    async def _scene_file(self, request: web.Request) -> web.Response:
        try:
            text = await self._on_render_thread(lambda r, _flight: self.scene.scene_file(r), self._query(request))
        except OptionError as exc:
            return web.Response(status=400, text=f"400: {exc}\n")
        return web.Response(text=text, content_type="application/json",
                            headers={"Content-Disposition": 'attachment; filename="view.json"'})

    # -- the socket --

    async def _socket(self, request: web.Request) -> web.WebSocketResponse:
        ws = web.WebSocketResponse(max_msg_size=MAX_MESSAGE)
        await ws.prepare(request)
        latest: Latest = Latest()
        await ws.send_json(self.scene.describe())
        frames = asyncio.create_task(self._frames(ws, latest))
        try:
            async for message in ws:
                if message.type == WSMsgType.TEXT:
                    await self._receive(ws, latest, message.data)
                elif message.type == WSMsgType.BINARY:
                    await ws.send_json({"type": "error", "id": None, "message": "messages must be JSON text"})
        finally:
            latest.stop()
            frames.cancel()
            with suppress(asyncio.CancelledError):
                await frames
        return ws

    async def _receive(self, ws: web.WebSocketResponse, latest: Latest, data: str) -> None:
        """Parses one view message into the newest request, or answers an error."""
        ident = None
        try:
            try:
                message = json.loads(data)
            except ValueError as exc:
                raise OptionError(f"message is not JSON: {exc}") from None
            if not isinstance(message, dict) or message.get("type") != "view":
                raise OptionError('a message must be a JSON object {"type": "view", "id", "moving", "preview", '
                                  '"params"}')
            unknown = sorted(set(message) - {"type", "id", "moving", "preview", "params"})
            if unknown:
                raise OptionError(f"unknown message key {unknown[0][:40]!r}")
            ident = message.get("id")
            if not isinstance(ident, int) or isinstance(ident, bool):
                ident = None
                raise OptionError("id must be an integer")
            moving = message.get("moving", False)
            scale = message.get("preview", 0.5)
            if not isinstance(moving, bool):
                raise OptionError(f"moving must be true or false, got {str(moving)[:40]}")
            if isinstance(scale, bool) or not isinstance(scale, (int, float)) or \
                    not PREVIEW_RANGE[0] <= scale <= PREVIEW_RANGE[1]:
                raise OptionError(f"preview must be a number in [{PREVIEW_RANGE[0]}, {PREVIEW_RANGE[1]}], "
                                  f"got {str(scale)[:40]}")
            params = message.get("params")
            if not isinstance(params, dict):
                raise OptionError("params must be a JSON object of view options")
            view = self.scene.parse(params)
        except OptionError as exc:
            await ws.send_json({"type": "error", "id": ident, "message": str(exc)})
            return
        latest.put((ident, moving, [preview(view, scale)] if moving else refinement(view)), preview=moving)

    async def _frames(self, ws: web.WebSocketResponse, latest: Latest) -> None:
        """Renders the newest request's steps and sends each, until a newer request comes. A
        step's image is encoded and sent while the next step (or request) renders."""
        sending: asyncio.Task | None = None
        try:
            while True:
                (ident, moving, steps), flight = await latest.take()
                for n, step in enumerate(steps):
                    self._flights.add(flight)
                    try:
                        drawn = await asyncio.get_running_loop().run_in_executor(
                            self._render_thread, self.scene.draw, step, flight)
                    except Superseded:
                        latest.cancelled += 1
                        self.cancelled += 1
                        break
                    except asyncio.CancelledError:  # the client has gone: its render is told to stop
                        flight.set()
                        self.cancelled += 1
                        raise
                    except (OptionError, RuntimeError) as exc:  # RuntimeError: the core's internal fault
                        if isinstance(exc, RuntimeError):
                            print(f"phongtrace view: internal error: {exc}", file=sys.stderr)
                        await ws.send_json({"type": "error", "id": ident, "message": str(exc)})
                        break
                    finally:
                        self._flights.discard(flight)
                    if sending is not None:
                        await sending  # frames go out in order, at most one behind the renders
                    header = {"type": "frame", "id": ident, "spp": step.spp, "width": step.width,
                              "height": step.height, "output": step.output, "mime": f"image/{step.format}",
                              "moving": moving, "final": not moving and n == len(steps) - 1, "stats": drawn.stats,
                              "explain": drawn.explain, "replaced": latest.replaced, "cancelled": latest.cancelled}
                    sending = asyncio.create_task(self._send(ws, drawn, header))
                    if latest.waiting:
                        break
        except ConnectionResetError:  # the client went away between two messages
            return
        finally:
            if sending is not None:
                sending.cancel()

    async def _send(self, ws: web.WebSocketResponse, drawn, header: dict) -> None:
        image, header["encode_ms"] = await asyncio.get_running_loop().run_in_executor(
            self._encode_thread, encode_for_page, drawn)
        await ws.send_json(header)
        await ws.send_bytes(image)
