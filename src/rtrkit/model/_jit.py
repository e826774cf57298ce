"""Lazily compiled scalar-loop kernels: plain Python for one query, numba for many.

A kernel module decorates its functions with the ``jit`` of a :class:`KernelGroup`
instead of ``numba.njit``. Nothing is compiled, and numba is not even imported, when the
module is imported. Each decorated function becomes a :class:`Kernel`, a callable that
runs one of two implementations of the same source:

* **python**: the function itself, run by the interpreter (its calls to other kernels of
  the group go straight to their plain functions). One statics solve of a 7-joint robot
  takes a few milliseconds this way: the right answer for a single query, which would
  otherwise wait about 1.5 s for numba to be imported and its cache loaded (about 30 s
  the first time, when numba compiles).
* **compiled**: ``numba.njit(cache=True, nogil=True)`` of the same function, whose calls
  to other kernels of the group go to their compiled versions (numba resolves global
  names when it compiles, so each implementation gets its own copy of the module's
  globals with the kernels replaced by the implementation of that kind).

Which one runs (:meth:`Kernel.__call__`): the compiled one once the group is loaded; a
kernel marked ``batch=True`` (a loop over many cases) and :meth:`KernelGroup.load` load
the group. Otherwise the python one runs and its calls are counted; when this process has made
:data:`PYTHON_BUDGET_CALLS` python calls of the group, the group is loaded for the next
call (rent until the rent paid equals the price of buying: never more than about twice
the better of the two choices, whatever the number of calls to come). The rule counts
calls, not seconds, so that which implementation runs (and so the last bits of a result)
depends on the input only, never on how busy the machine is. ``RTRKIT_NO_NUMBA``
set, or numba not installed: always python. Numba's compilation, when its cache has no
entry yet, prints one line on stderr with the time it took (the first run only: the cache
lives next to the source, or in ``NUMBA_CACHE_DIR``). See docs/performance-startup.md.
"""

from __future__ import annotations

import functools
import importlib.util
import os
import sys
import time
import types
from collections.abc import Callable
from typing import Any

__all__ = [
    "PYTHON_BUDGET_CALLS",
    "Kernel",
    "KernelGroup",
    "call_with_notice",
    "kernel_group",
    "numba_available",
]

#: Python-path calls per process after which a group loads its compiled kernels: about
#: 1.5 s of single statics solves of a 7-joint robot (3 ms each), which is about what loading
#: them from numba's cache takes on a 2-core machine. A count, so the switch is the same on
#: every machine.
PYTHON_BUDGET_CALLS = 500


def numba_available() -> bool:
    """numba is installed and ``RTRKIT_NO_NUMBA`` is not set (numba is not imported)."""
    if os.environ.get("RTRKIT_NO_NUMBA"):
        return False
    return importlib.util.find_spec("numba") is not None


class Kernel:
    """One kernel function; calling it runs the python or the compiled implementation."""

    def __init__(self, group: KernelGroup, func: Callable[..., Any], batch: bool) -> None:
        self.group = group
        self.py_func = func
        self.batch = batch
        self.python: Callable[..., Any] | None = None  # the plain twin (kernels -> plain)
        self.compiled: Any = None  # the numba dispatcher once the group is loaded
        functools.update_wrapper(self, func)

    def __call__(self, *args: Any) -> Any:
        group = self.group
        if group.loaded or (self.batch and group.load()):
            return group.run_compiled(self, args)
        out = group.plain(self)(*args)
        group.python_calls += 1
        if group.python_calls >= PYTHON_BUDGET_CALLS:
            group.load()
        return out

    def __repr__(self) -> str:
        return f"<kernel {self.group.name}.{self.py_func.__name__}>"


_GROUPS: dict[str, KernelGroup] = {}


def kernel_group(name: str) -> KernelGroup:
    """The group called ``name`` (kernels in several modules share one group)."""
    if name not in _GROUPS:
        _GROUPS[name] = KernelGroup(name)
    return _GROUPS[name]


