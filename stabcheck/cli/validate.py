"""``python -m stabcheck validate``: the theorem's inequalities on simulated trajectories."""

from __future__ import annotations

import argparse
import json
import math
import shlex
from dataclasses import replace
from pathlib import Path
from typing import Any

from sim import Grid
from sim.scheme import check_stability
from stabcheck.cli.common import EXIT_FAIL, EXIT_OK, CommandError, overrides_from, print_json
from stabcheck.cli.progress import Progress
from stabcheck.model.params import AUX_FIELDS, Design, ParameterError, resolve_design, to_fraction
from stabcheck.report.validation_figures import plot_validation
from stabcheck.validation.cases import Case, draw_cases, paper_case
from stabcheck.validation.falsify import falsify
from stabcheck.validation.validate import (
    NOT_APPLICABLE,
    RunSettings,
    choose_point,
    validate_case,
    validate_many,
)

EXAMPLES = """\
examples:
  python -m stabcheck validate --gains paper                    paper mode: no valid constants exist
  python -m stabcheck validate --gains paper --mode sharpened   the full Lyapunov checks
  python -m stabcheck validate --gains paper --set k1=1.5 --json
  python -m stabcheck validate --gains paper --mode sharpened --point \\
      zeta=0.1,beta=0.05,chi1=0.3,chi2=3,chi3=40,chi4=0.3          another auxiliary point
  python -m stabcheck validate --gains paper --search 100       falsification (dual annealing)
  python -m stabcheck validate --gains paper --examples 50      hypothesis-drawn cases, summarised
  python -m stabcheck validate --gains paper --replay 0.5,0.1,...   replay a case vector (or JSON)
  python -m stabcheck validate --gains paper --mode sharpened --plot figures/

Checks: |p(s,t)| < B, |u| <= uM (57), ub and x bounded; with a valid auxiliary point also
(36), (54), (55), (56), (60) and (61).  A violated inequality is re-run with dt and dz halved
and called a counterexample only if the violation survives.
exit status: 0 every check that applies holds, 1 a check fails, 2 bad input
"""


