"""Report sections that draw on the proof audit, the simulator and the validation.

:data:`stabcheck.report.render.SECTIONS` lists them in report order, after the
checker's own sections.
"""

from __future__ import annotations

import math
from fractions import Fraction
from typing import Any

import proofs
import sim
from sim.continuous import continuous_loop
from sim.converge import convergence_study
from sim.monitors import compute_monitors
from sim.plots import paper_figures
from stabcheck.design.evaluate import DesignProblem
from stabcheck.design.optimise import optimise
from stabcheck.design.output import side_by_side
from stabcheck.design.space import SearchSpace
from stabcheck.model.conditions import condition_set
from stabcheck.model.params import Design
from stabcheck.report.base import Context, Section, _fmt, _table
from stabcheck.report.validation_figures import plot_validation
from stabcheck.validation.cases import paper_case
from stabcheck.validation.draw import draw_cases
from stabcheck.validation.falsify import falsify
from stabcheck.validation.point import choose_point
from stabcheck.validation.runner import validate_case
from stabcheck.validation.simulation import RunSettings
from stabcheck.validation.summary import summarise_examples

def _run_settings(traj: sim.Trajectory) -> str:
    """The settings of a simulated run as the report prints them (read from the run itself)."""
    p = traj.parameters
    ic = p["initial_condition"]
    return (f"Δz = {p['dz']:g}, Δt = {p['dt']:g}, x(0) = {p['x0']:g}, ub(0) = {p['ub0']:g}, "
            f"ωx = {p['omega_x']:g}, p(z,0) = {ic['p0']}, ṗ(z,0) = {ic['pdot0']}, "
            f"d = {p['disturbance']['description']}")


def _monitor_row(label: str, m: dict[str, Any]) -> list[Any]:
    return [label, _fmt(m["max_abs_boundary_deflection"]), _fmt(m["first_breach_time"]),
            _fmt(m["max_abs_u"]), _fmt(m["max_abs_ub"], 3), f"{_fmt(m['x_min'], 3)} .. {_fmt(m['x_max'], 3)}",
            m["u_sign_changes"], _fmt(m["saturated_fraction"], 4), _fmt(m["t_end_reached"])]


MONITOR_HEADER = ["run", "max |p(s,t)|", "first breach of B [s]", "max |u|", "max |ub|",
                  "x range", "sign changes of u", "time saturated", "horizon reached"]


def section_proofs(ctx: Context) -> Section:

    ctx.progress("proof audit (sympy)")
    steps = proofs.run_audit()
    counts = proofs.summary()
    rows = [[f"`{r.step}`", f"**{r.status.value}**" if r.status.value != "verified" else r.status.value,
             r.reason] for r in steps]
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


