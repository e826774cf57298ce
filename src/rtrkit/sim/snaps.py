"""Snaps in MuJoCo: one joint unlocked under held tensions, recorded in time.

The physics of the synthetic snaps of ``rtr measure-synth --snaps``
(:func:`rtrkit.analysis.calibration.synth.synthesize_snaps` takes :func:`simulate_snap` as
its simulator; the analysis layer may not import MuJoCo). The replay model of
:mod:`rtrkit.export.sim` (every joint a hinge, the locks as switchable equalities, the
tendons force controlled by ``motor`` actuators, the robot file's ``dynamics:`` masses,
inertias and damping, no gravity) starts with every joint of ``theta_lock_rad`` locked,
holds the tensions for ``pre_s`` (the time stamps before the unlock, at rest), then
unlocks ``unlock`` at t = 0 and runs for ``duration_s``. The trajectory is recorded at
every MuJoCo step (``timestep_s``, default :data:`SNAP_TIMESTEP_S`), time measured from
the unlock. MuJoCo's semi-implicit Euler step is first order: against the reduced model of
:mod:`rtrkit.analysis.calibration.dynamics_fit` (exact for one unlocked joint) a snap of
joint 1 of ``paper-prototype`` under 0.6 N differs by at most 0.042° at the replay's
2e-4 s and 0.011° at 5e-5 s, a quarter of it, so the synthetic snaps use 5e-5 s (an
eighth of a 0.25 mm tracker's noise on that angle).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rtrkit.export.sim import Phase, ReplayModel
from rtrkit.model.errors import CommandError
from rtrkit.model.robot import Robot

FloatArray = NDArray[np.float64]

__all__ = ["SNAP_TIMESTEP_S", "simulate_snap"]

#: MuJoCo's time step for snaps (s): see the module docstring.
SNAP_TIMESTEP_S = 5e-5


def simulate_snap(
    robot: Robot,
    theta_lock_rad: ArrayLike,
    tension_n: ArrayLike,
    unlock: Sequence[int],
    *,
    duration_s: float,
    pre_s: float = 0.0,
    timestep_s: float = SNAP_TIMESTEP_S,
) -> tuple[FloatArray, FloatArray]:
    """(time_s (K,), theta_rad (K, n)) of a snap of the joints ``unlock`` (0-based) from the
    locked posture ``theta_lock_rad`` (n,) under tensions ``tension_n`` (4,) N; time 0 is
    the unlock."""
    n = robot.n_joints
    th = np.asarray(theta_lock_rad, dtype=float)
    tension = np.asarray(tension_n, dtype=float)
    if th.shape != (n,) or tension.shape != (4,):
        raise CommandError(f"theta_lock_rad needs shape ({n},), tension_n (4,)")
    if not (duration_s > 0) or not (pre_s >= 0):
        raise CommandError(f"duration_s {duration_s} must be > 0 s and pre_s {pre_s} >= 0 s")
    bad = [j for j in unlock if not 0 <= j < n]
    if bad:
        raise CommandError(f"unlock: joint index {bad[0]} is outside 0..{n - 1}")
    phases = []
    if pre_s > 0:
        phases.append(Phase(duration_s=pre_s, tension_n=tension, kind="hold"))
    phases.append(
        Phase(duration_s=duration_s, tension_n=tension, unlock=tuple(unlock), kind="snap")
    )
    with ReplayModel(
        robot, theta_rad=th, locked=np.ones(n, dtype=bool), timestep_s=timestep_s
    ) as model:
        traj = model.run(phases, record_every=1)
    return np.asarray(traj.time_s - pre_s), np.asarray(traj.theta_rad)
