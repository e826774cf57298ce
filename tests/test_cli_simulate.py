"""``rtr simulate``: a plan folder replayed from the command line, its video and JSON,
bad input. The video runs in a separate process, as a user runs it (MuJoCo picks its GL
back end when first imported; the command defaults it to osmesa)."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from rtrkit.cli import run
from rtrkit.export.sim import offscreen_gl_problem

#: MuJoCo aborts the process when it cannot render; the video tests skip, saying why.
needs_render = pytest.mark.skipif(
    offscreen_gl_problem() is not None,
    reason=f"VIDEO TESTS SKIPPED: {offscreen_gl_problem()}",
)

pytest.importorskip("mujoco")


@pytest.fixture(scope="module")
def plan_folder(tmp_path_factory):
    out = tmp_path_factory.mktemp("plan") / "narrow-gap"
    args = ["plan", "narrow-gap", "--out", str(out), "--no-animation", "--no-statics"]
    assert run(args) == 0
    return out


def _rtr(*args: str, timeout: float = 240) -> subprocess.CompletedProcess[str]:
    env = {k: v for k, v in os.environ.items() if k != "MUJOCO_GL"}
    # numba would compile its kernels afresh in the new process (seconds, not under test)
    env["NUMBA_DISABLE_JIT"] = "1"
    proc = subprocess.Popen(
        [sys.executable, "-c", "from rtrkit.cli import main; main()", *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
    )
    try:
        out, err = proc.communicate(timeout=timeout)
    finally:
        if proc.poll() is None:  # stop it by its pid, also when the test fails
            proc.kill()
            proc.wait()
    return subprocess.CompletedProcess(proc.args, proc.returncode, out, err)


@needs_render
def test_simulate_gif_and_json(plan_folder, tmp_path):
    """The command as a user runs it (its own process, MUJOCO_GL unset)."""
    import imageio.v2 as imageio

    video = tmp_path / "replay.gif"
    res = _rtr("simulate", str(plan_folder), "--video", str(video), "--fps", "2", "--json")
    assert res.returncode == 0, res.stderr
    assert "Traceback" not in res.stderr  # the renderer is closed explicitly
    data = json.loads(res.stdout)
    assert data["video"] == str(video)
    assert {"realtime_ratio", "max_lock_drift_deg", "dynamic_collision_steps", "steps"} <= set(data)
    step = data["steps"][0]
    assert {
        "max_deviation_deg",
        "peak_speed_deg_s",
        "overshoot_deg",
        "snap_settling_time_s",
        "min_clearance_m",
        "quasi_static_min_clearance_m",
        "dynamic_collision",
    } <= set(step)
    _check_frames(imageio.mimread(video))


def _check_frames(frames) -> None:
    assert len(frames) >= 10
    assert frames[0].shape[:2] == (360, 480)
    # the robot is drawn: frames are not blank, and they change as it moves
    assert frames[0].std() > 5 and abs(frames[-1].astype(float) - frames[0]).mean() > 0.1


@needs_render
def test_write_mp4(plan_folder, tmp_path):
    from rtrkit.planning.plan_file import load_plan
    from rtrkit.sim.replay import replay
    from rtrkit.sim.video import write_video

    pytest.importorskip("imageio_ffmpeg")
    res = replay(load_plan(plan_folder))
    out = write_video(res, tmp_path / "replay.mp4", fps=2)
    import imageio_ffmpeg

    reader = imageio_ffmpeg.read_frames(str(out))
    meta = next(reader)
    w, h = meta["size"]
    frames = [np.frombuffer(f, dtype=np.uint8).reshape(h, w, 3) for f in reader]
    _check_frames(frames)


def test_simulate_table_in_process(plan_folder, capsys):
    assert run(["simulate", str(plan_folder)]) == 0
    out = capsys.readouterr().out
    assert "narrow-gap on planar-7 in MuJoCo" in out and "real time" in out


def test_video_without_a_renderer_is_one_line(plan_folder, tmp_path, capsys, monkeypatch):
    """Where MuJoCo cannot render, --video is refused with the missing package named (exit 2),
    not a process abort."""
    monkeypatch.setenv("MUJOCO_GL", "osmesa")
    monkeypatch.setattr("ctypes.util.find_library", lambda name: None)
    assert run(["simulate", str(plan_folder), "--video", str(tmp_path / "v.gif")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "libosmesa6" in err[0], err
    assert not (tmp_path / "v.gif").exists()


def test_simulate_bad_input(plan_folder, tmp_path, capsys):
    assert run(["simulate", str(tmp_path)]) == 2  # a folder without plan.json
    assert "plan.json" in capsys.readouterr().err
    assert run(["simulate", str(plan_folder), "--video", str(tmp_path / "x.avi")]) == 2
    assert ".gif or .mp4" in capsys.readouterr().err
    assert run(["simulate", str(plan_folder), "--slow", "0.5"]) == 2
    assert "bend_slowdown" in capsys.readouterr().err
    assert run(["simulate", "no-such-scenario"]) == 2
    bad = tmp_path / "broken"
    bad.mkdir()
    (bad / "plan.json").write_text("{not json")
    (bad / "scenario.yaml").write_text((plan_folder / "scenario.yaml").read_text())
    assert run(["simulate", str(bad)]) == 2
    assert "cannot read the plan" in capsys.readouterr().err
