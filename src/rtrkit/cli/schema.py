"""``rtr schema``: the file formats (robot, scenario, experiments, plan, program)."""

from __future__ import annotations

from typing import Annotated

import typer

from rtrkit.cli._app import app
from rtrkit.cli.schemas import FORMATS
from rtrkit.model.errors import CommandError


@app.command("schema")
def schema_command(
    name: Annotated[str, typer.Argument(help="robot, scenario, experiments, plan or program")],
    as_json: Annotated[
        bool, typer.Option("--json", help="print the JSON Schema (draft 2020-12)")
    ] = False,
) -> None:
    """The fields of a file format: path, type, unit, range, default, description.

    Generated from the models the loaders validate with (docs/formats/ is generated from
    the same). --json prints the JSON Schema, e.g. for an editor's YAML/JSON support.
    """
    from rtrkit.cli._common import print_json
    from rtrkit.cli.schemas import json_schema, text_table

    if name not in FORMATS:
        raise CommandError(f"schema {name!r} is unknown; valid names: {', '.join(FORMATS)}")
    if as_json:
        print_json(json_schema(name))
    else:
        typer.echo(text_table(name), nl=False)
