"""Fitting the statics to measured postures: friction, free stiffness, tension offsets.

Data: per experiment e the measured mean joint angles ``θ̂_e`` (n,) (tracked markers
registered and fitted frame by frame, :mod:`~rtrkit.analysis.calibration.angles`, or
encoders). Model: the statics equilibrium ``θ_e(p)`` (:func:`rtrkit.model.statics.solve`,
its locks, tensions and payload) at parameters p ⊂ {μ, k_free, δ_k}. The fit is

    min_p ½ Σ_{e ∈ train} r_eᵀ Σ_e⁻¹ r_e,   r_e = (θ_e(p) − θ̂_e) over the joints not
                                             rigidly locked (rad)

by ``scipy.optimize.least_squares`` (trust-region reflective, bounds μ ∈ [0, 2],
k_free > 0, δ_k > −(the smallest tension it is added to)). Its Jacobian ``∂θ_e/∂p`` is
exact, by implicit differentiation of the equilibrium
(:func:`rtrkit.model.sensitivity.theta_sensitivity`: one linear solve per experiment);
``jacobian="2-point"`` swaps in least_squares' finite differences of the statics (the
benchmark's baseline). Tension offsets δ_k are added to the commanded tension of tendon k
in the experiments that load it (T_k > 0); only tendons loaded in some training experiment
are fitted (the others are not identifiable from the data).

``Σ_e`` is the covariance of experiment e's mean angles (from the marker fit,
:mod:`~rtrkit.analysis.calibration.angles`; the frames' variance for encoder data): with
one marker per link neighbouring joints' estimates are strongly anti-correlated, and an
unweighted fit whose errors are taken as independent under-states the uncertainty of μ
about threefold (measured: 53 % coverage of a nominal 95 % interval). The registration's
error is shared by all experiments; its covariance, carried into the angles
(``G Σ_reg Gᵀ``, :mod:`~rtrkit.analysis.calibration.registration`), couples them (without
it k_free's interval covered 78 %). Without a covariance for every training experiment
the fit is unweighted (Σ = I).

Uncertainty, two ways:

* standard errors from the Jacobian at the optimum: ``cov = s² (J_wᵀJ_w)⁻¹`` with the
  whitened Jacobian ``J_w = L⁻¹ J`` (``Σ = L Lᵀ``) and ``s² = max(1, χ²/(m − p))`` (the
  reduced χ² inflates the errors where the model does not fit the data to within its
  noise; unweighted: ``s² = Σ r² / (m − p)``), and the 95 % interval
  ``p̂ ± t_{0.975, m−p} · stderr``;
* a bootstrap percentile interval (2.5 %, 97.5 %) from refits on resampled data: over the
  training experiments (resampled with replacement) when there are at least
  ``MIN_EXPERIMENTS_BOOTSTRAP`` of them, else over each training experiment's tracked
  frames (too few experiments give a degenerate experiment bootstrap; the paper's default
  training set has two). ``bootstrap_over`` chooses explicitly. The frame bootstrap sees
  only the frame-to-frame noise: errors shared by all frames (the registration, marker
  offsets, the model itself) are invisible to it, so it can be narrower than the Jacobian
  interval (benchmarks/bench_calibration.py measures both coverages: 94 % against 98-100 %).
  ``ci95`` (what the command line and JSON report as the interval) is the Jacobian's.
  By default (``bootstrap_method="linear"``) each resample's refit is the Gauss-Newton step
  from the fit ``p̂`` on the resampled targets, with the exact Jacobian at ``p̂`` (computed
  once): ``p_b = p̂ + argmin ‖W_b (J_b δ − (t_b − θ(p̂)))‖``, clipped to the bounds. No
  statics solve per resample, so 200 resamples cost milliseconds instead of 200 fits
  (5–10 s on 2 cores); the resamples move the targets by about the noise, where the model
  is linear to far below the interval's width (tests/test_calibration_speed.py compares it
  with ``"refit"``, the full nonlinear refit of every resample, and their coverage).

By default the training set is the experiments with no lock and no payload (as the paper
calibrates μ = 0.085 from the unloaded robot); the rest validate. Every experiment gets the
paper-style error line: the measured minus the predicted angle over all joints, mean ± std
(and the largest magnitude), in degrees.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray
from scipy import optimize, stats

from rtrkit.analysis.calibration.angles import FrameAngles, fit_frame_angles, summarise_frames
from rtrkit.analysis.calibration.errors import CalibrationError
from rtrkit.analysis.calibration.fit_report import (
    UNITS,
    CalibrationResult,
    ExperimentReport,
    ParameterEstimate,
    _parameter_estimates,
)
from rtrkit.analysis.calibration.measurements import Experiment, Measurements
from rtrkit.analysis.calibration.registration import Registration, kabsch, to_base
from rtrkit.model import statics
from rtrkit.model.errors import ConvergenceError, RtrError
from rtrkit.model.robot import TENDON_NAMES, Robot
from rtrkit.model.sensitivity import theta_sensitivity

FloatArray = NDArray[np.float64]

#: What ``--fit`` accepts; ``tendon_offsets`` expands to ``offset_t1`` .. ``offset_t4``.
FIT_CHOICES = ("mu", "k_free", "tendon_offsets")
MIN_EXPERIMENTS_BOOTSTRAP = 4
STATICS_TOL_NM = 1e-14

__all__ = [
    "FIT_CHOICES",
    "UNITS",
    "CalibrationResult",
    "Estimation",
    "ExperimentReport",
    "ParameterEstimate",
    "calibrate",
    "estimate",
    "parse_fit",
]


# ---- estimation: registration and per-frame angles --------------------------------------------


@dataclass(frozen=True)
class Estimation:
    """A measurement folder reduced to postures: the registration (None when no experiment
    has markers) and each experiment's :class:`FrameAngles`, by id."""

    measurements: Measurements
    registration: Registration | None
    angles: dict[str, FrameAngles]


