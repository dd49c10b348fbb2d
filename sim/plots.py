"""Figures of simulated runs (matplotlib, Agg): the paper's Figures 2-7 plus x(t) and N(x(t)).

Consumes :class:`~sim.trajectory.Trajectory` objects only; nothing else in ``sim``
imports matplotlib.

* Figure 2 / 3: p(z,t) surface without / with control;
* Figure 4 / 5: p(s,t) without / with control, with the constraint +-B;
* Figure 6: the command ub(t); Figure 7: the saturated input u(t) with +-uM;
* x(t) and N(x(t)), the Nussbaum state (25) and gain (24).
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.figure import Figure

from stabcheck.files import save_figure

from .trajectory import Trajectory

__all__ = ["surface_figure", "boundary_figure", "signal_figure", "paper_figures", "MAX_SURFACE_TIMES"]

#: time samples drawn in a surface plot (the trajectory is thinned to this many)
MAX_SURFACE_TIMES = 400


def _stop_note(traj: Trajectory) -> str:
    loop = "" if traj.free else f"  [{traj.parameters.get('loop', 'sampled')} loop]"
    if traj.completed:
        return loop
    return f"{loop}  [run stopped at t = {traj.stop_time:.4g} s: {traj.stop_reason.replace('_', ' ')}]"


def surface_figure(traj: Trajectory, title: str) -> Figure:
    """p(z,t) as a surface (the paper's Figures 2 and 3)."""
    step = max(1, traj.t.size // MAX_SURFACE_TIMES)
    t = traj.t[::step]
    p = traj.p[::step]
    zz, tt = np.meshgrid(traj.z, t)
    fig = plt.figure(figsize=(7, 5))
    ax = fig.add_subplot(projection="3d")
    ax.plot_surface(tt, zz, p, cmap="viridis", linewidth=0, antialiased=True)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("z [m]")
    ax.set_zlabel("p(z,t) [m]")
    ax.set_title(title + _stop_note(traj), fontsize=9)
    return fig


def boundary_figure(traj: Trajectory, title: str, B: float | None) -> Figure:
    """p(s,t) with the constraint lines +-B (the paper's Figures 4 and 5)."""
    fig, ax = plt.subplots(figsize=(7, 3.5))
    ax.plot(traj.t, traj.boundary_deflection, lw=1.0, label="p(s,t)")
    if B is not None:
        ax.axhline(B, color="r", ls="--", lw=0.8, label="+-B")
        ax.axhline(-B, color="r", ls="--", lw=0.8)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("p(s,t) [m]")
    ax.set_title(title + _stop_note(traj), fontsize=9)
    ax.legend(loc="upper right", fontsize=8)
    fig.tight_layout()
    return fig


def signal_figure(traj: Trajectory, name: str, ylabel: str, title: str, bound: float | None = None,
                  symlog: bool = False) -> Figure:
    """One recorded signal against time (ub, u, x, N); ``symlog`` plots sign(y) log10(1 + |y|) for
    values spanning many decades."""
    fig, ax = plt.subplots(figsize=(7, 3.5))
    values = traj.signals[name]
    if symlog:
        # signed logarithm: values spanning tens of decades stay readable
        values = np.sign(values) * np.log10(1.0 + np.abs(values))
        ylabel = f"sign · log10(1 + |{ylabel}|)"
    if name == "u" and traj.u_mean is not None:
        # the samples uo(ub(t_k)) and the exact mean of the applied input over each stored interval
        ax.plot(traj.t, values, lw=0.5, color="0.6", label="u at the stored instants")
        ax.plot(traj.t, traj.u_mean, lw=0.8, label="mean of u over each stored interval")
        ax.legend(fontsize=7, loc="lower right")
    else:
        ax.plot(traj.t, values, lw=0.8)
    if bound is not None:
        ax.axhline(bound, color="r", ls="--", lw=0.8)
        ax.axhline(-bound, color="r", ls="--", lw=0.8)
    ax.set_xlabel("t [s]")
    ax.set_ylabel(ylabel)
    ax.set_title(title + _stop_note(traj), fontsize=9)
    fig.tight_layout()
    return fig


def paper_figures(controlled: Trajectory | None, free: Trajectory | None, directory: str | Path) -> list[Path]:
    """Write the figures that the given runs allow into ``directory``; return the files written."""
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    written: list[Path] = []

    def save(fig: Figure, name: str) -> None:
        written.append(save_figure(fig, directory / name, dpi=110))
        plt.close(fig)

    if free is not None:
        B = float(free.made_with[1].B)
        save(surface_figure(free, "Fig. 2: deflection of the string under no control"), "fig2_deflection_free.png")
        save(boundary_figure(free, "Fig. 4: boundary deflection under no control", B), "fig4_boundary_free.png")
    if controlled is not None:
        g = controlled.made_with[1]
        B, uM = float(g.B), float(g.uM)
        save(surface_figure(controlled, "Fig. 3: deflection of the string under the control"),
             "fig3_deflection_controlled.png")
        save(boundary_figure(controlled, "Fig. 5: boundary deflection under the control", B),
             "fig5_boundary_controlled.png")
        big = float(np.abs(controlled.signals["ub"]).max(initial=0.0)) > 1e3
        save(signal_figure(controlled, "ub", "ub(t)", "Fig. 6: control command ub(t)",
                           symlog=big), "fig6_command_ub.png")
        save(signal_figure(controlled, "u", "u(t) [N]", "Fig. 7: saturated control input u(t)", bound=uM),
             "fig7_input_u.png")
        bigx = float(np.abs(controlled.signals["x"]).max(initial=0.0)) > 1e3
        save(signal_figure(controlled, "x", "x(t)", "Nussbaum state x(t) (25)", symlog=bigx), "nussbaum_x.png")
        bign = float(np.abs(controlled.signals["N"]).max(initial=0.0)) > 1e3
        save(signal_figure(controlled, "N", "N(x(t))", "Nussbaum gain N(x(t)) = x^2 cos x (24)", symlog=bign),
             "nussbaum_N.png")
    return written
