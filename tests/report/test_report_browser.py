"""report.html opens in headless Chromium with no server and every image in it loads.

Needs Debian's Chromium at /usr/bin/chromium (``apt-get install -y chromium``) and the
``playwright`` Python package (no ``playwright install``: the system browser is used).
"""

import shutil
from pathlib import Path

import pytest

CHROMIUM = Path("/usr/bin/chromium")
ARGS = ["--no-sandbox", "--disable-gpu", "--disable-background-networking",
        "--disable-component-update", "--disable-sync", "--no-first-run"]

pytestmark = [
    pytest.mark.skipif(not CHROMIUM.exists(),
                       reason="headless browser test needs /usr/bin/chromium: "
                              "apt-get install -y chromium"),
]


@pytest.fixture(scope="module")
def report(tmp_path_factory, quick_reproduction):
    out, _ = quick_reproduction  # the session's one quick reproduce run (tests/conftest.py)
    # the report must stand alone: copy it where none of the other outputs are
    alone = tmp_path_factory.mktemp("alone") / "report.html"
    shutil.copy(out / "report.html", alone)
    return alone


def test_every_image_loads_in_headless_chromium(report):
    sync_api = pytest.importorskip("playwright.sync_api",
                                   reason="pip install playwright (no browser download)")
    requests = []
    with sync_api.sync_playwright() as p:
        browser = p.chromium.launch(executable_path=str(CHROMIUM), args=ARGS)
        try:
            page = browser.new_page()
            page.on("request", lambda r: requests.append(r.url))
            page.goto(report.as_uri())
            page.wait_for_load_state("load")
            images = page.evaluate(
                "Array.from(document.images).map(i => ({alt: i.alt, w: i.naturalWidth,"
                " h: i.naturalHeight, ok: i.complete}))")
            title = page.title()
            tables = page.evaluate("document.querySelectorAll('table').length")
        finally:
            browser.close()
    assert "reproduction" in title
    assert len(images) >= 7
    for img in images:
        assert img["ok"] and img["w"] > 0 and img["h"] > 0, img
    assert tables >= 2
    # nothing fetched but the file itself and its inline data
    assert all(u.startswith(("file:", "data:")) for u in requests), requests
