"""The swing shown where the motion is shown (issue 22, part 5): the replayed motion.

:func:`rtrkit.sim.motion.motion_series` keeps the samples of a MuJoCo replay that linear
interpolation needs; ``motion.json`` beside a plan carries it to ``rtr view`` (the viewer
draws the replayed posture, not the planner's jump to equilibrium), to the plan's
animation.gif (frames of the replay, the snaps in slow motion) and ``rtr simulate
--video`` slows down at the snaps (:func:`rtrkit.sim.video.frame_times`). Checked against
the replay's own trajectory (every recorded sample, not the kept ones), the replay's own
snap figures, and the timeline of the planner's motion model (which the swing must differ
from while a joint snaps).
"""

from __future__ import annotations

import math
import socket
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("mujoco", reason="the sim extra (mujoco) is not installed")

from rtrkit.model.kinematics import link_frames
from rtrkit.planning.planner import plan
from rtrkit.sim.motion import MotionSeries, load_motion, motion_series, write_motion
from rtrkit.sim.replay import replay
from rtrkit.sim.video import frame_times


@pytest.fixture(scope="module")
def replayed():  # type: ignore[no-untyped-def]
    """narrow-gap (3 steps, joints snapping in each) planned and replayed at the defaults."""
    p = plan("narrow-gap", statics=False)
    return p, replay(p)


