"""Forward kinematics of link frames, tendon holes and the tip.

Frames (MODEL.md): ``T_0_1 = Trans(0,0,d3) · Rot(a1, θ1)`` and
``T_n_n+1 = Trans(0,0,L) · Rot(a_{n+1}, θ_{n+1})``; the tip point P is
``(0, 0, tip_offset)`` in frame N.

Two formulations are kept on purpose:

* :func:`link_frames` multiplies explicit 4×4 homogeneous matrices (the paper's
  ``∏ T(θ_i)``); it is the reference, returns every frame, and is vectorised
  over any batch shape.
* :func:`tip_pose_batch` is the fast path for millions of configurations: it keeps
  only the rotation columns and the position, using that ``R · Rot_x(θ)`` changes
  just columns y and z (``y' = c y + s z``, ``z' = −s y + c z``) and
  ``R · Rot_y(θ)`` just x and z (``x' = c x − s z``, ``z' = s x + c z``). With the
  optional ``numba`` extra it runs compiled; otherwise in cache-sized numpy chunks.

Planar robots (all x-joints) move in the base y-z plane. Their *heading* is the
angle of the tip's z axis from the base +z axis, positive toward −y, so that it
equals the sum of the joint angles (``heading = atan2(−z_y, z_z)``).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .errors import CommandError
from .robot import Robot
from .tendons import HOLE_XY_UNIT

FloatArray = NDArray[np.float64]


def elementary_rotation(axis_index: ArrayLike, theta_rad: ArrayLike) -> FloatArray:
    """``Rot(a, θ)`` for axis 0 (x) or 1 (y); shape (..., 3, 3) broadcasting both."""
    a = np.asarray(axis_index)
    t = np.asarray(theta_rad, dtype=float)
    a, t = np.broadcast_arrays(a, t)
    c, s = np.cos(t), np.sin(t)
    one, zero = np.ones_like(t), np.zeros_like(t)
    rx = np.stack([one, zero, zero, zero, c, -s, zero, s, c], axis=-1)
    ry = np.stack([c, zero, s, zero, one, zero, -s, zero, c], axis=-1)
    out = np.where((a == 0)[..., None], rx, ry)
    return out.reshape((*t.shape, 3, 3))


def _check_theta(robot: Robot, theta_rad: ArrayLike) -> FloatArray:
    t = np.asarray(theta_rad, dtype=float)
    if t.ndim == 0 or t.shape[-1] != robot.n_joints:
        raise CommandError(
            f"joint angles have shape {t.shape}; expected (..., {robot.n_joints}) for {robot.name}"
        )
    return t


def link_frames(robot: Robot, theta_rad: ArrayLike) -> FloatArray:
    """Homogeneous transforms ``T_base_link`` of links 0..N.

    theta_rad: (..., n_joints). Returns (..., n_joints + 1, 4, 4); index 0 is the base.
    """
    t = _check_theta(robot, theta_rad)
    batch = t.shape[:-1]
    n = robot.n_joints
    rot = elementary_rotation(robot.axis_index, t)  # (..., n, 3, 3)
    local = np.zeros((*batch, n, 4, 4))
    local[..., :3, :3] = rot
    local[..., 2, 3] = robot.pitch_m
    local[..., 0, 2, 3] = robot.d3
    local[..., 3, 3] = 1.0
    frames = np.empty((*batch, n + 1, 4, 4))
    frames[..., 0, :, :] = np.eye(4)
    for i in range(n):
        frames[..., i + 1, :, :] = frames[..., i, :, :] @ local[..., i, :, :]
    return frames


def tip_transform(robot: Robot, theta_rad: ArrayLike) -> FloatArray:
    """``T_base_tip`` (..., 4, 4): frame N translated to the tip point."""
    frames = link_frames(robot, theta_rad)
    last = frames[..., -1, :, :].copy()
    last[..., :3, 3] += robot.tip_offset_m * last[..., :3, 2]
    return last


def hole_positions(robot: Robot, theta_rad: ArrayLike) -> FloatArray:
    """Base-frame position of every tendon hole: (..., n_joints + 1, 4, 3).

    Link 0 (base) holes lie at z = 0 of frame 0, link n ≥ 1 holes at z = d1 of frame n.
    """
    frames = link_frames(robot, theta_rad)
    n = robot.n_joints
    local = np.zeros((n + 1, 4, 4))
    local[:, :, :2] = robot.r * HOLE_XY_UNIT
    local[1:, :, 2] = robot.d1
    local[:, :, 3] = 1.0
    # (..., n+1, 4, 4) @ (n+1, 4, 4)^T -> positions
    pts = np.einsum("...lij,lhj->...lhi", frames, local)
    return pts[..., :3]


def tip_heading_rad(z_axis: ArrayLike) -> FloatArray:
    """Planar heading of a tip z axis (..., 3): ``atan2(−z_y, z_z)`` (= Σθ for x-joints)."""
    z = np.asarray(z_axis, dtype=float)
    return np.arctan2(-z[..., 1], z[..., 2])


# ---- fast batched tip pose -----------------------------------------------------------------


def _tip_pose_numpy(
    theta: FloatArray, axis_index: NDArray[np.int64], d3: float, pitch: float, tip: float
) -> tuple[FloatArray, FloatArray]:
    """Column-update FK over a 2-D batch (batch, n). Returns (batch, 3) and (batch, 3, 3)."""
    b, n = theta.shape
    rot = np.empty((b, 3, 3))
    pos = np.empty((b, 3))
    chunk = 16384
    c_all = np.cos(theta)
    s_all = np.sin(theta)
    for lo in range(0, b, chunk):
        hi = min(lo + chunk, b)
        m = hi - lo
        cx = np.zeros((3, m))
        cy = np.zeros((3, m))
        cz = np.zeros((3, m))
        cx[0] = 1.0
        cy[1] = 1.0
        cz[2] = 1.0
        p = np.zeros((3, m))
        for j in range(n):
            p += (d3 if j == 0 else pitch) * cz
            c = c_all[lo:hi, j]
            s = s_all[lo:hi, j]
            if axis_index[j] == 0:
                cy, cz = c * cy + s * cz, c * cz - s * cy
            else:
                cx, cz = c * cx - s * cz, s * cx + c * cz
        p += tip * cz
        pos[lo:hi] = p.T
        rot[lo:hi, :, 0] = cx.T
        rot[lo:hi, :, 1] = cy.T
        rot[lo:hi, :, 2] = cz.T
    return pos, rot


_numba_kernel: Callable[..., Any] | None = None
_numba_tried = False


def _get_numba_kernel() -> Callable[..., Any] | None:
    global _numba_kernel, _numba_tried
    if _numba_tried:
        return _numba_kernel
    _numba_tried = True
    try:
        import numba  # type: ignore[import-not-found]
    except ImportError:
        return None

    @numba.njit(cache=True, fastmath=True, nogil=True)
    def kernel(theta, axis_index, d3, pitch, tip, pos, rot):  # pragma: no cover - compiled
        b, n = theta.shape
        for i in range(b):
            x0, x1, x2 = 1.0, 0.0, 0.0
            y0, y1, y2 = 0.0, 1.0, 0.0
            z0, z1, z2 = 0.0, 0.0, 1.0
            p0, p1, p2 = 0.0, 0.0, 0.0
            for j in range(n):
                step = d3 if j == 0 else pitch
                p0 += step * z0
                p1 += step * z1
                p2 += step * z2
                c = np.cos(theta[i, j])
                s = np.sin(theta[i, j])
                if axis_index[j] == 0:
                    y0, y1, y2, z0, z1, z2 = (
                        c * y0 + s * z0,
                        c * y1 + s * z1,
                        c * y2 + s * z2,
                        c * z0 - s * y0,
                        c * z1 - s * y1,
                        c * z2 - s * y2,
                    )
                else:
                    x0, x1, x2, z0, z1, z2 = (
                        c * x0 - s * z0,
                        c * x1 - s * z1,
                        c * x2 - s * z2,
                        s * x0 + c * z0,
                        s * x1 + c * z1,
                        s * x2 + c * z2,
                    )
            pos[i, 0] = p0 + tip * z0
            pos[i, 1] = p1 + tip * z1
            pos[i, 2] = p2 + tip * z2
            rot[i, 0, 0] = x0
            rot[i, 1, 0] = x1
            rot[i, 2, 0] = x2
            rot[i, 0, 1] = y0
            rot[i, 1, 1] = y1
            rot[i, 2, 1] = y2
            rot[i, 0, 2] = z0
            rot[i, 1, 2] = z1
            rot[i, 2, 2] = z2

    _numba_kernel = kernel
    return kernel


def has_compiled_kernels() -> bool:
    """True when the optional ``numba`` extra is installed and the kernels compile."""
    return _get_numba_kernel() is not None


def tip_pose_batch(
    robot: Robot, theta_rad: ArrayLike, *, backend: str = "auto"
) -> tuple[FloatArray, FloatArray]:
    """Tip position (..., 3) and orientation ``R_base_tip`` (..., 3, 3) for a batch.

    ``backend``: ``"auto"`` (numba when installed), ``"numba"`` or ``"numpy"``.
    """
    t = _check_theta(robot, theta_rad)
    batch = t.shape[:-1]
    flat = np.ascontiguousarray(t.reshape(-1, robot.n_joints))
    axis = np.ascontiguousarray(robot.axis_index, dtype=np.int64)
    kernel = _get_numba_kernel() if backend in ("auto", "numba") else None
    if backend == "numba" and kernel is None:
        raise CommandError(
            "backend 'numba' asked for, but numba is not installed (pip install rtrkit[fast])"
        )
    if backend not in ("auto", "numba", "numpy"):
        raise CommandError(f"backend {backend!r} is unknown; valid: auto, numba, numpy")
    if kernel is not None:
        pos = np.empty((flat.shape[0], 3))
        rot = np.empty((flat.shape[0], 3, 3))
        kernel(flat, axis, robot.d3, robot.pitch_m, robot.tip_offset_m, pos, rot)
    else:
        pos, rot = _tip_pose_numpy(flat, axis, robot.d3, robot.pitch_m, robot.tip_offset_m)
    return pos.reshape((*batch, 3)), rot.reshape((*batch, 3, 3))


def tip_position(robot: Robot, theta_rad: ArrayLike) -> FloatArray:
    """Tip position (..., 3) in the base frame."""
    return tip_pose_batch(robot, theta_rad)[0]


# ---- TDRs and divisions ---------------------------------------------------------------------


def joint_angles_from_segments(robot: Robot, segment_theta_rad: ArrayLike) -> FloatArray:
    """Expand per-segment angles of a TDR into joint angles.

    segment_theta_rad: (..., n_segments, 2) — per segment, the common angle of its x-joints
    and of its y-joints — or (..., n_segments) for a planar robot. Returns (..., n_joints).
    """
    if robot.segments is None:
        raise CommandError(f"{robot.name} is an RTR (segments: null); give joint angles directly")
    s = np.asarray(segment_theta_rad, dtype=float)
    nseg = len(robot.segments)
    if s.ndim >= 1 and s.shape[-1] == nseg and (robot.is_planar or s.ndim == 1):
        s = np.stack([s, s], axis=-1)
    if s.shape[-2:] != (nseg, 2):
        raise CommandError(
            f"segment angles have shape {s.shape}; expected (..., {nseg}, 2) or (..., {nseg})"
        )
    seg = robot.segment_index
    return s[..., seg, robot.axis_index]
