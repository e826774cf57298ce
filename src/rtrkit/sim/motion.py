"""The replayed motion of a plan as a compact time series: what the viewer and the GIF play.

The planner's motion model (:mod:`rtrkit.viz.viewer.timeline`) takes a snap as a jump to
the free equilibrium; the MuJoCo replay (:mod:`rtrkit.sim.replay`) records what the joints
do: the snap's swing, its overshoot, the neighbours it throws about. :func:`motion_series`
keeps of the replay's trajectory (one sample per MuJoCo step, 60,000 for the demo) the
samples that linear interpolation needs: a sample wherever the joints have moved
``max_step_deg`` (the largest single-joint change, summed along the trajectory) since the
last one kept, at least one every ``max_gap_s``, and every sample where a lock engages or
releases or a phase of the motor program begins; the first and the last. Between two kept
samples no joint's path is longer than ``max_step_deg`` plus one MuJoCo step's motion, so
interpolated angles are within that of the replay's.

The replay's clock is the pack's: its phases are the motor program's commands one after
another with their durations (:func:`rtrkit.sim.replay.schedule`; bends at their
commanded durations unless slowed), so :meth:`MotionSeries.at` takes the same time as
:meth:`rtrkit.viz.viewer.timeline.Timeline.at`; the replay's hold after the last step
lies past the program's end.

``rtr plan`` / ``rtr demo`` write the series of the plan they return (the replay at the
robot file's joint damping) as ``motion.json`` beside ``plan.json`` (:func:`write_motion`);
``rtr view PLAN`` and the plan's ``animation.gif`` play it when it is there
(:func:`load_motion`).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from rtrkit.model.errors import CommandError

if TYPE_CHECKING:
    from rtrkit.sim.replay import ReplayResult

FloatArray = NDArray[np.float64]
MOTION_FILE = "motion.json"
FORMAT = "rtrkit.motion/1"
DEFAULT_MAX_STEP_DEG = 0.5
DEFAULT_MAX_GAP_S = 0.1
__all__ = [
    "DEFAULT_MAX_GAP_S",
    "DEFAULT_MAX_STEP_DEG",
    "MOTION_FILE",
    "MotionSeries",
    "load_motion",
    "motion_series",
    "write_motion",
]


@dataclass(frozen=True)
class MotionSeries:
    """Samples of a replayed motion: ``time_s`` (m,) on the pack's clock, ``theta_rad``
    (m, n), ``locked`` (m, n), ``step`` (m,) 1-based, ``kind`` (m,) the program phase
    (``unlock``, ``unlocked``, ``bend``, ``lock``, ``rail``, ``hold``...), and what produced
    them (``produced_by``, the joint damping of the replay in N·m·s/rad, the sampling
    bounds)."""

    time_s: FloatArray
    theta_rad: FloatArray
    locked: NDArray[np.bool_]
    step: NDArray[np.int64]
    kind: tuple[str, ...]
    produced_by: str
    joint_damping_nms_per_rad: float
    max_step_deg: float
    max_gap_s: float

    @property
    def end_s(self) -> float:
        return float(self.time_s[-1])

    def at(self, t_s: float) -> tuple[FloatArray, NDArray[np.bool_], str, int]:
        """(theta_rad (n,), locked (n,), kind, step) at ``t_s`` (clamped to the series):
        angles interpolated linearly, the rest of the sample at or before ``t_s``."""
        t = min(max(float(t_s), float(self.time_s[0])), self.end_s)
        i = max(int(np.searchsorted(self.time_s, t, side="right")) - 1, 0)
        if i + 1 < self.time_s.size and self.time_s[i + 1] > self.time_s[i]:
            s = (t - self.time_s[i]) / (self.time_s[i + 1] - self.time_s[i])
            theta = self.theta_rad[i] + s * (self.theta_rad[i + 1] - self.theta_rad[i])
        else:
            theta = self.theta_rad[i].copy()
        return theta, self.locked[i].copy(), self.kind[i], int(self.step[i])

    def to_dict(self) -> dict[str, Any]:
        return {
            "format": FORMAT,
            "produced_by": self.produced_by,
            "joint_damping_nms_per_rad": self.joint_damping_nms_per_rad,
            "max_step_deg": self.max_step_deg,
            "max_gap_s": self.max_gap_s,
            "time_s": [round(float(v), 6) for v in self.time_s],
            "theta_deg": [[round(float(v), 5) for v in row] for row in np.degrees(self.theta_rad)],
            "locked": [[int(v) for v in row] for row in self.locked],
            "step": [int(v) for v in self.step],
            "kind": list(self.kind),
        }

    @classmethod
    def from_dict(cls, data: Any, source: str = "motion.json") -> MotionSeries:
        if not isinstance(data, dict) or data.get("format") != FORMAT:
            raise CommandError(f"{source}: not a motion file (format {FORMAT!r} expected)")
        try:
            time_s = np.asarray(data["time_s"], dtype=float)
            theta = np.radians(np.asarray(data["theta_deg"], dtype=float))
            locked = np.asarray(data["locked"], dtype=bool)
            step = np.asarray(data["step"], dtype=np.int64)
            kind = tuple(str(k) for k in data["kind"])
            out = cls(
                time_s,
                theta,
                locked,
                step,
                kind,
                str(data.get("produced_by", "")),
                float(data.get("joint_damping_nms_per_rad", math.nan)),
                float(data.get("max_step_deg", math.nan)),
                float(data.get("max_gap_s", math.nan)),
            )
        except (KeyError, TypeError, ValueError) as exc:
            raise CommandError(f"{source}: malformed motion file ({exc!r})") from None
        m = time_s.size
        if (
            m < 1
            or theta.ndim != 2
            or theta.shape[0] != m
            or locked.shape != theta.shape
            or step.shape != (m,)
            or len(kind) != m
            or np.any(np.diff(time_s) < 0)
        ):
            raise CommandError(
                f"{source}: malformed motion file (time_s, theta_deg, locked, step, kind must "
                "have one row per sample, times non-decreasing)"
            )
        return out


def motion_series(
    res: ReplayResult,
    *,
    max_step_deg: float = DEFAULT_MAX_STEP_DEG,
    max_gap_s: float = DEFAULT_MAX_GAP_S,
) -> MotionSeries:
    """The samples of ``res``'s trajectory that linear interpolation needs (module
    docstring)."""
    if not (max_step_deg > 0 and max_gap_s > 0):
        raise CommandError(
            f"max_step_deg {max_step_deg} and max_gap_s {max_gap_s}: both must be > 0"
        )
    tr = res.trajectory
    th = np.asarray(tr.theta_rad, dtype=float)
    t = np.asarray(tr.time_s, dtype=float)
    lk = np.asarray(tr.locked, dtype=bool)
    phase = np.asarray(tr.phase, dtype=np.int64)
    m = t.size
    travel = np.concatenate([[0.0], np.cumsum(np.abs(np.diff(th, axis=0)).max(axis=1))])
    by_motion = np.floor(travel / math.radians(max_step_deg)).astype(np.int64)
    by_time = np.floor((t - t[0]) / max_gap_s).astype(np.int64)
    keep = np.zeros(m, dtype=bool)
    keep[0] = keep[-1] = True
    keep[1:] |= np.diff(by_motion) != 0
    keep[1:] |= np.diff(by_time) != 0
    keep[1:] |= np.any(lk[1:] != lk[:-1], axis=1) | (phase[1:] != phase[:-1])
    # the sample before a change too, so that the change is a step, not a ramp
    keep[:-1] |= np.any(lk[1:] != lk[:-1], axis=1) | (phase[1:] != phase[:-1])
    idx = np.flatnonzero(keep)
    phases = tr.phases
    rb = res.plan.scenario.robot
    return MotionSeries(
        time_s=t[idx] - t[0],
        theta_rad=th[idx],
        locked=lk[idx],
        step=np.asarray([phases[int(p)].step for p in phase[idx]], dtype=np.int64),
        kind=tuple(phases[int(p)].kind for p in phase[idx]),
        produced_by="rtrkit.sim.motion.motion_series of the MuJoCo replay "
        "(rtrkit.sim.replay.replay) of this plan",
        joint_damping_nms_per_rad=float(rb.dynamics.joint_damping),
        max_step_deg=float(max_step_deg),
        max_gap_s=float(max_gap_s),
    )


def write_motion(series: MotionSeries, path: str | Path) -> Path:
    """Write ``series`` as JSON (``motion.json``); returns the path."""
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    p.write_text(json.dumps(series.to_dict(), separators=(",", ":")), encoding="utf-8")
    return p


def load_motion(path: str | Path) -> MotionSeries | None:
    """The series in ``path`` (a ``motion.json``, or a plan folder holding one); None when
    there is none. A file that is not a motion file: :class:`CommandError`."""
    p = Path(path)
    if p.is_dir():
        p = p / MOTION_FILE
    if not p.is_file():
        return None
    try:
        data = json.loads(p.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise CommandError(f"{p}: not a readable motion file ({exc})") from None
    return MotionSeries.from_dict(data, str(p))