def test_the_series_follows_every_sample_of_the_replay(replayed, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    _, res = replayed
    series = motion_series(res)
    tr = res.trajectory
    raw = np.asarray(tr.theta_rad)
    assert series.time_s.size < raw.shape[0] / 10  # compact (about 1 in 30 here)
    # between two kept samples no joint travels more than max_step_deg (plus one MuJoCo
    # step's motion), so the interpolation is within that of every recorded sample
    one_step = float(np.abs(np.diff(raw, axis=0)).max())
    interp = np.stack([series.at(float(t))[0] for t in tr.time_s - tr.time_s[0]])
    err = float(np.abs(interp - raw).max())
    assert err <= math.radians(series.max_step_deg) + one_step, math.degrees(err)
    # the snaps are in it: each snap's overshoot past its rest angle, as the replay reports
    # it, within the same bound
    kinds = np.asarray(series.kind)
    for st in res.steps:
        # the step's samples before its drive: where the replay measures its snaps
        window = (series.step == st["step"]) & ~np.isin(kinds, ["bend", "lock", "locked", "hold"])
        for snap in st["snaps"]:
            j = snap["joint"] - 1
            sign = 1.0 if snap["snap_deg"] >= 0 else -1.0
            seg = np.degrees(series.theta_rad[window, j]) - snap["rest_deg"]
            peak = float(np.max(sign * seg))
            if snap["overshoot_deg"] > 1.0:
                assert peak == pytest.approx(
                    snap["overshoot_deg"], abs=series.max_step_deg + math.degrees(one_step)
                )
    # the file round trip keeps it (rounded to 1e-5° and 1e-6 s)
    back = load_motion(write_motion(series, tmp_path / "motion.json"))
    assert isinstance(back, MotionSeries)
    np.testing.assert_allclose(back.theta_rad, series.theta_rad, atol=math.radians(1e-5))
    np.testing.assert_allclose(back.time_s, series.time_s, atol=1e-6)
    assert back.kind == series.kind and np.array_equal(back.locked, series.locked)


def _biggest_swing(p, series: MotionSeries) -> float:  # type: ignore[no-untyped-def]
    """The sample time where the replayed posture is farthest from the planner's model."""
    from rtrkit.viz.viewer.timeline import Timeline

    tl = Timeline.from_plan(p)
    inside = series.time_s <= tl.total_time_s
    dev = [
        float(np.abs(series.theta_rad[i] - tl.at(float(series.time_s[i]))[0]).max())
        for i in np.flatnonzero(inside)
    ]
    return float(series.time_s[np.flatnonzero(inside)[int(np.argmax(dev))]])


def test_the_viewer_draws_the_replayed_posture(replayed, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    pytest.importorskip("viser", reason="viser is not installed (the 'viewer' extra)")
    from rtrkit.cli.plan import write_outputs
    from rtrkit.viz.viewer import show
    from rtrkit.viz.viewer.scene import wxyz_from_matrix

    p, res = replayed
    series = motion_series(res)
    folder = tmp_path / "plan"
    write_outputs(p, folder, animation=False, progress=False, motion=series)
    t = _biggest_swing(p, series)
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = int(s.getsockname()[1])
    with show(folder, port=port) as v:
        assert v.target.motion is not None
        v.show_time(t)
        names = v.model.link_names()
        drawn = np.array([v._handles[n].position for n in names])
        drawn_q = np.array([v._handles[n].wxyz for n in names])
        want = link_frames(v.robot, series.at(t)[0])
        model = link_frames(v.robot, v.target.timeline.at(t)[0])
        np.testing.assert_allclose(drawn, want[:, :3, 3], atol=1e-6)
        # orientations as quaternions (q and -q are the same rotation)
        want_q = wxyz_from_matrix(want[:, :3, :3])
        sign = np.sign(np.sum(drawn_q * want_q, axis=1))[:, None]
        np.testing.assert_allclose(drawn_q, sign * want_q, atol=1e-6)
        # not the planner's jump: some link turned by more than a degree against it
        turn = np.einsum("kij,kij->k", want[:, :3, :3], model[:, :3, :3])  # 1 + 2 cos(angle)
        assert float(np.degrees(np.arccos(np.clip((turn - 1) / 2, -1, 1))).max()) > 1.0
        assert "MuJoCo replay" in v.gui["phase"].content
        assert "the snaps swing" in v.gui["status"].content


def test_the_animation_plays_the_replay_with_the_snaps_slowed(replayed, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    from PIL import Image

    from rtrkit.viz.animation import REPLAY_FRAME_DEG, motion_frames, write_animation

    p, res = replayed
    series = motion_series(res)
    frames = motion_frames(p, motion=series)
    assert all("MuJoCo replay" in f[2] for f in frames)
    assert any("slow motion" in f[2] for f in frames)  # the snaps
    # no joint moves more than the frame step between frames, except where one recorded
    # sample already moves more (none here) and at lock changes
    th = np.stack([f[0] for f in frames])
    assert float(np.degrees(np.abs(np.diff(th, axis=0)).max())) <= 2 * REPLAY_FRAME_DEG
    out = write_animation(p, tmp_path / "a.gif", motion=series)
    with Image.open(out) as gif:
        assert gif.n_frames == len(frames)


def test_the_video_slows_down_at_the_snaps(replayed) -> None:  # type: ignore[no-untyped-def]
    _, res = replayed
    tr = res.trajectory

    def worst_gap_deg(times: np.ndarray) -> float:
        th = np.stack([np.interp(times, tr.time_s, tr.theta_rad[:, j]) for j in range(7)], 1)
        travel = np.concatenate([[0.0], np.cumsum(np.abs(np.diff(tr.theta_rad, axis=0)).max(1))])
        at = np.interp(times, tr.time_s, travel)
        assert th.shape[0] == times.size
        return float(np.degrees(np.diff(at).max()))

    plain, slow0 = frame_times(res, slow_motion_deg=0.0)
    times, slow = frame_times(res, slow_motion_deg=3.0)
    assert not slow0.any() and slow.any()
    assert worst_gap_deg(plain) > 10.0  # at 20 frames a second a snap jumps
    assert worst_gap_deg(times) <= 3.0 + 1e-6 + float(
        np.degrees(np.abs(np.diff(tr.theta_rad, axis=0)).max())
    )
    assert set(np.round(plain, 9)) <= set(np.round(times, 9))  # the real-time frames stay
