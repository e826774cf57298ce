"""Plausible ranges with a unit hint everywhere a number enters (issue 21, part 1): the
defects an independent tester found, each as a test, and the ranges' table and page."""

from __future__ import annotations

import copy
import math
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from rtrkit import PRESETS, Robot
from rtrkit.analysis.calibration import synthesize
from rtrkit.analysis.calibration.errors import MeasurementFileError
from rtrkit.analysis.calibration.measurements import load_measurements
from rtrkit.cli import run
from rtrkit.model.errors import CommandError, RobotFileError, ScenarioError
from rtrkit.model.plausible import RANGES, problem
from rtrkit.planning.scenario import SCENARIOS, Scenario

ROOT = Path(__file__).resolve().parents[1]

GOOD = {
    "name": "t",
    "joints": {"axes": "planar", "count": 5},
    "geometry": {"d1": 0.005, "d3": 0.005, "r": 0.004, "tip_offset": 0.01},
}


def _robot_file(tmp_path: Path, data: dict, name: str = "r.yaml") -> str:
    p = tmp_path / name
    p.write_text(yaml.safe_dump(data))
    return str(p)


def _err(capsys: pytest.CaptureFixture[str], argv: list[str]) -> str:
    capsys.readouterr()
    assert run(argv) == 2
    cap = capsys.readouterr()
    assert "Traceback" not in cap.err
    return cap.err


# ---- robot files ----------------------------------------------------------------------------


def test_millimetre_robot_file_is_refused_with_the_unit(tmp_path, capsys):
    data = copy.deepcopy(GOOD)
    data["geometry"] = {"d1": 7, "d3": 5, "r": 6, "tip_offset": 12}
    path = _robot_file(tmp_path, data)
    for argv in (["info", path], ["statics", path, "--tension", "t2=0.5"]):
        err = _err(capsys, argv)
        lines = err.splitlines()
        assert lines[0] == f"error: {path}: 4 problems:"  # the summary line, then one each
        assert lines[1:] == [
            "  geometry.d1: d1 = 7 m: lengths are metres; valid range is [0.0001, 0.2] m; "
            "did you mean 7 mm = 0.007?",
            "  geometry.d3: d3 = 5 m: lengths are metres; valid range is [0.0001, 0.2] m; "
            "did you mean 5 mm = 0.005?",
            "  geometry.r: r = 6 m: lengths are metres; valid range is [0.0001, 0.05] m; "
            "did you mean 6 mm = 0.006?",
            "  geometry.tip_offset: tip_offset = 12 m: lengths are metres; valid range is "
            "[0, 0.5] m; did you mean 12 mm = 0.012?",
        ]


def test_limit_in_radians_is_refused(tmp_path, capsys):
    data = copy.deepcopy(GOOD)
    data["joints"]["limit_deg"] = 0.9
    err = _err(capsys, ["info", _robot_file(tmp_path, data)])
    # 0.9 rad = 0.9 * 180 / pi degrees, worked out by hand: 51.5662°
    assert "joints.limit_deg: limit_deg = 0.9 deg" in err
    assert "did you mean 0.9 rad = 51.5662 deg?" in err and len(err.splitlines()) == 1


def test_huge_tension_is_refused(capsys):
    err = _err(capsys, ["statics", "planar-7", "--tension", "t2=1e6"])
    assert err == (
        "error: --tension t2 = 1e+06 N: tensions are newtons; valid range is [0, 50] N\n"
    )


def test_per_joint_limits_are_named_each(tmp_path, capsys):
    data = copy.deepcopy(GOOD)
    data["joints"]["limit_deg"] = [40, 40, 35, 35, 30]
    path = _robot_file(tmp_path, data)
    err = _err(capsys, ["pose", path, "--pull", "t2=20mm"])
    assert "joint 3 at" in err and "joint 3 at 46.804° (valid range ±35°)" in err
    assert "joint 5 at 46.804° (valid range ±30°)" in err
    assert "joint 1 at 46.804° (valid range ±40°)" in err
    assert run(["info", path]) == 0
    out = capsys.readouterr().out
    row = next(line for line in out.splitlines() if "max bend per joint" in line)
    assert "40, 40, 35, 35, 30°" in row


