"""``rtr run``, ``rtr pack ...``, ``rtr journal show``: drive the actuation pack.

``rtr run PLAN`` executes a plan's program on a pack (``--port DEVICE``) or on a simulated
pack started in this process on a pty (``--sim``), with a progress bar, a journal and a
safe stop. Exit status: 0 done, 1 safe stop, 2 bad input. pyserial and the pack modules
are imported inside the commands, so ``import rtrkit.cli`` stays light.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

import typer

from rtrkit.cli._app import app
from rtrkit.cli._common import console, err_console, print_json, table
from rtrkit.model.errors import CommandError

if TYPE_CHECKING:
    from rtrkit.model.robot import Robot
    from rtrkit.model.state import RobotState
    from rtrkit.pack.driver import Pack
    from rtrkit.pack.execute import RunResult

pack_app = typer.Typer(help="Talk to the actuation pack: serve a simulated one, manual control.")
journal_app = typer.Typer(help="Read run journals.")
app.add_typer(pack_app, name="pack")
app.add_typer(journal_app, name="journal")

PortOpt = Annotated[
    str | None, typer.Option("--port", help="serial device of the pack (e.g. /dev/ttyACM0)")
]
SimOpt = Annotated[
    bool, typer.Option("--sim", help="start a simulated pack in this process (on a pty)")
]
SpeedOpt = Annotated[
    float, typer.Option("--speed", help="simulated pack: clock speed factor (20 = 20x faster)")
]
RunSpeedOpt = Annotated[
    float | None,
    typer.Option(
        "--speed", help="simulated pack (--sim): clock speed factor (20 = 20x faster; default 1)"
    ),
]
FaultOpt = Annotated[
    list[str] | None,
    typer.Option(
        "--fault",
        help="simulated pack: inject a fault KIND[:joint=N][:after=K][:op=K]... (no-switch, "
        "stall, corrupt, drop, silent, reset, kill; repeatable). after=K: armed once the "
        "simulated pack completed K operations; op=K: the job's operation K only; stall, "
        "silent, reset, kill fire once, no-switch fails every later winding on its pulley, "
        "corrupt/drop strike every byte; kill: the pack's process sends itself SIGKILL "
        "half-way through the operation (rtr pack serve only); a fault that cannot fire "
        "(a joint out of range or never operated) is refused",
    ),
]


@contextlib.contextmanager
def open_pack(
    port: str | None,
    sim: bool,
    robot: Robot,
    *,
    start: RobotState | None = None,
    speed: float = 1.0,
    faults: list[str] | None = None,
    ack_timeout_s: float = 0.2,
    sim_state: Path | None = None,
    sim_restore: bool = False,
) -> Iterator[tuple[Pack, str]]:
    """A :class:`Pack` on ``port`` or on an in-process simulated pack; (pack, port label).
    ``sim_state``: the simulated pack's state file (its non-volatile memory), read when
    ``sim_restore`` (a resume), otherwise written afresh."""
    from rtrkit.pack.driver import Pack
    from rtrkit.pack.sim import FaultSpec, PackSimulator

    if port is not None and sim:
        raise CommandError("give --port DEVICE (a pack) or --sim (a simulated pack), not both")
    if port is None and not sim:
        raise CommandError("give --port DEVICE (a pack) or --sim (a simulated pack)")
    if faults and not sim:
        raise CommandError("--fault needs --sim (faults are injected into the simulated pack)")
    if port is not None:
        if not Path(port).exists():
            raise CommandError(f"--port {port}: no such device")
        with Pack(port, ack_timeout_s=ack_timeout_s) as pk:
            yield pk, port
        return
    specs = [FaultSpec.parse(f) for f in faults or []]
    if any(f.kind == "kill" for f in specs):
        raise CommandError(
            "--fault kill cuts the power of the simulated pack's own process; with --sim the "
            "pack runs inside rtr run: serve it with `rtr pack serve --fault kill...` and run "
            "with --port"
        )
    check_fault_joints(specs, robot)
    if sim_restore and sim_state is not None and not sim_state.is_file():
        raise CommandError(
            f"--resume --sim: the simulated pack's state {sim_state} does not exist (the run "
            "to resume did not use --sim with this journal)"
        )
    with PackSimulator(
        robot,
        start_state=start,
        speed=speed,
        faults=specs,
        state=sim_state,
        fresh=not sim_restore,
    ) as simulator:
        with Pack(simulator.device, ack_timeout_s=ack_timeout_s) as pk:
            yield pk, f"simulated pack on {simulator.device} (speed {speed:g})"


def check_fault_joints(specs: list[Any], robot: Robot) -> None:
    """Refuse a ``--fault`` whose ``joint=N`` is not one of the robot's joints."""
    for f in specs:
        if f.joint is not None and not 1 <= f.joint <= robot.n_joints:
            raise CommandError(
                f"--fault {f.text}: joint={f.joint} does not exist; {robot.name} has joints "
                f"1..{robot.n_joints}"
            )


