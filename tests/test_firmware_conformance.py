"""One conformance suite, two packs: the Python simulated pack and the reference firmware's
compiled image on a simulated ATmega2560 (simavr), both on a real pty through pyserial.

``pack_impl`` runs each frame-level rule of docs/protocol.md's conformance table against
both packs with the answer the specification gives (not either pack's output), among
them the boundary values of tests/test_pack_protocol_strict.py, BUSY / ``running=1``
while an operation runs, ``FAULT TIMEOUT`` and a pack gone silent;
``test_both_packs_answer_a_seeded_script_alike`` sends the same 400 seeded frames (valid
commands and single-fault mutations of them: duplicate, unknown, missing and bare-word
fields, non-canonical and out-of-range values, bad verbs, sequence faults) to both and
requires the same replies byte for byte, so each implementation is the other's
independent reference; ``test_fuzzed_frames_get_byte_identical_replies_on_both_packs``
does the same with hypothesis-drawn batches (random bytes, mutated frames and bytes)
sent to both packs side by side. The end-to-end cases run the firmware only (the Python
pack's are tests/test_pack_run.py, test_pack_resume.py, test_pack_power_loss.py): a plan
to completion with motor positions from the step pulses, 20 kill -9 of the driver then
``--resume`` on a line that corrupts and drops bytes, a power cut mid-operation then
``--resume``, a dead switch; the plan-level fault matrix on both packs is
tests/test_pack_run.py's ``test_fault_matrix`` (``running_pack`` here starts either pack).
The firmware runs in real time, so these are few and short (the 50 power cuts are
``benchmarks/bench_firmware.py``, ``make firmware-check``). Every process is stopped by
its pid in a ``finally``. Skipped, with the reason, without avr-gcc/simavr.
"""

from __future__ import annotations

import json
import multiprocessing
import os
import random
import re
import signal
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import pytest
import serial

from pack_plans import op_counts, plan_start, write_plan
from rtrkit.cli import run as cli
from rtrkit.model.robot import Robot, load_robot
from rtrkit.model.state import RobotState
from rtrkit.pack import firmware as F
from rtrkit.pack import protocol as P
from rtrkit.pack.execute import expand_program

PROBLEM = F.toolchain_problem()
needs_firmware = pytest.mark.skipif(PROBLEM is not None, reason=f"firmware: {PROBLEM}")
IMPLS = [
    "python",
    pytest.param("firmware", marks=needs_firmware),
]
SEED = 20261225


@contextmanager
def running_pack(
    impl: str,
    robot: Robot,
    folder: Path,
    *,
    start: RobotState | None = None,
    faults: list[str] | None = None,
    fault: tuple[str, ...] = (),
    speed: float = 1.0,
) -> Iterator[Any]:
    """A pack of ``impl`` on a pty (its ``device``), stopped on exit. ``fault``: ``rtr
    --fault`` texts (rtrkit.pack.faults), given to either pack (the firmware's through
    ``harness_faults``); ``faults``: raw harness options (firmware only); ``speed``: the
    Python pack's clock (the firmware's is its CPU's cycles, paced to real time)."""
    from rtrkit.pack.faults import FaultSpec

    specs = [FaultSpec.parse(t) for t in fault]
    if impl == "python":
        from rtrkit.pack.sim import PackSimulator

        sim = PackSimulator(robot, start_state=start, faults=specs, speed=speed).start()
        try:
            yield sim
        finally:
            sim.stop()
    else:
        opts = [*F.harness_faults(specs, robot), *(faults or [])]
        fw = F.FirmwarePack(robot, folder, fresh=True, start_state=start, faults=opts)
        fw.start()
        try:
            yield fw
        finally:
            fw.stop()


class Line:
    """Raw frames over pyserial: send a command text (CRC added), read the next reply
    (events, lines starting with "!", are kept apart in ``events``)."""

    def __init__(self, device: str):
        self.port = serial.Serial(device, 115200, timeout=2.0)
        self.events: list[bytes] = []

    def close(self) -> None:
        self.port.close()

    def send_raw(self, raw: bytes) -> None:
        self.port.write(raw)

    def read(self, timeout_s: float = 2.0) -> bytes:
        self.port.timeout = timeout_s
        while True:
            line = self.port.readline()
            if not line.startswith(b"!"):
                return line
            self.events.append(line)

    def ask(self, text: str) -> bytes:
        body = text.encode()
        self.send_raw(body + b"*" + f"{P.crc16_ccitt_false(body):04X}".encode() + b"\n")
        return self.read()


def frame(text: str) -> bytes:
    body = text.encode()
    return body + b"*" + f"{P.crc16_ccitt_false(body):04X}".encode() + b"\n"


def reply_text(raw: bytes) -> str:
    """The reply without its CRC, after checking the CRC (an independent CRC: binascii)."""
    import binascii

    body, _, crc = raw.rstrip(b"\n").rpartition(b"*")
    assert int(crc, 16) == binascii.crc_hqx(body, 0xFFFF), raw
    return body.decode()


HELLO6 = "HELLO ver=1 joints=6 pulleys=12"


