"""The viewer's controls for a TDR with its own tendons per segment (``tendon_sets``).

Such a robot has no locks and no t1..t4: its tendons are the routing's
(:class:`~rtrkit.model.routing.Routing`: ``s1.t1`` … , segment s's set ending at the last
link of segment s and passing through the holes of every proximal link). The panel has,
per joint, an angle slider that shows the solved angle (disabled: a TDR joint is never
held), and per segment a folder with one tension slider per tendon of its set. Every
change runs :func:`rtrkit.model.routed_statics.solve_routed` with the robot's μ, the
slider tensions, each tendon's motion sign from the direction its slider last moved
(docs/model.md#friction, hysteresis: pulled in +1, paid out −1) and the current posture as the start
guess, then redraws the links and the routed tendons (:mod:`rtrkit.viz.viewer.scene_routed`).
When that one solve does not converge (the routed solver's active set of stops can cycle
when a big slider jump sends many joints to their stops, or near a buckling tension), the
tensions are moved there from the last solved ones along a quasi-static path of 4, then 16,
then 64 equal steps, each solve warm-started from the previous equilibrium; the status
panel says so. Every posture drawn is a converged ``solve_routed`` at the panel's tensions.
There is no displacement control for these robots (tension control only).

The status panel shows the residual, the iterations, stability (the smallest eigenvalue of
the symmetric stiffness over the free joints), the joints at a stop, the slack tendons, the
tensions that pull, the tip, and the **coupling in words**: each segment's bend (the sum of
its joint angles per axis group: x, and y on a spatial robot; θ signs of docs/model.md#frames) and, for
every segment that bends while none of its own tendons pulls, a line such as "segment 1
bent by −12.3° (x) while only segment 2's tendons pull" (threshold 0.05°, below the
slider's 0.1° resolution). A solve that fails leaves the last solved posture on screen and
says so.
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np

from rtrkit.model.errors import ConvergenceError, RtrError
from rtrkit.model.routing import Routing
from rtrkit.viz.viewer.draw import SceneDrawing

__all__ = ["RoutedControls", "coupling_lines", "routed_status_markdown", "segment_bends_deg"]

#: Sub-steps of the quasi-static path tried when one solve from the last posture fails.
CONTINUATION_STEPS = (4, 16, 64)
#: A segment "bent" when the sum of its joint angles about one axis exceeds this (deg).
BEND_THRESHOLD_DEG = 0.05


class RoutedControls(SceneDrawing):
    """GUI controls of a ``tendon_sets`` robot that re-solve the routed statics."""

    routing: Routing
    tension_max_n: float
    _theta: np.ndarray
    _solved_tension: np.ndarray

    def _build_routed_gui(self) -> None:
        rb = self.robot
        gui = self.server.gui
        rt = self.routing = Routing.from_robot(rb)
        self._theta = np.array(self.target.start.theta_rad, dtype=float)
        self._tension = np.zeros(rt.n_tendons)
        self._solved_tension = np.zeros(rt.n_tendons)
        self._sign = np.ones(rt.n_tendons, dtype=np.int8)
        lever = float(np.linalg.norm(rt.hole_xy_m, axis=1).min())
        self.tension_max_n = float(
            math.ceil(1.5 * rb.k_free_per_joint.max() * rb.limit_rad.max() / lever)
        )
        seg = np.asarray(rb.segment_index)
        with gui.add_folder("Joints"):
            for j in range(1, rb.n_joints + 1):
                lim = float(np.degrees(rb.limit_rad[j - 1]))
                self.gui[f"J{j} angle"] = gui.add_slider(
                    f"J{j} angle (°)",
                    min=-lim,
                    max=lim,
                    step=0.1,
                    initial_value=round(float(np.degrees(self._theta[j - 1])), 1),
                    disabled=True,
                    hint=f"segment {int(seg[j - 1]) + 1}, {rb.axis_names[j - 1]}-joint: the "
                    "solved angle (a TDR has no locks)",
                )
        for s in range(int(rt.segment.max()) + 1):
            with gui.add_folder(f"Segment {s + 1} tendons"):
                for m in rt.of_segment(s):
                    name = rt.names[m]
                    sl = gui.add_slider(
                        f"{name} tension (N)",
                        min=0.0,
                        max=self.tension_max_n,
                        step=0.01,
                        initial_value=0.0,
                        hint=f"ends at link {int(rt.end_link[m])}; passes the holes of links "
                        f"0..{int(rt.end_link[m]) - 1}, so it also bends the proximal segments",
                    )
                    self.gui[f"{name} tension"] = sl
                    sl.on_update(self._callback(self._on_routed_tension, int(m)))
        self.gui["status"] = gui.add_markdown("")
        self.solve_routed_and_draw()

    def _on_routed_tension(self, m: int, value: float) -> None:
        with self._lock:
            self._record_tension(m, value)
            self.solve_routed_and_draw()

    def _solve_routed_path(self) -> tuple[Any, int]:
        """solve_routed at the panel's tensions from the last solved posture; when that does
        not converge, the same along a quasi-static path: the tensions moved from the last
        solved ones to the panel's in ``n`` equal steps (each solve warm-started from the
        previous equilibrium), n from :data:`CONTINUATION_STEPS`. Returns (result, steps)."""
        from rtrkit.model.routed_statics import solve_routed

        rb = self.robot

        def at(tension: np.ndarray, theta: np.ndarray) -> Any:
            return solve_routed(
                rb,
                self.routing,
                tension_n=tension,
                motion_sign=self._sign,
                mu=rb.mu,
                theta_init_rad=theta,
            )

        try:
            return at(self._tension, self._theta), 1
        except ConvergenceError as exc:
            first = exc
        start = self._solved_tension.copy()
        for n in CONTINUATION_STEPS:
            theta = self._theta
            try:
                for s in np.linspace(0.0, 1.0, n + 1)[1:]:
                    res = at(start + s * (self._tension - start), theta)
                    theta = res.theta_rad
            except ConvergenceError:
                continue
            return res, n
        raise first

    def solve_routed_and_draw(self) -> Any:
        """Run the routed statics for the GUI's tensions and redraw; returns the
        RoutedStaticsResult (or None when it could not be solved, the reason in the status)."""
        rb = self.robot
        with self._lock:
            t0 = time.perf_counter()
            try:
                res, steps = self._solve_routed_path()
            except ConvergenceError as exc:
                self.gui[
                    "status"
                ].content = f"**not converged** (the posture shown is the last solved one): {exc}"
                return None
            except RtrError as exc:
                self.gui["status"].content = f"**cannot solve**: {exc}"
                return None
            t_solve = time.perf_counter() - t0
            self._theta = np.array(res.theta_rad, dtype=float)
            self._solved_tension = np.array(res.tension_n, dtype=float)
            self.last_result = res
            locked = np.zeros(rb.n_joints, dtype=bool)
            p = self.model.posture(
                res.theta_rad, locked, tension_n=res.tension_n, at_stop=res.at_stop, slack=res.slack
            )
            self._draw_posture(p)
            with self._quietly():
                for j in range(rb.n_joints):
                    shown = round(math.degrees(self._theta[j]), 1)
                    if self.gui[f"J{j + 1} angle"].value != shown:
                        self.gui[f"J{j + 1} angle"].value = shown
            self.last_update_s = time.perf_counter() - t0
            self.gui["status"].content = routed_status_markdown(
                rb, self.routing, res, t_solve, self.last_update_s, steps
            )
            self.state = self.state.replace(theta_rad=res.theta_rad, locked=locked)
            return res


def segment_bends_deg(robot: Any, theta_rad: np.ndarray) -> list[dict[str, float]]:
    """Per segment (0-based list), the sum of its joint angles (deg) per axis group."""
    seg = np.asarray(robot.segment_index)
    axes = np.asarray(robot.axis_names)
    th = np.degrees(np.asarray(theta_rad, dtype=float))
    out = []
    for s in range(int(seg.max()) + 1):
        on = seg == s
        out.append(
            {a: float(th[on & (axes == a)].sum()) for a in ("x", "y") if (on & (axes == a)).any()}
        )
    return out


def coupling_lines(robot: Any, routing: Routing, res: Any) -> list[str]:
    """The coupling in words: each segment's bend; which bend with none of its own tendons
    pulling (see the module docstring)."""
    bends = segment_bends_deg(robot, res.theta_rad)
    planar = all(set(b) == {"x"} for b in bends)
    pulling = [
        s for s in range(len(bends)) if np.any(np.asarray(res.tension_n)[routing.of_segment(s)] > 0)
    ]

    def fmt(b: dict[str, float]) -> str:
        txt = ", ".join(f"{v:+.1f}°" + ("" if planar else f" ({a})") for a, v in b.items())
        return txt.replace("-", "−")

    lines = ["segment bends (Σθ): " + " · ".join(f"s{s + 1} {fmt(b)}" for s, b in enumerate(bends))]
    if not pulling:
        return lines
    who = " and ".join(str(s + 1) for s in pulling)
    who = f"segment {who}'s" if len(pulling) == 1 else f"segments {who}'s"
    for s, b in enumerate(bends):
        if s in pulling:
            continue
        moved = {a: v for a, v in b.items() if abs(v) > BEND_THRESHOLD_DEG}
        if moved:
            lines.append(
                f"**coupling**: segment {s + 1} bent by {fmt(moved)} while only {who} tendons pull"
            )
    return lines


def routed_status_markdown(
    robot: Any, routing: Routing, res: Any, t_solve: float, t_total: float, steps: int = 1
) -> str:
    if res.stiffness_eigenvalues:
        stab = (
            f"{'stable' if res.stable else '**unstable**'} (smallest stiffness eigenvalue "
            f"{min(res.stiffness_eigenvalues):.3g} N·m/rad)"
        )
    else:
        stab = "no free motion left (every joint on a stop): stable"
    pairs = list(zip(routing.names, res.tension_n, strict=True))
    pull = [f"{k} {v:.3g} N" for k, v in pairs if v > 0 and k not in res.slack]
    slack = [k for k, v in pairs if v <= 0 or k in res.slack]
    path = f" (the last of {steps} quasi-static steps from the last posture)" if steps > 1 else ""
    lines = [
        f"residual {res.residual_nm:.2g} N·m · {res.iterations} iterations{path}",
        stab,
        "at stop: " + (", ".join(f"J{j}" for j in res.at_stop) or "none"),
        "slack (no tension, drawn grey): " + (", ".join(slack) or "none"),
        "tensions: " + (", ".join(pull) or "none (every tendon slack)"),
        *coupling_lines(robot, routing, res),
        "tip (mm): " + ", ".join(f"{1e3 * v:.2f}" for v in res.tip_position_m),
        f"μ = {res.mu:g} · solve {1e3 * t_solve:.1f} ms, redraw total {1e3 * t_total:.1f} ms",
    ]
    return "  \n".join(lines)
