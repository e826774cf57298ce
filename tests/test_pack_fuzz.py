"""A property-based fuzz of the simulated pack's frame handling (issue 21): random bytes,
corrupted and mutated valid frames, boundary values, every command verb.

Each case is a line (or lines) whose answer the test works out on its own from
docs/protocol.md: a mutated frame carries exactly one fault (a duplicate, unknown or
missing field, a bare word, a non-canonical or out-of-range value, an unknown verb, an
event head, a reply verb, sequence number 0, a wrong or a retransmitted number) under a
correct CRC (Python's ``binascii.crc_hqx``), so the NAK it must get (code, ``field=``,
``why=``) and whether its number is consumed are known in advance. Every case asserts:
exactly one reply per non-empty line, each well formed (its CRC checked independently,
at most MAX_FRAME bytes, the reply schema), the expected reply; nothing a case sends
changes the pack (no operation starts, no op id changes, no event); STATUS stays as worked
out by hand; no error and nothing on stderr.

Most cases run against the pack's real input path in-process (``pack_bench.Bench``), a
smaller slice over the real pseudo-terminal with pyserial. Fixed example counts,
derandomised; the counts of cases run are printed (``-s``).
"""

from __future__ import annotations

import binascii
import random
import re
from collections import Counter, OrderedDict
from collections.abc import Iterator
from dataclasses import dataclass, field

import pytest
import serial
from hypothesis import HealthCheck, Phase, given, settings
from hypothesis import strategies as st

from pack_bench import JOB, Bench, raw_frame, robot, state_of, status_expected_after_setup
from rtrkit.pack import protocol as P
from rtrkit.pack.sim import WINDOW, PackSimulator

GEOM = P.Geometry(6, 12)  # planar-6
IN_PROCESS_EXAMPLES = 200
PTY_EXAMPLES = 100
VALUE_CHARS = "".join(chr(c) for c in range(0x21, 0x7F) if chr(c) not in "*=")
NOOP_VERBS = (
    "HELLO",
    "JOB",
    "HOME",
    "RAIL",
    "WIND",
    "SLACK",
    "BEND",
    "STATUS",
    "POLL",
    "SIMSTATE",
    "CLEAR",
)
_JOB_RE = re.compile(r"[A-Za-z0-9][A-Za-z0-9_-]{0,15}")


@dataclass
class Link:
    """The test's own model of the link: the session's next number, the stored replies."""

    next_seq: int
    window: OrderedDict[int, bytes] = field(default_factory=OrderedDict)

    def consume(self, seq: int, reply: bytes) -> None:
        self.window[seq] = reply
        while len(self.window) > WINDOW:
            self.window.popitem(last=False)
        self.next_seq = seq % P.MAX_SEQ + 1

    def hello(self, seq: int, reply: bytes) -> None:
        self.window.clear()
        self.consume(seq, reply)


@dataclass
class Case:
    kind: str
    verb: str
    data: bytes
    # one reply expected per entry: (seq, verb, word, fields it must carry); None: "0 NAK
    # CRC" for every non-empty line of data
    expect: list[tuple[int, str, str, dict[str, str]]] | None
    exact: bytes | None = None  # a retransmission: the stored reply, byte for byte
    consumes: int | None = None  # the number the reply is stored under
    hello: int | None = None  # a valid HELLO: the session restarts at this number


# ---- values ---------------------------------------------------------------------------------


def valid_value(spec: P.Spec) -> st.SearchStrategy[str]:
    if isinstance(spec, P.IntSpec):
        return st.one_of(st.sampled_from([spec.lo, spec.hi]), st.integers(spec.lo, spec.hi)).map(
            str
        )
    assert isinstance(spec, P.TextSpec)
    return st.from_regex(_JOB_RE, fullmatch=True)


def bad_value(spec: P.Spec, why: str) -> st.SearchStrategy[str]:
    if isinstance(spec, P.IntSpec):
        if why == "range":
            big = 10**15
            return st.one_of(
                st.sampled_from([spec.lo - 1, spec.hi + 1]),
                st.integers(spec.hi + 1, spec.hi + big),
                st.integers(spec.lo - big, spec.lo - 1),
            ).map(str)
        return st.one_of(
            st.integers(0, spec.hi).map(lambda v: f"+{v}"),
            st.integers(0, 10**6).map(lambda v: f"0{v}"),
            st.integers(1, 10**6).map(lambda v: f"-0{v}"),
            st.integers(-(10**6), 10**6).map(lambda v: f"{v}.0"),
            st.sampled_from(["-0", "00", "1e3", "0x1f", "abc", "1_0", "-", "--1", "1-"]),
        )
    # a job id: too long, or a character outside [A-Za-z0-9_-] / a leading - or _
    return st.text(VALUE_CHARS, min_size=1, max_size=200).filter(lambda t: not _JOB_RE.fullmatch(t))