def _first_line(device: str, timeout_s: float = 10.0) -> bytes:
    """The first line waiting on the pty, read without flushing it."""
    import select

    fd = os.open(device, os.O_RDWR | os.O_NOCTTY)
    buf = b""
    try:
        t_end = time.monotonic() + timeout_s
        while b"\n" not in buf and time.monotonic() < t_end:
            r, _, _ = select.select([fd], [], [], 0.1)
            if r:
                buf += os.read(fd, 256)
    finally:
        os.close(fd)
    return buf.split(b"\n")[0] + b"\n"


@pytest.fixture(scope="module", params=IMPLS)
def pack_impl(request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory) -> Any:
    """(impl, Line, the first line the pack wrote, the answer to a command before HELLO)
    for a planar-6 pack, straight, every joint locked."""
    impl = request.param
    rb = load_robot("planar-6")
    with running_pack(impl, rb, tmp_path_factory.mktemp(f"pack-{impl}")) as pk:
        first = _first_line(pk.device)  # (pyserial flushes the input when it opens)
        line = Line(pk.device)
        try:
            before = line.ask("3 STATUS")
            yield impl, line, first, before
        finally:
            line.close()


def test_boot_reset_and_no_session(pack_impl: Any) -> None:
    _, _, first, before = pack_impl
    assert reply_text(first) == "!1 RESET cause=BOOT fault_op=0"
    assert reply_text(before) == "3 NAK NOSESSION"


def _session(line: Line, seq: int) -> None:
    assert reply_text(line.ask(f"{seq} {HELLO6}")).startswith(f"{seq} ACK HELLO ver=1 joints=6")


def test_frames_that_fail_the_grammar(pack_impl: Any) -> None:
    _, line, _, _ = pack_impl
    _session(line, 100)
    good = frame("101 POLL")
    bad = [
        b"101 POLL*" + good[-5:-1].lower() + b"\n",  # lower-case CRC digits
        frame("0101 POLL"),  # leading zero
        frame("101  POLL"),  # two spaces
        frame("101 JOB id=x WORD"),  # a word after a field
        frame("101 " + "A" * 17),  # a verb over 16 characters
        frame("101 JOB " + "k" * 17 + "=1"),  # a key over 16 characters
        good[:5] + good[6:],  # a dropped byte
        good[:4] + bytes([good[4] ^ 0x04]) + good[5:],  # a corrupted byte
        b"\r" + good[:-1] + b"\r\r\n",  # CR CR LF
        b"9" * 300 + b"\n",  # over 240 bytes
    ]
    for raw in bad:
        line.send_raw(raw)
        assert reply_text(line.read()) == "0 NAK CRC", raw
    line.send_raw(b"\n\r\n")  # empty lines: no answer
    line.send_raw(good[:-1] + b"\r\n")  # CR LF: as LF
    assert reply_text(line.read()).startswith("101 ACK POLL state=idle")


def test_sequence_numbers(pack_impl: Any) -> None:
    _, line, _, _ = pack_impl
    _session(line, 65534)
    assert reply_text(line.ask("0 POLL")) == "0 NAK SEQ expected=65535"
    assert reply_text(line.ask("!65535 POLL")) == "65535 NAK UNKNOWN"  # not consumed
    assert reply_text(line.ask("65535 ACK POLL")) == "65535 NAK UNKNOWN"
    first = line.ask("65535 POLL")
    assert reply_text(first).startswith("65535 ACK POLL")
    assert line.ask("65535 POLL") == first  # a retransmission: the same bytes
    assert reply_text(line.ask("7 POLL")) == "7 NAK SEQ expected=1"
    assert reply_text(line.ask("1 FOO")) == "1 NAK UNKNOWN"  # consumed
    assert reply_text(line.ask("2 POLL")).startswith("2 ACK POLL")  # 65535 -> 1 -> 2


def test_hello_rules(pack_impl: Any) -> None:
    _, line, _, _ = pack_impl
    _session(line, 500)
    assert reply_text(line.ask("900 HELLO ver=2 joints=x")) == "900 NAK VERSION have=1"
    assert reply_text(line.ask("900 HELLO ver=1 joints=6")) == (
        "900 NAK ARGS field=pulleys why=missing valid=0..255"
    )
    assert reply_text(line.ask("900 HELLO ver=1 joints=7 pulleys=14")) == (
        "900 NAK GEOMETRY joints=6 pulleys=12"
    )
    # a refused HELLO changed nothing: the session goes on at 501
    assert reply_text(line.ask("501 POLL")).startswith("501 ACK POLL")


