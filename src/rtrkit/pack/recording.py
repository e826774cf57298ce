"""Recordings the robotics tools open: MCAP files with ROS 2 message types.

:class:`McapRecorder` writes (``mcap`` and ``mcap-ros2-support``, imported when a recorder
opens; no ROS installation needed) these topics, every message stamped on the host's
clock (ns since the epoch; ``header.stamp`` the same time, or the tracker's timestamp for
its frames):

================  ==========================  ============================================
topic             type                        content
================  ==========================  ============================================
``/joint_states`` ``sensor_msgs/JointState``  ``name`` joint1..jointN, ``position`` the
                                              joint angles (rad): the plan's (``rtr run``)
                                              or the fitted per-frame angles (``rtr
                                              capture``); ``effort`` the lock states,
                                              1 locked, 0 free, NaN uncertain
``/tf``           ``tf2_msgs/TFMessage``      the link frames ``base`` -> ``link1``..``linkN``
                                              (each relative to the link before), m
``/tracker/tf``   ``tf2_msgs/TFMessage``      the tracker's raw frame: ``tracker`` -> each
                                              tool (its pose) and each stray marker (its
                                              position, identity rotation), m
``/rosout``       ``rcl_interfaces/Log``      the pack's operations and the capture's steps,
                                              one line each (``name`` rtr.pack or
                                              rtr.capture)
================  ==========================  ============================================

A lab opens the file in Foxglove, converts it to a rosbag2 (``ros2 bag convert``) for RViz,
or reads it with ``rosbags`` (as the tests do).
"""

from __future__ import annotations

import math
import time
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

from rtrkit.model.errors import HardwareError

FloatArray = NDArray[np.float64]

__all__ = ["LOG_INFO", "LOG_WARN", "McapRecorder"]

LOG_INFO, LOG_WARN, LOG_ERROR = 20, 30, 40
_SEP = "=" * 80

_TIME = "int32 sec\nuint32 nanosec\n"
_HEADER = "builtin_interfaces/Time stamp\nstring frame_id\n"
_VECTOR3 = "float64 x\nfloat64 y\nfloat64 z\n"
_QUAT = "float64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1\n"
_TRANSFORM = "Vector3 translation\nQuaternion rotation\n"
_TSTAMPED = "std_msgs/Header header\nstring child_frame_id\nTransform transform\n"


def _defs(main: str, *deps: tuple[str, str]) -> str:
    return main + "".join(f"{_SEP}\nMSG: {name}\n{text}" for name, text in deps)


MSGDEFS: dict[str, str] = {
    "sensor_msgs/msg/JointState": _defs(
        "std_msgs/Header header\nstring[] name\nfloat64[] position\nfloat64[] velocity\n"
        "float64[] effort\n",
        ("std_msgs/Header", _HEADER),
        ("builtin_interfaces/Time", _TIME),
    ),
    "tf2_msgs/msg/TFMessage": _defs(
        "geometry_msgs/TransformStamped[] transforms\n",
        ("geometry_msgs/TransformStamped", _TSTAMPED),
        ("std_msgs/Header", _HEADER),
        ("builtin_interfaces/Time", _TIME),
        ("geometry_msgs/Transform", _TRANSFORM),
        ("geometry_msgs/Vector3", _VECTOR3),
        ("geometry_msgs/Quaternion", _QUAT),
    ),
    "rcl_interfaces/msg/Log": _defs(
        "byte DEBUG=10\nbyte INFO=20\nbyte WARN=30\nbyte ERROR=40\nbyte FATAL=50\n"
        "builtin_interfaces/Time stamp\nuint8 level\nstring name\nstring msg\nstring file\n"
        "string function\nuint32 line\n",
        ("builtin_interfaces/Time", _TIME),
    ),
}


