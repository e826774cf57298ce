"""Reconstruction of the paper's unstated dexterity "target 3" (docs/workspace.md, "Target").

Scans targets (x = 0, y in [-55, 0] mm, z in [-40, 65] mm, every 5 mm, within the 60 mm reach of
planar-6's continuous robot; y > 0 mirrors y < 0) and scores each by the paper's two facts for
three continuous divisions: max D_p = 21.85 % at ratios about 0.33:0.47:0.20. D_p at 2° on the
171 ratios of a 1/20 simplex grid plus 0.33:0.47:0.20. About 50 s on one core. The chosen
target, ``dexterity.PAPER_TARGET_M``, is reported beside the scan's best.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from rtrkit.analysis.dexterity_maps import PAPER_TARGET_M
from rtrkit.analysis.divisions import divisions_from_ratios
from rtrkit.analysis.heading_intervals import TWO_PI, arc_measure
from rtrkit.analysis.planar_dexterity import dexterity_of_divisions
from rtrkit.model.robot import Robot

PAPER_MAX = 21.85  # percent
PAPER_RATIOS = np.array([0.33, 0.47, 0.20])


def scan(step_mm: float = 5.0, grid: int = 20) -> list[dict[str, Any]]:
    rb = Robot.load("planar-6")
    n = grid
    ratios = (
        np.array([(i, j, n - i - j) for i in range(1, n) for j in range(1, n - i)], dtype=float) / n
    )
    ratios = np.vstack([PAPER_RATIOS, ratios])
    divs = [divisions_from_ratios(rb, list(r)) for r in ratios]
    reach = (rb.n_joints - 1) * rb.pitch_m + rb.tip_offset_m
    rows = []
    for y_mm in np.arange(-55.0, 1e-9, step_mm):
        for z_mm in np.arange(-40.0, 65.0 + 1e-9, step_mm):
            y, z = y_mm * 1e-3, z_mm * 1e-3
            if np.hypot(y, z - rb.d3) > reach:
                continue
            dp = np.array(
                [
                    arc_measure(
                        dexterity_of_divisions(d, (0.0, rb.d3), (y, z), resolution_deg=2.0)[1]
                    )
                    / TWO_PI
                    for d in divs
                ]
            )
            i = int(np.argmax(dp))
            dist = float(np.linalg.norm(ratios[i] - PAPER_RATIOS))
            score = (
                abs(100 * dp[i] - PAPER_MAX) / 2 + dist / 0.05 + abs(100 * dp[0] - PAPER_MAX) / 2
            )
            rows.append(
                {
                    "y_mm": float(y_mm),
                    "z_mm": float(z_mm),
                    "max_percent": float(100 * dp[i]),
                    "argmax": ratios[i].tolist(),
                    "at_paper_ratios_percent": float(100 * dp[0]),
                    "score": float(score),
                }
            )
    return sorted(rows, key=lambda r: r["score"])


def main() -> dict[str, Any]:
    from rich.console import Console
    from rich.table import Table

    t0 = time.perf_counter()
    rows = scan()
    dt = time.perf_counter() - t0
    tab = Table(title=f"target-3 scan: {len(rows)} targets, {dt:.1f} s", title_justify="left")
    for c in ("y, z (mm)", "3-div max D_p", "at ratios", "D_p(0.33:0.47:0.20)", "score"):
        tab.add_column(c)
    for r in rows[:6]:
        tab.add_row(
            f"{r['y_mm']:g}, {r['z_mm']:g}",
            f"{r['max_percent']:.2f} %",
            ":".join(f"{v:.2f}" for v in r["argmax"]),
            f"{r['at_paper_ratios_percent']:.2f} %",
            f"{r['score']:.2f}",
        )
    Console().print(tab)
    best = rows[0]
    chosen = (PAPER_TARGET_M[1] * 1e3, PAPER_TARGET_M[2] * 1e3)
    return {
        "seconds": dt,
        "targets": len(rows),
        "best": best,
        "top": rows[:6],
        "chosen_target_mm": list(chosen),
        "chosen_is_best": bool(
            abs(best["y_mm"] - chosen[0]) < 1e-9 and abs(best["z_mm"] - chosen[1]) < 1e-9
        ),
        "summary": [
            f"target-3 scan ({dt:.0f} s): best ({best['y_mm']:g}, {best['z_mm']:g}) mm, "
            f"max {best['max_percent']:.2f} % at "
            + ":".join(f"{v:.2f}" for v in best["argmax"])
            + f"; PAPER_TARGET_M = ({chosen[0]:g}, {chosen[1]:g}) mm"
        ],
    }


if __name__ == "__main__":
    main()