def register(sub: Any, common_parser: Any) -> None:
    parser = sub.add_parser(
        "validate", parents=[common_parser(with_mode=True)],
        help="validate (36), (54)-(56), (60), (61), the constraint and the saturation on simulations",
        description="Simulate the closed loop and check the theorem's inequalities along the trajectory, "
                    "each with a signed margin, its worst instant and a verdict; or search for the "
                    "worst case (--search) or summarise hypothesis-drawn cases (--examples).",
        epilog=EXAMPLES, formatter_class=argparse.RawDescriptionHelpFormatter)
    sim = parser.add_argument_group("simulation")
    sim.add_argument("--omega-x", type=float, metavar="W", help="Nussbaum gain omega_x (25) (default: gains)")
    sim.add_argument("--x0", type=float, default=0.0, help="x(0), the Nussbaum state (default 0)")
    sim.add_argument("--ub0", type=float, default=0.0, help="ub(0), the command (default 0)")
    sim.add_argument("--t-end", type=float, default=20.0, help="horizon [s] (default 20)")
    sim.add_argument("--dt", type=float, default=1e-4, help="time step [s] (default 1e-4)")
    sim.add_argument("--dz", type=float, default=0.05, help="grid spacing [m] (default 0.05)")
    sim.add_argument("--store-every", type=int, default=10, metavar="K",
                     help="store every K-th level; H' is differenced over K dt (default 10)")
    sim.add_argument("--controller-uses-d", action="store_true",
                     help="let the controller's p_tt'(s,t) estimate use the true d(t)")
    sim.add_argument("--no-disturbance", action="store_true",
                     help="d(t) = 0 instead of the paper's 0.1 sin(2t) (for the default case)")
    sim.add_argument("--pddot", "--pddot-estimate", dest="pddot_estimate", choices=("model", "difference"), default="model",
                     help="how the controller obtains p_tt'(s,t) in (20) (default model)")
    val = parser.add_argument_group("validation")
    val.add_argument("--point", metavar="zeta=..,beta=..,chi1=..,...",
                     help="the auxiliary point (all of zeta beta chi1..chi4) instead of the certified optimum")
    val.add_argument("--objective", choices=("decay-rate", "feasibility", "bound"), default="decay-rate",
                     help="which certified optimum is the default point (default decay-rate)")
    val.add_argument("--no-refine", action="store_true",
                     help="do not re-run violations with dt and dz halved (verdicts stay 'violated')")
    val.add_argument("--replay", metavar="VECTOR|JSON|FILE",
                     help="the case to run: a case vector (comma-separated), a case as JSON, or a "
                          "--json output file of a search (its worst case)")
    val.add_argument("--search", type=int, metavar="N", help="falsification: N simulations of a global search")
    val.add_argument("--optimiser", "--optimizer", dest="optimiser", default="dual-annealing",
                     choices=("dual-annealing", "cma", "random"), help="search method (default dual-annealing)")
    val.add_argument("--target", action="append", metavar="CHECK",
                     help="search: minimise only this check's relative margin, e.g. '(54)' (repeatable; "
                          "default every check that applies except the saturation)")
    val.add_argument("--seed", type=int, default=0, help="seed of the search (default 0)")
    val.add_argument("--examples", type=int, metavar="N", help="validate N hypothesis-drawn cases and summarise")
    val.add_argument("--profile", choices=("ci", "thorough"), default="ci",
                     help="hypothesis profile of --examples (ci: derandomised; default ci)")
    val.add_argument("--margin", type=float, default=0.05,
                     help="relative margin to B of drawn/searched initial shapes (default 0.05)")
    val.add_argument("--velocity-scale", type=float, default=0.1,
                     help="velocity scale [m/s] of drawn/searched initial velocities (default 0.1)")
    val.add_argument("--plot", metavar="DIR", help="write the figures to this directory")


def _parse_point(text: str) -> dict[str, Any]:
    point: dict[str, Any] = {}
    for part in text.replace(";", ",").split(","):
        part = part.strip()
        if not part:
            continue
        if "=" not in part:
            raise ParameterError(f"--point expects NAME=VALUE pairs, got {part!r}")
        name, value = (x.strip() for x in part.split("=", 1))
        if name not in AUX_FIELDS:
            raise ParameterError(f"--point: unknown name {name!r}; names: {', '.join(AUX_FIELDS)}")
        point[name] = to_fraction(name, value)
    return point


def _looks_like_vector(text: str) -> bool:
    try:
        [float(x) for x in text.split(",") if x.strip()]
    except ValueError:
        return False
    return True


def _load_case(text: str, margin: float, velocity_scale: float) -> Any:

    data: Any = None
    stripped = text.strip()
    if stripped.startswith("{"):
        try:
            data = json.loads(stripped)
        except json.JSONDecodeError as exc:
            raise ParameterError(f"--replay: not valid JSON: {exc}") from None
    elif not _looks_like_vector(stripped) and Path(stripped).is_file():
        try:
            data = json.loads(Path(stripped).read_text())
        except json.JSONDecodeError as exc:
            raise ParameterError(f"--replay: {Path(stripped).name} is not valid JSON: {exc}") from None
    if data is None:
        try:
            vector = [float(x) for x in stripped.split(",") if x.strip()]
        except ValueError:
            raise ParameterError("--replay expects a comma-separated case vector, a case as JSON, or a "
                                 "JSON file") from None
        try:
            return Case.from_vector(vector, margin=margin, velocity_scale=velocity_scale)
        except ValueError as exc:
            raise ParameterError(f"--replay: {exc}") from None
    if isinstance(data, dict) and isinstance(data.get("worst_case"), dict):
        data = data["worst_case"].get("case") or data["worst_case"]
    if isinstance(data, dict) and "vector" in data and "shape" not in data:
        return Case.from_vector(data["vector"], margin=margin, velocity_scale=velocity_scale)
    if isinstance(data, dict) and isinstance(data.get("case"), dict):
        data = data["case"]
    try:
        return Case.from_dict(data)
    except ValueError as exc:
        raise ParameterError(f"--replay: {exc}") from None


