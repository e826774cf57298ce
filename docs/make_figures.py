"""Regenerate every figure in docs/ by the script that draws it.

python docs/make_figures.py            # all of them
python docs/make_figures.py viewer.png # some of them, by file name
python docs/make_figures.py --list     # which script writes which figure
python docs/make_figures.py --out DIR  # write them into DIR instead of docs/ (to compare)

Each figure's script runs in its own process from the repository root (``PYTHONPATH=src:tests``,
``MPLBACKEND=Agg``). ``viewer.png`` shows the demo plan: a fresh one is planned first with
``rtr demo --no-run`` into a temporary folder. The viewer pictures need the ``viewer`` extra
and a headless Chromium (tests/chromium.py). tests/test_docs_site.py checks that every
``docs/**/*.png`` has an entry in :data:`FIGURES`.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
from pathlib import Path

from make_before_after import NAMES as CHANGES
from make_gallery import NAMES as GALLERY

DOCS = Path(__file__).resolve().parent
ROOT = DOCS.parent

#: figure (relative to docs/) -> the script (in docs/) and its arguments, ``{out}`` the
#: figure's path, ``{demo}`` a folder holding the demo plan
FIGURES: dict[str, tuple[str, ...]] = {
    "coupling.png": ("make_coupling_png.py", "{out}"),
    "region-vs-curve.png": ("make_region_png.py", "{out}"),
    "shelf-and-post.png": ("make_shelf_png.py", "{out}"),
    "model-frames.png": ("make_model_figures.py", "{out}"),
    "viewer.png": ("make_viewer_png.py", "{demo}", "{out}", "5.2"),  # docs/viewer.md: at 5.2 s
    "viewer-coupling.png": ("make_viewer_png.py", "tdr2-planar", "{out}", "s2.t1 tension=0.5"),
}
# the gallery (docs/gallery.md): docs/make_gallery.py writes each of its figures by name
FIGURES.update({f"gallery/{name}": ("make_gallery.py", "{out}") for name in GALLERY})
# before/after pictures (docs/gallery.md, "Before and after"): docs/make_before_after.py
FIGURES.update({f"gallery/changes/{n}": ("make_before_after.py", "{out}") for n in CHANGES})

#: plans the demo into a folder (``rtr demo --out DIR --no-run``)
DEMO = "import sys; from rtrkit.cli import run; sys.exit(run(['demo', '--out', sys.argv[1], '--no-run']))"


def command(figure: str, demo: Path, out_dir: Path = DOCS) -> list[str]:
    """The command line that writes ``FIGURE`` into ``out_dir`` (docs/)."""
    script, *args = FIGURES[figure]
    values = {"{out}": str(out_dir / figure), "{demo}": str(demo)}
    return [sys.executable, str(DOCS / script), *(values.get(a, a) for a in args)]


def main(argv: list[str]) -> int:
    if "--list" in argv:
        for figure, (script, *_) in FIGURES.items():
            print(f"docs/{figure}: docs/{script}")
        return 0
    out_dir = DOCS
    if "--out" in argv:
        at = argv.index("--out")
        out_dir = Path(argv[at + 1]).resolve()
        out_dir.mkdir(parents=True, exist_ok=True)
        argv = argv[:at] + argv[at + 2 :]
    unknown = [a for a in argv if a not in FIGURES]
    if unknown:
        print(f"no such figure: {', '.join(unknown)} (figures: {', '.join(FIGURES)})")
        return 2
    figures = argv or list(FIGURES)
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(ROOT / "src"), str(ROOT / "tests")]))
    env.setdefault("MPLBACKEND", "Agg")
    failed = []
    with tempfile.TemporaryDirectory() as tmp:
        demo = Path(tmp) / "demo"
        if any("{demo}" in FIGURES[f] for f in figures):
            subprocess.run([sys.executable, "-c", DEMO, str(demo)], cwd=ROOT, env=env, check=True)
        for figure in figures:
            print(f"{out_dir / figure}:", " ".join(command(figure, demo, out_dir)[1:]), flush=True)
            if subprocess.run(command(figure, demo, out_dir), cwd=ROOT, env=env).returncode != 0:
                failed.append(figure)
    if failed:
        print(f"failed: {', '.join(failed)}")
        return 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
