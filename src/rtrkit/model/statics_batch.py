"""Many statics load cases of one robot and lock pattern in one compiled loop.

:func:`solve_batch` validates once (:func:`rtrkit.model.statics_problem._build` on the
first case), then hands the kernel's ``solve_many`` arrays of tensions, tip forces,
available tendon lengths and start angles; with ``warm_start`` each case starts from the
previous solution (continuation along a sweep). Failures are reported per case.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rtrkit.model import _statics_kernel as _k
from rtrkit.model.errors import CommandError, ConvergenceError
from rtrkit.model.kinematics import tip_pose_batch
from rtrkit.model.robot import Robot
from rtrkit.model.statics_problem import _build, antagonist_conflict
from rtrkit.model.tendons import straight_lengths

FloatArray = NDArray[np.float64]
__all__ = ["BatchStaticsResult", "solve_batch"]


@dataclass(frozen=True)
class BatchStaticsResult:
    """B equilibria of one robot and lock pattern.

    theta_rad (B, n); tension_n (B, 4) motor side; tip_position_m (B, 3); residual_nm (B,);
    converged (B,) bool; status (B,) kernel status codes (0 = converged, see
    :data:`rtrkit._statics_kernel.STATUS_TEXT`); at_stop (B, n) bool; slack (B, 4) bool;
    iterations (B,); ``warm_start`` says whether case i started from case i-1.
    """

    theta_rad: FloatArray
    tension_n: FloatArray
    tip_position_m: FloatArray
    residual_nm: FloatArray
    converged: NDArray[np.bool_]
    status: NDArray[np.int64]
    at_stop: NDArray[np.bool_]
    slack: NDArray[np.bool_]
    iterations: NDArray[np.int64]
    mu: float
    tol: float
    force_frame: str
    warm_start: bool

    def __len__(self) -> int:
        return int(self.theta_rad.shape[0])


def _batch_arg(value: ArrayLike | None, b: int | None, width: int, name: str) -> FloatArray | None:
    if value is None:
        return None
    arr = np.asarray(value, dtype=float)
    if not np.all(np.isfinite(arr)):
        raise CommandError(f"{name}: contains non-finite values")
    if arr.ndim == 1:
        if arr.shape != (width,):
            raise CommandError(f"{name}: shape {arr.shape}; expected ({width},) or (B, {width})")
        return arr[None, :]
    if arr.ndim != 2 or arr.shape[1] != width or (b is not None and arr.shape[0] not in (1, b)):
        raise CommandError(f"{name}: shape {arr.shape}; expected (B, {width})")
    return arr


def solve_batch(
    robot: Robot,
    locked: ArrayLike,
    theta_lock_rad: ArrayLike,
    *,
    tension_n: ArrayLike | None = None,
    displacement_m: Mapping[int, ArrayLike] | None = None,
    tip_force_n: ArrayLike | None = None,
    theta_init_rad: ArrayLike | None = None,
    warm_start: bool = True,
    raise_on_failure: bool = False,
    **kwargs: Any,
) -> BatchStaticsResult:
    """Many load cases of one robot and lock pattern in one compiled loop.

    tension_n (B, 4) or (4,); displacement_m {tendon: (B,) or scalar}; tip_force_n (B, 3) or
    (3,); theta_init_rad (B, n) or (n,). Other keywords as :func:`solve` (motion_sign, mu,
    force_frame, gravity_m_s2, link_mass_kg, tol, max_iter). ``warm_start``: continuation,
    each case starts from the previous solution (order sweeps smoothly). Failed cases are
    reported per case (``converged``); ``raise_on_failure`` raises instead.
    """
    t_arr = _batch_arg(tension_n, None, 4, "tension_n")
    f_arr = _batch_arg(tip_force_n, None, 3, "tip_force_n")
    i_arr = _batch_arg(theta_init_rad, None, robot.n_joints, "theta_init_rad")
    d_arr = {
        int(k): np.atleast_1d(np.asarray(v, dtype=float)) for k, v in (displacement_m or {}).items()
    }
    sizes = [a.shape[0] for a in (t_arr, f_arr, i_arr) if a is not None] + [
        v.size for v in d_arr.values()
    ]
    b = max(sizes) if sizes else 1
    for s in sizes:
        if s not in (1, b):
            raise CommandError(
                f"batch inputs have {sorted(set(sizes))} cases; give one size B (or 1)"
            )
    t0 = None if t_arr is None else t_arr[0]
    f0 = None if f_arr is None else f_arr[0]
    prob = _build(
        robot,
        locked,
        theta_lock_rad,
        tension_n=t0,
        displacement_m={k: float(v[0]) for k, v in d_arr.items()},
        tip_force_n=f0,
        theta_init_rad=None if i_arr is None else i_arr[0],
        motion_sign=kwargs.pop("motion_sign", None),
        mu=kwargs.pop("mu", None),
        force_frame=kwargs.pop("force_frame", "world"),
        gravity_m_s2=kwargs.pop("gravity_m_s2", None),
        link_mass_kg=kwargs.pop("link_mass_kg", 0.0),
        tol=kwargs.pop("tol", 1e-10),
        max_iter=kwargs.pop("max_iter", 100),
        payload=kwargs.pop("payload", None),
    )
    if kwargs:
        raise CommandError(f"solve_batch: unknown keyword(s) {sorted(kwargs)}")
    n = robot.n_joints
    tensions = np.ascontiguousarray(
        np.broadcast_to(prob.tension0 if t_arr is None else t_arr, (b, 4)), dtype=float
    ).copy()
    if np.any(tensions < 0):
        raise CommandError("tension_n: tensions must be >= 0 (a tendon cannot push)")
    forces = np.ascontiguousarray(
        np.broadcast_to(prob.force if f_arr is None else f_arr, (b, 3)), dtype=float
    ).copy()
    avails = np.broadcast_to(straight_lengths(robot), (b, 4)).copy()
    for k, v in d_arr.items():
        avails[:, k] -= np.broadcast_to(v, (b,))
    if i_arr is None:
        thetas = np.broadcast_to(prob.theta0, (b, n)).copy()
    else:
        thetas = np.broadcast_to(i_arr, (b, n)).copy()
        rigid = prob.var_index < 0
        thetas[:, rigid] = prob.theta_lock[rigid]
    var_states = np.zeros((b, prob.nvar), dtype=np.int64)
    disp_states = np.broadcast_to(prob.disp_state0, (b, 4)).copy()
    infos = np.zeros((b, 3))
    status = np.zeros(b, dtype=np.int64)
    _k.solve_many(
        thetas,
        tensions,
        forces,
        avails,
        prob.ip,
        prob.fp,
        var_states,
        disp_states,
        infos,
        status,
        bool(warm_start),
    )
    if raise_on_failure and np.any(status != 0):
        i = int(np.flatnonzero(status != 0)[0])
        target = prob.disp_target.copy()
        for k, v in d_arr.items():
            target[k] = float(np.broadcast_to(v, (b,))[i])
        cause = antagonist_conflict(target) or _k.STATUS_TEXT[int(status[i])]
        raise ConvergenceError(
            f"batch statics of {robot.name}, case {i}: {cause}",
            residual=float(infos[i, 0]),
            best=thetas[i].copy(),
            iterations=int(infos[i, 1]),
        )
    pos, _ = tip_pose_batch(robot, thetas)
    at_stop = np.zeros((b, n), dtype=bool)
    has_var = prob.var_index >= 0
    if prob.nvar:
        at_stop[:, has_var] = var_states[:, prob.var_index[has_var]] != 0
    return BatchStaticsResult(
        theta_rad=thetas,
        tension_n=tensions,
        tip_position_m=pos,
        residual_nm=infos[:, 0].copy(),
        converged=status == 0,
        status=status,
        at_stop=at_stop,
        slack=disp_states == 2,
        iterations=infos[:, 1].astype(np.int64),
        mu=prob.mu,
        tol=prob.tol,
        force_frame=prob.force_frame,
        warm_start=bool(warm_start),
    )
