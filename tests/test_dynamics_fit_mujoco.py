"""The dynamics fit against MuJoCo: the reduced snap model against the replay's physics,
and damping and link mass recovered from tracked synthetic snaps written by
``rtr measure-synth --snaps`` and fitted by ``rtr calibrate --fit damping,link_mass``
(issue 22, part 3)."""

from __future__ import annotations

import contextlib
import io
import json
import math
from pathlib import Path

import numpy as np
import pytest

from rtrkit.analysis.calibration.dynamics_fit import snap_model
from rtrkit.cli import run
from rtrkit.model.robot import Robot

pytest.importorskip("mujoco")  # the `sim` extra; make test installs it

ROBOT = "paper-prototype"
MASS_KG, DAMPING = 1.5e-3, 1.5e-4  # the truth: 1.5x the robot file's (the fit's start)


@pytest.fixture(scope="module")
def snaps(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("snaps") / "rig"
    argv = ["measure-synth", ROBOT, "--out", str(folder), "--snaps", "--link-mass"]
    argv += [str(MASS_KG), "--damping", str(DAMPING), "--noise-mm", "0.25", "--seed", "4"]
    with contextlib.redirect_stdout(io.StringIO()):
        assert run(argv) == 0
    return folder


def test_reduced_model_matches_the_mujoco_replay() -> None:
    from rtrkit.sim.snaps import SNAP_TIMESTEP_S, simulate_snap

    rb = Robot.load(ROBOT)
    truth = rb.with_changes(
        dynamics={**rb.dynamics.model_dump(), "link_mass": MASS_KG, "joint_damping": DAMPING}
    )
    n = rb.n_joints
    # joint 2 (a y-joint) from a bent posture, the others locked: not the straight case
    posture = np.radians([10.0, 0.0, -15.0, 5.0, 0.0, 0.0, 0.0])
    tension = np.array([0.0, 0.0, 0.6, 0.0])
    t, th = simulate_snap(truth, posture, tension, [1], duration_s=0.6)
    mod = snap_model(truth, posture, 1, tension)
    after = t > 0
    model, _, _ = mod.simulate(t[after], posture[1], DAMPING, MASS_KG)
    err_deg = np.degrees(np.abs(model - th[after, 1]))
    swing_deg = np.degrees(np.ptp(th[:, 1]))
    assert swing_deg > 20.0  # a real snap: overshoot and rebound
    # MuJoCo's semi-implicit Euler is first order in its step: 0.011° on joint 1's snap at
    # 5e-5 s (0.042° at 2e-4 s, the error scales with the step); 0.03° bounds it here
    assert SNAP_TIMESTEP_S == 5e-5
    assert err_deg.max() < 0.03
    # the locked joints hold (soft MuJoCo constraints: ~1e-4°), as the model assumes
    others = np.delete(np.arange(n), 1)
    assert np.degrees(np.abs(th[:, others] - posture[others])).max() < 2e-3


def test_recovers_damping_and_mass_from_tracked_snaps(snaps: Path, tmp_path: Path) -> None:
    out = tmp_path / "fitted.yaml"
    buf = io.StringIO()
    argv = ["calibrate", str(snaps), "--fit", "damping,link_mass", "--no-plot"]
    with contextlib.redirect_stdout(buf):
        assert run([*argv, "--write-robot", str(out), "--json"]) == 0
    res = json.loads(buf.getvalue())
    truth = json.loads((snaps / "truth.json").read_text())
    assert truth["link_mass_kg"] == MASS_KG and truth["joint_damping_nms_per_rad"] == DAMPING
    for name, value in (("damping", DAMPING), ("link_mass", MASS_KG)):
        p = res["parameters"][name]
        # the 5 %; at 0.25 mm the standard error is ~0.2 %, so 5 % also catches a
        # model error the size of the MuJoCo step's (which biases by well under 1 %)
        assert p["value"] == pytest.approx(value, rel=0.05)
        assert abs(p["value"] - value) < 4 * p["stderr"]
        lo, hi = p["ci95_profile"]
        assert lo < p["value"] < hi and hi - lo < 0.05 * value
    assert res["chi2_per_dof"] < 1.5  # the model fits to within the tracker noise
    fitted = Robot.load(out)
    assert fitted.dynamics.joint_damping == pytest.approx(res["parameters"]["damping"]["value"])
    assert float(fitted.link_mass_kg[0]) == pytest.approx(res["parameters"]["link_mass"]["value"])
    for s in res["snaps"]:
        assert s["rate_hz"] >= s["needed_rate_hz"]
        assert math.isfinite(s["natural_hz"]) and 0 < s["damping_ratio"] < 1


def test_damping_alone_keeps_the_mass_and_draws_a_figure(snaps: Path, tmp_path: Path) -> None:
    fig = tmp_path / "dyn.png"
    buf = io.StringIO()
    argv = ["calibrate", str(snaps), "--fit", "damping", "--plot", str(fig), "--json"]
    with contextlib.redirect_stdout(buf):
        assert run(argv) == 0
    res = json.loads(buf.getvalue())
    assert list(res["parameters"]) == ["damping"]
    assert res["fixed"] == {"link_mass": pytest.approx(1e-3)}  # the robot file's, not fitted
    # with the mass held at the wrong value (1 g, truth 1.5 g) the damping absorbs it: the
    # fit no longer matches to the noise
    assert res["chi2_per_dof"] > 2.0
    assert fig.is_file() and fig.stat().st_size > 10_000
