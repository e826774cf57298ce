"""The typer application objects. Command modules register themselves on these."""

from __future__ import annotations

import typer

app = typer.Typer(
    name="rtr",
    help="rtrkit: reconfigurable tendon-driven robots with lockable joints.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)
reproduce_app = typer.Typer(help="Reproduce the paper's tables and figures.", no_args_is_help=True)
app.add_typer(reproduce_app, name="reproduce")
