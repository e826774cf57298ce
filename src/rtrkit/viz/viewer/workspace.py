"""The viewer's workspace layer: reachable workspaces as regions or clouds.

:func:`rtrkit.analysis.workspace.workspace` on a grid (default step: 1/120 of the robot's
length planar, 1/30 spatial) for the robot and each compared one (``tdr:3,3``): planar
workspaces as filled cells in the y-z plane (the smaller regions a little nearer the
default camera on +x, so that every region shows), spatial ones as the shell of occupied
cells (:func:`rtrkit.viz.viewer.scene.boundary_cells`) in a point cloud, so that the robot inside
stays visible. The paper's colours: mint green RTR, red 2-segment, blue 3-segment TDR.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from rtrkit.model.robot import Robot
from rtrkit.viz.viewer.draw import SceneDrawing
from rtrkit.viz.viewer.scene import boundary_cells, planar_region_mesh, workspace_points

WORKSPACE_RGB = ((62, 180, 137), (31, 79, 209), (214, 39, 40), (123, 44, 191))


class WorkspaceLayer(SceneDrawing):
    """Workspace nodes and their visibility checkboxes."""

    def _draw_workspaces(self, compare: Sequence[str], step_m: float | None) -> None:
        from rtrkit.analysis import workspace as ws

        rb = self.robot
        step = step_m or rb.total_length_m / (120.0 if rb.is_planar else 30.0)
        robots = [("rtr" if rb.segments is None else "tdr", rb)]
        robots += [(spec, ws.parse_compare(rb, spec)) for spec in compare]
        lines = []
        gui = self.server.gui
        results = [(label, r, ws.workspace(r, step)) for label, r in robots]
        # larger regions drawn first and further back (planar: the smaller ones nearer the
        # default camera on +x, so that every region shows)
        order = sorted(range(len(results)), key=lambda i: -results[i][2].measure)
        with gui.add_folder("Workspace"):
            for depth, i in enumerate(order):
                label, r, res = results[i]
                name = "/workspace/" + label.replace(":", "_").replace(",", "_")
                colour = _workspace_rgb(r, i)
                cells = res.cells
                self.workspace_info[name] = {"step_m": step, "cells": cells.cells}
                if rb.is_planar:
                    mesh = planar_region_mesh(
                        cells.centres_m(), step, x_m=(depth - 0.5) * 0.004 * rb.total_length_m
                    )
                    h = self.server.scene.add_mesh_simple(
                        name,
                        mesh.vertices.astype(np.float32),
                        mesh.faces.astype(np.uint32),
                        color=colour,
                        opacity=0.55,
                        side="double",
                    )
                    pts = mesh.vertices
                else:
                    shell = boundary_cells(cells.occupied)
                    idx = np.argwhere(shell) + np.asarray(cells.origin)
                    pts = workspace_points((idx + 0.5) * step, 3)
                    h = self.server.scene.add_point_cloud(
                        name,
                        pts.astype(np.float32),
                        colour,
                        point_size=0.3 * step,
                        point_shape="circle",
                    )
                ext = [pts.min(axis=0), pts.max(axis=0)]
                if self._extent_points is not None:
                    ext.append(np.asarray(self._extent_points).reshape(-1, 3))
                self._extent_points = np.vstack(ext)
                self._handles[name] = h
                cb = gui.add_checkbox(f"{res.kind} ({label})", True)
                cb.on_update(lambda e, h=h: setattr(h, "visible", bool(e.target.value)))
                self.gui[f"workspace {label}"] = cb
                unit = "mm²" if res.dim == 2 else "mm³"
                lines.append(
                    f"- {res.kind}: {res.measure * 1e3**res.dim:.4g} {unit} "
                    f"({res.cells.cells} cells of {step * 1e3:.3g} mm)"
                )
            self.gui["workspace summary"] = gui.add_markdown("\n".join(lines))


def _workspace_rgb(robot: Robot, index: int) -> tuple[int, int, int]:
    """The paper's workspace colours: mint green RTR, red 2-segment, blue 3-segment TDR."""
    from rtrkit.analysis.workspace import PAPER_COLOURS

    key: Any = "RTR" if robot.segments is None else len(robot.segments)
    hexa = PAPER_COLOURS.get(key)
    if hexa is None:
        return WORKSPACE_RGB[index % len(WORKSPACE_RGB)]
    return (int(hexa[1:3], 16), int(hexa[3:5], 16), int(hexa[5:7], 16))
