"""The pack protocol: line-based ASCII frames with a sequence number and a CRC-16.

A frame is one line a person can read in a serial monitor (specification for firmware
authors: docs/protocol.md)::

    frame  = head SP verb *(SP word) *(SP key "=" value) "*" crc [CR] LF
                                                         (at most MAX_FRAME bytes, line end included)
    head   = seq | "!" seq                               ("!" = an event the pack originates)
    seq    = 1*5DIGIT                                    (0..65535, no leading zeros)
    verb, word = 1..16 of A-Z 0-9 _ (a letter first); key = 1..16 of a-z 0-9 _ (a letter first)
    value  = printable ASCII, no space, "*" or "="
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

Above the frame grammar, the *field grammar* (shared by host and pack, so both refuse the
same frames): every command has a fixed set of fields, all required, each once, with a
range (:func:`command_fields`, checked by :func:`check_command`, which raises
:class:`ArgsError` naming the field); integers are canonical only (``0``, ``-3``; never
``+3``, ``03``, ``-0``); commands carry no bare words. Every reply and event has a schema
too (:func:`reply_fields`, :func:`check_reply`), from which :func:`worst_case_length`
bounds each reply's length, so that a test can prove that every reply the pack may send
fits in :data:`MAX_FRAME` bytes for any geometry up to :data:`MAX_JOINTS` joints.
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
MAX_TOKEN = 16  # characters of a verb, a bare word or a key
MAX_OP = 65535  # operation ids 0..MAX_OP
MAX_JOINTS = 7  # the largest geometry whose STATUS reply fits in MAX_FRAME (tested)
MAX_PULLEYS = 2 * MAX_JOINTS
MAX_JOB_ID = 16  # characters of a job id
MAX_OP_US = 2**32 - 1  # the longest operation time a reply can announce (about 71.6 min)
CLOCK_WRAP_US = 2**32  # STATUS clock_us counts modulo this (a 32-bit microsecond timer)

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
    "INTERNAL": "the pack could not form its reply (a firmware bug, logged); ask STATUS",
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
_VERB_RE = re.compile(r"[A-Z][A-Z0-9_]{0,15}")
_KEY_RE = re.compile(r"[a-z][a-z0-9_]{0,15}")
_INT_RE = re.compile(r"0|-?[1-9][0-9]*")  # canonical: no sign +, no leading zero, no -0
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
        """Field ``key`` as a canonical integer (:func:`parse_int`); :class:`ProtocolError`
        naming the field otherwise."""
        v = self.get(key)
        if v is None:
            raise ProtocolError(f"{self.verb} frame {self.seq}: field {key!r} missing")
        n = parse_int(v)
        if n is None:
            raise ProtocolError(
                f"{self.verb} frame {self.seq}: field {key}={v!r} is not a canonical integer"
            )
        return n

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
    """Parse one line (with or without its LF; one CR before the LF allowed). Raises
    :class:`ProtocolError` saying what is wrong: bad CRC, grammar, length, characters."""
    end = 0
    if line.endswith(b"\n"):
        line, end = line[:-1], 1
    if line.endswith(b"\r"):
        line, end = line[:-1], end + 1
    if len(line) + max(end, 1) > MAX_FRAME:
        raise ProtocolError(f"frame of {len(line) + max(end, 1)} bytes; the limit is {MAX_FRAME}")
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
        raise ProtocolError(f"verb {verb!r} is not 1..{MAX_TOKEN} upper-case characters")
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


def parse_int(text: str) -> int | None:
    """``text`` as a canonical integer (``0``, ``17``, ``-3``), None for anything else
    (``+3``, ``03``, ``-0``, ``1.5``, ``1_0``, empty)."""
    return int(text) if _INT_RE.fullmatch(text) else None


def parse_int_list(text: str) -> list[int]:
    out = []
    for v in text.split(",") if text else []:
        n = parse_int(v)
        if n is None:
            raise ProtocolError(f"{text!r} is not a comma-separated canonical integer list")
        out.append(n)
    return out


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


# ---- the field grammar: a schema for every command, reply and event --------------------------


@dataclass(frozen=True)
class Geometry:
    """A pack's geometry: joints and pulleys (ranges of ``p``, ``rail``, ``sw``, ``locks``)."""

    joints: int
    pulleys: int


