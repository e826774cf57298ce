"""MuJoCo replay engine: every joint present, locks toggled in time, tendons driven by profiles.

This is the physics half of ``rtr simulate`` (:mod:`rtrkit.sim.replay` turns a plan into
the schedule this module runs). It takes plain values (a robot, a list of
:class:`Phase` s) so that it needs nothing above the model layer.

**Model** (:func:`replay_mjcf`): the exported chain of :mod:`rtrkit.export.mjcf` (frames,
hole sites and spatial tendons as docs/model.md#frames) with *every* joint a hinge: stiffness
``k_free`` around 0 (the backbone), the joint limits, viscous damping and the link masses
and inertias of the robot file's ``dynamics:`` section; gravity as given (the statics'
default is none). No contacts: obstacles are not physical here, the clearance of the
trajectory is measured afterwards by the planner's collision model.

**Locks**: one joint equality ``joint_j = θ_lock`` per joint, switched on and off at run
time (``data.eq_active``); at a lock its target is the joint's angle at that instant.
MuJoCo's constraints are soft: at steady state a constraint carrying a moment τ is
violated by about ``r = τ R / k`` with the regulariser ``R = (1 − d)/d · A_jj``
(``A_jj``: the inverse effective inertia of the joint, large for these tiny links) and the
reference stiffness ``k = d / (d_max² τ_c² ζ²)``. Default settings (``solref = 0.02 1``,
``solimp = 0.9 0.95 0.001``) leave degrees to tens of degrees under newtons of tendon
tension; :data:`LOCK_SOLREF` / :data:`LOCK_SOLIMP` take the impedance to MuJoCo's ceiling
(``d = 0.9999``) and the time constant to twice the time step (the smallest MuJoCo accepts),
which cuts the quasi-static drift from 22° to 1e-4° (``docs/simulation.md``).

**Integrator**: semi-implicit Euler with ``eulerdamp`` disabled, i.e. *explicit* joint
damping. With implicit damping (``implicitfast``, ``implicit``, or Euler's default) the
constraint forces are solved with the mass matrix ``M`` but the velocities updated with
``M + dt·D``; for gram-sized links ``dt·D`` is comparable to ``M``, and a lock next to a
snapping joint slips 0.7° instead of 0.0008°. Explicit damping is stable only below
``2 λ / c`` (λ the least eigenvalue of the free joints' inertia block), so every phase
runs at ``min(timestep, stable_timestep_s())`` for the joints free in it.

**Tendons** (the bending motors): each tendon is, per phase, either *force controlled*
(a ``motor`` actuator pulling with the given tension, ``ctrl = −T``) or *position
controlled*: the tendon's upper length limit is moved along the phase's motion profile,
``L_max(t) = L_straight − Δ(t)``, a one-sided constraint — the inextensible cable of a
position-controlled motor, which can pull but not push (slack when the robot makes it
shorter). Its force is the tendon's tension. The limit constraint uses the same tuned
solver settings as the locks.

**Profile** of a drive (the program's synchronised bend): every position-controlled
tendon moves from ``displacement_from_m`` to ``displacement_to_m`` with the same
normalised trapezoid ``s(t)`` (ramp time ``ramp_s``), so all motors finish together.

Friction: MuJoCo has no friction between a spatial tendon and its sites; the replay is
frictionless and is compared with the μ = 0 statics.
"""

from __future__ import annotations

import ctypes.util
import math
import os
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rtrkit.export._mjcf_text import (
    AXIS_VEC,
    _f,
    base_hole_sites,
    link_hole_sites,
    tendon_path_sites,
)
from rtrkit.model.errors import CommandError
from rtrkit.model.robot import TENDON_NAMES, Robot
from rtrkit.model.tendons import tendon_lengths

FloatArray = NDArray[np.float64]

#: Solver reference of lock and cable constraints: (time constant s, damping ratio). The
#: time constant is replaced by ``2 * timestep`` (MuJoCo's smallest stable value).
LOCK_SOLREF = (0.0, 1.0)
#: Impedance of lock and cable constraints: MuJoCo's ceiling 0.9999 over the whole width.
LOCK_SOLIMP = (0.9999, 0.9999, 0.001, 0.5, 2.0)
DEFAULT_TIMESTEP_S = 2e-4


