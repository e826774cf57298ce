"""Lazy kernels (issue 11): one query runs without numba; the python and the compiled
statics kernels agree; `import rtrkit.cli` stays light; compiling says so on stderr."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from rtrkit.model import _statics_kernel as _k
from rtrkit.model import statics
from rtrkit.model.robot import load_robot
from rtrkit.model.state import RobotState

SRC = str(Path(__file__).resolve().parents[1] / "src")
HEAVY = (
    "numba",
    "matplotlib",
    "mujoco",
    "dask",
    "distributed",
    "scipy",
    "viser",
    "serial",
    "pyigtl",
    "mcap",
    "mcap_ros2",
    "sksurgerynditracker",
)


def _python(code: str, **env: str) -> subprocess.CompletedProcess[str]:
    e = {**os.environ, "PYTHONPATH": SRC, "MPLBACKEND": "Agg", **env}
    return subprocess.run(
        [sys.executable, "-c", textwrap.dedent(code)],
        capture_output=True,
        text=True,
        env=e,
        timeout=240,
        check=False,
    )


def test_import_cli_loads_no_heavy_package() -> None:
    # every command module is imported by rtrkit.cli: a new command that imports a heavy
    # package at module level fails here
    p = _python(
        f"""
        import sys, rtrkit.cli
        print(",".join(m for m in {HEAVY!r} if m in sys.modules))
        """
    )
    assert p.returncode == 0, p.stderr
    assert p.stdout.strip() == "", f"`import rtrkit.cli` imported {p.stdout.strip()}"


def test_single_pose_and_statics_do_not_load_numba() -> None:
    p = _python(
        """
        import sys, io, contextlib
        from rtrkit.cli import run
        with contextlib.redirect_stdout(io.StringIO()):
            a = run(["pose", "planar-7", "--angle", "x=10deg", "--json"])
            b = run(["statics", "planar-7", "--tension", "t2=0.98", "--json"])
            c = run(["info", "spatial-7"])
        print(a, b, c, "numba" in sys.modules, "matplotlib" in sys.modules)
        """
    )
    assert p.returncode == 0, p.stderr
    assert p.stdout.split() == ["0", "0", "0", "False", "False"]
    assert p.stderr == ""


CASES = [
    # robot, locks {joint: deg}, solve() keywords
    ("planar-7", {}, {"tension_n": [0.0, 0.98, 0.0, 0.0]}),
    ("planar-7", {3: 10.0}, {"tension_n": [0.3, 0.0, 0.0, 0.0], "mu": 0.1}),
    ("planar-6", {}, {"tension_n": [3.0, 0.0, 0.0, 0.0]}),  # hard against the stops
    ("spatial-7", {2: -5.0}, {"tension_n": [0.4, 0.0, 0.25, 0.0], "tip_force_n": [0, -0.01, 0]}),
    (
        "paper-prototype",
        {},
        {"displacement_m": {1: 0.002}, "gravity_m_s2": [0, 0, -9.81], "link_mass_kg": 0.002},
    ),
    (
        "spatial-7",
        {},
        {"tension_n": [0.2, 0.0, 0.0, 0.1], "tip_force_n": [0.0, 0.0, 0.01], "force_frame": "tip"},
    ),
]


@pytest.mark.parametrize(("name", "locks", "kw"), CASES)
def test_python_and_compiled_statics_agree(name: str, locks: dict[int, float], kw: dict) -> None:
    """The same kernel source run by the interpreter and compiled by numba: the same
    Newton iterates up to rounding, so the same active set and iteration count, and angles
    within 2 tol / λ_min (each solution's residual is below tol; λ_min the smallest
    stiffness eigenvalue bounds how far a residual that small can move the angles)."""
    pytest.importorskip("numba")
    rb = load_robot(name)
    st = RobotState.from_locks(rb, locks)
    defaults = dict(
        tension_n=None,
        displacement_m=None,
        motion_sign=None,
        mu=None,
        tip_force_n=None,
        force_frame="world",
        gravity_m_s2=None,
        link_mass_kg=0.0,
        theta_init_rad=None,
        tol=1e-10,
        max_iter=100,
    )
    prob = statics._build(rb, st.locked, st.theta_rad, **{**defaults, **kw})
    _k.KERNELS.load()
    outs = []
    for impl in (_k.KERNELS.plain(_k.solve_one), _k.solve_one.compiled):
        th, tn = prob.theta0.copy(), prob.tension0.copy()
        vs = np.zeros(max(prob.nvar, 1), dtype=np.int64)[: prob.nvar]
        ds, info = prob.disp_state0.copy(), np.zeros(3)
        status = int(impl(th, tn, prob.ip, prob.fp, vs, ds, info))
        outs.append((th, tn, vs, ds, info, status))
    (th_p, tn_p, vs_p, ds_p, info_p, st_p), (th_c, tn_c, vs_c, ds_c, info_c, st_c) = outs
    assert st_p == st_c == 0
    assert np.array_equal(vs_p, vs_c) and np.array_equal(ds_p, ds_c)
    assert info_p[1] == info_c[1]  # iterations
    res = statics._result(prob, th_c, tn_c, vs_c, ds_c, info_c, st_c)
    lam = min(res.stiffness_eigenvalues) if res.stiffness_eigenvalues else 1.0
    bound = 2 * prob.tol / max(lam, 1e-6) + 1e-12
    assert np.max(np.abs(th_p - th_c)) <= bound
    assert np.max(np.abs(tn_p - tn_c)) <= 1e-9 * max(1.0, float(np.max(np.abs(tn_c))))


def test_solve_runs_python_until_the_budget_then_compiled() -> None:
    p = _python(
        """
        import sys, numpy as np
        from rtrkit.model import _jit, statics, _statics_kernel as k
        from rtrkit.model.robot import load_robot
        rb = load_robot("planar-7")
        z = np.zeros(7)
        statics.solve(rb, z.astype(bool), z, tension_n=[0, 0.98, 0, 0])
        before = ("numba" in sys.modules, k.KERNELS.loaded)
        k.KERNELS.python_calls = _jit.PYTHON_BUDGET_CALLS - 1  # as if many python solves ran
        statics.solve(rb, z.astype(bool), z, tension_n=[0, 0.98, 0, 0])
        statics.solve(rb, z.astype(bool), z, tension_n=[0, 0.5, 0, 0])
        print(before, ("numba" in sys.modules, k.KERNELS.loaded), k.solve_packed.compiled.signatures != [])
        """
    )
    assert p.returncode == 0, p.stderr
    assert p.stdout.split("\n")[0] == "(False, False) (True, True) True"


def test_first_compile_prints_one_line(tmp_path: Path) -> None:
    pytest.importorskip("numba")
    mod = tmp_path / "tinykern.py"
    mod.write_text(
        textwrap.dedent(
            """
            from rtrkit.model._jit import KernelGroup
            G = KernelGroup("tiny")

            @G.jit
            def twice(x):
                return 2.0 * x

            @G.jit(batch=True)
            def total(xs):
                s = 0.0
                for i in range(xs.size):
                    s += twice(xs[i])
                return s
            """
        )
    )
    code = f"""
        import sys, numpy as np
        sys.path.insert(0, {str(tmp_path)!r})
        import tinykern
        print(tinykern.twice(3.0), "numba" in sys.modules)
        print(tinykern.total(np.arange(4.0)), "numba" in sys.modules)
        """
    env = {"NUMBA_CACHE_DIR": str(tmp_path / "cache")}
    first, second = _python(code, **env), _python(code, **env)
    assert first.returncode == 0 and second.returncode == 0, first.stderr + second.stderr
    assert first.stdout.split() == ["6.0", "False", "12.0", "True"]
    lines = first.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("rtrkit: compiling the tiny kernels")
    assert " done in " in lines[0]
    assert second.stderr == ""  # cached: nothing to say


def test_compiled_callers_change_with_their_callees() -> None:
    """numba's on-disk cache keys a compiled function by the text of its own file: a cached
    caller keeps the code of a callee in another module after that module is edited (and
    crashed on it: "'descr' is NULL"). Each statics kernel module that calls another's
    kernels holds the sha256 of that module's source, so an edit there changes it too."""
    import hashlib

    from rtrkit.model import _loads_kernel, _statics_kernel_eval

    def text(mod: object) -> bytes:
        return Path(str(getattr(mod, "__file__", ""))).read_bytes()

    loads = hashlib.sha256(text(_loads_kernel)).hexdigest()
    callees = hashlib.sha256(text(_statics_kernel_eval) + text(_loads_kernel)).hexdigest()
    assert _statics_kernel_eval.LOADS_KERNEL_SHA256 == loads, (
        f"set LOADS_KERNEL_SHA256 in _statics_kernel_eval.py to {loads!r} (then this test "
        "gives the new CALLEE_SOURCES_SHA256)"
    )
    assert _k.CALLEE_SOURCES_SHA256 == callees, (
        f"set CALLEE_SOURCES_SHA256 in _statics_kernel.py to {callees!r}"
    )