def section_simulation(ctx: Context) -> Section:
    """The free string, the continuous-time loop (its converged method) and the sampled implementation."""
    s = ctx.settings
    plant, gains = ctx.design.plant, ctx.design.gains
    ctx.progress(f"simulation: free, continuous-time loop and sampled implementation, {s.t_end:g} s")
    free = sim.simulate(plant, gains, free=True, t_end=s.t_end)
    continuous = continuous_loop(plant, gains, t_end=s.t_end)
    controlled = continuous.trajectory
    sampled = sim.simulate(plant, gains, t_end=s.t_end, loop="sampled_unchecked")
    try:
        sim.simulate(plant, gains, t_end=min(s.t_end, 0.01), loop="sampled")
        refusal = None
    except sim.StabilityError as exc:
        refusal = str(exc).split("\n")[0]
    ctx.results["sim:free"], ctx.results["sim:controlled"] = free, controlled
    m_free, m_ctrl = compute_monitors(free).to_dict(), continuous.monitors.to_dict()
    m_samp = compute_monitors(sampled).to_dict()
    written = paper_figures(controlled, free, s.figures)
    names = [p.name for p in written]
    figs = "\n".join(f"![{n}](figures/{n})" for n in names)
    rows = [_monitor_row("free (u = 0)", m_free), _monitor_row("continuous-time loop", m_ctrl),
            _monitor_row(f"sampled at Δt = {_fmt(sampled.made_with[2].dt)}, stiffness unchecked", m_samp)]
    sig = sampled.signals   # the control law at the initial state: the same whichever method follows
    first = {name: float(sig[name][0]) for name in ("gamma2", "v3", "dgamma2_dy2", "epsbar", "xdot")}
    omega_x = float(gains.omega_x)
    frequency = abs(first["xdot"]) / (2 * math.pi)
    conv = continuous.convergence
    breach = m_ctrl["first_breach_time"]
    verdict = (f"leaves |p(s,t)| < B at t = {_fmt(breach)} s" if breach is not None else
               f"keeps |p(s,t)| < B over {s.t_end:g} s (max {_fmt(m_ctrl['max_abs_boundary_deflection'])})")
    evidence = (f"converged under refinement ({conv.get('compared', 'dt halved')}"
                + (f": stops at {', '.join(_fmt(t) for t in conv['stop_times'])} s" if "stop_times" in conv else "")
                + ")" if continuous.converged else
                "NOT converged under refinement (" + "; ".join(conv.get("problems", [])) + ")")
    why = (
        "Why a special method: the control law evaluated at the initial state demands "
        f"γ2 = {first['gamma2']:.4g} N against uM = {float(gains.uM):g} N, so v3 = {first['v3']:.4g}; with "
        f"∂γ2/∂y2 = {first['dgamma2_dy2']:.4g} the robust term of (23) gives ε̄ = {first['epsbar']:.3g}, and (25) "
        f"drives the Nussbaum state at ẋ = ωx M v3 ε̄ = {first['xdot']:.3g} per second (ωx = {omega_x:g}). "
        f"N(x) = x² cos x then runs through about {frequency:.2g} cycles per second, which no time step "
        "follows.")
    body = (f"The closed loop as printed, with the paper's gains over {s.t_end:g} s ({_run_settings(sampled)}; "
            "[the simulator](simulator.md) states the schemes and their orders; "
            "[the continuous-time loop](continuous-loop.md) the fast-Nussbaum method and its evidence).\n\n"
            + _table(MONITOR_HEADER, rows)
            + f"\n\n**The continuous-time loop** (by the {continuous.method}) {verdict}; {evidence}.\n\n"
            + f"Verdict, continuous-time loop: {m_ctrl['verdict']}\n\nVerdict, free string: {m_free['verdict']}\n\n"
            + "**The sampled implementation** (explicit controller update at every step): "
            + (f"refused as a simulation of a well-posed digital loop: {refusal}. " if refusal else "")
            + f"Run regardless at Δt = {_fmt(sampled.made_with[2].dt)}, it reads: {m_samp['verdict']} "
            "(not converged in Δt or Δz; see the convergence section).\n\n"
            + why + "\n\n"
            + "The paper's Figures 2-7 for the continuous-time loop, with the Nussbaum state and gain:\n\n"
            + figs)
    first["switching_frequency"] = frequency
    return Section("Simulation of the closed loop", body,
                   {"free": m_free, "controlled": m_ctrl, "sampled_unchecked": m_samp, "t_end": s.t_end,
                    "initial_control": first, "continuous": continuous.to_dict(), "sampled_refusal": refusal},
                   names)


def section_sensitivity(ctx: Context) -> Section:

    s = ctx.settings
    plant, gains = ctx.design.plant, ctx.design.gains
    cases: list[tuple[str, dict[str, Any]]] = (
        [(f"ωx = {w:g}", {"omega_x": w}) for w in (1e-12, 1e-8, 0.01, 0.1, 10.0)]
        + [(f"x(0) = {x:g}", {"x0": x}) for x in (-3.0, 1.0, 5.0)]
        + [(f"ub(0) = {u:g}", {"ub0": u}) for u in (-0.1, 0.1)]
        + [("controller knows d", {"controller_uses_d": True}),
           ("p̈′(s,t) by backward difference", {"pddot_estimate": "difference"})])
    if s.quick:
        cases = cases[::3]
    rows, numbers = [], {}
    defaults = _run_settings(ctx.results["sim:controlled"])
    for label, kwargs in cases:
        ctx.progress(f"sensitivity: {label}")
        run = continuous_loop(plant, gains, t_end=s.t_end, **kwargs)
        m = run.monitors.to_dict()
        m["converged"], m["method"] = run.converged, run.method
        numbers[label] = m
        rows.append(_monitor_row(f"{label} ({'converged' if run.converged else 'NOT converged'})", m))
    breached = sum(m["first_breach_time"] is not None for m in numbers.values())
    settled = sum(m["converged"] for m in numbers.values())
    body = ("The paper does not state ωx, x(0) or ub(0), nor how the controller obtains p̈′(s,t). Each row "
            f"changes one of them from the defaults ({defaults}) and runs the continuous-time loop by its "
            "converged method (ROS2 where Δt resolves the controller, the fast-Nussbaum method where it cannot "
            "resolve x's phase):\n\n" + _table(MONITOR_HEADER, rows)
            + f"\n\n{breached} of {len(numbers)} variants reach the constraint |p(s,t)| = B within "
            f"{s.t_end:g} s; {settled} of {len(numbers)} runs are converged under refinement.")
    return Section("Sensitivity to what the paper leaves unstated", body, numbers)


