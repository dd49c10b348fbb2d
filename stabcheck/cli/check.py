"""``python -m stabcheck [check] --gains paper``: the certified verdict for one design."""

from __future__ import annotations

import argparse
import sys
from fractions import Fraction
from typing import Any

from stabcheck.cli import spec_check
from stabcheck.cli.common import EXIT_ERROR, EXIT_FAIL, EXIT_OK, format_number, overrides_from, print_json
from stabcheck.model.conditions import CONDITIONS, ConditionSet, check_point, condition_set, mode_warnings
from stabcheck.model.constants import LemmaConstants
from stabcheck.model.params import AUX_FIELDS, Auxiliary, ParameterError, resolve_design
from stabcheck.search.certify import OBJECTIVES, CertificationError, CheckResult, certify, mode_constants

EXAMPLES = """\
examples:
  python -m stabcheck --gains paper                      the paper's gains, conditions as printed
  python -m stabcheck --gains paper --mode corrected     conditions sound for every string length
  python -m stabcheck --gains paper --mode sharpened     the audit's tighter, still valid, conditions
  python -m stabcheck --gains paper --set k1=1.5         the paper's gains with kappa1 = 1.5
  python -m stabcheck --gains paper --set k1=1.5 --objective decay-rate --json
  python -m stabcheck --gains my.toml                    plant and gains from a TOML file
  python -m stabcheck --gains paper --set k1=1.5 --set zeta=0.1 --set beta=0.05 \\
      --set chi1=0.3 --set chi2=2 --set chi3=5 --set chi4=0.5    check one given point exactly

The verdict is the exact elimination's; the convex program adds the max-min margin
(a solver failure loses only that, and the output says so).
exit status: 0 feasible, 1 infeasible, 2 bad input
"""


def register(sub: Any, common_parser: Any) -> None:
    parser = sub.add_parser(
        "check", parents=[common_parser(with_mode=True)],
        help="certified verdict on conditions (44)-(51) and Lemma 3 (default command)",
        description="Search the auxiliary parameters zeta, beta, chi1..chi4 by convex programming "
                    "and issue a certified verdict: a rational point checked exactly, or an exact "
                    "infeasibility certificate with an irreducible infeasible subset.",
        epilog=EXAMPLES, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--objective", choices=OBJECTIVES, default="feasibility",
                        help="what the search optimises: the minimum normalised slack (feasibility), "
                             "the decay rate sigma of (54) (decay-rate), or the coefficient K of "
                             "rho0 in (61) as t -> oo (bound); default: feasibility")
    spec_check.add_arguments(parser)


def run(args: argparse.Namespace) -> int:
    if args.spec is not None:
        return spec_check.run(args, render)
    args.mode = spec_check.builtin_mode(args.mode)
    design, aux_values = resolve_design(args.gains, overrides_from(args))
    cset = condition_set(args.mode)
    if aux_values:
        missing = [n for n in AUX_FIELDS if n not in aux_values]
        if missing:
            raise ParameterError(f"checking a given point needs all of {', '.join(AUX_FIELDS)}; "
                                 f"missing {', '.join(missing)}")
        return _check_given_point(args, design, cset, Auxiliary(**aux_values))
    try:
        result = certify(design, cset, args.objective)
    except CertificationError as exc:  # an exact point contradicting the elimination: a bug, no verdict
        print(f"stabcheck: error: {exc}", file=sys.stderr)
        return EXIT_ERROR
    if args.json:
        print_json(result.to_dict())
    else:
        print(render(result))
    return EXIT_OK if result.feasible else EXIT_FAIL


def _check_given_point(args: argparse.Namespace, design: Any, cset: ConditionSet, aux: Auxiliary) -> int:

    pc = check_point(cset, design.plant, design.gains, aux)
    consts = LemmaConstants.at(cset.values(design.plant, design.gains, aux)) if pc.ok else None
    payload = {
        "mode": cset.name, "verdict": "feasible" if pc.ok else "infeasible at this point",
        "min_slack": float(pc.min_slack), "slacks": {n: float(s) for n, s in pc.slacks.items()},
        "holds": pc.holds, "point": aux.to_dict(),
        "constants": None if consts is None else consts.to_dict(),
        "infeasible_subset": [], "note": "a given point: only this point was checked, no search",
        "raw_exact": {n: f"{r.numerator}/{r.denominator}" for n, r in pc.raw.items()},
        "mode_constants": mode_constants(cset, design.plant), "design": design.to_dict(),
    }
    if args.json:
        print_json(payload)
    else:
        lines = [_header(design, cset), "", "given point: " + _point_line(aux), "",
                 _slack_table(pc.slacks, pc.raw, pc.holds), ""]
        lines.append("verdict: FEASIBLE at this point (exact rational check)" if pc.ok else
                     "verdict: this point FAILS " + ", ".join(pc.failing())
                     + " (no search was run; drop the --set zeta=... options to search)")
        if consts is not None:
            lines += ["", _constants_table(consts)]
        print("\n".join(lines))
    return EXIT_OK if pc.ok else EXIT_FAIL


def _point_line(aux: Auxiliary) -> str:
    return "  ".join(f"{k}={format_number(v)}" for k, v in aux.as_fractions().items())


