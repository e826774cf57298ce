"""Regenerate docs/shelf-and-post.png: examples/shelf-and-post.yaml with its hand-built
witness (3 steps) and the plan of ``method: refine`` side by side.

PYTHONPATH=src:tests python docs/make_shelf_png.py docs/shelf-and-post.png
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

from rtrkit.planning.planner import plan, replay
from rtrkit.planning.results import Plan
from rtrkit.planning.scenario import Scenario
from rtrkit.viz.animation import write_plan_comparison

SCENE = Path(__file__).resolve().parents[1] / "examples" / "shelf-and-post.yaml"
WITNESS = [(0, -27.6), (2, 47.1), (4, 11.9)]  # as in the scene file and its test


def main(out: str) -> None:
    sc = Scenario.load(SCENE)
    acts = [(tuple(range(c, 7)), tuple(range(c, 7)), {0: math.radians(a)}) for c, a in WITNESS]
    steps, program = replay(sc, acts)
    witness = Plan(sc, True, None, tuple(steps), program, 0.0, 0, {}, ())
    refined = plan(sc, statics=False)
    if not refined.feasible:
        raise SystemExit(f"refine found no plan: {refined.reason}")
    print(write_plan_comparison([("witness (by hand)", witness), ("method: refine", refined)], out))


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "docs/shelf-and-post.png")
