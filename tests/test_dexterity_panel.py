"""The service-arc figure says why a panel's D_p is 0 (issue 24): a 2-segment TDR reaches a
target at finitely many headings (no arc), or the target is out of reach."""

from __future__ import annotations

import math

import numpy as np

from rtrkit import Robot
from rtrkit.analysis.divisions import divisions_of, forward
from rtrkit.analysis.planar_dexterity import dexterity
from rtrkit.analysis.workspace import parse_compare
from rtrkit.viz import analysis_plots as figs
from rtrkit.viz.plotting import capture_figures


def test_zero_dexterity_panels_say_why(tmp_path) -> None:  # type: ignore[no-untyped-def]
    rb = Robot.load("planar-6")
    tdr = parse_compare(rb, "tdr:3,3")
    # a target the TDR reaches by construction: segments at 15° and -25° a joint, so one
    # heading there is 3·15° − 3·25° = −30° (the sum of the joint angles)
    y, z, _ = forward(divisions_of(tdr), (0.0, rb.d3), np.radians([[15.0, -25.0]]))
    reached = dexterity(tdr, (0.0, float(y[0]), float(z[0])))
    far = dexterity(tdr, (0.0, 0.0, 10.0))  # 10 m: beyond any posture
    assert reached.dexterity == 0.0 and far.dexterity == 0.0
    # bisection roots to ~1e-9 rad: 1e-4° (1.7e-6 rad) leaves room for the last division
    assert min(abs(math.degrees(d) + 30.0) for d in reached.directions_rad) < 1e-4
    titles: list[str] = []
    with capture_figures(lambda fig, _path: titles.extend(ax.get_title() for ax in fig.axes)):
        figs.plot_service_arc([reached, far], tdr, str(tmp_path / "arc.png"))
    k = len(reached.directions_rad)
    assert any(f"{k} isolated heading" in t and "no arc" in t for t in titles), titles
    assert any("Q is unreachable" in t for t in titles), titles
