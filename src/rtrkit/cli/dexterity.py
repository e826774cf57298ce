"""Dexterity commands: ``rtr dexterity`` (service arc / ball), ``rtr dexterity-map`` and
``rtr reproduce dexterity``."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

import typer

from rtrkit.cli._app import app, reproduce_app
from rtrkit.cli._common import (
    JsonOpt,
    RobotArg,
    confined_locks,
    console,
    fmt_pct,
    get_robot,
    parse_floats,
    parse_ints,
    parse_length_m,
    parse_target_m,
    planar_only,
    print_json,
    progress_bar,
    table,
)
from rtrkit.model.errors import CommandError
from rtrkit.model.robot import Robot
from rtrkit.viz.plotting import figure_path

# defaults of the spatial options (a changed value on a planar robot is refused)
SPATIAL_SAMPLES = 200_000
SPATIAL_BIN_DEG = 3.0


def _interval_rows(res: Any) -> list[tuple[Any, ...]]:
    import numpy as np

    rows = [
        (k + 1, float(np.degrees(lo)), float(np.degrees(hi)), float(np.degrees(hi - lo)))
        for k, (lo, hi) in enumerate(res.intervals_rad)
    ]
    return rows


TargetOpt = Annotated[
    str,
    typer.Option(
        "--target", help="target X,Y,Z in the base frame (metres, or with mm); planar robots: x = 0"
    ),
]
DivisionsOpt = Annotated[
    str | None,
    typer.Option("--divisions", help="k-division RTR: joints per division, e.g. 2,2,2"),
]
RatiosOpt = Annotated[
    str | None,
    typer.Option("--ratios", help="continuous divisions: length fractions, e.g. 0.33,0.47,0.2"),
]
MethodOpt = Annotated[
    str | None,
    typer.Option(
        "--method",
        help="auto (default) | analytic (3 one-joint divisions) | contour; planar robots",
    ),
]
ResolutionOpt = Annotated[
    float | None,
    typer.Option(
        "--resolution",
        help="grid of the inner angles, degrees (default 0.5 for 3 angles, 4 for more)",
    ),
]
OuterResolutionOpt = Annotated[
    float | None,
    typer.Option(
        "--outer-resolution", help="grid of the outer angles (more than 3), degrees (default 8)"
    ),
]
DexterityPlotOpt = Annotated[
    Path | None,
    typer.Option(
        "--plot",
        help="write the service-arc figure (planar) or the service-ball figure (spatial) "
        "with example postures",
    ),
]
SamplesOpt = Annotated[
    int | None,
    typer.Option("--samples", help="spatial robots: inverse-kinematics samples (default 200000)"),
]
BinOpt = Annotated[
    float | None,
    typer.Option("--bin", help="spatial robots (and --channel): bin size, degrees (default 3)"),
]
LockOpt = Annotated[
    list[str] | None,
    typer.Option(
        "--lock",
        help="planar: lock joints 1..m at angles (deg), e.g. 1..4=20: the local D_p of the "
        "free distal joints",
    ),
]
ChannelOpt = Annotated[
    str | None,
    typer.Option(
        "--channel",
        help="planar: scenario whose obstacles the whole body must stay clear of; D_p is "
        "then sampled (--samples configurations, tips within --radius of Q, --bin degrees)",
    ),
]
CompareOpt = Annotated[
    list[str] | None,
    typer.Option(
        "--compare",
        help="planar: a TDR of the same joints beside the RTR, e.g. tdr:3,3 (repeatable): "
        "one table and one figure",
    ),
]
RadiusOpt = Annotated[
    str | None,
    typer.Option("--radius", help="with --channel: tip distance counted as at Q (default 0.5mm)"),
]


@app.command("dexterity")
def dexterity_cmd(
    robot: RobotArg,
    target: TargetOpt,
    divisions: DivisionsOpt = None,
    ratios: RatiosOpt = None,
    method: MethodOpt = None,
    resolution: ResolutionOpt = None,
    outer_resolution: OuterResolutionOpt = None,
    plot: DexterityPlotOpt = None,
    samples: SamplesOpt = None,
    bin_deg: BinOpt = None,
    lock: LockOpt = None,
    channel: ChannelOpt = None,
    radius: RadiusOpt = None,
    compare: CompareOpt = None,
    as_json: JsonOpt = False,
) -> None:
    """D_p at a target: the service arc (intervals of tip heading) of a planar robot; for a spatial
    robot D_s, the sampled area of its service ball.

    Heading: angle of the tip z axis from the base +z axis, positive toward -y (the sum of the
    joint angles). Fewer than three independent angles: D_p = 0 and the directions are listed.
    """
    rb = get_robot(robot)
    tgt = parse_target_m(target)
    if plot is not None:
        figure_path(plot)  # a bad figure name fails before the computation, not after
    _refuse_inapplicable(
        rb,
        planar={
            "--divisions": divisions,
            "--ratios": ratios,
            "--method": method,
            "--resolution": resolution,
            "--outer-resolution": outer_resolution,
            # --lock / --channel: the local (and collision-aware) dexterity of the service arc
            "--lock": ",".join(lock) if lock else None,
            "--channel": channel,
        },
        spatial={} if channel is not None else {"--samples": samples, "--bin": bin_deg},
        radius=radius,
        lock=lock,
        plot=plot,
    )
    if compare and not rb.is_planar:
        raise CommandError(
            f"--compare applies to planar robots (the service arc); {rb.name} is spatial"
        )
    if compare and (lock or channel is not None):
        raise CommandError(
            "--compare applies to the whole robot's service arc, not with --lock / --channel"
        )
    n_samples = SPATIAL_SAMPLES if samples is None else samples
    bin_size = SPATIAL_BIN_DEG if bin_deg is None else bin_deg
    if not rb.is_planar:
        _spatial_dexterity(rb, tgt, n_samples, bin_size, as_json, plot)
        return
    divs = parse_ints(divisions, "--divisions") if divisions else None
    rats = parse_floats(ratios, "--ratios") if ratios else None
    if lock or channel is not None:
        _confined_dexterity(
            rb,
            tgt,
            lock or [],
            channel,
            n_samples,
            "0.5mm" if radius is None else radius,
            bin_size,
            as_json,
            resolution=resolution or None,
            outer_resolution=outer_resolution or None,
        )
        return
    _planar_service_arc(
        rb, tgt, divs, rats, method, resolution, outer_resolution, plot, as_json, compare or []
    )


def _refuse_inapplicable(
    rb: Robot,
    *,
    planar: dict[str, Any],
    spatial: dict[str, Any],
    radius: str | None,
    lock: list[str] | None,
    plot: Path | None,
) -> None:
    """Options that would change nothing are refused: those of the other kind of robot
    (``planar``/``spatial``: option -> given value or None), --radius without --channel,
    divisions with --lock or --channel; with --lock the method is the local one (and
    --plot draws nothing yet), with --channel D_p is sampled (no grid resolutions)."""
    channel = planar["--channel"]
    if radius is not None and channel is None:
        raise CommandError("--radius applies with --channel (tips within it count as at Q)")
    if (lock or channel is not None) and (planar["--divisions"] or planar["--ratios"]):
        raise CommandError(
            "--divisions / --ratios do not apply with --lock: the free joints after the "
            "locked ones are the independent angles"
            if lock
            else "--divisions / --ratios do not apply with --channel: D_p is sampled over "
            "the free joints"
        )
    if rb.is_planar and (lock or channel is not None):
        local = ["--method"] + (["--resolution", "--outer-resolution"] if channel else [])
        for name in local:
            if planar[name] is not None:
                why = "D_p is sampled" if channel else "the local D_p has its own method"
                raise CommandError(
                    f"{name} does not apply with {'--channel' if channel else '--lock'}: {why}"
                )
        if plot is not None:
            raise CommandError(
                "--plot draws the service arc of the whole robot; with --lock / --channel "
                "there is no figure yet (use --json)"
            )
    wrong, kind = (spatial, "spatial") if rb.is_planar else (planar, "planar")
    for name, value in wrong.items():
        if value is not None:
            raise CommandError(
                f"{name} applies to {kind} robots; {rb.name} is {'planar' if rb.is_planar else 'spatial'}"
            )


def _planar_service_arc(
    rb: Robot,
    tgt: tuple[float, float, float],
    divs: list[int] | None,
    rats: list[float] | None,
    method: str | None,
    resolution: float | None,
    outer_resolution: float | None,
    plot: Path | None,
    as_json: bool,
    compare: list[str],
) -> None:
    """The planar service arc of the divisions (or ratios): compute, plot, print; with
    ``compare`` (``tdr:3,3``, ...) the TDRs' service arcs beside it, one table, one figure."""
    from rtrkit.analysis.planar_dexterity import dexterity
    from rtrkit.viz import analysis_plots as figs

    if outer_resolution is not None:
        from rtrkit.analysis.divisions import divisions_of

        m = len(rats) if rats is not None else len(divisions_of(rb, divs))
        if m <= 3:
            raise CommandError(
                f"--outer-resolution applies to more than 3 divisions; this case has {m} "
                "(all of its angles are inner: see --resolution)"
            )
    with progress_bar(f"dexterity {rb.name}", enabled=not as_json) as upd:
        # a resolution of 0 (or none) takes the default by the number of divisions
        res = dexterity(
            rb,
            tgt,
            divisions=divs,
            ratios=rats,
            method=method or "auto",
            resolution_deg=resolution or None,
            outer_resolution_deg=outer_resolution or None,
            progress=upd,
        )
        from rtrkit.analysis.workspace import parse_compare

        tdrs = [(spec, dexterity(parse_compare(rb, spec), tgt, progress=upd)) for spec in compare]
    out = with_reach(res.summary(), res)
    if tdrs:
        out["compared"] = [{"compare": spec, **with_reach(r.summary(), r)} for spec, r in tdrs]
    if plot is not None:
        out["plot"] = figs.plot_service_arc(
            [res] + [r for _, r in tdrs],
            rb,
            str(plot),
            labels=[f"{rb.name} ({res.description})"]
            + [f"{spec}: {r.description}" for spec, r in tdrs]
            if tdrs
            else None,
        )
    if as_json:
        print_json(out)
        return
    if tdrs:
        _print_comparison(res, tdrs, rb.name, tgt, out)
        return
    _print_service_arc(res, rb.name, tgt, out)


