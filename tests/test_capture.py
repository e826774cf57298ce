"""``rtr capture`` end to end: the simulated pack on a pty, a simulated robot on it tracked
and streamed through a real OpenIGTLink server on loopback, and ``rtr capture`` as its
own process answering the load prompts over its stdin; then ``rtr calibrate``'s library
on the folder it wrote recovers the simulated μ, and the MCAP it recorded is read back
with rosbags and checked against the raw stream and the folder.

The simulated truth is independent of the capture: the bench solves the statics at the
true μ (0.12, not the robot file's 0.085 the fit starts from) for the locks the pack's
world holds and the loads the test hung; the capture sees only tracker frames.
Every process and thread started here is stopped in a ``finally``.
"""

from __future__ import annotations

import subprocess
import sys
import threading
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml
from scipy.spatial.transform import Rotation

from rtrkit.analysis.calibration import calibrate, estimate, load_measurements
from rtrkit.analysis.calibration.synth import PAPER_CONDITIONS
from rtrkit.model import statics
from rtrkit.model.loads import Payload
from rtrkit.model.robot import TENDON_NAMES, Robot
from rtrkit.pack.sim import PackSimulator
from rtrkit.pack.tracker.bench import BenchFaults, SimulatedBench
from rtrkit.pack.tracker.layout import TrackerLayout

pytest.importorskip("pyigtl")

TRUE_MU = 0.12
SPEED = 50.0  # the simulated pack's clock (lock windings 50x faster than real)
#: capture options for a quick bench: 20 frames at 100 Hz; the bench's 0.03 s lag settles
#: well inside 0.2 s, and 0.25 mm noise gives ~1-2 mm/s of fitted speed over 0.2 s
FAST = ["--frames", "20", "--settle-window", "0.2", "--settle-mm-s", "5"]


def paper_layout(robot: Robot, *, tool_on_tip: bool = True) -> dict[str, Any]:
    """Three base markers, one marker per link 1..N-1 at (6, 0, 5) mm, and on the last
    link a 6-DoF tool (rotated and offset in the link's frame) or a marker."""
    pts: dict[str, Any] = {
        "B0": {"link": 0, "offset_m": [0.02, 0.0, 0.0]},
        "B1": {"link": 0, "offset_m": [0.0, 0.02, 0.0]},
        "B2": {"link": 0, "offset_m": [-0.02, -0.02, 0.0]},
    }
    n = robot.n_joints
    for j in range(1, n + (0 if tool_on_tip else 1)):
        pts[f"L{j}"] = {"link": j, "offset_m": [0.006, 0.0, 0.005]}
    tools: dict[str, Any] = {}
    if tool_on_tip:
        t = np.eye(4)
        t[:3, :3] = Rotation.from_euler("xyz", [10, -20, 35], degrees=True).as_matrix()
        t[:3, 3] = [0.004, -0.003, 0.008]
        tools["Tip"] = {"link": n, "link_from_tool": t.tolist()}
    return {"points": pts, "tools": tools}


def write_experiments(path: Path, robot: Robot, conditions: list[Any], **layout: Any) -> Path:
    doc = {
        "robot": robot.name,
        "tracker": paper_layout(robot, **layout),
        "experiments": [c.model_dump() for c in conditions],
    }
    path.write_text(yaml.safe_dump(doc, sort_keys=False), encoding="utf-8")
    return path


def tracker_pose(seed: int = 3) -> np.ndarray:
    """T_tracker_base: the tracker ~1.2 m away, at a random orientation."""
    rng = np.random.default_rng(seed)
    t = np.eye(4)
    t[:3, :3] = Rotation.random(random_state=rng).as_matrix()
    t[:3, 3] = [0.3, -0.2, 1.1]
    return t


def start_bench(
    robot: Robot,
    layout: dict[str, Any],
    faults: BenchFaults | None = None,
    *,
    noise_mm: float = 0.25,
    units: str = "mm",
) -> tuple[PackSimulator, SimulatedBench]:
    sim = PackSimulator(robot, speed=SPEED).start()
    try:
        truth = robot.with_changes(friction={"mu": TRUE_MU})
        bench = SimulatedBench(
            truth,
            sim,
            TrackerLayout.model_validate(layout),
            T_tracker_base=tracker_pose(),
            noise_mm=noise_mm,
            rate_hz=100.0,
            faults=faults,
            units=units,
        ).start()
    except BaseException:
        sim.stop()
        raise
    return sim, bench


