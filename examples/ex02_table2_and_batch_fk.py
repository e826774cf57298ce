"""The paper's Table II, then forward kinematics of a million configurations at once.

Run: python examples/ex02_table2_and_batch_fk.py
"""

from __future__ import annotations

import time

import numpy as np

from rtrkit import Robot
from rtrkit.analysis.reproduce import table2
from rtrkit.model.kinematics import tip_pose_batch

for case in table2():
    print(f"Table II case {case.case}: " + ", ".join(f"{a:+.2f}" for a in case.theta_deg))

robot = Robot.load("spatial-7")
rng = np.random.default_rng(0)
theta = rng.uniform(-robot.limit_rad, robot.limit_rad, (1_000_000, robot.n_joints))
tip_pose_batch(robot, theta[:10])  # compile the kernel once (numba extra)
t0 = time.perf_counter()
pos, rot = tip_pose_batch(robot, theta)
dt = time.perf_counter() - t0
print(
    f"{len(theta):,} tip poses in {dt:.3f} s; reach of the sampled tips: "
    f"{np.linalg.norm(pos, axis=1).max() * 1e3:.2f} mm"
)
