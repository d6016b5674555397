"""`moo serve` in a real browser: the real uvicorn server (`moo serve` in a subprocess), Debian's
Chromium driven by Playwright. Load the page, show a scene, click the object on its first frame,
run the shipped MOO policy, see the video and the verdict; upload a bad file and see the error."""

import os
import re
import socket
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import pytest

CHROMIUM = "/usr/bin/chromium"
if not Path(CHROMIUM).exists():
    pytest.skip(f"{CHROMIUM} is absent: the browser test drives Debian's Chromium (apt-get install chromium)", allow_module_level=True)
pytest.importorskip("fastapi", reason='the web app needs the serve extra: pip install -e ".[serve]"')
sync_api = pytest.importorskip("playwright.sync_api", reason="the browser test needs playwright (the test extra)")

EGGPLANT = (38.0, 56.5)  # the centre of purple eggplant's box in the first frame of "pick purple eggplant", seed 0


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    port, workdir = _free_port(), tmp_path_factory.mktemp("browser-serve")
    with open(workdir / "server.log", "w") as log:
        proc = subprocess.Popen([sys.executable, "-m", "openmoo.cli", "serve", "--port", str(port), "--workdir", str(workdir / "app")],
                                stdout=log, stderr=subprocess.STDOUT, env=os.environ | {"HF_HUB_OFFLINE": "1"})
    url = f"http://127.0.0.1:{port}"
    try:
        deadline = time.time() + 60
        while True:
            try:
                urllib.request.urlopen(url + "/api/options", timeout=2).read()
                break
            except OSError:
                if proc.poll() is not None or time.time() > deadline:
                    raise RuntimeError(f"moo serve did not start: {(workdir / 'server.log').read_text()}") from None
                time.sleep(0.3)
        yield url
    finally:
        proc.terminate()
        try:
            proc.wait(15)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


@pytest.fixture(scope="module")
def page(server):
    with sync_api.sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=["--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage"])
        try:
            pg = browser.new_page(viewport={"width": 1100, "height": 1400})
            pg.set_default_timeout(60_000)
            pg.goto(server)
            yield pg
        finally:
            browser.close()


FRAME_READY = """() => { const f = document.getElementById('frame');
  return scene !== null && f.src.endsWith(scene.image) && f.complete && f.naturalWidth > 0; }"""


def test_click_the_object_and_run(page):
    page.fill("#instruction", "pick purple eggplant")
    page.fill("#seed", "0")
    page.click("#show")
    page.wait_for_function("() => document.getElementById('understood').textContent.startsWith('understood: pick purple eggplant')")
    page.wait_for_function(FRAME_READY)
    box = page.locator("#frame").bounding_box()
    assert box["width"] != 128  # shown larger than the policy's frame: the click is scaled back to its pixels
    page.locator("#frame").click(position={"x": EGGPLANT[0] / 128 * box["width"], "y": EGGPLANT[1] / 128 * box["height"]})
    assert page.locator("#dots .dot").count() == 1
    assert page.is_checked("input[name=modality][value=click]")
    help_text = page.text_content("#click-help")
    x, y = (float(v) for v in re.search(r"dot 1\.0\) at ([\d.]+), ([\d.]+)", help_text).groups())
    assert abs(x - EGGPLANT[0]) <= 0.6 and abs(y - EGGPLANT[1]) <= 0.6, help_text
    page.click("#run")
    page.wait_for_function("() => /^(SUCCESS|FAILURE) after \\d+ steps: /.test(document.getElementById('verdict').textContent)",
                           timeout=240_000)
    page.wait_for_function("() => { const v = document.getElementById('video'); return v.src.endsWith('/video.mp4') && v.readyState >= 1; }")
    assert page.evaluate("() => document.getElementById('video').duration") > 1
    page.wait_for_function("() => document.getElementById('grounding').complete && document.getElementById('grounding').naturalWidth > 0")
    assert "click: purple eggplant at" in page.text_content("#details")
    assert page.text_content("#error") == ""


def test_bad_upload_shows_the_error(page):
    page.wait_for_function(FRAME_READY)
    page.check("input[name=modality][value=image]")
    page.set_input_files("#image1", files=[{"name": "notes.png", "mimeType": "image/png", "buffer": b"this is not a png"}])
    page.click("#run")
    page.wait_for_function("() => document.getElementById('error').textContent.includes('not a PNG file')")
    assert "notes.png" in page.text_content("#error")
    assert page.text_content("#verdict") == ""
