"""statics.solve()'s result computes its derived fields (stiffness, tip pose, segment
tensions, stops, inputs) on first access: they must be those of the result's own solve even
when later solves re-used the same cached set-up with other loads, match independent
references (numpy forward kinematics, the closed-form friction law, a finite-difference
stiffness of the numpy residual), and survive pickling."""

from __future__ import annotations

import pickle

import numpy as np

from rtrkit import Robot, statics
from rtrkit.model.kinematics import link_frames
from rtrkit.model.statics_result import LAZY_FIELDS

ROBOT = Robot.load("spatial-7")
LOCKED = np.array([False, False, True, False, False, False, False])
THETA_LOCK = np.radians([0.0, 0.0, 10.0, 0.0, 0.0, 0.0, 0.0])
MU = 0.085
TENSION = np.array([0.4, 0.0, 0.25, 0.0])


def _solve(force: np.ndarray) -> statics.StaticsResult:
    return statics.solve(ROBOT, LOCKED, THETA_LOCK, tension_n=TENSION, mu=MU, tip_force_n=force)


def _fd_stiffness(theta: np.ndarray, force: np.ndarray) -> np.ndarray:
    """Central differences of the independent numpy residual over the free joints."""
    free = np.flatnonzero(~LOCKED)
    h = 1e-6  # rad: truncation ~h² · |r'''| and round-off ~1e-16 / h, both < 1e-9 N·m/rad
    cols = []
    for j in free:
        step = np.zeros(7)
        step[j] = h
        rp, rm = (
            statics.equilibrium_residual(
                ROBOT,
                theta + s,
                TENSION,
                locked=LOCKED,
                theta_lock_rad=THETA_LOCK,
                mu=MU,
                tip_force_n=force,
            )
            for s in (step, -step)
        )
        cols.append((rp - rm)[free] / (2 * h))
    return np.array(cols).T


def test_lazy_fields_belong_to_their_own_solve() -> None:
    f1, f2 = np.array([0.004, -0.02, 0.0]), np.array([-0.008, -0.01, 0.005])
    r1 = _solve(f1)
    assert not any(name in r1.__dict__ for name in LAZY_FIELDS)  # nothing derived yet
    r2 = _solve(f2)  # the same cached set-up, another tip force
    for r, f in ((r1, f1), (r2, f2)):
        np.testing.assert_array_equal(r.tip_force_n, f)
        frames = link_frames(ROBOT, r.theta_rad)
        tip = frames[-1, :3, 3] + ROBOT.tip_offset_m * frames[-1, :3, 2]
        # the compiled and the numpy FK agree to rounding (1e-15 m over a 0.1 m chain)
        np.testing.assert_allclose(r.tip_position_m, tip, rtol=0, atol=1e-14)
        np.testing.assert_allclose(r.tip_z_axis, frames[-1, :3, 2], rtol=0, atol=1e-14)
        wrap = np.concatenate([[0.0], np.cumsum(np.abs(r.theta_rad[1:]))])
        seg = TENSION[:, None] * np.exp(-MU * wrap[None, :])  # all four pulled in (s = +1)
        np.testing.assert_allclose(r.segment_tension_n, seg, rtol=1e-14, atol=0)
        # no stops, no displacement control: the eigenvalues are those of ∂r/∂θ over the
        # free joints; FD error (see _fd_stiffness) far below 1e-6 of the ~1e-3 N·m/rad ones
        fd = np.sort(np.linalg.eigvals(_fd_stiffness(r.theta_rad, f)).real)
        np.testing.assert_allclose(r.stiffness_eigenvalues, fd, rtol=1e-6, atol=1e-9)
        assert r.stable == bool(fd[0] > 0)
        assert r.at_stop == () and r.slack == () and r.controlled == ()
        np.testing.assert_array_equal(r.locked, LOCKED)
        assert not r.theta_rad.flags.writeable and not r.tip_position_m.flags.writeable
    assert not np.allclose(r1.tip_position_m, r2.tip_position_m)


def test_pickle_and_repr_carry_every_field() -> None:
    r = _solve(np.array([0.0, -0.02, 0.0]))
    back = pickle.loads(pickle.dumps(r))
    assert back._source is None  # the packed problem stays behind
    for name in LAZY_FIELDS:
        np.testing.assert_array_equal(np.asarray(getattr(back, name)), np.asarray(getattr(r, name)))
    assert "stiffness_eigenvalues=(" in repr(r) and "tip_position_m=array(" in repr(r)
    assert back.to_dict() == r.to_dict()
