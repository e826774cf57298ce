"""NDI tracker source (Polaris, Vega, Aurora) through ``scikit-surgerynditracker``.

``ndi:DEVICE``: DEVICE is a serial port (``/dev/ttyUSB0``: a Polaris or an Aurora), an
address ``HOST`` or ``HOST:PORT`` (a Vega on the network, port 8765 by default), or
``dummy`` (the library's offline mode: no device; every tool reports no pose). One ROM
file per tool (``--rom NAME=FILE``): each tool is a 6-DoF pose ``T_tracker_tool``; NDI
reports millimetres and a quality figure per tool (the RMS error of its markers' fit, mm),
NaN when the tool is out of view. Stray markers are not read through this library (it
reports tools only); stream them through OpenIGTLink (PLUS) instead.

Tested against the library's dummy mode only (the adapter's configuration, its frame
conversion, a tool out of view); not against a physical tracker.
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping
from typing import Any

import numpy as np

from rtrkit.pack.tracker import TrackerError, TrackerFrame, units_factor

__all__ = ["NdiSource", "ndi_configuration"]


def ndi_configuration(device: str, roms: Mapping[str, str]) -> dict[str, Any]:
    """The configuration dict ``sksurgerynditracker.nditracker.NDITracker`` takes."""
    files = [str(v) for v in roms.values()]
    if device == "dummy":
        return {"tracker type": "dummy", "romfiles": files}
    if device.startswith("/dev/") or device.upper().startswith("COM"):
        return {"tracker type": "polaris", "serial port": device, "romfiles": files}
    host, _, port = device.partition(":")
    conf: dict[str, Any] = {"tracker type": "vega", "ip address": host, "romfiles": files}
    if port:
        if not port.isdigit():
            raise TrackerError(f"--tracker ndi:{device}: the port {port!r} is not a number")
        conf["port"] = int(port)
    return conf


class NdiSource:
    """Tool poses from an NDI tracker; ``roms``: tool name -> ROM file, in port order."""

    def __init__(
        self,
        device: str,
        roms: Mapping[str, str],
        *,
        units: str = "mm",
        rate_hz: float = 60.0,
        tracker: Any = None,
    ):
        self.units = units
        self._scale = units_factor(units)
        self.device = device
        self.names = list(roms)
        self.rate_hz = rate_hz
        if not self.names and tracker is None:
            raise TrackerError(
                f"--tracker ndi:{device}: give one --rom NAME=FILE per tool (the tools' ROM "
                "files; the NDI path reads tools, not stray markers)"
            )
        if tracker is None:
            try:
                from sksurgerynditracker.nditracker import NDITracker
            except ImportError:  # pragma: no cover - part of the ndi extra
                raise TrackerError(
                    "scikit-surgerynditracker is not installed: pip install 'rtrkit[ndi]'"
                ) from None
            try:
                tracker = NDITracker(ndi_configuration(device, roms))
                if device != "dummy":  # the dummy has no device to start
                    tracker.start_tracking()
            except (OSError, ValueError, KeyError) as exc:
                raise TrackerError(
                    f"--tracker ndi:{device}: cannot open the tracker ({exc})"
                ) from None
        self._tracker = tracker
        self._index = 0
        self._next = time.monotonic()

    def describe(self) -> str:
        return f"NDI {self.device} ({len(self.names)} tools, units {self.units}, converted to m)"

    def read(self, timeout_s: float) -> TrackerFrame | None:
        wait = self._next - time.monotonic()
        if wait > timeout_s:
            time.sleep(timeout_s)
            return None
        if wait > 0:
            time.sleep(wait)
        self._next = max(self._next, time.monotonic()) + 1.0 / self.rate_hz
        _ports, stamps, _numbers, tracking, quality = self._tracker.get_frame()
        return self.convert(stamps, tracking, quality)

    def convert(self, stamps: Any, tracking: Any, quality: Any) -> TrackerFrame:
        """One frame from the library's lists (4x4 matrices in the device's units)."""
        tools: dict[str, np.ndarray] = {}
        qual: dict[str, float] = {}
        for i, name in enumerate(self.names):
            t = np.array(tracking[i], dtype=float)
            if t.shape != (4, 4):
                t = np.full((4, 4), np.nan)
            t = t.copy()
            t[:3, 3] *= self._scale
            q = float(quality[i]) if i < len(quality) else math.nan
            visible = np.all(np.isfinite(t))
            tools[name] = t
            qual[name] = q if visible else math.nan
        ts = float(stamps[0]) if len(stamps) else time.time()
        frame = TrackerFrame(ts, self._index, {}, tools, qual)
        self._index += 1
        return frame

    def close(self) -> None:
        tr = self._tracker
        self._tracker = None
        if tr is not None:
            for fn in ("close",) if self.device == "dummy" else ("stop_tracking", "close"):
                try:
                    getattr(tr, fn)()
                except Exception:
                    pass
