"""Start-up of `rtr` commands as processes, against importing their dependencies (issue 11).

Baseline: ``python -c "import numpy, scipy.optimize, pydantic, yaml"`` as a process, the
floor any command of a numpy/scipy/pydantic tool pays. Each command runs as the console
script does (``from rtrkit.cli import main; main()``) with warm caches; "statics, no numba
cache" runs with an empty ``NUMBA_CACHE_DIR`` (a fresh install: nothing compiled yet).
Rounds interleave the baseline and every command (same machine state); the figure of a
command is the median over rounds of its time / the baseline's time in the same round.

Targets (issue 11): --help <= 1.5x, pose <= 2x, statics <= 2.5x, statics without a numba
cache <= 5x. Run: ``python benchmarks/run.py startup``; ``RTR_BENCH_QUICK=1``: 3 rounds.
"""

from __future__ import annotations

import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

SRC = str(Path(__file__).resolve().parents[1] / "src")
BASELINE = ["-c", "import numpy, scipy.optimize, pydantic, yaml"]
RTR = ["-c", "from rtrkit.cli import main; main()"]
COMMANDS: list[tuple[str, list[str], float, bool]] = [
    # label, arguments, target ratio, with an empty numba cache
    ("rtr --help", ["--help"], 1.5, False),
    ("rtr pose planar-7 --angle x=10deg", ["pose", "planar-7", "--angle", "x=10deg"], 2.0, False),
    (
        "rtr statics planar-7 --tension t2=0.98",
        ["statics", "planar-7", "--tension", "t2=0.98"],
        2.5,
        False,
    ),
    (
        "the same statics, no numba cache",
        ["statics", "planar-7", "--tension", "t2=0.98"],
        5.0,
        True,
    ),
]


def _time(args: list[str], env: dict[str, str]) -> float:
    t0 = time.perf_counter()
    subprocess.run(
        [sys.executable, *args], env=env, check=True, stdout=subprocess.DEVNULL, timeout=300
    )
    return time.perf_counter() - t0


def main() -> dict[str, Any]:
    rounds = 3 if os.environ.get("RTR_BENCH_QUICK") else 9
    env = {**os.environ, "PYTHONPATH": SRC + os.pathsep + os.environ.get("PYTHONPATH", "")}
    env.pop("RTRKIT_NO_NUMBA", None)
    for _, args, _, _ in COMMANDS:  # warm the OS file cache and numba's cache
        _time(RTR + args, env)
    base: list[float] = []
    times: dict[str, list[float]] = {c[0]: [] for c in COMMANDS}
    ratios: dict[str, list[float]] = {c[0]: [] for c in COMMANDS}
    for _ in range(rounds):
        b = _time(BASELINE, env)
        base.append(b)
        for label, args, _, fresh in COMMANDS:
            if fresh:
                with tempfile.TemporaryDirectory() as cache:
                    t = _time(RTR + args, {**env, "NUMBA_CACHE_DIR": cache})
            else:
                t = _time(RTR + args, env)
            times[label].append(t)
            ratios[label].append(t / b)
    rows = []
    print(
        f'baseline `python -c "import numpy, scipy.optimize, pydantic, yaml"`: '
        f"median {statistics.median(base):.3f} s over {rounds} rounds"
    )
    head = f"{'command (a process)':<42} {'median s':>9} {'× baseline':>11} {'target':>7}  ok"
    print(head)
    print("-" * len(head))
    for label, _, target, _ in COMMANDS:
        r = statistics.median(ratios[label])
        rows.append(
            {
                "command": label,
                "median_s": statistics.median(times[label]),
                "ratio": r,
                "target": target,
                "met": r <= target,
            }
        )
        print(
            f"{label:<42} {statistics.median(times[label]):>9.3f} {r:>11.2f} {target:>7.1f}  "
            f"{'yes' if r <= target else 'NO'}"
        )
    summary = [
        f"baseline {statistics.median(base):.3f} s; "
        + ", ".join(f"{r['command']}: {r['ratio']:.2f}× (≤ {r['target']:g})" for r in rows)
    ]
    return {"baseline_s": statistics.median(base), "rows": rows, "summary": summary}


if __name__ == "__main__":
    main()
