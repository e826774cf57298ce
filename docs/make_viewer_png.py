"""Regenerate docs/viewer.png: the demo plan in `rtr view`, rendered by headless Chromium.

make demo   # writes rtr-demo/
PYTHONPATH=src:tests python docs/make_viewer_png.py rtr-demo docs/viewer.png
"""

from __future__ import annotations

import io
import sys
import tempfile
import time
from pathlib import Path

from PIL import Image

from chromium import Chromium  # tests/chromium.py
from rtrkit.viz.viewer import show


def main(target: str, out: str, t_s: float = 7.9) -> None:
    viewer = show(target, port=18765)
    try:
        with tempfile.TemporaryDirectory() as tmp:
            browser = Chromium(Path(tmp) / "profile")
            try:
                browser.send(
                    "Emulation.setDeviceMetricsOverride",
                    width=1000,
                    height=620,
                    deviceScaleFactor=1,
                    mobile=False,
                )
                browser.navigate(viewer.url)
                while not viewer.server.get_clients():
                    time.sleep(0.1)
                browser.evaluate(
                    "document.head.insertAdjacentHTML('beforeend',"
                    "'<style>.mantine-Notifications-root{display:none !important}</style>')"
                )
                if viewer.target.kind == "plan":
                    viewer.show_time(t_s)
                time.sleep(8)
                png = browser.screenshot()
            finally:
                browser.close()
    finally:
        viewer.close()
    img = Image.open(io.BytesIO(png)).convert("RGB")
    img = img.quantize(colors=128, method=Image.Quantize.MEDIANCUT)
    img.save(out, optimize=True)
    print(f"{out}: {Path(out).stat().st_size / 1e3:.0f} kB")


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2], *(float(a) for a in sys.argv[3:]))
