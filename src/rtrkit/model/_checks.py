"""Input checks shared by the statics front ends (compiled and routed)."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rtrkit.model.errors import CommandError

FloatArray = NDArray[np.float64]


def checked_vector(
    value: ArrayLike | None, shape: tuple[int, ...], name: str, default: float = 0.0
) -> FloatArray:
    """``value`` as a finite float array of ``shape`` (a scalar is broadcast; None gives
    ``default`` everywhere); a :class:`CommandError` naming ``name``, the value and the
    expected shape otherwise. Always a new array."""
    if value is None:
        return np.full(shape, default, dtype=float)
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise CommandError(f"{name}: {value!r} is not numeric; expected shape {shape}") from None
    if arr.shape == () and shape != ():
        arr = np.full(shape, float(arr))
    if arr.shape != shape:
        raise CommandError(f"{name}: shape {arr.shape}; expected {shape}")
    if not np.all(np.isfinite(arr)):
        raise CommandError(f"{name}: {arr.tolist()} contains non-finite values")
    return np.array(arr, dtype=float)
