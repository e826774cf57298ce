"""Confined spaces: local workspace with locked joints, collision-aware workspace (issue 15)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from rtrkit.analysis.cells import overlap_cells
from rtrkit.analysis.confined import (
    constrained_workspace,
    local_dexterity,
    lock_ranges,
    parse_locks,
    sample_constrained,
)
from rtrkit.analysis.planar_dexterity import dexterity
from rtrkit.analysis.workspace import workspace
from rtrkit.model.errors import CommandError
from rtrkit.model.robot import Robot
from rtrkit.planning.collision import Box2D, CollisionModel

RB = Robot.load("planar-7")


def _sub(n: int) -> Robot:
    return RB.with_changes(
        name=f"sub-{n}", joints={**RB.joints.model_dump(mode="json"), "count": n}
    )


def test_locked_proximal_joints_give_the_distal_robots_workspace_grid_exactly() -> None:
    """Joints 1..4 locked straight: the local workspace is the 3-joint robot's, whose base is
    link 4's hole plane (4 L above the base: 80 cells of 0.5 mm), cell for cell."""
    h = 5e-4
    loc = workspace(RB, h, ranges_rad=lock_ranges(RB, parse_locks(RB, ["1..4=0"])))
    sub = workspace(_sub(3), h)
    a = {tuple(k) for k in loc.cells.indices()}
    b = {tuple(k + np.array([0, 80])) for k in sub.cells.indices()}
    assert loc.cells.cells == sub.cells.cells and a == b


def test_locked_bent_chain_moves_the_workspace_rigidly() -> None:
    """Locked at 20°, 10°, -5°, 15°: area is that of the 3-joint robot (rigid motion), and
    brute-force samples of the locked robot lie in the propagated set."""
    h = 5e-4
    rng = lock_ranges(RB, parse_locks(RB, ["1..2=20,10", "3..4=-5,15"]))
    loc = workspace(RB, h, ranges_rad=rng)
    sub = workspace(_sub(3), h)
    # a rotated lattice cuts the boundary differently: the cells meeting the boundary are
    # ~ perimeter · h · 2/π ≈ 9 % of the area here; areas within 6 %
    assert abs(loc.measure - sub.measure) / sub.measure < 0.06
    brute = workspace(RB, h, method="sampling", samples=300_000, seed=4, ranges_rad=rng)
    # 98.6 % measured: cells the rotated final stage's samples skip on the lattice (the
    # unrotated 3-joint case reaches 99.7 %, tests/test_workspace.py); 98 % bound
    assert overlap_cells(loc.cells, brute.cells) / brute.cells.cells > 0.98


def _walls(half_width_m: float) -> CollisionModel:
    """Two walls at |y| >= half_width from z = 0 to 0.1 m (a straight channel)."""
    t = 0.01
    return CollisionModel(
        RB,
        (
            Box2D((half_width_m + t / 2, 0.05), (t, 0.1)),
            Box2D((-half_width_m - t / 2, 0.05), (t, 0.1)),
        ),
        0.002,
    )


def test_a_wide_channel_gives_the_free_workspace() -> None:
    h = 1e-3
    rng = lock_ranges(RB, parse_locks(RB, ["1..4=0"]))
    free = workspace(RB, h, ranges_rad=rng)
    ch = constrained_workspace(RB, h, _walls(0.2).link_clearances, ranges_rad=rng)
    assert ch.extra["search"]["clear_boxes_propagated"] == 1  # the whole box is certified
    assert np.array_equal(ch.cells.indices(), free.cells.indices())


def test_a_narrow_channel_gives_a_subset_checked_by_brute_force() -> None:
    h = 1e-3
    rng = lock_ranges(RB, parse_locks(RB, ["1..4=0"]))
    model = _walls(0.012)
    free = workspace(RB, h, ranges_rad=rng)
    ch = constrained_workspace(RB, h, model.link_clearances, ranges_rad=rng)
    assert 0.2 * free.cells.cells < ch.cells.cells < 0.9 * free.cells.cells
    # every box is a subset of the free box: the cells lie in the free workspace
    assert overlap_cells(free.cells, ch.cells) / ch.cells.cells > 0.99  # 1 cell of 189 at the edge
    brute = sample_constrained(RB, h, model.link_clearances, 60_000, ranges_rad=rng, seed=1)
    # clear random samples fall in the search's cells, up to cells that the sampled boxes
    # (corners and centre only) miss near the collision boundary: 3 %
    assert overlap_cells(ch.cells, brute) / brute.cells > 0.97
    # and no tip of a clear sample is outside the channel (the body is inside it)
    assert ch.cells.bbox_m()[0][0] >= -0.012 - h and ch.cells.bbox_m()[1][0] <= 0.012 + h


def test_local_dexterity_equals_the_distal_robots() -> None:
    target = (0.0, -0.012, 0.070)
    loc = local_dexterity(RB, target, parse_locks(RB, ["1..4=0"]))
    sub = dexterity(_sub(3), (0.0, -0.012, 0.070 - 0.04))
    assert loc.dexterity > 0.05
    assert loc.dexterity == pytest.approx(sub.dexterity, abs=1e-9)


