"""``rtr statics`` and ``rtr pose`` on a TDR with its own tendons per segment.

Independent check: with μ = 0 and one tendon pulled, every joint it crosses balances its
own spring against that tendon alone, K θ = −T dl/dθ (virtual work), with docs/model.md#tendon-lengths'
per-joint length l(θ)² = A + B cos θ + C sin θ for a hole at in-plane coordinate u
(A = d1² + d3² + 2u², B = 2 d1 d3 − 2u², C = 2u (d1 + d3)) — derived by hand, not by
the solver's 3-D force vectors.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from scipy.optimize import brentq

from rtrkit.cli import run
from rtrkit.model.robot import load_robot


def _json(capsys, argv):
    rc = run(argv)
    out = capsys.readouterr()
    assert rc == 0, out.err
    return json.loads(out.out)


def _closed_form_theta(rb, u_m: float, tension_n: float, k: float) -> float:
    d1, d3 = rb.d1, rb.d3
    a, b, c = d1 * d1 + d3 * d3 + 2 * u_m * u_m, 2 * d1 * d3 - 2 * u_m * u_m, 2 * u_m * (d1 + d3)

    def dl(t: float) -> float:
        return (-b * math.sin(t) + c * math.cos(t)) / (
            2 * math.sqrt(a + b * math.cos(t) + c * math.sin(t))
        )

    return brentq(lambda t: k * t + tension_n * dl(t), -1.5, 1.5, xtol=1e-15)


def test_distal_tendon_bends_every_joint_by_the_closed_form(capsys):
    rb = load_robot("tdr2-planar")
    data = _json(
        capsys, ["statics", "tdr2-planar", "--tension", "s2.t1=0.5", "--mu", "0", "--json"]
    )
    assert data["solver"] == "routed" and data["converged"] and data["stable"]
    ts = rb.tendon_sets[1]
    u = ts.radius * math.cos(math.radians(ts.offset_deg))  # t1's hole (0, +r) turned about z
    want = _closed_form_theta(rb, u, 0.5, float(rb.k_free_per_joint[0]))
    # 1e-9° ≈ 2e-11 rad: Newton's residual tolerance (1e-10 N·m here) over K = 0.01 N·m/rad
    np.testing.assert_allclose(np.radians(data["theta_deg"]), want, atol=2e-10)
    assert data["tension_n"] == {"s1.t1": 0.0, "s1.t2": 0.0, "s2.t1": 0.5, "s2.t2": 0.0}


def test_proximal_tendon_bends_only_its_segment(capsys):
    rb = load_robot("tdr2-planar")
    data = _json(capsys, ["statics", "tdr2-planar", "--tension", "s1.t2=0.3", "--json"])
    ts = rb.tendon_sets[0]
    want = _closed_form_theta(rb, -ts.radius, 0.3, float(rb.k_free_per_joint[0]))
    th = np.radians(data["theta_deg"])
    np.testing.assert_allclose(th[:3], want, atol=2e-10)
    np.testing.assert_allclose(th[3:], 0.0, atol=2e-10)  # s1's tendons end at link 3


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["--tension", "t1=0.5"], "valid tendons: s1.t1"),
        (["--lock", "1"], "no lockable joints"),
        (["--tension", "s2.t1=0.5", "--payload", "0.01", "--pulley", "0,0.1,0"], "--tip-force"),
        (["--paying-out", "s2.t9", "--mu", "0.1"], "s2.t9"),
    ],
)
def test_bad_input_names_the_option(capsys, argv, needle):
    assert run(["statics", "tdr2-planar", *argv]) == 2
    err = capsys.readouterr().err
    assert needle in err and "Traceback" not in err and err.count("\n") == 1


def test_pose_refuses_a_routed_robot(capsys):
    assert run(["pose", "tdr2-planar", "--angle", "x=10"]) == 2
    assert "rtr statics tdr2-planar" in capsys.readouterr().err
