"""Dexterity: the set of approach directions at a target (service arc / service ball).

This module gathers the dexterity API in one place; the code lives by concept in

* :mod:`~rtrkit.analysis.divisions` — the robot as a planar chain of divisions (one
  independent angle each: joints sharing an angle, or a constant-curvature arc), its
  forward map and centre line;
* :mod:`~rtrkit.analysis.heading_intervals` — heading intervals on the circle (union
  modulo 2π, measure);
* :mod:`~rtrkit.analysis.heading_contour` — the contour method (marching squares /
  hypercubes on the residual of the closed-form last division);
* :mod:`~rtrkit.analysis.planar_dexterity` — ``D_p(Q)``: :func:`dexterity`, the analytic
  3R and finite-direction methods, the brute-force cross-checks;
* :mod:`~rtrkit.analysis.dexterity_maps` — ``D_p`` over division ratios (maps, the
  maximum) and the paper's constants;
* :mod:`~rtrkit.analysis.service_ball` — ``D_s(Q)`` of a spatial RTR by sampled inverse
  kinematics.

``D_p(Q)`` is the length of the set of tip headings with which the tip reaches ``Q``, over
2π; ``D_s(Q)`` the area of the set of tip z axes, over 4π (docs/model.md#dexterity). See docs/workspace.md.
"""

from __future__ import annotations

from rtrkit.analysis.dexterity_maps import (
    PAPER_MAX_DP,
    PAPER_TARGET_M,
    DexterityMap,
    MaxDexterity,
    dexterity_map,
    max_dexterity,
    max_dexterity_sequence,
    planar3,
    split_seeds,
)
from rtrkit.analysis.divisions import (
    EXTEND,
    Division,
    Progress,
    backbone_yz,
    continuous_length_m,
    divisions_from_ratios,
    divisions_of,
    forward,
)
from rtrkit.analysis.heading_contour import MAX_GRID_POINTS
from rtrkit.analysis.heading_intervals import TWO_PI, FloatArray, arc_measure, merge_circle
from rtrkit.analysis.heading_intervals import _wrap as _wrap
from rtrkit.analysis.planar_dexterity import (
    HEADING_CONVENTION,
    DexterityResult,
    dexterity,
    dexterity_of_divisions,
    sample_dexterity,
    sample_dexterity_robot,
)
from rtrkit.analysis.planar_dexterity import _default_res as _default_res
from rtrkit.analysis.planar_dexterity import _target_yz as _target_yz
from rtrkit.analysis.service_ball import SpatialDexterityResult, spatial_dexterity, sphere_bins

# The public API; the private helpers imported ``as`` themselves (_wrap, _default_res,
# _target_yz) stay importable from here for callers of the one-module version.
__all__ = [
    "EXTEND",
    "HEADING_CONVENTION",
    "MAX_GRID_POINTS",
    "PAPER_MAX_DP",
    "PAPER_TARGET_M",
    "TWO_PI",
    "DexterityMap",
    "DexterityResult",
    "Division",
    "FloatArray",
    "MaxDexterity",
    "Progress",
    "SpatialDexterityResult",
    "arc_measure",
    "backbone_yz",
    "continuous_length_m",
    "dexterity",
    "dexterity_map",
    "dexterity_of_divisions",
    "divisions_from_ratios",
    "divisions_of",
    "forward",
    "max_dexterity",
    "max_dexterity_sequence",
    "merge_circle",
    "planar3",
    "sample_dexterity",
    "sample_dexterity_robot",
    "spatial_dexterity",
    "sphere_bins",
    "split_seeds",
]