def test_field_grammar(pack_impl: Any) -> None:
    _, line, _, _ = pack_impl
    _session(line, 1000)
    cases = [
        ("RAIL op=2 p=2 p=999", "NAK ARGS field=p why=duplicate valid=once"),
        ("RAIL op=2 p=2 q=1", "NAK ARGS field=q why=unknown valid=op,p"),
        ("RAIL WORD op=2 p=2", "NAK ARGS field=WORD why=word valid=none"),
        ("RAIL op=+2 p=2", "NAK ARGS field=op why=format valid=0..65535"),
        ("RAIL op=2 p=02", "NAK ARGS field=p why=format valid=1..12"),
        ("RAIL op=-0 p=2", "NAK ARGS field=op why=format valid=0..65535"),
        ("RAIL op=2 p=13", "NAK ARGS field=p why=range valid=1..12"),
        ("RAIL op=2", "NAK ARGS field=p why=missing valid=1..12"),
        (
            "BEND op=1 t1_nm=0 t2_nm=0 t3_nm=0 t4_nm=0 dur_us=10000000000000",
            "NAK ARGS field=dur_us why=range valid=0..600000000",
        ),
        (
            "BEND op=1 t1_nm=200000001 t2_nm=0 t3_nm=0 t4_nm=0 dur_us=0",
            "NAK ARGS field=t1_nm why=range valid=-200000000..200000000",
        ),
        (
            "WIND op=1 p=1 limit_nm=0 timeout_ms=1",
            "NAK ARGS field=limit_nm why=range valid=1..1000000000",
        ),
        (
            "JOB id=" + "a" * 200,
            "NAK ARGS field=id why=format valid=[A-Za-z0-9][A-Za-z0-9_-]{0,15}",
        ),
        ("JOB id=_x", "NAK ARGS field=id why=format valid=[A-Za-z0-9][A-Za-z0-9_-]{0,15}"),
        ("STATUS x=1", "NAK ARGS field=x why=unknown valid=none"),
        ("HOME op=1", "NAK NOJOB"),
    ]
    seq = 1001
    for text, want in cases:
        assert reply_text(line.ask(f"{seq} {text}")) == f"{seq} {want}", text
        seq += 1


def test_operation_order_and_at_most_once(pack_impl: Any) -> None:
    """NOJOB, OPSEQ, NOTHOMED; a HOME done, then already=1; FAULTED after ESTOP before
    BUSY and OPSEQ; CLEAR."""
    impl, line, _, _ = pack_impl
    _session(line, 2000)
    job = f"conf{impl}"
    assert reply_text(line.ask(f"2001 JOB id={job}")) == f"2001 ACK JOB id={job} op_done=0 op_run=0"
    assert reply_text(line.ask("2002 RAIL op=2 p=2")) == "2002 NAK OPSEQ expected=1"
    assert reply_text(line.ask("2003 RAIL op=1 p=2")) == "2003 NAK NOTHOMED"
    assert re.fullmatch(r"2004 ACK HOME op=1 dur_us=\d+", reply_text(line.ask("2004 HOME op=1")))
    seq = 2005
    while "op_done=1" not in reply_text(line.ask(f"{seq} POLL")):  # the DONE's time
        seq += 1
        time.sleep(0.05)
    ask = []
    for text, want in [
        ("HOME op=1", "ACK HOME op=1 already=1"),
        ("WIND op=2 p=3 limit_nm=4000000 timeout_ms=2000", "NAK POSITION rail=1"),
        ("ESTOP", "ACK ESTOP op_run=0"),
        ("RAIL op=9 p=2", "NAK FAULTED fault=NONE fault_op=0"),
        ("CLEAR", "ACK CLEAR"),
        ("RAIL op=9 p=2", "NAK OPSEQ expected=2"),
        ("STATUS", "ACK STATUS"),
    ]:
        seq += 1
        got = reply_text(line.ask(f"{seq} {text}"))
        assert got.startswith(f"{seq} {want}"), (text, got)
        ask.append(got)
    st = ask[-1]
    assert f"state=idle job={job} op_done=1 op_run=0 rail=1 " in st
    assert "sw=000000000000 locks=LLLLLL fault=NONE fault_op=0 clock_us=" in st


class Session:
    """A session on the shared line: numbers in order from ``seq``; ``wait`` polls until a
    reply satisfies a test, for at most the host's bound on an operation announced to take
    ``dur_us`` (docs/protocol.md "Timing": 1.5 x time + 1 s), doubled for a loaded machine."""

    def __init__(self, line: Line, seq: int):
        self.line, self.seq = line, seq
        _session(line, seq)

    def ask(self, text: str) -> str:
        self.seq = self.seq % P.MAX_SEQ + 1
        return reply_text(self.line.ask(f"{self.seq} {text}"))

    def expect(self, text: str, want: str) -> str:
        got = self.ask(text)
        assert got.startswith(f"{self.seq} {want}"), (text, got)
        return got

    def wait(self, text: str, ok: Any, dur_us: int) -> str:
        t_end = time.monotonic() + 2 * (1.5 * dur_us * 1e-6 + 1.0)
        while True:
            got = self.ask(text)
            if ok(got) or time.monotonic() > t_end:
                return got
            time.sleep(0.02)

    def job_homed(self, job: str) -> None:
        """A new job whose HOME (op 1) is done: op_done 1, the carriage at the home pulley."""
        self.expect(f"JOB id={job}", f"ACK JOB id={job} op_done=0 op_run=0")
        home = self.expect("HOME op=1", "ACK HOME op=1 dur_us=")
        dur = int(home.rpartition("=")[2])
        got = self.wait("STATUS", lambda r: " state=idle " in r and " op_done=1 " in r, dur)
        assert " state=idle " in got and " op_done=1 op_run=0 rail=1 " in got, got


