"""Calibration commands: ``rtr measure-synth`` (synthetic measurements) and ``rtr calibrate``."""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

import typer

from rtrkit.cli._app import app
from rtrkit.cli._common import JsonOpt, RobotArg, console, get_robot, print_json, table
from rtrkit.model.errors import CommandError

if TYPE_CHECKING:
    from rtrkit.analysis.calibration import CalibrationResult, Measurements


@app.command("measure-synth")
def measure_synth_command(
    robot: RobotArg,
    out: Annotated[Path, typer.Option("--out", help="folder to write (created)")],
    experiments: Annotated[
        str,
        typer.Option(
            "--experiments",
            help="'paper' (the six conditions of the paper's Table III) or a YAML file of "
            "conditions (experiments: [...], optional markers:)",
        ),
    ] = "paper",
    mu: Annotated[
        float | None, typer.Option("--mu", help="true friction (default: the robot's)")
    ] = None,
    k_free: Annotated[
        float | None,
        typer.Option("--k-free", help="true free-joint stiffness, N·m/rad (default: the robot's)"),
    ] = None,
    noise_mm: Annotated[
        float, typer.Option("--noise-mm", help="tracker noise, 3-D RMS per marker and frame, mm")
    ] = 0.25,
    frames: Annotated[
        int | None, typer.Option("--frames", help="tracked frames per experiment [default: 50]")
    ] = None,
    seed: Annotated[int, typer.Option("--seed", help="random seed (tracker pose, noise)")] = 1,
    snaps: Annotated[
        bool,
        typer.Option(
            "--snaps",
            help="write snaps instead (time series of unlocks, simulated in MuJoCo at the "
            "true dynamics) for rtr calibrate --fit damping,link_mass",
        ),
    ] = False,
    link_mass: Annotated[
        float | None,
        typer.Option("--link-mass", help="--snaps: true link mass, kg (default: the robot's)"),
    ] = None,
    damping: Annotated[
        float | None,
        typer.Option(
            "--damping", help="--snaps: true joint damping, N·m·s/rad (default: the robot's)"
        ),
    ] = None,
    rate_hz: Annotated[
        float | None,
        typer.Option("--rate-hz", help="--snaps: the tracker's frame rate, Hz [default: 250]"),
    ] = None,
    as_json: JsonOpt = False,
) -> None:
    """Simulate tracked measurements through the statics, or snaps in MuJoCo (--snaps): a measurement folder + truth.json."""
    from rtrkit.analysis.calibration.synth import load_conditions, synthesize

    rb = get_robot(robot)
    if snaps:
        for name, given in (
            ("--experiments", experiments != "paper"),
            ("--mu", mu is not None),
            ("--k-free", k_free is not None),
            ("--frames", frames is not None),
        ):
            if given:
                raise CommandError(
                    f"{name} sets the statics' experiments; --snaps writes the snap protocol "
                    "(its frames follow from --rate-hz)"
                )
        _measure_snaps(robot, rb, out, link_mass, damping, noise_mm, rate_hz, seed, as_json)
        return
    for name, given in (
        ("--link-mass", link_mass is not None),
        ("--damping", damping is not None),
        ("--rate-hz", rate_hz is not None),
    ):
        if given:
            raise CommandError(f"{name} sets the snaps; give --snaps with it")
    frames = 50 if frames is None else frames
    if experiments == "paper":
        conds, markers = None, None
    else:
        conds, markers = load_conditions(experiments)
    if out.exists() and not out.is_dir():
        raise CommandError(f"--out {out}: exists and is not a folder")
    ref = robot if not Path(robot).is_file() else None
    truth = synthesize(
        rb,
        out,
        conditions=conds,
        markers=markers,
        mu=mu,
        k_free=k_free,
        noise_mm=noise_mm,
        frames=frames,
        seed=seed,
        robot_ref=ref,
    )
    summary: dict[str, Any] = {"folder": str(out), **truth.to_dict()}
    if as_json:
        print_json(summary)
        return
    rows = [
        (exp_id, " ".join(f"{v:.2f}" for v in theta)) for exp_id, theta in truth.theta_deg.items()
    ]
    console.print(
        table(
            f"{rb.name}: synthetic measurements in {out} (μ = {truth.mu:g}, k_free = "
            f"{truth.k_free:g} N·m/rad, noise {truth.noise_mm:g} mm RMS, {truth.frames} frames, "
            f"seed {truth.seed})",
            ["experiment", "true theta_deg (joints 1..N)"],
            rows,
        )
    )
    console.print(f"wrote {out / 'experiments.yaml'}, {len(rows)} CSV files and truth.json")


