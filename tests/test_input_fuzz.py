"""A generated fuzz of bad robot, scenario and measurement files and command lines (issue 21,
part 5): 1,000 seeded cases in-process (tests/input_fuzz.py), every one exit status 2 with
one line on stderr or the documented problems list, never a traceback, never exit 0."""

from __future__ import annotations

import collections

import pytest

import input_fuzz as fz

N_CASES = 1000
SEED = 0


@pytest.fixture(scope="module")
def outcomes(tmp_path_factory):
    work = tmp_path_factory.mktemp("fuzz")
    template = fz.make_template(work / "template")
    cases = fz.generate(N_CASES, SEED, work / "cases", template)
    return [(c, fz.run_case(c)) for c in cases]


def test_the_template_and_the_base_files_are_good(tmp_path):
    from rtrkit import Robot
    from rtrkit.analysis.calibration.measurements import load_measurements
    from rtrkit.planning.scenario import Scenario

    meas = load_measurements(fz.make_template(tmp_path / "t"))
    assert len(meas.experiments) == 2 and meas.robot.n_joints == 7
    Robot.from_dict(fz.GOOD_ROBOT)
    Scenario.from_dict(fz.GOOD_SCENARIO)  # so that every case is bad by its mutation alone


def test_every_bad_input_exits_2_with_one_line_or_the_problems_list(outcomes):
    assert len(outcomes) >= 1000
    kinds = collections.Counter(c.kind for c, _ in outcomes)
    assert kinds == {"robot": 300, "scenario": 250, "experiments": 150, "argv": 300}
    bad = [(c.kind, c.label, c.argv, fz.verdict(c, o)) for c, o in outcomes if fz.verdict(c, o)]
    assert not bad, f"{len(bad)} bad outcomes, e.g. {bad[:5]}"
    # the problems list is exercised too (several mutations at once)
    assert any("problems:" in o.err for _, o in outcomes)


def test_the_fuzz_is_reproducible(tmp_path):
    a = fz.generate(40, 7, tmp_path / "a", fz.make_template(tmp_path / "t"))
    b = fz.generate(40, 7, tmp_path / "b", tmp_path / "t")
    assert [(c.kind, c.label) for c in a] == [(c.kind, c.label) for c in b]


def test_the_verdict_catches_what_it_must():
    case = fz.Case("argv", "x", argv=["pose", "planar-7"])
    ok = fz.Outcome(2, "", "error: --pull t2: bad\n")
    assert fz.verdict(case, ok) is None
    listed = "error: f.yaml: 2 problems:\n  a: one\n  b: two\n"
    assert fz.verdict(case, fz.Outcome(2, "", listed)) is None
    assert fz.verdict(case, fz.Outcome(2, "", "error: f.yaml: 3 problems:\n  a: one\n"))
    assert fz.verdict(case, fz.Outcome(2, "", "error: x\nmore\n"))
    assert (
        fz.verdict(case, fz.Outcome(1, "", "Traceback (most recent call last):\n")) == "traceback"
    )
    assert fz.verdict(case, fz.Outcome(0, '{"tip_position_m": [0, -50.0, 1]}', ""))
    assert "absurd" in str(fz.verdict(case, fz.Outcome(0, '{"theta_deg": [120.0]}', "")))
