"""Tip compliance at a static equilibrium: the linear map from a small extra tip wrench to
the tip's displacement and rotation.

With the tensions of force-controlled tendons and the lengths of displacement-controlled
ones held, the free unknowns ``θ`` and the taut tendons' tensions ``T`` respond to a
wrench ``w`` through the KKT system ``[A B; G 0] [δθ; δT] = [Jᵀ w; 0]`` (``A = ∂r/∂θ``,
``B = ∂r/∂T``, ``G`` the length constraint, :func:`rtrkit.model.linearisation.linearise`;
``J`` the tip Jacobian over the free unknowns); the compliance is ``J S Jᵀ`` with ``S`` the
θ block of the KKT inverse.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from rtrkit.model.kinematics import link_frames
from rtrkit.model.linearisation import linearise
from rtrkit.model.robot import Robot
from rtrkit.model.statics_result import StaticsResult, _ro

FloatArray = NDArray[np.float64]
__all__ = ["Compliance", "tip_compliance"]


@dataclass(frozen=True)
class Compliance:
    """Tip compliance at an equilibrium.

    matrix: (6, 6) spatial — rows/cols (x, y, z, rot x, rot y, rot z) in the base frame,
    units m/N, m/(N·m), rad/N, rad/(N·m) — or (3, 3) planar (y, z, rot x). Maps a small
    extra tip wrench (force at the tip point, moment) to the tip's displacement and
    rotation, with the tensions of force-controlled tendons and the lengths of
    displacement-controlled ones held. ``free_joints``: 1-based joints that move.
    """

    matrix: FloatArray
    labels: tuple[str, ...]
    free_joints: tuple[int, ...]

    @property
    def translational_stiffness_n_per_m(self) -> FloatArray:
        """Eigenvalues of the inverse of the translational block (inf where rigid)."""
        idx = [i for i, lab in enumerate(self.labels) if not lab.startswith("rot")]
        block = self.matrix[np.ix_(idx, idx)]
        ev = np.linalg.eigvalsh(0.5 * (block + block.T))
        with np.errstate(divide="ignore"):
            out = np.where(
                ev > 1e-15 * max(float(np.abs(ev).max()), 1e-300),
                1.0 / np.maximum(ev, 1e-300),
                np.inf,
            )
        return np.sort(out)


def tip_compliance(robot: Robot, result: StaticsResult) -> Compliance:
    """Tip compliance (6×6 spatial, 3×3 planar) at the equilibrium ``result``."""
    lin = linearise(robot, result)
    prob, free_vars = lin.problem, lin.free_vars
    n = robot.n_joints
    stop = set(result.at_stop)
    p, c = lin.n_free, lin.n_constraints
    frames = link_frames(robot, result.theta_rad)
    tip = frames[-1, :3, 3] + robot.tip_offset_m * frames[-1, :3, 2]
    jt = np.zeros((6, p))
    for col, v in enumerate(free_vars):
        for jj in np.flatnonzero(prob.var_index == v):
            w = frames[jj + 1, :3, robot.axis_index[jj]]
            jt[:3, col] += np.cross(w, tip - frames[jj + 1, :3, 3])
            jt[3:, col] += w
    if p == 0:
        s: NDArray[np.floating] = np.zeros((0, 0))
    else:
        s = lin.solve(np.vstack([np.eye(p), np.zeros((c, p))]), "tip_compliance")[:p]
    full = jt @ s @ jt.T
    if robot.is_planar and robot.groups[0].size == 0:  # all y-joints: the x-z plane
        idx = [0, 2, 4]
        labels: tuple[str, ...] = ("x", "z", "rot y")
    elif robot.is_planar:
        idx = [1, 2, 3]
        labels = ("y", "z", "rot x")
    else:
        idx = list(range(6))
        labels = ("x", "y", "z", "rot x", "rot y", "rot z")
    return Compliance(
        matrix=_ro(full[np.ix_(idx, idx)]),
        labels=labels,
        free_joints=tuple(
            int(j + 1) for j in range(n) if prob.var_index[j] >= 0 and (j + 1) not in stop
        ),
    )
