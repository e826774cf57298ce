"""The documentation site (issue 20): mkdocs.yml, docs/api/, docs/gen_cli.py,
docs/check_site.py, docs/make_figures.py.

The site builds with ``mkdocs build --strict`` (no warning of mkdocs, mkdocstrings or griffe)
into a temporary folder and docs/check_site.py finds every internal link, anchor, command
and option there; the committed CLI page is what docs/gen_cli.py writes today; every public
module has its API entry; every figure in docs/ has a script. The checker itself is tried on
small hand-written sites with known faults. The build takes about 10 s on two shared cores.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
sys.path.insert(0, str(DOCS))

import check_site  # noqa: E402
import gen_cli  # noqa: E402
import make_figures  # noqa: E402

LAYERS = ("model", "analysis", "pack", "export", "planning", "sim", "viz", "cli")


def test_cli_page_is_up_to_date() -> None:
    page = gen_cli.PAGE.read_text(encoding="utf-8")
    assert gen_cli.render(page) == page, "run python docs/gen_cli.py (make docs)"


def test_cli_page_keeps_its_introduction_and_lists_every_preset() -> None:
    page = gen_cli.PAGE.read_text(encoding="utf-8")
    head = page.partition(gen_cli.MARKER)[0]
    for words in ("Values: lengths", "exit with status 2", "Rule for command modules"):
        assert words in head
    # the six built-in robots, named here independently of the generator
    for name in (
        "paper-prototype",
        "planar-6",
        "planar-7",
        "spatial-7",
        "tdr2-planar",
        "tdr3-spatial",
    ):
        assert f"\n- `{name}`\n" in page, name


def test_cli_page_escapes_help_text() -> None:
    """Help texts render as typed: no raw HTML, no cross-reference brackets, code kept."""
    assert gen_cli._escape("out <scenario> & [x][y] a|b `a_b <c>`") == (
        r"out &lt;scenario&gt; &amp; \[x\]\[y\] a\|b `a_b <c>`"
    )
    assert gen_cli._escape("D_p and k_free") == r"D\_p and k\_free"
    assert gen_cli.anchor("pack serve") == "rtr-pack-serve"
    assert gen_cli.anchor("") == "rtr"


def _public_modules() -> set[str]:
    found = set()
    for path in (ROOT / "src" / "rtrkit").rglob("*.py"):
        parts = path.relative_to(ROOT / "src").with_suffix("").parts
        if parts[-1] == "__init__":
            parts = parts[:-1]
        if len(parts) < 3 or any(p.startswith("_") for p in parts):
            continue  # the package root, a layer package itself, private modules
        found.add(".".join(parts))
    return found


def test_every_public_module_has_its_api_entry() -> None:
    listed: dict[str, str] = {}
    for layer in LAYERS:
        text = (DOCS / "api" / f"{layer}.md").read_text(encoding="utf-8")
        names = re.findall(r"^::: (\S+)$", text, flags=re.M)
        assert names[0] == f"rtrkit.{layer}", f"api/{layer}.md starts with its layer"
        for name in names[1:]:
            assert name.startswith(f"rtrkit.{layer}."), f"{name} on api/{layer}.md"
            assert name not in listed, f"{name} listed twice"
            listed[name] = layer
    assert sorted(_public_modules() - set(listed)) == [], "add to docs/api/LAYER.md"
    assert sorted(set(listed) - _public_modules()) == [], "no such module"
    assert sorted(p.stem for p in (DOCS / "api").glob("*.md")) == sorted(LAYERS)


def test_every_figure_has_a_script() -> None:
    figures = sorted(str(p.relative_to(DOCS)) for p in DOCS.rglob("*.png"))
    assert figures, "docs/ has figures"
    missing = [f for f in figures if f not in make_figures.FIGURES]
    assert missing == [], "add to FIGURES in docs/make_figures.py"
    for figure, (script, *_args) in make_figures.FIGURES.items():
        assert (DOCS / script).is_file(), script
        command = make_figures.command(figure, Path("/demo"))
        assert str(DOCS / figure) in command, figure  # each script is told where to write
        assert command[1] == str(DOCS / script)


def _site(tmp_path: Path, pages: dict[str, str]) -> Path:
    site = tmp_path / "site"
    for name, body in pages.items():
        (site / name).parent.mkdir(parents=True, exist_ok=True)
        (site / name).write_text(f"<html><body>{body}</body></html>", encoding="utf-8")
    return site


def _link_problems(site: Path) -> list[str]:
    pages = {p.resolve(): check_site._parse(p) for p in site.rglob("*.html")}
    return check_site.check_links(site.resolve(), pages)


def test_checker_accepts_good_links(tmp_path: Path) -> None:
    site = _site(
        tmp_path,
        {
            "index.html": '<h1 id="top">t</h1><a href="a/b.html#x">1</a><a href="#top">2</a>'
            '<a href="a/">3</a><a href="https://example.org/#nope">4</a>'
            '<a href="mailto:x@y">5</a><img src="fig.png"><a href="/a/b.html">6</a>',
            "a/b.html": '<p id="x">x</p><a href="../index.html#top">back</a>',
            "a/index.html": "folder",
        },
    )
    (site / "fig.png").write_bytes(b"png")
    assert _link_problems(site) == []


def test_checker_finds_bad_links(tmp_path: Path) -> None:
    site = _site(
        tmp_path,
        {
            "index.html": '<h1 id="top">t</h1><a href="missing.html">1</a>'
            '<a href="b.html#nope">2</a><a href="#gone">3</a><a href="../outside.md">4</a>',
            "b.html": '<p id="x">x</p>',
        },
    )
    problems = _link_problems(site)
    assert len(problems) == 4, problems
    assert "no file missing.html" in problems[0]
    assert "no id 'nope' in b.html" in problems[1]
    assert "no id 'gone' in index.html" in problems[2]
    assert "leaves the site" in problems[3]


def _cli_sections(drop_option: str = "", drop_command: str | None = None) -> str:
    """A CLI page by hand: per command a heading with its id and its options' names."""
    body = []
    for path, cmd in gen_cli.commands():
        if path == drop_command:
            continue
        names = [n for p in gen_cli.options(cmd) for n in (*p.opts, *p.secondary_opts)]
        if path == "pose":
            names = [n for n in names if n != drop_option]
        body.append(f'<h3 id="{gen_cli.anchor(path)}">rtr {path}</h3><p>{" ".join(names)}</p>')
    return "".join(body)


