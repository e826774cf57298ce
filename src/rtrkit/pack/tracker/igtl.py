"""OpenIGTLink tracker source (and the streaming side the simulated bench uses).

Read with ``pyigtl``'s client. ``TRANSFORM`` messages are tools: the device name is the
tool's name, the matrix its pose ``T_tracker_tool`` (translation in the stream's units).
``POINT`` and ``POSITION`` messages carry stray markers: each point's name (``names``) is
the marker's, its position in the stream's units (an unnamed point is called
``DEVICE:i``). Messages with the same timestamp make one frame; a frame is complete when
a message with another timestamp arrives (or when the stream has been quiet for
``settle_s``). pyigtl's client keeps only the latest message per device; this source keeps
every message, in arrival order, so that no frame is lost between two reads. A timestamp
earlier than the previous frame's is reported (:attr:`IgtlSource.out_of_order`), not
dropped: the caller decides (``rtr capture`` stops).

:class:`IgtlStreamer` is the server side: ``send(frame)`` puts one frame on the wire as
one ``POINT`` message (every stray marker) and one ``TRANSFORM`` per tool, in mm or m.
"""

from __future__ import annotations

import threading
import time
from collections import deque
from typing import Any

import numpy as np

from rtrkit.pack.tracker import TrackerError, TrackerFrame, units_factor

__all__ = ["IgtlSource", "IgtlStreamer"]


class _AllMessages(dict):  # type: ignore[type-arg]
    """Stands in for pyigtl's latest-message-per-device dict: keeps every message."""

    def __init__(self) -> None:
        super().__init__()
        self.queue: deque[Any] = deque()

    def __setitem__(self, key: Any, value: Any) -> None:
        self.queue.append(value)


