"""A temporary git worktree of an earlier revision, for benchmarks that run it side by side."""

from __future__ import annotations

import contextlib
import subprocess
import tempfile
from collections.abc import Iterator
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


@contextlib.contextmanager
def trees(rev: str) -> Iterator[dict[str, Path]]:
    """``{"base REV": its src, "this tree": ROOT/src}``, or this tree alone (said on stdout)
    when ``rev`` cannot be checked out (not a git checkout, or no such commit); the
    worktree is removed on exit."""
    with tempfile.TemporaryDirectory() as tmp:
        base = Path(tmp) / "base"
        made = subprocess.run(
            ["git", "-C", str(ROOT), "worktree", "add", "-q", "--detach", str(base), rev],
            capture_output=True,
            text=True,
        )
        out = {"this tree": ROOT / "src"}
        if made.returncode == 0:
            out = {f"base {rev}": base / "src", **out}
        else:
            print(f"no worktree of {rev} ({made.stderr.strip()}): this tree only")
        try:
            yield out
        finally:
            if made.returncode == 0:
                subprocess.run(
                    ["git", "-C", str(ROOT), "worktree", "remove", "--force", str(base)],
                    capture_output=True,
                )
