"""Video of a replay: MuJoCo's offscreen renderer, frames at a fixed rate, GIF or MP4.

The scenario's obstacles are added to the replay model as visual geoms (they take no part
in the dynamics; :mod:`rtrkit.sim.replay` measures clearance on the trajectory): spheres,
capsules and boxes as they are; a planar robot's discs, boxes and polygons (in the y-z
plane) as cylinders, boxes and edge capsules along x. The camera looks along −x at the
robot's plane (planar robots) or obliquely (spatial ones). Frames are taken from the
recorded trajectory by linear interpolation in time, ``speed`` seconds of replay per
second of video; each is labelled with the time, the step and the phase, in red where the
robot overlaps an obstacle (the collision model's clearance ≤ 0).

Headless machines: MuJoCo picks its OpenGL back end from ``MUJOCO_GL`` when it is first
imported; ``rtr simulate`` sets ``MUJOCO_GL=osmesa`` (software, Debian's ``libosmesa6``)
unless the variable is set. The renderer is closed explicitly (its destructor at
interpreter exit can otherwise print a traceback).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rtrkit.export.sim import ReplayModel, offscreen_gl_problem
from rtrkit.model.errors import CommandError
from rtrkit.planning.collision import Box2D, Box3D, Capsule, Circle, Polygon, Sphere
from rtrkit.planning.scenario import Scenario
from rtrkit.sim.replay import ReplayResult, simulate_theta_at

OBSTACLE_RGBA = "0.85 0.45 0.2 0.55"


def _f(x: float) -> str:
    return f"{x:.9g}"


def obstacle_geoms(scenario: Scenario) -> str:
    """MJCF ``<geom>`` lines (visual only) for the scenario's obstacles."""
    half = scenario.robot.total_length_m * 0.6  # depth of planar obstacles along x
    out: list[str] = []
    common = f'contype="0" conaffinity="0" rgba="{OBSTACLE_RGBA}"'
    for ob in scenario.obstacles:
        if isinstance(ob, Sphere):
            c = ob.centre_m
            out.append(
                f'    <geom type="sphere" pos="{_f(c[0])} {_f(c[1])} {_f(c[2])}" '
                f'size="{_f(ob.radius_m)}" {common}/>'
            )
        elif isinstance(ob, Capsule):
            a, b = ob.a_m, ob.b_m
            out.append(
                f'    <geom type="capsule" fromto="{" ".join(_f(v) for v in (*a, *b))}" '
                f'size="{_f(ob.radius_m)}" {common}/>'
            )
        elif isinstance(ob, Box3D):
            c, s = ob.centre_m, ob.size_m
            out.append(
                f'    <geom type="box" pos="{_f(c[0])} {_f(c[1])} {_f(c[2])}" '
                f'size="{_f(s[0] / 2)} {_f(s[1] / 2)} {_f(s[2] / 2)}" {common}/>'
            )
        elif isinstance(ob, Circle):
            y, z = ob.centre_m
            out.append(
                f'    <geom type="cylinder" fromto="{_f(-half)} {_f(y)} {_f(z)} {_f(half)} {_f(y)} '
                f'{_f(z)}" size="{_f(ob.radius_m)}" {common}/>'
            )
        elif isinstance(ob, Box2D):
            y, z = ob.centre_m
            sy, sz = ob.size_m
            out.append(
                f'    <geom type="box" pos="0 {_f(y)} {_f(z)}" euler="{_f(ob.angle_rad)} 0 0" '
                f'size="{_f(half)} {_f(sy / 2)} {_f(sz / 2)}" {common}/>'
            )
        elif isinstance(ob, Polygon):
            v = ob.vertices()
            w = 0.0005
            for p, q in zip(v, np.roll(v, -1, axis=0), strict=True):
                out.append(
                    f'    <geom type="capsule" fromto="0 {_f(p[0])} {_f(p[1])} 0 {_f(q[0])} '
                    f'{_f(q[1])}" size="{_f(w)}" {common}/>'
                )
    return "\n".join(out)


def camera_xml(scenario: Scenario) -> str:
    """A fixed camera ``view`` framing the robot and the obstacles."""
    rb = scenario.robot
    length = rb.total_length_m
    target = np.array([0.0, 0.0, 0.5 * length])
    if rb.is_planar:
        pos = target + np.array([1.9 * length, 0.0, 0.15 * length])
    else:
        pos = target + length * np.array([1.3, -0.9, 0.5])
    fwd = target - pos
    fwd /= np.linalg.norm(fwd)
    right = np.cross(fwd, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, fwd)
    xy = " ".join(_f(v) for v in (*right, *up))
    return f'    <camera name="view" pos="{" ".join(_f(v) for v in pos)}" xyaxes="{xy}" fovy="45"/>'