#: the largest geometry the protocol carries (the host's bound before HELLO told it more)
MAX_GEOMETRY = Geometry(MAX_JOINTS, MAX_PULLEYS)


@dataclass(frozen=True)
class IntSpec:
    """A canonical integer in ``lo..hi``."""

    lo: int
    hi: int

    @property
    def valid(self) -> str:
        return f"{self.lo}..{self.hi}"

    @property
    def max_len(self) -> int:
        return max(len(str(self.lo)), len(str(self.hi)))

    def problem(self, text: str) -> str | None:
        n = parse_int(text)
        if n is None:
            return "format"
        return None if self.lo <= n <= self.hi else "range"

    def value(self, text: str) -> object:
        return int(text)


@dataclass(frozen=True)
class TextSpec:
    """Text matching ``pattern`` (a regular expression whose own text is a valid value),
    at most ``max_chars`` characters."""

    pattern: str
    max_chars: int

    @property
    def valid(self) -> str:
        return self.pattern

    @property
    def max_len(self) -> int:
        return self.max_chars

    def problem(self, text: str) -> str | None:
        ok = len(text) <= self.max_chars and re.fullmatch(self.pattern, text) is not None
        return None if ok else "format"

    def value(self, text: str) -> object:
        return text


@dataclass(frozen=True)
class ChoiceSpec:
    """One of ``choices``."""

    choices: tuple[str, ...]

    @property
    def valid(self) -> str:
        return "|".join(self.choices)

    @property
    def max_len(self) -> int:
        return max(len(c) for c in self.choices)

    def problem(self, text: str) -> str | None:
        return None if text in self.choices else "format"

    def value(self, text: str) -> object:
        return text


@dataclass(frozen=True)
class CharsSpec:
    """Exactly ``length`` characters, each one of ``chars`` (``sw``, ``locks``)."""

    chars: str
    length: int

    @property
    def valid(self) -> str:
        return f"{self.length}x[{self.chars}]"

    @property
    def max_len(self) -> int:
        return self.length

    def problem(self, text: str) -> str | None:
        ok = len(text) == self.length and all(c in self.chars for c in text)
        return None if ok else "format"

    def value(self, text: str) -> object:
        return text


@dataclass(frozen=True)
class IntListSpec:
    """``length`` comma-separated canonical integers in ``lo..hi`` (``theta_udeg``)."""

    lo: int
    hi: int
    length: int

    @property
    def valid(self) -> str:
        return f"{self.length}x{self.lo}..{self.hi}"

    @property
    def max_len(self) -> int:
        one = max(len(str(self.lo)), len(str(self.hi)))
        return max(1, self.length * (one + 1) - 1)

    def problem(self, text: str) -> str | None:
        parts = text.split(",")
        if len(parts) != self.length or any(parse_int(v) is None for v in parts):
            return "format"
        return None if all(self.lo <= int(v) <= self.hi for v in parts) else "range"

    def value(self, text: str) -> object:
        return [int(v) for v in text.split(",")]


Spec = IntSpec | TextSpec | ChoiceSpec | CharsSpec | IntListSpec

