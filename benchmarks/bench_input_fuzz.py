"""The bad-input fuzz of tests/test_input_fuzz.py at a larger size (issue 21, part 5).

N seeded cases (default 5000) of bad robot, scenario and measurement files and command
lines, run in-process (``rtrkit.cli.run`` or the loaders); reports the counts by kind and
exit status, how many outcomes break the rule (exit 2, one line on stderr or the documented
problems list, no traceback, no exit 0), with one example of each kind of break, and the
time per case. Run: ``python benchmarks/bench_input_fuzz.py [N] [--seed S]`` or
``python benchmarks/run.py input_fuzz``; ``RTR_BENCH_QUICK=1``: N = 1000.
"""

from __future__ import annotations

import argparse
import collections
import os
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

import input_fuzz as fz


def fuzz(n: int, seed: int) -> int:
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        template = fz.make_template(work / "template")
        t0 = time.perf_counter()
        cases = fz.generate(n, seed, work / "cases", template)
        t_gen = time.perf_counter() - t0
        codes: collections.Counter[tuple[str, int]] = collections.Counter()
        broken: collections.Counter[tuple[str, str]] = collections.Counter()
        example: dict[tuple[str, str], str] = {}
        problems_lists = 0
        t0 = time.perf_counter()
        for case in cases:
            out = fz.run_case(case)
            codes[(case.kind, out.rc)] += 1
            problems_lists += "problems:" in out.err.splitlines()[0] if out.err else 0
            why = fz.verdict(case, out)
            if why:
                key = (case.kind, why[:50])
                broken[key] += 1
                example.setdefault(key, f"{case.label} {case.argv or ''}: {why[:300]}")
        t_run = time.perf_counter() - t0
    print(
        f"{n} cases, seed {seed}: generated in {t_gen:.1f} s, run in {t_run:.1f} s "
        f"({1e3 * t_run / max(n, 1):.1f} ms per case)"
    )
    print(f"{'kind':<12} {'exit':>4} {'count':>6}")
    for (kind, rc), count in sorted(codes.items()):
        print(f"{kind:<12} {rc:>4} {count:>6}")
    by_rc = collections.Counter()
    for (_, rc), count in codes.items():
        by_rc[rc] += count
    print("by exit status: " + ", ".join(f"{rc}: {c}" for rc, c in sorted(by_rc.items())))
    print(f"problems lists (several problems of one file): {problems_lists}")
    print(f"outcomes breaking the rule: {sum(broken.values())}")
    for key, count in broken.most_common():
        print(f"  {count:>5} {key[0]}: {example[key]}")
    return 1 if broken else 0


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    quick = os.environ.get("RTR_BENCH_QUICK") == "1"
    ap.add_argument("n", nargs="?", type=int, default=1000 if quick else 5000)
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args([] if argv is None else argv)  # benchmarks/run.py: no arguments
    return fuzz(args.n, args.seed)


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
