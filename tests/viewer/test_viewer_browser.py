"""The HTML viewer in headless Chromium: it loads with no console error and no network, the
slider redraws the arm with the tip where the run has it (within 2 px), play advances the
time, and the WebGL view of the spatial arm is not blank.

Needs Debian's Chromium at /usr/bin/chromium and the ``playwright`` Python package (no
``playwright install``: the system browser is used).
"""

from pathlib import Path

import numpy as np
import pytest

from passivearm.viewer.html import write_viewer

CHROMIUM = Path("/usr/bin/chromium")
ARGS = ["--no-sandbox", "--disable-gpu", "--disable-background-networking",
        "--disable-component-update", "--disable-sync", "--no-first-run"]

pytestmark = pytest.mark.skipif(not CHROMIUM.exists(),
                                reason="headless browser test needs /usr/bin/chromium: "
                                       "apt-get install -y chromium")


@pytest.fixture(scope="module")
def browser():
    sync_api = pytest.importorskip("playwright.sync_api",
                                   reason="pip install playwright (no browser download)")
    with sync_api.sync_playwright() as p:
        b = p.chromium.launch(executable_path=str(CHROMIUM), args=ARGS)
        try:
            yield b
        finally:
            b.close()


def open_page(browser, path, *, viewport=(1280, 1000)):
    """The page, with every console error and every non-file/data request recorded (and
    refused)."""
    page = browser.new_page(viewport={"width": viewport[0], "height": viewport[1]})
    errors, requests = [], []
    page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
    page.on("pageerror", lambda e: errors.append(str(e)))

    def route(r):
        url = r.request.url
        if url.startswith(("file:", "data:")):
            r.continue_()
        else:
            requests.append(url)
            r.abort()

    page.route("**/*", route)
    page.goto(Path(path).resolve().as_uri())
    page.wait_for_load_state("load")
    return page, errors, requests


def click_slider(page, frac):
    box = page.locator("#slider").bounding_box()
    page.mouse.click(box["x"] + 8 + (box["width"] - 16) * frac, box["y"] + box["height"] / 2)


def drawn(page):
    return page.evaluate("""(() => { const c = document.getElementById('arm');
        return {t: +c.dataset.t, index: +c.dataset.index, px: +c.dataset.tipPx,
                py: +c.dataset.tipPy, tr: JSON.parse(c.dataset.transform),
                dpr: window.devicePixelRatio}; })()""")


def pixel(page, x, y):
    """RGBA of the arm canvas at CSS pixel (x, y)."""
    return page.evaluate(f"""(() => {{ const c = document.getElementById('arm');
        const d = window.devicePixelRatio || 1;
        return Array.from(c.getContext('2d').getImageData(Math.round({x} * d),
                          Math.round({y} * d), 1, 1).data); }})()""")


def test_planar_viewer_slider_tip_and_play(browser, planar_run, tmp_path):
    page_file = write_viewer(planar_run, tmp_path / "planar.html")
    page, errors, requests = open_page(browser, page_file)
    try:
        assert page.locator("#arm").count() == 1 and page.locator("#map").count() == 1
        seen = set()
        for frac in (0.0, 0.3, 0.55, 0.8, 1.0):
            click_slider(page, frac)
            d = drawn(page)
            seen.add(d["index"])
            # the run's own tip at that sample, through the page's world -> pixel map
            k = d["index"]
            assert planar_run.t[k] == pytest.approx(d["t"], abs=1e-6)
            x, y = planar_run.coord("x")[k], planar_run.coord("y")[k]
            sx, ox, sy, oy = d["tr"]
            assert np.hypot(ox + sx * x - d["px"], oy - sy * y - d["py"]) <= 2.0
            # and the canvas really has the (black) tip disc there
            r, g, b, _ = pixel(page, d["px"], d["py"])
            assert max(r, g, b) < 60, (frac, (r, g, b))
        assert len(seen) == 5  # five slider positions, five different instants
        # the brake engages at 0.35 s: the status line says so at the end, not at the start
        assert "LOCKED" in page.inner_text("#status")
        click_slider(page, 0.0)
        assert "released" in page.inner_text("#status")
        # play advances the time (at 0.1x the 0.6 s run takes 6 s of wall time)
        page.select_option("#speed", "0.1")
        t_before = drawn(page)["t"]
        page.click("#play")
        page.wait_for_function("+document.getElementById('arm').dataset.t > "
                               f"{t_before + 0.02}", timeout=10000)
        page.click("#play")  # pause
        state = page.evaluate("window.passivearmViewer.state()")
        assert not state["playing"] and t_before < state["t"] < planar_run.t[-1]
        t_paused = drawn(page)["t"]
        page.wait_for_timeout(300)
        assert drawn(page)["t"] == t_paused
        # every plot is drawn and follows the cursor
        assert page.locator(".plots canvas").count() >= 5
    finally:
        page.close()
    assert errors == [] and requests == []


def test_spatial_viewer_webgl_is_not_blank(browser, spatial_run, tmp_path):
    page_file = write_viewer(spatial_run, tmp_path / "spatial.html")
    text = page_file.read_text()
    assert "three.js" in text and "https://" not in text.split("<script id='run-data'")[1]
    page, errors, requests = open_page(browser, page_file)
    try:
        assert page.locator("#arm3d canvas").count() == 1  # WebGL, not the fallback
        shot0 = page.locator("#arm3d").screenshot()
        click_slider(page, 1.0)
        t_end = float(page.evaluate("document.getElementById('arm3d').dataset.t"))
        assert t_end == pytest.approx(spatial_run.t[-1], abs=1e-6)
        shot1 = page.locator("#arm3d").screenshot()
    finally:
        page.close()
    assert errors == [] and requests == []
    from io import BytesIO

    from PIL import Image

    a = np.asarray(Image.open(BytesIO(shot0)).convert("RGB")).astype(int)
    b = np.asarray(Image.open(BytesIO(shot1)).convert("RGB")).astype(int)
    assert a.std() > 10  # not a blank canvas
    assert len(np.unique(a.reshape(-1, 3), axis=0)) > 50  # shaded geometry, not a fill
    assert np.abs(a - b).sum() > 0  # the arm moved between t = 0 and the end
