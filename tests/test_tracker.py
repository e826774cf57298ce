"""Tracker sources: OpenIGTLink over loopback (real protocol traffic, pyigtl on both
sides), NDI through scikit-surgerynditracker's dummy mode (no hardware), recording CSVs,
and a tool's pose as three points.

The expected values are written into the messages by hand (millimetres) and compared in
metres: the conversion is checked against the numbers sent, not against the code's output.
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from rtrkit.analysis.calibration.registration import kabsch
from rtrkit.pack.tracker import TrackerError, TrackerFrame, open_tracker, parse_tracker
from rtrkit.pack.tracker.files import read_frames, write_frames
from rtrkit.pack.tracker.layout import TOOL_POINTS, tool_points
from rtrkit.pack.tracker.ndi import NdiSource, ndi_configuration

pyigtl = pytest.importorskip("pyigtl")


@pytest.fixture
def server():
    import signal

    srv = pyigtl.OpenIGTLinkServer(port=0, local_server=True)
    try:
        yield srv
    finally:
        srv._close_server()
        for sig, handler in srv._previous_signal_handlers.items():  # pyigtl leaves its own
            signal.signal(sig, handler)


SAFETY_NET_S = 120.0
"""s: the waits below stop a hung connection only (they return as soon as the condition
holds); at 5 s a loaded machine (other jobs on both cores) could fail them."""


def _connected(server) -> None:
    t_wait = time.monotonic() + SAFETY_NET_S
    while not server.is_connected():
        assert time.monotonic() < t_wait, f"no client connected within {SAFETY_NET_S} s"
        time.sleep(0.01)


def _read_all(src, n: int, timeout_s: float = SAFETY_NET_S) -> list[TrackerFrame]:
    out: list[TrackerFrame] = []
    t_end = time.monotonic() + timeout_s
    while len(out) < n and time.monotonic() < t_end:
        f = src.read(0.2)
        if f is not None:
            out.append(f)
    return out


def test_igtl_transform_point_position_in_mm_become_metres(server) -> None:
    port = int(server.server_address[1])
    src = open_tracker(f"igtl://127.0.0.1:{port}")  # default units: mm (PLUS, NDI)
    try:
        _connected(server)
        pose = np.eye(4)
        pose[:3, :3] = Rotation.from_euler("z", 30, degrees=True).as_matrix()
        pose[:3, 3] = [100.0, -250.0, 1200.0]  # mm
        for k in range(3):
            ts = 1000.0 + 0.01 * k
            server.send_message(
                pyigtl.TransformMessage(matrix=pose, timestamp=ts, device_name="Tip"), wait=True
            )
            server.send_message(
                pyigtl.PointMessage(
                    positions=[[1.0, 2.0, 3.0], [10.0, 20.0, 30.0 + k]],
                    names=["B0", "B1"],
                    timestamp=ts,
                    device_name="Stray",
                ),
                wait=True,
            )
            server.send_message(
                pyigtl.PositionMessage(
                    positions=[5.0, 6.0, 7.0],
                    quaternions=[0, 0, 0, 1],
                    names=["P0"],
                    timestamp=ts,
                    device_name="Pos",
                ),
                wait=True,
            )
        frames = _read_all(src, 3)
    finally:
        src.close()
    assert [f.index for f in frames] == [0, 1, 2]
    assert [f.timestamp_s for f in frames] == pytest.approx([1000.0, 1000.01, 1000.02], abs=1e-6)
    f = frames[2]
    np.testing.assert_allclose(f.tools_m["Tip"][:3, 3], [0.1, -0.25, 1.2], atol=1e-6)
    np.testing.assert_allclose(f.tools_m["Tip"][:3, :3], pose[:3, :3], atol=1e-6)  # float32
    np.testing.assert_allclose(f.points_m["B0"], [0.001, 0.002, 0.003], atol=1e-9)
    np.testing.assert_allclose(f.points_m["B1"], [0.01, 0.02, 0.032], atol=1e-9)
    np.testing.assert_allclose(f.points_m["P0"], [0.005, 0.006, 0.007], atol=1e-9)
    assert all(f.visible(n) for n in ("Tip", "B0", "B1", "P0"))


def test_igtl_timestamps_out_of_order_are_reported(server) -> None:
    port = int(server.server_address[1])
    src = open_tracker(f"igtl://127.0.0.1:{port}", units="m")
    try:
        _connected(server)
        for ts in (10.0, 10.01, 9.5):
            server.send_message(
                pyigtl.PointMessage(positions=[0.1, 0.2, 0.3], names=["A"], timestamp=ts),
                wait=True,
            )
        frames = _read_all(src, 3)
    finally:
        src.close()
    assert len(frames) == 3
    assert src.out_of_order == pytest.approx((10.01, 9.5))  # type: ignore[attr-defined]
    np.testing.assert_allclose(frames[0].points_m["A"], [0.1, 0.2, 0.3], atol=1e-9)  # m: as sent


def test_igtl_without_a_server_is_one_clear_error() -> None:
    import socket

    with socket.socket() as s:  # a port nobody listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    with pytest.raises(TrackerError, match=r"no OpenIGTLink server answered"):
        open_tracker(f"igtl://127.0.0.1:{port}", connect_timeout_s=0.3)


@pytest.mark.parametrize(
    "text,match",
    [
        ("igtl://host", "igtl://HOST:PORT"),
        ("igtl://host:99999", "port 1..65535"),
        ("polaris", "give igtl://HOST:PORT, ndi:DEVICE"),
    ],
)
def test_tracker_forms_refused(text: str, match: str) -> None:
    with pytest.raises(TrackerError, match=match):
        parse_tracker(text)


def test_ndi_dummy_mode_reports_a_tool_out_of_view(tmp_path: Path) -> None:
    """scikit-surgerynditracker's dummy: the library's own offline mode (no device). It
    reports each ROM's tool with no pose: the adapter says it is not seen (NaN quality)."""
    pytest.importorskip("sksurgerynditracker")
    rom = tmp_path / "tip.rom"
    rom.write_bytes(b"\0")
    src = open_tracker("ndi:dummy", roms={"tip": str(rom)})
    try:
        f = src.read(1.0)
    finally:
        src.close()
    assert f is not None and "tip" in f.tools_m
    assert not f.visible("tip") and math.isnan(f.quality["tip"])


