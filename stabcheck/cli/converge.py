"""``python -m stabcheck converge``: the closed loop's convergence study under dt and dz refinement.

Runs dt, dt/2, dt/4; dz, dz/2, dz/4; and both halved together, reports the
differences between successive runs over their common window (tip deflection,
interval means of the input, command, Nussbaum state, field), the observed orders
and whether the result has converged, for the loop named (``--loop``).  Exit status 0 when converged, 1 when not,
2 for bad input.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable
from typing import Any

import sim
from sim.converge import convergence_study
from stabcheck.cli.common import EXIT_FAIL, EXIT_OK, CommandError, print_json
from stabcheck.cli.simulate import ProgressBar, add_run_options, design_from, run_kwargs

HELP = "convergence study of the closed loop (or the free string) under dt, dz and joint refinement"


def register(subparsers: Any, common: Callable[..., argparse.ArgumentParser]) -> None:
    parser = subparsers.add_parser("converge", parents=[common(with_mode=False)], help=HELP, description=HELP)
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
    kwargs = run_kwargs(args)
    t_end = kwargs.pop("t_end")
    dt = kwargs.pop("dt")
    dz = kwargs.pop("dz")
    bar = ProgressBar("converge", enabled=not args.quiet)
    try:
        report = convergence_study(plant, gains, dt=dt, dz=dz, levels=args.levels, t_end=t_end,
                                   sample_interval=args.sample_interval, rtol=args.rtol, free=args.free,
                                   perturbations=args.perturb, perturbation_size=args.perturb_size,
                                   progress=bar, **kwargs)
    except (sim.SimulationError, sim.StabilityError, sim.GridError) as exc:
        raise CommandError(str(exc)) from None
    finally:
        bar.close()
    if args.json:
        print_json(report.to_dict())
    else:
        print_report(report)
    return EXIT_OK if report.converged else EXIT_FAIL


def _fmt(value: float | None) -> str:
    return "-" if value is None else f"{value:.3g}"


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
            print(f"  {name:<9} {ladder.scales[name]:>10.3g}  {', '.join(_fmt(d) for d in diffs):<26}  "
                  f"({', '.join(_fmt(o) for o in orders[name])})")
    print(report.summary)