def reachable(res: Any) -> bool:
    """Whether any posture puts the tip at the target (an arc, a direction or a solution)."""
    return bool(len(res.intervals_rad) or len(res.directions_rad) or res.solutions.shape[0] > 0)


def with_reach(out: dict[str, Any], res: Any) -> dict[str, Any]:
    """The summary with ``reachable`` and ``status`` ("reachable" / "unreachable")."""
    ok = reachable(res)
    return {**out, "reachable": ok, "status": "reachable" if ok else "unreachable"}


def _print_comparison(
    res: Any, tdrs: list[tuple[str, Any]], name: str, tgt: tuple[float, float, float], out: Any
) -> None:
    """RTR and TDRs side by side: D_p, reachability, arcs (RTR) or directions (TDR)."""
    import numpy as np

    rows = []
    for label, r in [(f"{name} (RTR)", res)] + [(f"{s} ({r.description})", r) for s, r in tdrs]:
        arcs = ", ".join(
            f"{np.degrees(lo):.1f}..{np.degrees(hi):.1f}" for lo, hi in r.intervals_rad
        )
        dirs = ", ".join(f"{v:.1f}" for v in np.degrees(r.directions_rad))
        rows.append(
            (
                label,
                f"{100 * r.dexterity:.3f} %",
                "yes" if reachable(r) else "unreachable",
                arcs or dirs or "-",
            )
        )
    q = f"({tgt[0] * 1e3:g}, {tgt[1] * 1e3:g}, {tgt[2] * 1e3:g}) mm"
    console.print(
        table(
            f"dexterity at Q = {q}: RTR vs TDR",
            ["robot", "D_p", "reached", "arcs / directions (deg)"],
            rows,
        )
    )
    console.print(
        "heading: tip z axis from base +z, positive toward -y (sum of joint angles)", style="dim"
    )
    if "plot" in out:
        console.print(f"figure: {out['plot']}")