def _base_pairs(meas: Measurements) -> tuple[FloatArray, FloatArray]:
    """Tracker positions (K, 3) of every base-marker observation and their base offsets."""
    mk = meas.markers
    base = mk.base
    xs, bs = [], []
    for e in meas.experiments:
        if e.markers_tracker_m is not None and base.any():
            xs.append(e.markers_tracker_m[:, base].reshape(-1, 3))
            bs.append(np.broadcast_to(mk.offset_m[base], (e.frames.size, int(base.sum()), 3)))
    if not xs:
        return np.zeros((0, 3)), np.zeros((0, 3))
    return np.concatenate(xs), np.concatenate(bs).reshape(-1, 3)


def estimate(meas: Measurements) -> Estimation:
    """Register the tracker to the base and fit every frame's joint angles."""
    mk = meas.markers
    reg: Registration | None = None
    if any(e.markers_tracker_m is not None for e in meas.experiments):
        x, b = _base_pairs(meas)
        if meas.tracker_to_base is None:
            reg = kabsch(x, b)
        elif x.shape[0]:
            d = np.linalg.norm(to_base(meas.tracker_to_base, x) - b, axis=1)
            rms = float(np.sqrt(np.mean(d**2)))
            reg = Registration(meas.tracker_to_base, rms, float(d.max()), int(d.size), False)
        else:
            reg = Registration(meas.tracker_to_base, math.nan, math.nan, 0, False)
    angles: dict[str, FrameAngles] = {}
    for e in meas.experiments:
        if e.markers_tracker_m is not None and reg is not None:
            y = to_base(reg.T_base_tracker, e.markers_tracker_m)
            angles[e.id] = fit_frame_angles(meas.robot, mk.link, mk.offset_m, y)
        elif e.angles_rad is not None:
            angles[e.id] = summarise_frames(e.angles_rad)
    return Estimation(meas, reg, angles)


# ---- the model at trial parameters --------------------------------------------------------------