class IgtlSource:
    """Frames from an OpenIGTLink server at ``host:port`` (``units``: what it sends)."""

    #: a frame is known complete when the next one's first message arrives (its messages
    #: share a time stamp), so it is delivered about one frame period after it was sent
    delivery_lag_frames = 1

    def __init__(
        self,
        host: str,
        port: int,
        *,
        units: str = "mm",
        connect_timeout_s: float = 5.0,
        settle_s: float = 0.05,
    ):
        try:
            import pyigtl
        except ImportError:  # pragma: no cover - part of the tracker extra
            raise TrackerError(
                "pyigtl is not installed: pip install 'rtrkit[tracker]' to read OpenIGTLink"
            ) from None
        self.units = units
        self._scale = units_factor(units)
        self.host, self.port = host, port
        self.settle_s = settle_s
        self._client = pyigtl.OpenIGTLinkClient(host=host, port=port, start_now=False)
        self._inbox = _AllMessages()
        self._client.incoming_messages = self._inbox
        self._client.start()
        t_end = time.monotonic() + connect_timeout_s
        while not self._client.is_connected():
            if time.monotonic() > t_end:
                self.close()
                raise TrackerError(
                    f"--tracker igtl://{host}:{port}: no OpenIGTLink server answered in "
                    f"{connect_timeout_s:g} s (is the tracker's server, e.g. PLUS, running?)"
                )
            time.sleep(0.01)
        self._pending: list[Any] = []
        self._pending_ts: float | None = None
        self._last_rx = time.monotonic()
        self._index = 0
        self.last_timestamp_s: float | None = None
        self.out_of_order: tuple[float, float] | None = None  # (previous, this) timestamp
        self.messages = 0
        self.types: set[str] = set()

    def describe(self) -> str:
        return f"OpenIGTLink igtl://{self.host}:{self.port} (units {self.units}, converted to m)"

    def _take(self) -> Any | None:
        with self._client.lock_incoming_messages:
            return self._inbox.queue.popleft() if self._inbox.queue else None

    def read(self, timeout_s: float) -> TrackerFrame | None:
        t_end = time.monotonic() + timeout_s
        while True:
            msg = self._take()
            if msg is None:
                now = time.monotonic()
                if self._pending and now - self._last_rx > self.settle_s:
                    return self._flush()
                if now >= t_end:
                    return None
                time.sleep(0.002)
                continue
            self._last_rx = time.monotonic()
            self.messages += 1
            kind = getattr(msg, "_message_type", "")
            if kind not in ("TRANSFORM", "POINT", "POSITION"):
                continue  # STRING, STATUS, IMAGE...: not tracking data
            self.types.add(kind)
            ts = float(msg.timestamp)
            if self._pending and ts != self._pending_ts:
                out = self._flush()
                self._pending, self._pending_ts = [msg], ts
                return out
            self._pending.append(msg)
            self._pending_ts = ts

    def _flush(self) -> TrackerFrame:
        msgs, ts = self._pending, float(self._pending_ts or 0.0)
        self._pending, self._pending_ts = [], None
        points: dict[str, np.ndarray] = {}
        tools: dict[str, np.ndarray] = {}
        quality: dict[str, float] = {}
        s = self._scale
        for m in msgs:
            kind = m._message_type
            if kind == "TRANSFORM":
                t = np.array(m.matrix, dtype=float).reshape(4, 4)
                t[:3, 3] *= s
                tools[m.device_name] = t
                quality[m.device_name] = 0.0
            else:
                pos = np.array(m.positions, dtype=float).reshape(-1, 3) * s
                names = m.names
                if names is None or isinstance(names, str):
                    names = [names] if isinstance(names, str) else []
                for i, p in enumerate(pos):
                    name = str(names[i]) if i < len(names) and names[i] else f"{m.device_name}:{i}"
                    points[name] = p
                    quality[name] = 0.0
        if self.last_timestamp_s is not None and ts < self.last_timestamp_s:
            self.out_of_order = (self.last_timestamp_s, ts)
        self.last_timestamp_s = ts if self.out_of_order is None else self.last_timestamp_s
        frame = TrackerFrame(ts, self._index, points, tools, quality)
        self._index += 1
        return frame

    def close(self) -> None:
        client = getattr(self, "_client", None)
        if client is not None:
            client.communication_thread_stop_requested = True
            t_end = time.monotonic() + 1.0
            while not client.communication_thread_stopped and time.monotonic() < t_end:
                time.sleep(0.01)
            self._client = None

    def __enter__(self) -> IgtlSource:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class IgtlStreamer:
    """An OpenIGTLink server on ``127.0.0.1:port`` (0: a free port; see :attr:`port`)
    that sends tracker frames in ``units``. Create it in the main thread (pyigtl installs
    signal handlers)."""

    def __init__(self, port: int = 0, *, units: str = "mm"):
        import pyigtl

        self.units = units
        self._per_m = 1.0 / units_factor(units)
        self._server = pyigtl.OpenIGTLinkServer(port=port, local_server=True)
        self._server.RequestHandlerClass = _quiet_handler()
        self.port = int(self._server.server_address[1])
        self._lock = threading.Lock()
        self.sent = 0

    @property
    def connected(self) -> bool:
        return bool(self._server.is_connected())

    def send(
        self,
        timestamp_s: float,
        points_m: dict[str, np.ndarray],
        tools_m: dict[str, np.ndarray] | None = None,
        device: str = "Markers",
    ) -> None:
        import pyigtl

        k = self._per_m
        with self._lock:
            if points_m:
                names = list(points_m)
                pos = np.array([points_m[n] for n in names], dtype=float) * k
                self._server.send_message(
                    pyigtl.PointMessage(
                        positions=pos, names=names, timestamp=timestamp_s, device_name=device
                    ),
                    wait=False,
                )
            for name, t in (tools_m or {}).items():
                m = np.array(t, dtype=float).copy()
                m[:3, 3] *= k
                self._server.send_message(
                    pyigtl.TransformMessage(matrix=m, timestamp=timestamp_s, device_name=name),
                    wait=False,
                )
            self.sent += 1

    def close(self) -> None:
        import signal

        try:
            self._server._close_server()
        except Exception:
            pass
        # pyigtl's server installs SIGTERM/SIGINT handlers and never puts the old ones back
        for sig, handler in getattr(self._server, "_previous_signal_handlers", {}).items():
            try:
                signal.signal(sig, handler)
            except (ValueError, TypeError):  # not the main thread, or no previous handler
                pass


def _quiet_handler() -> type:
    """pyigtl's request handler without its tracebacks: a client that disconnects ends
    the connection quietly (the next client is served as before)."""
    from pyigtl.comm import TCPRequestHandler

    class QuietHandler(TCPRequestHandler):  # type: ignore[misc]
        def handle(self) -> None:
            srv = self.server
            srv._connected = True
            self.request.settimeout(0.01)
            try:
                while not srv.communication_thread_stop_requested:
                    while srv._receive_message_from_socket(self.request):
                        if srv.communication_thread_stop_requested:
                            break
                    while srv._send_queued_message_from_socket(self.request):
                        pass
            except OSError:
                pass
            finally:
                srv._connected = False
                with srv.lock_outgoing_messages:
                    srv.outgoing_messages.clear()

    return QuietHandler
