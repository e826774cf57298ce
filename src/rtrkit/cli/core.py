"""Core commands: info, pose, reproduce table2, demo."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Annotated

import numpy as np
import typer
import yaml

from rtrkit.cli._app import app, reproduce_app
from rtrkit.cli._common import (
    JsonOpt,
    RobotArg,
    check_displacements,
    check_tdr_locks,
    console,
    get_robot,
    parse_group_angles,
    parse_locks,
    parse_tendon_values,
    print_json,
    replay_progress,
    table,
)
from rtrkit.model import ideal
from rtrkit.model.errors import CommandError
from rtrkit.model.kinematics import tip_pose_batch
from rtrkit.model.robot import TENDON_NAMES
from rtrkit.model.state import RobotState


@app.command()
def info(
    robot: RobotArg,
    as_json: JsonOpt = False,
    as_yaml: Annotated[
        bool, typer.Option("--yaml", help="print the full description as a robot file")
    ] = False,
) -> None:
    """The robot's parameters and derived quantities."""
    rb = get_robot(robot)
    if as_json and as_yaml:
        raise CommandError("--yaml and --json are two output formats; give one of them")
    if as_json:
        print_json(rb.to_dict())
        return
    if as_yaml:
        print(rb.to_yaml(), end="")
        return
    s = rb.summary()
    rows = [
        ("name", s["name"]),
        ("kind", s["kind"] + (f" {s['segments']}" if s["segments"] else "")),
        *(
            [
                (
                    "tendon sets",
                    "; ".join(
                        f"s{i + 1}: {t['pairs']}, r {t['radius'] * 1e3:g} mm, {t['offset_deg']:g}°"
                        for i, t in enumerate(s["tendon_sets"])
                    ),
                )
            ]
            if s["tendon_sets"]
            else []
        ),
        ("joints", f"{s['n_joints']} ({s['axes']})" + (", planar" if s["planar"] else ", spatial")),
        ("pitch L = d1 + d3", f"{s['pitch_m'] * 1e3:.4g} mm"),
        ("d1, d3, r", f"{s['d1_m'] * 1e3:.4g}, {s['d3_m'] * 1e3:.4g}, {s['r_m'] * 1e3:.4g} mm"),
        ("tip offset", f"{s['tip_offset_m'] * 1e3:.4g} mm"),
        ("total length (base hole plane to tip)", f"{s['total_length_m'] * 1e3:.4g} mm"),
        ("joint limits", _compact(s["limit_deg"], "°")),
        ("k_free", _compact(s["k_free_nm_per_rad"], " N·m/rad")),
        (
            "k_lock",
            "rigid"
            if s["k_lock_nm_per_rad"] is None
            else _compact(s["k_lock_nm_per_rad"], " N·m/rad"),
        ),
        ("friction mu", f"{s['mu']:g}"),
        ("max bend per joint", _compact(s["limit_deg"], "°")),
        ("max bend, x-group / y-group", f"{s['max_bend_x_deg']:.4g}° / {s['max_bend_y_deg']:.4g}°"),
    ]
    console.print(table(rb.name, ["field", "value"], rows))
    if rb.description:
        console.print(rb.description, style="dim")


def _compact(values: list[float], unit: str) -> str:
    if all(math.isclose(v, values[0]) for v in values):
        return f"{values[0]:.4g}{unit} (all joints)"
    return ", ".join(f"{v:.4g}" for v in values) + unit


def _pose_result(rb, state: RobotState, result: ideal.StepResult) -> dict:  # type: ignore[no-untyped-def]
    pos, rot = tip_pose_batch(rb, state.theta_rad)
    disp = result.displacement_m
    return {
        "robot": rb.name,
        "theta_deg": [float(v) for v in state.theta_deg],
        "locked": [bool(v) for v in state.locked],
        "displacement_m": {k: float(v) for k, v in zip(TENDON_NAMES, disp, strict=True)},
        "tension_n": {k: float(v) for k, v in zip(TENDON_NAMES, state.tension_n, strict=True)},
        "tip_position_m": [float(v) for v in pos],
        "tip_z_axis": [float(v) for v in rot[:, 2]],
        "slack": [TENDON_NAMES[k] for k in result.slack],
        "model": "ideal (frictionless, unloaded; free joints of a group share one angle)",
    }