def parse_fit(spec: str | Sequence[str]) -> tuple[str, ...]:
    """``"mu,k_free"`` -> ("mu", "k_free"); ``tendon_offsets`` kept as one item."""
    items = [s.strip() for s in (spec.split(",") if isinstance(spec, str) else spec) if s.strip()]
    if not items:
        raise CalibrationError(f"--fit: nothing to fit; choose from {', '.join(FIT_CHOICES)}")
    for it in items:
        if it not in FIT_CHOICES:
            raise CalibrationError(
                f"--fit: {it!r} is unknown; choose from {', '.join(FIT_CHOICES)} (the statics) "
                "or damping, link_mass (the dynamics, from snaps)"
            )
    if len(set(items)) != len(items):
        raise CalibrationError(f"--fit: {','.join(items)} names a parameter twice")
    return tuple(items)


class _Model:
    """θ_e(p) and ∂θ_e/∂p for the experiments, warm-started from the last solution."""

    def __init__(self, robot: Robot, experiments: Sequence[Experiment], names: Sequence[str]):
        self.robot = robot
        self.experiments = list(experiments)
        self.names = list(names)
        self._warm: dict[str, FloatArray] = {}
        self._cache: tuple[bytes, list[statics.StaticsResult], Robot] | None = None

    def params_robot(self, x: FloatArray) -> tuple[Robot, float, FloatArray]:
        mu = self.robot.mu
        k = None
        offsets = np.zeros(4)
        for name, v in zip(self.names, x, strict=True):
            if name == "mu":
                mu = float(v)
            elif name == "k_free":
                k = float(v)
            else:
                offsets[TENDON_NAMES.index(name[7:])] = float(v)
        rb = self.robot
        if k is not None or mu != rb.mu:
            joints = rb.joints.model_dump()
            if k is not None:
                joints["k_free"] = k
            rb = rb.with_changes(joints=joints, friction={"mu": mu})
        return rb, mu, offsets

    def solve(self, x: FloatArray) -> tuple[list[statics.StaticsResult], Robot]:
        key = np.asarray(x, dtype=float).tobytes()
        if self._cache is not None and self._cache[0] == key:
            return self._cache[1], self._cache[2]
        rb, mu, offsets = self.params_robot(x)
        out = []
        for e in self.experiments:
            tension = np.where(e.tension_n > 0, e.tension_n + offsets, e.tension_n)
            start = self._warm.get(e.id)
            try:
                res = self._solve_one(rb, e, tension, mu, start)
            except ConvergenceError:
                try:  # a warm start on the wrong side of a stop: retry from the lock angles
                    res = self._solve_one(rb, e, tension, mu, None)
                except RtrError as exc:
                    raise CalibrationError(
                        f"statics of experiment {e.id} at "
                        + ", ".join(f"{n} = {v:.6g}" for n, v in zip(self.names, x, strict=True))
                        + f": {exc}"
                    ) from None
            self._warm[e.id] = res.theta_rad
            out.append(res)
        self._cache = (key, out, rb)
        return out, rb

    @staticmethod
    def _solve_one(
        rb: Robot,
        e: Experiment,
        tension: FloatArray,
        mu: float,
        theta_init_rad: FloatArray | None,
    ) -> statics.StaticsResult:
        """Experiment ``e``'s equilibrium at tensions ``tension`` (N, offsets added)."""
        return statics.solve(
            rb,
            e.locked,
            e.theta_lock_rad,
            tension_n=np.maximum(tension, 0.0),
            payload=e.payload,
            mu=mu,
            theta_init_rad=theta_init_rad,
            tol=STATICS_TOL_NM,
        )

    def sensitivity(self, x: FloatArray) -> list[FloatArray]:
        results, rb = self.solve(x)
        out = []
        for e, res in zip(self.experiments, results, strict=True):
            s = theta_sensitivity(rb, res, self.names)
            for c, name in enumerate(self.names):
                if name.startswith("offset_") and e.tension_n[TENDON_NAMES.index(name[7:])] <= 0:
                    s[:, c] = 0.0  # the offset is added only where the tendon is loaded
            out.append(s)
        return out


