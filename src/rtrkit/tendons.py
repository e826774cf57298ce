"""Deprecated path: moved to :mod:`rtrkit.model.tendons` (warns; removed in 0.2)."""

from rtrkit._deprecated import moved

moved(__name__, "rtrkit.model.tendons")
