"""Check a built documentation site: ``python docs/check_site.py SITE`` (``make docs``).

1. Every internal link resolves: each ``href`` and ``src`` of every HTML page, taken
   relative to its page, names a file of the site (a folder: its ``index.html``), and a
   ``#fragment`` names an ``id`` in that file (or in the page itself for ``#x`` alone).
   A path starting ``/`` counts from the site folder (mkdocs writes such links into
   ``404.html``). Links with a scheme (``https:``, ``mailto:``) or starting ``//`` are
   external and not followed; a link that leaves the site folder is a problem.
2. The CLI page (``cli.html``) has every command of typer's tree under its own heading id
   (:func:`gen_cli.anchor`) and every option of each command in that command's section.

Prints one line per problem and exits 1 when there are any; 0 and a summary otherwise.
"""

from __future__ import annotations

import sys
from collections.abc import Iterable
from html.parser import HTMLParser
from pathlib import Path
from urllib.parse import unquote, urlsplit

sys.path.insert(0, str(Path(__file__).resolve().parent))
import gen_cli  # docs/gen_cli.py, beside this file

CLI_PAGE = "cli.html"
_HEADINGS = {"h1", "h2", "h3", "h4", "h5", "h6"}


class _Page(HTMLParser):
    """The ids, links and, per heading id, the text of the section under it."""

    def __init__(self) -> None:
        super().__init__(convert_charrefs=True)
        self.ids: set[str] = set()
        self.links: list[str] = []
        self.sections: dict[str, list[str]] = {}
        self._section: list[str] | None = None

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        values = dict(attrs)
        ident = values.get("id")
        if ident:
            self.ids.add(ident)
        name = values.get("name")
        if tag == "a" and name:
            self.ids.add(name)
        if tag in _HEADINGS and ident:
            self._section = self.sections.setdefault(ident, [])
        for key in ("href", "src"):
            link = values.get(key)
            if link is not None:
                self.links.append(link)

    def handle_data(self, data: str) -> None:
        if self._section is not None:
            self._section.append(data)


def _parse(path: Path) -> _Page:
    page = _Page()
    page.feed(path.read_text(encoding="utf-8"))
    page.close()
    return page


def _external(link: str) -> bool:
    parts = urlsplit(link)
    return bool(parts.scheme) or link.startswith("//")


def check_links(site: Path, pages: dict[Path, _Page]) -> list[str]:
    """Problems with the internal links and anchors of every page."""
    problems = []
    root = site.resolve()
    for path, page in pages.items():
        rel = path.relative_to(site)
        for link in page.links:
            if not link or _external(link):
                continue
            parts = urlsplit(link)
            if not parts.path:
                target = path
            elif parts.path.startswith("/"):  # the site root (404.html, served anywhere)
                target = (root / unquote(parts.path).lstrip("/")).resolve()
            else:
                target = (path.parent / unquote(parts.path)).resolve()
            if not target.is_relative_to(root):
                problems.append(f"{rel}: link {link!r} leaves the site")
                continue
            if target.is_dir():
                target = target / "index.html"
            if not target.is_file():
                problems.append(f"{rel}: link {link!r}: no file {target.relative_to(root)}")
                continue
            fragment = unquote(parts.fragment)
            if fragment and target.suffix == ".html":
                ids = pages[target].ids if target in pages else _parse(target).ids
                if fragment not in ids:
                    where = target.relative_to(root)
                    problems.append(f"{rel}: link {link!r}: no id {fragment!r} in {where}")
    return problems


def _option_names(cmd: object) -> Iterable[str]:
    for p in gen_cli.options(cmd):
        yield from p.opts
        yield from p.secondary_opts


def check_cli(site: Path, pages: dict[Path, _Page]) -> list[str]:
    """Problems with the CLI page: a command without its section, an option missing from
    its command's section."""
    path = (site / CLI_PAGE).resolve()
    if path not in pages:
        return [f"{CLI_PAGE}: missing"]
    page = pages[path]
    problems = []
    for cmd_path, cmd in gen_cli.commands():
        ident = gen_cli.anchor(cmd_path)
        title = f"rtr {cmd_path}".strip()
        if ident not in page.sections:
            problems.append(f"{CLI_PAGE}: no section #{ident} for `{title}`")
            continue
        text = "".join(page.sections[ident])
        for name in _option_names(cmd):
            if name not in text:
                problems.append(f"{CLI_PAGE}#{ident}: option {name} of `{title}` missing")
    return problems


def main(argv: list[str]) -> int:
    if len(argv) != 1 or not Path(argv[0]).is_dir():
        print("usage: python docs/check_site.py SITE_FOLDER", file=sys.stderr)
        return 2
    site = Path(argv[0])
    pages = {p.resolve(): _parse(p) for p in sorted(site.rglob("*.html"))}
    site = site.resolve()
    problems = check_links(site, pages) + check_cli(site, pages)
    for line in problems:
        print(line)
    if problems:
        print(f"{len(problems)} problems in {site}", file=sys.stderr)
        return 1
    links = sum(len(p.links) for p in pages.values())
    print(f"{site}: {len(pages)} pages, {links} links and anchors, the CLI page complete")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
