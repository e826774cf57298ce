"""Results of a calibration fit: the fitted parameters, the per-experiment reports, the fit.

:class:`ParameterEstimate` carries one parameter's value, its standard error from the
(whitened) Jacobian at the optimum with the 95 % t-interval ``x ± t_{0.975, dof} · s``, and the
bootstrap percentile interval (2.5 %, 97.5 %) from 10 or more successful refits.
:class:`ExperimentReport` is one experiment's measured against predicted posture
(error = measured − predicted, degrees). :class:`CalibrationResult` is the whole fit and
what produced it (residual, dof, Jacobian mode, solver counts, bootstrap set-up).
The fit itself and the derivation of the intervals: :mod:`rtrkit.analysis.calibration.fit`,
which re-exports these names.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from rtrkit.analysis.calibration.registration import Registration
from rtrkit.model.robot import TENDON_NAMES, Robot

FloatArray = NDArray[np.float64]

#: The unit of each fitted parameter, by name.
UNITS = {"mu": "", "k_free": "N·m/rad", **{f"offset_{t}": "N" for t in TENDON_NAMES}}

__all__ = ["UNITS", "CalibrationResult", "ExperimentReport", "ParameterEstimate"]


@dataclass(frozen=True)
class ParameterEstimate:
    """One fitted parameter: value, standard error (Jacobian), the 95 % t-interval from it
    and the bootstrap percentile interval (None without a bootstrap), its unit, and the
    start value."""

    name: str
    value: float
    stderr: float
    ci95_jacobian: tuple[float, float]
    ci95_bootstrap: tuple[float, float] | None
    unit: str
    start: float

    @property
    def ci95(self) -> tuple[float, float]:
        """The reported interval: the Jacobian's t-interval (the one whose coverage is
        tested; the frame bootstrap misses errors common to all frames, see the module)."""
        return self.ci95_jacobian

    def to_dict(self) -> dict[str, Any]:
        return {
            "value": self.value,
            "stderr": self.stderr,
            "ci95": list(self.ci95),
            "ci95_jacobian": list(self.ci95_jacobian),
            "ci95_bootstrap": None if self.ci95_bootstrap is None else list(self.ci95_bootstrap),
            "unit": self.unit,
            "start": self.start,
        }


@dataclass(frozen=True)
class ExperimentReport:
    """Measured against predicted posture of one experiment at the fitted parameters.

    measured_deg, predicted_deg, error_deg (= measured − predicted), spread_deg (std over
    frames): (n,). ``mean/std/max`` over all joints (max = largest magnitude).
    """

    id: str
    role: Literal["train", "validate"]
    locks: str
    tension_n: FloatArray
    payload_n: float
    measured_deg: FloatArray
    predicted_deg: FloatArray
    spread_deg: FloatArray
    n_frames: int
    at_stop: tuple[int, ...]

    @property
    def error_deg(self) -> FloatArray:
        return self.measured_deg - self.predicted_deg

    @property
    def mean_deg(self) -> float:
        return float(np.mean(self.error_deg))

    @property
    def std_deg(self) -> float:
        return float(np.std(self.error_deg, ddof=1)) if self.error_deg.size > 1 else 0.0

    @property
    def max_deg(self) -> float:
        return float(np.abs(self.error_deg).max())

    def to_dict(self) -> dict[str, Any]:
        return {
            "id": self.id,
            "role": self.role,
            "locked_joints": self.locks,
            "tension_n": dict(zip(TENDON_NAMES, map(float, self.tension_n), strict=True)),
            "payload_n": self.payload_n,
            "angle_error_deg": {"mean": self.mean_deg, "std": self.std_deg, "max": self.max_deg},
            "measured_deg": self.measured_deg.tolist(),
            "predicted_deg": self.predicted_deg.tolist(),
            "measured_spread_deg": self.spread_deg.tolist(),
            "n_frames": self.n_frames,
            "at_stop": list(self.at_stop),
        }


@dataclass(frozen=True)
class CalibrationResult:
    """A fit and what produced it: parameters, per-experiment reports, the calibrated
    robot, the registration, the residual (rms_rad over m angles, dof = m − p), the
    Jacobian mode, solver counts, the bootstrap set-up (resamples, mode, seed, refits that
    failed)."""

    parameters: tuple[ParameterEstimate, ...]
    experiments: tuple[ExperimentReport, ...]
    robot: Robot
    registration: Registration | None
    train: tuple[str, ...]
    rms_rad: float
    n_angles: int
    dof: int
    jacobian: str
    nfev: int
    njev: int
    status: str
    bootstrap: dict[str, Any] = field(default_factory=dict)
    weighted: bool = False
    chi2_per_dof: float = math.nan
    tendon_offsets_n: FloatArray = field(default_factory=lambda: np.zeros(4))

    def parameter(self, name: str) -> ParameterEstimate:
        for p in self.parameters:
            if p.name == name:
                return p
        raise KeyError(name)

    def to_dict(self) -> dict[str, Any]:
        reg = self.registration
        return {
            "fit": {p.name: p.to_dict() for p in self.parameters},
            "experiments": [e.to_dict() for e in self.experiments],
            "registration_residual_m": None if reg is None else reg.residual_rms_m,
            "registration": None if reg is None else reg.to_dict(),
            "train": list(self.train),
            "rms_residual_deg": math.degrees(self.rms_rad),
            "n_angles": self.n_angles,
            "dof": self.dof,
            "weighted": self.weighted,
            "chi2_per_dof": self.chi2_per_dof,
            "jacobian": self.jacobian,
            "nfev": self.nfev,
            "njev": self.njev,
            "status": self.status,
            "bootstrap": self.bootstrap,
            "robot": self.robot.name,
        }


def _parameter_estimates(
    names: Sequence[str],
    x: FloatArray,
    x0: FloatArray,
    stderr: FloatArray,
    tq: float,
    boot: FloatArray,
) -> list[ParameterEstimate]:
    """One :class:`ParameterEstimate` per fitted parameter; the bootstrap interval only
    from 10 or more successful refits."""
    params = []
    for i, name in enumerate(names):
        ci_b = None
        if boot.shape[0] >= 10:
            lo_b, hi_b = np.percentile(boot[:, i], [2.5, 97.5])
            ci_b = (float(lo_b), float(hi_b))
        params.append(
            ParameterEstimate(
                name=name,
                value=float(x[i]),
                stderr=float(stderr[i]),
                ci95_jacobian=(float(x[i] - tq * stderr[i]), float(x[i] + tq * stderr[i])),
                ci95_bootstrap=ci_b,
                unit=UNITS[name],
                start=float(x0[i]),
            )
        )
    return params
