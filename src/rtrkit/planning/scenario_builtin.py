"""The built-in scenarios, usable by name wherever a scenario file is accepted.

The paper's two demonstrations reconstructed for ``paper-prototype`` (obstacle avoidance
under a bar; tip target alignment around two balls) and four harder planar cases on
``planar-7`` (a narrow gap, posts on both sides, a tip behind a wall, the confined channel
of the paper's figure). Each is kept as the YAML text a user would write
(:data:`SCENARIOS`), so that a built-in goes through exactly the validation of a file.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import yaml

__all__ = ["SCENARIOS"]


def _channel_walls(
    points_m: list[list[float]], half_width_m: float, thickness_m: float
) -> list[list[list[float]]]:
    """Two wall polygons hugging a polyline (y, z) on both sides (for confined-channel)."""
    pts = np.asarray(points_m, dtype=float)
    seg = np.diff(pts, axis=0)
    nrm = np.stack([-seg[:, 1], seg[:, 0]], axis=1)
    nrm /= np.linalg.norm(nrm, axis=1, keepdims=True)
    # vertex normals: mean of the adjacent segment normals, scaled to keep the offset
    vn = np.vstack([nrm[:1], 0.5 * (nrm[:-1] + nrm[1:]), nrm[-1:]])
    vn /= np.linalg.norm(vn, axis=1, keepdims=True)
    walls = []
    for side in (1.0, -1.0):
        inner = pts + side * half_width_m * vn
        outer = pts + side * (half_width_m + thickness_m) * vn
        poly = np.vstack([inner, outer[::-1]])
        walls.append([[round(float(a), 6), round(float(b), 6)] for a, b in poly])
    return walls


def _paper_demonstrations() -> dict[str, dict[str, Any]]:
    """The paper's two demonstrations, reconstructed for paper-prototype."""
    return {
        "obstacle-avoidance": {
            "name": "obstacle-avoidance",
            "description": "The paper's first demonstration, reconstructed for paper-prototype: the "
            "robot leans to one side (x-joints at +20°) and must reach the mirrored posture (-20°) "
            "under a bar across its top; swinging straight across hits the bar, so it contracts, "
            "swings across and extends. Motion in the y-z plane (x-joints only), as in the paper's figure.",
            "robot": "paper-prototype",
            "start": {"theta_deg": [20, 0, 20, 0, 20, 0, 20]},
            "link_radius": 0.002,
            "obstacles": [
                {
                    "type": "capsule",
                    "name": "bar",
                    "a": [-0.08, 0.0, 0.072],
                    "b": [0.08, 0.0, 0.072],
                    "radius": 0.004,
                }
            ],
            "goal": {"theta_deg": [-20, 0, -20, 0, -20, 0, -20]},
            "planner": {"groups": ["x"]},
        },
        "target-alignment": {
            "name": "target-alignment",
            "description": "The paper's second demonstration, reconstructed for paper-prototype: "
            "from the straight posture, bring the tip to a target point and align the tip's z axis "
            "with the target's direction, around two balls in the way (spatial: both axis groups).",
            "robot": "paper-prototype",
            "link_radius": 0.002,
            "obstacles": [
                {
                    "type": "sphere",
                    "name": "ball-1",
                    "centre": [0.012, -0.010, 0.066],
                    "radius": 0.006,
                },
                {
                    "type": "sphere",
                    "name": "ball-2",
                    "centre": [0.032, -0.012, 0.034],
                    "radius": 0.006,
                },
            ],
            "goal": {
                "tip_position": [0.027, -0.0329, 0.0517],
                "position_tolerance": 0.0015,
                "direction": [0.475, -0.87, 0.134],
                "heading_tolerance_deg": 5,
            },
        },
    }


def _planar_scenarios() -> dict[str, dict[str, Any]]:
    """Harder planar cases on planar-7, the paper's confined channel among them."""
    channel = [
        [0.0, -0.004],
        [0.0, 0.005],
        [-0.00342, 0.0144],
        [-0.00985, 0.0221],
        [-0.0185, 0.0271],
        [-0.0284, 0.0288],
    ]
    left, right = _channel_walls(channel, 0.0035, 0.003)
    return {
        "narrow-gap": {
            "name": "narrow-gap",
            "description": "planar-7 stands in a 7 mm gap between two pins at 50 mm height (links "
            "4 mm thick: 1.5 mm to spare each side), so the joints below the gap can hardly move; "
            "the tip must reach a point to the left above the pins, past a third pin.",
            "robot": "planar-7",
            "link_radius": 0.002,
            "obstacles": [
                {"type": "circle", "name": "pin-left", "centre": [-0.0085, 0.05], "radius": 0.0035},
                {"type": "circle", "name": "pin-right", "centre": [0.0085, 0.05], "radius": 0.0035},
                {"type": "circle", "name": "cap", "centre": [0.012, 0.075], "radius": 0.004},
            ],
            "goal": {"tip_position": [-0.02, 0.06], "position_tolerance": 0.0015},
        },
        "both-sides": {
            "name": "both-sides",
            "description": "planar-7 between two posts (one on each side of its middle) and under a "
            "third one: the proximal joints can hardly bend, the distal ones must curl right "
            "without sweeping through the post above.",
            "robot": "planar-7",
            "link_radius": 0.002,
            "obstacles": [
                {
                    "type": "circle",
                    "name": "post-left",
                    "centre": [-0.0135, 0.03],
                    "radius": 0.0065,
                },
                {
                    "type": "circle",
                    "name": "post-right",
                    "centre": [0.0135, 0.03],
                    "radius": 0.0065,
                },
                {"type": "circle", "name": "post-top", "centre": [0.012, 0.071], "radius": 0.005},
            ],
            "goal": {"theta_deg": [0, 0, 0, -30, -30, -30, -30]},
        },
        "tip-behind-obstacle": {
            "name": "tip-behind-obstacle",
            "description": "planar-7 must reach over a wall and point its tip down at a target "
            "behind it (tip goal with heading).",
            "robot": "planar-7",
            "link_radius": 0.002,
            "obstacles": [
                {
                    "type": "polygon",
                    "name": "wall",
                    "vertices": [
                        [0.014, 0.0],
                        [0.02, 0.0],
                        [0.02, 0.03],
                        [0.017, 0.034],
                        [0.014, 0.03],
                    ],
                },
            ],
            "goal": {
                "tip_position": [0.03, 0.02],
                "position_tolerance": 0.0015,
                "heading_deg": -150,
                "heading_tolerance_deg": 15,
            },
        },
        "confined-channel": {
            "name": "confined-channel",
            "description": "The paper's confined-space figure: planar-7 has followed a curved channel "
            "(joints 1-4 locked at 20°, walls 3.5 mm from its centre line up to joint 5); only the "
            "distal joints can still move, and the tip must reach a point outside the channel.",
            "robot": "planar-7",
            "start": {"theta_deg": [20, 20, 20, 20, 0, 0, 0]},
            "link_radius": 0.002,
            "obstacles": [
                {"type": "polygon", "name": "channel-wall-a", "vertices": left},
                {"type": "polygon", "name": "channel-wall-b", "vertices": right},
            ],
            "goal": {"tip_position": [-0.0476, 0.0083], "position_tolerance": 0.0015},
        },
    }


def _builtin_scenarios() -> dict[str, str]:
    docs = {**_paper_demonstrations(), **_planar_scenarios()}
    return {k: yaml.safe_dump(v, sort_keys=False) for k, v in docs.items()}


#: Built-in scenarios, usable by name wherever a scenario file is accepted.
SCENARIOS: dict[str, str] = _builtin_scenarios()
