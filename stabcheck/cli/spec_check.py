"""``python -m stabcheck --spec FILE.toml``: a condition spec decided exactly, by every applicable method.

The methods, combined here (the one layer that may use all of them):

* ``smt`` -- :mod:`stabcheck.search.smt`: an exact rational witness, or unsat
  from both z3 and cvc5, for any spec;
* ``convex`` -- where a mode is this paper's family (conditions (44)-(51) and
  Lemma 3 with its own C, y, omega; see
  :attr:`stabcheck.model.spec.SpecConditionSet.paper_family`): the package's
  certified search (:func:`stabcheck.search.certify.certify`, the built-in
  table, verdict and certificate) when the coefficients equal a built-in mode's,
  else the exact elimination and its witness;
* the exact elimination (:func:`stabcheck.search.reduction.decide`) is run for
  every paper-family mode, whatever ``--solver`` says, and must agree.

A verdict needs every method that ran to agree: feasible with an exact point
(re-checked on the spec's own conditions), infeasible with the elimination (for
this paper's family) and both SMT solvers (with ``--solver smt|both``); any
disagreement, timeout or unknown is "undecided" (exit status 3, no verdict).
"""

from __future__ import annotations

import argparse
from collections.abc import Callable
from dataclasses import dataclass, field
from fractions import Fraction
from pathlib import Path
from typing import Any

from stabcheck.cli.common import (EXIT_ERROR, EXIT_FAIL, EXIT_OK, EXIT_UNDECIDED, CommandError, format_number,
                                  overrides_from, print_json)
from stabcheck.model.conditions import CONDITION_SETS, MODES, ConditionSet
from stabcheck.model.params import Design, Plant, rational_entry
from stabcheck.model.spec import Spec, SpecConditionSet, SpecInstance, SpecPointCheck, builtin_spec, load_spec
from stabcheck.search import reduction, smt
from stabcheck.search.certify import CertificationError, CheckResult, certify
from stabcheck.search.programs import SolverError

