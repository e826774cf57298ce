"""``rtr coupling``: inter-segmental coupling of a TDR with its own tendons, against the RTR."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Annotated, Any

import typer

from rtrkit.cli._app import app
from rtrkit.cli._common import (
    JsonOpt,
    RobotArg,
    _items,
    check_plausible,
    console,
    get_robot,
    print_json,
    table,
)
from rtrkit.model.errors import CommandError

_KINDS = {"tdr": "TDR", "rtr": "RTR rigid locks", "rtr_k_lock": "RTR k_lock"}


def _base_tensions(specs: list[str]) -> dict[str, float]:
    out: dict[str, float] = {}
    for item in _items(specs):
        name, sep, value = item.partition("=")
        try:
            v = float(value)
        except ValueError:
            v = math.nan
        if not sep or not math.isfinite(v) or v < 0:
            raise CommandError(
                f"--base-tension: {item!r}; give tendon=newtons with a tension >= 0, e.g. s1.t1=0.2"
            )
        out[name.strip()] = v
    return out


@app.command("coupling")
def coupling_command(
    robot: RobotArg,
    tendon: Annotated[
        str | None,
        typer.Option("--tendon", help="distal tendon to sweep, e.g. s2.t1 (default: s<last>.t1)"),
    ] = None,
    max_tension: Annotated[
        float, typer.Option("--max-tension", help="largest distal tension of the sweep, N")
    ] = 1.0,
    steps: Annotated[int, typer.Option("--steps", help="tensions in the sweep (2..1000)")] = 21,
    mu: Annotated[
        float | None, typer.Option("--mu", help="friction coefficient (default: the robot's)")
    ] = None,
    base_tension: Annotated[
        list[str] | None,
        typer.Option(
            "--base-tension",
            help="tension before the distal actuation, e.g. s1.t1=0.2 (N); repeatable",
        ),
    ] = None,
    k_lock: Annotated[
        float | None,
        typer.Option(
            "--k-lock",
            help="lock stiffness of the compliant-lock RTR, N·m/rad (default: the robot "
            "file's, else 1.0)",
        ),
    ] = None,
    figure: Annotated[
        Path | None,
        typer.Option("--figure", help="PNG: proximal bend against distal tension, TDR vs RTR"),
    ] = None,
    as_json: JsonOpt = False,
) -> None:
    """Coupling of a TDR with a tendon set per segment (tendon_sets) against the RTR with
    the same joints: proximal motion per N of distal tension, a tension sweep, and the
    proximal tensions that hold the proximal segments (docs/coupling.md)."""
    from rtrkit.analysis.coupling import coupling_report, distal_tendon
    from rtrkit.model.routing import Routing

    rb = get_robot(robot)
    distal_tendon(rb, None)  # no tendon_sets: refused before the options are read
    if tendon is not None:
        try:
            distal_tendon(rb, tendon)
        except CommandError as exc:
            raise CommandError(f"--tendon: {exc}") from None
    if not 0.0 < max_tension <= 100.0:
        raise CommandError(f"--max-tension: {max_tension} N; valid range is (0, 100] N")
    if not 2 <= steps <= 1000:
        raise CommandError(f"--steps: {steps}; valid range is 2..1000")
    base = _base_tensions(base_tension or [])
    names = Routing.from_robot(rb).names
    for name in base:
        if name.lower() not in names:
            raise CommandError(
                f"--base-tension: tendon {name!r} is unknown; valid tendons: {', '.join(names)}"
            )
    if figure is not None:
        from rtrkit.viz.plotting import figure_path

        figure_path(figure)  # a bad figure name fails before the sweep
    if k_lock is not None and not (0.0 < k_lock < math.inf):
        raise CommandError(f"--k-lock: {k_lock} N·m/rad; it must be > 0")
    if k_lock is not None:
        check_plausible("--k-lock", k_lock, "k_lock_nm_per_rad", rb)
    rep = coupling_report(
        rb,
        tendon,
        max_tension_n=max_tension,
        steps=steps,
        mu=mu,
        k_lock=k_lock,
        base_tension_n=base,
    )
    out: dict[str, Any] = rep.to_dict()
    if figure is not None:
        from rtrkit.viz.coupling_plots import plot_coupling

        out["figure"] = str(plot_coupling(rep, figure))
    if as_json:
        print_json(out)
        return
    t_max = float(rep.sweep["tdr"].tension_n[-1])
    rows = []
    for kind, label in _KINDS.items():
        prox = rep.proximal_bend_deg[kind]
        rows.append(
            [
                label,
                rep.per_newton_deg[kind],
                float(prox[-1] - prox[0]),
                float(rep.distal_bend_deg[kind][-1]),
                "yes" if all(rep.sweep[kind].stable) else "no",
            ]
        )
    console.print(
        table(
            f"{rep.robot}: {rep.tendon} swept 0..{t_max:g} N (μ = {rep.mu:g}); proximal "
            f"joints {rep.held_joints[0]}..{rep.held_joints[-1]}; RTR k_lock "
            f"{rep.k_lock_nm_per_rad:g} N·m/rad",
            [
                "robot",
                "prox °/N",
                f"prox Δ° at {t_max:g} N",
                f"actuated ° at {t_max:g} N",
                "stable",
            ],
            rows,
        )
    )
    dec = rep.decoupling
    console.print(
        table(
            f"decoupling tensions at {t_max:g} N",
            ["tendon", "added tension (N)"],
            [[k, v] for k, v in dec.added_tension_n.items()],
        )
    )
    console.print(
        f"decoupling: residual {dec.residual_nm:.3g} N·m "
        f"({'exact' if dec.exact else 'least squares'}); forward re-solve holds the proximal "
        f"joints within {dec.hold_error_deg:.3g}°"
    )
    if figure is not None:
        console.print(f"figure: {out['figure']}")
