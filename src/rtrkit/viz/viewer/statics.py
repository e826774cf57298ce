"""The viewer's controls for a robot or a scenario: locks, tensions, displacements, statics.

Per joint a lock checkbox and an angle slider (the lock angle; a free joint's slider shows
its solved angle and is disabled; on a TDR the joints of one segment and axis group move
together, docs/model.md#ideal-kinematics); per tendon a control (tension or displacement) with a tension (N) or
pull (mm, the motor displacement Δ from the straight robot) slider. Every change runs
:func:`rtrkit.model.statics.solve` with the robot's μ, the held tensions, each tendon's
motion sign from the direction its slider last moved (docs/model.md#friction, hysteresis) and the
current posture as the start guess, then redraws; the status panel shows the residual,
stability, slack tendons and joints at a stop. A solve that fails leaves the last solved
posture on screen and says so.
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np

from rtrkit.model.errors import RtrError
from rtrkit.model.robot import TENDON_NAMES
from rtrkit.model.state import RobotState
from rtrkit.viz.viewer.draw import SceneDrawing


class StaticsControls(SceneDrawing):
    """GUI controls that re-solve the statics on every change."""

    tension_max_n: float
    pull_max_mm: float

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
                    "and the tension is solved (docs/model.md#displacement-control)",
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

    def _coupled(self, j: int) -> np.ndarray:
        """Joints that move with joint j (0-based): itself on an RTR; on a TDR the joints
        of its segment and axis group, which share one angle (docs/model.md#locks) and so lock and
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
            self._record_tension(k, value)
            self.solve_and_draw()

    def _on_pull(self, k: int, value: float) -> None:
        with self._lock:
            v = float(value) * 1e-3
            if v != self._disp[k]:
                self._sign[k] = 1 if v > self._disp[k] else -1
            self._disp[k] = v
            self.solve_and_draw()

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
