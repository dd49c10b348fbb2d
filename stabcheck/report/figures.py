"""Figures of the checker's results (matplotlib with the Agg backend; consumes result objects)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from stabcheck.report.plotting import pyplot, save_and_close


def plot_sweep_1d(sweep: Any, path: str | Path) -> Path:
    """Solver min slack along the parameter, coloured by the certified verdict, boundaries marked."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(7, 3.6))
    x = np.asarray(sweep.values)
    t = np.array([s.solver_min_slack for s in sweep.samples])
    ok = np.array([s.feasible for s in sweep.samples])
    ax.plot(x, t, color="0.6", lw=1, zorder=1)
    ax.scatter(x[ok], t[ok], s=12, color="tab:green", label="feasible (exact point)", zorder=2)
    ax.scatter(x[~ok], t[~ok], s=12, color="tab:red", label="infeasible (exact elimination)", zorder=2)
    for b in sweep.boundary:
        ax.axvline(b, color="k", ls="--", lw=1)
        ax.annotate(f"{b:.6g}", (b, ax.get_ylim()[1]), textcoords="offset points", xytext=(3, -12),
                    fontsize=8)
    ax.axhline(0, color="k", lw=0.5)
    ax.set_xlabel(sweep.param)
    ax.set_ylabel("largest minimum normalised slack")
    ax.set_title(f"feasibility of (44)-(51) and Lemma 3 along {sweep.param} (mode {sweep.mode})")
    ax.legend(fontsize=8, loc="best")
    return save_and_close(fig, path, dpi=130)


def plot_sweep_2d(sweep: Any, path: str | Path) -> Path:
    """Feasible region on the grid of two parameters, with the bisected boundary points."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6.4, 4.8))
    xs, ys = sweep.values
    ax.pcolormesh(xs, ys, sweep.feasible.astype(float), cmap="RdYlGn", vmin=0, vmax=1, shading="nearest")
    if sweep.boundary:
        b = np.array(sweep.boundary)
        ax.plot(b[:, 0], b[:, 1], "k.", ms=3, label="boundary (bisection, 1e-6)")
        ax.legend(fontsize=8, loc="best")
    ax.set_xlabel(sweep.params[0])
    ax.set_ylabel(sweep.params[1])
    ax.set_title(f"feasible (green) / infeasible (red), mode {sweep.mode}")
    return save_and_close(fig, path, dpi=130)
