"""The reference firmware on a simulated ATmega2560: sizes, cycle-count timings, and the
protocol's promises under power cuts and driver crashes (``make firmware-check``).

* **size**: ``avr-size`` of the demo robot's image (flash, SRAM) and the reply window's
  share of the 8 KiB SRAM (``avr-nm``);
* **interrupt load**: the timing build (``make -C firmware isr-bench``) moves all six
  motors at their top speed from power-up; simavr counts the step interrupt's cycles
  (PB7 marks it) for 2 s of CPU time: its longest run and its share of the CPU;
* **frame to reply**: 400 seeded frames (tests/test_firmware_conformance.py's script)
  and STATUS on planar-7 (the longest reply, 240 bytes): the most cycles from a line's LF
  reaching UART0 to its reply's first byte and to its last; the longest section with
  interrupts off (the boot's own code before its first ``sei`` excluded);
* **power cuts**: ``--cuts`` (50) cuts at seeded instants of the demo plan, then of the
  other built-in plans while cuts are left: a seeded two thirds of each plan's operation
  ids, each cut a seeded 0..0.3 s after its operation started (during it, or after it);
  after each cut ``--resume``. Per plan: every operation completed exactly once by
  the firmware's own record (read from its EEPROM by the harness), and an operation
  started more than once only when a power cut struck it;
* **driver kills**: ``--kills`` (20) kill -9 of the driver (a forked process) at seeded
  instants of the demo plan, then ``rtr run --resume``: every operation started and
  completed exactly once.

Run: ``python benchmarks/run.py firmware`` (or ``python benchmarks/bench_firmware.py
--cuts 50 --kills 20 --seed 1``). Takes a few minutes: the firmware runs in real time.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import itertools
import json
import multiprocessing
import os
import random
import re
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent / "tests"))

F_CPU = 16_000_000


def _size() -> dict[str, Any]:
    from rtrkit.model.robot import load_robot
    from rtrkit.pack import firmware as F

    elf = F.build_image(load_robot("paper-prototype"))
    text = (elf.parent / "size.txt").read_text()
    flash = int(re.search(r"Program:\s+(\d+)", text).group(1))  # type: ignore[union-attr]
    ram = int(re.search(r"Data:\s+(\d+)", text).group(1))  # type: ignore[union-attr]
    nm = subprocess.run(["avr-nm", "-S", str(elf)], capture_output=True, text=True, check=True)
    sizes = {
        p[3]: int(p[1], 16) for p in (ln.split() for ln in nm.stdout.splitlines()) if len(p) == 4
    }
    return {
        "flash_bytes": flash,
        "flash_of_256k": flash / (256 * 1024),
        "sram_bytes": ram,
        "sram_of_8k": ram / 8192,
        "window_bytes": sizes["window"],
        "window_of_8k": sizes["window"] / 8192,
    }


def _isr() -> dict[str, Any]:
    from rtrkit.model.robot import load_robot
    from rtrkit.pack import firmware as F

    rb = load_robot("paper-prototype")
    elf = F.build_image(rb)
    subprocess.run(
        ["make", "-s", "-C", str(F.FIRMWARE_DIR), "isr-bench", f"OUT={elf.parent}"], check=True
    )
    exe = F.build_harness()
    with tempfile.TemporaryDirectory() as d:
        subprocess.run(
            [
                str(exe),
                str(elf.parent / "rtr-isr-bench.elf"),
                f"--state={d}",
                "--no-pace",
                "--quit-after-us=2000000",
                *F.FirmwareConfig.of(rb).harness_args(),
            ],
            check=True,
            capture_output=True,
        )
        t = json.loads((Path(d) / "timing.json").read_text())
    return {
        "isr_max_cycles": t["isr_max_cycles"],
        "isr_max_us": t["isr_max_cycles"] / 16,
        "isr_period_cycles": F_CPU // F.TICK_HZ,
        "isr_load": t["isr_load"],
        "pulses_per_s": [p / 2 for p in t["pulses"]],
    }


def _frames() -> dict[str, Any]:
    from rtrkit.model.robot import load_robot
    from rtrkit.pack import firmware as F
    from test_firmware_conformance import Line, _first_line, _script

    rb = load_robot("planar-7")
    with tempfile.TemporaryDirectory() as d:
        fw = F.FirmwarePack(rb, d, fresh=True).start()
        try:
            _first_line(fw.device)
            line = Line(fw.device)
            script = [
                r.replace(b"joints=6 pulleys=12", b"joints=7 pulleys=14")
                for r in _script(random.Random(3), 400)
            ]
            from test_firmware_conformance import frame

            n = 0
            for raw in script:
                line.send_raw(raw if b"HELLO" not in raw else frame(raw.split(b"*")[0].decode()))
                line.read()
                n += 1
            seq = 60000
            line.ask(f"{seq} HELLO ver=1 joints=7 pulleys=14")
            for k in range(20):
                line.ask(f"{seq + 1 + k} STATUS")
            line.close()
        finally:
            fw.stop()
        t = json.loads((Path(d) / "timing.json").read_text())
    return {
        "frames": n + 21,
        "to_first_byte_cycles": t["frame_to_first_byte_max_cycles"],
        "to_first_byte_us": t["frame_to_first_byte_max_cycles"] / 16,
        "to_last_byte_cycles": t["frame_to_reply_max_cycles"],
        "to_last_byte_ms": t["frame_to_reply_max_cycles"] / 16000,
        "irq_off_max_cycles": t["irq_off_max_cycles"],
        "irq_off_max_us": t["irq_off_max_cycles"] / 16,
    }


def _quiet_execute(plan: Path, device: str, journal: Path, resume: bool, out: list[Any]) -> None:
    from rtrkit.pack.driver import Pack
    from rtrkit.pack.execute import execute, load_run_input
    from rtrkit.pack.journal import Journal

    try:
        inp = load_run_input(str(plan))
        with Journal(journal) as j, Pack(device) as pack:
            out.append(execute(pack, inp, j, resume=resume))
    except Exception as exc:  # a lost link is a safe stop too
        out.append(exc)


def _check_plan(fw: Any, rb: Any, plan: Path, cut_ops: set[int]) -> dict[str, Any]:
    """Every operation completed exactly once; an operation started again only after a
    power cut (a ``power-loss`` record between its starts in the firmware's record)."""
    from pack_plans import op_counts
    from rtrkit.pack.execute import expand_program

    n = len(expand_program(rb, json.loads((plan / "program.json").read_text())))
    log = fw.op_log()
    starts, dones = op_counts(log)
    repeated = sorted(k for k, c in starts.items() if c > 1)
    unexplained = []
    for k in repeated:
        idx = [i for i, r in enumerate(log) if r["event"] == "start" and r["op"] == k]
        for a, b in itertools.pairwise(idx):
            if not any(r["event"] == "power-loss" for r in log[a:b]):
                unexplained.append(k)
    return {
        "ops": n,
        "all_done_once": dones == {k: 1 for k in range(1, n + 1)},
        "restarted": repeated,
        "repeat_ok": not unexplained,
    }


def _power_cuts(n_cuts: int, seed: int, tmp: Path) -> dict[str, Any]:
    """Cuts at seeded instants spread over each plan: a seeded set of operation ids, and
    for each a seeded delay (0..0.3 s) after that operation started (during it, or after
    it, between operations), then ``--resume``."""
    from pack_plans import plan_start, write_plan
    from rtrkit.pack import firmware as F
    from rtrkit.pack.execute import expand_program

    rng = random.Random(seed)
    cuts, plans = 0, []
    for name in ["obstacle-avoidance", "confined-channel", "narrow-gap"] * 10:
        if cuts >= n_cuts:
            break
        plan = write_plan(name, tmp / f"plan-{name}")
        rb, start, _ = plan_start(plan)
        n = len(expand_program(rb, json.loads((plan / "program.json").read_text())))
        targets = sorted(rng.sample(range(1, n + 1), min(n_cuts - cuts, (2 * n) // 3)))
        folder = tmp / f"fw-{name}-{cuts}"
        with F.FirmwarePack(rb, folder, fresh=True, start_state=start) as fw:
            journal = folder / "j.sqlite"
            resume, done, plan_cuts, cut_ops = False, False, 0, set()
            stops: list[str] = []
            for _ in range(200):
                out: list[Any] = []
                cut_now = False
                th = threading.Thread(
                    target=_quiet_execute, args=(plan, fw.device, journal, resume, out)
                )
                with (
                    contextlib.redirect_stdout(io.StringIO()),
                    contextlib.redirect_stderr(io.StringIO()),
                ):
                    th.start()
                    if targets:
                        k = targets[0]
                        while th.is_alive() and not any(
                            r["event"] == "start" and r["op"] >= k for r in fw.op_log()
                        ):
                            time.sleep(0.01)
                        time.sleep(rng.uniform(0.0, 0.3))
                        if th.is_alive():
                            recs = fw.op_log()
                            fw.cut_power()
                            cut_now = True
                            targets.pop(0)
                            cuts += 1
                            plan_cuts += 1
                            last = [r for r in recs if r["event"] == "start"]
                            if last and not any(
                                r["event"] == "done" and r["op"] == last[-1]["op"] for r in recs
                            ):
                                cut_ops.add(last[-1]["op"])  # the cut may strike it
                    th.join(120)
                resume = True
                res = out[0] if out else None
                if res is not None and not isinstance(res, Exception) and res.completed:
                    done = True
                    break
                if not cut_now:  # a stop no cut made: say why
                    why = str(res) if isinstance(res, Exception) else (res.fault if res else None)
                    stops.append(str(why)[:300])
                    if len(stops) > 3:
                        break
                time.sleep(0.3)  # the harness's restart
            check = _check_plan(fw, rb, plan, cut_ops)
            plans.append(
                {"plan": name, "cuts": plan_cuts, "completed": done, "stops": stops, **check}
            )
    return {
        "cuts": cuts,
        "plans": plans,
        "all_ok": all(p["completed"] and p["all_done_once"] and p["repeat_ok"] for p in plans),
    }


def _drive(plan: Path, device: str, journal: Path, go: Any) -> None:
    sys.stdout = open(os.devnull, "w")
    sys.stderr = open(os.devnull, "w")
    from rtrkit.pack.driver import Pack
    from rtrkit.pack.execute import execute, load_run_input
    from rtrkit.pack.journal import Journal

    inp = load_run_input(str(plan))
    with Journal(journal) as j, Pack(device) as pack:
        resume = bool(j.meta())
        go.set()
        execute(pack, inp, j, resume=resume)


def _kills(n_kills: int, seed: int, tmp: Path) -> dict[str, Any]:
    from pack_plans import op_counts, plan_start, write_plan
    from rtrkit.pack import firmware as F

    plan = write_plan("obstacle-avoidance", tmp / "plan-kills")
    rb, start, _ = plan_start(plan)
    rng = random.Random(seed)
    ctx = multiprocessing.get_context("fork")
    journal = tmp / "kills.sqlite"
    with F.FirmwarePack(rb, tmp / "fw-kills", fresh=True, start_state=start) as fw:
        for _ in range(n_kills):
            go = ctx.Event()
            p = ctx.Process(target=_drive, args=(plan, fw.device, journal, go))
            p.start()
            try:
                go.wait(30)
                time.sleep(rng.uniform(0.05, 0.8))
            finally:
                if p.pid is not None and p.is_alive():
                    os.kill(p.pid, signal.SIGKILL)
                p.join(10)
        out: list[Any] = []
        with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
            _quiet_execute(plan, fw.device, journal, True, out)
        starts, dones = op_counts(fw.op_log())
        from rtrkit.pack.execute import expand_program

        n = len(expand_program(rb, json.loads((plan / "program.json").read_text())))
    res = out[0]
    return {
        "kills": n_kills,
        "completed": not isinstance(res, Exception) and res.completed,
        "ops": n,
        "all_done_once": dones == {k: 1 for k in range(1, n + 1)},
        "all_started_once": all(c == 1 for c in starts.values()),
    }


def main(argv: list[str] | None = None) -> dict[str, Any]:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cuts", type=int, default=50)
    ap.add_argument("--kills", type=int, default=20)
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args(argv if argv is not None else [])
    from rtrkit.pack import firmware as F

    problem = F.toolchain_problem()
    if problem:
        print(f"bench_firmware: skipped: {problem}")
        return {"skipped": problem}
    out: dict[str, Any] = {"size": _size(), "isr": _isr(), "frames": _frames()}
    with tempfile.TemporaryDirectory() as d:
        out["power_cuts"] = _power_cuts(args.cuts, args.seed, Path(d))
        out["kills"] = _kills(args.kills, args.seed, Path(d))
    print(json.dumps(out, indent=2))
    s, i, fr, pc, k = out["size"], out["isr"], out["frames"], out["power_cuts"], out["kills"]
    out["summary"] = [
        f"flash {s['flash_bytes']} B ({s['flash_of_256k']:.1%}), SRAM {s['sram_bytes']} B "
        f"({s['sram_of_8k']:.1%}), reply window {s['window_bytes']} B ({s['window_of_8k']:.1%})",
        f"step interrupt, six motors at top speed: longest {i['isr_max_cycles']} cycles "
        f"({i['isr_max_us']:.1f} us of {i['isr_period_cycles'] / 16:.0f}), load {i['isr_load']:.1%}",
        f"frame to reply: first byte <= {fr['to_first_byte_cycles']} cycles "
        f"({fr['to_first_byte_us']:.0f} us), last byte <= {fr['to_last_byte_ms']:.1f} ms; "
        f"interrupts off <= {fr['irq_off_max_cycles']} cycles ({fr['irq_off_max_us']:.1f} us)",
        f"power cuts: {pc['cuts']} over {len(pc['plans'])} plan runs, all ok: {pc['all_ok']}",
        f"driver kills: {k['kills']}, completed {k['completed']}, every op done once "
        f"{k['all_done_once']}, started once {k['all_started_once']}",
    ]
    for line in out["summary"]:
        print(line)
    return out


if __name__ == "__main__":
    main(sys.argv[1:])
