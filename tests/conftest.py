"""Test session set-up: MuJoCo renders offscreen by software (osmesa, Debian's libosmesa6)
unless MUJOCO_GL says otherwise; MuJoCo reads the variable when it is first imported."""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "osmesa")