def payload_of(c: Any) -> Payload | None:
    return None if c.payload is None else Payload(c.payload.mass_kg, tuple(c.payload.pulley_m))


def true_theta_deg(robot: Robot, c: Any) -> np.ndarray:
    """The equilibrium at the true μ (the bench's physics), for the comparison."""
    truth = robot.with_changes(friction={"mu": TRUE_MU})
    locked = np.zeros(robot.n_joints, dtype=bool)
    for j in c.locked:
        locked[j - 1] = True
    tension = np.array([c.tension_n.get(t, 0.0) for t in TENDON_NAMES])
    res = statics.solve(
        truth, locked, np.zeros(robot.n_joints), tension_n=tension, payload=payload_of(c), tol=1e-14
    )
    return np.asarray(res.theta_deg)


#: chi-square bound on the posture's deviation (7 joints; a 1-in-10^6 miss for a Gaussian
#: estimate): the mean angles' error is the frames' noise plus the registration's, strongly
#: correlated between neighbouring joints (one marker per link: ~0.2 deg standard error per
#: joint, anti-correlated zig-zags of ~0.7 deg are within the noise); a frame of the
#: transient or a wrong pose is degrees off, a chi-square in the hundreds
CHI2_BOUND_7 = 40.5


def assert_posture_within_noise(est: Any, exp_id: str, truth_deg: np.ndarray) -> None:
    """The experiment's mean angles against the true equilibrium, in the metric of their
    covariance: the frames' (``cov_mean_rad2``) plus the registration's twist carried into
    the angles (``d_mean_d_twist``), the covariance ``rtr calibrate`` weights them by."""
    a = est.angles[exp_id]
    d = a.mean_rad - np.radians(truth_deg)
    g = a.d_mean_d_twist
    cov = a.cov_mean_rad2 + g @ est.registration.cov_twist @ g.T
    chi2 = float(d @ np.linalg.solve(cov, d))
    sd_deg = np.degrees(np.sqrt(np.diag(cov)))
    assert chi2 <= CHI2_BOUND_7 * d.size / 7, (exp_id, chi2, np.degrees(d), sd_deg)
    # and no joint more than 1.5 deg off (7 standard errors): the bound in the user's unit
    assert np.abs(np.degrees(d)).max() <= 1.5, (exp_id, np.degrees(d), sd_deg)


