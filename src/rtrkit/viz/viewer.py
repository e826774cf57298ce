"""The browser viewer: robots, scenarios, plans and workspaces in 3D, served by viser.

:class:`Viewer` owns one ``viser.ViserServer`` (the browser connects to it over a
websocket; every connected page sees the same scene) and draws a
:class:`rtrkit.viz.view_target.ViewTarget` with the scene values of
:mod:`rtrkit.viz.scene`: links as capsules, joints coloured by lock state, the four
tendons through their holes, base and tip frames, obstacles, and for plans the swept tip
path. The scene is built once; a new state only moves the link frames, recolours the
joints and replaces the four tendon polylines (a few dozen small messages).

Controls (the GUI panel):

* **robot / scenario**: per joint a lock checkbox and an angle slider (the lock angle;
  a free joint's slider shows its solved angle and is disabled), per tendon a tension
  slider (N) or, with control "displacement", a pull slider (mm, motor displacement Δ
  from the straight robot, MODEL.md). Every change runs :func:`rtrkit.model.statics.solve`
  with the robot's μ, the held tensions, and each tendon's motion sign from the direction
  its slider last moved (MODEL.md's hysteresis), started from the current posture; the
  panel shows the residual, the stability (smallest stiffness eigenvalue), the slack
  tendons and the joints at their stops. Locking a joint holds it at its current angle.
* **plan**: a timeline slider over the pack's clock (:class:`rtrkit.viz.timeline.Timeline`),
  a play button, the phase ("step 2/3: unlock J4"), and when the plan has a statics
  re-simulation, the predicted posture of the current step drawn as a translucent ghost.
* **workspace** (``workspace=True``): the reachable workspace of
  :func:`rtrkit.analysis.workspace.workspace` as a point cloud of cell centres (spatial)
  or a filled region of cells in the y-z plane (planar), one per compared robot.

``show(target)`` starts a viewer and returns it without blocking; ``Viewer.update(state)``
redraws another state (a :class:`RobotState`, a :class:`StaticsResult`, or joint angles),
``close()`` stops the server. docs/viewer.md has the details.
"""

from __future__ import annotations

import contextlib
import ipaddress
import json
import math
import os
import socket
import threading
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from rtrkit.model.errors import CommandError, RtrError
from rtrkit.model.kinematics import link_frames, tip_pose_batch
from rtrkit.model.robot import TENDON_NAMES, Robot
from rtrkit.model.state import RobotState
from rtrkit.viz.scene import (
    GHOST_RGB,
    LINK_RGB,
    PLATE_RGB,
    TIP_PATH_RGB,
    Posture,
    RobotModel,
    Scene,
    boundary_cells,
    build_scene,
    camera_pose,
    planar_region_mesh,
    scene_bounds,
    workspace_points,
    wxyz_from_matrix,
)
from rtrkit.viz.view_target import ViewTarget, resolve_target

DEFAULT_HOST = "127.0.0.1"
DEFAULT_PORT = 8080  # viser's default
WORKSPACE_RGB = ((62, 180, 137), (31, 79, 209), (214, 39, 40), (123, 44, 191))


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
    return viser


