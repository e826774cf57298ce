"""README.md's Python example runs, and says what its displacement counts from.

The expected angles are worked by hand from the closed forms of docs/model.md#tendon-lengths
(typed out here, independent of rtrkit.model.tendons): a t2 displacement Δ shared by the
free x-joints shortens each one's t2 length to ``l``, and the shortening form inverts as
``θ = φ − asin((l² − m)/a)``.
"""

from __future__ import annotations

import contextlib
import io
import math
import re
from pathlib import Path

import numpy as np

from rtrkit import Robot, RobotState, ideal

ROOT = Path(__file__).resolve().parents[1]
D1 = D3 = 0.005
R = 0.004
PITCH = D1 + D3


def shortening_theta_deg(length_m: float) -> float:
    """The paper's inverse of the t2 form across an x-joint (reference geometry)."""
    m = D1**2 + D3**2 + 2 * R**2
    a = math.sqrt(4 * D1**2 * D3**2 + 4 * R**4 + 4 * R**2 * D3**2 + 4 * R**2 * D1**2)
    phi = math.asin((2 * D1 * D3 - 2 * R**2) / a)
    return math.degrees(phi - math.asin((length_m**2 - m) / a))


def shortening_length(theta_deg: float) -> float:
    """t2 across an x-joint: sqrt((d3 + d1 cos θ − r sin θ)² + (d1 sin θ + r cos θ − r)²)."""
    c, s = math.cos(math.radians(theta_deg)), math.sin(math.radians(theta_deg))
    return math.hypot(D3 + D1 * c - R * s, D1 * s + R * c - R)


def readme_python_block() -> str:
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    blocks = re.findall(r"^```python\n(.*?)^```", text, flags=re.S | re.M)
    assert len(blocks) == 1, f"README.md has {len(blocks)} ```python blocks; expected 1"
    return blocks[0]


def test_readme_python_block_runs_and_bends_joints_1_and_3() -> None:
    namespace: dict[str, object] = {"__name__": "readme"}
    with contextlib.redirect_stdout(io.StringIO()):
        exec(compile(readme_python_block(), "README.md", "exec"), namespace)
    step = namespace["step"]
    assert isinstance(step, ideal.StepResult)
    # spatial-7 straight, joints 1-3 free, t2 at Δ = 3 mm: the x-joints 1 and 3 share it,
    # every other joint is straight (t2 passes the y-joint 2 on its axis, length L).
    expected = shortening_theta_deg(PITCH - 0.003 / 2)
    assert abs(expected - 19.509) < 5e-4  # the figure the README's comment quotes
    want = np.zeros(7)
    want[[0, 2]] = expected
    np.testing.assert_allclose(step.after.theta_deg, want, atol=1e-9)
    pos, rot = namespace["pos"], namespace["rot"]
    assert np.shape(pos) == (1_000_000, 3) and np.shape(rot) == (1_000_000, 3, 3)


def test_readme_says_where_the_displacement_counts_from() -> None:
    block = readme_python_block()
    assert "counts from" in block and "relative=True" in block
    robot = Robot.load("spatial-7")
    state = RobotState.straight(robot)
    absolute = ideal.step(robot, state, [0, 1, 2], displacement_m={1: 0.003})
    relative = ideal.step(robot, state, [0, 1, 2], displacement_m={1: 0.003}, relative=True)
    # "From this straight start the two agree".
    np.testing.assert_allclose(absolute.after.theta_rad, relative.after.theta_rad, atol=1e-12)


def test_model_page_step_example_absolute_against_relative() -> None:
    # docs/model.md#step: planar-7, joint 2 locked at 10°, the others unlocked, t2 "3 mm".
    robot = Robot.load("planar-7")
    theta = np.zeros(7)
    theta[1] = math.radians(10.0)
    state = RobotState.straight(robot).replace(theta_rad=theta)
    free = [0, 2, 3, 4, 5, 6]
    absolute = ideal.step(robot, state, free, displacement_m={1: 0.003})
    relative = ideal.step(robot, state, free, displacement_m={1: 0.003}, relative=True)
    # Absolute: 6 l(θ) + l(10°) = 7 L − 3 mm. Relative: the start already has Δ = L − l(10°),
    # so 6 l(θ) + l(10°) = 7 L − 3 mm − (L − l(10°)), i.e. l(θ) = L − 0.5 mm.
    abs_deg = shortening_theta_deg((7 * PITCH - 0.003 - shortening_length(10.0)) / 6)
    rel_deg = shortening_theta_deg(PITCH - 0.003 / 6)
    assert round(abs_deg, 3) == 5.258 and round(rel_deg, 3) == 6.906  # as the page says
    np.testing.assert_allclose(absolute.after.theta_deg[free], abs_deg, atol=1e-9)
    np.testing.assert_allclose(relative.after.theta_deg[free], rel_deg, atol=1e-9)
    assert absolute.after.theta_deg[1] == relative.after.theta_deg[1] == 10.0
