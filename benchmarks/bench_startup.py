"""Start-up of `rtr` commands as processes, against importing their dependencies (issue 11).

Baseline: ``python -c "import numpy, scipy.optimize, pydantic, yaml"`` as a process, the
floor any command of a numpy/scipy/pydantic tool pays. Each command runs as the console
script does (``from rtrkit.cli import main; main()``) with warm caches; "statics, no numba
cache" runs with an empty ``NUMBA_CACHE_DIR`` (a fresh install: nothing compiled yet).
Rounds interleave the baseline and every command (same machine state); the figure of a
command is the median over rounds of its time / the baseline's time in the same round.

Targets (issue 11): --help <= 1.5x, pose <= 2x, statics <= 2.5x, statics without a numba
cache <= 5x. Run: ``python benchmarks/run.py startup``; ``RTR_BENCH_QUICK=1``: 3 rounds.

Then (issue 24) every ``rtr`` command of the README's ``sh`` blocks, read from the README
itself, each as a process (``bash -c LINE`` with the environment's ``rtr`` first on PATH)
in a scratch folder, in README order (``rtr demo`` writes the ``rtr-demo/`` the later lines
use), warm (one round first, untimed), median of ``README_ROUNDS`` rounds (3; 1 with
``RTR_BENCH_QUICK``; ``RTR_BENCH_README_ROUNDS`` sets it; each run's time goes to stderr
as it ends), beside the baseline ``python -c "import numpy"`` run the same way in
every round (its ratio: the median over rounds of its time over that round's baseline, so
that load changing between rounds cancels); a command over ``README_LONG_S`` (60 s) in the warm-up round is timed by that
one run only (``rtr reproduce workspace``: minutes), and one still running after
``RTR_BENCH_README_TIMEOUT`` (1200 s) is stopped and reported as such. Skipped, with the reason printed: lines that need the real pack, a running
``rtr pack serve`` or a browser server. ``RTR_BENCH_README=0`` leaves this table out.
"""

from __future__ import annotations

import os
import signal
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


README = Path(__file__).resolve().parents[1] / "README.md"
README_ROUNDS = 3
#: a command that takes longer than this in the warm-up round is not run again: that run
#: (caches warm from the commands before it, or from earlier runs) is its figure
README_LONG_S = 60.0
#: README lines that are not one finishing command on this machine: (substring, reason)
README_SKIP = (
    ("/dev/tty", "needs the real pack on a serial port"),
    ("pack serve", "a server: runs until stopped"),
    ("--port /tmp/pack", "talks to a running `rtr pack serve`"),
    ("rtr view", "a browser server: runs until stopped"),
)


def readme_commands(readme: Path = README) -> list[str]:
    """Every ``rtr ...`` command of the README's ``sh`` code blocks, in order, comments
    removed; a line of several commands joined by ``;`` stays one entry."""
    out, inside = [], False
    for line in readme.read_text().splitlines():
        if line.startswith("```"):
            inside = line.strip() == "```sh"
            continue
        cmd = line.split("  #", 1)[0].split(" # ", 1)[0].strip()
        if inside and cmd.startswith("rtr "):
            out.append(cmd)
    return out


def _time_shell(line: str, env: dict[str, str], cwd: str, timeout_s: float) -> tuple[float, int]:
    """Wall time and exit status of ``bash -c line``; past ``timeout_s`` its whole process
    group is stopped (by its id) and the status is None's stand-in -9."""
    t0 = time.perf_counter()
    proc = subprocess.Popen(
        ["bash", "-c", line],
        env=env,
        cwd=cwd,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    try:
        code = proc.wait(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
        code = -9
    return time.perf_counter() - t0, code


def readme_table(env: dict[str, str]) -> dict[str, Any]:
    """The README's commands as processes, median wall time over rounds (module docstring)."""
    rounds = int(
        os.environ.get(
            "RTR_BENCH_README_ROUNDS", 1 if os.environ.get("RTR_BENCH_QUICK") else README_ROUNDS
        )
    )
    timeout_s = float(os.environ.get("RTR_BENCH_README_TIMEOUT", "1200"))
    bindir = str(Path(sys.executable).parent)
    env = {**env, "PATH": bindir + os.pathsep + env.get("PATH", "")}
    base_line = f'{sys.executable} -c "import numpy"'
    lines = readme_commands()
    skipped = {ln: why for ln in lines for key, why in README_SKIP if key in ln}
    run = [ln for ln in lines if ln not in skipped]
    times: dict[str, list[float]] = {ln: [] for ln in run}
    ratios: dict[str, list[float]] = {ln: [] for ln in run}
    codes: dict[str, int] = {}
    base: list[float] = []
    long: set[str] = set()
    with tempfile.TemporaryDirectory() as work:
        for r in range(rounds + 1):  # round 0 warms caches and writes the folders, untimed
            b, _ = _time_shell(base_line, env, work, timeout_s)
            for ln in run:
                if r and ln in long:
                    continue
                t, code = _time_shell(ln, env, work, timeout_s)
                codes[ln] = code
                print(
                    f"  round {r}: {t:7.2f} s (base {b:.3f} s) {ln[:60]}",
                    file=sys.stderr,
                    flush=True,
                )
                if r or t > README_LONG_S:  # a long command: its one run is its figure
                    times[ln].append(t)
                    ratios[ln].append(t / b)  # against this round's baseline
                if not r and t > README_LONG_S:
                    long.add(ln)
            if r:
                base.append(b)
    b_med = statistics.median(base)
    print(
        f"\nREADME commands ({len(run)} run, {len(skipped)} skipped), each a process, warm, "
        f'median of {rounds}; baseline `python -c "import numpy"` {b_med:.3f} s'
    )
    head = f"{'command':<72} {'median s':>9} {'× base':>8} {'exit':>4}"
    print(head)
    print("-" * len(head))
    rows = []
    for ln in run:
        m = statistics.median(times[ln])
        ratio = statistics.median(ratios[ln])
        rows.append(
            {
                "command": ln,
                "median_s": m,
                "ratio": ratio,
                "min_s": min(times[ln]),
                "max_s": max(times[ln]),
                "exit": codes[ln],
                "runs": len(times[ln]),
            }
        )
        short = ln if len(ln) <= 72 else ln[:69] + "..."
        note = "  (one run)" if ln in long else ""
        if codes[ln] == -9:
            note = f"  (stopped at the {timeout_s:g} s limit)"
        print(f"{short:<72} {m:>9.2f} {ratio:>8.1f} {codes[ln]:>4}{note}")
    for ln, why in skipped.items():
        print(f"skipped: {ln}  ({why})")
    return {"baseline_s": b_med, "rounds": rounds, "rows": rows, "skipped": skipped}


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
    out: dict[str, Any] = {"baseline_s": statistics.median(base), "rows": rows}
    if os.environ.get("RTR_BENCH_README", "1") != "0":
        table = readme_table(env)
        out["readme"] = table
        slowest = max(table["rows"], key=lambda r: r["median_s"])
        summary.append(
            f"README commands: {len(table['rows'])} run, median "
            f"{statistics.median(r['median_s'] for r in table['rows']):.2f} s, slowest "
            f"{slowest['command'].split()[1]} {slowest['median_s']:.1f} s (numpy import "
            f"{table['baseline_s']:.3f} s)"
        )
    out["summary"] = summary
    return out


if __name__ == "__main__":
    main()
