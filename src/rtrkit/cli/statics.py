"""Statics commands: ``rtr statics`` (one equilibrium) and ``rtr stiffness`` (lock patterns)."""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Annotated, Any

import numpy as np
import typer

from rtrkit.cli._app import app
from rtrkit.cli._common import (
    JsonOpt,
    RobotArg,
    check_plausible,
    check_tdr_locks,
    console,
    get_robot,
    parse_locks,
    parse_tendon_values,
    print_json,
    stability_text,
    table,
)
from rtrkit.cli.statics_routed import routed_statics
from rtrkit.model import ideal, statics
from rtrkit.model.errors import CommandError, RtrError
from rtrkit.model.loads import Payload
from rtrkit.model.robot import TENDON_NAMES, Robot
from rtrkit.model.routing import Routing
from rtrkit.model.state import RobotState
from rtrkit.model.tendons import displacements, tendon_index
from rtrkit.viz.plotting import figure_path


def parse_vector3(text: str, *, what: str) -> np.ndarray:
    """``0,-0.0196,0`` -> (3,) floats."""
    parts = [p for p in text.replace(" ", "").split(",") if p]
    try:
        values = [float(p) for p in parts]
    except ValueError:
        raise CommandError(
            f"{what}: {text!r} is not three numbers (example: 0,-0.0196,0)"
        ) from None
    if len(values) != 3 or not all(math.isfinite(v) for v in values):
        raise CommandError(
            f"{what}: {text!r} needs three finite numbers x,y,z (example: 0,-0.0196,0)"
        )
    return np.array(values)


def _paying_out(
    specs: list[str], index: Callable[[str], int] = tendon_index, n_tendons: int = 4
) -> np.ndarray:
    sign = np.ones(n_tendons)
    for spec in specs:
        for name in spec.split(","):
            if name.strip():
                try:
                    sign[index(name)] = -1.0
                except RtrError as exc:
                    raise CommandError(f"--paying-out: {exc}") from None
    return sign


def _tdr_ok(rb: Robot, locks: dict[int, float]) -> bool:
    try:
        check_tdr_locks(rb, locks)
    except CommandError:
        return False
    return True


def _motion_sign(
    paying_out: np.ndarray, pulls: dict[int, float], names: Sequence[str] = TENDON_NAMES
) -> np.ndarray:
    """Friction sign per tendon (s_k of docs/model.md#friction): a tendon given a negative ``--pull`` is
    being paid out (-1) whether or not ``--paying-out`` names it; naming a tendon that
    ``--pull`` pulls in is a contradiction. Other tendons: +1 unless ``--paying-out``."""
    sign = paying_out.copy()
    for k, delta in pulls.items():
        if delta < 0:
            sign[k] = -1.0
        elif delta > 0 and paying_out[k] < 0:
            raise CommandError(
                f"--paying-out {names[k]}: --pull {names[k]}={delta * 1e3:g}mm "
                "pulls it in; a negative --pull pays out"
            )
    return sign


def _ideal_posture(
    rb: Robot, start: RobotState, tension: np.ndarray, pulls: dict[int, float]
) -> np.ndarray | None:
    """The ideal model's posture for the same command (None where it has no answer)."""
    try:
        if pulls:
            return ideal.step(
                rb, start, [], displacement_m=pulls, relative=True, relock=False
            ).after.theta_rad
        return ideal.force_control_angles(rb, start, tension)
    except RtrError:
        return None


