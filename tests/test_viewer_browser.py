"""The viewer in a real browser: Debian's chromium, headless, driven by Selenium through
chromium-driver (nothing is downloaded). The page loads and shows a frame, a drag (mouse and
touch) and the wheel move the camera and a new frame arrives, toggling a light's shadows raises
``shadow_rays`` in the panel.

Without chromium and chromium-driver the tests fail, saying how to install them (``.ci/run``
installs them). ``PHONGTRACE_SCREENSHOT=PATH`` saves the README's screenshot of the page there.
"""

from __future__ import annotations

import io
import math
import os
import shutil

import numpy as np
import pytest
from PIL import Image

import phongtrace as pt
from phongtrace.viewer.server import Viewer
from phongtrace.viewer.session import ViewScene

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
DRIVER = shutil.which("chromedriver")
WAIT_S = 30


def _browser(downloads: str):
    if CHROMIUM is None or DRIVER is None:
        reason = f"chromium ({CHROMIUM}) or chromedriver ({DRIVER}) not installed (apt-get install chromium " \
                 f"chromium-driver)"
        pytest.fail(reason)
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    options = webdriver.ChromeOptions()
    options.binary_location = CHROMIUM
    for flag in ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage",
                 "--window-size=1400,1000", "--hide-scrollbars"):
        options.add_argument(flag)
    options.add_experimental_option("prefs", {"download.default_directory": downloads,
                                              "download.prompt_for_download": False})
    return webdriver.Chrome(service=Service(DRIVER), options=options)


@pytest.fixture(scope="module")
def downloads(tmp_path_factory):
    return tmp_path_factory.mktemp("downloads")


@pytest.fixture(scope="module")
def page(downloads):
    driver = _browser(str(downloads))
    scene, camera = pt.default_scene(640, 360)
    viewer = Viewer(ViewScene(scene, camera)).start()
    try:
        yield driver, viewer
    finally:
        driver.quit()
        viewer.close()


def load(driver, viewer):
    driver.get(viewer.url)
    final_frame(driver, 0)


def text(driver, element_id: str) -> str:
    return driver.find_element("id", element_id).text


def frames(driver) -> int:
    return int(driver.find_element("id", "frame").get_attribute("data-frames") or 0)


def final_frame(driver, after: int) -> int:
    """Waits for a final (fully refined) frame after the ``after``-th frame; returns the count."""
    from selenium.webdriver.support.ui import WebDriverWait

    canvas = driver.find_element("id", "frame")
    WebDriverWait(driver, WAIT_S).until(
        lambda d: frames(d) > after and canvas.get_attribute("data-final") == "true")
    return frames(driver)


def eye(driver) -> np.ndarray:
    return np.array([float(v) for v in driver.find_element("id", "camera").get_attribute("data-eye").split(",")])


def canvas_pixels(driver) -> np.ndarray:
    data = driver.find_element("id", "frame").screenshot_as_png
    return np.asarray(Image.open(io.BytesIO(data)).convert("RGB"))


def test_the_page_loads_and_shows_a_frame(page):
    driver, viewer = page
    load(driver, viewer)
    pixels = canvas_pixels(driver)
    assert pixels.shape[0] > 100 and len(np.unique(pixels.reshape(-1, 3), axis=0)) > 500  # a picture, not a fill
    assert text(driver, "frame-info") == "640x360, spp 16"
    assert text(driver, "camera_rays") == f"{640 * 360 * 16:,}" and text(driver, "samples") == f"{640 * 360 * 16:,}"
    assert int(text(driver, "shadow_rays").replace(",", "")) > 0
    rows = [r.text for r in driver.find_elements("css selector", "#explain tr")]
    assert "shadows on 1 of 3 lights cast shadows" in rows and len(rows) >= 10
    assert text(driver, "connection") == "connected" and text(driver, "error") == ""
    screenshot = os.environ.get("PHONGTRACE_SCREENSHOT")
    if screenshot:
        driver.save_screenshot(screenshot)


