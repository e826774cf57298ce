"""Obstacles drawn as matplotlib patches (mm) in a projection: the one style every figure
uses for a scenario's obstacles (posture, step, summary and plan figures)."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from rtrkit.planning.collision import Box2D, Box3D, Capsule, Circle, Polygon, Sphere

if TYPE_CHECKING:
    from matplotlib.axes import Axes

MM = 1e3
OBSTACLE_STYLE: dict[str, Any] = {
    "facecolor": "#c9ced6",
    "edgecolor": "#59606b",
    "linewidth": 1.2,
    "zorder": 1,
}


def draw_obstacles(ax: Axes, obstacles: Any, plane: tuple[int, int], planar: bool) -> None:
    """Obstacles as patches (mm) in the projection ``plane`` = (horizontal, vertical) axes."""
    from matplotlib.patches import Circle as CirclePatch
    from matplotlib.patches import Polygon as PolygonPatch
    from matplotlib.patches import Rectangle

    h, v = plane
    for ob in obstacles:
        if isinstance(ob, Circle):
            ax.add_patch(
                CirclePatch(
                    (ob.centre_m[0] * MM, ob.centre_m[1] * MM), ob.radius_m * MM, **OBSTACLE_STYLE
                )
            )
        elif isinstance(ob, Box2D | Polygon):
            ax.add_patch(PolygonPatch(ob.vertices() * MM, closed=True, **OBSTACLE_STYLE))
        elif isinstance(ob, Sphere):
            c = np.asarray(ob.centre_m)
            ax.add_patch(CirclePatch((c[h] * MM, c[v] * MM), ob.radius_m * MM, **OBSTACLE_STYLE))
        elif isinstance(ob, Box3D):
            c, s = np.asarray(ob.centre_m), np.asarray(ob.size_m)
            ax.add_patch(
                Rectangle(
                    ((c[h] - s[h] / 2) * MM, (c[v] - s[v] / 2) * MM),
                    s[h] * MM,
                    s[v] * MM,
                    **OBSTACLE_STYLE,
                )
            )
        elif isinstance(ob, Capsule):
            a = np.array([ob.a_m[h], ob.a_m[v]]) * MM
            b = np.array([ob.b_m[h], ob.b_m[v]]) * MM
            ang = np.linspace(0, 2 * np.pi, 48, endpoint=False)
            ring = np.stack([np.cos(ang), np.sin(ang)], axis=1) * ob.radius_m * MM
            pts = np.concatenate([a + ring, b + ring])
            from scipy.spatial import ConvexHull

            hull = ConvexHull(pts)
            ax.add_patch(PolygonPatch(pts[hull.vertices], closed=True, **OBSTACLE_STYLE))
        name = getattr(ob, "name", "")
        if name and not name.startswith(("circle-", "box-", "polygon-", "sphere-", "capsule-")):
            cx, cy = _label_point(ob, h, v)
            ax.annotate(
                name, (cx, cy), fontsize=7, color="#3a3f47", ha="center", va="center", zorder=2
            )


def _label_point(ob: Any, h: int, v: int) -> tuple[float, float]:
    if isinstance(ob, Circle):
        return ob.centre_m[0] * MM, ob.centre_m[1] * MM
    if isinstance(ob, Box2D | Polygon):
        c = ob.vertices().mean(axis=0)
        return c[0] * MM, c[1] * MM
    if isinstance(ob, Capsule):
        c = 0.5 * (np.asarray(ob.a_m) + np.asarray(ob.b_m))
    else:
        c = np.asarray(ob.centre_m)
    return c[h] * MM, c[v] * MM
