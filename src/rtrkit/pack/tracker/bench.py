"""A simulated bench: the simulated pack's robot, loaded by hand, tracked over OpenIGTLink.

:class:`SimulatedBench` stands where a lab's robot and tracker stand. It reads the
simulated pack's ground truth (:class:`rtrkit.pack.sim.PackSimulator`'s world: which
joints are locked and their angles, what SIMSTATE reports) and the loads a person hung
(:meth:`SimulatedBench.hang`: tendon tensions, a payload over a pulley), solves the robot's
equilibrium with the statics at the *true* parameters (the ``robot`` given: its μ and
k_free, which the calibration does not know), moves the posture towards it with a first
order lag (``tau_s``: the tracker sees it settle), places the layout's markers and tools by
the kinematics, puts them into the tracker's frame (``T_tracker_base``), adds Gaussian noise
(``noise_mm`` 3-D RMS per position) and streams every frame at ``rate_hz`` through a real
OpenIGTLink server on loopback (:class:`~rtrkit.pack.tracker.igtl.IgtlStreamer`).

With ``snap_motion`` the bench plays a snap's dynamics: when the pack's world unlocks
joints, ``snap_motion(theta_rad, unlocked, tension_n)`` (the posture then, the 0-based
joints unlocked, the hung tensions) gives ``(time_s (K,), theta_rad (K, n))`` from the
unlock, which the bench plays from the frame it sees the unlock (interpolated), then goes
on with the lag from the series' last posture. The pack layer simulates no dynamics: a
caller above it (a test, with MuJoCo's :func:`rtrkit.sim.snaps.simulate_snap`) gives them.

Bad streams, for the tests and for rehearsing a capture (:class:`BenchFaults`): markers
swapped, a name never sent (a link missing from the tracker's set-up), a dropout of a name
over frames, the stream stopping, a timestamp going back, the stream's units (mm by
default; ``m``).
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rtrkit.model import statics
from rtrkit.model.errors import ConvergenceError
from rtrkit.model.kinematics import link_frames
from rtrkit.model.loads import Payload
from rtrkit.model.robot import TENDON_NAMES, Robot
from rtrkit.pack.tracker.igtl import IgtlStreamer
from rtrkit.pack.tracker.layout import TrackerLayout, tool_points

FloatArray = NDArray[np.float64]
#: (posture (n,) rad, unlocked joints 0-based, tensions (4,) N) -> (time_s (K,), theta_rad (K, n))
SnapMotion = Callable[[FloatArray, tuple[int, ...], FloatArray], tuple[Any, Any]]

__all__ = ["BenchFaults", "SimulatedBench"]


@dataclass
class BenchFaults:
    """What goes wrong in the stream. Frame numbers count the frames streamed to a
    connected client (0-based); ``after_loads`` = n: count from the n-th :meth:`hang` call."""

    swap: tuple[str, str] | None = None  # two names' positions exchanged
    never_send: tuple[str, ...] = ()  # names the stream never carries
    drop: tuple[str, int, int] | None = None  # (name, first frame, frames) missing
    stop_at: int | None = None  # no frame from this one on
    back_at: int | None = None  # this frame's timestamp 0.5 s before the previous one
    after_loads: int = 0  # the frame numbers above count from this hang() call on


@dataclass
class _State:
    key: Any = None
    target: FloatArray | None = None
    theta: FloatArray | None = None


class SimulatedBench:
    def __init__(
        self,
        robot: Robot,
        pack: Any,
        layout: TrackerLayout,
        *,
        T_tracker_base: FloatArray | None = None,
        noise_mm: float = 0.25,
        rate_hz: float = 100.0,
        tau_s: float = 0.03,
        seed: int = 1,
        units: str = "mm",
        port: int = 0,
        faults: BenchFaults | None = None,
        snap_motion: SnapMotion | None = None,
    ):
        self.robot = robot
        self.pack = pack
        self.layout = layout
        self.T_tracker_base = np.eye(4) if T_tracker_base is None else np.asarray(T_tracker_base)
        self.sigma_m = noise_mm * 1e-3 / np.sqrt(3.0)
        self.rate_hz = rate_hz
        self.tau_s = tau_s
        self.rng = np.random.default_rng(seed)
        self.faults = faults or BenchFaults()
        self.streamer = IgtlStreamer(port, units=units)
        self.port = self.streamer.port
        self.tension_n = np.zeros(4)
        self.payload: Payload | None = None
        self.loads = 0
        self._count_from: int | None = 0 if self.faults.after_loads == 0 else None
        self._state = _State()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._lock = threading.Lock()
        self.frames_sent = 0
        self.notes: list[str] = []
        self.truth_deg: dict[str, list[float]] = {}
        self.snap_motion = snap_motion
        self._locked_before: FloatArray | None = None
        self._play: tuple[float, FloatArray, FloatArray] | None = None
        #: (time.time() when the bench saw each unlock, the joints): the streamed clock
        self.unlocks_seen: list[tuple[float, tuple[int, ...]]] = []

    @property
    def url(self) -> str:
        return f"igtl://127.0.0.1:{self.port}"

    # ---- the person at the bench -----------------------------------------------------------

    def hang(
        self, tension_n: dict[str, float] | None = None, payload: Payload | None = None
    ) -> None:
        """The person hangs these loads (and takes off any others)."""
        with self._lock:
            self.tension_n = np.array([(tension_n or {}).get(t, 0.0) for t in TENDON_NAMES])
            self.payload = payload
            self.loads += 1
            if self._count_from is None and self.loads >= self.faults.after_loads:
                self._count_from = self.frames_sent

    def equilibrium_deg(self) -> list[float]:
        """The posture the bench is settling to (degrees)."""
        with self._lock:
            t = self._state.target
        return [] if t is None else [float(v) for v in np.degrees(t)]

    # ---- lifetime ----------------------------------------------------------------------------

    def start(self) -> SimulatedBench:
        self._thread = threading.Thread(target=self._loop, name="rtr-bench", daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5.0)
        self.streamer.close()

    def __enter__(self) -> SimulatedBench:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    # ---- the world -----------------------------------------------------------------------------

    def _target(self) -> FloatArray:
        world = self.pack.world
        locked = np.array(world.locked, dtype=bool)
        theta_lock = np.array(world.theta_rad, dtype=float)
        with self._lock:
            tension, payload = self.tension_n.copy(), self.payload
        key = (locked.tobytes(), theta_lock.tobytes(), tension.tobytes(), payload)
        st = self._state
        if key != st.key or st.target is None:
            try:
                res = statics.solve(
                    self.robot, locked, theta_lock, tension_n=tension, payload=payload, tol=1e-14
                )
                target = np.asarray(res.theta_rad, dtype=float)
            except ConvergenceError as exc:  # pragma: no cover - the paper's loads converge
                self.notes.append(str(exc))
                target = np.asarray(exc.best.theta_rad, dtype=float)
            with self._lock:
                st.key, st.target = key, target
        assert st.target is not None
        return st.target

    def _loop(self) -> None:
        dt = 1.0 / self.rate_hz
        next_t = time.monotonic()
        last_ts = 0.0
        last_now: float | None = None
        while not self._stop.is_set():
            target = self._target()
            st = self._state
            now = time.monotonic()
            # the lag runs on the clock, not on the frame count: a bench thread the machine
            # starves sends fewer frames, not a slower robot (whose settling the capture
            # would then take for rest)
            elapsed = dt if last_now is None else max(0.0, now - last_now)
            last_now = now
            if self.snap_motion is not None and st.theta is not None:
                locked = np.array(self.pack.world.locked, dtype=bool)
                prev = self._locked_before
                self._locked_before = locked
                if prev is not None and bool(np.any(prev & ~locked)):
                    unlocked = tuple(int(j) for j in np.flatnonzero(prev & ~locked))
                    with self._lock:
                        tension = self.tension_n.copy()
                    t_s, th = self.snap_motion(st.theta.copy(), unlocked, tension)
                    self._play = (now, np.asarray(t_s, dtype=float), np.asarray(th, dtype=float))
                    self.unlocks_seen.append((time.time(), unlocked))
            if self._play is not None:
                start, t_s, th = self._play
                rel = now - start
                st.theta = np.array([np.interp(rel, t_s, th[:, j]) for j in range(th.shape[1])])
                if rel >= t_s[-1]:
                    self._play = None  # then the lag, from the series' last posture
            elif st.theta is None:
                st.theta = target.copy()
            else:
                st.theta = target + (st.theta - target) * np.exp(-elapsed / self.tau_s)
            self._send(st.theta, last_ts)
            last_ts = time.time()
            next_t += dt
            time.sleep(max(0.0, next_t - time.monotonic()))

    def _send(self, theta: FloatArray, last_ts: float) -> None:
        f = self.faults
        if not self.streamer.connected:
            return
        i = self.frames_sent
        rel = None if self._count_from is None else i - self._count_from
        self.frames_sent += 1
        if rel is not None and f.stop_at is not None and rel >= f.stop_at:
            return
        frames = link_frames(self.robot, theta)
        t_tb = self.T_tracker_base
        noise = self.sigma_m
        points: dict[str, FloatArray] = {}
        for name, p in self.layout.points.items():
            x_link = np.append(np.asarray(p.offset_m, dtype=float), 1.0)
            x = (t_tb @ frames[p.link] @ x_link)[:3]
            points[name] = x + (self.rng.normal(0.0, noise, 3) if noise > 0 else 0.0)
        tools: dict[str, FloatArray] = {}
        for name, tl in self.layout.tools.items():
            t = t_tb @ frames[tl.link] @ np.asarray(tl.link_from_tool, dtype=float)
            if noise > 0:  # the noise of the tool's points, refitted: perturb its three points
                pts = tool_points(t) + self.rng.normal(0.0, noise, (3, 3))
                t = _frame_from_points(pts)
            tools[name] = t
        if f.swap is not None:
            a, b = f.swap
            for d in (points, tools):
                if a in d and b in d:
                    d[a], d[b] = d[b], d[a]
        for name in f.never_send:
            points.pop(name, None)
            tools.pop(name, None)
        if rel is not None and f.drop is not None:
            name, first, count = f.drop
            if first <= rel < first + count:
                points.pop(name, None)
                tools.pop(name, None)
        ts = time.time()
        if rel is not None and f.back_at is not None and rel == f.back_at:
            ts = last_ts - 0.5
        self.streamer.send(ts, points, tools)


def _frame_from_points(pts: FloatArray) -> FloatArray:
    """The rigid frame whose tool points (:func:`tool_points`) best fit ``pts`` (3, 3)."""
    from rtrkit.pack.tracker.layout import TOOL_POINTS

    a, b = TOOL_POINTS, pts
    ac, bc = a.mean(axis=0), b.mean(axis=0)
    h = (a - ac).T @ (b - bc)
    u, _, vt = np.linalg.svd(h)
    d = np.sign(np.linalg.det(vt.T @ u.T)) or 1.0
    r = vt.T @ np.diag([1.0, 1.0, d]) @ u.T
    t = np.eye(4)
    t[:3, :3] = r
    t[:3, 3] = bc - r @ ac
    return t
