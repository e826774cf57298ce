"""Bad streams stop ``rtr capture`` with one line, exit 2, naming the experiment and the
frame, and nothing that looks complete is left: no ``--out`` folder, no partial folder,
the ``--record`` file only under its ``.partial`` name.

Each case streams a real OpenIGTLink stream from the simulated bench, with one fault,
into ``rtr capture`` run in-process (``--yes``: no person; one experiment, every joint
locked straight, so that the pack does nothing but home).
"""

from __future__ import annotations

import csv
import re
from pathlib import Path

import pytest
import yaml

from rtrkit.analysis.calibration.measurements import ConditionSpec
from rtrkit.cli import run as cli
from rtrkit.model.robot import Robot
from rtrkit.pack.tracker.bench import BenchFaults
from test_capture import FAST, paper_layout, start_bench

pytest.importorskip("pyigtl")

LOCKED = ConditionSpec(id="straight", locked={j: 0.0 for j in range(1, 8)})


def _experiments(tmp: Path, rb: Robot) -> Path:
    doc = {"robot": rb.name, "tracker": paper_layout(rb), "experiments": [LOCKED.model_dump()]}
    path = tmp / "capture.yaml"
    path.write_text(yaml.safe_dump(doc, sort_keys=False), encoding="utf-8")
    return path


#: faults at frame 30-40 of the stream (100 Hz): a recording of 200 frames is still going
#: then, however long the pack's homing and the settling took (the frame counts from the
#: connection, not from the recording)
LONG = ("--frames", "200")

CASES = {
    # the bench streams mm; the command is told m: every value 1000x too large
    "mm-as-m": (BenchFaults(), ("--tracker-units", "m"), r"1000× too large: the stream is in mm"),
    "swapped": (
        BenchFaults(swap=("L2", "L5")),
        (),
        r"L2 \(link 2\) is .* mm from the base, beyond link 2's reach of .* mm: swapped",
    ),
    "missing-link": (
        BenchFaults(never_send=("L4",)),
        (),
        r"the stream never carried L4 \(link 4\) .* a link missing from the tracker's set-up",
    ),
    "stops": (
        BenchFaults(stop_at=40),
        LONG,
        r"the tracker stream stopped \(no frame for 0.5 s\)",
    ),
    "out-of-order": (BenchFaults(back_at=30), LONG, r"timestamps out of order"),
    "dropout": (
        BenchFaults(drop=("L3", 30, 100000)),
        LONG,
        r"tracker dropout: L3 \(link 3\) missing",
    ),
}