def _expand(fit: Sequence[str], train: Sequence[Experiment]) -> list[str]:
    names: list[str] = []
    for f in fit:
        if f == "tendon_offsets":
            loaded = [
                t for k, t in enumerate(TENDON_NAMES) if any(e.tension_n[k] > 0 for e in train)
            ]
            if not loaded:
                raise CalibrationError(
                    "--fit tendon_offsets: no training experiment loads a tendon (all tensions 0)"
                )
            names += [f"offset_{t}" for t in loaded]
        else:
            names.append(f)
    return names


def _start_and_bounds(
    robot: Robot, names: Sequence[str], train: Sequence[Experiment]
) -> tuple[FloatArray, FloatArray, FloatArray]:
    x0, lo, hi = [], [], []
    for name in names:
        if name == "mu":
            x0.append(robot.mu)
            lo.append(0.0)
            hi.append(2.0)
        elif name == "k_free":
            if np.ptp(robot.k_free_per_joint) != 0:
                raise CalibrationError(
                    f"--fit k_free: {robot.name} has per-joint k_free values; the fit has one "
                    "k_free for every joint (give the robot file one value)"
                )
            x0.append(float(robot.k_free_per_joint[0]))
            lo.append(1e-9)
            hi.append(np.inf)
        else:
            k = TENDON_NAMES.index(name[7:])
            loads = [e.tension_n[k] for e in train if e.tension_n[k] > 0]
            x0.append(0.0)
            lo.append(-0.999 * min(loads))
            hi.append(np.inf)
    x = np.array(x0)
    lo_a, hi_a = np.array(lo), np.array(hi)
    x = np.clip(x, lo_a + 1e-12 * np.maximum(1.0, np.abs(lo_a)), hi_a)
    return x, lo_a, hi_a


def _mask(e: Experiment, robot: Robot) -> NDArray[np.bool_]:
    """The angles that enter the fit: joints not rigidly locked."""
    if robot.k_lock_per_joint is not None:
        return np.ones(robot.n_joints, dtype=bool)
    return np.asarray(~e.locked)


def _whitener(est: Estimation, experiments: Sequence[Experiment]) -> FloatArray | None:
    """``L⁻¹`` over the stacked residual of ``experiments`` (their fitted joints), with
    ``L Lᵀ = C`` the covariance of their mean angles: each experiment's own (the marker
    noise) plus the registration's, which all of them share (``G Σ_reg Gᵀ``). None unless
    every experiment has a covariance."""
    blocks, gs = [], []
    robot = est.measurements.robot
    reg = est.registration
    for e in experiments:
        fa = est.angles[e.id]
        if fa.cov_mean_rad2 is None:
            return None
        m = _mask(e, robot)
        blocks.append(fa.cov_mean_rad2[np.ix_(m, m)])
        gs.append(None if fa.d_mean_d_twist is None else fa.d_mean_d_twist[m])
    size = sum(b.shape[0] for b in blocks)
    cov = np.zeros((size, size))
    g = np.zeros((size, 6))
    at = 0
    for b, gi in zip(blocks, gs, strict=True):
        k = b.shape[0]
        cov[at : at + k, at : at + k] = b
        if gi is not None:
            g[at : at + k] = gi
        at += k
    if reg is not None and reg.cov_twist is not None:
        cov += g @ reg.cov_twist @ g.T
    try:
        return np.asarray(np.linalg.inv(np.linalg.cholesky(cov)))
    except np.linalg.LinAlgError:
        return None


def _least_squares(
    model: _Model,
    targets: Sequence[FloatArray],
    x0: FloatArray,
    lo: FloatArray,
    hi: FloatArray,
    jacobian: str,
    tol: float,
    whiten: FloatArray | None = None,
) -> optimize.OptimizeResult:
    masks = [_mask(e, model.robot) for e in model.experiments]

    def _w(a: FloatArray) -> FloatArray:
        return a if whiten is None else whiten @ a

    def fun(x: FloatArray) -> FloatArray:
        results, _ = model.solve(x)
        return _w(
            np.concatenate(
                [(r.theta_rad - t)[m] for r, t, m in zip(results, targets, masks, strict=True)]
            )
        )

    def jac(x: FloatArray) -> FloatArray:
        return _w(np.concatenate([s[m] for s, m in zip(model.sensitivity(x), masks, strict=True)]))

    jac_arg: Callable[..., Any] | str = jac if jacobian == "analytic" else jacobian
    return optimize.least_squares(
        fun,
        x0,
        jac=jac_arg,  # type: ignore[arg-type]
        bounds=(lo, hi),
        method="trf",
        x_scale="jac",
        xtol=tol,
        ftol=tol,
        gtol=tol,
        max_nfev=200,
    )


