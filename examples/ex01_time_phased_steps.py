"""Walk a spatial RTR through unlock-bend-lock steps with the ideal model.

Run: python examples/ex01_time_phased_steps.py [OUT_DIR]
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from rtrkit import Robot, RobotState, ideal
from rtrkit.model.kinematics import tip_pose_batch
from rtrkit.viz.plotting import plot_sequence

out = Path(sys.argv[1] if len(sys.argv) > 1 else "example-out")
robot = Robot.load("spatial-7")
state = RobotState.straight(robot)  # every joint locked at 0°, no tension
postures = [(state.theta_rad, state.locked)]

# Step 1: unlock joints 1-3 (0-based 0..2) and pull t2 by 3 mm: the free x-joints bend to θ > 0.
r1 = ideal.step(robot, state, [0, 1, 2], displacement_m={1: 0.003}, relative=True)
print(
    "after step 1:",
    np.round(r1.after.theta_deg, 3),
    "held tension (N):",
    np.round(r1.after.tension_n, 4),
)
postures.append((r1.after.theta_rad, r1.after.locked))

# Step 2: unlock joints 5 and 7. Under the held tension they snap to the same free angle.
r2 = ideal.step(robot, r1.after, [4, 6])
print("snap at unlock (deg):", np.round(np.degrees(r2.snap_rad), 3))
postures.append((r2.after.theta_rad, r2.after.locked))

# Step 3: unlock joints 4-7 and command the common free angles of both groups.
r3 = ideal.step(
    robot, r2.after, [3, 4, 5, 6], angle_rad={0: np.radians(-15.0), 1: np.radians(20.0)}
)
postures.append((r3.after.theta_rad, r3.after.locked))
pos, rot = tip_pose_batch(robot, r3.after.theta_rad)
print("final angles (deg):", np.round(r3.after.theta_deg, 3))
print("tip position (mm):", np.round(pos * 1e3, 3), "tip z axis:", np.round(rot[:, 2], 4))
print("motor displacements (mm):", np.round(r3.displacement_m * 1e3, 4))

fig = plot_sequence(robot, postures, ["start", "step 1", "step 2", "step 3"], out / "steps.png")
print("figure:", fig)
