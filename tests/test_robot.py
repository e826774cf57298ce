"""Robot files: presets, YAML round trip, validation messages."""

from __future__ import annotations

import numpy as np
import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st

from rtrkit import PRESETS, Robot
from rtrkit.model.errors import RobotFileError

BASE = {
    "name": "t",
    "joints": {"axes": ["x", "x", "x"], "limit_deg": 54, "k_free": 0.01, "k_lock": None},
    "geometry": {"d1": 0.005, "d3": 0.005, "r": 0.004, "tip_offset": 0.01},
    "friction": {"mu": 0.0},
}


@pytest.mark.parametrize("name", sorted(PRESETS))
def test_presets_load_and_round_trip(name):
    robot = Robot.load(name)
    again = Robot.from_yaml(robot.to_yaml())
    assert again == robot
    assert again.to_yaml() == robot.to_yaml()


def test_preset_parameters():
    proto = Robot.load("paper-prototype")
    assert proto.axis_names == ("x", "y", "x", "y", "x", "y", "x")
    assert proto.mu == 0.085 and proto.pitch_m == pytest.approx(0.01)
    p6 = Robot.load("planar-6")
    assert p6.n_joints == 6 and p6.is_planar and p6.pitch_m == pytest.approx(0.01)
    np.testing.assert_allclose(np.degrees(p6.limit_rad), 54.0)
    assert p6.tip_offset_m == pytest.approx(p6.pitch_m)


finite = st.floats(min_value=1e-4, max_value=0.05)


@settings(max_examples=60, deadline=None)
@given(
    axes=st.lists(st.sampled_from(["x", "y"]), min_size=1, max_size=12),
    d1=finite,
    d3=finite,
    r=finite,
    lim=st.floats(2.0, 90.0),  # below 2° is a limit in radians (rtrkit.model.plausible)
    k=st.floats(1e-4, 10.0),
    k_lock=st.one_of(st.none(), st.floats(1.0, 1e3)),
    mu=st.floats(0.0, 1.0),
    per_joint=st.booleans(),
)
def test_yaml_round_trip_exact(axes, d1, d3, r, lim, k, k_lock, mu, per_joint):
    n = len(axes)
    data = {
        "name": "prop",
        "joints": {
            "axes": axes,
            "limit_deg": [lim] * n if per_joint else lim,
            "k_free": k,
            "k_lock": k_lock,
        },
        "geometry": {"d1": d1, "d3": d3, "r": r, "tip_offset": None},
        "friction": {"mu": mu},
    }
    robot = Robot.from_dict(data)
    again = Robot.from_yaml(robot.to_yaml())
    assert again == robot
    assert again.to_dict() == robot.to_dict()


def test_shorthand_axes():
    d = {**BASE, "joints": {"axes": "alternate", "count": 5}}
    assert Robot.from_dict(d).axis_names == ("x", "y", "x", "y", "x")


def _err(mod) -> str:
    data = yaml.safe_load(yaml.safe_dump(BASE))
    mod(data)
    with pytest.raises(RobotFileError) as info:
        Robot.from_dict(data, source="bad.yaml")
    return str(info.value)


def test_validation_messages_name_field_and_value():
    msg = _err(lambda d: d["geometry"].update(d1=-0.005))
    assert "bad.yaml" in msg and "geometry" in msg and "d1" in msg and "-0.005" in msg
    msg = _err(lambda d: d["geometry"].update(r=0.0))
    assert "r is 0.0" in msg
    msg = _err(lambda d: d["joints"].update(limit_deg=95))
    assert "limit_deg" in msg and "95" in msg and "(0, 90]" in msg
    msg = _err(lambda d: d["joints"].update(axes=["x", "z", "x"]))
    assert "joints.axes" in msg and "'z'" in msg
    msg = _err(lambda d: d["joints"].update(k_free=[0.01, 0.01]))
    assert "k_free lists 2 values" in msg and "3 joints" in msg
    msg = _err(lambda d: d.update(geometri=d.pop("geometry")))
    assert "geometri" in msg and "unknown field" in msg
    msg = _err(lambda d: d.pop("joints"))
    assert "joints" in msg and "missing" in msg
    msg = _err(lambda d: d.update(segments=[2, 2]))
    assert "segments" in msg and "3" in msg


def test_malformed_yaml(tmp_path):
    p = tmp_path / "r.yaml"
    p.write_text("name: x\njoints: [unclosed\n")
    with pytest.raises(RobotFileError, match="malformed YAML at line"):
        Robot.load(p)
    with pytest.raises(RobotFileError, match="not a preset"):
        Robot.load(tmp_path / "missing.yaml")
    p.write_text("- 1\n- 2\n")
    with pytest.raises(RobotFileError, match="mapping"):
        Robot.load(p)


def test_types_are_strict_but_integers_are_numbers():
    # Integers are numbers (limit_deg: 54); quoted numbers and booleans are refused, not coerced.
    ok = yaml.safe_load(yaml.safe_dump(BASE))
    ok["joints"]["limit_deg"] = 54
    ok["geometry"]["tip_offset"] = 0  # an integer length (d1: 1 would be an implausible 1 m)
    assert Robot.from_dict(ok).limit_rad[0] == pytest.approx(np.radians(54))
    msg = _err(lambda d: d["geometry"].update(d1="0.005"))
    assert "geometry.d1" in msg and "'0.005'" in msg
    msg = _err(lambda d: d["joints"].update(limit_deg=True))
    assert "joints.limit_deg" in msg and "True" in msg
