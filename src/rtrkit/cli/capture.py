"""``rtr capture``: run the calibration experiments on the pack and record them with a tracker.

For each experiment of EXPERIMENTS.yaml: the pack brings the locks to the condition (its
lock and unlock windings), the person at the bench hangs the loads (prompted, confirmed
with Enter, or ``--yes``), the capture waits until the tracked posture has settled (the
markers' velocity, a straight-line fit over ``--settle-window`` seconds, below
``--settle-mm-s``), records ``--frames`` frames and checks them (every name there,
positions a tracker can see, timestamps in order, the markers fitting the robot), then
writes the measurement folder ``rtr calibrate`` reads (docs/calibration.md), the raw
stream beside it (``raw/``) and, with ``--rate``, each condition's time series
(``series/``). An experiment of ``kind: snap`` is recorded through the unlock instead:
from the settled pre-snap condition, the pack's unlock winding during the recording, the
unlock's instant ``snap.at_s`` on the tracker's clock (the pack's SWITCH event, mapped by
the frames' receipt), ``duration_s`` after it: a snap the dynamics fit reads
(docs/capture.md#snaps). The folder is written under a temporary name and renamed when complete:
a capture that stops leaves no folder that looks complete. docs/capture.md.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any, Literal

import numpy as np
import typer
from pydantic import Field

from rtrkit.cli._app import app
from rtrkit.model.errors import CommandError
from rtrkit.model.spec import FrozenSpec

if TYPE_CHECKING:
    from rtrkit.analysis.calibration.measurements import ConditionSpec
    from rtrkit.model.robot import Robot
    from rtrkit.pack.driver import Pack
    from rtrkit.pack.recording import McapRecorder
    from rtrkit.pack.tracker import TrackerFrame, TrackerSource
    from rtrkit.pack.tracker.layout import TrackerLayout

__all__ = ["CaptureOptions", "CaptureResult", "capture", "load_capture_spec"]


#: frames after which a name the stream has never carried stops the capture
NEVER_SEEN_FRAMES = 10


class CaptureError(CommandError):
    """A bad stream or a capture that cannot go on: one line, exit 2."""


# ---- the experiments file ------------------------------------------------------------------


#: tracker seconds recorded before a snap's unlock is commanded (the settled start angle,
#: and the frames that map the host's clock to the tracker's)
SNAP_PRE_S = 0.2
#: a snap's recording after the unlock when the experiment gives no duration_s, s
SNAP_DURATION_S = 1.0


def _spec_models() -> type[FrozenSpec]:
    from pydantic import model_validator

    from rtrkit.analysis.calibration.measurements import ConditionSpec as _Condition
    from rtrkit.analysis.calibration.measurements import SnapSpec
    from rtrkit.pack.tracker.layout import TrackerLayout as _Layout

    class CaptureExperiment(_Condition):
        """A capture's experiment: a posture (the statics fit), or a snap (the dynamics
        fit): ``locked`` the locks before the unlock, ``snap.unlock`` the joints the pack
        unlocks, ``rate_hz`` the series' rate, ``duration_s`` recorded after the unlock;
        ``snap.at_s`` is not given: the capture records it."""

        kind: Literal["posture", "snap"] = "posture"
        rate_hz: float | None = Field(default=None, gt=0, le=100000)
        snap: SnapSpec | None = None
        duration_s: float | None = Field(default=None, gt=0, le=600)

        @model_validator(mode="after")
        def _kind(self) -> Any:
            if self.kind == "snap":
                if self.snap is None or self.rate_hz is None:
                    raise ValueError(
                        f"experiment {self.id!r} is a snap: give snap: {{unlock: [joint]}} and "
                        "rate_hz (the series' rate, Hz)"
                    )
                if "at_s" in self.snap.model_fields_set:
                    raise ValueError(
                        f"experiment {self.id!r}: snap.at_s is recorded by rtr capture (the "
                        "pack's SWITCH on the tracker's clock); leave it out"
                    )
                if self.snap.displacement_m:
                    raise ValueError(
                        f"experiment {self.id!r}: snap.displacement_m: rtr capture holds "
                        "tensions only (hung weights); leave it out"
                    )
                if self.payload is not None:
                    raise ValueError(
                        f"experiment {self.id!r}: a snap with a payload; the dynamics fit "
                        "models snaps without one"
                    )
            elif self.snap is not None or self.rate_hz is not None or self.duration_s is not None:
                raise ValueError(
                    f"experiment {self.id!r}: snap, rate_hz and duration_s belong to kind: "
                    "snap (this one is a posture)"
                )
            return self

    class CaptureSpec(FrozenSpec):
        robot: str = Field(min_length=1, description="robot preset or file, relative to this file")
        tracker: TrackerLayout = Field(description="the tracker's names on the links")
        tracker_to_base: Literal["estimate"] | list[list[float]] = "estimate"
        experiments: list[CaptureExperiment] = Field(min_length=1)

    CaptureSpec.model_rebuild(
        _types_namespace={"TrackerLayout": _Layout, "CaptureExperiment": CaptureExperiment}
    )
    return CaptureSpec


@dataclass(frozen=True)
class LoadedSpec:
    path: Path
    robot: Robot
    robot_ref: str
    layout: TrackerLayout
    tracker_to_base: Any
    experiments: list[ConditionSpec]


def load_capture_spec(path: str | Path) -> LoadedSpec:
    """Read and check an ``rtr capture`` experiments file (docs/capture.md)."""
    from pydantic import ValidationError

    from rtrkit.analysis.calibration.errors import MeasurementFileError
    from rtrkit.analysis.calibration.measurements import _parse_yaml, _spec_error, _yaml_line
    from rtrkit.model.errors import RobotFileError
    from rtrkit.model.robot import Robot

    p = Path(path)
    src = str(p)
    if not p.is_file():
        raise MeasurementFileError("not found (rtr capture EXPERIMENTS.yaml)", source=src)
    root, data = _parse_yaml(p.read_text(encoding="utf-8"), src, whole_message=True)
    if not isinstance(data, dict):
        raise MeasurementFileError(
            "expected a mapping with robot, tracker, experiments", source=src, row=1
        )
    try:
        spec: Any = _spec_models().model_validate(data)
    except ValidationError as exc:
        raise _spec_error(exc, src, root) from None
    cand = p.parent / spec.robot
    try:
        robot = Robot.load(cand if cand.is_file() else spec.robot)
    except RobotFileError as exc:
        raise MeasurementFileError(
            f"robot {spec.robot!r}: {exc}",
            source=src,
            row=_yaml_line(root, ("robot",)),
            field="robot",
        ) from None
    n = robot.n_joints
    layout = spec.tracker
    if not layout.names:
        raise MeasurementFileError(
            "no points and no tools: name the markers or tools the tracker sees",
            source=src,
            row=_yaml_line(root, ("tracker",)),
            field="tracker",
        )
    for sec in ("points", "tools"):
        for name, item in getattr(layout, sec).items():
            if item.link > n:
                raise MeasurementFileError(
                    f"link {item.link} does not exist; {robot.name} has links 0 (base)..{n}",
                    source=src,
                    row=_yaml_line(root, ("tracker", sec, name, "link")),
                    field=f"tracker.{sec}.{name}.link",
                )
    links = layout.by_link()
    missing = [lk for lk in range(1, n + 1) if lk not in links]
    if missing:
        raise MeasurementFileError(
            f"link {missing[0]} has no marker and no tool; every link 1..{n} needs one for its "
            "joint angle to be measured",
            source=src,
            row=_yaml_line(root, ("tracker",)),
            field="tracker",
        )
    if spec.tracker_to_base == "estimate":
        base_pts = [nm for nm in links.get(0, []) if nm in layout.points]
        if not any(nm in layout.tools for nm in links.get(0, [])) and len(base_pts) < 3:
            raise MeasurementFileError(
                f"{len(base_pts)} base (link 0) markers and no base tool; tracker_to_base: "
                "estimate needs >= 3 base markers not on one line, or a tool on the base",
                source=src,
                row=_yaml_line(root, ("tracker",)),
                field="tracker",
            )
    for i, e in enumerate(spec.experiments):
        for j, a in e.locked.items():
            if not 1 <= j <= n:
                raise MeasurementFileError(
                    f"joint {j} does not exist; {robot.name} has joints 1..{n}",
                    source=src,
                    row=_yaml_line(root, ("experiments", i, "locked", j)),
                    field=f"experiments[{i}].locked.{j}",
                )
            if abs(a) > 1e-9:
                raise MeasurementFileError(
                    f"lock angle {a}° of joint {j}: rtr capture locks a joint where it stands "
                    "with no load (0°, straight); other lock angles need a bend first, which it "
                    "does not do yet",
                    source=src,
                    row=_yaml_line(root, ("experiments", i, "locked", j)),
                    field=f"experiments[{i}].locked.{j}",
                )
        snap = getattr(e, "snap", None)
        for j in snap.unlock if snap is not None else []:
            if j not in e.locked:
                raise MeasurementFileError(
                    f"snap.unlock joint {j} is not in locked ({sorted(e.locked)}): a snap "
                    "unlocks a joint locked before it",
                    source=src,
                    row=_yaml_line(root, ("experiments", i, "snap", "unlock")),
                    field=f"experiments[{i}].snap.unlock",
                )
    ids = [e.id for e in spec.experiments]
    dup = next((x for x in ids if ids.count(x) > 1), None)
    if dup is not None:
        raise MeasurementFileError(f"experiment id {dup!r} appears twice", source=src)
    ref = spec.robot if not cand.is_file() else str(cand.resolve())
    return LoadedSpec(p, robot, ref, layout, spec.tracker_to_base, list(spec.experiments))


# ---- options and results ---------------------------------------------------------------------


@dataclass(frozen=True)
class CaptureOptions:
    frames: int = 50
    settle_mm_s: float = 2.0
    settle_window_s: float = 0.3
    settle_timeout_s: float = 30.0
    dropout_s: float = 1.0
    rate_hz: float | None = None
    max_residual_mm: float = 5.0
    yes: bool = False
    max_quality: float = math.inf


@dataclass
class CaptureResult:
    folder: Path
    experiments: list[dict[str, Any]] = field(default_factory=list)
    registration_residual_m: float = math.nan
    record: str | None = None

    def to_dict(self) -> dict[str, Any]:
        return {
            "folder": str(self.folder),
            "experiments": self.experiments,
            "registration_residual_m": self.registration_residual_m,
            "record": self.record,
        }


Confirm = Callable[["ConditionSpec", str], bool]  # (experiment, prompt) -> go on?
Say = Callable[[str], None]


# ---- the pack's locks ------------------------------------------------------------------------


def _set_locks(
    pack: Pack, robot: Robot, want: np.ndarray, say: Say, rec: McapRecorder | None
) -> str:
    """Wind the lock / unlock pulleys so that the locked joints are ``want`` (bool (n,));
    returns the pack's lock string after."""
    from rtrkit.pack.operations import expand_program
    from rtrkit.pack.program import pulley_index

    st = pack.status()
    locks = st.locks
    if "?" in locks:
        raise CaptureError(
            f"the pack reports joints {', '.join(map(str, st.uncertain_joints))} uncertain "
            "(a winding was cut short); settle them with rtr pack before capturing"
        )
    w = robot.actuation.winding
    commands: list[dict[str, Any]] = []
    for j in range(robot.n_joints):
        is_locked = locks[j] == "L"
        if bool(want[j]) == is_locked:
            continue
        action = "lock" if want[j] else "unlock"
        p = pulley_index(robot, j, action) + 1
        commands.append(
            {
                "index": len(commands),
                "step": 1,
                "motor": "rail",
                "to_pulley": p,
                "pulley": f"J{j + 1}-{action}",
                "duration_s": 0.0,
            }
        )
        commands.append(
            {
                "index": len(commands),
                "step": 1,
                "motor": "winding",
                "joint": j + 1,
                "action": action,
                "pulley_position": p,
                "wind_m": w.trigger_travel,
                "slacken_m": w.slack_travel,
            }
        )
    if not commands:
        return locks
    ops = expand_program(robot, {"commands": commands})[1:]  # no HOME: done at the start
    for o in ops:
        if o.verb == "RAIL" and st.rail == o.fields["p"]:
            continue
        pack.run(o.verb, 0, **o.fields)
        if o.verb == "RAIL":
            st = pack.status()
        if o.verb == "SLACK":
            say(f"  pack: {o.label.removesuffix(' (slacken)')}")
            if rec is not None:
                rec.log(
                    f"{o.label.removesuffix(' (slacken)')} (WIND + SLACK on pulley {o.fields['p']})"
                )
    return pack.status().locks