def valid_tokens(verb: str, data: st.DataObject, op: int | None = None) -> list[tuple[str, str]]:
    out = []
    for k, spec in P.command_fields(verb, GEOM).items():
        if k == "op" and op is not None:
            out.append((k, str(op)))
        elif k == "id":
            out.append((k, JOB))
        else:
            out.append((k, data.draw(valid_value(spec))))
    return out


def _line(
    head: str, verb: str, words: list[str], fields: list[tuple[str, str]], end: bytes = b"\n"
) -> bytes:
    return raw_frame(head, verb, *words, *(f"{k}={v}" for k, v in fields), end=end)


def _frame_breaks(line: bytes, tokens: list[str]) -> bool:
    """The frame grammar (not the field grammar) refuses it: too long, a token too long."""
    return len(line.rstrip(b"\r\n")) + 1 > P.MAX_FRAME or any(len(t) > P.MAX_TOKEN for t in tokens)


# ---- cases ----------------------------------------------------------------------------------


def _pick(data: st.DataObject, options: list[str]) -> str:
    """One of ``options``, evenly (a seeded :class:`random.Random` drawn from hypothesis:
    its own choice among few options favours some and can starve others for a whole run)."""
    return data.draw(st.randoms(use_true_random=True)).choice(options)


def draw_case(data: st.DataObject, link: Link) -> Case:
    kind = _pick(
        data,
        ["valid", "mutated", "mutated", "mutated", "link", "link", "corrupt", "random", "overlong"],
    )
    if kind == "valid":
        return _valid_case(data, link)
    if kind == "mutated":
        return _mutated_case(data, link)
    if kind == "link":
        return _link_case(data, link)
    if kind == "corrupt":
        good = _valid_case(data, link).data
        # one byte of its content (not of its line end: a CR dropped from CR LF is valid)
        i = data.draw(st.integers(0, len(good.rstrip(b"\r\n")) - 1))
        if data.draw(st.booleans()):
            b = data.draw(st.integers(0, 255).filter(lambda v: v != good[i]))
            bad = good[:i] + bytes([b]) + good[i + 1 :]
        else:
            bad = good[:i] + good[i + 1 :]
        return Case("corrupt", "-", bad, None)
    if kind == "random":
        return Case("random", "-", data.draw(st.binary(max_size=300)) + b"\n", None)
    # overlong: a correct CRC, a frame past MAX_FRAME bytes
    verb = data.draw(st.sampled_from(P.COMMANDS))
    pad = "x" * data.draw(st.integers(P.MAX_FRAME, 3 * P.MAX_FRAME))
    return Case("overlong", verb, _line(str(link.next_seq), verb, [], [("note", pad)]), None)


def _expected_ack(verb: str) -> dict[str, str]:
    if verb in P.OPERATIONS:
        return {"op": "1", "already": "1"}
    return {
        "HELLO": {
            "ver": "1",
            "joints": "6",
            "pulleys": "12",
            "job": JOB,
            "op_done": "1",
            "state": "idle",
        },
        "JOB": {"id": JOB, "op_done": "1", "op_run": "0"},
        "STATUS": status_expected_after_setup(),
        "POLL": {"state": "idle", "op_done": "1", "op_run": "0", "fault": "NONE"},
        "SIMSTATE": {"theta_udeg": "0,0,0,0,0,0"},
        "CLEAR": {},
    }[verb]


def _valid_case(data: st.DataObject, link: Link) -> Case:
    """A valid frame that changes nothing: operation 1 (done already), the same job,
    the reports, CLEAR while idle, a HELLO; its fields in any order, LF or CR LF."""
    verb = data.draw(st.sampled_from(NOOP_VERBS))
    fields = data.draw(st.permutations(valid_tokens(verb, data, op=1)))
    if verb == "HELLO":
        fields = [(k, {"ver": "1", "joints": "6", "pulleys": "12"}[k]) for k, _ in fields]
    end = data.draw(st.sampled_from([b"\n", b"\r\n"]))
    if verb == "HELLO":
        seq = data.draw(st.integers(1, P.MAX_SEQ))
        return Case(
            "valid",
            verb,
            _line(str(seq), verb, [], fields, end),
            [(seq, "ACK", verb, _expected_ack(verb))],
            hello=seq,
        )
    seq = link.next_seq
    return Case(
        "valid",
        verb,
        _line(str(seq), verb, [], fields, end),
        [(seq, "ACK", verb, _expected_ack(verb))],
        consumes=seq,
    )


