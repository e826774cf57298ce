"""The dynamic envelope of an unlock: how far the joints that snap can swing, from energy.

When a step unlocks joints under the tensions its tendons held while they were locked, the
joints snap towards their free equilibrium and may overshoot it (docs/model.md#dynamic-envelope).
During the unlocks every tendon is force controlled at the held tensions ``T`` (4,), so the
free joints move in the potential

    V(θ) = Σ_j v_j(θ_j),   v_j(θ) = ½ k_j θ² + Σ_k T_k l_k^{(g_j)}(θ)

(the backbone spring of each joint plus the work of the constant tendon forces; every
per-joint tendon length depends on its own joint's angle only, so ``V`` is separable).
The total energy ``E = ½ ω^T M(θ) ω + V(θ)`` never increases: viscous damping ≥ 0 only
removes energy, a lock that engages (an inelastic constraint) only removes the kinetic
energy of its joint, a joint that unlocks at rest adds none, a stop only takes energy
away. Every joint is at rest when the first one unlocks (the previous step locked them),
so along the whole unlock phase

    Σ_j [v_j(θ_j(t)) − m_j] ≤ ΔU = Σ_j [v_j(θ_j(0)) − m_j],

with ``m_j`` the least of ``v_j`` over the joint's range. Each term is ≥ 0, so each free
joint stays in the connected part of ``{θ : v_j(θ) − m_j ≤ ΔU}`` that contains its start
angle: whatever the link masses and inertia coupling of the chain (any energy the snap
of one joint passes to another through the chain's inertia is counted), whatever the
damping. The envelope is the box of those intervals (:class:`SnapEnvelope`), evaluated on
a grid of the joint range and widened to the first grid point outside the set, so that
the interval is conservative; a joint whose interval reaches its stop is reported
(``at_stop``), not clipped silently.

Vectorised numpy, no simulation: the search can afford it at every edge
(:func:`rtrkit.planning.certify.certify_step`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rtrkit.model.errors import CommandError
from rtrkit.model.robot import Robot
from rtrkit.model.tendons import FORM, form_length

FloatArray = NDArray[np.float64]
__all__ = [
    "GRID_POINTS",
    "STOP_ALLOWANCE_RAD",
    "SnapEnvelope",
    "joint_potential_j",
    "snap_envelope",
]

#: Allowance past a joint stop (rad): a stop is not perfectly hard. In the MuJoCo replay it
#: is a critically damped constraint of time constant τ = 2 dt = 0.4 ms, which a joint
#: hitting it at speed v penetrates by at most v τ / e: 0.34° at 40 rad/s (2300 °/s, the
#: fastest snap the replays show). The envelope extends that far past a stop it reaches.
STOP_ALLOWANCE_RAD = math.radians(0.5)

#: Grid points over each joint's range [-limit, +limit] (the interval ends are widened to
#: the first grid point outside the energy set; at ±54° the spacing is 0.054°).
GRID_POINTS = 2001


def joint_potential_j(
    robot: Robot, joints: Sequence[int] | ArrayLike, theta_rad: ArrayLike, tension_n: ArrayLike
) -> FloatArray:
    """``v_j(θ) = ½ k_j θ² + T · l^{(g_j)}(θ)`` (J) of joints ``joints`` (0-based, (J,)) at
    angles ``theta_rad`` (..., J) under constant motor tensions ``tension_n`` (4,) N.

    The tendon term's constant (the lengths at θ = 0) is kept, so only differences matter.
    """
    js = np.asarray(joints, dtype=np.int64)
    th = np.asarray(theta_rad, dtype=float)
    t = np.asarray(tension_n, dtype=float)
    k = robot.k_free_per_joint[js]
    form = FORM[robot.axis_index[js]]  # (J, 4)
    lengths = form_length(th[..., None], form, robot.d1, robot.d3, robot.r)  # (..., J, 4)
    return 0.5 * k * th * th + lengths @ t


_GRID_CACHE: dict[tuple[int, int], tuple[Robot, FloatArray, FloatArray, FloatArray]] = {}


def _grid_lengths(robot: Robot, grid_points: int) -> tuple[FloatArray, FloatArray, FloatArray]:
    """(θ grid (n, G) over each joint's range, per-joint tendon lengths there (n, G, 4),
    the largest |l''| of each joint's tendons on its grid (n, 4), from second differences
    (a bound on the grid's own curvature, which is what the minimum's correction needs)),
    cached for the last few robots (the entry keeps the robot, so its id stays its own)."""
    key = (id(robot), grid_points)
    hit = _GRID_CACHE.get(key)
    if hit is None or hit[0] is not robot:
        if len(_GRID_CACHE) >= 8:
            _GRID_CACHE.pop(next(iter(_GRID_CACHE)))
        lim = robot.limit_rad
        grid = lim[:, None] * np.linspace(-1.0, 1.0, grid_points)[None, :]
        form = FORM[robot.axis_index]  # (n, 4)
        lengths = form_length(grid[..., None], form[:, None, :], robot.d1, robot.d3, robot.r)
        h = 2.0 * lim / (grid_points - 1)
        curv = np.abs(np.diff(lengths, 2, axis=1)).max(axis=1) / (h * h)[:, None]  # (n, 4)
        hit = (robot, grid, lengths, curv)
        _GRID_CACHE[key] = hit
    return hit[1], hit[2], hit[3]


_V_CACHE: list[tuple[Robot, bytes, int, FloatArray]] = []


def _potential_grid(
    robot: Robot, grid: FloatArray, lengths: FloatArray, tension_n: FloatArray
) -> FloatArray:
    """v_j on every joint's grid (n, G) under ``tension_n``; the search asks for the same
    tensions for every child of a node, so the last few are kept."""
    key = tension_n.tobytes()
    for rb, kb, g, v in _V_CACHE:
        if rb is robot and kb == key and g == grid.shape[1]:
            return v
    v = 0.5 * robot.k_free_per_joint[:, None] * grid * grid + lengths @ tension_n
    v.setflags(write=False)
    _V_CACHE.insert(0, (robot, key, grid.shape[1], v))
    del _V_CACHE[4:]
    return v


@dataclass(frozen=True)
class SnapEnvelope:
    """Where the free joints of one unlock can go (see the module docstring).

    ``joints`` (0-based) are the joints free after the unlocks; ``start_rad`` their angles
    when the first one unlocks; ``lo_rad`` / ``hi_rad`` the interval each stays in;
    ``rest_rad`` the least of each joint's potential on its range (its free equilibrium);
    ``released_energy_j`` = ΔU; ``at_stop`` whether an interval reaches a joint stop;
    ``grid_step_rad`` the resolution the interval ends were widened by; ``tension_n`` the
    held tensions; ``theta_before_rad`` the whole posture (n,) (locked joints stay there).
    """

    joints: tuple[int, ...]
    theta_before_rad: FloatArray
    start_rad: FloatArray
    rest_rad: FloatArray
    lo_rad: FloatArray
    hi_rad: FloatArray
    released_energy_j: float
    at_stop: NDArray[np.bool_]
    grid_step_rad: FloatArray
    tension_n: FloatArray

    @property
    def swing_bound_rad(self) -> FloatArray:
        """Largest |θ_j − rest_j| anywhere in the envelope (J,)."""
        return np.maximum(self.hi_rad - self.rest_rad, self.rest_rad - self.lo_rad)

    @property
    def overshoot_bound_rad(self) -> FloatArray:
        """Largest excursion past the rest angle on the far side from the start (J,)."""
        up = self.start_rad <= self.rest_rad
        return np.where(up, self.hi_rad - self.rest_rad, self.rest_rad - self.lo_rad)

    def box(self) -> tuple[FloatArray, FloatArray]:
        """(base (n,), directions (d, n)): the envelope as the joint-space box
        ``base + Σ_i u_i directions[i]``, u ∈ [0, 1]^d, over the joints whose interval
        is not a point (d may be 0)."""
        base = np.array(self.theta_before_rad, dtype=float)
        base[list(self.joints)] = self.lo_rad
        width = self.hi_rad - self.lo_rad
        wide = np.flatnonzero(width > 0.0)
        dirs = np.zeros((wide.size, base.size))
        for i, w in enumerate(wide):
            dirs[i, self.joints[w]] = width[w]
        return base, dirs

    def to_dict(self) -> dict[str, object]:
        return {
            "joints": [j + 1 for j in self.joints],
            "released_energy_j": self.released_energy_j,
            "start_deg": [math.degrees(v) for v in self.start_rad],
            "rest_deg": [math.degrees(v) for v in self.rest_rad],
            "lo_deg": [math.degrees(v) for v in self.lo_rad],
            "hi_deg": [math.degrees(v) for v in self.hi_rad],
            "swing_bound_deg": [math.degrees(v) for v in self.swing_bound_rad],
            "at_stop": [bool(v) for v in self.at_stop],
            "grid_step_deg": [math.degrees(v) for v in self.grid_step_rad],
        }


def snap_envelope(
    robot: Robot,
    theta_before_rad: ArrayLike,
    tension_n: ArrayLike,
    free: Sequence[int] | ArrayLike,
    *,
    grid_points: int = GRID_POINTS,
    stop_allowance_rad: float = STOP_ALLOWANCE_RAD,
) -> SnapEnvelope:
    """The energy envelope of unlocking joints ``free`` (0-based; every joint free after
    the unlocks) at posture ``theta_before_rad`` (n,), rest, under held tensions
    ``tension_n`` (4,) N. An interval that reaches a stop extends ``stop_allowance_rad``
    past it (and says ``at_stop``). Pure numpy, vectorised over the free joints."""
    th0 = np.asarray(theta_before_rad, dtype=float)
    t = np.asarray(tension_n, dtype=float)
    js = np.unique(np.asarray(free, dtype=np.int64))
    n = robot.n_joints
    if th0.shape != (n,):
        raise CommandError(f"theta_before_rad has shape {th0.shape}; {robot.name} needs ({n},)")
    if t.shape != (4,) or not np.all(np.isfinite(t)) or np.any(t < 0):
        raise CommandError(f"tension_n is {t.tolist()}; it needs 4 finite tensions >= 0 N")
    if js.size and (js[0] < 0 or js[-1] >= n):
        raise CommandError(f"free joints {(js + 1).tolist()}; valid joints are 1..{n}")
    if not (0.0 <= stop_allowance_rad < 0.1) or not math.isfinite(stop_allowance_rad):
        raise CommandError(f"stop_allowance_rad is {stop_allowance_rad}; valid range [0, 0.1) rad")
    if grid_points < 3:
        raise CommandError(f"grid_points is {grid_points}; it must be >= 3")
    if js.size == 0:
        empty = np.zeros(0)
        return SnapEnvelope(
            (), th0, empty, empty, empty, empty, 0.0, np.zeros(0, dtype=bool), empty, t
        )
    lim = robot.limit_rad[js]  # (J,)
    u = np.linspace(-1.0, 1.0, grid_points)
    grid_all, lengths_all, curv_all = _grid_lengths(robot, grid_points)
    grid = grid_all[js]  # (J, G)
    step = 2.0 * lim / (grid_points - 1)
    k = robot.k_free_per_joint[js]
    v = _potential_grid(robot, grid_all, lengths_all, t)[js]  # (J, G)
    start = th0[js]
    v0 = joint_potential_j(robot, js, start, t)  # (J,)
    # least of v_j: the grid minimum, lowered by the most v can dip between two grid points
    # (a parabola of curvature |v''| dips at most |v''| h² / 8 below its grid values; the
    # factor 2 covers the finite-difference estimate of |l''|)
    imin = np.argmin(v, axis=1)
    curv = k + curv_all[js] @ t  # |v''| <= k + Σ T |l''|
    m = v[np.arange(js.size), imin] - 2.0 * curv * step**2 / 8.0
    m = np.minimum(m, v0)
    du = float(np.sum(v0 - m))
    inside = v - m[:, None] <= du  # (J, G)
    # the connected run of grid points containing the start angle
    i0 = np.clip(np.rint((start / lim + 1.0) * 0.5 * (grid_points - 1)).astype(np.int64), 0, None)
    i0 = np.minimum(i0, grid_points - 1)
    idx = np.arange(grid_points)[None, :]
    out_lo = np.where(~inside & (idx < i0[:, None]), idx, -1).max(axis=1)  # last outside below
    out_hi = np.where(~inside & (idx > i0[:, None]), idx, grid_points).min(axis=1)
    at_lo, at_hi = out_lo < 0, out_hi >= grid_points
    lo = np.where(at_lo, -lim - stop_allowance_rad, lim * u[np.maximum(out_lo, 0)])
    hi = np.where(at_hi, lim + stop_allowance_rad, lim * u[np.minimum(out_hi, grid_points - 1)])
    lo = np.minimum(lo, start)
    hi = np.maximum(hi, start)
    rest = grid[np.arange(js.size), imin]
    return SnapEnvelope(
        tuple(int(j) for j in js),
        th0,
        start,
        rest,
        lo,
        hi,
        du,
        at_lo | at_hi,
        step,
        t,
    )