# ---- the stream ------------------------------------------------------------------------------


class _Stream:
    """Frames from the source, checked: names present, positions plausible, time in order."""

    def __init__(
        self,
        source: TrackerSource,
        layout: TrackerLayout,
        opts: CaptureOptions,
        rec: McapRecorder | None,
    ):
        self.source = source
        self.layout = layout
        self.opts = opts
        self.rec = rec
        self.seen: set[str] = set()
        self.last_ts: float | None = None
        self.raw: list[TrackerFrame] = []
        self.count = 0
        self.units = getattr(source, "units", "?")

    def drain(self) -> int:
        """Drop the frames already waiting (they show the robot before the last prompt was
        answered); returns how many."""
        n = 0
        if not getattr(self.source, "live", True):
            return 0  # a recording replayed: nothing waited, every frame counts
        while n < 100000 and self.source.read(0.0) is not None:
            n += 1
        return n

    def next(self, exp: str, frame_no: int, *, required: bool) -> TrackerFrame | None:
        """The next frame; None when it lacks a name (``required`` False: while settling).
        Raises CaptureError on a stream that stopped, went back in time or is implausible."""
        from rtrkit.pack.tracker import MAX_TRACKER_RANGE_M

        f = self.source.read(self.opts.dropout_s)
        where = f"experiment {exp}, frame {frame_no}"
        if f is None:
            raise CaptureError(
                f"{where}: the tracker stream stopped (no frame for {self.opts.dropout_s:g} s); "
                "nothing written (check the tracker and its server, then capture again)"
            )
        ooo = getattr(self.source, "out_of_order", None)
        if (self.last_ts is not None and f.timestamp_s < self.last_ts) or ooo is not None:
            prev, now = ooo if ooo is not None else (self.last_ts, f.timestamp_s)
            raise CaptureError(
                f"{where}: timestamps out of order (a frame at {now:.6f} s after one at "
                f"{prev:.6f} s); nothing written"
            )
        self.last_ts = f.timestamp_s
        self.seen |= {n for n in f.names if f.visible(n)}
        name, far = f.largest_position_m()
        if far > MAX_TRACKER_RANGE_M:
            hint = (
                "values 1000× too large: the stream is in mm, read as m? (--tracker-units mm)"
                if self.units == "m"
                else "wrong --tracker-units?"
            )
            raise CaptureError(
                f"{where}: {name} is {far:.4g} m from the tracker with --tracker-units "
                f"{self.units}; no tracker sees beyond {MAX_TRACKER_RANGE_M:g} m: {hint}"
            )
        self.raw.append(f)
        if self.rec is not None:
            self.rec.tracker(f)
        self.count += 1
        mq = self.opts.max_quality
        poor = {
            n: q
            for n, q in f.quality.items()
            if n in self.layout.names and math.isfinite(q) and q > mq
        }
        absent = [n for n in self.layout.names if not f.visible(n) or n in poor]
        never = [n for n in absent if n not in self.seen]
        if never and (required or self.count >= NEVER_SEEN_FRAMES):
            n0 = never[0]
            how = "carried" if n0 not in f.names else "showed (reported, never seen)"
            sends = ", ".join(sorted(f.names)) or "nothing"
            raise CaptureError(
                f"{where}: the stream never {how} {n0} (link {self.layout.link_of(n0)}) in "
                f"{self.count} frames: a link missing from the tracker's set-up? It sends: "
                f"{sends}; nothing written"
            )
        if absent and required:
            n0 = absent[0]
            q = f.quality.get(n0)
            if n0 in poor:
                why = f"at quality {poor[n0]:.3g}, beyond --max-quality {mq:g}"
            elif q is not None and not math.isfinite(q):
                why = "reported but not seen"
            else:
                why = "missing"
            raise CaptureError(
                f"{where}: tracker dropout: {n0} (link {self.layout.link_of(n0)}) {why} during "
                f"the recording ({len(absent)} name(s) lost); nothing written, capture again "
                "with the markers in view"
            )
        return None if absent else f


