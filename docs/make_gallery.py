"""Regenerate docs/gallery/*.png, the figures of docs/gallery.md: one of every figure type
rtrkit draws, each written by the command the gallery names, run in-process at a low
resolution (80 dpi) so that the files stay small.

python docs/make_gallery.py [OUT_DIR]              # all of them; default docs/gallery/
python docs/make_gallery.py docs/gallery/NAME.png  # one of them (docs/make_figures.py)

The demo (planning, the step figures, the trajectory) takes about a minute; the rest
seconds each. The animation (animation.gif) is not kept: its last frame is the
trajectory's last posture, and a GIF of the whole motion is large.
"""

from __future__ import annotations

import shutil
import sys
import tempfile
from pathlib import Path

OUT = Path(__file__).resolve().parent / "gallery"

#: (file name in the gallery, command words; {out} the file to write)
FIGURES: list[tuple[str, list[str]]] = [
    ("pose-planar.png", ["pose", "planar-7", "--lock", "3=16deg,2,4,6", "--pull", "t2=3mm"]),
    ("pose-spatial.png", ["pose", "spatial-7", "--lock", "3=16deg,2,4,6", "--pull", "t2=3mm"]),
    (
        "statics.png",
        [
            "statics",
            "paper-prototype",
            "--lock",
            "2,4,6",
            "--tension",
            "t1=0.98",
            "--tip-force",
            "0,0.0196,0",
        ],
    ),
    ("stiffness.png", ["stiffness", "paper-prototype"]),
    (
        "workspace.png",
        [
            "workspace",
            "planar-6",
            "--compare",
            "tdr:3,3",
            "--compare",
            "tdr:2,2,2",
            "--step",
            "0.5mm",
        ],
    ),
    (
        "workspace-spatial.png",
        ["workspace", "spatial-7", "--compare", "tdr:4,3", "--step", "3mm"],
    ),
    (
        "dexterity.png",
        ["dexterity", "planar-6", "--target", "0,-10mm,30mm", "--divisions", "2,2,2"],
    ),
    (
        "dexterity-compare.png",
        [
            "dexterity",
            "planar-6",
            "--target",
            "0,-10mm,30mm",
            "--divisions",
            "2,2,2",
            "--compare",
            "tdr:3,3",
        ],
    ),
    (
        "service-ball.png",
        ["dexterity", "spatial-7", "--target", "20mm,20mm,50mm", "--samples", "20000"],
    ),
    ("dexterity-map.png", ["dexterity-map", "planar-6", "--samples", "400", "--resolution", "3"]),
    ("coupling.png", ["coupling", "tdr2-planar", "--mu", "0.085"]),
]


#: the figures written from a measurement folder and from the demo's output folder
CALIBRATION = "calibration.png"
DEMO = {"demo-summary.png": "summary.png", "demo-step1.png": "step1.png"}
DEMO["demo-trajectory.png"] = "trajectory.png"
NAMES = [name for name, _ in FIGURES] + [CALIBRATION, *DEMO]


def _run(words: list[str]) -> None:
    from rtrkit.cli import run

    status = run(words)
    if status != 0:
        raise SystemExit(f"rtr {' '.join(words)} exited with status {status}")


def main(out: Path = OUT, only: list[str] | None = None) -> list[Path]:
    """Write the figures ``only`` (names, default all of :data:`NAMES`) into ``out``."""
    import yaml

    import rtrkit.viz.plotting as plotting

    names = NAMES if only is None else only
    out.mkdir(parents=True, exist_ok=True)
    plotting.DEFAULT_DPI = 80.0
    written = []
    for name, words in FIGURES:
        if name not in names:
            continue
        opt = "--figure" if words[0] == "coupling" else "--plot"
        _run([*words, opt, str(out / name)])
        written.append(out / name)
    with tempfile.TemporaryDirectory() as tmp:
        if CALIBRATION in names:
            meas = Path(tmp) / "meas"
            _run(["measure-synth", "paper-prototype", "--out", str(meas), "--frames", "6"])
            # a pulley well to the side: the figure's limits take it in
            doc = yaml.safe_load((meas / "experiments.yaml").read_text(encoding="utf-8"))
            for e in doc["experiments"]:
                if e.get("payload"):
                    e["payload"]["pulley_m"] = [0.0, 0.16, 0.03]
            (meas / "experiments.yaml").write_text(yaml.safe_dump(doc, sort_keys=False))
            _run(["calibrate", str(meas), "--bootstrap", "0", "--plot", str(out / CALIBRATION)])
            written.append(out / CALIBRATION)
        if any(n in DEMO for n in names):
            demo = Path(tmp) / "demo"
            _run(["demo", "--out", str(demo), "--no-run", "--no-replay"])
            for name, src in DEMO.items():
                if name in names:
                    shutil.copyfile(demo / src, out / name)
                    written.append(out / name)
    return written


if __name__ == "__main__":
    arg = Path(sys.argv[1]) if len(sys.argv) > 1 else OUT
    if arg.suffix == ".png":
        if arg.name not in NAMES:
            raise SystemExit(f"no gallery figure {arg.name!r} (figures: {', '.join(NAMES)})")
        written = main(arg.parent, [arg.name])
    else:
        written = main(arg)
    for p in written:
        print(p)