def _confined_dexterity(
    rb: Any,
    tgt: tuple[float, float, float],
    lock: list[str],
    channel: str | None,
    samples: int,
    radius: str,
    bin_deg: float,
    as_json: bool,
    *,
    resolution: float | None = None,
    outer_resolution: float | None = None,
) -> None:
    from rtrkit.analysis import confined

    locks = confined_locks(rb, lock)
    if channel is None:
        res = confined.local_dexterity(
            rb, tgt, locks, resolution_deg=resolution, outer_resolution_deg=outer_resolution
        )
        if outer_resolution is not None and len(res.divisions) <= 3:
            raise CommandError(
                f"--outer-resolution applies to more than 3 divisions; the free joints make "
                f"{len(res.divisions)} (all of their angles are inner: see --resolution)"
            )
        out = {**with_reach(res.summary(), res), **locks.summary()}
        if as_json:
            print_json(out)
            return
        _print_service_arc(res, rb.name, tgt, out)
        return
    from rtrkit.planning.collision import CollisionModel
    from rtrkit.planning.scenario import Scenario

    sc = Scenario.load(channel)
    r_m = parse_length_m(radius, what="--radius")
    dp, hits = confined.sample_dexterity_constrained(
        rb,
        tgt,
        CollisionModel(rb, sc.obstacles, sc.link_radius_m).link_clearances,
        ranges_rad=confined.lock_ranges(rb, locks),
        samples=samples,
        radius_m=r_m,
        bin_deg=bin_deg,
    )
    out = {
        "robot": rb.name,
        "target_m": list(tgt),
        **locks.summary(),
        "channel": channel,
        "dexterity_sampled": dp,
        "dexterity_percent": 100 * dp,
        "method": "sampling (outer estimate: tips within radius_m count)",
        "samples": samples,
        "radius_m": r_m,
        "bin_deg": bin_deg,
        "clear_configurations_at_target": hits,
    }
    if as_json:
        print_json(out)
        return
    console.print(
        f"{rb.name} ({locks.describe()}, channel {channel}): sampled D_p = {100 * dp:.2f} % at Q "
        f"({hits} clear configurations within {r_m * 1e3:g} mm, {bin_deg:g}° bins, {samples} samples)"
    )