def sim_state_path(journal: Path) -> Path:
    """Where ``rtr run --sim`` keeps its simulated pack's state: beside the journal."""
    return journal.with_name(f"{journal.stem}.pack-state.json")


def resume_command(
    plan: str,
    *,
    port: str | None,
    sim: bool,
    speed: float,
    journal: Path | None,
    robot: str | None,
    ack_timeout_s: float,
    accept_unverified: bool = False,
) -> str:
    """The command that resumes this run, complete: run literally, it finds the same pack
    (``--port``, or the simulated pack's saved state with ``--sim``) and journal (and says
    ``--accept-unverified`` again when the run did)."""
    import shlex

    argv = ["rtr", "run", plan]
    if port is not None:
        argv += ["--port", port]
    if sim:
        argv += ["--sim"] + (["--speed", f"{speed:g}"] if speed != 1.0 else [])
    if journal is not None:
        argv += ["--journal", str(journal)]
    if robot is not None:
        argv += ["--robot", robot]
    if ack_timeout_s != 0.2:
        argv += ["--ack-timeout", f"{ack_timeout_s:g}"]
    if accept_unverified:
        argv.append("--accept-unverified")
    argv.append("--resume")
    return shlex.join(argv)


class RunView:
    """The browser viewer following a run (``rtr run --view``): the plan's posture and lock
    states at the pack time of the operation the pack is on (``on_progress``'s time left,
    subtracted from the program's total). The pack reports motors and switches, not the
    posture; what is drawn is the plan's, on the pack's clock. ``close()`` stops it."""

    def __init__(self, plan_dir: Path, total_s: float, port: int = 8080) -> None:
        from rtrkit.viz.viewer import Viewer

        if not (plan_dir / "plan.json").is_file():
            raise CommandError(
                f"--view: {plan_dir} holds no plan.json; the viewer draws a plan's postures "
                "(give the plan folder, not a program alone)"
            )
        self.viewer = Viewer(str(plan_dir), port=port)
        if self.viewer.target.kind != "plan":
            self.viewer.close()
            raise CommandError(f"--view: {plan_dir} is not a plan folder")
        self.total_s = total_s
        self.updates = 0
        self.time_s = 0.0

    @property
    def url(self) -> str:
        return str(self.viewer.url)

    def at(self, left_s: float) -> None:
        """Draw the plan at ``total − left_s`` of pack time."""
        self.time_s = max(self.total_s - float(left_s), 0.0)
        self.viewer.show_time(self.time_s)
        self.updates += 1

    def summary(self) -> dict[str, Any]:
        return {"url": self.url, "updates": self.updates, "time_s": self.time_s}

    def close(self) -> None:
        self.viewer.close()