def _velocity_mm_s(times: np.ndarray, xyz: np.ndarray) -> float:
    """The largest marker speed, mm/s, from straight-line fits over the window:
    times (F,), xyz (F, M, 3)."""
    t = times - times.mean()
    den = float(np.sum(t * t))
    if den <= 0:
        return math.inf
    slope = np.einsum("f,fmc->mc", t, xyz - xyz.mean(axis=0)) / den
    return float(np.linalg.norm(slope, axis=1).max() * 1e3)


# ---- the capture -----------------------------------------------------------------------------


def capture(
    spec: LoadedSpec,
    pack: Pack,
    source: TrackerSource,
    out: Path,
    opts: CaptureOptions,
    *,
    confirm: Confirm,
    say: Say = print,
    record: Path | None = None,
) -> CaptureResult:
    """Run every experiment of ``spec`` and write the measurement folder ``out``."""
    from rtrkit.analysis.calibration.registration import kabsch
    from rtrkit.model.kinematics import link_frames
    from rtrkit.pack.tracker.files import write_frames

    robot, layout = spec.robot, spec.layout
    rows = layout.marker_rows()
    lk = np.array([r[0] for r in rows], dtype=np.int64)
    off = np.array([r[3] for r in rows])
    base = lk == 0
    tmp = out.with_name(f".{out.name}.partial-{os.getpid()}")
    if tmp.exists():
        shutil.rmtree(tmp)
    (tmp / "raw").mkdir(parents=True)
    if opts.rate_hz is not None:
        (tmp / "series").mkdir()
    rec = None
    if record is not None:
        from rtrkit.pack.recording import McapRecorder

        rec = McapRecorder(record)
    result = CaptureResult(out)
    ok = False
    try:
        info = pack.hello(robot)
        say(
            f"pack: {pack.port} ({'simulated' if info.simulated else 'hardware'}), "
            f"tracker: {source.describe()}"
        )
        if rec is not None:
            rec.log(
                f"capture of {len(spec.experiments)} experiments from {spec.path}",
                name="rtr.capture",
            )
        pack.home()
        if rec is not None:
            rec.log("home the rail (HOME)")
        stream = _Stream(source, layout, opts, rec)
        switches: list[tuple[float, Any]] = []  # (host time.time() at receipt, SWITCH frame)

        @pack.on_event
        def _on_switch(ev: Any) -> None:
            if ev.verb == "SWITCH":
                switches.append((time.time(), ev))

        hung = False
        exp_entries: list[dict[str, Any]] = []
        all_x: list[np.ndarray] = []
        for k, e in enumerate(spec.experiments, start=1):
            say(f"[{k}/{len(spec.experiments)}] {e.id}")
            want = np.zeros(robot.n_joints, dtype=bool)
            for j in e.locked:
                want[j - 1] = True
            locks_now = pack.status().locks
            if "".join("L" if v else "F" for v in want) != locks_now:
                if hung:
                    prompt = (
                        f"unload: experiment {e.id}: take every weight off (the locks "
                        "change next); Enter when done, q to stop"
                    )
                    if not confirm(e, prompt):
                        raise CaptureError(
                            f"experiment {e.id}: stopped by the operator; nothing written"
                        )
                    _settle(stream, e.id, opts, lk, say, quiet=True)
                    hung = False
                locks_now = _set_locks(pack, robot, want, say, rec)
            loads = _describe_loads(e)
            prompt = f"hang: experiment {e.id}: {loads}; Enter when hung, q to stop"
            if not confirm(e, prompt):
                raise CaptureError(f"experiment {e.id}: stopped by the operator; nothing written")
            hung = True
            if rec is not None:
                rec.log(f"experiment {e.id}: loads confirmed: {loads}", name="rtr.capture")
            t0 = time.time()
            series: list[TrackerFrame] = []
            v = _settle(stream, e.id, opts, lk, say, series=series)
            frames: list[np.ndarray] = []
            stamps: list[float] = []
            residuals: list[float] = []
            snap_info: dict[str, Any] | None = None
            if getattr(e, "kind", "posture") == "snap":
                got, snap_info = _record_snap(pack, robot, stream, e, switches, say, rec)
                for g in got:
                    frames.append(layout.positions(g.points_m, g.tools_m))
                    stamps.append(g.timestamp_s)
                    if base.sum() >= 3:
                        residuals.append(kabsch(frames[-1][base], off[base]).residual_rms_m)
            for i in range(opts.frames if snap_info is None else 0):
                f = stream.next(e.id, i, required=True)
                assert f is not None  # required=True raises instead
                series.append(f)
                x = layout.positions(f.points_m, f.tools_m)
                frames.append(x)
                stamps.append(f.timestamp_s)
                if base.sum() >= 3:
                    residuals.append(kabsch(x[base], off[base]).residual_rms_m)
                if (i + 1) % max(1, opts.frames // 4) == 0 or i + 1 == opts.frames:
                    res_txt = (
                        f", registration residual {1e3 * float(np.sqrt(np.mean(np.square(residuals)))):.3f} mm RMS"
                        if residuals
                        else ""
                    )
                    say(f"  recorded {i + 1}/{opts.frames} frames{res_txt}")
            xyz = np.array(frames)  # (F, M, 3)
            all_x.append(xyz)
            # the markers must fit the robot: register, fit the angles, look at residuals
            theta = _check_fit(spec, e.id, xyz, lk, off, opts, layout, rows)
            locks_now = pack.status().locks
            if rec is not None:
                for fi in range(xyz.shape[0]):
                    rec.joints(theta[fi], locks_now, t_s=stamps[fi])
                    rec.links(link_frames(robot, theta[fi]), t_s=stamps[fi])
            name = f"{e.id}.csv"
            if snap_info is not None:  # time_s on the tracker's clock, from the first frame
                t_ref = stamps[0]
                _write_markers(tmp / name, xyz, lk, rows, np.array(stamps) - t_ref)
                snap_info["at_s"] = snap_info.pop("at_tracker_s") - t_ref
            else:
                _write_markers(tmp / name, xyz, lk, rows, np.array(stamps) - t0)
            write_frames(tmp / "raw" / f"{e.id}.csv", stream.raw, units="m")
            stream.raw = []
            if opts.rate_hz is not None and snap_info is None:
                _write_series(
                    tmp / "series" / f"{e.id}.csv", series, layout, lk, rows, t0, opts.rate_hz
                )
            entry = e.model_dump()
            if snap_info is None:
                for key in ("kind", "rate_hz", "snap", "duration_s"):
                    entry.pop(key, None)
            else:
                entry.pop("duration_s", None)
                entry["snap"] = {"unlock": list(entry["snap"]["unlock"]), "at_s": snap_info["at_s"]}
            entry["markers_csv"] = name
            exp_entries.append(entry)
            result.experiments.append(
                {
                    "id": e.id,
                    "frames": len(frames),
                    **({} if snap_info is None else {"snap": snap_info}),
                    "settled_mm_s": v,
                    "locks": locks_now,
                    "registration_residual_m": float(np.sqrt(np.mean(np.square(residuals))))
                    if residuals
                    else None,
                }
            )
        # the whole folder's registration, as rtr calibrate will compute it
        if base.sum() >= 3:
            xs = np.concatenate([x[:, base] for x in all_x]).reshape(-1, 3)
            bs = np.broadcast_to(
                off[base], (len(xs) // int(base.sum()), int(base.sum()), 3)
            ).reshape(-1, 3)
            result.registration_residual_m = kabsch(xs, bs).residual_rms_m
        markers: dict[int, list[list[float]]] = {}
        for link, _name, _k, o in rows:
            markers.setdefault(int(link), []).append([float(v) for v in o])
        doc = {
            "robot": spec.robot_ref,
            "tracker_to_base": spec.tracker_to_base,
            "markers": markers,
            "experiments": exp_entries,
        }
        import yaml

        names = [
            f"{lk_}:{nm}" + (f"[{kk}]" if nm in layout.tools else "") for lk_, nm, kk, _ in rows
        ]
        (tmp / "experiments.yaml").write_text(
            "# captured by rtr capture; markers per link in this order: "
            + ", ".join(names)
            + "\n"
            + yaml.safe_dump(doc, sort_keys=False, default_flow_style=None),
            encoding="utf-8",
        )
        (tmp / "capture.json").write_text(
            json.dumps(
                {
                    "tracker": source.describe(),
                    "units": getattr(source, "units", "?"),
                    "pack": pack.port,
                    "options": opts.__dict__,
                    "result": result.to_dict(),
                    "names": {nm: layout.link_of(nm) for nm in layout.names},
                },
                indent=2,
                default=str,
            ),
            encoding="utf-8",
        )
        if out.is_dir() and not any(out.iterdir()):
            out.rmdir()  # an empty folder given as --out (checked before anything moved)
        tmp.replace(out)
        ok = True
        say(
            f"wrote {out}: {_written(exp_entries, opts.frames)}; "
            f"registration residual {result.registration_residual_m * 1e3:.3f} mm RMS; "
            f"next: {_next(exp_entries, out)}"
        )
        if rec is not None:
            rec.log(f"capture complete: {out}", name="rtr.capture")
        return result
    finally:
        if rec is not None:
            result.record = str(rec.close(complete=ok))
        if not ok and tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)


def _written(entries: list[dict[str, Any]], frames: int) -> str:
    n_snap = sum(x.get("kind") == "snap" for x in entries)
    n_post = len(entries) - n_snap
    parts = [f"{n_post} experiments, {frames} frames each"] if n_post else []
    if n_snap:
        parts.append(f"{n_snap} snap{'s' if n_snap > 1 else ''}")
    return " and ".join(parts)


def _next(entries: list[dict[str, Any]], out: Path) -> str:
    snaps = any(x.get("kind") == "snap" for x in entries)
    posts = any(x.get("kind") != "snap" for x in entries)
    fits = [f"rtr calibrate {out} --fit mu"] if posts else []
    if snaps:
        fits.append(f"rtr calibrate {out} --fit damping")
    return "; ".join(fits)


def _record_snap(
    pack: Pack,
    robot: Robot,
    stream: _Stream,
    e: Any,
    switches: list[tuple[float, Any]],
    say: Say,
    rec: McapRecorder | None,
) -> tuple[list[TrackerFrame], dict[str, Any]]:
    """A snap, from the settled pre-snap condition: the rail to the first unlock pulley,
    ``SNAP_PRE_S`` of frames, the unlock windings (WIND, then SLACK), frames until
    ``duration_s`` after the unlock, thinned to about ``rate_hz``. The unlock instant is the
    host's receipt of the pack's first SWITCH event, mapped to the tracker's clock by the
    offset ``max(frame time stamp - host receipt)`` over the pre-snap frames (the frame
    that travelled fastest) plus the source's delivery lag (docs/capture.md#snaps). Returns the frames and what the
    unlock's time rests on (``at_tracker_s``, the offset, its bound)."""
    from rtrkit.pack.operations import expand_program
    from rtrkit.pack.program import pulley_index

    w = robot.actuation.winding
    commands: list[dict[str, Any]] = []
    for j in e.snap.unlock:
        p = pulley_index(robot, j - 1, "unlock") + 1
        commands += [
            {"index": len(commands), "step": 1, "motor": "rail", "to_pulley": p,
             "pulley": f"J{j}-unlock", "duration_s": 0.0},
            {"index": len(commands) + 1, "step": 1, "motor": "winding", "joint": j,
             "action": "unlock", "pulley_position": p, "wind_m": w.trigger_travel,
             "slacken_m": w.slack_travel},
        ]  # fmt: skip
    ops = expand_program(robot, {"commands": commands})[1:]
    if ops and ops[0].verb == "RAIL" and pack.status().rail != ops[0].fields["p"]:
        pack.run(ops[0].verb, 0, **ops[0].fields)  # before the recording: no posture change
    if ops and ops[0].verb == "RAIL":
        ops = ops[1:]
    stream.drain()
    frames: list[TrackerFrame] = []
    offsets: list[float] = []
    while not frames or frames[-1].timestamp_s - frames[0].timestamp_s < SNAP_PRE_S:
        f = stream.next(e.id, len(frames), required=True)
        assert f is not None  # required=True raises instead
        offsets.append(f.timestamp_s - time.time())
        frames.append(f)
    # the fastest frame's time stamp minus its receipt: the tracker-host clock offset less
    # the stream's least latency, which for a source that delivers a frame when the next
    # begins (OpenIGTLink) includes a frame period: added back
    period = float(np.median(np.diff([f.timestamp_s for f in frames])))
    lag_s = getattr(stream.source, "delivery_lag_frames", 0) * period
    offset = max(offsets) + lag_s
    n_before = len(switches)
    t_cmd = time.time()
    for o in ops:
        pack.run(o.verb, 0, **o.fields)
        if o.verb == "SLACK":
            say(f"  pack: {o.label.removesuffix(' (slacken)')} (the snap)")
            if rec is not None:
                rec.log(f"snap: {o.label.removesuffix(' (slacken)')}", name="rtr.capture")
    got = switches[n_before:]
    if not got:
        raise CaptureError(
            f"experiment {e.id}: the pack reported no SWITCH for the unlock of joint(s) "
            f"{e.snap.unlock}; the unlock instant is unknown, nothing written"
        )
    t_switch_host = got[0][0]
    at_tracker = t_switch_host + offset
    duration = SNAP_DURATION_S if e.duration_s is None else float(e.duration_s)
    while frames[-1].timestamp_s < at_tracker + duration:
        f = stream.next(e.id, len(frames), required=True)
        assert f is not None
        frames.append(f)
    kept: list[TrackerFrame] = []
    for f in frames:  # thinned to rate_hz: no interval shorter than 0.75 / rate_hz (a
        # stream at the rate keeps its jittered frames; the fit refuses below 0.5 / rate_hz)
        if not kept or f.timestamp_s - kept[-1].timestamp_s >= 0.75 / e.rate_hz:
            kept.append(f)
    if kept[-1] is not frames[-1]:  # end on the frame past duration_s: it replaces the last
        kept[-1] = frames[-1]  # kept one, so the interval before it only grows
    info = {
        "at_tracker_s": at_tracker,
        "clock": "the pack's first SWITCH event, received at host time "
        f"{t_switch_host:.6f} s, + the tracker-host offset {offset:.6f} s",
        "offset_s": offset,
        "delivery_lag_s": lag_s,
        "offset_spread_s": offset - float(np.median(offsets)),
        "command_to_switch_s": t_switch_host - t_cmd,
        "tracker_period_s": period,
        "frames_before_unlock": int(sum(f.timestamp_s < at_tracker for f in kept)),
    }
    say(
        f"  snap: unlock at {at_tracker:.4f} s (tracker clock; SWITCH "
        f"{t_switch_host - t_cmd:.3f} s after the WIND command), {len(kept)} frames at "
        f"{e.rate_hz:g} Hz over {duration:g} s"
    )
    return kept, info


def _describe_loads(e: ConditionSpec) -> str:
    parts = [f"{t} {v:g} N ({v / 9.80665 * 1e3:.0f} g)" for t, v in e.tension_n.items() if v > 0]
    if e.payload is not None and e.payload.mass_kg > 0:
        x, y, z = e.payload.pulley_m
        parts.append(
            f"payload {e.payload.mass_kg * 1e3:g} g over the pulley at ({x:g}, {y:g}, {z:g}) m"
        )
    return ", ".join(parts) or "no load"


def _settle(
    stream: _Stream,
    exp: str,
    opts: CaptureOptions,
    lk: np.ndarray,
    say: Say,
    *,
    quiet: bool = False,
    series: list[Any] | None = None,
) -> float:
    """Read frames until the markers' speed over the window is below the threshold."""
    stream.drain()
    t_end = time.monotonic() + opts.settle_timeout_s
    window: list[tuple[float, np.ndarray]] = []
    last_complete = time.monotonic()
    n = 0
    v = math.inf
    while True:
        f = stream.next(exp, n, required=False)
        n += 1
        now = time.monotonic()
        if f is None and now - last_complete > opts.dropout_s:
            lost = [
                nm
                for nm in stream.layout.names
                if nm not in stream.raw[-1].names or not stream.raw[-1].visible(nm)
            ]
            raise CaptureError(
                f"experiment {exp}, frame {n - 1}: tracker dropout: {lost[0]} (link "
                f"{stream.layout.link_of(lost[0])}) missing for {now - last_complete:.2g} s while "
                "settling; nothing written, capture again with the markers in view"
            )
        if f is not None:
            last_complete = now
            if series is not None:
                series.append(f)
            window.append((f.timestamp_s, stream.layout.positions(f.points_m, f.tools_m)))
            full = False
            while window[-1][0] - window[0][0] > opts.settle_window_s:
                window.pop(0)
                full = True  # the window spans settle_window_s
            if full and len(window) >= 5:
                times = np.array([w[0] for w in window])
                v = _velocity_mm_s(times, np.array([w[1] for w in window]))
                if v < opts.settle_mm_s:
                    if not quiet:
                        say(
                            f"  settled: {v:.2f} mm/s over {opts.settle_window_s:g} s "
                            f"(threshold {opts.settle_mm_s:g} mm/s)"
                        )
                    return v
        else:
            window = []  # a frame with a name lost breaks the window
        if time.monotonic() > t_end:
            raise CaptureError(
                f"experiment {exp}, frame {n}: the posture did not settle in "
                f"{opts.settle_timeout_s:g} s (marker speed {v:.3g} mm/s, threshold "
                f"{opts.settle_mm_s:g} mm/s); nothing written"
            )


def _check_fit(
    spec: LoadedSpec,
    exp: str,
    xyz: np.ndarray,
    lk: np.ndarray,
    off: np.ndarray,
    opts: CaptureOptions,
    layout: TrackerLayout,
    rows: list[Any],
) -> np.ndarray:
    """Register (by the base markers, or the given transform) and fit this experiment's
    per-frame angles; a marker that does not fit the robot stops the capture, naming it."""
    from rtrkit.analysis.calibration.angles import fit_frame_angles, marker_positions
    from rtrkit.analysis.calibration.errors import CalibrationError
    from rtrkit.analysis.calibration.registration import kabsch, to_base

    base = lk == 0
    f, _m = xyz.shape[0], xyz.shape[1]
    if isinstance(spec.tracker_to_base, list):
        t_bt = np.array(spec.tracker_to_base, dtype=float)
    else:
        reg = kabsch(
            xyz[:, base].reshape(-1, 3),
            np.broadcast_to(off[base], (f, int(base.sum()), 3)).reshape(-1, 3),
        )
        t_bt = reg.T_base_tracker
        if reg.residual_max_m * 1e3 > opts.max_residual_mm:
            raise CaptureError(
                f"experiment {exp}, frame 0: the base markers do not fit their declared offsets "
                f"(registration residual {reg.residual_max_m * 1e3:.3g} mm, at most "
                f"{opts.max_residual_mm:g} mm): a base marker swapped or misplaced?"
            )
    y = to_base(t_bt, xyz)
    # reach: a point on link k is at most |origin of link k, straight| + |its offset| from
    # the base origin, whatever the angles (the links are rigid, the joints turn)
    from rtrkit.model.kinematics import link_frames

    straight = link_frames(spec.robot, np.zeros(spec.robot.n_joints))[:, :3, 3]
    reach = np.linalg.norm(straight[lk], axis=1) + np.linalg.norm(off, axis=1)
    dist = np.linalg.norm(y, axis=2).max(axis=0)  # (M,) farthest over the frames
    over = dist - reach
    worst = int(np.argmax(over))
    if over[worst] * 1e3 > opts.max_residual_mm:
        link, name = rows[worst][0], rows[worst][1]
        raise CaptureError(
            f"experiment {exp}, frame 0: {name} (link {link}) is {dist[worst] * 1e3:.4g} mm from "
            f"the base, beyond link {link}'s reach of {reach[worst] * 1e3:.4g} mm: swapped with "
            "a marker of a link farther out, or declared on the wrong link? nothing written"
        )
    try:
        fa = fit_frame_angles(spec.robot, lk, off, y)
        err = np.linalg.norm(marker_positions(spec.robot, fa.theta_rad, lk, off) - y, axis=2)
    except CalibrationError:
        err = None
        fa = None
    if fa is None or err is None:
        raise CaptureError(
            f"experiment {exp}, frame 0: the markers do not fit {spec.robot.name}'s geometry "
            "(the per-frame joint-angle fit failed): wrong offsets or units? nothing written"
        )
    per = np.sqrt(np.mean(err**2, axis=0))  # (M,) RMS over the frames
    if float(per.max()) * 1e3 > opts.max_residual_mm:
        order = [int(i) for i in np.argsort(per)[::-1]]
        a, b = rows[order[0]], rows[order[1]] if len(order) > 1 else rows[order[0]]
        if a[0] != b[0]:
            raise CaptureError(
                f"experiment {exp}, frame 0: {a[1]} (link {a[0]}) and {b[1]} (link {b[0]}) do "
                f"not fit the robot (residuals {per[order[0]] * 1e3:.3g} and "
                f"{per[order[1]] * 1e3:.3g} mm, at most {opts.max_residual_mm:g} mm): swapped "
                f"between links {a[0]} and {b[0]}? nothing written"
            )
        raise CaptureError(
            f"experiment {exp}, frame 0: {a[1]} (link {a[0]}) does not fit the robot (residual "
            f"{per[order[0]] * 1e3:.3g} mm, at most {opts.max_residual_mm:g} mm): misplaced "
            "or declared on the wrong link? nothing written"
        )
    return np.asarray(fa.theta_rad)


def _write_markers(
    path: Path, xyz: np.ndarray, lk: np.ndarray, rows: list[Any], time_s: np.ndarray
) -> None:
    index: dict[int, int] = {}
    sub = []
    for link, *_ in rows:
        sub.append(index.get(int(link), 0))
        index[int(link)] = sub[-1] + 1
    lines = ["frame,time_s,link,marker,x_m,y_m,z_m"]
    for fi in range(xyz.shape[0]):
        for mi in range(xyz.shape[1]):
            x, y, z = xyz[fi, mi]
            lines.append(f"{fi},{time_s[fi]:.6f},{lk[mi]},{sub[mi]},{x:.9g},{y:.9g},{z:.9g}")
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")


def _write_series(
    path: Path,
    series: list[Any],
    layout: TrackerLayout,
    lk: np.ndarray,
    rows: list[Any],
    t0: float,
    rate_hz: float,
) -> None:
    """Frames from the load's confirmation to the recording's end, thinned to ``rate_hz``
    (a frame kept when at least 1/rate_hz after the last kept one)."""
    kept: list[Any] = []
    for f in series:
        if not kept or f.timestamp_s - kept[-1].timestamp_s >= 1.0 / rate_hz - 1e-9:
            kept.append(f)
    xyz = np.array([layout.positions(f.points_m, f.tools_m) for f in kept])
    _write_markers(path, xyz, lk, rows, np.array([f.timestamp_s - t0 for f in kept]))


# ---- the command -----------------------------------------------------------------------------


def _stdin_confirm(yes: bool, say: Say) -> Confirm:
    def confirm(e: Any, prompt: str) -> bool:
        say(prompt)
        if yes:
            say("  (--yes: confirmed)")
            return True
        line = sys.stdin.readline()
        return line != "" and line.strip().lower() not in ("q", "quit", "stop")

    return confirm


def _say(text: str) -> None:
    print(text, flush=True)


@app.command("capture")
def capture_command(
    experiments: Annotated[Path, typer.Argument(help="the experiments file (docs/capture.md)")],
    port: Annotated[str, typer.Option("--port", help="the pack's serial port (or pty)")],
    tracker: Annotated[
        str,
        typer.Option(
            "--tracker", help="igtl://HOST:PORT, ndi:DEVICE (or ndi:dummy), file:PATH.csv"
        ),
    ],
    out: Annotated[
        Path, typer.Option("--out", help="measurement folder to write (must not exist)")
    ],
    tracker_units: Annotated[
        str | None,
        typer.Option(
            "--tracker-units", help="what the tracker reports: mm (NDI, PLUS; default) or m"
        ),
    ] = None,
    rom: Annotated[
        list[str] | None, typer.Option("--rom", help="NDI tool: NAME=ROMFILE (repeat per tool)")
    ] = None,
    frames: Annotated[int, typer.Option("--frames", help="frames recorded per experiment")] = 50,
    settle_mm_s: Annotated[
        float, typer.Option("--settle-mm-s", help="settled below this marker speed, mm/s")
    ] = 2.0,
    settle_window: Annotated[
        float, typer.Option("--settle-window", help="seconds over which the speed is fitted")
    ] = 0.3,
    settle_timeout: Annotated[
        float, typer.Option("--settle-timeout", help="seconds to wait for the posture to settle")
    ] = 30.0,
    dropout: Annotated[
        float, typer.Option("--dropout", help="seconds without a frame that stop the capture")
    ] = 1.0,
    rate: Annotated[
        float | None,
        typer.Option(
            "--rate", help="also write each condition's time series at this rate, Hz (series/)"
        ),
    ] = None,
    max_residual_mm: Annotated[
        float,
        typer.Option(
            "--max-residual-mm", help="a marker farther from the robot's fit stops the capture, mm"
        ),
    ] = 5.0,
    max_quality: Annotated[
        float | None,
        typer.Option(
            "--max-quality",
            help="a name whose quality figure is above this counts as lost (NDI: the RMS "
            "error of the tool's markers, mm); default: any",
        ),
    ] = None,
    record: Annotated[
        Path | None, typer.Option("--record", help="also write an MCAP recording (ROS 2 types)")
    ] = None,
    yes: Annotated[
        bool, typer.Option("--yes", help="confirm every load prompt (scripted benches)")
    ] = False,
    as_json: Annotated[
        bool, typer.Option("--json", help="print the result as JSON at the end")
    ] = False,
) -> None:
    """Run the calibration experiments on the pack, tracked: the folder rtr calibrate reads."""
    from rtrkit.pack.driver import Pack
    from rtrkit.pack.tracker import open_tracker

    if not 1 <= frames <= 100000:
        raise CommandError(f"--frames {frames}: valid range 1..100000")
    for name, v in (
        ("--settle-mm-s", settle_mm_s),
        ("--settle-window", settle_window),
        ("--settle-timeout", settle_timeout),
        ("--dropout", dropout),
        ("--max-residual-mm", max_residual_mm),
    ):
        if not (v > 0) or not math.isfinite(v):
            raise CommandError(f"{name} {v}: must be a finite number > 0")
    if max_quality is not None and not max_quality > 0:
        raise CommandError(f"--max-quality {max_quality}: must be > 0")
    if rate is not None and not (0 < rate <= 100000):
        raise CommandError(f"--rate {rate}: valid range (0, 100000] Hz")
    if out.exists() and (not out.is_dir() or any(out.iterdir())):
        raise CommandError(f"--out {out}: exists; give a new folder (a capture never overwrites)")
    roms: dict[str, str] = {}
    for item in rom or []:
        nm, eq, file = item.partition("=")
        if not eq or not nm or not file:
            raise CommandError(f"--rom {item!r}: give NAME=ROMFILE")
        roms[nm] = file
    if roms and not tracker.startswith("ndi:"):
        raise CommandError("--rom names NDI tools' ROM files: it needs --tracker ndi:DEVICE")
    spec = load_capture_spec(experiments)
    opts = CaptureOptions(
        frames,
        settle_mm_s,
        settle_window,
        settle_timeout,
        dropout,
        rate,
        max_residual_mm,
        yes,
        math.inf if max_quality is None else max_quality,
    )
    say = (lambda s: print(s, file=sys.stderr, flush=True)) if as_json else _say
    source = open_tracker(tracker, units=tracker_units, roms=roms)
    try:
        with Pack(port) as pack:
            res = capture(
                spec,
                pack,
                source,
                out,
                opts,
                confirm=_stdin_confirm(yes, say),
                say=say,
                record=record,
            )
    finally:
        source.close()
    if as_json:
        from rtrkit.cli._common import print_json

        print_json(res.to_dict())