def _measure_snaps(
    robot: str,
    rb: Any,
    out: Path,
    link_mass: float | None,
    damping: float | None,
    noise_mm: float,
    rate_hz: float | None,
    seed: int,
    as_json: bool,
) -> None:
    """``rtr measure-synth --snaps``: the snap protocol simulated in MuJoCo."""
    from rtrkit.analysis.calibration.synth import synthesize_snaps
    from rtrkit.sim.snaps import simulate_snap

    if out.exists() and not out.is_dir():
        raise CommandError(f"--out {out}: exists and is not a folder")
    for name, v in (("--link-mass", link_mass), ("--damping", damping)):
        if v is not None and not (v > 0 and math.isfinite(v)):
            raise CommandError(f"{name}: {v}; it must be > 0")
    ref = robot if not Path(robot).is_file() else None
    truth = synthesize_snaps(
        rb,
        out,
        simulate_snap,
        link_mass_kg=link_mass,
        joint_damping=damping,
        noise_mm=noise_mm,
        rate_hz=250.0 if rate_hz is None else rate_hz,
        seed=seed,
        robot_ref=ref,
    )
    summary: dict[str, Any] = {"folder": str(out), **truth.to_dict()}
    if as_json:
        print_json(summary)
        return
    rows = [
        (sid, f"{int(v['joint'])}", f"{v['extreme_deg']:.2f}", f"{v['final_deg']:.2f}")
        for sid, v in truth.snaps.items()
    ]
    console.print(
        table(
            f"{rb.name}: synthetic snaps in {out} (link_mass {truth.link_mass_kg:g} kg, "
            f"joint_damping {truth.joint_damping_nms_per_rad:g} N·m·s/rad, noise "
            f"{truth.noise_mm:g} mm RMS, {truth.rate_hz:g} Hz, seed {truth.seed})",
            ["snap", "joint", "extreme deg", "final deg"],
            rows,
        )
    )
    console.print(f"wrote {out / 'experiments.yaml'}, {len(rows)} CSV files and truth.json")


def _fmt_ci(ci: tuple[float, float] | None) -> str:
    return "-" if ci is None else f"[{ci[0]:.4g}, {ci[1]:.4g}]"


def _ranges(locks: str) -> str:
    """``1,2,3,4,6`` -> ``1-4,6`` (short enough for the table)."""
    if locks == "none":
        return locks
    nums = [int(v) for v in locks.split(",")]
    out, start = [], nums[0]
    for a, b in zip(nums, [*nums[1:], None], strict=True):
        if b != a + 1:
            out.append(str(start) if start == a else f"{start}-{a}")
            start = b if b is not None else a
    return ",".join(out)


def _compact(title: str, columns: list[str], rows: list[tuple[Any, ...]]) -> Any:
    """A borderless table (the calibration tables fit 80 columns this way)."""
    from rich import box
    from rich.table import Table

    t = Table(
        title=title,
        title_justify="left",
        box=box.SIMPLE_HEAD,
        padding=(0, 1),
        collapse_padding=True,
        pad_edge=False,
    )
    for i, c in enumerate(columns):
        t.add_column(c, justify="left" if i == 0 else "right", no_wrap=True)
    for row in rows:
        t.add_row(*[str(v) for v in row])
    return t


