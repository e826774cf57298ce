"""The viewer of a TDR with its own tendons per segment (tendon_sets), with a real viser
server in-process: a distal tension set through its slider's handler draws the routed
statics' posture, bends the proximal segment (the coupling) and says so in the panel; the
routed tendons are drawn through their own holes to their end links."""

from __future__ import annotations

import socket

import numpy as np
import pytest

viser = pytest.importorskip(
    "viser", reason="viser is not installed (the 'viewer' extra): viewer tests SKIPPED"
)

from rtrkit.model.kinematics import link_frames  # noqa: E402
from rtrkit.model.robot import load_robot  # noqa: E402
from rtrkit.model.routed_statics import RoutedProblem, solve_routed  # noqa: E402
from rtrkit.model.routing import Routing  # noqa: E402
from rtrkit.model.state import RobotState  # noqa: E402
from rtrkit.viz.viewer import Viewer, show  # noqa: E402
from rtrkit.viz.viewer.scene import matrix_from_wxyz  # noqa: E402
from rtrkit.viz.viewer.scene_routed import RoutedRobotModel, routed_hole_points  # noqa: E402


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _link_positions(v: Viewer) -> np.ndarray:
    return np.array([v._handles[n].position for n in v.model.link_names()])


@pytest.mark.parametrize(
    ("robot", "distal", "proximal"),
    [("tdr2-planar", "s2.t1", [0]), ("tdr3-spatial", "s3.t1", [0, 1])],
)
def test_distal_tension_draws_the_routed_equilibrium_and_bends_the_proximal_segments(
    robot: str, distal: str, proximal: list[int]
) -> None:
    rb = load_robot(robot)
    rt = Routing.from_robot(rb)
    seg = np.asarray(rb.segment_index)
    with show(robot, port=free_port()) as v:
        # a TDR: no locks, no t1..t4; one tension slider per routed tendon
        assert not any("locked" in k for k in v.gui)
        assert {f"{k} tension" for k in rt.names} <= set(v.gui)
        assert not any(k.startswith("t1 ") for k in v.gui)
        v.gui[f"{distal} tension"].value = 0.5  # server-side assignment fires the callback
        res = v.last_result
        tension = np.zeros(rt.n_tendons)
        tension[rt.index(distal)] = 0.5
        ref = solve_routed(rb, tension_n=tension, mu=rb.mu)  # from the straight start
        assert ref.converged and res.converged and res.stable
        np.testing.assert_allclose(res.theta_rad, ref.theta_rad, atol=1e-9)
        # the coupling: the proximal segments moved although none of their tendons pulls
        for s in proximal:
            assert np.abs(np.degrees(ref.theta_rad[seg == s])).max() > 1.0
        frames = link_frames(rb, ref.theta_rad)
        np.testing.assert_allclose(_link_positions(v), frames[:, :3, 3], atol=1e-6)  # float32
        for i, name in enumerate(v.model.link_names()):
            np.testing.assert_allclose(
                matrix_from_wxyz(v._handles[name].wxyz), frames[i, :3, :3], atol=1e-6
            )
        # the joint sliders show the solved angles and cannot be moved
        for j in range(rb.n_joints):
            sl = v.gui[f"J{j + 1} angle"]
            assert sl.disabled
            assert sl.value == pytest.approx(np.degrees(ref.theta_rad[j]), abs=0.051)
        text = v.gui["status"].content
        assert "residual" in text and "stable" in text and f"{distal} 0.5 N" in text
        bend = np.degrees(ref.theta_rad[(seg == 0) & (np.asarray(rb.axis_names) == "x")].sum())
        want = f"{bend:+.1f}°".replace("-", "−")
        only = f"only segment {rt.segment[rt.index(distal)] + 1}'s tendons pull"
        assert f"**coupling**: segment 1 bent by {want}" in text and only in text
        # paying out flips the tendon's friction sign (docs/model.md#friction, hysteresis)
        v.gui[f"{distal} tension"].value = 0.3
        assert v.last_result.motion_sign[rt.index(distal)] == -1


