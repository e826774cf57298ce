"""``rtr simulate``: replay a plan in MuJoCo (locks toggling, snaps, dynamic clearance)."""

from __future__ import annotations

import ctypes.util
import os
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

import typer

from rtrkit.cli._app import app
from rtrkit.cli._common import console, err_console, print_json, replay_progress, table

if TYPE_CHECKING:
    from rtrkit.planning.results import Plan
    from rtrkit.sim.replay import ReplayResult


def _load(target: str) -> Plan:
    """A plan folder / plan.json, or a scenario (planned here)."""
    from rtrkit.planning.plan_file import load_plan
    from rtrkit.planning.planner import plan
    from rtrkit.planning.scenario import SCENARIOS

    p = Path(target)
    if (p.is_dir() and (p / "plan.json").exists()) or (p.is_file() and p.suffix == ".json"):
        return load_plan(p)
    if p.is_dir():
        from rtrkit.model.errors import ScenarioError

        raise ScenarioError(
            "is a folder without plan.json; give a plan folder (`rtr plan --out DIR`, "
            f"`rtr demo`), a plan.json, or a scenario ({', '.join(SCENARIOS)})",
            source=target,
        )
    with console.status(f"planning {target} ..."):
        result = plan(target, statics=False)
    if not result.feasible:
        from rtrkit.model.errors import PlanningError

        raise PlanningError(f"no plan for {target}: {result.reason}")
    return result


def _fmt_opt(v: float | None, spec: str) -> str:
    return "moving" if v is None else format(v, spec)


def print_replay(res: ReplayResult) -> None:
    from rtrkit.cli.plan import step_clearances

    sc = res.plan.scenario
    rows: list[list[Any]] = []
    qs = step_clearances(res.plan)
    for s in res.steps:
        rows.append(
            [
                s["step"],
                ",".join(str(j) for j in s["unlock"]) or "-",
                f"{s['max_deviation_deg']:.4f}",
                f"{s['peak_speed_deg_s']:.0f}",
                f"{s['overshoot_deg']:.2f}",
                _fmt_opt(s["snap_settling_time_s"], ".2f"),
                f"{s['lock_drift_deg']:.4f}",
                f"{qs[s['step'] - 1].lower_bound_m * 1e3:.2f}",
                f"{s['min_clearance_m'] * 1e3:.2f}",
                "[bold red]HIT[/]" if s["dynamic_collision"] else "ok",
            ]
        )
    console.print(
        table(
            f"{sc.name} on {sc.robot.name} in MuJoCo: {res.simulated_time_s:.2f} s simulated "
            f"in {res.trajectory.wall_time_s:.2f} s ({res.realtime_ratio:.1f}x real time)",
            ["step", "unl", "Δ°", "°/s", "over°", "settle s", "drift°", "qs mm", "dyn mm", ""],
            rows,
        )
    )
    console.print(
        "Δ: settled posture at the step's end against the mu = 0 statics (the replay is "
        "frictionless); peak, over, settle: the snaps of the unlocked joints; drift: the "
        "locks' largest slip; qs: least clearance along the step's whole quasi-static motion "
        "(every unlock order, the drive; a lower bound); dyn: least clearance of the dynamic "
        "trajectory"
    )
    flagged = res.flagged_steps
    if flagged:
        console.print(
            f"[bold red]dynamically not clear:[/] steps {flagged} are collision-free "
            "quasi-statically but the dynamic trajectory touches an obstacle"
        )


