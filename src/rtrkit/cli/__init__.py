"""Command line: ``rtr``. Every command takes a preset name or a robot YAML path.

Errors a user can cause (:class:`rtrkit.errors.RtrError`) print one line on stderr and
exit with status 2, without a traceback.
"""

from __future__ import annotations

import sys

import click
import typer

from ..errors import RtrError
from . import core  # noqa: F401  (registers commands)
from ._app import app, reproduce_app

__all__ = ["app", "main", "reproduce_app", "run"]


def run(argv: list[str] | None = None) -> int:
    """Run the CLI in-process; returns the exit status (used by tests and ``main``)."""
    command = typer.main.get_command(app)
    try:
        command.main(args=argv, prog_name="rtr", standalone_mode=False)
    except RtrError as exc:
        click.echo(f"error: {exc}", err=True)
        return 2
    except click.exceptions.Abort:
        click.echo("aborted", err=True)
        return 130
    except click.ClickException as exc:
        exc.show()
        return exc.exit_code if exc.exit_code else 2
    except click.exceptions.Exit as exc:
        return int(exc.exit_code or 0)
    except KeyboardInterrupt:
        click.echo("interrupted", err=True)
        return 130
    return 0


def main() -> None:
    sys.exit(run(sys.argv[1:]))
