"""The feasibility report: ``docs/feasibility-report.md`` and its figures, computed in one run.

Every number in the report comes from a result object computed by this run;
nothing is pasted.  Each section is a function ``(ctx) -> Section`` that
returns its markdown and the numbers it printed (``Section.numbers``), so a
test can compare them with the JSON output of the individual commands.
"""

from __future__ import annotations

import dataclasses
import json
import platform
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from stabcheck import __version__
from stabcheck.files import atomic_write_text, staged_tree
from stabcheck.model.conditions import CONDITIONS, MODES, condition_set
from stabcheck.model.params import PAPER_GAINS, PAPER_PLANT, Design
from stabcheck.report import sections as more
from stabcheck.report.base import Context, ReportSettings, Section, _fmt, _table
from stabcheck.report.figures import plot_sweep_1d, plot_sweep_2d
from stabcheck.search.certify import CheckResult, certify
from stabcheck.search.reduction import damping_interval_lemma3_binds
from stabcheck.search.sweep import sweep_1d, sweep_2d

# --- sections -------------------------------------------------------------------------

def section_design(ctx: Context) -> Section:
    d = ctx.design
    rows = [[k, _fmt(v)] for k, v in d.plant.as_fractions().items()]
    rows += [[k, _fmt(v)] for k, v in d.gains.as_fractions().items()]
    body = ("Section IV of the paper (D = 0.1 from d(t) = 0.1 sin 2t). The paper does not state ωx; "
            "the default ωx = 1 is used and recorded.\n\n" + _table(["parameter", "value"], rows))
    return Section("Plant and gains", body, {"plant": d.plant.as_floats(), "gains": d.gains.as_floats()})


def section_verdicts(ctx: Context) -> Section:
    rows = []
    numbers: dict[str, Any] = {}
    detail: list[str] = []
    for mode in MODES:
        ctx.progress(f"certified check, mode {mode}")
        feas = certify(ctx.design, mode, "feasibility")
        ctx.results[f"check:{mode}"] = feas
        d = feas.to_dict()
        numbers[mode] = {"verdict": d["verdict"], "min_slack": d["min_slack"],
                         "solver_min_slack": d["solver_min_slack"],
                         "infeasible_subset": d["infeasible_subset"]}
        best = None
        if feas.feasible:
            best = certify(ctx.design, mode, "decay-rate")
            bound = certify(ctx.design, mode, "bound")
            ctx.results[f"decay:{mode}"] = best
            assert best.objective_value is not None and bound.objective_value is not None
            numbers[mode]["sigma_max"] = float(best.objective_value)
            numbers[mode]["K_min"] = float(bound.objective_value)
            numbers[mode]["constants"] = best.to_dict()["constants"]
        cert = ("exact rational point" if feas.feasible else
                "exact elimination: " + feas.reduction.reason)
        rows.append([f"`{mode}`", f"**{d['verdict']}**", _fmt(d["solver_min_slack"]),
                     ", ".join(d["infeasible_subset"]) or "—", cert,
                     _fmt(numbers[mode].get("sigma_max")), _fmt(numbers[mode].get("K_min"))])
        detail.append(_mode_detail(mode, feas, best))
    body = (
        "Each verdict is certified: *feasible* comes with a rational point at which every condition holds "
        "in exact arithmetic; *infeasible* with the exact elimination of ζ, β, χ1–χ4 "
        "(`stabcheck.search.reduction`), and a smallest infeasible subset whose proper subsets each have an "
        "exactly checked point. The minimum slack is the convex program's optimum of the minimum "
        "normalised slack (see [the checker's method](checker.md)).\n\n"
        + _table(["mode", "verdict", "largest min slack", "smallest infeasible subset", "certificate",
                  "max σ", "min K"], rows)
        + "\n\n" + "\n\n".join(detail))
    return Section("Verdict in each mode", body, numbers)


