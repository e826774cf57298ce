"""Scene values of a TDR with its own tendons per segment (robot-file ``tendon_sets``).

:class:`RoutedRobotModel` is :class:`rtrkit.viz.viewer.scene.RobotModel` with the robot's
:class:`~rtrkit.model.routing.Routing` instead of the four tendons t1..t4: routed tendon m
(``s2.t1`` …) is the polyline through its own hole ``(x_m, y_m)`` on the base hole plane
(z = 0 of frame 0) and on the hole plane of every link it passes (z = d1 of frame n) up to
its end link ``e_m`` (the last link of its segment):

    P_m,0 = T_base_0 (x_m, y_m, 0),   P_m,n = T_base_n (x_m, y_m, d1),   n = 1..e_m,

so its pieces are exactly the hole-to-hole straight segments whose lengths the routed
statics sums (:mod:`rtrkit.model.routed_statics`). Width grows with the motor-side tension
as for t1..t4; colour: the hue of the set position t<k> (t1 red, t2 blue, t3 green, t4
purple, as t1..t4), the distal segment's fully saturated and each more
proximal one mixed further towards white, so that the segments' tendons can be told apart;
slack tendons thin and grey. Pure numpy, no viser (tests/test_viz_viewer_routed.py).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike

from rtrkit.model.errors import CommandError
from rtrkit.model.kinematics import link_frames
from rtrkit.model.robot import Robot
from rtrkit.model.routing import Routing
from rtrkit.viz.viewer.scene import (
    SLACK_RGB,
    TENDON_RGB,
    TENDON_WIDTH_M,
    FloatArray,
    Posture,
    Rgb,
    RobotModel,
    Scene,
    TendonNode,
)

__all__ = ["RoutedRobotModel", "routed_hole_points", "routed_scene", "routed_tendon_rgb"]

#: How far the most proximal segment's tendon colours are mixed towards white.
PROXIMAL_LIGHTEN = 0.55


def routed_hole_points(robot: Robot, routing: Routing, theta_rad: ArrayLike) -> list[FloatArray]:
    """Base-frame hole positions of each routed tendon: one (e_m + 1, 3) array per tendon
    (links 0..e_m; see the module docstring). theta_rad (N,)."""
    frames = link_frames(robot, np.asarray(theta_rad, dtype=float))  # (N+1, 4, 4)
    out = []
    for xy, end in zip(routing.hole_xy_m, routing.end_link, strict=True):
        local = np.empty((int(end) + 1, 4))
        local[:, :2] = xy
        local[:, 2] = robot.d1
        local[0, 2] = 0.0
        local[:, 3] = 1.0
        out.append(np.einsum("lij,lj->li", frames[: int(end) + 1], local)[:, :3])
    return out


def routed_tendon_rgb(routing: Routing) -> tuple[Rgb, ...]:
    """Colour of each routed tendon (M,): hue by set position, lighter for proximal sets."""
    n_seg = int(routing.segment.max()) + 1
    out = []
    for name, seg in zip(routing.names, routing.segment, strict=True):
        k = int(name.rsplit("t", 1)[1]) - 1
        mix = PROXIMAL_LIGHTEN * (n_seg - 1 - int(seg)) / max(n_seg - 1, 1)
        base = np.asarray(TENDON_RGB[k], dtype=float)
        rgb = np.rint(base + mix * (255.0 - base)).astype(int)
        out.append((int(rgb[0]), int(rgb[1]), int(rgb[2])))
    return tuple(out)


@dataclasses.dataclass(frozen=True)
class RoutedRobotModel(RobotModel):
    """A :class:`RobotModel` whose tendons are the robot's routed tendons (M of them)."""

    routing: Routing | None = None

    @classmethod
    def build(
        cls,
        robot: Robot,
        link_radius_m: float | None = None,
        *,
        tension_ref_n: float = 2.0,
        prefix: str = "/robot",
    ) -> RoutedRobotModel:
        if not robot.has_tendon_sets:
            raise CommandError(
                f"{robot.name} has no tendon_sets: its tendons are t1..t4 "
                "(use rtrkit.viz.viewer.scene.RobotModel)"
            )
        base = RobotModel.build(robot, link_radius_m, tension_ref_n=tension_ref_n, prefix=prefix)
        fields = {f.name: getattr(base, f.name) for f in dataclasses.fields(RobotModel)}
        return cls(**fields, routing=Routing.from_robot(robot))

    @property
    def tendons(self) -> Routing:
        assert self.routing is not None  # set by build
        return self.routing

    def tendon_names(self) -> list[str]:
        return [f"{self.prefix}/tendons/{k}" for k in self.tendons.names]

    def posture(
        self,
        theta_rad: ArrayLike,
        locked: ArrayLike,
        *,
        tension_n: ArrayLike | None = None,
        at_stop: Sequence[int] = (),
        slack: Sequence[str] = (),
    ) -> Posture:
        """As :meth:`RobotModel.posture`, with tension_n (M,) in the routing's order (default
        0: every tendon drawn slack) and slack routed tendon names."""
        rt = self.tendons
        m = rt.n_tendons
        tension = np.zeros(m) if tension_n is None else np.asarray(tension_n, dtype=float)
        if tension.shape != (m,):
            raise CommandError(
                f"posture: tension_n has shape {tension.shape}; {self.robot.name} has {m} "
                f"routed tendons ({', '.join(rt.names)})"
            )
        p = RobotModel.posture(self, theta_rad, locked, at_stop=at_stop)
        lo, hi = TENDON_WIDTH_M
        colors = routed_tendon_rgb(rt)
        pts = routed_hole_points(self.robot, rt, theta_rad)
        tendons = []
        for i, name in enumerate(rt.names):
            t = float(tension[i])
            is_slack = t <= 0.0 or name in slack
            frac = min(t / self.tension_ref_n, 1.0) if self.tension_ref_n > 0 else 1.0
            tendons.append(
                TendonNode(
                    f"{self.prefix}/tendons/{name}",
                    name,
                    pts[i],
                    t,
                    is_slack,
                    lo if is_slack else lo + (hi - lo) * frac,
                    SLACK_RGB if is_slack else colors[i],
                )
            )
        return dataclasses.replace(p, tendons=tuple(tendons))


def routed_scene(scene: Scene, theta_rad: ArrayLike, locked: ArrayLike) -> Scene:
    """``scene`` (of a robot with ``tendon_sets``) with its routed tendons, drawn slack."""
    model = RoutedRobotModel.build(scene.model.robot, scene.model.link_radius_m)
    return dataclasses.replace(scene, model=model, posture=model.posture(theta_rad, locked))
