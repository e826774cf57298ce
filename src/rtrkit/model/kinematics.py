"""Forward kinematics of link frames, tendon holes and the tip.

Frames (docs/model.md#frames): ``T_0_1 = Trans(0,0,d3) · Rot(a1, θ1)`` and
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
  optional ``numba`` extra it runs compiled (blocks of configurations in
  structure-of-arrays form, with a vectorisable fdlibm sin/cos, so that one core does
  tens of millions of 7-joint poses per second; see docs/performance-fk.md);
  otherwise in cache-sized numpy chunks.

Planar robots (all x-joints) move in the base y-z plane. Their *heading* is the
angle of the tip's z axis from the base +z axis, positive toward −y, so that it
equals the sum of the joint angles (``heading = atan2(−z_y, z_z)``).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rtrkit.model._jit import call_with_notice, numba_available
from rtrkit.model.errors import CommandError
from rtrkit.model.robot import Robot
from rtrkit.model.tendons import HOLE_XY_UNIT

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

#: Configurations per block of the compiled kernel: its n + 12 work rows of this length stay
#: in L1/L2 while the block is processed.
_BLOCK = 128
#: Beyond this |θ| (rad), or for a non-finite θ, the kernel reduces θ by libm first: the
#: two-constant Cody–Waite reduction below is exact only while k·PIO2_HI is (|k| < 2**20).
_SINCOS_MAX_ABS_RAD = 1.0e5
# fdlibm's reduction constants and its __kernel_sin / __kernel_cos minimax coefficients on
# [−π/4, π/4] (error < 1 ulp there); see the kernel's docstring.
_INV_PIO2 = 6.36619772367581382433e-01
_PIO2_HI = 1.57079632673412561417e00  # first 33 bits of π/2
_PIO2_LO = 6.07710050650619224932e-11  # π/2 − _PIO2_HI
_S = (
    -1.66666666666666324348e-01,
    8.33333333332248946124e-03,
    -1.98412698298579493134e-04,
    2.75573137070700676789e-06,
    -2.50507602534068634195e-08,
    1.58969099521155010221e-10,
)
_C = (
    4.16666666666666019037e-02,
    -1.38888888888741095749e-03,
    2.48015872894767294178e-05,
    -2.75573143513906633035e-07,
    2.08757232129817482790e-09,
    -1.13596475577881948265e-11,
)
# Fast-math flags without 'reassoc' (which would undo the Cody–Waite and fdlibm
# compensations) and without 'nnan'/'ninf' (so the range check sees NaN and ±inf).
_FASTMATH = {"contract", "arcp", "nsz", "afn"}


def _get_numba_kernel() -> Callable[..., Any] | None:
    # ``sincos`` is a module global, not a closure cell of ``kernel``: numba keys its cache
    # on the pickled closure cells, and a dispatcher pickles differently in every process,
    # so a captured ``sincos`` made every process compile the kernel again (a cache miss)
    global _numba_kernel, _numba_tried, sincos
    if _numba_tried:
        return _numba_kernel
    _numba_tried = True
    if not numba_available():
        return None
    import numba  # type: ignore[import-not-found]

    sincos = _numba_sincos(numba)
    kernel = _numba_fk_kernel(numba)
    _numba_kernel = kernel
    return kernel


def _numba_sincos(numba: Any) -> Callable[..., Any]:
    """The compiled sin/cos pair of the FK kernel (fdlibm polynomials after Cody–Waite)."""
    inv_pio2, pio2_hi, pio2_lo = _INV_PIO2, _PIO2_HI, _PIO2_LO
    s1, s2, s3, s4, s5, s6 = _S
    c1, c2, c3, c4, c5, c6 = _C

    @numba.njit(fastmath=_FASTMATH, inline="always", cache=True)
    def sincos(x):  # pragma: no cover - compiled
        # Quadrant k = rint(x·2/π), reduced y = x − k·π/2 in [−π/4, π/4] (two-part π/2).
        k = np.rint(x * inv_pio2)
        y = (x - k * pio2_hi) - k * pio2_lo
        z = y * y
        sin_y = y + y * z * (s1 + z * (s2 + z * (s3 + z * (s4 + z * (s5 + z * s6)))))
        hz = 0.5 * z
        w = 1.0 - hz
        cos_y = w + (
            ((1.0 - w) - hz) + z * (z * (c1 + z * (c2 + z * (c3 + z * (c4 + z * (c5 + z * c6))))))
        )
        q = np.int64(k) & 3
        odd = (q & 1) == 1
        sin_sign = 1.0 - (q & 2)
        cos_sign = 1.0 - ((q + 1) & 2)
        return sin_sign * (cos_y if odd else sin_y), cos_sign * (sin_y if odd else cos_y)

    return sincos  # type: ignore[no-any-return]


def _numba_fk_kernel(numba: Any) -> Callable[..., Any]:
    """The compiled batched tip-pose kernel (calls the module global ``sincos``, not a
    closure cell: see :func:`_get_numba_kernel`)."""
    block, max_abs = _BLOCK, _SINCOS_MAX_ABS_RAD

    @numba.njit(fastmath=_FASTMATH, nogil=True, cache=True)
    def kernel(theta, axis_index, d3, pitch, tip, pos, rot):  # pragma: no cover - compiled
        """Tip pose of every row of ``theta`` (b, n) into ``pos`` (b, 3) and ``rot`` (b, 3, 3).

        Works on blocks of ``block`` configurations in structure-of-arrays form, so that the
        loop over a block vectorises: per joint, sin and cos of the block's angles by fdlibm's
        polynomials after Cody–Waite reduction (< 1 ulp), then the column update
        ``R·Rot_x``/``R·Rot_y`` and ``p += L·z``. An angle with |θ| > max_abs (or a
        non-finite one) is first reduced by libm, ``atan2(sin θ, cos θ)``; NaN stays NaN.
        """
        b, n = theta.shape
        ang = np.empty((n, block))
        x0 = np.empty(block)
        x1 = np.empty(block)
        x2 = np.empty(block)
        y0 = np.empty(block)
        y1 = np.empty(block)
        y2 = np.empty(block)
        z0 = np.empty(block)
        z1 = np.empty(block)
        z2 = np.empty(block)
        p0 = np.empty(block)
        p1 = np.empty(block)
        p2 = np.empty(block)
        for lo in range(0, b, block):
            m = min(block, b - lo)
            for k in range(m):
                for j in range(n):
                    t = theta[lo + k, j]
                    if not abs(t) <= max_abs:
                        t = np.arctan2(np.sin(t), np.cos(t))
                    ang[j, k] = t
            # Joint 1 starts from the identity: R = Rot(a1, θ1), p = (0, 0, d3).
            aj = ang[0]
            if axis_index[0] == 0:
                for k in range(m):
                    s, c = sincos(aj[k])
                    x0[k] = 1.0
                    x1[k] = 0.0
                    x2[k] = 0.0
                    y0[k] = 0.0
                    y1[k] = c
                    y2[k] = s
                    z0[k] = 0.0
                    z1[k] = -s
                    z2[k] = c
                    p0[k] = 0.0
                    p1[k] = 0.0
                    p2[k] = d3
            else:
                for k in range(m):
                    s, c = sincos(aj[k])
                    x0[k] = c
                    x1[k] = 0.0
                    x2[k] = -s
                    y0[k] = 0.0
                    y1[k] = 1.0
                    y2[k] = 0.0
                    z0[k] = s
                    z1[k] = 0.0
                    z2[k] = c
                    p0[k] = 0.0
                    p1[k] = 0.0
                    p2[k] = d3
            for j in range(1, n):
                aj = ang[j]
                if axis_index[j] == 0:
                    for k in range(m):
                        s, c = sincos(aj[k])
                        a0, a1, a2 = y0[k], y1[k], y2[k]
                        b0, b1, b2 = z0[k], z1[k], z2[k]
                        p0[k] += pitch * b0
                        p1[k] += pitch * b1
                        p2[k] += pitch * b2
                        y0[k] = c * a0 + s * b0
                        y1[k] = c * a1 + s * b1
                        y2[k] = c * a2 + s * b2
                        z0[k] = c * b0 - s * a0
                        z1[k] = c * b1 - s * a1
                        z2[k] = c * b2 - s * a2
                else:
                    for k in range(m):
                        s, c = sincos(aj[k])
                        a0, a1, a2 = x0[k], x1[k], x2[k]
                        b0, b1, b2 = z0[k], z1[k], z2[k]
                        p0[k] += pitch * b0
                        p1[k] += pitch * b1
                        p2[k] += pitch * b2
                        x0[k] = c * a0 - s * b0
                        x1[k] = c * a1 - s * b1
                        x2[k] = c * a2 - s * b2
                        z0[k] = s * a0 + c * b0
                        z1[k] = s * a1 + c * b1
                        z2[k] = s * a2 + c * b2
            for k in range(m):
                i = lo + k
                pos[i, 0] = p0[k] + tip * z0[k]
                pos[i, 1] = p1[k] + tip * z1[k]
                pos[i, 2] = p2[k] + tip * z2[k]
                rot[i, 0, 0] = x0[k]
                rot[i, 0, 1] = y0[k]
                rot[i, 0, 2] = z0[k]
                rot[i, 1, 0] = x1[k]
                rot[i, 1, 1] = y1[k]
                rot[i, 1, 2] = z1[k]
                rot[i, 2, 0] = x2[k]
                rot[i, 2, 1] = y2[k]
                rot[i, 2, 2] = z2[k]

    return kernel  # type: ignore[no-any-return]


#: backend "auto" takes the compiled kernel for batches of at least this many rows, or once
#: it is loaded, or once this process made NUMPY_BUDGET_CALLS or NUMPY_BUDGET_ROWS in the numpy path (as the
#: statics kernels: rtrkit.model._jit); a single pose never waits for numba
AUTO_NUMBA_MIN_ROWS = 20_000
#: numpy-path calls and rows after which ``auto`` loads the numba kernel (about 1.5 s of small
#: batches, ~30 µs a call, or of large ones, ~3 M rows/s): counts, so the switch is the same on
#: every machine.
NUMPY_BUDGET_CALLS = 50_000
NUMPY_BUDGET_ROWS = 4_000_000
_numpy_calls = 0
_numpy_rows = 0
_fk_called = False
sincos: Any = None  # the compiled sin/cos, set by _get_numba_kernel


def _fk_kernel_for(backend: str, rows: int) -> Callable[..., Any] | None:
    if backend == "numpy":
        return None
    if backend == "numba" or _numba_kernel is not None:
        return _get_numba_kernel()
    if (
        rows >= AUTO_NUMBA_MIN_ROWS
        or _numpy_calls >= NUMPY_BUDGET_CALLS
        or _numpy_rows >= NUMPY_BUDGET_ROWS
    ):
        return _get_numba_kernel()
    return None


def has_compiled_kernels() -> bool:
    """True when the optional ``numba`` extra is installed and the kernels compile."""
    return _get_numba_kernel() is not None


def tip_pose_batch(
    robot: Robot,
    theta_rad: ArrayLike,
    *,
    backend: str = "auto",
    out: tuple[FloatArray, FloatArray] | None = None,
) -> tuple[FloatArray, FloatArray]:
    """Tip position (..., 3) and orientation ``R_base_tip`` (..., 3, 3) for a batch.

    ``backend``: ``"auto"`` (numba when installed, for batches of at least
    :data:`AUTO_NUMBA_MIN_ROWS` rows or once loaded; numpy otherwise, so that one pose
    does not wait for numba), ``"numba"`` or ``"numpy"``.
    ``out``: optional ``(pos, rot)`` arrays, C-contiguous float64 of shapes (..., 3) and
    (..., 3, 3), written in place and returned: reusing them across calls over chunks of a
    large sweep saves the first-touch cost of fresh output memory.
    """
    t = _check_theta(robot, theta_rad)
    batch = t.shape[:-1]
    flat = np.ascontiguousarray(t.reshape(-1, robot.n_joints))
    axis = np.ascontiguousarray(robot.axis_index, dtype=np.int64)
    if backend not in ("auto", "numba", "numpy"):
        raise CommandError(f"backend {backend!r} is unknown; valid: auto, numba, numpy")
    kernel = _fk_kernel_for(backend, flat.shape[0])
    if backend == "numba" and kernel is None:
        raise CommandError(
            "backend 'numba' asked for, but numba is not installed (pip install rtrkit[fast])"
        )
    b = flat.shape[0]
    if out is not None:
        pos_out, rot_out = out
        for name, arr, shape in (("pos", pos_out, (*batch, 3)), ("rot", rot_out, (*batch, 3, 3))):
            if (
                not isinstance(arr, np.ndarray)
                or arr.shape != shape
                or arr.dtype != np.float64
                or not arr.flags.c_contiguous
                or not arr.flags.writeable
            ):
                got = (
                    f"{arr.shape} {arr.dtype}"
                    if isinstance(arr, np.ndarray)
                    else type(arr).__name__
                )
                raise CommandError(
                    f"out {name} is {got}; expected a writeable C-contiguous float64 array of shape {shape}"
                )
        pos, rot = pos_out.reshape(b, 3), rot_out.reshape(b, 3, 3)
    else:
        pos, rot = np.empty((b, 3)), np.empty((b, 3, 3))
    if kernel is not None:
        args = (flat, axis, robot.d3, robot.pitch_m, robot.tip_offset_m, pos, rot)
        global _fk_called
        if _fk_called:
            kernel(*args)
        else:  # the first call compiles or loads the cache: say so when numba compiles
            call_with_notice("the kinematics kernel", kernel, args)
            _fk_called = True
    else:
        global _numpy_calls, _numpy_rows
        pos[...], rot[...] = _tip_pose_numpy(
            flat, axis, robot.d3, robot.pitch_m, robot.tip_offset_m
        )
        _numpy_calls += 1
        _numpy_rows += flat.shape[0]
    if out is not None:
        return out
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