@app.command("simulate")
def simulate_command(
    target: Annotated[
        str,
        typer.Argument(
            help="plan folder (written by `rtr plan --out DIR` or `rtr demo`), its plan.json, "
            "or a scenario to plan first",
            metavar="PLAN",
        ),
    ],
    video: Annotated[
        Path | None, typer.Option("--video", help="write a video of the replay (.gif or .mp4)")
    ] = None,
    as_json: Annotated[bool, typer.Option("--json", help="print the figures as JSON")] = False,
    slow: Annotated[
        float,
        typer.Option("--slow", help="stretch every bend by this factor (>= 1: slower motors)"),
    ] = 1.0,
    timestep: Annotated[
        float, typer.Option("--timestep", help="MuJoCo time step, s (locks tuned to it)")
    ] = 2e-4,
    gravity: Annotated[
        str | None,
        typer.Option("--gravity", help="gravity x,y,z in m/s² with the robot's link masses"),
    ] = None,
    fps: Annotated[
        float | None, typer.Option("--fps", help="video frames per second (default 20)")
    ] = None,
    speed: Annotated[
        float | None,
        typer.Option("--speed", help="video: replay seconds per video second (default 1)"),
    ] = None,
    slow_motion: Annotated[
        float | None,
        typer.Option(
            "--slow-motion",
            help="video: a frame at least every this many degrees of the fastest joint's "
            "travel, so the snaps' swing shows in slow motion (default 3; 0: none)",
        ),
    ] = None,
    strict: Annotated[
        bool,
        typer.Option("--strict", help="exit with status 1 when a step collides dynamically"),
    ] = False,
) -> None:
    """Replay a plan in MuJoCo: the motor program in time, locks toggling when their
    microswitches close, unlocked joints snapping, the bending motors on their profiles.

    Prints per step the settled posture against the statics, the snaps' peak speed,
    overshoot and settling, the locks' drift and the clearance along the dynamic
    trajectory; flags steps that are clear quasi-statically but not dynamically.
    """
    from rtrkit.cli.statics import parse_vector3
    from rtrkit.model.errors import CommandError

    for name, value in (("--fps", fps), ("--speed", speed), ("--slow-motion", slow_motion)):
        if value is not None and video is None:
            raise CommandError(f"{name} sets the video; give --video FILE (.gif or .mp4)")
    if slow_motion is not None and not (0 <= slow_motion <= 90):
        raise CommandError(f"--slow-motion {slow_motion:g}: valid range [0, 90] degrees")
    fps = 20.0 if fps is None else fps
    speed = 1.0 if speed is None else speed
    # MuJoCo reads MUJOCO_GL when first imported: software rendering unless told otherwise
    if video is not None and ctypes.util.find_library("OSMesa"):
        os.environ.setdefault("MUJOCO_GL", "osmesa")
    from rtrkit.sim.replay import ReplayOptions, replay
    from rtrkit.sim.video import SLOW_MOTION_DEG, check_video_settings

    slow_deg = SLOW_MOTION_DEG if slow_motion is None else slow_motion

    grav = (0.0, 0.0, 0.0)
    if gravity:
        g = parse_vector3(gravity, what="--gravity")
        grav = (float(g[0]), float(g[1]), float(g[2]))
    try:
        opts = ReplayOptions(timestep_s=timestep, bend_slowdown=slow, gravity_m_s2=grav)
    except CommandError as exc:  # name the option, not the field
        raise CommandError(
            f"{'--timestep' if 'timestep_s' in str(exc) else '--slow'}: {exc}"
        ) from None
    if video is not None:
        if video.suffix.lower() not in (".gif", ".mp4"):
            raise CommandError(f"--video {str(video)!r}: give a .gif or .mp4 file name")
        try:
            check_video_settings(fps=fps, speed=speed)
        except CommandError as exc:
            raise CommandError(f"{'--fps' if 'fps' in str(exc) else '--speed'}: {exc}") from None
    plan = _load(target)
    if as_json:
        res = replay(plan, opts)
    else:
        label = f"replaying {plan.scenario.name} in MuJoCo"
        with replay_progress() as on_progress:
            res = replay(plan, opts, on_progress=lambda d, t: on_progress(label, d, t))
    written = None
    if video is not None:
        from rtrkit.sim.video import frame_count, write_video

        if as_json:
            written = write_video(res, video, fps=fps, speed=speed, slow_motion_deg=slow_deg)
        else:
            from rich.progress import Progress

            with Progress(console=err_console, transient=True) as bar:
                total = frame_count(res, fps=fps, speed=speed, slow_motion_deg=slow_deg)
                task = bar.add_task("rendering the video", total=total)
                written = write_video(
                    res,
                    video,
                    fps=fps,
                    speed=speed,
                    on_frame=lambda: bar.advance(task),
                    slow_motion_deg=slow_deg,
                )
    if as_json:
        from rtrkit.cli.plan import step_clearances

        data = res.to_dict()
        # the least clearance along each step's quasi-static motion, a lower bound (the
        # steps' quasi_static_min_clearance_m is the certificate's sampled figure)
        data["quasi_static_step_clearance"] = [c.to_dict() for c in step_clearances(res.plan)]
        if written is not None:
            data["video"] = str(written)
        print_json(data)
    else:
        print_replay(res)
        if written is not None:
            console.print(f"video: {written}")
    if strict and res.flagged_steps:
        raise typer.Exit(code=1)