JOB_ID = TextSpec(r"[A-Za-z0-9][A-Za-z0-9_-]{0,15}", MAX_JOB_ID)
JOB_OR_NONE = TextSpec(r"-|[A-Za-z0-9][A-Za-z0-9_-]{0,15}", MAX_JOB_ID)  # "-": no job
OP_ID = IntSpec(0, MAX_OP)
SEQ_NO = IntSpec(1, MAX_SEQ)
TENDON_NM = IntSpec(-200_000_000, 200_000_000)  # bending motor positions, |Δ| <= 0.2 m
TRAVEL_NM = IntSpec(0, 1_000_000_000)  # a winding's travel, <= 1 m
OP_US = IntSpec(0, MAX_OP_US)
FLAG = IntSpec(1, 1)
STATE = ChoiceSpec(("idle", "busy", "fault", "estop"))
FAULT_OR_NONE = ChoiceSpec(("NONE", *FAULT_CODES))
#: why a field was refused (``NAK ARGS why=``)
ARGS_WHY = ("word", "unknown", "duplicate", "format", "range", "missing")
VALID_TEXT = TextSpec(r"[!-)+-<>-~]{1,48}", 48)  # NAK ARGS valid=: a spec's own text
MAX_BEND_US = 600_000_000  # a BEND's requested duration, <= 10 min
MAX_WIND_MS = 600_000  # a WIND's timeout, <= 10 min


def command_fields(verb: str, geometry: Geometry | None = None) -> dict[str, Spec]:
    """The fields of command ``verb`` (every one required, each once, in any order), with
    their ranges for a pack of ``geometry`` (None: the largest the protocol carries).
    :class:`ProtocolError` for a verb that is no command."""
    g = geometry or MAX_GEOMETRY
    pulley = IntSpec(1, max(1, g.pulleys))
    if verb == "HELLO":
        return {"ver": IntSpec(1, 65535), "joints": IntSpec(0, 255), "pulleys": IntSpec(0, 255)}
    if verb == "JOB":
        return {"id": JOB_ID}
    if verb == "HOME":
        return {"op": OP_ID}
    if verb == "RAIL":
        return {"op": OP_ID, "p": pulley}
    if verb == "WIND":
        return {
            "op": OP_ID,
            "p": pulley,
            "limit_nm": IntSpec(1, TRAVEL_NM.hi),
            "timeout_ms": IntSpec(1, MAX_WIND_MS),
        }
    if verb == "SLACK":
        return {"op": OP_ID, "p": pulley, "dist_nm": TRAVEL_NM}
    if verb == "BEND":
        return {
            "op": OP_ID,
            **{f"t{k}_nm": TENDON_NM for k in (1, 2, 3, 4)},
            "dur_us": IntSpec(0, MAX_BEND_US),
        }
    if verb in ("STATUS", "POLL", "ESTOP", "CLEAR", "SIMSTATE"):
        return {}
    raise ProtocolError(f"command {verb!r}; valid: {', '.join(COMMANDS)}")


class ArgsError(ProtocolError):
    """A command's field breaks the field grammar: ``field`` (the key, or the bare word),
    ``why`` (one of :data:`ARGS_WHY`), ``valid`` (the field's valid range or pattern)."""

    def __init__(self, frame: Frame, field_name: str, why: str, valid: str, value: str = ""):
        self.field = field_name
        self.why = why
        self.valid = valid
        what = {
            "word": "is a bare word (a command carries key=value fields only)",
            "unknown": "is not a field of this command",
            "duplicate": "is given twice",
            "format": f"= {value!r} is not in the field's format",
            "range": f"= {value!r} is out of range",
            "missing": "is missing",
        }[why]
        super().__init__(f"{frame.verb} frame {frame.seq}: {field_name} {what}; valid: {valid}")

    def nak(self, seq: int) -> Frame:
        """The pack's answer: ``NAK ARGS field= why= valid=``."""
        return nak(seq, "ARGS", field=self.field, why=self.why, valid=self.valid)


def check_fields(frame: Frame, schema: Mapping[str, Spec]) -> dict[str, object]:
    """``frame``'s fields checked against ``schema`` (no bare words, no unknown or duplicate
    key, every value in its format and range, none missing; the first problem in frame
    order, then a missing field in schema order raises :class:`ArgsError`); the values."""
    if frame.args:
        raise ArgsError(frame, frame.args[0], "word", "none")
    seen: dict[str, object] = {}
    for k, v in frame.fields:
        spec = schema.get(k)
        if spec is None:
            raise ArgsError(frame, k, "unknown", ",".join(schema) or "none")
        if k in seen:
            raise ArgsError(frame, k, "duplicate", "once")
        why = spec.problem(v)
        if why is not None:
            raise ArgsError(frame, k, why, spec.valid, v)
        seen[k] = spec.value(v)
    for k, spec in schema.items():
        if k not in seen:
            raise ArgsError(frame, k, "missing", spec.valid)
    return seen


