"""Report sections that draw on the proof audit, the simulator and the validation.

Importing this module registers the sections with :mod:`stabcheck.report`, in
report order, after the checker's own sections.
"""

from __future__ import annotations

from typing import Any

from .report import Context, Section, _fmt, _table, register_section

SIM_DEFAULTS = "Δz = 0.05, Δt = 1e-4, x(0) = 0, ub(0) = 0, ωx = 1, p(z,0) = 0.1 z, ṗ(z,0) = 0, d = 0.1 sin 2t"


def _monitor_row(label: str, m: dict[str, Any]) -> list[Any]:
    return [label, _fmt(m["max_abs_boundary_deflection"]), _fmt(m["first_breach_time"]),
            _fmt(m["max_abs_u"]), _fmt(m["max_abs_ub"], 3), f"{_fmt(m['x_min'], 3)} .. {_fmt(m['x_max'], 3)}",
            m["u_sign_changes"], _fmt(m["saturated_fraction"], 4), _fmt(m["t_end_reached"])]


MONITOR_HEADER = ["run", "max \\|p(s,t)\\|", "first breach of B [s]", "max \\|u\\|", "max \\|ub\\|",
                  "x range", "sign changes of u", "time saturated", "horizon reached"]


@register_section
def section_proofs(ctx: Context) -> Section:
    import proofs

    ctx.progress("proof audit (sympy)")
    steps = proofs.run_audit()
    counts = proofs.summary()
    rows = [[f"`{r.step}`", f"**{r.status.value}**" if r.status.value != "verified" else r.status.value,
             r.reason.replace("|", "\\|")] for r in steps]
    flagged = [r for r in steps if r.status.value != "verified"]
    body = ("Every step of Section III re-derived by computation (`python -m proofs`): identities simplified "
            "to zero with sympy, inequalities certified as explicit sums of nonnegative terms, every error "
            "backed by a counterexample that a test evaluates. The misprints and errors, with the printed "
            "form, the evidence and the corrected form, are in [the errata](errata.md).\n\n"
            + ", ".join(f"{n} {k}" for k, n in counts.items()) + ".\n\n"
            + _table(["step", "status", "reason"], rows)
            + "\n\nNot verified: " + "; ".join(f"{r.step} ({r.status.value})" for r in flagged) + ".")
    return Section("Proof audit", body, {"counts": counts,
                                         "status": {r.step: r.status.value for r in steps}})


@register_section
def section_simulation(ctx: Context) -> Section:
    import sim
    from sim.monitors import compute_monitors
    from sim.plots import paper_figures

    s = ctx.settings
    plant, gains = ctx.design.plant, ctx.design.gains
    ctx.progress(f"simulation, free and controlled, {s.t_end:g} s")
    free = sim.simulate(plant, gains, free=True, t_end=s.t_end)
    controlled = sim.simulate(plant, gains, t_end=s.t_end)
    ctx.results["sim:free"], ctx.results["sim:controlled"] = free, controlled
    m_free, m_ctrl = compute_monitors(free).to_dict(), compute_monitors(controlled).to_dict()
    written = paper_figures(controlled, free, s.figures)
    names = [p.name for p in written]
    figs = "\n".join(f"![{n}](figures/{n})" for n in names)
    rows = [_monitor_row("free (u = 0)", m_free), _monitor_row("controlled", m_ctrl)]
    body = (f"The closed loop as printed, with the paper's gains over {s.t_end:g} s ({SIM_DEFAULTS}; "
            "[the simulator](simulator.md) states the scheme, its order and how p̈′(s,t) is obtained).\n\n"
            + _table(MONITOR_HEADER, rows)
            + f"\n\nVerdict, free: {m_free['verdict']}\n\nVerdict, controlled: {m_ctrl['verdict']}\n\n"
            + "The paper's Figures 2-7 as this simulator draws them, with the Nussbaum state and gain:\n\n"
            + figs)
    return Section("Simulation of the closed loop", body,
                   {"free": m_free, "controlled": m_ctrl, "t_end": s.t_end}, names)


@register_section
def section_sensitivity(ctx: Context) -> Section:
    import sim
    from sim.monitors import compute_monitors

    s = ctx.settings
    plant, gains = ctx.design.plant, ctx.design.gains
    cases: list[tuple[str, dict[str, Any]]] = (
        [(f"ωx = {w:g}", {"omega_x": w}) for w in (0.01, 0.1, 10.0)]
        + [(f"x(0) = {x:g}", {"x0": x}) for x in (-3.0, 1.0, 5.0)]
        + [(f"ub(0) = {u:g}", {"ub0": u}) for u in (-0.1, 0.1)]
        + [("controller knows d", {"controller_uses_d": True}),
           ("p̈′(s,t) by backward difference", {"pddot_estimate": "difference"})])
    if s.quick:
        cases = cases[::3]
    rows, numbers = [], {}
    for label, kwargs in cases:
        ctx.progress(f"sensitivity: {label}")
        m = compute_monitors(sim.simulate(plant, gains, t_end=s.t_end, **kwargs)).to_dict()
        numbers[label] = m
        rows.append(_monitor_row(label, m))
    breached = sum(m["first_breach_time"] is not None for m in numbers.values())
    body = ("The paper does not state ωx, x(0) or ub(0), nor how the controller obtains p̈′(s,t). Each row "
            f"changes one of them from the defaults ({SIM_DEFAULTS}):\n\n" + _table(MONITOR_HEADER, rows)
            + f"\n\n{breached} of {len(numbers)} variants reach the constraint |p(s,t)| = B within "
            f"{s.t_end:g} s.")
    return Section("Sensitivity to what the paper leaves unstated", body, numbers)


@register_section
def section_convergence(ctx: Context) -> Section:
    from sim.converge import convergence_study

    s = ctx.settings
    plant, gains = ctx.design.plant, ctx.design.gains
    rows, numbers = [], {}
    for label, free in (("free string", True), ("closed loop", False)):
        ctx.progress(f"convergence study, {label}")
        report = convergence_study(plant, gains, free=free, t_end=s.t_end,
                                   perturbations=0 if (free or s.quick) else 8)
        d = report.to_dict()
        numbers[label] = {"converged": d["converged"], "verdict_codes": d["verdict_codes"],
                          "verdicts_agree": d["verdicts_agree"]}
        rows.append([label, "**yes**" if d["converged"] else "**no**", ", ".join(d["verdict_codes"]),
                     d["summary"].replace("\n", "<br>").replace("|", "\\|")])
    body = ("Each run repeated with Δt, Δt/2, Δt/4 (Δz fixed) and Δz, Δz/2, Δz/4 (Δt fixed); the verdict "
            "says plainly whether the compared quantities (p(s,t), u, ub, x, the field) agree and shrink "
            "(`python -m stabcheck converge --gains paper`).\n\n"
            + _table(["run", "converged", "monitor verdict of each run", "what the study reports"], rows)
            + "\n\nA closed loop whose pointwise trajectories do not converge can still have a verdict "
            "that does not depend on the resolution; the column of monitor verdicts shows whether it does.")
    return Section("Convergence under refinement", body, numbers)