def test_a_drag_orbits_the_camera_and_a_new_frame_arrives(page):
    from selenium.webdriver.common.action_chains import ActionChains

    driver, viewer = page
    load(driver, viewer)
    before, seen = eye(driver), frames(driver)
    canvas = driver.find_element("id", "frame")
    ActionChains(driver).move_to_element(canvas).click_and_hold().move_by_offset(60, 0).move_by_offset(60, 10) \
        .release().perform()
    after_count = final_frame(driver, seen)
    after = eye(driver)
    assert after_count > seen and not np.allclose(after, before)
    target = np.array([0.0, 0.0, 0.1])
    # An orbit keeps the distance to the target.
    assert math.isclose(np.linalg.norm(after - target), np.linalg.norm(before - target), rel_tol=1e-6)
    assert text(driver, "frame-info") == "640x360, spp 16"


def test_the_wheel_zooms_and_a_touch_drag_orbits(page):
    from selenium.webdriver.common.action_chains import ActionChains
    from selenium.webdriver.common.actions import interaction
    from selenium.webdriver.common.actions.action_builder import ActionBuilder
    from selenium.webdriver.common.actions.pointer_input import PointerInput
    from selenium.webdriver.common.actions.wheel_input import ScrollOrigin

    driver, viewer = page
    load(driver, viewer)
    target = np.array([0.0, 0.0, 0.1])
    distance, seen = np.linalg.norm(eye(driver) - target), frames(driver)
    canvas = driver.find_element("id", "frame")
    ActionChains(driver).scroll_from_origin(ScrollOrigin.from_element(canvas), 0, 300).perform()
    seen = final_frame(driver, seen)
    farther = np.linalg.norm(eye(driver) - target)
    assert farther > distance * 1.2
    before = eye(driver)
    finger = PointerInput(interaction.POINTER_TOUCH, "finger")
    actions = ActionBuilder(driver, mouse=finger)
    actions.pointer_action.move_to(canvas).pointer_down().move_by(80, 0).move_by(80, 0).pointer_up()
    actions.perform()
    final_frame(driver, seen)
    after = eye(driver)
    assert not np.allclose(after, before)
    assert math.isclose(np.linalg.norm(after - target), farther, rel_tol=1e-6)


def test_toggling_shadows_raises_shadow_rays(page):
    driver, viewer = page
    load(driver, viewer)
    rays = int(text(driver, "shadow_rays").replace(",", ""))
    seen = frames(driver)
    driver.find_element("id", "shadow-2").click()  # the point light
    seen = final_frame(driver, seen)
    more = int(text(driver, "shadow_rays").replace(",", ""))
    assert more > rays
    assert "2 of 3 lights cast shadows" in text(driver, "explain")
    for box in ("shadow-1", "shadow-2"):
        driver.find_element("id", box).click()
        seen = final_frame(driver, seen)
    assert text(driver, "shadow_rays") == "0"
    assert "0 of 3 lights cast shadows" in text(driver, "explain")


def test_the_save_png_button_downloads_what_render_and_save_write(page, downloads, tmp_path):
    from selenium.webdriver.common.action_chains import ActionChains
    from selenium.webdriver.support.ui import WebDriverWait

    driver, viewer = page
    load(driver, viewer)
    seen = frames(driver)
    canvas = driver.find_element("id", "frame")
    ActionChains(driver).move_to_element(canvas).click_and_hold().move_by_offset(-70, -25).release().perform()
    final_frame(driver, seen)
    driver.find_element("id", "save-png").click()
    saved = downloads / "phongtrace.png"
    WebDriverWait(driver, WAIT_S).until(lambda d: saved.exists() and saved.stat().st_size > 0)
    # The page's camera, exactly: JavaScript writes each number as its shortest round-trip decimal.
    camera = pt.Camera(tuple(eye(driver)), (0.0, 0.0, 0.1), (0.0, 1.0, 0.0), 35.0, 640, 360)
    scene, _ = pt.default_scene(640, 360)
    pt.render(scene, camera, spp=16).save(tmp_path / "expected.png")
    assert saved.read_bytes() == (tmp_path / "expected.png").read_bytes()
