"""Figures of a :class:`stabcheck.validation.result.ValidationResult` (matplotlib, Agg backend).

Consumes the result object only: max_z |p(z,t)| against the (61) envelope and B, H(t)
against (55)/(56), |p(s,t)| against B, and each check's relative margin over time with
its error estimate (the band where the verdict is undecided).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from stabcheck.report.plotting import pyplot, save_and_close

__all__ = ["plot_validation", "FIGURES"]

#: file names written by :func:`plot_validation`
FIGURES = ("bound61.png", "lyapunov55.png", "constraint.png", "margins.png")


def plot_validation(result: Any, directory: str | Path) -> list[Path]:
    """Write the figures of ``result`` to ``directory``; returns the paths written."""
    plt = pyplot()
    out = Path(directory)
    out.mkdir(parents=True, exist_ok=True)
    s = result.series
    t = s["t"]
    B = float(result.design.gains.B)
    title = f"mode {result.mode}" + ("" if result.choice.valid else " (no valid constants)")
    written: list[Path] = []

    fig, ax = plt.subplots(figsize=(7, 4))
    ax.plot(t, s["max_abs_p"], label="max$_z$ |p(z,t)|")
    ax.axhline(B, color="k", linestyle=":", label="B (above it (61) is vacuous)")
    if "bound61" in s:
        ax.plot(t, s["bound61"], label="(61) with rho(t) of (56)")
        ax.plot(t, s["bound60"], "--", label="(60): sqrt(2s H/(zeta sigma1 T))")
        ax.set_yscale("log")
    _annotate(ax, f"deflection against the bound (61), {title}", "[m]")
    written.append(save_and_close(fig, out / FIGURES[0], dpi=110))

    fig, ax = plt.subplots(figsize=(7, 4))
    if "H" in s:
        ax.plot(t, s["H"], label="H(t) (31)")
        ax.plot(t, s["rhs55"], "--", label="right-hand side of (55)")
        ax.plot(t, s["rhs56"], ":", label="right-hand side of (56)")
        ax.set_yscale("symlog", linthresh=1e-3)
    else:
        ax.text(0.5, 0.5, "no valid auxiliary point:\nH and (55) are undefined", ha="center", va="center",
                transform=ax.transAxes)
    _annotate(ax, f"Lyapunov functional against (55), {title}", legend="H" in s)
    written.append(save_and_close(fig, out / FIGURES[1], dpi=110))

    fig, ax = plt.subplots(figsize=(7, 4))
    ax.plot(t, s["abs_tip"], label="|p(s,t)|")
    ax.axhline(B, color="k", linestyle="--", label="B")
    _annotate(ax, f"output constraint, {title}", "[m]")
    written.append(save_and_close(fig, out / FIGURES[2], dpi=110))

    fig, ax = plt.subplots(figsize=(7, 4))
    for name, m in result.margins.items():
        with np.errstate(divide="ignore", invalid="ignore"):
            scale = np.where(m.scale > 0, m.scale, 1.0)
            rel = np.clip(np.where(np.isfinite(m.margin), m.margin / scale, -1.0), -1.0, 1.0)
            err = np.clip(m.error / scale, 0.0, 2.0)
        line, = ax.plot(m.t, rel, label=name, lw=0.8)
        ax.fill_between(m.t, np.clip(rel - err, -1, 1), np.clip(rel + err, -1, 1), color=line.get_color(),
                        alpha=0.15, lw=0)
    ax.axhline(0.0, color="k", lw=0.8)
    _annotate(ax, f"margins over time with error bands (< 0: violated), {title}",
              "relative margin (clipped to [-1, 1])", fontsize=7, ncol=2)
    written.append(save_and_close(fig, out / FIGURES[3], dpi=110))
    return written


def _annotate(ax: Any, title: str, ylabel: str | None = None, legend: bool = True, **options: Any) -> None:
    """The time axis, the y label, the title and (with ``legend``) the legend, ``options`` passed to it."""
    ax.set_xlabel("t [s]")
    if ylabel is not None:
        ax.set_ylabel(ylabel)
    ax.set_title(title)
    if legend:
        ax.legend(**options)
