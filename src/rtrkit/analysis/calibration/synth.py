"""Synthetic measurements: experiments simulated through the statics, then "tracked".

For a robot at known parameters (μ, k_free) each condition's equilibrium is solved
(:func:`rtrkit.model.statics.solve`, with its locks, tensions and payload over a pulley);
the declared markers are placed on the links by the forward kinematics, moved into a
tracker frame at a random pose (a uniformly random rotation and a translation of up to
1 m on each axis: the tracker stands somewhere in the room) and perturbed, frame by
frame, by independent Gaussian noise of RMS ``noise_mm`` in 3-D (σ = noise/√3 per axis;
an NDI Polaris is specified at about 0.25 mm RMS). The result is a measurement folder
(:mod:`~rtrkit.analysis.calibration.measurements`) plus ``truth.json`` (the parameters,
the tracker pose and the true angles; :func:`rtrkit.analysis.calibration.fit.calibrate`
never reads it). The robot file the folder names is the *nominal* robot given (its μ and
k_free are the fit's start), not the truth.

Snaps (:func:`synthesize_snaps`, ``rtr measure-synth --snaps``): the time series of
unlocks (:func:`default_snaps`: joints 1 and 2 from the straight robot) at known dynamics
(link mass, joint damping), simulated by a simulator the caller passes in (the MuJoCo
replay, :func:`rtrkit.sim.snaps.simulate_snap`: this layer does not import MuJoCo),
sampled at a tracker's rate and "tracked" as above.

The paper's six conditions (its Table III; ``PAPER_CONDITIONS``). The paper gives the
locked joints, the tensions f1, f2 (hung weights: 0.98 N = 100 g, 1.96 N = 200 g; f1, f2
pull tendons t1, t2, the paper's l1, l2, docs/model.md#holes) and the payload's weight
f_ex = 0.0196 N (2 g). It does not give the lock angles, the pulley's position nor the
marker layout. Reconstructed: locked joints held straight (0°); the pulley at
(0, 0.12, 0.05) m in the base frame (beside the robot in the y-z plane, 5 cm above the
base: the cable pulls the tip towards +y, the way t1 bends the x-joints, so f1 and the
payload add and f2 and the payload oppose); markers as in the issue's example file
(three on the base, one per link at (6, 0, 5) mm).
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import numpy as np
import yaml
from numpy.typing import NDArray
from pydantic import Field, ValidationError
from scipy.spatial.transform import Rotation

from rtrkit.analysis.calibration.angles import marker_positions
from rtrkit.analysis.calibration.errors import CalibrationError, MeasurementFileError
from rtrkit.analysis.calibration.measurements import (
    EXPERIMENTS_FILE,
    ConditionSpec,
    PayloadSpec,
    _parse_yaml,
    _spec_error,
)
from rtrkit.model import statics
from rtrkit.model.errors import RtrError
from rtrkit.model.loads import Payload
from rtrkit.model.robot import PRESETS, TENDON_NAMES, Robot
from rtrkit.model.spec import FrozenSpec

FloatArray = NDArray[np.float64]
Condition = ConditionSpec  # one loading condition (an experiment without its file)

PAPER_PULLEY_M = (0.0, 0.12, 0.05)
PAPER_PAYLOAD_KG = 0.002  # 2 g: f_ex = 0.002 kg · 9.80665 m/s² = 0.0196 N
#: The issue's example layout: 3 base markers, one per link off both joint axes.
DEFAULT_BASE_MARKERS = ((0.02, 0.0, 0.0), (0.0, 0.02, 0.0), (-0.02, -0.02, 0.0))
DEFAULT_LINK_MARKER = (0.006, 0.0, 0.005)

__all__ = [
    "PAPER_CONDITIONS",
    "PAPER_TABLE3_ERROR_DEG",
    "Condition",
    "SnapCondition",
    "SnapSimulator",
    "SnapTruth",
    "SynthTruth",
    "default_markers",
    "default_snaps",
    "load_conditions",
    "paper_conditions",
    "synthesize",
    "synthesize_snaps",
]


class ConditionsFile(FrozenSpec):
    """``--experiments FILE``: conditions and, optionally, the marker layout."""

    markers: dict[int, list[list[float]]] | None = None
    experiments: list[Condition] = Field(min_length=1)


def _paper(exp_id: str, locked: Sequence[int], f1: float, f2: float, payload: bool) -> Condition:
    return Condition(
        id=exp_id,
        locked={j: 0.0 for j in locked},
        tension_n={k: v for k, v in (("t1", f1), ("t2", f2)) if v > 0},
        payload=PayloadSpec(mass_kg=PAPER_PAYLOAD_KG, pulley_m=list(PAPER_PULLEY_M))
        if payload
        else None,
    )


#: Table III's rows, in its order: (id, locked joints, f1 N, f2 N, payload?).
PAPER_CONDITIONS: tuple[Condition, ...] = (
    _paper("free-t2-0.98", (), 0.0, 0.98, False),
    _paper("free-t2-1.96", (), 0.0, 1.96, False),
    _paper("free-pay", (), 0.0, 0.0, True),
    _paper("free-t1-pay", (), 0.98, 0.0, True),
    _paper("lock-t1-pay", (1, 2, 3, 4), 0.98, 0.0, True),
    _paper("lock-t2-pay", (1, 2, 3, 4), 0.0, 0.98, True),
)

#: The paper's Table III: id -> (mean, std) of the joint-angle error in degrees.
PAPER_TABLE3_ERROR_DEG = {
    "free-t2-0.98": (0.5105, 7.057),
    "free-t2-1.96": (1.170, 6.790),
    "free-pay": (0.1781, 5.973),
    "free-t1-pay": (0.4135, 13.15),
    "lock-t1-pay": (1.038, 7.151),
    "lock-t2-pay": (0.4214, 6.971),
}


def paper_conditions() -> list[Condition]:
    return list(PAPER_CONDITIONS)


def default_markers(robot: Robot) -> dict[int, list[list[float]]]:
    out = {0: [list(v) for v in DEFAULT_BASE_MARKERS]}
    for j in range(1, robot.n_joints + 1):
        out[j] = [list(DEFAULT_LINK_MARKER)]
    return out


def load_conditions(
    path: str | Path,
) -> tuple[list[Condition], dict[int, list[list[float]]] | None]:
    """A conditions file (``experiments:`` as in experiments.yaml, without CSV names;
    optional ``markers:``)."""
    p = Path(path)
    src = str(p)
    if not p.is_file():
        raise MeasurementFileError("not found (--experiments: 'paper' or a YAML file)", source=src)
    root, data = _parse_yaml(p.read_text(encoding="utf-8"), src, whole_message=True)
    if not isinstance(data, dict):
        raise MeasurementFileError("expected a mapping with 'experiments'", source=src, row=1)
    try:
        spec = ConditionsFile.model_validate(data)
    except ValidationError as exc:
        raise _spec_error(exc, src, root) from None
    return list(spec.experiments), spec.markers


@dataclass(frozen=True)
class SynthTruth:
    """What a synthetic folder was made from: parameters, tracker pose (T_base_tracker),
    noise, seed, frames, and the true angles per experiment (degrees)."""

    mu: float
    k_free: float
    T_base_tracker: FloatArray
    noise_mm: float
    seed: int
    frames: int
    theta_deg: dict[str, list[float]]

    def to_dict(self) -> dict[str, Any]:
        return {
            "mu": self.mu,
            "k_free": self.k_free,
            "T_base_tracker": self.T_base_tracker.tolist(),
            "noise_mm": self.noise_mm,
            "seed": self.seed,
            "frames": self.frames,
            "theta_deg": self.theta_deg,
        }


def synthesize(
    robot: Robot,
    out: str | Path,
    *,
    conditions: Sequence[Condition] | None = None,
    markers: dict[int, list[list[float]]] | None = None,
    mu: float | None = None,
    k_free: float | None = None,
    noise_mm: float = 0.25,
    frames: int = 50,
    seed: int = 1,
    robot_ref: str | None = None,
) -> SynthTruth:
    """Write a synthetic measurement folder to ``out`` (created; existing files in it
    with the same names are replaced). ``robot_ref``: how experiments.yaml names the
    robot (a preset name); default: the preset when ``robot`` is one, else a copy
    ``robot.yaml`` in the folder."""
    conds = list(PAPER_CONDITIONS if conditions is None else conditions)
    if not conds:
        raise CalibrationError("no conditions to simulate")
    if not (noise_mm >= 0) or not np.isfinite(noise_mm):
        raise CalibrationError(f"--noise-mm: {noise_mm}; it must be >= 0 (RMS, mm)")
    if not 1 <= frames <= 100000:
        raise CalibrationError(f"--frames: {frames}; valid range 1..100000")
    mk = default_markers(robot) if markers is None else markers
    truth_robot = robot
    joints = robot.joints.model_dump()
    if k_free is not None:
        if not (k_free > 0) or not np.isfinite(k_free):
            raise CalibrationError(f"--k-free: {k_free}; it must be > 0 N·m/rad")
        joints["k_free"] = float(k_free)
    mu_v = robot.mu if mu is None else float(mu)
    if not 0 <= mu_v <= 2:
        raise CalibrationError(f"--mu: {mu_v}; valid range is [0, 2]")
    truth_robot = robot.with_changes(joints=joints, friction={"mu": mu_v})
    rng, t_bt, lk, idx, off, sigma = _rig(mk, seed, noise_mm)
    folder = Path(out)
    folder.mkdir(parents=True, exist_ok=True)
    n = robot.n_joints
    exps: list[dict[str, Any]] = []
    theta_deg: dict[str, list[float]] = {}
    for c in conds:
        locked = np.zeros(n, dtype=bool)
        theta_lock = np.zeros(n)
        for j, a in c.locked.items():
            if not 1 <= j <= n:
                raise CalibrationError(f"condition {c.id}: joint {j} does not exist (1..{n})")
            locked[j - 1] = True
            theta_lock[j - 1] = np.radians(a)
        tension = np.array([c.tension_n.get(t, 0.0) for t in TENDON_NAMES])
        payload = (
            None if c.payload is None else Payload(c.payload.mass_kg, tuple(c.payload.pulley_m))  # type: ignore[arg-type]
        )
        res = statics.solve(
            truth_robot, locked, theta_lock, tension_n=tension, payload=payload, tol=1e-14
        )
        theta_deg[c.id] = [float(v) for v in res.theta_deg]
        x_base = marker_positions(robot, res.theta_rad, lk, off)  # (M, 3)
        x_tr = (x_base - t_bt[:3, 3]) @ t_bt[:3, :3]  # R^T (x − t)
        noisy = (
            x_tr[None] + rng.normal(0.0, sigma, (frames, lk.size, 3))
            if sigma > 0
            else np.broadcast_to(x_tr, (frames, lk.size, 3))
        )
        name = f"{c.id}.csv"
        lines = ["frame,link,marker,x_m,y_m,z_m"]
        for f in range(frames):
            for m in range(lk.size):
                x, y, z = noisy[f, m]
                lines.append(f"{f},{lk[m]},{idx[m]},{x:.17g},{y:.17g},{z:.17g}")
        (folder / name).write_text("\n".join(lines) + "\n", encoding="utf-8")
        entry = c.model_dump()
        entry["markers_csv"] = name
        exps.append(entry)
    _write_experiments(
        folder, robot, robot_ref, mk, exps, "synthetic measurements (rtr measure-synth)"
    )
    truth = SynthTruth(
        mu=mu_v,
        k_free=float(truth_robot.k_free_per_joint[0]),
        T_base_tracker=t_bt,
        noise_mm=float(noise_mm),
        seed=int(seed),
        frames=int(frames),
        theta_deg=theta_deg,
    )
    (folder / "truth.json").write_text(json.dumps(truth.to_dict(), indent=2), encoding="utf-8")
    return truth


def _rig(
    mk: Mapping[int, Any], seed: int, noise_mm: float
) -> tuple[
    np.random.Generator, FloatArray, NDArray[np.int64], NDArray[np.int64], FloatArray, float
]:
    """A synthetic rig's draws: (the seeded generator, after the tracker pose was drawn from
    it; T_base_tracker (4, 4); each marker's link (M,), its index on the link (M,), its
    offset (M, 3); the per-axis noise sigma (m) of ``noise_mm`` RMS)."""
    rng = np.random.default_rng(seed)
    rot = Rotation.random(random_state=rng).as_matrix()
    t_bt = np.eye(4)
    t_bt[:3, :3] = rot
    t_bt[:3, 3] = rng.uniform(-1.0, 1.0, 3)
    links = sorted(mk)
    lk = np.array([link for link in links for _ in mk[link]], dtype=np.int64)
    idx = np.array([i for link in links for i in range(len(mk[link]))], dtype=np.int64)
    off = np.array([v for link in links for v in mk[link]], dtype=float).reshape(-1, 3)
    return rng, t_bt, lk, idx, off, float(noise_mm * 1e-3 / np.sqrt(3.0))


def _write_experiments(
    folder: Path,
    robot: Robot,
    robot_ref: str | None,
    markers: Mapping[Any, Any],
    exps: list[dict[str, Any]],
    what: str,
) -> None:
    """Write ``experiments.yaml`` (and ``robot.yaml`` when the robot is not a preset and no
    ``robot_ref`` names it) for a synthetic rig; ``what`` heads the file."""
    ref = robot_ref
    if ref is None:
        if robot.name in PRESETS and Robot.load(robot.name) == robot:
            ref = robot.name
        else:
            robot.save(folder / "robot.yaml")
            ref = "robot.yaml"
    doc = {
        "robot": ref,
        "tracker_to_base": "estimate",
        "markers": {int(k): v for k, v in markers.items()},
        "experiments": exps,
    }
    (folder / EXPERIMENTS_FILE).write_text(
        f"# {what}; the truth is in truth.json\n"
        + yaml.safe_dump(doc, sort_keys=False, default_flow_style=None),
        encoding="utf-8",
    )


# ---- snaps: time series of unlocks (the dynamics fit's data) ---------------------------------


class SnapSimulator(Protocol):
    """``(time_s (K,), theta_rad (K, n))`` of a snap, time 0 at the unlock: what
    :func:`rtrkit.sim.snaps.simulate_snap` returns (the analysis layer cannot run MuJoCo;
    the command line passes it in)."""

    def __call__(
        self,
        robot: Robot,
        theta_lock_rad: FloatArray,
        tension_n: FloatArray,
        unlock: Sequence[int],
        *,
        duration_s: float,
        pre_s: float,
    ) -> tuple[FloatArray, FloatArray]: ...


@dataclass(frozen=True)
class SnapCondition:
    """One snap of a synthetic rig: its id, the lock set before it (1-based joint: deg),
    the held tensions (t1..t4: N) and the unlocked joints (1-based)."""

    id: str
    locked: dict[int, float]
    tension_n: dict[str, float]
    unlock: tuple[int, ...]


def default_snaps(robot: Robot) -> list[SnapCondition]:
    """Three snaps from the straight robot, every joint locked at 0°: joint 1 under 0.6 N
    on the tendon that bends it one way, joint 1 under 0.4 N the other way, and joint 2
    under 0.6 N (tendon t1/t2 bend x-joints, t3/t4 y-joints; docs/model.md#numbering). The
    joints nearest the base carry the most inertia: the slowest, least damped swings."""
    n = robot.n_joints
    straight = {j: 0.0 for j in range(1, n + 1)}
    pulls = {0: ("t1", "t2"), 1: ("t3", "t4")}
    a1 = pulls[int(robot.axis_index[0])]
    snaps = [
        SnapCondition(f"snap-j1-{a1[0]}-0.6", straight, {a1[0]: 0.6}, (1,)),
        SnapCondition(f"snap-j1-{a1[1]}-0.4", straight, {a1[1]: 0.4}, (1,)),
    ]
    if n >= 2:
        a2 = pulls[int(robot.axis_index[1])]
        snaps.append(SnapCondition(f"snap-j2-{a2[0]}-0.6", straight, {a2[0]: 0.6}, (2,)))
    return snaps


@dataclass(frozen=True)
class SnapTruth:
    """What a synthetic snap folder was made from: the true dynamics, tracker pose
    (T_base_tracker), noise, seed, rate, and per snap its frames, the unlocked joint's
    final and extreme angle (deg)."""

    link_mass_kg: float
    joint_damping_nms_per_rad: float
    T_base_tracker: FloatArray
    noise_mm: float
    seed: int
    rate_hz: float
    duration_s: float
    pre_s: float
    snaps: dict[str, dict[str, float]]

    def to_dict(self) -> dict[str, Any]:
        return {
            "link_mass_kg": self.link_mass_kg,
            "joint_damping_nms_per_rad": self.joint_damping_nms_per_rad,
            "T_base_tracker": self.T_base_tracker.tolist(),
            "noise_mm": self.noise_mm,
            "seed": self.seed,
            "rate_hz": self.rate_hz,
            "duration_s": self.duration_s,
            "pre_s": self.pre_s,
            "snaps": self.snaps,
        }


def synthesize_snaps(
    robot: Robot,
    out: str | Path,
    simulate: SnapSimulator,
    *,
    snaps: Sequence[SnapCondition] | None = None,
    markers: dict[int, list[list[float]]] | None = None,
    link_mass_kg: float | None = None,
    joint_damping: float | None = None,
    noise_mm: float = 0.25,
    rate_hz: float = 250.0,
    duration_s: float = 1.0,
    pre_s: float = 0.05,
    seed: int = 1,
    robot_ref: str | None = None,
    trajectories: dict[str, tuple[FloatArray, FloatArray]] | None = None,
) -> SnapTruth:
    """Write a synthetic measurement folder of snaps to ``out``: each snap simulated by
    ``simulate`` at the true dynamics (``link_mass_kg``, ``joint_damping``; default the
    robot file's), sampled by a tracker at ``rate_hz`` from ``pre_s`` before the unlock to
    ``duration_s`` after it, its markers placed by the kinematics, moved into a random
    tracker frame and perturbed by Gaussian noise of RMS ``noise_mm`` in 3-D (as
    :func:`synthesize`). The robot file the folder names is the nominal ``robot`` (the
    fit's start). ``trajectories`` (id -> (time_s, theta_rad)), when given, is filled with
    the simulated trajectories, and those it already holds are reused (the noise and the
    tracker pose change with the seed, the physics does not)."""
    conds = list(default_snaps(robot) if snaps is None else snaps)
    if not conds:
        raise CalibrationError("no snaps to simulate")
    if not (noise_mm >= 0) or not np.isfinite(noise_mm):
        raise CalibrationError(f"--noise-mm: {noise_mm}; it must be >= 0 (RMS, mm)")
    if not (0 < rate_hz <= 100000):
        raise CalibrationError(f"--rate-hz: {rate_hz}; valid range (0, 100000] Hz")
    if not (0 < duration_s <= 60) or not (0 <= pre_s <= 10):
        raise CalibrationError(
            f"--duration-s {duration_s}, pre_s {pre_s}: valid ranges (0, 60] s and [0, 10] s"
        )
    dyn = robot.dynamics.model_dump()
    if link_mass_kg is not None:
        dyn["link_mass"] = float(link_mass_kg)
    if joint_damping is not None:
        dyn["joint_damping"] = float(joint_damping)
    try:
        truth_robot = robot.with_changes(dynamics=dyn)
    except RtrError as exc:
        raise CalibrationError(f"--link-mass / --damping: {exc}") from None
    mk = default_markers(robot) if markers is None else markers
    rng, t_bt, lk, idx, off, sigma = _rig(mk, seed, noise_mm)
    folder = Path(out)
    folder.mkdir(parents=True, exist_ok=True)
    n = robot.n_joints
    frames = math.floor((pre_s + duration_s) * rate_hz + 1e-9) + 1
    t_track = -pre_s + np.arange(frames) / rate_hz
    exps: list[dict[str, Any]] = []
    summary: dict[str, dict[str, float]] = {}
    cache = {} if trajectories is None else trajectories
    for c in conds:
        theta_lock = np.zeros(n)
        for j, a in c.locked.items():
            if not 1 <= j <= n:
                raise CalibrationError(f"snap {c.id}: joint {j} does not exist (1..{n})")
            theta_lock[j - 1] = math.radians(a)
        tension = np.array([c.tension_n.get(t, 0.0) for t in TENDON_NAMES])
        if c.id not in cache:
            cache[c.id] = simulate(
                truth_robot,
                theta_lock,
                tension,
                [j - 1 for j in c.unlock],
                duration_s=duration_s,
                pre_s=pre_s,
            )
        t_sim, th_sim = cache[c.id]
        theta = np.stack([np.interp(t_track, t_sim, th_sim[:, j]) for j in range(n)], axis=1)
        j0 = c.unlock[0] - 1
        summary[c.id] = {
            "joint": float(c.unlock[0]),
            "final_deg": math.degrees(float(th_sim[-1, j0])),
            "extreme_deg": math.degrees(float(th_sim[np.argmax(np.abs(th_sim[:, j0])), j0])),
        }
        x_base = marker_positions(robot, theta, lk, off)  # (F, M, 3)
        x_tr = (x_base - t_bt[:3, 3]) @ t_bt[:3, :3]
        if sigma > 0:
            x_tr = x_tr + rng.normal(0.0, sigma, x_tr.shape)
        name = f"{c.id}.csv"
        lines = ["frame,time_s,link,marker,x_m,y_m,z_m"]
        for f in range(frames):
            for m in range(lk.size):
                x, y, z = x_tr[f, m]
                lines.append(f"{f},{t_track[f]:.9f},{lk[m]},{idx[m]},{x:.17g},{y:.17g},{z:.17g}")
        (folder / name).write_text("\n".join(lines) + "\n", encoding="utf-8")
        exps.append(
            {
                "id": c.id,
                "kind": "snap",
                "locked": {int(k): float(v) for k, v in c.locked.items()},
                "tension_n": {k: float(v) for k, v in c.tension_n.items()},
                "snap": {"unlock": [int(j) for j in c.unlock], "at_s": 0.0},
                "rate_hz": float(rate_hz),
                "markers_csv": name,
            }
        )
    _write_experiments(
        folder, robot, robot_ref, mk, exps, "synthetic snaps (rtr measure-synth --snaps)"
    )
    truth = SnapTruth(
        link_mass_kg=float(truth_robot.link_mass_kg[0]),
        joint_damping_nms_per_rad=float(truth_robot.dynamics.joint_damping),
        T_base_tracker=t_bt,
        noise_mm=float(noise_mm),
        seed=int(seed),
        rate_hz=float(rate_hz),
        duration_s=float(duration_s),
        pre_s=float(pre_s),
        snaps=summary,
    )
    (folder / "truth.json").write_text(json.dumps(truth.to_dict(), indent=2), encoding="utf-8")
    return truth
