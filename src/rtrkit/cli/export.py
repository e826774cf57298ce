"""``rtr export``: MJCF (MuJoCo) and URDF files of a robot with its lock state."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import numpy as np
import typer

from rtrkit.cli._app import app
from rtrkit.cli._common import console, get_robot, parse_locks
from rtrkit.export.mjcf import to_mjcf, to_urdf
from rtrkit.model.errors import CommandError
from rtrkit.model.state import RobotState


@app.command("export")
def export_command(
    robot: Annotated[str, typer.Argument(help="preset name or robot YAML path")],
    mjcf: Annotated[Path | None, typer.Option("--mjcf", help="write a MuJoCo MJCF file")] = None,
    urdf: Annotated[
        Path | None, typer.Option("--urdf", help="write a URDF file (tendons omitted)")
    ] = None,
    lock: Annotated[
        list[str] | None,
        typer.Option("--lock", help="locked joints, e.g. 3=16deg,2 (rigid locks become welds)"),
    ] = None,
    link_mass: Annotated[float, typer.Option("--link-mass", help="mass of each link, kg")] = 1e-3,
) -> None:
    """Write the robot as MJCF (hinges with k_free, spatial tendons through the holes, tendon motors with ctrl = −tension, rigid locks welded; a TDR with tendon_sets: one tendon per routed tendon, s2.t1 as s2_t1) and/or URDF."""
    if mjcf is None and urdf is None:
        raise CommandError("export: give --mjcf PATH and/or --urdf PATH")
    rb = get_robot(robot)
    if rb.has_tendon_sets and lock:
        raise CommandError(
            f"--lock: {rb.name} is a TDR with its own tendons per segment; it has no "
            "lockable joints (its tendons s1.t1 … are exported as MJCF tendons s1_t1 …)"
        )
    state = RobotState.from_locks(rb, parse_locks(rb, lock or []))
    locked, theta = np.asarray(state.locked), np.asarray(state.theta_rad)
    for path, text in (
        (
            mjcf,
            None
            if mjcf is None
            else to_mjcf(rb, locked=locked, theta_lock_rad=theta, link_mass_kg=link_mass),
        ),
        (
            urdf,
            None
            if urdf is None
            else to_urdf(rb, locked=locked, theta_lock_rad=theta, link_mass_kg=link_mass),
        ),
    ):
        if path is None or text is None:
            continue
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text, encoding="utf-8")
        console.print(f"wrote {path}")
    if mjcf is not None and rb.mu > 0:
        # MuJoCo has no friction of tendons through sites: say so rather than drop μ silently
        console.print(
            f"note: {rb.name} has friction mu = {rb.mu:g}; the MJCF model is frictionless "
            "(MuJoCo has no tendon friction through sites)"
        )
