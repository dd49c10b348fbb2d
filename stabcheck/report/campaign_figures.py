"""Figures of a :class:`stabcheck.campaign.summary.CampaignSummary` (matplotlib, Agg backend).

* ``margins.png``: per applicable check, the histogram of the relative margins over the
  stored cases, clipped to [-1, 1] (the outermost bins hold everything beyond), with 0
  marked (left of it the inequality fails on the unrefined run);
* ``breach_times.png``: the fraction of runs that have reached |p(s,t)| >= B by time t
  (the empirical distribution of the breach time), with a histogram of the breach times;
* ``map.png`` (gain-map campaigns): the certified verdict of every point (feasible or not)
  and, per point, whether the simulated run breached the constraint, with its breach time.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from stabcheck.campaign.summary import CampaignSummary
from stabcheck.campaign.tasks import REFUSED, slug
from stabcheck.report.plotting import pyplot, save_and_close
from stabcheck.validation.verdicts import NOT_APPLICABLE

__all__ = ["plot_campaign", "FIGURES"]

#: file names written by :func:`plot_campaign` (map.png for gain maps only)
FIGURES = ("margins.png", "breach_times.png", "map.png")


def plot_campaign(summary: CampaignSummary, directory: str | Path) -> list[Path]:
    """Write the figures of ``summary`` to ``directory``; returns the paths written."""
    plt = pyplot()
    out = Path(directory)
    out.mkdir(parents=True, exist_ok=True)
    df = summary.table
    ran = df[df["status"] != REFUSED] if not df.empty else df
    st = summary.status
    title = f"{st.kind} campaign {st.identity}, {st.stored} of {st.total} cases"
    written: list[Path] = []

    shown = [c for c in summary.checks if c.applicable]
    ncol = 3
    nrow = max(1, math.ceil(len(shown) / ncol))
    fig, axes = plt.subplots(nrow, ncol, figsize=(10, 2.4 * nrow + 0.6), squeeze=False)
    for ax in axes.flat[len(shown):]:
        ax.axis("off")
    for ax, c in zip(axes.flat, shown, strict=False):
        s = slug(c.name)
        sel = ran[ran[f"check.{s}.verdict"] != NOT_APPLICABLE]
        rel = sel[f"check.{s}.relative_margin"].to_numpy(dtype=float)
        rel = rel[np.isfinite(rel)]
        if rel.size:
            ax.hist(np.clip(rel, -1.0, 1.0), bins=np.linspace(-1.0, 1.0, 41), color="tab:blue")
        ax.set_xlim(-1.0, 1.0)
        ax.axvline(0.0, color="k", lw=0.8)
        ax.set_title(f"{c.name}: {c.holds} hold, {c.candidates} cand.", fontsize=8)
        ax.tick_params(labelsize=7)
    fig.suptitle(f"relative margins, clipped to [-1, 1] (< 0: below the inequality), {title}", fontsize=9)
    written.append(save_and_close(fig, out / FIGURES[0], dpi=110))

    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 3.6))
    t_end = float(st.spec.get("simulation", {}).get("t_end", 20.0))
    times = np.sort(ran["breach_time"].to_numpy(dtype=float)) if not ran.empty else np.zeros(0)
    times = times[np.isfinite(times)]
    runs = max(1, len(ran))
    if times.size:
        ax1.step(np.concatenate([[0.0], times, [t_end]]),
                 np.concatenate([[0.0], np.arange(1, times.size + 1) / runs, [times.size / runs]]), where="post")
        ax2.hist(times, bins=min(50, max(5, times.size // 5)), color="tab:red")
    else:
        ax1.text(0.5, 0.5, "no run reached |p(s,t)| = B", ha="center", va="center", transform=ax1.transAxes)
    ax1.set_xlim(0.0, t_end)
    ax1.set_ylim(0.0, 1.0)
    ax1.set_xlabel("t [s]")
    ax1.set_ylabel("fraction of runs breached by t")
    ax2.set_xlabel("breach time [s]")
    ax2.set_ylabel("runs")
    fig.suptitle(f"first time |p(s,t)| >= B, {summary.breach.breached} of {len(ran)} runs; {title}", fontsize=9)
    written.append(save_and_close(fig, out / FIGURES[1], dpi=110))

    if st.kind == "gain-map" and not df.empty:
        m = st.spec["map"]
        x, y = f"param.{m['x']}", (f"param.{m['y']}" if m.get("y") else None)
        fig, ax = plt.subplots(figsize=(7, 5.6))
        yy = df[y] if y else np.zeros(len(df))
        feas = df["feasible"].to_numpy(dtype=bool)
        breached = np.isfinite(df["breach_time"].to_numpy(dtype=float))
        ax.scatter(df[x][feas], yy[feas], marker="s", s=120, facecolors="none", edgecolors="tab:green",
                   label="conditions feasible (certified)")
        ax.scatter(df[x][~feas], yy[~feas], marker="s", s=120, facecolors="none", edgecolors="tab:gray",
                   label="conditions infeasible (certified)")
        sc = ax.scatter(df[x][breached], yy[breached], c=df["breach_time"][breached], cmap="viridis", s=30,
                        label="run breached |p(s,t)| = B (colour: time)")
        ax.scatter(df[x][~breached], yy[~breached], marker="+", color="k", s=30, label="no breach")
        if breached.any():
            fig.colorbar(sc, ax=ax, label="breach time [s]")
        ax.set_xlabel(m["x"])
        ax.set_ylabel(m["y"] if y else "")
        ax.margins(0.08)
        ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.13), ncol=2)
        ax.set_title(title, fontsize=9)
        written.append(save_and_close(fig, out / FIGURES[2], dpi=110))
    return written