class Viewer:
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
        self._draw_static()
        self._draw_posture(self.scene.posture, create=True)
        if self.target.kind == "plan":
            self._build_plan_gui()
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

    # ---- drawing ----------------------------------------------------------------------------

    def _draw_static(self) -> None:
        sc = self.server.scene
        b = self.scene.base
        self._handles[b.name] = sc.add_frame(
            b.name,
            axes_length=b.axes_length_m,
            axes_radius=0.03 * b.axes_length_m,
            origin_radius=0.06 * b.axes_length_m,
        )
        for ob in self.scene.obstacles:
            self._handles[ob.name] = sc.add_mesh_simple(
                ob.name,
                ob.mesh.vertices.astype(np.float32),
                ob.mesh.faces.astype(np.uint32),
                color=ob.color,
                opacity=ob.opacity,
                flat_shading=False,
                side="double",
            )
        goal = self.target.goal or {}
        if goal.get("type") == "tip":
            p = np.asarray(goal["tip_position_m"], dtype=float)
            self._handles["/goal"] = sc.add_icosphere(
                "/goal",
                radius=max(float(goal.get("position_tolerance_m", 0.001)), 0.3 * self.robot.r),
                color=(62, 180, 137),
                opacity=0.6,
                position=tuple(p),
            )
        grid = self.robot.total_length_m * 1.6
        self._handles["/grid"] = sc.add_grid(
            "/grid",
            width=grid,
            height=grid,
            cell_size=self.robot.pitch_m,
            section_size=5 * self.robot.pitch_m,
            plane="xy",
            position=(0.0, 0.0, 0.0),
        )

    def _draw_posture(self, p: Posture, *, create: bool = False) -> None:
        sc = self.server.scene
        m = self.model
        names = m.link_names()
        with self.server.atomic():
            for i, (name, pose) in enumerate(zip(names, p.links, strict=True)):
                if create:
                    mesh = m.link_meshes[i]
                    self._handles[name] = sc.add_mesh_simple(
                        name,
                        mesh.vertices.astype(np.float32),
                        mesh.faces.astype(np.uint32),
                        color=LINK_RGB,
                        opacity=0.9,
                    )
                h = self._handles[name]
                h.position = pose.position
                h.wxyz = pose.wxyz
            if create:  # hole plates: children of their links, never updated
                for name, z in zip(m.plate_names(), m.plate_offsets_m(), strict=True):
                    self._handles[name] = sc.add_cylinder(
                        name,
                        radius=m.plate_radius_m,
                        height=m.plate_thickness_m,
                        color=PLATE_RGB,
                        opacity=0.45,
                        position=(0.0, 0.0, float(z)),
                    )
            for jn in p.joints:  # children of their links: only the colour changes
                if create:
                    self._handles[jn.name] = sc.add_cylinder(
                        jn.name,
                        radius=jn.radius_m,
                        height=jn.length_m,
                        color=jn.color,
                        wxyz=jn.local.wxyz,
                        position=jn.local.position,
                    )
                h = self._handles[jn.name]
                if tuple(h.color) != jn.color:
                    h.color = jn.color
            for tn in p.tendons:
                seg = tn.segments.astype(np.float32)
                cols = np.broadcast_to(np.asarray(tn.color, np.uint8), seg.shape).copy()
                if create:
                    self._handles[tn.name] = sc.add_line_segments(
                        tn.name, seg, cols, thickness=tn.width_m
                    )
                else:  # one message per changed property: colour and width rarely change
                    h = self._handles[tn.name]
                    h.points = seg
                    if self._tendon_style.get(tn.name) != (tn.color, tn.width_m):
                        h.colors = cols
                        h.thickness = tn.width_m
                self._tendon_style[tn.name] = (tn.color, tn.width_m)
            tip = p.tip
            if create:
                self._handles[tip.name] = sc.add_frame(
                    tip.name,
                    axes_length=tip.axes_length_m,
                    axes_radius=0.05 * tip.axes_length_m,
                    origin_radius=0.08 * tip.axes_length_m,
                )
            h = self._handles[tip.name]
            h.position = tip.pose.position
            h.wxyz = tip.pose.wxyz

    def _set_camera_default(self) -> None:
        cam = self.server.initial_camera
        pos, look = camera_pose(*scene_bounds(self.scene, self._extent_points), fov_rad=cam.fov)
        cam.up = (0.0, 0.0, 1.0)
        cam.look_at = tuple(look)
        cam.position = tuple(pos)
        cam.near = 1e-3 * float(np.linalg.norm(pos - look))
        cam.far = 100.0 * float(np.linalg.norm(pos - look))

    def draw(
        self,
        theta_rad: ArrayLike,
        locked: ArrayLike,
        *,
        tension_n: ArrayLike | None = None,
        at_stop: Sequence[int] = (),
        slack: Sequence[str] = (),
    ) -> Posture:
        """Redraw the robot at a posture (no statics); returns the scene values drawn."""
        p = self.model.posture(theta_rad, locked, tension_n=tension_n, at_stop=at_stop, slack=slack)
        with self._lock:
            self._draw_posture(p)
        return p

    def update(self, state: Any) -> Posture:
        """Redraw ``state``: a RobotState, a StaticsResult (stops and slack shown), or joint
        angles (n,) (lock states kept). Usable from any thread (a driver loop, a notebook)."""
        if isinstance(state, RobotState):
            self.state = state
            return self.draw(state.theta_rad, state.locked, tension_n=state.tension_n)
        if hasattr(state, "theta_rad") and hasattr(state, "stiffness_eigenvalues"):
            self.last_result = state
            return self.draw(
                state.theta_rad,
                state.locked,
                tension_n=state.tension_n,
                at_stop=state.at_stop,
                slack=state.slack,
            )
        theta = np.asarray(state, dtype=float)
        if theta.shape != (self.robot.n_joints,):
            raise CommandError(
                f"update: give a RobotState, a StaticsResult or {self.robot.n_joints} joint "
                f"angles (rad); got shape {theta.shape}"
            )
        self.state = self.state.replace(theta_rad=theta)
        return self.draw(theta, self.state.locked, tension_n=self.state.tension_n)

    # ---- robot / scenario: statics controls --------------------------------------------------

    def _build_statics_gui(self) -> None:
        rb = self.robot
        gui = self.server.gui
        st = self.target.start
        n = rb.n_joints
        self._theta = np.array(st.theta_rad, dtype=float)
        self._locked = np.array(st.locked, dtype=bool)
        self._tension = np.array(st.tension_n, dtype=float)
        self._disp = np.zeros(4)
        self._controlled = np.zeros(4, dtype=bool)
        self._sign = np.array(st.motion_sign, dtype=np.int8)
        self.tension_max_n = float(
            math.ceil(1.5 * rb.k_free_per_joint.max() * rb.limit_rad.max() / rb.r)
        )
        self.pull_max_mm = float(math.ceil(1e3 * n * rb.r * rb.limit_rad.max()))
        with gui.add_folder("Joints"):
            for j in range(1, n + 1):
                lim = float(np.degrees(rb.limit_rad[j - 1]))
                cb = gui.add_checkbox(f"J{j} locked", bool(self._locked[j - 1]))
                sl = gui.add_slider(
                    f"J{j} angle (°)",
                    min=-lim,
                    max=lim,
                    step=0.1,
                    initial_value=round(float(np.degrees(self._theta[j - 1])), 1),
                    disabled=not bool(self._locked[j - 1]),
                    hint=f"{rb.axis_names[j - 1]}-joint; the lock angle (free: the solved angle)",
                )
                self.gui[f"J{j} locked"] = cb
                self.gui[f"J{j} angle"] = sl
                cb.on_update(self._callback(self._on_lock, j - 1))
                sl.on_update(self._callback(self._on_angle, j - 1))
        with gui.add_folder("Tendons"):
            for k, name in enumerate(TENDON_NAMES):
                mode = gui.add_dropdown(
                    f"{name} control",
                    ("tension", "displacement"),
                    initial_value="tension",
                    hint="tension: force control; displacement: the motor holds a position "
                    "and the tension is solved (MODEL.md)",
                )
                ts = gui.add_slider(
                    f"{name} tension (N)",
                    min=0.0,
                    max=self.tension_max_n,
                    step=0.01,
                    initial_value=float(self._tension[k]),
                )
                ps = gui.add_slider(
                    f"{name} pull (mm)",
                    min=-self.pull_max_mm,
                    max=self.pull_max_mm,
                    step=0.01,
                    initial_value=0.0,
                    visible=False,
                    hint="motor displacement from the straight robot (positive = pulled in)",
                )
                self.gui[f"{name} control"] = mode
                self.gui[f"{name} tension"] = ts
                self.gui[f"{name} pull"] = ps
                mode.on_update(self._callback(self._on_mode, k))
                ts.on_update(self._callback(self._on_tension, k))
                ps.on_update(self._callback(self._on_pull, k))
        self.gui["status"] = gui.add_markdown("")
        self.solve_and_draw()

    def _callback(self, fn: Callable[[int, Any], None], index: int) -> Callable[[Any], None]:
        def cb(event: Any) -> None:
            if self._quiet:
                return
            fn(index, event.target.value)

        return cb

    def _coupled(self, j: int) -> np.ndarray:
        """Joints that move with joint j (0-based): itself on an RTR; on a TDR the joints
        of its segment and axis group, which share one angle (MODEL.md) and so lock and
        unlock together."""
        rb = self.robot
        if rb.segments is None:
            return np.array([j])
        seg, axis = np.asarray(rb.segment_index), np.asarray(rb.axis_index)
        return np.flatnonzero((seg == seg[j]) & (axis == axis[j]))

    def _on_lock(self, j: int, value: bool) -> None:
        with self._lock:
            joints = self._coupled(j)
            self._locked[joints] = bool(value)
            if value:  # a TDR segment locks at one angle: the clicked joint's
                self._theta[joints] = self._theta[j]
            with self._quietly():
                for i in joints:
                    self.gui[f"J{i + 1} locked"].value = bool(value)
                    self.gui[f"J{i + 1} angle"].disabled = not value
                    self.gui[f"J{i + 1} angle"].value = round(math.degrees(self._theta[i]), 1)
            self.solve_and_draw()

    def _on_angle(self, j: int, value: float) -> None:
        with self._lock:
            if self._locked[j]:
                joints = self._coupled(j)
                self._theta[joints] = math.radians(float(value))
                with self._quietly():
                    for i in joints:
                        self.gui[f"J{i + 1} angle"].value = round(float(value), 1)
                self.solve_and_draw()

    def _on_mode(self, k: int, value: str) -> None:
        with self._lock:
            disp = value == "displacement"
            name = TENDON_NAMES[k]
            self._controlled[k] = disp
            with self._quietly():
                self.gui[f"{name} tension"].visible = not disp
                self.gui[f"{name} pull"].visible = disp
                if disp:  # hold the tendon where it is now: nothing moves until pulled
                    d = float(self._current_displacement()[k])
                    self._disp[k] = d
                    self.gui[f"{name} pull"].value = round(1e3 * d, 2)
                else:  # keep the tension it held
                    t = float(self.last_result.tension_n[k]) if self.last_result else 0.0
                    self._tension[k] = t
                    self.gui[f"{name} tension"].value = round(t, 2)
            self.solve_and_draw()

    def _on_tension(self, k: int, value: float) -> None:
        with self._lock:
            v = float(value)
            if v != self._tension[k]:
                self._sign[k] = 1 if v > self._tension[k] else -1
            self._tension[k] = v
            self.solve_and_draw()

    def _on_pull(self, k: int, value: float) -> None:
        with self._lock:
            v = float(value) * 1e-3
            if v != self._disp[k]:
                self._sign[k] = 1 if v > self._disp[k] else -1
            self._disp[k] = v
            self.solve_and_draw()

    @contextlib.contextmanager
    def _quietly(self) -> Any:
        old, self._quiet = self._quiet, True
        try:
            yield
        finally:
            self._quiet = old

    def _current_displacement(self) -> np.ndarray:
        from rtrkit.model.tendons import displacements

        return np.asarray(displacements(self.robot, self._theta), dtype=float)

    def solve_and_draw(self) -> Any:
        """Run the statics for the GUI's inputs and redraw; returns the StaticsResult (or
        None when the inputs could not be solved, with the reason in the status panel)."""
        from rtrkit.model import statics
        from rtrkit.model.errors import ConvergenceError

        with self._lock:
            t0 = time.perf_counter()
            tension = np.where(self._controlled, 0.0, self._tension)
            disp = {int(k): float(self._disp[k]) for k in np.flatnonzero(self._controlled)}
            try:
                res = statics.solve(
                    self.robot,
                    self._locked,
                    self._theta,
                    tension_n=tension,
                    displacement_m=disp or None,
                    motion_sign=self._sign,
                    mu=self.robot.mu,
                    theta_init_rad=self._theta,
                )
            except ConvergenceError as exc:  # keep the last posture: say so, draw nothing new
                self.gui[
                    "status"
                ].content = f"**not converged** (the posture shown is the last solved one): {exc}"
                return None
            except RtrError as exc:
                self.gui["status"].content = f"**cannot solve**: {exc}"
                return None
            t_solve = time.perf_counter() - t0
            self._theta = np.array(res.theta_rad, dtype=float)
            self.last_result = res
            p = self.model.posture(
                res.theta_rad,
                self._locked,
                tension_n=res.tension_n,
                at_stop=res.at_stop,
                slack=res.slack,
            )
            self._draw_posture(p)
            with self._quietly():
                for j in range(self.robot.n_joints):
                    shown = round(math.degrees(self._theta[j]), 1)
                    if not self._locked[j] and self.gui[f"J{j + 1} angle"].value != shown:
                        self.gui[f"J{j + 1} angle"].value = shown
            self.last_update_s = time.perf_counter() - t0
            self.gui["status"].content = _status_markdown(res, t_solve, self.last_update_s)
            self.state = RobotState(
                res.theta_rad, self._locked.copy(), res.tension_n, self._sign.copy()
            )
            return res

    # ---- plan: timeline --------------------------------------------------------------------

    def _build_plan_gui(self) -> None:
        tl = self.target.timeline
        assert tl is not None  # a plan target always has one (ViewTarget)
        gui = self.server.gui
        rb = self.robot
        tips, _ = tip_pose_batch(rb, tl.sample(600))
        self._extent_points = tips
        seg = np.stack([tips[:-1], tips[1:]], axis=1).astype(np.float32)
        self._handles["/plan/tip_path"] = self.server.scene.add_line_segments(
            "/plan/tip_path",
            seg,
            np.broadcast_to(np.asarray(TIP_PATH_RGB, np.uint8), seg.shape).copy(),
            thickness=0.25 * rb.r,
        )
        with gui.add_folder("Plan"):
            self.gui["time"] = gui.add_slider(
                "time (s)",
                min=0.0,
                max=round(tl.total_time_s, 2) + 0.01,
                step=0.01,
                initial_value=0.0,
                hint="the actuation pack's clock (motor program)",
            )
            self.gui["play"] = gui.add_button("play / pause", icon=None)
            self.gui["speed"] = gui.add_slider(
                "speed (×)", min=0.25, max=8.0, step=0.25, initial_value=1.0
            )
            self.gui["phase"] = gui.add_markdown("")
            if self.target.statics is not None:
                self.gui["statics ghost"] = gui.add_checkbox("statics-predicted posture", True)
                self.gui["statics ghost"].on_update(lambda _e: self.show_time(self._time))
        self.gui["time"].on_update(
            lambda e: None if self._quiet else self.show_time(float(e.target.value))
        )
        self.gui["play"].on_click(lambda _e: self.toggle_play())
        self.gui["status"] = gui.add_markdown(_plan_markdown(self.target))
        if self.target.statics is not None:
            self._build_ghost()
        self._time = 0.0
        self.show_time(0.0)

    def _build_ghost(self) -> None:
        sc = self.server.scene
        for i, name in enumerate(self.model.link_names()):
            gname = name.replace(self.model.prefix, "/plan/predicted", 1)
            mesh = self.model.link_meshes[i]
            self._ghost[gname] = sc.add_mesh_simple(
                gname,
                mesh.vertices.astype(np.float32),
                mesh.faces.astype(np.uint32),
                color=GHOST_RGB,
                opacity=0.35,
            )

    def predicted(self, step: int, phase: str) -> tuple[int, np.ndarray, float] | None:
        """The statics-predicted posture shown during ``step`` (1-based) and ``phase``:
        the prediction after the last completed step (the previous one while unlocking,
        this one once its drive has begun), as (that step, theta_rad (n,), its largest
        deviation from the ideal posture after that step in degrees); None before step 1
        has driven. Predictions exist only at the ends of steps (the re-simulation's
        records), so a step in progress is compared with where it will end."""
        st = self.target.statics
        done = step - 1 if (": unlock" in phase or "drive starts" in phase) else step
        if st is None or done < 1 or done > len(st["steps"]):
            return None
        rec = st["steps"][done - 1]
        theta = np.radians(np.asarray(rec["theta_deg"], dtype=float))
        return done, theta, float(rec["max_deviation_deg"])

    def show_time(self, t_s: float) -> None:
        """Draw the plan at pack time ``t_s`` (clamped to the plan's duration)."""
        tl = self.target.timeline
        assert tl is not None
        t = min(max(float(t_s), 0.0), tl.total_time_s)
        with self._lock:
            t0 = time.perf_counter()
            self._time = t
            if abs(float(self.gui["time"].value) - t) > 0.005:
                with self._quietly():
                    self.gui["time"].value = round(t, 2)
            theta, locked, phase, step = tl.at(t)
            p = self.model.posture(theta, locked, tension_n=tl.tension_at(t))
            self._draw_posture(p)
            ghost_on = "statics ghost" in self.gui and bool(self.gui["statics ghost"].value)
            shown = self.predicted(step, phase) if ghost_on else None
            pred = None if shown is None else shown[1]
            if self._ghost:
                if pred is None:
                    for h in self._ghost.values():
                        h.visible = False
                else:
                    frames = link_frames(self.robot, pred)
                    quats = wxyz_from_matrix(frames[:, :3, :3])
                    with self.server.atomic():
                        for i, h in enumerate(self._ghost.values()):
                            h.position = frames[i, :3, 3]
                            h.wxyz = quats[i]
                            h.visible = True
            self.last_update_s = time.perf_counter() - t0
            text = f"**{phase}**  \nt = {t:.2f} s of {tl.total_time_s:.2f} s"
            if shown is not None:
                text += (
                    f"  \nred ghost: statics-predicted posture after step {shown[0]}, "
                    f"{shown[2]:.2f}° from the ideal at most"
                )
            self.gui["phase"].content = text

    def toggle_play(self) -> None:
        """Start or pause playback (real time × the speed slider) from the slider's time."""
        if self._playing.is_set():
            self._playing.clear()
            if (
                self._play_thread is not None
                and self._play_thread is not threading.current_thread()
            ):
                self._play_thread.join(timeout=2.0)  # its last frame is drawn when this returns
            return
        tl = self.target.timeline
        assert tl is not None
        if self._time >= tl.total_time_s - 1e-9:
            self._time = 0.0
        self._playing.set()

        def run() -> None:
            last = time.perf_counter()
            while self._playing.is_set() and not self._closed:
                time.sleep(1 / 30)
                now = time.perf_counter()
                t = min(self._time + (now - last) * float(self.gui["speed"].value), tl.total_time_s)
                last = now
                self.show_time(t)
                if t >= tl.total_time_s:
                    self._playing.clear()

        self._play_thread = threading.Thread(target=run, name="rtr-view-play", daemon=True)
        self._play_thread.start()

    # ---- workspace -------------------------------------------------------------------------

    def _draw_workspaces(self, compare: Sequence[str], step_m: float | None) -> None:
        from rtrkit.analysis import workspace as ws

        rb = self.robot
        step = step_m or rb.total_length_m / (120.0 if rb.is_planar else 30.0)
        robots = [("rtr" if rb.segments is None else "tdr", rb)]
        robots += [(spec, ws.parse_compare(rb, spec)) for spec in compare]
        lines = []
        gui = self.server.gui
        results = [(label, r, ws.workspace(r, step)) for label, r in robots]
        # larger regions drawn first and further back (planar: the smaller ones nearer the
        # default camera on +x, so that every region shows)
        order = sorted(range(len(results)), key=lambda i: -results[i][2].measure)
        with gui.add_folder("Workspace"):
            for depth, i in enumerate(order):
                label, r, res = results[i]
                name = "/workspace/" + label.replace(":", "_").replace(",", "_")
                colour = _workspace_rgb(r, i)
                cells = res.cells
                if rb.is_planar:
                    mesh = planar_region_mesh(
                        cells.centres_m(), step, x_m=(depth - 0.5) * 0.004 * rb.total_length_m
                    )
                    h = self.server.scene.add_mesh_simple(
                        name,
                        mesh.vertices.astype(np.float32),
                        mesh.faces.astype(np.uint32),
                        color=colour,
                        opacity=0.55,
                        side="double",
                    )
                    pts = mesh.vertices
                else:
                    shell = boundary_cells(cells.occupied)
                    idx = np.argwhere(shell) + np.asarray(cells.origin)
                    pts = workspace_points((idx + 0.5) * step, 3)
                    h = self.server.scene.add_point_cloud(
                        name,
                        pts.astype(np.float32),
                        colour,
                        point_size=0.3 * step,
                        point_shape="circle",
                    )
                ext = [pts.min(axis=0), pts.max(axis=0)]
                if self._extent_points is not None:
                    ext.append(np.asarray(self._extent_points).reshape(-1, 3))
                self._extent_points = np.vstack(ext)
                self._handles[name] = h
                cb = gui.add_checkbox(f"{res.kind} ({label})", True)
                cb.on_update(lambda e, h=h: setattr(h, "visible", bool(e.target.value)))
                self.gui[f"workspace {label}"] = cb
                unit = "mm²" if res.dim == 2 else "mm³"
                lines.append(
                    f"- {res.kind}: {res.measure * 1e3**res.dim:.4g} {unit} "
                    f"({res.cells.cells} cells of {step * 1e3:.3g} mm)"
                )
            self.gui["workspace summary"] = gui.add_markdown("\n".join(lines))


