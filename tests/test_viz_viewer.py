"""The viewer's server side (rtrkit.viz.viewer) with a real viser server, no browser:
GUI events run the statics and move the scene nodes to the solved posture."""

from __future__ import annotations

import socket
import time

import numpy as np
import pytest

viser = pytest.importorskip(
    "viser", reason="viser is not installed (the 'viewer' extra): viewer tests SKIPPED"
)

from rtrkit.cli import run  # noqa: E402
from rtrkit.model import statics  # noqa: E402
from rtrkit.model.kinematics import link_frames  # noqa: E402
from rtrkit.model.state import RobotState  # noqa: E402
from rtrkit.viz.viewer import Viewer, is_loopback, show  # noqa: E402
from rtrkit.viz.viewer.scene import matrix_from_wxyz  # noqa: E402


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@pytest.fixture
def viewer():  # type: ignore[no-untyped-def]
    v = show("obstacle-avoidance", port=free_port())
    try:
        yield v
    finally:
        v.close()


def _link_positions(v: Viewer) -> np.ndarray:
    return np.array([v._handles[n].position for n in v.model.link_names()])


def test_gui_change_solves_the_statics_and_moves_the_links(viewer: Viewer) -> None:
    rb = viewer.robot
    start = _link_positions(viewer)
    viewer.gui["J3 locked"].value = False  # server-side assignment fires the callback
    viewer.gui["t2 tension"].value = 1.2
    res = viewer.last_result
    locked = viewer.target.start.locked.copy()
    locked[2] = False
    ref = statics.solve(
        rb,
        locked,
        viewer.target.start.theta_rad,
        tension_n=[0.0, 1.2, 0.0, 0.0],
        motion_sign=[1, 1, 1, 1],
        mu=rb.mu,
    )
    np.testing.assert_allclose(res.theta_rad, ref.theta_rad, atol=1e-9)
    assert abs(np.degrees(res.theta_rad[2] - viewer.target.start.theta_rad[2])) > 1.0
    frames = link_frames(rb, ref.theta_rad)
    moved = _link_positions(viewer)
    np.testing.assert_allclose(moved, frames[:, :3, 3], atol=1e-6)  # float32 on the wire
    for i, name in enumerate(viewer.model.link_names()):
        np.testing.assert_allclose(
            matrix_from_wxyz(viewer._handles[name].wxyz), frames[i, :3, :3], atol=1e-6
        )
    assert np.abs(moved - start).max() > 1e-3
    # the free joint's slider shows the solved angle; the panel the residual and stability
    assert viewer.gui["J3 angle"].value == pytest.approx(np.degrees(res.theta_rad[2]), abs=0.05)
    assert viewer.gui["J3 angle"].disabled
    assert "residual" in viewer.gui["status"].content
    assert "stable" in viewer.gui["status"].content
    # a joint locks where it is
    viewer.gui["J3 locked"].value = True
    np.testing.assert_allclose(viewer.last_result.theta_rad, res.theta_rad, atol=1e-12)


def test_displacement_control_and_hysteresis_sign(viewer: Viewer) -> None:
    viewer.gui["J3 locked"].value = False  # no tension: J3 snaps to its rest angle 0
    viewer.gui["t2 tension"].value = 0.8
    held = viewer.last_result.theta_rad.copy()
    viewer.gui["t2 control"].value = "displacement"  # the motor holds where it is
    np.testing.assert_allclose(viewer.last_result.theta_rad, held, atol=1e-9)
    assert viewer.last_result.tension_n[1] == pytest.approx(0.8, rel=1e-6)
    pull0 = viewer.gui["t2 pull"].value
    viewer.gui["t2 pull"].value = pull0 + 1.0
    res = viewer.last_result
    assert "t2" in res.controlled
    assert res.displacement_m[1] == pytest.approx((pull0 + 1.0) * 1e-3, abs=1e-12)
    assert res.theta_rad[2] > held[2] + 0.01  # t2 pulled bends an x-joint positive
    viewer.gui["t2 pull"].value = pull0 + 0.5  # paying out flips the friction sign
    assert viewer.last_result.motion_sign[1] == -1


def test_update_redraws_a_state_from_python(viewer: Viewer) -> None:
    rb = viewer.robot
    theta = np.radians(np.linspace(-20, 20, rb.n_joints))
    viewer.update(RobotState(theta, np.zeros(rb.n_joints, bool), np.array([0, 1.0, 0, 0])))
    frames = link_frames(rb, theta)
    np.testing.assert_allclose(_link_positions(viewer), frames[:, :3, 3], atol=1e-6)
    assert all(
        tuple(viewer._handles[n].color) == (240, 240, 240) for n in viewer.model.joint_names()
    )
    viewer.update(np.zeros(rb.n_joints))
    np.testing.assert_allclose(
        _link_positions(viewer)[-1], [0, 0, rb.d3 + (rb.n_joints - 1) * rb.pitch_m], atol=1e-6
    )
    with pytest.raises(Exception, match="joint angles"):
        viewer.update(np.zeros(3))


def test_node_names_and_status(viewer: Viewer) -> None:
    names = viewer.node_names()
    assert set(viewer.scene.node_names()) <= set(names)
    assert "/obstacles/bar" in names and "/robot/tendons/t4" in names
    st = viewer.status()
    assert st["clients"] == 0 and st["url"] == viewer.url and st["kind"] == "scenario"


