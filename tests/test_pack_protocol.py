"""The pack protocol's frames: CRC-16/CCITT-FALSE, round trip, corruption always detected."""

from __future__ import annotations

import binascii

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rtrkit.model.errors import ProtocolError
from rtrkit.pack import protocol as P


def test_crc_check_value() -> None:
    # the catalogue check value of CRC-16/CCITT-FALSE (reveng: init 0xFFFF, poly 0x1021)
    assert P.crc16_ccitt_false(b"123456789") == 0x29B1


def test_worked_example_of_docs() -> None:
    # docs/protocol.md's worked example; the CRCs there were checked with Python's
    # binascii.crc_hqx(data, 0xFFFF), an independent CRC-CCITT implementation
    assert P.encode(P.Frame.make(7, "RAIL", op=2, p=2)) == b"7 RAIL op=2 p=2*1F3F\n"
    assert (
        P.encode(P.ack(7, "RAIL", op=2, dur_us=250000)) == b"7 ACK RAIL op=2 dur_us=250000*A95A\n"
    )
    done = P.Frame.make(
        3,
        "DONE",
        event=True,
        op=2,
        of="RAIL",
        dur_us=250000,
        rail=2,
        locks="LLLLLL",
        t1_nm=0,
        t2_nm=0,
        t3_nm=0,
        t4_nm=0,
    )
    assert (
        P.encode(done)
        == b"!3 DONE op=2 of=RAIL dur_us=250000 rail=2 locks=LLLLLL t1_nm=0 t2_nm=0 t3_nm=0 "
        b"t4_nm=0*07B9\n"
    )
    P.check_reply(done, P.Geometry(6, 12))  # every field the events table requires


@settings(max_examples=200, deadline=None)
@given(st.binary(max_size=64))
def test_crc_agrees_with_binascii(data: bytes) -> None:
    assert P.crc16_ccitt_false(data) == binascii.crc_hqx(data, 0xFFFF)


_UPPER = "ABCDEFGHIJKLMNOPQRSTUVWXYZ"
_LOWER = "abcdefghijklmnopqrstuvwxyz"
_DIGITS = "0123456789"
_VALUE_CHARS = "".join(chr(c) for c in range(0x21, 0x7F) if chr(c) not in "*=")
_verb = st.builds(
    lambda a, b: a + b, st.sampled_from(_UPPER), st.text(_UPPER + _DIGITS + "_", max_size=7)
)
_key = st.builds(
    lambda a, b: a + b, st.sampled_from(_LOWER), st.text(_LOWER + _DIGITS + "_", max_size=7)
)
_value = st.text(_VALUE_CHARS, min_size=1, max_size=12)
frames = st.builds(
    lambda seq, verb, args, fields, event: P.Frame(seq, verb, tuple(args), tuple(fields), event),
    st.integers(0, P.MAX_SEQ),
    _verb,
    st.lists(_verb, max_size=2),
    st.lists(st.tuples(_key, _value), max_size=6),
    st.booleans(),
)


@settings(max_examples=300, deadline=None)
@given(frames)
def test_round_trip(frame: P.Frame) -> None:
    assert P.decode(P.encode(frame)) == frame


@settings(max_examples=400, deadline=None)
@given(frames, st.data())
def test_any_single_corrupted_byte_is_detected(frame: P.Frame, data: st.DataObject) -> None:
    raw = P.encode(frame)[:-1]  # the line end is the frame boundary, not content
    i = data.draw(st.integers(0, len(raw) - 1))
    b = data.draw(st.integers(0, 255).filter(lambda v: v != raw[i]))
    bad = raw[:i] + bytes([b]) + raw[i + 1 :]
    for line in bad.split(b"\n"):  # a byte turned into LF splits the frame: both parts fail
        with pytest.raises(ProtocolError):
            P.decode(line)


@settings(max_examples=100, deadline=None)
@given(frames, st.data())
def test_a_dropped_byte_is_detected(frame: P.Frame, data: st.DataObject) -> None:
    raw = P.encode(frame)[:-1]
    i = data.draw(st.integers(0, len(raw) - 1))
    with pytest.raises(ProtocolError):
        P.decode(raw[:i] + raw[i + 1 :])


@pytest.mark.parametrize(
    "line, why",
    [
        (b"1 STATUS*abcd", "upper-case"),
        (b"1 STATUS", "does not end"),
        (b"01 STATUS*" + f"{P.crc16_ccitt_false(b'01 STATUS'):04X}".encode(), "sequence"),
        (b"1  STATUS*" + f"{P.crc16_ccitt_false(b'1  STATUS'):04X}".encode(), "one space"),
        (
            b"1 STATUS x=1 Y*" + f"{P.crc16_ccitt_false(b'1 STATUS x=1 Y'):04X}".encode(),
            "out of place",
        ),
        (b"1 STATUS*0000", "CRC mismatch"),
        (b"9" * 300, "limit"),
    ],
)
def test_malformed_frames_name_the_problem(line: bytes, why: str) -> None:
    with pytest.raises(ProtocolError, match=why):
        P.decode(line)


def test_encode_refuses_what_the_grammar_cannot_carry() -> None:
    with pytest.raises(ProtocolError, match="value"):
        P.encode(P.Frame.make(1, "BEND", note="two words"))
    with pytest.raises(ProtocolError, match="limit"):
        P.encode(P.Frame.make(1, "BEND", **{f"k{i}": "x" * 10 for i in range(30)}))
    with pytest.raises(ProtocolError, match="NAK code"):
        P.nak(1, "NOPE")
