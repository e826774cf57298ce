"""The pack protocol's strict grammar (issue 21): every defect an independent tester found,
as a test, and the static proof that every reply the pack may send fits in a frame.

Most tests drive the simulated pack's real input path in-process (``pack_bench.Bench``);
the link-level ones (CR LF, the boot's RESET) go over the real pty. Expected replies are
worked out by hand from docs/protocol.md and planar-6's geometry (6 joints, 12 pulleys,
home pulley 1); frames are built with Python's ``binascii.crc_hqx`` CRC."""

from __future__ import annotations

import os
import select
from collections.abc import Iterator

import pytest

from pack_bench import JOB, Bench, frame, raw_frame, replies, robot, state_of
from rtrkit.model.errors import PackError, ProtocolError
from rtrkit.model.robot import Robot
from rtrkit.pack import protocol as P
from rtrkit.pack.sim import PackSimulator


def _f(line: bytes) -> P.Frame:
    return P.decode(line)


@pytest.fixture
def bench() -> Iterator[Bench]:
    with Bench(setup_seq=100) as b:  # next number 103, op_done 1, idle, rail at pulley 1
        yield b


def _nak_args(line: bytes, seq: int, field: str, why: str) -> P.Frame:
    r = _f(line)
    assert (r.seq, r.verb, r.args) == (seq, "NAK", ("ARGS",)), line
    assert r.get("field") == field and r.get("why") == why, line
    return r


# ---- duplicate keys, unknown keys, words, non-canonical integers, ranges ------------------


def test_a_duplicate_key_is_refused_and_nothing_moves(bench: Bench) -> None:
    # the tester's case: RAIL p=2 p=999 was validated on p=2 and moved by p=999
    before = state_of(bench.sim)
    (r,) = bench.send(raw_frame("103", "RAIL", "op=2", "p=2", "p=999"))
    _nak_args(r, 103, "p", "duplicate")
    assert state_of(bench.sim) == before
    # the number is consumed: the retransmission gets the same NAK, byte for byte
    assert bench.send(raw_frame("103", "RAIL", "op=2", "p=2", "p=999")) == [r]
    # and the pack still moves correctly: RAIL to 2 then HOME take the 1-pulley time
    (ok,) = bench.say(104, "RAIL", op=2, p=2)
    assert _f(ok).args == ("RAIL",)
    rail_us = int(_f(ok).get("dur_us") or -1)
    # finish the rail move now, whatever the clock says: every phase and its end are due
    op = bench.sim.current
    assert op is not None
    op.phases = [(0.0, fn) for _, fn in op.phases]
    op.end_wall = 0.0
    bench.run_phases()
    assert bench.sim.current is None
    (home,) = replies(bench.say(105, "HOME", op=3))
    assert int(_f(home).get("dur_us") or -1) == rail_us  # one pulley back, not 998


@pytest.mark.parametrize(
    "tokens, field, why",
    [
        (("op=2", "p=2", "q=1"), "q", "unknown"),
        (("op=2", "p=2", "speed=9"), "speed", "unknown"),
        (("NOW", "op=2", "p=2"), "NOW", "word"),
        (("op=2", "p=+2"), "p", "format"),
        (("op=2", "p=02"), "p", "format"),
        (("op=+2", "p=2"), "op", "format"),
        (("op=-0", "p=2"), "op", "format"),
        (("op=2", "p=1.5"), "p", "format"),  # the tester's field=1.5: names the field now
        (("op=2", "p=0x2"), "p", "format"),
        (("op=2", "p=13"), "p", "range"),  # 12 pulleys
        (("op=2", "p=0"), "p", "range"),
        (("op=65536", "p=2"), "op", "range"),
        (("op=2",), "p", "missing"),
    ],
)
def test_rail_field_grammar(bench: Bench, tokens: tuple[str, ...], field: str, why: str) -> None:
    before = state_of(bench.sim)
    (r,) = bench.send(raw_frame("103", "RAIL", *tokens))
    _nak_args(r, 103, field, why)
    assert state_of(bench.sim) == before