@app.command()
def pose(
    robot: RobotArg,
    lock: Annotated[
        list[str] | None,
        typer.Option("--lock", help="joints to lock, e.g. 3=16deg,2,4,6 (default angle 0°)"),
    ] = None,
    pull: Annotated[
        list[str] | None,
        typer.Option(
            "--pull",
            help="pull a tendon from the start posture, e.g. t2=3mm (negative pays out; bare numbers are metres); repeatable",
        ),
    ] = None,
    angle: Annotated[
        list[str] | None,
        typer.Option(
            "--angle", help="common free angle of a group instead of --pull, e.g. x=-19.43deg"
        ),
    ] = None,
    plot: Annotated[
        Path | None, typer.Option("--plot", help="write a figure of the posture")
    ] = None,
    as_json: JsonOpt = False,
) -> None:
    """Lock joints, pull or pay out tendons, and show the resulting ideal state.

    Start posture: locked joints at their lock angles, free joints at 0°. --pull displacements count from that posture; the JSON displacement_m counts from the straight robot (docs/model.md#motor-displacement). With both groups driven on a spatial robot, the two total-length equations are solved together.
    """
    rb = get_robot(robot)
    if rb.tendon_sets is not None:
        raise CommandError(
            f"{rb.name} has its own tendons per segment (tendon_sets); the ideal model knows "
            f"one tendon set t1..t4: use rtr statics {rb.name} --tension s2.t1=0.5 "
            "(or rtr coupling)"
        )
    locks = parse_locks(rb, lock or [])
    check_tdr_locks(rb, locks)
    pulls = parse_tendon_values(pull or [], option="--pull", kind="length", ranges=rb.ranges)
    check_displacements(rb, pulls, "--pull")
    angles = parse_group_angles(angle or [])
    for g in angles:
        if rb.groups[g].size == 0:
            name = "xy"[g]
            raise CommandError(
                f"--angle {name}: {rb.name} has no {name}-joints (axes {''.join(rb.axis_names)})"
            )
    start = RobotState.from_locks(rb, locks)
    result = ideal.step(
        rb, start, [], displacement_m=pulls, angle_rad=angles, relative=True, relock=False
    )
    state = result.after
    out = _pose_result(rb, state, result)
    if plot is not None:
        from rtrkit.viz.plotting import plot_posture

        ghosts = [(start.theta_rad, start.locked)] if (pulls or angles) else []
        path = plot_posture(
            rb,
            state.theta_rad,
            state.locked,
            plot,
            title=f"{rb.name}: ideal posture",
            ghosts=ghosts,
            ghost_label="start posture",
        )
        out["plot"] = str(path)
    if as_json:
        print_json(out)
        return
    rows = [
        (
            j + 1,
            rb.axis_names[j],
            "locked" if state.locked[j] else "free",
            float(state.theta_deg[j]),
        )
        for j in range(rb.n_joints)
    ]
    console.print(table(f"{rb.name}: ideal state", ["joint", "axis", "state", "theta_deg"], rows))
    console.print(
        table(
            "tendons",
            ["tendon", "displacement_mm", "tension_n"],
            [(k, out["displacement_m"][k] * 1e3, out["tension_n"][k]) for k in TENDON_NAMES],
        )
    )
    tp = np.array(out["tip_position_m"]) * 1e3
    tz = out["tip_z_axis"]
    console.print(
        f"tip position: ({tp[0]:.4f}, {tp[1]:.4f}, {tp[2]:.4f}) mm   "
        f"tip z axis: ({tz[0]:.5f}, {tz[1]:.5f}, {tz[2]:.5f})"
    )
    for name in out["slack"]:
        console.print(
            f"[yellow]{name} is slack:[/] the posture its displacement implies would need it to "
            "push, so it bends nothing; its group rests at the free equilibrium (0°)."
        )
    if plot is not None:
        console.print(f"figure: {out['plot']}")


@reproduce_app.command("table2")
def reproduce_table2(as_json: JsonOpt = False) -> None:
    """The paper's Table II: 7 joints, ideal case, force control, two lock patterns."""
    from rtrkit.analysis.reproduce import TABLE2_TENSION_N, table2

    cases = table2()
    if as_json:
        print_json(
            {
                "tension_t1_n": TABLE2_TENSION_N,
                "cases": [
                    {
                        "case": c.case,
                        "locked": c.locked,
                        "theta_deg": c.theta_deg,
                        "paper_theta_deg": c.paper_theta_deg,
                    }
                    for c in cases
                ],
            }
        )
        return
    rows = []
    for j in range(7, 0, -1):
        row: list[object] = []
        for c in cases:
            row += [
                j,
                "Locked" if c.locked[j - 1] else "Free",
                f"{c.theta_deg[j - 1]:.2f}",
                f"{c.paper_theta_deg[j - 1]:.2f}",
            ]
        rows.append(row)
    cols = ["Joint No.", "State", "Angle (°)", "paper"]
    console.print(
        table(
            f"Table II — RTR follows the constant-curvature model (t1 at {TABLE2_TENSION_N} N, μ = 0); "
            "case 1 | case 2",
            cols + cols,
            rows,
        )
    )