def _mode_detail(mode: str, feas: CheckResult, best: CheckResult | None) -> str:
    cset = condition_set(mode)
    lines = [f"### Mode `{mode}`", "", cset.summary + ".", ""]
    lines += [f"- change from the printed text: {c}" for c in cset.changes]
    shown = best if best is not None else feas
    pc = shown.point
    lines += ["", ("Best point (maximal decay rate σ):" if best is not None else
                   "Point of largest minimum slack (some conditions fail, as they must):"), ""]
    lines.append(_table(["ζ", "β", "χ1", "χ2", "χ3", "χ4"],
                        [[f"{v.numerator}/{v.denominator} ≈ {_fmt(v)}" for v in pc.aux.as_fractions().values()]]))
    lines += ["", _table(["condition", "relation", "normalised slack", "holds"],
                         [[c.name, c.relation, _fmt(pc.slacks[c.name], 9), _fmt(pc.holds[c.name])]
                          for c in CONDITIONS])]
    if best is not None and best.constants is not None:
        c = best.constants.to_dict()
        lines += ["", _table(["ϖ", "σ1", "σ2", "σ3", "σ", "ϱ0", "K"],
                             [[_fmt(c[k]) for k in ("varpi", "sigma1", "sigma2", "sigma3", "sigma", "rho0",
                                                    "ultimate_coefficient")]])]
    if not feas.feasible:
        lines += ["", "Certificate: " + "; ".join(feas.reduction.steps) + "; " + feas.reduction.reason + "."]
        if feas.remedy is not None:
            lines += ["", f"What would make it feasible: {feas.remedy.note}."]
    return "\n".join(lines)


def section_boundaries(ctx: Context) -> Section:
    s = ctx.settings
    numbers: dict[str, Any] = {}
    parts: list[str] = []
    figures: list[str] = []
    k1_values = np.linspace(0.1, 10, s.k1_samples)
    for mode in MODES:
        ctx.progress(f"k1 sweep, mode {mode}")
        sw = sweep_1d(ctx.design.plant, ctx.design.gains, "k1", k1_values, mode)
        ctx.results[f"sweep:{mode}"] = sw
        name = f"sweep_k1_{mode}.png"
        plot_sweep_1d(sw, s.figures / name)
        figures.append(name)
        numbers[f"k1_boundary:{mode}"] = sw.boundary
        parts.append(f"- `{mode}`: boundary at k1 = "
                     + (", ".join(f"{b:.7f}" for b in sw.boundary) or "none in 0.1..10")
                     + f" ({sum(x.feasible for x in sw.samples)} of {len(sw.samples)} samples feasible) "
                     f"![k1 sweep, {mode}](figures/{name})")
    nx, ny = s.map_shape

    def feasibility_map(second: str, second_values: np.ndarray, k1_values: np.ndarray, mode: str
                        ) -> tuple[Any, str]:
        ctx.progress(f"k1 x {second} map, mode {mode}")
        result = sweep_2d(ctx.design.plant, ctx.design.gains, ("k1", second), (k1_values, second_values), mode)
        figure = f"map_k1_{second}_{mode}.png"
        plot_sweep_2d(result, s.figures / figure)
        figures.append(figure)
        return result, figure

    mp, name = feasibility_map("T", np.linspace(1, 20, ny), np.linspace(0.2, 15, nx), "sharpened")
    numbers["map_boundary"] = mp.boundary
    numbers["map_feasible_fraction"] = float(mp.feasible.mean())
    mp2, name2 = feasibility_map("c", np.geomspace(0.02, 8, ny), np.linspace(0.05, 3, nx), "paper")
    numbers["map_paper_boundary"] = mp2.boundary
    paper_set = condition_set("paper")
    omega = float(paper_set.coefficients(ctx.design.plant)[2])
    c_lo, c_hi = damping_interval_lemma3_binds(paper_set, ctx.design.plant) or (float("nan"), float("nan"))
    numbers["paper_c_interval_R_eq_1_over_omega"] = [c_lo, c_hi]
    rows = [[_fmt(t), f"{b:.7f}"] for b, t in mp.boundary]
    rows2 = [[_fmt(c), f"{b:.7f}"] for b, c in mp2.boundary]
    body = ("Along κ1 (0.1 to 10, the other gains as in the paper), with each boundary bisected to 1e-6 "
            "with exact decisions:\n\n" + "\n".join(parts)
            + f"\n\nA map of κ1 × T in `sharpened` mode ({nx} × {ny} grid, "
            f"{100 * mp.feasible.mean():.1f}% feasible):\n\n![k1 x T](figures/{name})\n\n"
            + _table(["T", "κ1 boundary"], rows)
            + f"\n\nA map of κ1 × c in `paper` mode ({nx} × {ny} grid, {100 * mp2.feasible.mean():.1f}% feasible; "
            "the damping c enters through R = min(1/ω, c/(m + c² y² C/T)), so outside "
            f"c ∈ [{c_lo:.4g}, {c_hi:.4g}] the limit 2R falls below 2/ω = {2 / omega:.4g}):\n\n"
            f"![k1 x c](figures/{name2})\n\n" + _table(["c", "κ1 boundary"], rows2))
    return Section("Feasibility boundaries", body, numbers, figures)


