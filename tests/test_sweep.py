"""Scale-out: the Dask path returns exactly what the serial path returns."""

from __future__ import annotations

import json

import pytest

from rtrkit.analysis.sweep import design_sweep, dexterity_atlas
from rtrkit.cli import run
from rtrkit.model.robot import Robot

pytest.importorskip("dask.distributed")


def test_serial_equals_dask_on_a_tiny_sweep() -> None:
    rb = Robot.load("planar-6")
    ys, zs, ks = [-0.02, -0.01], [0.03], [3, 4]
    serial = dexterity_atlas(rb, ys, zs, ks, scheduler="serial")
    # an in-process local cluster (threads, 2 workers) keeps the test fast; the numbers are the
    # same pure functions of the same inputs, so they must agree exactly
    dask = dexterity_atlas(rb, ys, zs, ks, scheduler="local", workers=2, processes=False)
    assert (serial.dexterity == dask.dexterity).all()
    assert serial.dexterity.shape == (2, 2, 1) and (serial.dexterity > 0).any()
    d1 = design_sweep(rb, [3, 4], [54.0], [0.01], step_m=1e-3, scheduler="serial")
    d2 = design_sweep(
        rb, [3, 4], [54.0], [0.01], step_m=1e-3, scheduler="local", workers=2, processes=False
    )
    assert d1 == d2
    assert d1[1]["area_m2"] > d1[0]["area_m2"] > 0


def test_cli_sweeps_serial(capsys) -> None:  # type: ignore[no-untyped-def]
    assert (
        run(
            [
                "atlas",
                "planar-6",
                "--y",
                "-20mm:-10mm:2",
                "--z",
                "30mm",
                "--divisions",
                "3",
                "--serial",
                "--json",
            ]
        )
        == 0
    )
    out = json.loads(capsys.readouterr().out)
    assert out["divisions"] == [3] and len(out["dexterity"][0]) == 2
    assert (
        run(
            [
                "design-sweep",
                "--joints",
                "3",
                "--limit",
                "45,54",
                "--step",
                "1mm",
                "--serial",
                "--json",
            ]
        )
        == 0
    )
    rows = json.loads(capsys.readouterr().out)["rows"]
    assert rows[0]["area_m2"] < rows[1]["area_m2"]  # a wider range reaches more
    assert run(["atlas", "planar-6", "--serial", "--scheduler", "tcp://x:1"]) == 2