def _header(design: Any, cset: ConditionSet) -> str:
    plant = "  ".join(f"{k}={format_number(v)}" for k, v in design.plant.as_fractions().items())
    gains = "  ".join(f"{k}={format_number(v)}" for k, v in design.gains.as_fractions().items())
    lines = [f"plant  ({design.source}): {plant}", f"gains  ({design.source}): {gains}",
             f"mode: {cset.name} -- {cset.summary}"]
    C, y, omega = cset.coefficients(design.plant)
    lines.append(f"  constants: C = {format_number(C)}, y = {format_number(y)}, omega = {format_number(omega)} "
                 "(exact values in --json)")
    lines += [f"  change: {c}" for c in cset.changes]
    lines += [f"  WARNING: {w}" for w in mode_warnings(cset, design.plant)]
    return "\n".join(lines)


def _slack_table(slacks: dict[str, Fraction], raw: dict[str, Fraction], holds: dict[str, bool]) -> str:
    rows = [f"{'condition':<10} {'rel':<3} {'normalised slack':>17} {'raw value':>14}  status  formula"]
    for c in CONDITIONS:
        if c.name not in slacks:
            continue
        status = "ok" if holds[c.name] else "FAILS"
        rows.append(f"{c.name:<10} {c.relation:<3} {float(slacks[c.name]):>17.9g} "
                    f"{float(raw[c.name]):>14.6g}  {status:<6}  {c.formula}")
    return "\n".join(rows)


def _constants_table(consts: LemmaConstants) -> str:
    d = consts.to_dict()
    names = {"varpi": "varpi (33)", "phi1": "phi1 (35)", "phi2": "phi2 (35)", "sigma1": "sigma1 (36)",
             "sigma2": "sigma2 (36)", "sigma3": "sigma3 (53)", "sigma": "sigma (54)",
             "rho0": "rho0 (51)", "ultimate_coefficient": "K = 2s/(zeta sigma1 T sigma) (61)"}
    return "constants at this point:\n" + "\n".join(f"  {names[k]:<36} {v:.9g}" for k, v in d.items())


def render(result: CheckResult) -> str:
    """The human-readable report of a :class:`CheckResult`."""
    pc = result.point
    lines = [_header(result.design, result.condition_set), f"objective: {result.objective}", ""]
    lines.append(("best point" if result.feasible else "reference point (some conditions fail, as they must)")
                 + f" (rational; {result.point_source}): " + _point_line(pc.aux))
    lines += ["", _slack_table(pc.slacks, pc.raw, pc.holds), ""]
    lines.append("slacks are normalised: each condition divided by a positive constant of the plant and "
                 "gains (see stabcheck.model.conditions); > 0 (>= 0 for >=) means satisfied.")
    if result.solver_min_slack is not None:
        lines.append(f"largest achievable minimum slack (convex program, lifted exact reformulation): "
                     f"{result.solver_min_slack:.9g}")
    else:
        lines.append(f"largest achievable minimum slack: unavailable ({result.solver.error})")
    lines.append("")
    red = result.reduction
    if result.feasible:
        lines.append(f"verdict: FEASIBLE in mode '{result.mode}'")
        lines.append(f"certificate: the exact elimination ({red.reason}), and the rational point above, "
                     "at which every condition holds in exact arithmetic (fractions.Fraction); minimum "
                     f"slack {float(pc.min_slack):.9g}")
        if result.constants is not None:
            lines += ["", _constants_table(result.constants)]
        if result.objective != "feasibility" and result.objective_value is not None:
            label = "decay rate sigma" if result.objective == "decay-rate" else "ultimate coefficient K"
            o = result.outer_search or {}
            opt = result.optimum
            side = "sup sigma <=" if result.objective == "decay-rate" else "inf K >="
            lines.append(f"\noptimised {label} = {float(result.objective_value):.12g} (exact at the point)")
            if opt is not None:
                lines.append(f"  {side} {float(opt.bound):.12g} (relative gap {opt.relative_gap:.2g}; "
                             f"branch and bound over varpi, {opt.intervals} intervals, bound checked "
                             f"{'exactly' if opt.bound_exact else 'in floating point'})")
            solver = o.get("solver_value")
            lines.append("  convex program at the same varpi: "
                         + (f"{solver:.12g}" if solver is not None else f"unavailable ({o.get('solver_error')})"))
    else:
        lines.append(f"verdict: INFEASIBLE in mode '{result.mode}' -- no zeta, beta, chi1..chi4 satisfy "
                     "(44)-(51) and Lemma 3 with these plant parameters and gains")
        lines.append("certificate (exact elimination of the auxiliary parameters, rational arithmetic):")
        lines += [f"  {s}" for s in red.steps]
        lines.append(f"  {red.reason}")
        if result.iis is not None:
            lines.append("")
            lines.append("smallest infeasible subset: " + ", ".join(result.iis.names))
            lines.append(f"  certificate: {result.iis.certificate.reason}")
            for dropped, aux in result.iis.witnesses.items():
                where = "no exact witness found" if aux is None else _point_line(aux)
                lines.append(f"  without {dropped}: feasible, e.g. {where}")
        if result.remedy is not None:
            rm = result.remedy
            lines.append("")
            lines.append(f"what would make it feasible: conditions {', '.join(rm.binding)} bind; {rm.note}")
            lines.append(f"  ({rm.gain} is the gain whose feasible range is nearest its current value "
                         f"{float(rm.current):g})")
        elif result.iis is not None:
            lines.append("no single gain among k1, k2, k3 makes it feasible with the others fixed")
        if result.mode == "paper":
            lines.append("")
            lines.append("note: the paper states that its gains satisfy (44)-(51); with these numbers they "
                         "cannot, for any choice of the auxiliary parameters.")
    lines += [f"note: {n}" for n in result.notes]
    return "\n".join(lines)
