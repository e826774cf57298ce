"""Scale-out sweep commands on Dask: ``rtr atlas`` and ``rtr design-sweep``."""

from __future__ import annotations

from typing import Annotated

import typer

from rtrkit.cli._app import app
from rtrkit.cli._common import (
    JsonOpt,
    RobotArg,
    console,
    fmt_pct,
    get_robot,
    parse_floats,
    parse_ints,
    parse_length_m,
    planar_only,
    print_json,
    progress_bar,
    table,
)
from rtrkit.model.errors import CommandError


def _parse_range(text: str, what: str) -> list[float]:
    """``-30mm:30mm:5`` (start:stop:count) or a comma list of lengths -> metres."""
    import numpy as np

    if ":" in text:
        parts = text.split(":")
        if len(parts) != 3:
            raise CommandError(f"{what} {text!r}: give start:stop:count, e.g. -30mm:30mm:7")
        a, b = parse_length_m(parts[0], what=what), parse_length_m(parts[1], what=what)
        try:
            n = int(parts[2])
        except ValueError:
            raise CommandError(
                f"{what} {text!r}: the count {parts[2]!r} is not an integer"
            ) from None
        if n < 1:
            raise CommandError(f"{what} {text!r}: the count must be >= 1")
        return [float(v) for v in np.linspace(a, b, n)]
    return [parse_length_m(p, what=what) for p in text.split(",") if p.strip()]


# The Dask options shared by the sweep commands (atlas, design-sweep).
SchedulerOpt = Annotated[
    str | None,
    typer.Option("--scheduler", help="Dask scheduler address (default: a local cluster)"),
]
SerialOpt = Annotated[bool, typer.Option("--serial", help="run in this process, without Dask")]
WorkersOpt = Annotated[int | None, typer.Option("--workers", help="local cluster workers")]


def _scheduler(scheduler: str | None, serial: bool, workers: int | None = None) -> str:
    if serial and scheduler:
        raise CommandError("give either --serial or --scheduler ADDRESS, not both")
    if workers is not None and (serial or scheduler):
        where = "--serial runs in this process" if serial else "--scheduler names a cluster"
        raise CommandError(f"--workers sizes the local Dask cluster; {where}")
    return "serial" if serial else (scheduler or "local")


@app.command("atlas")
def atlas_cmd(
    robot: RobotArg,
    y: Annotated[
        str, typer.Option("--y", help="target y values: start:stop:count or a list")
    ] = "-40mm:0mm:5",
    z: Annotated[
        str, typer.Option("--z", help="target z values: start:stop:count or a list")
    ] = "0mm:50mm:6",
    divisions: Annotated[
        str, typer.Option("--divisions", help="division counts, e.g. 3,4,5,6")
    ] = "3,4,5,6",
    mode: Annotated[
        str,
        typer.Option(
            "--mode", help="equal (equal continuous divisions) | joints (equal joint counts)"
        ),
    ] = "equal",
    scheduler: SchedulerOpt = None,
    serial: SerialOpt = False,
    workers: WorkersOpt = None,
    as_json: JsonOpt = False,
) -> None:
    """Dexterity atlas: D_p over a grid of targets (x = 0) for each division count, on Dask."""
    from rtrkit.analysis.sweep import dexterity_atlas

    rb = get_robot(robot)
    planar_only(rb, "atlas")
    ys, zs = _parse_range(y, "--y"), _parse_range(z, "--z")
    ks = parse_ints(divisions, "--divisions")
    with progress_bar("atlas", enabled=not as_json) as upd:
        at = dexterity_atlas(
            rb,
            ys,
            zs,
            ks,
            mode=mode,
            scheduler=_scheduler(scheduler, serial, workers),
            workers=workers,
            progress=upd,
        )
    if as_json:
        print_json(at.summary())
        return
    for i, k in enumerate(at.divisions):
        rows = [
            (f"{zs[j] * 1e3:g}", *[fmt_pct(float(at.dexterity[i, a, j])) for a in range(len(ys))])
            for j in range(len(zs) - 1, -1, -1)
        ]
        console.print(
            table(
                f"{rb.name}: D_p, {k} divisions ({mode}); columns y (mm), rows z (mm)",
                ["z \\ y"] + [f"{v * 1e3:g}" for v in ys],
                rows,
            )
        )


@app.command("design-sweep")
def design_sweep_cmd(
    robot: Annotated[
        str, typer.Argument(help="robot whose stiffness and hole radius are kept")
    ] = "planar-6",
    joints: Annotated[str, typer.Option("--joints", help="joint counts, e.g. 4,6,8")] = "4,6,8",
    limit: Annotated[
        str, typer.Option("--limit", help="joint ranges ± in degrees, e.g. 45,54,60")
    ] = "45,54,60",
    pitch: Annotated[str, typer.Option("--pitch", help="link pitches, e.g. 8mm,10mm")] = "10mm",
    step: Annotated[str, typer.Option("--step", help="grid step")] = "0.4mm",
    scheduler: SchedulerOpt = None,
    serial: SerialOpt = False,
    workers: WorkersOpt = None,
    as_json: JsonOpt = False,
) -> None:
    """Design sweep: workspace area of planar RTRs over joint count × range × pitch, on Dask."""
    from rtrkit.analysis.sweep import design_sweep

    rb = get_robot(robot)
    ns = parse_ints(joints, "--joints")
    lims = parse_floats(limit, "--limit")
    ps = [parse_length_m(p, what="--pitch") for p in pitch.split(",") if p.strip()]
    with progress_bar("design sweep", enabled=not as_json) as upd:
        rows = design_sweep(
            rb,
            ns,
            lims,
            ps,
            step_m=parse_length_m(step, what="--step"),
            scheduler=_scheduler(scheduler, serial, workers),
            workers=workers,
            progress=upd,
        )
    if as_json:
        print_json({"rows": rows})
        return
    console.print(
        table(
            "workspace area over designs (planar RTR)",
            ["joints", "limit_deg", "pitch_mm", "area_mm2", "length_mm"],
            [
                (
                    r["n_joints"],
                    r["limit_deg"],
                    r["pitch_m"] * 1e3,
                    r["area_m2"] * 1e6,
                    r["length_m"] * 1e3,
                )
                for r in rows
            ],
        )
    )
