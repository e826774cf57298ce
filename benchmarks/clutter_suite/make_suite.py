"""Write the necessary-witness suite's files into this folder.

    python benchmarks/clutter_suite/make_suite.py planar:3:0-4 planar:4:0-4
    python benchmarks/clutter_suite/make_suite.py shelf-and-post

(``spatial:3:…`` and ``spatial:4:…`` run too; their 2-step proofs take minutes each:
README.md, "Cost".)

Each ``ROBOT:STEPS:SEEDS`` runs :func:`rtrkit.planning.necessary_suite.generate_scene` for
every seed (deterministic in the seed, the robot and the step count; every budget a
count) and writes the scenes it proves (a seed that gives no proven scene in its
attempts is skipped and said so). ``shelf-and-post`` adds examples/shelf-and-post.yaml with
its hand-built witness and a fresh proof.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent


def _seeds(text: str) -> list[int]:
    out: list[int] = []
    for part in text.split(","):
        a, _, b = part.partition("-")
        out.extend(range(int(a), int(b or a) + 1))
    return out


def main(argv: list[str]) -> int:
    from rtrkit.planning.necessary_suite import example_scene, generate_scene, write_scene

    for arg in argv:
        t0 = time.perf_counter()
        if arg == "shelf-and-post":
            scene = example_scene(HERE.parents[1] / "examples" / "shelf-and-post.yaml")
            write_scene(scene, HERE)
            print(
                f"{scene.name}: proven {scene.proof['proven']} ({time.perf_counter() - t0:.0f} s)"
            )
            continue
        robot, steps, seeds = arg.split(":")
        for seed in _seeds(seeds):
            t0 = time.perf_counter()
            s = generate_scene(seed, robot=robot, steps=int(steps), log=print)
            dt = time.perf_counter() - t0
            if s is None:
                print(f"{robot} {steps}-step seed {seed}: no proven scene ({dt:.0f} s)", flush=True)
                continue
            write_scene(s, HERE)
            print(
                f"{s.name}: {len(s.scenario['obstacles'])} obstacles, witness clearance "
                f"{s.witness_clearance_m * 1e3:.2f} mm ({dt:.0f} s)",
                flush=True,
            )
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
