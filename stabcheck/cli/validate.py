"""``python -m stabcheck validate``: the theorem's inequalities on simulated trajectories."""

from __future__ import annotations

import argparse
import json
import math
import shlex
from dataclasses import replace
from pathlib import Path
from typing import Any

from stabcheck.cli.common import (EXIT_FAIL, EXIT_OK, EXIT_UNDECIDED, CommandError, format_number, overrides_from,
                                  print_json)
from stabcheck.cli.progress import Progress
from stabcheck.files import check_output_dir
from stabcheck.model.params import AUX_FIELDS, Design, ParameterError, resolve_design, to_fraction
from stabcheck.report.validation_figures import plot_validation
from stabcheck.validation.cases import Case, paper_case
from stabcheck.validation.draw import draw_cases, fresh_seed
from stabcheck.validation.falsify import DEFAULT_OPTIMISER, OPTIMISERS, falsify
from stabcheck.validation.point import choose_point, resolve_conditions
from stabcheck.validation.result import ValidationResult
from stabcheck.validation.runner import validate_case
from stabcheck.validation.simulation import REFUSALS, RunSettings
from stabcheck.validation.summary import ExamplesSummary, summarise_examples
from stabcheck.validation.verdicts import HOLDS, VIOLATED

#: the simulator's defaults (each written once, in sim.SimSettings)
DEFAULTS = RunSettings()

