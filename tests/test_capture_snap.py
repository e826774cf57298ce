"""``rtr capture`` of a ``kind: snap`` experiment: the simulated pack on a pty unlocks the
joint during the recording, the simulated bench streams the posture over a real
OpenIGTLink server on loopback, and the folder written is a snap the dynamics fit reads.

The bench plays the snap's dynamics from MuJoCo (:func:`rtrkit.sim.snaps.simulate_snap`
at a joint damping 1.5x the robot file's, computed here before the capture; the pack layer
simulates no dynamics: docs/capture.md#snaps). Checked against independent references: the
unlock instant ``at_s`` against the motion seen in the frames (the bench starts playing
the snap at the frame after the pack's world unlocks), and ``rtr calibrate OUT --fit
damping`` recovers MuJoCo's damping.
"""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

from rtrkit.analysis.calibration import estimate, load_measurements
from rtrkit.analysis.calibration.measurements import ConditionSpec
from rtrkit.analysis.calibration.synth import PAPER_CONDITIONS
from rtrkit.cli import run as cli
from rtrkit.model.kinematics import link_frames
from rtrkit.model.robot import Robot
from rtrkit.pack.sim import PackSimulator
from rtrkit.pack.tracker.bench import SimulatedBench
from rtrkit.pack.tracker.layout import TrackerLayout, tool_points
from test_capture import (
    FAST,
    SPEED,
    TRUE_MU,
    assert_posture_within_noise,
    paper_layout,
    run_capture_process,
    tracker_pose,
    true_theta_deg,
)

pytest.importorskip("pyigtl")
pytest.importorskip("mujoco")

#: the bench streams at 250 Hz (as rtr measure-synth's snaps: the fit's needed rate for
#: joint 1 under 0.6 N is below it); the snap is written at that rate
RATE_HZ = 250.0
DURATION_S = 0.4
DAMPING = 1.5e-4  # the truth: 1.5x the robot file's 1e-4 N·m·s/rad (the fit's start)


