"""Every option of every command does something or is refused (issue 11).

The walk takes the command tree from typer (click knows every command and option), and
for each option runs the commands of :data:`TABLE` in-process on a planar and a spatial
robot: once as the *base* call and once with the option. An option passes when

* ``changes``: the run succeeds and its output differs from the base run's (the --json
  output, without the timing keys and the keys that only echo an input; for commands
  without --json, the text output and the files they write);
* ``file``: the run succeeds and writes the named file (figures, exported models);
* ``refused``: the run exits with status 2 and one line on stderr that names the option
  (or ``names``, where the error names the value: an unknown robot);
* ``runs``: options that change how, not what (e.g. ``--serial``): the run succeeds;
* ``stops``: the run makes a safe stop (exit 1) and says so in its --json output;
* ``nofile``: the run succeeds and does not write the named file, which the base run writes.

Placeholders in the words: ``{tmp}`` the call's own folder; ``{plan}`` a copy of the
narrow-gap plan there, ``{meas}`` of a synthetic measurement folder, ``{conds}`` a file of two
measurement conditions; ``{pty}`` a simulated planar-7 pack (speed 50) on its own pty, started
for the case and stopped after it. Commands that serve until stopped (``view``, ``pack
serve``) walk their refusals here and their valid values in tests below that start a process
and stop it by its pid.

Every option of every command must appear in the table (a new command or option fails the
walk until its sample value and expectation are written here). Sample values are small:
the whole walk is meant to take well under a minute on two shared cores.
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pytest
import typer

from rtrkit.cli import app, run
from rtrkit.export.sim import offscreen_gl_problem

PLANAR, SPATIAL = "planar-7", "spatial-7"


@dataclass(frozen=True)
class Case:
    """One check of one option: ``value`` are the words after the option (``()`` for a
    flag; ``{tmp}`` is the case's temporary folder); ``context`` is added to both the base
    call and the call with the option; ``drop`` removes options (and their values) from
    the base call first; ``expect`` as in the module docstring; ``file`` for ``file``;
    ``base_value``: the base call gives the option this value instead of leaving it out
    (for options that cannot be left out, or only in pairs)."""

    value: tuple[str, ...]
    expect: str = "changes"
    context: tuple[str, ...] = ()
    drop: tuple[str, ...] = ()
    file: str = ""
    base_value: tuple[str, ...] | None = None  # the option in the base call too, so valued
    names: str = ""  # for "refused": what the error must name instead of the option


@dataclass(frozen=True)
class Command:
    """``base`` per robot kind (``None``: the command does not take that kind, or takes
    no robot: then the "planar" entry is the only call); ``ignore`` JSON keys that echo
    inputs; ``options`` per option name, per robot kind, the cases."""

    base: dict[str, list[str] | None]
    options: dict[str, dict[str, list[Case]]] = field(default_factory=dict)
    ignore: frozenset[str] = frozenset()
    skip: str = ""  # the reason a command is not walked (it must still list its options)


def both(*cases: Case) -> dict[str, list[Case]]:
    return {"planar": list(cases), "spatial": list(cases)}


def per(planar: list[Case], spatial: list[Case]) -> dict[str, list[Case]]:
    return {"planar": planar, "spatial": spatial}


PLOT = Case(("{tmp}/fig.png",), "file", file="fig.png")
#: the planar dexterity base call's division options, dropped for --lock / --channel cases
LOCAL = ("--divisions", "--resolution")
LOCKED_CHANNEL = ("--lock", "1..4=20", "--channel", "confined-channel", "--samples", "3000")
SERIAL = ("--serial",)

#: two measurement conditions (``{conds}``) for ``rtr measure-synth --experiments``
CONDITIONS = (
    "experiments:\n- id: free-t2-0.5\n  tension_n: {t2: 0.5}\n"
    "- id: free-t1-0.5\n  tension_n: {t1: 0.5}\n"
)

#: The walk. Per command: the base call, and per option the sample values and what
#: must happen. Comments say why a value was chosen where it is not obvious.
TABLE: dict[str, Command] = {
    "info": Command(
        base={"planar": ["info", PLANAR, "--json"], "spatial": ["info", SPATIAL, "--json"]},
        # --yaml and --json are two formats: together one of them would be ignored
        options={"--yaml": both(Case((), "refused"))},
    ),
    "pose": Command(
        base={"planar": ["pose", PLANAR, "--json"], "spatial": ["pose", SPATIAL, "--json"]},
        options={
            "--lock": both(Case(("3=10deg",))),
            "--pull": both(Case(("t2=2mm",))),
            "--angle": both(Case(("x=10deg",))),
            "--plot": both(PLOT),
        },
    ),
    "statics": Command(
        base={
            "planar": ["statics", PLANAR, "--tension", "t1=0.3", "--json"],
            "spatial": ["statics", SPATIAL, "--tension", "t1=0.3", "--json"],
        },
        # inputs echoed in the JSON: a change there alone is no change of the result
        ignore=frozenset(
            {"tol", "force_frame", "tip_force_n", "gravity_m_s2", "link_mass_kg", "mu"}
            | {"motion_sign"}
        ),
        options={
            "--lock": both(Case(("3=10deg",))),
            "--tension": both(Case(("t2=0.1",))),
            "--pull": both(Case(("t2=1mm",))),
            # the presets have μ = 0: paying out changes nothing without friction
            "--paying-out": both(Case(("t1",), "refused"), Case(("t1",), context=("--mu", "0.1"))),
            "--mu": both(Case(("0.1",))),
            "--tip-force": both(Case(("0,-0.01,0",))),
            # the frame of a tip force: nothing without --tip-force
            "--force-frame": both(
                Case(("tip",), "refused"),
                Case(("tip",), context=("--tip-force", "0,-0.01,0.005")),
            ),
            # gravity acts on link masses: nothing without --link-mass (and vice versa)
            "--gravity": both(
                Case(("0,-9.81,0",), "refused"),
                Case(("0,-9.81,0",), context=("--link-mass", "0.002"), base_value=("0,9.81,0",)),
            ),
            "--link-mass": both(
                Case(("0.002",), "refused"),
                Case(("0.004",), context=("--gravity", "0,-9.81,0"), base_value=("0.002",)),
            ),
            # a payload hangs over a pulley: the two options go together
            "--payload": both(
                Case(("0.002",), "refused"),
                Case(("0.004",), context=("--pulley", "0,0.12,0.05"), base_value=("0.002",)),
            ),
            "--pulley": both(
                Case(("0,0.12,0.05",), "refused"),
                Case(("0,0.10,0.05",), context=("--payload", "0.002"), base_value=("0,0.12,0.05",)),
            ),
            "--tol": both(Case(("1e-4",))),
            "--plot": both(PLOT),
        },
    ),
    "stiffness": Command(
        base={
            "planar": ["stiffness", PLANAR, "--pattern", "none", "--tension", "t1=0.2", "--json"],
            "spatial": ["stiffness", SPATIAL, "--pattern", "none", "--tension", "t1=0.2", "--json"],
        },
        options={
            "--pattern": both(Case(("2,4,6",))),
            "--tension": both(Case(("t2=0.1",))),
            "--tip-force": both(Case(("0,-0.01,0",))),
            "--mu": both(Case(("0.1",))),
            "--plot": both(PLOT),
        },
    ),
    "dexterity": Command(
        base={
            # three divisions of the 7 joints: D_p in about a second
            "planar": [
                "dexterity",
                PLANAR,
                "--target",
                "0,-20mm,40mm",
                "--divisions",
                "2,2,3",
                "--resolution",
                "2",
                "--json",
            ],
            "spatial": [
                "dexterity",
                SPATIAL,
                "--target",
                "20mm,20mm,50mm",
                "--samples",
                "3000",
                "--json",
            ],
        },
        options={
            "--target": per(
                [Case(("0,-25mm,40mm",), base_value=("0,-20mm,40mm",))],
                [Case(("15mm,20mm,50mm",), base_value=("20mm,20mm,50mm",))],
            ),
            # (the base call keeps three divisions: seven one-joint divisions take minutes)
            "--divisions": per(
                [
                    Case(("3,2,2",), base_value=("2,2,3",)),
                    Case(("3,2,2",), "refused", context=LOCKED_CHANNEL, drop=LOCAL),
                    Case(
                        ("3,2,2",), "refused", context=("--channel", "confined-channel"), drop=LOCAL
                    ),
                ],
                [Case(("2,2,3",), "refused")],
            ),
            "--ratios": per(
                [Case(("0.3,0.4,0.3",), drop=("--divisions",), base_value=("0.33,0.47,0.2",))],
                [Case(("0.3,0.4,0.3",), "refused")],
            ),
            # auto picks the method the divisions allow (contour for divisions of several
            # joints); analytic, the closed form, needs three one-joint divisions
            # with --lock the local D_p has its own method (and --channel samples)
            "--method": per(
                [
                    Case(("analytic",), "refused"),
                    Case(("contour",), "refused", context=("--lock", "1..4=20"), drop=LOCAL),
                ],
                [Case(("contour",), "refused")],
            ),
            "--resolution": per(
                [
                    Case(("4",), base_value=("2",)),
                    Case(("4",), context=("--lock", "1..4=20"), drop=LOCAL),
                    Case(("4",), "refused", context=LOCKED_CHANNEL, drop=LOCAL),
                ],
                [Case(("4",), "refused")],
            ),
            # the outer grid exists for more than three divisions only
            "--outer-resolution": per(
                [
                    Case(("12",), "refused"),
                    Case(
                        ("12",),
                        context=("--divisions", "2,2,2,1", "--resolution", "6"),
                        drop=("--divisions", "--resolution"),
                    ),
                    # five free joints after the locked ones: an outer grid
                    Case(("12",), context=("--lock", "1..2=20", "--resolution", "6"), drop=LOCAL),
                    Case(("12",), "refused", context=("--lock", "1..4=20"), drop=LOCAL),
                ],
                [Case(("12",), "refused")],
            ),
            "--plot": per(
                [
                    PLOT,
                    Case(("{tmp}/fig.png",), "refused", context=("--lock", "1..4=20"), drop=LOCAL),
                ],
                [PLOT],
            ),
            "--samples": per([Case(("3000",), "refused")], [Case(("4000",))]),
            "--bin": per([Case(("5",), "refused")], [Case(("5",))]),
            # the local service arc of the joints after the locked ones (planar): it replaces
            # the divisions, which are refused with it; compared at two lock angles
            "--lock": per(
                [
                    Case(("1..4=20",), "refused"),
                    Case(("1..4=20",), drop=("--divisions",), base_value=("1..4=10",)),
                ],
                [Case(("1..4=20",), "refused")],
            ),
            # (the value carries a small --samples along: the channel's D_p is sampled)
            "--channel": per(
                [
                    Case(
                        ("confined-channel", "--samples", "3000"),
                        context=("--lock", "1..4=20"),
                        drop=LOCAL,
                    )
                ],
                [Case(("confined-channel",), "refused")],
            ),
            # the TDR's service arc beside the RTR's (planar: one table, one figure)
            "--compare": per(
                [
                    Case(("tdr:3,4",)),
                    Case(("tdr:3,4",), "refused", context=("--lock", "1..4=20"), drop=LOCAL),
                ],
                [Case(("tdr:4,3",), "refused")],
            ),
            "--radius": per(
                [
                    Case(("2mm",), "refused"),
                    Case(
                        ("2mm",),
                        context=(
                            "--lock",
                            "1..4=20",
                            "--channel",
                            "confined-channel",
                            "--samples",
                            "3000",
                        ),
                        drop=LOCAL,
                    ),
                ],
                [Case(("2mm",), "refused")],
            ),
        },
    ),
    "dexterity-map": Command(
        base={
            "planar": [
                "dexterity-map",
                "planar-6",
                "--samples",
                "20",
                "--resolution",
                "4",
                "--json",
            ],
            "spatial": None,  # planar D_p: a spatial robot is refused (test below)
        },
        options={
            "--target": per([Case(("0,-45mm,0",))], []),
            "--divisions": per([Case(("4",))], []),
            "--samples": per([Case(("25",))], []),
            "--seed": per([Case(("1",))], []),
            "--resolution": per([Case(("5",))], []),
            # the simplex map is a figure of three divisions
            "--plot": per(
                [PLOT, Case(("{tmp}/fig.png",), "refused", context=("--divisions", "4"))],
                [],
            ),
        },
    ),
    "workspace": Command(
        base={
            "planar": ["workspace", PLANAR, "--step", "1mm", "--json"],
            "spatial": ["workspace", SPATIAL, "--step", "8mm", "--json"],
        },
        options={
            "--compare": both(Case(("tdr:3,4",))),
            "--step": per(
                [Case(("1.5mm",), base_value=("1mm",))], [Case(("10mm",), base_value=("8mm",))]
            ),
            "--converge": per([Case(("0.2",))], [Case(("0.5",))]),
            # (the value carries a small --samples along: --samples alone is refused)
            "--method": both(Case(("sampling", "--samples", "20000"))),
            # sampling options: nothing unless --method sampling
            "--samples": both(
                Case(("20000",), "refused"),
                Case(("30000",), context=("--method", "sampling", "--samples", "20000")),
            ),
            "--seed": both(
                Case(("1",), "refused"),
                Case(("1",), context=("--method", "sampling", "--samples", "20000")),
            ),
            "--plot": both(PLOT),
            "--lock": both(Case(("1..4=20",))),
            # the channel scenario is planar; with joints 1..4 held the box search takes ~10 s
            # at 1 mm (the whole 7-joint robot takes minutes)
            "--channel": per(
                [Case(("confined-channel",), context=("--lock", "1..4=20"))],
                [Case(("confined-channel",), "refused")],
            ),
        },
    ),
    "atlas": Command(
        base={
            "planar": [
                "atlas",
                "planar-6",
                "--serial",
                "--y",
                "0mm",
                "--z",
                "40mm",
                "--divisions",
                "3",
                "--json",
            ],
            "spatial": None,  # planar D_p: a spatial robot is refused (test below)
        },
        options={
            "--y": per([Case(("-5mm",))], []),
            "--z": per([Case(("45mm",))], []),
            "--divisions": per([Case(("4",))], []),
            "--mode": per([Case(("joints",))], []),
            # how, not what: a Dask cluster is not started in a unit test
            "--scheduler": per([Case(("tcp://127.0.0.1:1",), "refused")], []),
            "--serial": per([Case((), "runs")], []),
            "--workers": per([Case(("2",), "refused")], []),
        },
    ),
    "design-sweep": Command(
        base={
            "planar": [
                "design-sweep",
                "planar-6",
                "--serial",
                "--joints",
                "4",
                "--limit",
                "45",
                "--step",
                "2mm",
                "--json",
            ],
            # the robot only lends its stiffness and hole radius to planar designs
            "spatial": None,
        },
        options={
            "--joints": per([Case(("5",))], []),
            "--limit": per([Case(("60",))], []),
            "--pitch": per([Case(("8mm",))], []),
            "--step": per([Case(("3mm",))], []),
            "--scheduler": per([Case(("tcp://127.0.0.1:1",), "refused")], []),
            "--serial": per([Case((), "runs")], []),
            "--workers": per([Case(("2",), "refused")], []),
        },
    ),
    "export": Command(
        base={
            "planar": ["export", PLANAR, "--mjcf", "{tmp}/robot.xml"],
            "spatial": ["export", SPATIAL, "--mjcf", "{tmp}/robot.xml"],
        },
        options={
            "--mjcf": both(Case(("{tmp}/other.xml",), "file", file="other.xml")),
            "--urdf": both(Case(("{tmp}/robot.urdf",), "file", file="robot.urdf")),
            "--lock": both(Case(("3=10deg",))),
            "--link-mass": both(Case(("0.002",))),
        },
    ),
    "plan": Command(
        base={
            "planar": [
                "plan",
                "narrow-gap",
                "--json",
                "--no-animation",
                "--no-statics",
                "--no-replay",
                "--out",
                "{tmp}/plan",
            ],
            "spatial": None,
        },
        ignore=frozenset({"planning_time_s", "files"}),
        options={
            "--out": per([Case(("{tmp}/other",), "file", file="other/plan.json")], []),
            "--animation": per(
                [Case((), "file", file="plan/animation.gif", drop=("--no-animation",))], []
            ),
            # (the base call says --no-statics; the later flag wins)
            "--statics": per([Case(())], []),
            # the single-lock failure analysis re-runs the statics of every step
            "--lock-failure": per([Case((), drop=("--no-statics",))], []),
            # (the base call says --no-replay): the MuJoCo replay's dynamic_check, or, without
            # the sim extra, its reason; more in tests/test_cli_plan_claims.py
            "--replay": per([Case(())], []),
            # the replay's re-planning rounds: nothing to change under --no-replay (refused);
            # 0 rounds against the default 8 (narrow-gap is clear: the record's max_rounds)
            "--replay-rounds": per(
                [Case(("3",), "refused"), Case(("0",), drop=("--no-replay",))], []
            ),
            # the joint damping factors of the replays: nothing to replay under --no-replay
            # (refused); one factor (x1) against the default three (the record's factors)
            "--replay-damping": per(
                [
                    Case(("1,0.1",), "refused"),
                    Case(("1",), drop=("--no-replay",)),
                    Case(("1,x",), "refused", drop=("--no-replay",)),
                ],
                [],
            ),
        },
    ),
    "demo": Command(
        # the demo plans, renders and runs the whole demonstration (tens of seconds: `make
        # demo`); its refusals come before the planning
        base={"planar": ["demo", "--out", "{tmp}/demo"], "spatial": None},
        options={
            "--out": {},
            "--robot": per([Case(("nope",), "refused", names="nope")], []),
            "--run": per([Case(("--pack-speed", "0"), "refused", names="--pack-speed")], []),
            "--pack-speed": per(
                [Case(("0",), "refused"), Case(("5",), "refused", context=("--no-run",))], []
            ),
            # the same replay as `rtr plan --replay` (tests/test_cli_plan_claims.py runs the
            # demo with and without it)
            "--replay": {},
        },
    ),
    "reproduce table2": Command(base={"planar": None, "spatial": None}, options={}),
    "reproduce workspace": Command(
        base={
            "planar": [
                "reproduce",
                "workspace",
                "--step",
                "2mm",
                "--no-spatial",
                "--out",
                "{tmp}/rw",
                "--json",
            ],
            "spatial": None,
        },
        options={
            "--out": per([Case(("{tmp}/other",), "file", file="other/workspace-planar-6.png")], []),
            "--step": per([Case(("2.5mm",), base_value=("2mm",))], []),
            # the voxel step of the spatial part: nothing with --no-spatial
            "--spatial-step": per([Case(("8mm",), "refused")], []),
            # (the value carries a coarse --spatial-step along; --no-spatial stays in the
            # base call and the later --spatial wins)
            "--spatial": per([Case(("--spatial-step", "20mm"))], []),
        },
    ),
    "measure-synth": Command(
        base={
            "planar": [
                "measure-synth",
                "paper-prototype",
                "--out",
                "{tmp}/m",
                "--frames",
                "3",
                "--json",
            ],
            "spatial": None,  # the paper's conditions are those of its spatial prototype
        },
        # inputs echoed in the output and in truth.json: the angles and the CSVs must change
        ignore=frozenset({"folder", "mu", "k_free", "noise_mm", "seed", "frames"}),
        options={
            "--out": per(
                [
                    Case(("{tmp}/other",), "file", file="other/truth.json"),
                    Case(("{conds}",), "refused"),  # a file, not a folder
                ],
                [],
            ),
            "--experiments": per([Case(("{conds}",)), Case(("{tmp}/none.yaml",), "refused")], []),
            "--mu": per([Case(("0.2",)), Case(("-0.1",), "refused")], []),
            "--k-free": per([Case(("0.02",)), Case(("0",), "refused")], []),
            "--noise-mm": per([Case(("0.5",)), Case(("-1",), "refused")], []),
            "--frames": per([Case(("4",), base_value=("3",)), Case(("0",), "refused")], []),
            "--seed": per([Case(("2",))], []),
            # the snaps (MuJoCo, seconds) are walked in tests/test_dynamics_fit_mujoco.py;
            # here: --snaps refuses the base call's statics --frames, and the snap options
            # need --snaps
            "--snaps": per([Case((), "refused")], []),
            "--link-mass": per([Case(("0.002",), "refused")], []),
            "--damping": per([Case(("2e-4",), "refused")], []),
            "--rate-hz": per([Case(("500",), "refused")], []),
        },
    ),
    "calibrate": Command(
        base={
            "planar": ["calibrate", "{meas}", "--bootstrap", "0", "--no-plot", "--json"],
            "spatial": None,
        },
        options={
            "--fit": per(
                [
                    Case(("mu,k_free",)),
                    Case(("nope",), "refused"),
                    Case(("mu,damping",), "refused"),  # the statics and the dynamics at once
                    # the dynamics fit needs snaps; {meas} has postures only
                    Case(
                        ("damping,link_mass",),
                        "refused",
                        drop=("--bootstrap",),
                        names="no snap experiment",
                    ),
                    # the statics fit's bootstrap means nothing to the dynamics fit
                    Case(("damping",), "refused", names="--bootstrap"),
                ],
                [],
            ),
            # the default trains on the experiments without locks and payload
            "--train": per(
                [Case(("free-t2-0.98,free-t2-1.96,free-pay",)), Case(("nope",), "refused")], []
            ),
            "--bootstrap": per([Case(("5",)), Case(("-1",), "refused")], []),
            # bootstrap options: nothing with --bootstrap 0
            "--bootstrap-over": per(
                [
                    Case(("frames",), "refused"),
                    Case(("nope",), "refused"),
                    # auto resamples frames with two training experiments
                    Case(("experiments",), context=("--bootstrap", "5"), drop=("--bootstrap",)),
                ],
                [],
            ),
            "--seed": per(
                [
                    Case(("3",), "refused"),
                    Case(("3",), context=("--bootstrap", "5"), drop=("--bootstrap",)),
                ],
                [],
            ),
            "--plot": per(
                [
                    Case(("{tmp}/fig.png",), "file", file="fig.png", drop=("--no-plot",)),
                    Case(("{tmp}/fig.png",), "refused"),  # with --no-plot
                ],
                [],
            ),
            # the base call without --no-plot writes FOLDER/calibration.png
            "--no-plot": per([Case((), "nofile", file="meas/calibration.png")], []),
            "--write-robot": per(
                [
                    Case(("{tmp}/robot.yaml",), "file", file="robot.yaml"),
                    Case(("{tmp}",), "refused"),  # a folder
                ],
                [],
            ),
        },
    ),
    "run": Command(
        base={
            "planar": [
                "run",
                "{plan}",
                "--accept-unverified",  # {plan}: planned quasi-statically (no replay)
                "--sim",
                "--speed",
                "50",
                "--journal",
                "{tmp}/j.sqlite",
                "--json",
            ],
            "spatial": None,  # the plans are planar; the driver does not know the difference
        },
        # retransmissions: the pty's timing; journal: the path
        ignore=frozenset({"wall_time_s", "retransmissions", "bad_frames", "journal"}),
        options={
            # a pack that stays up, on its own pty ({pty}: a simulated planar-7 pack)
            "--port": per(
                [
                    Case(("{pty}",), "runs", drop=("--sim", "--speed")),
                    Case(("{tmp}/nope",), "refused", drop=("--sim", "--speed")),
                ],
                [],
            ),
            "--sim": per([Case((), "runs"), Case((), "refused", context=("--port", "{pty}"))], []),
            # how fast, not what: the simulated clock
            "--speed": per(
                [
                    Case(("40",), "runs"),
                    Case(("0",), "refused"),
                    Case(("40",), "refused", drop=("--sim",), context=("--port", "{pty}")),
                ],
                [],
            ),
            # the rail motor stalls on the 4th operation: a safe stop, exit 1
            "--fault": per(
                [
                    Case(("stall:motor=rail:after=3",), "stops"),
                    Case(("fire",), "refused"),
                    Case(
                        ("drop",), "refused", drop=("--sim", "--speed"), context=("--port", "{pty}")
                    ),
                ],
                [],
            ),
            "--journal": per([Case(("{tmp}/other.sqlite",), "file", file="other.sqlite")], []),
            # a resume that continues: test_run_resume_continues_a_stopped_run below
            "--resume": per([Case((), "refused")], []),  # (no journal yet)
            "--robot": per(
                [
                    Case(("planar-7",), "runs"),
                    # the refusal names the robot and the plan's
                    Case(("paper-prototype",), "refused", names="not paper-prototype"),
                ],
                [],
            ),
            "--ack-timeout": per([Case(("0.5",), "runs"), Case(("0",), "refused")], []),
            # what the viewer drew: tests/test_cli_pack.py::test_run_view_follows_the_run
            "--view": per([Case((), "runs")], []),
            # without it the base call's plan (quasi-static only: no dynamic check) is
            # refused: tests/test_run_verification.py
            "--accept-unverified": per([Case((), "runs")], []),
            # what the file holds: tests/test_mcap.py
            "--record": per(
                [
                    Case(("{tmp}/run.mcap",), "file", file="run.mcap"),
                    Case(("{tmp}",), "refused"),  # a folder
                ],
                [],
            ),
        },
    ),
    "capture": Command(
        base={"planar": None, "spatial": None},
        skip="needs a pack and a tracker stream: tests/test_capture.py (every option's use "
        "and the bad streams) and tests/test_capture_bad.py",
        options={
            o: {}
            for o in (
                "--port",
                "--tracker",
                "--out",
                "--tracker-units",
                "--rom",
                "--frames",
                "--settle-mm-s",
                "--settle-window",
                "--settle-timeout",
                "--dropout",
                "--rate",
                "--max-residual-mm",
                "--max-quality",
                "--record",
                "--yes",
            )
        },
    ),
    "simulate": Command(
        base={"planar": ["simulate", "{plan}", "--json"], "spatial": None},
        ignore=frozenset({"realtime_ratio", "wall_time_s", "timestep_s", "gravity_m_s2"}),
        options={
            "--video": per(
                [
                    Case(
                        ("{tmp}/v.gif", "--fps", "2", "--speed", "4"),
                        "file",
                        file="v.gif",
                    ),
                    Case(("{tmp}/v.txt",), "refused"),
                ],
                [],
            ),
            "--slow": per([Case(("2",)), Case(("0.5",), "refused")], []),
            "--timestep": per([Case(("4e-4",)), Case(("0",), "refused")], []),
            # gravity on the link masses: the settled postures sag
            "--gravity": per([Case(("0,-9.81,0",)), Case(("0,0,x",), "refused")], []),
            # video options: nothing without --video
            "--fps": per(
                [
                    Case(("2",), "refused"),
                    Case(("0",), "refused", context=("--video", "{tmp}/v.gif")),
                    Case(
                        ("1",),
                        "file",
                        file="v.gif",
                        context=("--video", "{tmp}/v.gif", "--speed", "4"),
                    ),
                ],
                [],
            ),
            "--speed": per(
                [
                    Case(("2",), "refused"),
                    Case(("0",), "refused", context=("--video", "{tmp}/v.gif")),
                ],
                [],
            ),
            # the snaps in slow motion: nothing without --video; 0 (none) writes the video
            "--slow-motion": per(
                [
                    Case(("3",), "refused"),
                    Case(("100",), "refused", context=("--video", "{tmp}/v.gif")),
                    Case(
                        ("0",),
                        "file",
                        file="v.gif",
                        context=("--video", "{tmp}/v.gif", "--fps", "2", "--speed", "4"),
                    ),
                ],
                [],
            ),
            # the narrow-gap plan is clear dynamically: --strict changes nothing but the rule
            "--strict": per([Case((), "runs")], []),
        },
    ),
    "view": Command(
        # serves until SIGTERM: the refusals here (they come before the server starts), the
        # valid values in test_view_options_serve_what_they_say below (a process by pid)
        base={"planar": ["view", "planar-7", "--port", "0"], "spatial": None},
        options={
            "--host": per([Case(("nope.invalid",), "refused")], []),
            "--port": per([Case(("-1",), "refused"), Case(("70000",), "refused")], []),
            "--workspace": per([Case((), "refused", context=("--step", "0"), names="--step")], []),
            "--compare": per([Case(("tdr:x",), "refused")], []),
            "--step": per([Case(("2mm",), "refused"), Case(("0",), "refused")], []),
            "--status-file": per([Case(("{tmp}",), "refused")], []),
        },
    ),
    "coupling": Command(
        base={
            "planar": ["coupling", "tdr2-planar", "--steps", "3", "--json"],
            "spatial": ["coupling", "tdr3-spatial", "--steps", "3", "--json"],
        },
        options={
            "--tendon": per([Case(("s2.t2",)), Case(("s1.t1",), "refused")], [Case(("s2.t1",))]),
            "--max-tension": both(Case(("0.5",)), Case(("-1",), "refused")),
            "--steps": both(Case(("4",)), Case(("1",), "refused")),
            "--mu": both(Case(("0.1",))),
            "--base-tension": both(Case(("s1.t1=0.2",)), Case(("s1.t1=x",), "refused")),
            "--k-lock": both(Case(("5",)), Case(("0",), "refused")),
            "--figure": both(Case(("{tmp}/fig.png",), "file", file="fig.png")),
        },
    ),
    # takes a format name, not a robot; no options but --json (tests/test_schema.py)
    "schema": Command(base={"planar": ["schema", "robot", "--json"], "spatial": None}),
    "pack serve": Command(
        # serves until SIGTERM: the refusals here, the valid values in
        # test_pack_serve_options below (a process, stopped by pid)
        base={"planar": ["pack", "serve", "planar-7"], "spatial": None},
        options={
            "--speed": per([Case(("0",), "refused")], []),
            "--fault": per([Case(("fire",), "refused")], []),
            "--link": per([Case(("{tmp}",), "refused")], []),
            "--start": per([Case(("{tmp}/none",), "refused", names="no program.json")], []),
            "--op-log": per([Case(("{tmp}",), "refused")], []),
            # the pack's NV memory: a folder is no file (valid values: test_pack_power_loss)
            "--state": per([Case(("{tmp}",), "refused")], []),
            # nothing to overwrite without --state or --link
            "--fresh": per([Case((), "refused")], []),
            # the firmware runs in real time: no --speed (valid use: test_firmware_conformance)
            "--firmware": per([Case((), "refused", context=("--speed", "2"))], []),
        },
    ),
    "pack status": Command(
        base={
            "planar": ["pack", "status", "--sim", "--robot", "planar-7", "--json"],
            "spatial": None,
        },
        options={
            "--port": per(
                [
                    Case(("{pty}",), "runs", drop=("--sim",)),
                    Case(("{tmp}/nope",), "refused", drop=("--sim",)),
                ],
                [],
            ),
            "--sim": per([Case((), "runs"), Case((), "refused", context=("--port", "{pty}"))], []),
            # the pack's state is that of any 7-joint pack: the robot decides the geometry
            "--robot": per(
                [Case(("paper-prototype",), "runs"), Case(("nope",), "refused", names="nope")], []
            ),
        },
    ),
    "pack unlock": Command(
        base={"planar": ["pack", "unlock", "7", "--sim", "--robot", "planar-7"], "spatial": None},
        options={
            "--port": per([Case(("{pty}",), "runs", drop=("--sim",))], []),
            "--sim": per([Case((), "runs"), Case((), "refused", context=("--port", "{pty}"))], []),
            "--robot": per(
                [
                    Case(("paper-prototype",), "runs"),
                    Case(
                        ("planar-6",),
                        "refused",
                        context=("--port", "{pty}"),
                        drop=("--sim",),
                        names="planar-6",
                    ),
                ],
                [],
            ),
        },
    ),
    "pack lock": Command(
        base={"planar": ["pack", "lock", "7", "--sim", "--robot", "planar-7"], "spatial": None},
        options={
            "--port": per([Case(("{pty}",), "runs", drop=("--sim",))], []),
            "--sim": per([Case((), "runs"), Case((), "refused", context=("--port", "{pty}"))], []),
            "--robot": per(
                [Case(("paper-prototype",), "runs"), Case(("nope",), "refused", names="nope")], []
            ),
        },
    ),
    "pack bend": Command(
        base={
            "planar": ["pack", "bend", "t2=+1mm", "--sim", "--robot", "planar-7"],
            "spatial": None,
        },
        options={
            "--port": per([Case(("{pty}",), "runs", drop=("--sim",))], []),
            "--sim": per([Case((), "runs"), Case((), "refused", context=("--port", "{pty}"))], []),
            "--robot": per(
                [Case(("paper-prototype",), "runs"), Case(("nope",), "refused", names="nope")], []
            ),
            # from a straight pack a change and a position are the same: the difference is
            # checked on a bent pack in test_pack_bend_absolute_on_a_bent_pack below
            "--absolute": per([Case((), "runs")], []),
        },
    ),
    "journal show": Command(base={"planar": None, "spatial": None}, options={}),
    "reproduce dexterity": Command(
        base={"planar": None, "spatial": None},
        skip="the paper's dexterity analyses take minutes even at their smallest",
        options={"--out": {}, "--target": {}, "--max-divisions": {}},
    ),
}


def _commands() -> dict[str, Any]:
    """Every leaf command of ``rtr`` by its path ("reproduce workspace")."""
    out: dict[str, Any] = {}

    def walk(cmd: Any, prefix: str) -> None:
        if hasattr(cmd, "commands"):  # a group (typer vendors click: no isinstance)
            for name, sub in cmd.commands.items():
                walk(sub, f"{prefix} {name}".strip())
        else:
            out[prefix] = cmd

    walk(typer.main.get_command(app), "")
    return out


def _options(cmd: Any) -> list[str]:
    names = []
    for p in cmd.params:
        if p.param_type_name == "option":
            name = max(p.opts, key=len)
            if name not in ("--help", "--json"):
                names.append(name)
    return names


def test_every_option_is_in_the_table() -> None:
    missing = []
    for path, cmd in _commands().items():
        if path not in TABLE:
            missing.append(f"command `rtr {path}`")
            continue
        for opt in _options(cmd):
            if opt not in TABLE[path].options:
                missing.append(f"`rtr {path} {opt}`")
    assert not missing, "add to TABLE in tests/test_cli_options.py: " + ", ".join(missing)
    for path, spec in TABLE.items():
        assert path in _commands(), f"TABLE names `rtr {path}`, which does not exist"
        extra = set(spec.options) - set(_options(_commands()[path]))
        assert not extra, f"TABLE lists options `rtr {path}` does not have: {sorted(extra)}"


def _call(argv: list[str]) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = run(argv)
    return code, out.getvalue(), err.getvalue()


_VOLATILE = {"seconds", "planning_time_s", "plot", "files", "wall_s"}


def _clean(obj: Any, ignore: frozenset[str]) -> Any:
    if isinstance(obj, dict):
        return {
            k: _clean(v, ignore)
            for k, v in obj.items()
            if k not in _VOLATILE and k not in ignore and not k.endswith("_seconds")
        }
    if isinstance(obj, list):
        return [_clean(v, ignore) for v in obj]
    return obj


def _output(stdout: str, folder: Path, ignore: frozenset[str]) -> Any:
    text = stdout.replace(str(folder), "{tmp}")
    try:
        data: Any = _clean(json.loads(text), ignore)
    except json.JSONDecodeError:
        data = text
    files: dict[str, Any] = {}
    for p in sorted(folder.rglob("*")):
        if p.is_file() and p.suffix in (".xml", ".urdf", ".json", ".yaml", ".csv"):
            body: Any = p.read_text(encoding="utf-8").replace(str(folder), "{tmp}")
            if p.suffix == ".json":  # inputs echoed in a written file are no change either
                with contextlib.suppress(json.JSONDecodeError):
                    body = _clean(json.loads(body), ignore)
            files[str(p.relative_to(folder))] = body
    return data, files


def _without(argv: list[str], names: tuple[str, ...], cmd: Any) -> list[str]:
    """``argv`` without the options ``names`` and their values."""
    takes_value = {
        o: not p.is_flag for p in cmd.params if p.param_type_name == "option" for o in p.opts
    }
    for p in cmd.params:
        if p.param_type_name == "option":
            for o in p.secondary_opts:
                takes_value[o] = False
    out, i = [], 0
    while i < len(argv):
        if argv[i] in names:
            i += 2 if takes_value.get(argv[i], False) else 1
            continue
        out.append(argv[i])
        i += 1
    return out


def _cases() -> list[Any]:
    params = []
    for path, spec in TABLE.items():
        for opt, kinds in spec.options.items():
            for kind, cases in kinds.items():
                for i, case in enumerate(cases):
                    params.append(
                        pytest.param(path, opt, kind, case, id=f"{path}|{opt}|{kind}|{i}")
                    )
    return params


@pytest.fixture(scope="module")
def walk_inputs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """Made once, copied per call: the narrow-gap plan and a synthetic measurement folder
    (each only when a case asks for it)."""
    root = tmp_path_factory.mktemp("walk-inputs")
    return {"root": root}


def _source(inputs: dict[str, Path], key: str) -> Path:
    if key not in inputs:
        if key == "plan":  # the folder `rtr plan --out` writes (without its animation)
            from rtrkit.cli.plan import write_outputs
            from rtrkit.planning.planner import plan

            folder = inputs["root"] / "plan"
            write_outputs(plan("narrow-gap", statics=True), folder, animation=False, progress=False)
            inputs[key] = folder
        else:  # "meas": the paper's conditions on its prototype, 3 frames each
            folder = inputs["root"] / "meas"
            code, _, err = _call(
                ["measure-synth", "paper-prototype", "--out", str(folder), "--frames", "3"]
            )
            assert code == 0, err
            inputs[key] = folder
    return inputs[key]


class _Inputs:
    """The placeholders of one case's calls (see the module docstring)."""

    def __init__(self, tmp_path: Path, inputs: dict[str, Path], stack: contextlib.ExitStack):
        self.tmp_path, self.inputs, self.stack = tmp_path, inputs, stack
        self.pty: str | None = None

    def fill(self, sub: str, words: list[str]) -> dict[str, str]:
        folder = self.tmp_path / sub
        folder.mkdir(parents=True, exist_ok=True)
        text = " ".join(words)
        out = {"tmp": str(folder)}
        if "{plan}" in text:
            shutil.copytree(_source(self.inputs, "plan"), folder / "plan", dirs_exist_ok=True)
            out["plan"] = str(folder / "plan")
        if "{meas}" in text:
            shutil.copytree(_source(self.inputs, "meas"), folder / "meas", dirs_exist_ok=True)
            out["meas"] = str(folder / "meas")
        if "{conds}" in text:
            (folder / "conds.yaml").write_text(CONDITIONS, encoding="utf-8")
            out["conds"] = str(folder / "conds.yaml")
        if "{pty}" in text:
            if self.pty is None:
                from rtrkit.model.robot import load_robot
                from rtrkit.pack.sim import PackSimulator

                sim = self.stack.enter_context(PackSimulator(load_robot("planar-7"), speed=50))
                self.pty = sim.device
            out["pty"] = self.pty
        return out


@pytest.mark.parametrize(("path", "opt", "kind", "case"), _cases())
def test_option_does_what_it_says(
    path: str,
    opt: str,
    kind: str,
    case: Case,
    tmp_path: Path,
    walk_inputs: dict[str, Path],
) -> None:
    spec = TABLE[path]
    base_words = spec.base[kind]
    assert base_words is not None, f"{path}: no base call for {kind} robots"
    cmd = _commands()[path]
    with contextlib.ExitStack() as stack:  # a simulated pack ({pty}) stops with the case
        inputs = _Inputs(tmp_path, walk_inputs, stack)
        _walk_case(path, spec, cmd, opt, case, base_words, inputs, tmp_path)


def _walk_case(
    path: str,
    spec: Command,
    cmd: Any,
    opt: str,
    case: Case,
    base_words: list[str],
    inputs: _Inputs,
    tmp_path: Path,
) -> None:
    every = [*base_words, *case.value, *case.context, *(case.base_value or ())]

    def words(ws: list[str] | tuple[str, ...], fill: dict[str, str]) -> list[str]:
        return [w.format(**fill) for w in ws]

    def call(sub: str, *, with_opt: bool, value: tuple[str, ...] | None = None) -> list[str]:
        fill = inputs.fill(sub, every)
        argv = [*_without(words(base_words, fill), (opt, *case.drop), cmd)]
        argv += words(case.context, fill)
        if with_opt:
            argv += [opt, *words(case.value, fill)]
        elif value is not None:
            argv += [opt, *words(value, fill)]
        return argv

    if case.expect == "refused":
        argv = call("x", with_opt=True)
        code, _, err = _call(argv)
        lines = err.strip().splitlines()
        assert code == 2, f"rtr {' '.join(argv)}: exit {code}, expected 2 (refused): {err}"
        assert len(lines) == 1 and lines[0].startswith("error:"), err
        assert (case.names or opt) in lines[0], f"the refusal does not name {opt}: {lines[0]}"
        return
    argv = call("with", with_opt=True)
    if "--video" in argv and (problem := offscreen_gl_problem()) is not None:
        pytest.skip(f"VIDEO TESTS SKIPPED: {problem}")
    code, out, err = _call(argv)
    if case.expect == "stops":
        assert code == 1, f"rtr {' '.join(argv)}: exit {code}, expected 1 (a safe stop): {err}"
        assert json.loads(out)["completed"] is False
        return
    assert code == 0, f"rtr {' '.join(argv)}: exit {code}: {err}"
    if case.expect == "file":
        made = tmp_path / "with" / case.file
        assert made.is_file() and made.stat().st_size > 0, f"{opt} did not write {made}"
        return
    if case.expect == "runs":
        return
    base = call("base", with_opt=False, value=case.base_value)
    code_b, out_b, err_b = _call(base)
    assert code_b == 0, f"rtr {' '.join(base)}: exit {code_b}: {err_b}"
    if case.expect == "nofile":
        assert (tmp_path / "base" / case.file).is_file(), f"the base call wrote no {case.file}"
        assert not (tmp_path / "with" / case.file).exists(), f"{opt} still wrote {case.file}"
        return
    got = _output(out, tmp_path / "with", spec.ignore)
    ref = _output(out_b, tmp_path / "base", spec.ignore)
    assert got != ref, f"rtr {path} {opt} {' '.join(case.value)}: accepted and changed nothing"


@pytest.mark.parametrize("command", ["atlas", "dexterity-map"])
def test_planar_commands_refuse_a_spatial_robot(command: str) -> None:
    code, _, err = _call([command, SPATIAL, "--json"])
    assert code == 2
    assert err.strip() == (
        f"error: rtr {command} computes the planar dexterity D_p; {SPATIAL} is spatial "
        "(`rtr dexterity` gives its D_s)"
    )


# ---- commands that serve until stopped, and what one call cannot show ---------------------


def _rtr_process(args: list[str], folder: Path) -> subprocess.Popen[str]:
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    return subprocess.Popen(
        [sys.executable, "-c", "from rtrkit.cli import main; main()", *args],
        stdout=subprocess.PIPE,
        stderr=(folder / "stderr.txt").open("w"),
        text=True,
        env=env,
        start_new_session=True,
    )


def _stop(proc: subprocess.Popen[str]) -> None:
    if proc.poll() is None:
        os.kill(proc.pid, signal.SIGTERM)
        try:
            proc.wait(timeout=15)
        except subprocess.TimeoutExpired:
            os.kill(proc.pid, signal.SIGKILL)
            proc.wait(timeout=15)


def _wait(cond: Any, proc: subprocess.Popen[str], folder: Path, what: str) -> None:
    deadline = time.monotonic() + 90
    while not cond():
        assert proc.poll() is None, (
            f"{what}: exited {proc.returncode}: " + (folder / "stderr.txt").read_text()
        )
        assert time.monotonic() < deadline, f"{what}: not within 90 s"
        time.sleep(0.1)


def test_pack_serve_options_and_run_resume(tmp_path: Path) -> None:
    """``rtr pack serve`` with every option: --start puts the pack in the plan's (bent) start
    posture, so that ``rtr run --port LINK`` is not refused; --fault stalls the rail on the
    4th operation (a safe stop, exit 1); ``rtr run --resume`` then finishes the plan on the
    pack that stayed up; --op-log holds every operation started; --speed runs the pack's
    clock faster than the wall."""
    from pack_plans import write_plan

    plan = write_plan("confined-channel", tmp_path / "cc")  # starts bent: joints 1-4 at 20°
    link, oplog, journal = tmp_path / "pack", tmp_path / "ops.jsonl", tmp_path / "j.sqlite"
    args = ["pack", "serve", "planar-7", "--speed", "50", "--fault", "stall:motor=rail:after=3"]
    args += ["--link", str(link), "--start", str(plan), "--op-log", str(oplog)]
    proc = _rtr_process(args, tmp_path)
    try:
        _wait(link.exists, proc, tmp_path, "the simulated pack's link")
        assert link.is_symlink() and os.readlink(link).startswith("/dev/")
        run_args = [
            "run",
            str(plan),
            "--accept-unverified",
            "--port",
            str(link),
            "--journal",
            str(journal),
            "--json",
        ]
        code, out, err = _call(run_args)
        assert code == 1, err
        stopped = json.loads(out)
        assert stopped["completed"] is False and 0 < stopped["ops_done"] < stopped["ops_total"]
        code, out, err = _call([*run_args, "--resume"])
        assert code == 0, err
        done = json.loads(out)
        assert done["completed"] is True and done["ops_done"] == done["ops_total"]
        # the pack's clock at 50x: its seconds of pack time took a fraction of that (ideal
        # 1/50; half leaves room for a loaded 2-core machine's link overhead, measured
        # 0.73 s of 3.38 s there, while a --speed that did nothing would take all of it)
        assert done["wall_time_s"] < done["pack_time_s"] / 2
        starts = [json.loads(ln) for ln in oplog.read_text().splitlines()]
        assert sum(1 for r in starts if r.get("event") == "start") >= done["ops_total"]
    finally:
        _stop(proc)
    assert proc.returncode is not None and not link.exists()  # the link goes with the pack


def test_view_options_serve_what_they_say(tmp_path: Path) -> None:
    """``rtr view`` with every option: the status file says where it listens (--host,
    --port) and holds the workspace nodes of the robot and of --compare at --step."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = int(s.getsockname()[1])
    status = tmp_path / "status.json"
    args = ["view", "planar-7", "--host", "127.0.0.1", "--port", str(port), "--workspace"]
    args += ["--compare", "tdr:3,4", "--step", "3mm", "--status-file", str(status)]
    proc = _rtr_process(args, tmp_path)
    try:
        _wait(status.exists, proc, tmp_path, "the viewer's status file")
        st = json.loads(status.read_text())
        assert st["url"] == f"http://127.0.0.1:{port}" and st["pid"] == proc.pid
        ws = st["workspace"]
        assert set(ws) == {"/workspace/rtr", "/workspace/tdr_3_4"} <= set(st["nodes"])
        assert all(v["step_m"] == pytest.approx(3e-3) and v["cells"] > 0 for v in ws.values())
        # the TDR's workspace is a part of the RTR's (the paper's lemma)
        assert ws["/workspace/tdr_3_4"]["cells"] < ws["/workspace/rtr"]["cells"]
    finally:
        _stop(proc)
    assert proc.returncode == 0


def test_pack_bend_absolute_on_a_bent_pack(capsys: pytest.CaptureFixture[str]) -> None:
    """From a bent pack, a change adds and --absolute sets (the walk sees a straight one)."""
    from rtrkit.model.robot import load_robot
    from rtrkit.pack.sim import PackSimulator

    with PackSimulator(load_robot("planar-7"), speed=50) as sim:
        port = ["--port", sim.device, "--robot", "planar-7"]
        assert run(["pack", "bend", "t2=+1mm", *port]) == 0
        assert run(["pack", "bend", "t2=+1mm", *port]) == 0
        assert "t2=+2.0000mm" in capsys.readouterr().out
        assert run(["pack", "bend", "t2=+1mm", "--absolute", *port]) == 0
        assert "t2=+1.0000mm" in capsys.readouterr().out
