"""Figure of the coupling analysis (:mod:`rtrkit.analysis.coupling`): the proximal
segment's bend against the distal tendon's tension, TDR against RTR (rigid and compliant
locks), with the actuated segment's own bend beside it: the paper's motivation, that
lockable joints remove the inter-segmental coupling. Draws only; docs/coupling.md."""

from __future__ import annotations

from pathlib import Path

from rtrkit.analysis.coupling import CouplingReport
from rtrkit.analysis.workspace import PAPER_COLOURS
from rtrkit.viz.plotting import pyplot, save

__all__ = ["plot_coupling"]

_STYLE = {
    "tdr": ("TDR (own tendons per segment)", PAPER_COLOURS[2], "-"),
    "rtr": ("RTR, proximal joints locked (rigid)", PAPER_COLOURS["RTR"], "-"),
    "rtr_k_lock": ("RTR, compliant locks", PAPER_COLOURS[3], "--"),
}


def plot_coupling(report: CouplingReport, path: str | Path) -> Path:
    """Two panels over the distal tension (N): the proximal bend change (deg, the sum of the
    held joints' angles of the tendon's axis group, from the posture before actuation) and
    the actuated segment's bend; one curve per robot kind. Returns the written file."""
    plt = pyplot()
    fig, (ax0, ax1) = plt.subplots(1, 2, figsize=(10.0, 4.2))
    t = report.sweep["tdr"].tension_n
    for kind, (label, colour, ls) in _STYLE.items():
        prox = report.proximal_bend_deg[kind]
        ax0.plot(t, prox - prox[0], ls, color=colour, lw=2, label=label)
        ax1.plot(t, report.distal_bend_deg[kind], ls, color=colour, lw=2, label=label)
    joints = report.held_joints
    ax0.set_title(
        f"proximal segment (joints {joints[0]}..{joints[-1]}) while {report.tendon} pulls",
        fontsize=10,
    )
    ax0.set_ylabel("proximal bend change (deg)")
    ax1.set_title(f"actuated segment (tendon {report.tendon})", fontsize=10)
    ax1.set_ylabel("actuated segment bend (deg)")
    dec = report.decoupling
    added = ", ".join(f"{k} +{v:.3g} N" for k, v in dec.added_tension_n.items() if v > 1e-12)
    ax0.text(
        0.02,
        0.04,
        f"{report.per_newton_deg['tdr']:.3g} °/N (TDR) vs {report.per_newton_deg['rtr']:.3g} °/N "
        f"(RTR)\ndecoupling at {t[-1]:.3g} N: {added or 'none'}",
        transform=ax0.transAxes,
        fontsize=8,
    )
    for ax in (ax0, ax1):
        ax.set_xlabel(f"distal tension {report.tendon} (N)")
        ax.grid(alpha=0.3)
    ax1.legend(fontsize=8, loc="lower left")
    fig.suptitle(f"{report.robot}: inter-segmental coupling, μ = {report.mu:g}", fontsize=11)
    return save(fig, path)
