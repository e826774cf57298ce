"""What the tracker sees on the robot: named markers and 6-DoF tools, each on a link.

The ``tracker:`` section of an ``rtr capture`` experiments file::

    tracker:
      points:                      # stray markers: tracker name -> link and offset (m)
        B0: {link: 0, offset_m: [0.02, 0.0, 0.0]}
        L1: {link: 1, offset_m: [0.006, 0.0, 0.005]}
      tools:                       # 6-DoF tools: tracker name -> link and its pose there
        tip: {link: 7, link_from_tool: [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0.01], [0, 0, 0, 1]]}

Offsets and ``link_from_tool`` (``T_link_tool``, translation in m) are in the link's frame
(docs/model.md#frames). **A tool gives its link's full pose**: in the measurement folder it
becomes three rigidly attached points of the tool's frame, its origin and the points
``TOOL_ARM_M`` along its x and y axes (:func:`tool_points`), so that the registration (a
tool on the base gives the tracker-to-base transform by itself) and the per-frame joint
angle fit use its position and its orientation; a pose fitted to those three points is
the tool's pose exactly (three points not on one line fix a rigid motion).
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
from numpy.typing import NDArray
from pydantic import Field, field_validator

from rtrkit.model.spec import FrozenSpec

FloatArray = NDArray[np.float64]
#: the arm of a tool's two off-origin points, m (a tool's size: its pose, not its markers)
TOOL_ARM_M = 0.02
TOOL_POINTS = np.array([[0.0, 0.0, 0.0], [TOOL_ARM_M, 0.0, 0.0], [0.0, TOOL_ARM_M, 0.0]])

__all__ = ["TOOL_ARM_M", "PointSpec", "ToolSpec", "TrackerLayout", "tool_points"]


class PointSpec(FrozenSpec):
    link: int = Field(ge=0, description="link the marker is on (0 = base)")
    offset_m: list[float] = Field(
        description="the marker's position in its link's frame. Unit: m. Range: 3 numbers."
    )

    @field_validator("offset_m")
    @classmethod
    def _three(cls, v: list[float]) -> list[float]:
        if len(v) != 3 or not all(np.isfinite(v)):
            raise ValueError(f"offset_m {v}: give three finite numbers x, y, z (m)")
        return v


class ToolSpec(FrozenSpec):
    link: int = Field(ge=0, description="link the tool is fixed to (0 = base)")
    link_from_tool: list[list[float]] = Field(
        default_factory=lambda: np.eye(4).tolist(),
        description="the tool's pose T_link_tool in its link's frame, 4x4 rigid. Unit: m.",
    )

    @field_validator("link_from_tool")
    @classmethod
    def _rigid(cls, v: list[list[float]]) -> list[list[float]]:
        m = np.array(v, dtype=float) if all(len(r) == 4 for r in v) else None
        if m is None or m.shape != (4, 4) or not np.all(np.isfinite(m)):
            raise ValueError("link_from_tool: give a 4x4 matrix [[R, t], [0, 0, 0, 1]] (m)")
        r = m[:3, :3]
        if np.abs(r.T @ r - np.eye(3)).max() > 1e-6 or np.linalg.det(r) < 0:
            raise ValueError("link_from_tool: R is not a rotation (to 1e-6)")
        if np.abs(m[3] - [0, 0, 0, 1]).max() > 0:
            raise ValueError("link_from_tool: the last row must be [0, 0, 0, 1]")
        return v


class TrackerLayout(FrozenSpec):
    """Named markers and tools on the links; at least one of the two."""

    points: dict[str, PointSpec] = Field(default_factory=dict)
    tools: dict[str, ToolSpec] = Field(default_factory=dict)

    @property
    def names(self) -> list[str]:
        return [*self.points, *self.tools]

    def link_of(self, name: str) -> int:
        return self.points[name].link if name in self.points else self.tools[name].link

    def by_link(self) -> dict[int, list[str]]:
        out: dict[int, list[str]] = {}
        for name in self.names:
            out.setdefault(self.link_of(name), []).append(name)
        return out

    def marker_rows(self) -> list[tuple[int, str, int, FloatArray]]:
        """The measurement folder's markers: (link, tracker name, sub-point, offset in the
        link's frame), in link order; a tool contributes its three points."""
        rows: list[tuple[int, str, int, FloatArray]] = []
        for link in sorted(self.by_link()):
            for name in self.by_link()[link]:
                if name in self.points:
                    rows.append((link, name, 0, np.array(self.points[name].offset_m)))
                else:
                    t = np.array(self.tools[name].link_from_tool, dtype=float)
                    for k, p in enumerate(tool_points(t)):
                        rows.append((link, name, k, p))
        return rows

    def positions(
        self, points_m: Mapping[str, FloatArray], tools_m: Mapping[str, FloatArray]
    ) -> FloatArray:
        """One frame's tracker-frame positions of :meth:`marker_rows` (M, 3)."""
        out = []
        for _link, name, k, _off in self.marker_rows():
            if name in self.points:
                out.append(np.asarray(points_m[name], dtype=float))
            else:
                out.append(tool_points(np.asarray(tools_m[name], dtype=float))[k])
        return np.array(out)


def tool_points(t: FloatArray) -> FloatArray:
    """The three points standing for a tool at pose ``t`` (4, 4): (3, 3)."""
    return np.asarray(TOOL_POINTS @ t[:3, :3].T + t[:3, 3])