def _mutated_case(data: st.DataObject, link: Link) -> Case:
    verb = data.draw(st.sampled_from(P.COMMANDS))
    schema = P.command_fields(verb, GEOM)
    # operation 2 is the next one: accepted, it would run; a malformed one must not
    fields = valid_tokens(verb, data, op=data.draw(st.sampled_from([0, 1, 2])))
    if verb == "HELLO":
        fields = [("ver", "1"), ("joints", "6"), ("pulleys", "12")]
    words: list[str] = []
    muts = ["unknown", "word", "verb"] + (["duplicate", "missing", "format"] if schema else [])
    if any(isinstance(spec, P.IntSpec) for spec in schema.values()):
        muts.append("range")
    mut = _pick(data, muts)
    seq = link.next_seq
    bad_field, why = "", mut
    if mut == "unknown":
        k = data.draw(
            st.from_regex(r"[a-z][a-z0-9_]{0,19}", fullmatch=True).filter(lambda k: k not in schema)
        )
        fields.insert(
            data.draw(st.integers(0, len(fields))), (k, data.draw(st.sampled_from(["1", "x", "-"])))
        )
        bad_field = k
    elif mut == "word":
        w = data.draw(st.from_regex(r"[A-Z][A-Z0-9_]{0,19}", fullmatch=True))
        words = [w]
        bad_field = w
    elif mut == "duplicate":
        k = data.draw(st.sampled_from(list(schema)))
        v = "1" if verb == "HELLO" and k == "ver" else data.draw(valid_value(schema[k]))
        if k == "id":
            v = data.draw(st.sampled_from([JOB, "other"]))
        fields.insert(data.draw(st.integers(0, len(fields))), (k, v))
        bad_field = k
    elif mut == "missing":
        i = data.draw(st.integers(0, len(fields) - 1))
        bad_field = fields.pop(i)[0]
    else:  # format, range, verb
        if mut == "verb":
            verb = data.draw(
                st.from_regex(r"[A-Z][A-Z0-9_]{0,19}", fullmatch=True).filter(
                    lambda v: v not in P.COMMANDS and v not in P.REPLIES
                )
            )
        else:
            keys = [k for k in schema if not (mut == "range" and isinstance(schema[k], P.TextSpec))]
            k = data.draw(st.sampled_from(keys))
            fields = [
                (kk, data.draw(bad_value(schema[k], mut)) if kk == k else v) for kk, v in fields
            ]
            bad_field = k
    line = _line(str(seq), verb, words, fields)
    tokens = [verb, *words, *(k for k, _ in fields)]
    if _frame_breaks(line, tokens):
        return Case(f"mutated-{mut}", verb, line, None)
    if mut == "verb":
        return Case("mutated-verb", verb, line, [(seq, "NAK", "UNKNOWN", {})], consumes=seq)
    expect = [(seq, "NAK", "ARGS", {"field": bad_field, "why": why})]
    if verb == "HELLO":  # a refused HELLO consumes no number
        return Case(f"mutated-{mut}", verb, line, expect)
    return Case(f"mutated-{mut}", verb, line, expect, consumes=seq)


