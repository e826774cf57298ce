"""The viewer's drawing: scene values (:mod:`rtrkit.viz.viewer.scene`) into viser scene nodes.

:class:`SceneDrawing` is the part of :class:`rtrkit.viz.viewer.Viewer` that owns the scene
nodes: it creates them once (the base frame, obstacles, grid and goal; per link a capsule
mesh with its hole plate and joint marker as children) and, for every new posture, only
moves the link nodes and the tip frame, recolours joints whose state changed and replaces
the four tendon polylines (colour and width only when they change): a few dozen small
messages, sent atomically. The controls (:mod:`~rtrkit.viz.viewer.statics`,
:mod:`~rtrkit.viz.viewer.plan`, :mod:`~rtrkit.viz.viewer.workspace`) build on it.
"""

from __future__ import annotations

import contextlib
import threading
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from rtrkit.model.errors import CommandError
from rtrkit.model.robot import Robot
from rtrkit.model.state import RobotState
from rtrkit.viz.viewer.scene import (
    LINK_RGB,
    PLATE_RGB,
    Posture,
    RobotModel,
    Scene,
    camera_pose,
    scene_bounds,
)
from rtrkit.viz.viewer.target import ViewTarget


class SceneDrawing:
    """Scene nodes of one viewer. Attributes are set by :class:`~rtrkit.viz.viewer.Viewer`:
    the viser ``server``, the ``target``, its ``robot``, the scene's fixed ``model`` and first
    ``scene``, the handles by node name, the GUI handles by key (``gui``)."""

    server: Any
    target: ViewTarget
    robot: Robot
    model: RobotModel
    scene: Scene
    state: RobotState
    last_result: Any
    last_update_s: float
    gui: dict[str, Any]
    _handles: dict[str, Any]
    _ghost: dict[str, Any]
    _tendon_style: dict[str, tuple[Any, float]]
    _extent_points: np.ndarray | None
    workspace_info: dict[str, dict[str, Any]]  # workspace node -> {"step_m", "cells"}
    _lock: threading.RLock
    _quiet: bool
    _closed: bool
    _tension: np.ndarray  # (tendons,) N, the panel's tensions
    _sign: np.ndarray  # (tendons,) int8, motion sign (docs/model.md#friction)

    def _record_tension(self, k: int, value: float) -> None:
        """Keep tendon ``k``'s new slider tension; its motion sign follows the slider's
        direction (+1 pulled in, -1 paid out; unchanged when the value is)."""
        v = float(value)
        if v != self._tension[k]:
            self._sign[k] = 1 if v > self._tension[k] else -1
        self._tension[k] = v

    @contextlib.contextmanager
    def _quietly(self) -> Any:
        """While the viewer itself writes GUI values, their callbacks do nothing."""
        old, self._quiet = self._quiet, True
        try:
            yield
        finally:
            self._quiet = old

    def _callback(self, fn: Callable[[int, Any], None], index: int) -> Callable[[Any], None]:
        def cb(event: Any) -> None:
            if self._quiet:
                return
            fn(index, event.target.value)

        return cb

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
        """Redraw ``state``: a RobotState, a StaticsResult or RoutedStaticsResult (stops and
        slack shown), or joint angles (n,) (lock states kept). Usable from any thread (a driver loop, a notebook)."""
        if isinstance(state, RobotState):
            tension = self._state_tension(state)  # checked before it is kept
            self.state = state
            return self.draw(state.theta_rad, state.locked, tension_n=tension)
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
        return self.draw(theta, self.state.locked, tension_n=self._state_tension(self.state))

    def _state_tension(self, state: RobotState) -> np.ndarray | None:
        """A RobotState's t1..t4 tensions; on a robot with ``tendon_sets`` (tendons s1.t1 …)
        it may carry none: its joints are drawn with slack tendons."""
        if not self.robot.has_tendon_sets:
            return state.tension_n
        if np.any(state.tension_n != 0):
            raise CommandError(
                f"update: {self.robot.name} has routed tendons (s1.t1 …), a RobotState's "
                "tension_n is t1..t4; give a RoutedStaticsResult or joint angles (rad)"
            )
        return None
