"""``python -m stabcheck design``: search for gains that are certified and whose simulated loop works.

Exit status: 0 a design meeting every requirement was found (written to --out), 1 none in the
box (the evidence printed: the nearest miss, the binding requirement, the exact statements no
gain can change; --out is not written), 2 bad input (checked before any work), 130 interrupted.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path
from typing import Any

import sim
from sim.plots import paper_figures
from stabcheck.cli.common import EXIT_FAIL, EXIT_OK, overrides_from, print_json
from stabcheck.cli.progress import Progress
from stabcheck.design.evaluate import DesignProblem, ensemble_cases
from stabcheck.design.optimise import DEFAULT_BUDGET, DesignResult, optimise
from stabcheck.design.output import design_toml, side_by_side
from stabcheck.design.problem import Requirements, SimulationPlan, parse_objective
from stabcheck.design.space import SearchSpace, parse_bounds, parse_free
from stabcheck.files import atomic_write_text, check_output_dir, check_output_file
from stabcheck.model.conditions import MODES, condition_set
from stabcheck.model.params import ParameterError, resolve_design
from stabcheck.report.plotting import pyplot, save_and_close
from stabcheck.validation.simulation import simulate_cases

HELP = "search gains certified by the chosen mode whose simulated closed loop meets stated requirements"

EXAMPLES = """\
examples:
  python -m stabcheck design --gains paper --free k1,k2,k3,k4,omega_x --out d.toml
  python -m stabcheck design --gains paper --free kappa,k1,k2,k3,k4,omega_x \\
      --bounds omega_x=1e-9:1 --bounds k3=1:1000 --objective settling=1,energy=0.2 --out d.toml
  python -m stabcheck design --gains paper --free k1,k3 --budget 60 --seed 3 --json --out d.toml
  python -m stabcheck --gains d.toml --mode sharpened          re-certify the design written