def section_convergence(ctx: Context) -> Section:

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
                     d["summary"].replace("\n", "<br>")])
    body = ("Each run repeated with Δt, Δt/2, Δt/4 (Δz fixed) and Δz, Δz/2, Δz/4 (Δt fixed); the verdict "
            "says plainly whether the compared quantities (p(s,t), u, ub, x, the field) agree and shrink "
            "(`python -m stabcheck converge --gains paper`).\n\n"
            + _table(["run", "converged", "monitor verdict of each run", "what the study reports"], rows)
            + "\n\nA closed loop whose pointwise trajectories do not converge can still have a verdict "
            "that does not depend on the resolution; the column of monitor verdicts shows whether it does.")
    return Section("Convergence under refinement", body, numbers)


def _checks_table(result: dict[str, Any]) -> str:
    rows = [[c["name"], _fmt(c["margin"]), _fmt(c["error_estimate"]), _fmt(c["worst_time"]), f"**{c['verdict']}**"
             if c["verdict"] not in ("holds", "ok") else c["verdict"]] for c in result["checks"]]
    return _table(["check", "margin", "error estimate", "worst time [s]", "verdict"], rows)


#: the validation runs of the report: label, gain overrides, mode, and whether its figures are drawn
VALIDATION_RUNS: tuple[tuple[str, dict[str, Fraction], str, bool], ...] = (
    ("paper gains, mode paper", {}, "paper", False),
    ("paper gains, mode sharpened", {}, "sharpened", True),
    ("k1 = 1.5, mode paper", {"k1": Fraction(3, 2)}, "paper", False),
)


def _validate_command(mode: str, overrides: dict[str, Fraction], t_end: float, extra: str = "") -> str:
    """The ``validate`` command line that reproduces a run of this section."""
    sets = "".join(f" --set {k}={_fmt(v)}" for k, v in overrides.items())
    return f"python -m stabcheck validate --gains paper --mode {mode}{sets}{extra} --t-end {t_end:g}"


