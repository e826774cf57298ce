"""A simulated actuation pack that speaks the pack protocol on a pseudo-terminal.

The simulator is firmware plus world: it opens a pty (:func:`os.openpty`), so a driver talks
to it through real pyserial exactly as to the hardware, and runs a loop that reads frames,
answers them (:mod:`rtrkit.pack.protocol`, docs/protocol.md) and plays the operations in
time. Motion times follow the robot file's ``actuation:`` section with the laws of
:mod:`rtrkit.pack.program` (trapezoidal profiles; ``speed`` runs the clock faster); the
robot moves by the statics (:class:`rtrkit.pack.world.World`).

Firmware model. Non-volatile (survives a reset): the job id, the last completed operation
id ``op_done``, the operation started and not finished ``op_run``, each joint's lock state
(``L`` locked, ``F`` free, ``?`` uncertain: a winding was interrupted before its switch
closed), the bending motors' positions (absolute encoders, self-locking drives) and the
fault record. Volatile: the session (HELLO), the sequence window of the last
``WINDOW`` replies, the rail position (incremental encoder: unknown until HOME).

With ``state=FILE`` the non-volatile memory lives in that file (JSON), beside the
simulated robot's physical state (its true angles, locks, the ideal twin's tensions, the
carriage's true position, the closed switch: what a power loss of the pack would not
change). It is written whenever it changes, before the reply or event that reports the
change (write a temporary file, fsync, rename, fsync the folder), so a ``kill -9`` of the
simulator at any instant leaves the last complete state; a simulator started on an
existing file powers up from it (:meth:`PackSimulator._load_state`), the rail unknown.
The state is saved at operation boundaries: an operation's effects and its ``op_done``
together when it completes (``NV_LEAD_S`` before its announced end, so that the fsync
does not make its DONE late), the job, a fault, a CLEAR or an ESTOP before their reply or
event. A pack killed during an operation therefore powers up as before it (the robot,
the motors and the locks too), and the host sends the operation again; killed between
the save and the DONE, it powers up with the operation done, which the host's resume
learns from STATUS. (A file written by other means with an operation ``running`` powers
up as after a power loss in it: ``fault POWER``, a winding cut before its switch closed
leaves its joint ``?``.) Injected faults are not saved.

Frames: every non-empty line gets exactly one reply, in the order of checks of
docs/protocol.md (:meth:`PackSimulator._handle_line`); commands pass the strict field
grammar of :func:`rtrkit.pack.protocol.check_command` before anything else of theirs is
looked at, and every reply is checked against its schema before it is sent (a reply that
cannot be sent is answered ``NAK INTERNAL`` and counted in ``errors``).

Fault injection: :mod:`rtrkit.pack.faults` (``--fault KIND[:key=value]...``). How each
operation is validated and scheduled (its phases in pack time): :mod:`rtrkit.pack.sim_ops`.

Every operation the pack starts is written to the operation log (``op_log``: JSON lines,
flushed per line), the record tests use to check that nothing ran twice or was skipped.
"""

from __future__ import annotations

import json
import os
import random
import select
import signal
import sys
import threading
import time
import tty
from collections import OrderedDict
from collections.abc import Callable, Sequence
from concurrent.futures import Future, ThreadPoolExecutor
from pathlib import Path
from typing import Any

from rtrkit.model.errors import PackError, ProtocolError
from rtrkit.model.robot import Robot
from rtrkit.model.state import RobotState
from rtrkit.pack import protocol as P
from rtrkit.pack.faults import FAULT_KINDS, MIDWAY_KINDS, FaultSpec  # noqa: F401  (re-exported)
from rtrkit.pack.program import n_pulleys, pulley_index
from rtrkit.pack.sim_ops import _Op, plan_operation, strike_midway
from rtrkit.pack.world import World

WINDOW = 32
NV_LEAD_S = 0.1  # wall s: an operation's effects and op_done are saved this much early
BOOT_S = 0.2  # wall seconds the pack is deaf after a reset