EXAMPLES = """\
examples:
  python -m stabcheck validate --gains paper                    paper mode: no valid constants exist
  python -m stabcheck validate --gains paper --mode sharpened   the full Lyapunov checks
  python -m stabcheck validate --gains paper --set k1=1.5 --json
  python -m stabcheck validate --gains paper --mode sharpened --point \\
      zeta=0.1,beta=0.05,chi1=0.3,chi2=3,chi3=40,chi4=0.3          another auxiliary point
  python -m stabcheck validate --gains paper --search 100       falsification (dual annealing)
  python -m stabcheck validate --gains paper --examples 50      50 drawn cases (seed 0), summarised
  python -m stabcheck validate --gains paper --replay 0.5,0.1,...   replay a case vector (or JSON)
  python -m stabcheck validate --gains paper --set B=0.2 --p0-scale 0.5   p(z,0) = 0.05 z, said so
  python -m stabcheck validate --gains paper --mode sharpened --plot figures/

Checks: |p(s,t)| < B, |u| <= uM (57), ub and x bounded; with a valid auxiliary point also
(36), (54), (55), (56), (60) and (61).  Each check's verdict: holds (its margin exceeds its
error estimate at every instant), violated (the margin is below minus its error estimate and
refinement, dt and dz halved twice and compared at the same instant, confirms it), or
undecided (anything else: a margin inside its error estimate, a violation that refinement
neither confirms nor dismisses, or one whose refined run stops before reaching it).
The default case is Section IV's p(z,0) = 0.1 z, d(t) = 0.1 sin(2t); a design on which it
violates |p(s,0)| < B or |d| <= D is refused (exit 2) unless --p0-scale rescales p(z,0).
exit status: 0 every check that applies holds, 1 a check is violated, 3 none is violated but
some check is undecided, 2 bad input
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
    sim.add_argument("--t-end", type=float, default=DEFAULTS.t_end, help=f"horizon [s] (default {DEFAULTS.t_end:g})")
    sim.add_argument("--dt", type=float, default=DEFAULTS.dt, help=f"time step [s] (default {DEFAULTS.dt:g})")
    sim.add_argument("--dz", type=float, default=DEFAULTS.dz, help=f"grid spacing [m] (default {DEFAULTS.dz:g})")
    sim.add_argument("--store-every", type=int, default=DEFAULTS.store_every, metavar="K",
                     help=f"store every K-th level; H' is differenced over K dt (default {DEFAULTS.store_every})")
    sim.add_argument("--controller-uses-d", action="store_true",
                     help="let the controller's p_tt'(s,t) estimate use the true d(t)")
    sim.add_argument("--no-disturbance", action="store_true",
                     help="d(t) = 0 instead of the paper's 0.1 sin(2t) (for the default case)")
    sim.add_argument("--p0-scale", type=float, default=1.0, metavar="F",
                     help="multiply p(z,0) by F (the one explicit rescaling of the initial deflection; printed "
                          "and stored; default 1)")
    sim.add_argument("--pddot", "--pddot-estimate", dest="pddot_estimate", choices=("model", "difference"),
                     default="model",
                     help="how the controller obtains p_tt'(s,t) in (20) (default model)")
    val = parser.add_argument_group("validation")
    val.add_argument("--point", metavar="zeta=..,beta=..,chi1=..,...",
                     help="the auxiliary point (all of zeta beta chi1..chi4) instead of the certified optimum")
    val.add_argument("--objective", choices=("decay-rate", "feasibility", "bound"), default="decay-rate",
                     help="which certified optimum is the default point (default decay-rate)")
    val.add_argument("--no-refine", action="store_true",
                     help="do not refine violations (they stay 'undecided': a violation needs refinement)")
    val.add_argument("--no-convergence", action="store_true",
                     help="do not attach the simulator's convergence study to a refined run")
    val.add_argument("--replay", metavar="VECTOR|JSON|FILE",
                     help="the case to run: a case vector (comma-separated), a case as JSON, or a "
                          "--json output file of a search (its worst case)")
    val.add_argument("--search", type=int, metavar="N", help="falsification: N simulations of a global search")
    val.add_argument("--optimiser", "--optimizer", dest="optimiser", default=DEFAULT_OPTIMISER,
                     choices=OPTIMISERS, help=f"search method (default {DEFAULT_OPTIMISER}; random is the baseline)")
    val.add_argument("--target", action="append", metavar="CHECK",
                     help="search: minimise only this check's relative margin, e.g. '(54)' (repeatable; "
                          "default every check that applies except the saturation)")
    val.add_argument("--seed", type=int, default=None,
                     help="seed of the search and of the --examples draw (default 0; with --profile thorough a "
                          "fresh seed, printed)")
    val.add_argument("--examples", type=int, metavar="N",
                     help="validate N drawn cases and summarise (the same cases for the same seed and N)")
    val.add_argument("--profile", choices=("ci", "thorough"), default="ci",
                     help="--examples draw: ci uses --seed (default 0), thorough a fresh seed unless --seed is "
                          "given; either way the seed is printed and stored (default ci)")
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
                                 ("--velocity-scale", args.velocity_scale, 0.1), ("--p0-scale", args.p0_scale, 1.0)):
        if value != default:
            parts += [flag, repr(value)]
    if args.objective != "decay-rate":
        parts += ["--objective", args.objective]
    if args.controller_uses_d:
        parts.append("--controller-uses-d")
    if args.pddot_estimate != "model":
        parts += ["--pddot", args.pddot_estimate]
    return " ".join(shlex.quote(p) for p in parts)


def exit_status(status: str) -> int:
    """0 holds, 1 violated, 3 undecided."""
    return EXIT_OK if status == HOLDS else EXIT_FAIL if status == VIOLATED else EXIT_UNDECIDED


def run(args: argparse.Namespace) -> int:
    modes = [x for x in ("search", "examples", "replay") if getattr(args, x) is not None]
    if len(modes) > 1:
        raise CommandError("give at most one of --search, --examples and --replay")
    if args.store_every < 1:
        raise CommandError("--store-every must be a positive integer")
    if not 0.0 < args.margin < 1.0:
        raise CommandError("--margin must lie in (0, 1)")
    if not (math.isfinite(args.p0_scale) and args.p0_scale >= 0):
        raise CommandError("--p0-scale must be a finite number >= 0")
    if args.plot is not None:
        check_output_dir(args.plot, "--plot")
    design, aux_values = resolve_design(args.gains, overrides_from(args))
    if args.omega_x is not None:
        design = Design(design.plant, design.gains.replace(omega_x=args.omega_x), design.source)
    point = dict(aux_values)
    if args.point:
        point.update(_parse_point(args.point))
    try:
        settings = RunSettings(t_end=args.t_end, dt=args.dt, dz=args.dz, store_every=args.store_every,
                               controller_uses_d=args.controller_uses_d, pddot_estimate=args.pddot_estimate)
    except ValueError as exc:
        raise CommandError(str(exc).replace("RunSettings.", "--").replace("_", "-")) from None
    conditions = resolve_conditions(args.mode)
    prefix = _replay_prefix(args)
    try:
        choice = choose_point(design, conditions, point or None, args.objective)
        if args.examples is not None:
            summary = _examples(args, design, choice, settings, prefix)
            if args.json:
                print_json(summary.to_dict())
            else:
                print(render_examples(summary))
            return exit_status(summary.status)
        result = _single(args, design, choice, settings, prefix)
    except REFUSALS as exc:
        raise CommandError(str(exc)) from None
    if args.plot is not None:
        plot_validation(result, args.plot)
    if args.json:
        print_json(result.to_dict())
    else:
        print(render(result))
    return exit_status(result.status)


def _single(args: argparse.Namespace, design: Design, choice: Any, settings: RunSettings,
            prefix: str) -> ValidationResult:
    """The search's worst case, a replayed case, or the default case, validated with refinement."""
    convergence = not args.no_convergence
    if args.search is not None:
        progress = Progress("search", enabled=not args.quiet)
        found = falsify(design, choice, settings, args.search, optimiser=args.optimiser,
                        seed=0 if args.seed is None else args.seed, margin=args.margin,
                        velocity_scale=args.velocity_scale, replay_prefix=prefix,
                        targets=tuple(args.target) if args.target else None, convergence=convergence,
                        progress=progress)
        return found.result()
    if args.replay is not None:
        case = _load_case(args.replay, args.margin, args.velocity_scale)
        if args.p0_scale != 1.0:
            case = replace(case, deflection_factor=args.p0_scale)
        return validate_case(design, choice, case, settings, refine=not args.no_refine, convergence=convergence)
    case = replace(paper_case(float(design.plant.s)), x0=float(args.x0),
                   ub0_fraction=float(args.ub0) / float(design.gains.uM), deflection_factor=args.p0_scale)
    if args.no_disturbance:
        case = replace(case, disturbance=replace(case.disturbance, level=0.0))
    result = validate_case(design, choice, case, settings, refine=not args.no_refine, convergence=convergence)
    return replace(result, replay=prefix + (f" --x0 {args.x0!r}" if args.x0 else "")
                   + (f" --ub0 {args.ub0!r}" if args.ub0 else "")
                   + (" --no-disturbance" if args.no_disturbance else ""))