def _resample_targets(
    est: Estimation, train: Sequence[Experiment], rng: np.random.Generator, over: str
) -> tuple[list[Experiment], list[FloatArray]]:
    if over == "experiments":
        idx = rng.integers(0, len(train), len(train))
        exps = [train[i] for i in idx]
        return exps, [est.angles[e.id].mean_rad for e in exps]
    targets = []
    for e in train:
        th = est.angles[e.id].theta_rad
        targets.append(th[rng.integers(0, th.shape[0], th.shape[0])].mean(axis=0))
    return list(train), targets


def _training_set(meas: Measurements, train: Sequence[str] | None) -> list[Experiment]:
    """The training experiments: ``train``'s ids, checked, or by default those with no
    locks and no payload."""
    ids = [e.id for e in meas.experiments]
    if train is None:
        train_set = [e for e in meas.experiments if not e.has_locks and not e.has_payload]
        if not train_set:
            raise CalibrationError(
                "no experiment without locks and payload to train on; name them with --train"
            )
    else:
        unknown = [t for t in train if t not in ids]
        if unknown:
            raise CalibrationError(f"--train: no experiment {unknown[0]!r}; ids: {', '.join(ids)}")
        if len(set(train)) != len(train):
            raise CalibrationError("--train names an experiment twice")
        train_set = [meas.experiment(t) for t in train]
    return train_set


def _jacobian_stderr(
    model: _Model,
    x: FloatArray,
    train_set: Sequence[Experiment],
    whiten: FloatArray | None,
    sol: optimize.OptimizeResult,
    dof: int,
) -> tuple[FloatArray, float, float]:
    """Standard errors (p,) from the (whitened) Jacobian at the optimum ``x``, the reduced
    χ² and the t quantile ``t_{0.975, dof}`` (see the module docstring)."""
    robot = model.robot
    p = len(model.names)
    sens = model.sensitivity(x)
    jmat = np.concatenate([s[_mask(e, robot)] for s, e in zip(sens, train_set, strict=True)])
    if whiten is not None:
        jmat = whiten @ jmat
    chi2_dof = float(sol.fun @ sol.fun) / dof
    # weighted by the angles' covariance: the residuals are in units of their standard
    # deviation; scaled by the reduced χ² where that exceeds 1 (model error, or noise the
    # covariance misses). Unweighted: s² = Σr²/dof.
    s2 = max(1.0, chi2_dof) if whiten is not None else chi2_dof
    jtj = jmat.T @ jmat
    try:
        cov = s2 * np.linalg.inv(jtj)
        stderr = np.sqrt(np.maximum(np.diag(cov), 0.0))
        if not np.all(np.isfinite(stderr)) or np.linalg.cond(jtj) > 1e14:
            raise np.linalg.LinAlgError
    except np.linalg.LinAlgError:
        stderr = np.full(p, np.inf)  # the data do not determine the parameters
    tq = float(stats.t.ppf(0.975, dof))
    return stderr, chi2_dof, tq


def _bootstrap_over(bootstrap_over: str, train_set: Sequence[Experiment]) -> str:
    """What the bootstrap resamples: ``experiments`` or ``frames`` (``auto``: experiments
    when there are at least MIN_EXPERIMENTS_BOOTSTRAP training experiments)."""
    over = bootstrap_over
    if over == "auto":
        over = "experiments" if len(train_set) >= MIN_EXPERIMENTS_BOOTSTRAP else "frames"
    if over not in ("experiments", "frames"):
        raise CalibrationError(f"bootstrap_over: {over!r}; valid: auto, experiments, frames")
    return over


