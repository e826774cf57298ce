"""Scale-out sweeps on Dask: dexterity atlases (targets × division counts) and design sweeps
(joint count × joint range × link pitch → workspace area).

Every task is a pure top-level function of plain data (the robot as a dict), so the serial path
and the Dask path compute exactly the same numbers; the Dask path only distributes them.
``scheduler``: ``"serial"`` (in this process), ``"local"`` (a ``dask.distributed.LocalCluster``
on this machine, the default) or a scheduler address such as ``tcp://10.0.0.5:8786``.
Dask is the optional extra ``rtrkit[dask]``; it is imported only when used.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from rtrkit.model.errors import CommandError
from rtrkit.model.robot import Robot

Progress = Callable[[int, int], None] | None


def run_tasks(
    fn: Callable[[Any], Any],
    tasks: Sequence[Any],
    *,
    scheduler: str = "local",
    workers: int | None = None,
    processes: bool = True,
    progress: Progress = None,
) -> list[Any]:
    """``[fn(t) for t in tasks]``, serially or on a Dask cluster; results in task order."""
    n = len(tasks)
    if scheduler == "serial":
        out = []
        for i, t in enumerate(tasks):
            out.append(fn(t))
            if progress is not None:
                progress(i + 1, n)
        return out
    try:
        from dask.distributed import Client, LocalCluster, as_completed
    except ImportError:  # pragma: no cover - depends on the environment
        raise CommandError(
            "Dask is not installed: pip install 'rtrkit[dask]' (or use --serial)"
        ) from None
    cluster = None
    if scheduler == "local":
        nw = workers or max(1, min(4, _cpu_count()))
        cluster = LocalCluster(
            n_workers=nw,
            threads_per_worker=1,
            processes=processes,
            dashboard_address=None,
            silence_logs=40,
        )
        client = Client(cluster)
    else:
        try:
            client = Client(scheduler, timeout=10)
        except OSError as exc:
            raise CommandError(f"--scheduler {scheduler!r}: cannot connect ({exc})") from None
    try:
        futures = client.map(fn, list(tasks), pure=False)
        index = {f.key: i for i, f in enumerate(futures)}
        results: list[Any] = [None] * n
        done = 0
        for fut in as_completed(futures):
            results[index[fut.key]] = fut.result()
            done += 1
            if progress is not None:
                progress(done, n)
        return results
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def _cpu_count() -> int:
    import os

    return os.cpu_count() or 1


# ---- dexterity atlas --------------------------------------------------------------------------


def atlas_task(task: tuple[dict[str, Any], float, float, int, str, float, float]) -> float:
    """D_p at (y, z) for k equal continuous divisions (mode "equal") or k jointed divisions of equal
    joint counts (mode "joints"). Pure function of plain data."""
    from rtrkit.analysis.planar_dexterity import dexterity

    robot_dict, y, z, k, mode, res, outer = task
    rb = Robot.from_dict(robot_dict)
    if mode == "equal":
        r = dexterity(
            rb, (0.0, y, z), ratios=[1.0 / k] * k, resolution_deg=res, outer_resolution_deg=outer
        )
    else:
        counts = _equal_counts(rb.n_joints, k)
        r = dexterity(
            rb, (0.0, y, z), divisions=counts, resolution_deg=res, outer_resolution_deg=outer
        )
    return float(r.dexterity)


def _equal_counts(n: int, k: int) -> list[int]:
    if not 1 <= k <= n:
        raise CommandError(f"{k} divisions of {n} joints: give 1..{n}")
    base, extra = divmod(n, k)
    return [base + (1 if i < extra else 0) for i in range(k)]


@dataclass(frozen=True)
class Atlas:
    robot: str
    y_m: np.ndarray  # (ny,)
    z_m: np.ndarray  # (nz,)
    divisions: tuple[int, ...]
    mode: str
    dexterity: np.ndarray  # (len(divisions), ny, nz)
    resolution_deg: tuple[float, float]
    scheduler: str

    def summary(self) -> dict[str, Any]:
        return {
            "robot": self.robot,
            "mode": self.mode,
            "y_m": self.y_m.tolist(),
            "z_m": self.z_m.tolist(),
            "divisions": list(self.divisions),
            "dexterity": self.dexterity.tolist(),
            "max_dexterity": {
                str(k): float(self.dexterity[i].max()) for i, k in enumerate(self.divisions)
            },
            "resolution_deg": list(self.resolution_deg),
            "scheduler": self.scheduler,
        }


def dexterity_atlas(
    robot: Robot,
    y_m: Sequence[float],
    z_m: Sequence[float],
    divisions: Sequence[int],
    *,
    mode: str = "equal",
    resolution_deg: tuple[float, float] = (2.0, 12.0),
    scheduler: str = "local",
    workers: int | None = None,
    processes: bool = True,
    progress: Progress = None,
) -> Atlas:
    """D_p over a grid of targets (x = 0) for each division count."""
    if mode not in ("equal", "joints"):
        raise CommandError(f"mode {mode!r}: valid are equal (continuous divisions) and joints")
    rd = robot.to_dict()
    tasks = [
        (rd, float(y), float(z), int(k), mode, *resolution_deg)
        for k, y, z in itertools.product(divisions, y_m, z_m)
    ]
    vals = run_tasks(
        atlas_task,
        tasks,
        scheduler=scheduler,
        workers=workers,
        processes=processes,
        progress=progress,
    )
    arr = np.array(vals, dtype=float).reshape(len(divisions), len(y_m), len(z_m))
    return Atlas(
        robot.name,
        np.asarray(y_m, float),
        np.asarray(z_m, float),
        tuple(int(k) for k in divisions),
        mode,
        arr,
        resolution_deg,
        scheduler,
    )


# ---- design sweep -------------------------------------------------------------------------------


def design_task(task: tuple[dict[str, Any], int, float, float, float]) -> dict[str, float]:
    """Workspace area of the planar RTR with n joints, ±limit and pitch (d1 = d3 = pitch / 2)."""
    from rtrkit.analysis.workspace import propagate

    robot_dict, n, limit_deg, pitch_m, step_m = task
    d = dict(robot_dict)
    d["name"] = f"design-{n}-{limit_deg:g}-{pitch_m * 1e3:g}mm"
    d["joints"] = {**d["joints"], "axes": "planar", "count": n, "limit_deg": limit_deg}
    for key in ("k_free", "k_lock"):
        if isinstance(d["joints"].get(key), list):
            d["joints"][key] = d["joints"][key][0]
    d["geometry"] = {**d["geometry"], "d1": pitch_m / 2, "d3": pitch_m / 2, "tip_offset": pitch_m}
    d["segments"] = None
    rb = Robot.from_dict(d)
    cs, _ = propagate(rb, step_m)
    return {
        "n_joints": n,
        "limit_deg": limit_deg,
        "pitch_m": pitch_m,
        "area_m2": cs.measure,
        "length_m": rb.total_length_m,
        "step_m": step_m,
    }


def design_sweep(
    robot: Robot,
    joints: Sequence[int],
    limits_deg: Sequence[float],
    pitches_m: Sequence[float],
    *,
    step_m: float = 4e-4,
    scheduler: str = "local",
    workers: int | None = None,
    processes: bool = True,
    progress: Progress = None,
) -> list[dict[str, float]]:
    """Workspace areas over joint count × joint range × link pitch (planar RTRs)."""
    if not (step_m > 0) or not math.isfinite(step_m):
        raise CommandError(f"--step {step_m}: give a positive grid step")
    rd = robot.to_dict()
    tasks = [
        (rd, int(n), float(lim), float(p), float(step_m))
        for n, lim, p in itertools.product(joints, limits_deg, pitches_m)
    ]
    return run_tasks(
        design_task,
        tasks,
        scheduler=scheduler,
        workers=workers,
        processes=processes,
        progress=progress,
    )