StaticsLockOpt = Annotated[
    list[str] | None,
    typer.Option(
        "--lock", help="locked joints, e.g. 3=16deg,2,4 (default angle 0°); others are free"
    ),
]
TensionOpt = Annotated[
    list[str] | None,
    typer.Option("--tension", help="motor-side tension, e.g. t1=0.7085 (N); repeatable"),
]
PullOpt = Annotated[
    list[str] | None,
    typer.Option(
        "--pull",
        help="displacement control, e.g. t2=5mm, counted from the start posture (locked joints "
        "at their angles, free at 0°) as in `rtr pose`; the tension is then solved",
    ),
]
PayingOutOpt = Annotated[
    list[str] | None,
    typer.Option("--paying-out", help="tendons being paid out (friction hysteresis), e.g. t2"),
]
MuOpt = Annotated[
    float | None, typer.Option("--mu", help="friction coefficient (default: the robot's)")
]
TipForceOpt = Annotated[
    str | None, typer.Option("--tip-force", help="tip force x,y,z in N, e.g. 0,-0.0196,0")
]
ForceFrameOpt = Annotated[
    str | None,
    typer.Option("--force-frame", help="frame of --tip-force: world (base, default) or tip"),
]
GravityOpt = Annotated[
    str | None, typer.Option("--gravity", help="gravity x,y,z in m/s², e.g. 0,0,-9.81")
]
LinkMassOpt = Annotated[float, typer.Option("--link-mass", help="mass of each link, kg")]
PayloadOpt = Annotated[
    float | None,
    typer.Option(
        "--payload",
        help="mass (kg) hung from the tip by a cable over a fixed pulley (needs --pulley)",
    ),
]
PulleyOpt = Annotated[
    str | None,
    typer.Option("--pulley", help="pulley point x,y,z in m, base frame, e.g. 0,0.12,0.05"),
]
TolOpt = Annotated[float, typer.Option("--tol", help="residual tolerance, N·m")]
StaticsPlotOpt = Annotated[
    Path | None,
    typer.Option("--plot", help="figure: loaded posture over the ideal one, load drawn"),
]


@app.command("statics")
def statics_command(
    robot: RobotArg,
    lock: StaticsLockOpt = None,
    tension: TensionOpt = None,
    pull: PullOpt = None,
    paying_out: PayingOutOpt = None,
    mu: MuOpt = None,
    tip_force: TipForceOpt = None,
    force_frame: ForceFrameOpt = None,
    gravity: GravityOpt = None,
    link_mass: LinkMassOpt = 0.0,
    payload: PayloadOpt = None,
    pulley: PulleyOpt = None,
    tol: TolOpt = 1e-10,
    plot: StaticsPlotOpt = None,
    as_json: JsonOpt = False,
) -> None:
    """Static equilibrium under tendon tensions/displacements, friction and loads (docs/model.md#statics)."""
    rb = get_robot(robot)
    if plot is not None:
        figure_path(plot)  # a bad figure name fails before the solve, not after
    routing = Routing.from_robot(rb) if rb.tendon_sets is not None else None
    if routing is not None and lock:
        raise CommandError(
            f"--lock: {rb.name} is a TDR with its own tendons per segment; it has no "
            "lockable joints (its RTR counterpart: rtr coupling)"
        )
    index = tendon_index if routing is None else routing.index
    names = TENDON_NAMES if routing is None else routing.names
    locks = parse_locks(rb, lock or [])
    check_tdr_locks(rb, locks)
    tensions = parse_tendon_values(tension or [], option="--tension", kind="tension", index=index)
    pulls = parse_tendon_values(pull or [], option="--pull", kind="length", index=index)
    both = set(tensions) & set(pulls)
    if both:
        raise CommandError(
            f"{', '.join(names[k] for k in sorted(both))}: give a tendon either --tension or --pull, not both"
        )
    if routing is not None:
        if payload is not None or pulley is not None:
            raise CommandError(
                f"--payload: the statics of {rb.name}'s own tendons per segment have no "
                "payload over a pulley; give the load as --tip-force"
            )
        force, grav, sign, _ = _loads(
            rb,
            pulls,
            tip_force,
            force_frame,
            gravity,
            link_mass,
            paying_out,
            mu,
            None,
            None,
            index=index,
            names=names,
        )
        routed_statics(
            rb,
            routing,
            tensions=tensions,
            pulls=pulls,
            motion_sign=sign,
            mu=mu,
            tip_force_n=force,
            force_frame=force_frame,
            gravity_m_s2=grav,
            link_mass_kg=link_mass,
            tol=tol,
            plot=plot,
            as_json=as_json,
        )
        return
    start = RobotState.from_locks(rb, locks)
    t = np.zeros(4)
    for k, v in tensions.items():
        t[k] = v
    d_start = displacements(rb, start.theta_rad)
    disp = {k: float(d_start[k] + v) for k, v in pulls.items()}
    force, grav, sign, load = _loads(
        rb, pulls, tip_force, force_frame, gravity, link_mass, paying_out, mu, payload, pulley
    )
    res = statics.solve(
        rb,
        start.locked,
        start.theta_rad,
        tension_n=t,
        displacement_m=disp,
        motion_sign=sign,
        mu=mu,
        tip_force_n=force,
        force_frame=force_frame or "world",
        gravity_m_s2=grav,
        link_mass_kg=link_mass,
        tol=tol,
        payload=load,
    )
    ideal_theta = _ideal_posture(rb, start, t, pulls)
    out: dict[str, Any] = {"robot": rb.name, **res.to_dict()}
    out["ideal_theta_deg"] = (
        None if ideal_theta is None else [float(v) for v in np.degrees(ideal_theta)]
    )
    if plot is not None:
        out["plot"] = str(_plot(rb, res, ideal_theta, plot))
    if as_json:
        print_json(out)
        return
    _print_statics(rb, start, res, ideal_theta, out)