def test_capture_a_snap_at_the_unlock_instant_and_the_fit_reads_it(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    rb = Robot.load("paper-prototype")
    n = rb.n_joints
    snap = {
        "id": "snap-j1-t1-0.6",
        "kind": "snap",
        "locked": {j: 0.0 for j in range(1, n + 1)},
        "tension_n": {"t1": 0.6},
        "snap": {"unlock": [1]},
        "rate_hz": RATE_HZ,
        "duration_s": DURATION_S,
    }
    # then a posture that needs other locks: the weights off, joints 2..7 unlocked, t2 hung
    post = next(c for c in PAPER_CONDITIONS if c.id == "free-t2-0.98")
    exp = tmp_path / "capture.yaml"
    exp.write_text(
        yaml.safe_dump(
            {
                "robot": rb.name,
                "tracker": paper_layout(rb),
                "experiments": [snap, post.model_dump()],
            },
            sort_keys=False,
        ),
        encoding="utf-8",
    )
    layout = paper_layout(rb)
    from rtrkit.sim.snaps import simulate_snap

    truth = rb.with_changes(
        friction={"mu": TRUE_MU},
        dynamics={**rb.dynamics.model_dump(), "joint_damping": DAMPING},
    )
    tension = np.array([0.6, 0.0, 0.0, 0.0])
    t_snap, th_snap = simulate_snap(truth, np.zeros(n), tension, [0], duration_s=DURATION_S + 0.1)
    calls: list[tuple[np.ndarray, tuple[int, ...], np.ndarray]] = []

    def motion(theta: np.ndarray, unlocked: tuple[int, ...], t_n: np.ndarray) -> tuple[Any, Any]:
        calls.append((theta, unlocked, t_n))
        if unlocked != (0,):  # the posture's unlocks, no weight on: nothing swings
            return np.array([0.0, 1e-3]), np.stack([theta, theta])
        return t_snap, th_snap

    sim = PackSimulator(rb, speed=SPEED).start()
    bench = SimulatedBench(
        truth,
        sim,
        TrackerLayout.model_validate(layout),
        T_tracker_base=tracker_pose(),
        noise_mm=0.25,
        rate_hz=RATE_HZ,
        snap_motion=motion,
    ).start()
    out = tmp_path / "m"
    cond = ConditionSpec.model_validate({k: snap[k] for k in ("id", "locked", "tension_n")})
    try:
        code, lines, err = run_capture_process(
            [str(exp), "--port", sim.device, "--tracker", bench.url, "--out", str(out), *FAST],
            bench,
            {cond.id: cond, post.id: post},
        )
    finally:
        bench.stop()
        sim.stop()
    assert code == 0, (lines, err)
    text = "\n".join(lines)
    assert "snap: unlock at" in text and "pack: unlock joint 1 (the snap)" in text
    assert (
        f"wrote {out}: 1 experiments, 20 frames each and 1 snap;" in text
        and f"rtr calibrate {out} --fit damping" in text
    )
    # --- the folder is a snap the fit's loader reads ----------------------------------------
    meas = load_measurements(out)
    assert [e.id for e in meas.experiments] == [post.id]
    assert [e.id for e in meas.snaps] == [snap["id"]]
    assert "unload: experiment free-t2-0.98" in text  # the snap's weight off before relocking
    e = meas.snaps[0]
    assert e.kind == "snap" and tuple(e.unlock) == (0,)  # 0-based: joint 1
    assert e.rate_hz == RATE_HZ
    at_s = e.unlock_at_s
    doc_in = yaml.safe_load((out / "experiments.yaml").read_text())["experiments"][0]
    assert doc_in["snap"]["unlock"] == [1] and "duration_s" not in doc_in
    rows = np.loadtxt(out / doc_in["markers_csv"], delimiter=",", skiprows=1)
    times = np.unique(rows[:, 1])
    assert times[0] == 0.0 and np.all(np.diff(times) >= 0.5 / RATE_HZ)
    # recorded SNAP_PRE_S (0.2 s) before the unlock and DURATION_S after it
    assert 0.18 <= at_s <= 0.5, at_s
    assert times[-1] >= at_s + DURATION_S - 1e-9
    # --- at_s against the motion: the tip tool's first point over the frames -----------------
    tip = rows[(rows[:, 2] == n) & (rows[:, 3] == 0)][:, 4:7]  # one row per frame
    assert len(tip) == len(times)
    before = tip[times < at_s - 0.05]
    dev = np.linalg.norm(tip - before.mean(axis=0), axis=1) * 1e3  # mm
    # the bench's noise: 0.25 mm 3-D RMS per position; 2 mm is > 10 sigma of one axis' scatter
    moved = times[np.argmax(dev > 2.0)]
    assert dev.max() > 10.0  # the snap is there: joint 1's swing moves the tip by centimetres
    # when the MuJoCo swing has moved the tip 2 mm (the swing starts at rest: not at once)
    tool = np.asarray(layout["tools"]["Tip"]["link_from_tool"])
    path = np.array([tool_points(link_frames(rb, th)[n] @ tool)[0] for th in th_snap[::20]])
    t_2mm = t_snap[::20][np.argmax(np.linalg.norm(path - path[0], axis=1) > 2e-3)]
    # the bench starts the swing at its first frame after the world unlocks (the SWITCH's
    # instant): 0..1 period late, and the onset frame is 0..1 period after t_2mm (plus a
    # frame either way for the noise); at_s is the host's receipt of SWITCH plus the
    # tracker-host offset: off by the pty's and loopback's latencies and the scheduling of
    # two busy cores, allowed 30 ms either way
    period = 1.0 / RATE_HZ
    unlock = moved - t_2mm  # within [true unlock, + 3 periods]
    assert unlock - 3 * period - 0.03 <= at_s <= unlock + period + 0.03, (at_s, unlock)
    info = json.loads((out / "capture.json").read_text())["result"]["experiments"][0]["snap"]
    # the frames before the unlock, as capture.json counts them and as the CSV has them (a
    # bench thread the machine starves streams fewer than 250 Hz: 0.2 s holds <= 50 frames,
    # 38 seen at load ~4); 10 are enough to fix the settled start angle
    before_unlock = int(np.sum(times < at_s))
    assert abs(info["frames_before_unlock"] - before_unlock) <= 1, (info, before_unlock)
    assert before_unlock >= 10, before_unlock
    # the bench played the precomputed snap once, from the straight locked posture (the
    # capture starts from the pack's boot state: nothing to unlock before the snap)
    assert [c[1] for c in calls] == [(0,), (1,), (2,), (3,), (4,), (5,), (6,)]
    np.testing.assert_allclose(np.array([c[2] for c in calls[1:]]), 0.0)  # unloaded first
    np.testing.assert_allclose(calls[0][0], 0.0, atol=1e-9)
    np.testing.assert_allclose(calls[0][2], tension)
    # the posture after the snap against the statics at the true μ (the bench's physics),
    # within the estimate's noise as in tests/test_capture.py
    assert_posture_within_noise(estimate(meas), post.id, true_theta_deg(rb, post))
    # --- rtr calibrate OUT --fit damping recovers MuJoCo's damping ---------------------------
    capsys.readouterr()
    assert cli(["calibrate", str(out), "--fit", "damping", "--no-plot", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    (s,) = doc["snaps"]
    assert s["joint"] == 1 and s["n_frames"] == len(times)
    assert s["needed_rate_hz"] <= RATE_HZ
    c = doc["parameters"]["damping"]
    # 3.5 of the fit's standard errors (a 1-in-2000 miss for a Gaussian estimate), as the
    # capture's posture test; MuJoCo's first-order step against the fit's exact reduced
    # model differs by 0.011° (sim/snaps.py), far below the noise's ~0.1°
    assert abs(c["value"] - DAMPING) <= 3.5 * c["stderr"], c
    assert abs(c["value"] - 1e-4) > 5 * c["stderr"], c  # moved away from the file's start
    # the fitted unlock instant t0 starts at at_s and ends on the instant the bench began
    # the swing: within the onset's frame and the latencies allowed above
    assert abs(s["t0_s"] - at_s) < 3 * period + 0.03, (s, at_s)


@pytest.mark.parametrize(
    ("change", "says"),
    [
        ({"snap": {"unlock": [1], "at_s": 0.5}}, "snap.at_s is recorded by rtr capture"),
        ({"snap": {"unlock": [1], "displacement_m": {"t2": 0.001}}}, "holds tensions only"),
        ({"locked": {2: 0.0}}, "snap.unlock joint 1 is not in locked"),
        ({"rate_hz": None}, "give snap: {unlock: [joint]} and rate_hz"),
        ({"kind": "posture", "snap": None}, "belong to kind: snap"),
    ],
)
def test_a_bad_snap_experiment_is_refused_before_the_pack_moves(
    tmp_path: Path, change: dict[str, Any], says: str
) -> None:
    from rtrkit.analysis.calibration.errors import MeasurementFileError
    from rtrkit.cli.capture import load_capture_spec

    rb = Robot.load("paper-prototype")
    e = {
        "id": "s",
        "kind": "snap",
        "locked": {1: 0.0},
        "tension_n": {"t1": 0.6},
        "snap": {"unlock": [1]},
        "rate_hz": 250.0,
    }
    e.update(change)
    e = {k: v for k, v in e.items() if v is not None}
    path = tmp_path / "capture.yaml"
    doc = {"robot": rb.name, "tracker": paper_layout(rb), "experiments": [e]}
    path.write_text(yaml.safe_dump(doc, sort_keys=False), encoding="utf-8")
    with pytest.raises(MeasurementFileError, match=re.escape(says)):
        load_capture_spec(path)