The search: CMA-ES over the free gains on a log scale (default box: each gain's base value
/100 .. x100, omega_x 1e-8 .. 1e2), each candidate rounded to 6 significant digits.  A
candidate counts as working when the mode's conditions hold exactly at a point whose smallest
normalised slack is at least --cert-margin, and on every run of the ensemble (the paper's
initial state plus --ensemble drawn ones, |p(z,0)| < --amplitude B) the continuous loop
(ROS2 for the controller states) over --t-end seconds keeps |p(s,t)| <= (1 - --barrier-margin) B,
has |p(s,t)| <= --settle-tol B on [--settle-time, t_end], saturates at most --max-saturation
of the time, keeps |x| <= --max-x and |ub| <= --max-ub uM, resolves x's phase by dt, and gives
the same verdicts, within --rtol, at dt/2.
exit status: 0 a design was found (written to --out), 1 none in the box (evidence printed,
--out not written), 2 bad input
"""


def register(sub: Any, common_parser: Any) -> None:
    parser = sub.add_parser("design", parents=[common_parser(with_mode=False)], help=HELP, description=HELP,
                            epilog=EXAMPLES, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--free", required=True, metavar="NAME,...",
                        help="the gains to search: some of kappa, k1, k2, k3, k4, omega_x")
    parser.add_argument("--bounds", action="append", default=[], metavar="NAME=LO:HI",
                        help="the box of one free gain (log scale, 0 < LO < HI); repeatable")
    parser.add_argument("--out", required=True, metavar="DESIGN.toml", help="the gains file of the design found")
    parser.add_argument("--mode", choices=MODES, default="sharpened",
                        help="condition set certified (default: sharpened)")
    parser.add_argument("--objective", default="settling", metavar="NAME[=W],...",
                        help="minimised: settling, peak, decay-rate, energy, or a weighted sum "
                             "(settling=1,energy=0.5); default settling")
    parser.add_argument("--budget", type=int, default=DEFAULT_BUDGET, metavar="N",
                        help=f"candidate evaluations (default {DEFAULT_BUDGET})")
    parser.add_argument("--popsize", type=int, default=None, metavar="P", help="CMA-ES population (default: its own)")
    parser.add_argument("--seed", type=int, default=0, metavar="S", help="seed of CMA-ES (default 0)")
    plan = parser.add_argument_group("simulation")
    d_plan = SimulationPlan()
    plan.add_argument("--t-end", type=float, default=d_plan.t_end, metavar="T",
                      help=f"horizon [s] (default {d_plan.t_end:g})")
    plan.add_argument("--ensemble", type=int, default=d_plan.drawn, metavar="N",
                      help=f"drawn initial states besides the paper's (default {d_plan.drawn})")
    plan.add_argument("--draw-seed", type=int, default=d_plan.seed, metavar="S",
                      help=f"seed of the drawn initial states (default {d_plan.seed}; fixed, so that runs with "
                           "different --seed solve the same problem)")
    plan.add_argument("--amplitude", type=float, default=d_plan.amplitude_fraction, metavar="F",
                      help=f"drawn states have max |p(z,0)| below F B (default {d_plan.amplitude_fraction:g})")
    plan.add_argument("--dt", type=float, default=d_plan.dt, metavar="DT", help=f"time step (default {d_plan.dt:g})")
    plan.add_argument("--dz", type=float, default=d_plan.dz, metavar="DZ", help=f"grid spacing (default {d_plan.dz:g})")
    req = parser.add_argument_group("requirements")
    d = Requirements()
    req.add_argument("--cert-margin", type=float, default=d.certificate_margin, metavar="M",
                     help=f"smallest normalised slack of the exact point (default {d.certificate_margin:g})")
    req.add_argument("--barrier-margin", type=float, default=d.barrier_margin, metavar="F",
                     help=f"max |p(s,t)| <= (1 - F) B (default {d.barrier_margin:g})")
    req.add_argument("--settle-tol", type=float, default=d.settle_tolerance, metavar="F",
                     help=f"settled: |p(s,t)| <= F B (default {d.settle_tolerance:g})")
    req.add_argument("--settle-time", type=float, default=d.settle_time, metavar="T",
                     help=f"settled from this time on [s] (default {d.settle_time:g})")
    req.add_argument("--max-saturation", type=float, default=d.max_saturated_fraction, metavar="F",
                     help=f"saturated at most this fraction of the time (default {d.max_saturated_fraction:g})")
    req.add_argument("--max-x", type=float, default=d.max_abs_x, metavar="X",
                     help=f"|x| bound (default {d.max_abs_x:g})")
    req.add_argument("--max-ub", type=float, default=d.max_abs_ub, metavar="K",
                     help=f"|ub| <= K uM (default {d.max_abs_ub:g})")
    req.add_argument("--require-bound61", action="store_true",
                     help="also require R(0) of (61) at the paper's initial state below B (the theorem itself "
                          "guaranteeing the constraint); refused without a search where it is proved impossible")
    req.add_argument("--rtol", type=float, default=d.convergence_rtol, metavar="R",
                     help=f"dt/2 agreement, relative to each quantity's size (default {d.convergence_rtol:g})")
    parser.add_argument("--plots", metavar="DIR", default=None,
                        help="write the paper's Figures 2-7 for the design (or the nearest miss) and the "
                             "objective-margin trade-off")


def _problem(args: argparse.Namespace) -> DesignProblem:
    design, aux = resolve_design(args.gains, overrides_from(args))
    if aux:
        raise ParameterError("design searches gains, not auxiliary parameters; do not --set zeta, beta or chi")
    names = parse_free(args.free)
    bounds = parse_bounds(args.bounds)
    space = SearchSpace.around(design.gains, names, bounds)
    try:
        requirements = Requirements(certificate_margin=args.cert_margin, barrier_margin=args.barrier_margin,
                                    settle_tolerance=args.settle_tol, settle_time=args.settle_time,
                                    max_saturated_fraction=args.max_saturation, max_abs_x=args.max_x,
                                    max_abs_ub=args.max_ub, convergence_rtol=args.rtol,
                                    bound61_at_start=args.require_bound61)
        plan = SimulationPlan(t_end=args.t_end, dt=args.dt, dz=args.dz, drawn=args.ensemble,
                              amplitude_fraction=args.amplitude, seed=args.draw_seed)
    except ValueError as exc:
        raise ParameterError(str(exc).replace("Requirements.", "requirement ").replace("SimulationPlan.", "")) from None
    objective = parse_objective(args.objective)
    if int(args.budget) < 2:
        raise ParameterError(f"--budget {args.budget}: at least 2 evaluations")
    if args.seed < 0:
        raise ParameterError(f"--seed {args.seed}: an integer >= 0")
    if args.popsize is not None and args.popsize < 2:
        raise ParameterError(f"--popsize {args.popsize}: at least 2")
    return DesignProblem(design.plant, design.gains, space, condition_set(args.mode), requirements, plan, objective)


def run(args: argparse.Namespace) -> int:
    problem = _problem(args)
    out = check_output_file(args.out, "--out", ".toml")
    if args.plots is not None:
        check_output_dir(args.plots, "--plots")
    # one short run first, so that a refused grid (dz not dividing s, dt beyond the limit) is bad input
    sim.simulate(problem.plant, problem.base, t_end=min(problem.plan.t_end, 10 * problem.plan.dt),
                 dt=problem.plan.dt, dz=problem.plan.dz)
    progress = Progress("design", enabled=not args.quiet)
    try:
        result = optimise(problem, budget=args.budget, seed=args.seed, popsize=args.popsize,
                          progress=lambda done, total: progress(done, total))
    finally:
        progress.close()
    extra: dict[str, Any] = {}
    if result.found:
        best = result.best
        assert best is not None
        gains = problem.gains(best.values)
        header = [f"written by: python -m stabcheck design --free {','.join(problem.space.names)} "
                  f"--mode {problem.condition_set.name} --objective {problem.objective.describe()}",
                  f"certified ({problem.condition_set.name}): exact point with smallest normalised slack "
                  f"{best.certificate_margin:.6g}",
                  f"simulated: {problem.plan.size} runs, continuous loop, t_end = {problem.plan.t_end:g} s, "
                  f"dt = {problem.plan.dt:g}, dz = {problem.plan.dz:g}, converged at dt/2"]
        atomic_write_text(out, design_toml(problem.plant, gains, header))
        extra["out"] = str(out)
    else:
        extra["out"] = None
    if args.plots is not None:
        extra["plots"] = [str(p) for p in _figures(result, Path(args.plots))]
    data = result.to_dict()
    data["side_by_side"] = side_by_side(result)
    data.update(extra)
    if args.json:
        print_json(_finite(data))
    else:
        _print(result, extra)
        _print_side_by_side(data["side_by_side"])
    return EXIT_OK if result.found else EXIT_FAIL


def _finite(obj: Any) -> Any:
    """JSON-safe: non-finite floats as None."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: _finite(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_finite(v) for v in obj]
    return obj


