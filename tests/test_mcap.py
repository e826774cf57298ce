"""``rtr run --record run.mcap``: a plan run on the simulated pack (through its pty) is
written as MCAP with ROS 2 types; the file is read back with rosbags (an independent
reader of the format) and every message is checked against the journal (read here with
SQLite directly) and the plan: one /rosout line, one /joint_states and one /tf per
confirmed operation, in order, at the operation's confirmation time; joint states the
plan's posture at the end of the operation's step, efforts the pack's lock states; each
/tf transform a rotation by the joint's angle about its axis and a translation of one
link length (closed forms of the model's frames, docs/model.md#frames).
"""

from __future__ import annotations

import json
import sqlite3
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from pack_plans import plan_start, write_plan
from rtrkit.cli import run as cli

pytest.importorskip("mcap_ros2")
pytest.importorskip("rosbags")


def test_run_record_matches_the_journal(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from rosbags.highlevel import AnyReader

    folder = write_plan("narrow-gap", tmp_path / "plan")
    rb, _start, plan = plan_start(folder)
    journal, rec = tmp_path / "j.sqlite", tmp_path / "run.mcap"
    code = cli(
        [
            "run",
            str(folder),
            "--sim",
            "--speed",
            "50",
            "--journal",
            str(journal),
            "--accept-unverified",
            "--record",
            str(rec),
            "--json",
        ]
    )
    out = json.loads(capsys.readouterr().out)
    assert code == 0 and out["completed"] is True
    db = sqlite3.connect(journal)
    job = db.execute("SELECT job FROM sessions ORDER BY id DESC LIMIT 1").fetchone()[0]
    ops = db.execute(
        "SELECT op, verb, step, label, confirmed, state FROM ops WHERE job = ? ORDER BY op",
        (job,),
    ).fetchall()
    db.close()
    assert len(ops) == out["ops_total"] > 5
    msgs: dict[str, list[tuple[int, Any]]] = {}
    with AnyReader([rec]) as reader:
        for conn, t_ns, data in reader.messages():
            msgs.setdefault(conn.topic, []).append((t_ns, reader.deserialize(data, conn.msgtype)))
    assert set(msgs) == {"/rosout", "/joint_states", "/tf"}
    assert all(len(v) == len(ops) for v in msgs.values())
    steps = {0: plan["scenario"]["start"]["theta_deg"]}
    steps.update({i: s["theta_deg"] for i, s in enumerate(plan["steps"], start=1)})
    n = rb.n_joints
    pitch = rb.pitch_m
    for k, (op, verb, step, label, confirmed, state) in enumerate(ops):
        t_ns = round(confirmed * 1e9)
        (t_log, log), (t_js, js), (t_tf, tf) = (
            msgs[x][k] for x in ("/rosout", "/joint_states", "/tf")
        )
        assert t_log == t_js == t_tf == t_ns
        assert log.msg.startswith(f"op {op} {verb}: {label} (step {step}, job {job}")
        assert log.level == 20 and log.name == "rtr.pack"
        assert list(js.name) == [f"joint{i}" for i in range(1, n + 1)]
        np.testing.assert_allclose(js.position, np.radians(steps[step]), atol=1e-12)
        locks = json.loads(state)["locks"]
        assert list(js.effort) == [1.0 if c == "L" else 0.0 for c in locks]
        assert [t.child_frame_id for t in tf.transforms] == [f"link{i}" for i in range(1, n + 1)]
        for j, t in enumerate(tf.transforms):
            assert t.header.frame_id == ("base" if j == 0 else f"link{j}")
            tr, q = t.transform.translation, t.transform.rotation
            length = np.linalg.norm([tr.x, tr.y, tr.z])
            # joint 1 sits d3 above the base; every later joint one pitch above the last
            assert length == pytest.approx(rb.d3 if j == 0 else pitch, abs=1e-12)
            angle = Rotation.from_quat([q.x, q.y, q.z, q.w]).magnitude()
            assert angle == pytest.approx(abs(np.radians(steps[step][j])), abs=1e-9)
    # the last operation leaves every joint locked, as the run reports
    assert list(msgs["/joint_states"][-1][1].effort) == [1.0] * n
