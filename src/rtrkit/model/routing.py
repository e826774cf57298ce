"""Tendon routing: which tendons a robot has, where their holes are, where they end.

docs/model.md#holes knows one routing: four tendons t1..t4 at radius ``r`` in every link, all ending
at the hole plane of link N (the RTR, and the shared-angle TDR). A TDR with its own
tendons per segment (robot-file ``tendon_sets``, :mod:`rtrkit.model.robot`) has more: the
tendons of segment s sit at their own constant hole (x, y) in every link frame (base
included), end at the hole plane of the last link ``e_s`` of segment s, and pass through
the holes of every link proximal to it. A tendon therefore crosses joints 1..e_m.

:class:`Routing` holds, for M tendons and N joints (docs/coupling.md):

* ``hole_xy_m`` (M, 2): the tendon's hole (x, y) in every link frame it passes;
* ``end_link`` (M,): the 1-based link at whose hole plane it terminates (= N for the RTR);
* ``crosses`` (M, N) bool: ``crosses[m, n]`` iff tendon m crosses joint n + 1
  (``end_link[m] >= n + 1``);
* ``names`` (M,): ``t1..t4`` for the RTR routing, ``s<s>.t<k>`` for segment s's tendon
  from position t<k> of docs/model.md#holes (rotated by the set's ``offset_deg``);
* ``antagonist`` (M,): the index of the tendon of the same antagonistic pair (t1↔t2,
  t3↔t4 within a set), and ``segment`` (M,): 0-based segment (0 for the RTR routing).

Pure geometry: the statics that uses it is :mod:`rtrkit.model.routed_statics`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rtrkit.model.errors import CommandError
from rtrkit.model.robot import TENDON_NAMES, Robot
from rtrkit.model.tendons import HOLE_XY_UNIT

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

__all__ = ["Routing"]


def _ro(a: Any) -> Any:
    """A read-only copy of array ``a``."""
    out = np.array(a, copy=True)
    out.setflags(write=False)
    return out


@dataclass(frozen=True)
class Routing:
    """The tendons of one robot: holes (M, 2) m, terminations (M,), crossings (M, N)."""

    names: tuple[str, ...]
    hole_xy_m: FloatArray
    end_link: IntArray
    antagonist: IntArray
    segment: IntArray
    n_joints: int

    # ---- constructors ---------------------------------------------------------------------

    @classmethod
    def rtr(cls, robot: Robot) -> Routing:
        """The routing of docs/model.md#holes: t1..t4 at radius r, all ending at link N."""
        n = robot.n_joints
        return cls(
            names=TENDON_NAMES,
            hole_xy_m=_ro(robot.r * HOLE_XY_UNIT),
            end_link=_ro(np.full(4, n, dtype=np.int64)),
            antagonist=_ro(np.array([1, 0, 3, 2], dtype=np.int64)),
            segment=_ro(np.zeros(4, dtype=np.int64)),
            n_joints=n,
        )

    @classmethod
    def one_set(cls, n_joints: int, hole_xy_m: FloatArray) -> Routing:
        """One set of 2 or 4 tendons at ``hole_xy_m`` (k, 2), all ending at link N, named
        t1..tk: an RTR driven by the hole pattern of one TDR segment's set."""
        xy = np.asarray(hole_xy_m, dtype=float)
        k = xy.shape[0]
        if xy.shape not in ((2, 2), (4, 2)):
            raise CommandError(f"hole_xy_m: shape {xy.shape}; expected (2, 2) or (4, 2)")
        return cls(
            names=TENDON_NAMES[:k],
            hole_xy_m=_ro(xy),
            end_link=_ro(np.full(k, n_joints, dtype=np.int64)),
            antagonist=_ro(np.array([1, 0, 3, 2][:k], dtype=np.int64)),
            segment=_ro(np.zeros(k, dtype=np.int64)),
            n_joints=n_joints,
        )

    @classmethod
    def from_robot(cls, robot: Robot) -> Routing:
        """The robot's own routing: its ``tendon_sets`` when it has them, else that of docs/model.md#holes."""
        if robot.tendon_sets is None:
            return cls.rtr(robot)
        assert robot.segments is not None  # the robot file's validator guarantees it
        ends = np.cumsum(robot.segments)
        names: list[str] = []
        holes: list[FloatArray] = []
        end: list[int] = []
        anta: list[int] = []
        seg: list[int] = []
        for s, ts in enumerate(robot.tendon_sets):
            base = len(names)
            xy = ts.hole_xy_m()
            for k in range(ts.n_tendons):
                names.append(f"s{s + 1}.t{k + 1}")
                holes.append(xy[k])
                end.append(int(ends[s]))
                anta.append(base + (k ^ 1))  # t1<->t2, t3<->t4
                seg.append(s)
        return cls(
            names=tuple(names),
            hole_xy_m=_ro(np.array(holes)),
            end_link=_ro(np.array(end, dtype=np.int64)),
            antagonist=_ro(np.array(anta, dtype=np.int64)),
            segment=_ro(np.array(seg, dtype=np.int64)),
            n_joints=robot.n_joints,
        )

    # ---- derived --------------------------------------------------------------------------

    @property
    def n_tendons(self) -> int:
        return len(self.names)

    @property
    def crosses(self) -> NDArray[np.bool_]:
        """(M, N) bool: tendon m crosses joint n + 1 (it ends at or beyond link n + 1)."""
        return self.end_link[:, None] >= np.arange(1, self.n_joints + 1)[None, :]

    def index(self, name: str) -> int:
        """0-based index of a tendon name (``s2.t1``, or ``t3`` for the RTR routing)."""
        key = name.strip().lower()
        if key in self.names:
            return self.names.index(key)
        raise CommandError(f"tendon {name!r} is unknown; valid tendons: {', '.join(self.names)}")

    def of_segment(self, segment: int) -> IntArray:
        """Indices of the tendons of 0-based ``segment``."""
        return np.flatnonzero(self.segment == segment)
