# Issue 14's user report, built by hand: planar-7 reaches a point under a shelf, above a
# post, with a tip-position goal (1.5 mm). A 3-step plan exists (the witness, below); the
# lattice planner (method: lattice) finds none; method: refine (the default) plans it with a
# suffix plan into its sampled goal set (docs/planning.md, "Planning in clutter").
#
# Witness (1-based joints, commanded angles off the 9° and 6° lattices; straight start):
#   step 1: unlock 1-7, command -27.6°  (the whole chain arcs right, away from the shelf)
#   step 2: unlock 3-7, command +47.1°  (the distal part curls back left, over the post)
#   step 3: unlock 5-7, command +11.9°  (the tip part unrolls under the shelf)
# Its certified clearance is 2.31 mm over the whole motion (every snap order; 0.05° sampling),
# tests/plan_check.py passes on it (tests/test_planning_shelf.py).
name: shelf-and-post
description: >-
  planar-7 reaches under a shelf on its left, above a post: the chain must bend right
  proximally, curl back left distally and unroll its tip part into the gap (an S/hook).
  Not one of the built-in scenarios.
robot: planar-7
link_radius: 0.002
obstacles:
  - {type: box, name: shelf, centre: [-0.035, 0.059], size: [0.05, 0.006]}
  - {type: circle, name: post, centre: [-0.02853, 0.02761], radius: 0.00649}
goal:
  tip_position: [-0.01834, 0.05076]
  position_tolerance: 0.0015
