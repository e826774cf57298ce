"""``rtr capture`` of a ``kind: snap`` experiment: the simulated pack on a pty unlocks the
joint during the recording, the simulated bench streams the posture over a real
OpenIGTLink server on loopback, and the folder written is a snap the dynamics fit reads.

What this tests and what it does not: the bench moves the posture to the statics'
equilibrium with a first-order lag (``tau_s`` 0.03 s), not the swing of the robot's
dynamics, so the series has the shape of an overdamped snap and the damping fitted on it
is no property of a simulated robot. The test checks the capture path: the format, the
unlock instant ``at_s`` on the tracker's clock against the motion seen in the frames (an
independent reference: the bench starts moving the frame after the pack's world unlocks),
the settled start and the end posture against the statics at the bench's true μ, and that
``rtr calibrate OUT --fit damping`` reads the folder.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import yaml

from rtrkit.analysis.calibration import load_measurements
from rtrkit.analysis.calibration.measurements import ConditionSpec
from rtrkit.cli import run as cli
from rtrkit.model.kinematics import link_frames
from rtrkit.model.robot import Robot
from rtrkit.pack.tracker.layout import tool_points
from test_capture import (
    FAST,
    paper_layout,
    run_capture_process,
    start_bench,
    tracker_pose,
    true_theta_deg,
)

pytest.importorskip("pyigtl")

RATE_HZ = 100.0  # the bench streams at 100 Hz; the snap is written at that rate
DURATION_S = 0.4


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
    exp = tmp_path / "capture.yaml"
    exp.write_text(
        yaml.safe_dump(
            {"robot": rb.name, "tracker": paper_layout(rb), "experiments": [snap]},
            sort_keys=False,
        ),
        encoding="utf-8",
    )
    layout = paper_layout(rb)
    sim, bench = start_bench(rb, layout)
    out = tmp_path / "m"
    cond = ConditionSpec.model_validate({k: snap[k] for k in ("id", "locked", "tension_n")})
    try:
        code, lines, err = run_capture_process(
            [str(exp), "--port", sim.device, "--tracker", bench.url, "--out", str(out), *FAST],
            bench,
            {cond.id: cond},
        )
    finally:
        bench.stop()
        sim.stop()
    assert code == 0, (lines, err)
    text = "\n".join(lines)
    assert "snap: unlock at" in text and "pack: unlock joint 1 (the snap)" in text
    # --- the folder is a snap the fit's loader reads ----------------------------------------
    meas = load_measurements(out)
    assert not meas.experiments and [e.id for e in meas.snaps] == [snap["id"]]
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
    # the bench's noise: 0.25 mm 3-D RMS per position; 2 mm is > 10 sigma of one axis' scatter,
    # and the first frame after the unlock moves the tip by ~28 % of its step (1 - exp(-0.01/0.03))
    moved = times[np.argmax(dev > 2.0)]
    assert dev.max() > 10.0  # the snap is there: joint 1's bend swings the tip by centimetres
    # the bench moves from the first frame after the world unlocks (the SWITCH's instant), so
    # the onset frame is within one period (10 ms) after the true unlock; at_s is the host's
    # receipt of SWITCH plus the tracker-host offset: off by the pty's and loopback's
    # latencies and the scheduling of two busy cores, allowed 30 ms either way
    period = 1.0 / RATE_HZ
    assert moved - period - 0.03 <= at_s <= moved + 0.03, (at_s, moved)
    info = json.loads((out / "capture.json").read_text())["result"]["experiments"][0]["snap"]
    assert info["frames_before_unlock"] >= 15
    # the end posture: the tip where the statics at the true μ put it with joint 1 free (the
    # bench's physics, solved here on its own), seen through the bench's tracker pose
    truth = true_theta_deg(
        rb,
        ConditionSpec.model_validate(
            {"id": "after", "locked": {j: 0.0 for j in range(2, n + 1)}, "tension_n": {"t1": 0.6}}
        ),
    )
    assert abs(truth[0]) > 5.0  # a snap worth the name
    tool = np.asarray(layout["tools"]["Tip"]["link_from_tool"])
    want = tool_points(tracker_pose() @ link_frames(rb, np.radians(truth))[n] @ tool)[0]
    # 0.4 s after the unlock the 0.03 s lag has settled (e^-13); the mean of 10 frames of
    # 0.25 mm noise scatters by < 0.1 mm; 1 mm would still catch a frame of the swing
    np.testing.assert_allclose(tip[-10:].mean(axis=0), want, atol=1e-3)
    # --- rtr calibrate OUT --fit damping reads it -------------------------------------------
    capsys.readouterr()
    assert cli(["calibrate", str(out), "--fit", "damping", "--no-plot", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    (s,) = doc["snaps"]
    assert s["joint"] == 1 and s["n_frames"] == len(times)
    # the fit starts its unlock instant t0 at at_s; on the bench's lag (not a swing: module
    # docstring) it may move it by the onset's frame and the latencies above, not more
    assert abs(s["t0_s"] - at_s) < 0.05, (s, at_s)
