"""Tip stiffness of lock patterns: the paper's open question "how does the locking
strategy set the stiffness?", answered for a given robot, tension and load.

For each lock pattern the statics equilibrium is solved and the tip compliance
(:func:`rtrkit.model.statics.tip_compliance`) taken there; the directional stiffness along
axis i is ``1 / C_ii`` (the force along i per unit tip displacement along i, the other
wrench components zero). A pattern whose tip cannot move along i (every joint that could
move it rigidly locked) has infinite stiffness there.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rtrkit.model import statics
from rtrkit.model.errors import CommandError
from rtrkit.model.robot import Robot

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class PatternStiffness:
    """One lock pattern's equilibrium and tip stiffness.

    name: label; locks_deg: 1-based joint -> lock angle; labels: compliance axes;
    compliance: (3, 3) planar (y, z, rot x) or (6, 6) spatial; directional_stiffness:
    ``1 / C_ii`` per axis (N/m for forces, N·m/rad for moments; inf = rigid there).
    """

    name: str
    locks_deg: Mapping[int, float]
    result: statics.StaticsResult
    labels: tuple[str, ...]
    compliance: FloatArray
    directional_stiffness: FloatArray

    @property
    def n_free(self) -> int:
        return len(self.result.theta_rad) - len(self.locks_deg)


def default_patterns(robot: Robot) -> dict[str, dict[int, float]]:
    """A representative set: all free, distal half / proximal half locked, every other
    joint of each group locked, all but the distal joint of each group locked."""
    n = robot.n_joints
    half = n // 2
    out: dict[str, dict[int, float]] = {"all free": {}}
    out["proximal half locked"] = {j: 0.0 for j in range(1, half + 1)}
    out["distal half locked"] = {j: 0.0 for j in range(n - half + 1, n + 1)}
    alt = {}
    for g in (0, 1):
        idx = robot.groups[g]
        for i, j in enumerate(idx):
            if i % 2 == 1:
                alt[int(j) + 1] = 0.0
    out["every other locked"] = alt
    keep = {int(robot.groups[g][-1]) + 1 for g in (0, 1) if robot.groups[g].size}
    out["only distal free"] = {j: 0.0 for j in range(1, n + 1) if j not in keep}
    return out


def lock_pattern_stiffness(
    robot: Robot,
    patterns: Mapping[str, Mapping[int, float]],
    *,
    tension_n: ArrayLike | None = None,
    tip_force_n: ArrayLike | None = None,
    mu: float | None = None,
) -> list[PatternStiffness]:
    """Solve each pattern (1-based joint -> lock angle, degrees) and take its tip stiffness."""
    out = []
    n = robot.n_joints
    for name, locks in patterns.items():
        locked = np.zeros(n, dtype=bool)
        theta = np.zeros(n)
        for j, ang in locks.items():
            if not 1 <= int(j) <= n:
                raise CommandError(
                    f"pattern {name!r}: joint {j} does not exist; valid joints are 1..{n}"
                )
            locked[int(j) - 1] = True
            theta[int(j) - 1] = np.radians(float(ang))
        res = statics.solve(
            robot, locked, theta, tension_n=tension_n, tip_force_n=tip_force_n, mu=mu
        )
        comp = statics.tip_compliance(robot, res)
        diag = np.diag(comp.matrix)
        with np.errstate(divide="ignore"):
            stiff = np.where(diag > 1e-300, 1.0 / np.where(diag > 1e-300, diag, 1.0), np.inf)
        out.append(
            PatternStiffness(
                name=name,
                locks_deg=dict(locks),
                result=res,
                labels=comp.labels,
                compliance=comp.matrix,
                directional_stiffness=stiff,
            )
        )
    return out