@pytest.mark.parametrize(
    "verb, tokens, field, why, valid",
    [
        ("STATUS", ("x=1",), "x", "unknown", "none"),
        ("STATUS", ("NOW",), "NOW", "word", "none"),
        ("ESTOP", ("op=1",), "op", "unknown", "none"),
        ("POLL", ("ALL",), "ALL", "word", "none"),
        # the tester's ~116 days: dur_us=10000000000000
        (
            "BEND",
            ("op=2", "t1_nm=0", "t2_nm=0", "t3_nm=0", "t4_nm=0", "dur_us=10000000000000"),
            "dur_us",
            "range",
            "0..600000000",
        ),
        # the tester's unanswered BEND: t1_nm=200000001 (0.2 m and 1 nm)
        (
            "BEND",
            ("op=2", "t1_nm=200000001", "t2_nm=0", "t3_nm=0", "t4_nm=0", "dur_us=1"),
            "t1_nm",
            "range",
            "-200000000..200000000",
        ),
        (
            "BEND",
            ("op=2", "t1_nm=0", "t2_nm=0", "t3_nm=0", "t4_nm=0", "dur_us=-1"),
            "dur_us",
            "range",
            "0..600000000",
        ),
        (
            "WIND",
            ("op=2", "p=1", "limit_nm=0", "timeout_ms=1"),
            "limit_nm",
            "range",
            "1..1000000000",
        ),
        (
            "WIND",
            ("op=2", "p=1", "limit_nm=1", "timeout_ms=600001"),
            "timeout_ms",
            "range",
            "1..600000",
        ),
        ("SLACK", ("op=2", "p=1", "dist_nm=-1"), "dist_nm", "range", "0..1000000000"),
        ("HOME", ("op=1", "op=1"), "op", "duplicate", "once"),
    ],
)
def test_every_error_gets_a_nak_that_fits(
    bench: Bench, verb: str, tokens: tuple[str, ...], field: str, why: str, valid: str
) -> None:
    before = state_of(bench.sim)
    line = raw_frame("103", verb, *tokens)
    (r,) = bench.send(line)
    nak = _nak_args(r, 103, field, why)
    assert nak.get("valid") == valid and len(r) <= P.MAX_FRAME
    assert state_of(bench.sim) == before
    # its number was consumed: a retransmission gets the stored NAK, not NAK SEQ
    assert bench.send(line) == [r]
    assert _f(bench.say(104, "POLL")[0]).args == ("POLL",)


def test_a_long_job_id_is_refused_and_the_pack_keeps_answering(bench: Bench) -> None:
    # the tester's case: a 200-character id was executed (op_done wiped) and then no reply
    # fitted: a traceback, the retransmission got NAK SEQ, HELLO and STATUS went unanswered
    line = frame(103, "JOB", id="a" * 200)
    assert len(line) <= P.MAX_FRAME  # the frame itself is legal; its id is not
    (r,) = bench.send(line)
    _nak_args(r, 103, "id", "format")
    assert bench.sim.job == JOB and bench.sim.op_done == 1 and bench.sim.errors == 0
    assert bench.send(line) == [r]
    (h,) = bench.say(7, "HELLO", ver=1, joints=6, pulleys=12)
    assert _f(h).args == ("HELLO",) and _f(h).get("job") == JOB and _f(h).get("op_done") == "1"
    (s,) = bench.say(8, "STATUS")
    assert _f(s).get("op_done") == "1"
    # the longest id (16) is accepted, opens a new job
    (j,) = bench.say(9, "JOB", id="A" * 16)
    assert _f(j).get("id") == "A" * 16 and _f(j).get("op_done") == "0"
    (j2,) = bench.say(10, "JOB", id="B" * 17)
    _nak_args(j2, 10, "id", "format")


@pytest.mark.parametrize("jid", ["-", "-a", "_a", "a.b", "a+b"])
def test_job_id_characters(bench: Bench, jid: str) -> None:
    (r,) = bench.say(103, "JOB", id=jid)
    _nak_args(r, 103, "id", "format")
    assert bench.sim.job == JOB


# ---- HELLO: version first, a refused HELLO changes nothing, seq 0 reserved ------------------


def test_hello_version_first_then_fields_then_geometry() -> None:
    with Bench(setup_seq=None) as b:
        # a later version's HELLO may carry fields this version does not know: VERSION
        (r,) = b.send(frame(5, "HELLO", ver=2, joints=6, pulleys=12, crc_kind=32))
        assert _f(r).args == ("VERSION",) and _f(r).get("have") == "1"
        (r,) = b.send(frame(5, "HELLO", ver=1, joints=6, pulleys=12, crc_kind=32))
        _nak_args(r, 5, "crc_kind", "unknown")
        (r,) = b.send(frame(5, "HELLO", ver="01", joints=6, pulleys=12))
        _nak_args(r, 5, "ver", "format")
        (r,) = b.send(raw_frame("5", "HELLO", "ver=2", "ver=1", "joints=6", "pulleys=12"))
        _nak_args(r, 5, "ver", "duplicate")
        (r,) = b.send(frame(5, "HELLO", ver=1, joints=7, pulleys=14))
        assert _f(r).args == ("GEOMETRY",)
        assert not b.sim.session  # none of these opened a session
        assert _f(b.say(5, "STATUS")[0]).args == ("NOSESSION",)


