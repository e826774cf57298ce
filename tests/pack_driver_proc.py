"""A driver process for the kill -9 test: ``python pack_driver_proc.py PLAN PORT JOURNAL``.

Runs the library's driver (what ``rtr run`` calls) and prints ``go`` once the journal and
the port are open. It resumes when the journal holds a run, as an operator would after a
crash (``rtr run PLAN --resume``), and starts a new run otherwise.
"""

from __future__ import annotations

import sys

from rtrkit.pack.driver import Pack
from rtrkit.pack.execute import execute, load_run_input
from rtrkit.pack.journal import Journal

plan, port, journal_path = sys.argv[1:4]
inp = load_run_input(plan)
with Journal(journal_path) as journal, Pack(port) as pack:
    resume = bool(journal.meta())
    print("go", flush=True)
    result = execute(pack, inp, journal, resume=resume)
print("completed" if result.completed else f"stopped: {result.fault}", flush=True)