def test_checker_finds_a_missing_option_or_command(tmp_path: Path) -> None:
    sites = iter(range(3))

    def problems(html: str) -> list[str]:
        site = _site(tmp_path / str(next(sites)), {"cli.html": html})
        pages = {p.resolve(): check_site._parse(p) for p in site.rglob("*.html")}
        return check_site.check_cli(site.resolve(), pages)

    assert problems(_cli_sections()) == []
    assert problems(_cli_sections(drop_option="--angle")) == [
        "cli.html#rtr-pose: option --angle of `rtr pose` missing"
    ]
    assert problems(_cli_sections(drop_command="pack serve")) == [
        "cli.html: no section #rtr-pack-serve for `rtr pack serve`"
    ]


def test_site_builds_strict_and_checks(tmp_path: Path) -> None:
    pytest.importorskip("mkdocstrings", reason="the docs extra (make test installs it)")
    pytest.importorskip("material", reason="the docs extra (make test installs it)")
    site = tmp_path / "site"
    env = dict(os.environ, NO_MKDOCS_2_WARNING="1")
    build = subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "--strict", "-d", str(site)],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    log = build.stdout + build.stderr
    assert build.returncode == 0, log[-4000:]
    assert "WARNING" not in log, log[-4000:]
    checked = subprocess.run(
        [sys.executable, str(DOCS / "check_site.py"), str(site)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert checked.returncode == 0, checked.stdout[-4000:] + checked.stderr[-2000:]
    # the API pages are rendered from the docstrings, not left as ::: lines
    model = (site / "api" / "model.html").read_text(encoding="utf-8")
    assert 'id="rtrkit.model.robot.Robot"' in model
    assert ":::" not in model