def mujoco_module() -> Any:
    """Import MuJoCo or say how to get it."""
    try:
        import mujoco
    except ImportError:  # pragma: no cover - depends on the environment
        raise CommandError("mujoco is not installed (pip install 'rtrkit[sim]')") from None
    return mujoco


def replay_mjcf(
    robot: Robot,
    *,
    timestep_s: float = DEFAULT_TIMESTEP_S,
    gravity_m_s2: ArrayLike = (0.0, 0.0, 0.0),
    solref: Sequence[float] | None = None,
    solimp: Sequence[float] = LOCK_SOLIMP,
    extra_worldbody: str = "",
) -> str:
    """The MJCF of ``robot`` for a replay: every joint a hinge, a switchable lock equality
    per joint (all active, at 0), tendon length limits (inactive: far beyond the straight
    length) and a ``motor`` per tendon. ``extra_worldbody`` adds visual geoms (obstacles)."""
    if robot.is_tdr:
        raise CommandError(f"{robot.name} is a TDR: replay its RTR (robot.as_rtr())")
    if not timestep_s > 0:
        raise CommandError(f"timestep_s is {timestep_s}; it must be > 0 s")
    n = robot.n_joints
    d1, d3, r, pitch = robot.d1, robot.d3, robot.r, robot.pitch_m
    g = np.asarray(gravity_m_s2, dtype=float)
    ref = (2.0 * timestep_s, 1.0) if solref is None else tuple(solref)
    sref = f"{_f(ref[0])} {_f(ref[1])}"
    simp = " ".join(_f(v) for v in solimp)
    mass, inertia = robot.link_mass_kg, robot.link_inertia_kgm2
    damping = robot.dynamics.joint_damping
    big = 10.0 * (robot.total_length_m + 4 * n * r)
    lines = [
        f'<mujoco model="{robot.name} replay">',
        "  <!-- written by rtrkit.export.sim.replay_mjcf; frames, holes, tendons as docs/model.md -->",
        '  <compiler angle="radian" autolimits="true"/>',
        f'  <option timestep="{_f(timestep_s)}" gravity="{_f(g[0])} {_f(g[1])} {_f(g[2])}" '
        'integrator="Euler"><flag eulerdamp="disable"/></option>',
        '  <visual><global offwidth="1280" offheight="960"/><quality shadowsize="2048"/>'
        '<headlight ambient="0.45 0.45 0.45" diffuse="0.6 0.6 0.6"/></visual>',
        "  <asset>",
        '    <texture type="skybox" builtin="gradient" rgb1="1 1 1" rgb2="0.75 0.8 0.88" '
        'width="256" height="256"/>',
        '    <texture name="grid" type="2d" builtin="checker" rgb1="0.92 0.92 0.92" '
        'rgb2="0.82 0.82 0.85" width="256" height="256"/>',
        '    <material name="grid" texture="grid" texrepeat="10 10"/>',
        "  </asset>",
        "  <default>",
        f'    <joint type="hinge" damping="{_f(damping)}" armature="0" '
        f'solreflimit="{sref}" solimplimit="{simp}"/>',
        '    <geom contype="0" conaffinity="0" rgba="0.75 0.75 0.8 1"/>',
        f'    <site size="{_f(r / 8)}" rgba="0.9 0.3 0.2 1"/>',
        "  </default>",
        "  <worldbody>",
        '    <light pos="0.2 -0.3 0.4" dir="-0.4 0.6 -0.8" diffuse="0.5 0.5 0.5"/>',
        f'    <geom name="floor" type="plane" size="{_f(robot.total_length_m)} '
        f'{_f(robot.total_length_m)} 0.001" pos="0 0 {_f(-r / 2)}" material="grid"/>',
        f'    <geom name="base" type="cylinder" size="{_f(1.5 * r)} {_f(r / 4)}" '
        f'pos="0 0 {_f(-r / 4)}" rgba="0.3 0.3 0.35 1"/>',
    ]
    if extra_worldbody:
        lines.append(extra_worldbody)
    lines += base_hole_sites(r)
    indent = "    "
    for j in range(n):
        step = d3 if j == 0 else pitch
        ax = int(robot.axis_index[j])
        lim = float(robot.limit_rad[j])
        ixx, iyy, izz = (float(v) for v in inertia[j])
        inner = indent + "  "
        lines += [
            f'{indent}<body name="link{j + 1}" pos="0 0 {_f(step)}">',
            f'{inner}<joint name="joint{j + 1}" axis="{AXIS_VEC[ax]}" '
            f'stiffness="{_f(float(robot.k_free_per_joint[j]))}" springref="0" '
            f'range="{_f(-lim)} {_f(lim)}"/>',
            f'{inner}<inertial pos="0 0 {_f(pitch / 2)}" mass="{_f(float(mass[j]))}" '
            f'diaginertia="{_f(ixx)} {_f(iyy)} {_f(izz)}"/>',
            f'{inner}<geom type="capsule" fromto="0 0 0 0 0 '
            f'{_f(pitch if j < n - 1 else robot.tip_offset_m)}" size="{_f(r / 4)}" mass="0"/>',
            f'{inner}<geom name="disc{j + 1}" type="cylinder" size="{_f(1.2 * r)} {_f(r / 10)}" '
            f'pos="0 0 {_f(d1)}" mass="0" rgba="0.35 0.55 0.85 1"/>',
        ]
        lines += link_hole_sites(j + 1, r, d1, inner)
        if j == n - 1:
            lines.append(f'{inner}<site name="tip" pos="0 0 {_f(robot.tip_offset_m)}"/>')
        indent = inner
    for j in range(n - 1, -1, -1):
        lines.append("    " + "  " * j + "</body>")
    lines += ["  </worldbody>", "  <tendon>"]
    colours = ("0.85 0.2 0.2 1", "0.2 0.6 0.2 1", "0.2 0.3 0.85 1", "0.85 0.6 0.1 1")
    for name, rgba in zip(TENDON_NAMES, colours, strict=True):
        lines.append(
            f'    <spatial name="{name}" width="{_f(r / 12)}" rgba="{rgba}" limited="true" '
            f'range="0 {_f(big)}" solreflimit="{sref}" solimplimit="{simp}">'
        )
        lines += tendon_path_sites(name, n)
        lines.append("    </spatial>")
    lines += ["  </tendon>", "  <equality>"]
    for j in range(n):
        lines.append(
            f'    <joint name="lock{j + 1}" joint1="joint{j + 1}" polycoef="0 0 0 0 0" '
            f'solref="{sref}" solimp="{simp}"/>'
        )
    lines += ["  </equality>", "  <actuator>"]
    for name in TENDON_NAMES:
        lines.append(f'    <motor name="{name}" tendon="{name}" gear="1"/>')
    lines += ["  </actuator>", "</mujoco>", ""]
    return "\n".join(lines)