@app.command("calibrate")
def calibrate_command(
    folder: Annotated[Path, typer.Argument(help="measurement folder (holds experiments.yaml)")],
    fit: Annotated[
        str,
        typer.Option(
            "--fit",
            help="parameters: mu[,k_free][,tendon_offsets] (the statics, from postures) or "
            "damping[,link_mass] (the dynamics, from snaps)",
        ),
    ] = "mu",
    train: Annotated[
        str | None,
        typer.Option(
            "--train",
            help="experiment ids to fit on, e.g. free-t2-0.98,free-t2-1.96 (default: those "
            "without locks and payload; for the dynamics: every snap); the rest validate",
        ),
    ] = None,
    bootstrap: Annotated[
        int | None,
        typer.Option("--bootstrap", help="bootstrap resamples (0: none) [default: 200]"),
    ] = None,
    bootstrap_over: Annotated[
        str,
        typer.Option(
            "--bootstrap-over",
            help="auto (experiments when >= 4 train, else frames), experiments or frames",
        ),
    ] = "auto",
    seed: Annotated[int | None, typer.Option("--seed", help="bootstrap seed (default 0)")] = None,
    plot: Annotated[
        Path | None,
        typer.Option(
            "--plot",
            help="figure of measured vs predicted postures (default: FOLDER/calibration.png)",
        ),
    ] = None,
    no_plot: Annotated[bool, typer.Option("--no-plot", help="write no figure")] = False,
    write_robot: Annotated[
        Path | None, typer.Option("--write-robot", help="write the calibrated robot file (YAML)")
    ] = None,
    as_json: JsonOpt = False,
) -> None:
    """Fit the statics (μ, k_free, tension offsets) to measured postures (the paper's Table III), or the dynamics (damping, link mass) to snaps."""
    from rtrkit.analysis.calibration import calibrate, estimate, load_measurements, parse_fit
    from rtrkit.analysis.calibration.dynamics_fit import DYNAMICS_FIT_CHOICES
    from rtrkit.viz.plotting import figure_path

    items = [f.strip() for f in fit.split(",") if f.strip()]
    dyn = [f for f in items if f in DYNAMICS_FIT_CHOICES]
    if dyn:
        if len(dyn) != len(items):
            raise CommandError(
                f"--fit {fit}: fit the statics ({', '.join(i for i in items if i not in dyn)}) "
                f"and the dynamics ({', '.join(dyn)}) in separate runs (the dynamics fit uses "
                "the robot file's statics)"
            )
        for name, given in (
            ("--bootstrap", bootstrap is not None),
            ("--bootstrap-over", bootstrap_over != "auto"),
            ("--seed", seed is not None),
        ):
            if given:
                raise CommandError(
                    f"{name} sets the statics fit's bootstrap; the dynamics fit's intervals are "
                    "profile likelihoods"
                )
        if plot is not None and no_plot:
            raise CommandError("--plot FILE and --no-plot: give one (a figure, or none)")
        if write_robot is not None and write_robot.is_dir():
            raise CommandError(f"--write-robot {write_robot}: is a folder; give a file name")
        fig = None if no_plot else figure_path(plot or folder / "dynamics.png")
        _calibrate_dynamics(folder, dyn, train, fig, write_robot, as_json)
        return
    bootstrap = 200 if bootstrap is None else bootstrap
    names = parse_fit(fit)
    if bootstrap_over not in ("auto", "experiments", "frames"):
        raise CommandError(
            f"--bootstrap-over: {bootstrap_over!r}; valid: auto, experiments, frames"
        )
    if bootstrap == 0:
        for name, given in (
            ("--seed", seed is not None),
            ("--bootstrap-over", bootstrap_over != "auto"),
        ):
            if given:
                raise CommandError(f"{name} sets the bootstrap; --bootstrap 0 draws none")
    seed = 0 if seed is None else seed
    if plot is not None and no_plot:
        raise CommandError("--plot FILE and --no-plot: give one (a figure, or none)")
    fig_path = None if no_plot else figure_path(plot or folder / "calibration.png")
    if write_robot is not None and write_robot.is_dir():
        raise CommandError(f"--write-robot {write_robot}: is a folder; give a file name")
    train_ids = None if train is None else [t.strip() for t in train.split(",") if t.strip()]
    meas = load_measurements(folder)
    est = estimate(meas)
    res = calibrate(
        est,
        names,
        train=train_ids,
        bootstrap=bootstrap,
        bootstrap_over=bootstrap_over,  # type: ignore[arg-type]
        seed=seed,
    )
    out = res.to_dict()
    if fig_path is not None:
        from rtrkit.viz.calibration_plots import plot_calibration

        out["plot"] = str(plot_calibration(est, res, fig_path))
    if _write_and_json(res.robot, out, write_robot, as_json):
        return
    _print_calibration(meas, res, out, fig_path, write_robot)


def _write_and_json(
    robot: Any, out: dict[str, Any], write_robot: Path | None, as_json: bool
) -> bool:
    """Save the fitted robot to ``write_robot`` (when given, noted in ``out``) and, with
    ``--json``, print ``out``: True when the JSON was the answer."""
    if write_robot is not None:
        write_robot.parent.mkdir(parents=True, exist_ok=True)
        robot.save(write_robot)
        out["robot_file"] = str(write_robot)
    if as_json:
        print_json(out)
        return True
    return False