def test_solve_with_numba_jit_disabled() -> None:
    """NUMBA_DISABLE_JIT=1 makes numba.njit return the plain function: solve() and
    PreparedSolve, kernels loaded, still answer (each an equilibrium of the independent
    numpy residual, 1e-8 N·m: the solver's tol 1e-10 with margin)."""
    pytest.importorskip("numba")
    p = _python(
        """
        import numpy as np
        from rtrkit.model import statics, _statics_kernel as k
        from rtrkit.model.robot import load_robot
        rb = load_robot("planar-7")
        z = np.zeros(7)
        k.KERNELS.load()
        r = statics.solve(rb, z.astype(bool), z, tension_n=[0, 0.98, 0, 0])
        worst = np.abs(statics.equilibrium_residual(rb, r.theta_rad, r.tension_n)).max()
        th, tn, _, ok = statics.PreparedSolve(rb, z.astype(bool), z, tension_n=[0, 0.7, 0, 0])()
        worst = max(worst, np.abs(statics.equilibrium_residual(rb, th, tn)).max())
        print(ok, worst < 1e-8)
        """,
        NUMBA_DISABLE_JIT="1",
    )
    assert p.returncode == 0, p.stderr
    assert p.stdout.split() == ["True", "True"]


def test_a_kernel_registered_after_its_group_loaded_runs_both_ways(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A module imported after its group was loaded (a test loading the compiled kernels
    at import, then a solver module imported later) registers kernels with no twins yet:
    they get them on their first call, compiled and plain, and call each other's kind."""
    import importlib

    from rtrkit.model._jit import kernel_group, numba_available

    head = "from rtrkit.model._jit import kernel_group\ng = kernel_group('test-late')\n"
    (tmp_path / "rtr_late_first.py").write_text(
        head + "@g.jit\ndef early(x):\n    return 2.0 * x\n", encoding="utf-8"
    )
    (tmp_path / "rtr_late_second.py").write_text(
        head + "from rtr_late_first import early\n\n"
        "@g.jit\ndef late(x):\n    return early(x) + 1.0\n",
        encoding="utf-8",
    )
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path / "cache"))
    first = importlib.import_module("rtr_late_first")
    group = kernel_group("test-late")
    group.load()
    second = importlib.import_module("rtr_late_second")  # after load(): no twins yet
    assert group.plain(second.late)(3.0) == 7.0  # the python twin, calling early's
    if numba_available():
        assert second.late(3.0) == 7.0  # the group is loaded: the compiled twin
        assert second.late.compiled is not None and first.early.compiled is not None