def _figures(result: DesignResult, folder: Path) -> list[Path]:
    """Figures 2-7 of the paper's initial state for the design (or the nearest miss), and the trade-off."""
    problem = result.problem
    chosen = result.best if result.best is not None else result.best_found
    written: list[Path] = []
    if problem.plan.include_paper_case:
        case = ensemble_cases(problem.plant, problem.plan)[0]
        design = problem.design(chosen.values)
        settings = problem.settings()
        controlled = simulate_cases(design, [case], settings)[0].trajectory
        free = sim.simulate(problem.plant, design.gains, free=True, t_end=settings.t_end, dt=settings.dt,
                            dz=settings.dz, store_every=settings.store_every)
        written += list(dict.fromkeys(paper_figures(controlled, free, folder)))
    rows = result.tradeoff()
    fig, ax = pyplot().subplots(figsize=(6, 4))
    if rows:
        for working, colour, label in ((False, "0.6", "fails a requirement"), (True, "tab:green", "works")):
            pts = [r for r in rows if r["working"] == working]
            ax.scatter([r["certificate_margin"] for r in pts], [r["objective"] for r in pts], s=14, c=colour,
                       label=label)
        front = sorted((r for r in rows if r["front"]), key=lambda r: r["certificate_margin"])
        ax.plot([r["certificate_margin"] for r in front], [r["objective"] for r in front], "k--", lw=0.8,
                label="front (working)" if any(r["working"] for r in rows) else "front (all simulated)")
        ax.legend(fontsize=8)
    ax.set_xlabel("certificate margin (smallest normalised slack)")
    ax.set_ylabel(f"objective: {problem.objective.describe()}")
    ax.set_title("trade-off along the search (simulated candidates)", fontsize=9)
    written.append(save_and_close(fig, folder / "design_tradeoff.png"))
    return written


def _fmt(x: Any, spec: str = ".4g") -> str:
    if x is None:
        return "-"
    if isinstance(x, float) and not math.isfinite(x):
        return "never"
    return format(x, spec) if isinstance(x, (int, float)) else str(x)


