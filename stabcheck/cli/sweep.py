"""``python -m stabcheck sweep``: certified verdicts along one or two parameters."""

from __future__ import annotations

import argparse
from typing import Any

from stabcheck.cli.common import EXIT_OK, overrides_from, print_json
from stabcheck.cli.progress import Progress
from stabcheck.files import FIGURE_SUFFIXES, check_output_file
from stabcheck.model.conditions import condition_set
from stabcheck.model.params import ParameterError, resolve_design
from stabcheck.report.figures import plot_sweep_1d, plot_sweep_2d
from stabcheck.search.sweep import SWEEPABLE, parse_range, sweep_1d, sweep_2d

EXAMPLES = """\
examples:
  python -m stabcheck sweep --gains paper --param k1 --range 0.1:10:100
  python -m stabcheck sweep --gains paper --param k1 --range 0.1:10:100 --json --plot k1.png
  python -m stabcheck sweep --gains paper --mode sharpened --param k1 --range 0.5:15:60 \\
      --param T --range 1:20:40 --plot k1_T.png

Each verdict is the exact elimination's (vectorised: floats only where their
rounding cannot change the sign); each boundary is bisected to 1e-6 with exact
decisions.  --no-margins skips the convex program's max-min slack per sample
(verdicts only: thousands per second).  A failure at one sample is reported
with it and never loses the sweep.
exit status: 0 done, 2 bad input
"""


def register(sub: Any, common_parser: Any) -> None:
    parser = sub.add_parser(
        "sweep", parents=[common_parser(with_mode=True)],
        help="certified verdicts along one or two parameters, boundaries by bisection",
        description="Sweep one parameter (or two, for a map) and report the certified verdict at each "
                    "value and every feasibility boundary.",
        epilog=EXAMPLES, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--param", action="append", required=True, choices=SWEEPABLE,
                        help="parameter to sweep (give twice for a 2-D map)")
    parser.add_argument("--range", dest="ranges", action="append", required=True,
                        metavar="START:STOP:COUNT", help="values of the matching --param (inclusive)")
    parser.add_argument("--plot", metavar="FILE.png", help="draw the sweep to this file (.png, .pdf or .svg)")
    parser.add_argument("--no-margins", dest="margins", action="store_false",
                        help="verdicts only: do not run the convex program for each sample's max-min slack")


def run(args: argparse.Namespace) -> int:

    if len(args.param) != len(args.ranges):
        raise ParameterError("give one --range for each --param")
    if len(args.param) > 2:
        raise ParameterError("at most two --param (a 2-D map)")
    design, aux = resolve_design(args.gains, overrides_from(args))
    if aux:
        raise ParameterError("sweep searches the auxiliary parameters; do not --set zeta, beta or chi")
    ranges = [parse_range(r) for r in args.ranges]
    if args.plot is not None:
        check_output_file(args.plot, "--plot", FIGURE_SUFFIXES)
    cset = condition_set(args.mode)
    progress = Progress("sweep", enabled=not args.quiet)
    if len(args.param) == 1:
        result = sweep_1d(design.plant, design.gains, args.param[0], ranges[0], cset, progress, args.margins)
        if args.plot is not None:
            plot_sweep_1d(result, args.plot)
        if args.json:
            print_json(result.to_dict())
        else:
            print(f"mode: {args.mode}; sweep of {result.param} over {len(result.values)} values "
                  f"({result.values[0]:g} .. {result.values[-1]:g}); other parameters from {args.gains}")
            print(f"{result.param:>12}  verdict     solver min slack  exact min slack")
            for s in result.samples:
                exact = "" if s.exact_min_slack is None else f"{s.exact_min_slack:.6g}"
                solver = "" if s.solver_min_slack is None else f"{s.solver_min_slack:.6g}"
                print(f"{s.value:>12.6g}  {'feasible' if s.feasible else 'infeasible':<10}  "
                      f"{solver:>16}  {exact}" + (f"  ({s.error})" if s.error else ""))
            n = sum(s.feasible for s in result.samples)
            print(f"\n{n} of {len(result.samples)} values feasible")
            print("boundaries (bisection to 1e-6): "
                  + (", ".join(f"{b:.7f}" for b in result.boundary) or "none in this range"))
    else:
        result2 = sweep_2d(design.plant, design.gains, (args.param[0], args.param[1]),
                           (ranges[0], ranges[1]), cset, progress, args.margins)
        if args.plot is not None:
            plot_sweep_2d(result2, args.plot)
        if args.json:
            print_json(result2.to_dict())
        else:
            n = int(result2.feasible.sum())
            print(f"mode: {args.mode}; map of {args.param[0]} x {args.param[1]}: "
                  f"{n} of {result2.feasible.size} grid points feasible")
            for b0, b1 in result2.boundary:
                print(f"  boundary: {args.param[0]} = {b0:.7f} at {args.param[1]} = {b1:.6g}")
            for failure in result2.failures:
                print(f"  at {args.param[0]} = {failure.values[0]:g}, {args.param[1]} = {failure.values[1]:g}: "
                      f"no margin ({failure.error}); the verdict stands")
    if args.plot and not args.json:
        print(f"plot written to {args.plot}")
    return EXIT_OK
