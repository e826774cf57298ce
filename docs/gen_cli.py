"""Write the command reference of docs/cli.md from the CLI's own ``--help`` texts.

``python docs/gen_cli.py`` keeps the hand-written part of the page (everything above the
``MARKER`` line) and rewrites everything below it from typer's command tree: per command
and subcommand its usage line, its help text, a table of its arguments and a table of every
option with its help (as ``rtr COMMAND --help`` prints them, default and all), and the
preset names from :data:`rtrkit.model.robot.PRESETS`. ``--check`` writes nothing and exits
1 when the page is out of date. ``make docs`` runs it; tests/test_docs_site.py checks the
committed page.
"""

from __future__ import annotations

import re
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import typer

from rtrkit.cli import app
from rtrkit.model.robot import PRESETS

PAGE = Path(__file__).with_name("cli.md")
MARKER = "<!-- generated below by docs/gen_cli.py from the --help texts; do not edit below -->"

#: ``--help`` is on every command (the introduction says so): not repeated in each table
SKIP_OPTIONS = ("--help",)

_CODE = re.compile(r"(`+)(.+?)\1", re.S)
_SPECIAL = re.compile(r"([\\*_\[\]|#!{}])")


def _escape(text: str) -> str:
    """Help text as Markdown that renders as typed: code spans kept, Markdown and HTML
    specials outside them escaped (``[x][y]`` would otherwise be a cross-reference)."""
    out, pos = [], 0
    for m in _CODE.finditer(text):
        out.append(_escape_plain(text[pos : m.start()]))
        out.append(m.group(0))
        pos = m.end()
    out.append(_escape_plain(text[pos:]))
    return "".join(out)


def _escape_plain(text: str) -> str:
    text = text.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;")
    return _SPECIAL.sub(r"\\\1", text)


def _code(text: str) -> str:
    """``text`` as one code span (a table cell's ``|`` escaped, which tables allow)."""
    fence = "``" if "`" in text else "`"
    pad = " " if "`" in text else ""
    return f"{fence}{pad}{text}{pad}{fence}".replace("|", "\\|")


def _paragraphs(help_text: str) -> list[str]:
    """The help text's paragraphs, each on one line (click's ``\\b`` markers dropped)."""
    text = help_text.replace("\b", "")
    paras = [" ".join(p.split()) for p in re.split(r"\n\s*\n", text)]
    return [p for p in paras if p]


def anchor(path: str) -> str:
    """The id of a command's heading on the page: ``rtr pack serve`` -> ``rtr-pack-serve``."""
    return "-".join(["rtr", *path.split()]) if path else "rtr"


def commands() -> Iterator[tuple[str, Any]]:
    """Every command and group of ``rtr`` in ``--help`` order, by its path ("pack serve");
    the root is ``""``."""
    root = typer.main.get_command(app)

    def walk(cmd: Any, path: str) -> Iterator[tuple[str, Any]]:
        if getattr(cmd, "hidden", False):
            return
        yield path, cmd
        for name, sub in getattr(cmd, "commands", {}).items():
            yield from walk(sub, f"{path} {name}".strip())

    yield from walk(root, "")


def options(cmd: Any) -> list[Any]:
    """A command's options as the tables list them (every one but ``--help``)."""
    return [
        p
        for p in cmd.params
        if p.param_type_name == "option"
        and not getattr(p, "hidden", False)
        and not set(p.opts) & set(SKIP_OPTIONS)
    ]


def _context(cmd: Any, path: str, parent: Any) -> Any:
    name = path.split()[-1] if path else "rtr"
    return cmd.context_class(cmd, info_name=name, parent=parent)


def render_reference() -> str:
    """The generated part of the page (below the marker)."""
    lines = [
        "",
        "## Command reference",
        "",
        "Generated from the commands' `--help` texts (`python docs/gen_cli.py`); every",
        "command also takes `--help`.",
        "",
        "### Presets {#presets}",
        "",
        "Built-in robots, usable by name wherever a robot file is accepted (`rtr info NAME",
        "--yaml` prints one as a robot file to edit):",
        "",
        *(f"- `{name}`" for name in PRESETS),
        "",
    ]
    contexts: dict[str, Any] = {}
    for path, cmd in commands():
        parent = contexts.get(" ".join(path.split()[:-1])) if path else None
        ctx = contexts[path] = _context(cmd, path, parent)
        title = f"rtr {path}".strip()
        usage = cmd.get_usage(ctx).removeprefix("Usage: ")
        lines += [f"### `{title}` {{#{anchor(path)}}}", "", "```text", usage, "```", ""]
        for para in _paragraphs(cmd.help or ""):
            lines += [_escape(para), ""]
        subs = {n: s for n, s in getattr(cmd, "commands", {}).items() if not s.hidden}
        if subs:
            lines += ["| Command | What it does |", "| --- | --- |"]
            for name, sub in subs.items():
                sub_path = f"{path} {name}".strip()
                short = _escape(sub.get_short_help_str(limit=300))
                lines.append(f"| [{_code(f'rtr {sub_path}')}](#{anchor(sub_path)}) | {short} |")
            lines.append("")
        arguments = [p for p in cmd.params if p.param_type_name == "argument"]
        if arguments:
            lines += ["| Argument | Help |", "| --- | --- |"]
            for p in arguments:
                record = p.get_help_record(ctx) or (p.name, "")
                lines.append(f"| {_code(record[0])} | {_escape(record[1])} |")
            lines.append("")
        opts = options(cmd)
        if opts:
            lines += ["| Option | Help |", "| --- | --- |"]
            for p in opts:
                record = p.get_help_record(ctx) or (" / ".join(p.opts), "")
                lines.append(f"| {_code(record[0])} | {_escape(record[1])} |")
            lines.append("")
    return "\n".join(lines).rstrip() + "\n"


def render(page: str) -> str:
    """The whole page: ``page``'s hand-written part, the marker, the generated part."""
    head, found, _ = page.partition(MARKER)
    if not found:
        raise SystemExit(f"{PAGE}: no marker line {MARKER!r}; add it below the introduction")
    return head + MARKER + "\n" + render_reference()


def main(argv: list[str]) -> int:
    current = PAGE.read_text(encoding="utf-8")
    wanted = render(current)
    if "--check" in argv:
        if wanted != current:
            print(f"{PAGE} is out of date: run python docs/gen_cli.py", file=sys.stderr)
            return 1
        return 0
    if wanted != current:
        PAGE.write_text(wanted, encoding="utf-8")
        print(f"wrote {PAGE}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