def test_taken_port_moves_on_and_says_so() -> None:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        port = s.getsockname()[1]
        with Viewer("planar-7", port=port) as v:
            assert v.port != port and v.url.endswith(f":{v.port}")


def test_plan_viewer_timeline(tmp_path) -> None:  # type: ignore[no-untyped-def]
    from rtrkit.planning.planner import plan

    p = plan("narrow-gap", statics=True)
    with show(p, port=free_port()) as v:
        tl = v.target.timeline
        v.gui["time"].value = round(tl.total_time_s, 2) + 0.01  # the slider end: clamped
        np.testing.assert_allclose(
            _link_positions(v),
            link_frames(p.scenario.robot, p.final_state.theta_rad)[:, :3, 3],
            atol=1e-6,
        )
        assert "done" in v.gui["phase"].content
        assert any(n.startswith("/plan/predicted/") for n in v.node_names())
        assert "/plan/tip_path" in v.node_names()


def test_joints_on_their_stops_turn_amber() -> None:
    from rtrkit.viz.viewer.scene import FREE_RGB, STOP_RGB

    with Viewer("planar-7", port=free_port()) as v:
        v.gui["t2 tension"].value = v.tension_max_n  # far beyond what the limits allow
        res = v.last_result
        assert res.at_stop, "expected joints resting on their stops"
        for j, name in enumerate(v.model.joint_names(), start=1):
            want = STOP_RGB if j in res.at_stop else FREE_RGB
            assert tuple(v._handles[name].color) == want
        assert "at stop: J" in v.gui["status"].content
        np.testing.assert_allclose(
            np.abs(res.theta_rad[np.asarray(res.at_stop) - 1]),
            v.robot.limit_rad[np.asarray(res.at_stop) - 1],
        )


def test_play_advances_the_pack_clock() -> None:
    from rtrkit.planning.planner import plan

    with show(plan("confined-channel", statics=False), port=free_port()) as v:
        assert "statics ghost" not in v.gui  # no re-simulation: no ghost
        v.gui["speed"].value = 2.0  # 0.6 s of play: about 1.2 s of the 4.35 s plan
        v.toggle_play()
        time.sleep(0.6)
        # a loaded machine may not have drawn a frame yet: wait (30 s at most) until the
        # clock has passed 0.5 s of the plan, the play thread's real time x the speed
        deadline = time.monotonic() + 30.0
        while v._time <= 0.5 and time.monotonic() < deadline:
            time.sleep(0.05)
        v.toggle_play()  # pause
        t_paused = v._time
        assert 0.5 < t_paused <= v.target.timeline.total_time_s
        time.sleep(0.3)
        assert v._time == t_paused
        assert v.gui["time"].value == pytest.approx(t_paused, abs=0.01)


def test_tdr_segments_lock_together() -> None:
    from rtrkit.model.robot import load_robot

    with show(load_robot("planar-7").as_tdr([3, 4]), port=free_port()) as v:
        v.gui["t2 tension"].value = 1.0
        v.gui["J2 locked"].value = True  # locks joints 1-3, the first segment
        assert [v.gui[f"J{j} locked"].value for j in range(1, 8)] == [True] * 3 + [False] * 4
        v.gui["J1 angle"].value = 10.0
        res = v.last_result
        np.testing.assert_allclose(np.degrees(res.theta_rad[:3]), 10.0, atol=1e-9)
        np.testing.assert_allclose(res.theta_rad[3:], res.theta_rad[3], atol=1e-9)


def test_loopback_detection() -> None:
    assert is_loopback("127.0.0.1") and is_loopback("::1") and is_loopback("localhost")
    assert not is_loopback("0.0.0.0") and not is_loopback("192.168.1.2")


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["no-such-robot"], "not a robot, scenario or plan"),
        (["planar-7", "--compare", "tdr:3"], "add up to 7 joints"),
        (["planar-7", "--port", "70000"], "valid range is 0..65535"),
        (["planar-7", "--host", "256.1.1.1"], "--host '256.1.1.1' is not a known address"),
        (["planar-7", "--host", "192.0.2.1"], "--host 192.0.2.1: cannot listen there"),
        (["planar-7", "--step", "-1mm"], "must be > 0"),
    ],
)
def test_cli_bad_input_exits_2(args: list[str], message: str, capsys) -> None:  # type: ignore[no-untyped-def]
    assert run(["view", *args]) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err


@pytest.mark.parametrize(
    ("robot", "step_m", "compare"),
    [("planar-6", 0.002, ["tdr:3,3"]), ("spatial-7", 0.008, [])],  # a spatial TDR samples: slow
)
def test_workspace_nodes_hold_the_workspace_cells(
    robot: str, step_m: float, compare: list[str]
) -> None:
    from rtrkit.analysis.workspace import parse_compare, workspace
    from rtrkit.model.robot import load_robot
    from rtrkit.viz.viewer.scene import boundary_cells

    rb = load_robot(robot)
    with show(rb, port=free_port(), workspace=True, compare=compare, workspace_step_m=step_m) as v:
        cases = [("rtr", rb)] + [
            (c.replace(":", "_").replace(",", "_"), parse_compare(rb, c)) for c in compare
        ]
        for name, r in cases:
            res = workspace(r, step_m)
            h = v._handles[f"/workspace/{name}"]
            if rb.is_planar:  # two triangles per occupied cell
                assert len(h.faces) == 2 * res.cells.cells
            else:  # one point per cell of the shell
                assert len(h.points) == int(boundary_cells(res.cells.occupied).sum())
            assert f"{res.cells.cells} cells" in v.gui_text()
