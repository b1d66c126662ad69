"""A screenshot of the explore page for docs/explore.png.

    python bench/explore_screenshot.py --data DATA [--faces 40] [--out docs/explore.png]

Indexes ``--faces`` held-out faces (evenly spaced) with the default model, serves the page,
drives it in headless Chromium (drag one control point), and saves the screenshot.
"""
from __future__ import annotations

import argparse
import json
import shutil
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--data", required=True)
    ap.add_argument("--faces", type=int, default=40)
    ap.add_argument("--out", default="docs/explore.png")
    args = ap.parse_args()
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service
    from selenium.webdriver.common.action_chains import ActionChains
    from selenium.webdriver.common.by import By
    from glyphvec.apps.explore import serve
    from glyphvec.apps.library import Library, build_index
    from glyphvec.apps.predict import Predictor
    faces = json.loads((Path(args.data) / "faces.json").read_text())["faces"]
    val = sorted({f["file"] for f in faces if f["split"] == "val"
                  and not f["file"].endswith((".ttc", ".otc"))})
    pick = [val[int(i)] for i in np.linspace(0, len(val) - 1, args.faces)]
    tmp = Path(tempfile.mkdtemp())
    idx = tmp / "lib.gvidx"
    build_index(pick, idx, log=lambda m: None)
    srv = serve(Library.load(idx), Predictor(), "127.0.0.1", 0)
    threading.Thread(target=srv.serve_forever, daemon=True).start()
    opts = webdriver.ChromeOptions()
    opts.binary_location = shutil.which("chromium")
    for a in ("--headless=new", "--no-sandbox", "--disable-gpu", "--window-size=1000,960"):
        opts.add_argument(a)
    drv = webdriver.Chrome(service=Service(shutil.which("chromedriver")), options=opts)
    drv.get(f"http://127.0.0.1:{srv.server_address[1]}/")
    time.sleep(3)
    dots = drv.find_elements(By.CSS_SELECTOR, "#canvas circle")
    ActionChains(drv).click_and_hold(dots[3]).move_by_offset(25, -15).release().perform()
    time.sleep(2)
    drv.save_screenshot(args.out)
    drv.quit()
    srv.shutdown()
    print(f"wrote {args.out} ({len(pick)} faces indexed)")


if __name__ == "__main__":
    main()
