"""Bad measurement folders: each kind of error is one line naming the file, the row and the
field, through the command line (exit status 2, no traceback)."""

from __future__ import annotations

import pytest

from rtrkit import Robot
from rtrkit.analysis.calibration import synthesize
from rtrkit.cli import run

PROTO = Robot.load("paper-prototype")
CSV = "free-t2-0.98.csv"


@pytest.fixture(scope="module")
def good(tmp_path_factory):
    folder = tmp_path_factory.mktemp("good")
    synthesize(PROTO, folder, noise_mm=0.25, frames=2, seed=1)
    return folder


def _copy(good, tmp_path):
    for p in good.iterdir():
        (tmp_path / p.name).write_bytes(p.read_bytes())
    return tmp_path


def _edit(path, old, new, count=1):
    text = path.read_text()
    assert old in text, old
    path.write_text(text.replace(old, new, count))


def _csv_row(path, row, new):
    """Replace CSV line ``row`` (1-based, header = 1)."""
    lines = path.read_text().splitlines()
    lines[row - 1] = new
    path.write_text("\n".join(lines) + "\n")


# (name, mutation(folder), file, row, field, words of the message)
CASES = [
    (
        "malformed-yaml",
        lambda d: _edit(d / "experiments.yaml", "experiments:", "experiments: [", 1),
        "experiments.yaml",
        None,
        None,
        "malformed YAML",
    ),
    (
        "unknown-field",
        lambda d: _edit(d / "experiments.yaml", "  tension_n:", "  tensions:", 1),
        "experiments.yaml",
        "row",
        "experiments[0].tensions",
        "unknown field",
    ),
    (
        "unknown-tendon",
        lambda d: _edit(d / "experiments.yaml", "t2: 0.98", "t5: 0.98", 1),
        "experiments.yaml",
        "row",
        "experiments[0].tension_n",
        "t5",
    ),
    (
        "quoted-number",
        lambda d: _edit(d / "experiments.yaml", "t2: 0.98", "t2: '0.98'", 1),
        "experiments.yaml",
        "row",
        "experiments[0].tension_n.t2",
        "valid number",
    ),
    (
        "lock-joint-missing",
        lambda d: _edit(d / "experiments.yaml", "1: 0.0", "9: 0.0", 1),
        "experiments.yaml",
        "row",
        "experiments[4].locked.9",
        "joint 9 does not exist",
    ),
    (
        "lock-beyond-limit",
        lambda d: _edit(d / "experiments.yaml", "1: 0.0", "1: 70.0", 1),
        "experiments.yaml",
        "row",
        "experiments[4].locked.1",
        "beyond",
    ),
    (
        "duplicate-id",
        lambda d: _edit(d / "experiments.yaml", "id: free-t2-1.96", "id: free-t2-0.98", 1),
        "experiments.yaml",
        "row",
        "experiments[1].id",
        "twice",
    ),
    (
        "no-link-marker",
        lambda d: _edit(d / "experiments.yaml", "  7:\n  - [0.006", "  8:\n  - [0.006", 1),
        "experiments.yaml",
        "row",
        "markers.8",
        "link 8 does not exist",
    ),
    (
        "tracker-not-rigid",
        lambda d: _edit(
            d / "experiments.yaml",
            "tracker_to_base: estimate",
            "tracker_to_base: [[1, 0, 0, 0], [0, 2, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]",
        ),
        "experiments.yaml",
        "row",
        "tracker_to_base",
        "not a rigid transform",
    ),
    (
        "csv-missing-column",
        lambda d: _csv_row(d / CSV, 1, "frame,link,marker,x_m,y_m,zz"),
        CSV,
        "row 1",
        "z_m",
        "column missing",
    ),
    (
        "csv-not-a-number",
        lambda d: _csv_row(d / CSV, 3, "0,0,1,abc,0.1,0.2"),
        CSV,
        "row 3",
        "x_m",
        "not a number",
    ),
    (
        "csv-non-finite",
        lambda d: _csv_row(d / CSV, 4, "0,0,2,0.1,nan,0.2"),
        CSV,
        "row 4",
        "y_m",
        "not a finite number",
    ),
    (
        "csv-undeclared-link",
        lambda d: _csv_row(d / CSV, 5, "0,9,0,0.1,0.1,0.2"),
        CSV,
        "row 5",
        "link",
        "link 9 has no markers declared",
    ),
    (
        "csv-undeclared-marker",
        lambda d: _csv_row(d / CSV, 5, "0,1,3,0.1,0.1,0.2"),
        CSV,
        "row 5",
        "marker",
        "marker 3 of link 1 is not declared",
    ),
    (
        "csv-missing-marker",
        lambda d: _csv_row(d / CSV, 6, ""),
        CSV,
        "row 2",
        "link",
        "frame 0 lacks link 2 marker 0",
    ),
    (
        "csv-duplicate",
        lambda d: _csv_row(d / CSV, 6, "0,1,0,0.1,0.1,0.2"),
        CSV,
        "row 6",
        "marker",
        "appears twice",
    ),
    (
        "csv-bad-frame",
        lambda d: _csv_row(d / CSV, 7, "x,3,0,0.1,0.1,0.2"),
        CSV,
        "row 7",
        "frame",
        "not an integer",
    ),
    (
        "csv-file-missing",
        lambda d: (d / CSV).unlink(),
        CSV,
        None,
        None,
        "not found",
    ),
]


