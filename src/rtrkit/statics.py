"""``rtrkit.statics`` is :mod:`rtrkit.model.statics` (a permanent public alias, no warning)."""

from rtrkit._deprecated import moved

moved(__name__, "rtrkit.model.statics", warn=False)
