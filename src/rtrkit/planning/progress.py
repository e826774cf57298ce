"""Progress of a planning search, for a display such as the command line's bar.

The search's work is bounded by counts in the scenario's ``planner:`` section
(``max_expansions`` for the lattice stages, ``improve_expansions`` for the anytime passes,
``tree_samples`` for the continuous tree), so the sum of those counts is an upper bound of
the work :func:`rtrkit.planning.planner.plan` can do; most searches end far below it. A
listener gets ``(work_done, work_budget)``: the expansions and tree samples so far in the
``plan()`` call now running, and that bound. A time left read from it is therefore a bound
as well ("at most"), never a forecast.

The hooks cost one check of an empty list per expansion when nobody listens.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from contextlib import contextmanager

Listener = Callable[[int, int], None]
"""``listener(work_done, work_budget)``: counts, expansions plus tree samples."""

_listeners: list[Listener] = []
_done = [0, 1]  # work done, budget of the plan() call now running
_EVERY = 8  # a listener hears of every 8th unit of work (and of each start)


@contextmanager
def listen(listener: Listener) -> Iterator[None]:
    """Call ``listener(work_done, work_budget)`` while the ``with`` block plans."""
    _listeners.append(listener)
    try:
        yield
    finally:
        _listeners.remove(listener)


def start(budget: int) -> None:
    """A ``plan()`` call starts with ``budget`` units of work at most."""
    _done[0], _done[1] = 0, max(1, int(budget))
    for listener in _listeners:
        listener(0, _done[1])


def tick() -> None:
    """One expansion (or tree sample) done."""
    if not _listeners:
        return
    _done[0] += 1
    if _done[0] % _EVERY == 0:
        done = min(_done[0], _done[1])
        for listener in _listeners:
            listener(done, _done[1])