class PackSimulator:
    """The simulated pack on a pty. Use as a context manager, or ``start()`` / ``stop()``.

    ``device`` is the pty's path (give it to the driver); ``link`` also makes a symlink to
    it. ``start_state`` is the robot's posture when the pack powers up (default straight,
    every joint locked)."""

    def __init__(
        self,
        robot: Robot,
        *,
        start_state: RobotState | None = None,
        speed: float = 1.0,
        faults: Sequence[FaultSpec] = (),
        op_log: str | Path | None = None,
        link: str | Path | None = None,
        state: str | Path | None = None,
        fresh: bool = False,
    ):
        if not speed > 0:
            raise PackError(f"--speed {speed}: must be > 0")
        self.robot = robot
        self.speed = float(speed)
        self.faults = list(faults)
        self.world = World(robot, start_state)
        self.n_pulleys = n_pulleys(robot)
        if robot.n_joints > P.MAX_JOINTS:
            raise PackError(
                f"robot {robot.name}: {robot.n_joints} joints; a pack of protocol version "
                f"{P.VERSION} carries 1..{P.MAX_JOINTS} (its STATUS reply must fit in a frame)"
            )
        self.geometry = P.Geometry(robot.n_joints, self.n_pulleys)
        self.link = Path(link) if link is not None else None
        self.op_log_path = Path(op_log) if op_log is not None else None
        self.op_log: list[dict[str, Any]] = []
        # non-volatile
        self.job: str | None = None
        self.op_done = 0
        self.op_run = 0
        self.locks = ["L" if v else "F" for v in self.world.locked]
        self.fault = "NONE"
        self.fault_op = 0
        # volatile
        self.session = False
        self.last_seq = -1
        self.window: OrderedDict[int, bytes] = OrderedDict()
        self.rail: int | None = None  # 0-based; None = unknown (not homed)
        self.state = "idle"
        self.current: _Op | None = None
        self.event_seq = 0
        self.completed = 0
        self._rx = bytearray()
        self._overlong = False  # the line being received passed MAX_FRAME: answer NAK CRC
        self._t0 = time.monotonic()
        self._deaf_until = 0.0
        self._byte_count = 0
        self._silent = False
        self._dead_switch: set[int] = set()  # pulleys whose switch never closes
        self._used: set[int] = set()  # index of one-shot faults already fired
        rates = [f for f in self.faults if f.kind in ("corrupt", "drop")]
        self._rng = random.Random(rates[0].seed if rates else 0)
        self.bytes_corrupted = 0
        self.bytes_dropped = 0
        self._true_rail = robot.actuation.rail.home_pulley - 1
        self.errors = 0
        self._pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="rtr-pack-world")
        self._fd: int | None = None
        self._slave: int | None = None
        self.device = ""
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self._lock = threading.Lock()
        # the non-volatile memory's file (None: it lives as long as this object)
        self.state_path = Path(state) if state is not None else None
        self._nv_written = ""
        self.restored = False  # powered up from an existing state file
        if self.state_path is not None and self.state_path.is_dir():
            raise PackError(f"--state {self.state_path}: is a folder; give a file name")
        if self.state_path is not None and self.state_path.exists() and not fresh:
            self._load_state()

    # ---- lifetime ---------------------------------------------------------------------------

    def start(self) -> PackSimulator:
        if self.link is not None and self.link.exists() and not self.link.is_symlink():
            raise PackError(f"link {self.link}: exists and is not a symlink; give a new path")
        if self.op_log_path is not None and self.op_log_path.is_dir():
            raise PackError(f"op_log {self.op_log_path}: is a folder; give a file name")
        # load the compiled statics kernel (and call it once) before the pack answers
        # anything: loaded lazily mid-run (once its python time passes the budget of
        # rtrkit.model._jit), numba's import and cache load hold the GIL for ~1.5 s, the
        # pack goes deaf and the host declares the link lost (seen on a pack powered up
        # from --state, whose first unlock solve came mid-run)
        # the same for the world's lazy imports: scipy.optimize (rtrkit.model.ideal's brentq,
        # the first unlock under tension) takes 1-3 s to import on a loaded machine
        import scipy.optimize  # noqa: F401

        from rtrkit.model._statics_kernel import KERNELS

        KERNELS.load()
        self.world.warm_up()
        self._t0 = time.monotonic()
        master, slave = os.openpty()
        tty.setraw(slave)
        self._fd, self._slave = master, slave
        self.device = os.ttyname(slave)
        if self.link is not None:
            if self.link.is_symlink() or self.link.exists():
                self.link.unlink()
            self.link.symlink_to(self.device)
        if self.op_log_path is not None:
            self.op_log_path.parent.mkdir(parents=True, exist_ok=True)
        self._persist()  # the state file exists from power-up on
        # the boot's RESET, written before anyone can listen: it waits in the line for the
        # first reader (a host that flushes its input on opening, as the driver does, drops it)
        self._event("RESET", cause="BOOT", fault_op=self.fault_op)
        self._thread = threading.Thread(target=self._loop, name="rtr-pack-sim", daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5)
            self._thread = None
        self._pool.shutdown(wait=True)
        for fd in (self._fd, self._slave):
            if fd is not None:
                try:
                    os.close(fd)
                except OSError:
                    pass
        self._fd = self._slave = None
        if self.link is not None and self.link.is_symlink():
            self.link.unlink()

    def __enter__(self) -> PackSimulator:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def serve_forever(self) -> None:
        """Block until :meth:`stop` (or the thread ends)."""
        while self._thread is not None and self._thread.is_alive():
            self._thread.join(timeout=0.5)

    # ---- clock ------------------------------------------------------------------------------

    def pack_time_s(self) -> float:
        return (time.monotonic() - self._t0) * self.speed

    def _wall(self, pack_dt_s: float) -> float:
        return pack_dt_s / self.speed

    # ---- I/O --------------------------------------------------------------------------------

    def _loop(self) -> None:
        assert self._fd is not None
        fd = self._fd
        while not self._stop.is_set():
            now = time.monotonic()
            timeout = 0.02
            if self.current is not None and self.current.phases:
                timeout = max(0.0, min(timeout, self.current.phases[0][0] - now))
            elif self.current is not None and self._committed is self.current:
                timeout = max(0.0, min(timeout, self.current.end_wall - now))  # its DONE
            try:
                readable, _, _ = select.select([fd], [], [], timeout)
            except (OSError, ValueError):
                return
            if readable:
                try:
                    data = os.read(fd, 4096)
                except OSError:
                    data = b""
                if data:
                    self._receive(data)
            with self._lock:
                try:
                    self._run_phases()
                    self._tick_boot()
                except Exception:
                    import traceback

                    traceback.print_exc()
                    self.errors += 1

    def _byte_fault(self, data: bytes) -> bytes:
        out = bytearray()
        for b in data:
            self._byte_count += 1
            action = ""
            for f in self.faults:
                if f.kind not in ("corrupt", "drop"):
                    continue
                if f.after and self.completed < f.after:
                    continue
                rate = f.rate if f.rate is not None else 1.0 / (f.every or 200)
                if self._rng.random() < rate:
                    action = f.kind
            if action == "drop":
                self.bytes_dropped += 1
                continue
            if action == "corrupt":
                self.bytes_corrupted += 1
                b ^= 1 << self._rng.randrange(7)
            out.append(b)
        return bytes(out)

    def _receive(self, data: bytes) -> None:
        """Bytes from the line: every LF ends a line; an empty line (or a lone CR) is
        ignored, any other line gets exactly one reply. A line that grows past MAX_FRAME
        is not kept: its bytes are dropped up to its LF, which is answered NAK CRC."""
        if self._silent or time.monotonic() < self._deaf_until:
            return
        data = self._byte_fault(data)
        self._rx += data
        while b"\n" in self._rx:
            line, _, rest = self._rx.partition(b"\n")
            self._rx = bytearray(rest)
            overlong, self._overlong = self._overlong, False
            if not overlong and line in (b"", b"\r"):
                continue
            with self._lock:
                try:
                    self._handle_line(b"" if overlong else bytes(line), overlong=overlong)
                except Exception as exc:  # a bug below the guarded handlers: still answered
                    self._write(P.encode(self._internal(0, f"line {bytes(line)[:40]!r}: {exc!r}")))
        if len(self._rx) > P.MAX_FRAME:
            self._rx.clear()
            self._overlong = True

    def _send(self, frame: P.Frame) -> bytes:
        raw = P.encode(frame)
        self._write(raw)
        return raw

    def _write(self, raw: bytes) -> None:
        if self._silent or self._fd is None:
            return
        raw = self._byte_fault(raw)
        try:
            os.write(self._fd, raw)
        except OSError:
            pass

    def _event(self, verb: str, **fields: object) -> None:
        self.event_seq = self.event_seq % P.MAX_SEQ + 1  # 1..65535, like the host's numbers
        self._send(P.Frame.make(self.event_seq, verb, event=True, **fields))

    # ---- frames -----------------------------------------------------------------------------
    #
    # The order of checks (docs/protocol.md, "Order of checks"); the first that fails answers:
    #   1. the frame: length, bytes, tokens, sequence number, CRC ........ 0 NAK CRC
    #   2. sequence number 0 (reserved for NAK CRC) ....................... 0 NAK SEQ
    #   3. an event head or an ACK / NAK from the host .................... NAK UNKNOWN
    #   4. HELLO (a refused HELLO changes nothing) ... NAK VERSION / ARGS / GEOMETRY, or ACK
    #   5. no session ....................................................... NAK NOSESSION
    #   6. a number in the window: its stored reply again, nothing executed
    #   7. a number other than last + 1 ..................................... NAK SEQ
    #   -- from here the number is consumed: the reply is stored in the window --
    #   8. a verb that is no command ........................................ NAK UNKNOWN
    #   9. the field grammar (words, unknown, duplicate, format, range, missing) NAK ARGS
    #  10. the command's own checks (:meth:`_dispatch`)
    # Nothing is executed before its reply is known to fit (:meth:`_fits`); a reply that
    # cannot be sent is a bug: answered NAK INTERNAL, counted in ``errors``, one stderr line.

    def _handle_line(self, line: bytes, *, overlong: bool = False) -> None:
        try:
            if overlong:
                raise ProtocolError(f"a line longer than {P.MAX_FRAME} bytes")
            frame = P.decode(line)
        except ProtocolError:
            self._reply(P.nak(0, "CRC"))
            return
        seq = frame.seq
        if seq == 0:
            self._reply(P.nak(0, "SEQ", expected=self._expected()))
            return
        if frame.event or frame.verb in P.REPLIES:
            self._reply(P.nak(seq, "UNKNOWN"))
            return
        if frame.verb == "HELLO":
            reply = self._guarded(self._hello, frame)
            raw = self._reply(reply)
            if reply.verb == "ACK":
                self.session = True
                self.last_seq = seq
                self.window.clear()
                self.window[seq] = raw
            return
        if not self.session:
            self._reply(P.nak(seq, "NOSESSION"))
            return
        if seq in self.window:  # a retransmission: the same reply, nothing executed again
            self._write(self.window[seq])
            return
        if seq != self._expected():
            self._reply(P.nak(seq, "SEQ", expected=self._expected()))
            return
        reply = self._guarded(self._dispatch, frame)
        self.last_seq = seq
        raw = self._reply(reply)
        self.window[seq] = raw
        while len(self.window) > WINDOW:
            self.window.popitem(last=False)

    def _expected(self) -> int:
        """The next sequence number of the session (65535 is followed by 1); 1 without one."""
        return self.last_seq % P.MAX_SEQ + 1 if self.session else 1

    def _guarded(self, handler: Callable[[P.Frame], P.Frame], frame: P.Frame) -> P.Frame:
        try:
            return handler(frame)
        except Exception as exc:  # a bug: still answered, counted, one line on stderr
            return self._internal(frame.seq, f"{frame.verb} frame {frame.seq}: {exc!r}")

    def _internal(self, seq: int, why: str) -> P.Frame:
        self.errors += 1
        print(f"rtr pack simulator: internal error, answered NAK INTERNAL: {why}", file=sys.stderr)
        return P.nak(seq, "INTERNAL")

    def _wire(self, reply: P.Frame) -> bytes:
        """The reply's bytes, checked against its schema; :class:`ProtocolError` if not."""
        P.check_reply(reply, self.geometry)
        return P.encode(reply)

    def _fits(self, reply: P.Frame) -> bool:
        try:
            self._wire(reply)
        except ProtocolError:
            return False
        return True

    def _reply(self, reply: P.Frame) -> bytes:
        try:
            raw = self._wire(reply)
        except ProtocolError as exc:
            why = f"reply {reply.text()[:60]!r}... cannot be sent: {exc}"
            raw = self._wire(self._internal(reply.seq, why))
        self._write(raw)
        return raw

    def _hello(self, f: P.Frame) -> P.Frame:
        # another version first, whatever else the frame carries (a later host may send
        # fields this version does not know): exactly one canonical ver= other than ours
        vers = [v for k, v in f.fields if k == "ver"]
        ver_spec = P.command_fields("HELLO")["ver"]
        if len(vers) == 1 and ver_spec.problem(vers[0]) is None and int(vers[0]) != P.VERSION:
            return P.nak(f.seq, "VERSION", have=P.VERSION)
        try:
            vals = P.check_command(f, self.geometry)
        except P.ArgsError as exc:
            return exc.nak(f.seq)
        if vals["joints"] != self.robot.n_joints or vals["pulleys"] != self.n_pulleys:
            return P.nak(f.seq, "GEOMETRY", joints=self.robot.n_joints, pulleys=self.n_pulleys)
        return P.ack(
            f.seq,
            "HELLO",
            ver=P.VERSION,
            joints=self.robot.n_joints,
            pulleys=self.n_pulleys,
            layout=self.robot.actuation.rail.layout,
            job=self.job or "-",
            op_done=self.op_done,
            op_run=self.op_run,
            state=self.state,
            sim=1,
            speed=f"{self.speed:g}",
        )

    def _dispatch(self, f: P.Frame) -> P.Frame:
        """Execute a command frame; what it changed of the non-volatile memory (JOB, CLEAR,
        ESTOP) is saved before its reply goes out. An operation's start is not saved: the
        robot changes only when it completes (_op_commit), so a pack killed during it
        powers up as before it, and the host sends it again."""
        reply = self._dispatch_command(f)
        if f.verb not in P.OPERATIONS:
            self._persist()
        return reply

    def _dispatch_command(self, f: P.Frame) -> P.Frame:
        v = f.verb
        if v not in P.COMMANDS:
            return P.nak(f.seq, "UNKNOWN")
        try:
            vals = P.check_command(f, self.geometry)
        except P.ArgsError as exc:
            return exc.nak(f.seq)
        if v == "STATUS":
            return P.ack(f.seq, "STATUS", **self.status_fields())
        if v == "POLL":
            return P.ack(
                f.seq,
                "POLL",
                state=self.state,
                op_done=self.op_done,
                op_run=self.op_run,
                fault=self.fault,
            )
        if v == "SIMSTATE":
            return P.ack(f.seq, "SIMSTATE", theta_udeg=P.int_list(self.world.theta_deg * 1e6))
        if v == "ESTOP":
            self._abort("ESTOP")
            self.state = "estop"
            return P.ack(f.seq, "ESTOP", op_run=self.op_run)
        if v == "CLEAR":
            if self.state == "busy":
                return P.nak(f.seq, "BUSY", op_run=self.current.op if self.current else 0)
            self.state = "idle"
            self.fault = "NONE"
            return P.ack(f.seq, "CLEAR")
        if v == "JOB":
            jid = str(vals["id"])
            new = jid != self.job
            if new and self.state == "busy":
                return P.nak(f.seq, "BUSY", op_run=self.op_run)
            done, run = (0, 0) if new else (self.op_done, self.op_run)
            reply = P.ack(f.seq, "JOB", id=jid, op_done=done, op_run=run)
            if not self._fits(reply):
                return self._internal(f.seq, f"JOB reply {reply.text()!r} does not fit")
            if new:
                self.job, self.op_done, self.op_run = jid, 0, 0
            return reply
        # an operation (HOME RAIL WIND SLACK BEND); the order of its checks:
        # NOJOB, already / running (ACK), FAULTED, BUSY, OPSEQ, then the verb's own
        # (NOTHOMED, POSITION, the time it would take), then it starts
        op = f.int("op")  # canonical and in range: checked above
        if op > 0:
            if self.job is None:
                return P.nak(f.seq, "NOJOB")
            if op <= self.op_done:
                return P.ack(f.seq, v, op=op, already=1)
            if self.current is not None and self.current.op == op:
                return P.ack(f.seq, v, op=op, running=1)
        if self.state in ("fault", "estop"):
            return P.nak(f.seq, "FAULTED", fault=self.fault, fault_op=self.fault_op)
        if self.current is not None:
            return P.nak(f.seq, "BUSY", op_run=self.current.op)
        if op > 0 and op != self.op_done + 1:
            return P.nak(f.seq, "OPSEQ", expected=self.op_done + 1)
        return self._start_op(f, op)

    # ---- operations -------------------------------------------------------------------------

    def _pulley_joint(self, p: int) -> tuple[int, str]:
        n = self.robot.n_joints
        if self.robot.actuation.rail.layout == "paired":
            return p // 2, ("lock" if p % 2 == 0 else "unlock")
        return (p, "lock") if p < n else (p - n, "unlock")

    def _fault_for(self, kind: str, joint: int | None, op: int | None = None) -> FaultSpec | None:
        for i, f in enumerate(self.faults):
            if f.kind != kind or i in self._used:
                continue
            if self.completed < f.after:
                continue
            if f.op is not None and f.op != op:
                continue
            if f.joint is not None and (joint is None or f.joint != joint + 1):
                continue
            return f
        return None

    def _fire(self, f: FaultSpec) -> None:
        if f.kind in MIDWAY_KINDS:
            self._used.add(self.faults.index(f))

    def _start_op(self, f: P.Frame, op: int) -> P.Frame:
        """Validate and schedule (:mod:`rtrkit.pack.sim_ops`); returns the ACK (the
        operation started) or a NAK (nothing started)."""
        now = time.monotonic()
        o = _Op(op, f.verb, f.as_dict, now, now, [])
        planned = plan_operation(self, f, o)
        if isinstance(planned, P.Frame):
            return planned
        pack_dt = planned
        dur_us = P.s_to_us(pack_dt)
        if not 0 <= dur_us <= P.MAX_OP_US:  # longer than a reply can announce
            return P.nak(f.seq, "ARGS", field="dur_us", why="range", valid=P.OP_US.valid)
        reply = P.ack(f.seq, f.verb, op=op, dur_us=dur_us)
        if not self._fits(reply):
            return self._internal(f.seq, f"{f.verb} reply {reply.text()!r} does not fit")
        strike_midway(self, o, pack_dt)
        o.phases = [(now + self._wall(t), fn) for t, fn in o.phases]
        o.end_wall = now + self._wall(pack_dt)
        if self.state_path is not None and o.phases and o.phases[-1][0] >= o.end_wall - 1e-9:
            # the state file's fsync (~15 ms on a VM's disk; a pack's FRAM takes µs) must
            # not make DONE late: the last phase runs NV_LEAD_S early, its op_done is saved
            # then, and DONE goes out at the announced end (_run_phases)
            lead = min(NV_LEAD_S, 0.5 * (o.end_wall - now))
            prev = o.phases[-2][0] if len(o.phases) > 1 else now
            o.phases[-1] = (max(prev, o.end_wall - lead), o.phases[-1][1])
        o.pack_time_s = pack_dt
        self.current = o
        self.op_run = op if op > 0 else self.op_run
        self.state = "busy"
        self._log(o, "start")
        return reply

    def _ahead(self, change: Callable[[World], object]) -> Future[World]:
        """Work out an operation's effect on a copy of the world while the operation's time
        runs (the statics kernel releases the GIL), so the solve never delays its DONE; the
        copy replaces the world when the operation reaches that point, and is dropped if the
        operation is interrupted first."""

        def work() -> World:
            w = self.world.copy()
            change(w)
            return w

        return self._pool.submit(work)

    _true_rail = 0  # where the carriage physically is (0-based), even when the pack lost it
    _switch_closed: int | None = None

    def _run_phases(self) -> None:
        o = self.current
        now = time.monotonic()
        while o is not None and o.phases and o.phases[0][0] <= now:
            _, fn = o.phases.pop(0)
            try:
                fn()
            except Exception as exc:
                self.errors += 1
                self.world.notes.append(f"internal error in {o.verb} {o.op}: {exc!r}")
                self._op_fault("INTERNAL")
                return
            if self.current is not o:
                self._persist()  # a fault or a power loss ended it
                return
        if o is not None and not o.phases and self.current is o:
            if self._committed is not o:
                self._op_commit(o)
            if now >= o.end_wall:
                self._op_done(o)

    _committed: _Op | None = None  # the running operation whose op_done is saved already

    def _op_commit(self, o: _Op) -> None:
        """The operation's effects are all in: op_done reaches the state file (before DONE
        reaches the host; a pack killed now powers up with the operation done)."""
        if o.op > 0:
            self.op_done = o.op
            self.op_run = 0
        self.completed += 1
        self._committed = o
        self._persist()
        self._log(o, "done")

    def _op_done(self, o: _Op) -> None:
        if self._committed is not o:
            self._op_commit(o)
        self._committed = None
        self.current = None
        self.state = "idle"
        m = self.world.motor_m
        self._event(
            "DONE",
            op=o.op,
            of=o.verb,
            dur_us=P.s_to_us(o.pack_time_s),
            **o.done_fields,
            rail=0 if self.rail is None else self.rail + 1,
            locks="".join(self.locks),
            t1_nm=P.m_to_nm(m[0]),
            t2_nm=P.m_to_nm(m[1]),
            t3_nm=P.m_to_nm(m[2]),
            t4_nm=P.m_to_nm(m[3]),
        )

    def _op_fault(self, code: str, **fields: object) -> None:
        o = self.current
        if o is None:
            return
        self._interrupt(o)
        if o.verb == "WIND" and code in ("NOSWITCH", "TIMEOUT"):
            # a switch that did not close: a dead switch, a stalled winding motor and a
            # carriage short of its pulley look the same to a pack (docs/protocol.md's FAULT
            # codes), so the rail is unknown until HOME, as on the reference firmware
            self.rail = None
        self.current = None
        self.state = "fault"
        self.fault, self.fault_op = code, o.op
        self._persist()
        self._log(o, "fault", code=code)
        self._event("FAULT", op=o.op, code=code, **fields)

    def _interrupt(self, o: _Op) -> None:
        """What an operation stopped half-way leaves uncertain."""
        if o.motor == "rail":
            self.rail = None
            frac = 0.5
            tgt = (
                self.robot.actuation.rail.home_pulley - 1
                if o.verb == "HOME"
                else int(o.fields["p"]) - 1
            )
            self._true_rail = round(self._true_rail + frac * (tgt - self._true_rail))
        elif o.motor == "winding" and o.joint is not None and o.verb == "WIND":
            if self._switch_closed is None:
                self.locks[o.joint] = "?"
        elif o.motor == "bending":
            if o.cut_frac is not None:  # a scheduled fault: where it was scheduled
                frac = o.cut_frac
            else:
                now = time.monotonic()
                span = max(o.end_wall - o.start_wall, 1e-9)
                frac = min(1.0, max(0.0, (now - o.start_wall) / span))
            mid = o.from_m + frac * (o.to_m - o.from_m)
            self.world.bend(mid, commit=False)

    def _abort(self, code: str) -> None:
        o = self.current
        if o is not None and self._committed is o:  # done already, its DONE not yet sent
            self._op_done(o)
            return
        if o is None:
            return
        self._interrupt(o)
        self.current = None
        self.fault, self.fault_op = code, o.op
        self._log(o, "fault", code=code)
        self._event("FAULT", op=o.op, code=code)

    def _power_loss(self) -> None:
        o = self.current
        if o is not None:
            self._interrupt(o)
            self._log(o, "power-loss")
            self.fault, self.fault_op = "POWER", o.op
        self.current = None
        self.state = "fault"
        self.session = False
        self.window.clear()
        self.last_seq = -1
        self.rail = None
        self._rx.clear()
        self._deaf_until = time.monotonic() + BOOT_S
        self._boot_at = self._deaf_until

    _boot_at = 0.0

    def _go_silent(self) -> None:
        self._silent = True

    def _kill_self(self) -> None:
        """The ``kill`` fault: a real power cut of this process (SIGKILL: no handler, no
        flush, no state written after what was saved already)."""
        if self.current is not None:
            self._log(self.current, "power-cut")  # the op log is the bench's, not the pack's
        os.kill(os.getpid(), signal.SIGKILL)

    def status_fields(self) -> dict[str, object]:
        m = self.world.motor_m
        o = self.current
        if o is not None and o.motor == "bending":
            span = max(o.end_wall - o.start_wall, 1e-9)
            frac = min(1.0, max(0.0, (time.monotonic() - o.start_wall) / span))
            m = o.from_m + frac * (o.to_m - o.from_m)
        sw = ["0"] * self.n_pulleys
        if self._switch_closed is not None:
            sw[self._switch_closed] = "1"
        return {
            "state": self.state,
            "job": self.job or "-",
            "op_done": self.op_done,
            "op_run": self.op_run,
            "rail": 0 if self.rail is None else self.rail + 1,
            "t1_nm": P.m_to_nm(m[0]),
            "t2_nm": P.m_to_nm(m[1]),
            "t3_nm": P.m_to_nm(m[2]),
            "t4_nm": P.m_to_nm(m[3]),
            "sw": "".join(sw),
            "locks": "".join(self.locks),
            "fault": self.fault,
            "fault_op": self.fault_op,
            "clock_us": P.s_to_us(self.pack_time_s()) % P.CLOCK_WRAP_US,
        }

    def _log(self, o: _Op, what: str, **extra: object) -> None:
        rec = {
            "op": o.op,
            "verb": o.verb,
            "fields": o.fields,
            "event": what,
            "pack_time_s": self.pack_time_s(),
            **extra,
        }
        self.op_log.append(rec)
        if self.op_log_path is not None:
            with self.op_log_path.open("a", encoding="utf-8") as fh:
                fh.write(json.dumps(rec) + "\n")

    # ---- non-volatile memory ----------------------------------------------------------------

    def nv_state(self) -> dict[str, Any]:
        """What the state file holds: the non-volatile memory, the running operation (if
        any) and the simulated robot (JSON-able)."""
        o = self.current
        w = self.world
        step_before = getattr(w, "_step_before", None)
        return {
            "format": 1,
            "robot": self.robot.name,
            "joints": self.robot.n_joints,
            "pulleys": self.n_pulleys,
            "job": self.job,
            "op_done": self.op_done,
            "op_run": self.op_run,
            "locks": "".join(self.locks),
            "fault": self.fault,
            "fault_op": self.fault_op,
            "running": None
            if o is None or o is self._committed
            else {"op": o.op, "verb": o.verb, "joint": o.joint, "motor": o.motor},
            "world": {
                "theta_rad": [float(v) for v in w.theta_rad],
                "locked": [bool(v) for v in w.locked],
                "motor_m": [float(v) for v in w.motor_m],
                "twin": w.twin.to_dict(),
                "step_before": None if step_before is None else step_before.to_dict(),
                "true_rail": int(self._true_rail),
                "switch_closed": self._switch_closed,
            },
        }

    def _persist(self) -> None:
        """Write the state file if it changed: temporary file, fsync, rename, fsync of the
        folder (a kill at any instant leaves the old or the new file, never a torn one)."""
        if self.state_path is None:
            return
        text = json.dumps(self.nv_state(), sort_keys=True)
        if text == self._nv_written:
            return
        path = self.state_path
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
        fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
        try:
            os.write(fd, text.encode("utf-8"))
            os.fsync(fd)
        finally:
            os.close(fd)
        os.replace(tmp, path)
        try:
            dfd = os.open(path.parent, os.O_RDONLY)
        except OSError:
            dfd = -1
        if dfd >= 0:
            try:
                os.fsync(dfd)
            except OSError:
                pass
            finally:
                os.close(dfd)
        self._nv_written = text

    def _load_state(self) -> None:
        """Power up from the state file: the non-volatile memory and the robot as they were;
        an operation that was running is lost (``fault POWER``)."""
        import numpy as np

        path = self.state_path
        assert path is not None
        try:
            d = json.loads(path.read_text(encoding="utf-8"))
            if d.get("format") != 1:
                raise ValueError(f"format {d.get('format')!r}, this rtrkit reads format 1")
            if (d["joints"], d["pulleys"]) != (self.robot.n_joints, self.n_pulleys):
                raise PackError(
                    f"--state {path}: the state of a pack for {d.get('robot')} ({d['joints']} "
                    f"joints, {d['pulleys']} pulleys), not {self.robot.name} "
                    f"({self.robot.n_joints} joints, {self.n_pulleys} pulleys); give another "
                    "file (or --fresh to power up a new pack on it)"
                )
            locks = list(str(d["locks"]))
            if len(locks) != self.robot.n_joints or not set(locks) <= set("LF?"):
                raise ValueError(f"locks {d['locks']!r}")
            wd = d["world"]
            w = self.world
            w.theta_rad = np.asarray(wd["theta_rad"], dtype=float)
            w.locked = np.asarray(wd["locked"], dtype=bool)
            w.motor_m = np.asarray(wd["motor_m"], dtype=float)
            if w.theta_rad.shape != (self.robot.n_joints,) or w.motor_m.shape != (4,):
                raise ValueError("world arrays of the wrong size")
            w.twin = RobotState.from_dict(self.robot, wd["twin"])
            w._step_before = (
                None
                if wd.get("step_before") is None
                else RobotState.from_dict(self.robot, wd["step_before"])
            )
            self._true_rail = int(wd["true_rail"])
            sc = wd.get("switch_closed")
            self._switch_closed = None if sc is None else int(sc)
            self.job = d["job"]
            self.op_done, self.op_run = int(d["op_done"]), int(d["op_run"])
            self.fault, self.fault_op = str(d["fault"]), int(d["fault_op"])
            running = d.get("running")
        except PackError:
            raise
        except (OSError, ValueError, KeyError, TypeError) as exc:
            raise PackError(
                f"--state {path}: not a simulated pack's state file ({exc}); give another "
                "file (or --fresh to power up a new pack on it)"
            ) from None
        if running is not None:  # the power went while it ran: as _power_loss leaves it
            if running.get("verb") == "WIND" and running.get("joint") is not None:
                if self._switch_closed is None:
                    locks[int(running["joint"])] = "?"
            self.fault, self.fault_op = "POWER", int(running.get("op", 0))
        self.locks = locks
        self.state = "fault" if self.fault != "NONE" else "idle"
        self.rail = None
        self.restored = True

    # ---- boot ------------------------------------------------------------------------------

    def _tick_boot(self) -> None:
        if self._boot_at and time.monotonic() >= self._boot_at:
            self._boot_at = 0.0
            self._event("RESET", cause="POWER", fault_op=self.fault_op)


def pulley_for(robot: Robot, joint: int, action: str) -> int:
    """1-based pulley of joint ``joint`` (1-based) for ``action`` (lock/unlock)."""
    return pulley_index(robot, joint - 1, action) + 1
