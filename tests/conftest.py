"""Test session set-up: MuJoCo renders offscreen by software (osmesa, Debian's libosmesa6,
when it is installed) unless MUJOCO_GL says otherwise; MuJoCo reads the variable when it
is first imported. The session's shared ``rtr demo`` run: the ``demo_run`` fixture
(tests/demo_run.py)."""

from __future__ import annotations

import ctypes.util
import os

if ctypes.util.find_library("OSMesa"):
    os.environ.setdefault("MUJOCO_GL", "osmesa")


import pytest

from demo_run import DemoRun, run_demo


@pytest.fixture(scope="session")
def demo_run(tmp_path_factory: pytest.TempPathFactory) -> DemoRun:
    """One ``rtr demo`` for the session (tests/demo_run.py); its folder is shared: copy it
    before changing anything in it."""
    return run_demo(tmp_path_factory)
