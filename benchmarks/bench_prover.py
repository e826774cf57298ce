"""The step-count prover's bounds, side by side in one process: Lipschitz (B alone) and
first-order (Taylor; the default since issue 23's spatial scenes).

Both bounds give the same verdicts when both finish (the claim is the same); the
first-order one prunes cells the Lipschitz bound cannot, which decides whether a spatial-7
proof finishes within its cell budget. Two measurements:

* ``examples/shelf-and-post.yaml`` (planar-7): the whole proof that no 1- or 2-step plan
  exists (16,256 unlock-set sequences), under each bound: cells, CPU seconds, proven;
* the first spatial-7 scene of the necessary-witness suite (benchmarks/clutter_suite):
  ``PROVER_SEQUENCES`` (default 100) two-step unlock-set sequences drawn with a fixed seed,
  each searched by :func:`rtrkit.planning._prover_kernel.bnb` under each bound: how many
  end excluded, how many run out of their 200,000-cell budget, cells, CPU seconds.

Times are CPU seconds (``time.process_time``) of this process; the compiled kernels are
loaded before any timing.
"""

from __future__ import annotations

import math
import os
import time
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
SUITE = ROOT / "benchmarks" / "clutter_suite"


def _full(path: Path) -> dict[str, Any]:
    from rtrkit.planning.prover import prove_steps
    from rtrkit.planning.scenario import Scenario

    sc = Scenario.load(path)
    out: dict[str, Any] = {}
    for name, taylor in (("lipschitz", False), ("taylor", True)):
        t0 = time.process_time()
        pr = prove_steps(sc, 3, w_min_deg=1.0 / 32.0, relax=False, taylor=taylor)
        out[name] = {
            "proven": pr.proven,
            "cells": sum(lp.cells for lp in pr.lengths),
            "cpu_s": round(time.process_time() - t0, 2),
        }
    return out


def _sampled(path: Path, count: int) -> dict[str, Any]:
    from rtrkit.planning import _prover_kernel as _k
    from rtrkit.planning import prover as p
    from rtrkit.planning.scenario import Scenario

    sc = Scenario.load(path)
    arr = p.scene_arrays(sc)
    sets, lim = p._all_sets(sc)
    seqs = np.random.default_rng(0).integers(0, sets.shape[0], (count, 2))
    out: dict[str, Any] = {}
    for name, taylor in (("lipschitz", False), ("taylor", True)):
        status = [0, 0, 0, 0]
        cells = 0
        t0 = time.process_time()
        for seq in seqs:
            lo, hi = np.zeros(4), np.zeros(4)
            active = np.zeros(4, dtype=bool)
            for i, s in enumerate(seq):
                for g in (0, 1):
                    lo[2 * i + g], hi[2 * i + g] = -lim[s, g], lim[s, g]
                    active[2 * i + g] = lim[s, g] > 0.0
            stats = np.array([0.0, 0.0, 0.0, 0.0, -1e300])
            st = _k.bnb(
                sets[seq], lo, hi, active, arr["axis"], arr["reach"], arr["geo"], arr["goal"],
                arr["tol"], arr["planar"], arr["rounds"], arr["poly_v"], arr["poly_off"],
                arr["capsules"], arr["link_r"], math.radians(1.0 / 32.0), p.SAMPLE_M,
                p.MAX_CELLS, p.COLLIDE_BELOW_M, math.inf, p.MARGIN_M, np.zeros(4), stats, False,
                taylor,
            )  # fmt: skip
            status[st] += 1
            cells += int(stats[0])
        out[name] = {
            "excluded": status[0],
            "unresolved": status[1],
            "budget_exhausted": status[2],
            "cells": cells,
            "cpu_s": round(time.process_time() - t0, 2),
        }
    return out


def main() -> dict[str, Any]:
    from rtrkit.model._jit import kernel_group

    kernel_group("prover").load()
    result: dict[str, Any] = {"shelf-and-post": _full(ROOT / "examples" / "shelf-and-post.yaml")}
    spatial = sorted(SUITE.glob("nec-spatial-*.yaml"))
    count = int(os.environ.get("PROVER_SEQUENCES", "100"))
    if spatial:
        result[spatial[0].stem] = _sampled(spatial[0], count)
    summary = []
    print(f"{'scene':34s} {'bound':10s} {'verdict':26s} {'cells':>10s} {'CPU s':>7s}")
    for scene, rows in result.items():
        for name, r in rows.items():
            verdict = (
                f"proven {r['proven']}"
                if "proven" in r
                else f"{r['excluded']} excl, {r['budget_exhausted']} budget out"
            )
            print(f"{scene:34s} {name:10s} {verdict:26s} {r['cells']:10d} {r['cpu_s']:7.2f}")
        lip, tay = rows["lipschitz"], rows["taylor"]
        summary.append(
            f"{scene}: cells {lip['cells']} -> {tay['cells']} "
            f"({lip['cells'] / max(tay['cells'], 1):.2f}x fewer), CPU {lip['cpu_s']} -> "
            f"{tay['cpu_s']} s ({lip['cpu_s'] / max(tay['cpu_s'], 1e-9):.2f}x)"
        )
    for line in summary:
        print(line)
    result["summary"] = summary
    return result


if __name__ == "__main__":
    main()
