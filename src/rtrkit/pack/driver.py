"""The pack driver: a :class:`Pack` connection over pyserial that survives a lossy line.

Link layer (docs/protocol.md): stop-and-wait. Every command frame gets the next sequence
number; the driver waits ``ack_timeout_s`` for the reply with that number and retransmits
the *same* frame (same number) when the reply is missing, fails its CRC, or the pack
answers ``NAK CRC``. The pack executes a sequence number at most once and re-sends its
stored reply to a duplicate, so a retransmission never runs a command twice. The link
counts as lost when no byte at all has come from the pack for ``silence_s``, or after
``max_tries`` transmissions of one frame (a noisy line that still carries bytes is worth
many tries: at 1 % corrupted bytes a 200-byte STATUS reply arrives intact one time in
eight). A reply that arrives damaged is retransmitted for at once, without waiting.

Operations (HOME, RAIL, WIND, SLACK, BEND) carry an operation id; the pack acknowledges
at once with the time the operation will take and reports ``DONE`` (or ``FAULT``) when
it ends. Events are not acknowledged: when an expected ``DONE`` has not come by the end
of the announced time, the driver asks (``POLL``), so a lost event costs one short frame.
Every wait has a deadline derived from the motion time the pack announced (scaled by the
simulator's speed): ``1.5 × time + 1 s``.

The object follows the house pattern for long-lived handles (STYLE.md): open with
``with Pack(port) as pack``, ``close()``, operations as methods returning results, events
as callbacks (``@pack.on_event``). ``serial`` is imported when a Pack is opened.
"""

from __future__ import annotations

import secrets
import select
import time
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from rtrkit.model.errors import LinkLostError, PackError, PackFault, ProtocolError
from rtrkit.pack import protocol as P

if TYPE_CHECKING:
    from rtrkit.model.robot import Robot

FrameHook = Callable[[str, str, str], None]  # (direction "tx"/"rx", frame text, note)


@dataclass(frozen=True)
class PackInfo:
    """The HELLO reply: protocol version, geometry, the job the pack remembers."""

    version: int
    joints: int
    pulleys: int
    layout: str
    job: str | None
    op_done: int
    op_run: int
    state: str
    simulated: bool
    speed: float


@dataclass(frozen=True)
class PackStatus:
    """The STATUS reply. ``rail`` 1-based pulley or None (not homed); ``motor_m`` (4,)
    bending motor positions (Δ from straight, m); ``locks`` one of L/F/? per joint;
    ``switches`` one 0/1 per pulley; ``clock_s`` the pack's clock."""

    state: str
    job: str | None
    op_done: int
    op_run: int
    rail: int | None
    motor_m: tuple[float, float, float, float]
    switches: str
    locks: str
    fault: str
    fault_op: int
    clock_s: float

    @property
    def locked_joints(self) -> list[int]:
        return [i + 1 for i, c in enumerate(self.locks) if c == "L"]

    @property
    def free_joints(self) -> list[int]:
        return [i + 1 for i, c in enumerate(self.locks) if c == "F"]

    @property
    def uncertain_joints(self) -> list[int]:
        return [i + 1 for i, c in enumerate(self.locks) if c == "?"]

    def to_dict(self) -> dict[str, Any]:
        return {
            "state": self.state,
            "job": self.job,
            "op_done": self.op_done,
            "op_run": self.op_run,
            "rail": self.rail,
            "motor_positions_m": dict(zip(("t1", "t2", "t3", "t4"), self.motor_m, strict=True)),
            "switches": self.switches,
            "locks": self.locks,
            "locked": self.locked_joints,
            "free": self.free_joints,
            "uncertain": self.uncertain_joints,
            "fault": self.fault,
            "fault_op": self.fault_op,
            "clock_s": self.clock_s,
        }

    @classmethod
    def from_frame(cls, f: P.Frame) -> PackStatus:
        job = f.get("job")
        rail = f.int("rail")
        return cls(
            state=f.get("state") or "?",
            job=None if job in (None, "-") else job,
            op_done=f.int("op_done"),
            op_run=f.int("op_run"),
            rail=rail if rail > 0 else None,
            motor_m=(
                P.nm_to_m(f.int("t1_nm")),
                P.nm_to_m(f.int("t2_nm")),
                P.nm_to_m(f.int("t3_nm")),
                P.nm_to_m(f.int("t4_nm")),
            ),
            switches=f.get("sw") or "",
            locks=f.get("locks") or "",
            fault=f.get("fault") or "NONE",
            fault_op=f.int("fault_op"),
            clock_s=P.us_to_s(f.int("clock_us")),
        )


