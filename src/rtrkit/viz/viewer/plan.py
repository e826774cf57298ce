"""The viewer's controls for a plan: the timeline on the pack's clock, play, the phase.

A time slider over :class:`rtrkit.viz.viewer.timeline.Timeline` (the motor program's clock), a
play / pause button (real time × a speed slider, in a thread of its own), the phase
("step 2/4: lock J7"), the swept tip path, and when the plan has a statics re-simulation a
translucent red ghost of the predicted posture after the last completed step (the
re-simulation records the ends of steps only) with its largest deviation from the ideal.
The tendons carry the ideal model's holding tensions. A plan folder with ``motion.json``
(the plan's MuJoCo replay, :mod:`rtrkit.sim.motion`) is drawn as replayed: the joint
angles and lock states of the replay at each time, so the snaps swing; the phase and the
ghost stay the timeline's.
"""

from __future__ import annotations

import threading
import time

import numpy as np

from rtrkit.model.kinematics import link_frames, tip_pose_batch
from rtrkit.viz.viewer.draw import SceneDrawing
from rtrkit.viz.viewer.scene import GHOST_RGB, TIP_PATH_RGB, wxyz_from_matrix
from rtrkit.viz.viewer.target import ViewTarget


class PlanControls(SceneDrawing):
    """The timeline of a plan target."""

    _time: float
    shown_theta_rad: np.ndarray | None = None
    """the joint angles drawn last (the replayed motion's where the plan has one)"""
    _playing: threading.Event
    _play_thread: threading.Thread | None

    def _build_plan_gui(self) -> None:
        tl = self.target.timeline
        assert tl is not None  # a plan target always has one (ViewTarget)
        gui = self.server.gui
        rb = self.robot
        motion = self.target.motion
        path = tl.sample(600) if motion is None else motion.theta_rad
        tips, _ = tip_pose_batch(rb, path)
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
            if self.target.motion is not None:  # the replayed motion: the snaps' swing
                theta, locked, _, _ = self.target.motion.at(t)
            self.shown_theta_rad = np.array(theta, dtype=float)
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
            if self.target.motion is not None:
                text += " (MuJoCo replay)"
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


def _plan_markdown(target: ViewTarget) -> str:
    tl = target.timeline
    assert tl is not None
    out = [
        f"**{target.name}** on {target.robot.name}: {int(tl.step.max())} steps, "
        f"{tl.total_time_s:.2f} s on the pack"
    ]
    if target.motion is not None:
        out.append(
            "motion: the MuJoCo replay (motion.json; joint damping "
            f"{target.motion.joint_damping_nms_per_rad:g} N·m·s/rad): the snaps swing"
        )
    else:
        out.append("motion: the planner's model (snaps as jumps to equilibrium; no motion.json)")
    st = target.statics
    if st is not None:
        out.append(
            f"statics re-simulation (μ = {st.get('mu', float('nan')):g}): largest predicted "
            f"deviation {st.get('max_deviation_deg', float('nan')):.2f}°"
        )
    else:
        out.append("no statics re-simulation in this plan")
    return "  \n".join(out)