def _replay_prefix(args: argparse.Namespace) -> str:
    """The command line that reproduces the design and the run settings of ``args``."""
    parts = ["python", "-m", "stabcheck", "validate", "--gains", args.gains, "--mode", args.mode]
    for text in args.overrides:
        parts += ["--set", text]
    if args.point:
        parts += ["--point", args.point]
    if args.omega_x is not None:
        parts += ["--omega-x", repr(args.omega_x)]
    for flag, value, default in (("--t-end", args.t_end, 20.0), ("--dt", args.dt, 1e-4), ("--dz", args.dz, 0.05),
                                 ("--store-every", args.store_every, 10), ("--margin", args.margin, 0.05),
                                 ("--velocity-scale", args.velocity_scale, 0.1)):
        if value != default:
            parts += [flag, repr(value)]
    if args.objective != "decay-rate":
        parts += ["--objective", args.objective]
    if args.controller_uses_d:
        parts.append("--controller-uses-d")
    if args.pddot_estimate != "model":
        parts += ["--pddot", args.pddot_estimate]
    return " ".join(shlex.quote(p) for p in parts)


def run(args: argparse.Namespace) -> int:

    modes = [x for x in ("search", "examples", "replay") if getattr(args, x) is not None]
    if len(modes) > 1:
        raise CommandError("give at most one of --search, --examples and --replay")
    if args.store_every < 1:
        raise CommandError("--store-every must be a positive integer")
    if not 0.0 < args.margin < 1.0:
        raise CommandError("--margin must lie in (0, 1)")
    design, aux_values = resolve_design(args.gains, overrides_from(args))
    if args.omega_x is not None:
        design = Design(design.plant, design.gains.replace(omega_x=args.omega_x), design.source)
    point = dict(aux_values)
    if args.point:
        point.update(_parse_point(args.point))
    settings = RunSettings(t_end=args.t_end, dt=args.dt, dz=args.dz, store_every=args.store_every,
                           controller_uses_d=args.controller_uses_d, pddot_estimate=args.pddot_estimate)
    _check_settings(design, settings)
    choice = choose_point(design, args.mode, point or None, args.objective)
    prefix = _replay_prefix(args)

    if args.search is not None:

        progress = Progress("search", enabled=not args.quiet)
        found = falsify(design, choice, settings, args.search, optimiser=args.optimiser, seed=args.seed,
                        margin=args.margin, velocity_scale=args.velocity_scale, replay_prefix=prefix,
                        targets=tuple(args.target) if args.target else None,
                        progress=progress)
        result = replace(found.validation, worst_case=found.to_dict(), replay=found.replay_command)
    elif args.examples is not None:
        return _run_examples(args, design, choice, settings)
    else:
        if args.replay is not None:
            case = _load_case(args.replay, args.margin, args.velocity_scale)
        else:
            case = replace(paper_case(), x0=float(args.x0), ub0_fraction=float(args.ub0) / float(design.gains.uM))
            if args.no_disturbance:
                case = replace(case, disturbance=replace(case.disturbance, level=0.0))
        result = validate_case(design, choice, case, settings, refine=not args.no_refine)
        if args.replay is None:
            result = replace(result, replay=prefix + (f" --x0 {args.x0!r}" if args.x0 else "")
                             + (f" --ub0 {args.ub0!r}" if args.ub0 else "")
                             + (" --no-disturbance" if args.no_disturbance else ""))
    if args.plot:

        plot_validation(result, args.plot)
    if args.json:
        print_json(result.to_dict())
    else:
        print(render(result))
    return EXIT_OK if result.passed else EXIT_FAIL