def _examples(args: argparse.Namespace, design: Design, choice: Any, settings: RunSettings,
              prefix: str) -> ExamplesSummary:
    if args.examples < 1:
        raise CommandError(f"--examples needs a positive count, got {args.examples}")
    seed = args.seed if args.seed is not None else (fresh_seed() if args.profile == "thorough" else 0)
    cases = [replace(c, deflection_factor=args.p0_scale) for c in
             draw_cases(args.examples, seed, margin=args.margin, velocity_scale=args.velocity_scale)]
    progress = Progress("examples", enabled=not args.quiet)
    return summarise_examples(design, choice, cases, settings, seed=seed, profile=args.profile,
                              refine=not args.no_refine, replay_prefix=prefix, progress=progress)


def render(result: ValidationResult) -> str:
    """The human-readable report of a :class:`stabcheck.validation.result.ValidationResult`."""
    d = result.design
    ch = result.choice
    run = result.run
    lines = [f"design ({d.source}): " + "  ".join(f"{k}={float(v):g}" for k, v in
                                                  {**d.plant.as_fractions(), **d.gains.as_fractions()}.items()),
             f"mode: {result.mode}"]
    if ch.valid and ch.aux is not None and ch.constants is not None:
        lines.append(f"auxiliary point ({ch.source}): "
                     + "  ".join(f"{k}={float(v):.6g}" for k, v in ch.aux.as_fractions().items()))
        consts = ch.constants.to_dict()
        lines.append("constants: " + "  ".join(f"{k}={consts[k]:.6g}" for k in
                                               ("varpi", "sigma1", "sigma2", "sigma3", "sigma", "rho0")))
    else:
        lines.append(f"NO VALID LYAPUNOV CONSTANTS: {ch.reason}")
        lines.append("only the checks that need no constants are made: |p(s,t)| < B, |u| <= uM, ub and x bounded")
    if result.initial is not None:
        lines.append(result.initial.sentence())
    lines.append(f"run: t_end={run['t_end']:g} s, dt={run['dt']:g}, dz={run['dz']:g}, stored every "
                 f"{run['store_every']} levels; omega_x={run['omega_x']:g}; "
                 f"{run['stop_reason']} at t = {run['stop_time']:.6g} s")
    lines.append("")
    lines.append(f"{'check':<12} {'margin':>12} {'error est.':>11} {'relative':>10} {'worst t':>9} {'worst z':>8}  "
                 "verdict")
    for c in result.checks:
        lines.append(f"{c.name:<12} {format_number(c.margin):>12} {format_number(c.error_estimate):>11} "
                     f"{format_number(c.relative_margin):>10} {format_number(c.worst_time):>9} "
                     f"{format_number(c.worst_z):>8}  {c.verdict}")
    lines.append("")
    lines += [f"  {c.name}: {c.verdict}: {c.reason}" for c in result.checks if c.applicable]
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
                     f"smallest relative margin {format_number(w['margin'])} in {w['check']} ({w['verdict']})")
        lines.append("worst case parameters: " + ", ".join(f"{k}={v:.6g}" for k, v in w["parameters"].items()))
    if result.replay:
        lines.append("")
        lines.append(f"replay: {result.replay}")
    lines.append("")
    status = result.status
    if status == HOLDS:
        lines.append("verdict: every check that applies HOLDS (exit status 0)")
    elif status == VIOLATED:
        lines.append("verdict: VIOLATED: " + ", ".join(c.name for c in result.failed) + " (exit status 1)")
    else:
        lines.append("verdict: UNDECIDED: " + ", ".join(c.name for c in result.undecided)
                     + f" (no check is violated; exit status {EXIT_UNDECIDED})")
    return "\n".join(lines)


