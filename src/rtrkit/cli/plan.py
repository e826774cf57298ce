"""``rtr plan``: time-phased motion planning on the actuation pack model."""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

import typer

from rtrkit.cli._app import app
from rtrkit.cli._common import console, err_console, print_json, table, to_jsonable

if TYPE_CHECKING:
    from rtrkit.planning.planner import Plan

ScenarioArg = Annotated[
    str,
    typer.Argument(
        help="built-in scenario (obstacle-avoidance, target-alignment, narrow-gap, both-sides, "
        "tip-behind-obstacle, confined-channel) or scenario YAML path"
    ),
]


def write_outputs(
    result: Plan, out: Path, *, animation: bool = True, progress: bool = True
) -> dict[str, str]:
    """plan.json, program.json, trajectory.png and animation.gif into ``out`` (with the
    scenario.yaml and robot.yaml that ``rtr simulate`` reads the plan back with)."""
    from rtrkit.planning.plan_file import save_inputs
    from rtrkit.viz.animation import motion_frames, write_animation, write_trajectory_figure

    out.mkdir(parents=True, exist_ok=True)
    files: dict[str, str] = {}
    (out / "plan.json").write_text(
        json.dumps(to_jsonable(result.to_dict()), indent=2), encoding="utf-8"
    )
    files["plan"] = str(out / "plan.json")
    if not result.feasible:
        return files
    assert result.program is not None
    files.update(save_inputs(result, out))
    (out / "program.json").write_text(
        json.dumps(to_jsonable(result.program.to_dict()), indent=2), encoding="utf-8"
    )
    files["program"] = str(out / "program.json")
    files["trajectory"] = str(write_trajectory_figure(result, out / "trajectory.png"))
    if animation:
        if progress:
            from rich.progress import Progress

            with Progress(console=err_console, transient=True) as bar:
                task = bar.add_task("rendering the animation", total=len(motion_frames(result)))
                files["animation"] = str(
                    write_animation(
                        result, out / "animation.gif", on_frame=lambda: bar.advance(task)
                    )
                )
        else:
            files["animation"] = str(write_animation(result, out / "animation.gif"))
    return files


def print_plan(result: Plan) -> None:
    sc = result.scenario
    if not result.feasible:
        console.print(f"[bold red]no plan[/] for {sc.name} on {sc.robot.name}: {result.reason}")
        return
    rows: list[list[Any]] = []
    safety = result.safety["steps"] if result.safety is not None else None
    for i, s in enumerate(result.steps, start=1):
        row = [
            i,
            ",".join(str(j + 1) for j in s.unlock) or "-",
            " ".join(f"{v * 1e3:+.2f}" for v in s.displacement_m),
            " ".join(_angle(v) for v in s.after.theta_deg),
            f"{s.duration_s:.2f}",
            f"{s.check.min_clearance_m * 1e3:.2f}",
        ]
        if safety is not None:
            row.append(_lock_failure_cell(safety[i - 1]))
        rows.append(row)
    cols = ["step", "unlock", "Δ t1 t2 t3 t4 (mm)", "θ after (°)", "s", "clear mm"]
    if safety is not None:
        cols.append("lock fails: worst")
    console.print(
        table(
            f"{sc.name} on {sc.robot.name}: {len(result.steps)} steps, {result.total_time_s:.2f} s on the pack",
            cols,
            rows,
        )
    )
    if safety is not None:
        unsafe = result.safety["unsafe_steps"]
        console.print(
            "lock fails: the worst single-lock slip of the step (joint, its clearance mm, tip "
            "moves mm); "
            + (
                f"[bold red]steps {unsafe} are not lock-failure safe[/]"
                if unsafe
                else "every single-lock failure stays collision-free"
            )
        )
    stages = result.settings.get("stages") or []
    suffix = [s for s in stages if s.get("stage") == "suffix plans" and s.get("found")]
    how = (
        f"a suffix plan into the sampled goal set after {stages[0]['expansions']} lattice "
        "states (no bound on its cost)"
        if suffix and result.settings.get("suboptimality_bound") is None
        else f"{result.expansions} states expanded, weight {sc.planner.weight:g}"
    )
    console.print(
        f"planned in {result.planning_time_s:.2f} s ({how}); every step certified "
        "collision-free (snap in any unlock order, drive, lock)"
    )
    if result.statics is not None:
        st = result.statics
        if "error" in st:
            console.print(f"statics re-simulation: {st['error']}")
        else:
            flagged = [s["step"] for s in st["steps"] if s.get("collides")]
            console.print(
                f"statics re-simulation (mu = {st['mu']:g}): largest predicted deviation "
                f"{st['max_deviation_deg']:.2f}°"
                + (
                    f"; steps whose predicted posture collides: {flagged}"
                    if flagged
                    else "; no predicted posture collides"
                )
            )


def _lock_failure_cell(step: dict[str, Any]) -> str:
    w = step["worst"]
    if w is None:
        return "-"
    mark = "" if w["certified_clear"] else " [bold red]HIT[/]"
    return (
        f"J{w['joint']} {w['min_clearance_m'] * 1e3:.1f} / {w['tip_displacement_m'] * 1e3:.0f}"
        + mark
    )


def _angle(v: float) -> str:
    return f"{v:.0f}" if abs(v - round(v)) < 0.05 else f"{v:.1f}"


@app.command("plan")
def plan_command(
    scenario: ScenarioArg,
    out: Annotated[
        Path | None, typer.Option("--out", help="output folder (default ./rtr-plan/<scenario>)")
    ] = None,
    as_json: Annotated[bool, typer.Option("--json", help="print the plan as JSON")] = False,
    animation: Annotated[
        bool, typer.Option("--animation/--no-animation", help="write animation.gif")
    ] = True,
    statics: Annotated[
        bool, typer.Option("--statics/--no-statics", help="re-simulate every step with friction")
    ] = True,
    lock_failure: Annotated[
        bool,
        typer.Option(
            "--lock-failure", help="analyse every single-lock failure of every step (statics)"
        ),
    ] = False,
) -> None:
    """Plan unlock–drive–lock steps from the start to the goal around the obstacles.

    Minimises the execution time on the six-motor actuation pack model (step count breaks
    ties), checks every moment of every step (snaps in any unlock order, the drive, the
    lock) for collisions, compiles the motor program, and writes plan.json, program.json,
    trajectory.png and animation.gif. Exit status 1 when there is no plan.
    """
    from rtrkit.planning.planner import plan as run_plan
    from rtrkit.planning.scenario import load_scenario

    sc = load_scenario(scenario)
    if as_json:
        result = run_plan(sc, statics=statics)
    else:
        with console.status(f"planning {sc.name} on {sc.robot.name} ..."):
            result = run_plan(sc, statics=statics)
    if lock_failure and result.safety is None:
        from rtrkit.planning.safety import with_lock_failure

        result = with_lock_failure(result)
    folder = out if out is not None else Path("rtr-plan") / sc.name
    files = write_outputs(result, folder, animation=animation, progress=not as_json)
    if as_json:
        data = result.to_dict()
        data["files"] = files
        print_json(data)
    else:
        print_plan(result)
        for k, v in files.items():
            console.print(f"{k}: {v}")
    if not result.feasible:
        raise typer.Exit(code=1)