def run_plan(
    plan: str,
    *,
    port: str | None,
    sim: bool,
    speed: float,
    faults: list[str] | None,
    journal_path: Path | None,
    resume: bool,
    robot: str | None,
    progress: bool,
    ack_timeout_s: float = 0.2,
    view: dict[str, Any] | None = None,
    accept_unverified: bool = False,
) -> RunResult:
    """Load, connect, execute with a progress bar; the library does the work. With ``view``
    (a dict), the browser viewer follows the run (:class:`RunView`) and its summary (URL,
    updates, last pack time drawn) is put in ``view``; the viewer stops with the run.

    A plan whose dynamic check (``plan.json`` → ``dynamic_certification``) failed or was
    not run is refused (:class:`CommandError`, naming the step and its dynamic clearance)
    unless ``accept_unverified``; the session's journal record says which
    (:func:`verification_record`)."""
    from rtrkit.pack.execute import load_run_input

    inp = load_run_input(plan, robot)
    record = verification_record(plan, inp.plan, accept_unverified=accept_unverified)
    jpath = journal_path if journal_path is not None else inp.plan_dir / "journal.sqlite"
    if resume and not jpath.is_file():
        raise CommandError(f"--resume: journal {jpath} does not exist (give --journal FILE)")
    if faults and sim:
        check_plan_faults(faults, inp, resume=resume)
    again = resume_command(
        plan,
        port=port,
        sim=sim,
        speed=speed,
        journal=journal_path,
        robot=robot,
        ack_timeout_s=ack_timeout_s,
        accept_unverified=accept_unverified,
    )
    if view is None:
        res = _execute(
            inp, jpath, port, sim, speed, faults, resume, progress, ack_timeout_s, None, record
        )
        res.resume_command = again
        return _noted(res, record)
    watcher = RunView(inp.plan_dir, float(inp.program.get("total_time_s", 0.0)) or 1.0)
    err_console.print(f"viewer: {watcher.url} (follows the run; stops with it)")
    try:
        res = _execute(
            inp, jpath, port, sim, speed, faults, resume, progress, ack_timeout_s, watcher, record
        )
        res.resume_command = again
        if res.completed:
            watcher.at(0.0)
        view.update(watcher.summary())
        return _noted(res, record)
    finally:
        watcher.close()


def verification_record(
    plan: str, data: dict[str, Any] | None, *, accept_unverified: bool
) -> dict[str, Any]:
    """The dynamic verification of the plan ``data`` (a parsed plan.json, None for a
    program alone; :func:`rtrkit.pack.verification.dynamic_verification`) as the journal
    records it (``accepted_unverified`` True when it is not verified and
    ``--accept-unverified`` ran it anyway). Not verified and not accepted: one
    :class:`CommandError` line naming the step and its dynamic clearance, or why the check
    did not run."""
    from rtrkit.pack.verification import dynamic_verification

    verdict = dynamic_verification(data)
    if not verdict.verified and not accept_unverified:
        raise CommandError(
            f"{plan}: not run: {verdict.reason}; re-plan it with the MuJoCo replay (rtr plan, "
            "the sim extra) or give --accept-unverified to run it anyway (the journal records it)"
        )
    return {**verdict.to_dict(), "accepted_unverified": not verdict.verified}


def _noted(res: RunResult, record: dict[str, Any]) -> RunResult:
    """Say in the run's notes that an unverified plan ran by --accept-unverified."""
    if record["accepted_unverified"]:
        res.notes.append(
            f"--accept-unverified: ran a plan that is not dynamically verified ({record['reason']}); "
            "the journal's session records it"
        )
    return res


def check_plan_faults(faults: list[str], inp: Any, *, resume: bool) -> None:
    """Refuse a ``--fault`` that this plan can never fire (a joint it never operates, an
    ``after=K`` past its last operation): a fault test that injects nothing would end as a
    clean run, exit 0, and read as a fault handled."""
    from rtrkit.pack.execute import expand_program
    from rtrkit.pack.faults import FaultSpec, never_fires

    ops = expand_program(inp.robot, inp.program)
    for text in faults:
        spec = FaultSpec.parse(text)
        if spec.joint is not None and not 1 <= spec.joint <= inp.robot.n_joints:
            continue  # refused by open_pack, naming the range
        why = never_fires(spec, ops, count_after=not resume)
        if why:
            raise CommandError(f"--fault {text}: never fires on this plan: {why}")


