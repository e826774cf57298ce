"""Calibration end to end: registration, per-frame angles, the fit and its intervals.

Synthetic folders (rtrkit.analysis.calibration.synth) are the data: the truth is known,
so zero-noise runs must return it (to the solvers' tolerances) and noisy runs must cover
it at the stated rate. The coverage study here is 50 seeds with 8 frames per experiment
(the smallest frame count that keeps the per-frame angle noise realistic, ~10 s);
benchmarks/bench_calibration.py repeats it with 50 frames and the bootstrap.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from rtrkit import Robot
from rtrkit.analysis.calibration import (
    CalibrationError,
    calibrate,
    estimate,
    fit_frame_angles,
    kabsch,
    load_measurements,
    marker_positions,
    synthesize,
    to_base,
)
from rtrkit.cli import run

PROTO = Robot.load("paper-prototype")
PLANAR = Robot.load("planar-7")


def test_registration_recovers_a_random_pose_at_zero_noise():
    rng = np.random.default_rng(7)
    for _ in range(5):
        t = np.eye(4)
        t[:3, :3] = Rotation.random(random_state=rng).as_matrix()
        t[:3, 3] = rng.uniform(-2, 2, 3)
        b = rng.uniform(-0.03, 0.03, (4, 3))  # base markers in the base frame
        x = (b - t[:3, 3]) @ t[:3, :3]  # the tracker sees R^T (b - t)
        reg = kabsch(x, b)
        assert np.abs(reg.T_base_tracker - t).max() < 1e-12
        assert reg.residual_max_m < 1e-9
        np.testing.assert_allclose(to_base(reg.T_base_tracker, x), b, atol=1e-9)
    with pytest.raises(CalibrationError, match="one line"):
        kabsch(np.zeros((3, 3)), np.array([[0, 0, 0], [1, 0, 0], [2, 0, 0.0]]))


def test_registration_never_returns_a_reflection():
    rng = np.random.default_rng(1)
    b = rng.normal(size=(6, 3)) * 0.02
    x = b * np.array([1, 1, -1])  # mirrored: the best rotation is not the mirror
    reg = kabsch(x, b)
    assert np.linalg.det(reg.rotation) == pytest.approx(1.0)
    assert reg.residual_rms_m > 1e-3


@pytest.mark.parametrize("robot", [PROTO, PLANAR], ids=["spatial", "planar"])
def test_frame_angles_from_markers(robot):
    rng = np.random.default_rng(3)
    theta = rng.uniform(-0.9, 0.9, (6, robot.n_joints))
    # any marker count per link: one on most links, three on link 2, two on the last
    link = np.array([1, 2, 2, 2, 3, 4, 5, 6, 7, 7])
    off = rng.uniform(-0.006, 0.006, (link.size, 3))
    y = marker_positions(robot, theta, link, off)
    fa = fit_frame_angles(robot, link, off, y)
    np.testing.assert_allclose(fa.theta_rad, theta, atol=1e-10)
    assert fa.residual_rms_m < 1e-12
    np.testing.assert_allclose(fa.mean_rad, theta.mean(axis=0), atol=1e-10)
    # markers of the last link on joint 7's axis cannot tell its angle (an inner joint on
    # its own link's axis is still seen by the links beyond): an error naming the problem
    bad = off.copy()
    axis = robot.axis_index[6]
    bad[8:] = 0.0
    bad[8:, axis] = [0.004, -0.003]
    with pytest.raises(CalibrationError, match="joint 7: no marker moves with it"):
        fit_frame_angles(robot, link, bad, marker_positions(robot, theta, link, bad))


def test_zero_noise_recovers_the_truth(tmp_path):
    # truth away from the nominal robot's values (mu 0.085, k_free 0.01): the fit must move
    truth = synthesize(PROTO, tmp_path, mu=0.12, k_free=0.0115, noise_mm=0.0, frames=3, seed=5)
    est = estimate(load_measurements(tmp_path))
    reg = est.registration
    assert reg is not None and reg.residual_max_m < 1e-9
    assert np.abs(reg.T_base_tracker - truth.T_base_tracker)[:3, 3].max() < 1e-9
    for exp_id, theta in truth.theta_deg.items():
        np.testing.assert_allclose(np.degrees(est.angles[exp_id].mean_rad), theta, atol=1e-8)
    res = calibrate(est, ("mu", "k_free"), bootstrap=0)
    assert res.parameter("mu").value == pytest.approx(0.12, rel=1e-6)
    assert res.parameter("k_free").value == pytest.approx(0.0115, rel=1e-6)
    assert res.parameter("mu").start == pytest.approx(0.085)
    for e in res.experiments:
        assert e.max_deg < 1e-6
    # training on every experiment (locks, payload included) gives the same truth
    res_all = calibrate(est, ("mu", "k_free"), train=list(truth.theta_deg), bootstrap=0)
    assert res_all.parameter("mu").value == pytest.approx(0.12, rel=1e-6)
    assert res_all.parameter("k_free").value == pytest.approx(0.0115, rel=1e-6)


def test_tendon_offsets_are_recovered(tmp_path):
    # a folder whose nominal t2 tension is 0.05 N low: the offset fit finds +0.05 N
    synthesize(PROTO, tmp_path, mu=0.085, noise_mm=0.0, frames=2, seed=2)
    text = (tmp_path / "experiments.yaml").read_text()
    (tmp_path / "experiments.yaml").write_text(
        text.replace("t2: 0.98", "t2: 0.93").replace("t2: 1.96", "t2: 1.91")
    )
    est = estimate(load_measurements(tmp_path))
    res = calibrate(est, ("mu", "tendon_offsets"), bootstrap=0)
    assert [p.name for p in res.parameters] == ["mu", "offset_t2"]
    assert res.parameter("offset_t2").value == pytest.approx(0.05, rel=1e-6)
    assert res.parameter("mu").value == pytest.approx(0.085, rel=1e-6)


def test_analytic_and_finite_difference_jacobians_agree(tmp_path):
    synthesize(PROTO, tmp_path, mu=0.1, k_free=0.011, noise_mm=0.25, frames=10, seed=4)
    est = estimate(load_measurements(tmp_path))
    exact = calibrate(est, ("mu", "k_free"), bootstrap=0)
    fd = calibrate(est, ("mu", "k_free"), bootstrap=0, jacobian="3-point")
    for name in ("mu", "k_free"):
        a, b = exact.parameter(name), fd.parameter(name)
        assert a.value == pytest.approx(b.value, rel=1e-6)
        assert a.stderr == pytest.approx(b.stderr, rel=1e-6)


def test_coverage_of_the_reported_intervals(tmp_path):
    """50 seeds at the paper's noise: the 95 % intervals hold the truth in >= 90 %."""
    mu, k = 0.1, 0.011
    hits = {"mu": 0, "k_free": 0}
    seeds = 50
    for seed in range(seeds):
        folder = tmp_path / f"s{seed}"
        synthesize(PROTO, folder, mu=mu, k_free=k, noise_mm=0.25, frames=8, seed=seed)
        res = calibrate(estimate(load_measurements(folder)), ("mu", "k_free"), bootstrap=0)
        for name, truth in (("mu", mu), ("k_free", k)):
            lo, hi = res.parameter(name).ci95
            hits[name] += lo <= truth <= hi
    assert hits["mu"] >= 0.9 * seeds, hits
    assert hits["k_free"] >= 0.9 * seeds, hits