def _field(reply: str, key: str) -> str:
    m = re.search(rf" {key}=(\S+)", reply)
    assert m, (key, reply)
    return m.group(1)


def test_a_winding_past_its_timeout_ends_in_fault_timeout(pack_impl: Any) -> None:
    """``timeout_ms`` shorter than the winding to the switch: the ACK announces the timeout,
    the FAULT names TIMEOUT, the joint is uncertain (docs/protocol.md's FAULT codes),
    nothing is done; CLEAR returns to idle with op_done unchanged."""
    impl, line, _, _ = pack_impl
    s = Session(line, 3000)
    s.job_homed(f"tmo{impl}")
    locks = _field(s.expect("STATUS", "ACK STATUS"), "locks")
    assert locks[0] == "L"  # pulley 1 is joint 1's (paired layout)
    line.events.clear()
    s.expect("WIND op=2 p=1 limit_nm=4000000 timeout_ms=1", "ACK WIND op=2 dur_us=1000")
    st = s.wait("STATUS", lambda r: "state=fault" in r, 1000)
    assert "state=fault" in st and " fault=TIMEOUT fault_op=2 " in st, st
    # op_run: "an operation it started and did not finish" (docs/protocol.md)
    assert " op_done=1 op_run=2 " in st and _field(st, "locks") == "?" + locks[1:], st
    faults = [reply_text(e) for e in line.events if b" FAULT " in e]
    assert len(faults) == 1 and re.fullmatch(r"!\d+ FAULT op=2 code=TIMEOUT", faults[0])
    s.expect(
        "WIND op=3 p=1 limit_nm=4000000 timeout_ms=2000", "NAK FAULTED fault=TIMEOUT fault_op=2"
    )
    s.expect("CLEAR", "ACK CLEAR")
    s.expect("POLL", "ACK POLL state=idle op_done=1 op_run=2 fault=NONE")
    s.expect("WIND op=3 p=1 limit_nm=4000000 timeout_ms=2000", "NAK OPSEQ expected=2")


def test_busy_and_running_while_an_operation_runs(pack_impl: Any) -> None:
    """The order of checks while an operation runs (docs/protocol.md "Order of checks",
    rules 22-23): BUSY before OPSEQ, ``running=1`` for the running id, ``already=1`` for a
    done one, the field grammar before either; after ESTOP, FAULTED before OPSEQ. The
    operation is a 30 s dwell (a BEND to where the motors are): it runs throughout."""
    impl, line, _, _ = pack_impl
    s = Session(line, 4000)
    s.job_homed(f"busy{impl}")
    st = s.expect("STATUS", "ACK STATUS")
    bend = "BEND op=2 " + " ".join(f"t{i}_nm={_field(st, f't{i}_nm')}" for i in (1, 2, 3, 4))
    s.expect(bend + " dur_us=30000000", "ACK BEND op=2 dur_us=30000000")
    s.expect("RAIL op=4 p=3", "NAK BUSY op_run=2")
    assert s.ask(bend + " dur_us=30000000") == f"{s.seq} ACK BEND op=2 running=1"
    assert s.ask("RAIL op=1 p=5") == f"{s.seq} ACK RAIL op=1 already=1"
    assert s.ask("RAIL op=4 p=99") == f"{s.seq} NAK ARGS field=p why=range valid=1..12"
    s.expect("JOB id=other", "NAK BUSY op_run=2")
    s.expect("POLL", "ACK POLL state=busy op_done=1 op_run=2")
    s.expect("ESTOP", "ACK ESTOP op_run=2")
    s.expect("RAIL op=4 p=3", "NAK FAULTED fault=ESTOP fault_op=2")
    s.expect("CLEAR", "ACK CLEAR")
    s.expect("RAIL op=4 p=3", "NAK OPSEQ expected=2")
    st = s.expect("STATUS", "ACK STATUS state=idle")
    assert f" job=busy{impl} op_done=1 op_run=2 " in st and " fault=NONE fault_op=2 " in st, st


def test_boundary_values_on_both_packs(pack_impl: Any) -> None:
    """tests/test_pack_protocol_strict.py's boundary values (both ends of every range), each
    in a new job homed at pulley 1 (op 0 aside): the ACK announces a time within the protocol's range
    (a BEND at least the requested), the refusals name the state. A rail move is waited
    for (an interrupted one would lose the rail); the others are stopped by ESTOP."""
    from test_pack_protocol_strict import BOUNDARY_CASES

    impl, line, _, _ = pack_impl
    s = Session(line, 5000)
    for k, (verb, fields, outcome) in enumerate(BOUNDARY_CASES):
        if fields["op"] != 0 or k == 0:
            s.job_homed(f"bnd{k}{impl}")
        # (a bench operation, op 0, runs in the job before it where the carriage is: the
        # rail case before it left it at pulley 12, which spares two 1.75 s rail moves)
        text = " ".join([verb, *(f"{key}={v}" for key, v in fields.items())])
        got = s.ask(text)
        if outcome != "ACK":
            assert re.fullmatch(rf"{s.seq} NAK {outcome}( \S+)*", got), (text, got)
            s.expect("POLL", "ACK POLL state=idle op_done=1 op_run=0")
            continue
        m = re.fullmatch(rf"{s.seq} ACK {verb} op={fields['op']} dur_us=(\d+)", got)
        assert m, (text, got)
        dur = int(m.group(1))
        assert 0 <= dur <= P.MAX_OP_US and dur >= fields.get("dur_us", 0), (text, got)
        if verb == "RAIL":
            st = s.wait("STATUS", lambda r: " state=idle " in r, dur)
            assert "state=idle" in st and f"rail={fields['p']} " in st, (text, st)
        else:
            s.expect("ESTOP", "ACK ESTOP op_run=")
            s.expect("CLEAR", "ACK CLEAR")