def _execute(
    inp: Any,
    jpath: Path,
    port: str | None,
    sim: bool,
    speed: float,
    faults: list[str] | None,
    resume: bool,
    progress: bool,
    ack_timeout_s: float,
    watcher: RunView | None = None,
    verification: dict[str, Any] | None = None,
) -> RunResult:
    from rich.progress import BarColumn, Progress, TextColumn

    from rtrkit.pack.execute import execute
    from rtrkit.pack.journal import Journal

    total = float(inp.program.get("total_time_s", 0.0)) or 1.0
    with (
        Journal(jpath, verification=verification) as journal,
        open_pack(
            port,
            sim,
            inp.robot,
            start=inp.start,
            speed=speed,
            faults=faults,
            ack_timeout_s=ack_timeout_s,
            sim_state=sim_state_path(jpath) if sim else None,
            sim_restore=resume,
        ) as (pk, label),
    ):
        if not progress:
            follow = None if watcher is None else (lambda op, left_s: watcher.at(left_s))
            return execute(pk, inp, journal, resume=resume, on_progress=follow, port_label=label)
        with Progress(
            TextColumn("[bold]{task.description}"),
            BarColumn(),
            TextColumn("{task.fields[left]}"),
            console=err_console,
            transient=False,
        ) as bar:
            task = bar.add_task("connecting", total=total, left="")
            steps = max((int(c["step"]) for c in inp.program["commands"]), default=0)

            def on_progress(op: Any, left_s: float) -> None:
                if watcher is not None:
                    watcher.at(left_s)
                wall_left = left_s / max(pk.speed, 1e-9)
                bar.update(
                    task,
                    completed=total - left_s,
                    description=f"step {op.step}/{steps}: {op.label:<24}",
                    left=f"{wall_left:6.1f} s left",
                )

            res = execute(
                pk, inp, journal, resume=resume, on_progress=on_progress, port_label=label
            )
            if res.completed:
                bar.update(task, completed=total, description=f"done: {steps} steps", left="")
        return res


@app.command("run")
def run_command(
    plan: Annotated[str, typer.Argument(help="plan folder, its plan.json, or a program.json")],
    port: PortOpt = None,
    sim: SimOpt = False,
    speed: RunSpeedOpt = None,
    fault: FaultOpt = None,
    journal: Annotated[
        Path | None,
        typer.Option(
            "--journal",
            help="journal file (default journal.sqlite beside the plan); a run adds its job "
            "and session to it, never truncates it",
        ),
    ] = None,
    resume: Annotated[
        bool,
        typer.Option(
            "--resume",
            help="continue a stopped or killed run from its journal (with --sim: the "
            "simulated pack powers up from its state beside the journal)",
        ),
    ] = False,
    robot: Annotated[
        str | None, typer.Option("--robot", help="robot (default: the plan's)")
    ] = None,
    ack_timeout: Annotated[
        float, typer.Option("--ack-timeout", help="seconds to wait for an acknowledgement")
    ] = 0.2,
    view: Annotated[
        bool,
        typer.Option(
            "--view",
            help="follow the run in the browser viewer (the plan's posture at the pack's time; "
            "port 8080 or the next free one); it stops with the run",
        ),
    ] = False,
    accept_unverified: Annotated[
        bool,
        typer.Option(
            "--accept-unverified",
            help="run a plan whose dynamic check (the MuJoCo replay of rtr plan) failed or was "
            "not run (--no-replay); refused without it; the journal's session records it",
        ),
    ] = False,
    record_mcap: Annotated[
        Path | None,
        typer.Option(
            "--record",
            help="also write the run as MCAP with ROS 2 types (joint states with lock states, "
            "link frames, the pack's operations; docs/capture.md#recordings)",
        ),
    ] = None,
    as_json: Annotated[bool, typer.Option("--json", help="print the result as JSON")] = False,
) -> None:
    """Execute a plan on the actuation pack (or a simulated one), journaling every frame.

    Refuses a plan whose dynamic check failed or was not run (plan.json's
    dynamic_certification), naming the step and its dynamic clearance, unless
    --accept-unverified (then the journal's session records it). Exit status: 0 the plan is
    done; 1 a safe stop (fault, lost link, Ctrl-C), with the bending motors holding, no joint
    unlocked, and a message saying what to do, ending with the complete command that resumes
    the run; 2 bad input.
    """
    if speed is not None and not sim:
        raise CommandError("--speed is the simulated pack's clock: it needs --sim")
    speed = 1.0 if speed is None else speed
    if not speed > 0:
        raise CommandError(f"--speed {speed}: must be > 0")
    if not ack_timeout > 0:
        raise CommandError(f"--ack-timeout {ack_timeout}: must be > 0 s (default 0.2)")
    if record_mcap is not None and record_mcap.is_dir():
        raise CommandError(f"--record {record_mcap}: is a folder; give a file name (run.mcap)")
    shown: dict[str, Any] = {}  # the viewer's summary, with --view
    res = run_plan(
        plan,
        port=port,
        sim=sim,
        speed=speed,
        faults=fault,
        journal_path=journal,
        resume=resume,
        robot=robot,
        progress=not as_json,
        ack_timeout_s=ack_timeout,
        view=shown if view else None,
        accept_unverified=accept_unverified,
    )
    if record_mcap is not None:
        from rtrkit.pack.execute import load_run_input
        from rtrkit.pack.recording import record_run

        inp = load_run_input(plan, robot)
        record_run(record_mcap, res.journal, inp.robot, inp.plan)
        if not as_json:
            console.print(f"recording: {record_mcap}")
    report_run(res, plan, as_json=as_json, view=shown)
    if not res.completed:
        raise typer.Exit(code=1)


