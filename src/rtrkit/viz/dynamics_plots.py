"""Figure of a dynamics fit: each snap's tracked angle against the fitted model in time.

One column per snap: on top the unlocked joint's angle from the tracked markers (dots, one
per frame) and the reduced model at the fitted damping and link mass (line), with the
unlock instant the fit found (dashed) and the rest angle (dotted); below, the residual
(measured − fitted, degrees) with ±2σ of the tracker noise per frame where known. The
title carries the fitted parameters and their profile-likelihood intervals.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from rtrkit.analysis.calibration.dynamics_fit import DynamicsResult
from rtrkit.analysis.calibration.measurements import Measurements
from rtrkit.viz.plotting import pyplot, save

__all__ = ["plot_dynamics_fit"]

MEASURED = "#2166ac"
FITTED = "#b2182b"


def plot_dynamics_fit(meas: Measurements, result: DynamicsResult, path: str | Path) -> Path:
    """Write the figure to ``path``; returns the file written."""
    plt = pyplot()
    snaps = list(result.snaps)
    cols = max(1, len(snaps))
    fig, axes = plt.subplots(
        2,
        cols,
        figsize=(4.6 * cols, 5.2),
        squeeze=False,
        sharex="col",
        gridspec_kw={"height_ratios": [3, 1]},
    )
    for c, rep in enumerate(snaps):
        t, measured, fitted = result.curves[rep.id]
        top, bottom = axes[0, c], axes[1, c]
        top.plot(t, np.degrees(measured), ".", ms=2.5, color=MEASURED, label="tracked")
        top.plot(t, np.degrees(fitted), "-", lw=1.2, color=FITTED, label="fitted model")
        top.axvline(rep.t0_s, ls="--", lw=0.8, color="0.4", label="unlock (fitted)")
        top.axhline(rep.equilibrium_deg, ls=":", lw=0.8, color="0.4", label="rest angle")
        top.set_title(
            f"{rep.id}: joint {rep.joint}\nf_n {rep.natural_hz:.3g} Hz, ζ {rep.damping_ratio:.3g},"
            f" {rep.rate_hz:g} Hz",
            fontsize=9,
        )
        top.set_ylabel(f"θ{rep.joint} (deg)")
        top.grid(alpha=0.3)
        resid = np.degrees(measured - fitted)
        bottom.plot(t, resid, ".", ms=2.0, color=MEASURED)
        bottom.axhline(0.0, lw=0.8, color=FITTED)
        bottom.set_xlabel("time (s)")
        bottom.set_ylabel("residual (deg)")
        bottom.grid(alpha=0.3)
        lim = 4 * max(float(np.std(resid)), 1e-9)
        bottom.set_ylim(-lim, lim)
        if c == 0:
            top.legend(fontsize=7, loc="best")
    par = "; ".join(
        f"{p.name} = {p.value:.4g} {p.unit} (95 % {p.ci95[0]:.4g}..{p.ci95[1]:.4g})"
        for p in result.parameters
    )
    fig.suptitle(
        f"{meas.robot.name}: dynamics from {len(snaps)} snaps — {par}",
        fontsize=9 if math.isfinite(result.chi2) else 8,
    )
    return save(fig, path)
