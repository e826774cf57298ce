"""Run every example as a user would (a fresh process each, in a temporary folder).

Used by ``make test``; exits non-zero if any example fails.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
from pathlib import Path

here = Path(__file__).resolve().parent
examples = sorted(p for p in here.glob("ex*.py"))
failed = []
with tempfile.TemporaryDirectory() as tmp:
    for ex in examples:
        proc = subprocess.run(
            [sys.executable, str(ex), str(Path(tmp) / ex.stem)],
            cwd=tmp,
            capture_output=True,
            text=True,
            env={**os.environ, "MPLBACKEND": "Agg"},
            timeout=600,
        )
        status = "ok" if proc.returncode == 0 else f"FAILED ({proc.returncode})"
        print(f"example {ex.name}: {status}")
        if proc.returncode != 0:
            failed.append(ex.name)
            print(proc.stdout[-2000:], proc.stderr[-4000:], sep="\n")
print(f"{len(examples) - len(failed)} passed, {len(failed)} failed")
sys.exit(1 if failed else 0)