def _check_settings(design: Design, settings: Any) -> None:

    for name in ("t_end", "dt", "dz"):
        value = getattr(settings, name)
        if not (math.isfinite(value) and value > 0):
            raise CommandError(f"--{name.replace('_', '-')} must be a positive number, got {value!r}")
    try:

        pf = design.plant.as_floats()
        check_stability(Grid(pf["s"], settings.dz), pf["m"], pf["T"], pf["M"], settings.dt)
        check_stability(Grid(pf["s"], settings.dz / 2), pf["m"], pf["T"], pf["M"], settings.dt / 2)
    except ValueError as exc:
        raise CommandError(str(exc)) from None


def _fmt(x: Any) -> str:
    if x is None:
        return "-"
    x = float(x)
    return f"{x:.6g}" if math.isfinite(x) else str(x)


def render(result: Any) -> str:
    """The human-readable report of a :class:`stabcheck.validation.validate.ValidationResult`."""
    d = result.design
    ch = result.choice
    run = result.run
    lines = [f"design ({d.source}): " + "  ".join(f"{k}={float(v):g}" for k, v in
                                                  {**d.plant.as_fractions(), **d.gains.as_fractions()}.items()),
             f"mode: {result.mode}"]
    if ch.valid:
        lines.append(f"auxiliary point ({ch.source}): "
                     + "  ".join(f"{k}={float(v):.6g}" for k, v in ch.aux.as_fractions().items()))
        c = ch.constants.to_dict()
        lines.append("constants: " + "  ".join(f"{k}={c[k]:.6g}" for k in
                                               ("varpi", "sigma1", "sigma2", "sigma3", "sigma", "rho0")))
    else:
        lines.append(f"NO VALID LYAPUNOV CONSTANTS: {ch.reason}")
        lines.append("only the checks that need no constants are made: |p(s,t)| < B, |u| <= uM, ub and x bounded")
    lines.append(f"run: t_end={run['t_end']:g} s, dt={run['dt']:g}, dz={run['dz']:g}, stored every "
                 f"{run['store_every']} levels; omega_x={run['omega_x']:g}, x0={run['x0']:g}, ub0={run['ub0']:g}; "
                 f"{run['stop_reason']} at t = {run['stop_time']:.6g} s")
    lines.append("")
    lines.append(f"{'check':<12} {'margin':>12} {'relative':>10} {'worst t':>9} {'worst z':>8}  verdict")
    for c in result.checks:
        lines.append(f"{c.name:<12} {_fmt(c.margin):>12} {_fmt(c.relative_margin):>10} {_fmt(c.worst_time):>9} "
                     f"{_fmt(c.worst_z):>8}  {c.verdict}")
    details = [(c.name, c.detail) for c in result.checks
               if c.detail and c.verdict not in ("not applicable",) and (c.fails or "refined" in c.detail
                                                                         or c.name.endswith("bounded"))]
    if details:
        lines.append("")
        lines += [f"  {name}: {text}" for name, text in details]
    if result.bound61 is not None:
        b = result.bound61
        lines.append("")
        lines.append(f"bound (61): R(0) = {b['t0']:.6g} m, over the horizon {b['min']:.6g} .. {b['max']:.6g} m "
                     f"(t -> oo with rho = rho0 and no H(0): {b['ultimate']:.6g} m)")
    for note in result.notes:
        lines.append(f"note: {note}")
    conv = (result.refinement or {}).get("convergence")
    if conv:
        lines.append("simulator's convergence study of this run (dt and dz ladders, 2 levels): "
                     + conv["summary"].replace("\n", "\n  "))
    if result.worst_case is not None:
        w = result.worst_case
        lines.append("")
        lines.append(f"falsification ({w['optimiser']}, seed {w['seed']}, {w['evaluations']} simulations): "
                     f"smallest relative margin {_fmt(w['margin'])} in {w['check']} ({w['verdict']})")
        lines.append("worst case parameters: " + ", ".join(f"{k}={v:.6g}" for k, v in w["parameters"].items()))
    if result.replay:
        lines.append("")
        lines.append(f"replay: {result.replay}")
    lines.append("")
    failed = result.failed
    lines.append("verdict: every check that applies HOLDS" if not failed else
                 "verdict: FAILS " + ", ".join(f"{c.name} ({c.verdict})" for c in failed))
    return "\n".join(lines)


