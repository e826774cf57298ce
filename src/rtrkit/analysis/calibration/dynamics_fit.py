"""Joint damping and link mass from tracked snaps: the robot file's ``dynamics:`` section.

**Data.** A snap (a measurement-folder experiment of ``kind: snap``,
:mod:`~rtrkit.analysis.calibration.measurements`) is the time series of one unlock: every
joint locked, the motors holding tensions, one joint unlocked at the time stamp ``at_s``.
The tracked markers are registered into the base frame (Kabsch from the base markers, as
the statics fit does) and reduced to the unlocked joint's angle per frame by least squares
through the kinematics (as :func:`~rtrkit.analysis.calibration.angles.fit_frame_angles`),
with the structure of a snap: the locked joints one constant each over the series (they do
not move), the unlocked joint free in every frame, fitted from every marker it moves
(links j..N).
Its variance per frame, ``σ² / (J_jᵀ J_j)`` (σ² the marker noise per coordinate pooled
from the residuals), weights the fit. Encoder series (``angles_csv``) are used as they are,
unweighted.

**Model** (the reduced model, :class:`SnapModel`). With every other joint locked, the links
j..N move as one rigid body about joint j's axis, whose inertia about that axis ``I`` does
not change as the joint turns. In the frictionless tendon model of the MuJoCo replay
(:mod:`rtrkit.export.sim`; no gravity, as the statics' default) the motion is exactly one
degree of freedom::

    I θ'' + c θ' = τ(θ),   τ(θ) = −k θ − Σ_k T_k ∂l_{j,k}/∂θ (θ),   θ(t0) = θ0, θ'(t0) = 0

with c the joint damping, k the joint's free stiffness (the robot file's ``k_free``, from
the statics calibration), T_k the held tensions and l_{j,k} the closed-form length of tendon
k across joint j (docs/model.md#tendon-lengths). ``I = m · a + b``: the links' masses sit at
z = L/2 of their frames, ``a = Σ_i |ω × (c_i − p_j)|²`` (plus the slender links' own
inertia per kg, which scales with the mass, when the robot file gives no ``link_inertia``)
and ``b`` the given inertias about the axis (zero otherwise). The model is nonlinear in θ
(the tendon moment arms and the swing of tens of degrees are kept, not linearised), and is
checked against the MuJoCo replay in tests/test_dynamics_fit_mujoco.py. It is integrated
with its forward sensitivities ``∂θ/∂(c, m, θ0)`` (fixed-step RK4, steps of at most 1 ms
and a tenth of the fastest mode's time constant: a relative error near 1e-6 over a second
of swing, far below the tracker noise; :mod:`._snap_kernel`); ``∂θ/∂t0 = −θ'``.

**Fit.** ``min Σ_snaps Σ_frames ((θ_model(t_f) − θ̂_f) / σ_f)²`` over the fitted subset of
(c, m), one value for every joint and link, plus three nuisance parameters per snap: the
unlock's true instant t0 (the switch's latency; started at ``at_s``), the angle θ0 the
lock held (started at the declared lock angle) and a torque bias τ_b added to τ (started
at 0), which moves the rest angle: the statics' prediction of where the joint comes to
rest is not taken as exact (a k_free or tension error, friction, and on the tracker's side
a constant angle offset from the registration or the locked joints' fitted angles, shift
it; without τ_b such an offset biased the mass at 0.1 mm noise by about 2 standard errors).
The swing's frequency and decay, which carry m and c, do not depend on τ_b to first order. ``scipy.optimize.least_squares`` (trust
region, exact Jacobian from the sensitivities).

**Intervals: profile likelihood.** ``ci95`` is the set of values whose profile χ² (the
others, nuisances included, refitted) is within ``s² · χ²_{1, 0.95} = 3.84 s²`` of the
minimum, ``s² = max(1, χ²/dof)`` (weighted; unweighted: the residual variance), found by
bracketing and Brent's method on each side. Why profile likelihood and not a bootstrap: the
frames of a snap are a time series whose information sits in a few swings, so resampling
frames breaks the very structure that identifies m and c, and there are too few snaps to
resample snaps; and why not the Jacobian alone: the swing's frequency and decay depend on
m and c nonlinearly (``ω_n = √(K/I)``, ``ζ = c / 2√(K I)``), so intervals need not be
symmetric. The Jacobian interval ``x̂ ± t_{0.975, dof} · stderr`` is reported beside it.
benchmarks/bench_dynamics_fit.py measures the coverage.

**What the data can identify** (checked before the fit; each a :class:`CalibrationError`):
no snap in the folder; a snap with more than one unlocked joint, a free joint beside it, or
position-held tendons (not modelled); a snap sampled too slowly for its swing: at the
robot file's dynamics (the fit's start) the linearised swing about the equilibrium has
poles ``λ`` of ``I λ² + c λ + K = 0`` (``K = −τ'(θ*)``), and the fit needs
``rate_hz >= FRAMES_PER_PERIOD · max|λ| / 2π`` (ten frames per the fastest mode's period;
an overdamped swing hides the mass in its fast pole ``≈ c / I``); fewer than
``MIN_SWING_FRAMES`` frames after the unlock. After the fit, a parameter whose profile does
not rise by the threshold within a factor ``PROFILE_SPAN`` of its value on either side, or
whose relative standard error exceeds ``MAX_RELATIVE_STDERR``, is not identified (an error
naming it).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy import optimize, stats

from rtrkit.analysis.calibration import _snap_kernel
from rtrkit.analysis.calibration.angles import _residual_and_jacobian
from rtrkit.analysis.calibration.errors import CalibrationError
from rtrkit.analysis.calibration.measurements import Experiment, Measurements
from rtrkit.analysis.calibration.registration import Registration, kabsch, to_base
from rtrkit.model.kinematics import link_frames
from rtrkit.model.robot import TENDON_NAMES, Robot
from rtrkit.model.tendons import FORM, form_length_derivative

FloatArray = NDArray[np.float64]

#: What ``--fit`` accepts for the dynamics, and the robot-file field each one sets.
DYNAMICS_FIT_CHOICES = ("damping", "link_mass")
FIELDS = {"damping": "joint_damping", "link_mass": "link_mass"}
UNITS = {"damping": "N·m·s/rad", "link_mass": "kg"}
#: Frames per period of the swing's fastest mode the fit needs.
FRAMES_PER_PERIOD = 10.0
#: Frames after the unlock a snap needs.
MIN_SWING_FRAMES = 20
#: A parameter's profile must reach the threshold within this factor of its value.
PROFILE_SPAN = 10.0
#: A parameter with a larger relative standard error is not identified.
MAX_RELATIVE_STDERR = 0.5
#: χ²₁ quantile of the 95 % profile interval.
CHI2_95 = float(stats.chi2.ppf(0.95, 1))
#: Nuisance parameters per snap: the unlock instant t0, the start angle θ0, the torque bias τ_b.
NUISANCE = 3
#: The fitted globals stay within this factor of their start (the robot file's values).
GLOBAL_SPAN = 1000.0
#: Most RK4 steps one snap's integration may take (a swing whose fastest mode needs more
#: is beyond what the data can show: an error, not an hour of integration).
MAX_RK4_STEPS = 2_000_000
#: The RK4 integrator's step: at most this, and at most RK4_STEP_FRACTION / max|λ|.
RK4_STEP_S = 1e-3
RK4_STEP_FRACTION = 0.1

__all__ = [
    "DYNAMICS_FIT_CHOICES",
    "DynamicsParameter",
    "DynamicsResult",
    "SnapModel",
    "SnapReport",
    "SnapSeries",
    "fit_dynamics",
    "parse_dynamics_fit",
    "snap_model",
    "snap_series",
]


# ---- the reduced model ----------------------------------------------------------------------


@dataclass(frozen=True)
class SnapModel:
    """One snap's reduced model (module docstring): joint ``joint`` (0-based) of axis
    ``axis`` (0 x, 1 y), stiffness ``k_nm_per_rad``, held tensions ``tension_n`` (4,), the
    inertia about the axis ``I = m · inertia_per_kg + inertia_fixed`` (kg·m²), the tendon
    geometry (d1, d3, r, m) and the joint's limit (rad)."""

    joint: int
    axis: int
    k_nm_per_rad: float
    tension_n: FloatArray
    inertia_per_kg: float
    inertia_fixed: float
    d1: float
    d3: float
    r: float
    limit_rad: float

    def inertia(self, link_mass_kg: float) -> float:
        return link_mass_kg * self.inertia_per_kg + self.inertia_fixed

    def torque(self, theta_rad: Any) -> FloatArray:
        """τ(θ) (N·m), vectorised."""
        t = np.asarray(theta_rad, dtype=float)
        dl = form_length_derivative(t[..., None], FORM[self.axis], self.d1, self.d3, self.r)
        return np.asarray(-self.k_nm_per_rad * t - dl @ self.tension_n)

    def torque_slope(self, theta_rad: Any) -> FloatArray:
        """dτ/dθ (N·m/rad), by a central difference of the closed-form derivative."""
        h = 1e-6
        t = np.asarray(theta_rad, dtype=float)
        return np.asarray((self.torque(t + h) - self.torque(t - h)) / (2 * h))

    def equilibrium(self, theta0_rad: float, bias_nm: float = 0.0) -> float:
        """θ* with τ(θ*) + τ_b = 0, by Newton from ``theta0_rad`` (the snap's start angle)."""
        th = float(theta0_rad)
        for _ in range(100):
            f, g = float(self.torque(th)) + bias_nm, float(self.torque_slope(th))
            if g >= 0:
                raise CalibrationError(
                    f"joint {self.joint + 1}: the held tensions make no restoring moment at "
                    f"{math.degrees(th):.4g}° (dτ/dθ = {g:.3g} N·m/rad); no equilibrium to snap to"
                )
            step = -f / g
            th += float(np.clip(step, -0.2, 0.2))
            if abs(step) < 1e-13:
                return th
        raise CalibrationError(f"joint {self.joint + 1}: no equilibrium found from {theta0_rad}")

    def poles(
        self, damping: float, link_mass_kg: float, theta0_rad: float, bias_nm: float = 0.0
    ) -> NDArray[np.complex128]:
        """The linearised swing's poles about the equilibrium (1/s, complex)."""
        k = -float(self.torque_slope(self.equilibrium(theta0_rad, bias_nm)))
        return np.asarray(np.roots([self.inertia(link_mass_kg), damping, k]), dtype=complex)

    def step_limit_s(
        self, damping: float, link_mass_kg: float, theta0_rad: float, bias_nm: float = 0.0
    ) -> float:
        """The integrator's largest step: RK4_STEP_S, or RK4_STEP_FRACTION of the fastest
        linearised mode's time constant when that is shorter."""
        fast = float(np.abs(self.poles(damping, link_mass_kg, theta0_rad, bias_nm)).max())
        return min(RK4_STEP_S, RK4_STEP_FRACTION / max(fast, 1e-300))

    def simulate(
        self,
        t_rel_s: FloatArray,
        theta0_rad: float,
        damping: float,
        link_mass_kg: float,
        bias_nm: float = 0.0,
    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """θ(t) (F,), θ'(t) (F,) and ∂θ/∂(c, m, θ0, τ_b) (F, 4) at times ``t_rel_s`` after
        the unlock (increasing, >= 0), under a torque bias τ_b (N·m); fixed-step RK4
        (:mod:`._snap_kernel`)."""
        t = np.ascontiguousarray(t_rel_s, dtype=float)
        out = np.zeros((t.size, 10))
        h_max = self.step_limit_s(damping, link_mass_kg, theta0_rad, bias_nm)
        if t.size and float(t[-1]) / h_max > MAX_RK4_STEPS:
            raise CalibrationError(
                f"joint {self.joint + 1}: at joint_damping {damping:.4g} N·m·s/rad and "
                f"link_mass {link_mass_kg:.4g} kg the swing's fastest mode needs steps of "
                f"{h_max:.2g} s ({float(t[-1]) / h_max:.3g} over the snap, more than "
                f"{MAX_RK4_STEPS}): the snaps do not identify the dynamics there (an "
                "overdamped swing hides the mass); fit damping alone, or record less damped snaps"
            )
        if t.size:
            _snap_kernel.integrate(
                t,
                float(theta0_rad),
                float(damping),
                self.inertia(link_mass_kg),
                self.inertia_per_kg,
                self.k_nm_per_rad,
                np.ascontiguousarray(FORM[self.axis], dtype=np.int64),
                np.ascontiguousarray(self.tension_n, dtype=float),
                self.d1,
                self.d3,
                self.r,
                float(bias_nm),
                h_max,
                out,
            )
        return out[:, 0], out[:, 1], out[:, [2, 4, 6, 8]]


def snap_model(robot: Robot, theta_rad: FloatArray, joint: int, tension_n: FloatArray) -> SnapModel:
    """The reduced model of unlocking ``joint`` (0-based) from posture ``theta_rad`` (n,)
    (the other joints stay there) under tensions ``tension_n`` (4,)."""
    n = robot.n_joints
    frames = link_frames(robot, np.asarray(theta_rad, dtype=float))  # (n+1, 4, 4)
    ax = int(robot.axis_index[joint])
    omega = frames[joint + 1, :3, ax]
    origin = frames[joint + 1, :3, 3]
    pitch = robot.pitch_m
    per_kg = 0.0
    fixed = 0.0
    given = robot.dynamics.link_inertia
    for i in range(joint, n):
        rot = frames[i + 1, :3, :3]
        com = frames[i + 1, :3, 3] + rot[:, 2] * pitch / 2
        lever = float(np.sum(np.cross(omega, com - origin) ** 2))
        w_local = rot.T @ omega
        if given is None:
            unit = np.array([pitch**2 / 12, pitch**2 / 12, robot.r**2 / 2])
            per_kg += lever + float(w_local @ (unit * w_local))
        else:
            per_kg += lever
            fixed += float(w_local @ (np.asarray(given, dtype=float) * w_local))
    return SnapModel(
        joint=joint,
        axis=ax,
        k_nm_per_rad=float(robot.k_free_per_joint[joint]),
        tension_n=np.asarray(tension_n, dtype=float).copy(),
        inertia_per_kg=per_kg,
        inertia_fixed=fixed,
        d1=robot.d1,
        d3=robot.d3,
        r=robot.r,
        limit_rad=float(robot.limit_rad[joint]),
    )


# ---- snaps as angle series --------------------------------------------------------------------


@dataclass(frozen=True)
class SnapSeries:
    """One snap reduced to its unlocked joint's angle in time: ``time_s`` (F,) on the CSV's
    clock, ``theta_rad`` (F,), ``sigma_rad`` (F,) its standard deviation per frame (None for
    encoder data: unweighted), the posture of the locked joints ``posture_rad`` (n,) (their
    mean over the series; the unlocked joint's entry is its declared lock angle)."""

    experiment: Experiment
    joint: int
    time_s: FloatArray
    theta_rad: FloatArray
    sigma_rad: FloatArray | None
    posture_rad: FloatArray
    marker_rms_m: float

    @property
    def id(self) -> str:
        return self.experiment.id


def _check_protocol(e: Experiment, robot: Robot) -> int:
    """The unlocked joint (0-based) of a snap the model covers, else an error."""
    n = robot.n_joints
    if len(e.unlock) != 1:
        raise CalibrationError(
            f"experiment {e.id!r} unlocks joints {', '.join(str(j + 1) for j in e.unlock)}; "
            "the dynamics fit models one unlocked joint per snap (the others locked)"
        )
    j = e.unlock[0]
    free = [i + 1 for i in range(n) if not e.locked[i]]
    if free:
        raise CalibrationError(
            f"experiment {e.id!r}: joints {', '.join(map(str, free))} are free before the "
            f"unlock of joint {j + 1}; the dynamics fit needs every other joint locked"
        )
    if e.displacement_m is not None and np.any(np.isfinite(e.displacement_m)):
        held = [TENDON_NAMES[k] for k in np.flatnonzero(np.isfinite(e.displacement_m))]
        raise CalibrationError(
            f"experiment {e.id!r} holds {', '.join(held)} in position; the dynamics fit models "
            "force-held tendons only (tension_n)"
        )
    if e.payload is not None and e.payload.mass_kg > 0:
        raise CalibrationError(
            f"experiment {e.id!r} hangs a payload; the dynamics fit models snaps without one"
        )
    return j


def _registration(meas: Measurements) -> Registration | None:
    mk = meas.markers
    base = mk.base
    xs, bs = [], []
    for e in (*meas.snaps, *meas.experiments):
        if e.markers_tracker_m is not None and base.any():
            xs.append(e.markers_tracker_m[:, base].reshape(-1, 3))
            bs.append(np.broadcast_to(mk.offset_m[base], (e.frames.size, int(base.sum()), 3)))
    if meas.tracker_to_base is not None:
        return Registration(meas.tracker_to_base, math.nan, math.nan, 0, False)
    if not xs:
        return None
    return kabsch(np.concatenate(xs), np.concatenate(bs).reshape(-1, 3))


def _locked_series_angles(
    robot: Robot,
    j: int,
    theta_lock_rad: FloatArray,
    lk: NDArray[np.int64],
    off: FloatArray,
    y: FloatArray,
    exp_id: str,
    max_rounds: int = 100,
) -> FloatArray:
    """Per-frame angles (F, n) of a snap's markers ``y`` (F, M, 3) (base frame, links >= 1):
    joint ``j`` free in every frame, the others one constant each over the series (they are
    locked). Gauss-Newton over all of them at once from the declared lock posture, the normal
    equations solved through the Schur complement of the per-frame (diagonal) block; steps
    capped at 0.3 rad, until the step is below 1e-12 rad."""
    f, n = y.shape[0], robot.n_joints
    theta = np.broadcast_to(np.asarray(theta_lock_rad, dtype=float), (f, n)).copy()
    others = np.array([i for i in range(n) if i != j], dtype=np.int64)
    for _ in range(max_rounds):
        r, jac = _residual_and_jacobian(robot, theta, lk, off, y)
        col = jac[:, :, j]  # (F, 3M)
        jo = jac[:, :, others]  # (F, 3M, n - 1)
        d = np.einsum("fi,fi->f", col, col)  # the per-frame block: diagonal
        g_j = np.einsum("fi,fi->f", col, r)
        bmat = np.einsum("fi,fik->fk", col, jo)  # (F, n - 1)
        cmat = np.einsum("fik,fil->kl", jo, jo)
        g_c = np.einsum("fik,fi->k", jo, r)
        # Schur complement of the diagonal block: the constants first, then every frame
        schur = cmat - np.einsum("fk,f,fl->kl", bmat, 1.0 / d, bmat)
        d_c = np.linalg.solve(schur, -g_c + bmat.T @ (g_j / d)) if others.size else d[:0]
        d_j = (-g_j - bmat @ d_c) / d
        big = max(float(np.abs(d_j).max()), float(np.abs(d_c).max(initial=0.0)))
        scale = min(1.0, 0.3 / max(big, 1e-300))
        theta[:, j] += scale * d_j
        theta[:, others] += scale * d_c
        if big < 1e-12:
            return theta
    raise CalibrationError(
        f"experiment {exp_id!r}: the snap's angles did not converge in {max_rounds} iterations "
        f"(joint {j + 1} per frame, the locked joints constant): do the markers fit "
        f"{robot.name}'s geometry (metres expected), and are the other joints locked?"
    )


def snap_series(meas: Measurements, ids: Sequence[str] | None = None) -> list[SnapSeries]:
    """The snaps of ``meas`` (those of ``ids``, default all) as angle series."""
    robot = meas.robot
    if not meas.snaps:
        raise CalibrationError(
            f"{meas.folder}: no snap experiment (kind: snap); the dynamics fit needs the tracked "
            "time series of an unlock (docs/calibration.md#dynamics-from-snaps; "
            "rtr measure-synth ROBOT --out DIR --snaps writes an example)"
        )
    snaps = list(meas.snaps)
    if ids is not None:
        known = {e.id for e in snaps}
        for i in ids:
            if i not in known:
                raise CalibrationError(
                    f"--train: {i!r} is not a snap experiment; snaps: {', '.join(sorted(known))}"
                )
        snaps = [meas.experiment(i) for i in ids]
    reg = _registration(meas)
    mk = meas.markers
    out = []
    for e in snaps:
        j = _check_protocol(e, robot)
        if e.time_s is None:  # pragma: no cover - the loader requires it
            raise CalibrationError(f"experiment {e.id!r}: a snap needs time stamps (time_s)")
        if e.markers_tracker_m is not None and reg is not None:
            y = to_base(reg.T_base_tracker, e.markers_tracker_m)
            keep = mk.link > 0
            lk, off, yk = mk.link[keep], mk.offset_m[keep], y[:, keep]
            theta = _locked_series_angles(robot, j, e.theta_lock_rad, lk, off, yk, e.id)
            r, jac = _residual_and_jacobian(robot, theta, lk, off, yk)
            col = jac[:, :, j]
            dof = r.size - e.frames.size
            sigma2 = float(np.sum(r**2) / dof)
            sigma = np.sqrt(sigma2 / np.einsum("fi,fi->f", col, col))
            posture = theta[0].copy()  # the locked joints' fitted constants
            rms = float(np.sqrt(np.mean(np.sum(r.reshape(r.shape[0], -1, 3) ** 2, axis=2))))
            series = theta[:, j]
            if not np.all(sigma > 0):
                sigma = None  # noiseless markers: unweighted
        elif e.angles_rad is not None:
            series = e.angles_rad[:, j]
            posture = e.angles_rad.mean(axis=0)
            sigma, rms = None, 0.0
        else:  # pragma: no cover - the loader gives one of the two
            raise CalibrationError(f"experiment {e.id!r}: no markers and no angles")
        posture[j] = e.theta_lock_rad[j]
        out.append(SnapSeries(e, j, e.time_s, np.asarray(series), sigma, posture, rms))
    return out


# ---- the fit ---------------------------------------------------------------------------------


def parse_dynamics_fit(spec: str | Sequence[str]) -> tuple[str, ...]:
    items = [s.strip() for s in (spec.split(",") if isinstance(spec, str) else spec) if s.strip()]
    bad = [i for i in items if i not in DYNAMICS_FIT_CHOICES]
    if not items or bad:
        raise CalibrationError(
            f"--fit: {bad[0] if bad else spec!r} is not a dynamics parameter; choose from "
            f"{', '.join(DYNAMICS_FIT_CHOICES)}"
        )
    if len(set(items)) != len(items):
        raise CalibrationError(f"--fit: {','.join(items)} names a parameter twice")
    return tuple(items)


@dataclass(frozen=True)
class DynamicsParameter:
    """One fitted dynamics parameter: value, Jacobian standard error and t-interval, the
    profile-likelihood 95 % interval (``ci95``, the reported one), unit, start value."""

    name: str
    value: float
    stderr: float
    ci95_jacobian: tuple[float, float]
    ci95_profile: tuple[float, float]
    unit: str
    start: float

    @property
    def ci95(self) -> tuple[float, float]:
        return self.ci95_profile

    def to_dict(self) -> dict[str, Any]:
        return {
            "value": self.value,
            "stderr": self.stderr,
            "ci95": list(self.ci95),
            "ci95_profile": list(self.ci95_profile),
            "ci95_jacobian": list(self.ci95_jacobian),
            "unit": self.unit,
            "start": self.start,
            "robot_field": f"dynamics.{FIELDS[self.name]}",
        }


@dataclass(frozen=True)
class SnapReport:
    """One snap at the fit: its joint (1-based), frames, the fitted unlock instant and
    start angle, the residual (deg RMS), the swing (peak speed, overshoot past the
    equilibrium), the linearised swing's natural frequency and damping ratio, the rate the
    fit needs against the rate it had."""

    id: str
    joint: int
    n_frames: int
    rate_hz: float
    needed_rate_hz: float
    t0_s: float
    theta0_deg: float
    equilibrium_deg: float
    bias_nm: float
    rest_shift_deg: float
    rms_residual_deg: float
    peak_speed_deg_s: float
    overshoot_deg: float
    natural_hz: float
    damping_ratio: float

    def to_dict(self) -> dict[str, Any]:
        return dict(self.__dict__)


@dataclass(frozen=True)
class DynamicsResult:
    """The dynamics fit and what produced it."""

    parameters: tuple[DynamicsParameter, ...]
    snaps: tuple[SnapReport, ...]
    robot: Robot
    registration: Registration | None
    weighted: bool
    chi2: float
    chi2_per_dof: float
    n_frames: int
    dof: int
    nfev: int
    status: str
    interval: str = "profile likelihood (95 %, chi2_1 = 3.841 scaled by max(1, chi2/dof))"
    fixed: dict[str, float] = field(default_factory=dict)
    #: per snap id: (time_s (F,), measured θ (F,), fitted θ (F,)) in rad, for figures
    curves: dict[str, tuple[FloatArray, FloatArray, FloatArray]] = field(default_factory=dict)

    def parameter(self, name: str) -> DynamicsParameter:
        for p in self.parameters:
            if p.name == name:
                return p
        raise KeyError(name)

    def to_dict(self) -> dict[str, Any]:
        return {
            "fit": "dynamics",
            "parameters": {p.name: p.to_dict() for p in self.parameters},
            "fixed": self.fixed,
            "snaps": [s.to_dict() for s in self.snaps],
            "weighted": self.weighted,
            "chi2": self.chi2,
            "chi2_per_dof": self.chi2_per_dof,
            "n_frames": self.n_frames,
            "dof": self.dof,
            "nfev": self.nfev,
            "status": self.status,
            "interval": self.interval,
            "model": "reduced one-joint snap model, frictionless tendons, no gravity "
            "(rtrkit.analysis.calibration.dynamics_fit)",
            "registration": None
            if self.registration is None
            else {
                "estimated": self.registration.estimated,
                "residual_rms_m": self.registration.residual_rms_m,
                "n_points": self.registration.n_points,
            },
        }


class _Problem:
    """The stacked weighted residual over the snaps, in scaled parameters: the fitted
    globals divided by their start values, then (t0, θ0) per snap."""

    def __init__(self, robot: Robot, series: Sequence[SnapSeries], names: Sequence[str]):
        self.robot = robot
        self.series = list(series)
        self.names = list(names)
        self.models = [
            snap_model(robot, s.posture_rad, s.joint, s.experiment.tension_n) for s in series
        ]
        self.start = {
            "damping": float(robot.dynamics.joint_damping),
            "link_mass": float(robot.link_mass_kg[0]),
        }
        self.weighted = all(s.sigma_rad is not None for s in series)
        self.nfev = 0

    @property
    def n_global(self) -> int:
        return len(self.names)

    def x0(self) -> FloatArray:
        x = [1.0] * self.n_global
        for s in self.series:
            x += [s.experiment.unlock_at_s, float(s.posture_rad[s.joint]), 0.0]
        return np.array(x)

    def values(self, x: FloatArray) -> tuple[float, float]:
        v = dict(self.start)
        for i, name in enumerate(self.names):
            v[name] = float(x[i]) * self.start[name]
        return v["damping"], v["link_mass"]

    def residual_and_jacobian(self, x: FloatArray) -> tuple[FloatArray, FloatArray]:
        self.nfev += 1
        c, m = self.values(x)
        g = self.n_global
        rs, js = [], []
        for e_i, (s, mod) in enumerate(zip(self.series, self.models, strict=True)):
            t0, th0, tb = (float(v) for v in x[g + NUISANCE * e_i : g + NUISANCE * (e_i + 1)])
            rel = s.time_s - t0
            after = rel > 0
            th = np.full(rel.size, th0)
            w = np.zeros(rel.size)
            sens = np.zeros((rel.size, 4))
            sens[:, 2] = 1.0
            th_a, w_a, s_a = mod.simulate(rel[after], th0, c, m, tb)
            th[after], w[after], sens[after] = th_a, w_a, s_a
            scale = 1.0 if s.sigma_rad is None else 1.0 / s.sigma_rad
            rs.append((th - s.theta_rad) * scale)
            jac = np.zeros((rel.size, x.size))
            for i, name in enumerate(self.names):
                col = 0 if name == "damping" else 1
                jac[:, i] = sens[:, col] * self.start[name]
            at = g + NUISANCE * e_i
            jac[:, at] = -w
            jac[:, at + 1] = sens[:, 2]
            jac[:, at + 2] = sens[:, 3]
            js.append(jac * (scale if np.ndim(scale) == 0 else np.asarray(scale)[:, None]))
        return np.concatenate(rs), np.concatenate(js)

    def solve(
        self, x0: FloatArray, fixed: dict[int, float] | None = None, tol: float = 1e-10
    ) -> tuple[FloatArray, float, Any]:
        """Least squares from ``x0`` with the entries ``fixed`` (index: value) held."""
        fixed = fixed or {}
        free = np.array([i for i in range(x0.size) if i not in fixed], dtype=np.int64)

        def full(z: FloatArray) -> FloatArray:
            x = x0.copy()
            x[free] = z
            for i, v in fixed.items():
                x[i] = v
            return x

        cache: dict[bytes, tuple[FloatArray, FloatArray]] = {}

        def both(z: FloatArray) -> tuple[FloatArray, FloatArray]:
            key = z.tobytes()
            if key not in cache:
                cache.clear()
                cache[key] = self.residual_and_jacobian(full(z))
            return cache[key]

        lo = np.full(free.size, -np.inf)
        hi = np.full(free.size, np.inf)
        lo[free < self.n_global] = 1.0 / GLOBAL_SPAN  # the globals, scaled by their start
        hi[free < self.n_global] = GLOBAL_SPAN
        sol = optimize.least_squares(
            lambda z: both(z)[0],
            np.clip(x0[free], lo, hi),
            jac=lambda z: both(z)[1][:, free],
            bounds=(lo, hi),
            method="trf",
            x_scale="jac",
            xtol=tol,
            ftol=tol,
            gtol=tol,
            max_nfev=200,
        )
        x = full(sol.x)
        return x, float(sol.fun @ sol.fun), sol


def _check_rates(problem: _Problem) -> list[float]:
    """The rate each snap needs at the start parameters; an error for one sampled too
    slowly or too briefly."""
    c, m = problem.values(problem.x0())
    needed = []
    for s, mod in zip(problem.series, problem.models, strict=True):
        e = s.experiment
        lam = mod.poles(c, m, float(s.posture_rad[s.joint]))
        fast = float(np.abs(lam).max())
        need = FRAMES_PER_PERIOD * fast / (2 * math.pi)
        rate = float(e.rate_hz or 0.0)
        kk = -float(mod.torque_slope(mod.equilibrium(float(s.posture_rad[s.joint]))))
        zeta = c / (2 * math.sqrt(kk * mod.inertia(m)))
        if rate < need:
            raise CalibrationError(
                f"experiment {e.id!r}: rate_hz {rate:g} Hz is too low for the swing of joint "
                f"{s.joint + 1}: at the robot file's dynamics (link_mass {m:g} kg, "
                f"joint_damping {c:g} N·m·s/rad) its fastest mode is {fast / (2 * math.pi):.4g} "
                f"Hz (damping ratio {zeta:.2g}); the fit needs rate_hz >= {need:.4g} Hz "
                f"({FRAMES_PER_PERIOD:g} frames per period). Record it faster, or snap a joint "
                "nearer the base (more inertia, a slower swing)"
            )
        after = int(np.sum(s.time_s > e.unlock_at_s))
        if after < MIN_SWING_FRAMES:
            raise CalibrationError(
                f"experiment {e.id!r}: {after} frames after the unlock (at_s "
                f"{e.unlock_at_s:g} s); the fit needs >= {MIN_SWING_FRAMES} to follow the swing"
            )
        needed.append(need)
    return needed


def _profile_interval(
    problem: _Problem, x_hat: FloatArray, chi2_min: float, i: int, threshold: float, h: float
) -> tuple[float, float]:
    """The profile-likelihood interval of global ``i`` (scaled): where the profile χ² is
    ``chi2_min + threshold``, bracketed outward from ``x_hat[i]`` in steps of ``h``."""
    warm = {+1: x_hat.copy(), -1: x_hat.copy()}

    def excess(v: float, side: int) -> float:
        x, chi2, _ = problem.solve(warm[side], {i: v}, tol=1e-8)
        warm[side] = x
        return chi2 - chi2_min - threshold

    ends = []
    name = problem.names[i]
    for side in (-1, +1):
        v0 = float(x_hat[i])
        step = max(h, 1e-3 * v0)
        inner = v0
        outer = v0 + side * step
        while True:
            if outer <= 0 or outer > v0 * PROFILE_SPAN or outer < v0 / PROFILE_SPAN:
                raise CalibrationError(
                    f"{name} is not identified by these snaps: its profile likelihood stays "
                    f"within the 95 % threshold from {v0 * problem.start[name]:.4g} to "
                    f"{max(outer, 0.0) * problem.start[name]:.4g} {UNITS[name]}; add snaps "
                    "that swing (less damped, sampled faster) or fit fewer parameters"
                )
            if excess(outer, side) > 0:
                break
            inner, outer = outer, v0 + side * (abs(outer - v0) * 2.0)
        warm[side] = x_hat.copy()
        excess(inner, side)  # warm start near the root
        root = optimize.brentq(
            lambda v, sd=side: excess(v, sd), min(inner, outer), max(inner, outer), xtol=1e-6
        )
        ends.append(root * problem.start[name])
    return ends[0], ends[1]


def fit_dynamics(
    meas: Measurements,
    fit: Sequence[str] = DYNAMICS_FIT_CHOICES,
    *,
    train: Sequence[str] | None = None,
    tol: float = 1e-10,
) -> DynamicsResult:
    """Fit ``fit`` (items of :data:`DYNAMICS_FIT_CHOICES`) to the snaps of ``meas`` (those
    named by ``train``, default all); see the module docstring."""
    names = parse_dynamics_fit(fit)
    robot = meas.robot
    if "link_mass" in names and np.ptp(robot.link_mass_kg) != 0:
        raise CalibrationError(
            f"--fit link_mass: {robot.name} has per-link masses; the fit has one link_mass "
            "for every link (give the robot file one value)"
        )
    series = snap_series(meas, train)
    problem = _Problem(robot, series, names)
    needed = _check_rates(problem)
    x, chi2, sol = problem.solve(problem.x0(), tol=tol)
    m_obs = int(sum(s.time_s.size for s in series))
    p = x.size
    dof = m_obs - p
    if dof <= 0:
        raise CalibrationError(f"{m_obs} frames for {p} parameters: record longer snaps")
    r, jac = problem.residual_and_jacobian(x)
    chi2_dof = chi2 / dof
    s2 = max(1.0, chi2_dof) if problem.weighted else chi2_dof
    try:
        cov = s2 * np.linalg.inv(jac.T @ jac)
        stderr_all = np.sqrt(np.maximum(np.diag(cov), 0.0))
    except np.linalg.LinAlgError:
        stderr_all = np.full(p, np.inf)
    tq = float(stats.t.ppf(0.975, dof))
    params = []
    for i, name in enumerate(names):
        st = problem.start[name]
        value = float(x[i]) * st
        se = float(stderr_all[i]) * st
        if not math.isfinite(se) or se > MAX_RELATIVE_STDERR * value:
            raise CalibrationError(
                f"{name} is not identified by these snaps (standard error {se:.3g} "
                f"{UNITS[name]} on {value:.4g}); add snaps that swing (less damped, sampled "
                "faster) or fit fewer parameters"
            )
        lo_hi = _profile_interval(problem, x, chi2, i, s2 * CHI2_95, float(stderr_all[i]))
        params.append(
            DynamicsParameter(
                name, value, se, (value - tq * se, value + tq * se), lo_hi, UNITS[name], st
            )
        )
    c, m = problem.values(x)
    reports = []
    curves: dict[str, tuple[FloatArray, FloatArray, FloatArray]] = {}
    g = problem.n_global
    at = 0
    for e_i, (s, mod) in enumerate(zip(series, problem.models, strict=True)):
        k = s.time_s.size
        res = r[at : at + k] * (1.0 if s.sigma_rad is None else s.sigma_rad)
        at += k
        curves[s.id] = (s.time_s, s.theta_rad, s.theta_rad + res)
        t0, th0, tb = (float(v) for v in x[g + NUISANCE * e_i : g + NUISANCE * (e_i + 1)])
        eq = mod.equilibrium(th0, tb)
        kk = -float(mod.torque_slope(eq))
        inertia = mod.inertia(m)
        rel = np.linspace(0.0, max(float(s.time_s[-1] - t0), 1e-6), 2000)
        th, w, _ = mod.simulate(rel, th0, c, m, tb)
        if np.abs(th).max() > mod.limit_rad:
            raise CalibrationError(
                f"experiment {s.id!r}: the fitted swing of joint {s.joint + 1} reaches its "
                f"limit ±{math.degrees(mod.limit_rad):.4g}°; the model has no stop (snap under "
                "a smaller tension)"
            )
        direction = math.copysign(1.0, eq - th0)
        reports.append(
            SnapReport(
                id=s.id,
                joint=s.joint + 1,
                n_frames=k,
                rate_hz=float(s.experiment.rate_hz or 0.0),
                needed_rate_hz=needed[e_i],
                t0_s=t0,
                theta0_deg=math.degrees(th0),
                equilibrium_deg=math.degrees(eq),
                bias_nm=tb,
                rest_shift_deg=math.degrees(eq - mod.equilibrium(th0)),
                rms_residual_deg=math.degrees(float(np.sqrt(np.mean(res**2)))),
                peak_speed_deg_s=math.degrees(float(np.abs(w).max())),
                overshoot_deg=max(0.0, math.degrees(float(np.max(direction * (th - eq))))),
                natural_hz=math.sqrt(kk / inertia) / (2 * math.pi),
                damping_ratio=c / (2 * math.sqrt(kk * inertia)),
            )
        )
    dyn = robot.dynamics.model_dump()
    dyn["joint_damping"] = c
    dyn["link_mass"] = m
    fitted = robot.with_changes(
        name=f"{robot.name}-calibrated",
        dynamics=dyn,
        description=(
            f"{robot.name} with dynamics fitted to the snaps of {meas.folder} ("
            + ", ".join(f"{p_.name} = {p_.value:.6g} ± {p_.stderr:.2g}" for p_ in params)
            + f"; snaps {', '.join(s.id for s in series)})"
        ),
    )
    fixed = {FIELDS[n_]: problem.start[n_] for n_ in DYNAMICS_FIT_CHOICES if n_ not in names}
    return DynamicsResult(
        parameters=tuple(params),
        snaps=tuple(reports),
        robot=fitted,
        registration=_registration(meas),
        weighted=problem.weighted,
        chi2=chi2,
        chi2_per_dof=chi2_dof,
        n_frames=m_obs,
        dof=dof,
        nfev=problem.nfev,
        status=str(sol.message),
        fixed=fixed,
        curves=curves,
    )