def _link_case(data: st.DataObject, link: Link) -> Case:
    verb = data.draw(st.sampled_from([v for v in P.COMMANDS if v != "HELLO"]))
    fields = valid_tokens(verb, data, op=data.draw(st.sampled_from([0, 1, 2])))
    which = _pick(data, ["seq0", "wrong", "retransmit", "event", "reply", "version", "geometry"])
    nxt = link.next_seq
    if which == "retransmit" and link.window:
        seq = data.draw(st.sampled_from(list(link.window)))
        return Case(
            "link-retransmit", verb, _line(str(seq), verb, [], fields), None, exact=link.window[seq]
        )
    if which == "seq0":
        return Case(
            "link-seq0",
            verb,
            _line("0", verb, [], fields),
            [(0, "NAK", "SEQ", {"expected": str(nxt)})],
        )
    if which == "event":
        seq = data.draw(st.integers(1, P.MAX_SEQ))
        return Case(
            "link-event", verb, _line(f"!{seq}", verb, [], fields), [(seq, "NAK", "UNKNOWN", {})]
        )
    if which == "reply":
        rv = data.draw(st.sampled_from(P.REPLIES))
        return Case(
            "link-reply", rv, _line(str(nxt), rv, [verb], fields), [(nxt, "NAK", "UNKNOWN", {})]
        )
    if which in ("version", "geometry"):
        ver, joints = (
            (data.draw(st.integers(2, 65535)), 6)
            if which == "version"
            else (1, data.draw(st.integers(0, 255).filter(lambda j: j != 6)))
        )
        hello = [("ver", str(ver)), ("joints", str(joints)), ("pulleys", "12")]
        if which == "version":  # fields of a later version: still VERSION
            hello.append(("future_key", "1"))
            want = [(nxt, "NAK", "VERSION", {"have": "1"})]
        else:
            want = [(nxt, "NAK", "GEOMETRY", {"joints": "6", "pulleys": "12"})]
        return Case(f"link-{which}", "HELLO", _line(str(nxt), "HELLO", [], hello), want)
    seq = data.draw(st.integers(1, P.MAX_SEQ).filter(lambda s: s != nxt and s not in link.window))
    return Case(
        "link-wrong",
        verb,
        _line(str(seq), verb, [], fields),
        [(seq, "NAK", "SEQ", {"expected": str(nxt)})],
    )


# ---- checks ---------------------------------------------------------------------------------


def _nonempty_lines(data: bytes) -> int:
    return sum(1 for line in data.split(b"\n")[:-1] if line not in (b"", b"\r"))


def check_reply_line(line: bytes) -> P.Frame:
    """Well formed: one line, CRC right (by binascii), within the limit, the schema."""
    assert line.endswith(b"\n") and len(line) <= P.MAX_FRAME, line
    body, _, crc = line[:-1].rpartition(b"*")
    assert crc == f"{binascii.crc_hqx(body, 0xFFFF):04X}".encode(), line
    f = P.decode(line)
    assert not f.event, line  # nothing a case sends may start anything (no DONE, no SWITCH)
    P.check_reply(f, GEOM)
    assert f.args != ("INTERNAL",), line
    return f


def check_case(case: Case, got: list[bytes], link: Link) -> None:
    if case.exact is not None:
        assert got == [case.exact], (case, got)
        return
    frames = [check_reply_line(line) for line in got]
    if case.expect is None:
        assert len(got) == _nonempty_lines(case.data), (case, got)
        assert all((f.seq, f.verb, f.args) == (0, "NAK", ("CRC",)) for f in frames), (case, got)
        return
    assert len(frames) == len(case.expect), (case, got)
    for f, (seq, verb, word, want) in zip(frames, case.expect, strict=True):
        assert (f.seq, f.verb, f.args) == (seq, verb, (word,)), (case, got)
        have = f.as_dict
        assert {k: have.get(k) for k in want} == want, (case, got)
    if case.hello is not None:
        link.hello(case.hello, got[0])
    elif case.consumes is not None:
        link.consume(case.consumes, got[0])


def check_status(line: bytes, seq: int) -> None:
    f = check_reply_line(line)
    assert (f.seq, f.args) == (seq, ("STATUS",)), line
    have = f.as_dict
    want = status_expected_after_setup()
    assert {k: have[k] for k in want} == want, line
    assert set(have) == {*want, "clock_us"}, line


# ---- in-process -----------------------------------------------------------------------------