def test_a_refused_hello_consumes_no_number_and_keeps_the_session(bench: Bench) -> None:
    (r,) = bench.say(103, "HELLO", ver=2, joints=6, pulleys=12)
    assert _f(r).args == ("VERSION",)
    (r,) = bench.say(103, "HELLO", ver=1, joints=6, pulleys=13)
    assert _f(r).args == ("GEOMETRY",)
    (r,) = bench.say(103, "STATUS")  # 103 is still the next number of the old session
    assert _f(r).args == ("STATUS",)
    # whereas an unknown verb and bad fields consume theirs (stored for a retransmission)
    (u,) = bench.say(104, "FLY")
    assert _f(u).args == ("UNKNOWN",)
    assert bench.say(104, "STATUS") == [u]
    (a,) = bench.send(raw_frame("105", "POLL", "x=1"))
    assert bench.say(105, "POLL") == [a]
    assert _f(bench.say(106, "POLL")[0]).args == ("POLL",)


def test_sequence_number_zero_is_reserved() -> None:
    with Bench(setup_seq=None) as b:
        (r,) = b.say(0, "HELLO", ver=1, joints=6, pulleys=12)  # was accepted: 0 ACK HELLO
        f = _f(r)
        assert (f.seq, f.args, f.get("expected")) == (0, ("SEQ",), "1")
        assert not b.sim.session
    with Bench(setup_seq=65535) as b:  # the session's next number is 3 (65535, 1, 2 used)
        (r,) = b.say(0, "STATUS")
        assert (_f(r).seq, _f(r).args, _f(r).get("expected")) == (0, ("SEQ",), "3")
        assert _f(b.say(3, "STATUS")[0]).args == ("STATUS",)


def test_host_frames_that_are_no_commands(bench: Bench) -> None:
    for line in (
        raw_frame("!103", "STATUS"),
        raw_frame("103", "ACK", "STATUS"),
        raw_frame("103", "NAK", "CRC"),
    ):
        (r,) = bench.send(line)
        assert (_f(r).seq, _f(r).args) == (103, ("UNKNOWN",))
    assert _f(bench.say(103, "POLL")[0]).args == ("POLL",)  # not consumed


# ---- the order of checks ----------------------------------------------------------------


def test_busy_is_checked_before_opseq_and_fields_before_both(bench: Bench) -> None:
    (r,) = bench.say(103, "RAIL", op=2, p=5)  # runs (its phases are not played here)
    assert _f(r).get("dur_us") is not None and bench.sim.state == "busy"
    (r,) = bench.say(104, "RAIL", op=4, p=3)  # out of order and busy: BUSY
    assert _f(r).args == ("BUSY",) and _f(r).get("op_run") == "2"
    (r,) = bench.say(105, "RAIL", op=2, p=5)
    assert _f(r).get("running") == "1"
    (r,) = bench.say(106, "RAIL", op=1, p=5)
    assert _f(r).get("already") == "1"
    (r,) = bench.say(107, "RAIL", op=4, p=99)  # a bad field before any state check
    _nak_args(r, 107, "p", "range")
    bench.say(108, "ESTOP")
    (r,) = bench.say(109, "RAIL", op=4, p=3)  # faulted before OPSEQ
    assert _f(r).args == ("FAULTED",)
    bench.say(110, "CLEAR")
    (r,) = bench.say(111, "RAIL", op=4, p=3)
    assert _f(r).args == ("OPSEQ",) and _f(r).get("expected") == "2"


# ---- boundary values are inside the ranges ----------------------------------------------


