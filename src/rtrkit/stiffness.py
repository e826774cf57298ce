"""Tip stiffness of lock patterns: the paper's open question "how does the locking
strategy set the stiffness?", answered for a given robot, tension and load.

For each lock pattern the statics equilibrium is solved and the tip compliance
(:func:`rtrkit.statics.tip_compliance`) taken there; the directional stiffness along
axis i is ``1 / C_ii`` (the force along i per unit tip displacement along i, the other
wrench components zero). A pattern whose tip cannot move along i (every joint that could
move it rigidly locked) has infinite stiffness there.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import statics
from .errors import CommandError
from .robot import Robot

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


def plot_stiffness(robot: Robot, rows: Sequence[PatternStiffness], path: str) -> str:
    """Bar chart (log scale) of the translational directional stiffness per pattern."""
    from .plotting import pyplot, save

    plt = pyplot()
    trans = [i for i, lab in enumerate(rows[0].labels) if not lab.startswith("rot")]
    fig, ax = plt.subplots(figsize=(max(6.0, 1.5 * len(rows) + 2), 4.6))
    width = 0.8 / len(trans)
    finite = [
        r.directional_stiffness[i]
        for r in rows
        for i in trans
        if np.isfinite(r.directional_stiffness[i])
    ]
    top = max(finite) * 3 if finite else 1.0
    colors = ["#1b9e77", "#d95f02", "#7570b3"]
    for c, i in enumerate(trans):
        xs = np.arange(len(rows)) + (c - (len(trans) - 1) / 2) * width
        vals = np.array([r.directional_stiffness[i] for r in rows])
        shown = np.where(np.isfinite(vals), vals, top)
        bars = ax.bar(xs, shown, width, label=f"along {rows[0].labels[i]}", color=colors[c % 3])
        for b, v in zip(bars, vals, strict=True):
            if not np.isfinite(v):
                b.set_hatch("//")
                ax.text(
                    b.get_x() + b.get_width() / 2,
                    top,
                    "rigid",
                    ha="center",
                    va="bottom",
                    fontsize=7,
                )
    ax.set_yscale("log")
    ax.set_xticks(np.arange(len(rows)))
    ax.set_xticklabels([f"{r.name}\n({r.n_free} free)" for r in rows], fontsize=8)
    ax.set_ylabel("tip stiffness 1/C_ii (N/m)")
    ax.set_title(f"{robot.name}: tip stiffness by lock pattern")
    ax.grid(True, axis="y", which="both", alpha=0.3)
    ax.legend(fontsize=8)
    return str(save(fig, path))
