"""``rtrkit.ideal`` is :mod:`rtrkit.model.ideal` (a permanent public alias, no warning)."""

from rtrkit._deprecated import moved

moved(__name__, "rtrkit.model.ideal", warn=False)
