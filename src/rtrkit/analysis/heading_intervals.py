"""Heading intervals on the circle: angle wrapping, union modulo 2π and measure.

The planar dexterity methods (:mod:`~rtrkit.analysis.heading_contour`,
:mod:`~rtrkit.analysis.planar_dexterity`) report the tip headings that reach a target as a
set of intervals ``(k, 2)`` in radians. Each method produces many small, overlapping pieces
(one per grid cell the solution contour passes through); :func:`merge_circle` joins them into
disjoint intervals modulo 2π with ``lo`` in ``[−π, π)`` (an interval that crosses ±π keeps
``hi`` beyond π), and :func:`arc_measure` is their total length, so ``D_p = measure / 2π``
(docs/model.md#dexterity). See docs/workspace.md for the conventions.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
TWO_PI = 2.0 * math.pi


def _wrap(a: FloatArray) -> FloatArray:
    return (np.asarray(a) + math.pi) % TWO_PI - math.pi


def merge_circle(intervals: FloatArray) -> FloatArray:
    """Union of heading intervals (k, 2) rad, modulo 2π: disjoint (lo, hi), lo in [−π, π)."""
    iv = np.asarray(intervals, dtype=float).reshape(-1, 2)
    if iv.shape[0] == 0:
        return np.zeros((0, 2))
    lo = np.minimum(iv[:, 0], iv[:, 1])
    hi = np.maximum(iv[:, 0], iv[:, 1])
    if np.any(hi - lo >= TWO_PI):
        return np.array([[-math.pi, math.pi]])
    shift = np.floor((lo + math.pi) / TWO_PI) * TWO_PI
    lo, hi = lo - shift, hi - shift  # lo in [-π, π)
    over = hi > math.pi
    lo = np.concatenate([lo, np.full(int(over.sum()), -math.pi)])
    hi = np.concatenate([np.minimum(hi, math.pi), hi[over] - TWO_PI])
    order = np.argsort(lo)
    lo, hi = lo[order], hi[order]
    out = []
    cl, ch = lo[0], hi[0]
    for a, b in zip(lo[1:], hi[1:], strict=True):
        if a <= ch:
            ch = max(ch, b)
        else:
            out.append((cl, ch))
            cl, ch = a, b
    out.append((cl, ch))
    res = np.array(out)
    # join an arc that crosses ±π
    if res.shape[0] > 1 and res[0, 0] <= -math.pi + 1e-15 and res[-1, 1] >= math.pi - 1e-15:
        res[0, 0] = res[-1, 0] - TWO_PI
        res = res[:-1]
        res[0] = (res[0, 0] + TWO_PI, res[0, 1] + TWO_PI) if res[0, 0] < -math.pi else res[0]
        res = res[np.argsort(res[:, 0])]
    return res


def arc_measure(intervals: FloatArray) -> float:
    iv = np.asarray(intervals).reshape(-1, 2)
    return float(np.sum(iv[:, 1] - iv[:, 0]))
