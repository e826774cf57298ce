"""Test session set-up: MuJoCo renders offscreen by software (osmesa, Debian's libosmesa6,
when it is installed) unless MUJOCO_GL says otherwise; MuJoCo reads the variable when it
is first imported."""

from __future__ import annotations

import ctypes.util
import os

if ctypes.util.find_library("OSMesa"):
    os.environ.setdefault("MUJOCO_GL", "osmesa")
