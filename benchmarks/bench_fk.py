"""Batch forward kinematics: rtrkit vs roboticstoolbox-python and pinocchio, one core.

Throughput in configurations per second of the tip pose (position AND orientation) for
7 and 20 joints, planar (all x) and spatial (x, y, x, ...), with the reference
geometry. Contenders, on the SAME chain ``Trans(0,0,d3)·Rot(a1,θ1)``, then
``Trans(0,0,L)·Rot(a,θ)`` per joint, tip ``Trans(0,0,tip_offset)``:

* ``rtrkit numba`` — :func:`rtrkit.kinematics.tip_pose_batch` with ``backend="numba"``;
* ``rtrkit numba out=`` — the same writing into preallocated outputs (``out=``), which saves
  the first touch of fresh output memory (page faults) on every call;
* ``rtrkit numpy`` — the same with ``backend="numpy"`` (the fallback without the extra);
* ``rtb ETS.eval`` — roboticstoolbox-python's batched ``ETS.eval(q (m, n)) -> (m, 4, 4)``
  (C extension);
* ``pinocchio loop`` — a Python loop of ``pin.framesForwardKinematics(model, data, q)``
  over pre-split contiguous rows (the loop body does nothing else, which favours it);
* ``pinocchio loop+copy`` — the same loop also copying ``data.oMf[tip]`` into (m, 3) and
  (m, 3, 3) arrays, i.e. what a user needs to get the poses out.

Before timing, every baseline is checked against rtrkit on random configurations; a
disagreement above 1e-9 (m for positions, unitless for rotations) raises RuntimeError.

Timing: all contenders of a chain are timed once per round, interleaved, for ``rounds``
rounds; a contender's figure is the median over rounds, and each ratio is taken per round
(same machine state) and its median reported. Everything runs on one core: thread pools are
pinned to one thread below, before numpy is imported, and the numba kernel is serial.

Run: ``PYTHONPATH=src python benchmarks/bench_fk.py`` (or ``python benchmarks/run.py fk``).
``RTR_BENCH_QUICK=1`` uses small batches (a smoke test, figures not meaningful).
"""

from __future__ import annotations

import os