def _loads(
    rb: Robot,
    pulls: dict[int, float],
    tip_force: str | None,
    force_frame: str | None,
    gravity: str | None,
    link_mass: float,
    paying_out: list[str] | None,
    mu: float | None,
    payload: float | None,
    pulley: str | None,
    *,
    index: Callable[[str], int] = tendon_index,
    names: Sequence[str] = TENDON_NAMES,
) -> tuple[np.ndarray | None, np.ndarray | None, np.ndarray, Payload | None]:
    """The checked loads and friction sense: (tip force, gravity, motion sign, payload);
    options that go together are refused alone."""
    force = parse_vector3(tip_force, what="--tip-force") if tip_force is not None else None
    for c, v in zip("xyz", [] if force is None else force, strict=False):
        check_plausible(f"--tip-force {c}", float(v), "force_n", rb)
    grav = parse_vector3(gravity, what="--gravity") if gravity else None
    if link_mass < 0:
        raise CommandError(f"--link-mass: {link_mass} kg; it must be >= 0")
    if link_mass > 0:
        check_plausible("--link-mass", link_mass, "link_mass_kg", rb)
    if link_mass > 0 and grav is None:
        raise CommandError("--link-mass needs --gravity (e.g. --gravity 0,0,-9.81)")
    if grav is not None and link_mass == 0:
        raise CommandError("--gravity acts on the link masses; give --link-mass (kg) too")
    if force_frame is not None and force is None:
        raise CommandError("--force-frame is the frame of --tip-force; give --tip-force too")
    sign = _motion_sign(  # contradictions first
        _paying_out(paying_out or [], index, len(names)), pulls, names
    )
    if paying_out and (rb.mu if mu is None else mu) == 0:
        raise CommandError(
            f"--paying-out: with μ = 0 ({rb.name}'s friction; see --mu) paying out and "
            "pulling in give the same equilibrium"
        )
    if (payload is None) != (pulley is None):
        raise CommandError(
            "--payload and --pulley go together (e.g. --payload 0.002 --pulley 0,0.12,0.05)"
        )
    load = None
    if payload is not None and pulley is not None:
        if not math.isfinite(payload) or payload <= 0:
            raise CommandError(f"--payload: {payload} kg; it must be > 0")
        check_plausible("--payload", payload, "payload_kg", rb)
        pulley_m = parse_vector3(pulley, what="--pulley")
        for c, v in zip("xyz", pulley_m, strict=True):
            check_plausible(f"--pulley {c}", float(v), "position_m", rb)
        load = Payload(payload, tuple(pulley_m))  # type: ignore[arg-type]
    return force, grav, sign, load


