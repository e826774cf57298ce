"""Deprecated path: moved to :mod:`rtrkit.model.stiffness` (warns; removed in 0.2)."""

from rtrkit._deprecated import moved

moved(__name__, "rtrkit.model.stiffness")
