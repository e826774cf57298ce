"""The browser viewer: robots, scenarios, plans and workspaces in 3D, served by viser.

:class:`Viewer` owns one ``viser.ViserServer`` (the browser connects to it over a
websocket; every connected page sees the same scene) and draws a
:class:`rtrkit.viz.viewer.target.ViewTarget` with the scene values of
:mod:`rtrkit.viz.viewer.scene`: links as capsules, joints coloured by lock state, the four
tendons through their holes, base and tip frames, obstacles, and for plans the swept tip
path. The scene is built once; a new state only moves the link frames, recolours the
joints and replaces the four tendon polylines (a few dozen small messages).

The parts, one module each: the scene nodes (:mod:`~rtrkit.viz.viewer.draw`), the
controls of a robot or scenario that re-solve the statics on every change
(:mod:`~rtrkit.viz.viewer.statics`), the timeline of a plan
(:mod:`~rtrkit.viz.viewer.plan`), the workspace layer
(:mod:`~rtrkit.viz.viewer.workspace`); :class:`Viewer` puts them together and owns the
server's lifecycle and the status file.

``show(target)`` starts a viewer and returns it without blocking; ``Viewer.update(state)``
redraws another state (a :class:`RobotState`, a :class:`StaticsResult`, or joint angles),
``close()`` stops the server. docs/viewer.md has the details.
"""

from __future__ import annotations

import contextlib
import ipaddress
import json
import logging
import os
import socket
import threading
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from rtrkit.model.errors import CommandError
from rtrkit.model.robot import Robot
from rtrkit.viz.viewer.plan import PlanControls
from rtrkit.viz.viewer.routed import RoutedControls
from rtrkit.viz.viewer.scene import RobotModel, Scene, build_scene
from rtrkit.viz.viewer.scene_routed import routed_scene
from rtrkit.viz.viewer.statics import StaticsControls
from rtrkit.viz.viewer.target import ViewTarget, resolve_target
from rtrkit.viz.viewer.workspace import WorkspaceLayer

DEFAULT_HOST = "127.0.0.1"
DEFAULT_PORT = 8080  # viser's default


def is_loopback(host: str) -> bool:
    """True for 127.0.0.0/8, ::1 and ``localhost``."""
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def check_host(host: str) -> None:
    """Raise a :class:`CommandError` unless this machine can listen on ``host`` (viser
    itself would retry port after port and never start)."""
    try:
        infos = socket.getaddrinfo(host, None, type=socket.SOCK_STREAM)
    except (socket.gaierror, UnicodeError) as exc:
        raise CommandError(
            f"--host {host!r} is not a known address ({exc}); give an address of this "
            "machine, e.g. 127.0.0.1 (default) or 0.0.0.0 (every interface)"
        ) from None
    family, _, _, _, addr = infos[0]
    with socket.socket(family, socket.SOCK_STREAM) as s:
        try:
            s.bind((addr[0], 0))
        except OSError as exc:
            raise CommandError(
                f"--host {host}: cannot listen there ({exc.strerror}); give an address of "
                "this machine, e.g. 127.0.0.1 (default) or 0.0.0.0 (every interface)"
            ) from None


def _import_viser() -> Any:
    try:
        import viser
    except ImportError:
        raise CommandError(
            "the viewer needs viser: pip install 'rtrkit[viewer]' (or pip install viser)"
        ) from None
    _quiet_bad_handshakes()
    return viser


class _OneLineHandshake(logging.Filter):
    """A client that opens the port without a WebSocket handshake (a port probe, a browser's
    preconnect) makes the websockets server log "opening handshake failed" with a traceback;
    keep the one line, drop the traceback: it is not an error of the viewer."""

    def filter(self, record: logging.LogRecord) -> bool:
        if "handshake failed" in record.getMessage():
            record.exc_info = None
            record.exc_text = None
        return True


def _quiet_bad_handshakes() -> None:
    log = logging.getLogger("websockets.server")
    if not any(isinstance(f, _OneLineHandshake) for f in log.filters):
        log.addFilter(_OneLineHandshake())


