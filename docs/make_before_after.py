"""Before/after pictures of the five figures that confused a new user (the CHANGELOG's
"figures explain themselves"): the demo's summary and first step figure (no obstacle), its
trajectory (x label cut off), the workspace comparison (opaque fills hiding which region
holds which) and the calibration figure (pulley off the axes, markers under the joints).

python docs/make_before_after.py [OUT_DIR [SCRATCH]]  # default docs/gallery/changes/
python docs/make_before_after.py docs/gallery/changes/NAME.png   # one of them (make_figures)

Each figure is written by the same command twice, in-process: by the revision before the
change (``BEFORE``, a temporary git worktree) and by this tree, then the two are put side by
side, labelled, at most ``WIDTH_PX`` wide. The old revision compiles its kernels first (a
few minutes in all).
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
OUT = ROOT / "docs" / "gallery" / "changes"
BEFORE = "61a26b6^"  # the revision before "viz: figures explain themselves"
WIDTH_PX = 1600

#: (label, the command words), run in one scratch folder per tree
RUNS: list[tuple[str, list[str]]] = [
    ("demo", ["demo", "--out", "plan"]),  # the step figures: the demo writes them
    (
        "workspace",
        "workspace planar-6 --compare tdr:3,3 --compare tdr:2,2,2 --plot workspace.png".split(),
    ),
    ("synth", ["measure-synth", "paper-prototype", "--out", "m"]),
    ("calibrate", ["calibrate", "m", "--fit", "mu"]),
]
#: (picture name, the file in the scratch folder, the caption, the part shown: fractions
#: (left, top, right, bottom) of the figure, or None for all of it)
PICTURES: list[tuple[str, str, str, tuple[float, float, float, float] | None]] = [
    ("demo-summary.png", "plan/summary.png", "the demo's summary: the bar it avoids", None),
    ("demo-step1.png", "plan/step1.png", "a step figure: the obstacle and the goal", None),
    ("demo-trajectory.png", "plan/trajectory.png", "the trajectory: its x label inside", None),
    ("workspace.png", "workspace.png", "workspace: translucent fills with outlines", None),
    # the first panel at full size: the tracked markers between the joint circles
    (
        "calibration.png",
        "m/calibration.png",
        "calibration: the markers drawn on top",
        (0.05, 0.07, 0.345, 0.36),
    ),
]
NAMES = tuple(name for name, *_ in PICTURES)
"""the pictures' file names (docs/make_figures.py lists each)."""


def _run(src: Path, words: list[str], cwd: Path) -> None:
    """``rtr WORDS`` with the package from ``src``, in ``cwd`` (a process of its own)."""
    code = (
        f"import sys; sys.path.insert(0, {str(src)!r}); sys.argv = ['rtr', *{words!r}]; "
        "from rtrkit.cli import main; main()"
    )
    env = {**os.environ, "MPLBACKEND": "Agg", "PYTHONPATH": str(src)}
    done = subprocess.run(
        [sys.executable, "-c", code], cwd=cwd, env=env, capture_output=True, text=True
    )
    if done.returncode != 0:
        tail = (done.stderr or done.stdout).strip().splitlines()[-3:]
        raise SystemExit(f"rtr {' '.join(words)} failed in {src}: {' / '.join(tail)}")


def _side_by_side(
    before: Path,
    after: Path,
    caption: str,
    out: Path,
    part: tuple[float, float, float, float] | None,
) -> None:
    from PIL import Image, ImageDraw

    def load(path: Path) -> Image.Image:
        im = Image.open(path).convert("RGB")
        if part is None:
            return im
        a, b, c, d = part
        return im.crop(
            (round(a * im.width), round(b * im.height), round(c * im.width), round(d * im.height))
        )

    left, right = load(before), load(after)
    h = max(left.height, right.height)
    left = left.resize((round(left.width * h / left.height), h))
    right = right.resize((round(right.width * h / right.height), h))
    band, gap = 34, 16
    canvas = Image.new("RGB", (left.width + gap + right.width, h + band), "white")
    canvas.paste(left, (0, band))
    canvas.paste(right, (left.width + gap, band))
    draw = ImageDraw.Draw(canvas)
    draw.text((8, 8), f"before ({BEFORE})", fill="black", font_size=22)
    draw.text((left.width + gap + 8, 8), f"now: {caption}", fill="black", font_size=22)
    draw.line([(left.width + gap // 2, 0), (left.width + gap // 2, h + band)], fill="grey")
    if canvas.width > WIDTH_PX:
        s = WIDTH_PX / canvas.width
        canvas = canvas.resize((WIDTH_PX, round(canvas.height * s)))
    canvas.save(out, optimize=True)


def main(out: Path = OUT, scratch: Path | None = None) -> None:
    """``scratch``: keep the commands' folders there, and reuse those already made (a
    re-crop or a new caption without running the commands again)."""
    sys.path.insert(0, str(ROOT / "benchmarks"))
    from _worktree import trees

    only = out.name if out.suffix == ".png" else None
    if only is not None:
        if only not in {name for name, *_ in PICTURES}:
            raise SystemExit(f"{only}: not one of {', '.join(name for name, *_ in PICTURES)}")
        out = out.parent
    out.mkdir(parents=True, exist_ok=True)
    with trees(BEFORE) as srcs, tempfile.TemporaryDirectory() as tmp:
        if len(srcs) != 2:
            raise SystemExit(f"no worktree of {BEFORE}: run this in a git checkout")
        base = scratch if scratch is not None else Path(tmp)
        folders = {}
        for label, src in srcs.items():
            cwd = base / label.replace(" ", "_")
            if not (cwd / ".done").exists():
                cwd.mkdir(parents=True, exist_ok=True)
                for _what, words in RUNS:
                    print(f"{label}: rtr {' '.join(words)}", flush=True)
                    _run(src, words, cwd)
                (cwd / ".done").touch()
            folders[label] = cwd
        old, new = folders.values()
        for name, rel, caption, part in PICTURES:
            if only is not None and name != only:
                continue
            _side_by_side(old / rel, new / rel, caption, out / name, part)
            print(f"wrote {out / name}")


if __name__ == "__main__":
    main(
        Path(sys.argv[1]) if len(sys.argv) > 1 else OUT,
        Path(sys.argv[2]) if len(sys.argv) > 2 else None,
    )
