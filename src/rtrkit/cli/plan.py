"""``rtr plan``: time-phased motion planning on the actuation pack model.

The planner certifies a plan *quasi-statically*: every step at its equilibria and along
its quasi-static path, an unlocked joint's snap taken as a jump to its free equilibrium.
That is what the printed line says it certified. The dynamics can do worse (a snapping
joint swings, its neighbours are thrown): when the ``sim`` extra (MuJoCo) is importable,
``rtr plan`` and ``rtr demo`` also replay the plan's motor program in MuJoCo
(:func:`rtrkit.sim.replay.replay`, as ``rtr simulate`` does; about 2 s) *in the loop*
(:func:`rtrkit.sim.certified.plan_certified`): a step whose dynamic clearance is below the
certification margin (half the planner's sample spacing) in any of the replays at the
robot file's joint damping ×1, ×0.1 and ×10 (``--replay-damping``) is forbidden and the
planner plans again, at most ``--replay-rounds`` times (default 8). The output gives each
step's least
dynamic clearance beside the quasi-static one (:func:`dynamic_check`) and says "every step
dynamically clear in the MuJoCo replay" only when that holds; otherwise a warning line per
step still below the margin (a report, not a refusal: the exit status stays 0).
``--no-replay`` skips the replay: the output then says the plan is certified
quasi-statically only.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

import typer

from rtrkit.cli._app import app
from rtrkit.cli._common import (
    console,
    err_console,
    print_json,
    replay_progress,
    table,
    to_jsonable,
)
from rtrkit.model.errors import CommandError, RtrError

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
    result: Plan,
    out: Path,
    *,
    animation: bool = True,
    progress: bool = True,
    motion: Any = None,
) -> dict[str, str]:
    """plan.json, program.json, trajectory.png and animation.gif into ``out`` (with the
    scenario.yaml and robot.yaml that ``rtr simulate`` reads the plan back with). With
    ``motion`` (the plan's replayed :class:`rtrkit.sim.motion.MotionSeries`) also
    motion.json, and the animation plays the replayed motion (the swing of the snaps)
    instead of the planner's jumps to equilibrium."""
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
    if motion is not None:
        from rtrkit.sim.motion import MOTION_FILE, write_motion

        files["motion"] = str(write_motion(motion, out / MOTION_FILE))
    else:
        (out / "motion.json").unlink(missing_ok=True)  # an older plan's motion
    files["trajectory"] = str(write_trajectory_figure(result, out / "trajectory.png"))
    if animation:
        if progress:
            from rich.progress import Progress

            with Progress(console=err_console, transient=True) as bar:
                task = bar.add_task(
                    "rendering the animation", total=len(motion_frames(result, motion=motion))
                )
                files["animation"] = str(
                    write_animation(
                        result,
                        out / "animation.gif",
                        on_frame=lambda: bar.advance(task),
                        motion=motion,
                    )
                )
        else:
            files["animation"] = str(write_animation(result, out / "animation.gif", motion=motion))
    return files


CERTIFIED = (
    "every step certified collision-free at its equilibria and along its quasi-static path "
    "(snaps as jumps)"
)
"""What the planner certified, in the words ``rtr plan`` and ``rtr demo`` print."""

SIM_MISSING = "the sim extra (mujoco) is not importable (pip install 'rtrkit[sim]')"

ReplayOption = Annotated[
    bool,
    typer.Option(
        "--replay/--no-replay",
        help="replay the plan in MuJoCo (the sim extra; ~2 s a round), forbid the steps below "
        "the certification margin in motion and plan again; report each step's dynamic "
        "clearance beside the quasi-static one",
    ),
]
ReplayDampingOption = Annotated[
    str | None,
    typer.Option(
        "--replay-damping",
        help="factors on the robot file's joint damping at which the plan is replayed, comma "
        "separated; a step must be clear in every replay (default 1,0.1,10)",
    ),
]
DEFAULT_REPLAY_ROUNDS = 8
"""re-plannings after the first plan (:data:`rtrkit.sim.certified.DEFAULT_ROUNDS`)."""
ReplayRoundsOption = Annotated[
    int | None,
    typer.Option(
        "--replay-rounds",
        help="most re-plannings after steps the replay rejects (0: replay and report only; "
        f"default {DEFAULT_REPLAY_ROUNDS})",
        min=0,
        max=100,
    ),
]


def _mujoco_problem() -> str | None:
    """None when MuJoCo imports, else why not."""
    try:
        import mujoco  # noqa: F401
    except (ImportError, OSError, RuntimeError) as exc:
        return f"{SIM_MISSING}: {exc}"
    return None


def dynamic_check(result: Plan, *, replay: bool = True) -> dict[str, Any]:
    """The plan replayed in MuJoCo (:func:`rtrkit.sim.replay.replay`, default options, as
    ``rtr simulate PLAN_FOLDER``): per step the least clearance of the dynamic trajectory
    beside the certified quasi-static one, and the steps whose dynamic clearance is below
    the certification margin (half the scenario's sample spacing) as ``unsafe_steps``.
    A plan of :func:`rtrkit.sim.certified.plan_certified` carries its last replay
    (``result.dynamic``): that is used (no second replay), with ``dynamically_certified``,
    ``rounds`` and ``reason`` from it.

    ``ran`` False with a ``reason`` when it did not run: ``replay`` False (``--no-replay``),
    no plan, MuJoCo not importable, or the replay refused the plan (its error)."""
    margin_m = 0.5 * result.scenario.planner.sample_spacing
    out: dict[str, Any] = {"ran": False, "margin_m": margin_m}
    if not result.feasible:
        return {**out, "reason": "no plan to replay"}
    if not replay:
        return {**out, "reason": "--no-replay"}
    rec = result.dynamic
    if rec is not None:
        if not rec["steps"]:
            return {**out, "reason": rec["reason"] or "no replay"}
        return {
            **out,
            "ran": True,
            "model": "the motor program replayed in MuJoCo in the planning loop "
            "(rtrkit.sim.certified: steps below margin_m forbidden, planned again); "
            "min_clearance_m: least clearance along each step's dynamic trajectory of the "
            "plan returned; unsafe_steps: below margin_m",
            "min_clearance_m": list(rec["min_clearance_m"]),
            "steps": list(rec["steps"]),
            "unsafe_steps": list(rec["unsafe_steps"]),
            "dynamically_certified": rec["dynamically_certified"],
            "rounds": rec["rounds"],
            "max_rounds": rec["max_rounds"],
            "first_total_time_s": rec["first_total_time_s"],
            "damping_factors": list(rec.get("damping_factors") or [1.0]),
            "least_clearance_by_damping_m": rec.get("least_clearance_by_damping_m"),
            "certification_reason": rec["reason"],
            "loop_planning_time_s": rec["planning_time_s"],
            "loop_replay_time_s": rec["replay_time_s"],
        }
    problem = _mujoco_problem()
    if problem is not None:
        return {**out, "reason": problem}
    from rtrkit.sim.replay import replay as run_replay

    try:
        res = run_replay(result)
    except RtrError as exc:
        return {**out, "reason": f"the replay failed: {exc}"}
    from rtrkit.sim.certified import step_records

    steps = step_records(res, margin_m)
    return {
        **out,
        "ran": True,
        "model": "the motor program replayed in MuJoCo (rtr simulate; snaps and drives as "
        "dynamics, frictionless, the robot file's dynamics); min_clearance_m: least clearance "
        "along each step's dynamic trajectory; unsafe_steps: below margin_m",
        "min_clearance_m": [s["min_clearance_m"] for s in steps],
        "steps": steps,
        "unsafe_steps": [s["step"] for s in steps if s["unsafe"]],
    }


def parse_damping_factors(text: str | None) -> tuple[float, ...] | None:
    """``--replay-damping 1,0.1,10`` as factors (None: the default); one line naming the
    option otherwise."""
    if text is None:
        return None
    try:
        values = [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise CommandError(
            f"--replay-damping {text!r}: give factors separated by commas, e.g. 1,0.1,10"
        ) from None
    from rtrkit.sim.certified import check_damping_factors

    try:
        return check_damping_factors(values)
    except CommandError as exc:
        raise CommandError(f"--replay-damping {text!r}: {exc}") from None


def plan_for_cli(
    scenario: Any,
    *,
    statics: bool,
    replay: bool,
    rounds: int = DEFAULT_REPLAY_ROUNDS,
    damping_factors: tuple[float, ...] | None = None,
) -> Plan:
    """The plan ``rtr plan`` and ``rtr demo`` print (:func:`plan_and_motion_for_cli`)."""
    return plan_and_motion_for_cli(
        scenario, statics=statics, replay=replay, rounds=rounds, damping_factors=damping_factors
    )[0]


def plan_and_motion_for_cli(
    scenario: Any,
    *,
    statics: bool,
    replay: bool,
    rounds: int = DEFAULT_REPLAY_ROUNDS,
    damping_factors: tuple[float, ...] | None = None,
    on_progress: Callable[[str, float, float], None] | None = None,
) -> tuple[Plan, Any]:
    """(plan, its replayed motion or None); ``on_progress`` is fed by the replays
    (:func:`rtrkit.cli._common.replay_progress`). With ``replay`` and MuJoCo importable,
    :func:`rtrkit.sim.certified.certify_plan` (the replay in the loop, ``rounds``
    re-plannings at most, at the joint damping factors ``damping_factors``, default
    ×1, ×0.1, ×10) and the :class:`rtrkit.sim.motion.MotionSeries` of the plan's replay at
    the robot file's damping; else :func:`rtrkit.planning.planner.plan` (quasi-static
    only) and None."""
    if replay and _mujoco_problem() is None:
        from rtrkit.sim.certified import DEFAULT_DAMPING_FACTORS, certify_plan
        from rtrkit.sim.motion import motion_series

        result, replayed = certify_plan(
            scenario,
            rounds=rounds,
            statics=statics,
            damping_factors=damping_factors or DEFAULT_DAMPING_FACTORS,
            on_progress=on_progress,
        )
        return result, (motion_series(replayed) if replayed is not None else None)
    from rtrkit.planning.planner import plan as run_plan

    return run_plan(scenario, statics=statics), None


def run_dynamic_check(result: Plan, *, replay: bool, quiet: bool) -> dict[str, Any]:
    """:func:`dynamic_check` with a status line unless ``quiet``."""
    if quiet or not replay or not result.feasible or result.dynamic is not None:
        return dynamic_check(result, replay=replay)
    with console.status(f"replaying {result.scenario.name} in MuJoCo ..."):
        return dynamic_check(result, replay=replay)


def dynamic_lines(dynamic: dict[str, Any]) -> list[str]:
    """What the output says about the dynamic check: whether it ran, and one warning line
    per unsafe step."""
    margin_mm = dynamic["margin_m"] * 1e3
    if not dynamic["ran"]:
        return [
            f"dynamic replay not run ({dynamic['reason']}): the plan is certified "
            "quasi-statically only, not checked in motion"
        ]
    lines = []
    for s in dynamic["steps"]:
        if not s["unsafe"]:
            continue
        c_mm = s["min_clearance_m"] * 1e3
        what = (
            f"passes {-c_mm:.2f} mm into an obstacle"
            if c_mm <= 0.0
            else f"comes within {c_mm:.2f} mm of an obstacle (the certification margin is "
            f"{margin_mm:.2f} mm)"
        )
        at = s.get("worst_damping_factor")
        where = f" at joint damping ×{at:g}" if at is not None else ""
        lines.append(
            f"[bold red]warning:[/] step {s['step']}: the dynamic replay{where} {what}; "
            "this plan is not safe in motion"
        )
    rounds = dynamic.get("rounds")
    if not lines:
        least = min(dynamic["min_clearance_m"], default=float("inf"))
        how = ""
        if rounds:
            how = (
                f"; after {rounds} re-planning round{'s' if rounds > 1 else ''} that forbade "
                f"the steps the replay rejected: {dynamic['first_total_time_s']:.2f} s on the "
                f"pack before, {dynamic['loop_planning_time_s']:.2f} s planning and "
                f"{dynamic['loop_replay_time_s']:.2f} s replay in all"
            )
        factors = dynamic.get("damping_factors") or [1.0]
        replays = (
            "the MuJoCo replay"
            if factors == [1.0]
            else "the MuJoCo replays at joint damping " + ", ".join(f"×{f:g}" for f in factors)
        )
        lines.append(
            f"every step dynamically clear in {replays} (margin {margin_mm:.2f} mm; "
            f"least clearance {least * 1e3:.2f} mm{how})"
        )
    elif dynamic.get("dynamically_certified") is False:
        lines.append(
            "[bold red]not dynamically certified:[/] " + str(dynamic["certification_reason"])
        )
    return lines


def step_clearances(result: Plan) -> list[Any]:
    """Per step the least clearance along its whole quasi-static motion, a true lower bound
    (:func:`rtrkit.planning.safety.step_clearance`: every unlock order, the drive; to
    1e-6 m): what the step table's "clear mm" shows. The certificate's own figure (plan.json
    ``steps[].min_clearance_m``) is the least of the sample cells it evaluated and can lie
    above it."""
    from rtrkit.planning.safety import step_clearance

    sc = result.scenario
    return [
        step_clearance(
            sc.model,
            s.before.theta_rad,
            s.snapped.theta_rad,
            s.after.theta_rad,
            sc.planner.sample_spacing,
        )
        for s in result.steps
    ]


def print_plan(result: Plan, dynamic: dict[str, Any] | None = None) -> None:
    """The step table and what was certified; ``dynamic`` (:func:`dynamic_check`) adds the
    dynamic clearance column and its lines."""
    sc = result.scenario
    if not result.feasible:
        console.print(f"[bold red]no plan[/] for {sc.name} on {sc.robot.name}: {result.reason}")
        if result.failure is not None:
            for line in result.failure.lines():
                console.print(f"  {line}", markup=False, highlight=False)
        return
    rows: list[list[Any]] = []
    safety = result.safety["steps"] if result.safety is not None else None
    dyn = dynamic["steps"] if dynamic is not None and dynamic["ran"] else None
    clear = step_clearances(result)
    for i, s in enumerate(result.steps, start=1):
        row = [
            i,
            (",".join(str(j + 1) for j in s.unlock) or "-") + ("*" if s.relax else ""),
            " ".join(f"{v * 1e3:+.2f}" for v in s.displacement_m),
            " ".join(_angle(v) for v in s.after.theta_deg),
            f"{s.duration_s:.2f}",
            f"{clear[i - 1].lower_bound_m * 1e3:.2f}",
        ]
        if dyn is not None:
            c_mm = dyn[i - 1]["min_clearance_m"] * 1e3
            row.append(f"{c_mm:.2f}" + (" [bold red]HIT[/]" if dyn[i - 1]["unsafe"] else ""))
        if safety is not None:
            row.append(_lock_failure_cell(safety[i - 1]))
        rows.append(row)
    cols = ["step", "unlock", "Δ t1 t2 t3 t4 (mm)", "θ after (°)", "s", "clear mm"]
    if dyn is not None:
        cols.append("dyn mm")
    if safety is not None:
        cols.append("lock fails: worst")
    console.print(
        table(
            f"{sc.name} on {sc.robot.name}: {len(result.steps)} steps, {result.total_time_s:.2f} s on the pack",
            cols,
            rows,
        )
    )
    relaxed = [(i, s) for i, s in enumerate(result.steps, start=1) if s.relax]
    if relaxed:
        console.print(
            "*: the step first pays out "
            + "; ".join(f"{'/'.join(f't{k + 1}' for k in s.relax)} (step {i})" for i, s in relaxed)
            + " with every joint locked, so the joints it unlocks snap under the spring "
            "instead of the held tension; the drive takes the slack up"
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
        f"planned in {result.planning_time_s:.2f} s ({how}); {CERTIFIED}, in any unlock order"
    )
    console.print(
        "clear mm: least clearance along the step's whole quasi-static motion (the snap in "
        "every unlock order, the drive), a lower bound"
    )
    if dynamic is not None:
        if dyn is not None:
            factors = dynamic.get("damping_factors") or [1.0]
            over = (
                ""
                if factors == [1.0]
                else ", the least over the replays at the robot file's joint damping "
                + ", ".join(f"×{f:g}" for f in factors)
            )
            console.print(
                "dyn mm: least clearance of the dynamic trajectory (MuJoCo replay, as "
                f"`rtr simulate`{over})"
            )
        for line in dynamic_lines(dynamic):
            console.print(line)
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
    replay: ReplayOption = True,
    replay_rounds: ReplayRoundsOption = None,
    replay_damping: ReplayDampingOption = None,
) -> None:
    """Plan unlock–drive–lock steps from the start to the goal around the obstacles.

    Minimises the execution time on the six-motor actuation pack model (step count breaks
    ties), certifies every step collision-free at its equilibria and along its quasi-static
    path (snaps in any unlock order as jumps, the drive, the lock), compiles the motor
    program, and writes plan.json, program.json, trajectory.png and animation.gif. With the
    sim extra (MuJoCo) it replays the plan dynamically, forbids the steps below the
    certification margin in motion and plans again (at most --replay-rounds times), and
    reports each step's dynamic clearance, warning about steps still below the margin
    (--no-replay skips it: certified quasi-statically only; the exit status does not
    change). Exit status 1 when there is no plan.
    """
    from rtrkit.planning.scenario import load_scenario

    if replay_rounds is not None and not replay:
        raise CommandError(
            f"--replay-rounds {replay_rounds}: the re-planning rounds of the MuJoCo replay; "
            "--no-replay runs none"
        )
    if replay_damping is not None and not replay:
        raise CommandError(
            f"--replay-damping {replay_damping}: the joint damping factors of the MuJoCo "
            "replay; --no-replay runs none"
        )
    factors = parse_damping_factors(replay_damping)
    rounds = DEFAULT_REPLAY_ROUNDS if replay_rounds is None else replay_rounds
    sc = load_scenario(scenario)

    def planned(on_progress: Callable[[str, float, float], None] | None = None) -> tuple[Plan, Any]:
        return plan_and_motion_for_cli(
            sc,
            statics=statics,
            replay=replay,
            rounds=rounds,
            damping_factors=factors,
            on_progress=on_progress,
        )

    if as_json:
        result, motion = planned()
    else:
        with replay_progress(f"planning {sc.name}") as on_progress:
            result, motion = planned(on_progress)
    if lock_failure and result.safety is None:
        from rtrkit.planning.safety import with_lock_failure

        result = with_lock_failure(result)
    folder = out if out is not None else Path("rtr-plan") / sc.name
    files = write_outputs(result, folder, animation=animation, progress=not as_json, motion=motion)
    dynamic = run_dynamic_check(result, replay=replay, quiet=as_json)
    if as_json:
        data = result.to_dict()
        if result.feasible:
            # the step table's "clear mm": a true lower bound along each step's motion
            data["step_clearance"] = [c.to_dict() for c in step_clearances(result)]
        data["dynamic_check"] = dynamic
        data["files"] = files
        print_json(data)
    else:
        print_plan(result, dynamic)
        for k, v in files.items():
            console.print(f"{k}: {v}")
    if not result.feasible:
        raise typer.Exit(code=1)
