"""Scenario files: built-ins, validation messages, relative robot paths, resolved form."""

from __future__ import annotations

import numpy as np
import pytest
import yaml

from rtrkit.model.errors import ScenarioError
from rtrkit.planning.collision import Box2D, Capsule, Circle, Polygon, Sphere
from rtrkit.planning.scenario import SCENARIOS, ConfigGoal, Scenario, TipGoal, demo_scenario


@pytest.mark.parametrize("name", list(SCENARIOS))
def test_builtins_load(name):
    sc = Scenario.load(name)
    assert sc.name == name
    d = sc.to_dict()
    for ob in d["obstacles"]:
        assert {"type", "centre_m", "size_m"} <= set(ob)
    assert d["link_radius_m"] > 0 and "goal" in d and "start" in d


def test_paper_scenarios_use_the_prototype():
    oa = Scenario.load("obstacle-avoidance")
    ta = Scenario.load("target-alignment")
    assert oa.robot.name == ta.robot.name == "paper-prototype"
    assert (
        isinstance(oa.goal, ConfigGoal)
        and isinstance(ta.goal, TipGoal)
        and ta.goal.direction is not None
    )
    assert isinstance(oa.obstacles[0], Capsule) and isinstance(ta.obstacles[0], Sphere)
    kinds = {type(o) for n in SCENARIOS for o in Scenario.load(n).obstacles}
    assert {Circle, Box2D, Polygon, Sphere, Capsule} <= kinds or {
        Circle,
        Polygon,
        Sphere,
        Capsule,
    } <= kinds


def _bad(mutate, match):
    data = yaml.safe_load(SCENARIOS["narrow-gap"])
    mutate(data)
    with pytest.raises(ScenarioError, match=match) as exc:
        Scenario.from_dict(data, source="bad.yaml")
    assert "bad.yaml" in str(exc.value)


def test_validation_messages():
    _bad(lambda d: d.update(colour="red"), "unknown field")
    _bad(
        lambda d: d["obstacles"].append({"type": "sphere", "centre": [0, 0, 0.05], "radius": 0.01}),
        "spatial sphere on the planar",
    )
    _bad(
        lambda d: d["obstacles"].append({"type": "circle", "centre": [0, 0.05], "radius": -1}),
        "radius",
    )
    _bad(
        lambda d: d["obstacles"].append({"type": "polygon", "vertices": [[0, 0], [1, 1]]}),
        "at least 3",
    )
    _bad(lambda d: d.update(goal={"theta_deg": [0] * 7, "tip_position": [0, 0.05]}), "exactly one")
    _bad(lambda d: d.update(goal={"theta_deg": [0] * 6}), "6 angles given")
    _bad(lambda d: d.update(goal={"theta_deg": [60] + [0] * 6}), "beyond the joint limit")
    _bad(lambda d: d.update(goal={"tip_position": [0, 0, 0.05]}), r"planar, give \(y, z\)")
    _bad(
        lambda d: d.update(start={"theta_deg": [10] + [0] * 6, "locked": [False] + [True] * 6}),
        "free equilibrium",
    )
    _bad(lambda d: d.update(robot="no-such-robot"), "robot")
    _bad(
        lambda d: d.update(
            obstacles=[
                {"type": "box", "centre": [0, 0, 0.1], "size": [0.01, 0.01, 0.01], "angle_deg": 3}
            ]
        ),
        "axis-aligned",
    )


def test_file_with_relative_robot_path(tmp_path):
    from rtrkit.model.robot import Robot

    Robot.load("planar-6").save(tmp_path / "my-robot.yaml")
    data = yaml.safe_load(SCENARIOS["both-sides"])
    data["robot"] = "my-robot.yaml"
    data["goal"] = {"theta_deg": [0, 0, 0, -20, -20, -20]}
    (tmp_path / "s.yaml").write_text(yaml.safe_dump(data))
    sc = Scenario.load(tmp_path / "s.yaml")
    assert sc.robot.name == "planar-6" and sc.robot.n_joints == 6
    with pytest.raises(ScenarioError, match="built-ins"):
        Scenario.load(tmp_path / "missing.yaml")


def test_planar_heading_becomes_a_direction():
    data = yaml.safe_load(SCENARIOS["narrow-gap"])
    data["goal"] = {"tip_position": [0.02, 0.05], "heading_deg": 90}
    sc = Scenario.from_dict(data)
    np.testing.assert_allclose(
        sc.goal.direction, [0, -1, 0], atol=1e-15
    )  # heading +90° tips +z toward -y


def test_demo_scenario_for_other_robots():
    sc = demo_scenario("planar-7")
    assert isinstance(sc.obstacles[0], Circle) and sc.robot.name == "planar-7"
    assert demo_scenario("paper-prototype").name == "obstacle-avoidance"


def test_load_says_what_it_was_given():
    """Scenario.load takes a built-in name or a file; YAML text, an over-long name or a
    missing file each get a ScenarioError naming what was given (no OSError)."""
    with pytest.raises(ScenarioError, match=r"YAML text.*Scenario\.from_yaml"):
        Scenario.load(SCENARIOS["narrow-gap"])
    with pytest.raises(ScenarioError, match="cannot read"):
        Scenario.load("x" * 5000)
    with pytest.raises(ScenarioError, match=r"nope\.yaml.*built-ins: obstacle-avoidance"):
        Scenario.load("nope.yaml")
    assert Scenario.from_yaml(SCENARIOS["narrow-gap"]).name == "narrow-gap"