for _var in ("NUMBA_NUM_THREADS", "OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_var] = "1"

import platform  # noqa: E402
import statistics  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from collections.abc import Callable  # noqa: E402
from typing import Any  # noqa: E402

import numpy as np  # noqa: E402

from rtrkit import Robot  # noqa: E402
from rtrkit.model.kinematics import has_compiled_kernels, tip_pose_batch  # noqa: E402

#: Agreement required between rtrkit and each baseline (m for positions, unitless for R).
AGREEMENT_TOL = 1e-9
#: Issue 2's targets for the 7-joint spatial chain (rtrkit numba / baseline).
TARGET_RTB = 5.0
TARGET_PIN = 8.0


def chains() -> list[tuple[str, Robot]]:
    """The four benchmark robots: planar/spatial × 7/20 joints, the reference geometry (docs/model.md#reference-robots)."""
    out = []
    for kind, preset, axes in (
        ("planar", "planar-7", "planar"),
        ("spatial", "spatial-7", "alternate"),
    ):
        base = Robot.load(preset)
        for n in (7, 20):
            robot = (
                base
                if n == 7
                else base.with_changes(name=f"{kind}-{n}", joints={"axes": axes, "count": n})
            )
            out.append((f"{kind}-{n}", robot))
    return out


# ---- baselines built from the Robot ----------------------------------------------------------


def rtb_chain(robot: Robot) -> Any:
    """roboticstoolbox ETS: tz(d3)·R(a1) · [tz(L)·R(a)]… · tz(tip_offset)."""
    from roboticstoolbox import ET  # type: ignore[import-not-found]

    ets = None
    for j, a in enumerate(robot.axis_index):
        link = ET.tz(robot.d3 if j == 0 else robot.pitch_m) * (
            ET.Rx(jindex=j) if a == 0 else ET.Ry(jindex=j)
        )
        ets = link if ets is None else ets * link
    return ets * ET.tz(robot.tip_offset_m)


def pin_chain(robot: Robot) -> tuple[Any, Any, int]:
    """pinocchio Model with one revolute joint per link and an operational frame at the tip."""
    import pinocchio as pin  # type: ignore[import-not-found]

    model = pin.Model()
    parent = 0
    for j, a in enumerate(robot.axis_index):
        joint = pin.JointModelRX() if a == 0 else pin.JointModelRY()
        offset = np.array([0.0, 0.0, robot.d3 if j == 0 else robot.pitch_m])
        parent = model.addJoint(parent, joint, pin.SE3(np.eye(3), offset), f"joint{j + 1}")
    tip = pin.SE3(np.eye(3), np.array([0.0, 0.0, robot.tip_offset_m]))
    frame_id = model.addFrame(pin.Frame("tip", parent, 0, tip, pin.FrameType.OP_FRAME))
    return model, model.createData(), frame_id


def _check(
    name: str,
    chain: str,
    pos: np.ndarray,
    rot: np.ndarray,
    ref_pos: np.ndarray,
    ref_rot: np.ndarray,
) -> float:
    err = max(float(np.abs(pos - ref_pos).max()), float(np.abs(rot - ref_rot).max()))
    if not err <= AGREEMENT_TOL:
        raise RuntimeError(
            f"{name} disagrees with rtrkit on {chain}: max |Δ| = {err:.3e} > {AGREEMENT_TOL:g}"
        )
    return err


# ---- timing ----------------------------------------------------------------------------------


def _timed(fn: Callable[[], Any]) -> float:
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


def _versions() -> dict[str, str]:
    import numba  # type: ignore[import-not-found]

    out = {"python": platform.python_version(), "numpy": np.__version__, "numba": numba.__version__}
    for mod, key in (("roboticstoolbox", "roboticstoolbox-python"), ("pinocchio", "pinocchio")):
        try:
            out[key] = __import__(mod).__version__
        except Exception as exc:  # report why a baseline is missing
            out[key] = f"unavailable ({type(exc).__name__}: {exc})"
    return out


def _machine() -> str:
    model = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    model = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    return f"{model}, {os.cpu_count()} logical CPUs, {platform.system()} {platform.release()}"


def bench_chain(
    chain: str,
    robot: Robot,
    *,
    rounds: int,
    batch: dict[str, int],
    rng: np.random.Generator,
) -> dict[str, Any]:
    n = robot.n_joints
    lim = robot.limit_rad
    theta = rng.uniform(-lim, lim, (batch["rtrkit numba"], n))
    check_q = rng.uniform(-lim, lim, (8, n))
    ref_pos, ref_rot = tip_pose_batch(robot, check_q, backend="numba")
    errors: dict[str, float] = {}
    pos_np, rot_np = tip_pose_batch(robot, check_q, backend="numpy")
    errors["rtrkit numpy"] = _check("rtrkit numpy", chain, pos_np, rot_np, ref_pos, ref_rot)

    out = (np.empty((len(theta), 3)), np.empty((len(theta), 3, 3)))
    runners: dict[str, Callable[[], Any]] = {
        "rtrkit numba": lambda: tip_pose_batch(robot, theta, backend="numba"),
        "rtrkit numba out=": lambda: tip_pose_batch(robot, theta, backend="numba", out=out),
    }
    batch = {**batch, "rtrkit numba out=": batch["rtrkit numba"]}
    q_np = theta[: batch["rtrkit numpy"]]
    runners["rtrkit numpy"] = lambda: tip_pose_batch(robot, q_np, backend="numpy")

    skipped: dict[str, str] = {}
    try:
        ets = rtb_chain(robot)
        t_rtb = ets.eval(check_q)
        errors["rtb ETS.eval"] = _check(
            "rtb ETS.eval", chain, t_rtb[:, :3, 3], t_rtb[:, :3, :3], ref_pos, ref_rot
        )
        q_rtb = np.ascontiguousarray(theta[: batch["rtb ETS.eval"]])
        runners["rtb ETS.eval"] = lambda: ets.eval(q_rtb)
    except ImportError as exc:
        skipped["rtb ETS.eval"] = f"{type(exc).__name__}: {exc}"

    try:
        import pinocchio as pin

        model, data, fid = pin_chain(robot)
        ffk = pin.framesForwardKinematics
        pp = np.empty((len(check_q), 3))
        rr = np.empty((len(check_q), 3, 3))
        for i, q in enumerate(check_q):
            ffk(model, data, np.ascontiguousarray(q))
            pp[i] = data.oMf[fid].translation
            rr[i] = data.oMf[fid].rotation
        errors["pinocchio loop"] = _check("pinocchio", chain, pp, rr, ref_pos, ref_rot)
        rows = [np.ascontiguousarray(q) for q in theta[: batch["pinocchio loop"]]]
        out_p = np.empty((len(rows), 3))
        out_r = np.empty((len(rows), 3, 3))
        oMf = data.oMf

        def pin_loop() -> None:
            for q in rows:
                ffk(model, data, q)

        def pin_loop_copy() -> None:
            for i, q in enumerate(rows):
                ffk(model, data, q)
                m = oMf[fid]
                out_p[i] = m.translation
                out_r[i] = m.rotation

        runners["pinocchio loop"] = pin_loop
        runners["pinocchio loop+copy"] = pin_loop_copy
        batch = {**batch, "pinocchio loop+copy": batch["pinocchio loop"]}
    except ImportError as exc:
        skipped["pinocchio loop"] = f"{type(exc).__name__}: {exc}"

    for fn in runners.values():  # warm-up: JIT, caches, first-touch pages
        fn()
    times: dict[str, list[float]] = {k: [] for k in runners}
    for _ in range(rounds):
        for name, fn in runners.items():
            times[name].append(_timed(fn))
    rate = {k: [batch[k] / t for t in v] for k, v in times.items()}
    result: dict[str, Any] = {
        "chain": chain,
        "n_joints": n,
        "batch": {k: batch[k] for k in runners},
        "configs_per_s": {k: statistics.median(v) for k, v in rate.items()},
        "configs_per_s_min_max": {k: (min(v), max(v)) for k, v in rate.items()},
        "max_abs_diff_vs_rtrkit": errors,
        "skipped": skipped,
        "ratios": {},
    }
    pairs = [
        ("numba", "rtrkit numba", "rtb ETS.eval"),
        ("numba", "rtrkit numba", "pinocchio loop"),
        ("numba", "rtrkit numba", "pinocchio loop+copy"),
        ("numba out=", "rtrkit numba out=", "pinocchio loop"),
    ]
    for label, ours, base in pairs:
        if base in rate:
            per_round = [a / b for a, b in zip(rate[ours], rate[base], strict=True)]
            result["ratios"][f"{label}/{base}"] = statistics.median(per_round)
            result["ratios"][f"{label}/{base} min..max"] = (min(per_round), max(per_round))
    return result


def batch_sweep(robot: Robot, sizes: tuple[int, ...], *, rounds: int) -> dict[int, float]:
    """rtrkit numba throughput (default API, fresh outputs) against the batch size.

    Small batches stay in the core's caches and reuse freed memory; large ones stream from
    memory and touch fresh output pages on every call.
    """
    theta = np.random.default_rng(1).uniform(
        -robot.limit_rad, robot.limit_rad, (max(sizes), robot.n_joints)
    )
    out = {}
    for size in sizes:
        q = theta[:size]
        reps = max(rounds, 2_000_000 // size)
        tip_pose_batch(robot, q, backend="numba")
        out[size] = statistics.median(
            size / _timed(lambda q=q: tip_pose_batch(robot, q, backend="numba"))
            for _ in range(reps)
        )
    return out


def _fmt_rate(x: float) -> str:
    return f"{x / 1e6:8.2f} M/s" if x >= 1e5 else f"{x / 1e3:8.1f} k/s"


def main() -> dict[str, Any]:
    if not has_compiled_kernels():
        raise RuntimeError("bench_fk needs the numba extra (pip install rtrkit[fast])")
    quick = os.environ.get("RTR_BENCH_QUICK", "") not in ("", "0")
    rounds = 3 if quick else 7
    batch = {
        "rtrkit numba": 20_000 if quick else 1_000_000,
        "rtrkit numpy": 20_000 if quick else 200_000,
        "rtb ETS.eval": 10_000 if quick else 100_000,
        "pinocchio loop": 5_000 if quick else 50_000,
    }
    rng = np.random.default_rng(20261213)
    results = [bench_chain(c, r, rounds=rounds, batch=batch, rng=rng) for c, r in chains()]

    contenders = [
        "rtrkit numba",
        "rtrkit numba out=",
        "rtrkit numpy",
        "rtb ETS.eval",
        "pinocchio loop",
        "pinocchio loop+copy",
    ]
    print(
        f"\nBatch FK, tip position + orientation, one core; median of {rounds} interleaved rounds"
    )
    print(f"machine: {_machine()}")
    print(
        "| chain | "
        + " | ".join(contenders)
        + " | numba/rtb | numba/pin loop | numba/pin loop+copy | numba out=/pin loop |"
    )
    print("|---" * (len(contenders) + 5) + "|")
    for res in results:
        cells = [
            _fmt_rate(res["configs_per_s"][c]) if c in res["configs_per_s"] else "n/a"
            for c in contenders
        ]
        ratios = [
            f"{res['ratios'][k]:.1f}×" if k in res["ratios"] else "n/a"
            for k in (
                "numba/rtb ETS.eval",
                "numba/pinocchio loop",
                "numba/pinocchio loop+copy",
                "numba out=/pinocchio loop",
            )
        ]
        print(f"| {res['chain']} | " + " | ".join(cells) + " | " + " | ".join(ratios) + " |")
    print("batch sizes: " + ", ".join(f"{k} {v:,}" for k, v in results[0]["batch"].items()))
    worst = max(max(r["max_abs_diff_vs_rtrkit"].values()) for r in results)
    print(f"all baselines agree with rtrkit to {worst:.1e} (tolerance {AGREEMENT_TOL:g})")

    spatial7 = next(r for r in results if r["chain"] == "spatial-7")
    ratios = spatial7["ratios"]
    r_rtb = ratios.get("numba/rtb ETS.eval")
    r_pin = ratios.get("numba/pinocchio loop")
    r_pin_copy = ratios.get("numba/pinocchio loop+copy")
    targets = {
        "rtb": None if r_rtb is None else bool(r_rtb >= TARGET_RTB),
        "pinocchio loop": None if r_pin is None else bool(r_pin >= TARGET_PIN),
        "pinocchio loop+copy": None if r_pin_copy is None else bool(r_pin_copy >= TARGET_PIN),
    }

    def line(label: str, key: str, target: float) -> str:
        if key not in ratios:
            return f"  vs {label}: n/a ({spatial7['skipped']})"
        lo, hi = ratios[f"{key} min..max"]
        return f"  vs {label}: {ratios[key]:.1f}× (rounds {lo:.1f}..{hi:.1f}; target ≥ {target:g}×)"

    rate = spatial7["configs_per_s"]
    summary = [
        f"spatial-7: rtrkit numba {rate['rtrkit numba'] / 1e6:.1f} M configs/s "
        f"({rate['rtrkit numba out='] / 1e6:.1f} M/s with out=)",
        line("rtb ETS.eval", "numba/rtb ETS.eval", TARGET_RTB),
        line("pinocchio loop", "numba/pinocchio loop", TARGET_PIN),
        line("pinocchio loop+copy", "numba/pinocchio loop+copy", TARGET_PIN),
        line("pinocchio loop, rtrkit with out=", "numba out=/pinocchio loop", TARGET_PIN),
    ]
    sizes = (1_000, 10_000) if quick else (1_000, 10_000, 100_000, 1_000_000)
    sweep = batch_sweep(Robot.load("spatial-7"), sizes, rounds=rounds)
    print(
        "rtrkit numba, spatial-7, by batch size: "
        + ", ".join(f"{k:,}: {v / 1e6:.1f} M/s" for k, v in sweep.items())
    )
    print("versions: " + ", ".join(f"{k} {v}" for k, v in _versions().items()))
    for line in summary:
        print(line)
    return {
        "machine": _machine(),
        "versions": _versions(),
        "rounds": rounds,
        "quick": quick,
        "results": results,
        "batch_sweep_spatial7": sweep,
        "targets_met": targets,
        "summary": summary,
    }


if __name__ == "__main__":
    main()
    sys.exit(0)
