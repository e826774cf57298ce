# planar-7 must end with joint 1 at -20 deg and joint 5 at +15 deg, between two pins.
# Bending joint 1 first leaves t1 holding it. Joint 5, unlocked under that tension, snaps
# to -20 deg and its tip lands in the right-hand pin. Bending joint 5 first instead leaves
# t2 holding it, and joint 1, unlocked next, snaps to +15 deg into the left-hand pin.
# The 2-step plan pays t1 out before unlocking joint 5 (a relaxation, docs/model.md), so
# joint 5 does not snap. Without relaxations (planner.relax: false) the planner needs
# 4 steps and more than twice the pack time.
name: relax-before-unlock
description: planar-7 must hold joint 1 at -20 deg and joint 5 at +15 deg between two pins;
  unlocked under the tension that holds joint 1, joint 5 would snap into the right-hand pin.
robot: planar-7
link_radius: 0.002
obstacles:
  - {type: circle, name: pin-right, centre: [0.031, 0.066], radius: 0.0025}
  - {type: circle, name: pin-left, centre: [-0.012, 0.04], radius: 0.003}
goal: {theta_deg: [-20, 0, 0, 0, 15, 0, 0]}