def test_axes_typo_lists_the_valid_values(tmp_path, capsys):
    data = copy.deepcopy(GOOD)
    data["joints"]["axes"] = "alternating"
    err = _err(capsys, ["info", _robot_file(tmp_path, data)])
    assert "joints.axes:" in err and "'alternate' or 'planar'" in err
    assert "(got 'alternating')" in err and len(err.splitlines()) == 1


def test_every_problem_of_a_robot_file_is_listed(tmp_path, capsys):
    data = copy.deepcopy(GOOD)
    data["joints"]["axes"] = ["x", "z"]
    data["joints"].pop("count")
    data["geometry"]["d33"] = data["geometry"].pop("d3")
    data["friction"] = {"mu": -1}
    err = _err(capsys, ["info", _robot_file(tmp_path, data)])
    lines = err.splitlines()
    assert lines[0].endswith("4 problems:") and len(lines) == 5
    body = "\n".join(lines[1:])
    for word in ("geometry.d33: unknown field", "joints.axes.1", "geometry.d3: required", "mu"):
        assert word in body
    assert "(and" not in err  # nothing hidden


def test_plausible_section_widens_ranges(tmp_path, capsys):
    big = copy.deepcopy(GOOD)
    big["geometry"] = {"d1": 0.5, "d3": 0.5, "r": 0.04, "tip_offset": 0.3}
    with pytest.raises(RobotFileError, match=r"did you mean 0\.5 mm = 0\.0005"):
        Robot.from_dict(big)
    big["plausible"] = {"link_length_m": [0.0001, 1.0], "robot_length_m": [0.0, 10.0]}
    rb = Robot.from_dict(big)
    assert rb.total_length_m == pytest.approx(0.5 + 4 * 1.0 + 0.3)  # d3 + (N-1) L + tip
    assert Robot.from_yaml(rb.to_yaml()) == rb  # the section survives the round trip
    assert "plausible" not in Robot.load("planar-7").to_dict()  # and only where given
    big["plausible"] = {"link_lenght_m": [0, 1]}
    with pytest.raises(RobotFileError, match=r"plausible\.link_lenght_m: unknown range"):
        Robot.from_dict(big)


def test_pack_parameters_in_mm_or_ms_are_refused():
    data = copy.deepcopy(GOOD)
    data["actuation"] = {"rail": {"pulley_pitch": 0.5}, "switching": {"engage_s": 10}}
    with pytest.raises(RobotFileError) as exc:
        Robot.from_dict(data)
    lines = str(exc.value).splitlines()
    assert lines[0].endswith("2 problems:")
    assert "actuation.rail.pulley_pitch: pulley_pitch = 0.5 m" in lines[1]
    assert "did you mean 0.5 mm = 0.0005?" in lines[1]
    assert "actuation.switching.engage_s: engage_s = 10 s" in lines[2]
    assert "did you mean 10 ms = 0.01 s?" in lines[2]


def test_presets_scenarios_and_examples_still_load():
    for name in PRESETS:
        Robot.load(name)
    for name in SCENARIOS:
        Scenario.load(name)
    Scenario.load(ROOT / "examples" / "shelf-and-post.yaml")


# ---- scenario files ----------------------------------------------------------------------


def _scenario(tmp_path: Path, change) -> str:  # type: ignore[no-untyped-def]
    data = yaml.safe_load((ROOT / "examples" / "shelf-and-post.yaml").read_text())
    change(data)
    p = tmp_path / "s.yaml"
    p.write_text(yaml.safe_dump(data))
    return str(p)


def test_scenario_typo_points_to_the_scenario_format(tmp_path, capsys):
    path = _scenario(tmp_path, lambda d: d.update(link_radiu=0.002))
    err = _err(capsys, ["plan", path])
    assert "link_radiu: unknown field" in err and "rtr schema scenario" in err
    assert "rtr info" not in err