def test_bootstrap_is_seeded_and_reported(tmp_path):
    synthesize(PROTO, tmp_path, mu=0.1, noise_mm=0.25, frames=6, seed=9)
    est = estimate(load_measurements(tmp_path))
    a = calibrate(est, ("mu",), bootstrap=20, seed=3)
    b = calibrate(est, ("mu",), bootstrap=20, seed=3)
    assert a.parameter("mu").ci95_bootstrap == b.parameter("mu").ci95_bootstrap
    lo, hi = a.parameter("mu").ci95_bootstrap
    assert lo < a.parameter("mu").value < hi
    assert a.bootstrap == {"resamples": 20, "over": "frames", "seed": 3, "failed": 0}
    over_exp = calibrate(
        est,
        ("mu",),
        train=[e.id for e in est.measurements.experiments],
        bootstrap=20,
    )
    assert over_exp.bootstrap["over"] == "experiments"


def test_cli_round_trip(tmp_path, capsys):
    folder = tmp_path / "m"
    assert run(["measure-synth", "paper-prototype", "--out", str(folder), "--frames", "6"]) == 0
    capsys.readouterr()
    robot_file = tmp_path / "cal.yaml"
    code = run(
        [
            "calibrate",
            str(folder),
            "--fit",
            "mu,k_free",
            "--bootstrap",
            "10",
            "--write-robot",
            str(robot_file),
            "--json",
        ]
    )
    assert code == 0
    out = json.loads(capsys.readouterr().out)
    assert set(out["fit"]) == {"mu", "k_free"}
    for p in out["fit"].values():
        assert {"value", "stderr", "ci95"} <= set(p)
        assert p["ci95"][0] < p["value"] < p["ci95"][1]
    assert [e["id"] for e in out["experiments"]] == [
        "free-t2-0.98",
        "free-t2-1.96",
        "free-pay",
        "free-t1-pay",
        "lock-t1-pay",
        "lock-t2-pay",
    ]
    assert [e["role"] for e in out["experiments"]] == ["train"] * 2 + ["validate"] * 4
    for e in out["experiments"]:
        assert set(e["angle_error_deg"]) == {"mean", "std", "max"}
    assert 1e-4 < out["registration_residual_m"] < 5e-4  # 0.25 mm RMS noise
    assert (folder / "calibration.png").stat().st_size > 10_000
    cal = Robot.load(robot_file)
    assert cal.mu == pytest.approx(out["fit"]["mu"]["value"])
    assert cal.k_free_per_joint[0] == pytest.approx(out["fit"]["k_free"]["value"])
    # the table form prints the paper-style rows
    assert run(["calibrate", str(folder), "--bootstrap", "0", "--no-plot"]) == 0
    text = capsys.readouterr().out
    assert "lock-t2-pay" in text and "validate" in text and "registration" in text