def report_run(
    res: RunResult, plan: str, *, as_json: bool, view: dict[str, Any] | None = None
) -> None:
    from rtrkit.pack.execute import safe_stop_message

    if as_json:
        print_json({**res.to_dict(), **({"view": view} if view else {})})
        return
    for n in res.notes:
        console.print(f"note: {n}")
    if res.completed:
        console.print(
            f"done: {res.steps_total} steps, {res.ops_total} operations, "
            f"{res.pack_time_s:.2f} s of pack time in {res.wall_time_s:.2f} s; "
            f"locked joints {', '.join(map(str, res.locked)) or 'none'}; "
            f"{res.retransmissions} retransmissions"
        )
        console.print(f"journal: {res.journal}")
    else:
        # plain: no wrapping, no markup (its next: line is a command to copy)
        typer.echo(safe_stop_message(res, plan), err=True)


# ---- rtr pack ... -------------------------------------------------------------------------------


@pack_app.command("serve")
def serve_command(
    robot: Annotated[str, typer.Argument(help="robot preset or file")],
    speed: SpeedOpt = 1.0,
    fault: FaultOpt = None,
    link: Annotated[
        Path | None, typer.Option("--link", help="also make this symlink to the pty")
    ] = None,
    start: Annotated[
        str | None,
        typer.Option("--start", help="start in a plan's start posture (plan folder or plan.json)"),
    ] = None,
    op_log: Annotated[
        Path | None, typer.Option("--op-log", help="write the operation log (JSON lines) here")
    ] = None,
    state_file: Annotated[
        Path | None,
        typer.Option(
            "--state",
            help="the pack's non-volatile memory (job, op_done, locks, motors; JSON, written "
            "atomically); powers up from it if it exists (default LINK.state.json beside "
            "--link; none without --link)",
        ),
    ] = None,
    fresh: Annotated[
        bool,
        typer.Option("--fresh", help="power up a new pack, overwriting the --state file"),
    ] = False,
    firmware: Annotated[
        bool,
        typer.Option(
            "--firmware",
            help="serve the reference firmware (firmware/) built for ROBOT, run on a "
            "simulated ATmega2560 (simavr) in real time; --state is then a folder (EEPROM "
            "image, mechanism; default LINK.firmware beside --link)",
        ),
    ] = False,
) -> None:
    """Serve a simulated pack on a pseudo-terminal until interrupted (SIGINT/SIGTERM).

    Its non-volatile memory outlives the process (``--state``): a pack killed (a power
    loss) and served again on the same file powers up where it was, and ``rtr run PLAN
    --port LINK --resume`` continues the job. With ``--firmware`` the pack is the reference
    firmware's compiled image in the simavr harness (docs/firmware.md)."""
    import signal
    import threading

    from rtrkit.cli._common import get_robot
    from rtrkit.pack.sim import FaultSpec, PackSimulator

    rb = get_robot(robot)
    if firmware:
        _serve_firmware(rb, robot, speed, fault, link, start, op_log, state_file, fresh)
        return
    if link is not None and link.exists() and not link.is_symlink():
        raise CommandError(f"--link {link}: exists and is not a symlink; give a new path")
    if op_log is not None and op_log.is_dir():
        raise CommandError(f"--op-log {op_log}: is a folder; give a file name")
    state = None
    if start is not None:
        from rtrkit.pack.execute import load_run_input

        inp = load_run_input(start, robot)
        state = inp.start
    specs = [FaultSpec.parse(f) for f in fault or []]
    check_fault_joints(specs, rb)
    if state_file is None and link is not None:
        state_file = link.with_name(f"{link.name}.state.json")
    if fresh and state_file is None:
        raise CommandError("--fresh overwrites the --state file: give --state or --link")
    stop = threading.Event()

    def handler(signum: int, frame: object) -> None:
        stop.set()

    signal.signal(signal.SIGTERM, handler)
    signal.signal(signal.SIGINT, handler)
    with PackSimulator(
        rb,
        start_state=state,
        speed=speed,
        faults=specs,
        op_log=op_log,
        link=link,
        state=state_file,
        fresh=fresh,
    ) as simulator:
        print(simulator.device, flush=True)
        if link is not None:
            err_console.print(f"simulated {rb.name} pack on {simulator.device} (link {link})")
        if simulator.restored:
            err_console.print(
                f"powered up from {state_file}: job {simulator.job or '-'}, op_done "
                f"{simulator.op_done}, locks {''.join(simulator.locks)}"
                + (f", fault {simulator.fault}" if simulator.fault != "NONE" else "")
            )
        while not stop.wait(0.2):
            pass


