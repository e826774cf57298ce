"""Command line: ``rtr``. Every command takes a preset name or a robot YAML path.

Errors a user can cause (:class:`rtrkit.model.errors.RtrError`, and an :class:`OSError` on a
file the user named) print one line on stderr and exit with status 2, without a traceback.
Usage errors (unknown option, missing argument) also exit with status 2. With ``--json``
anywhere on the command line, every exit-2 error also prints one JSON object on stdout,
``{"error": message, "kind": ..., "exit_status": 2}`` (``kind``: the error's class, e.g.
``CommandError``, ``PackError``, ``OSError``, or ``usage``), so that a program reading
stdout gets an answer it can parse.

The cli layer is thin: it parses, calls the library and prints. May import: every layer
(model, analysis, pack, planning, export, viz), each command importing what it needs lazily.
"""

from __future__ import annotations

import functools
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
    capture,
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


try:  # typer (0.29 here) runs on, and raises the usage errors of, its own copy of click
    from typer._click import Command as _ClickCommand
    from typer._click.exceptions import ClickException as _ClickException
except ImportError:  # pragma: no cover - an older typer, on click itself
    from click import ClickException as _ClickException  # type: ignore[assignment]
    from click import Command as _ClickCommand  # type: ignore[assignment]


def _json_error(message: str, kind: str) -> None:
    """The ``--json`` form of an exit-2 error, on stdout."""
    import json

    print(json.dumps({"error": message, "kind": kind, "exit_status": 2}), flush=True)


@functools.cache
def _click_command() -> _ClickCommand:
    """The click command of the typer app, built once (0.16 s per build; in-process runs,
    e.g. tests/test_input_fuzz.py, call :func:`run` thousands of times)."""
    return typer.main.get_command(app)


def run(argv: list[str] | None = None) -> int:
    """Run the CLI in-process; returns the exit status (used by tests and ``main``)."""
    args = list(sys.argv[1:] if argv is None else argv)
    as_json = "--json" in args
    command = _click_command()
    try:
        if not as_json:
            command.main(args=args, prog_name="rtr", standalone_mode=True)
            return 0
        # --json: usage errors come back as exceptions, so that they get their JSON form
        try:
            rv = command.main(args=args, prog_name="rtr", standalone_mode=False)
        except _ClickException as exc:
            exc.show()
            if exc.exit_code == 2:
                _json_error(exc.format_message(), "usage")
            return int(exc.exit_code)
        except typer.Abort:
            typer.echo("Aborted!", err=True)
            return 1
        return rv if isinstance(rv, int) else 0
    except SystemExit as exc:
        code = exc.code
        if code is None:
            return 0
        return code if isinstance(code, int) else 1
    except RtrError as exc:
        typer.echo(f"error: {exc}", err=True)
        if as_json:
            _json_error(str(exc), type(exc).__name__)
        return 2
    except OSError as exc:
        # a file the user named cannot be read or written (a directory, no permission,
        # a missing parent on a read-only file system): one line, like any user error
        where = f"{exc.filename}: " if getattr(exc, "filename", None) else ""
        typer.echo(f"error: {where}{exc.strerror or exc}", err=True)
        if as_json:
            _json_error(f"{where}{exc.strerror or exc}", "OSError")
        return 2
    except KeyboardInterrupt:
        typer.echo("interrupted", err=True)
        return 130


def main() -> None:
    sys.exit(run(sys.argv[1:]))
