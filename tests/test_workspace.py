"""Workspace: the lemma's propagation against closed forms, brute force and itself on finer grids."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from scipy import ndimage
from scipy.integrate import quad

from rtrkit.analysis.workspace import (
    overlap_cells,
    parse_compare,
    propagate,
    sample_workspace,
    workspace,
)
from rtrkit.cli import run
from rtrkit.model.errors import CommandError, RtrError
from rtrkit.model.robot import Robot


def planar(n: int, limit_deg: float = 54.0) -> Robot:
    base = Robot.load("planar-6")
    return base.with_changes(
        name=f"planar-{n}", joints={"axes": "planar", "count": n, "limit_deg": limit_deg}
    )


def test_one_joint_is_an_arc() -> None:
    rb = planar(1)
    h = 2e-4
    cs, _ = propagate(rb, h)
    t, lim = rb.tip_offset_m, float(rb.limit_rad[0])
    # every occupied cell lies next to the arc: the traced cells contain exact arc points (centre
    # within half a diagonal); the rigid copy of the previous stage is looked up by whole cells, so
    # it may add a neighbour: centre within one cell diagonal
    c = cs.centres_m()
    r = np.hypot(c[:, 0], c[:, 1] - rb.d3)
    assert np.all(np.abs(r - t) <= h * math.sqrt(2) + 1e-12)
    assert np.mean(np.abs(r - t) <= h * math.sqrt(2) / 2 + 1e-12) > 0.95
    # ... and the trace skips no cell: samples at most half a cell apart fall in the same or a
    # neighbouring cell, so every arc point is in an occupied cell or touches one (a cell the arc
    # only clips at a corner may stay empty: that is the grid tolerance)
    th = np.linspace(-lim, lim, 5000)
    pts = np.stack([-t * np.sin(th), rb.d3 + t * np.cos(th)], axis=1)
    keys = np.floor(pts / h).astype(int) - np.array(cs.origin)
    assert cs.occupied[tuple(keys.T)].mean() > 0.98
    near = ndimage.binary_dilation(cs.occupied, structure=np.ones((3, 3), dtype=bool))
    assert near[tuple(keys.T)].all()
    # an arc has no area: the cells cover a band no wider than ~1.5 cells along its length
    arc_len = 2 * lim * t
    assert cs.measure < 1.6 * arc_len * h


def sector_area(rb: Robot) -> float:
    """Two joints, exact: at radius ρ from joint 1 the angular extent is 2·lim + 2·β(ρ)."""
    ell, t, lim = rb.pitch_m, rb.tip_offset_m, float(rb.limit_rad[0])
    rmin = math.sqrt(ell**2 + t**2 + 2 * ell * t * math.cos(lim))
    rmax = ell + t

    def beta(rho: float) -> float:  # angle at joint 1 between link 1 and the tip (law of cosines)
        c = (rho**2 + ell**2 - t**2) / (2 * rho * ell)
        return math.acos(min(1.0, max(-1.0, c)))

    val, _ = quad(lambda rho: (2 * lim + 2 * beta(rho)) * rho, rmin, rmax, limit=200)
    return val


def test_two_joints_match_the_sector_area() -> None:
    rb = planar(2)
    exact = sector_area(rb)
    r = workspace(rb, 2e-4, converge=0.002)
    # the cells that meet the set overestimate by ~perimeter·h·2/π; Richardson removes the
    # first-order term: the extrapolation is within 0.3 % of the exact area, the finest grid
    # within 1 %.
    assert r.extrapolated is not None
    assert abs(r.extrapolated - exact) / exact < 3e-3
    assert 0 < (r.measure - exact) / exact < 1e-2


def test_propagation_matches_brute_force_on_three_joints() -> None:
    rb = planar(3)
    h = 5e-4
    prop = workspace(rb, h, method="propagation")
    # 3 angles and 1.5 M samples: ~500 samples per cell, so the sampled cells are complete
    brute = workspace(rb, h, method="sampling", samples=1_500_000, seed=1)
    inter = overlap_cells(prop.cells, brute.cells)
    union = prop.cells.cells + brute.cells.cells - inter
    # the two cell sets differ only in cells the workspace meets by a sliver: Jaccard > 0.96 on
    # this small (3000-cell) set, areas within 1.5 %, and every differing cell touches the
    # propagated set's boundary
    assert inter / union > 0.96
    assert abs(prop.measure - brute.measure) / brute.measure < 0.015
    a = prop.cells
    b = brute.cells
    lo = np.minimum(a.origin, b.origin) - 2
    hi = (
        np.maximum(np.array(a.origin) + a.occupied.shape, np.array(b.origin) + b.occupied.shape) + 2
    )
    ga = np.zeros(tuple(hi - lo), dtype=bool)
    gb = np.zeros_like(ga)
    ga[
        tuple(
            slice(a.origin[k] - lo[k], a.origin[k] - lo[k] + a.occupied.shape[k]) for k in range(2)
        )
    ] = a.occupied
    gb[
        tuple(
            slice(b.origin[k] - lo[k], b.origin[k] - lo[k] + b.occupied.shape[k]) for k in range(2)
        )
    ] = b.occupied
    edge = ga & ~ndimage.binary_erosion(ga)
    band = ndimage.binary_dilation(edge, structure=np.ones((3, 3), dtype=bool))
    assert not np.any((ga ^ gb) & ~band)


def test_brute_force_cells_lie_in_the_propagated_set() -> None:
    rb = Robot.load("planar-6")
    h = 4e-4
    prop, _ = propagate(rb, h)
    brute = sample_workspace(rb, h, 400_000, seed=3)
    # every sampled tip is reachable: at most 0.3 % of its cells may fall outside the propagated
    # set (cells the propagation reaches only at a corner are the tolerance of the grid)
    assert overlap_cells(prop, brute) / brute.cells > 0.997
    assert prop.measure > brute.measure


def test_convergence_with_the_grid_step() -> None:
    rb = Robot.load("planar-6")
    areas = [propagate(rb, h)[0].measure for h in (8e-4, 4e-4, 2e-4)]
    # from above, monotone, with shrinking changes (first-order convergence in h)
    assert areas[0] > areas[1] > areas[2]
    assert (areas[1] - areas[2]) < (areas[0] - areas[1])
    r = workspace(rb, 8e-4, converge=0.01)
    assert r.rel_change is not None and r.rel_change < 0.01
    assert [s for s, _ in r.history][:2] == [8e-4, 4e-4]


def test_tdr_workspaces_lie_inside_the_rtr() -> None:
    rb = Robot.load("planar-6")
    h = 4e-4
    rtr = workspace(rb, h)
    fracs = {}
    for segs in ([3, 3], [2, 2, 2]):
        tdr = workspace(rb.as_tdr(segs), h)
        inside = overlap_cells(rtr.cells, tdr.cells) / tdr.cells.cells
        # TDR ⊂ RTR exactly; on the grid, boundary cells may differ: 0.2 % tolerance
        assert inside > 0.998
        fracs[len(segs)] = tdr.measure / rtr.measure
    assert 0 < fracs[2] < fracs[3] < 1


def test_spatial_volume_propagation_matches_brute_force() -> None:
    rb = Robot.load("spatial-7").with_changes(
        name="spatial-3", joints={"axes": "alternate", "count": 3}
    )
    h = 5e-4
    prop = workspace(rb, h)
    assert prop.dim == 3 and prop.summary()["volume_m3"] > 0
    brute = workspace(rb, h, method="sampling", samples=2_000_000, seed=2)
    inter = overlap_cells(prop.cells, brute.cells)
    # 3 angles, ~35 samples per voxel: the sampled voxels are nearly complete; they lie in the
    # propagated set up to voxels the workspace meets by a sliver (2 %); volumes within 2 %
    assert inter / brute.cells.cells > 0.98
    assert abs(prop.measure - brute.measure) / prop.measure < 0.02


def test_spatial_tdr_by_propagation_matches_brute_force() -> None:
    """Spatial TDR (two angles per segment) by the two-parameter stage, against sampling."""
    rb = (
        Robot.load("spatial-7")
        .with_changes(name="spatial-4", joints={"axes": "alternate", "count": 4})
        .as_tdr([2, 2])
    )
    inside = []
    excess = []
    for h in (3e-3, 1.5e-3):
        prop = workspace(rb, h)
        assert prop.method == "propagation" and prop.stages[-1].angle_samples > 100
        brute = workspace(rb, h, method="sampling", samples=400_000, seed=3)
        inside.append(overlap_cells(prop.cells, brute.cells) / brute.cells.cells)
        excess.append((prop.measure - brute.measure) / prop.measure)
    # the sampled voxels lie in the propagated set up to voxels met by a sliver; that share
    # shrinks with the step (2 % at 3 mm, < 1 % at 1.5 mm); the propagated volume is the
    # larger (400k samples miss voxels that the propagation keeps): within 10 % and 15 %
    assert inside[0] > 0.97 and inside[1] > 0.99 and inside[1] > inside[0]
    assert 0 <= excess[0] < 0.1 and 0 <= excess[1] < 0.15


def test_bad_workspace_inputs_raise() -> None:
    with pytest.raises(CommandError, match="add up to 6"):
        parse_compare(Robot.load("planar-6"), "tdr:4,4")
    with pytest.raises(CommandError, match="too fine"):
        workspace(Robot.load("planar-6"), 1e-7)


def test_cli_workspace_json_and_plot(tmp_path, capsys) -> None:  # type: ignore[no-untyped-def]
    png = tmp_path / "ws.png"
    rc = run(
        [
            "workspace",
            "planar-6",
            "--step",
            "0.8mm",
            "--compare",
            "tdr:3,3",
            "--compare",
            "tdr:2,2,2",
            "--plot",
            str(png),
            "--json",
        ]
    )
    assert rc == 0
    out = json.loads(capsys.readouterr().out)
    assert out["method"] == "propagation" and out["step_m"] == pytest.approx(8e-4)
    assert out["area_m2"] > 0 and out["cells"] > 0
    assert [c["label"] for c in out["compared"]] == ["tdr:3,3", "tdr:2,2,2"]
    for c in out["compared"]:
        assert 0 < c["fraction_of_rtr"] < 1 and "area_m2" in c
    assert png.exists() and png.stat().st_size > 10_000


def test_cli_workspace_errors(capsys) -> None:  # type: ignore[no-untyped-def]
    assert run(["workspace", "planar-6", "--compare", "tdr:4,4"]) == 2
    assert "add up to 6" in capsys.readouterr().err
    assert run(["workspace", "planar-6", "--step", "-1mm"]) == 2
    assert isinstance(CommandError("x"), RtrError)


def test_cli_reproduce_workspace_planar(tmp_path, capsys) -> None:  # type: ignore[no-untyped-def]
    rc = run(
        [
            "reproduce",
            "workspace",
            "--out",
            str(tmp_path),
            "--step",
            "0.8mm",
            "--no-spatial",
            "--json",
        ]
    )
    assert rc == 0
    part = json.loads(capsys.readouterr().out)["parts"][0]
    assert part["robot"] == "planar-6"
    fr = {c["label"]: c["fraction_of_rtr"] for c in part["compared"]}
    assert 0 < fr["tdr:3,3"] < fr["tdr:2,2,2"] < 1  # the 2-segment TDR inside the 3-segment one
    assert (tmp_path / "workspace-planar-6.png").exists()


def test_cli_step_beyond_a_quarter_of_the_reach_is_refused(capsys):
    """A bare number is metres: ``--step 2`` on a 75 mm robot is a 2 m grid, refused."""
    from rtrkit.cli import run

    assert run(["workspace", "planar-7", "--step", "2"]) == 2
    err = capsys.readouterr().err
    assert "2000 mm" in err and "75 mm" in err and err.count("\n") == 1