def test_local_dexterity_headings_turn_with_the_locked_chain() -> None:
    """Locked chain bent by ψ = 40°: a target and its image under the locked chain's motion
    have the same D_p, with headings shifted by ψ."""
    straight = local_dexterity(RB, (0.0, -0.012, 0.070), parse_locks(RB, ["1..4=0"]))
    psi = np.radians(40.0)
    bent = parse_locks(RB, ["1..4=10"])
    # joint 5's position with joints 1..4 at 10° each; the straight target is 0.018 m above
    # joint 5 (0.045 m: the target 0.025 m above it) and -0.012 m to the side, in joint 5's frame
    y5, z5, a = 0.0, RB.d3, 0.0
    for _ in range(4):
        a += np.radians(10.0)
        y5, z5 = y5 - RB.pitch_m * np.sin(a), z5 + RB.pitch_m * np.cos(a)
    ly, lz = -0.012, 0.070 - 0.045
    ty = y5 + ly * np.cos(psi) - lz * np.sin(psi)
    tz = z5 + ly * np.sin(psi) + lz * np.cos(psi)
    res = local_dexterity(RB, (0.0, ty, tz), bent)
    assert res.dexterity == pytest.approx(straight.dexterity, abs=2e-3)
    d = np.degrees(res.intervals_rad[0, 0] - straight.intervals_rad[0, 0]) % 360
    assert d == pytest.approx(40.0, abs=0.5)


@pytest.mark.parametrize(
    ("spec", "match"),
    [
        ("1..4", "JOINTS=DEGREES"),
        ("1..9=0", "1 <= first <= last <= 7"),
        ("1..4=60", "outside its limit"),
        ("1..3=1,2", "2 angles for 3 joints"),
        ("2=a", "numbers"),
    ],
)
def test_bad_locks_are_named(spec: str, match: str) -> None:
    with pytest.raises(CommandError, match=match):
        parse_locks(RB, [spec])


def test_cli_workspace_lock_and_channel(capsys) -> None:  # type: ignore[no-untyped-def]
    from rtrkit.cli import run

    argv = ["workspace", "planar-7", "--lock", "1..4=20", "--channel", "confined-channel"]
    assert run([*argv, "--compare", "tdr:4,3", "--step", "2mm", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["locked_joints"] == [1, 2, 3, 4] and out["method"] == "box-search"
    tdr = out["compared"][0]
    assert 0 < tdr["fraction_of_rtr"] < 0.5  # the TDR's curve against the RTR's region
    assert run(["workspace", "planar-7", "--lock", "1..4=99"]) == 2
    assert "joint 1 at 99° is beyond its limit; valid range is ±54°" in capsys.readouterr().err


def _channel_model(robot: Robot) -> CollisionModel:
    from rtrkit.planning.scenario import Scenario

    sc = Scenario.load("confined-channel")
    return CollisionModel(robot, sc.obstacles, sc.link_radius_m)


def test_box_search_cost_bounds_the_search_and_its_safe_step_fits() -> None:
    """The frontier of level d holds at most 2**d boxes, so a limit of 2**depth is never hit
    and the evaluations stay within the worst case; a smaller limit stops the search with an
    error naming the level, the limit and a step, and at that step the same limit is not hit."""
    from rtrkit.analysis.confined import box_search_cost

    clear = _channel_model(RB).link_clearances
    rng = lock_ranges(RB, parse_locks(RB, ["1..3=20"]))  # 4 free joints
    h = 5e-3
    cost = box_search_cost(RB, h, ranges_rad=rng, clearance=clear)
    assert cost.free_parameters == 4 and cost.seconds_per_evaluation is not None
    done: list[int] = []
    res = constrained_workspace(
        RB, h, clear, ranges_rad=rng, max_boxes=2**cost.depth, progress=lambda d, t: done.append(d)
    )
    # progress: the decided share of the box, per mille, never back, all of it at the end
    assert done == sorted(done) and done[-1] == 1000
    search = res.extra["search"]
    assert search["clearance_evaluations"] <= cost.worst_evaluations
    # sampled boxes have 1 + 2**4 samples (corners along the free axes only)
    sampled = search["clear_boxes_sampled"] + search["boundary_boxes_sampled"]
    assert search["samples_kept"] <= sampled * (1 + 2**4)
    small = box_search_cost(RB, h, ranges_rad=rng, max_boxes=16)
    assert small.may_exceed_limit and small.safe_step_m > h
    with pytest.raises(CommandError, match=r"stopped at level \d+ of \d+ .*limit 16.*--step"):
        constrained_workspace(RB, h, clear, ranges_rad=rng, max_boxes=16)
    ok = constrained_workspace(RB, small.safe_step_m, clear, ranges_rad=rng, max_boxes=16)
    assert ok.cells.cells > 0


def test_cli_workspace_channel_warns_up_front_and_names_the_box_limit(capsys, monkeypatch) -> None:  # type: ignore[no-untyped-def]
    """A costly search warns before it starts; hitting the box limit exits 2 with one line
    that names the limit and a step that fits; that step runs without a warning."""
    import re

    from rtrkit.analysis import box_search_cost
    from rtrkit.cli import run

    monkeypatch.setattr(box_search_cost, "MAX_BOXES", 16)
    argv = ["workspace", "planar-7", "--lock", "1..3=20", "--channel", "confined-channel"]
    assert run([*argv, "--step", "5mm"]) == 2
    err = capsys.readouterr().err
    assert "warning:" in err and "4 free joint angles" in err and "--lock" in err
    last = err.strip().splitlines()[-1]
    assert last.startswith("error: planar-7: the collision-aware box search stopped")
    assert "Traceback" not in err and "(limit 16)" in last
    step = re.search(r"give --step (\S+) or coarser", last)
    assert step is not None
    assert run([*argv, "--step", step.group(1), "--json"]) == 0
    captured = capsys.readouterr()
    assert "warning" not in captured.err
    assert json.loads(captured.out)["method"] == "box-search"
