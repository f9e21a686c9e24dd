"""``pt.view`` and ``phongtrace view``: an interactive viewer in the browser, served from the
machine that renders (so it works on a laptop, a remote box over an SSH tunnel, a notebook).

The page orbits, pans and zooms the camera; while it moves it renders at a preview size, and when
it stops it refines (1, 4, 16... samples per pixel, shown as they arrive). It has a control for
every effect and accuracy setting ``pt.render`` takes, shows ``pt.explain`` and each frame's
cost, and saves the PNG and the view as a scene file. Needs the ``viewer`` extra (aiohttp).

Layout: :mod:`.options` reads and checks a request, :mod:`.latest` keeps only the newest one,
:mod:`.session` renders it against the scene, :mod:`.image` makes its pixels, :mod:`.server`
serves the page in ``static/``.
"""

from __future__ import annotations

import sys
import threading
import webbrowser
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from ..camera import Camera
    from ..scene import Scene
    from ..scenefile import SceneFile


def view(scene: Scene | SceneFile, camera: Camera | None = None, *, host: str = "127.0.0.1", port: int = 0,
         no_browser: bool = False, spp: int = 16) -> None:
    """Serves an interactive viewer of ``scene`` until Ctrl-C, then returns.

    Prints the page's URL (with its random token; requests without it get 403) as the first line
    on stdout and opens it in a browser unless ``no_browser``. ``camera`` is where the view
    starts (default: the scene file's, else one framing the scene at 640x360); ``spp`` the samples
    per pixel the still view refines to. Binds ``host`` (127.0.0.1: this machine only; see the
    README for an SSH tunnel) on ``port`` (0: a free one).
    """
    try:
        from .server import Viewer
    except ImportError as exc:
        raise ImportError("pt.view needs aiohttp: pip install 'phongtrace[viewer]'") from exc
    from .session import ViewScene

    viewer = Viewer(ViewScene(scene, camera, spp), host, port).start()
    print(viewer.url, flush=True)
    if not no_browser:
        webbrowser.open(viewer.url)
    stopped = threading.Event()
    try:
        while not stopped.wait(0.5):  # a timed wait, so Ctrl-C is seen on every platform
            pass
    except KeyboardInterrupt:
        print("phongtrace view: stopped", file=sys.stderr)
    finally:
        viewer.close()