def _print_service_arc(
    res: Any, name: str, tgt: tuple[float, float, float], out: dict[str, Any]
) -> None:
    rows = _interval_rows(res)
    if not reachable(res):
        rows = [("-", "unreachable", "-", "-")]
    console.print(
        table(
            f"{name} ({res.description}): service arc at Q = ({tgt[0] * 1e3:g}, {tgt[1] * 1e3:g}, {tgt[2] * 1e3:g}) mm",
            ["arc", "from_deg", "to_deg", "width_deg"],
            rows,
        )
    )
    if not reachable(res):
        console.print("Q is unreachable: no posture puts the tip there (D_p = 0)")
    if res.independent_angles < 3:
        import numpy as np

        console.print(
            "directions (deg): "
            + (", ".join(f"{v:.4f}" for v in np.degrees(res.directions_rad)) or "none: unreachable")
        )
    console.print(
        f"D_p = {100 * res.dexterity:.3f} %   method {res.method}, {res.independent_angles} independent angles, "
        f"resolution {out['resolution_deg']:g}°, residual {res.residual_m:.2g} m, {res.seconds:.2f} s"
    )
    console.print(
        "heading: tip z axis from base +z, positive toward -y (sum of joint angles)", style="dim"
    )
    if "plot" in out:
        console.print(f"figure: {out['plot']}")


def _spatial_dexterity(
    rb: Robot,
    tgt: tuple[float, float, float],
    samples: int,
    bin_deg: float,
    as_json: bool,
    plot: Path | None,
) -> None:
    from rtrkit.analysis.service_ball import spatial_dexterity

    with progress_bar(f"service ball {rb.name}", enabled=not as_json) as upd:
        res = spatial_dexterity(rb, tgt, samples=samples, bin_deg=bin_deg, progress=upd)
    ok = res.converged > 0
    out = {**res.summary(), "reachable": ok, "status": "reachable" if ok else "unreachable"}
    if plot is not None:
        from rtrkit.viz.service_ball_plot import plot_service_ball

        out["plot"] = plot_service_ball(res, rb, plot)
    if as_json:
        print_json(out)
        return
    rows = [
        ("status", out["status"]),
        ("D_s", f"{100 * res.dexterity:.3f} %"),
        ("area", f"{res.area_sr:.4g} sr"),
        ("solutions", f"{res.converged} of {res.samples} samples"),
        ("bins hit", f"{res.bins_hit} of {res.bins_total} (about {res.bin_deg:g}°)"),
        ("residual", f"{res.residual_m:.2g} m"),
        ("seconds", f"{res.seconds:.2f}"),
    ]
    q = f"({tgt[0] * 1e3:g}, {tgt[1] * 1e3:g}, {tgt[2] * 1e3:g}) mm"
    console.print(table(f"{rb.name}: service ball at Q = {q}", ["field", "value"], rows))
    if plot is not None:
        console.print(f"figure: {out['plot']}")