def check_command(frame: Frame, geometry: Geometry | None = None) -> dict[str, object]:
    """A command frame checked against its verb's schema (:func:`command_fields`); its
    values. :class:`ArgsError` (a :class:`ProtocolError`) names the first bad field."""
    return check_fields(frame, command_fields(frame.verb, geometry))


#: which fields of a reply or event are optional (the rest are required)
_OPTIONAL = {
    ("ACK", "HELLO"): ("sim", "speed"),
    ("ACK", "OP"): ("dur_us", "already", "running"),
    ("EVENT", "DONE"): ("travel_nm",),
    ("EVENT", "FAULT"): ("p", "travel_nm", "motor"),
}


def reply_fields(kind: str, name: str, geometry: Geometry) -> dict[str, Spec]:
    """The schema of a pack frame: ``kind`` ``ACK`` (``name`` the command), ``NAK`` (the
    code) or ``EVENT`` (the event). :class:`ProtocolError` for one that does not exist."""
    g = geometry
    rail = IntSpec(0, g.pulleys)
    locks = CharsSpec("LF?", g.joints)
    motors = {f"t{k}_nm": TENDON_NM for k in (1, 2, 3, 4)}
    if kind == "ACK":
        if name in OPERATIONS:
            return {"op": OP_ID, "dur_us": OP_US, "already": FLAG, "running": FLAG}
        table: dict[str, dict[str, Spec]] = {
            "HELLO": {
                "ver": IntSpec(1, 65535),
                "joints": IntSpec(0, 255),
                "pulleys": IntSpec(0, 255),
                "layout": ChoiceSpec(("paired", "grouped")),
                "job": JOB_OR_NONE,
                "op_done": OP_ID,
                "op_run": OP_ID,
                "state": STATE,
                "sim": FLAG,
                "speed": TextSpec(r"[0-9][0-9.e+-]{0,11}", 12),
            },
            "JOB": {"id": JOB_ID, "op_done": OP_ID, "op_run": OP_ID},
            "STATUS": {
                "state": STATE,
                "job": JOB_OR_NONE,
                "op_done": OP_ID,
                "op_run": OP_ID,
                "rail": rail,
                **motors,
                "sw": CharsSpec("01", g.pulleys),
                "locks": locks,
                "fault": FAULT_OR_NONE,
                "fault_op": OP_ID,
                "clock_us": IntSpec(0, CLOCK_WRAP_US - 1),
            },
            "POLL": {"state": STATE, "op_done": OP_ID, "op_run": OP_ID, "fault": FAULT_OR_NONE},
            "ESTOP": {"op_run": OP_ID},
            "CLEAR": {},
            "SIMSTATE": {"theta_udeg": IntListSpec(-180_000_000, 180_000_000, g.joints)},
        }
    elif kind == "NAK":
        word = TextSpec(r"[A-Za-z][A-Za-z0-9_]{0,15}", MAX_TOKEN)
        table = {
            "ARGS": {"field": word, "why": ChoiceSpec(ARGS_WHY), "valid": VALID_TEXT},
            "SEQ": {"expected": SEQ_NO},
            "VERSION": {"have": IntSpec(1, 65535)},
            "GEOMETRY": {"joints": IntSpec(0, 255), "pulleys": IntSpec(0, 255)},
            "BUSY": {"op_run": OP_ID},
            "OPSEQ": {"expected": OP_ID},
            "FAULTED": {"fault": FAULT_OR_NONE, "fault_op": OP_ID},
            "POSITION": {"rail": rail},
        }
        if name in NAK_CODES and name not in table:
            return {}
    elif kind == "EVENT":
        table = {
            "SWITCH": {
                "p": IntSpec(1, g.pulleys),
                "joint": IntSpec(1, g.joints),
                "travel_nm": TRAVEL_NM,
            },
            "DONE": {
                "op": OP_ID,
                "of": ChoiceSpec(OPERATIONS),
                "dur_us": OP_US,
                "travel_nm": TRAVEL_NM,
                "rail": rail,
                "locks": locks,
                **motors,
            },
            "FAULT": {
                "op": OP_ID,
                "code": ChoiceSpec(tuple(FAULT_CODES)),
                "p": IntSpec(1, g.pulleys),
                "travel_nm": TRAVEL_NM,
                "motor": ChoiceSpec(("rail", "winding", "bending")),
            },
            "RESET": {"cause": ChoiceSpec(("BOOT", "POWER")), "fault_op": OP_ID},
        }
    else:
        raise ProtocolError(f"frame kind {kind!r}; valid: ACK, NAK, EVENT")
    if name not in table:
        raise ProtocolError(f"no {kind} {name!r} in protocol version {VERSION}")
    return table[name]


