"""Pack driver benchmark: the driver's overhead per operation, and a plan's wall time.

The demo plan (obstacle avoidance on paper-prototype) runs on the simulated pack at
``--speed 1`` (real time; ``rtr pack serve`` in its own process, as a pack is its own
device) through a real pty and pyserial, journaling into SQLite (WAL), the driver in this
process. Side by side in the same run:

* **overhead per operation**: for every operation whose end came by its DONE event, the
  wall time from sending it to its journal commit (frame, send, acknowledgement, DONE,
  the commit) minus the pack's own time for it
  (what the simulator plays, in real time at speed 1). Reported as the ratio of the total
  overhead to the total pack time (target < 1 %), and per operation (median, max).
* **wall time of the plan** against ``program.json``'s predicted ``total_time_s``
  (target within 2 %); the wall time covers the whole run, handshake and status reads
  included.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np


def main() -> dict[str, Any]:
    import json

    from rtrkit.cli._common import to_jsonable
    from rtrkit.pack.driver import Pack
    from rtrkit.pack.execute import execute, load_run_input
    from rtrkit.pack.journal import Journal
    from rtrkit.planning.planner import plan
    from rtrkit.planning.scenario import demo_scenario

    result = plan(demo_scenario(), statics=False)
    assert result.program is not None
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        (folder / "plan.json").write_text(json.dumps(to_jsonable(result.to_dict())))
        (folder / "program.json").write_text(json.dumps(to_jsonable(result.program.to_dict())))
        inp = load_run_input(folder)
        predicted = float(inp.program["total_time_s"])
        link = folder / "pack"
        server = subprocess.Popen(
            [
                sys.executable,
                "-c",
                "from rtrkit.cli import main; main()",
                "pack",
                "serve",
                inp.robot.name,
                "--link",
                str(link),
                "--start",
                str(folder),
            ],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        try:
            t_end = time.monotonic() + 120
            while not link.exists():
                if server.poll() is not None or time.monotonic() > t_end:
                    raise RuntimeError("the simulated pack did not start")
                time.sleep(0.1)
            with Journal(folder / "journal.sqlite") as journal, Pack(str(link)) as pk:
                t0 = time.perf_counter()
                res = execute(pk, inp, journal)
                wall = time.perf_counter() - t0
        finally:
            os.kill(server.pid, signal.SIGTERM)
            server.wait(timeout=10)
        assert res.completed, res.fault
    over = np.asarray(res.overhead_s)
    ratio = float(over.sum() / res.pack_time_s)
    wall_ratio = wall / predicted
    print(
        f"{'ops':>4s} {'pack s':>8s} {'overhead s':>10s} {'ratio':>7s} {'median ms':>9s} "
        f"{'max ms':>7s} | {'predicted s':>11s} {'wall s':>7s} {'wall/pred':>9s}"
    )
    print(
        f"{over.size:4d} {res.pack_time_s:8.3f} {over.sum():10.4f} {ratio:7.2%} "
        f"{np.median(over) * 1e3:9.2f} {over.max() * 1e3:7.2f} | {predicted:11.3f} {wall:7.3f} "
        f"{wall_ratio:9.4f}"
    )
    summary = [
        f"pack driver: overhead {over.sum() * 1e3:.0f} ms over {over.size} operations = "
        f"{ratio:.2%} of the pack's {res.pack_time_s:.2f} s (target < 1 %); per operation "
        f"median {np.median(over) * 1e3:.1f} ms, max {over.max() * 1e3:.1f} ms",
        f"demo plan at --speed 1: wall {wall:.3f} s vs program.json's {predicted:.3f} s "
        f"predicted = {wall_ratio:.4f} (target within 2 %)",
    ]
    return {
        "ops": int(over.size),
        "pack_time_s": res.pack_time_s,
        "overhead_s": float(over.sum()),
        "overhead_ratio": ratio,
        "overhead_median_ms": float(np.median(over) * 1e3),
        "overhead_max_ms": float(over.max() * 1e3),
        "predicted_s": predicted,
        "wall_s": wall,
        "wall_ratio": wall_ratio,
        "retransmissions": res.retransmissions,
        "summary": summary,
    }


if __name__ == "__main__":
    main()