def test_routed_tendons_run_through_their_own_holes_to_their_end_links() -> None:
    rb = load_robot("tdr2-planar")
    rt = Routing.from_robot(rb)
    theta = np.radians([5.0, -8.0, 12.0, 20.0, -3.0, 7.0, 15.0])
    p = RoutedRobotModel.build(rb).posture(theta, np.zeros(7, bool), tension_n=[0.0, 0.0, 0.7, 0.0])
    assert [t.tendon for t in p.tendons] == list(rt.names)
    frames = link_frames(rb, theta)
    lengths, _ = RoutedProblem.build(rb).path_lengths(theta)  # the statics' own geometry
    for m, tn in enumerate(p.tendons):
        end = int(rt.end_link[m])
        assert tn.points.shape == (end + 1, 3)
        x, y = rt.hole_xy_m[m]
        np.testing.assert_allclose(tn.points[0], [x, y, 0.0], atol=1e-15)
        np.testing.assert_allclose(
            tn.points[-1], (frames[end] @ np.array([x, y, rb.d1, 1.0]))[:3], atol=1e-15
        )
        # the drawn pieces, hole to hole, add up to the path length the statics uses
        pieces = np.linalg.norm(np.diff(tn.points, axis=0), axis=1)
        assert pieces.sum() == pytest.approx(lengths[m], abs=1e-13)
    assert [t.slack for t in p.tendons] == [True, True, False, True]
    assert p.tendons[2].width_m > p.tendons[0].width_m
    with pytest.raises(Exception, match="4 routed tendons"):
        RoutedRobotModel.build(rb).posture(theta, np.zeros(7, bool), tension_n=[1.0, 0.0])
    assert len(routed_hole_points(rb, rt, theta)) == 4


def test_update_on_a_routed_viewer() -> None:
    rb = load_robot("tdr2-planar")
    with show(rb, port=free_port()) as v:
        res = solve_routed(rb, tension_n=[0.4, 0.0, 0.0, 0.2])
        v.update(res)  # a RoutedStaticsResult: its tensions on the routed tendons
        np.testing.assert_allclose(
            _link_positions(v), link_frames(rb, res.theta_rad)[:, :3, 3], atol=1e-6
        )
        assert v._tendon_style["/robot/tendons/s1.t1"][0] != (170, 170, 170)
        with pytest.raises(Exception, match="routed tendons"):  # t1..t4 mean nothing here
            v.update(RobotState(np.zeros(7), np.zeros(7, bool), np.array([0, 1.0, 0, 0])))
        v.update(np.zeros(7))  # joint angles: drawn with slack tendons
        assert v._tendon_style["/robot/tendons/s1.t1"][0] == (170, 170, 170)


def test_a_solve_that_fails_from_the_last_posture_is_reached_along_a_quasi_static_path() -> None:
    """s2.t1 at 2 N, then s1.t2 at 2.5 N: solve_routed from the first equilibrium does not
    converge (the active set of stops cycles); the viewer moves the tensions there in steps,
    and what it draws is an equilibrium at the panel's tensions (checked with the residual)."""
    from rtrkit.model.errors import ConvergenceError

    rb = load_robot("tdr2-planar")
    with show(rb, port=free_port()) as v:
        v.gui["s2.t1 tension"].value = 2.0
        first = v.last_result
        v.gui["s1.t2 tension"].value = 2.5
        target = np.array([0.0, 2.5, 2.0, 0.0])
        with pytest.raises(ConvergenceError):  # what one solve from the last posture does
            solve_routed(rb, tension_n=target, theta_init_rad=first.theta_rad)
        res = v.last_result
        assert res is not first and res.converged
        assert "quasi-static steps" in v.gui["status"].content
        np.testing.assert_array_equal(res.tension_n, target)
        prob = RoutedProblem.build(rb, tension_n=target)
        r, _, _ = prob.evaluate(np.asarray(res.theta_rad), target)
        free = res.free_mask
        assert np.abs(r[free]).max(initial=0.0) <= 1e-12  # the joint balances (N·m)
        for j in res.at_stop:  # each stop pushes back into the joint's range
            side = np.sign(res.theta_rad[j - 1])
            assert abs(res.theta_rad[j - 1]) == pytest.approx(rb.limit_rad[j - 1], abs=1e-15)
            assert side * r[j - 1] <= 1e-12
        np.testing.assert_allclose(
            _link_positions(v), link_frames(rb, res.theta_rad)[:, :3, 3], atol=1e-6
        )