def test_fuzz_frame_handler_in_process(capfd: pytest.CaptureFixture[str]) -> None:
    counts: Counter[str] = Counter()

    @settings(
        max_examples=IN_PROCESS_EXAMPLES,
        derandomize=True,
        deadline=None,
        database=None,
        suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much],
    )
    @given(st.sampled_from([1, 100, 65533, 65535]) | st.integers(1, P.MAX_SEQ), st.data())
    def run(setup_seq: int, data: st.DataObject) -> None:
        with Bench(setup_seq) as b:
            link = Link(b.next_seq, OrderedDict(b.setup_replies))
            before = state_of(b.sim)
            for _ in range(data.draw(st.integers(1, 6))):
                case = draw_case(data, link)
                counts[case.kind] += 1
                counts[f"verb {case.verb}"] += 1
                got = b.send(case.data)
                check_case(case, got, link)
                assert state_of(b.sim) == before, case
            seq = link.next_seq
            (status,) = b.send(raw_frame(str(seq), "STATUS"))
            check_status(status, seq)
            counts["STATUS check"] += 1
            assert b.sim.errors == 0

    run()
    n_cases = sum(v for k, v in counts.items() if not k.startswith(("verb", "STATUS")))
    assert capfd.readouterr().err == ""
    with capfd.disabled():
        print(f"\nin-process fuzz: {n_cases} cases, {dict(sorted(counts.items()))}")
    for kind in (
        "valid",
        "corrupt",
        "random",
        "overlong",
        "mutated-unknown",
        "mutated-word",
        "mutated-duplicate",
        "mutated-missing",
        "mutated-format",
        "mutated-range",
        "mutated-verb",
        "link-seq0",
        "link-wrong",
        "link-retransmit",
        "link-event",
        "link-reply",
        "link-version",
        "link-geometry",
    ):
        assert counts[kind] > 0, (
            kind,
            {k: v for k, v in counts.items() if not k.startswith("verb")},
        )
    for verb in P.COMMANDS:
        assert counts[f"verb {verb}"] > 0, verb


# ---- over the pty ---------------------------------------------------------------------------


@pytest.fixture
def pty_link() -> Iterator[tuple[PackSimulator, serial.Serial, Link]]:
    """The simulated pack on its pty, set up like a bench: session at 100, JOB, HOME op=1."""
    sim = PackSimulator(robot(), speed=50).start()
    try:
        port = serial.Serial(sim.device, timeout=2.0)
        try:
            link = Link(100)
            for verb, fields in (
                ("HELLO", ("ver=1", "joints=6", "pulleys=12")),
                ("JOB", (f"id={JOB}",)),
                ("HOME", ("op=1",)),
            ):
                seq = link.next_seq
                port.write(raw_frame(str(seq), verb, *fields))
                reply = _next_reply(port)
                assert P.decode(reply).args == (verb,)
                link.consume(seq, reply)
            while True:  # HOME from home: its DONE comes at once, after the ACK
                line = port.readline()
                assert line, "no DONE of HOME within 2 s"
                if line.startswith(b"!") and b" DONE op=1 " in line:
                    break
            assert sim.op_done == 1
            yield sim, port, link
        finally:
            port.close()
    finally:
        sim.stop()


def _next_reply(port: serial.Serial) -> bytes:
    while True:
        line = port.readline()
        assert line, "no reply within 2 s"
        if not line.startswith(b"!"):
            return line


def test_fuzz_over_the_pty(
    pty_link: tuple[PackSimulator, serial.Serial, Link], capfd: pytest.CaptureFixture[str]
) -> None:
    sim, port, link = pty_link
    counts: Counter[str] = Counter()
    before = state_of(sim)

    @settings(
        max_examples=PTY_EXAMPLES,
        derandomize=True,
        deadline=None,
        database=None,
        phases=[Phase.explicit, Phase.generate],  # the pack's state carries over: no shrinking
        suppress_health_check=list(HealthCheck),
    )
    @given(st.data())
    def run(data: st.DataObject) -> None:
        case = draw_case(data, link)
        counts[case.kind] += 1
        # the case, then a STATUS: every line before the STATUS's reply answers the case
        expect_consumed = case.hello if case.hello is not None else case.consumes
        status_seq = (
            (expect_consumed % P.MAX_SEQ + 1) if expect_consumed is not None else link.next_seq
        )
        rng = random.Random(len(case.data))
        data_bytes = case.data
        while data_bytes:  # in pieces, as a serial line may deliver them
            n = rng.randint(1, 64)
            port.write(data_bytes[:n])
            data_bytes = data_bytes[n:]
        port.write(raw_frame(str(status_seq), "STATUS"))
        got: list[bytes] = []
        while True:
            line = port.readline()
            assert line, f"no reply within 2 s after {got!r} for {case}"
            if line.startswith(f"{status_seq} ACK STATUS ".encode()):
                break
            got.append(line)
        check_case(case, got, link)
        check_status(line, status_seq)
        link.consume(status_seq, line)
        assert state_of(sim) == before, case

    run()
    assert sim.errors == 0
    assert capfd.readouterr().err == ""
    with capfd.disabled():
        print(f"\npty fuzz: {sum(counts.values())} cases, {dict(sorted(counts.items()))}")
