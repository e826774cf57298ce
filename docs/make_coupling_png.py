"""Regenerate docs/coupling.png, the figure of docs/coupling.md: tdr2-planar's proximal
bend against its distal tension, beside the RTR with the same joints (locked proximal
joints, rigid and compliant). The command docs/coupling.md shows, run in-process:

python docs/make_coupling_png.py [docs/coupling.png]
"""

from __future__ import annotations

import sys
from pathlib import Path

from rtrkit.cli import run

OUT = Path(__file__).resolve().parent / "coupling.png"


def main(out: Path = OUT) -> Path:
    status = run(["coupling", "tdr2-planar", "--mu", "0.085", "--figure", str(out)])
    if status != 0:
        raise SystemExit(f"rtr coupling exited with status {status}")
    return out


if __name__ == "__main__":
    print(main(Path(sys.argv[1]) if len(sys.argv) > 1 else OUT))
