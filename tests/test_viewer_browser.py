"""The viewer in a real browser: Debian's headless Chromium loads the page that ``rtr view``
serves, connects to the viser server, and renders the scene with WebGL (SwiftShader).

Skipped, with the reason printed in pytest's summary (``-rs`` in addopts), when Chromium
or viser is missing; ``.ci/run`` installs Chromium so that CI always runs them.
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from chromium import Chromium, chromium_path

if chromium_path() is None:
    pytest.skip(
        "BROWSER TESTS SKIPPED: Chromium is not installed (apt-get install chromium; "
        ".ci/run installs it)",
        allow_module_level=True,
    )
pytest.importorskip(
    "viser", reason="BROWSER TESTS SKIPPED: viser is not installed (pip install 'rtrkit[viewer]')"
)
Image = pytest.importorskip("PIL.Image", reason="BROWSER TESTS SKIPPED: pillow is not installed")

from rtrkit.viz.viewer import show  # noqa: E402

WIDTH, HEIGHT = 960, 600
SCENE_CLIP = {"x": 0, "y": 0, "width": 620, "height": HEIGHT, "scale": 1}  # left of the panel


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


#: Waits only stop a hung browser or server: each is stretched this much (and to at least
#: 2 min) so that a loaded machine (other jobs on both cores) slows the test, never fails it.
PATIENCE = 8.0


def wait_for(cond: Callable[[], object], timeout: float, what: str) -> object:
    timeout = max(timeout * PATIENCE, 120.0)
    deadline = time.monotonic() + timeout
    while True:
        value = cond()
        if isinstance(value, np.ndarray) or value:
            return value
        if time.monotonic() > deadline:
            raise TimeoutError(f"waited {timeout} s for {what}")
        time.sleep(0.1)


def pixels(png: bytes) -> np.ndarray:
    return np.asarray(Image.open(io.BytesIO(png)).convert("RGB"), dtype=np.int16)


def drawn_fraction(img: np.ndarray) -> float:
    """Fraction of pixels that differ (by > 40 in a channel) from the most common colour."""
    flat = img.reshape(-1, 3)
    packed = (flat[:, 0].astype(np.int64) << 16) | (flat[:, 1].astype(np.int64) << 8) | flat[:, 2]
    colours, counts = np.unique(packed, return_counts=True)
    bg = int(colours[np.argmax(counts)])
    background = np.array([bg >> 16, (bg >> 8) & 255, bg & 255])
    return float(np.mean(np.abs(flat - background).max(axis=1) > 40))


def changed_fraction(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.mean(np.abs(a - b).max(axis=2) > 40))


def open_page(browser: Chromium, url: str) -> None:
    browser.send(
        "Emulation.setDeviceMetricsOverride",
        width=WIDTH,
        height=HEIGHT,
        deviceScaleFactor=1,
        mobile=False,
    )
    browser.navigate(url)


def scene_shot(browser: Chromium) -> bytes:
    data = browser.send("Page.captureScreenshot", format="png", clip=SCENE_CLIP)["data"]
    import base64

    return base64.b64decode(data)


def hide_toasts(browser: Chromium) -> None:
    """viser announces software WebGL in a toast over the scene: hide it."""
    browser.evaluate(
        "document.head.insertAdjacentHTML('beforeend',"
        "'<style>.mantine-Notifications-root{display:none !important}</style>')"
    )


def settle(browser: Chromium) -> np.ndarray:
    """Wait until WebGL has drawn the scene (not blank, two shots alike); hide the toasts
    (viser announces software rendering) after checking that WebGL is not unavailable."""
    wait_for(lambda: browser.evaluate("document.querySelectorAll('canvas').length"), 20, "canvas")
    text = browser.evaluate("document.body.innerText") or ""
    assert "WebGL unavailable" not in text
    hide_toasts(browser)
    prev = np.zeros((1, 1, 3))

    def steady() -> np.ndarray | None:
        nonlocal prev
        img = pixels(scene_shot(browser))
        ok = drawn_fraction(img) > 0.005 and img.shape == prev.shape
        ok = ok and changed_fraction(img, prev) < 1e-4
        prev = img
        return img if ok else None

    return wait_for(steady, 30, "a steady, non-blank rendering")  # type: ignore[return-value]


def test_rtr_view_serves_a_plan_folder_that_a_browser_connects_to(tmp_path: Path) -> None:
    """``rtr view PLAN-FOLDER`` as a user runs it (the folder ``rtr plan`` writes, with the
    replayed motion, ``motion.json``, when MuJoCo is there: the page says it plays it)."""
    from rtrkit.cli.plan import write_outputs
    from rtrkit.planning.planner import plan

    folder = tmp_path / "narrow-gap"
    p = plan("narrow-gap", statics=True)
    motion = None
    with contextlib.suppress(ImportError):
        import mujoco  # noqa: F401

        from rtrkit.sim.motion import motion_series
        from rtrkit.sim.replay import replay

        motion = motion_series(replay(p))
    write_outputs(p, folder, animation=False, progress=False, motion=motion)
    port = free_port()
    status = tmp_path / "status.json"
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    proc = subprocess.Popen(
        [
            sys.executable,
            "-c",
            "from rtrkit.cli import main; main()",
            "view",
            str(folder),
            "--port",
            str(port),
            "--status-file",
            str(status),
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        env=env,
        start_new_session=True,
    )
    lines: list[str] = []
    reader = threading.Thread(target=lambda: lines.extend(iter(proc.stdout.readline, "")))  # type: ignore[union-attr]
    reader.start()
    try:
        url = f"http://127.0.0.1:{port}"
        wait_for(lambda: any(url in ln for ln in lines) or proc.poll() is not None, 60, "the URL")
        assert proc.poll() is None, "".join(lines)
        assert status.exists()
        before = json.loads(status.read_text())
        assert before["clients"] == 0 and before["url"] == url and before["pid"] == proc.pid
        browser = Chromium(tmp_path / "profile")
        try:
            open_page(browser, url)
            wait_for(
                lambda: json.loads(status.read_text())["clients"] >= 1, 30, "a connected client"
            )
            assert "WebGL unavailable" not in (browser.evaluate("document.body.innerText") or "")
            hide_toasts(browser)  # only the 3D canvas (and the small axes icon) remain
            png = wait_for(
                lambda: (lambda b: b if drawn_fraction(pixels(b)) > 0.01 else None)(
                    scene_shot(browser)
                ),
                30,
                "a non-blank rendering",
            )
            (tmp_path / "rtr-view.png").write_bytes(png)  # type: ignore[arg-type]
            # the scene holds links, joints, tendons, the obstacles, both frames, the plan's
            # tip path and the statics-predicted ghost
            st = json.loads(status.read_text())
            assert st["kind"] == "plan" and st["target"] == "narrow-gap"
            nodes = set(st["nodes"])
            for name in ("/base", "/robot/tip", "/plan/tip_path"):
                assert name in nodes
            assert {f"/obstacles/{n}" for n in ("pin-left", "pin-right", "cap")} <= nodes
            assert {f"/robot/links/{i}" for i in range(8)} <= nodes
            assert {f"/plan/predicted/links/{i}" for i in range(8)} <= nodes
            assert {f"/robot/links/{j}/joint" for j in range(1, 8)} <= nodes
            assert {f"/robot/tendons/t{k}" for k in range(1, 5)} <= nodes
            # and the page shows the timeline
            text = browser.evaluate("document.body.innerText")
            assert "time (s)" in text and "play / pause" in text and "3 steps" in text
            if motion is not None:  # the swing: the replayed motion is what is drawn
                assert "motion: the MuJoCo replay" in text and "(MuJoCo replay)" in text
        finally:
            browser.close()
        wait_for(lambda: json.loads(status.read_text())["clients"] == 0, 20, "the client to leave")
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGTERM)
        try:
            proc.wait(timeout=15)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(timeout=10)
        reader.join(timeout=5)
    out = "".join(lines)
    assert proc.returncode == 0, out
    assert "rtr view: stopped" in out and "Traceback" not in out


def test_the_rendering_changes_when_a_gui_value_is_set(tmp_path: Path) -> None:
    viewer = show("obstacle-avoidance", port=free_port())
    browser = None
    try:
        browser = Chromium(tmp_path / "profile")
        open_page(browser, viewer.url)
        wait_for(lambda: len(viewer.server.get_clients()) >= 1, 30, "a connected client")
        for name in viewer.node_names():
            assert viewer.server.scene.get_handle_by_name(name) is not None, name
        before = settle(browser)
        (tmp_path / "before.png").write_bytes(scene_shot(browser))
        assert changed_fraction(before, pixels(scene_shot(browser))) < 1e-4  # nothing moves
        # the robot is drawn: hiding its nodes changes the picture
        robot = [n for n in viewer.node_names() if n.startswith("/robot/")]
        for name in robot:
            viewer.server.scene.get_handle_by_name(name).visible = False
        hidden = wait_for(
            lambda: (lambda im: im if changed_fraction(before, im) > 0.002 else None)(
                pixels(scene_shot(browser))
            ),
            20,
            "the robot to disappear",
        )
        for name in robot:
            viewer.server.scene.get_handle_by_name(name).visible = True
        # back as before: at most half the change that counted as "disappeared" (a few
        # anti-aliased edge pixels of software WebGL may differ between two renderings)
        wait_for(
            lambda: changed_fraction(before, pixels(scene_shot(browser))) < 1e-3,
            20,
            "the robot to reappear as before",
        )
        assert drawn_fraction(hidden) < drawn_fraction(before)  # type: ignore[arg-type]
        # through the server API: unlock J3 and pull t2 (runs the statics, moves the links)
        viewer.gui["J3 locked"].value = False
        viewer.gui["t2 tension"].value = 1.5
        assert viewer.last_result is not None and viewer.last_result.converged
        after = wait_for(
            lambda: (lambda im: im if changed_fraction(before, im) > 0.002 else None)(
                pixels(scene_shot(browser))
            ),
            20,
            "the rendering to change",
        )
        (tmp_path / "after.png").write_bytes(scene_shot(browser))
        assert drawn_fraction(after) > 0.005  # type: ignore[arg-type]
    finally:
        if browser is not None:
            browser.close()
        viewer.close()
