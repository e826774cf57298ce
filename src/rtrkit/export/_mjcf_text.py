"""MJCF text pieces shared by the static export (:func:`rtrkit.export.mjcf.to_mjcf`) and
the replay model (:func:`rtrkit.export.sim.replay_mjcf`).

Both route the four tendons through the same sites, as docs/model.md#holes places the holes: one
per tendon on the base plane (``base_t1`` …, at ``r · HOLE_XY_UNIT[k]``, z = 0), one per
tendon on each link's disc (``link{j}_t1`` …, at z = d1 in link j's frame) and a ``tip``
site at the tip offset of the last link; a tendon's spatial path visits the base site,
then the link sites in order. Numbers are written with 12 significant digits.

A robot with its own tendons per segment (:class:`~rtrkit.model.routing.Routing`) gets the
same pattern per routed tendon: ``base_s2_t1`` at its hole (x, y) on the base plane, and
``link{j}_s2_t1`` on links 1..e_m only (e_m: its termination link); the MJCF name of a
tendon is its routing name with ``.`` replaced by ``_`` (:func:`mjcf_name`), so the RTR's
``t1`` … keep their names and sites.
"""

from __future__ import annotations

from rtrkit.model.robot import TENDON_NAMES
from rtrkit.model.routing import Routing
from rtrkit.model.tendons import HOLE_XY_UNIT

#: MJCF joint ``axis`` per ``Robot.axis_index`` (0: x, 1: y).
AXIS_VEC = ("1 0 0", "0 1 0")


def _f(x: float) -> str:
    return f"{x:.12g}"


def base_hole_sites(r: float) -> list[str]:
    """The four ``base_{tendon}`` site lines (worldbody indent) of holes at radius ``r`` (m)."""
    return [
        f'    <site name="base_{name}" pos="{_f(x)} {_f(y)} 0"/>'
        for name, (x, y) in zip(TENDON_NAMES, r * HOLE_XY_UNIT, strict=True)
    ]


def link_hole_sites(link: int, r: float, d1: float, indent: str) -> list[str]:
    """The four ``link{link}_{tendon}`` site lines (1-based ``link``) at height ``d1`` (m)."""
    return [
        f'{indent}<site name="link{link}_{name}" pos="{_f(x)} {_f(y)} {_f(d1)}"/>'
        for name, (x, y) in zip(TENDON_NAMES, r * HOLE_XY_UNIT, strict=True)
    ]


def tendon_path_sites(name: str, n_links: int) -> list[str]:
    """The ``<site>`` lines of tendon ``name``'s spatial path: base, then links 1..n_links."""
    return [f'      <site site="base_{name}"/>'] + [
        f'      <site site="link{j + 1}_{name}"/>' for j in range(n_links)
    ]


def mjcf_name(tendon: str) -> str:
    """The MJCF name of a routed tendon: ``s2.t1`` → ``s2_t1`` (``t1`` stays ``t1``)."""
    return tendon.replace(".", "_")


def routed_base_sites(routing: Routing) -> list[str]:
    """The ``base_{tendon}`` site lines (worldbody indent) of every routed tendon's hole."""
    return [
        f'    <site name="base_{mjcf_name(name)}" pos="{_f(x)} {_f(y)} 0"/>'
        for name, (x, y) in zip(routing.names, routing.hole_xy_m, strict=True)
    ]


def routed_link_sites(link: int, routing: Routing, d1: float, indent: str) -> list[str]:
    """The ``link{link}_{tendon}`` site lines of the tendons that reach 1-based ``link``
    (end_link >= link), at their hole (x, y) and height ``d1`` (m)."""
    return [
        f'{indent}<site name="link{link}_{mjcf_name(name)}" pos="{_f(x)} {_f(y)} {_f(d1)}"/>'
        for name, (x, y), end in zip(
            routing.names, routing.hole_xy_m, routing.end_link, strict=True
        )
        if end >= link
    ]
