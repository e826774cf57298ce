"""``rtr plan`` in-process: JSON keys, files, exit statuses."""

from __future__ import annotations

import json

import yaml

from plan_check import check_plan
from planning_budgets import scenario_file
from rtrkit.cli import run
from rtrkit.planning.scenario import SCENARIOS


def test_plan_json_and_files(capsys, tmp_path):
    rc = run(
        [
            "plan",
            str(scenario_file("narrow-gap", tmp_path)),
            "--json",
            "--out",
            str(tmp_path / "o"),
            "--no-animation",
            "--no-statics",
        ]
    )
    assert rc == 0
    data = json.loads(capsys.readouterr().out)
    assert {"feasible", "reason", "scenario", "steps", "total_time_s"} <= set(data)
    assert data["stopped_by"] is None  # the count budgets ran out, not the clock
    sc = data["scenario"]
    assert {"robot", "start", "obstacles", "link_radius_m", "goal"} <= set(sc)
    assert all({"type", "centre_m", "size_m"} <= set(o) for o in sc["obstacles"])
    for s in data["steps"]:
        assert {"unlock", "displacement_m", "theta_deg", "duration_s"} <= set(s)
        assert set(s["displacement_m"]) == {"t1", "t2", "t3", "t4"}
    check_plan(data)
    assert json.loads((tmp_path / "o" / "plan.json").read_text())["steps"] == data["steps"]
    prog = json.loads((tmp_path / "o" / "program.json").read_text())
    assert prog["total_time_s"] == data["total_time_s"]
    assert (tmp_path / "o" / "trajectory.png").stat().st_size > 10_000


def test_plan_table_and_animation(capsys, tmp_path):
    import imageio.v2 as imageio

    name = str(scenario_file("confined-channel", tmp_path))
    assert run(["plan", name, "--out", str(tmp_path / "c"), "--no-statics"]) == 0
    out = capsys.readouterr().out
    assert "confined-channel" in out and "animation" in out
    frames = imageio.mimread(tmp_path / "c" / "animation.gif")
    assert len(frames) > 10


def test_no_plan_exit_status_and_bad_file(capsys, tmp_path):
    data = yaml.safe_load(SCENARIOS["narrow-gap"])
    data["goal"] = {"tip_position": [0.0, 0.3]}
    p = tmp_path / "far.yaml"
    p.write_text(yaml.safe_dump(data))
    assert run(["plan", str(p), "--json", "--out", str(tmp_path / "f"), "--no-statics"]) == 1
    d = json.loads(capsys.readouterr().out)
    assert d["feasible"] is False and "reach" in d["reason"]
    data["colour"] = "red"
    p.write_text(yaml.safe_dump(data))
    assert run(["plan", str(p)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error:") and "colour" in err


def test_retired_improve_time_s_contradicting_improve_expansions_is_refused(capsys, tmp_path):
    # improve_time_s (a wall-clock budget) is retired: 0 still means "no improvement
    # passes"; with improve_expansions 5 beside it the file contradicts itself
    data = yaml.safe_load(SCENARIOS["narrow-gap"])
    data["planner"] = {"improve_time_s": 0, "improve_expansions": 5}
    p = tmp_path / "both.yaml"
    p.write_text(yaml.safe_dump(data))
    assert run(["plan", str(p), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error:") and len(err.strip().splitlines()) == 1
    assert "improve_time_s" in err and "improve_expansions = 5" in err
