"""The explore page end to end in headless Chromium (Debian's chromium + chromium-driver,
installed by .ci/run; selenium from the test extra): load, drag a point, see the
neighbour list change, undo, download an SVG."""
import shutil
import threading
import time

import pytest


CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
DRIVER = shutil.which("chromedriver")
pytestmark = pytest.mark.skipif(not (CHROMIUM and DRIVER),
                                reason="chromium and chromedriver not installed")


@pytest.fixture(scope="module")
def page(tmp_path_factory, small_index, tiny_model):
    from glyphvec.apps.explore import serve
    from glyphvec.apps.library import Library
    from glyphvec.apps.predict import Predictor
    d = tmp_path_factory.mktemp("exb")
    srv = serve(Library.load(small_index), Predictor(tiny_model), "127.0.0.1", 0)
    threading.Thread(target=srv.serve_forever, daemon=True).start()
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service
    downloads = d / "downloads"
    downloads.mkdir()
    opts = webdriver.ChromeOptions()
    opts.binary_location = CHROMIUM
    for a in ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage",
              "--window-size=1100,800"):
        opts.add_argument(a)
    opts.add_experimental_option("prefs", {"download.default_directory": str(downloads),
                                           "download.prompt_for_download": False})
    drv = webdriver.Chrome(service=Service(DRIVER), options=opts)
    drv.get(f"http://127.0.0.1:{srv.server_address[1]}/")
    yield drv, downloads
    drv.quit()
    srv.shutdown()
    srv.server_close()


def _wait(fn, timeout=20):
    """``fn()`` once it is truthy; an element the page replaced between finding it and
    reading it (the curves are redrawn as results arrive) is looked for again."""
    from selenium.common.exceptions import StaleElementReferenceException
    t0 = time.time()
    while time.time() - t0 < timeout:
        try:
            v = fn()
        except StaleElementReferenceException:
            v = None
        if v:
            return v
        time.sleep(0.1)
    raise AssertionError("timed out")


def test_load_drag_undo_download(page):
    from selenium.webdriver.common.action_chains import ActionChains
    from selenium.webdriver.common.by import By
    drv, downloads = page
    items = _wait(lambda: drv.find_elements(By.CSS_SELECTOR, "#neighbors li"))
    assert len(items) >= 1
    before = drv.find_element(By.ID, "neighbors").text
    assert "0.0000" in before  # the starting glyph is its own nearest neighbour
    dots = drv.find_elements(By.CSS_SELECTOR, "#canvas circle")
    assert len(dots) == 38  # A: 15 + 4 curves, a start and a control each
    path0 = drv.find_element(By.CSS_SELECTOR, "#canvas path.curve").get_attribute("d")
    ActionChains(drv).click_and_hold(dots[0]).move_by_offset(60, 40).release().perform()
    _wait(lambda: drv.find_element(By.ID, "neighbors").text != before)
    after = drv.find_element(By.ID, "neighbors").text
    assert "0.0000" not in after.splitlines()[1]  # the edited glyph is no longer exact
    assert drv.find_element(By.CSS_SELECTOR, "#canvas path.curve").get_attribute("d") != path0
    drv.find_element(By.ID, "undo").click()
    _wait(lambda: drv.find_element(By.CSS_SELECTOR, "#canvas path.curve")
          .get_attribute("d") == path0)
    drv.find_element(By.ID, "download").click()
    f = _wait(lambda: list(downloads.glob("glyphvec-*.svg")))[0]
    text = f.read_text()
    assert text.startswith("<svg") and 'd="M' in text and text.count("Q") == 19


def test_upload_of_a_large_image(page, tmp_path):
    """A 0.55 MB photo-like PNG goes through the file input (base64 via a data: URL; the
    old String.fromCharCode(...bytes) overflowed the argument limit on such files)."""
    import numpy as np
    from PIL import Image, ImageDraw
    from selenium.webdriver.common.by import By
    drv, _ = page
    im = Image.new("L", (1000, 1000), 255)
    ImageDraw.Draw(im).ellipse([200, 150, 800, 850], outline=0, width=110)
    a = np.asarray(im, np.int16) - np.random.default_rng(0).integers(0, 24, (1000, 1000))
    f = tmp_path / "scan.png"
    Image.fromarray(np.clip(a, 0, 255).astype(np.uint8)).save(f)
    assert f.stat().st_size > 500_000
    path0 = drv.find_element(By.CSS_SELECTOR, "#canvas path.curve").get_attribute("d")
    drv.find_element(By.ID, "upload").send_keys(str(f))
    _wait(lambda: drv.find_element(By.CSS_SELECTOR, "#canvas path.curve")
          .get_attribute("d") != path0)
    _wait(lambda: "neighbours" in drv.find_element(By.ID, "status").text)
