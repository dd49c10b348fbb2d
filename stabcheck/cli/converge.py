"""``python -m stabcheck converge``: the closed loop's convergence study under dt and dz refinement.

Runs dt, dt/2, dt/4; dz, dz/2, dz/4; and both halved together, reports the
differences between successive runs over their common window (tip deflection,
interval means of the input, command, Nussbaum state, field), the observed orders
and whether the result has converged, for the loop named (``--loop``).  Exit status 0 when converged, 1 when not,
2 for bad input.
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable
from typing import Any

import sim
from sim.converge import convergence_study
from stabcheck.cli.common import EXIT_FAIL, EXIT_OK, CommandError, format_number, print_json
from stabcheck.cli.limits import check_budget, check_run_options, estimate
from stabcheck.cli.progress import Progress
from stabcheck.cli.simulate import add_run_options, design_from, run_kwargs

HELP = "convergence study of the closed loop (or the free string) under dt, dz and joint refinement"

EXAMPLES = """\
examples:
  python -m stabcheck converge --free --t-end 2                  the free string: order 2 in dt and dz
  python -m stabcheck converge --omega-x 1e-6 --p0-slope 0.001   a tame closed loop
  python -m stabcheck converge --t-end 2 --perturb 20 --json     a chaotic loop: statistics of 20 perturbed runs
"""


def register(subparsers: Any, common: Callable[..., argparse.ArgumentParser]) -> None:
    parser = subparsers.add_parser("converge", parents=[common(with_mode=False)], help=HELP, description=HELP,
                                   epilog=EXAMPLES, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--free", action="store_true", help="u = 0: the string without control")
    add_run_options(parser)
    study = parser.add_argument_group("study")
    study.add_argument("--levels", type=int, default=3, help="runs per ladder (default 3: h, h/2, h/4)")
    study.add_argument("--sample-interval", type=float, default=0.01, metavar="S",
                       help="compare the runs every S seconds (default 0.01; a multiple of --dt)")
    study.add_argument("--rtol", type=float, default=1e-2,
                       help="converged when the two finest runs differ by at most rtol of each quantity's size "
                            "(default 1e-2)")
    study.add_argument("--perturb", type=int, default=0, metavar="N",
                       help="also run, at every resolution, N runs with p(z,0) perturbed by a relative "
                            "--perturb-size and report their statistics (for chaotic loops; default 0)")
    study.add_argument("--perturb-size", type=float, default=1e-9, metavar="EPS",
                       help="relative size of the perturbations (default 1e-9)")


def run(args: argparse.Namespace) -> int:

    plant, gains = design_from(args)
    check_run_options(args)
    _check_study(args)
    ladder = tuple((2.0 ** -i, 1.0) for i in range(args.levels)) + tuple((1.0, 2.0 ** -i)
                                                                         for i in range(1, args.levels))
    runs = ladder * (1 + args.perturb)
    check_budget(args, estimate(t_end=args.t_end, dt=args.dt, dz=args.dz, s=float(plant.s),
                                sample_interval=args.sample_interval, runs=runs))
    kwargs = run_kwargs(args)
    t_end = kwargs.pop("t_end")
    dt = kwargs.pop("dt")
    dz = kwargs.pop("dz")
    bar = Progress("converge", enabled=not args.quiet)
    try:
        report = convergence_study(plant, gains, dt=dt, dz=dz, levels=args.levels, t_end=t_end,
                                   sample_interval=args.sample_interval, rtol=args.rtol, free=args.free,
                                   perturbations=args.perturb, perturbation_size=args.perturb_size,
                                   progress=bar.fraction, **kwargs)
    except (sim.SimulationError, sim.StabilityError, sim.GridError) as exc:
        raise CommandError(str(exc)) from None
    finally:
        bar.close()
    if args.json:
        print_json(report.to_dict())
    else:
        print_report(report)
    return EXIT_OK if report.converged else EXIT_FAIL


#: a convergence study compares at least this many sample intervals
MIN_SAMPLES = 4


def _check_study(args: argparse.Namespace) -> None:
    """The study's own options: rtol in (0, 1), a positive perturbation size, enough samples."""
    if not (math.isfinite(args.rtol) and 0 < args.rtol < 1):
        raise CommandError(f"--rtol = {args.rtol!r} must lie in (0, 1)")
    if not (math.isfinite(args.perturb_size) and 0 < args.perturb_size <= 1e-2):
        raise CommandError(f"--perturb-size = {args.perturb_size!r} must lie in (0, 0.01]")
    interval = args.sample_interval
    if not (math.isfinite(interval) and interval > 0):
        raise CommandError(f"--sample-interval = {interval!r} must be a positive number of seconds")
    if args.t_end < MIN_SAMPLES * interval:
        raise CommandError(f"--t-end = {args.t_end:g} s holds fewer than {MIN_SAMPLES} sample intervals of "
                           f"--sample-interval {interval:g} s: too short to call anything converged; "
                           "lengthen --t-end or shorten --sample-interval")
    ratio = interval / args.dt
    if abs(ratio - round(ratio)) > 1e-9 * ratio:
        raise CommandError(f"--sample-interval = {interval:g} must be a multiple of --dt = {args.dt:g}")


def print_report(report: Any) -> None:
    print(f"{report.loop} loop")
    for ladder in report.ladders:
        print(f"refinement in {ladder.parameter}: {', '.join(f'{v:g}' for v in ladder.values)}")
        for run in ladder.runs:
            print(f"  run dt={run['dt']:g} dz={run['dz']:g}: {run['verdict_code']}, stopped at "
                  f"t = {run['stop_time']:.6g} s ({run['stop_reason']}), max |p(s,t)| = "
                  f"{run['max_abs_boundary_deflection']:.6g}, max |ub| = {run['max_abs_ub']:.3g}")
        orders = ladder.observed_orders()
        print(f"  {'quantity':<9} {'size':>10}  successive max differences  (observed orders)")
        for name, diffs in ladder.differences.items():
            print(f"  {name:<9} {ladder.scales[name]:>10.3g}  {', '.join(format_number(d, 3) for d in diffs):<26}  "
                  f"({', '.join(format_number(o, 3) for o in orders[name])})")
    print(report.summary)
