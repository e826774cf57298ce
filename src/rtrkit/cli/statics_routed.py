"""``rtr statics`` on a TDR with its own tendons per segment (``tendon_sets``).

The robot's tendons are its routing's (``s1.t1`` … ``sS.t4``, :mod:`rtrkit.model.routing`)
and the equilibrium is :func:`rtrkit.model.routed_statics.solve_routed`'s. ``rtr statics``
parses the shared options and hands them here; this module solves and prints.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from rtrkit.cli._common import console, print_json, stability_text, table
from rtrkit.model.robot import Robot
from rtrkit.model.routed_statics import solve_routed
from rtrkit.model.routing import Routing


def routed_statics(
    rb: Robot,
    routing: Routing,
    *,
    tensions: dict[int, float],
    pulls: dict[int, float],
    motion_sign: np.ndarray,
    mu: float | None,
    tip_force_n: np.ndarray | None,
    force_frame: str | None,
    gravity_m_s2: np.ndarray | None,
    link_mass_kg: float,
    tol: float,
    plot: Path | None,
    as_json: bool,
) -> None:
    """Solve and print one routed equilibrium. ``pulls`` count from the straight robot
    (the start posture: a TDR has no locks)."""
    t = np.zeros(routing.n_tendons)
    for k, v in tensions.items():
        t[k] = v
    res = solve_routed(
        rb,
        routing,
        tension_n=t,
        displacement_m=dict(pulls),
        motion_sign=motion_sign,
        mu=mu,
        tip_force_n=tip_force_n,
        force_frame=force_frame or "world",
        gravity_m_s2=gravity_m_s2,
        link_mass_kg=link_mass_kg,
        tol=tol,
    )
    out: dict[str, Any] = {"robot": rb.name, "solver": "routed", **res.to_dict()}
    if plot is not None:
        from rtrkit.viz.plotting import plot_posture

        out["plot"] = str(
            plot_posture(
                rb,
                res.theta_rad,
                np.zeros(rb.n_joints, dtype=bool),
                plot,
                title=f"{rb.name}: statics (μ = {res.mu:g}), own tendons per segment",
                ghosts=[(np.zeros(rb.n_joints), np.zeros(rb.n_joints, dtype=bool))],
                ghost_label="straight",
            )
        )
    if as_json:
        print_json(out)
        return
    seg = np.asarray(rb.segment_index)
    stops = set(res.at_stop)
    rows = [
        (
            j + 1,
            int(seg[j]) + 1,
            rb.axis_names[j],
            float(res.theta_deg[j]),
            "at stop" if (j + 1) in stops else "",
        )
        for j in range(rb.n_joints)
    ]
    console.print(
        table(
            f"{rb.name}: statics with its own tendons per segment (μ = {res.mu:g})",
            ["joint", "segment", "axis", "theta_deg", "stop"],
            rows,
        )
    )
    trows = []
    for k, name in enumerate(res.tendon_names):
        mode = "displacement" if name in res.controlled else "force"
        if name in res.slack:
            mode += ", slack"
        end = int(routing.end_link[k])
        trows.append(
            (
                name,
                end,
                mode,
                float(res.tension_n[k]),
                float(res.segment_tension_n[k, end - 1]),
                float(res.displacement_m[k] * 1e3),
            )
        )
    console.print(
        table(
            "tendons",
            ["tendon", "ends_link", "control", "tension_n", "distal_n", "disp_mm"],
            trows,
        )
    )
    tp = res.tip_position_m * 1e3
    stability = stability_text(
        res.stiffness_eigenvalues, res.stable, "stable (no joint free to move: all at their stops)"
    )
    console.print(
        f"tip position: ({tp[0]:.4f}, {tp[1]:.4f}, {tp[2]:.4f}) mm   residual "
        f"{res.residual_nm:.2e} N·m after {res.iterations} iterations ({res.method})   "
        f"{stability}"
    )
    if "plot" in out:
        console.print(f"figure: {out['plot']}")