#: The report's sections, in order.  Each computes its results and renders them.
SECTIONS: tuple[Callable[[Context], Section], ...] = (
    section_design, section_verdicts, section_boundaries, more.section_proofs, more.section_simulation,
    more.section_sensitivity, more.section_convergence, more.section_validation, more.section_design_search,
    more.section_claims)


def build_report(settings: ReportSettings, design: Design | None = None,
                 progress: Callable[[str], None] | None = None) -> tuple[str, dict[str, Any]]:
    """Compute every section; return the markdown and the numbers by section title."""
    design = design or Design(PAPER_PLANT, PAPER_GAINS)
    settings.figures.mkdir(parents=True, exist_ok=True)
    ctx = Context(settings, design, progress or (lambda msg: None))
    start = time.monotonic()
    sections = []
    for fn in SECTIONS:
        section = fn(ctx)
        ctx.results[f"section:{section.title}"] = section.numbers
        sections.append(section)
    elapsed = time.monotonic() - start
    head = [
        "# Feasibility report: boundary control of a vibrating string with input saturation and "
        "output constraint",
        "",
        f"Generated by stabcheck {__version__} with `{settings.command}`"
        + (" (quick: short horizons, few samples)" if settings.quick else "")
        + f" in {elapsed:.0f} s (Python {platform.python_version()}). Every number below is computed "
        "by that run.",
        "",
        "Paper: IEEE Access 2020, DOI 10.1109/ACCESS.2020.2983054. The package's method notes: "
        "[checker](checker.md), [simulator](simulator.md), [proof audit and errata](errata.md), "
        "[validation](validation.md).",
        "",
        "## Contents",
        "",
    ]
    head += [f"{i}. [{s.title}](#{_anchor(s.title)})" for i, s in enumerate(sections, 1)]
    text = "\n".join(head) + "\n\n" + "\n\n".join(f"## {s.title}\n\n{s.body}" for s in sections) + "\n"
    numbers = {s.title: s.numbers for s in sections}
    numbers["_meta"] = {"version": __version__, "elapsed_s": elapsed, "quick": settings.quick}
    return text, numbers


def _anchor(title: str) -> str:
    keep = "".join(ch for ch in title.lower() if ch.isalnum() or ch in " -")
    return keep.replace(" ", "-")


def write_report(settings: ReportSettings, progress: Callable[[str], None] | None = None) -> Path:
    """Compute the report and write it: the markdown, its figures and the numbers, all or nothing.

    Everything is written into a staging folder inside ``settings.out`` and moved into place
    only when the whole report is computed (files replace their namesakes; other files in docs/
    and docs/figures/ are kept), so an interrupted run leaves the previous report as it was.
    """
    with staged_tree(settings.out) as staging:
        staged = dataclasses.replace(settings, out=staging)
        text, numbers = build_report(staged, progress=progress)
        atomic_write_text(staging / "feasibility-report.md", text)
        atomic_write_text(staged.figures / "report-numbers.json", json.dumps(numbers, indent=1, default=float))
    return settings.out / "feasibility-report.md"