SOLVERS = ("smt", "convex", "both")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The spec options of ``check``; ``--mode`` then accepts any mode a spec defines (the built-in path
    still refuses unknown modes, with exit status 2)."""
    group = parser.add_argument_group("condition spec")
    group.add_argument("--spec", metavar="FILE.toml|NAME", default=None,
                       help="decide the conditions of a spec file (docs/specs.md); NAME for a shipped one "
                            "(paper, beyond43)")
    group.add_argument("--preset", metavar="NAME", default=None,
                       help="the spec's preset of parameter values (default: the spec's default_preset)")
    group.add_argument("--solver", choices=SOLVERS, default="both",
                       help="smt: z3 + cvc5 for any spec; convex: the package's search (this paper's "
                            "conditions only); both (default): every method that applies, all must agree")
    group.add_argument("--smt-timeout", type=float, default=smt.DEFAULT_TIMEOUT, metavar="SECONDS",
                       help=f"time limit of each SMT solver call (default {smt.DEFAULT_TIMEOUT:g})")
    group.add_argument("--smt2-out", metavar="DIR", default=None,
                       help="write the SMT-LIB 2 encoding, one script per case, to DIR")
    for action in parser._actions:
        if action.dest == "mode":
            action.choices = None
            action.default = None
            action.help = (action.help or "") + "; with --spec, a mode of the spec (default: its default_mode)"


def builtin_mode(mode: str | None) -> str:
    """``--mode`` without ``--spec``: one of the built-in modes (default paper), refused as argparse would."""
    if mode is None:
        return "paper"
    if mode not in MODES:
        raise CommandError(f"argument --mode: invalid choice: {mode!r} (choose from "
                           f"{', '.join(repr(m) for m in MODES)})")
    return mode


@dataclass(frozen=True)
class SpecVerdict:
    """The combined verdict on one spec mode at one set of parameter values."""

    spec: Spec
    mode: SpecConditionSet
    preset: str | None
    instance: SpecInstance
    verdict: str                                  # feasible | infeasible | undecided
    decided_by: tuple[str, ...]
    reason: str
    point: SpecPointCheck | None = None
    point_source: str = ""
    smt_decision: smt.SmtDecision | None = None
    smt_subset: smt.InfeasibleSubset | None = None
    elimination: reduction.Reduction | None = None
    builtin: CheckResult | None = None
    builtin_mode: str | None = None
    notes: tuple[str, ...] = field(default=())

    def to_dict(self) -> dict[str, Any]:
        return {
            "spec": self.spec.to_dict(), "file": self.spec.file, "mode": self.mode.to_dict(),
            "preset": self.preset,
            "parameters": {k: rational_entry(v) for k, v in self.instance.parameters.items()},
            "verdict": self.verdict, "decided_by": list(self.decided_by), "reason": self.reason,
            "point": None if self.point is None else self.point.to_dict(), "point_source": self.point_source,
            "smt": None if self.smt_decision is None else self.smt_decision.to_dict(),
            "infeasible_subset": [] if self.smt_subset is None else list(self.smt_subset.names),
            "infeasible_subset_certificate": None if self.smt_subset is None else self.smt_subset.to_dict(),
            "elimination": None if self.elimination is None else self.elimination.to_dict(),
            "builtin_mode": self.builtin_mode,
            "builtin": None if self.builtin is None else self.builtin.to_dict(),
            "notes": list(self.notes),
        }


def resolve_spec(text: str) -> Spec:
    """``--spec``: a file, or the name of a shipped spec."""
    path = Path(text)
    if path.exists() or text.endswith(".toml") or "/" in text:
        return load_spec(path)
    return load_spec(builtin_spec(text))


def matching_builtin(cset: ConditionSet, plant: Plant) -> str | None:
    """The built-in mode with the same (C, y, omega) at this plant, if any."""
    for name, builtin in CONDITION_SETS.items():
        if (builtin.poincare(plant), builtin.young42, builtin.varpi_coefficient(plant)) == \
                (cset.poincare(plant), cset.young42, cset.varpi_coefficient(plant)):
            return name
    return None


def decide_spec(spec: Spec, mode: SpecConditionSet, preset: str | None, parameters: dict[str, Fraction],
                solver: str = "both", timeout: float = smt.DEFAULT_TIMEOUT, source: str = "spec"
                ) -> SpecVerdict:
    """Every applicable method on one spec mode; the combined verdict (see the module docstring)."""
    instance = mode.instantiate(parameters)
    cset = mode.paper_condition_set()
    plant_gains = instance.plant_and_gains()
    family = cset is not None and plant_gains is not None
    if solver == "convex" and not family:
        raise CommandError(f"--solver convex needs this paper's conditions (44)-(51) and Lemma 3; mode "
                           f"{mode.name!r} of {spec.file} is not of that family: use --solver smt")
    notes: list[str] = []
    elimination = builtin = None
    builtin_mode = None
    points: list[tuple[str, SpecPointCheck]] = []
    feasible_claims: list[str] = []
    infeasible_claims: list[str] = []
    if family:
        assert cset is not None and plant_gains is not None
        plant, gains = plant_gains
        elimination = reduction.decide(cset, plant, gains)
        (feasible_claims if elimination.feasible else infeasible_claims).append("elimination")
        if solver in ("convex", "both"):
            builtin_mode = matching_builtin(cset, plant)
            if builtin_mode is not None:
                try:
                    builtin = certify(Design(plant, gains, source=source), builtin_mode)
                except (SolverError, CertificationError) as exc:
                    notes.append(f"convex search: {exc}")
                if builtin is not None and builtin.feasible:
                    points.append(("convex search, exact", instance.check(builtin.point.aux.as_fractions())))
                elif builtin is not None:
                    infeasible_claims.append("convex search")
            else:
                notes.append("the mode's (C, y, omega) match no built-in mode here: the elimination's "
                             "witness stands in for the convex search")
                aux = reduction.witness(cset, plant, gains)
                if aux is not None:
                    points.append(("elimination witness", instance.check(aux.as_fractions())))
    decision = subset = None
    if solver in ("smt", "both"):
        # where the elimination has decided, cvc5 starts beside z3 on an infeasible set (it is needed)
        # and is not asked on a feasible one; the verdict does not depend on it
        expect = None if elimination is None else not elimination.feasible
        decision = smt.decide(instance, timeout=timeout, expect_infeasible=expect)
        if decision.verdict == "feasible" and decision.witness is not None:
            points.append(("z3 model, exact", decision.witness))
        elif decision.verdict == "infeasible":
            infeasible_claims += list(decision.decided_by)
        else:
            notes.append(f"smt: {decision.reason}")
    good = [(where, p) for where, p in points if p.ok]
    for where, p in points:
        if not p.ok:
            notes.append(f"{where}: the point fails {', '.join(p.failing())} of the spec's own conditions")
    verdict, reason = "undecided", ""
    if good and not infeasible_claims:
        verdict = "feasible"
        reason = "an exact rational point satisfies every condition of the spec"
        decided = (f"exact point ({good[0][0]})",) + tuple(feasible_claims)
    elif infeasible_claims and not good and not feasible_claims:
        needed = (["elimination"] if family else []) + (["z3", "cvc5"] if solver in ("smt", "both") else [])
        if all(n in infeasible_claims for n in needed):
            verdict = "infeasible"
            reason = "no point satisfies the conditions: " + ", ".join(needed) + " agree"
            decided = tuple(n for n in ("elimination", "z3", "cvc5") if n in needed)
        else:
            missing = [n for n in needed if n not in infeasible_claims]
            reason = f"infeasible by {', '.join(infeasible_claims)} but not confirmed by {', '.join(missing)}"
            decided = ()
    else:
        reason = ("the methods disagree: feasible by "
                  f"{', '.join([w for w, _ in good] + feasible_claims) or 'none'}, infeasible by "
                  f"{', '.join(infeasible_claims) or 'none'}") if (good or feasible_claims) and infeasible_claims \
            else "no method reached a verdict"
        decided = ()
    if verdict == "infeasible" and solver in ("smt", "both"):
        subset = smt.irreducible_subset(instance, timeout=timeout)
        if builtin is not None and builtin.iis is not None and subset is not None \
                and set(builtin.iis.names) != set(subset.names):
            notes.append(f"the SMT irreducible subset {', '.join(subset.names)} differs from the built-in "
                         f"smallest one {', '.join(builtin.iis.names)} (both are infeasible)")
    point = good[0][1] if good else None
    return SpecVerdict(spec, mode, preset, instance, verdict, decided, reason, point,
                       good[0][0] if good else "", decision, subset, elimination, builtin, builtin_mode,
                       tuple(notes))


def run(args: argparse.Namespace, render_builtin: Callable[[CheckResult], str]) -> int:
    """``check --spec``: decide, print (the built-in report where it applies, then the spec's) and exit."""
    if args.gains != "paper":
        raise CommandError("--gains does not apply with --spec: the spec's presets give the parameters "
                           "(--preset NAME, --set NAME=VALUE)")
    spec = resolve_spec(args.spec)
    mode = spec.mode(args.mode)
    overrides = overrides_from(args)
    unknowns = set(mode.unknown_names)
    point_values = {k: v for k, v in overrides.items() if k in unknowns}
    parameters = spec.parameter_values(args.preset, {k: v for k, v in overrides.items() if k not in unknowns})
    preset = args.preset or spec.default_preset
    if args.smt2_out:
        _write_smtlib(Path(args.smt2_out), mode.instantiate(parameters))
    if point_values:
        return _given_point(args, spec, mode, parameters, point_values)
    result = decide_spec(spec, mode, preset, parameters, args.solver, args.smt_timeout,
                         source=f"{spec.name} spec, preset {preset}")
    if args.json:
        print_json(result.to_dict())
    else:
        print(render(result, render_builtin))
    return {"feasible": EXIT_OK, "infeasible": EXIT_FAIL}.get(result.verdict, EXIT_UNDECIDED)


def _write_smtlib(folder: Path, instance: SpecInstance) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    for i, text in enumerate(smt.to_smtlib(smt.encode(instance, divide_monomials=False)), start=1):
        (folder / f"{instance.cset.spec}-{instance.cset.name}-case{i}.smt2").write_text(text)


def _given_point(args: argparse.Namespace, spec: Spec, mode: SpecConditionSet, parameters: dict[str, Fraction],
                 values: dict[str, str]) -> int:
    missing = [n for n in mode.unknown_names if n not in values]
    if missing:
        raise CommandError(f"checking a given point needs all of {', '.join(mode.unknown_names)}; missing "
                           f"{', '.join(missing)}")
    instance = mode.instantiate(parameters)
    check = instance.check(values)
    if args.json:
        print_json({"spec": spec.to_dict(), "mode": mode.name, "verdict": "feasible" if check.ok else
                    "infeasible at this point", **check.to_dict(),
                    "note": "a given point: only this point was checked, no search"})
    else:
        lines = [_header(spec, mode, instance, args.preset or spec.default_preset), "",
                 "given point: " + _point_line(check.point), "", _table(mode, check), ""]
        lines.append("verdict: FEASIBLE at this point (exact rational check)" if check.ok else
                     f"verdict: this point FAILS {', '.join(check.failing())} (no search was run)")
        print("\n".join(lines))
    return EXIT_OK if check.ok else EXIT_FAIL


def _point_line(point: dict[str, Fraction]) -> str:
    return "  ".join(f"{k}={format_number(v)}" for k, v in point.items())


def _header(spec: Spec, mode: SpecConditionSet, instance: SpecInstance, preset: str | None) -> str:
    lines = [f"spec: {spec.file} -- {spec.title}"]
    if spec.source:
        lines.append(f"  source: {spec.source}")
    lines.append(f"parameters ({'preset ' + preset if preset else 'no preset'}): "
                 + "  ".join(f"{k}={format_number(v)}" for k, v in instance.parameters.items()))
    lines.append(f"mode: {mode.name}" + (f" -- {mode.summary}" if mode.summary else ""))
    lines += [f"  change: {c}" for c in mode.changes]
    for name, value in mode.constants.items():
        lines.append(f"  constant {name}: its {mode.constant_use[name]} bound {value} ({float(value):.15g}), "
                     "the direction that keeps the set sound")
    for name, _ in mode.choices:
        if name in instance.numbers:
            lines.append(f"  choice {name} = {instance.numbers[name]} ({format_number(instance.numbers[name])})")
    return "\n".join(lines)


def _table(mode: SpecConditionSet, check: SpecPointCheck | None) -> str:
    rows = [f"{'condition':<10} {'rel':<3} {'slack':>14} {'raw value':>14}  status  source"]
    for c in mode.conditions:
        if check is None or c.name not in check.raw:
            rows.append(f"{c.name:<10} {c.relation:<3} {'':>14} {'':>14}  {'':<6}  {c.source}")
            continue
        status = "ok" if check.holds[c.name] else "FAILS"
        rows.append(f"{c.name:<10} {c.relation:<3} {float(check.slacks[c.name]):>14.6g} "
                    f"{float(check.raw[c.name]):>14.6g}  {status:<6}  {c.source}")
    return "\n".join(rows)


def render(result: SpecVerdict, render_builtin: Callable[[CheckResult], str]) -> str:
    """The report: the built-in one where it applies, then the spec's decision."""
    lines: list[str] = []
    if result.builtin is not None:
        lines += [render_builtin(result.builtin), "", "=" * 100, ""]
    lines += [_header(result.spec, result.mode, result.instance, result.preset), ""]
    if result.point is not None:
        lines += [f"exact point ({result.point_source}): " + _point_line(result.point.point), ""]
    lines += [_table(result.mode, result.point), ""]
    d = result.smt_decision
    if d is not None:
        lines.append("SMT decision (z3 and cvc5, nonlinear real arithmetic); the cases of abs/max/min: "
                     + ("; ".join(f"({c})" for c in d.cases) or "none"))
        for r in d.runs:
            lines.append(f"  {r.solver}: {r.status} on the case(s) ({', '.join(r.case_status)}) "
                         f"in {r.seconds:.3f} s")
        lines.append(f"  {d.reason}")
    if result.elimination is not None:
        lines.append(f"exact elimination: {'feasible' if result.elimination.feasible else 'infeasible'} "
                     f"({result.elimination.reason})")
    lines.append("")
    label = {"feasible": "FEASIBLE", "infeasible": "INFEASIBLE", "undecided": "UNDECIDED (no verdict)"}
    lines.append(f"verdict: {label[result.verdict]} in mode '{result.mode.name}' of {result.spec.file} -- "
                 f"{result.reason}")
    if result.verdict == "feasible":
        lines.append("certificate: the rational point above satisfies every condition of the spec in exact "
                     "arithmetic (fractions.Fraction)")
    elif result.verdict == "infeasible":
        if result.elimination is not None:
            lines.append("certificate (exact elimination of the auxiliary parameters):")
            lines += [f"  {s}" for s in result.elimination.steps] + [f"  {result.elimination.reason}"]
        lines.append("certificate (SMT): unsat from z3 and from cvc5 on every case; re-check any solver on the "
                     "scripts of --smt2-out DIR")
    s = result.smt_subset
    if s is not None:
        lines.append("")
        lines.append(f"infeasible subset (irreducible{'' if s.certified else ', NOT fully certified'}): "
                     + ", ".join(s.names))
        lines.append(f"  certificate: {s.certificate.reason}")
        for dropped, w in s.witnesses.items():
            lines.append(f"  without {dropped}: feasible, e.g. " +
                         ("no exact witness found" if w is None else _point_line(w.point)))
        if result.builtin is not None and result.builtin.iis is not None:
            same = set(result.builtin.iis.names) == set(s.names)
            lines.append(f"  the built-in smallest infeasible subset: {', '.join(result.builtin.iis.names)}"
                         f" ({'the same' if same else 'different'})")
    for note in result.notes:
        lines.append(f"note: {note}")
    lines.append("")
    lines.append("decided by: " + (", ".join(result.decided_by) if result.decided_by else "nothing (undecided)"))
    return "\n".join(lines)


__all__ = ["SOLVERS", "SpecVerdict", "add_arguments", "decide_spec", "render", "run", "EXIT_ERROR"]
