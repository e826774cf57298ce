"""Inter-segmental coupling: a TDR whose segments have their own tendons, against the RTR.

Builds a 2-segment planar TDR from a robot-file dict (``tendon_sets``), pulls its distal
tendon, and shows that the proximal segment bends too; then the RTR with the same joints
(proximal joints locked) and the proximal tension that would hold the TDR still.
Run: python examples/ex03_coupling.py
"""

from __future__ import annotations

import numpy as np

from rtrkit import Robot
from rtrkit.analysis.coupling import coupling_report, decoupling_tensions
from rtrkit.model.routed_statics import RoutedProblem, solve_routed

robot = Robot.load("planar-7").with_changes(
    name="my-tdr",
    segments=[3, 4],
    tendon_sets=[
        {"pairs": "planar", "radius": 0.004, "offset_deg": 0.0},
        {"pairs": "planar", "radius": 0.003, "offset_deg": 0.0},  # inner holes
    ],
)
prob = RoutedProblem.build(robot, mu=0.085)
names = prob.routing.names  # ('s1.t1', 's1.t2', 's2.t1', 's2.t2')
tension = np.zeros(len(names))
tension[names.index("s2.t1")] = 0.5
eq = solve_routed(prob.with_tension(tension))
verdict = "stable" if eq.stable else "unstable"
print("s2.t1 at 0.5 N:", ", ".join(f"{a:+.2f}°" for a in eq.theta_deg), f"({verdict})")

dec = decoupling_tensions(prob, names.index("s2.t1"), 0.5, np.zeros(robot.n_joints))
# 0.375 N = 0.5 N x 3 mm / 4 mm: equal moments at the straight proximal joints
print(f"hold segment 1: add {dec.added_tension_n}, residual {dec.residual_nm:.2g} N·m")

rep = coupling_report(robot, "s2.t1", max_tension_n=0.5, steps=6, mu=0.085)
for kind, per_n in rep.per_newton_deg.items():
    print(f"{kind:>11}: proximal bend {per_n:+.3f} °/N of distal tension")
