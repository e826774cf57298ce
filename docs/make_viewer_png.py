"""Regenerate docs/viewer.png: the demo plan in `rtr view`, rendered by headless Chromium.

make demo   # writes rtr-demo/
PYTHONPATH=src:tests python docs/make_viewer_png.py rtr-demo docs/viewer.png

and docs/viewer-coupling.png, tdr2-planar with its distal tendon s2.t2 pulled (a GUI value
set as ``"KEY=VALUE"``, the same callback a browser event runs):

PYTHONPATH=src:tests python docs/make_viewer_png.py tdr2-planar docs/viewer-coupling.png \
    "s2.t1 tension=0.5"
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


def main(
    target: str,
    out: str,
    t_s: float = 7.9,
    settings: dict[str, str] | None = None,
    size: tuple[int, int] = (1000, 620),
) -> None:
    viewer = show(target, port=18765)
    try:
        for key, value in (settings or {}).items():
            viewer.gui[key].value = float(value)
        with tempfile.TemporaryDirectory() as tmp:
            browser = Chromium(Path(tmp) / "profile")
            try:
                browser.send(
                    "Emulation.setDeviceMetricsOverride",
                    width=size[0],
                    height=size[1],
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
    rest = sys.argv[3:]  # a time (s), "KEY=VALUE" GUI settings, "--size=WxH"
    opts = dict(a[2:].split("=", 1) for a in rest if a.startswith("--"))
    sets = dict(a.split("=", 1) for a in rest if "=" in a and not a.startswith("--"))
    wh = tuple(int(v) for v in opts.get("size", "1000x620").split("x"))
    times = (float(a) for a in rest if "=" not in a)
    main(sys.argv[1], sys.argv[2], *times, settings=sets, size=(wh[0], wh[1]))
