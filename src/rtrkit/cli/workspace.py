"""Workspace commands: ``rtr workspace`` and ``rtr reproduce workspace``."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

import typer

from rtrkit.cli._app import app, reproduce_app
from rtrkit.cli._common import (
    JsonOpt,
    RobotArg,
    confined_locks,
    console,
    err_console,
    get_robot,
    parse_length_m,
    print_json,
    progress_bar,
    table,
)
from rtrkit.model.errors import CommandError, RtrError
from rtrkit.model.robot import Robot


def _step(text: str | None, robot: Robot) -> float:
    from rtrkit.analysis.workspace import default_step_m

    if text is None:
        return default_step_m(robot)
    h = parse_length_m(text, what="--step")
    if not (h > 0):
        raise CommandError(f"--step {text!r}: the grid step must be > 0 (e.g. 0.1mm)")
    reach = robot.total_length_m
    if h > reach / 4:
        raise CommandError(
            f"--step {text!r} is {h * 1e3:g} mm, over a quarter of {robot.name}'s reach "
            f"({reach * 1e3:g} mm): the grid would hold a handful of cells; a bare number is "
            "metres (e.g. 0.5mm)"
        )
    return h


@app.command("workspace")
def workspace_cmd(
    robot: RobotArg,
    compare: Annotated[
        list[str] | None,
        typer.Option(
            "--compare",
            help="also compute a TDR of the same robot, e.g. tdr:3,3 (joints per segment); repeatable",
        ),
    ] = None,
    step: Annotated[
        str | None, typer.Option("--step", help="grid step (default 0.1mm planar, 1mm spatial)")
    ] = None,
    converge: Annotated[
        float | None,
        typer.Option(
            "--converge",
            help="halve the step until the measure changes by less than this fraction, e.g. 0.005",
        ),
    ] = None,
    method: Annotated[
        str,
        typer.Option(
            "--method", help="auto | propagation (the paper's lemma) | sampling (brute force)"
        ),
    ] = "auto",
    samples: Annotated[
        int | None,
        typer.Option("--samples", help="configurations for --method sampling (default 2000000)"),
    ] = None,
    seed: Annotated[
        int | None, typer.Option("--seed", help="random seed for --method sampling (default 0)")
    ] = None,
    plot: Annotated[
        Path | None, typer.Option("--plot", help="write the overlaid workspace figure")
    ] = None,
    lock: Annotated[
        list[str] | None,
        typer.Option(
            "--lock",
            help="lock joints (the --lock syntax of every command): 1..4=20, 1..4=20,10,0,5, "
            "3=15deg,2,4 (bare joints at 0°); repeatable. "
            "The local workspace of the free joints",
        ),
    ] = None,
    channel: Annotated[
        str | None,
        typer.Option(
            "--channel",
            help="scenario (built-in name or YAML file) whose obstacles and link radius the "
            "whole body must stay clear of (e.g. confined-channel)",
        ),
    ] = None,
    as_json: JsonOpt = False,
) -> None:
    """Reachable workspace (area planar, volume spatial) on a grid, with TDR comparisons.

    Planar robots work in the base y-z plane. The measure is the area (volume) of the grid
    cells that the workspace meets; it converges linearly in the step (see --converge).
    With --lock / --channel: the local, collision-aware workspace (compared robots get the
    same locks and channel).
    """
    from rtrkit.analysis import workspace as ws
    from rtrkit.viz import analysis_plots as figs

    rb = get_robot(robot)
    for name, value in (("--samples", samples), ("--seed", seed)):
        if value is not None and method != "sampling":
            raise CommandError(f"{name} applies to --method sampling (the method is {method})")
    h = _step(step, rb)
    others = [(spec, ws.parse_compare(rb, spec)) for spec in (compare or [])]
    if lock or channel is not None:
        from rtrkit.analysis import confined

        if converge is not None or method not in ("auto", "propagation"):
            raise CommandError(
                "--lock / --channel use their own method; drop --converge and --method"
            )
        locks = confined_locks(rb, lock or [])
        clearance_for = None if channel is None else _clearance_factory(channel)
        if clearance_for is not None:
            for cost in confined.confined_search_costs(
                rb, h, others, locks=locks, clearance_for=clearance_for
            ):
                if cost.is_large():
                    err_console.print(f"[bold yellow]warning:[/] {cost.describe()}")

        with progress_bar(f"workspace {rb.name}", enabled=not as_json) as upd:
            main, comps = confined.confined_workspaces(
                rb,
                h,
                others,
                locks=locks,
                clearance_for=clearance_for,
                channel=f"channel {channel}" if channel else "",
                progress=upd,
            )
    else:
        with progress_bar(f"workspace {rb.name}", enabled=not as_json) as upd:
            main, comps = ws.workspace_with_comparisons(
                rb,
                h,
                others,
                method=method,
                samples=2_000_000 if samples is None else samples,
                seed=0 if seed is None else seed,
                converge=converge,
                progress=upd,
            )
    out = main.summary()
    if lock:
        out.update(confined_locks(rb, lock).summary())
    if main.extra:
        out.update(main.extra)
    out["compared"] = [c.summary() for c in comps]
    if plot is not None:
        labels = [figs.label_for(main)] + [figs.label_for(c.result) for c in comps]
        out["plot"] = figs.plot_workspaces(
            [main] + [c.result for c in comps],
            labels,
            str(plot),
            title=f"{rb.name}: workspace (grid step {main.step_m * 1e3:g} mm)",
        )
    if as_json:
        print_json(out)
        return
    _print_workspace(main, comps, out)


def _clearance_factory(channel: str) -> Any:
    """Per-robot link clearances among the obstacles of scenario ``channel``."""
    from rtrkit.planning.collision import CollisionModel
    from rtrkit.planning.scenario import Scenario

    sc = Scenario.load(channel)

    def clearance_for(r: Robot) -> Any:
        try:
            return CollisionModel(r, sc.obstacles, sc.link_radius_m).link_clearances
        except RtrError as exc:
            raise CommandError(f"--channel {channel}: {exc}") from exc

    return clearance_for


def _print_workspace(main: Any, comps: list[Any], out: dict[str, Any]) -> None:
    planar = main.dim == 2
    unit, scale = ("mm²", 1e6) if planar else ("mm³", 1e9)
    rows = [
        (main.kind, main.measure * scale, main.cells.cells, 1.0, "-", main.method, main.seconds)
    ]
    for c in comps:
        rows.append(
            (
                c.result.kind,
                c.result.measure * scale,
                c.result.cells.cells,
                c.fraction_of_rtr,
                c.inside_fraction,
                c.result.method,
                c.result.seconds,
            )
        )
    name = "area" if planar else "volume"
    console.print(
        table(
            f"{main.robot}: workspace, grid step {main.step_m * 1e3:g} mm ({main.plane})",
            [
                "robot",
                f"{name} ({unit})",
                "cells",
                "fraction of RTR",
                "inside RTR",
                "method",
                "seconds",
            ],
            rows,
        )
    )
    lo, hi = main.cells.bbox_m()
    console.print(
        "bounding box: "
        + " × ".join(f"[{a * 1e3:.4g}, {b * 1e3:.4g}]" for a, b in zip(lo, hi, strict=True))
        + " mm"
    )
    if main.history:
        console.print(
            "refinements: "
            + ", ".join(f"{s * 1e3:g} mm → {v * scale:.6g}" for s, v in main.history)
            + f"; last change {main.rel_change:.3%}, extrapolated {main.extrapolated * scale:.6g} {unit}"
        )
    if "plot" in out:
        console.print(f"figure: {out['plot']}")


@reproduce_app.command("workspace")
def reproduce_workspace(
    out: Annotated[Path, typer.Option("--out", help="output folder for the figures")] = Path(
        "rtr-reproduce"
    ),
    step: Annotated[str, typer.Option("--step", help="planar grid step")] = "0.1mm",
    spatial_step: Annotated[
        str | None, typer.Option("--spatial-step", help="spatial voxel step (default 1mm)")
    ] = None,
    spatial: Annotated[
        bool,
        typer.Option("--spatial/--no-spatial", help="also the spatial volume table and figure"),
    ] = True,
    as_json: JsonOpt = False,
) -> None:
    """The paper's workspace figure: planar-6, 2-segment and 3-segment TDRs inside the RTR."""
    from rtrkit.viz.analysis_plots import reproduce_workspace as run

    if spatial_step is not None and not spatial:
        raise CommandError("--spatial-step is the step of the spatial part; --no-spatial skips it")
    h = parse_length_m(step, what="--step")
    hs = parse_length_m(spatial_step or "1mm", what="--spatial-step")
    with progress_bar("reproduce workspace", enabled=not as_json) as upd:
        data = run(out, step_m=h, spatial_step_m=hs if spatial else None, progress=upd)
    if as_json:
        print_json(data)
        return
    for part in data["parts"]:
        unit, scale, name = (
            ("mm²", 1e6, "area_m2") if "area_m2" in part["rtr"] else ("mm³", 1e9, "volume_m3")
        )
        rows = [(part["rtr"]["kind"], part["rtr"][name] * scale, 1.0, "-", part["rtr"]["method"])]
        for c in part["compared"]:
            rows.append(
                (
                    c["kind"],
                    c[name] * scale,
                    c["fraction_of_rtr"],
                    c["inside_fraction"],
                    c["method"],
                )
            )
        console.print(
            table(
                f"{part['robot']}: workspace, step {part['rtr']['step_m'] * 1e3:g} mm",
                [
                    "robot",
                    f"{name.split('_')[0]} ({unit})",
                    "fraction of RTR",
                    "inside RTR",
                    "method",
                ],
                rows,
            )
        )
        console.print(f"figure: {part['plot']}")
