"""Occupied-cell sets on the global lattice ``floor(p / step)`` (the workspace's raster).

A :class:`CellSet` is a boolean raster with its lattice origin and step: planar rasters are
indexed (y, z) (or (x, z) for all-y robots), spatial ones (x, y, z). Two sets of equal step
are compared cell by cell (:func:`overlap_cells`), which is how a TDR's workspace is checked
to lie inside its RTR's. See :mod:`rtrkit.analysis.workspace` and docs/workspace.md.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from rtrkit.model.errors import CommandError

IntArray = NDArray[np.int64]
FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]


# ---- occupied-cell sets ------------------------------------------------------------------------


@dataclass(frozen=True)
class CellSet:
    """Occupied cells of the lattice ``floor(p / step)``: ``occupied[i] ↔ cell origin + i``.

    occupied: bool array with one axis per coordinate (planar (y, z), spatial (x, y, z)).
    """

    step_m: float
    origin: tuple[int, ...]
    occupied: BoolArray

    @property
    def dim(self) -> int:
        return self.occupied.ndim

    @property
    def cells(self) -> int:
        return int(np.count_nonzero(self.occupied))

    @property
    def measure(self) -> float:
        """Area (m², planar) or volume (m³, spatial) of the occupied cells."""
        return self.cells * self.step_m**self.dim

    def bbox_m(self) -> tuple[FloatArray, FloatArray]:
        """(min corner, max corner) of the occupied cells, metres."""
        if self.cells == 0:
            z = np.zeros(self.dim)
            return z, z
        idx = np.argwhere(self.occupied)
        lo = (idx.min(axis=0) + np.array(self.origin)) * self.step_m
        hi = (idx.max(axis=0) + 1 + np.array(self.origin)) * self.step_m
        return lo, hi

    def indices(self) -> IntArray:
        """(cells, dim) global lattice indices of the occupied cells."""
        return np.argwhere(self.occupied) + np.array(self.origin, dtype=np.int64)

    def centres_m(self) -> FloatArray:
        return np.asarray((self.indices() + 0.5) * self.step_m, dtype=np.float64)


def overlap_cells(a: CellSet, b: CellSet) -> int:
    """Number of cells occupied in both sets (same step required)."""
    if not math.isclose(a.step_m, b.step_m, rel_tol=1e-12):
        raise CommandError(
            f"cell sets have steps {a.step_m} m and {b.step_m} m; compare equal steps"
        )
    lo = np.maximum(a.origin, b.origin)
    hi = np.minimum(np.array(a.origin) + a.occupied.shape, np.array(b.origin) + b.occupied.shape)
    if np.any(hi <= lo):
        return 0
    sa = tuple(slice(int(lo[k] - a.origin[k]), int(hi[k] - a.origin[k])) for k in range(a.dim))
    sb = tuple(slice(int(lo[k] - b.origin[k]), int(hi[k] - b.origin[k])) for k in range(b.dim))
    return int(np.count_nonzero(a.occupied[sa] & b.occupied[sb]))


def _cellset_from_keys(keys: IntArray, step_m: float, dim: int) -> CellSet:
    if keys.shape[0] == 0:
        return CellSet(step_m, (0,) * dim, np.zeros((1,) * dim, dtype=bool))
    lo = keys.min(axis=0)
    hi = keys.max(axis=0)
    occ = np.zeros(tuple(int(v) for v in hi - lo + 1), dtype=bool)
    occ[tuple((keys - lo).T)] = True
    return CellSet(step_m, tuple(int(v) for v in lo), occ)


def _face_boundary(occ: BoolArray) -> BoolArray:
    from scipy import ndimage

    inner = ndimage.binary_erosion(
        occ, structure=ndimage.generate_binary_structure(occ.ndim, 1), border_value=0
    )
    return occ & ~inner


def _ravel(keys: IntArray) -> IntArray:
    """Collision-free int64 key of integer rows (coordinates shifted to be >= 0)."""
    k = keys - keys.min(axis=0) if keys.shape[0] else keys
    span = (k.max(axis=0) + 1) if keys.shape[0] else np.ones(keys.shape[1], dtype=np.int64)
    out = np.zeros(keys.shape[0], dtype=np.int64)
    for i in range(keys.shape[1]):
        out = out * int(span[i]) + k[:, i]
    return out