def _print_statics(
    rb: Robot, start: RobotState, res: Any, ideal_theta: Any, out: dict[str, Any]
) -> None:
    """The text output of ``rtr statics``: joints, tendons, tip and stability."""
    stops = set(res.at_stop)
    rows = [
        (
            j + 1,
            rb.axis_names[j],
            "locked" if start.locked[j] else "free",
            float(res.theta_deg[j]),
            "-" if ideal_theta is None else float(np.degrees(ideal_theta[j])),
            "at stop" if (j + 1) in stops else "",
        )
        for j in range(rb.n_joints)
    ]
    console.print(
        table(
            f"{rb.name}: statics (μ = {res.mu:g}, {_load_text(res)})",
            ["joint", "axis", "state", "theta_deg", "ideal_deg", "stop"],
            rows,
        )
    )
    trows = []
    for k, name in enumerate(TENDON_NAMES):
        mode = "displacement" if name in res.controlled else "force"
        if name in res.slack:
            mode += ", slack"
        trows.append(
            (
                name,
                mode,
                "paying out" if res.motion_sign[k] < 0 else "pulling in",
                float(res.tension_n[k]),
                float(res.segment_tension_n[k, -1]),
                float(res.displacement_m[k] * 1e3),
            )
        )
    console.print(
        table(
            "tendons",
            # short headers: the table fits 80 columns (JSON keeps the full names)
            ["tendon", "control", "motion", "tension_n", "distal_n", "disp_mm"],
            trows,
        )
    )
    tp = res.tip_position_m * 1e3
    stability = stability_text(
        res.stiffness_eigenvalues,
        res.stable,
        "stable (no joint free to move: all locked or at their stops)",
    )
    console.print(
        f"tip position: ({tp[0]:.4f}, {tp[1]:.4f}, {tp[2]:.4f}) mm   residual {res.residual_nm:.2e} N·m "
        f"after {res.iterations} iterations   {stability}"
    )
    if "plot" in out:
        console.print(f"figure: {out['plot']}")


def _load_text(res: statics.StaticsResult) -> str:
    """The tip load in a title: its frame only when there is one."""
    if res.payload is not None:
        return "payload cable towards the pulley"
    if not np.any(np.asarray(res.tip_force_n) != 0):
        return "no tip force"
    return f"tip force {res.force_frame}-fixed"


def _plot(
    rb: Robot, res: statics.StaticsResult, ideal_theta: np.ndarray | None, path: Path
) -> Path:
    from rtrkit.model.kinematics import link_frames
    from rtrkit.viz.plotting import (
        _legend_handles,
        draw_posture,
        new_posture_figure,
        place_legend,
        projections,
        save,
    )

    title = f"{rb.name}: statics (μ = {res.mu:g}, {_load_text(res)})"
    fig, axs = new_posture_figure(rb, title=title)
    frames = link_frames(rb, res.theta_rad)
    force = res.tip_force_n if res.force_frame == "world" else frames[-1, :3, :3] @ res.tip_force_n
    force = force + res.payload_force_n  # the pulley cable's pull at the equilibrium
    fmag = float(np.linalg.norm(force))
    reach = rb.total_length_m * 1e3
    for ax, (h, v, _) in zip(axs, projections(rb), strict=True):
        if ideal_theta is not None:
            draw_posture(
                ax,
                rb,
                ideal_theta,
                res.locked,
                plane=(h, v),
                color="#999999",
                alpha=0.6,
                show_joints=False,
                linestyle="--",
            )
        draw_posture(ax, rb, res.theta_rad, res.locked, plane=(h, v), color="#1b7837")
        if fmag > 0 and math.hypot(force[h], force[v]) > 1e-3 * fmag:
            tip = res.tip_position_m * 1e3
            scale = 0.25 * reach / fmag
            ax.annotate(
                "",
                xy=(tip[h] + force[h] * scale, tip[v] + force[v] * scale),
                xytext=(tip[h], tip[v]),
                arrowprops={"arrowstyle": "-|>", "color": "#c51b7d", "lw": 2},
            )
        gn = float(np.linalg.norm(res.gravity_m_s2))
        if gn > 0 and math.hypot(res.gravity_m_s2[h], res.gravity_m_s2[v]) > 1e-3 * gn:
            g = res.gravity_m_s2 / gn
            x0, y0 = 0.75 * reach, 0.85 * reach
            ax.annotate(
                "g",
                xy=(x0 + g[h] * 0.15 * reach, y0 + g[v] * 0.15 * reach),
                xytext=(x0, y0),
                arrowprops={"arrowstyle": "-|>", "color": "#542788"},
                color="#542788",
            )
    from matplotlib.lines import Line2D

    handles = _legend_handles()
    handles.append(Line2D([], [], color="#1b7837", lw=2.5, label="loaded (statics)"))
    if ideal_theta is not None:
        handles.append(
            Line2D([], [], color="#999999", linestyle="--", label="ideal (μ = 0, no load)")
        )
    if fmag > 0:
        handles.append(
            Line2D(
                [],
                [],
                color="#c51b7d",
                lw=2,
                label=f"tip force {fmag:.4g} N ({res.force_frame}-fixed; arrow)"
                if res.payload is None
                else f"tip force {fmag:.4g} N (payload cable towards the pulley; arrow)",
            )
        )
    place_legend(axs[0], handles)
    return save(fig, path)


