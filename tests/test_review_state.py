"""Review regressions: the JSON form of a state round-trips; non-finite angles are refused."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rtrkit import Robot, ideal
from rtrkit.model.errors import CommandError
from rtrkit.model.state import RobotState, check_limits


def test_state_json_round_trip():
    rb = Robot.load("spatial-7")
    s = ideal.step(rb, RobotState.straight(rb), [0, 1, 2], angle_rad={0: math.radians(-10)}).after
    assert s.tension_n[0] > 0 and s.motion_sign[1] == -1  # a state worth round-tripping
    back = RobotState.from_dict(rb, s.to_dict())
    np.testing.assert_array_equal(back.theta_rad, s.theta_rad)
    np.testing.assert_array_equal(back.locked, s.locked)
    np.testing.assert_array_equal(back.tension_n, s.tension_n)
    np.testing.assert_array_equal(back.motion_sign, s.motion_sign)
    # lists (t1..t4 in order) still work
    d = s.to_dict() | {"tension_n": [0.1, 0, 0, 0], "motion_sign": [1, 1, -1, 1]}
    assert RobotState.from_dict(rb, d).motion_sign.tolist() == [1, 1, -1, 1]


@pytest.mark.parametrize(
    ("field", "value", "needle"),
    [
        ("tension_n", {"t1": 1.0}, "t2 missing"),
        ("tension_n", {"t1": 0, "t2": 0, "t3": 0, "t4": 0, "t9": 1}, "'t9'"),
        ("tension_n", [float("nan"), 0, 0, 0], "nan"),
        ("motion_sign", [1, 1, 1, 0], "motion_sign"),
    ],
)
def test_state_from_dict_rejects_bad_tendon_fields(field, value, needle):
    rb = Robot.load("planar-7")
    with pytest.raises(CommandError, match="state: malformed") as err:
        RobotState.from_dict(rb, {"theta_deg": [0.0] * 7, field: value})
    assert needle in str(err.value)


def test_non_finite_angle_is_not_within_the_limits():
    rb = Robot.load("planar-7")
    with pytest.raises(CommandError, match="not finite"):
        check_limits(rb, [0, 0, float("nan"), 0, 0, 0, 0])
    with pytest.raises(CommandError, match="not finite"):
        ideal.step(rb, RobotState.straight(rb), [0], angle_rad={0: float("inf")})