def _workspace_rgb(robot: Robot, index: int) -> tuple[int, int, int]:
    """The paper's workspace colours: mint green RTR, red 2-segment, blue 3-segment TDR."""
    from rtrkit.analysis.workspace import PAPER_COLOURS

    key: Any = "RTR" if robot.segments is None else len(robot.segments)
    hexa = PAPER_COLOURS.get(key)
    if hexa is None:
        return WORKSPACE_RGB[index % len(WORKSPACE_RGB)]
    return (int(hexa[1:3], 16), int(hexa[3:5], 16), int(hexa[5:7], 16))


def _status_markdown(res: Any, t_solve: float, t_total: float) -> str:
    if res.stiffness_eigenvalues:
        stab = (
            f"{'stable' if res.stable else '**unstable**'} (smallest stiffness eigenvalue "
            f"{min(res.stiffness_eigenvalues):.3g} N·m/rad)"
        )
    else:
        stab = "no free motion left (every unknown held): stable"
    lines = [
        f"residual {res.residual_nm:.2g} N·m · {res.iterations} iterations",
        stab,
        "slack: " + (", ".join(res.slack) or "none"),
        "at stop: " + (", ".join(f"J{j}" for j in res.at_stop) or "none"),
        "tensions: "
        + ", ".join(f"{k} {v:.3g} N" for k, v in zip(TENDON_NAMES, res.tension_n, strict=True)),
        "tip (mm): " + ", ".join(f"{1e3 * v:.2f}" for v in res.tip_position_m),
        f"μ = {res.mu:g} · solve {1e3 * t_solve:.1f} ms, redraw total {1e3 * t_total:.1f} ms",
    ]
    return "  \n".join(x for x in lines if x)


def _plan_markdown(target: ViewTarget) -> str:
    tl = target.timeline
    assert tl is not None
    out = [
        f"**{target.name}** on {target.robot.name}: {int(tl.step.max())} steps, "
        f"{tl.total_time_s:.2f} s on the pack"
    ]
    st = target.statics
    if st is not None:
        out.append(
            f"statics re-simulation (μ = {st.get('mu', float('nan')):g}): largest predicted "
            f"deviation {st.get('max_deviation_deg', float('nan')):.2f}°"
        )
    else:
        out.append("no statics re-simulation in this plan")
    return "  \n".join(out)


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