def _calibrate_dynamics(
    folder: Path,
    names: list[str],
    train: str | None,
    fig_path: Path | None,
    write_robot: Path | None,
    as_json: bool,
) -> None:
    """``rtr calibrate DIR --fit damping,link_mass``: the dynamics from the snaps."""
    from rtrkit.analysis.calibration import load_measurements
    from rtrkit.analysis.calibration.dynamics_fit import fit_dynamics

    train_ids = None if train is None else [t.strip() for t in train.split(",") if t.strip()]
    meas = load_measurements(folder)
    res = fit_dynamics(meas, names, train=train_ids)
    out = res.to_dict()
    if fig_path is not None:
        from rtrkit.viz.dynamics_plots import plot_dynamics_fit

        out["plot"] = str(plot_dynamics_fit(meas, res, fig_path))
    if _write_and_json(res.robot, out, write_robot, as_json):
        return
    prow = [
        (
            p.name,
            f"{p.value:.4e}",
            f"{p.stderr:.2e}",
            f"[{p.ci95_profile[0]:.4e}, {p.ci95_profile[1]:.4e}]",
            p.unit,
        )
        for p in res.parameters
    ]
    fixed = "".join(f"; {k} = {v:g} (robot file)" for k, v in res.fixed.items())
    console.print(
        _compact(
            f"{meas.robot.name}: dynamics fit on {len(res.snaps)} snaps ({res.n_frames} "
            f"frames, chi2/dof {res.chi2_per_dof:.3g}{fixed})",
            ["param", "value", "stderr", "ci95 (profile likelihood)", "unit"],
            prow,
        )
    )
    srow = [
        (
            s.id,
            s.joint,
            f"{s.rate_hz:g}/{s.needed_rate_hz:.3g}",
            f"{s.natural_hz:.3g}",
            f"{s.damping_ratio:.3g}",
            f"{s.peak_speed_deg_s:.0f}",
            f"{s.overshoot_deg:.2f}",
            f"{s.rms_residual_deg:.3f}",
        )
        for s in res.snaps
    ]
    console.print(
        _compact(
            "snaps at the fit (rate: recorded/needed Hz; swing linearised at rest)",
            ["snap", "joint", "rate Hz", "f_n Hz", "zeta", "peak °/s", "overshoot°", "rms°"],
            srow,
        )
    )
    console.print("(the Jacobian intervals and every snap's fitted unlock instant: --json)")
    if fig_path is not None:
        console.print(f"figure: {out['plot']}")
    if write_robot is not None:
        console.print(f"calibrated robot: {write_robot}")


def _print_calibration(
    meas: Measurements,
    res: CalibrationResult,
    out: dict[str, Any],
    fig_path: Path | None,
    write_robot: Path | None,
) -> None:
    """The console report of ``rtr calibrate``: parameters, per-experiment errors, registration."""
    prow = [
        (
            p.name,
            f"{p.value:.5g}",
            f"{p.stderr:.2g}",
            _fmt_ci(p.ci95_jacobian),
            _fmt_ci(p.ci95_bootstrap),
            p.unit or "-",
        )
        for p in res.parameters
    ]
    console.print(
        _compact(
            f"{meas.robot.name}: fit on {', '.join(res.train)} ({res.n_angles} angles, "
            f"rms {out['rms_residual_deg']:.3g}°)",
            ["param", "value", "stderr", "ci95", f"bootstrap ({res.bootstrap['over']})", "unit"],
            prow,
        )
    )
    erows = [
        (
            e.id,
            _ranges(e.locks),
            f"{e.tension_n[0]:g}",
            f"{e.tension_n[1]:g}",
            f"{e.payload_n:.4g}",
            f"{e.mean_deg:+.3f}±{e.std_deg:.3f}",
            f"{e.max_deg:.3f}",
            e.role,
        )
        for e in res.experiments
    ]
    console.print(
        _compact(
            "joint-angle error, measured − predicted (degrees, over all joints)",
            ["experiment", "locked", "f1 N", "f2 N", "f_ex N", "mean ± std", "max", "role"],
            erows,
        )
    )
    reg = res.registration
    if reg is not None:
        console.print(
            f"registration: {'estimated from' if reg.estimated else 'given; checked on'} "
            f"{reg.n_points} base-marker observations, residual {reg.residual_rms_m * 1e3:.4f} mm "
            f"RMS (max {reg.residual_max_m * 1e3:.4f} mm)"
        )
    if any(e.tension_n[2] or e.tension_n[3] for e in res.experiments):
        console.print("(tensions of t3, t4: --json)")
    if fig_path is not None:
        console.print(f"figure: {out['plot']}")
    if write_robot is not None:
        console.print(f"calibrated robot: {write_robot}")
        if any(p.name.startswith("offset_") for p in res.parameters):
            console.print("(tension offsets are not part of a robot file; they are in --json)")
