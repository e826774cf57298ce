"""MJCF text pieces shared by the static export (:func:`rtrkit.export.mjcf.to_mjcf`) and
the replay model (:func:`rtrkit.export.sim.replay_mjcf`).

Both route the four tendons through the same sites, as MODEL.md places the holes: one
per tendon on the base plane (``base_t1`` …, at ``r · HOLE_XY_UNIT[k]``, z = 0), one per
tendon on each link's disc (``link{j}_t1`` …, at z = d1 in link j's frame) and a ``tip``
site at the tip offset of the last link; a tendon's spatial path visits the base site,
then the link sites in order. Numbers are written with 12 significant digits.
"""

from __future__ import annotations

from rtrkit.model.robot import TENDON_NAMES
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