def _run_examples(args: argparse.Namespace, design: Design, choice: Any, settings: Any) -> int:

    cases = draw_cases(args.examples, args.profile, margin=args.margin, velocity_scale=args.velocity_scale)
    progress = Progress("examples", enabled=not args.quiet)
    results = validate_many(design, choice, cases, settings,
                            progress=progress)
    names = [c.name for c in results[0].checks]
    summary: list[dict[str, Any]] = []
    for name in names:
        checks = [r.check(name) for r in results]
        applicable = [(c, r) for c, r in zip(checks, results, strict=False) if c.verdict != NOT_APPLICABLE]
        if not applicable:
            summary.append({"name": name, "applicable": 0, "holds": 0, "violated": 0, "worst_margin": None,
                            "worst_relative_margin": None, "worst_example": None, "verdict": NOT_APPLICABLE})
            continue
        worst_c, worst_r = min(applicable, key=lambda cr: cr[0].relative_margin
                               if math.isfinite(cr[0].relative_margin) else -math.inf)
        k = results.index(worst_r)
        violated = sum(1 for c, _ in applicable if c.fails)
        entry = {"name": name, "applicable": len(applicable), "holds": len(applicable) - violated,
                 "violated": violated, "worst_margin": worst_c.margin if math.isfinite(worst_c.margin) else None,
                 "worst_relative_margin": worst_c.relative_margin if math.isfinite(worst_c.relative_margin)
                 else None, "worst_time": worst_c.worst_time, "worst_example": k,
                 "verdict": "holds" if violated == 0 else "violated"}
        summary.append(entry)
    # refine the worst example of each violated check, once per example
    refined: dict[int, Any] = {}
    for entry in summary:
        k_worst = entry["worst_example"]
        if entry["verdict"] == "violated" and k_worst is not None and not args.no_refine:
            k = int(str(k_worst))
            if k not in refined:
                refined[k] = validate_case(design, choice, Case.from_dict(results[k].case or {}), settings,
                                           refine=True)
            entry["worst_example_verdict"] = refined[k].check(entry["name"]).verdict
    prefix = _replay_prefix(args)
    payload = {"mode": args.mode, "point": None if choice.aux is None else choice.aux.to_dict(),
               "constants_valid": choice.valid, "no_constants_reason": choice.reason,
               "constants": None if choice.constants is None else choice.constants.to_dict(),
               "examples": len(results), "profile": args.profile, "checks": summary,
               "passed_examples": sum(1 for r in results if r.passed),
               "replays": {str(k): prefix + " --replay " + shlex.quote(json.dumps(results[k].case))
                           for k in sorted({e["worst_example"] for e in summary if e["worst_example"] is not None})}}
    if args.json:
        print_json(payload)
    else:
        lines = [f"mode: {args.mode}; {len(results)} hypothesis-drawn cases (profile {args.profile}); "
                 f"{payload['passed_examples']} pass every check that applies"]
        if not choice.valid:
            lines.append(f"NO VALID LYAPUNOV CONSTANTS: {choice.reason}")
        lines.append(f"{'check':<12} {'holds':>6} {'fails':>6} {'worst rel. margin':>18} {'example':>8}  "
                     "worst example after refinement")
        for e in summary:
            lines.append(f"{e['name']:<12} {e['holds']:>6} {e['violated']:>6} {_fmt(e['worst_relative_margin']):>18} "
                         f"{_fmt(e['worst_example']):>8}  {e.get('worst_example_verdict', '')}")
        lines.append("")
        for k, cmd in payload["replays"].items():
            lines.append(f"replay example {k}: {cmd}")
        print("\n".join(lines))
    return EXIT_OK if all(e["violated"] == 0 for e in summary) else EXIT_FAIL