def trapezoid_progress(t_s: ArrayLike, duration_s: float, ramp_s: float) -> FloatArray:
    """Normalised progress s(t) in [0, 1] of a rest-to-rest trapezoidal move of
    ``duration_s`` whose acceleration and deceleration each last ``ramp_s``
    (``ramp_s = duration_s / 2``: triangular). Vectorised over ``t_s``."""
    t = np.clip(np.asarray(t_s, dtype=float), 0.0, duration_s)
    if duration_s <= 0.0:
        return np.ones_like(t)
    ta = min(max(ramp_s, 1e-12), duration_s / 2.0)
    vp = 1.0 / (duration_s - ta)
    a = vp / ta
    return np.where(
        t < ta,
        0.5 * a * t * t,
        np.where(t <= duration_s - ta, vp * (t - 0.5 * ta), 1.0 - 0.5 * a * (duration_s - t) ** 2),
    )


def _progress(t: float, duration: float, ramp: float) -> float:
    """Scalar :func:`trapezoid_progress` (the inner loop's)."""
    if t >= duration or duration <= 0.0:
        return 1.0
    if t <= 0.0:
        return 0.0
    ta = min(max(ramp, 1e-12), duration / 2.0)
    vp = 1.0 / (duration - ta)
    if t < ta:
        return 0.5 * vp / ta * t * t
    if t <= duration - ta:
        return vp * (t - 0.5 * ta)
    return 1.0 - 0.5 * vp / ta * (duration - t) ** 2


