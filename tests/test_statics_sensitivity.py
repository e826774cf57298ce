"""dθ/dp of an equilibrium (rtrkit.model.sensitivity) against central differences of the solve."""

from __future__ import annotations

import numpy as np
import pytest

from rtrkit import Robot
from rtrkit.model import statics
from rtrkit.model.errors import CommandError
from rtrkit.model.loads import Payload
from rtrkit.model.sensitivity import theta_sensitivity

PROTO = Robot.load("paper-prototype")
NAMES = ["mu", "k_free", "offset_t1", "offset_t3"]


def _solve(robot, locked, lock, tension, payload, mu, k, offsets, displacement=None):
    rb = robot.with_changes(joints={**robot.joints.model_dump(), "k_free": k})
    return statics.solve(
        rb,
        locked,
        lock,
        tension_n=np.asarray(tension) + offsets,
        displacement_m=displacement,
        mu=mu,
        payload=payload,
        tol=1e-14,
    )


CASES = {
    # locked joints, lock angles (deg), tensions, payload
    "free-payload": ([], [0] * 7, [0.6, 0, 0.3, 0.1], Payload(0.002, (0, 0.12, 0.05))),
    "locked-spatial": ([2, 5], [0, 8, 0, 0, -6, 0, 0], [0.5, 0, 0.4, 0.05], None),
    "at-stop": ([], [0] * 7, [0, 1.96, 0, 0], None),  # joints 1, 3, 5 on their stops
}


@pytest.mark.parametrize("case", list(CASES))
def test_sensitivity_matches_central_differences(case):
    locks, lock_deg, tension, payload = CASES[case]
    locked = np.zeros(7, bool)
    locked[[j - 1 for j in locks]] = True
    lock = np.radians(lock_deg)
    names = NAMES if case != "at-stop" else ["mu", "k_free", "offset_t2"]
    mu, k = 0.085, 0.01
    base = _solve(PROTO, locked, lock, tension, payload, mu, k, np.zeros(4))
    sens = theta_sensitivity(
        PROTO.with_changes(joints={**PROTO.joints.model_dump(), "k_free": k}), base, names
    )
    steps = {"mu": 1e-5, "k_free": 1e-7, "offset_t1": 1e-5, "offset_t2": 1e-5, "offset_t3": 1e-5}
    for c, name in enumerate(names):
        h = steps[name]
        args = []
        for sgn in (1, -1):
            off = np.zeros(4)
            m_, k_ = mu, k
            if name == "mu":
                m_ += sgn * h
            elif name == "k_free":
                k_ += sgn * h
            else:
                off[int(name[-1]) - 1] = sgn * h
            args.append(_solve(PROTO, locked, lock, tension, payload, m_, k_, off).theta_rad)
        fd = (args[0] - args[1]) / (2 * h)
        # central differences of solves converged to 1e-14 N·m: truncation ~h²θ''' ≪ 1e-8,
        # solve noise ~1e-12 rad / h ≤ 1e-5 rad per unit
        np.testing.assert_allclose(sens[:, c], fd, rtol=1e-5, atol=2e-5 * np.abs(fd).max() + 1e-9)
        assert np.abs(sens[:, c]).max() > 1e-3  # the parameter moves the posture
    if case == "at-stop":
        assert base.at_stop == (1, 3, 5)
        assert np.all(sens[[0, 2, 4]] == 0)
    if locks:
        assert np.all(sens[[j - 1 for j in locks]] == 0)


def test_sensitivity_refuses_what_it_cannot_mean():
    rb = PROTO.with_changes(joints={**PROTO.joints.model_dump(), "k_free": [0.01] * 6 + [0.02]})
    res = statics.solve(rb, np.zeros(7, bool), np.zeros(7), tension_n=[0.5, 0, 0, 0])
    with pytest.raises(CommandError, match="per-joint"):
        theta_sensitivity(rb, res, ["k_free"])
    with pytest.raises(CommandError, match="known"):
        theta_sensitivity(PROTO, res, ["stiction"])
    disp = statics.solve(
        PROTO, np.zeros(7, bool), np.zeros(7), displacement_m={0: 0.002}, tension_n=[0, 0, 0, 0]
    )
    with pytest.raises(CommandError, match="displacement-controlled"):
        theta_sensitivity(PROTO, disp, ["offset_t1"])
    # displacement control: the KKT system holds the length; check μ against differences
    s = theta_sensitivity(PROTO, disp, ["mu"])[:, 0]
    h = 1e-5
    p = statics.solve(
        PROTO, np.zeros(7, bool), np.zeros(7), displacement_m={0: 0.002}, mu=PROTO.mu + h, tol=1e-14
    )
    m = statics.solve(
        PROTO, np.zeros(7, bool), np.zeros(7), displacement_m={0: 0.002}, mu=PROTO.mu - h, tol=1e-14
    )
    np.testing.assert_allclose(s, (p.theta_rad - m.theta_rad) / (2 * h), atol=1e-6)
    assert np.abs(s).max() > 1e-2
