"""The paper's numbers, recomputed: Table II (ideal lock-aware kinematics)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rtrkit.model import ideal
from rtrkit.model.robot import Robot
from rtrkit.model.state import RobotState

#: Table II of the paper: joint -> (state, angle deg) for case 1 and case 2.
PAPER_TABLE2 = {
    1: {
        7: ("Free", -19.43),
        6: ("Locked", 0.0),
        5: ("Free", -19.43),
        4: ("Locked", 0.0),
        3: ("Locked", 16.0),
        2: ("Locked", 0.0),
        1: ("Free", -19.43),
    },
    2: {
        7: ("Free", -19.43),
        6: ("Locked", 0.0),
        5: ("Locked", 16.0),
        4: ("Locked", 0.0),
        3: ("Locked", 16.0),
        2: ("Locked", 0.0),
        1: ("Free", -19.43),
    },
}
#: Motor tension of t1 that gives −19.43° with the reference parameters (force control; docs/model.md#reference-robots).
TABLE2_TENSION_N = 0.7085


@dataclass(frozen=True)
class Table2Case:
    case: int
    locked: np.ndarray  # (7,) bool
    theta_deg: np.ndarray  # (7,) computed
    paper_theta_deg: np.ndarray  # (7,)


def table2(robot: Robot | None = None, tension_n: float = TABLE2_TENSION_N) -> list[Table2Case]:
    """Both cases of Table II: force control with t1 at ``tension_n``, frictionless."""
    robot = robot or Robot.load("spatial-7")
    out = []
    for case, rows in PAPER_TABLE2.items():
        locks = {j: ang for j, (st, ang) in rows.items() if st == "Locked"}
        state = RobotState.from_locks(robot, locks)
        theta = ideal.force_control_angles(robot, state, [tension_n, 0.0, 0.0, 0.0])
        paper = np.array([rows[j][1] for j in range(1, 8)])
        out.append(Table2Case(case, state.locked.copy(), np.degrees(theta), paper))
    return out