class Viewer(StaticsControls, RoutedControls, PlanControls, WorkspaceLayer):
    """A running viewer of one target. Use as a context manager or call :meth:`close`.

    target: a Robot, Scenario, Plan, ViewTarget, or a name/path as ``rtr view`` takes;
    host/port: where the server listens (viser moves to the next free port when ``port`` is
    taken; :attr:`port` is the one in use); workspace: also draw the reachable workspace,
    ``compare`` other robots' workspaces ("tdr:3,3"), ``workspace_step_m`` its grid step
    (default: 1/120 of the robot's length planar, 1/30 spatial); status_file: a JSON file
    rewritten at start and whenever a browser connects or leaves (URL, clients, nodes).
    """

    def __init__(
        self,
        target: Any,
        *,
        host: str = DEFAULT_HOST,
        port: int = DEFAULT_PORT,
        workspace: bool = False,
        compare: Sequence[str] = (),
        workspace_step_m: float | None = None,
        status_file: str | Path | None = None,
        label: str | None = None,
    ) -> None:
        self.target: ViewTarget = resolve_target(target)
        if not 0 <= int(port) <= 65535:
            raise CommandError(f"port {port}: valid range is 0..65535 (0: any free port)")
        check_host(host)
        if compare:
            from rtrkit.analysis.workspace import parse_compare

            for spec in compare:  # a bad spec fails before the server starts
                parse_compare(self.target.robot, spec)
        viser = _import_viser()
        self.robot: Robot = self.target.robot
        self._lock = threading.RLock()
        self._status_lock = threading.Lock()
        self._quiet = False  # set while the viewer itself writes GUI values
        self._closed = False
        self._status_file = Path(status_file) if status_file is not None else None
        self._play_thread: threading.Thread | None = None
        self._time = 0.0
        self._playing = threading.Event()
        rb = self.robot
        st = self.target.start
        self.scene: Scene = build_scene(
            rb,
            st.theta_rad,
            st.locked,
            tension_n=st.tension_n,
            link_radius_m=self.target.link_radius_m,
            obstacles=self.target.obstacles,
        )
        if rb.has_tendon_sets:  # its own tendons per segment, not t1..t4
            self.scene = routed_scene(self.scene, st.theta_rad, st.locked)
        self.model: RobotModel = self.scene.model
        self.state = st
        self.last_result: Any = None
        self.last_update_s = 0.0
        with _quiet_stdout():
            self.server = viser.ViserServer(
                host=host, port=int(port), label=label or f"rtr view: {self.target.name}"
            )
        self.host = host
        self.port = int(self.server.get_port())
        try:
            self._populate(workspace, compare, workspace_step_m)
        except BaseException:
            with _quiet_stdout():
                self.server.stop()
            raise

    def _populate(
        self, workspace: bool, compare: Sequence[str], workspace_step_m: float | None
    ) -> None:
        self.server.scene.set_up_direction("+z")
        self._handles: dict[str, Any] = {}
        self._ghost: dict[str, Any] = {}
        self._tendon_style: dict[str, tuple[Any, float]] = {}
        self.gui: dict[str, Any] = {}
        self._extent_points: np.ndarray | None = None
        self.workspace_info: dict[str, dict[str, Any]] = {}  # node -> step_m, cells
        self._draw_static()
        self._draw_posture(self.scene.posture, create=True)
        if self.target.kind == "plan":
            self._build_plan_gui()
        elif self.robot.has_tendon_sets:
            self._build_routed_gui()
        else:
            self._build_statics_gui()
        if workspace or compare:
            self._draw_workspaces(compare, workspace_step_m)
        self._set_camera_default()
        self.server.on_client_connect(self._on_client)
        self.server.on_client_disconnect(self._on_client)
        self._write_status()

    # ---- lifecycle --------------------------------------------------------------------------

    @property
    def url(self) -> str:
        host = f"[{self.host}]" if ":" in self.host else self.host
        if self.host in ("0.0.0.0", "::"):
            host = "127.0.0.1"
        return f"http://{host}:{self.port}"

    def close(self) -> None:
        """Stop playback and the server (idempotent)."""
        if self._closed:
            return
        self._closed = True
        self._playing.clear()
        if self._play_thread is not None:
            self._play_thread.join(timeout=2.0)
        with _quiet_stdout():
            self.server.stop()

    def __enter__(self) -> Viewer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def solve_and_draw(self) -> Any:
        """Re-solve the statics for the panel's inputs and redraw (the routed statics on a
        robot with ``tendon_sets``); returns the result, or None when it could not be solved."""
        if self.robot.has_tendon_sets:
            return self.solve_routed_and_draw()
        return StaticsControls.solve_and_draw(self)

    def clients(self) -> int:
        return len(self.server.get_clients())

    def node_names(self) -> list[str]:
        """Names of the scene nodes this viewer created (sorted)."""
        return sorted(self._handles) + sorted(self._ghost)

    def gui_text(self) -> str:
        """The text of every markdown panel (status, phase, workspace summary)."""
        return "\n".join(
            h.content for h in self.gui.values() if isinstance(getattr(h, "content", None), str)
        )

    def status(self) -> dict[str, Any]:
        return {
            "url": self.url,
            "host": self.host,
            "port": self.port,
            "target": self.target.name,
            "kind": self.target.kind,
            "robot": self.robot.name,
            "clients": self.clients(),
            "nodes": self.node_names(),
            "gui": sorted(self.gui),
            "workspace": getattr(self, "workspace_info", {}),
            "pid": os.getpid(),
        }

    def _on_client(self, _client: Any) -> None:
        self._write_status()

    def _write_status(self) -> None:
        if self._status_file is None or self._closed:
            return
        with self._status_lock:  # connect and disconnect callbacks run in viser's threads
            tmp = self._status_file.with_suffix(self._status_file.suffix + ".tmp")
            tmp.write_text(json.dumps(self.status(), indent=1), encoding="utf-8")
            os.replace(tmp, self._status_file)


@contextlib.contextmanager
def _quiet_stdout() -> Any:
    """viser prints a banner and 'Server stopped'; the CLI prints its own URL line."""
    import io
    import sys

    old = sys.stdout
    sys.stdout = io.StringIO()
    try:
        yield
    finally:
        sys.stdout = old


def show(target: Any, **kwargs: Any) -> Viewer:
    """Start a viewer of ``target`` (Robot, Scenario, Plan, or a name/path) and return it
    at once; ``kwargs`` as :class:`Viewer`. ``viewer.update(state)`` redraws,
    ``viewer.close()`` stops it."""
    return Viewer(target, **kwargs)
