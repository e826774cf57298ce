"""Dexterity: closed-form 3R inverse kinematics, the contour methods, brute force, the CLI."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.typing import NDArray

from rtrkit.analysis.dexterity_maps import (
    PAPER_TARGET_M,
    dexterity_map,
    max_dexterity,
    planar3,
    split_seeds,
)
from rtrkit.analysis.divisions import divisions_from_ratios, divisions_of, forward
from rtrkit.analysis.heading_intervals import arc_measure, merge_circle
from rtrkit.analysis.planar_dexterity import dexterity, sample_dexterity
from rtrkit.cli import run
from rtrkit.model.errors import CommandError
from rtrkit.model.kinematics import tip_heading_rad, tip_pose_batch
from rtrkit.model.robot import Robot

FloatArray = NDArray[np.float64]

P3 = planar3()
TARGETS_3R = [(0.0, -0.01, 0.025), (0.0, 0.005, 0.03), (0.0, -0.02, 0.015), (0.0, 0.0, 0.034)]


@pytest.mark.parametrize("target", TARGETS_3R)
def test_three_joints_contour_matches_closed_form_ik(target) -> None:  # type: ignore[no-untyped-def]
    a = dexterity(P3, target, method="analytic")
    c = dexterity(P3, target, method="contour")
    assert a.dexterity > 0
    # interval ends: analytic by bisection to 1e-9 rad; contour by regula falsi on a 0.5° grid
    # with the limit crossing interpolated (O(grid²) ≈ 1e-4 rad): agree to 0.02°
    assert a.intervals_rad.shape == c.intervals_rad.shape
    assert np.allclose(a.intervals_rad, c.intervals_rad, atol=math.radians(0.02))
    assert abs(a.dexterity - c.dexterity) < 1e-4


@pytest.mark.parametrize("target", TARGETS_3R[:2])
def test_three_joint_solutions_reach_the_target_through_the_core_kinematics(target) -> None:  # type: ignore[no-untyped-def]
    res = dexterity(P3, target, method="analytic")
    pos, rot = tip_pose_batch(P3, res.solutions)
    # closed-form IK: the tip lands on the target to rounding (1e-12 m on a 35 mm robot)
    assert np.abs(pos[:, 1] - target[1]).max() < 1e-12
    assert np.abs(pos[:, 2] - target[2]).max() < 1e-12
    head = tip_heading_rad(rot[..., 2])
    d = (head - res.solution_headings_rad + math.pi) % (2 * math.pi) - math.pi
    assert np.abs(d).max() < 1e-12
    assert np.all(np.abs(res.solutions) <= np.asarray(P3.limit_rad) + 1e-12)
    # every sampled heading lies in a reported interval
    inside = [
        any(
            lo - 1e-9 <= h <= hi + 1e-9 or lo - 1e-9 <= h + 2 * math.pi <= hi + 1e-9
            for lo, hi in res.intervals_rad
        )
        for h in res.solution_headings_rad
    ]
    assert all(inside)


def test_two_independent_angles_give_a_finite_list() -> None:
    rb = Robot.load("planar-6").as_tdr([3, 3])
    q = np.radians([20.0, -35.0])
    ty, tz, psi = forward(divisions_of(rb), (0.0, rb.d3), q)
    res = dexterity(rb, (0.0, float(ty), float(tz)))
    assert res.dexterity == 0.0 and res.method == "finite" and res.independent_angles == 2
    # the heading of the configuration that defined the target is among the directions; the last
    # division's angle comes from a 10241-point table (step 2.3e-4 rad), linearly interpolated:
    # error ~ step² ≈ 1e-8 rad
    assert (
        np.min(np.abs((res.directions_rad - float(psi) + math.pi) % (2 * math.pi) - math.pi)) < 1e-7
    )
    assert res.residual_m < 1e-9


def test_continuous_divisions_inside_the_brute_force_estimate() -> None:
    rb = Robot.load("planar-6")
    ratios = [0.33, 0.47, 0.2]
    target = (0.0, -0.02, 0.04)
    res = dexterity(rb, target, ratios=ratios)
    divs = divisions_from_ratios(rb, ratios)
    # brute force: headings of tips within 1 mm of Q (an outer estimate), 1° bins
    dp_b, hit = sample_dexterity(
        divs, (0.0, rb.d3), target[1:], samples=3_000_000, radius_m=1e-3, seed=4
    )
    centres = np.radians(np.arange(360) + 0.5) - math.pi
    in_contour = np.zeros(360, dtype=bool)
    for lo, hi in res.intervals_rad:
        d = (centres - lo) % (2 * math.pi)
        in_contour |= d <= hi - lo
    # nearly every 1° bin inside the contour's arcs is hit by a sample (sampling gaps allowed: 5 %)
    assert hit[in_contour].mean() > 0.95
    # and the outer estimate exceeds the inner one by no more than the 1 mm / 1° blur (10 %)
    assert res.dexterity - 0.01 < dp_b < res.dexterity + 0.10


def test_four_joints_hypercube_method_against_brute_force() -> None:
    base = Robot.load("planar-6")
    rb = base.with_changes(
        name="planar-4", joints={**base.joints.model_dump(mode="json"), "count": 4}
    )
    target = (0.0, -0.015, 0.025)
    res = dexterity(rb, target, resolution_deg=2.0, outer_resolution_deg=4.0)
    assert res.independent_angles == 4 and res.method == "contour" and res.dexterity > 0.02
    divs = divisions_of(rb)
    dp_b, hit = sample_dexterity(
        divs, (0.0, rb.d3), target[1:], samples=3_000_000, radius_m=1e-3, seed=5
    )
    centres = np.radians(np.arange(360) + 0.5) - math.pi
    in_contour = np.zeros(360, dtype=bool)
    for lo, hi in res.intervals_rad:
        in_contour |= (centres - lo) % (2 * math.pi) <= hi - lo
    # 4 angles, ~6000 samples within 1 mm: 95 % of the inner arcs' 1° bins are hit, and the
    # outer estimate exceeds the inner one by no more than the 1 mm / 1° blur (10 %)
    assert hit[in_contour].mean() > 0.95
    assert res.dexterity - 0.01 < dp_b < res.dexterity + 0.10
    # the solutions reach Q through the core kinematics (the last division's table: ~1e-10 m)
    pos, _ = tip_pose_batch(rb, res.solutions)
    assert np.hypot(pos[:, 1] - target[1], pos[:, 2] - target[2]).max() < 1e-8
    # refining the outer grid changes D_p by less than 1 % (absolute)
    finer = dexterity(rb, target, resolution_deg=2.0, outer_resolution_deg=2.0)
    assert abs(finer.dexterity - res.dexterity) < 0.01


def test_more_divisions_never_lose_directions() -> None:
    rb = Robot.load("planar-6")
    best3 = np.array([0.347, 0.480, 0.173])  # the 3-division optimum at PAPER_TARGET_M
    d3 = dexterity(rb, PAPER_TARGET_M, ratios=list(best3)).dexterity
    # splitting a division in half keeps every shape of the three (both halves at one curvature):
    # the 4-division D_p of the split is at least the 3-division one, within the grid loss (1 %)
    for sd in split_seeds(best3)[:2]:
        d4 = dexterity(rb, PAPER_TARGET_M, ratios=sd).dexterity
        assert d4 > d3 - 0.01


def _projected_headings(
    ratios: list[float], target_yz: tuple[float, float], samples: int, seed: int
) -> FloatArray:
    """Independent of rtrkit.dexterity: random bends, each division its own constant-curvature
    arc written out here ((1 - cos b)/b, sin b / b), projected Gauss-Newton (minimum norm,
    clipped to |b| <= kmax s) onto Q; the headings (sum of bends) of the converged ones."""
    rb = Robot.load("planar-6")
    s_m = np.asarray(ratios) * ((rb.n_joints - 1) * rb.pitch_m + rb.tip_offset_m)  # S = 60 mm
    bmax = float(np.min(rb.limit_rad)) / rb.pitch_m * s_m
    rng = np.random.default_rng(seed)
    b = rng.uniform(-1, 1, size=(samples, len(ratios))) * bmax

    def tip(b: FloatArray) -> tuple[FloatArray, FloatArray]:
        y, z, psi = np.zeros(b.shape[0]), np.full(b.shape[0], rb.d3), np.zeros(b.shape[0])
        for i, s in enumerate(s_m):
            bi = np.where(np.abs(b[:, i]) < 1e-12, 1e-12, b[:, i])
            cy, cz = -s * (1 - np.cos(bi)) / bi, s * np.sin(bi) / bi
            y, z = y + np.cos(psi) * cy - np.sin(psi) * cz, z + np.sin(psi) * cy + np.cos(psi) * cz
            psi = psi + bi
        return y, z

    for _ in range(40):
        y, z = tip(b)
        r = np.stack([y - target_yz[0], z - target_yz[1]], axis=-1)
        jac = np.empty((samples, 2, len(ratios)))
        for j in range(len(ratios)):
            bp = b.copy()
            bp[:, j] += 1e-7
            yp, zp = tip(bp)
            jac[:, 0, j], jac[:, 1, j] = (yp - y) / 1e-7, (zp - z) / 1e-7
        jjt = jac @ jac.transpose(0, 2, 1) + 1e-16 * np.eye(2)
        step = -(jac.transpose(0, 2, 1) @ np.linalg.solve(jjt, r[..., None]))[..., 0]
        step /= np.maximum(1.0, np.abs(step).max(axis=1) / 0.2)[:, None]
        b = np.clip(b + step, -bmax, bmax)
    y, z = tip(b)
    ok = np.hypot(y - target_yz[0], z - target_yz[1]) < 1e-9
    return b[ok].sum(axis=1)


@pytest.mark.parametrize(
    ("ratios", "expected"),
    # D_p at the reconstructed target 3 (docs/workspace.md): the paper's ratios and the optimum
    # found by `rtr reproduce dexterity`; values from the contour method at 0.1° (equal to 0.5°
    # to 1e-5), confirmed by this sampler with 60 000 samples (20.58 %, 22.89 %)
    [([0.33, 0.47, 0.20], 0.20578), ([0.347, 0.480, 0.173], 0.22790)],
)
def test_reconstructed_target_against_projected_sampling(
    ratios: list[float], expected: float
) -> None:
    rb = Robot.load("planar-6")
    res = dexterity(rb, PAPER_TARGET_M, ratios=ratios)
    # the regression value (1e-4: grid changes of the 0.5° contour move it by < 1e-5)
    assert res.dexterity == pytest.approx(expected, abs=1e-4)
    heads = _projected_headings(ratios, PAPER_TARGET_M[1:], samples=40_000, seed=3)
    # one service arc; every sampled solution's heading lies in it (0.1° slack: the contour's
    # ends are interpolated inside a 0.5° cell) and the samples reach both of its ends to 0.5°
    # (~17 000 solutions thin out toward the ends: the largest end gap seen is 0.26°)
    assert res.intervals_rad.shape == (1, 2)
    lo, hi = res.intervals_rad[0]
    d = (heads - lo) % (2 * math.pi)
    d = np.where(d > math.pi + (hi - lo) / 2, d - 2 * math.pi, d)
    slack = math.radians(0.1)
    assert heads.size > 10_000
    assert np.all((d >= -slack) & (d <= hi - lo + slack))
    assert d.min() < math.radians(0.5) and d.max() > hi - lo - math.radians(0.5)
    # and they fill it: 0.1° bins across the arc, at least 90 % hit (sampling gaps near the ends)
    nb = max(1, round(math.degrees(hi - lo) / 0.1))
    hit = np.zeros(nb, dtype=bool)
    hit[np.clip((d / (hi - lo) * nb).astype(int), 0, nb - 1)] = True
    assert hit.mean() > 0.9
    # the paper's facts the target was chosen for: max D_p 21.85 % near 0.33:0.47:0.20
    assert abs(res.dexterity - 0.2185) < 0.015


def test_dexterity_map_and_max_are_reproducible() -> None:
    rb = Robot.load("planar-6")
    a = dexterity_map(rb, PAPER_TARGET_M, samples=40, seed=7)
    b = dexterity_map(rb, PAPER_TARGET_M, samples=40, seed=7)
    assert np.array_equal(a.dexterity, b.dexterity)
    assert np.all((a.dexterity >= 0) & (a.dexterity <= 1))
    assert np.allclose(a.ratios.sum(axis=1), 1.0)
    mx = max_dexterity(rb, PAPER_TARGET_M, 3, samples=40, max_evaluations=70)
    assert mx.dexterity >= a.best[1] - 0.01


def test_merge_circle() -> None:
    # [0, 1] ∪ [0.5, 2] = [0, 2]; [3, 3.5] ∪ [3.4, 3.7] = [3, 3.7], which crosses +π
    iv = merge_circle(np.array([[0.0, 1.0], [0.5, 2.0], [3.0, 3.5], [3.4, 3.7]]))
    assert arc_measure(iv) == pytest.approx(2.7)
    assert iv.shape == (2, 2)
    full = merge_circle(np.array([[-4.0, 3.0]]))
    assert arc_measure(full) == pytest.approx(2 * math.pi)
    wrap = merge_circle(np.array([[3.0, 3.3]]))  # crosses +π: one arc
    assert wrap.shape == (1, 2) and arc_measure(wrap) == pytest.approx(0.3)


def test_bad_inputs() -> None:
    rb = Robot.load("planar-6")
    with pytest.raises(CommandError, match="x = 0"):
        dexterity(rb, (0.01, 0.0, 0.03))
    with pytest.raises(CommandError, match="add up to 6"):
        dexterity(rb, PAPER_TARGET_M, divisions=[2, 2])
    with pytest.raises(CommandError, match="add up to 1"):
        dexterity(rb, PAPER_TARGET_M, ratios=[0.5, 0.6])
    with pytest.raises(CommandError, match="planar"):
        dexterity(Robot.load("spatial-7"), PAPER_TARGET_M)


def test_cli_dexterity(tmp_path, capsys) -> None:  # type: ignore[no-untyped-def]
    png = tmp_path / "arc.png"
    rc = run(
        [
            "dexterity",
            "planar-6",
            "--target",
            "0,-20mm,40mm",
            "--ratios",
            "0.33,0.47,0.2",
            "--plot",
            str(png),
            "--json",
        ]
    )
    assert rc == 0
    out = json.loads(capsys.readouterr().out)
    assert 0 < out["dexterity"] <= 1 and out["intervals_deg"] and "heading_convention" in out
    assert png.stat().st_size > 10_000
    rc = run(["dexterity", "planar-6", "--target", "0,-20mm,40mm", "--divisions", "3,3", "--json"])
    assert rc == 0
    out = json.loads(capsys.readouterr().out)
    assert out["dexterity"] == 0 and out["independent_angles"] == 2
    assert run(["dexterity", "planar-6", "--target", "5mm,0,30mm"]) == 2
    assert "x = 0" in capsys.readouterr().err


def test_cli_dexterity_map(tmp_path, capsys) -> None:  # type: ignore[no-untyped-def]
    png = tmp_path / "map.png"
    rc = run(
        [
            "dexterity-map",
            "planar-6",
            "--target",
            "0,-10mm,30mm",
            "--samples",
            "60",
            "--plot",
            str(png),
            "--json",
        ]
    )
    assert rc == 0
    out = json.loads(capsys.readouterr().out)
    assert out["samples"] == 60 and len(out["dexterity_values"]) == 60
    assert png.stat().st_size > 10_000


def test_spatial_service_ball() -> None:
    from rtrkit.analysis.service_ball import spatial_dexterity
    from rtrkit.model.kinematics import tip_transform

    rb = Robot.load("spatial-7")
    target = (0.005, -0.01, 0.05)
    small = spatial_dexterity(rb, target, samples=20_000, seed=1)
    big = spatial_dexterity(rb, target, samples=60_000, seed=1)
    assert 0 < small.dexterity <= big.dexterity < 1  # the sampled area grows with the samples
    # every solution reaches Q through the 4×4 reference kinematics (tol 1e-10 m in the solver)
    tt = tip_transform(rb, big.solutions[::50])
    assert np.abs(tt[:, :3, 3] - np.array(target)).max() < 1e-9
    assert np.allclose(tt[:, :3, 2], big.directions[::50], atol=1e-12)
    assert np.all(np.abs(big.solutions) <= np.asarray(rb.limit_rad) + 1e-12)
    # nearly stretched out, the tip can only point close to +z: a small cap
    reach = rb.total_length_m
    near_top = spatial_dexterity(rb, (0.0, 0.0, 0.995 * reach), samples=20_000, seed=2)
    assert near_top.converged > 0
    assert near_top.directions[:, 2].min() > math.cos(math.radians(30))
    assert near_top.dexterity < 0.02


def test_cli_spatial_dexterity(capsys) -> None:  # type: ignore[no-untyped-def]
    assert (
        run(["dexterity", "spatial-7", "--target", "5mm,-10mm,50mm", "--samples", "5000", "--json"])
        == 0
    )
    out = json.loads(capsys.readouterr().out)
    assert 0 < out["dexterity"] < 1 and out["solutions"] > 0 and out["area_sr"] > 0


def test_cli_reproduce_dexterity_small(tmp_path, capsys) -> None:  # type: ignore[no-untyped-def]
    rc = run(["reproduce", "dexterity", "--out", str(tmp_path), "--max-divisions", "3", "--json"])
    assert rc == 0
    out = json.loads(capsys.readouterr().out)
    assert [r["divisions"] for r in out["max_table"]] == [3]
    assert 0 < out["max_table"][0]["max_dexterity"] < 1
    for c in out["comparison"]:  # the 2-segment TDR: finitely many directions; the RTR: arcs
        assert c["tdr"]["dexterity"] == 0 and c["tdr"]["directions_deg"]
        assert c["rtr"]["dexterity"] > 0
    for k in ("comparison_plot", "map_plot", "examples_plot"):
        assert (tmp_path / out[k].split("/")[-1]).exists()


@settings(max_examples=12, deadline=None, derandomize=True)
@given(
    st.floats(-0.9, 0.9),
    st.floats(-0.9, 0.9),
    st.floats(-0.9, 0.9),
)
def test_contour_equals_closed_form_at_random_reachable_targets(
    a: float, b: float, c: float
) -> None:
    # a target reached by some configuration within the limits (so that D_p > 0 is possible)
    q = np.array([[a, b, c]]) * np.asarray(P3.limit_rad)
    pos, _ = tip_pose_batch(P3, q)
    target = (0.0, float(pos[0, 1]), float(pos[0, 2]))
    an = dexterity(P3, target, method="analytic")
    co = dexterity(P3, target, method="contour")
    # same tolerance as the fixed targets: 0.02° per interval end, so D_p within 0.02 % per end
    # (a target at full stretch is reached straight only: D_p = 0 for both)
    assert abs(an.dexterity - co.dexterity) < 2e-4 * max(1, an.intervals_rad.shape[0])