@pytest.mark.parametrize("case", list(CASES))
def test_bad_stream_one_line_exit_2_nothing_complete(
    case: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    faults, extra, pattern = CASES[case]
    rb = Robot.load("paper-prototype")
    exp = _experiments(tmp_path, rb)
    out, rec = tmp_path / "m", tmp_path / "run.mcap"
    sim, bench = start_bench(rb, paper_layout(rb), faults)
    try:
        code = cli(
            [
                "capture",
                str(exp),
                "--port",
                sim.device,
                "--tracker",
                bench.url,
                "--out",
                str(out),
                "--record",
                str(rec),
                "--yes",
                "--dropout",
                "0.5",
                *FAST,
                *extra,
            ]
        )
    finally:
        bench.stop()
        sim.stop()
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2
    assert len(err) == 1, err
    assert "experiment straight, frame " in err[0]
    assert re.search(pattern, err[0]), err[0]
    assert not out.exists() and not rec.exists()
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == [".run.mcap.partial"]


def test_calibrate_on_a_folder_in_mm_says_mm(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """A measurement folder whose CSVs hold millimetres (a tracker's export) where metres
    belong: rtr calibrate names the unit, not a fit that did not converge."""
    folder = tmp_path / "m"
    assert cli(["measure-synth", "paper-prototype", "--frames", "3", "--out", str(folder)]) == 0
    for p in folder.glob("*.csv"):
        rows = list(csv.reader(p.open()))
        rows[1:] = [r[:3] + [str(float(v) * 1000) for v in r[3:]] for r in rows[1:]]
        with p.open("w", newline="") as fh:
            csv.writer(fh).writerows(rows)
    capsys.readouterr()
    assert cli(["calibrate", str(folder), "--no-plot"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "did you mean" in err[0] and " mm" in err[0], err
    assert "did not converge" not in err[0]


def test_ndi_dummy_tools_never_seen_stop_the_capture(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """``--tracker ndi:dummy``: scikit-surgerynditracker's offline mode reports every
    ROM's tool and never a pose; the capture names the first tool it never saw."""
    pytest.importorskip("sksurgerynditracker")
    from rtrkit.pack.sim import PackSimulator

    rb = Robot.load("paper-prototype")
    tools = {f"T{k}": {"link": k} for k in range(rb.n_joints + 1)}
    doc = {"robot": rb.name, "tracker": {"tools": tools}, "experiments": [LOCKED.model_dump()]}
    exp = tmp_path / "capture.yaml"
    exp.write_text(yaml.safe_dump(doc, sort_keys=False), encoding="utf-8")
    roms = []
    for name in tools:
        (tmp_path / f"{name}.rom").write_bytes(b"\0")
        roms += ["--rom", f"{name}={tmp_path / f'{name}.rom'}"]
    sim = PackSimulator(rb, speed=50.0).start()
    try:
        code = cli(
            [
                "capture",
                str(exp),
                "--port",
                sim.device,
                "--tracker",
                "ndi:dummy",
                "--out",
                str(tmp_path / "m"),
                "--yes",
                *roms,
            ]
        )
    finally:
        sim.stop()
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1, err
    assert re.search(
        r"experiment straight, frame 9: the stream never showed \(reported, never seen\) T0 "
        r"\(link 0\) in 10 frames",
        err[0],
    ), err[0]
    assert not (tmp_path / "m").exists()


def test_quality_beyond_the_limit_is_a_dropout(tmp_path: Path) -> None:
    """A recording replayed (``file:`` source) whose tool quality rises past
    ``--max-quality`` in its third frame: a dropout of that tool, named with its figure."""
    import numpy as np

    from rtrkit.cli.capture import CaptureError, CaptureOptions, _Stream
    from rtrkit.pack.tracker import TrackerFrame, open_tracker
    from rtrkit.pack.tracker.files import write_frames
    from rtrkit.pack.tracker.layout import TrackerLayout

    layout = TrackerLayout.model_validate({"tools": {"Base": {"link": 0}}})
    frames = [
        TrackerFrame(1.0 + 0.01 * i, i, {}, {"Base": np.eye(4)}, {"Base": q})
        for i, q in enumerate((0.2, 0.4, 1.7))
    ]
    write_frames(tmp_path / "rec.csv", frames, units="mm")
    stream = _Stream(
        open_tracker(f"file:{tmp_path / 'rec.csv'}", units="mm"),
        layout,
        CaptureOptions(max_quality=1.0),
        None,
    )
    assert stream.next("e1", 0, required=True) is not None
    assert stream.next("e1", 1, required=True) is not None
    with pytest.raises(
        CaptureError,
        match=r"experiment e1, frame 2: tracker dropout: Base "
        r"\(link 0\) at quality 1.7, beyond --max-quality 1 during the recording",
    ):
        stream.next("e1", 2, required=True)


def test_capture_from_a_recording_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """``--tracker file:REC.csv --tracker-units mm``: a recording of the straight robot
    (markers placed by the model's frames at θ = 0, in mm, a tracker 1.1 m away) replayed
    through the command; the folder it writes holds the straight posture."""
    import numpy as np

    from rtrkit.analysis.calibration import estimate, load_measurements
    from rtrkit.model.kinematics import link_frames
    from rtrkit.pack.sim import PackSimulator
    from rtrkit.pack.tracker import TrackerFrame
    from rtrkit.pack.tracker.files import write_frames
    from test_capture import tracker_pose

    rb = Robot.load("paper-prototype")
    layout = paper_layout(rb, tool_on_tip=False)
    frames0 = link_frames(rb, np.zeros(rb.n_joints))
    t_tb = tracker_pose()
    pts = {
        name: (t_tb @ frames0[p["link"]] @ np.append(p["offset_m"], 1.0))[:3]
        for name, p in layout["points"].items()
    }
    rec = [TrackerFrame(5.0 + 0.01 * i, i, pts, {}, {}) for i in range(60)]
    write_frames(tmp_path / "rec.csv", rec, units="mm")
    exp = _experiments(tmp_path, rb)
    doc = yaml.safe_load(exp.read_text())
    doc["tracker"] = layout  # markers only: the recording carries no tool
    exp.write_text(yaml.safe_dump(doc, sort_keys=False), encoding="utf-8")
    sim = PackSimulator(rb, speed=50.0).start()
    try:
        code = cli(
            [
                "capture",
                str(exp),
                "--port",
                sim.device,
                "--tracker",
                f"file:{tmp_path / 'rec.csv'}",
                "--tracker-units",
                "mm",
                "--out",
                str(tmp_path / "m"),
                "--yes",
                *FAST,
            ]
        )
    finally:
        sim.stop()
    assert code == 0, capsys.readouterr().err
    est = estimate(load_measurements(tmp_path / "m"))
    # exact positions (no noise; 9 significant digits in the CSVs): straight to 1e-4°
    np.testing.assert_allclose(np.degrees(est.angles["straight"].mean_rad), 0.0, atol=1e-4)
    assert est.angles["straight"].n_frames == 20
