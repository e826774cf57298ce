"""Test helpers for the pack protocol: raw frames (any content, a correct CRC, no length
check), an in-process bench around the simulated pack's frame handler, the state a
malformed frame must leave alone.

The bench drives :class:`rtrkit.pack.sim.PackSimulator` through its real input path
(``_receive``: line splitting, CR LF, over-long lines, the frame handler) without a pty:
the simulator is not started, its output is captured instead of written to a pty. The
operations' phases run only when :meth:`Bench.run_phases` is called.
"""

from __future__ import annotations

import binascii
from functools import lru_cache
from typing import Any

from rtrkit.model.robot import Robot, load_robot
from rtrkit.pack import protocol as P
from rtrkit.pack.sim import PackSimulator

JOB = "fuzzjob"


@lru_cache(maxsize=1)
def robot() -> Robot:
    return load_robot("planar-6")  # 6 joints, 12 pulleys, paired layout, home pulley 1


def raw_frame(head: str, verb: str, *tokens: str, end: bytes = b"\n") -> bytes:
    """``head verb tokens...*CRC`` + ``end``; the CRC by Python's ``binascii.crc_hqx`` (an
    implementation independent of the one under test), no grammar or length check."""
    body = " ".join([head, verb, *tokens]).encode("ascii")
    return body + b"*" + f"{binascii.crc_hqx(body, 0xFFFF):04X}".encode() + end


def frame(seq: int, verb: str, *words: str, **fields: object) -> bytes:
    return raw_frame(str(seq), verb, *words, *(f"{k}={v}" for k, v in fields.items()))


class Bench:
    """A simulated pack (planar-6) whose output is captured. ``setup_seq``: open a session
    with HELLO at that number, then JOB (``JOB``) and HOME op=1 (which completes at once:
    the carriage starts at the home pulley), leaving the pack idle with op_done = 1 and
    the next number ``setup_seq + 3`` (wrapping 65535 -> 1)."""

    def __init__(self, setup_seq: int | None = 100, speed: float = 50.0):
        self.sim = PackSimulator(robot(), speed=speed)
        self.wire = bytearray()
        self.sim._write = self.wire.extend  # type: ignore[method-assign]
        self.next_seq = 1
        self.setup_replies: dict[int, bytes] = {}  # number -> the reply the pack stored
        if setup_seq is not None:
            s = setup_seq
            for verb, fields, want in (
                ("HELLO", {"ver": 1, "joints": 6, "pulleys": 12}, "ACK HELLO"),
                ("JOB", {"id": JOB}, "ACK JOB"),
                ("HOME", {"op": 1}, "ACK HOME op=1 dur_us=0"),
            ):
                (r,) = self.say(s, verb, **fields)
                assert r.startswith(f"{s} {want}".encode()), r
                self.setup_replies[s] = r
                s = s % P.MAX_SEQ + 1
            self.run_phases()
            assert self.sim.op_done == 1 and self.sim.state == "idle"
            self.next_seq = s
            self.wire.clear()

    def close(self) -> None:
        self.sim._pool.shutdown(wait=True)

    def __enter__(self) -> Bench:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def run_phases(self) -> None:
        with self.sim._lock:
            self.sim._run_phases()

    def send(self, data: bytes) -> list[bytes]:
        """Feed bytes to the pack; every line it wrote in answer (events included)."""
        start = len(self.wire)
        self.sim._receive(data)
        out = bytes(self.wire[start:])
        assert out == b"" or out.endswith(b"\n"), out
        return [line + b"\n" for line in out.split(b"\n")[:-1]]

    def say(self, seq: int, verb: str, *words: str, **fields: object) -> list[bytes]:
        return self.send(frame(seq, verb, *words, **fields))


def replies(lines: list[bytes]) -> list[bytes]:
    return [line for line in lines if not line.startswith(b"!")]


def state_of(sim: PackSimulator) -> dict[str, Any]:
    """Everything a command may change, but the link (session, window, numbers)."""
    return {
        "job": sim.job,
        "op_done": sim.op_done,
        "op_run": sim.op_run,
        "state": sim.state,
        "running": sim.current is not None,
        "rail": sim.rail,
        "true_rail": sim._true_rail,
        "locks": list(sim.locks),
        "fault": (sim.fault, sim.fault_op),
        "motor_nm": [P.m_to_nm(v) for v in sim.world.motor_m],
        "theta_udeg": [round(v * 1e6) for v in sim.world.theta_deg],
        "op_log": len(sim.op_log),
        "events": sim.event_seq,
        "errors": sim.errors,
    }


def status_expected_after_setup() -> dict[str, str]:
    """STATUS of a bench after its set-up, worked out by hand from planar-6 (6 joints, 12
    pulleys, home pulley 1, powered up straight with every joint locked): idle, the job,
    op 1 (HOME) done, the carriage at pulley 1, the bending motors at 0, no switch closed."""
    return {
        "state": "idle",
        "job": JOB,
        "op_done": "1",
        "op_run": "0",
        "rail": "1",
        "t1_nm": "0",
        "t2_nm": "0",
        "t3_nm": "0",
        "t4_nm": "0",
        "sw": "0" * 12,
        "locks": "L" * 6,
        "fault": "NONE",
        "fault_op": "0",
    }