def render_examples(summary: ExamplesSummary) -> str:
    """The human-readable summary of ``--examples``."""
    lines = [f"mode: {summary.choice.mode}; {summary.examples} drawn cases (seed {summary.seed}, profile "
             f"{summary.profile}); {summary.passed_examples} pass every check that applies"]
    if not summary.choice.valid:
        lines.append(f"NO VALID LYAPUNOV CONSTANTS: {summary.choice.reason}")
    lines.append(f"{'check':<12} {'holds':>6} {'undec.':>6} {'cand.':>6} {'worst rel. margin':>18} {'example':>8}  "
                 "worst candidate after refinement -> verdict")
    for e in summary.checks:
        lines.append(f"{e.name:<12} {e.holds:>6} {e.undecided:>6} {e.candidates:>6} "
                     f"{format_number(e.worst_relative_margin):>18} {format_number(e.worst_example):>8}  "
                     f"{e.worst_example_verdict or '-'} -> {e.verdict}")
    lines.append("(cand.: a violation beyond the error estimate on the base run, refined only for the worst case)")
    lines.append("")
    for k, cmd in summary.replays.items():
        lines.append(f"replay example {k}: {cmd}")
    lines.append("")
    status = summary.status
    lines.append(f"verdict: {status.upper()} (exit status {exit_status(status)})")
    return "\n".join(lines)