#: (verb, fields, outcome) at the ends of every range, with op_done 1 and the carriage
#: homed at pulley 1 (also run on the firmware: tests/test_firmware_conformance.py)
BOUNDARY_CASES: list[tuple[str, dict[str, int], str]] = [
    ("RAIL", {"op": 2, "p": 1}, "ACK"),
    ("RAIL", {"op": 2, "p": 12}, "ACK"),
    ("RAIL", {"op": 0, "p": 12}, "ACK"),
    ("RAIL", {"op": 65535, "p": 2}, "OPSEQ"),
    ("WIND", {"op": 2, "p": 1, "limit_nm": 1, "timeout_ms": 1}, "ACK"),
    ("WIND", {"op": 2, "p": 1, "limit_nm": 1_000_000_000, "timeout_ms": 600_000}, "ACK"),
    ("WIND", {"op": 2, "p": 12, "limit_nm": 4_000_000, "timeout_ms": 5000}, "POSITION"),
    ("SLACK", {"op": 2, "p": 1, "dist_nm": 0}, "ACK"),
    ("SLACK", {"op": 2, "p": 1, "dist_nm": 1_000_000_000}, "ACK"),
    (
        "BEND",
        {
            "op": 2,
            "t1_nm": 200_000_000,
            "t2_nm": -200_000_000,
            "t3_nm": 0,
            "t4_nm": 0,
            "dur_us": 0,
        },
        "ACK",
    ),
    (
        "BEND",
        {"op": 2, "t1_nm": 0, "t2_nm": 0, "t3_nm": 0, "t4_nm": 0, "dur_us": 600_000_000},
        "ACK",
    ),
]


@pytest.mark.parametrize("verb, fields, outcome", BOUNDARY_CASES)
def test_boundary_values_are_accepted(
    bench: Bench, verb: str, fields: dict[str, int], outcome: str
) -> None:
    starts = len(bench.sim.op_log)
    (r,) = bench.say(103, verb, **fields)
    f = _f(r)
    if outcome == "ACK":
        assert (f.verb, f.args, f.get("op")) == ("ACK", (verb,), str(fields["op"]))
        assert 0 <= int(f.get("dur_us") or -1) <= P.MAX_OP_US
        if verb == "BEND":
            assert int(f.get("dur_us") or -1) >= fields["dur_us"]
        assert len(bench.sim.op_log) == starts + 1
        assert bench.sim.op_log[-1]["fields"] == {k: str(v) for k, v in fields.items()}
    else:
        assert f.args == (outcome,) and len(bench.sim.op_log) == starts


# ---- line ends ----------------------------------------------------------------------------


def test_cr_lf_line_ends_in_process(bench: Bench) -> None:
    (r,) = bench.send(frame(103, "STATUS")[:-1] + b"\r\n")  # was: 0 NAK CRC
    assert _f(r).args == ("STATUS",)
    (r,) = bench.send(frame(104, "STATUS")[:-1] + b"\r\r\n")  # one CR only
    assert (_f(r).seq, _f(r).args) == (0, ("CRC",))
    assert bench.send(b"\r\n") == [] and bench.send(b"\n") == []  # empty lines: no reply
    (r,) = bench.send(b" \n")
    assert _f(r).args == ("CRC",)


@pytest.fixture
def pty_pack() -> Iterator[tuple[PackSimulator, int]]:
    """The simulated pack on its pty, read through a plain descriptor (opening the port
    with pyserial flushes what already waits in the line)."""
    sim = PackSimulator(robot(), speed=50).start()
    try:
        fd = os.open(sim.device, os.O_RDWR | os.O_NOCTTY)
        try:
            yield sim, fd
        finally:
            os.close(fd)
    finally:
        sim.stop()


def _read_line(fd: int) -> bytes:
    out = b""
    while not out.endswith(b"\n"):
        ready, _, _ = select.select([fd], [], [], 2.0)
        assert ready, f"no line within 2 s: {out!r}"
        out += os.read(fd, 1)
    return out


def test_boot_reset_and_cr_lf_over_the_pty(pty_pack: tuple[PackSimulator, int]) -> None:
    sim, fd = pty_pack
    # the RESET the events table promises: once after boot, before anything else
    assert _read_line(fd) == raw_frame("!1", "RESET", "cause=BOOT", "fault_op=0")
    os.write(fd, frame(9, "HELLO", ver=1, joints=6, pulleys=12)[:-1] + b"\r\n")
    assert _f(_read_line(fd)).args == ("HELLO",)
    os.write(fd, frame(10, "STATUS")[:-1] + b"\r\n")
    st = _f(_read_line(fd))
    assert st.args == ("STATUS",) and st.get("locks") == "LLLLLL"
    os.write(fd, b"x" * 1000 + b"\n")  # an over-long line: one NAK CRC, then on as before
    assert _read_line(fd) == raw_frame("0", "NAK", "CRC")
    os.write(fd, frame(11, "POLL"))
    assert _f(_read_line(fd)).args == ("POLL",)
    assert sim.errors == 0