@app.command("dexterity-map")
def dexterity_map_cmd(
    robot: RobotArg,
    target: Annotated[
        str, typer.Option("--target", help="target X,Y,Z in the base frame (x = 0)")
    ] = "0,-50mm,0",
    divisions: Annotated[
        int, typer.Option("--divisions", help="number of continuous divisions")
    ] = 3,
    samples: Annotated[
        int, typer.Option("--samples", help="ratio samples, uniform on the simplex")
    ] = 2000,
    seed: Annotated[int, typer.Option("--seed")] = 0,
    resolution: Annotated[
        float, typer.Option("--resolution", help="inner angle grid, degrees")
    ] = 2.0,
    plot: Annotated[
        Path | None, typer.Option("--plot", help="write the simplex colour map (3 divisions)")
    ] = None,
    as_json: JsonOpt = False,
) -> None:
    """D_p over sampled division-length ratios (continuous, constant-curvature divisions)."""
    from rtrkit.analysis.dexterity_maps import dexterity_map
    from rtrkit.viz import analysis_plots as figs

    rb = get_robot(robot)
    planar_only(rb, "dexterity-map")
    if plot is not None and divisions != 3:
        raise CommandError(
            f"--plot draws the simplex map of 3 divisions; --divisions is {divisions}"
        )
    tgt = parse_target_m(target)
    with progress_bar("dexterity map", enabled=not as_json) as upd:
        dm = dexterity_map(
            rb,
            tgt,
            divisions=divisions,
            samples=samples,
            seed=seed,
            resolution_deg=resolution,
            progress=upd,
        )
    out = dm.summary()
    if plot is not None:
        out["plot"] = figs.plot_dexterity_map(dm, str(plot))
    if as_json:
        out["ratios"] = dm.ratios.tolist()
        out["dexterity_values"] = dm.dexterity.tolist()
        print_json(out)
        return
    best, dbest = dm.best
    console.print(
        table(
            f"{rb.name}: D_p over {samples} ratios of {divisions} divisions",
            ["field", "value"],
            [
                ("target (mm)", ", ".join(f"{v * 1e3:g}" for v in tgt)),
                ("max D_p", f"{100 * dbest:.3f} %"),
                ("at ratios", ":".join(f"{v:.3f}" for v in best)),
                ("mean D_p", f"{100 * out['mean_dexterity']:.3f} %"),
                ("ratios that reach the target", f"{100 * out['reachable_fraction']:.1f} %"),
                ("seconds", f"{dm.seconds:.2f}"),
            ],
        )
    )
    if plot is not None:
        console.print(f"figure: {out['plot']}")


@reproduce_app.command("dexterity")
def reproduce_dexterity(
    out: Annotated[Path, typer.Option("--out", help="output folder for the figures")] = Path(
        "rtr-reproduce"
    ),
    target: Annotated[
        str,
        typer.Option(
            "--target",
            help="the target (default: the paper's 'target 3' as reconstructed, see docs/workspace.md)",
        ),
    ] = "0,-50mm,0",
    max_divisions: Annotated[
        int, typer.Option("--max-divisions", help="table of max D_p for 3..this")
    ] = 6,
    as_json: JsonOpt = False,
) -> None:
    """The paper's dexterity analyses: 3-link TDR vs 3-division RTR, the ratio map, max D_p vs divisions."""
    from rtrkit.viz.analysis_plots import reproduce_dexterity as run

    tgt = parse_target_m(target)
    with progress_bar("reproduce dexterity", enabled=not as_json) as upd:
        data = run(out, tgt, max_divisions=max_divisions, progress=upd)
    if as_json:
        print_json(data)
        return
    console.print(
        table(
            "comparison at three targets: 3-link 2-segment TDR vs 3-division RTR (planar-3)",
            ["target (mm)", "TDR D_p", "TDR directions (deg)", "RTR D_p", "RTR arcs"],
            [
                (
                    ", ".join(f"{v * 1e3:g}" for v in c["target_m"][1:]),
                    fmt_pct(c["tdr"]["dexterity"]),
                    ", ".join(f"{v:.1f}" for v in c["tdr"]["directions_deg"]) or "-",
                    fmt_pct(c["rtr"]["dexterity"]),
                    len(c["rtr"]["intervals_deg"]),
                )
                for c in data["comparison"]
            ],
        )
    )
    console.print(
        table(
            f"maximum D_p over division ratios at Q = {data['target_m']} m (planar-6, continuous divisions)",
            ["divisions", "max D_p", "paper", "best ratios", "seconds"],
            [
                (
                    r["divisions"],
                    fmt_pct(r["max_dexterity"]),
                    r.get("paper", "-"),
                    ":".join(f"{v:.3f}" for v in r["best_ratios"]),
                    f"{r['seconds']:.1f}",
                )
                for r in data["max_table"]
            ],
        )
    )
    for k in ("comparison_plot", "map_plot", "examples_plot"):
        console.print(f"figure: {data[k]}")