class KernelGroup:
    """The kernels of one concept (e.g. the statics solver), loaded together."""

    def __init__(self, name: str) -> None:
        self.name = name
        self.kernels: list[Kernel] = []
        self.loaded = False
        self.python_calls = 0
        self._plain_ready = False
        self._reported = False

    def jit(self, func: Callable[..., Any] | None = None, *, batch: bool = False) -> Any:
        """Decorator: ``@group.jit`` or ``@group.jit(batch=True)``."""
        if func is None:
            return lambda f: self.jit(f, batch=batch)
        kernel = Kernel(self, func, batch)
        self.kernels.append(kernel)
        return kernel

    # -- the two implementations ------------------------------------------------------------

    def _twins(self, make: Callable[[types.FunctionType], Any], attr: str) -> None:
        """Give every kernel an implementation ``make(function)`` whose global names for
        kernels of this group resolve to the implementations of the same kind."""
        overlays: dict[int, dict[str, Any]] = {}
        for k in self.kernels:
            g = k.py_func.__globals__
            if id(g) not in overlays:
                overlays[id(g)] = dict(g)
        for k in self.kernels:
            f = k.py_func
            twin = types.FunctionType(
                f.__code__, overlays[id(f.__globals__)], f.__name__, f.__defaults__, f.__closure__
            )
            twin.__qualname__, twin.__module__, twin.__doc__ = (
                f.__qualname__,
                f.__module__,
                f.__doc__,
            )
            setattr(k, attr, make(twin))
        twins: dict[str, types.ModuleType] = {}
        for ov in overlays.values():
            for name, value in list(ov.items()):
                if isinstance(value, Kernel) and value.group is self:
                    ov[name] = getattr(value, attr)
                elif isinstance(value, types.ModuleType) and any(
                    isinstance(v, Kernel) and v.group is self for v in vars(value).values()
                ):
                    # ``module.kernel`` in a kernel: a twin module whose kernels are this kind
                    if value.__name__ not in twins:
                        twin_mod = types.ModuleType(value.__name__)
                        for key, v in vars(value).items():
                            is_kernel = isinstance(v, Kernel) and v.group is self
                            setattr(twin_mod, key, getattr(v, attr) if is_kernel else v)
                        twins[value.__name__] = twin_mod
                    ov[name] = twins[value.__name__]

    def plain(self, kernel: Kernel) -> Callable[..., Any]:
        # a kernel registered after the twins were made (its module imported later) gets
        # them now: the group's twins are made again, so that they call each other
        if not self._plain_ready or kernel.python is None:
            self._twins(lambda f: f, "python")
            self._plain_ready = True
        assert kernel.python is not None
        return kernel.python

    def load(self) -> bool:
        """Make the compiled kernels the ones that run (numba imported here; compiled or
        loaded from its cache on first call). False when numba is not available."""
        if self.loaded:
            return True
        if not numba_available():
            return False
        import numba  # type: ignore[import-not-found]

        self._twins(numba.njit(cache=True, nogil=True), "compiled")
        self.loaded = True
        return True

    def run_compiled(self, kernel: Kernel, args: tuple[Any, ...]) -> Any:
        disp = kernel.compiled
        if disp is None:  # registered after load() (its module imported later): twin again
            import numba

            self._twins(numba.njit(cache=True, nogil=True), "compiled")
            disp = kernel.compiled
        # NUMBA_DISABLE_JIT=1: numba.njit returns the plain function (no signatures)
        if self._reported or getattr(disp, "signatures", True):
            return disp(*args)
        self._reported = True
        return call_with_notice(f"the {self.name} kernels", disp, args)


def call_with_notice(what: str, disp: Any, args: tuple[Any, ...]) -> Any:
    """Call the numba dispatcher ``disp`` for the first time: compile (or load from the
    cache) for these argument types, with one line on stderr when numba compiles."""
    import numba

    if getattr(disp, "signatures", True):  # compiled already, or numba's JIT disabled
        return disp(*args)
    sig = tuple(numba.typeof(a) for a in args)
    cached = _has_cache(disp)
    if not cached:
        print(
            f"rtrkit: compiling {what} with numba (first run only, up to a minute on 2 "
            "cores; cached for later runs) ...",
            end="",
            file=sys.stderr,
            flush=True,
        )
    t0 = time.perf_counter()
    disp.compile(sig)
    dt = time.perf_counter() - t0
    if not cached:
        print(f" done in {dt:.1f} s", file=sys.stderr, flush=True)
    elif sum(disp.stats.cache_misses.values()) > 0:  # an index, but no entry for these types
        print(
            f"rtrkit: compiled {what} with numba in {dt:.1f} s (first run only; cached for "
            "later runs)",
            file=sys.stderr,
            flush=True,
        )
    return disp(*args)


def _has_cache(disp: Any) -> bool:
    """Whether numba's cache has an index for this dispatcher (numba internals; a guess of
    False when they change, which only costs a message)."""
    try:
        return bool(os.path.exists(disp._cache._cache_file._index_path))
    except AttributeError:
        return False
