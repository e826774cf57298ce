"""Joint angles from tracked markers: per-frame least squares through the kinematics.

In each frame the markers, registered into the base frame (``y_m``, m = 1..M), are fitted
by the forward kinematics (docs/model.md#frames, :func:`rtrkit.model.kinematics.link_frames`)

    min_θ Σ_m |T_base_link(m)(θ) · o_m − y_m|²

over the N joint angles, with ``o_m`` the marker's offset in its link's frame; any number
of markers per link (one suffices when it lies off the joint's axis). The Jacobian is
exact: joint j turns every link from j on about its axis ω_j through its origin p_j, so
``∂x_m/∂θ_j = ω_j × (x_m − p_j)`` for the markers of links j..N and zero before. Frames
are solved together (vectorised Gauss-Newton with a step cap of 0.3 rad and per-frame
backtracking, from a given start or from a joint-by-joint grid search: each joint's angle
on a 5° grid that best places its own link's markers, the joints below held); a frame whose normal matrix is
rank-deficient (markers on a joint's axis) is an error naming the joint. Base (link-0)
markers take no part (they are fixed; the registration uses them).

The experiment's posture is the frames' mean angle per joint; the spread (sample
standard deviation over the frames, and the standard error of the mean) is kept, as is
the RMS marker residual of the fit, and the covariance of the mean angles
``σ² ⟨(JᵀJ)⁻¹⟩ / F`` (σ² the marker noise per coordinate, pooled from the residuals over
3M − N degrees of freedom per frame): with few markers per link the estimates of
neighbouring joints are strongly anti-correlated, which the calibration's weighting needs.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rtrkit.analysis.calibration.errors import CalibrationError
from rtrkit.analysis.calibration.registration import twist_jacobian
from rtrkit.model.kinematics import link_frames
from rtrkit.model.robot import Robot

FloatArray = NDArray[np.float64]

__all__ = ["FrameAngles", "fit_frame_angles", "marker_positions", "summarise_frames"]


@dataclass(frozen=True)
class FrameAngles:
    """Per-frame joint angles of one experiment and their summary.

    theta_rad (F, n) per frame; mean_rad (n,), std_rad (n,) (sample std over frames; 0 for
    one frame), sem_rad (n,) = std/√F; residual_rms_m the RMS marker residual over all
    frames (0 for encoder data); iterations of the Gauss-Newton solve; cov_mean_rad2
    (n, n) the covariance of ``mean_rad`` (None where unknown), see :func:`fit_frame_angles`;
    d_mean_d_twist (n, 6) how ``mean_rad`` moves with a small twist of the markers' base
    frame (the registration's error), None for encoder data.
    """

    theta_rad: FloatArray
    mean_rad: FloatArray
    std_rad: FloatArray
    sem_rad: FloatArray
    residual_rms_m: float
    iterations: int
    cov_mean_rad2: FloatArray | None = None
    d_mean_d_twist: FloatArray | None = None

    @property
    def n_frames(self) -> int:
        return int(self.theta_rad.shape[0])


def summarise_frames(
    theta_rad: ArrayLike,
    residual_rms_m: float = 0.0,
    iterations: int = 0,
    cov_mean_rad2: FloatArray | None = None,
) -> FrameAngles:
    """Mean and spread over the frames of per-frame angles (F, n). Without a model
    covariance (encoder data), the mean's covariance is the frames' variance / F on the
    diagonal when there are >= 2 frames with a spread (None otherwise)."""
    th = np.asarray(theta_rad, dtype=float)
    f = th.shape[0]
    std = th.std(axis=0, ddof=1) if f > 1 else np.zeros(th.shape[1])
    if cov_mean_rad2 is None and f > 1 and np.all(std > 0):
        cov_mean_rad2 = np.diag(std**2 / f)
    return FrameAngles(
        th, th.mean(axis=0), std, std / np.sqrt(f), float(residual_rms_m), iterations, cov_mean_rad2
    )


def marker_positions(
    robot: Robot, theta_rad: ArrayLike, link: ArrayLike, offset_m: ArrayLike
) -> FloatArray:
    """Base-frame marker positions (..., M, 3) for angles (..., n); markers on ``link``
    (M,) at ``offset_m`` (M, 3) in their link's frame."""
    frames = link_frames(robot, theta_rad)  # (..., n+1, 4, 4)
    lk = np.asarray(link, dtype=np.int64)
    off = np.asarray(offset_m, dtype=float)
    t = frames[..., lk, :, :]  # (..., M, 4, 4)
    return np.asarray(np.einsum("...mij,mj->...mi", t[..., :3, :3], off) + t[..., :3, 3])


def _residual_and_jacobian(
    robot: Robot, theta: FloatArray, link: NDArray[np.int64], off: FloatArray, y: FloatArray
) -> tuple[FloatArray, FloatArray]:
    frames = link_frames(robot, theta)  # (F, n+1, 4, 4)
    t = frames[:, link]  # (F, M, 4, 4)
    x = np.einsum("fmij,mj->fmi", t[..., :3, :3], off) + t[..., :3, 3]  # (F, M, 3)
    n = robot.n_joints
    pick = np.eye(3)[robot.axis_index]  # (n, 3): column x or y of each joint's frame
    axes = np.einsum("fnij,nj->fni", frames[:, 1:, :3, :3], pick)  # (F, n, 3) ω_j
    org = frames[:, 1:, :3, 3]  # (F, n, 3) p_j
    lever = x[:, :, None, :] - org[:, None, :, :]  # (F, M, n, 3)
    jac = np.cross(np.broadcast_to(axes[:, None], lever.shape), lever)  # (F, M, n, 3)
    moves = np.arange(1, n + 1)[None, :] <= link[:, None]  # (M, n): joint j moves link ≥ j
    jac = jac * moves[None, :, :, None]
    f = theta.shape[0]
    return (x - y).reshape(f, -1), jac.transpose(0, 1, 3, 2).reshape(f, -1, n)


def _chain_start(robot: Robot, lk: NDArray[np.int64], off: FloatArray, y: FloatArray) -> FloatArray:
    """A start for Gauss-Newton: joint by joint from the base, the angle on a 5° grid
    over ±90° that best places the markers of its own link (earlier joints fixed)."""
    f, n = y.shape[0], robot.n_joints
    grid = np.radians(np.arange(-90.0, 90.0 + 1e-9, 5.0))
    theta = np.zeros((f, n))
    for j in range(n):
        sel = lk == j + 1
        trial = np.repeat(theta[:, None, :], grid.size, axis=1)  # (F, G, n)
        trial[:, :, j] = grid[None, :]
        x = marker_positions(robot, trial, lk[sel], off[sel])  # (F, G, m, 3)
        cost = np.sum((x - y[:, None, sel]) ** 2, axis=(2, 3))
        theta[:, j] = grid[np.argmin(cost, axis=1)]
    return theta


def fit_frame_angles(
    robot: Robot,
    link: ArrayLike,
    offset_m: ArrayLike,
    y_base_m: ArrayLike,
    *,
    theta_init_rad: ArrayLike | None = None,
    tol_rad: float = 1e-11,
    max_iter: int = 100,
) -> FrameAngles:
    """Joint angles per frame from markers ``y_base_m`` (F, M, 3) (base frame) on links
    ``link`` (M,) (1..N; link-0 markers are skipped) at ``offset_m`` (M, 3)."""
    lk_all = np.asarray(link, dtype=np.int64)
    keep = lk_all > 0
    lk = lk_all[keep]
    off = np.asarray(offset_m, dtype=float)[keep]
    y = np.asarray(y_base_m, dtype=float)[:, keep]
    f, n = y.shape[0], robot.n_joints
    theta = (
        _chain_start(robot, lk, off, y)
        if theta_init_rad is None
        else np.broadcast_to(np.asarray(theta_init_rad, dtype=float), (f, n)).copy()
    )
    r, jac = _residual_and_jacobian(robot, theta, lk, off, y)
    cost = np.einsum("fi,fi->f", r, r)
    iterations = 0
    for it in range(1, max_iter + 1):
        iterations = it
        jtj = np.einsum("fik,fil->fkl", jac, jac)
        jtr = np.einsum("fik,fi->fk", jac, r)
        scale = np.sqrt(np.einsum("fkk->fk", jtj))
        if np.any(scale.min(axis=1) <= 1e-12 * np.maximum(scale.max(axis=1), 1e-300)):
            bad = int(np.argmin(scale.min(axis=0))) + 1
            raise CalibrationError(
                f"joint {bad}: no marker moves with it (give link {bad} a marker off its axis)"
            )
        cond = np.linalg.cond(jtj / scale[:, :, None] / scale[:, None, :])
        if np.any(~np.isfinite(cond) | (cond > 1e12)):
            raise CalibrationError(
                "the markers do not determine every joint angle (a marker on a joint's axis?); "
                "add markers off the axes"
            )
        step = -np.linalg.solve(jtj, jtr[..., None])[..., 0]
        if np.abs(step).max() <= tol_rad:  # the full Gauss-Newton step: converged
            break
        big = np.abs(step).max(axis=1, keepdims=True)
        step *= np.minimum(1.0, 0.3 / np.maximum(big, 1e-300))
        alpha = np.ones((f, 1))
        for _ in range(30):
            trial = theta + alpha * step
            r_t, _ = _residual_and_jacobian(robot, trial, lk, off, y)
            c_t = np.einsum("fi,fi->f", r_t, r_t)
            worse = c_t > cost * (1 + 1e-12) + 1e-30
            if not np.any(worse):
                break
            alpha[worse] *= 0.5
        theta = theta + alpha * step
        r, jac = _residual_and_jacobian(robot, theta, lk, off, y)
        cost = np.einsum("fi,fi->f", r, r)
    else:
        raise CalibrationError(
            f"the per-frame joint-angle fit did not converge in {max_iter} iterations "
            f"(largest last step {np.abs(step).max():.3g} rad); the markers do not fit the "
            f"robot's geometry ({robot.name}, pitch {robot.pitch_m:g} m): are the marker "
            "coordinates or offsets in another unit (metres expected; did you mean mm?)"
        )
    theta = np.mod(theta + np.pi, 2 * np.pi) - np.pi  # the same posture, angles in [−π, π)
    m = max(lk.size, 1)
    rms = float(np.sqrt(np.mean(cost) / m))
    # covariance of the mean angles: per frame σ² (JᵀJ)⁻¹ (the Gauss-Newton normal matrix),
    # σ² the marker noise per coordinate pooled from the residuals; averaged over the
    # frames and divided by F. (Neighbouring joints' estimates are anti-correlated when a
    # link has few markers; the fit weights by this covariance, not by the spread alone.)
    dof = f * (3 * lk.size - n)
    sigma2 = float(np.sum(cost) / dof) if dof > 0 else 0.0
    jtj = np.einsum("fik,fil->fkl", jac, jac)
    inv = np.linalg.inv(jtj)
    cov = sigma2 * inv.mean(axis=0) / f if sigma2 > 0 else None
    # a registration error (ω, v) moves every registered marker by ω × y + v: the angles by
    # (JᵀJ)⁻¹Jᵀ [−[y]×, I] (the least-squares estimate's response), averaged over frames
    dy = twist_jacobian(y).reshape(f, -1, 6)  # (F, 3M, 6)
    g = np.einsum("fkl,fil,fij->kj", inv, jac, dy) / f
    fa = summarise_frames(theta, rms, iterations, cov)
    return FrameAngles(
        fa.theta_rad,
        fa.mean_rad,
        fa.std_rad,
        fa.sem_rad,
        fa.residual_rms_m,
        fa.iterations,
        fa.cov_mean_rad2,
        g,
    )
