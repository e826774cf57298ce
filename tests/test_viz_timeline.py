"""The plan timeline (rtrkit.viz.viewer.timeline) and the view targets (rtrkit.viz.viewer.target).

References: the animation's own frame list (rtrkit.viz.animation.motion_frames, a separate
implementation of the same motion model), the plan's step states, and the plan in memory
against the plan read back from its files.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from rtrkit.cli.plan import write_outputs
from rtrkit.model.errors import CommandError
from rtrkit.planning.planner import plan as run_plan
from rtrkit.viz.animation import motion_frames
from rtrkit.viz.viewer.target import load_plan_files, obstacle_from_dict, resolve_target
from rtrkit.viz.viewer.timeline import Timeline


@pytest.fixture(scope="module")
def plans():  # type: ignore[no-untyped-def]
    # narrow-gap with the statics re-simulation (read back from disk below), the other without
    return {
        "narrow-gap": run_plan("narrow-gap", statics=True),
        "confined-channel": run_plan("confined-channel", statics=False),
    }


@pytest.fixture(scope="module")
def plan_folder(plans, tmp_path_factory):  # type: ignore[no-untyped-def]
    out = tmp_path_factory.mktemp("plan") / "narrow-gap"
    write_outputs(plans["narrow-gap"], out, animation=False, progress=False)
    return out


@pytest.mark.parametrize("name", ["narrow-gap", "confined-channel"])
def test_timeline_agrees_with_the_animation_frames(plans, name: str) -> None:  # type: ignore[no-untyped-def]
    p = plans[name]
    tl = Timeline.from_plan(p)
    assert tl.total_time_s == pytest.approx(p.program.total_time_s, abs=1e-12)
    frames = motion_frames(p, per_step=5)
    # at every frame time, the animation's last frame at that time (a snap shows as
    # several frames at one time) is the timeline's posture; inside a drive the animation
    # spaces its frames linearly in time while the timeline follows the motors' trapezoid
    # (tested below), so only the drives' ends are compared
    last: dict[float, tuple[np.ndarray, np.ndarray]] = {}
    for theta, locked, caption, t in frames:
        if ": drive" not in caption or t in last:
            last[t] = (theta, locked)
    for t, (theta, locked) in last.items():
        th, lk, _phase, _step = tl.at(t)
        np.testing.assert_allclose(th, theta, atol=1e-12, err_msg=f"t = {t}")
        assert np.array_equal(lk, locked), f"t = {t}"


def test_timeline_steps_end_in_the_plan_states(plans) -> None:  # type: ignore[no-untyped-def]
    p = plans["narrow-gap"]
    tl = Timeline.from_plan(p)
    t = 0.0
    for i, (step, dt) in enumerate(zip(p.steps, p.program.step_time_s, strict=True), start=1):
        t += dt
        th, lk, phase, st = tl.at(t - 1e-9)  # just before the step's last lock completes
        np.testing.assert_allclose(th, step.after.theta_rad, atol=1e-12)
        np.testing.assert_allclose(tl.tension_at(t - 1e-9), step.after.tension_n, atol=1e-12)
        pending = np.flatnonzero(step.after.locked & ~lk)  # the last lock is not done yet
        assert pending.size == 1 and int(pending[0]) in step.lock
        assert np.array_equal(lk | step.after.locked, step.after.locked)
        assert st == i and phase.startswith(f"step {i}/") and ": lock J" in phase
    th0, _, phase0, _ = tl.at(0.0)
    np.testing.assert_allclose(th0, p.scenario.start.theta_rad)
    assert phase0 == "start"


@pytest.mark.parametrize("name", ["narrow-gap", "confined-channel"])
def test_drive_follows_the_bending_motors_time_law(plans, name: str) -> None:  # type: ignore[no-untyped-def]
    """Along a drive the posture moves on the certified straight line with the progress of
    the slowest bending motor's trapezoid: checked against the integral of its speed
    profile v(t) = min(a t, v_max, a (T - t)), taken numerically."""
    p = plans[name]
    tl = Timeline.from_plan(p)
    bend = p.scenario.robot.actuation.bending
    starts = np.cumsum([0.0] + [c.duration_s for c in p.program.commands])
    for c in (c for c in p.program.commands if c.motor == "bending"):
        t0, t1 = starts[c.index], starts[c.index + 1]
        step = p.steps[c.step - 1]
        delta = max(
            abs(c.detail["to_displacement_m"][k] - c.detail["from_displacement_m"][k])
            for k in ("t1", "t2", "t3", "t4")
        )
        angle = delta / bend.drum_radius
        T = t1 - t0
        if angle == 0.0:  # nothing to drive (the snap already put the joints there)
            assert T == 0.0
            np.testing.assert_allclose(step.snapped.theta_rad, step.after.theta_rad, atol=1e-9)
            continue
        grid = np.linspace(0.0, T, 200_001)
        speed = np.minimum(
            np.minimum(bend.accel_rad_s2 * grid, bend.max_speed_rad_s),
            bend.accel_rad_s2 * (T - grid),
        )
        moved = np.concatenate([[0.0], np.cumsum(0.5 * (speed[1:] + speed[:-1]) * np.diff(grid))])
        assert moved[-1] == pytest.approx(angle, rel=1e-6)  # the command's duration fits
        for frac in (0.25, 0.5, 0.75):  # keyframes (24 per drive): exact there
            progress = np.interp(frac * T, grid, moved) / angle
            th, _, phase, _ = tl.at(t0 + frac * T)
            np.testing.assert_allclose(
                th,
                step.snapped.theta_rad + progress * (step.after.theta_rad - step.snapped.theta_rad),
                atol=1e-7,
            )
            assert phase.endswith("drive")
        assert progress_is_slow_at_the_start(tl, t0, T)


def progress_is_slow_at_the_start(tl: Timeline, t0: float, T: float) -> bool:
    """The motors accelerate from rest: the first 10 % of the time covers less than 10 %."""
    a, b, c = (tl.at(t0 + f * T)[0] for f in (0.0, 0.1, 1.0))
    return bool(np.linalg.norm(b - a) < 0.1 * np.linalg.norm(c - a))


def test_time_outside_the_plan_is_refused(plans) -> None:  # type: ignore[no-untyped-def]
    tl = Timeline.from_plan(plans["narrow-gap"])
    for bad in (-1.0, tl.total_time_s + 1.0, float("nan")):
        with pytest.raises(CommandError, match="outside the plan"):
            tl.at(bad)


def test_plan_files_give_the_same_view(plans, plan_folder: Path) -> None:  # type: ignore[no-untyped-def]
    p = plans["narrow-gap"]
    mem = resolve_target(p)
    disk = resolve_target(str(plan_folder))
    also = resolve_target(str(plan_folder / "plan.json"))
    assert disk.kind == mem.kind == also.kind == "plan"
    assert disk.robot.summary() == mem.robot.summary()
    assert disk.robot.actuation == mem.robot.actuation
    assert disk.obstacles == mem.obstacles
    assert disk.link_radius_m == mem.link_radius_m
    np.testing.assert_allclose(disk.timeline.time_s, mem.timeline.time_s, atol=1e-12)
    np.testing.assert_allclose(disk.timeline.theta_rad, mem.timeline.theta_rad, atol=1e-12)
    assert np.array_equal(disk.timeline.locked, mem.timeline.locked)
    assert disk.timeline.phase == mem.timeline.phase
    np.testing.assert_allclose(disk.timeline.tension_n, mem.timeline.tension_n, atol=1e-12)
    assert disk.statics is not None and disk.statics["mu"] == p.statics["mu"]
    np.testing.assert_allclose(also.timeline.theta_rad, disk.timeline.theta_rad)


def test_every_obstacle_type_round_trips(plans) -> None:  # type: ignore[no-untyped-def]
    from rtrkit.planning.collision import Box2D, Box3D, Capsule, Circle, Polygon, Sphere

    obs = [
        Circle((0.01, 0.02), 0.003, "c"),
        Box2D((0.0, 0.05), (0.02, 0.01), 0.3, "b2"),
        Polygon(((0.0, 0.0), (0.01, 0.0), (0.0, 0.01)), "p"),
        Sphere((0.0, 0.01, 0.02), 0.004, "s"),
        Box3D((0.0, 0.0, 0.1), (0.01, 0.02, 0.03), "b3"),
        Capsule((0.0, 0.0, 0.0), (0.01, 0.0, 0.0), 0.002, "cap"),
    ]
    for ob in obs:
        back = obstacle_from_dict(json.loads(json.dumps(ob.describe())))
        assert type(back) is type(ob)
        for f in ("centre_m", "radius_m", "size_m", "vertices_m", "a_m", "b_m", "name"):
            if hasattr(ob, f):
                np.testing.assert_allclose(
                    np.asarray(getattr(back, f)) if f != "name" else 0,
                    np.asarray(getattr(ob, f)) if f != "name" else 0,
                )
        if isinstance(ob, Box2D):
            assert back.angle_rad == pytest.approx(ob.angle_rad, abs=1e-15)
    with pytest.raises(CommandError, match="unknown; valid: circle"):
        obstacle_from_dict({"type": "torus", "name": "x"})
    with pytest.raises(CommandError, match="malformed"):
        obstacle_from_dict({"type": "sphere", "centre_m": [0, 0]})


def test_targets_by_name() -> None:
    assert resolve_target("planar-7").kind == "robot"
    sc = resolve_target("obstacle-avoidance")
    assert sc.kind == "scenario" and sc.obstacles and sc.link_radius_m > 0
    with pytest.raises(CommandError, match=r"built-in scenarios: .*obstacle-avoidance"):
        resolve_target("no-such-thing")


def test_broken_plan_folders_are_named(plan_folder: Path, tmp_path: Path) -> None:
    with pytest.raises(CommandError, match=r"no plan\.json here"):
        load_plan_files(tmp_path)
    bad = tmp_path / "bad"
    bad.mkdir()
    (bad / "plan.json").write_text("{not json", encoding="utf-8")
    with pytest.raises(CommandError, match="not a readable plan"):
        load_plan_files(bad)
    lone = tmp_path / "lone"
    lone.mkdir()
    (lone / "plan.json").write_text((plan_folder / "plan.json").read_text(), encoding="utf-8")
    with pytest.raises(CommandError, match=r"program\.json is missing"):
        load_plan_files(lone)
    data = json.loads((plan_folder / "plan.json").read_text())
    data["feasible"], data["reason"] = False, "no path"
    nope = tmp_path / "nope"
    nope.mkdir()
    (nope / "plan.json").write_text(json.dumps(data), encoding="utf-8")
    with pytest.raises(CommandError, match="infeasible \\(no path\\)"):
        load_plan_files(nope)
