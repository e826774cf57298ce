"""The planning search's progress (rtrkit.planning.progress): what the command line's bar
shows is the work the search did against a true bound of it."""

from __future__ import annotations

import dataclasses

import pytest

from rtrkit.planning import plan, progress
from rtrkit.planning.scenario import load_scenario


@pytest.mark.parametrize(
    ("name", "method"), [("narrow-gap", "refine"), ("confined-channel", "continuous")]
)
def test_progress_counts_the_work_against_the_budget(name: str, method: str) -> None:
    sc = load_scenario(name)
    sc = dataclasses.replace(sc, planner=sc.planner.model_copy(update={"method": method}))
    spec = sc.planner
    budget = spec.max_expansions + spec.improve_expansions
    if method == "continuous":
        budget += spec.tree_samples
    heard: list[tuple[int, int]] = []
    with progress.listen(lambda done, total: heard.append((done, total))):
        result = plan(sc, statics=False)
    assert result.feasible
    assert heard[0] == (0, budget)  # the bound is announced before any work
    assert {total for _, total in heard} == {budget}
    done = [d for d, _ in heard]
    assert done == sorted(done)
    assert done[-1] <= budget
    if method == "refine":  # every expansion is counted (heard every 8th)
        assert result.expansions - 8 < done[-1] <= result.expansions
    # nobody listens after the block: the hook is a no-op again
    heard.clear()
    plan(sc, statics=False)
    assert heard == []


def test_rtr_plan_shows_the_search_bar_in_a_terminal(tmp_path) -> None:
    """In a real pseudo-terminal `rtr plan` draws the search's bar with its time left as a
    bound ("≤"); the search of target-alignment takes seconds of CPU, many of the bar's
    10 Hz refreshes, however loaded the machine."""
    import os
    import pty
    import re
    import signal
    import subprocess
    import sys
    from pathlib import Path

    rtr = Path(sys.executable).with_name("rtr")
    master, slave = pty.openpty()
    env = {**os.environ, "COLUMNS": "80", "MPLBACKEND": "Agg", "TERM": "xterm"}
    args = [str(rtr), "plan", "target-alignment", "--no-replay", "--no-animation"]
    proc = subprocess.Popen(
        [*args, "--out", str(tmp_path / "out")],
        stdin=slave,
        stdout=slave,
        stderr=slave,
        env=env,
        start_new_session=True,
    )
    os.close(slave)
    chunks: list[bytes] = []
    try:
        while True:
            try:
                data = os.read(master, 65536)
            except OSError:  # EIO: the process closed the terminal
                break
            if not data:
                break
            chunks.append(data)
        assert proc.wait(timeout=300) == 0
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
        os.close(master)
    text = re.sub(r"\x1b\[[0-9;?]*[A-Za-z]", "", b"".join(chunks).decode("utf-8", "replace"))
    bars = [
        line for line in re.split(r"[\r\n]", text) if "planning target-alignment: search" in line
    ]
    assert bars, text[-2000:]
    assert any("≤" in line for line in bars)
    assert all(len(line) <= 80 for line in bars)
