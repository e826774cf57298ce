"""Capture the paper's six experiments on a simulated bench, then calibrate μ.

The simulated pack runs on a pty; a simulated robot on it (true μ = 0.12, where the robot
file says 0.085) is "tracked" and streamed through a real OpenIGTLink server on loopback;
``rtr capture``'s library drives the pack, answers its own load prompts by hanging the
weights on the bench, records 20 frames per experiment and writes the measurement folder;
the calibration fits μ to it. docs/capture.md.

Run: python examples/ex04_capture_bench.py [OUT_DIR]
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import yaml
from scipy.spatial.transform import Rotation

from rtrkit.analysis.calibration import calibrate, estimate, load_measurements
from rtrkit.analysis.calibration.synth import PAPER_CONDITIONS
from rtrkit.cli.capture import CaptureOptions, capture, load_capture_spec
from rtrkit.model.loads import Payload
from rtrkit.model.robot import Robot
from rtrkit.pack.driver import Pack
from rtrkit.pack.sim import PackSimulator
from rtrkit.pack.tracker import open_tracker
from rtrkit.pack.tracker.bench import SimulatedBench

out = Path(sys.argv[1] if len(sys.argv) > 1 else "example-out")
out.mkdir(parents=True, exist_ok=True)
robot = Robot.load("paper-prototype")
points = {
    "B0": {"link": 0, "offset_m": [0.02, 0.0, 0.0]},
    "B1": {"link": 0, "offset_m": [0.0, 0.02, 0.0]},
    "B2": {"link": 0, "offset_m": [-0.02, -0.02, 0.0]},
}
points.update({f"L{j}": {"link": j, "offset_m": [0.006, 0.0, 0.005]} for j in range(1, 8)})
doc = {
    "robot": robot.name,
    "tracker": {"points": points},
    "experiments": [c.model_dump() for c in PAPER_CONDITIONS],
}
(out / "bench.yaml").write_text(yaml.safe_dump(doc, sort_keys=False), encoding="utf-8")
spec = load_capture_spec(out / "bench.yaml")

pose = np.eye(4)  # the tracker 1.2 m away, turned
pose[:3, :3] = Rotation.from_euler("xyz", [30, -50, 120], degrees=True).as_matrix()
pose[:3, 3] = [0.3, -0.2, 1.1]
truth = robot.with_changes(friction={"mu": 0.12})
conditions = {c.id: c for c in PAPER_CONDITIONS}

sim = PackSimulator(robot, speed=50.0).start()
bench = SimulatedBench(truth, sim, spec.layout, T_tracker_base=pose, noise_mm=0.25).start()


def person(experiment, prompt: str) -> bool:
    """The person at the bench: take the weights off, or hang this experiment's."""
    print(prompt)
    c = conditions[experiment.id]
    if prompt.startswith("unload"):
        bench.hang()
    else:
        pay = None if c.payload is None else Payload(c.payload.mass_kg, tuple(c.payload.pulley_m))  # type: ignore[arg-type]
        bench.hang(c.tension_n, pay)
    return True


try:
    source = open_tracker(bench.url)  # OpenIGTLink, mm
    try:
        with Pack(sim.device) as pack:
            opts = CaptureOptions(frames=20, settle_window_s=0.2, settle_mm_s=5.0)
            capture(
                spec, pack, source, out / "m", opts, confirm=person, record=out / "capture.mcap"
            )
    finally:
        source.close()
finally:
    bench.stop()
    sim.stop()

res = calibrate(estimate(load_measurements(out / "m")), ("mu",), bootstrap=0)
mu = res.parameter("mu")
lo, hi = mu.ci95
print(f"mu = {mu.value:.4f} ± {mu.stderr:.4f} (95 % [{lo:.4f}, {hi:.4f}]); true 0.12")
assert abs(mu.value - 0.12) < 4 * mu.stderr + 1e-3, "the calibration did not recover μ"
