"""Run the benchmarks: every ``benchmarks/bench_*.py`` module's ``main()``, or the named ones.

Usage::

    python benchmarks/run.py              # all of them, in name order
    python benchmarks/run.py fk statics   # bench_fk.py and bench_statics.py only
    python benchmarks/run.py --json out.json

Each module's ``main() -> dict`` prints its own table; this script then prints a summary
(seconds taken, and the module's ``summary`` lines when it returns any). Thread pools are
pinned to one thread before anything numeric is imported: figures are per core.
"""

from __future__ import annotations

import os

for _var in ("NUMBA_NUM_THREADS", "OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import importlib.util  # noqa: E402
import json  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
import traceback  # noqa: E402
from pathlib import Path  # noqa: E402
from types import ModuleType  # noqa: E402
from typing import Any  # noqa: E402

HERE = Path(__file__).resolve().parent


def discover() -> dict[str, Path]:
    """Short name (``fk`` for ``bench_fk.py``) → path, in name order."""
    return {p.stem.removeprefix("bench_"): p for p in sorted(HERE.glob("bench_*.py"))}


def load(path: Path) -> ModuleType:
    spec = importlib.util.spec_from_file_location(path.stem, path)
    if spec is None or spec.loader is None:
        raise ImportError(f"cannot load {path}")
    module = importlib.util.module_from_spec(spec)
    sys.modules[path.stem] = module
    spec.loader.exec_module(module)
    return module


def _jsonable(x: Any) -> Any:
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_jsonable(v) for v in x]
    if hasattr(x, "tolist"):
        return x.tolist()
    return x


def main(argv: list[str] | None = None) -> int:
    available = discover()
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "names", nargs="*", help=f"benchmarks to run (default all): {', '.join(available)}"
    )
    parser.add_argument("--json", type=Path, help="also write every main()'s result to this file")
    parser.add_argument(
        "--quick",
        action="store_true",
        help="a short run where a benchmark offers one (sets BENCH_QUICK=1; e.g. clutter: 8 scenes)",
    )
    parser.add_argument(
        "--budget-only",
        action="store_true",
        help="clutter: no wall-clock limit, the expansion and sample budgets alone decide "
        "(sets CLUTTER_LIMIT_S=none)",
    )
    args = parser.parse_args(argv)
    if args.quick:
        os.environ["BENCH_QUICK"] = "1"
    if args.budget_only:
        os.environ["CLUTTER_LIMIT_S"] = "none"
    names = [
        n.removeprefix("bench_").removesuffix(".py").replace("-", "_") for n in args.names
    ] or list(available)  # dynamics-fit names bench_dynamics_fit.py
    unknown = [n for n in names if n not in available]
    if unknown:
        print(
            f"error: unknown benchmark(s) {', '.join(unknown)}; available: {', '.join(available)}"
        )
        return 2

    sys.path.insert(0, str(HERE))
    results: dict[str, Any] = {}
    status: dict[str, tuple[str, float]] = {}
    for name in names:
        print(f"\n=== bench_{name} ===", flush=True)
        t0 = time.perf_counter()
        try:
            results[name] = load(available[name]).main()
            status[name] = ("ok", time.perf_counter() - t0)
        except Exception:
            traceback.print_exc()
            status[name] = ("FAILED", time.perf_counter() - t0)

    print("\n=== summary ===")
    for name, (state, seconds) in status.items():
        print(f"bench_{name:<16} {state:<7} {seconds:7.1f} s")
        res = results.get(name)
        if isinstance(res, dict):
            for line in res.get("summary", []):
                print(f"    {line}")
    if args.json:
        args.json.write_text(json.dumps(_jsonable(results), indent=2, ensure_ascii=False))
        print(f"results written to {args.json}")
    return 0 if all(s == "ok" for s, _ in status.values()) else 1


if __name__ == "__main__":
    sys.exit(main())
