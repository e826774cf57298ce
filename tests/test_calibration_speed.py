"""The default bootstrap (one Gauss-Newton step per resample from the fit, no statics solve)
against the full nonlinear refit of every resample it replaced: the same resamples give the
same interval to a small fraction of its width, and over a fixed set of synthetic rigs
(``rtr measure-synth``'s generator, fixed seeds) it covers the truth at least as often."""

from __future__ import annotations

import pytest

from rtrkit import Robot
from rtrkit.analysis.calibration import (
    CalibrationError,
    calibrate,
    estimate,
    load_measurements,
    synthesize,
)

PROTO = Robot.load("paper-prototype")
MU, K = 0.1, 0.011


def _est(folder, seed, frames=8):
    synthesize(PROTO, folder, mu=MU, k_free=K, noise_mm=0.25, frames=frames, seed=seed)
    return estimate(load_measurements(folder))


@pytest.mark.parametrize("train_all", [False, True])  # frame bootstrap / experiment bootstrap
def test_linear_bootstrap_matches_the_refits(tmp_path, train_all):
    est = _est(tmp_path, seed=4)
    train = [e.id for e in est.measurements.experiments] if train_all else None
    lin = calibrate(est, ("mu", "k_free"), train=train, bootstrap=30, seed=2)
    ref = calibrate(
        est, ("mu", "k_free"), train=train, bootstrap=30, seed=2, bootstrap_method="refit"
    )
    assert lin.bootstrap == ref.bootstrap  # same resamples drawn, none failed
    assert lin.bootstrap["over"] == ("experiments" if train_all else "frames")
    for name in ("mu", "k_free"):
        a, b = lin.parameter(name).ci95_bootstrap, ref.parameter(name).ci95_bootstrap
        width = b[1] - b[0]
        assert width > 0
        assert abs(a[0] - b[0]) < 0.02 * width and abs(a[1] - b[1]) < 0.02 * width, (a, b)


def test_linear_bootstrap_covers_the_truth_as_often_as_the_refits(tmp_path):
    seeds = range(12)
    hits = {"linear": {"mu": 0, "k_free": 0}, "refit": {"mu": 0, "k_free": 0}}
    for seed in seeds:
        est = _est(tmp_path / f"s{seed}", seed=seed)
        for method in ("linear", "refit"):
            res = calibrate(est, ("mu", "k_free"), bootstrap=20, seed=seed, bootstrap_method=method)
            for name, truth in (("mu", MU), ("k_free", K)):
                lo, hi = res.parameter(name).ci95_bootstrap
                hits[method][name] += lo <= truth <= hi
    for name in ("mu", "k_free"):
        assert hits["linear"][name] >= hits["refit"][name], hits


def test_bootstrap_method_is_checked(tmp_path):
    est = _est(tmp_path, seed=1, frames=4)
    with pytest.raises(CalibrationError, match="bootstrap_method"):
        calibrate(est, ("mu",), bootstrap=5, bootstrap_method="jackknife")  # type: ignore[arg-type]
