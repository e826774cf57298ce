"""MuJoCo replay benchmark: speed against real time, the demo's per-step table, and the
six built-in plans' settled postures against the μ = 0 statics.

* **Speed**: the demo plan (obstacle-avoidance on paper-prototype) replayed at the default
  time step; simulated seconds per wall-clock second (> 1: faster than real time), with,
  side by side in the same process, a bare ``mj_step`` loop over the same number of steps
  on the same model (the engine's own cost: recording, profiles, lock toggles).
* **Per-step table** of the demo (the README's).
* **Statics agreement** (the issue's check, all six built-in plans; the test suite runs
  a subset): μ = 0, bends slowed ×5, every step's settled posture against the μ = 0 statics
  re-simulation; largest deviation per plan (target < 0.05°).
* **Video** (issue 24; needs an offscreen renderer, osmesa where ``MUJOCO_GL`` is unset):
  the demo's GIF at the default 20 fps and 480×360, each speed-up measured on its own,
  side by side on the same replay: render time per frame with MuJoCo's default visuals
  (shadows, floor reflection, 4× multisampling) against the fast ones; how many of the
  frames are rendered once still frames reuse their render; the GIF encoded by imageio's
  per-frame palette against one shared palette (same frames); and the whole
  ``write_video`` as before (default visuals, every frame rendered, imageio) against now.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np


def _bare_steps(robot: Any, steps: int) -> float:
    """Seconds for ``steps`` plain mj_step calls on the replay model (all joints free)."""
    from rtrkit.export.sim import ReplayModel

    m = ReplayModel(robot, locked=np.zeros(robot.n_joints, dtype=bool))
    mj = m._mj
    t0 = time.perf_counter()
    mj.mj_step(m.model, m.data, nstep=steps)
    return time.perf_counter() - t0


def bench_video(result: Any, sample: int = 30) -> dict[str, Any] | None:
    """The video speed-ups one by one (module docstring); None without a renderer."""
    import ctypes.util
    import os
    import tempfile
    from pathlib import Path

    if ctypes.util.find_library("OSMesa"):
        os.environ.setdefault("MUJOCO_GL", "osmesa")
    from rtrkit.export.sim import ReplayModel, offscreen_gl_problem
    from rtrkit.sim import video
    from rtrkit.sim.replay import simulate_theta_at

    if offscreen_gl_problem() is not None:
        print(f"video: skipped ({offscreen_gl_problem()})")
        return None
    import imageio.v2 as imageio

    sc, tr = result.plan.scenario, result.trajectory
    times = np.arange(tr.time_s[0], tr.time_s[-1] + 1e-12, 1.0 / 20.0)
    thetas = simulate_theta_at(tr, times)
    extra = video.obstacle_geoms(sc) + "\n" + video.camera_xml(sc)
    per_frame = {}
    frames: list[Any] = []
    for label, fast in (("default visuals", False), ("fast visuals", True)):
        m = ReplayModel(sc.robot, theta_rad=sc.start.theta_rad, extra_worldbody=extra)
        if fast:
            video.fast_visuals(m.model)
        cam = m.model.camera("view").id
        m.render(thetas[0], camera=cam)
        pick = np.linspace(0, len(thetas) - 1, sample).round().astype(int)
        t0 = time.perf_counter()
        frames = [m.render(thetas[i], camera=cam) for i in pick]
        per_frame[label] = (time.perf_counter() - t0) / sample
        m.close()
    d = np.abs(np.diff(thetas, axis=0)).max(axis=1)
    rendered, last = 1, thetas[0]
    for th in thetas[1:]:  # as write_video counts: against the last rendered frame
        if np.abs(th - last).max() > np.radians(1e-3):
            rendered, last = rendered + 1, th
    frames = (frames * (len(thetas) // len(frames) + 1))[: len(thetas)]
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        imageio.mimsave(Path(tmp) / "a.gif", frames, duration=0.05, loop=0)
        t_imageio = time.perf_counter() - t0
        t0 = time.perf_counter()
        video.save_gif(Path(tmp) / "b.gif", frames, fps=20)
        t_shared = time.perf_counter() - t0
        t0 = time.perf_counter()
        video.write_video(result, Path(tmp) / "now.gif")
        t_now = time.perf_counter() - t0
    before = len(thetas) * per_frame["default visuals"] + t_imageio
    out = {
        "frames": len(thetas),
        "render_s_per_frame": per_frame,
        "render_ratio": per_frame["default visuals"] / per_frame["fast visuals"],
        "frames_rendered_with_reuse": rendered,
        "frames_moving_over_1e-6_deg": int((d > np.radians(1e-6)).sum()) + 1,
        "encode_imageio_s": t_imageio,
        "encode_shared_palette_s": t_shared,
        "write_video_now_s": t_now,
        "before_estimate_s": before,
    }
    print(
        f"video ({len(thetas)} frames at 20 fps, 480x360): render {per_frame['default visuals'] * 1e3:.0f}"
        f" ms/frame default visuals, {per_frame['fast visuals'] * 1e3:.0f} ms fast "
        f"({out['render_ratio']:.1f}x); {rendered} of {len(thetas)} frames rendered with reuse; "
        f"GIF encoding {t_imageio:.2f} s imageio vs {t_shared:.2f} s shared palette "
        f"({t_imageio / t_shared:.0f}x); write_video now {t_now:.2f} s against "
        f"{before:.1f} s before (frames x default render + imageio: {before / t_now:.1f}x)"
    )
    return out


def main() -> dict[str, Any]:
    from rtrkit.planning.planner import plan
    from rtrkit.planning.resimulate import resimulate
    from rtrkit.planning.scenario import SCENARIOS, demo_scenario
    from rtrkit.sim.replay import ReplayOptions, replay

    demo = plan(demo_scenario(), statics=False)
    resimulate(demo, mu=0.0)  # JIT warm-up of the statics
    best = None
    for _ in range(3):
        r = replay(demo)
        if best is None or r.trajectory.wall_time_s < best.trajectory.wall_time_s:
            best = r
    assert best is not None
    tr = best.trajectory
    n_steps = round(best.simulated_time_s / tr.timestep_s)
    bare = min(_bare_steps(demo.scenario.robot, n_steps) for _ in range(3))
    print(
        f"demo replay: {best.simulated_time_s:.2f} s simulated in {tr.wall_time_s:.3f} s wall "
        f"= {best.realtime_ratio:.1f}x real time (time step {tr.timestep_s:g} s); bare mj_step "
        f"loop over {n_steps} steps: {bare:.3f} s (engine / bare = {tr.wall_time_s / bare:.2f})"
    )
    print(
        f"{'step':>4s} {'unlock':>7s} {'dev°':>8s} {'peak°/s':>8s} {'over°':>7s} "
        f"{'settle s':>8s} {'drift°':>8s} {'qs mm':>7s} {'dyn mm':>7s}  flag"
    )
    table = []
    for s in best.steps:
        settle = s["snap_settling_time_s"]
        row = (
            f"{s['step']:4d} {','.join(map(str, s['unlock'])):>7s} {s['max_deviation_deg']:8.4f} "
            f"{s['peak_speed_deg_s']:8.0f} {s['overshoot_deg']:7.2f} "
            f"{'moving' if settle is None else f'{settle:.2f}':>8s} {s['lock_drift_deg']:8.4f} "
            f"{s['quasi_static_min_clearance_m'] * 1e3:7.2f} {s['min_clearance_m'] * 1e3:7.2f}  "
            f"{'DYNAMIC COLLISION' if s['dynamic_collision'] else 'ok'}"
        )
        print(row)
        table.append(row)
    rows = []
    for name in SCENARIOS:
        p = plan(name, statics=False)
        ref = resimulate(p, mu=0.0).statics
        t0 = time.perf_counter()
        r = replay(p, ReplayOptions(bend_slowdown=5.0))
        wall = time.perf_counter() - t0
        dev = max(
            float(np.abs(np.asarray(s["theta_deg"]) - np.asarray(q["theta_deg"])).max())
            for s, q in zip(r.steps, ref["steps"], strict=True)
        )
        rows.append(
            {
                "scenario": name,
                "steps": len(p.steps),
                "max_deviation_deg": dev,
                "simulated_s": r.simulated_time_s,
                "wall_s": wall,
                "realtime_ratio": r.realtime_ratio,
                "max_lock_drift_deg": max(s["lock_drift_deg"] for s in r.steps),
                "dynamic_collision_steps": r.flagged_steps,
            }
        )
        print(
            f"{name:22s} steps {len(p.steps)}  max |replay - statics| {dev:.5f}°  "
            f"{r.simulated_time_s:6.2f} s sim in {wall:5.2f} s  lock drift "
            f"{rows[-1]['max_lock_drift_deg']:.4f}°  dynamic collisions {r.flagged_steps}"
        )
    vid = bench_video(best)
    worst = max(r["max_deviation_deg"] for r in rows)
    summary = [
        f"replay of the demo: {best.realtime_ratio:.1f}x real time ({best.simulated_time_s:.1f} s "
        f"in {tr.wall_time_s:.2f} s); engine / bare mj_step loop = {tr.wall_time_s / bare:.2f}",
        f"settled postures vs mu = 0 statics (bends x5 slower), all six plans: worst {worst:.5f}° "
        "(target < 0.05°)",
        "demo dynamic collisions at steps " + str(best.flagged_steps),
    ]
    if vid is not None:
        summary.append(
            f"demo GIF (20 fps, 480x360): write_video {vid['write_video_now_s']:.2f} s, "
            f"{vid['before_estimate_s'] / vid['write_video_now_s']:.1f}x less than before; "
            f"render {vid['render_ratio']:.1f}x, {vid['frames_rendered_with_reuse']}/"
            f"{vid['frames']} frames rendered, encoding "
            f"{vid['encode_imageio_s'] / vid['encode_shared_palette_s']:.0f}x"
        )
    return {
        "realtime_ratio": best.realtime_ratio,
        "engine_over_bare": tr.wall_time_s / bare,
        "demo_table": table,
        "video": vid,
        "rows": rows,
        "summary": summary,
    }


if __name__ == "__main__":
    main()
