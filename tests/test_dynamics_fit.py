"""The dynamics fit without MuJoCo: the reduced snap model against closed forms, its
sensitivities against finite differences, recovery from an encoder series of a closed-form
swing, the snap format's checks and the identifiability errors (issue 22, part 3).

The MuJoCo side (the reduced model against the replay, recovery from tracked synthetic
snaps, the command line) is tests/test_dynamics_fit_mujoco.py.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from rtrkit.analysis.calibration import CalibrationError, MeasurementFileError
from rtrkit.analysis.calibration.dynamics_fit import fit_dynamics, snap_model
from rtrkit.analysis.calibration.measurements import load_measurements
from rtrkit.model.robot import Robot

ROBOT = "paper-prototype"


def _free_swing(theta0: float, k: float, inertia: float, c: float, t: np.ndarray) -> np.ndarray:
    """Closed form of I θ'' + c θ' + k θ = 0, θ(0) = θ0, θ'(0) = 0 (underdamped)."""
    wn = math.sqrt(k / inertia)
    zeta = c / (2 * math.sqrt(k * inertia))
    wd = wn * math.sqrt(1 - zeta**2)
    return np.asarray(
        theta0
        * np.exp(-zeta * wn * t)
        * (np.cos(wd * t) + zeta / math.sqrt(1 - zeta**2) * np.sin(wd * t))
    )


def test_inertia_of_the_straight_chain_about_joint_1() -> None:
    rb = Robot.load(ROBOT)
    n, pitch, m = rb.n_joints, rb.pitch_m, float(rb.link_mass_kg[0])
    mod = snap_model(rb, np.zeros(n), 0, np.zeros(4))
    # closed form: link i's centre at (i − 1/2) L above joint 1 (frames: d3, then L apart;
    # the mass at L/2 of each frame), plus a slender link's own m L² / 12 about x
    expected = m * pitch**2 * (sum((i - 0.5) ** 2 for i in range(1, n + 1)) + n / 12)
    assert mod.inertia(m) == pytest.approx(expected, rel=1e-12)


def test_unloaded_release_is_the_damped_oscillator() -> None:
    # no tension: τ = −k θ exactly, so the released joint is a linear damped oscillator
    # whose closed form is independent of the integrator; RK4 with steps <= 1 ms on a
    # 4 Hz swing is good to ~1e-6 of the amplitude (we allow 1e-5)
    rb = Robot.load(ROBOT)
    mod = snap_model(rb, np.zeros(rb.n_joints), 0, np.zeros(4))
    m, c, th0 = 1.2e-3, 1.3e-4, math.radians(8.0)
    t = np.linspace(0.0, 1.0, 401)
    th, _, _ = mod.simulate(t, th0, c, m)
    ref = _free_swing(th0, mod.k_nm_per_rad, mod.inertia(m), c, t)
    assert np.abs(th - ref).max() < 1e-5 * th0


def test_sensitivities_match_finite_differences() -> None:
    rb = Robot.load(ROBOT)
    mod = snap_model(rb, np.zeros(rb.n_joints), 1, np.array([0.0, 0.0, 0.6, 0.0]))
    c, m, th0 = 1.5e-4, 1.5e-3, 0.01
    t = np.linspace(0.01, 0.8, 80)
    _, _, sens = mod.simulate(t, th0, c, m)
    steps = ((1e-8, 0, 0, 0), (0, 1e-7, 0, 0), (0, 0, 1e-5, 0), (0, 0, 0, 1e-7))
    for col, (dc, dm, d0, db) in enumerate(steps):
        hi, _, _ = mod.simulate(t, th0 + d0, c + dc, m + dm, db)
        lo, _, _ = mod.simulate(t, th0 - d0, c - dc, m - dm, -db)
        step = 2 * (dc or dm or d0 or db)
        fd = (hi - lo) / step
        # central differences at these steps: truncation and round-off ~1e-6 relative
        assert np.abs(sens[:, col] - fd).max() < 1e-4 * np.abs(fd).max()


# ---- folders of encoder series -------------------------------------------------------------


def _write_snap_folder(
    folder: Path,
    series: dict[str, tuple[np.ndarray, np.ndarray, int]],
    *,
    rate_hz: float,
    locked: dict[int, float] | None = None,
    unlock: dict[str, list[int]] | None = None,
    tension: dict[str, dict[str, float]] | None = None,
    extra: dict[str, object] | None = None,
) -> Path:
    """A measurement folder of encoder snaps: id -> (time_s, theta_rad (F, n), joint)."""
    rb = Robot.load(ROBOT)
    folder.mkdir(parents=True, exist_ok=True)
    exps = []
    for sid, (t, th, joint) in series.items():
        lines = ["frame,time_s,joint,theta_deg"]
        for f in range(t.size):
            for j in range(rb.n_joints):
                lines.append(f"{f},{t[f]:.9f},{j + 1},{math.degrees(th[f, j]):.12g}")
        (folder / f"{sid}.csv").write_text("\n".join(lines) + "\n")
        lk = locked or {j: 0.0 for j in range(1, rb.n_joints + 1)}
        if locked is None:
            lk = {**lk, joint: math.degrees(th[0, joint - 1])}
        exps.append(
            {
                "id": sid,
                "kind": "snap",
                "locked": lk,
                "tension_n": (tension or {}).get(sid, {}),
                "snap": {"unlock": (unlock or {}).get(sid, [joint]), "at_s": 0.0},
                "rate_hz": rate_hz,
                "angles_csv": f"{sid}.csv",
                **(extra or {}),
            }
        )
    doc = {"robot": ROBOT, "experiments": exps}
    (folder / "experiments.yaml").write_text(yaml.safe_dump(doc, sort_keys=False))
    return folder


def _released(
    joint: int, th0_deg: float, m: float, c: float, rate_hz: float, noise_deg: float, seed: int
) -> tuple[np.ndarray, np.ndarray, int]:
    rb = Robot.load(ROBOT)
    mod = snap_model(rb, np.zeros(rb.n_joints), joint - 1, np.zeros(4))
    t = np.arange(-10, int(1.0 * rate_hz) + 1) / rate_hz
    th = np.zeros((t.size, rb.n_joints))
    th0 = math.radians(th0_deg)
    swing = _free_swing(th0, mod.k_nm_per_rad, mod.inertia(m), c, np.maximum(t, 0.0))
    rng = np.random.default_rng(seed)
    th[:, joint - 1] = swing + rng.normal(0.0, math.radians(noise_deg), t.size)
    return t, th, joint


def test_recovers_damping_and_mass_from_a_closed_form_swing(tmp_path: Path) -> None:
    # two releases of joint 1 (no tension: the closed-form oscillator), encoder noise 0.05°
    m, c = 1.4e-3, 1.6e-4
    folder = _write_snap_folder(
        tmp_path / "f",
        {
            "rel-a": _released(1, 10.0, m, c, 250.0, 0.05, 1),
            "rel-b": _released(1, -6.0, m, c, 250.0, 0.05, 2),
        },
        rate_hz=250.0,
    )
    res = fit_dynamics(load_measurements(folder))
    for name, truth in (("damping", c), ("link_mass", m)):
        p = res.parameter(name)
        # the issue's 5 %; at this noise the standard error is ~0.5 %
        assert p.value == pytest.approx(truth, rel=0.05)
        lo, hi = p.ci95_profile
        assert lo < p.value < hi
    assert not res.weighted  # encoder series: unweighted, s² from the residuals
    assert res.robot.dynamics.joint_damping == pytest.approx(res.parameter("damping").value)


def test_rate_too_low_names_the_experiment_the_rate_and_the_needed_rate(tmp_path: Path) -> None:
    # joint 7 carries one link: its swing is overdamped, the mass sits in a pole near
    # c / I ≈ 3000 1/s, which needs ~5 kHz; a 250 Hz series cannot show it
    t = np.arange(0, 251) / 250.0
    th = np.zeros((t.size, 7))
    folder = _write_snap_folder(tmp_path / "f", {"tip": (t, th, 7)}, rate_hz=250.0)
    with pytest.raises(CalibrationError) as exc:
        fit_dynamics(load_measurements(folder))
    msg = str(exc.value)
    assert "'tip'" in msg and "rate_hz 250 Hz" in msg and "joint 7" in msg
    needed = float(msg.split("needs rate_hz >= ")[1].split(" Hz")[0])
    assert needed > 1000


def test_no_snap_and_unmodelled_protocols_are_errors(tmp_path: Path) -> None:
    from rtrkit.analysis.calibration.synth import synthesize

    rb = Robot.load(ROBOT)
    posture = tmp_path / "posture"
    synthesize(rb, posture, frames=2, seed=1)
    with pytest.raises(CalibrationError, match="no snap experiment"):
        fit_dynamics(load_measurements(posture))
    t, th, _ = _released(1, 5.0, 1e-3, 1e-4, 250.0, 0.0, 1)
    two = _write_snap_folder(
        tmp_path / "two", {"s": (t, th, 1)}, rate_hz=250.0, unlock={"s": [1, 2]}
    )
    with pytest.raises(CalibrationError, match="one unlocked joint per snap"):
        fit_dynamics(load_measurements(two))
    with pytest.raises(CalibrationError, match="not a snap experiment"):
        fit_dynamics(load_measurements(two), train=["nope"])
    with pytest.raises(CalibrationError, match="not a dynamics parameter"):
        fit_dynamics(load_measurements(two), ["mu"])


def test_snap_format_checks(tmp_path: Path) -> None:
    t, th, _ = _released(1, 5.0, 1e-3, 1e-4, 250.0, 0.0, 1)
    folder = _write_snap_folder(tmp_path / "f", {"s": (t, th, 1)}, rate_hz=250.0)
    doc = yaml.safe_load((folder / "experiments.yaml").read_text())

    def load_with(change: dict[str, object]) -> str:
        e = {**doc["experiments"][0], **change}
        e = {k: v for k, v in e.items() if v is not None}
        (folder / "experiments.yaml").write_text(
            yaml.safe_dump({**doc, "experiments": [e]}, sort_keys=False)
        )
        with pytest.raises(MeasurementFileError) as exc:
            load_measurements(folder)
        return str(exc.value)

    assert "give rate_hz" in load_with({"rate_hz": None})
    assert "give its protocol" in load_with({"snap": None})
    assert "which its locked set does not hold" in load_with({"locked": {2: 0.0}})
    assert "belong to kind: snap" in load_with({"kind": "posture"})
    # the time stamps against the rate: a 250 Hz series declared at 100 Hz is refused
    assert "under half the frame interval" in load_with({"rate_hz": 100.0})
    # a snap's CSV without its time column
    csv = folder / "s.csv"
    rows = csv.read_text().splitlines()
    csv.write_text("\n".join(",".join(r.split(",")[:1] + r.split(",")[2:]) for r in rows) + "\n")
    assert "time_s missing" in load_with({})


def test_statics_fit_ignores_snaps_and_posture_time_stamps(tmp_path: Path) -> None:
    # a folder of postures and snaps: the μ fit sees the postures only, the dynamics fit
    # the snaps only; a posture CSV may carry time_s (a live capture writes it)
    from rtrkit.analysis.calibration import calibrate, estimate
    from rtrkit.analysis.calibration.synth import paper_conditions, synthesize

    rb = Robot.load(ROBOT)
    folder = tmp_path / "mixed"
    synthesize(rb, folder, conditions=paper_conditions()[:2], frames=3, seed=1)
    csv = folder / "free-t2-0.98.csv"
    rows = csv.read_text().splitlines()
    stamped = [rows[0] + ",time_s"] + [r + f",{0.01 * int(r.split(',')[0]):.3f}" for r in rows[1:]]
    csv.write_text("\n".join(stamped) + "\n")
    t, th, _ = _released(1, 5.0, 1e-3, 1e-4, 250.0, 0.0, 1)
    snap_dir = _write_snap_folder(tmp_path / "snap", {"rel": (t, th, 1)}, rate_hz=250.0)
    doc = yaml.safe_load((folder / "experiments.yaml").read_text())
    snap = yaml.safe_load((snap_dir / "experiments.yaml").read_text())["experiments"][0]
    (folder / "rel.csv").write_text((snap_dir / "rel.csv").read_text())
    doc["experiments"].append(snap)
    (folder / "experiments.yaml").write_text(yaml.safe_dump(doc, sort_keys=False))
    meas = load_measurements(folder)
    assert [e.id for e in meas.experiments] == ["free-t2-0.98", "free-t2-1.96"]
    assert [e.id for e in meas.snaps] == ["rel"]
    assert meas.experiments[0].time_s is not None and meas.experiments[1].time_s is None
    res = calibrate(estimate(meas), ("mu",), bootstrap=0)
    assert [e.id for e in res.experiments] == ["free-t2-0.98", "free-t2-1.96"]
    assert meas.experiment("rel").is_snap