def section_validation(ctx: Context) -> Section:
    """The validation runs, the falsification search and the drawn cases, by the validation API
    (the same functions the ``validate`` command calls, so the same numbers)."""
    s = ctx.settings
    settings = RunSettings(t_end=s.t_end)
    parts, numbers, figures = [], {}, []
    for label, overrides, mode, draw in VALIDATION_RUNS:
        ctx.progress(f"validation: {label}")
        design = Design(ctx.design.plant, ctx.design.gains.replace(**overrides), ctx.design.source)
        choice = choose_point(design, mode)
        result = validate_case(design, choice, paper_case(float(design.plant.s)), settings)
        if draw:
            plot_validation(result, s.figures / "validation")
        out = result.to_dict()
        numbers[label] = {"status": result.status, "checks": {c["name"]: c["verdict"] for c in out["checks"]},
                          "bound61": out["bound61"], "constants_valid": out["constants_valid"]}
        text = [f"### {label}", "", f"Command: `{_validate_command(mode, overrides, s.t_end)}` (verdict "
                f"**{result.status}**).", ""]
        if not out["constants_valid"]:
            text += [f"No valid Lyapunov constants: {out['no_constants_reason']} Only the checks that need "
                     "none are made.", ""]
        else:
            text += [f"Auxiliary point: {out['point_source']}.", ""]
        text.append(_checks_table(out))
        b = out.get("bound61")
        if b:
            text += ["", f"Right-hand side of (61): {_fmt(b['t0'])} m at t = 0, between {_fmt(b['min'])} and "
                         f"{_fmt(b['max'])} m over the run (B = {_fmt(b['B'])} m): "
                         + ("vacuous at every stored instant (R(t) >= B)." if b["vacuous"] else
                            f"R(t) >= B on {100 * b['vacuous_fraction']:.1f}% of the stored instants.")]
        text += [""] + [f"- {note}" for note in out.get("notes", [])]
        parts.append("\n".join(text))
    if (s.figures / "validation").is_dir():
        figures = sorted(p.name for p in (s.figures / "validation").glob("*.png"))
        parts.append("Figures (paper gains, mode sharpened):\n\n"
                     + "\n".join(f"![{n}](figures/validation/{n})" for n in figures))
    sharpened = choose_point(ctx.design, "sharpened")
    prefix = _validate_command("sharpened", {}, s.t_end)
    ctx.progress(f"falsification search, {s.search_evaluations} simulations")
    found = falsify(ctx.design, sharpened, settings, s.search_evaluations, replay_prefix=prefix)
    worst = found.result().to_dict().get("worst_case") or {}
    numbers["falsification"] = {"status": found.result().status, "margin": worst.get("margin"),
                                "check": worst.get("check"), "verdict": worst.get("verdict"),
                                "worst_time": worst.get("worst_time"), "replay": worst.get("replay")}
    params = ", ".join(f"{k} = {_fmt(v, 4)}" for k, v in (worst.get("parameters") or {}).items())
    parts.append("### Falsification search\n\n"
                 f"A global search ({worst.get('optimiser')}, {worst.get('evaluations')} simulations) over the "
                 "initial shape, velocity, disturbance and controller initial states minimises the worst "
                 "relative margin (paper gains, mode sharpened). Worst case: check "
                 f"**{worst.get('check')}**, relative margin {_fmt(worst.get('margin'))} at t = "
                 f"{_fmt(worst.get('worst_time'))} s, verdict **{worst.get('verdict')}**.\n\n"
                 f"Parameters: {params}.\n\nReplay: `{worst.get('replay')}`")
    ctx.progress(f"drawn cases: {s.examples}")
    drawn = summarise_examples(ctx.design, sharpened, draw_cases(s.examples, 0), settings, seed=0,
                               replay_prefix=prefix)
    summary = drawn.to_dict()
    numbers["examples"] = {"status": drawn.status,
                           "checks": {c["name"]: [c["holds"], c["violated"], c["verdict"]]
                                      for c in summary["checks"]}}
    rows = [[c["name"], c["applicable"], c["holds"], c["undecided"], c["candidates"], c["violated"],
             _fmt(c["worst_margin"]), c.get("worst_example_verdict", c["verdict"])] for c in summary["checks"]]
    parts.append(f"### {summary['examples']} drawn cases (seed {summary['seed']}; "
                 f"`{prefix} --examples {s.examples}`)\n\n"
                 + _table(["check", "cases", "holds", "undecided", "violation on the base run", "violated after "
                           "refinement", "worst margin", "worst case's verdict"], rows))
    body = ("The theorem's inequalities along simulated trajectories ([validation](validation.md)): each check "
            "is a signed margin with its error estimate and worst instant; it holds when the margin exceeds "
            "the error estimate at every instant, is violated only when refinement (Δt and Δz halved twice, "
            "compared at the same instant) confirms a violation beyond it, and is undecided otherwise "
            "(`validate` exits 0, 1, 3).\n\n" + "\n\n".join(parts))
    return Section("Validation against simulation", body, numbers, figures)


#: the co-design search the report runs (python -m stabcheck design --free ...)
DESIGN_FREE = ("k1", "k2", "k3", "k4", "omega_x")