def trapezoid_ramp_s(distance: float, max_speed: float, accel: float) -> tuple[float, float]:
    """(duration, ramp time) of :func:`rtrkit.pack.program.move_time`'s profile."""
    d = abs(distance)
    if d <= max_speed * max_speed / accel:
        t = 2.0 * math.sqrt(d / accel)
        return t, t / 2.0
    return d / max_speed + max_speed / accel, max_speed / accel


@dataclass(frozen=True)
class Phase:
    """One interval of a replay schedule (plain values: any layer can build one).

    ``duration_s``; ``unlock`` / ``lock``: 0-based joints switched at the phase's start
    (a lock holds the angle the joint has at that instant); ``tension_n`` (4,): the
    tension of each force-controlled tendon, NaN for a position-controlled one, whose
    displacement moves from ``displacement_from_m`` (NaN: from where the tendon is at the
    phase's start) to ``displacement_to_m`` (4,) along
    the trapezoid of ``profile_s`` (its duration, ≤ ``duration_s``) and ``ramp_s``;
    ``step`` (1-based plan step, 0 for none) and ``kind`` label the phase."""

    duration_s: float
    tension_n: FloatArray
    unlock: tuple[int, ...] = ()
    lock: tuple[int, ...] = ()
    displacement_from_m: FloatArray = field(default_factory=lambda: np.zeros(4))
    displacement_to_m: FloatArray = field(default_factory=lambda: np.zeros(4))
    profile_s: float = 0.0
    ramp_s: float = 0.0
    step: int = 0
    kind: str = "wait"


@dataclass(frozen=True)
class Trajectory:
    """What a replay recorded: ``time_s`` (M,), ``theta_rad`` (M, n), ``omega_rad_s``
    (M, n), ``tension_n`` (M, 4) (actuator plus cable-limit force), ``locked`` (M, n)
    bool, ``phase`` (M,) index into ``phases``; ``phase_start`` (P + 1,) sample index at
    which each phase starts (and the end); the settings that produced it
    (``phase_timestep_s``: the step each phase ran at, below ``timestep_s`` where the free
    joints' light modes need it)."""

    time_s: FloatArray
    theta_rad: FloatArray
    omega_rad_s: FloatArray
    tension_n: FloatArray
    locked: NDArray[np.bool_]
    phase: NDArray[np.int64]
    phase_start: NDArray[np.int64]
    phases: tuple[Phase, ...]
    timestep_s: float
    solref: tuple[float, float]
    solimp: tuple[float, ...]
    wall_time_s: float
    phase_timestep_s: tuple[float, ...] = ()

    def phase_slice(self, i: int) -> slice:
        return slice(int(self.phase_start[i]), int(self.phase_start[i + 1]))


