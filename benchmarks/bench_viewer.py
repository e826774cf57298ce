"""Viewer benchmark: slider event -> new scene, 7 joints (target < 30 ms).

A running ``rtrkit.viz.viewer.Viewer`` (a real viser server on a loopback port) receives a
sweep of tension-slider events (``slider.value = x`` on the server runs the same callback a
browser event runs): each event solves the statics (robot's μ, held tensions, hysteresis
sign) and sends the new link poses, joint colours and tendon polylines. Side by side, in
the same process on the same inputs: ``rtrkit.model.statics.solve`` alone (the baseline)
and the scene values alone (``RobotModel.posture``). Figures are per event; the ratio is
event / solve. What the browser then does (websocket transfer, WebGL drawing) is not
included: the server-side part is what the viewer controls. The same for the routed
viewer of a TDR with tendon_sets (tdr2-planar, tdr3-spatial: a distal tension slider),
against ``solve_routed`` alone.
"""

from __future__ import annotations

import socket
import time
from typing import Any

import numpy as np


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _case(target: str, free: list[int], tendon: str) -> dict[str, Any]:
    from rtrkit.model import statics
    from rtrkit.viz.viewer import Viewer

    k = int(tendon[1]) - 1
    with Viewer(target, port=_free_port()) as v:
        for j in range(1, v.robot.n_joints + 1):
            v.gui[f"J{j} locked"].value = j not in free
        values = np.concatenate([np.linspace(0.05, 2.0, 40), np.linspace(2.0, 0.05, 40)])
        slider = v.gui[f"{tendon} tension"]
        slider.value = float(values[0])  # warm-up (JIT, first messages)
        event, solve, scene = [], [], []
        for x in values[1:]:
            before = v.state
            t0 = time.perf_counter()
            slider.value = round(float(x), 2)
            event.append(time.perf_counter() - t0)
            res = v.last_result
            tension = np.zeros(4)
            tension[k] = round(float(x), 2)
            t0 = time.perf_counter()
            statics.solve(
                v.robot,
                before.locked,
                before.theta_rad,
                tension_n=tension,
                motion_sign=res.motion_sign,
                mu=v.robot.mu,
                theta_init_rad=before.theta_rad,
            )
            solve.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            v.model.posture(
                res.theta_rad, before.locked, tension_n=res.tension_n, at_stop=res.at_stop
            )
            scene.append(time.perf_counter() - t0)
        return {
            "target": target,
            "robot": v.robot.name,
            "joints": v.robot.n_joints,
            "free": free,
            "tendon": tendon,
            "events": len(event),
            "event_median_ms": 1e3 * float(np.median(event)),
            "event_p95_ms": 1e3 * float(np.percentile(event, 95)),
            "solve_median_ms": 1e3 * float(np.median(solve)),
            "scene_median_ms": 1e3 * float(np.median(scene)),
        }


def _routed_case(target: str, tendon: str) -> dict[str, Any]:
    """The same for a TDR with tendon_sets: a distal tension slider, each event a
    ``solve_routed`` (warm start) and the routed scene; baseline: ``solve_routed`` alone."""
    from rtrkit.model.routed_statics import solve_routed
    from rtrkit.viz.viewer import Viewer

    with Viewer(target, port=_free_port()) as v:
        k = v.routing.index(tendon)
        values = np.concatenate([np.linspace(0.05, 2.0, 40), np.linspace(2.0, 0.05, 40)])
        slider = v.gui[f"{tendon} tension"]
        slider.value = float(values[0])  # warm-up
        event, solve, scene = [], [], []
        for x in values[1:]:
            before = v.last_result
            t0 = time.perf_counter()
            slider.value = round(float(x), 2)
            event.append(time.perf_counter() - t0)
            res = v.last_result
            tension = np.zeros(v.routing.n_tendons)
            tension[k] = round(float(x), 2)
            t0 = time.perf_counter()
            solve_routed(
                v.robot,
                v.routing,
                tension_n=tension,
                motion_sign=res.motion_sign,
                mu=v.robot.mu,
                theta_init_rad=before.theta_rad,
            )
            solve.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            v.model.posture(
                res.theta_rad, np.zeros(v.robot.n_joints, bool), tension_n=res.tension_n
            )
            scene.append(time.perf_counter() - t0)
        return {
            "target": target,
            "tendon": tendon,
            "events": len(event),
            "event_median_ms": 1e3 * float(np.median(event)),
            "event_p95_ms": 1e3 * float(np.percentile(event, 95)),
            "solve_median_ms": 1e3 * float(np.median(solve)),
            "scene_median_ms": 1e3 * float(np.median(scene)),
        }


def main() -> dict[str, Any]:
    rows = [
        _case("planar-7", list(range(1, 8)), "t2"),
        _case("spatial-7", [1, 3, 5, 7], "t2"),
        _case("obstacle-avoidance", [3, 4], "t2"),
    ]
    print(
        f"{'target':20s} {'joints':>6s} {'free':>12s} | {'event ms':>8s} {'p95 ms':>7s} | "
        f"{'solve ms':>8s} {'scene ms':>8s} {'event/solve':>11s}"
    )
    for r in rows:
        print(
            f"{r['target']:20s} {r['joints']:6d} {','.join(map(str, r['free'])):>12s} | "
            f"{r['event_median_ms']:8.2f} {r['event_p95_ms']:7.2f} | {r['solve_median_ms']:8.3f} "
            f"{r['scene_median_ms']:8.3f} {r['event_median_ms'] / r['solve_median_ms']:11.1f}"
        )
    routed = [_routed_case("tdr2-planar", "s2.t1"), _routed_case("tdr3-spatial", "s3.t1")]
    for r in routed:
        print(
            f"{r['target'] + ' ' + r['tendon']:20s} {7:6d} {'all (TDR)':>12s} | "
            f"{r['event_median_ms']:8.2f} {r['event_p95_ms']:7.2f} | {r['solve_median_ms']:8.3f} "
            f"{r['scene_median_ms']:8.3f} {r['event_median_ms'] / r['solve_median_ms']:11.1f}"
        )
    worst = max(r["event_p95_ms"] for r in rows)
    summary = [
        f"viewer: slider event -> new scene, 7 joints: worst p95 {worst:.1f} ms (target < 30 ms); "
        + ", ".join(
            f"{r['target']} median {r['event_median_ms']:.1f} ms = "
            f"{r['event_median_ms'] / r['solve_median_ms']:.1f}x the statics solve alone "
            f"({r['solve_median_ms']:.2f} ms)"
            for r in rows
        )
    ]
    summary.append(
        "viewer (routed TDR, distal tension slider): "
        + ", ".join(
            f"{r['target']} median {r['event_median_ms']:.1f} ms (p95 {r['event_p95_ms']:.1f}) "
            f"= {r['event_median_ms'] / r['solve_median_ms']:.1f}x solve_routed alone "
            f"({r['solve_median_ms']:.2f} ms)"
            for r in routed
        )
    )
    return {"rows": rows, "routed_rows": routed, "summary": summary, "worst_p95_ms": worst}


if __name__ == "__main__":
    main()