def _print(result: DesignResult, extra: dict[str, Any]) -> None:
    p = result.problem
    plan, req = p.plan, p.requirements
    print(f"design search: mode {p.condition_set.name}, free {', '.join(p.space.names)}; objective "
          f"{p.objective.describe()}")
    print("  box (log scale): " + ", ".join(f"{n} in [{lo:g}, {hi:g}]"
                                            for n, (lo, hi) in zip(p.space.names, p.space.bounds, strict=True)))
    print(f"  simulation: continuous loop, t_end = {plan.t_end:g} s, dt = {plan.dt:g}, dz = {plan.dz:g}; ensemble: "
          f"{'the paper state + ' if plan.include_paper_case else ''}{plan.drawn} drawn (draw seed {plan.seed}, "
          f"|p(z,0)| < {plan.amplitude_fraction:g} B); verdicts re-run at dt/2")
    print(f"  requirements: certificate margin >= {req.certificate_margin:g}; "
          f"|p(s,t)| <= {1 - req.barrier_margin:g} B; "
          f"|p(s,t)| <= {req.settle_tolerance:g} B on [{req.settle_time:g} s, t_end]; saturated <= "
          f"{req.max_saturated_fraction:g} of the time; |x| <= {req.max_abs_x:g}; |ub| <= {req.max_abs_ub:g} uM; "
          f"converged at dt/2 within {req.convergence_rtol:g}")
    print(f"  CMA-ES: {len(result.history)} evaluations in {result.generations} generations (population "
          f"{result.popsize}, seed {result.seed}), {result.seconds:.1f} s; stop: {result.stop}")
    print("  stages: " + ", ".join(f"{k} {v}" for k, v in sorted(result.stage_counts().items())))
    chosen = result.best if result.best is not None else result.best_found
    print()
    print("FOUND a design meeting every requirement" if result.found else
          f"NO design in the box meets every requirement; binding: {result.binding}"
          + (" (proved for the whole box, no search run)" if result.proved_binding else ""))
    print("  " + ("design" if result.found else "nearest miss") + ": "
          + ", ".join(f"{k} = {v:g}" for k, v in chosen.values.items())
          + f"; certificate margin {_fmt(chosen.certificate_margin)}; objective {_fmt(chosen.objective)}")
    for c in chosen.checks:
        print(f"    {'ok  ' if c.met else 'FAIL'} {c.name:<11} {_fmt(c.value):>10} (limit {_fmt(c.limit)}): "
              f"{c.description}")
    if chosen.runs:
        print(f"    {'run':<8} {'max|p(s,t)|':>11} {'settle [s]':>10} {'saturated':>9} {'max|x|':>9} {'max|ub|/uM':>10}"
              f" {'energy':>8}  resolved")
        for r in chosen.runs:
            print(f"    {r.label:<8} {_fmt(r.max_abs_boundary_deflection):>11} {_fmt(r.settling_time):>10} "
                  f"{_fmt(r.saturated_fraction, '.3f'):>9} {_fmt(r.max_abs_x):>9} {_fmt(r.max_abs_ub_over_uM):>10} "
                  f"{_fmt(r.input_energy):>8}  {r.resolved}")
        for r in result.free_string:
            print(f"    {'u = 0 ' + r.label:<8} {_fmt(r.max_abs_boundary_deflection):>11} {_fmt(r.settling_time):>10} "
                  f"{'(free string, same initial state and disturbance)':>40}")
    conv = chosen.convergence if chosen.convergence is not None else result.nearest_miss_refinement
    if conv is not None:
        print("    dt/2: " + ("every run and every verdict (met or not) the same at dt/2" if conv.converged else
                              "NOT converged: " + "; ".join(conv.problems)))
    b = result.baseline
    print(f"  base gains: stage {b.stage}, binding {b.binding}, certificate margin {_fmt(b.certificate_margin)}")
    if not result.found:
        rates = result.requirement_rates()
        if rates:
            print("  requirements met by the simulated candidates: "
                  + ", ".join(f"{n} {v['met']}/{v['simulated']}" for n, v in rates.items()))
    for sentence in result.proved_unmeetable():
        print(f"  proved: {sentence}")
    if extra.get("out"):
        print(f"written: {extra['out']} (re-certify: python -m stabcheck --gains {extra['out']} --mode "
              f"{p.condition_set.name})")
    elif not result.found:
        print("--out not written: no design met every requirement")
    for path in extra.get("plots", []):
        print(f"plot: {path}")


def _print_side_by_side(table: dict[str, Any]) -> None:
    names = list(table["columns"])
    cols = [table["columns"][n] for n in names]
    print(f"\n{table['title']}: " + " vs ".join(names))
    rows = (("certified", "certified", ""), ("certificate margin", "certificate_margin", ".4g"),
            ("R(0) of (61) [m]", "bound61_t0", ".4g"), ("max |p(s,t)| [m]", "max_abs_boundary_deflection", ".4g"),
            ("worst settling [s]", "worst_settling_time", ".4g"),
            ("worst saturated", "worst_saturated_fraction", ".3f"),
            ("max |x|", "max_abs_x", ".4g"), ("works", "working", ""))
    for label, key, spec in rows:
        print(f"  {label:<20} " + "  ".join(f"{_fmt(c.get(key), spec) if spec else str(c.get(key)):>14}" for c in cols))