@app.command("stiffness")
def stiffness_command(
    robot: RobotArg,
    pattern: Annotated[
        list[str] | None,
        typer.Option(
            "--pattern",
            help="a lock pattern to compare, e.g. 'none' or 2,4,6 or 3=16deg,5 (repeatable; "
            "default: a representative set)",
        ),
    ] = None,
    tension: Annotated[
        list[str] | None, typer.Option("--tension", help="motor-side tensions, e.g. t1=0.3 (N)")
    ] = None,
    tip_force: Annotated[
        str | None, typer.Option("--tip-force", help="world-fixed tip force x,y,z in N")
    ] = None,
    mu: Annotated[
        float | None, typer.Option("--mu", help="friction coefficient (default: the robot's)")
    ] = None,
    plot: Annotated[
        Path | None, typer.Option("--plot", help="bar chart of the tip stiffness per pattern")
    ] = None,
    as_json: JsonOpt = False,
) -> None:
    """Tip stiffness of lock patterns side by side (compliance at each equilibrium)."""
    from rich.progress import track

    from rtrkit.model.stiffness import default_patterns, lock_pattern_stiffness
    from rtrkit.viz.analysis_plots import plot_stiffness

    rb = get_robot(robot)
    if plot is not None:
        figure_path(plot)  # a bad figure name fails before the solves, not after
    if pattern:
        patterns: dict[str, dict[int, float]] = {}
        for spec in pattern:
            patterns[spec] = (
                {} if spec.strip().lower() in ("none", "free", "") else parse_locks(rb, [spec])
            )
            check_tdr_locks(rb, patterns[spec], option=f"--pattern {spec}")
    else:
        patterns = default_patterns(rb)
        if rb.is_tdr:  # keep the patterns a TDR can take (whole segments locked)
            patterns = {k: v for k, v in patterns.items() if _tdr_ok(rb, v)}
    t = np.zeros(4)
    for k, v in parse_tendon_values(tension or [], option="--tension", kind="tension").items():
        t[k] = v
    force = parse_vector3(tip_force, what="--tip-force") if tip_force is not None else None
    rows = []
    for name in track(
        list(patterns), description="solving lock patterns", disable=as_json, console=console
    ):
        rows += lock_pattern_stiffness(
            rb, {name: patterns[name]}, tension_n=t, tip_force_n=force, mu=mu
        )
    out: dict[str, Any] = {
        "robot": rb.name,
        "tension_n": {k: float(v) for k, v in zip(TENDON_NAMES, t, strict=True)},
        "patterns": [
            {
                "name": r.name,
                "locked_joints": sorted(r.locks_deg),
                "lock_deg": {str(j): a for j, a in sorted(r.locks_deg.items())},
                "axes": list(r.labels),
                "directional_stiffness": [
                    None if not np.isfinite(v) else float(v) for v in r.directional_stiffness
                ],
                "compliance": r.compliance,
                "theta_deg": [float(v) for v in r.result.theta_deg],
                "tip_position_m": [float(v) for v in r.result.tip_position_m],
                "stable": r.result.stable,
                "at_stop": list(r.result.at_stop),
            }
            for r in rows
        ],
    }
    if plot is not None:
        out["plot"] = plot_stiffness(rb, rows, str(plot))
    if as_json:
        print_json(out)
        return
    labels = rows[0].labels
    trans = [i for i, lab in enumerate(labels) if not lab.startswith("rot")]
    cols = ["pattern", "locked", "free"] + [f"k_{labels[i]} N/m" for i in trans] + ["stable"]
    body = []
    for r in rows:
        body.append(
            [r.name, ",".join(str(j) for j in sorted(r.locks_deg)) or "-", r.n_free]
            + [
                "rigid"
                if not np.isfinite(r.directional_stiffness[i])
                else float(r.directional_stiffness[i])
                for i in trans
            ]
            + [r.result.stable]
        )
    console.print(
        table(f"{rb.name}: tip stiffness 1/C_ii by lock pattern (rotations: --json)", cols, body)
    )
    if plot is not None:
        console.print(f"figure: {out['plot']}")
