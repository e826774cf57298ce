"""Planar chains of *divisions*: the robot as a chain of independent angles.

Planar robots work in the base y-z plane; targets have x = 0. The tip *heading* is
:func:`rtrkit.model.kinematics.tip_heading_rad`: the angle of the tip z axis from the base +z
axis, positive toward −y (for x-joints the sum of the joint angles).

A robot is described here as a chain of divisions, each with one independent angle:

* ``joints``: consecutive joints sharing one angle ``q`` (an RTR has one joint per
  division; a TDR segment or a k-division RTR has several). With links ``ℓ_1..ℓ_n``
  after its joints the division's chord is ``Σ_k ℓ_k dir(ψ + k q)`` and it turns the
  heading by ``n q``.
* ``arc``: a continuous division of length ``s`` bending at constant curvature
  ``κ = β / s`` with ``|κ| ≤ θmax / L`` (docs/model.md#dexterity, the continuum limit): chord
  ``(s / β)(cos(ψ+β) − cos ψ, sin(ψ+β) − sin ψ)``, heading change ``β``.

The chain starts at joint 1, ``(0, d3)``, heading 0; the continuous robot has the length
of the jointed one from joint 1 to the tip, ``S = (N − 1) L + tip_offset``. The last
division of a chain can be solved for a chord direction (:meth:`Division.solve_last`): in
closed form for an arc, from a monotone table of its chord direction for joints; the
dexterity methods (:mod:`~rtrkit.analysis.heading_contour`) rest on that. See
docs/workspace.md.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from rtrkit.analysis.heading_intervals import TWO_PI, FloatArray
from rtrkit.model.errors import CommandError
from rtrkit.model.robot import Robot

#: The last division is solved on 1.25 × its range; crossings beyond the limit are clipped.
EXTEND = 1.25
Progress = Callable[[int, int], None] | None


@dataclass(frozen=True)
class Division:
    """One independent angle of a planar chain (see module doc)."""

    kind: Literal["joints", "arc"]
    qmax_rad: float  # the angle (joints) or the total bend (arc) lies in [-qmax, qmax]
    links_m: tuple[float, ...] = ()  # joints: link length after each joint
    length_m: float = 0.0  # arc: arc length
    joints: tuple[int, ...] = ()  # joints: 1-based joint numbers

    @property
    def n(self) -> int:
        return len(self.links_m)

    def chord(self, q: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Chord (y, z) in the frame of the division's start heading (heading 0 = +z)."""
        q = np.asarray(q, dtype=float)
        if self.kind == "arc":
            s = self.length_m
            sinc = np.sinc(q / math.pi)  # sin q / q
            half = np.sinc(q / TWO_PI)  # sin(q/2)/(q/2)
            return -s * 0.5 * q * half * half, s * sinc
        cy = np.zeros_like(q)
        cz = np.zeros_like(q)
        for k, ell in enumerate(self.links_m, start=1):
            cy = cy - ell * np.sin(k * q)
            cz = cz + ell * np.cos(k * q)
        return cy, cz

    def turn(self, q: FloatArray) -> FloatArray:
        return np.asarray(q, dtype=float) * (1.0 if self.kind == "arc" else self.n)

    def joint_angles(self, q: FloatArray) -> FloatArray:
        """(..., n) joint angles of a ``joints`` division."""
        return np.repeat(np.asarray(q, dtype=float)[..., None], self.n, axis=-1)

    # the last division, solved for a target direction -------------------------------------------

    def _table(self) -> tuple[FloatArray, FloatArray, FloatArray]:
        cache = self.__dict__.get("_tab")
        if cache is None:
            # extended a quarter beyond the limit, so that a contour leaving the range is seen
            q = np.linspace(-EXTEND * self.qmax_rad, EXTEND * self.qmax_rad, 10241)
            cy, cz = self.chord(q)
            d = np.unwrap(np.arctan2(-cy, cz))
            d -= d[q.size // 2]
            c = np.hypot(cy, cz)
            if not np.all(np.diff(d) > 0):
                raise CommandError(
                    f"division of joints {list(self.joints)}: its chord direction is not monotone in "
                    "its angle; this chain is outside what the contour method handles"
                )
            cache = (q, d, c)
            object.__setattr__(self, "_tab", cache)
        return cache

    def direction_range(self) -> tuple[float, float]:
        """Chord directions covered by the (extended) angle range."""
        if self.kind == "arc":
            return -EXTEND * self.qmax_rad / 2, EXTEND * self.qmax_rad / 2
        _, d, _ = self._table()
        return float(d[0]), float(d[-1])

    def solve_last(self, delta: FloatArray) -> tuple[FloatArray, FloatArray, NDArray[np.bool_]]:
        """For chord directions ``delta`` (relative to the start heading): angle, chord length,
        and whether ``delta`` lies in the extended range (the caller checks ``|q| <= qmax``)."""
        lo, hi = self.direction_range()
        valid = (delta >= lo) & (delta <= hi)
        if self.kind == "arc":
            q = 2.0 * delta
            return q, self.length_m * np.sinc(delta / math.pi), valid
        tq, td, tc = self._table()
        return np.interp(delta, td, tq), np.interp(delta, td, tc), valid


def divisions_of(robot: Robot, counts: Sequence[int] | None = None) -> list[Division]:
    """Jointed divisions: ``counts`` joints per division, else the TDR's segments, else one per joint."""
    if not robot.is_planar or robot.axis_index[0] != 0:
        raise CommandError(
            f"{robot.name}: planar dexterity needs a planar robot with x-axis joints"
        )
    if counts is None:
        counts = robot.segments if robot.segments is not None else [1] * robot.n_joints
    counts = list(counts)
    if not counts or any(c < 1 for c in counts) or sum(counts) != robot.n_joints:
        raise CommandError(
            f"--divisions {counts}: joint counts must be >= 1 and add up to {robot.n_joints} joints"
        )
    links = [robot.pitch_m] * (robot.n_joints - 1) + [robot.tip_offset_m]
    out = []
    start = 0
    for c in counts:
        js = list(range(start, start + c))
        lim = float(np.min(robot.limit_rad[js]))
        out.append(
            Division("joints", lim, tuple(links[j] for j in js), joints=tuple(j + 1 for j in js))
        )
        start += c
    return out


def continuous_length_m(robot: Robot) -> float:
    """Bendable length from joint 1 to the tip: ``(N − 1) L + tip_offset``."""
    return (robot.n_joints - 1) * robot.pitch_m + robot.tip_offset_m


def divisions_from_ratios(robot: Robot, ratios: Sequence[float]) -> list[Division]:
    """Continuous constant-curvature divisions with lengths ``ratio_i · S`` and |κ| ≤ θmax / L."""
    r = np.asarray(ratios, dtype=float)
    if r.ndim != 1 or r.size < 1 or np.any(r <= 0) or not np.all(np.isfinite(r)):
        raise CommandError(
            f"--ratios {list(ratios)}: give positive fractions of the length, e.g. 0.33,0.47,0.2"
        )
    if abs(r.sum() - 1.0) > 1e-3:
        raise CommandError(
            f"--ratios {list(ratios)} add up to {r.sum():.6g}; they must add up to 1"
        )
    r = r / r.sum()
    s_total = continuous_length_m(robot)
    kmax = float(np.min(robot.limit_rad)) / robot.pitch_m
    return [Division("arc", kmax * float(v) * s_total, length_m=float(v) * s_total) for v in r]


# ---- forward map of a division chain ----------------------------------------------------------


def _advance(div: Division, ey: FloatArray, ez: FloatArray, psi: FloatArray, q: FloatArray):  # type: ignore[no-untyped-def]
    cy, cz = div.chord(q)
    c, s = np.cos(psi), np.sin(psi)
    return ey + c * cy - s * cz, ez + s * cy + c * cz, psi + div.turn(q)


def forward(
    divs: Sequence[Division], base_m: tuple[float, float], q: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Tip (y, z) and heading for division angles ``q`` (..., m)."""
    q = np.asarray(q, dtype=float)
    ey = np.full(q.shape[:-1], base_m[0])
    ez = np.full(q.shape[:-1], base_m[1])
    psi = np.zeros(q.shape[:-1])
    for i, d in enumerate(divs):
        ey, ez, psi = _advance(d, ey, ez, psi, q[..., i])
    return ey, ez, psi


def backbone_yz(
    divs: Sequence[Division], d3: float, q: FloatArray, samples_per_arc: int = 24
) -> FloatArray:
    """Centre line (P, 2) in (y, z) from the base through every joint (or along every arc) to the tip."""
    pts = [(0.0, 0.0), (0.0, d3)]
    ey, ez, psi = 0.0, d3, 0.0
    for d, qi in zip(divs, q, strict=True):
        if d.kind == "arc":
            for u in np.linspace(0, 1, samples_per_arc)[1:]:
                part = Division("arc", d.qmax_rad, length_m=d.length_m * u)
                cy, cz = part.chord(np.array(qi * u))
                c, s = math.cos(psi), math.sin(psi)
                pts.append((ey + c * float(cy) - s * float(cz), ez + s * float(cy) + c * float(cz)))
            cy, cz = d.chord(np.array(qi))
            c, s = math.cos(psi), math.sin(psi)
            ey, ez = ey + c * float(cy) - s * float(cz), ez + s * float(cy) + c * float(cz)
            psi += float(qi)
        else:
            for ell in d.links_m:
                psi += float(qi)
                ey, ez = ey - ell * math.sin(psi), ez + ell * math.cos(psi)
                pts.append((ey, ez))
    return np.array(pts)