def _bootstrap_fits(
    est: Estimation,
    train_set: Sequence[Experiment],
    names: Sequence[str],
    x: FloatArray,
    lo: FloatArray,
    hi: FloatArray,
    whiten: FloatArray | None,
    bootstrap: int,
    bootstrap_over: str,
    seed: int,
) -> tuple[FloatArray, str, int]:
    """``bootstrap`` refits on resampled data, started from ``x``: their parameters
    (resamples, p), what was resampled (``experiments`` or ``frames``) and how many refits
    failed."""
    robot = est.measurements.robot
    p = len(names)
    over = _bootstrap_over(bootstrap_over, train_set)
    rng = np.random.default_rng(seed)
    samples, failed = [], 0
    for _ in range(bootstrap):
        exps, tg = _resample_targets(est, train_set, rng, over)
        try:
            wb = None if whiten is None else _whitener(est, exps)
            b = _least_squares(_Model(robot, exps, names), tg, x, lo, hi, "analytic", 1e-10, wb)
            samples.append(b.x)
        except (CalibrationError, RtrError, np.linalg.LinAlgError):
            failed += 1
    boot = np.array(samples) if samples else np.zeros((0, p))
    return boot, over, failed


def _linear_bootstrap(
    est: Estimation,
    model: _Model,
    x: FloatArray,
    lo: FloatArray,
    hi: FloatArray,
    whiten: FloatArray | None,
    bootstrap: int,
    over: str,
    seed: int,
) -> tuple[FloatArray, int]:
    """The Gauss-Newton bootstrap (module docstring): ``bootstrap`` resamples drawn as
    :func:`_bootstrap_fits` draws them (same generator, same order), each solved by one
    linear least-squares step from the fit ``x`` of ``model`` (its training experiments)."""
    robot = model.robot
    train_set = model.experiments
    results, _ = model.solve(x)
    sens = model.sensitivity(x)
    masks = {e.id: _mask(e, robot) for e in train_set}
    pred = {e.id: r.theta_rad[masks[e.id]] for e, r in zip(train_set, results, strict=True)}
    jac = {e.id: s[masks[e.id]] for e, s in zip(train_set, sens, strict=True)}
    rng = np.random.default_rng(seed)
    samples, failed = [], 0
    for _ in range(bootstrap):
        exps, tg = _resample_targets(est, train_set, rng, over)
        wb = whiten
        if whiten is not None and over == "experiments":
            wb = _whitener(est, exps)
        jm = np.concatenate([jac[e.id] for e in exps])
        rhs = np.concatenate([t[masks[e.id]] - pred[e.id] for e, t in zip(exps, tg, strict=True)])
        if wb is not None:
            jm, rhs = wb @ jm, wb @ rhs
        try:
            step, *_ = np.linalg.lstsq(jm, rhs, rcond=None)
        except np.linalg.LinAlgError:  # pragma: no cover - lstsq (SVD) hardly fails
            failed += 1
            continue
        if not np.all(np.isfinite(step)):
            failed += 1
            continue
        samples.append(np.clip(x + step, lo, hi))
    return (np.array(samples) if samples else np.zeros((0, len(x)))), failed


def _experiment_reports(
    est: Estimation, results: Sequence[statics.StaticsResult], train_ids: set[str]
) -> list[ExperimentReport]:
    """Every experiment's measured against its predicted posture (``results``, one per
    experiment of ``est``, at the fit)."""
    meas = est.measurements
    reports = []
    for e, res in zip(meas.experiments, results, strict=True):
        fa = est.angles[e.id]
        reports.append(
            ExperimentReport(
                id=e.id,
                role="train" if e.id in train_ids else "validate",
                locks=e.lock_label,
                tension_n=e.tension_n.copy(),
                payload_n=0.0 if e.payload is None else e.payload.weight_n,
                measured_deg=np.degrees(fa.mean_rad),
                predicted_deg=np.degrees(res.theta_rad),
                spread_deg=np.degrees(fa.std_rad),
                n_frames=fa.n_frames,
                at_stop=res.at_stop,
            )
        )
    return reports