def section_design_search(ctx: Context) -> Section:
    """Gains certified by the sharpened conditions whose continuous-time loop works, or why none in the box does."""
    s = ctx.settings
    budget = s.design_budget
    space = SearchSpace.around(ctx.design.gains, DESIGN_FREE)
    problem = DesignProblem(ctx.design.plant, ctx.design.gains, space, condition_set("sharpened"))
    ctx.progress(f"co-design search, {budget} evaluations")
    result = optimise(problem, budget=budget, seed=0)
    table = side_by_side(result)
    command = f"python -m stabcheck design --gains paper --free {','.join(DESIGN_FREE)} --budget {budget} --out d.toml"
    names = list(table["columns"])
    headers = [{"base": "paper's gains", "design": "found design", "nearest_miss": "nearest miss"}.get(n, n)
               for n in names]
    keys = [("certified (sharpened)", "certified"), ("certificate margin", "certificate_margin"),
            ("every requirement met", "working"), ("binding requirement", "binding"),
            ("max |p(s,t)| [m]", "max_abs_boundary_deflection"), ("worst settling time [s]", "worst_settling_time"),
            ("worst saturated fraction", "worst_saturated_fraction"), ("max |x|", "max_abs_x"),
            ("R(0) of (61) [m]", "bound61_t0")]
    def cell(value: Any) -> str:
        return value if isinstance(value, str) else _fmt(value)

    rows = [[label] + [cell(table["columns"][n].get(key)) for n in names] for label, key in keys]
    gains_rows = [[g] + [_fmt(table["columns"][n]["gains"].get(g)) for n in names] for g in DESIGN_FREE]
    proved = table["proved"]
    body = (f"`{command}` ([the method](design.md)): CMA-ES over {', '.join(DESIGN_FREE)} (log scale, the "
            "default box), the exact sharpened certificate as a hard constraint, and the continuous-time loop "
            "simulated on the paper's initial state and drawn ones, re-run at Δt/2 for every candidate that "
            f"works. {budget} evaluations: "
            + ("a design meets every requirement." if result.found else
               f"no design in the box meets every requirement (binding: {table['binding'] or '—'}).")
            + "\n\n" + _table(["gain"] + headers, gains_rows) + "\n\n" + _table(["", *headers], rows)
            + ("\n\nProved exactly, whatever the gains:\n\n" + "\n".join(f"- {p}" for p in proved)
               if proved else ""))
    return Section(table["title"], body, {"found": result.found, "binding": table["binding"],
                                          "columns": table["columns"], "budget": budget})