def test_scenario_link_radius_in_mm_has_the_hint(tmp_path, capsys):
    path = _scenario(tmp_path, lambda d: d.update(link_radius=2))
    err = _err(capsys, ["plan", path])
    assert "link_radius = 2 m: lengths are metres" in err and "did you mean 2 mm = 0.002?" in err


def test_scenario_lists_every_problem(tmp_path):
    def change(d):  # type: ignore[no-untyped-def]
        d["name"] = ""
        d["planner"] = {"max_steps": 0, "weight": 0.5}
        d["goal"]["position_tolerance"] = -1

    with pytest.raises(ScenarioError) as exc:
        Scenario.load(_scenario(tmp_path, change))
    lines = str(exc.value).splitlines()
    assert lines[0].endswith("4 problems:") and len(lines) == 5
    for word in ("name", "planner.max_steps", "planner.weight", "goal.position_tolerance"):
        assert any(line.strip().startswith(word + ":") for line in lines[1:]), word


def test_scenario_obstacle_in_mm_is_implausible(tmp_path):
    def change(d):  # type: ignore[no-untyped-def]
        d["obstacles"][1]["radius"] = 6.49  # mm written as metres
        d["goal"]["tip_position"] = [-0.01834, 5.076]  # z in mm

    with pytest.raises(ScenarioError) as exc:
        Scenario.load(_scenario(tmp_path, change))
    msg = str(exc.value)
    assert "2 problems:" in msg and "did you mean 6.49 mm = 0.00649?" in msg
    assert "goal.tip_position.1: tip_position[1] = 5.076 m" in msg
    assert "did you mean 5.076 mm = 0.005076?" in msg


# ---- one message for a pull beyond the robot ----------------------------------------------


def test_pull_in_metres_is_the_same_message_in_pose_and_statics(capsys):
    a = _err(capsys, ["pose", "planar-7", "--pull", "t2=2"])
    b = _err(capsys, ["statics", "planar-7", "--pull", "t2=2"])
    assert (
        a
        == b
        == (
            "error: --pull t2 = 2 m: lengths are metres; valid range is ±0.2 m; "
            "did you mean 2 mm = 0.002?\n"
        )
    )
    assert "asin" not in a
    # within the plausible range but beyond the robot's N·L = 7 * 10 mm = 0.07 m
    c = _err(capsys, ["pose", "planar-7", "--pull", "t2=0.1"])
    assert "displacement_m t2: 0.1 m; valid range is ±0.07 m" in c and "asin" not in c


# ---- one lock syntax ------------------------------------------------------------------------


def test_one_lock_syntax_for_every_command(capsys):
    from rtrkit.cli._common import confined_locks, parse_locks

    rb = Robot.load("planar-7")
    assert parse_locks(rb, ["1..3"]) == {1: 0.0, 2: 0.0, 3: 0.0}
    assert parse_locks(rb, ["3=16deg,2,4"]) == {3: 16.0, 2: 0.0, 4: 0.0}
    assert parse_locks(rb, ["1..4=20,10,0,-5", "6"]) == {1: 20, 2: 10, 3: 0, 4: -5, 6: 0}
    got = parse_locks(rb, ["2..3=0.1rad"])
    assert got[2] == pytest.approx(math.degrees(0.1)) and got[3] == got[2]
    with pytest.raises(CommandError, match=r"2 angles for the 3 joints 1\.\.3"):
        parse_locks(rb, ["1..3=10,20", "2,4"])  # a range's angles end with its --lock
    lk = confined_locks(rb, ["1,2,3"])
    assert lk.joints == (1, 2, 3) and lk.angles_rad == (0.0, 0.0, 0.0)
    for argv in (
        ["workspace", "planar-7", "--lock", "1,2,3", "--step", "2mm", "--json"],
        ["workspace", "planar-7", "--lock", "1..3=0", "--step", "2mm", "--json"],
        ["statics", "planar-7", "--lock", "2,4", "--tension", "t1=0.5", "--json"],
        ["statics", "planar-7", "--lock", "2..4=10", "--tension", "t1=0.5", "--json"],
        ["pose", "planar-7", "--lock", "1..3=5", "--json"],
    ):
        assert run(argv) == 0, argv
    capsys.readouterr()
    for spec, words in (
        ("1..4=20,5", "2 angles for the 4 joints 1..4"),
        ("4..2", "runs backwards"),
        ("9", "joint 9 does not exist"),
        ("3=60", "joint 3 at 60° is beyond its limit; valid range is ±54°"),
        ("3=16,3=17", "joint 3 given twice"),
        ("a", "not a joint number"),
    ):
        for cmd in (["pose", "planar-7"], ["workspace", "planar-7", "--step", "2mm"]):
            err = _err(capsys, [*cmd, "--lock", spec])
            assert words in err and len(err.splitlines()) == 1, (cmd, spec, err)