@pytest.mark.parametrize("case", CASES, ids=[c[0] for c in CASES])
def test_bad_file_is_one_line_naming_file_row_field(case, good, tmp_path, capsys):
    _, mutate, fname, row, field, words = case
    folder = _copy(good, tmp_path)
    mutate(folder)
    code = run(["calibrate", str(folder), "--bootstrap", "0", "--no-plot"])
    err = capsys.readouterr().err
    assert code == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err  # one line, no traceback
    line = lines[0]
    assert line.startswith("error: ") and "Traceback" not in err
    assert f"{folder / fname}: " in line, line
    if row is not None:
        assert row in line, line
    if field is not None:
        assert f"field {field}" in line, line
    assert words in line, line


def test_bad_angles_csv_and_command_options(good, tmp_path, capsys):
    folder = _copy(good, tmp_path)
    (folder / "enc.csv").write_text("frame,joint,theta_deg\n0,1,1.0\n0,8,2.0\n")
    _edit(folder / "experiments.yaml", f"markers_csv: {CSV}", "angles_csv: enc.csv")
    assert run(["calibrate", str(folder), "--bootstrap", "0", "--no-plot"]) == 2
    err = capsys.readouterr().err
    assert f"{folder / 'enc.csv'}: row 3, field joint: joint 8 does not exist" in err
    for args, words in [
        (["--fit", "mu,stiction"], "stiction"),
        (["--train", "nope"], "no experiment 'nope'"),
        (["--bootstrap-over", "joints"], "--bootstrap-over"),
        (["--plot", "x.nope"], "cannot write"),
    ]:
        assert run(["calibrate", str(good), "--bootstrap", "0", *args]) == 2
        assert words in capsys.readouterr().err
    assert run(["calibrate", str(tmp_path / "nowhere")]) == 2
    assert "not a folder" in capsys.readouterr().err
    assert (
        run(["measure-synth", "paper-prototype", "--out", str(tmp_path / "o"), "--noise-mm", "-1"])
        == 2
    )
    assert "--noise-mm" in capsys.readouterr().err
    bad = tmp_path / "conds.yaml"
    bad.write_text("experiments:\n  - id: a\n    tension_n: {t1: -1}\n")
    assert (
        run(
            [
                "measure-synth",
                "paper-prototype",
                "--out",
                str(tmp_path / "o"),
                "--experiments",
                str(bad),
            ]
        )
        == 2
    )
    err = capsys.readouterr().err
    assert "row 3, field experiments[0].tension_n" in err and ">= 0" in err