def _stamp(t_s: float) -> dict[str, int]:
    ns = round(t_s * 1e9)
    return {"sec": ns // 1_000_000_000, "nanosec": ns % 1_000_000_000}


def _transform(parent: str, child: str, t: FloatArray, t_s: float) -> dict[str, Any]:
    q = Rotation.from_matrix(t[:3, :3]).as_quat()  # x, y, z, w
    return {
        "header": {"stamp": _stamp(t_s), "frame_id": parent},
        "child_frame_id": child,
        "transform": {
            "translation": {"x": float(t[0, 3]), "y": float(t[1, 3]), "z": float(t[2, 3])},
            "rotation": {"x": float(q[0]), "y": float(q[1]), "z": float(q[2]), "w": float(q[3])},
        },
    }


def lock_effort(locks: str) -> list[float]:
    """The pack's lock string (L/F/? per joint) as JointState efforts (1, 0, NaN)."""
    return [{"L": 1.0, "F": 0.0}.get(c, math.nan) for c in locks]


class McapRecorder:
    """An MCAP file being written at ``path`` (a temporary name; renamed on close)."""

    def __init__(self, path: str | Path):
        try:
            from mcap.writer import CompressionType
            from mcap_ros2.writer import Writer
        except ImportError:  # pragma: no cover - part of the tracker extra
            raise HardwareError(
                "mcap and mcap-ros2-support are not installed: pip install 'rtrkit[tracker]' "
                "to write --record files"
            ) from None
        self.path = Path(path)
        if self.path.is_dir():
            raise HardwareError(f"--record {self.path}: is a folder; give a file name (.mcap)")
        self._tmp = self.path.with_name(f".{self.path.name}.partial")
        self._fh = self._tmp.open("wb")
        self._w = Writer(self._fh, compression=CompressionType.NONE)
        self._schemas = {k: self._w.register_msgdef(k, v) for k, v in MSGDEFS.items()}
        self.counts: dict[str, int] = {}
        self._closed = False

    def _write(self, topic: str, kind: str, msg: dict[str, Any], t_s: float) -> None:
        ns = round(t_s * 1e9)
        self._w.write_message(
            topic,
            self._schemas[kind],
            msg,
            log_time=ns,
            publish_time=ns,
            sequence=self.counts.get(topic, 0),
        )
        self.counts[topic] = self.counts.get(topic, 0) + 1

    def log(
        self, text: str, *, name: str = "rtr.pack", level: int = LOG_INFO, t_s: float | None = None
    ) -> None:
        t = time.time() if t_s is None else t_s
        self._write(
            "/rosout",
            "rcl_interfaces/msg/Log",
            {
                "stamp": _stamp(t),
                "level": level,
                "name": name,
                "msg": text,
                "file": "",
                "function": "",
                "line": 0,
            },
            t,
        )

    def joints(self, theta_rad: Any, locks: str, *, t_s: float | None = None) -> None:
        t = time.time() if t_s is None else t_s
        th = [float(v) for v in np.asarray(theta_rad, dtype=float)]
        self._write(
            "/joint_states",
            "sensor_msgs/msg/JointState",
            {
                "header": {"stamp": _stamp(t), "frame_id": "base"},
                "name": [f"joint{i + 1}" for i in range(len(th))],
                "position": th,
                "velocity": [],
                "effort": lock_effort(locks),
            },
            t,
        )

    def links(self, frames: FloatArray, *, t_s: float | None = None) -> None:
        """Link frames ``T_base_link`` (N+1, 4, 4) as parent -> child transforms."""
        t = time.time() if t_s is None else t_s
        names = ["base", *(f"link{i}" for i in range(1, len(frames)))]
        tfs = [
            _transform(names[i - 1], names[i], np.linalg.inv(frames[i - 1]) @ frames[i], t)
            for i in range(1, len(frames))
        ]
        self._write("/tf", "tf2_msgs/msg/TFMessage", {"transforms": tfs}, t)

    def tracker(self, frame: Any, *, t_s: float | None = None) -> None:
        """A :class:`~rtrkit.pack.tracker.TrackerFrame` (its visible names)."""
        t = time.time() if t_s is None else t_s
        tfs = []
        for name, p in frame.points_m.items():
            if np.all(np.isfinite(p)):
                m = np.eye(4)
                m[:3, 3] = p
                tfs.append(_transform("tracker", name, m, frame.timestamp_s))
        for name, m in frame.tools_m.items():
            if np.all(np.isfinite(m)):
                tfs.append(_transform("tracker", name, m, frame.timestamp_s))
        self._write("/tracker/tf", "tf2_msgs/msg/TFMessage", {"transforms": tfs}, t)

    def close(self, *, complete: bool = True) -> Path:
        """Finish the file; ``complete``: rename it to its name (else it keeps the
        ``.partial`` name, so that nothing looks complete that is not)."""
        if not self._closed:
            self._closed = True
            self._w.finish()
            self._fh.close()
            if complete:
                self._tmp.replace(self.path)
        return self.path if complete else self._tmp

    def __enter__(self) -> McapRecorder:
        return self

    def __exit__(self, exc_type: object, *rest: object) -> None:
        self.close(complete=exc_type is None)


def run_postures_deg(plan: dict[str, Any] | None, n: int) -> dict[int, list[float]]:
    """Step number -> the plan's posture at the end of that step (degrees); step 0 is the
    plan's start. Without a plan (a program alone): empty."""
    if not plan:
        return {}
    out = {0: [float(v) for v in plan["scenario"]["start"]["theta_deg"]]}
    for i, s in enumerate(plan.get("steps", []), start=1):
        out[i] = [float(v) for v in s["theta_deg"]]
    return {k: v for k, v in out.items() if len(v) == n}


def journal_ops(journal: str | Path) -> tuple[str | None, list[dict[str, Any]]]:
    """The latest session's job and its confirmed operations, oldest first: op, verb,
    step, label, confirmed (host time, s), confirmed_by, state (dict or None)."""
    import json
    import sqlite3

    db = sqlite3.connect(f"file:{Path(journal)}?mode=ro", uri=True)
    try:
        row = db.execute("SELECT job FROM sessions ORDER BY id DESC LIMIT 1").fetchone()
        job = None if row is None else row[0]
        rows = db.execute(
            "SELECT op, verb, step, label, confirmed, confirmed_by, state FROM ops"
            " WHERE job = ? ORDER BY op",
            (job,),
        ).fetchall()
    finally:
        db.close()
    keys = ("op", "verb", "step", "label", "confirmed", "confirmed_by", "state")
    ops = []
    for r in rows:
        d = dict(zip(keys, r, strict=True))
        d["state"] = json.loads(d["state"]) if d["state"] else None
        ops.append(d)
    return job, ops


def record_run(
    path: str | Path, journal: str | Path, robot: Any, plan: dict[str, Any] | None
) -> dict[str, int]:
    """Write the MCAP of ``rtr run --record``: from the journal's latest session's job, per
    confirmed operation (at its confirmation time) a ``/rosout`` line, a ``/joint_states``
    (the plan's posture at the end of the operation's step; the pack's lock states) and
    the ``/tf`` link frames of that posture. Returns the message count per topic."""
    from rtrkit.model.kinematics import link_frames

    job, ops = journal_ops(journal)
    n = robot.n_joints
    postures = run_postures_deg(plan, n)
    with McapRecorder(path) as rec:
        for o in ops:
            t = float(o["confirmed"])
            st = o["state"] or {}
            locks = str(st.get("locks", "?" * n))
            rec.log(
                f"op {o['op']} {o['verb']}: {o['label']} (step {o['step']}, job {job}, "
                f"confirmed by {o['confirmed_by']})",
                t_s=t,
            )
            deg = postures.get(int(o["step"] or 0))
            theta = np.radians(deg) if deg is not None else np.full(n, np.nan)
            rec.joints(theta, locks, t_s=t)
            if deg is not None:
                rec.links(link_frames(robot, theta), t_s=t)
        counts = dict(rec.counts)
    return counts
