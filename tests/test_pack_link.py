"""The simulated pack's link rules, frame by frame over a real pty: at most once per
sequence number and per operation id, ordering, wrap-around, bad frames, no session."""

from __future__ import annotations

import json
from collections.abc import Iterator

import pytest
import serial

from rtrkit.model.robot import load_robot
from rtrkit.pack import protocol as P
from rtrkit.pack.driver import Pack
from rtrkit.pack.sim import FaultSpec, PackSimulator


@pytest.fixture
def link() -> Iterator[tuple[PackSimulator, serial.Serial]]:
    sim = PackSimulator(load_robot("planar-6"), speed=50).start()
    port = serial.Serial(sim.device, timeout=1.0)
    try:
        yield sim, port
    finally:
        port.close()
        sim.stop()


def _say(port: serial.Serial, seq: int, verb: str, **fields: object) -> bytes:
    port.write(P.encode(P.Frame.make(seq, verb, **fields)))
    return _reply(port)


def _reply(port: serial.Serial) -> bytes:
    """The next non-event line."""
    while True:
        line = port.readline()
        assert line, "no reply within 1 s"
        if not line.startswith(b"!"):
            return line


def _hello(port: serial.Serial, seq: int) -> None:
    r = P.decode(_say(port, seq, "HELLO", ver=1, joints=6, pulleys=12))
    assert r.verb == "ACK" and r.args == ("HELLO",)


def test_no_session_then_handshake(link: tuple[PackSimulator, serial.Serial]) -> None:
    _, port = link
    assert P.decode(_say(port, 5, "STATUS")).args == ("NOSESSION",)
    assert P.decode(_say(port, 1, "HELLO", ver=2, joints=6, pulleys=12)).args == ("VERSION",)
    r = P.decode(_say(port, 1, "HELLO", ver=1, joints=7, pulleys=14))
    assert r.args == ("GEOMETRY",) and r.get("joints") == "6" and r.get("pulleys") == "12"
    _hello(port, 1)
    assert P.decode(_say(port, 2, "STATUS")).args == ("STATUS",)


def test_a_sequence_number_is_executed_at_most_once(
    link: tuple[PackSimulator, serial.Serial],
) -> None:
    sim, port = link
    _hello(port, 10)
    assert P.decode(_say(port, 11, "JOB", id="t1")).verb == "ACK"
    first = _say(port, 12, "HOME", op=1)
    again = _say(port, 12, "HOME", op=1)  # a retransmission: the stored reply, byte for byte
    assert again == first
    # the simulator logs an operation's start before it sends the ACK (PackSimulator._start_op),
    # so a second start, had the retransmission run HOME again, is in the log by now
    starts = [r for r in sim.op_log if r["event"] == "start"]
    assert len(starts) == 1
    # the same operation under a new sequence number: done already, not run again
    r = P.decode(_say(port, 13, "HOME", op=1))
    assert r.get("already") == "1"
    assert len([r for r in sim.op_log if r["event"] == "start"]) == 1
    # operations in order only
    r = P.decode(_say(port, 14, "RAIL", op=3, p=2))
    assert r.args == ("OPSEQ",) and r.get("expected") == "2"
    # a gap in the sequence numbers is refused
    r = P.decode(_say(port, 16, "STATUS"))
    assert r.args == ("SEQ",) and r.get("expected") == "15"


def test_bad_frames_and_wrap_around(link: tuple[PackSimulator, serial.Serial]) -> None:
    _, port = link
    _hello(port, 65534)
    port.write(b"65535 STATUS*0000\n")  # wrong CRC
    bad = P.decode(_reply(port))
    assert bad.seq == 0 and bad.args == ("CRC",)
    assert P.decode(_say(port, 65535, "STATUS")).args == ("STATUS",)
    assert P.decode(_say(port, 1, "STATUS")).args == ("STATUS",)  # 65535 is followed by 1
    assert P.decode(_say(port, 2, "FLY")).args == ("UNKNOWN",)
    r = P.decode(_say(port, 3, "RAIL", op=0, p=99))
    assert r.args == ("NOTHOMED",) or r.get("field") == "p"


def test_driver_sequence_wraps(link: tuple[PackSimulator, serial.Serial]) -> None:
    sim, port = link
    port.close()
    with Pack(sim.device) as pk:
        pk._seq = P.MAX_SEQ - 2  # the next session frames are 65534, 65535, 1, 2
        pk.hello(load_robot("planar-6"))
        for _ in range(4):
            pk.poll()
        assert pk._seq == 3 and pk.retransmissions == 0
    assert json.dumps(sim.status_fields())  # still answering, plain values


def test_events_reach_callbacks(link: tuple[PackSimulator, serial.Serial]) -> None:
    sim, port = link
    port.close()
    rb = load_robot("planar-6")
    seen: list[str] = []
    with Pack(sim.device) as pk:
        pk.on_event(lambda ev: seen.append(ev.verb))
        pk.hello(rb)
        pk.home()
        pk.rail(2)
        done = pk.wind(2, 0.004, 5.0)
        pk.slack(2, 0.0015)
        assert pk.status().locks == "FLLLLL"
    if done.learnt_by == "event":  # (under heavy load the driver may have polled first)
        assert done.fields.get("travel_nm") == "2000000"
    assert seen.count("DONE") == 4 and seen.count("SWITCH") == 1


def test_bench_operations_on_a_noisy_line() -> None:
    """op 0 (bench) operations whose DONE is lost end by POLL once the pack is idle, and a
    stale DONE of an earlier op 0 never ends a later one early."""
    rb = load_robot("planar-6")
    with (
        PackSimulator(rb, speed=20, faults=[FaultSpec.parse("corrupt:rate=0.02:seed=7")]) as sim,
        Pack(sim.device, ack_timeout_s=0.05) as pk,
    ):
        pk.hello(rb)
        pk.home()
        for p in (2, 4, 3):  # J1-unlock, J2-unlock, J2-lock (paired layout)
            pk.rail(p)
            pk.wind(p, 0.004, 5.0)
            pk.slack(p, 0.0015)
        locks = pk.status().locks
        assert pk.bad_frames > 0  # the line was noisy
    assert locks == "FLLLLL"
    assert [r["verb"] for r in sim.op_log if r["event"] == "done"] == [
        "HOME",
        *["RAIL", "WIND", "SLACK"] * 3,
    ]
