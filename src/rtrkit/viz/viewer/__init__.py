"""The browser viewer: robots, scenarios, plans and workspaces in 3D, served by viser.

Two halves. The *scene values*, plain data with no viser in them: what is drawn for a
robot (:mod:`~rtrkit.viz.viewer.scene`, :mod:`~rtrkit.viz.viewer.scene_routed` for the
routed TDR tendons), what a command-line target resolves to
(:mod:`~rtrkit.viz.viewer.target`) and a plan's timeline (:mod:`~rtrkit.viz.viewer.timeline`).
The *server*, which turns them into viser scene nodes and controls:
:class:`~rtrkit.viz.viewer.server.Viewer` (:mod:`~rtrkit.viz.viewer.server`) with its parts,
one module each: the scene nodes (:mod:`~rtrkit.viz.viewer.draw`), the statics controls
(:mod:`~rtrkit.viz.viewer.statics`), the routed-tendon controls
(:mod:`~rtrkit.viz.viewer.routed`), the plan timeline controls
(:mod:`~rtrkit.viz.viewer.plan`) and the workspace layer
(:mod:`~rtrkit.viz.viewer.workspace`). viser is imported only when a server starts.

``show(target)`` starts a viewer and returns it without blocking; docs/viewer.md has the
details.
"""

from __future__ import annotations

from rtrkit.viz.viewer.server import Viewer, check_host, is_loopback, show

__all__ = ["Viewer", "check_host", "is_loopback", "show"]
