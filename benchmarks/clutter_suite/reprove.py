"""Prove every scene of the suite again with the prover of this tree, in place.

Each scene's ``*.proof.json`` is replaced by the new proof (the same minimum step count,
the generator's settings, relaxations searched when the scene's ``planner.relax`` is on),
and its YAML's ``# Proof:`` line by the new claim. A scene whose proof no longer holds is
reported and left as it was; the command then exits with 1. ``--relax`` searches the
relaxed steps too (issue 22: a step may pay out a tendon before its unlocks, so its joints
snap to 0) whatever the scene says: ``nec-planar-3step-0`` is then not proven (a certified
two-step relaxed plan exists; 215 s of CPU against 11.5 s without).

    python benchmarks/clutter_suite/reprove.py [--relax] [NAME ...]
"""

from __future__ import annotations

import json
import re
import sys
import time
from pathlib import Path

from rtrkit.planning.necessary_suite import PROVER_W_MIN_DEG
from rtrkit.planning.prover import prove_steps
from rtrkit.planning.scenario import Scenario

HERE = Path(__file__).resolve().parent


def main(argv: list[str]) -> int:
    force_relax = "--relax" in argv
    argv = [a for a in argv if a != "--relax"]
    names = argv or sorted(p.name[: -len(".proof.json")] for p in HERE.glob("*.proof.json"))
    failed = []
    for name in names:
        old = json.loads((HERE / f"{name}.proof.json").read_text())
        sc = Scenario.load(HERE / f"{name}.yaml")
        t0 = time.process_time()
        relax = force_relax or bool(sc.planner.relax)
        proof = prove_steps(sc, int(old["min_steps"]), w_min_deg=PROVER_W_MIN_DEG, relax=relax)
        dt = time.process_time() - t0
        rec = proof.to_dict()
        print(f"{name}: proven {proof.proven} ({dt:.1f} s CPU)", flush=True)
        if not proof.proven:
            print(f"  candidate: {proof.candidate}", flush=True)
            failed.append(name)
            continue
        (HERE / f"{name}.proof.json").write_text(json.dumps(rec, indent=1) + "\n")
        y = HERE / f"{name}.yaml"
        text = y.read_text()
        text = re.sub(
            r"^# Proof: .*$",
            f"# Proof: {rec['claim']} (proven: {rec['proven']}).",
            text,
            count=1,
            flags=re.M,
        )
        y.write_text(text)
    if failed:
        print(f"not proven again: {failed}")
        return 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