@pytest.mark.parametrize("impl", IMPLS)
def test_a_silent_pack_is_a_lost_link(impl: str, tmp_path: Path) -> None:
    """A pack that stops answering mid-session (the Python pack's ``silent`` fault; the
    firmware's harness stopped by SIGSTOP, a hung controller): the driver retransmits the
    frame, then gives up with LinkLostError "does not answer" once nothing has come for
    its silence time (1.5 s). The same fault in a plan run
    is tests/test_pack_run.py's ``silent:after=9`` (a safe stop naming the lost link)."""
    from rtrkit.model.errors import LinkLostError
    from rtrkit.pack.driver import Pack

    rb = load_robot("planar-6")
    with running_pack(impl, rb, tmp_path / impl) as pk:
        stopped: list[int] = []
        try:
            with Pack(pk.device) as host:
                host.hello(rb)
                assert host.status().locks == "LLLLLL"
                if impl == "python":
                    pk._go_silent()
                else:
                    assert pk.proc is not None
                    os.kill(pk.proc.pid, signal.SIGSTOP)
                    stopped.append(pk.proc.pid)
                with pytest.raises(LinkLostError, match="does not answer"):
                    host.status()
                assert host.retransmissions >= 1
        finally:
            for pid in stopped:
                os.kill(pid, signal.SIGCONT)


def _script(rng: random.Random, n: int) -> list[bytes]:
    """``n`` seeded frames for planar-6 that start no motion (no HOME: every carriage
    command is NOTHOMED, every job operation out of order or refused)."""
    valid = [
        "STATUS",
        "POLL",
        "CLEAR",
        "JOB id=abc",
        "JOB id=Z9_-x",
        "RAIL op=0 p=2",
        "WIND op=0 p=1 limit_nm=4000000 timeout_ms=2000",
        "SLACK op=0 p=12 dist_nm=1500000",
        "RAIL op=5 p=1",
        "BEND op=7 t1_nm=0 t2_nm=0 t3_nm=0 t4_nm=0 dur_us=0",
        "HOME op=9",
    ]
    values = ["+1", "01", "-0", "1.5", "1e3", "x", "-1", "65536", "10000000000000", "200000001"]
    out: list[bytes] = []
    seq = rng.randrange(1, 60000)
    out.append(frame(f"{seq} {HELLO6}"))
    for _ in range(n):
        base = rng.choice(valid)
        verb, *fields = base.split(" ")
        kind = rng.randrange(10)
        if kind == 1 and fields:
            fields.append(rng.choice(fields))  # duplicate
        elif kind == 2 and fields:
            fields.pop(rng.randrange(len(fields)))  # missing
        elif kind == 3:
            fields.insert(rng.randrange(len(fields) + 1), "zz=1")  # unknown
        elif kind == 4:
            fields.insert(0, "WORD")  # bare word
        elif kind == 5 and fields:
            i = rng.randrange(len(fields))
            fields[i] = fields[i].split("=")[0] + "=" + rng.choice(values)
        elif kind == 6:
            verb = rng.choice(["FOO", "SIMSTATEX", "STATU"])
        seqk = rng.randrange(10)
        if seqk == 0:
            s = 0
        elif seqk == 1:
            s = rng.randrange(1, 65536)  # out of order (or, by chance, in the window)
        else:
            seq = seq % 65535 + 1
            s = seq
        out.append(frame(" ".join([str(s), verb, *fields])))
        if rng.randrange(20) == 0:
            out.append(out[-1])  # a retransmission
    return out


def _normal(raw: bytes) -> str:
    """A reply as both packs must give it: STATUS's clock and the simulator's HELLO
    extras (sim=1 speed=S) removed, the rest byte for byte."""
    t = reply_text(raw)
    t = re.sub(r" clock_us=\d+", "", t)
    return re.sub(r" sim=1 speed=\S+", "", t)