def run_capture_process(
    args: list[str], bench: SimulatedBench, conditions: dict[str, Any], timeout_s: float = 120.0
) -> tuple[int, list[str], str]:
    """``rtr capture`` as a process; a thread reads its stdout and answers each prompt
    the way a person would: hang (or take off) the loads on the bench, then Enter."""
    proc = subprocess.Popen(
        [sys.executable, "-c", "from rtrkit.cli import main; main()", "capture", *args],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    lines: list[str] = []

    def person() -> None:
        assert proc.stdout is not None and proc.stdin is not None
        for line in proc.stdout:
            lines.append(line.rstrip("\n"))
            if line.startswith(("hang:", "unload:")):
                if line.startswith("unload:"):
                    bench.hang()
                else:
                    exp_id = line.split()[2].rstrip(":")
                    c = conditions[exp_id]
                    bench.hang(c.tension_n, payload_of(c))
                proc.stdin.write("\n")
                proc.stdin.flush()

    reader = threading.Thread(target=person, daemon=True)
    reader.start()
    try:
        proc.wait(timeout=timeout_s)
        reader.join(timeout=5)
        err = proc.stderr.read() if proc.stderr else ""
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    return proc.returncode, lines, err


def test_capture_the_paper_experiments_and_calibrate_recovers_mu(tmp_path: Path) -> None:
    rb = Robot.load("paper-prototype")
    conds = list(PAPER_CONDITIONS)
    exp = write_experiments(tmp_path / "capture.yaml", rb, conds)
    layout = paper_layout(rb)
    sim, bench = start_bench(rb, layout)
    out, rec = tmp_path / "m", tmp_path / "capture.mcap"
    try:
        code, lines, err = run_capture_process(
            [
                str(exp),
                "--port",
                sim.device,
                "--tracker",
                bench.url,
                "--out",
                str(out),
                "--record",
                str(rec),
                "--rate",
                "50",
                *FAST,
            ],
            bench,
            {c.id: c for c in conds},
        )
    finally:
        bench.stop()
        sim.stop()
    assert code == 0, (lines, err)
    text = "\n".join(lines)
    # the pack did the locks: all seven unlocked for the free experiments, 1-4 locked after
    assert all(f"pack: unlock joint {j}" in text for j in range(1, 8))
    assert all(f"pack: lock joint {j}" in text for j in range(1, 5))
    assert text.count("hang: experiment") == 6 and text.count("unload:") == 1
    assert "registration residual" in text and "settled:" in text
    assert not list(tmp_path.glob(".m.partial*"))
    # --- rtr calibrate's library on the captured folder -------------------------------------
    meas = load_measurements(out)
    est = estimate(meas)
    for e in meas.experiments:  # every posture against the true equilibrium
        c = next(x for x in conds if x.id == e.id)
        assert_posture_within_noise(est, e.id, true_theta_deg(rb, c))
    res = calibrate(est, ("mu",), bootstrap=0)
    mu = res.parameter("mu")
    # the Jacobian interval is the one calibrate reports; the test allows 3.5 of its
    # standard errors (a 1-in-2000 miss for a Gaussian estimate) so that it does not fail
    # the 1-in-20 runs a 95 % interval misses
    assert abs(mu.value - TRUE_MU) <= 3.5 * mu.stderr, (mu.value, mu.stderr, mu.ci95)
    assert abs(mu.value - 0.085) > 5 * mu.stderr  # it moved away from the file's start
    # --- the raw stream and the time series beside the folder ---------------------------------
    assert sorted(p.name for p in (out / "raw").iterdir()) == sorted(f"{c.id}.csv" for c in conds)
    series = (out / "series" / "free-t2-0.98.csv").read_text().splitlines()
    assert series[0] == "frame,time_s,link,marker,x_m,y_m,z_m"
    times = sorted({float(r.split(",")[1]) for r in series[1:]})
    assert min(np.diff(times)) >= 0.5 / 50  # thinned to 50 Hz
    check_capture_mcap(rec, meas, est)


def check_capture_mcap(path: Path, meas: Any, est: Any) -> None:
    """Every /tracker/tf message is one raw frame (same names, same positions, in order);
    /joint_states one per recorded frame, near the folder's own estimate; /rosout has
    every lock operation."""
    from rosbags.highlevel import AnyReader

    from rtrkit.pack.tracker.files import read_frames

    raw = []
    out, rb = meas.folder, meas.robot
    for e in meas.experiments:
        raw += list(read_frames(out / "raw" / f"{e.id}.csv", "m"))
    msgs: dict[str, list[Any]] = {}
    with AnyReader([path]) as reader:
        for conn, _t, data in reader.messages():
            msgs.setdefault(conn.topic, []).append(reader.deserialize(data, conn.msgtype))
    tracked = msgs["/tracker/tf"]
    assert len(tracked) == len(raw)
    for m, f in zip(tracked, raw, strict=True):
        got = {t.child_frame_id: t.transform.translation for t in m.transforms}
        assert set(got) == set(f.points_m) | set(f.tools_m)
        for name, p in f.points_m.items():
            np.testing.assert_allclose([got[name].x, got[name].y, got[name].z], p, atol=1e-8)
    joints = msgs["/joint_states"]
    assert len(joints) == sum(e.frames.size for e in meas.experiments)
    k = 0
    for e in meas.experiments:
        theta = est.angles[e.id].theta_rad
        for fi in range(theta.shape[0]):
            js = joints[k]
            k += 1
            assert list(js.name) == [f"joint{i}" for i in range(1, rb.n_joints + 1)]
            # one registration per experiment here (20 frames), per folder there (120): a
            # rotation of the registration of ~0.1° moves the angles by as much
            np.testing.assert_allclose(js.position, theta[fi], atol=np.radians(0.5))
            expect = [1.0 if j in e.locked.nonzero()[0] else 0.0 for j in range(rb.n_joints)]
            assert list(js.effort) == expect
    assert len(msgs["/tf"]) == len(joints)
    logs = [m.msg for m in msgs["/rosout"]]
    assert sum(s.startswith("unlock joint") for s in logs) == 7
    assert sum(s.startswith("lock joint") for s in logs) == 4
    assert any(s.startswith("capture complete") for s in logs)
