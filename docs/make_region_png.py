"""Regenerate docs/region-vs-curve.png, the figure of docs/confined.md: the local workspace
of planar-7 with joints 1..4 locked at 20° inside the confined-channel scenario, against
the TDR 4,3's curve. The command docs/confined.md shows, run in-process:

python docs/make_region_png.py [docs/region-vs-curve.png]
"""

from __future__ import annotations

import sys
from pathlib import Path

from rtrkit.cli import run

OUT = Path(__file__).resolve().parent / "region-vs-curve.png"
COMMAND = (
    "workspace planar-7 --lock 1..4=20 --channel confined-channel --compare tdr:4,3 --step 0.5mm"
)


def main(out: Path = OUT) -> Path:
    status = run([*COMMAND.split(), "--plot", str(out)])
    if status != 0:
        raise SystemExit(f"rtr workspace exited with status {status}")
    return out


if __name__ == "__main__":
    print(main(Path(sys.argv[1]) if len(sys.argv) > 1 else OUT))
