"""Video of a replay: MuJoCo's offscreen renderer, frames at a fixed rate, GIF or MP4.

The scenario's obstacles are added to the replay model as visual geoms (they take no part
in the dynamics; :mod:`rtrkit.sim.replay` measures clearance on the trajectory): spheres,
capsules and boxes as they are; a planar robot's discs, boxes and polygons (in the y-z
plane) as cylinders, boxes and edge capsules along x. The camera looks along −x at the
robot's plane (planar robots) or obliquely (spatial ones). Frames are taken from the
recorded trajectory by linear interpolation in time, ``speed`` seconds of replay per
second of video, plus the snaps in slow motion (:func:`frame_times`: a frame every
``slow_motion_deg`` of the fastest joint's travel, labelled "slow motion"); each is labelled
with the time, the step and the phase, in red where the robot overlaps an obstacle (the
collision model's clearance ≤ 0).

Speed (software rendering costs ~0.3 s a frame at 480×360 with MuJoCo's defaults): by
default the renderer draws no shadows, no floor reflection and no multisampling (5× less
per frame, the robot and obstacles drawn the same; ``shadows=True`` restores the old
look); a frame whose joint angles differ from the last rendered frame's by at most
``reuse_tol_deg`` (1e-3°, far below a pixel) reuses that render with its own label (the
demo's locks and waits: 67 of its 250 frames at 20 fps differ); and a GIF is encoded by
Pillow with one palette for all frames (taken from a sample of them) instead of a
palette per frame (20× less). ``benchmarks/run.py simulate`` measures each.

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

FloatArray = NDArray[np.float64]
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


#: Slow motion (:func:`frame_times`): a frame at least every this many degrees of the
#: fastest joint's travel, so that a snap (over in a tenth of a second at 500-2300 °/s)
#: shows its swing and overshoot instead of one or two frames.
SLOW_MOTION_DEG = 3.0


def frame_times(
    result: ReplayResult,
    *,
    fps: float = 20.0,
    speed: float = 1.0,
    slow_motion_deg: float = SLOW_MOTION_DEG,
) -> tuple[FloatArray, NDArray[np.bool_]]:
    """(times (F,) s of the replay, slow (F,)): the video's frames. One every ``speed /
    fps`` seconds of the replay, and, where the joints move faster than that shows
    (``slow_motion_deg`` > 0), one each time the largest single-joint travel along the
    replay passes another multiple of ``slow_motion_deg``: the video slows down there
    (``slow`` marks those frames; each is shown for one frame period)."""
    tr = result.trajectory
    t0, t1 = float(tr.time_s[0]), float(tr.time_s[-1])
    n_frames = max(2, math.floor((t1 - t0) / speed * fps) + 1)
    grid = t0 + np.arange(n_frames) * speed / fps
    grid = grid[grid <= t1 + 1e-12]
    if not slow_motion_deg > 0:
        return grid, np.zeros(grid.size, dtype=bool)
    th = np.asarray(tr.theta_rad, dtype=float)
    travel = np.concatenate([[0.0], np.cumsum(np.abs(np.diff(th, axis=0)).max(axis=1))])
    bins = np.floor(travel / math.radians(slow_motion_deg))
    cross = np.asarray(tr.time_s, dtype=float)[1:][np.diff(bins) != 0]
    # only where the regular frames would leave a gap of more than one bin
    at = np.searchsorted(grid, cross)
    lo = grid[np.clip(at - 1, 0, grid.size - 1)]
    hi = grid[np.clip(at, 0, grid.size - 1)]
    ti = np.interp(cross, tr.time_s, travel)
    gap = np.interp(hi, tr.time_s, travel) - np.interp(lo, tr.time_s, travel)
    extra = cross[(gap > math.radians(slow_motion_deg)) & (ti > 0)]
    times = np.union1d(grid, extra)
    slow = np.isin(times, extra)
    return times, slow


def write_video(
    result: ReplayResult,
    path: str | Path,
    *,
    fps: float = 20.0,
    speed: float = 1.0,
    width: int = 480,
    height: int = 360,
    on_frame: Callable[[], None] | None = None,
    shadows: bool = False,
    reuse_tol_deg: float = 1e-3,
    slow_motion_deg: float = SLOW_MOTION_DEG,
) -> Path:
    """Render ``result`` to ``path`` (``.gif`` or ``.mp4``); returns the path.

    ``speed``: replay seconds per video second (0.25 = four times slower). ``shadows``:
    MuJoCo's shadows, floor reflection and 4× multisampling (5× slower in software).
    ``reuse_tol_deg``: a frame whose angles are within this of the last rendered frame's
    reuses its render (0: render every frame). ``slow_motion_deg``: the snaps in slow
    motion (:func:`frame_times`; 0: real time throughout, ``speed`` permitting)."""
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
    t0 = float(tr.time_s[0])
    times, slow = frame_times(result, fps=fps, speed=speed, slow_motion_deg=slow_motion_deg)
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
    if not shadows:
        fast_visuals(model.model)
    reuse_tol_rad = math.radians(max(float(reuse_tol_deg), 0.0))
    try:
        cam = model.model.camera("view").id
        frames: list[Any] = []
        img: NDArray[np.uint8] | None = None
        img_theta = thetas[0]
        for k, (t, th) in enumerate(zip(times, thetas, strict=True)):
            if img is None or float(np.max(np.abs(th - img_theta))) > reuse_tol_rad:
                try:
                    img = model.render(th, width=width, height=height, camera=cam)
                except Exception as exc:  # the GL back end is missing or unusable
                    raise CommandError(
                        f"MuJoCo cannot render offscreen ({type(exc).__name__}: {exc}); on a "
                        "headless Linux machine install libosmesa6 and set MUJOCO_GL=osmesa "
                        "before Python starts"
                    ) from None
                img_theta = th
            assert img is not None
            p = tr.phases[int(tr.phase[max(int(phase_at[k]), 0)])]
            label = f"t = {t - t0:6.2f} s   step {p.step}   {p.kind}"
            if slow[k]:
                label += "   slow motion"
            if touching[k]:
                label += "   IN CONTACT WITH AN OBSTACLE"
            frames.append(_label(img, label, bool(touching[k])))
            if on_frame is not None:
                on_frame()
    finally:
        model.close()
    if suffix == ".gif":
        save_gif(out, frames, fps=fps)
    else:
        imageio.mimsave(out, frames, fps=fps, macro_block_size=8)
    return out


def fast_visuals(mj_model: Any) -> None:
    """No shadows, floor reflection or multisampling on ``mj_model`` (before its renderer is
    made): what costs most in software rendering and shows least of the motion."""
    mj_model.vis.quality.offsamples = 0
    mj_model.light_castshadow[:] = 0
    mj_model.mat_reflectance[:] = 0.0


def save_gif(path: Path, frames: list[Any], *, fps: float, sample: int = 8) -> None:
    """Write ``frames`` (RGB arrays) as a looping GIF with one 256-colour palette for all,
    taken by median cut from ``sample`` frames spread over the video, each frame mapped to it
    without dithering (a per-frame palette costs ~20× more and flickers)."""
    from PIL import Image

    pil = [Image.fromarray(np.ascontiguousarray(f)) for f in frames]
    pick = np.unique(np.linspace(0, len(pil) - 1, min(sample, len(pil))).round().astype(int))
    # the red label of a frame in contact must keep its colour even when no sample shows it
    swatch = np.zeros((8, pil[0].width, 3), np.uint8)
    swatch[:, : pil[0].width // 2] = (220, 40, 40)
    swatch[:, pil[0].width // 2 :] = (255, 255, 255)
    mosaic = Image.fromarray(np.concatenate([np.asarray(pil[i]) for i in pick] + [swatch]))
    palette = mosaic.quantize(colors=256, method=Image.Quantize.MEDIANCUT)
    quant = [p.quantize(palette=palette, dither=Image.Dither.NONE) for p in pil]
    duration_ms = max(20, round(1000.0 / fps / 10) * 10)  # GIF delays are in 1/100 s
    quant[0].save(
        path, save_all=True, append_images=quant[1:], duration=duration_ms, loop=0, optimize=False
    )


def frame_count(
    result: ReplayResult,
    *,
    fps: float = 20.0,
    speed: float = 1.0,
    slow_motion_deg: float = SLOW_MOTION_DEG,
) -> int:
    """How many frames :func:`write_video` renders (for progress bars)."""
    return int(frame_times(result, fps=fps, speed=speed, slow_motion_deg=slow_motion_deg)[0].size)