# ---- measurement folders ---------------------------------------------------------------------


@pytest.fixture(scope="module")
def meas(tmp_path_factory):
    folder = tmp_path_factory.mktemp("meas")
    synthesize(Robot.load("paper-prototype"), folder, noise_mm=0.25, frames=2, seed=1)
    return folder


def _copy(src: Path, dst: Path) -> Path:
    for p in src.iterdir():
        (dst / p.name).write_bytes(p.read_bytes())
    return dst


def test_marker_csv_in_millimetres_names_file_experiment_unit(meas, tmp_path, capsys):
    d = _copy(meas, tmp_path)
    csv = d / "free-t2-1.96.csv"
    lines = csv.read_text().splitlines()
    out = [lines[0]]
    for line in lines[1:]:
        f, lk, mk, *xyz = line.split(",")
        out.append(",".join([f, lk, mk, *(repr(float(v) * 1000) for v in xyz)]))
    csv.write_text("\n".join(out) + "\n")
    with pytest.raises(MeasurementFileError) as exc:
        load_measurements(d)
    msg = str(exc.value)
    assert str(csv) in msg and "row 2" in msg and "experiment 'free-t2-1.96'" in msg
    assert "positions are metres" in msg and "did you mean" in msg and "mm" in msg
    err = _err(capsys, ["calibrate", str(d)])
    assert "free-t2-1.96" in err and len(err.splitlines()) == 1 and "converge" not in err


def test_experiments_file_lists_every_problem(meas, tmp_path):
    d = _copy(meas, tmp_path)
    text = (d / "experiments.yaml").read_text()
    text = text.replace("tension_n: {t2: 0.98}", "tension_n: {t2: 980}", 1)
    text = text.replace("- [0.006, 0.0, 0.005]", "- [6, 0.0, 5]", 1)
    (d / "experiments.yaml").write_text(text)
    with pytest.raises(MeasurementFileError) as exc:
        load_measurements(d)
    lines = str(exc.value).splitlines()
    assert lines[0].endswith("3 problems:") and len(lines) == 4
    assert any("tension t2 = 980 N" in line for line in lines)
    assert any("marker offset x = 6 m" in line and "6 mm = 0.006" in line for line in lines)
    assert any("marker offset z = 5 m" in line for line in lines)


# ---- the table and its page --------------------------------------------------------------------


def test_every_range_has_reasoning_and_a_sound_interval():
    for key, r in RANGES.items():
        assert r.key == key and r.reason and r.applies_to
        assert math.isfinite(r.lo) and math.isfinite(r.hi) and r.lo <= r.hi


def test_wrong_unit_hints_are_only_given_where_they_fit():
    assert problem("d1", 0.005, "link_length_m") is None
    assert "did you mean 7 mm = 0.007?" in str(problem("d1", 7, "link_length_m"))
    assert "did you mean" not in str(problem("d1", 7000, "link_length_m"))  # not even in mm
    assert "did you mean 1.2 rad" in str(problem("limit_deg", 1.2, "limit_deg"))
    assert "did you mean" not in str(problem("limit_deg", 120, "limit_deg"))
    assert "nan" in str(problem("x", float("nan"), "position_m"))


def test_ranges_page_is_up_to_date():
    r = subprocess.run(
        [sys.executable, str(ROOT / "docs" / "gen_ranges.py"), "--check"],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert r.returncode == 0, r.stderr
