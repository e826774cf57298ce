"""Tracker recordings as CSV: the raw stream ``rtr capture`` keeps, and a file source.

One row per name per frame::

    frame,timestamp_s,name,kind,x,y,z,qx,qy,qz,qw,quality

``kind`` is ``point`` (a stray marker: x, y, z; the quaternion columns empty) or ``tool``
(a 6-DoF pose ``T_tracker_tool``: the position x, y, z and the rotation as a unit
quaternion qx, qy, qz, qw). Positions are in the units the file was written in: a CSV does
not state them, so reading one needs them given (``--tracker-units mm|m``); ``rtr capture``
writes metres. ``quality``: the device's figure (empty: none; ``nan``: not seen). Frames
are numbered from 0 in the order recorded; a frame's rows are consecutive.

Reading refuses what cannot be a measurement: a position farther than
:data:`~rtrkit.pack.tracker.MAX_TRACKER_RANGE_M` from the tracker once converted (most
often millimetres given as metres), a quaternion that is not of unit length, timestamps
that go back.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Iterable, Iterator
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from rtrkit.pack.tracker import MAX_TRACKER_RANGE_M, TrackerError, TrackerFrame, units_factor

COLUMNS = ("frame", "timestamp_s", "name", "kind", "x", "y", "z", "qx", "qy", "qz", "qw", "quality")

__all__ = ["COLUMNS", "FileSource", "read_frames", "write_frames"]


def _fmt(v: float) -> str:
    return "nan" if not math.isfinite(v) else f"{v:.9g}"


def write_frames(path: str | Path, frames: Iterable[TrackerFrame], *, units: str = "m") -> int:
    """Write ``frames`` (metres) to ``path`` in ``units``; returns the rows written."""
    per = 1.0 / units_factor(units)
    rows = 0
    with Path(path).open("w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(COLUMNS)
        for f in frames:
            for name, p in f.points_m.items():
                q = f.quality.get(name)
                w.writerow(
                    [
                        f.index,
                        f"{f.timestamp_s:.6f}",
                        name,
                        "point",
                        *(_fmt(v * per) for v in p),
                        "",
                        "",
                        "",
                        "",
                        "" if q is None else _fmt(q),
                    ]
                )
                rows += 1
            for name, t in f.tools_m.items():
                q = f.quality.get(name)
                if np.all(np.isfinite(t)):
                    quat = Rotation.from_matrix(t[:3, :3]).as_quat()
                else:
                    quat = np.full(4, np.nan)
                w.writerow(
                    [f.index, f"{f.timestamp_s:.6f}", name, "tool"]
                    + [_fmt(v * per) for v in t[:3, 3]]
                    + [_fmt(v) for v in quat]
                    + ["" if q is None else _fmt(q)]
                )
                rows += 1
    return rows


def _num(text: str, src: str, row: int, col: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise TrackerError(f"{src}: row {row}, field {col}: {text!r} is not a number") from None


def read_frames(path: str | Path, units: str | None) -> Iterator[TrackerFrame]:
    """The frames of a recording CSV (see the module docstring), in metres."""
    src = str(path)
    if units is None:
        raise TrackerError(
            f"{src}: a CSV does not state its units; give --tracker-units mm or m "
            "(rtr capture's raw files are in m; NDI's exports in mm)"
        )
    k = units_factor(units)
    p = Path(path)
    if not p.is_file():
        raise TrackerError(f"{src}: not found")
    with p.open(newline="", encoding="utf-8") as fh:
        reader = csv.DictReader(fh)
        missing = [c for c in COLUMNS if c not in (reader.fieldnames or [])]
        if missing:
            raise TrackerError(
                f"{src}: row 1, field {missing[0]}: column missing; expected {','.join(COLUMNS)}"
            )
        cur: int | None = None
        ts = 0.0
        last_ts: float | None = None
        points: dict[str, np.ndarray] = {}
        tools: dict[str, np.ndarray] = {}
        qual: dict[str, float] = {}
        for rec in reader:
            row = reader.line_num
            frame = int(_num(rec["frame"], src, row, "frame"))
            if cur is not None and frame != cur:
                yield TrackerFrame(ts, cur, points, tools, qual)
                points, tools, qual = {}, {}, {}
            if frame != cur:
                ts = _num(rec["timestamp_s"], src, row, "timestamp_s")
                if last_ts is not None and ts < last_ts:
                    raise TrackerError(
                        f"{src}: row {row}, field timestamp_s: frame {frame} at {ts:.6f} s is "
                        f"before the previous frame's {last_ts:.6f} s (timestamps out of order)"
                    )
                last_ts = ts
            cur = frame
            name = rec["name"]
            xyz = np.array([_num(rec[c], src, row, c) for c in "xyz"]) * k
            far = float(np.linalg.norm(xyz)) if np.all(np.isfinite(xyz)) else 0.0
            if far > MAX_TRACKER_RANGE_M:
                raise TrackerError(
                    f"{src}: row {row}, field x: {name} is {far:.4g} m from the tracker with "
                    f"--tracker-units {units}; no tracker sees that far (at most "
                    f"{MAX_TRACKER_RANGE_M:g} m): "
                    + (
                        "the file is in mm? give --tracker-units mm"
                        if units == "m"
                        else "wrong units?"
                    )
                )
            q_text = rec["quality"].strip()
            qual[name] = _num(q_text, src, row, "quality") if q_text else 0.0
            if rec["kind"] == "point":
                points[name] = xyz
            elif rec["kind"] == "tool":
                quat = np.array([_num(rec[c], src, row, c) for c in ("qx", "qy", "qz", "qw")])
                t = np.full((4, 4), np.nan)
                t[3] = [0, 0, 0, 1]
                if np.all(np.isfinite(quat)):
                    norm = float(np.linalg.norm(quat))
                    if abs(norm - 1.0) > 1e-3:
                        raise TrackerError(
                            f"{src}: row {row}, field qw: quaternion of length {norm:.6g}; a "
                            "rotation's is 1 (order qx, qy, qz, qw)"
                        )
                    t[:3, :3] = Rotation.from_quat(quat).as_matrix()
                    t[:3, 3] = xyz
                tools[name] = t
            else:
                raise TrackerError(
                    f"{src}: row {row}, field kind: {rec['kind']!r}; valid: point, tool"
                )
        if cur is not None:
            yield TrackerFrame(ts, cur, points, tools, qual)


class FileSource:
    """A recording CSV replayed as a tracker (every frame at once, no waiting)."""

    live = False  # frames are not produced in time: none of them is stale

    def __init__(self, path: str | Path, *, units: str | None):
        self.path = str(path)
        self.units = units or "?"
        self._frames = list(read_frames(path, units))  # checked whole before anything moves
        self._i = 0

    def describe(self) -> str:
        return f"file {self.path} ({len(self._frames)} frames, units {self.units}, converted to m)"

    def read(self, timeout_s: float) -> TrackerFrame | None:
        if self._i >= len(self._frames):
            return None
        f = self._frames[self._i]
        self._i += 1
        return f

    def close(self) -> None:
        self._frames = []