@needs_firmware
def test_both_packs_answer_a_seeded_script_alike(tmp_path: Path) -> None:
    rb = load_robot("planar-6")
    script = _script(random.Random(SEED), 400)
    answers: dict[str, list[str]] = {}
    for impl in ("python", "firmware"):
        with running_pack(impl, rb, tmp_path / impl) as pk:
            _first_line(pk.device)  # the boot's RESET, whole, before pyserial opens
            line = Line(pk.device)
            try:
                got = []
                for raw in script:
                    line.send_raw(raw)
                    got.append(_normal(line.read()))
                answers[impl] = got
            finally:
                line.close()
    diffs = [
        (raw, a, b)
        for raw, a, b in zip(script, answers["python"], answers["firmware"], strict=True)
        if a != b
    ]
    assert not diffs, diffs[:5]
    kinds = {a.split(" ")[1] + " " + a.split(" ")[2] for a in answers["python"]}
    assert {"NAK ARGS", "NAK SEQ", "NAK UNKNOWN", "NAK NOTHOMED", "ACK STATUS"} <= kinds


# ---- end to end, the firmware in simavr -------------------------------------------------------


def _run(plan: Path, device: str, journal: Path, *extra: str) -> int:
    return cli(
        [
            "run",
            str(plan),
            "--accept-unverified",
            "--port",
            device,
            "--journal",
            str(journal),
            *extra,
        ]
    )


def _check_positions(fw: F.FirmwarePack, rb: Robot, plan: Path, start_done: int = 0) -> None:
    """At every operation's end, the mechanism reconstructed from the step pulses is where
    the program puts it: each bending motor within one step of its target, the carriage
    exactly at its pulley."""
    ops = expand_program(rb, json.loads((plan / "program.json").read_text()))
    cfg = fw.config
    done = {r["op"]: r for r in fw.op_log() if r["event"] == "done"}
    target: list[int] | None = None
    rail: int | None = None
    for k, op in enumerate(ops, start=1):
        if op.verb == "BEND":
            target = [
                round(op.fields[f"t{i}_nm"] * 1e-9 * cfg.bend_steps_per_m) for i in (1, 2, 3, 4)
            ]
        if op.verb == "RAIL":
            rail = (op.fields["p"] - 1) * cfg.rail_steps_per_pitch
        if op.verb == "HOME":
            rail = (cfg.home_pulley - 1) * cfg.rail_steps_per_pitch
        rec = done[k]
        if target is not None:
            # one step: the firmware rounds each target in single precision
            assert max(abs(a - b) for a, b in zip(rec["bend"], target, strict=True)) <= 1, (k, rec)
        if rail is not None:
            assert rec["carriage"] == rail, (k, rec)


@needs_firmware
def test_the_demo_plan_runs_on_the_firmware(tmp_path: Path) -> None:
    plan = write_plan("obstacle-avoidance", tmp_path / "plan")  # the demo's plan
    rb, start, _ = plan_start(plan)
    with running_pack("firmware", rb, tmp_path / "fw", start=start) as fw:
        assert _run(plan, fw.device, tmp_path / "j.sqlite") == 0
        _check_positions(fw, rb, plan)
        starts, dones = op_counts(fw.op_log())
        n = len(expand_program(rb, json.loads((plan / "program.json").read_text())))
        assert dones == {k: 1 for k in range(1, n + 1)} and starts == dones
        line = Line(fw.device)
        try:
            _session_any(line, rb)
            st = reply_text(line.ask("2 STATUS"))
            assert "locks=" + "L" * rb.n_joints in st and f"op_done={n} " in st
        finally:
            line.close()


def _session_any(line: Line, rb: Robot) -> None:
    r = reply_text(line.ask(f"1 HELLO ver=1 joints={rb.n_joints} pulleys={2 * rb.n_joints}"))
    assert r.startswith("1 ACK HELLO"), r


def _drive(plan: Path, device: str, journal: Path, go: Any) -> None:
    from rtrkit.pack.driver import Pack
    from rtrkit.pack.execute import execute, load_run_input
    from rtrkit.pack.journal import Journal

    inp = load_run_input(plan)
    with Journal(journal) as j, Pack(device) as pack:
        resume = bool(j.meta())
        go.set()
        execute(pack, inp, j, resume=resume)


