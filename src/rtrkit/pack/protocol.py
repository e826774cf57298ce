"""The pack protocol: line-based ASCII frames with a sequence number and a CRC-16.

A frame is one line a person can read in a serial monitor (specification for firmware
authors: docs/protocol.md)::

    frame  = head SP verb *(SP token) "*" crc LF        (at most MAX_FRAME bytes, LF included)
    head   = seq | "!" seq                               ("!" = an event the pack originates)
    seq    = 1*5DIGIT                                    (0..65535, no leading zeros)
    token  = word | key "=" value                        (printable ASCII, no space, no "*")
    crc    = 4HEXDIG (upper case)                        CRC-16/CCITT-FALSE of every byte
                                                         before the "*"

``12 BEND op=9 t1_nm=-455310 t2_nm=2889254 t3_nm=1216972 t4_nm=1216972 dur_us=431108*7C1A``.

CRC-16/CCITT-FALSE: polynomial 0x1021, initial value 0xFFFF, no reflection, no final XOR
(check value 0x29B1 for ``123456789``). A CRC-16 detects every error confined to 16
consecutive bits, hence any single corrupted byte; the grammar rejects the rest (a byte
turned into LF splits the frame into two lines that both fail, a lower-case CRC digit is
refused rather than read).

Host frames carry a command verb; the pack answers each with a reply frame of the same
sequence number, ``ACK <verb> ...`` or ``NAK <code> ...``; events (``SWITCH``, ``DONE``,
``FAULT``, ``RESET``) carry the pack's own event counter after ``!``. Quantities are
integers with their unit in the key: lengths in nanometres (``_nm``), times in
microseconds (``_us``) or milliseconds (``_ms``), angles in micro-degrees (``_udeg``).
Everything here is pure (no I/O): :func:`encode` and :func:`decode` are inverse.
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any

from rtrkit.model.errors import ProtocolError

VERSION = 1
MAX_FRAME = 240  # bytes, LF included
MAX_SEQ = 65535

#: Host -> pack commands.
COMMANDS = (
    "HELLO",
    "JOB",
    "HOME",
    "RAIL",
    "WIND",
    "SLACK",
    "BEND",
    "STATUS",
    "POLL",
    "ESTOP",
    "CLEAR",
    "SIMSTATE",  # simulator only: the ground-truth joint angles
)
#: Pack -> host replies.
REPLIES = ("ACK", "NAK")
#: Pack -> host events.
EVENTS = ("SWITCH", "DONE", "FAULT", "RESET")
#: Commands that are operations of a job (carry ``op=``; executed at most once per op id).
OPERATIONS = ("HOME", "RAIL", "WIND", "SLACK", "BEND")

#: NAK codes (reply to a command that was not executed) and FAULT codes (an operation that
#: failed while running), with their meaning (docs/protocol.md repeats this table).
NAK_CODES: dict[str, str] = {
    "CRC": "the frame failed its CRC or the grammar; retransmit it",
    "NOSESSION": "no HELLO since the pack started (it was reset): handshake again",
    "SEQ": "sequence number out of order (expected= says which)",
    "VERSION": "protocol version not supported (have= says which)",
    "GEOMETRY": "joint or pulley count differs from the pack's (joints=, pulleys=)",
    "UNKNOWN": "unknown command verb",
    "ARGS": "a field is missing or out of range (field= names it)",
    "BUSY": "another operation is running (op_run= says which)",
    "OPSEQ": "operation id out of order (expected= says which)",
    "FAULTED": "the pack is in fault or emergency stop; send CLEAR first",
    "NOTHOMED": "the rail is not homed; HOME first",
    "POSITION": "the carriage is not at the pulley the command names",
    "NOJOB": "no job opened (JOB) since the pack was set up",
}
FAULT_CODES: dict[str, str] = {
    "NOSWITCH": "the microswitch did not close within the travel limit",
    "TIMEOUT": "the operation did not finish within its timeout",
    "STALL": "a motor stalled; its position is uncertain",
    "ESTOP": "the operation was stopped by ESTOP",
    "POWER": "the pack lost power during the operation (reported after the restart)",
    "INTERNAL": "the pack's firmware (or simulator) failed; its log says why",
}

_SEQ_RE = re.compile(r"(0|[1-9][0-9]{0,4})")
_VERB_RE = re.compile(r"[A-Z][A-Z0-9_]*")
_KEY_RE = re.compile(r"[a-z][a-z0-9_]*")
_VALUE_RE = re.compile(r"[!-)+-<>-~]+")  # printable, no space, no "*", no "="
_CRC_RE = re.compile(r"[0-9A-F]{4}")


def crc16_ccitt_false(data: bytes) -> int:
    """CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF, no reflection, xorout 0)."""
    crc = 0xFFFF
    for byte in data:
        crc ^= byte << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1021) & 0xFFFF if crc & 0x8000 else (crc << 1) & 0xFFFF
    return crc


@dataclass(frozen=True)
class Frame:
    """One protocol frame. ``seq`` 0..65535; ``event`` True for pack-originated events;
    ``verb`` the command, reply (ACK/NAK) or event name; ``args`` bare words (an ACK's
    command, a NAK's code); ``fields`` key -> value strings, in order."""

    seq: int
    verb: str
    args: tuple[str, ...] = ()
    fields: tuple[tuple[str, str], ...] = field(default_factory=tuple)
    event: bool = False

    @classmethod
    def make(
        cls,
        seq: int,
        verb: str,
        *args: str,
        event: bool = False,
        **fields: object,
    ) -> Frame:
        return cls(seq, verb, tuple(args), tuple((k, _text(v)) for k, v in fields.items()), event)

    def get(self, key: str, default: str | None = None) -> str | None:
        for k, v in self.fields:
            if k == key:
                return v
        return default

    def int(self, key: str) -> int:
        """Field ``key`` as an integer; :class:`ProtocolError` naming the field otherwise."""
        v = self.get(key)
        if v is None:
            raise ProtocolError(f"{self.verb} frame {self.seq}: field {key!r} missing")
        try:
            return int(v)
        except ValueError:
            raise ProtocolError(
                f"{self.verb} frame {self.seq}: field {key}={v!r} is not an integer"
            ) from None

    @property
    def as_dict(self) -> dict[str, str]:
        return dict(self.fields)

    def text(self) -> str:
        """The frame without its CRC and line end (what the CRC covers)."""
        head = ("!" if self.event else "") + str(self.seq)
        parts = [head, self.verb, *self.args, *(f"{k}={v}" for k, v in self.fields)]
        return " ".join(parts)


def _text(v: object) -> str:
    if isinstance(v, bool):
        return "1" if v else "0"
    return str(v)


def encode(frame: Frame) -> bytes:
    """The frame's bytes, LF included. Raises :class:`ProtocolError` on a frame that the
    grammar cannot carry (bad verb, key or value; too long)."""
    if not 0 <= frame.seq <= MAX_SEQ:
        raise ProtocolError(f"sequence number {frame.seq} outside 0..{MAX_SEQ}")
    if not _VERB_RE.fullmatch(frame.verb):
        raise ProtocolError(f"verb {frame.verb!r}: upper-case letters, digits and _ only")
    for a in frame.args:
        if not _VERB_RE.fullmatch(a):
            raise ProtocolError(f"word {a!r}: upper-case letters, digits and _ only")
    for k, v in frame.fields:
        if not _KEY_RE.fullmatch(k):
            raise ProtocolError(f"key {k!r}: lower-case letters, digits and _ only")
        if not _VALUE_RE.fullmatch(v):
            raise ProtocolError(f"{k}={v!r}: a value is printable ASCII without space, * or =")
    body = frame.text().encode("ascii")
    out = body + b"*" + f"{crc16_ccitt_false(body):04X}".encode("ascii") + b"\n"
    if len(out) > MAX_FRAME:
        raise ProtocolError(f"frame of {len(out)} bytes; the limit is {MAX_FRAME}")
    return out


def decode(line: bytes) -> Frame:
    """Parse one line (with or without its LF / CRLF). Raises :class:`ProtocolError` saying
    what is wrong: bad CRC, grammar, length, characters."""
    if line.endswith(b"\n"):
        line = line[:-1]
        if line.endswith(b"\r"):
            line = line[:-1]
    if len(line) + 1 > MAX_FRAME:
        raise ProtocolError(f"frame of {len(line) + 1} bytes; the limit is {MAX_FRAME}")
    if any(b < 0x20 or b > 0x7E for b in line):
        raise ProtocolError("frame has a byte outside printable ASCII")
    text = line.decode("ascii")
    body, star, crc_text = text.rpartition("*")
    if not star or not _CRC_RE.fullmatch(crc_text):
        raise ProtocolError(f"frame {text[:40]!r} does not end in *XXXX (4 upper-case hex)")
    want = crc16_ccitt_false(body.encode("ascii"))
    if int(crc_text, 16) != want:
        raise ProtocolError(f"CRC mismatch: frame says {crc_text}, content gives {want:04X}")
    tokens = body.split(" ")
    if len(tokens) < 2 or any(t == "" for t in tokens):
        raise ProtocolError(f"frame {body[:40]!r}: needs 'seq VERB ...' separated by one space")
    head, verb, *rest = tokens
    event = head.startswith("!")
    if event:
        head = head[1:]
    if not _SEQ_RE.fullmatch(head) or int(head) > MAX_SEQ:
        raise ProtocolError(f"sequence number {head!r} is not 0..{MAX_SEQ}")
    if not _VERB_RE.fullmatch(verb):
        raise ProtocolError(f"verb {verb!r} is not upper-case")
    args: list[str] = []
    fields: list[tuple[str, str]] = []
    for tok in rest:
        k, eq, v = tok.partition("=")
        if eq:
            if not _KEY_RE.fullmatch(k) or not _VALUE_RE.fullmatch(v):
                raise ProtocolError(f"field {tok!r} is not key=value")
            fields.append((k, v))
        else:
            if fields or not _VERB_RE.fullmatch(tok):
                raise ProtocolError(f"word {tok!r} out of place (words come before key=value)")
            args.append(tok)
    return Frame(int(head), verb, tuple(args), tuple(fields), event)


# ---- value helpers ---------------------------------------------------------------------------


def m_to_nm(x_m: float) -> int:
    return round(x_m * 1e9)


def nm_to_m(x_nm: int | str) -> float:
    return int(x_nm) * 1e-9


def s_to_us(t_s: float) -> int:
    return round(t_s * 1e6)


def us_to_s(t_us: int | str) -> float:
    return int(t_us) * 1e-6


def int_list(values: Iterable[float]) -> str:
    """``1,-2,3`` for a list field (e.g. ``sim_theta_udeg``)."""
    return ",".join(str(round(v)) for v in values)


def parse_int_list(text: str) -> list[int]:
    try:
        return [int(v) for v in text.split(",")] if text else []
    except ValueError:
        raise ProtocolError(f"{text!r} is not a comma-separated integer list") from None


def ack(seq: int, verb: str, **fields: Any) -> Frame:
    return Frame.make(seq, "ACK", verb, **fields)


def nak(seq: int, code: str, **fields: Any) -> Frame:
    if code not in NAK_CODES:
        raise ProtocolError(f"NAK code {code!r}; valid: {', '.join(NAK_CODES)}")
    return Frame.make(seq, "NAK", code, **fields)


def fields_of(frame: Frame, keys: Iterable[str]) -> Mapping[str, str]:
    """The named fields (all present), or :class:`ProtocolError` naming the missing one."""
    d = frame.as_dict
    out = {}
    for k in keys:
        if k not in d:
            raise ProtocolError(f"{frame.verb} frame {frame.seq}: field {k!r} missing")
        out[k] = d[k]
    return out
