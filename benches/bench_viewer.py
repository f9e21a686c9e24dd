"""Interactive speed of ``phongtrace view``: the default scene at 640x360 while the camera orbits,
measured in Debian's chromium (headless, Selenium through chromium-driver) as the page's panel
reports it: frames per second, the end-to-end time from the camera event to the image drawn, and
each frame's render time.

    python benches/bench_viewer.py [--seconds 10] [--previews 1,0.5]

The page's "turn" button orbits the camera at 0.5 rad/s, one camera event per animation frame;
with ``preview`` 1 every frame shown is a full 640x360 render (spp 1), with 0.5 a 320x180 one.
The server runs as ``phongtrace view --no-browser`` in a process of its own. Before timing, the
bench checks that ``GET /render`` gives the PNG ``pt.render`` + ``save`` writes.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
import urllib.request
from pathlib import Path

import phongtrace as pt

ROOT = Path(__file__).resolve().parents[1]


def number(text: str) -> float | None:
    text = text.replace(" ms", "").replace(",", "").strip()
    return float(text) if text else None


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seconds", type=float, default=10.0, help="orbit time measured per row")
    parser.add_argument("--previews", default="1,0.5", help="preview sizes while moving (fractions of 640x360)")
    args = parser.parse_args()

    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service
    from selenium.webdriver.support.ui import Select, WebDriverWait

    server = subprocess.Popen([sys.executable, "-m", "phongtrace", "view", "--no-browser"], stdout=subprocess.PIPE,
                              text=True)
    url = server.stdout.readline().strip()
    options = webdriver.ChromeOptions()
    options.binary_location = "/usr/bin/chromium"
    for flag in ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage",
                 "--window-size=1400,1000"):
        options.add_argument(flag)
    driver = webdriver.Chrome(service=Service("/usr/bin/chromedriver"), options=options)
    try:
        # Correctness first: the server's PNG is pt.render + save's.
        scene, camera = pt.default_scene(640, 360)
        query = "eye=2.3,1.1,-2.6&target=0,0,0.1&up=0,1,0&fov=35&width=640&height=360&spp=1"
        served = urllib.request.urlopen(f"{url.split('/?')[0]}/render?{query}&{url.split('?')[1]}").read()
        with tempfile.TemporaryDirectory() as folder:
            pt.render(scene, camera).save(Path(folder) / "x.png")
            assert served == (Path(folder) / "x.png").read_bytes(), "GET /render differs from pt.render + save"

        text = lambda element_id: driver.find_element("id", element_id).text  # noqa: E731
        print(f"chromium: {driver.capabilities.get('browserVersion')}, {os.cpu_count()} cores; "
              f"{args.seconds:g} s of orbit per row")
        print("| preview while moving | frame size | fps (panel, median) | fps (frames / time) | "
              "event to image (median) | render (median) |")
        print("|---|---|---|---|---|---|")
        for scale in [float(s) for s in args.previews.split(",")]:
            driver.get(url)
            canvas = driver.find_element("id", "frame")
            WebDriverWait(driver, 30).until(
                lambda d: d.find_element("id", "frame").get_attribute("data-final") == "true")
            Select(driver.find_element("id", "preview")).select_by_value(f"{scale:g}")
            driver.find_element("id", "turn").click()
            time.sleep(2.0)  # warm-up: the first frames after the click
            fps, latency, render = [], [], []
            start, frames0 = time.perf_counter(), int(canvas.get_attribute("data-frames"))
            while time.perf_counter() - start < args.seconds:
                time.sleep(0.25)
                fps.append(number(text("fps")))
                latency.append(number(text("latency")))
                render.append(number(text("render_ms")))
            elapsed, frames = time.perf_counter() - start, int(canvas.get_attribute("data-frames")) - frames0
            size = text("frame-info").split(",")[0]
            driver.find_element("id", "turn").click()
            median = lambda values: statistics.median(v for v in values if v is not None)  # noqa: E731
            print(f"| {scale:g} | {size} | {median(fps):.1f} | {frames / elapsed:.1f} | {median(latency):.1f} ms | "
                  f"{median(render):.1f} ms |")
    finally:
        driver.quit()
        server.terminate()
        server.wait()
    return 0


if __name__ == "__main__":
    sys.exit(main())