def section_claims(ctx: Context) -> Section:
    """The closing table: each claim of the paper, what this package finds, and the evidence."""
    r = ctx.results
    verdicts = r["section:Verdict in each mode"]
    bounds = r["section:Feasibility boundaries"]
    audit = r["section:Proof audit"]["status"]
    sim_ = r["section:Simulation of the closed loop"]
    sens = r["section:Sensitivity to what the paper leaves unstated"]
    conv = r["section:Convergence under refinement"]
    val = r["section:Validation against simulation"]
    ctrl = sim_["controlled"]
    sharp = val["paper gains, mode sharpened"]
    breaches = sum(m["first_breach_time"] is not None for m in sens.values())

    def status(step: str) -> str:
        return audit.get(step, "not audited")

    k1b = bounds["k1_boundary:paper"]
    gains = ctx.design.gains
    B = _fmt(gains.B)
    calm = [label for label, m in sens.items() if label.startswith("ωx") and m["first_breach_time"] is None]
    pdd = next((v for k, v in audit.items() if k.startswith("Theorem 1: p")), "not audited")
    rows = [
        ["The gains of Section IV satisfy (44)-(51) (so Theorem 1 applies to them)",
         f"**No.** Verdict `{verdicts['paper']['verdict']}` as printed and `{verdicts['corrected']['verdict']}` "
         f"when corrected; smallest infeasible subset {', '.join(verdicts['paper']['infeasible_subset'])}. "
         f"With the other gains fixed, κ1 must lie below {', '.join(f'{b:.6f}' for b in k1b) or '—'} "
         f"(paper's κ1 = {_fmt(gains.k1)}). With the sharpened, still valid, conditions: "
         f"`{verdicts['sharpened']['verdict']}`.",
         "`python -m stabcheck --gains paper`; `... --mode sharpened`; `python -m stabcheck sweep --gains "
         "paper --param k1 --range 0.1:10:100`"],
        ["Lemma 3: |Hc| ≤ ϖ Hb by Lemmas 1-2 (33); (42) with ∫p² ≤ s∫p′²",
         f"(33): **{status('(33)')}**, (42): **{status('(42)')}**: Lemma 2 integrated over [0, s] gives s², "
         "not s; the printed step fails for s > π²/4. Corrected and sharpened sets in the checker.",
         "`python -m proofs`; [errata](errata.md)"],
        ["(56): H(t) ≤ H(0)e^{−σt} + ϱ/σ with a constant ϱ > 0",
         f"**{status('(56)')}**: ϱ(t) contains the Nussbaum integral, neither constant nor shown bounded. "
         "Along simulated trajectories it grows by many orders of magnitude (see the validation notes).",
         "`python -m proofs`; `python -m stabcheck validate --gains paper --mode sharpened`"],
        ["Theorem 1: p(z,t) uniformly bounded; the input and ub bounded; p″ bounded",
         f"Theorem 1: **{status('Theorem 1')}**; p″ bounded: **{pdd}**. "
         f"The continuous-time loop: max |ub| = {_fmt(ctrl['max_abs_ub'], 3)}, x in [{_fmt(ctrl['x_min'], 3)}, "
         f"{_fmt(ctrl['x_max'], 3)}] before it leaves B (ẋ at t = 0 is "
         f"{_fmt(sim_['initial_control']['xdot'], 2)} per second by the law itself); validation's ub bounded: "
         f"**{sharp['checks'].get('ub bounded')}**, x bounded: **{sharp['checks'].get('x bounded')}** "
         "(withheld where Δt does not resolve the controller).",
         "`python -m stabcheck simulate --gains paper --json`"],
        [f"Figs. 4-5: |p(s,t)| stays below B = {B} under the control",
         f"**{'No' if ctrl['first_breach_time'] is not None else 'Yes'}.** The continuous-time loop (by the "
         f"{sim_['continuous']['method']}; converged under refinement: "
         f"**{'yes' if sim_['continuous']['converged'] else 'no'}**): max |p(s,t)| = "
         f"{_fmt(ctrl['max_abs_boundary_deflection'])}, first breach {_fmt(ctrl['first_breach_time'])} s. "
         f"The sampled implementation at Δt = {_fmt(r['sim:controlled'].made_with[2].dt)} (stiffness unchecked): "
         f"first breach {_fmt(sim_['sampled_unchecked']['first_breach_time'])} s, not converged. "
         f"{breaches} of {len(sens)} variants (continuous-time loop) of the unstated ωx, x(0), ub(0), p̈′ "
         "estimate reach B "
         "(of the ωx tried, " + (", ".join(calm) if calm else "none") + " keep the tip below B). Validation's "
         f"constraint check with valid constants: **{sharp['checks'].get('constraint')}** (withheld where Δt "
         "does not resolve the controller).",
         "`python -m stabcheck simulate --gains paper`; `python -m stabcheck validate --gains paper`"],
        ["Figs. 6-7: |u| ≤ uM, with no chattering (contribution iii)",
         f"|u| ≤ uM holds by construction (max |u| = {_fmt(ctrl['max_abs_u'])}). In the continuous-time loop "
         f"the input switches between ±uM at about {_fmt(sim_['initial_control']['switching_frequency'], 2)} Hz "
         "from t = 0 (N(x)'s cycles: chattering, though a fast one); its cycle mean is saturated "
         f"{100 * ctrl['saturated_fraction']:.1f}% of the time until the run leaves B at "
         f"{_fmt(ctrl['stop_time'])} s.", "`python -m stabcheck simulate --gains paper --json`"],
        ["The simulation results are reproducible with finite differences Δz = 0.05, Δt = 1e-4",
         f"Free string converged: **{conv['free string']['converged']}**; closed loop converged: "
         f"**{conv['closed loop']['converged']}** (monitor verdicts "
         f"{', '.join(conv['closed loop']['verdict_codes'])}).",
         "`python -m stabcheck converge --gains paper`"],
        ["Bound (61) bounds the deflection",
         f"With valid constants, (61) at t = 0 allows |p| ≤ {_fmt(sharp['bound61']['t0'])} m (B = {B} m); "
         + ("it never constrains the run (vacuous at every stored instant)." if sharp["bound61"]["vacuous"] else
            f"it is vacuous on {100 * sharp['bound61']['vacuous_fraction']:.1f}% of the stored instants."),
         "`python -m stabcheck validate --gains paper --mode sharpened --json`"],
    ]
    body = _table(["claim of the paper", "what this package finds", "evidence (re-run)"], rows)
    return Section("Claims and findings", body, {"rows": len(rows)})
