"""``rtr view``: the browser viewer (viser) of a robot, a scenario or a plan."""

from __future__ import annotations

import signal
import time
from pathlib import Path
from typing import Annotated, Any

import typer

from rtrkit.cli._app import app
from rtrkit.cli._common import err_console


@app.command("view")
def view_command(
    target: Annotated[
        str,
        typer.Argument(
            help="robot preset or file, built-in scenario or scenario file, or a plan folder "
            "/ plan.json (as rtr plan and rtr demo write them)"
        ),
    ],
    host: Annotated[
        str,
        typer.Option("--host", help="address to listen on; anything but loopback exposes it"),
    ] = "127.0.0.1",
    port: Annotated[
        int,
        typer.Option(
            "--port", help="port (viser's default 8080; the next free one if taken; 0: any)"
        ),
    ] = 8080,
    workspace: Annotated[
        bool, typer.Option("--workspace", help="draw the reachable workspace")
    ] = False,
    compare: Annotated[
        list[str] | None,
        typer.Option(
            "--compare",
            help="also draw another robot's workspace, e.g. tdr:3,3 (joints per segment); "
            "repeatable; implies --workspace",
        ),
    ] = None,
    step: Annotated[
        str | None,
        typer.Option(
            "--step",
            help="workspace grid step, e.g. 0.5mm (default: length/120 planar, length/30 spatial)",
        ),
    ] = None,
    status_file: Annotated[
        Path | None,
        typer.Option(
            "--status-file",
            help="write a JSON status (URL, connected clients, scene nodes) here, rewritten "
            "whenever a browser connects or leaves",
        ),
    ] = None,
) -> None:
    """Show TARGET in the browser: links, joints by lock state, tendons, obstacles, frames.

    A robot or scenario gets controls for each joint's lock and each tendon's tension or
    displacement (every change re-solves the statics); a plan gets a timeline over the
    pack's clock with play, the phase, the swept tip path and the statics-predicted
    posture. Prints the URL and serves until Ctrl-C.
    """
    from rtrkit.cli._common import parse_length_m
    from rtrkit.model.errors import CommandError
    from rtrkit.viz.viewer import Viewer, check_host, is_loopback

    step_m = parse_length_m(step, what="--step") if step is not None else None
    if step_m is not None and step_m <= 0:
        raise CommandError(f"--step {step}: the grid step must be > 0")
    if step_m is not None and not (workspace or compare):
        raise CommandError("--step is the workspace's grid step; give --workspace (or --compare)")
    if not 0 <= port <= 65535:
        raise CommandError(f"--port {port}: valid range is 0..65535 (0: any free port)")
    if status_file is not None and status_file.is_dir():
        raise CommandError(f"--status-file {status_file}: is a folder; give a file name")
    check_host(host)
    if not is_loopback(host):
        err_console.print(
            f"[bold yellow]warning:[/] listening on {host}: anyone who can reach this machine "
            "on that address can see and move the viewer (no authentication)"
        )
    with err_console.status("starting the viewer ..."):
        viewer = Viewer(
            target,
            host=host,
            port=port,
            workspace=workspace,
            compare=compare or (),
            workspace_step_m=step_m,
            status_file=status_file,
        )
    stop = {"now": False}

    def on_term(_sig: int, _frame: Any) -> None:
        stop["now"] = True

    # Ctrl-C (SIGINT) and SIGTERM both stop the server cleanly (also where the shell started
    # the command in the background with SIGINT ignored)
    old = {sig: signal.signal(sig, on_term) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        moved = f" (port {port} was taken)" if port and viewer.port != port else ""
        print(f"rtr view: {viewer.target.kind} {viewer.target.name!r} at {viewer.url}{moved}")
        print("press Ctrl-C to stop", flush=True)
        while not stop["now"]:
            time.sleep(0.2)
    except KeyboardInterrupt:
        pass
    finally:
        for sig, handler in old.items():
            signal.signal(sig, handler)
        viewer.close()
        print("rtr view: stopped", flush=True)
