"""Robot state: joint angles, lock states, held tendon tensions, last motion of each tendon."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rtrkit.model.errors import CommandError, JointLimitError
from rtrkit.model.robot import TENDON_NAMES, Robot


def _frozen(a: ArrayLike, dtype: Any) -> NDArray[Any]:
    arr = np.array(a, dtype=dtype, copy=True)
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True)
class RobotState:
    """The state the time-phased strategy carries from step to step.

    theta_rad: (n_joints,) joint angles. locked: (n_joints,) bool.
    tension_n: (4,) tension each tendon holds at the motor side (t1..t4); 0 = slack.
    motion_sign: (4,) +1 if the tendon was last pulled in (or never moved), -1 if paid out;
    the statics' friction hysteresis reads it (docs/model.md#friction).
    """

    theta_rad: NDArray[np.float64]
    locked: NDArray[np.bool_]
    tension_n: NDArray[np.float64] = field(default_factory=lambda: _frozen(np.zeros(4), float))
    motion_sign: NDArray[np.int8] = field(default_factory=lambda: _frozen(np.ones(4), np.int8))

    def __post_init__(self) -> None:
        object.__setattr__(self, "theta_rad", _frozen(self.theta_rad, float))
        object.__setattr__(self, "locked", _frozen(self.locked, bool))
        object.__setattr__(self, "tension_n", _frozen(self.tension_n, float))
        object.__setattr__(self, "motion_sign", _frozen(self.motion_sign, np.int8))
        if self.theta_rad.ndim != 1 or self.locked.shape != self.theta_rad.shape:
            raise CommandError(
                f"state: theta_rad {self.theta_rad.shape} and locked {self.locked.shape} "
                "must be 1-D of the same length"
            )
        if self.tension_n.shape != (4,) or self.motion_sign.shape != (4,):
            raise CommandError("state: tension_n and motion_sign need one value per tendon t1..t4")
        if np.any(self.tension_n < 0):
            raise CommandError(
                f"state: tension_n {self.tension_n.tolist()} must be >= 0 (tendons cannot push)"
            )
        if not np.all(np.isin(self.motion_sign, (-1, 1))):
            raise CommandError(f"state: motion_sign {self.motion_sign.tolist()} must be +1 or -1")

    # ---- constructors --------------------------------------------------------------------

    @classmethod
    def straight(cls, robot: Robot, *, locked: bool = True) -> RobotState:
        """The straight robot, every joint locked (or free) at 0, no tension."""
        n = robot.n_joints
        return cls(np.zeros(n), np.full(n, locked))

    @classmethod
    def from_locks(
        cls, robot: Robot, locks_deg: Mapping[int, float], *, theta_deg: ArrayLike | None = None
    ) -> RobotState:
        """Joints ``locks_deg`` (1-based number -> lock angle in degrees) locked; others free.

        Free joints start at ``theta_deg`` (default 0). Lock angles are checked against the limits.
        """
        n = robot.n_joints
        theta = np.zeros(n) if theta_deg is None else np.radians(np.asarray(theta_deg, dtype=float))
        locked = np.zeros(n, dtype=bool)
        for j, ang in locks_deg.items():
            if not 1 <= j <= n:
                raise CommandError(f"lock: joint {j} does not exist; valid joints are 1..{n}")
            theta[j - 1] = np.radians(ang)
            locked[j - 1] = True
        state = cls(theta, locked)
        check_limits(robot, state.theta_rad, what="lock angle")
        return state

    @classmethod
    def from_dict(cls, robot: Robot, data: Mapping[str, Any]) -> RobotState:
        """From the JSON form (:meth:`to_dict`)."""
        try:
            theta = np.radians(np.asarray(data["theta_deg"], dtype=float))
            locked = np.asarray(data.get("locked", [True] * len(theta)), dtype=bool)
            tension = np.asarray(_per_tendon(data.get("tension_n", [0.0] * 4), "tension_n"))
            sign = np.asarray(_per_tendon(data.get("motion_sign", [1] * 4), "motion_sign"))
            tension = tension.astype(float)
            if not np.all(np.isfinite(tension)) or not np.all(np.isin(sign, (-1, 1))):
                raise ValueError(f"tension_n {tension.tolist()}, motion_sign {sign.tolist()}")
            sign = sign.astype(np.int8)
        except (KeyError, TypeError, ValueError) as exc:
            raise CommandError(f"state: malformed ({exc})") from None
        if theta.shape != (robot.n_joints,):
            raise CommandError(
                f"state: theta_deg has {theta.size} values; {robot.name} has {robot.n_joints} joints"
            )
        return cls(theta, locked, tension, sign)

    # ---- views ---------------------------------------------------------------------------

    @property
    def n_joints(self) -> int:
        return int(self.theta_rad.size)

    @property
    def theta_deg(self) -> NDArray[np.float64]:
        return np.degrees(self.theta_rad)

    @property
    def free(self) -> NDArray[np.bool_]:
        return ~self.locked

    def replace(self, **changes: Any) -> RobotState:
        values: dict[str, Any] = {
            "theta_rad": self.theta_rad,
            "locked": self.locked,
            "tension_n": self.tension_n,
            "motion_sign": self.motion_sign,
        }
        values.update(changes)
        return RobotState(**values)

    def to_dict(self) -> dict[str, Any]:
        return {
            "theta_deg": [float(v) for v in self.theta_deg],
            "locked": [bool(v) for v in self.locked],
            "tension_n": {k: float(v) for k, v in zip(TENDON_NAMES, self.tension_n, strict=True)},
            "motion_sign": {k: int(v) for k, v in zip(TENDON_NAMES, self.motion_sign, strict=True)},
        }


def _per_tendon(value: Any, name: str) -> list[Any]:
    """``{"t1": .., "t4": ..}`` (what :meth:`RobotState.to_dict` writes) or a list of 4."""
    if isinstance(value, Mapping):
        unknown = sorted(set(map(str, value)) - set(TENDON_NAMES))
        if unknown:
            raise ValueError(f"{name}: unknown tendon {unknown[0]!r}; valid: t1..t4")
        missing = [k for k in TENDON_NAMES if k not in value]
        if missing:
            raise ValueError(f"{name}: tendon {missing[0]} missing")
        return [value[k] for k in TENDON_NAMES]
    return list(value)


def check_limits(
    robot: Robot, theta_rad: ArrayLike, *, what: str = "joint angle", tol_rad: float = 1e-9
) -> None:
    """Raise :class:`JointLimitError` naming every joint beyond its limit. Never clips."""
    t = np.asarray(theta_rad, dtype=float)
    if not np.all(np.isfinite(t)):
        bad = np.flatnonzero(~np.isfinite(t))
        raise CommandError(
            f"{what} is not finite: joint {int(bad[0]) + 1} at {t[bad[0]]}"
            + (f" (+{bad.size - 1} more)" if bad.size > 1 else "")
        )
    over = np.abs(t) > robot.limit_rad + tol_rad
    if np.any(over):
        idx = np.flatnonzero(over)
        lim_deg = np.degrees(robot.limit_rad)
        more = f" (+{idx.size - 6} more)" if idx.size > 6 else ""
        if np.allclose(lim_deg[idx], lim_deg[idx[0]]):
            parts = ", ".join(f"joint {i + 1} at {np.degrees(t[i]):.3f}°" for i in idx[:6])
            tail = f"; valid range is ±{lim_deg[idx[0]]:.3g}°"
        else:  # per-joint limits: each joint's own
            parts = ", ".join(
                f"joint {i + 1} at {np.degrees(t[i]):.3f}° (valid range ±{lim_deg[i]:.3g}°)"
                for i in idx[:6]
            )
            tail = ""
        raise JointLimitError(
            f"{what} beyond the joint limit: {parts}{more}{tail}",
            joints=[int(i + 1) for i in idx],
            theta_deg=[float(np.degrees(t[i])) for i in idx],
            limit_deg=[float(np.degrees(robot.limit_rad[i])) for i in idx],
        )