def _serve_firmware(
    rb: Robot,
    robot: str,
    speed: float,
    fault: list[str] | None,
    link: Path | None,
    start: str | None,
    op_log: Path | None,
    state_dir: Path | None,
    fresh: bool,
) -> None:
    """``rtr pack serve --firmware``: the firmware image in the simavr harness on a pty."""
    import signal
    import tempfile
    import threading

    from rtrkit.model.errors import PackError
    from rtrkit.pack.firmware import FirmwarePack, harness_faults
    from rtrkit.pack.sim import FaultSpec

    if speed != 1.0:
        raise CommandError(
            f"--speed {speed:g} with --firmware: the firmware runs in real time on the "
            "simulated AVR (its clock is the CPU's cycles); leave --speed out"
        )
    if link is not None and link.exists() and not link.is_symlink():
        raise CommandError(f"--link {link}: exists and is not a symlink; give a new path")
    if op_log is not None and op_log.is_dir():
        raise CommandError(f"--op-log {op_log}: is a folder; give a file name")
    specs = [FaultSpec.parse(f) for f in fault or []]
    check_fault_joints(specs, rb)
    if state_dir is None and link is not None:
        state_dir = link.with_name(f"{link.name}.firmware")
    if fresh and state_dir is None:
        raise CommandError("--fresh starts the --state folder over: give --state or --link")
    if state_dir is not None and state_dir.exists() and not state_dir.is_dir():
        raise CommandError(f"--state {state_dir} with --firmware: is a file; give a folder")
    state = None
    if start is not None:
        from rtrkit.pack.execute import load_run_input

        state = load_run_input(start, robot).start
    try:
        args = harness_faults(specs, rb)
    except PackError as exc:
        raise CommandError(str(exc)) from None
    folder = state_dir or Path(tempfile.mkdtemp(prefix="rtr-firmware-"))
    stop = threading.Event()

    def handler(signum: int, frame: object) -> None:
        stop.set()

    signal.signal(signal.SIGTERM, handler)
    signal.signal(signal.SIGINT, handler)
    pk = FirmwarePack(
        rb, folder, link=link, faults=args, fresh=fresh, start_state=state, op_log=op_log
    )
    try:
        pk.start()
    except PackError as exc:
        raise CommandError(str(exc)) from None
    try:
        print(pk.device, flush=True)
        err_console.print(
            f"firmware for {rb.name} on a simulated ATmega2560, pty {pk.device}"
            + (f" (link {link})" if link is not None else "")
            + f"; EEPROM and mechanism in {folder}"
        )
        while not stop.wait(0.2):
            if pk.proc is None or pk.proc.poll() is not None:
                raise CommandError(f"the simavr harness stopped; see {pk.log_path}")
    finally:
        pk.stop()


