"""Tracker sources: frames of 3-D marker positions and 6-DoF tool poses, in metres.

One small interface (:class:`TrackerSource`) over three kinds of source:

* ``igtl://HOST:PORT`` (:mod:`~.igtl`): an OpenIGTLink server (PLUS, 3D Slicer, a tracker's
  own), read with ``pyigtl``: ``TRANSFORM`` messages are tools (one 4x4 pose per device
  name), ``POINT`` and ``POSITION`` messages carry stray markers (one position per point
  name). Messages that carry the same timestamp make one frame.
* ``ndi:DEVICE`` (:mod:`~.ndi`): an NDI Polaris, Vega or Aurora through
  ``scikit-surgerynditracker`` (one ROM file per tool; ``ndi:dummy`` is the library's
  offline mode).
* ``file:PATH.csv`` (:mod:`~.files`): a recording's raw CSV (``raw/*.csv`` of ``rtr
  capture``), replayed.

Every source states the units its device reports (``units``: ``mm`` or ``m``; NDI trackers
and PLUS report millimetres) and converts to metres; a :class:`TrackerFrame` is always in
metres, in the tracker's own frame. Quality: per name, the device's figure (NDI: the RMS
fit error of the tool's markers, mm; 0 where the protocol carries none), NaN where the
device reports the name but could not see it. A name absent from a frame is missing.

Layer: pack (imports rtrkit.model; pyigtl, sksurgerynditracker lazily, when a source opens).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

import numpy as np
from numpy.typing import NDArray

from rtrkit.model.errors import HardwareError

FloatArray = NDArray[np.float64]

#: the units a tracker may report, and their factor to metres
UNITS_TO_M: dict[str, float] = {"mm": 1e-3, "m": 1.0}
#: the farthest a tracker sees a marker, m (an NDI Polaris Vega XT: 3 m; Aurora: 0.6 m).
#: A position beyond this is not a measurement: most often a stream in mm read as m.
MAX_TRACKER_RANGE_M = 5.0

__all__ = [
    "MAX_TRACKER_RANGE_M",
    "UNITS_TO_M",
    "TrackerError",
    "TrackerFrame",
    "TrackerSource",
    "open_tracker",
    "parse_tracker",
    "units_factor",
]


class TrackerError(HardwareError):
    """A tracker that cannot be opened, or a stream that is not a measurement."""


@dataclass(frozen=True)
class TrackerFrame:
    """One tracker frame: ``timestamp_s`` (the device's clock, s), ``index`` (0-based, in
    the order the source delivered frames), ``points_m`` name -> (3,) position and
    ``tools_m`` name -> (4, 4) pose ``T_tracker_tool`` (translation in m), ``quality``
    name -> the device's figure (NaN: reported but not seen)."""

    timestamp_s: float
    index: int
    points_m: Mapping[str, FloatArray] = field(default_factory=dict)
    tools_m: Mapping[str, FloatArray] = field(default_factory=dict)
    quality: Mapping[str, float] = field(default_factory=dict)

    @property
    def names(self) -> set[str]:
        return set(self.points_m) | set(self.tools_m)

    def visible(self, name: str) -> bool:
        """``name`` is in the frame with finite values (and, where given, finite quality)."""
        q = self.quality.get(name, 0.0)
        if not math.isfinite(q):
            return False
        if name in self.points_m:
            return bool(np.all(np.isfinite(self.points_m[name])))
        if name in self.tools_m:
            return bool(np.all(np.isfinite(self.tools_m[name])))
        return False

    def largest_position_m(self) -> tuple[str, float]:
        """The name and the distance from the tracker of the farthest visible position."""
        best = ("", 0.0)
        for name, p in self.points_m.items():
            if np.all(np.isfinite(p)) and float(np.linalg.norm(p)) > best[1]:
                best = (name, float(np.linalg.norm(p)))
        for name, t in self.tools_m.items():
            if np.all(np.isfinite(t)) and float(np.linalg.norm(t[:3, 3])) > best[1]:
                best = (name, float(np.linalg.norm(t[:3, 3])))
        return best


@runtime_checkable
class TrackerSource(Protocol):
    """What ``rtr capture`` reads: ``read(timeout_s)`` -> the next frame or None when none
    came in ``timeout_s``; ``close()``; ``describe()`` a line for people (the device,
    its units)."""

    units: str

    def read(self, timeout_s: float) -> TrackerFrame | None: ...

    def close(self) -> None: ...

    def describe(self) -> str: ...


def units_factor(units: str, *, what: str = "--tracker-units") -> float:
    if units not in UNITS_TO_M:
        raise TrackerError(f"{what} {units!r}: valid units are {', '.join(UNITS_TO_M)}")
    return UNITS_TO_M[units]


def parse_tracker(text: str) -> tuple[str, str]:
    """``igtl://HOST:PORT`` -> ("igtl", "HOST:PORT"), ``ndi:DEVICE`` -> ("ndi", DEVICE),
    ``file:PATH`` -> ("file", PATH); a TrackerError naming the valid forms otherwise."""
    forms = "igtl://HOST:PORT, ndi:DEVICE (a serial port, or dummy) or file:PATH.csv"
    if text.startswith("igtl://"):
        rest = text[len("igtl://") :]
        host, _, port = rest.rpartition(":")
        if not host or not port.isdigit() or not 1 <= int(port) <= 65535:
            raise TrackerError(
                f"--tracker {text!r}: give igtl://HOST:PORT with a port 1..65535 "
                "(the OpenIGTLink default is 18944)"
            )
        return "igtl", rest
    for kind in ("ndi", "file"):
        if text.startswith(f"{kind}:") and len(text) > len(kind) + 1:
            return kind, text[len(kind) + 1 :]
    raise TrackerError(f"--tracker {text!r}: give {forms}")


def open_tracker(
    text: str,
    *,
    units: str | None = None,
    roms: Mapping[str, str] | None = None,
    connect_timeout_s: float = 5.0,
) -> TrackerSource:
    """Open the source ``text`` names (see :func:`parse_tracker`). ``units``: what the
    device reports (default: mm for OpenIGTLink and NDI; a file states its own). ``roms``:
    NDI tool name -> ROM file."""
    kind, where = parse_tracker(text)
    if kind == "igtl":
        from rtrkit.pack.tracker.igtl import IgtlSource

        host, _, port = where.rpartition(":")
        return IgtlSource(host, int(port), units=units or "mm", connect_timeout_s=connect_timeout_s)
    if kind == "ndi":
        from rtrkit.pack.tracker.ndi import NdiSource

        return NdiSource(where, roms or {}, units=units or "mm")
    from rtrkit.pack.tracker.files import FileSource

    return FileSource(where, units=units)
