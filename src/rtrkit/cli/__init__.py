"""Command line: ``rtr``. Every command takes a preset name or a robot YAML path.

Errors a user can cause (:class:`rtrkit.model.errors.RtrError`, and an :class:`OSError` on a
file the user named) print one line on stderr and exit with status 2, without a traceback.
Usage errors (unknown option, missing argument) also exit with status 2.

The cli layer is thin: it parses, calls the library and prints. May import: every layer
(model, analysis, pack, planning, export, viz), each command importing what it needs lazily.
"""

from __future__ import annotations

import sys

import typer

# register the commands; the import order is the order of `rtr --help`
# isort: off
from rtrkit.cli import (  # noqa: F401
    core,
    export,
    plan,
    statics,
    calibrate,
    workspace,
    dexterity,
    sweep,
    pack,
    simulate,
    view,
    coupling,
    schema,
)

# isort: on
from rtrkit.cli._app import app, reproduce_app
from rtrkit.model.errors import RtrError

__all__ = ["app", "main", "reproduce_app", "run"]


def run(argv: list[str] | None = None) -> int:
    """Run the CLI in-process; returns the exit status (used by tests and ``main``)."""
    command = typer.main.get_command(app)
    try:
        command.main(args=argv, prog_name="rtr", standalone_mode=True)
    except SystemExit as exc:
        code = exc.code
        if code is None:
            return 0
        return code if isinstance(code, int) else 1
    except RtrError as exc:
        typer.echo(f"error: {exc}", err=True)
        return 2
    except OSError as exc:
        # a file the user named cannot be read or written (a directory, no permission,
        # a missing parent on a read-only file system): one line, like any user error
        where = f"{exc.filename}: " if getattr(exc, "filename", None) else ""
        typer.echo(f"error: {where}{exc.strerror or exc}", err=True)
        return 2
    except KeyboardInterrupt:
        typer.echo("interrupted", err=True)
        return 130
    return 0


def main() -> None:
    sys.exit(run(sys.argv[1:]))