def _manual(port: str | None, sim: bool, robot: str, body: Any) -> Any:
    from rtrkit.cli._common import get_robot

    rb = get_robot(robot)
    with open_pack(port, sim, rb) as (pk, _):
        pk.hello(rb)
        return body(pk, rb)


RobotOpt = Annotated[str, typer.Option("--robot", help="robot preset or file of the pack")]


@pack_app.command("status")
def pack_status(
    port: PortOpt = None,
    sim: SimOpt = False,
    robot: RobotOpt = "paper-prototype",
    as_json: Annotated[bool, typer.Option("--json", help="print JSON")] = False,
) -> None:
    """The pack's state: motor positions, switches, lock states, fault."""
    st = _manual(port, sim, robot, lambda pk, rb: pk.status())
    if as_json:
        print_json(st.to_dict())
        return
    d = st.to_dict()
    rows: list[tuple[str, Any]] = [
        (k, "-" if v is None else v)
        for k, v in d.items()
        if k not in ("motor_positions_m", "locked", "free", "uncertain")
    ]
    rows += [(f"{k} (mm)", f"{v * 1e3:+.4f}") for k, v in d["motor_positions_m"].items()]
    rows += [(k, ", ".join(map(str, d[k])) or "-") for k in ("locked", "free", "uncertain")]
    console.print(table("pack status", ["field", "value"], rows))


def _wind(pk: Pack, rb: Robot, joint: int, action: str) -> str:
    from rtrkit.pack.execute import LIMIT_FACTOR
    from rtrkit.pack.program import pulley_index

    if not 1 <= joint <= rb.n_joints:
        raise CommandError(f"joint {joint} does not exist; {rb.name} has joints 1..{rb.n_joints}")
    p = pulley_index(rb, joint - 1, action) + 1
    st = pk.status()
    if st.state in ("fault", "estop"):
        pk.clear()
    if st.rail is None:
        pk.home()
    pk.rail(p)
    w = rb.actuation.winding
    pk.wind(p, LIMIT_FACTOR * w.trigger_travel, 10.0)
    pk.slack(p, w.slack_travel)
    return pk.status().locks


@pack_app.command("unlock")
def pack_unlock(
    joint: Annotated[int, typer.Argument(help="joint number (1-based)")],
    port: PortOpt = None,
    sim: SimOpt = False,
    robot: RobotOpt = "paper-prototype",
) -> None:
    """Unlock one joint (rail to its unlock pulley, wind until the switch closes, slacken)."""
    locks = _manual(port, sim, robot, lambda pk, rb: _wind(pk, rb, joint, "unlock"))
    console.print(f"joint {joint} unlocked; lock states now {locks}")


@pack_app.command("lock")
def pack_lock(
    joint: Annotated[int, typer.Argument(help="joint number (1-based)")],
    port: PortOpt = None,
    sim: SimOpt = False,
    robot: RobotOpt = "paper-prototype",
) -> None:
    """Lock one joint."""
    locks = _manual(port, sim, robot, lambda pk, rb: _wind(pk, rb, joint, "lock"))
    console.print(f"joint {joint} locked; lock states now {locks}")