class ReplayModel:
    """A MuJoCo model and state of ``robot`` for replays (see the module docstring).

    Use as a context manager or call :meth:`close` (which also frees a renderer)."""

    def __init__(
        self,
        robot: Robot,
        *,
        theta_rad: ArrayLike | None = None,
        locked: ArrayLike | None = None,
        timestep_s: float = DEFAULT_TIMESTEP_S,
        gravity_m_s2: ArrayLike = (0.0, 0.0, 0.0),
        solref: Sequence[float] | None = None,
        solimp: Sequence[float] = LOCK_SOLIMP,
        extra_worldbody: str = "",
    ):
        mj = mujoco_module()
        self._mj = mj
        self.robot = robot
        n = robot.n_joints
        self.xml = replay_mjcf(
            robot,
            timestep_s=timestep_s,
            gravity_m_s2=gravity_m_s2,
            solref=solref,
            solimp=solimp,
            extra_worldbody=extra_worldbody,
        )
        self.model = mj.MjModel.from_xml_string(self.xml)
        self.data = mj.MjData(self.model)
        self.timestep_s = float(timestep_s)
        self.solref = (2.0 * timestep_s, 1.0) if solref is None else (solref[0], solref[1])
        self.solimp = tuple(float(v) for v in solimp)
        self._qadr = np.array(
            [self.model.jnt_qposadr[self.model.joint(f"joint{j + 1}").id] for j in range(n)]
        )
        self._dadr = np.array(
            [self.model.jnt_dofadr[self.model.joint(f"joint{j + 1}").id] for j in range(n)]
        )
        self._eq = np.array([self.model.equality(f"lock{j + 1}").id for j in range(n)])
        self._ten = np.array([self.model.tendon(name).id for name in TENDON_NAMES])
        self._big = float(self.model.tendon_range[self._ten[0], 1])
        self._ten_k = np.zeros(self.model.ntendon, dtype=np.int64)
        self._ten_k[self._ten] = np.arange(4)
        self._lim_type = int(mj.mjtConstraint.mjCNSTR_LIMIT_TENDON)
        if not (
            np.array_equal(self._qadr, np.arange(n)) and np.array_equal(self._dadr, np.arange(n))
        ):
            raise CommandError("internal: replay model joints are not qpos 0..n-1")
        self._straight = tendon_lengths(robot, np.zeros(n))
        th = np.zeros(n) if theta_rad is None else np.asarray(theta_rad, dtype=float)
        lk = np.ones(n, dtype=bool) if locked is None else np.asarray(locked, dtype=bool)
        if th.shape != (n,) or lk.shape != (n,):
            raise CommandError(f"theta_rad / locked need shape ({n},) for {robot.name}")
        self.data.qpos[self._qadr] = th
        for j in range(n):
            self._set_lock(j, bool(lk[j]), float(th[j]))
        self._mj.mj_forward(self.model, self.data)
        self._renderer: Any = None

    def stable_timestep_s(self) -> float:
        """Largest time step at which the explicit joint damping and springs of the joints
        free *now* are stable, halved for margin: ``min(2 λ / c, 2 / sqrt(k / λ)) / 2`` with
        λ the least eigenvalue of the free joints' block of the joint-space inertia at the
        present posture (adjacent free joints make light modes: λ ≪ a link's inertia)."""
        mj = self._mj
        free = ~self.locked
        if not free.any():
            return math.inf
        mj.mj_forward(self.model, self.data)
        n = self.robot.n_joints
        full = np.zeros((self.model.nv, self.model.nv))
        mj.mj_fullM(self.model, self.data, full)
        lam = float(np.linalg.eigvalsh(full[:n, :n][np.ix_(free, free)]).min())
        c = float(self.robot.dynamics.joint_damping)
        k = float(self.robot.k_free_per_joint.max())
        limit = 2.0 / math.sqrt(k / lam)
        if c > 0:
            limit = min(limit, 2.0 * lam / c)
        return 0.5 * limit

    # ---- state --------------------------------------------------------------------------

    @property
    def theta_rad(self) -> FloatArray:
        return np.asarray(self.data.qpos[self._qadr], dtype=float).copy()

    @property
    def omega_rad_s(self) -> FloatArray:
        return np.asarray(self.data.qvel[self._dadr], dtype=float).copy()

    @property
    def locked(self) -> NDArray[np.bool_]:
        return np.asarray(self.data.eq_active[self._eq], dtype=bool).copy()

    def _set_lock(self, j: int, on: bool, angle: float | None = None) -> None:
        e = self._eq[j]
        if on:
            self.model.eq_data[e, :] = 0.0
            self.model.eq_data[e, 0] = (
                float(self.data.qpos[self._qadr[j]]) if angle is None else angle
            )
        self.data.eq_active[e] = 1 if on else 0

    def lock(self, j: int) -> None:
        """Lock joint ``j`` (0-based) at its present angle."""
        self._set_lock(j, True)

    def unlock(self, j: int) -> None:
        self._set_lock(j, False)

    def set_tensions(self, tension_n: FloatArray) -> None:
        """Force-control the tendons with finite entries; NaN entries keep their mode."""
        for k in range(4):
            if math.isfinite(float(tension_n[k])):
                self.data.ctrl[k] = -float(tension_n[k])
                self.model.tendon_range[self._ten[k], 1] = self._big

    def set_displacements(self, displacement_m: FloatArray, which: NDArray[np.bool_]) -> None:
        """Position-control the tendons ``which`` (4,) at displacements (4,) (m pulled in)."""
        for k in np.flatnonzero(which):
            self.data.ctrl[k] = 0.0
            self.model.tendon_range[self._ten[k], 1] = self._straight[k] - displacement_m[k]

    def tension_n(self) -> FloatArray:
        """(4,) present tendon tensions: motor force plus cable-limit force."""
        d = self.data
        t = -d.actuator_force[:4]  # a new array (negation copies)
        nl = int(d.nl)
        if nl:  # MuJoCo orders the constraint rows: equality, friction, limits, contacts
            first = int(d.ne) + int(d.nf)
            typ, ids, force = d.efc_type, d.efc_id, d.efc_force
            for i in range(first, first + nl):  # a few rows; called at every step
                if typ[i] == self._lim_type:
                    t[self._ten_k[ids[i]]] += force[i]
        return t

    # ---- running ------------------------------------------------------------------------

    def run(
        self,
        phases: Sequence[Phase],
        *,
        record_every: int = 1,
        on_progress: Callable[[float, float], None] | None = None,
    ) -> Trajectory:
        """Step through ``phases`` in order, recording every ``record_every``-th step;
        ``on_progress(done_s, total_s)`` (simulated seconds) after each phase."""
        import time

        mj, m, d = self._mj, self.model, self.data
        base_dt = self.timestep_s
        n = self.robot.n_joints
        interval = record_every * base_dt
        cap = sum(math.ceil(p.duration_s / interval) + 3 for p in phases) + 1
        buf = {
            "t": np.empty(cap),
            "q": np.empty((cap, n)),
            "w": np.empty((cap, n)),
            "T": np.empty((cap, 4)),
            "lk": np.empty((cap, n), dtype=bool),
            "ph": np.empty(cap, dtype=np.int64),
        }
        starts: list[int] = []
        steps_dt: list[float] = []
        total_s = float(sum(p.duration_s for p in phases))
        done_s = 0.0
        t_wall = time.perf_counter()
        used = 0
        bad_qacc = int(mj.mjtWarning.mjWARN_BADQACC)

        cols = [buf[k] for k in ("t", "q", "w", "T", "lk", "ph")]  # local: record is hot
        qpos, qvel, eq_active, eq = d.qpos, d.qvel, d.eq_active, self._eq
        tension_n = self.tension_n

        def record(pi: int) -> None:
            nonlocal used, cols
            if used == cols[0].shape[0]:  # substepped phases record more often: grow
                for key, arr in buf.items():
                    buf[key] = np.concatenate([arr, np.empty_like(arr)])
                cols = [buf[k] for k in ("t", "q", "w", "T", "lk", "ph")]
            c_t, c_q, c_w, c_T, c_lk, c_ph = cols
            c_t[used] = d.time
            c_q[used] = qpos[:n]
            c_w[used] = qvel[:n]
            c_T[used] = tension_n()
            c_lk[used] = eq_active[eq]
            c_ph[used] = pi
            used += 1

        try:
            for pi, p in enumerate(phases):
                if not (p.duration_s >= 0 and math.isfinite(p.duration_s)):
                    raise CommandError(f"phase {pi + 1}: duration_s {p.duration_s} must be >= 0")
                for j in p.unlock:
                    self.unlock(j)
                for j in p.lock:
                    self.lock(j)
                tension = np.asarray(p.tension_n, dtype=float)
                pos = ~np.isfinite(tension)
                self.set_tensions(tension)
                d_from = np.asarray(p.displacement_from_m, dtype=float).copy()
                d_to = np.asarray(p.displacement_to_m, dtype=float)
                if pos.any():
                    # NaN start: from where the tendon is (a motor starts where it stands)
                    here = self._straight - np.asarray(d.ten_length[self._ten], dtype=float)
                    d_from = np.where(np.isfinite(d_from), d_from, here)
                    self.set_displacements(d_from, pos)
                # the free set decides the stable step (explicit damping): substep if needed
                dt = min(base_dt, self.stable_timestep_s())
                m.opt.timestep = dt
                steps_dt.append(dt)
                mj.mj_forward(m, d)
                starts.append(used)
                record(pi)
                n_steps = round(p.duration_s / dt)
                every = max(1, math.ceil(interval / dt - 1e-9))
                t0 = float(d.time)
                moving = bool(pos.any()) and p.profile_s > 0
                for i in range(n_steps):
                    if moving:
                        s = _progress(d.time + dt - t0, p.profile_s, p.ramp_s)
                        self.set_displacements(d_from + s * (d_to - d_from), pos)
                        if s >= 1.0:
                            moving = False
                    mj.mj_step(m, d)
                    if (i + 1) % every == 0 or i == n_steps - 1:
                        record(pi)
                done_s += p.duration_s
                if on_progress is not None:
                    on_progress(done_s, total_s)
                if d.warning[bad_qacc].number > 0:
                    raise CommandError(
                        f"the simulation went unstable in phase {pi + 1} ({p.kind} of step "
                        f"{p.step}) at t = {d.time:.4g} s; give a smaller time step "
                        f"(now {base_dt:g} s)"
                    )
        finally:
            m.opt.timestep = base_dt
        starts.append(used)
        return Trajectory(
            buf["t"][:used],
            buf["q"][:used],
            buf["w"][:used],
            buf["T"][:used],
            buf["lk"][:used],
            buf["ph"][:used],
            np.asarray(starts, dtype=np.int64),
            tuple(phases),
            dt,
            (float(self.solref[0]), float(self.solref[1])),
            self.solimp,
            time.perf_counter() - t_wall,
            tuple(steps_dt),
        )

    # ---- rendering ----------------------------------------------------------------------

    def render(
        self, theta_rad: ArrayLike, *, width: int = 480, height: int = 360, camera: Any = None
    ) -> NDArray[np.uint8]:
        """An RGB frame (height, width, 3) of the robot at ``theta_rad`` (offscreen)."""
        mj = self._mj
        if self._renderer is None:
            problem = offscreen_gl_problem()
            if problem is not None:
                raise CommandError(f"MuJoCo cannot render offscreen: {problem}")
            self._renderer = mj.Renderer(self.model, height=height, width=width)
        scratch = mj.MjData(self.model)
        scratch.qpos[self._qadr] = np.asarray(theta_rad, dtype=float)
        mj.mj_forward(self.model, scratch)
        self._renderer.update_scene(scratch, camera=camera if camera is not None else -1)
        return np.asarray(self._renderer.render(), dtype=np.uint8)

    def close(self) -> None:
        """Free the renderer (explicitly: its destructor at interpreter exit can fail)."""
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    def __enter__(self) -> ReplayModel:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def offscreen_gl_problem() -> str | None:
    """Why MuJoCo cannot render offscreen on this machine, or None when it can.

    Checked before a renderer is made, because MuJoCo (4.x) *aborts the process*, with no
    Python exception, when the OpenGL back end named by ``MUJOCO_GL`` (or GLFW, its default,
    without a display) cannot start. The check is by library and display presence only.
    """
    backend = os.environ.get("MUJOCO_GL", "").strip().lower()
    if backend == "osmesa":
        if not ctypes.util.find_library("OSMesa"):
            return "MUJOCO_GL=osmesa but libOSMesa is not installed (Debian: apt-get install libosmesa6)"
    elif backend == "egl":
        if not ctypes.util.find_library("EGL"):
            return "MUJOCO_GL=egl but libEGL is not installed (Debian: apt-get install libegl1)"
    elif backend in ("", "glfw") and sys.platform.startswith("linux"):
        if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
            return (
                "there is no display and no offscreen back end; install libosmesa6 "
                "(Debian: apt-get install libosmesa6), which rtr simulate then uses"
            )
    return None