def _label(frame: NDArray[np.uint8], text: str, alarm: bool = False) -> NDArray[np.uint8]:
    from PIL import Image, ImageDraw

    img = Image.fromarray(frame)
    draw = ImageDraw.Draw(img)
    draw.rectangle([0, 0, img.width, 18], fill=(220, 40, 40) if alarm else (255, 255, 255))
    draw.text((6, 3), text, fill=(255, 255, 255) if alarm else (0, 0, 0))
    return np.asarray(img)


def check_video_settings(*, fps: float, speed: float) -> None:
    """Raise :class:`CommandError` naming ``fps`` or ``speed`` when out of range."""
    if not (0 < fps <= 120):
        raise CommandError(f"fps is {fps}; valid range (0, 120]")
    if not (0 < speed <= 100):
        raise CommandError(f"speed is {speed}; valid range (0, 100]")


def write_video(
    result: ReplayResult,
    path: str | Path,
    *,
    fps: float = 20.0,
    speed: float = 1.0,
    width: int = 480,
    height: int = 360,
    on_frame: Callable[[], None] | None = None,
) -> Path:
    """Render ``result`` to ``path`` (``.gif`` or ``.mp4``); returns the path.

    ``speed``: replay seconds per video second (0.25 = four times slower)."""
    out = Path(path)
    suffix = out.suffix.lower()
    if suffix not in (".gif", ".mp4"):
        raise CommandError(f"video file {str(out)!r}: give a .gif or .mp4 name")
    check_video_settings(fps=fps, speed=speed)
    try:
        import imageio.v2 as imageio
    except ImportError:  # pragma: no cover - depends on the environment
        raise CommandError("imageio is not installed (pip install 'rtrkit[anim]')") from None
    if suffix == ".mp4":
        try:
            import imageio_ffmpeg  # noqa: F401
        except ImportError:  # pragma: no cover - depends on the environment
            raise CommandError(
                "writing .mp4 needs imageio-ffmpeg (pip install 'rtrkit[sim]'); or give a .gif name"
            ) from None
    sc = result.plan.scenario
    tr = result.trajectory
    t0, t1 = float(tr.time_s[0]), float(tr.time_s[-1])
    n_frames = max(2, math.floor((t1 - t0) / speed * fps) + 1)
    times = t0 + np.arange(n_frames) * speed / fps
    times = times[times <= t1 + 1e-12]
    thetas = simulate_theta_at(tr, times)
    phase_at = np.searchsorted(tr.time_s, times, side="right") - 1
    touching = (
        sc.model.min_clearance(thetas) <= 0.0 if sc.obstacles else np.zeros(len(thetas), bool)
    )
    extra = obstacle_geoms(sc) + "\n" + camera_xml(sc)
    problem = offscreen_gl_problem()
    if problem is not None:
        raise CommandError(f"MuJoCo cannot render offscreen: {problem}")
    out.parent.mkdir(parents=True, exist_ok=True)
    model = ReplayModel(sc.robot, theta_rad=sc.start.theta_rad, extra_worldbody=extra)
    try:
        cam = model.model.camera("view").id
        frames: list[Any] = []
        for k, (t, th) in enumerate(zip(times, thetas, strict=True)):
            try:
                img = model.render(th, width=width, height=height, camera=cam)
            except Exception as exc:  # the GL back end is missing or unusable
                raise CommandError(
                    f"MuJoCo cannot render offscreen ({type(exc).__name__}: {exc}); on a headless "
                    "Linux machine install libosmesa6 and set MUJOCO_GL=osmesa before Python starts"
                ) from None
            p = tr.phases[int(tr.phase[max(int(phase_at[k]), 0)])]
            label = f"t = {t - t0:6.2f} s   step {p.step}   {p.kind}"
            if touching[k]:
                label += "   IN CONTACT WITH AN OBSTACLE"
            frames.append(_label(img, label, bool(touching[k])))
            if on_frame is not None:
                on_frame()
    finally:
        model.close()
    if suffix == ".gif":
        imageio.mimsave(out, frames, duration=1.0 / fps, loop=0)
    else:
        imageio.mimsave(out, frames, fps=fps, macro_block_size=8)
    return out


def frame_count(result: ReplayResult, *, fps: float = 20.0, speed: float = 1.0) -> int:
    """How many frames :func:`write_video` renders (for progress bars)."""
    tr = result.trajectory
    return max(2, math.floor((tr.time_s[-1] - tr.time_s[0]) / speed * fps) + 1)