# ---- the static proof: every reply fits ---------------------------------------------------


def _longest(spec: P.Spec) -> str:
    """The longest value ``spec`` admits, written out (worked from its type, not taken from
    :func:`rtrkit.pack.protocol.worst_case_length`)."""
    if isinstance(spec, P.IntSpec):
        return max(str(spec.lo), str(spec.hi), key=len)
    if isinstance(spec, P.ChoiceSpec):
        return max(spec.choices, key=len)
    if isinstance(spec, P.CharsSpec):
        return spec.chars[0] * spec.length
    if isinstance(spec, P.IntListSpec):
        one = max(str(spec.lo), str(spec.hi), key=len)
        return ",".join([one] * spec.length)
    for c in "A1a!":
        if spec.problem(c * spec.max_chars) is None:
            return c * spec.max_chars
    raise AssertionError(f"no longest value for {spec}")


def _worst_frame(kind: str, name: str, g: P.Geometry) -> P.Frame:
    schema = P.reply_fields(kind, name, g)
    fields = tuple((k, _longest(s)) for k, s in schema.items())
    if kind == "EVENT":
        return P.Frame(P.MAX_SEQ, name, (), fields, event=True)
    return P.Frame(P.MAX_SEQ, kind, (name,), fields)


@pytest.mark.parametrize("kind, name", P.pack_frame_kinds())
def test_every_reply_and_event_fits_at_its_worst(kind: str, name: str) -> None:
    g = P.MAX_GEOMETRY
    worst = _worst_frame(kind, name, g)
    P.check_reply(worst, g)  # the longest values are values of the schema
    raw = P.encode(worst)  # raises above MAX_FRAME
    assert len(raw) <= P.MAX_FRAME
    assert len(raw) == P.worst_case_length(kind, name, g)


def test_max_joints_is_the_largest_geometry_whose_status_fits() -> None:
    at = P.Geometry(P.MAX_JOINTS, 2 * P.MAX_JOINTS)
    above = P.Geometry(P.MAX_JOINTS + 1, 2 * P.MAX_JOINTS + 2)
    assert len(P.encode(_worst_frame("ACK", "STATUS", at))) == P.MAX_FRAME  # exactly full
    with pytest.raises(ProtocolError, match="limit"):
        P.encode(_worst_frame("ACK", "STATUS", above))


def test_the_simulator_refuses_a_robot_too_large_for_the_protocol() -> None:
    from rtrkit.model.robot import _preset

    big = Robot.from_yaml(_preset("planar-8", "8 planar joints", axes="planar", count=8))
    with pytest.raises(PackError, match=r"8 joints.*1\.\.7"):
        PackSimulator(big)


def test_every_valid_text_fits_a_nak_args() -> None:
    for verb in P.COMMANDS:
        schema = P.command_fields(verb, P.MAX_GEOMETRY)
        assert P.VALID_TEXT.problem(",".join(schema) or "none") is None
        for spec in schema.values():
            assert P.VALID_TEXT.problem(spec.valid) is None, (verb, spec.valid)


def test_host_refuses_what_the_pack_would() -> None:
    f = P.Frame.make(5, "RAIL", op=1, p=13)
    with pytest.raises(P.ArgsError, match=r"p = '13' is out of range; valid: 1..12") as exc:
        P.check_command(f, P.Geometry(6, 12))
    assert (exc.value.field, exc.value.why) == ("p", "range")
    with pytest.raises(P.ArgsError, match="given twice"):
        P.check_command(P.Frame(5, "RAIL", (), (("op", "1"), ("p", "2"), ("p", "3"))))
    assert P.check_command(
        P.Frame.make(5, "BEND", op=3, t1_nm=-1, t2_nm=0, t3_nm=0, t4_nm=0, dur_us=0)
    ) == {
        "op": 3,
        "t1_nm": -1,
        "t2_nm": 0,
        "t3_nm": 0,
        "t4_nm": 0,
        "dur_us": 0,
    }


@pytest.mark.parametrize("text, value", [("0", 0), ("7", 7), ("-3", -3), ("65535", 65535)])
def test_canonical_integers(text: str, value: int) -> None:
    assert P.parse_int(text) == value


@pytest.mark.parametrize("text", ["+3", "03", "-0", "00", "1.5", "1_0", "", " 1", "1e3", "٣"])
def test_non_canonical_integers(text: str) -> None:
    assert P.parse_int(text) is None