@pack_app.command("bend")
def pack_bend(
    moves: Annotated[list[str], typer.Argument(help="tendon moves, e.g. t2=+1mm t1=-0.5mm")],
    port: PortOpt = None,
    sim: SimOpt = False,
    robot: RobotOpt = "paper-prototype",
    absolute: Annotated[
        bool, typer.Option("--absolute", help="positions from straight, not changes")
    ] = False,
) -> None:
    """Move bending motors (changes from where they are, or --absolute positions)."""
    from rtrkit.cli._common import parse_tendon_values
    from rtrkit.pack.program import bend_time

    delta = parse_tendon_values(moves, option="bend", kind="length")

    def body(pk: Pack, rb: Robot) -> tuple[float, ...]:
        st = pk.status()
        target = list(st.motor_m)
        for k, v in delta.items():
            target[k] = v if absolute else target[k] + v
        if any(abs(v) > 0.05 for v in target):
            raise CommandError(f"bend: target {target} m beyond ±50 mm of tendon")
        import numpy as np

        dur = float(bend_time(rb, np.asarray(target) - np.asarray(st.motor_m)))
        pk.bend(target, dur)
        return pk.status().motor_m

    pos = _manual(port, sim, robot, body)
    console.print(
        "bending motors now at "
        + ", ".join(f"t{i + 1}={v * 1e3:+.4f}mm" for i, v in enumerate(pos))
    )


# ---- rtr journal show ---------------------------------------------------------------------------


@journal_app.command("show")
def journal_show(
    file: Annotated[Path, typer.Argument(help="journal file (journal.sqlite)")],
    as_json: Annotated[bool, typer.Option("--json", help="print JSON")] = False,
) -> None:
    """The run journal: every job and every session in it, the latest job's confirmed
    operations, frame counts."""
    from rtrkit.pack.journal import open_existing

    with open_existing(file) as j:
        data = j.summary()
        ops = j.confirmed()
    if as_json:
        data["ops"] = list(ops.values())
        print_json(data)
        return
    meta = data["meta"]
    console.print(
        f"journal {file}: {len(data['jobs'])} job(s), {len(data['sessions'])} session(s); "
        f"latest job {meta.get('job')}, program {meta.get('program')} "
        f"({meta.get('robot')}); {data['ops_confirmed']} of {data['ops_total']} operations confirmed"
    )
    console.print(
        table(
            "jobs",
            ["job", "program", "robot", "sessions", "confirmed", "operations"],
            [
                (
                    jb["job"],
                    jb["program"],
                    jb["robot"],
                    jb["sessions"],
                    jb["ops_confirmed"],
                    jb["ops_total"],
                )
                for jb in data["jobs"]
            ],
        )
    )
    console.print(
        table(
            "sessions",
            ["id", "job", "kind", "outcome", "verified", "retransmissions", "bad frames", "fault"],
            [
                (
                    s["id"],
                    s["job"] or "-",
                    s["kind"],
                    s["outcome"] or "(killed)",
                    _verified_cell(s.get("verification")),
                    s["retransmissions"],
                    s["bad_frames"],
                    (s["fault"] or {}).get("code", "") if s["fault"] else "",
                )
                for s in data["sessions"]
            ],
        )
    )
    if any((s.get("verification") or {}).get("accepted_unverified") for s in data["sessions"]):
        console.print(
            "verified: the plan's dynamic check as the run found it; 'no (why), accepted': not "
            "verified, run by --accept-unverified"
        )
    console.print(
        table(
            f"operations of job {meta.get('job')}",
            ["op", "step", "label", "by", "pack s"],
            [
                (o["op"], o["step"], o["label"], o["confirmed_by"], o["pack_time_s"] or 0.0)
                for o in ops.values()
            ],
        )
    )
    fr = data["frames"]
    console.print(
        f"frames: {fr['tx']} sent ({fr['retransmit']} retransmissions), {fr['rx']} received "
        f"({fr['bad']} bad)"
    )


def _verified_cell(rec: dict[str, Any] | None) -> str:
    """A session's verification for the sessions table ('-': not recorded)."""
    if not rec:
        return "-"
    if rec.get("verified"):
        return "yes"
    return f"no ({rec.get('status')}), accepted" if rec.get("accepted_unverified") else "no"