def test_ndi_frame_conversion_and_configuration() -> None:
    """A Polaris frame (4x4 in mm, quality = RMS error mm) as the library returns it."""
    t = np.eye(4)
    t[:3, 3] = [12.0, -34.0, -1500.0]
    src = NdiSource("dummy", {"a": "a.rom", "b": "b.rom"}, tracker=object())
    f = src.convert([5.0, 5.0], [t, np.full((4, 4), np.nan)], [0.12, math.nan])
    np.testing.assert_allclose(f.tools_m["a"][:3, 3], [0.012, -0.034, -1.5])
    assert f.quality["a"] == pytest.approx(0.12) and f.visible("a") and not f.visible("b")
    assert ndi_configuration("/dev/ttyUSB0", {"a": "x.rom"})["tracker type"] == "polaris"
    assert ndi_configuration("10.0.0.5:8765", {})["port"] == 8765
    with pytest.raises(TrackerError, match="--rom NAME=FILE"):
        NdiSource("/dev/ttyUSB0", {})


def _frames() -> list[TrackerFrame]:
    t = np.eye(4)
    t[:3, :3] = Rotation.from_rotvec([0.1, -0.2, 0.3]).as_matrix()
    t[:3, 3] = [0.5, 0.1, 1.4]
    return [
        TrackerFrame(
            100.0 + 0.02 * i,
            i,
            {"B0": np.array([0.1, 0.2, 1.0 + i * 1e-3])},
            {"tip": t},
            {"B0": 0.0, "tip": 0.2},
        )
        for i in range(3)
    ]


def test_csv_recording_round_trip_in_mm(tmp_path: Path) -> None:
    path = tmp_path / "rec.csv"
    write_frames(path, _frames(), units="mm")
    text = path.read_text()
    assert "B0,point,100,200,1000," in text  # 0.1, 0.2, 1.0 m written in mm
    back = list(read_frames(path, "mm"))
    assert len(back) == 3
    np.testing.assert_allclose(back[2].points_m["B0"], [0.1, 0.2, 1.002], atol=1e-9)
    np.testing.assert_allclose(back[1].tools_m["tip"], _frames()[1].tools_m["tip"], atol=1e-8)
    assert back[0].quality["tip"] == pytest.approx(0.2)


def test_csv_in_mm_read_as_metres_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "rec.csv"
    write_frames(path, _frames(), units="mm")
    with pytest.raises(
        TrackerError, match=r"row 2, field x: B0 is 1025 m .*in mm\? give --tracker-units mm"
    ):
        list(read_frames(path, "m"))
    with pytest.raises(TrackerError, match="does not state its units"):
        list(read_frames(path, None))


def test_csv_timestamps_out_of_order_refused(tmp_path: Path) -> None:
    fr = _frames()
    fr[2] = TrackerFrame(50.0, 2, fr[2].points_m, fr[2].tools_m, fr[2].quality)
    path = tmp_path / "rec.csv"
    write_frames(path, fr)
    with pytest.raises(TrackerError, match=r"frame 2 at 50.000000 s is before .* out of order"):
        list(read_frames(path, "m"))


def test_a_tools_three_points_give_back_its_pose() -> None:
    """Kabsch (the registration's own, an independent solver) on the three points
    recovers the tool's rotation and translation: the pose is fully in the points."""
    rng = np.random.default_rng(4)
    for _ in range(5):
        t = np.eye(4)
        t[:3, :3] = Rotation.random(random_state=rng).as_matrix()
        t[:3, 3] = rng.uniform(-1, 1, 3)
        reg = kabsch(tool_points(t), TOOL_POINTS)  # maps tool points -> tool frame
        np.testing.assert_allclose(np.linalg.inv(reg.T_base_tracker), t, atol=1e-12)