@needs_firmware
def test_kill_the_driver_then_resume_on_the_firmware(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """20 seeded kill -9 of the driver during the demo plan (each 0.05-0.6 s after the
    driver is in its session, so that the plan, 12 s of operations, is still running at the
    20th), then ``rtr run --resume``, on a line that corrupts and drops bytes both ways:
    every kill struck a running driver, every operation started and done once by the
    firmware's own record, the faults costing retransmissions only."""
    plan = write_plan("obstacle-avoidance", tmp_path / "plan")
    rb, start, _ = plan_start(plan)
    rng = random.Random(SEED)
    journal = tmp_path / "j.sqlite"
    ctx = multiprocessing.get_context("fork")
    faults = ["--corrupt=0.002", "--drop=0.001", "--seed=7"]
    struck = 0
    with running_pack("firmware", rb, tmp_path / "fw", start=start, faults=faults) as fw:
        for _ in range(20):
            go = ctx.Event()
            driver = ctx.Process(target=_drive, args=(plan, fw.device, journal, go))
            driver.start()
            try:
                assert go.wait(30)
                time.sleep(rng.uniform(0.05, 0.6))
            finally:
                if driver.pid is not None and driver.is_alive():
                    os.kill(driver.pid, signal.SIGKILL)
                    struck += 1
                driver.join(timeout=10)
        capsys.readouterr()
        assert struck == 20  # none had finished the plan: each kill cut a run
        assert _run(plan, fw.device, journal, "--resume", "--json") == 0
        assert json.loads(capsys.readouterr().out)["retransmissions"] > 0
        starts, dones = op_counts(fw.op_log())
        n = len(expand_program(rb, json.loads((plan / "program.json").read_text())))
        assert dones == {k: 1 for k in range(1, n + 1)}
        assert all(c == 1 for c in starts.values())  # a killed driver cuts no operation
        _check_positions(fw, rb, plan)


@needs_firmware
def test_a_power_cut_mid_operation_then_resume(tmp_path: Path) -> None:
    """The harness cuts the power half-way through the 6th operation (EEPROM and mechanism
    kept); the run stops safely, ``--resume`` finishes it; nothing completed twice."""
    plan = write_plan("confined-channel", tmp_path / "plan")
    rb, start, _ = plan_start(plan)
    journal = tmp_path / "j.sqlite"
    with running_pack(
        "firmware", rb, tmp_path / "fw", start=start, faults=["--cut-nth-op=6"]
    ) as fw:
        assert _run(plan, fw.device, journal) == 1
        assert _run(plan, fw.device, journal, "--resume") == 0
        starts, dones = op_counts(fw.op_log())
        n = len(expand_program(rb, json.loads((plan / "program.json").read_text())))
        assert dones == {k: 1 for k in range(1, n + 1)}
        assert starts[6] == 2 and all(c == 1 for k, c in starts.items() if k != 6)
        assert any(r["event"] == "power-loss" for r in fw.op_log())
        _check_positions(fw, rb, plan)


@needs_firmware
def test_a_dead_switch_stops_the_run_safely(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    plan = write_plan("confined-channel", tmp_path / "plan")
    rb, start, _ = plan_start(plan)
    with running_pack(
        "firmware", rb, tmp_path / "fw", start=start, faults=["--dead-switch=any"]
    ) as fw:
        assert _run(plan, fw.device, tmp_path / "j.sqlite") == 1
        err = capsys.readouterr().err
        assert "NOSWITCH" in err and "--resume" in err
        faults = [r for r in fw.op_log() if r["event"] == "fault"]
        assert faults and faults[0]["code"] == 1  # NOSWITCH


# ---- fuzzed frames, both packs side by side ---------------------------------------------------

#: commands that start no motion on a pack never homed (no HOME; BEND only as an operation
#: out of order): whatever a mutation makes of them, no reply depends on time
FUZZ_VALID = [
    "STATUS",
    "POLL",
    "CLEAR",
    "ESTOP",
    "JOB id=abc",
    "JOB id=Z9_-x",
    "RAIL op=0 p=2",
    "RAIL op=5 p=1",
    "WIND op=0 p=1 limit_nm=4000000 timeout_ms=2000",
    "SLACK op=0 p=12 dist_nm=1500000",
    "BEND op=7 t1_nm=0 t2_nm=0 t3_nm=0 t4_nm=0 dur_us=0",
    HELLO6,
    "HELLO ver=1 joints=7 pulleys=14",
    "HELLO ver=2 joints=6 pulleys=12",
]
#: values a mutation puts in a field: non-canonical, out of range, or in range but never an
#: operation id that could start one (0, or 1 after a JOB)
FUZZ_VALUES = ["+1", "01", "-0", "1.5", "1e3", "x", "-1", "65536", "10000000000000", "7", "13"]


def _fuzz_lines() -> Any:
    """A hypothesis strategy: a list of 1..6 lines (each ending in LF) for a planar-6 pack:
    random bytes, valid commands, and valid commands with a mutated field, verb, sequence
    number or byte. A sequence number is drawn relative to the next one the packs expect
    (``0`` stands for it: :func:`_resolve` fills it in), so that many frames are consumed."""
    from hypothesis import strategies as st

    def text_frame(draw: Any) -> tuple[str, str]:
        base = draw(st.sampled_from(FUZZ_VALID))
        verb, *fields = base.split(" ")
        kind = draw(st.sampled_from(["valid", "dup", "drop", "unknown", "word", "value", "verb"]))
        if kind == "dup" and fields:
            fields.append(draw(st.sampled_from(fields)))
        elif kind == "drop" and fields:
            fields.pop(draw(st.integers(0, len(fields) - 1)))
        elif kind == "unknown":
            fields.insert(draw(st.integers(0, len(fields))), "zz=1")
        elif kind == "word":
            fields.insert(draw(st.integers(0, len(fields))), "WORD")
        elif kind == "value" and fields:
            i = draw(st.integers(0, len(fields) - 1))
            fields[i] = fields[i].split("=")[0] + "=" + draw(st.sampled_from(FUZZ_VALUES))
        elif kind == "verb":
            verb = draw(st.sampled_from(["FOO", "STATU", "SIMSTATEX", "ACK", "NAK", "!5"]))
        seq = draw(st.sampled_from(["next", "next", "next", "again", "zero", "far"]))
        return seq, " ".join([verb, *fields])

    @st.composite
    def line(draw: Any) -> tuple[str, Any]:
        kind = draw(st.sampled_from(["random", "frame", "frame", "frame", "bytes"]))
        if kind == "random":
            raw = draw(st.binary(max_size=300)).replace(b"\n", b"")
            return "raw", raw + b"\n"
        seq, text = text_frame(draw)
        if kind == "frame":
            return seq, (text, None)
        # a byte of the framed line flipped, dropped or doubled (the CRC must catch it)
        op = draw(st.sampled_from(["flip", "drop", "dup"]))
        return seq, (text, (op, draw(st.integers(0, 10_000)), draw(st.integers(0, 7))))

    return st.lists(line(), min_size=1, max_size=6)


def _resolve(item: tuple[str, Any], expected: int) -> tuple[bytes, int]:
    """The line's bytes for the next expected sequence number ``expected``; the number
    the packs expect after it if the frame is consumed (its reply says whether it was)."""
    seq_kind, what = item
    if seq_kind == "raw":
        return what, expected
    text, mutation = what
    seq = {
        "next": expected,
        "again": (expected - 2) % P.MAX_SEQ + 1,  # the last number: a retransmission
        "zero": 0,
        "far": (expected + 999) % P.MAX_SEQ + 1,
    }[seq_kind]
    raw = frame(f"{seq} {text}")
    if mutation is not None:
        op, pos, bit = mutation
        i = pos % (len(raw) - 1)  # never the LF
        if op == "flip":
            flipped = raw[i] ^ (1 << bit)
            raw = raw[:i] + bytes([flipped if flipped != 0x0A else raw[i] ^ 0x01]) + raw[i + 1 :]
        elif op == "drop":
            raw = raw[:i] + raw[i + 1 :]
        else:
            raw = raw[:i] + raw[i : i + 1] + raw[i:]
    return raw, expected


def _n_replies(raw: bytes) -> int:
    """How many replies the lines of ``raw`` get (rule 25): one per line, but none for an
    empty line or a lone CR."""
    return sum(1 for ln in raw.split(b"\n")[:-1] if ln not in (b"", b"\r"))


@pytest.fixture(scope="module")
def both_packs(tmp_path_factory: pytest.TempPathFactory) -> Iterator[dict[str, Line]]:
    """A planar-6 Python pack and firmware side by side, each on its line, in a session
    whose next sequence number is 1."""
    rb = load_robot("planar-6")
    root = tmp_path_factory.mktemp("fuzz")
    with (
        running_pack("python", rb, root / "python") as py,
        running_pack("firmware", rb, root / "firmware") as fw,
    ):
        lines: dict[str, Line] = {}
        try:
            for impl, pk in (("python", py), ("firmware", fw)):
                _first_line(pk.device)
                lines[impl] = Line(pk.device)
                assert reply_text(lines[impl].ask(f"65535 {HELLO6}")).startswith("65535 ACK")
            yield lines
        finally:
            for ln in lines.values():
                ln.close()


@needs_firmware
def test_fuzzed_frames_get_byte_identical_replies_on_both_packs(
    both_packs: dict[str, Line],
) -> None:
    """Hypothesis draws lines (random bytes; valid commands and commands with a duplicate,
    missing, unknown or bare-word field, a non-canonical or out-of-range value, a bad verb;
    the next sequence number, a retransmission, 0 or one out of the window; a flipped,
    dropped or doubled byte) and sends each batch to both packs: their replies must be the
    same byte for byte (STATUS's clock and the simulator's HELLO extras aside), as many as
    the lines that are not empty (rule 25), each with a good CRC, and after every batch both
    must answer a probe (``0 POLL``: ``0 NAK SEQ expected=N``, consuming nothing, which gives
    the next number). 50 examples, derandomized (the same on every run, not by load), no
    deadline (the firmware runs in real time)."""
    from hypothesis import HealthCheck, given, settings

    state = {"expected": 1}

    @settings(
        max_examples=50,
        deadline=None,
        derandomize=True,
        database=None,
        suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
    )
    @given(_fuzz_lines())
    def run(batch: list[tuple[str, Any]]) -> None:
        raws = [_resolve(item, state["expected"])[0] for item in batch]
        got: dict[str, list[str]] = {}
        for impl, line in both_packs.items():
            replies = []
            for raw in raws:
                line.send_raw(raw)
                for _ in range(_n_replies(raw)):
                    r = line.read()
                    assert r.endswith(b"\n"), (impl, raw, r)  # it answered (no 2 s silence)
                    replies.append(_normal(r))
            probe = reply_text(line.ask("0 POLL"))
            assert probe.startswith("0 NAK SEQ expected="), (impl, probe)
            replies.append(probe)
            got[impl] = replies
        assert got["python"] == got["firmware"], (raws, got)
        state["expected"] = int(got["python"][-1].rpartition("=")[2])
        kinds.update(r.split(" ")[1] + " " + r.split(" ")[2] for r in got["python"][:-1])

    kinds: set[str] = set()
    run()
    # the draws reached the link layer and the field grammar, not only the CRC check
    assert {"NAK CRC", "NAK SEQ", "NAK ARGS", "NAK UNKNOWN"} <= kinds, kinds
    assert any(k.startswith("ACK ") for k in kinds), kinds