def calibrate(
    est: Estimation,
    fit: Sequence[str] = ("mu",),
    *,
    train: Sequence[str] | None = None,
    bootstrap: int = 200,
    bootstrap_over: Literal["auto", "experiments", "frames"] = "auto",
    seed: int = 0,
    jacobian: Literal["analytic", "2-point", "3-point"] = "analytic",
    tol: float = 1e-10,
    bootstrap_method: Literal["linear", "refit"] = "linear",
) -> CalibrationResult:
    """Fit ``fit`` (items of :data:`FIT_CHOICES`) to the training experiments (default:
    no locks, no payload) and report every experiment (see the module docstring).

    ``bootstrap_method``: ``"linear"`` (one Gauss-Newton step per resample from the fit,
    milliseconds) or ``"refit"`` (a full nonlinear refit per resample, ~30 ms each)."""
    meas = est.measurements
    robot = meas.robot
    fit = parse_fit(fit)
    train_set = _training_set(meas, train)
    if jacobian not in ("analytic", "2-point", "3-point"):
        raise CalibrationError(f"jacobian: {jacobian!r}; valid: analytic, 2-point, 3-point")
    if bootstrap < 0:
        raise CalibrationError(f"--bootstrap: {bootstrap}; give 0 (none) or a number of resamples")
    if bootstrap_method not in ("linear", "refit"):
        raise CalibrationError(f"bootstrap_method: {bootstrap_method!r}; valid: linear, refit")
    names = _expand(fit, train_set)
    x0, lo, hi = _start_and_bounds(robot, names, train_set)
    model = _Model(robot, train_set, names)
    targets = [est.angles[e.id].mean_rad for e in train_set]
    whiten = _whitener(est, train_set)
    sol = _least_squares(model, targets, x0, lo, hi, jacobian, tol, whiten)
    x = sol.x
    m = int(sol.fun.size)
    p = len(names)
    dof = m - p
    if dof <= 0:
        raise CalibrationError(
            f"{m} measured angles for {p} parameters: add training experiments or fit fewer"
        )
    stderr, chi2_dof, tq = _jacobian_stderr(model, x, train_set, whiten, sol, dof)
    if bootstrap_method == "refit":
        boot, over, failed = _bootstrap_fits(
            est, train_set, names, x, lo, hi, whiten, bootstrap, bootstrap_over, seed
        )
    else:
        over = _bootstrap_over(bootstrap_over, train_set)
        boot, failed = _linear_bootstrap(est, model, x, lo, hi, whiten, bootstrap, over, seed)
    params = _parameter_estimates(names, x, x0, stderr, tq, boot)

    # predictions for every experiment at the fit
    full = _Model(robot, meas.experiments, names)
    results, rb_fit = full.solve(x)
    train_ids = {e.id for e in train_set}
    reports = _experiment_reports(est, results, train_ids)
    _, _, offsets = full.params_robot(x)
    calibrated = rb_fit.with_changes(
        name=f"{robot.name}-calibrated",
        description=(
            f"{robot.name} calibrated from {meas.folder} ("
            + ", ".join(f"{p_.name} = {p_.value:.6g} ± {p_.stderr:.2g}" for p_ in params)
            + f"; trained on {', '.join(sorted(train_ids))})"
        ),
    )
    return CalibrationResult(
        parameters=tuple(params),
        experiments=tuple(reports),
        robot=calibrated,
        registration=est.registration,
        train=tuple(e.id for e in train_set),
        rms_rad=float(
            np.sqrt(
                np.mean(
                    np.concatenate(
                        [
                            (r.theta_rad - t)[_mask(e, robot)]
                            for r, t, e in zip(model.solve(x)[0], targets, train_set, strict=True)
                        ]
                    )
                    ** 2
                )
            )
        ),
        weighted=whiten is not None,
        chi2_per_dof=chi2_dof,
        n_angles=m,
        dof=dof,
        jacobian=jacobian,
        nfev=int(sol.nfev),
        njev=int(sol.njev or 0),
        status=str(sol.message),
        bootstrap={"resamples": bootstrap, "over": over, "seed": seed, "failed": failed},
        tendon_offsets_n=offsets,
    )