def test_encoder_angles_and_a_given_tracker_matrix(tmp_path):
    truth = synthesize(PROTO, tmp_path, mu=0.1, noise_mm=0.0, frames=2, seed=6)
    doc = (tmp_path / "experiments.yaml").read_text()
    # the first experiment read by encoders instead of markers
    lines = ["frame,joint,theta_deg"]
    for f in range(3):
        for j, a in enumerate(truth.theta_deg["free-t2-0.98"]):
            lines.append(f"{f},{j + 1},{a!r}")
    (tmp_path / "enc.csv").write_text("\n".join(lines) + "\n")
    doc = doc.replace("markers_csv: free-t2-0.98.csv", "angles_csv: enc.csv", 1)
    matrix = json.dumps(truth.T_base_tracker.tolist())
    doc = doc.replace("tracker_to_base: estimate", f"tracker_to_base: {matrix}")
    (tmp_path / "experiments.yaml").write_text(doc)
    meas = load_measurements(tmp_path)
    assert meas.experiments[0].angles_rad is not None
    est = estimate(meas)
    assert est.registration is not None and not est.registration.estimated
    assert est.registration.residual_max_m < 1e-9
    res = calibrate(est, ("mu",), bootstrap=0)
    assert res.parameter("mu").value == pytest.approx(0.1, rel=1e-6)


def test_measure_synth_from_a_conditions_file(tmp_path, capsys):
    """--experiments FILE with its own marker layout (two markers on some links)."""
    conds = tmp_path / "conds.yaml"
    conds.write_text(
        "markers:\n"
        "  0: [[0.02, 0, 0], [0, 0.02, 0], [-0.02, -0.02, 0], [0.0, 0.0, -0.01]]\n"
        + "".join(f"  {j}: [[0.006, 0, 0.005], [0, -0.006, 0.004]]\n" for j in range(1, 8))
        + "experiments:\n"
        "  - {id: a, tension_n: {t1: 0.5, t3: 0.3}}\n"
        "  - {id: b, tension_n: {t2: 0.6}}\n"
        "  - {id: c, locked: {2: 10}, tension_n: {t4: 0.4},"
        " payload: {mass_kg: 0.003, pulley_m: [0.05, 0.0, 0.03]}}\n"
    )
    out = tmp_path / "m"
    args = ["measure-synth", "spatial-7", "--experiments", str(conds), "--out", str(out)]
    assert run([*args, "--mu", "0.05", "--noise-mm", "0", "--frames", "2", "--json"]) == 0
    truth = json.loads(capsys.readouterr().out)
    est = estimate(load_measurements(out))
    assert len(est.measurements.markers) == 4 + 14
    res = calibrate(est, ("mu",), train=["a", "b", "c"], bootstrap=0)
    assert res.parameter("mu").value == pytest.approx(0.05, rel=1e-6)
    for e in res.experiments:
        np.testing.assert_allclose(e.predicted_deg, truth["theta_deg"][e.id], atol=1e-7)
