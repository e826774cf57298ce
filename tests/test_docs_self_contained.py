"""The repository documents its own model: no file cites the developers' working papers
beside the checkout, and every anchor of docs/model.md cited anywhere exists.

Anchors are computed as mkdocs' ``toc`` extension (Python-Markdown's default slugify) makes
them: the heading's text (inline markup dropped), NFKD-normalised to ASCII, every character
that is not a word character, a space or '-' dropped, lower-cased, runs of spaces and '-'
turned into one '-'.
"""

from __future__ import annotations

import re
import subprocess
import unicodedata
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
MODEL_PAGE = ROOT / "docs" / "model.md"
# Spelled in pieces so that this file does not cite them itself.
FORBIDDEN = ("MODEL" + ".md", "../" + "shared")
#: An anchor of docs/model.md cited anywhere: after "docs/model.md#", or in a link to
#: "model.md#" from a page beside it.
CITED = re.compile(r"(?:docs/|\]\(|\(|\s)model\.md#([A-Za-z0-9_-]+)")
SAME_PAGE = re.compile(r"\]\(#([A-Za-z0-9_-]+)\)")


def slugify(text: str) -> str:
    """Python-Markdown's toc slugify (mkdocs' default), applied to a heading's plain text."""
    plain = re.sub(r"[`*_]", "", text)  # inline code and emphasis marks are not in the text
    value = unicodedata.normalize("NFKD", plain).encode("ascii", "ignore").decode("ascii")
    value = re.sub(r"[^\w\s-]", "", value).strip().lower()
    return re.sub(r"[-\s]+", "-", value)


def heading_slugs(markdown: str) -> set[str]:
    """Slugs of the ATX headings of a page, outside fenced code blocks."""
    slugs: set[str] = set()
    fenced = False
    for line in markdown.splitlines():
        if line.lstrip().startswith(("```", "~~~")):
            fenced = not fenced
            continue
        m = re.match(r"^(#{1,6})\s+(.*?)\s*#*\s*$", line)
        if m and not fenced:
            slugs.add(slugify(m.group(2)))
    return slugs


def tracked_text_files() -> list[tuple[str, str]]:
    """(path, text) of every tracked file that is text (no NUL byte, UTF-8)."""
    out = subprocess.run(
        ["git", "ls-files", "-z"], cwd=ROOT, check=True, capture_output=True
    ).stdout.decode()
    files = []
    for rel in filter(None, out.split("\0")):
        path = ROOT / rel
        if not path.is_file():  # deleted in the working tree, or a submodule
            continue
        data = path.read_bytes()
        if b"\0" in data[:8192]:
            continue
        try:
            files.append((rel, data.decode("utf-8")))
        except UnicodeDecodeError:
            continue
    return files


def test_slugify_matches_mkdocs_toc() -> None:
    # Hand-worked: what mkdocs writes as the id of these headings.
    assert slugify("Frames") == "frames"
    assert slugify("Tendon lengths") == "tendon-lengths"
    assert slugify("Choices where the paper / NOTES.md are silent") == (
        "choices-where-the-paper-notesmd-are-silent"
    )
    assert slugify("`rtr statics`") == "rtr-statics"
    assert slugify("Pack: motors, rail") == "pack-motors-rail"
    assert heading_slugs("# A\n```\n# not a heading\n```\n## Step and snap ##\n") == {
        "a",
        "step-and-snap",
    }


def test_no_file_cites_the_working_papers() -> None:
    hits = [
        f"{rel}:{i}: {line.strip()[:100]}"
        for rel, text in tracked_text_files()
        for i, line in enumerate(text.splitlines(), start=1)
        if any(word in line for word in FORBIDDEN)
    ]
    assert not hits, (
        f"{len(hits)} line(s) cite files outside the repository; cite docs/model.md instead:\n"
        + "\n".join(hits)
    )


def test_model_page_has_the_sections_it_lists() -> None:
    slugs = heading_slugs(MODEL_PAGE.read_text(encoding="utf-8"))
    for anchor in (
        "frames",
        "numbering",
        "holes",
        "tendon-lengths",
        "motor-displacement",
        "step",
        "snap",
        "statics",
        "friction",
        "tendon-sets",
        "pack",
        "dynamics",
        "plausible-ranges",
    ):
        assert anchor in slugs, f"docs/model.md has no heading with slug {anchor!r}"


@pytest.mark.parametrize("check", ["cited", "same-page"])
def test_every_cited_model_anchor_exists(check: str) -> None:
    page = MODEL_PAGE.read_text(encoding="utf-8")
    slugs = heading_slugs(page)
    if check == "same-page":
        cited = [("docs/model.md", a) for a in SAME_PAGE.findall(page)]
    else:
        cited = [(rel, a) for rel, text in tracked_text_files() for a in CITED.findall(text)]
    assert cited, "no anchors found: the patterns are wrong"
    missing = sorted({f"{rel}: #{a}" for rel, a in cited if a not in slugs})
    assert not missing, (
        "anchors cited but not headings of docs/model.md (slugs: "
        + ", ".join(sorted(slugs))
        + "):\n"
        + "\n".join(missing)
    )