@dataclass(frozen=True)
class OpResult:
    """One finished operation: id, verb, the pack's own time for it (s), the wall time from
    sending to DONE (s), how its end was learnt (``event`` or ``poll``), DONE's fields."""

    op: int
    verb: str
    pack_time_s: float
    wall_time_s: float
    learnt_by: str
    fields: dict[str, str]


class Pack:
    """A connection to an actuation pack on ``port`` (a serial device or a pty path)."""

    def __init__(
        self,
        port: str,
        *,
        baudrate: int = 115200,
        ack_timeout_s: float = 0.2,
        silence_s: float = 1.5,
        max_tries: int = 200,
        on_frame: FrameHook | None = None,
    ):
        try:
            import serial
        except ImportError:  # pragma: no cover - the hw extra is part of the test extras
            raise PackError(
                "pyserial is not installed: pip install 'rtrkit[hw]' to drive a pack"
            ) from None
        try:
            self._ser = serial.Serial(port, baudrate=baudrate, timeout=0, write_timeout=2.0)
        except (serial.SerialException, OSError, ValueError) as exc:
            raise PackError(f"--port {port}: cannot open the serial device ({exc})") from None
        self.port = port
        self.ack_timeout_s = ack_timeout_s
        self.silence_s = silence_s
        self.max_tries = max_tries
        self._on_frame = on_frame
        self._handlers: list[Callable[[P.Frame], None]] = []
        self._events: deque[P.Frame] = deque(maxlen=256)
        self._buf = bytearray()
        # a session starts at a random sequence number, so a reply a killed predecessor left
        # in the line cannot pass for the answer to one of ours
        self._seq = secrets.randbelow(P.MAX_SEQ - 1000) + 1
        self.speed = 1.0
        self.info: PackInfo | None = None
        self.frames_tx = 0
        self.frames_rx = 0
        self.retransmissions = 0
        self.bad_frames = 0
        self._last_rx = time.monotonic()
        self._closed = False
        try:
            self._fileno: int | None = int(self._ser.fileno())
        except Exception:
            self._fileno = None
        try:
            self._ser.reset_input_buffer()  # replies and events meant for a previous host
        except Exception:
            pass
        self._ser.write(b"\n")  # end whatever half line a previous host left in the pack

    # ---- lifetime ---------------------------------------------------------------------------

    def close(self) -> None:
        if not self._closed:
            self._closed = True
            try:
                self._ser.close()
            except Exception:
                pass

    def __enter__(self) -> Pack:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def on_event(self, fn: Callable[[P.Frame], None]) -> Callable[[P.Frame], None]:
        """Register ``fn(frame)`` for every event (SWITCH, DONE, FAULT, RESET); decorator."""
        self._handlers.append(fn)
        return fn

    def set_frame_hook(self, hook: FrameHook | None) -> None:
        self._on_frame = hook

    # ---- frames -----------------------------------------------------------------------------

    def _hook(self, direction: str, text: str, note: str = "") -> None:
        if self._on_frame is not None:
            self._on_frame(direction, text, note)

    def _read_frame(self, deadline: float) -> P.Frame | None:
        """The next valid frame before ``deadline`` (an event is dispatched to the handlers
        and queued, then returned too), None at the deadline. A line that fails to decode is counted and returned as a NAK-like
        marker frame ``Frame(-1, "BAD")`` so that the caller may retransmit at once."""
        while True:
            nl = self._buf.find(b"\n")
            if nl >= 0:
                line = bytes(self._buf[:nl])
                del self._buf[: nl + 1]
                if not line.strip():
                    continue
                try:
                    frame = P.decode(line)
                except ProtocolError as exc:
                    self.bad_frames += 1
                    self._hook("rx", line.decode("ascii", "replace"), f"bad: {exc}")
                    return P.Frame(0, "BAD")
                self.frames_rx += 1
                self._hook("rx", frame.text())
                if frame.event:
                    self._events.append(frame)
                    for fn in self._handlers:
                        fn(frame)
                return frame
            now = time.monotonic()
            if now >= deadline:
                return None
            try:
                chunk = self._ser.read(4096)
            except Exception as exc:
                raise LinkLostError(f"{self.port}: reading failed ({exc})") from None
            if chunk:
                self._last_rx = time.monotonic()
                self._buf += chunk
                if len(self._buf) > 16 * P.MAX_FRAME:
                    del self._buf[: -P.MAX_FRAME]
            else:
                self._await_bytes(min(0.05, max(0.0, deadline - now)))

    def _await_bytes(self, timeout_s: float) -> None:
        """Sleep until the port is readable or ``timeout_s`` passed (select on POSIX)."""
        if self._fileno is not None:
            try:
                select.select([self._fileno], [], [], timeout_s)
                return
            except (OSError, ValueError):
                self._fileno = None
        time.sleep(min(timeout_s, 0.001))

    def request(self, verb: str, *args: str, **fields: Any) -> P.Frame:
        """Send a command and return its ACK. Retransmits on a missing or bad reply; raises
        :class:`PackError` (with ``code``) on a NAK, :class:`LinkLostError` when the pack is
        silent."""
        frame = P.Frame.make(self._seq % P.MAX_SEQ + 1, verb, *args, **fields)
        # the field grammar the pack applies (docs/protocol.md), checked before sending: a
        # frame the pack would refuse with NAK ARGS is a ProtocolError naming the field here
        geometry = P.Geometry(self.info.joints, self.info.pulleys) if self.info else None
        P.check_command(frame, geometry)
        raw = P.encode(frame)
        self._seq = frame.seq
        tries = 0
        t_start = time.monotonic()
        bad_start = self.bad_frames
        self._last_rx = max(self._last_rx, t_start)
        while True:
            tries += 1
            if tries > 1:
                self.retransmissions += 1
            try:
                self._ser.write(raw)
            except Exception as exc:
                raise LinkLostError(f"{self.port}: writing failed ({exc})") from None
            self.frames_tx += 1
            self._hook("tx", frame.text(), "retransmit" if tries > 1 else "")
            deadline = time.monotonic() + self.ack_timeout_s
            retry = False
            while not retry:
                reply = self._read_frame(deadline)
                if reply is None:
                    retry = True
                elif reply.verb == "BAD" or (reply.verb == "NAK" and reply.args[:1] == ("CRC",)):
                    retry = True
                elif reply.event or reply.seq != frame.seq or reply.verb not in P.REPLIES:
                    continue  # an event, or a stale reply to an earlier retransmission
                elif reply.verb == "NAK":
                    code = reply.args[0] if reply.args else "?"
                    raise (
                        PackError(
                            f"the pack refused {verb} ({code}: {P.NAK_CODES.get(code, '?')}; "
                            + " ".join(f"{k}={v}" for k, v in reply.fields)
                            + ")"
                        )
                        if code != "NOSESSION"
                        else PackFault(
                            "the pack has restarted since the handshake (power loss or reset): "
                            "it answers NOSESSION",
                            code="NOSESSION",
                        )
                    )
                else:
                    return reply
            silent_for = time.monotonic() - self._last_rx
            if silent_for > self.silence_s:
                raise LinkLostError(
                    f"the pack on {self.port} does not answer: nothing received for "
                    f"{silent_for:.1f} s ({tries} tries of {verb}, sequence {frame.seq}, over "
                    f"{time.monotonic() - t_start:.1f} s)"
                )
            if tries >= self.max_tries:
                # bytes keep coming (the line is not dead) but no intact reply among them
                raise LinkLostError(
                    f"the line to the pack on {self.port} is too noisy: {tries} tries of "
                    f"{verb} (sequence {frame.seq}) over {time.monotonic() - t_start:.1f} s "
                    f"got no intact reply ({self.bad_frames - bad_start} damaged frames "
                    "received); check the cable and its connectors"
                )

    # ---- session ----------------------------------------------------------------------------

    def hello(self, robot: Robot | None = None) -> PackInfo:
        """Handshake. With ``robot``: refuses a pack of another geometry (PackError)."""
        from rtrkit.pack.program import n_pulleys

        joints = robot.n_joints if robot is not None else 0
        pulleys = n_pulleys(robot) if robot is not None else 0
        if robot is None:
            # ask without a geometry: the pack's NAK GEOMETRY tells us its own
            try:
                self.request("HELLO", ver=P.VERSION, joints=0, pulleys=0)
            except PackError as exc:
                text = str(exc)
                if "GEOMETRY" not in text:
                    raise
                joints = int(text.split("joints=")[1].split()[0].rstrip(")"))
                pulleys = int(text.split("pulleys=")[1].split()[0].rstrip(")"))
        try:
            f = self.request("HELLO", ver=P.VERSION, joints=joints, pulleys=pulleys)
        except PackError as exc:
            if "GEOMETRY" in str(exc) and robot is not None:
                raise PackError(
                    f"the pack on {self.port} does not fit {robot.name} ({robot.n_joints} "
                    f"joints, {pulleys} pulleys): {exc}"
                ) from None
            raise
        # events that came before this handshake (the boot's RESET) belong to no operation
        self._events = deque((e for e in self._events if e.verb != "RESET"), maxlen=256)
        job = f.get("job")
        self.speed = float(f.get("speed") or 1.0)
        self.info = PackInfo(
            version=f.int("ver"),
            joints=f.int("joints"),
            pulleys=f.int("pulleys"),
            layout=f.get("layout") or "?",
            job=None if job in (None, "-") else job,
            op_done=f.int("op_done"),
            op_run=f.int("op_run"),
            state=f.get("state") or "?",
            simulated=f.get("sim") == "1",
            speed=self.speed,
        )
        return self.info

    def open_job(self, job: str) -> tuple[int, int]:
        """Open (or re-open) job ``job``; returns the pack's (op_done, op_run) for it."""
        f = self.request("JOB", id=job)
        return f.int("op_done"), f.int("op_run")

    def status(self) -> PackStatus:
        return PackStatus.from_frame(self.request("STATUS"))

    def poll(self) -> tuple[str, int, int, str]:
        """Short status: (state, op_done, op_run, fault)."""
        f = self.request("POLL")
        return f.get("state") or "?", f.int("op_done"), f.int("op_run"), f.get("fault") or "NONE"

    def sim_theta_deg(self) -> list[float]:
        """The simulator's ground truth (joint angles, degrees); PackError on hardware."""
        f = self.request("SIMSTATE")
        return [v * 1e-6 for v in P.parse_int_list(f.get("theta_udeg") or "")]

    def estop(self) -> None:
        self.request("ESTOP")

    def clear(self) -> None:
        self.request("CLEAR")

    # ---- operations -------------------------------------------------------------------------

    def start(self, verb: str, op: int, **fields: object) -> tuple[float, bool]:
        """Send operation ``verb`` with id ``op``; returns (announced pack time s, whether the
        pack had already completed it)."""
        f = self.request(verb, op=op, **fields)
        # events read before this ACK belong to earlier operations (a pack reports an
        # operation's end only after acknowledging it): drop any with the same id (op 0)
        self._events = deque(
            (e for e in self._events if e.get("op") != str(op)), maxlen=self._events.maxlen
        )
        if f.get("already") == "1":
            return 0.0, True
        dur = f.get("dur_us")
        return (P.us_to_s(dur) if dur is not None else 0.0), False

    def wait(
        self, op: int, verb: str, pack_time_s: float, *, t_sent: float | None = None
    ) -> OpResult:
        """Wait for operation ``op`` to end; raises :class:`PackFault` on its FAULT."""
        t0 = time.monotonic() if t_sent is None else t_sent
        expect = pack_time_s / self.speed
        soft = t0 + expect + 0.02
        hard = t0 + 1.5 * expect + 1.0
        while True:
            for ev in list(self._events):
                if ev.get("op") == str(op) and ev.verb in ("DONE", "FAULT"):
                    self._events.remove(ev)
                    if ev.verb == "FAULT":
                        raise self._fault(ev.get("code") or "?", op, ev.as_dict)
                    return OpResult(
                        op,
                        verb,
                        P.us_to_s(ev.get("dur_us") or 0),
                        time.monotonic() - t0,
                        "event",
                        ev.as_dict,
                    )
                if ev.verb == "RESET":
                    self._events.remove(ev)
                    raise PackFault(
                        f"the pack restarted (power loss) during operation {op}",
                        code="POWER",
                        op=op,
                    )
            now = time.monotonic()
            if now >= soft:
                state, done, _, fault = self.poll()
                # a job operation is done when the pack's record reaches it; a bench
                # operation (op 0) has no record: when the pack is idle again
                if (op > 0 and done >= op) or (op == 0 and state == "idle"):
                    return OpResult(op, verb, pack_time_s, time.monotonic() - t0, "poll", {})
                if state in ("fault", "estop"):
                    raise self._fault(fault, op, {})
                if now >= hard:
                    raise PackFault(
                        f"operation {op} ({verb}) has not ended {now - t0:.1f} s after it was "
                        f"sent; the pack announced {expect:.2f} s",
                        code="TIMEOUT",
                        op=op,
                    )
                soft = now + max(0.02, 0.1 * expect)
            self._read_frame(min(soft, hard))

    def _fault(self, code: str, op: int, fields: dict[str, str]) -> PackFault:
        what = P.FAULT_CODES.get(code, "fault")
        parts = []
        for k, v in fields.items():
            if k in ("op", "code"):
                continue
            if k.endswith("_nm"):
                parts.append(f"{k[:-3]} {int(v) * 1e-6:.3f} mm")
            elif k == "p":
                parts.append(f"pulley {v}")
            elif k == "motor":
                parts.append(f"the {v} motor")
            else:
                parts.append(f"{k} {v}")
        extra = ", ".join(parts)
        return PackFault(
            f"the pack reports {code} during operation {op}: {what}"
            + (f" ({extra})" if extra else ""),
            code=code,
            op=op,
            fields=fields,
        )

    def run(self, verb: str, op: int, **fields: object) -> OpResult:
        """Start an operation and wait for its end."""
        t0 = time.monotonic()
        dur, already = self.start(verb, op, **fields)
        if already:
            return OpResult(op, verb, 0.0, time.monotonic() - t0, "already", {})
        return self.wait(op, verb, dur, t_sent=t0)

    def home(self, op: int = 0) -> OpResult:
        return self.run("HOME", op)

    def rail(self, pulley: int, op: int = 0) -> OpResult:
        """Carriage to ``pulley`` (1-based)."""
        return self.run("RAIL", op, p=pulley)

    def wind(self, pulley: int, limit_m: float, timeout_s: float, op: int = 0) -> OpResult:
        """Wind the trigger tendon at ``pulley`` until its microswitch closes."""
        return self.run(
            "WIND", op, p=pulley, limit_nm=P.m_to_nm(limit_m), timeout_ms=int(timeout_s * 1e3)
        )

    def slack(self, pulley: int, dist_m: float, op: int = 0) -> OpResult:
        return self.run("SLACK", op, p=pulley, dist_nm=P.m_to_nm(dist_m))

    def bend(self, target_m: Sequence[float], duration_s: float, op: int = 0) -> OpResult:
        """Synchronised move of the four bending motors to ``target_m`` (4,) over
        ``duration_s`` (the pack takes longer if its motors cannot make it)."""
        t = [P.m_to_nm(v) for v in target_m]
        return self.run(
            "BEND", op, t1_nm=t[0], t2_nm=t[1], t3_nm=t[2], t4_nm=t[3], dur_us=P.s_to_us(duration_s)
        )