@app.command()
def demo(
    out: Annotated[Path, typer.Option("--out", help="output folder")] = Path("rtr-demo"),
    robot: Annotated[str, typer.Option("--robot", help="robot preset or file")] = "paper-prototype",
    run_pack: Annotated[
        bool, typer.Option("--run/--no-run", help="run the plan on a simulated pack")
    ] = True,
    pack_speed: Annotated[
        float | None,
        typer.Option("--pack-speed", help="simulated pack's speed factor (default 10)"),
    ] = None,
    replay: Annotated[
        bool,
        typer.Option(
            "--replay/--no-replay",
            help="replay the plan in MuJoCo (the sim extra; ~2 s a round), forbid the steps "
            "below the certification margin in motion and plan again; report each step's "
            "dynamic clearance beside the quasi-static one",
        ),
    ] = True,
) -> None:
    """The main job: plan the paper's obstacle-avoidance demonstration end to end.

    Plans the time-phased steps (unlock, drive, lock) around the obstacle with the least
    execution time on the actuation-pack model, certifies every step collision-free at its
    equilibria and along its quasi-static path (snaps as jumps), compiles the motor
    program, re-simulates with friction, and writes plan.json, program.json,
    trajectory.png, animation.gif and one figure per step; with the sim extra (MuJoCo) it
    replays the plan dynamically, plans again around the steps that are not clear in motion
    and warns about any left (--no-replay skips it: certified quasi-statically only); then
    runs the plan on a simulated pack (pty, pyserial, journal) with a progress bar.
    """
    from rtrkit.cli.plan import (
        plan_and_motion_for_cli,
        print_plan,
        run_dynamic_check,
        write_outputs,
    )
    from rtrkit.planning.scenario import demo_scenario

    if pack_speed is not None and not run_pack:
        raise CommandError("--pack-speed is the simulated pack's speed; --no-run runs none")
    pack_speed = 10.0 if pack_speed is None else pack_speed
    if not pack_speed > 0:
        raise CommandError(f"--pack-speed {pack_speed:g}: must be > 0 (default 10)")
    from rtrkit.viz.plotting import plot_posture, plot_sequence

    sc = demo_scenario(robot)
    rb = sc.robot
    with replay_progress(f"planning {sc.name}") as on_progress:
        result, motion = plan_and_motion_for_cli(
            sc, statics=True, replay=replay, on_progress=on_progress
        )
    files = write_outputs(result, out, motion=motion)
    print_plan(result, run_dynamic_check(result, replay=replay, quiet=False))
    if not result.feasible:
        raise typer.Exit(code=1)
    state = sc.start
    postures = [(state.theta_rad, state.locked)]
    labels = ["start"]
    for i, st in enumerate(result.steps, start=1):
        plot_posture(
            rb,
            st.after.theta_rad,
            st.after.locked,
            out / f"step{i}.png",
            title=f"step {i}: unlock {','.join(str(j + 1) for j in st.unlock)}",
            ghosts=[(st.before.theta_rad, st.before.locked)],
            scenario=sc,
        )
        postures.append((st.after.theta_rad, st.after.locked))
        labels.append(f"after step {i}")
    plot_sequence(
        rb, postures, labels, out / "summary.png", title=f"{rb.name}: planned steps", scenario=sc
    )
    for k, v in files.items():
        console.print(f"{k}: {v}")
    console.print(f"figures written to {out.resolve()}/")
    if "animation" in files:
        console.print(
            f"[bold]animation of the whole motion: {Path(files['animation']).resolve()}[/]"
        )
    if run_pack:
        from rtrkit.cli.pack import report_run, run_plan

        console.print(f"running the plan on a simulated pack ({pack_speed:g}x speed) ...")
        res = run_plan(
            str(out),
            port=None,
            sim=True,
            speed=pack_speed,
            faults=None,
            journal_path=None,
            resume=False,
            robot=robot,
            progress=True,
            # --no-replay: the user chose a plan checked quasi-statically only; it runs on
            # the simulated pack, and the run's notes and journal say so
            accept_unverified=not replay,
        )
        report_run(res, str(out), as_json=False)
        if not res.completed:
            raise typer.Exit(code=1)


def _dump_yaml(data: dict) -> str:  # pragma: no cover - helper for users
    return yaml.safe_dump(data, sort_keys=False)