def _kind_of(frame: Frame) -> tuple[str, str, str]:
    """(kind, name, schema key for :data:`_OPTIONAL`) of a pack frame."""
    if frame.event:
        if frame.args:
            raise ProtocolError(f"event {frame.verb} carries bare words {frame.args}")
        return "EVENT", frame.verb, frame.verb
    if frame.verb not in REPLIES or len(frame.args) != 1:
        raise ProtocolError(f"{frame.verb} {frame.args}: a reply is ACK <command> or NAK <code>")
    name = frame.args[0]
    if frame.verb == "ACK" and name not in COMMANDS:
        raise ProtocolError(f"ACK of {name!r}, which is no command")
    if frame.verb == "NAK" and name not in NAK_CODES:
        raise ProtocolError(f"NAK code {name!r}; valid: {', '.join(NAK_CODES)}")
    opt = "OP" if frame.verb == "ACK" and name in OPERATIONS else name
    return frame.verb, name, opt


def check_reply(frame: Frame, geometry: Geometry) -> dict[str, object]:
    """A pack frame (reply or event) checked against its schema: known kind, no unknown or
    duplicate field, every value in its range, the required fields present. Raises
    :class:`ProtocolError` (an :class:`ArgsError` for a field) naming the problem."""
    kind, name, opt = _kind_of(frame)
    schema = reply_fields(kind, name, geometry)
    optional = _OPTIONAL.get((kind, opt), ())
    seen: dict[str, object] = {}
    for k, v in frame.fields:
        spec = schema.get(k)
        if spec is None:
            raise ArgsError(frame, k, "unknown", ",".join(schema) or "none")
        if k in seen:
            raise ArgsError(frame, k, "duplicate", "once")
        why = spec.problem(v)
        if why is not None:
            raise ArgsError(frame, k, why, spec.valid, v)
        seen[k] = spec.value(v)
    for k, spec in schema.items():
        if k not in seen and k not in optional:
            raise ArgsError(frame, k, "missing", spec.valid)
    return seen


def pack_frame_kinds() -> list[tuple[str, str]]:
    """Every (kind, name) of frame the pack may send: ACK of each command, NAK of each
    code, each event."""
    return (
        [("ACK", v) for v in COMMANDS]
        + [("NAK", c) for c in NAK_CODES]
        + [("EVENT", e) for e in EVENTS]
    )


def worst_case_length(kind: str, name: str, geometry: Geometry) -> int:
    """The most bytes a pack frame of this kind can take (line end LF included): the
    longest head, its words, and every field of its schema (optional ones too) at its
    longest value."""
    n = len("!" if kind == "EVENT" else "") + len(str(MAX_SEQ))
    n += 1 + (len(name) if kind == "EVENT" else len(kind) + 1 + len(name))
    for k, spec in reply_fields(kind, name, geometry).items():
        n += 1 + len(k) + 1 + spec.max_len
    return n + len("*XXXX\n")
