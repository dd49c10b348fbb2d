"""Certified verdicts: the exact decision first, the solver second.

The verdict for a design is the exact elimination's
(:func:`stabcheck.search.reduction.decide`), and comes with its certificate:

* ``feasible``: a rational point (zeta, beta, chi1..chi4) at which every
  condition holds in exact :class:`fractions.Fraction` arithmetic -- the convex
  program's max-min point rounded to rationals when that checks, otherwise the
  point the elimination itself builds (:func:`stabcheck.search.reduction.witness`);
* ``infeasible``: the elimination's closed-form certificate (R, W and the
  maximum of G, all rational), with a smallest infeasible subset.

The convex programs supply what the verdict does not need: the max-min
normalised slack (the margin), and a cross-check of the optimised decay rate
and bound, which :mod:`stabcheck.search.optimum` certifies on its own.  A
solver failure costs that margin or cross-check (the result says so), never the
verdict.  :func:`certified_verdict` is the one routine that check and sweep share.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Iterable
from dataclasses import dataclass, field
from fractions import Fraction
from typing import Any

from stabcheck.model.conditions import (
    CONDITION_NAMES,
    CONDITIONS,
    PI_LOWER,
    SHARPENED,
    ConditionSet,
    PointCheck,
    check_point,
    condition_set,
    mode_warnings,
    sharpened_young_weight,
)
from stabcheck.model.constants import LemmaConstants, sigma3_terms
from stabcheck.model.params import AUX_FIELDS, Auxiliary, Design, Gains, Plant, rational_entry
from stabcheck.search.optimum import Optimum, certified_optimum
from stabcheck.search.programs import SolverError, feasibility_program, rate_program, rationalise
from stabcheck.search.reduction import Reduction, decide, point_at, witness
from stabcheck.search.scan import feasible_intervals_along

OBJECTIVES = ("feasibility", "decay-rate", "bound")
DENOMINATORS = (10 ** 6, 10 ** 9, 10 ** 12)


class CertificationError(RuntimeError):
    """An exactly checked point contradicts the exact elimination: no verdict is issued."""


def resolve_mode(mode: str | ConditionSet) -> ConditionSet:
    """A ConditionSet as is, or the condition set of a mode name."""
    return mode if isinstance(mode, ConditionSet) else condition_set(mode)


def _round_and_check(cset: ConditionSet, plant: Plant, gains: Gains, point: dict[str, float],
                     subset: Iterable[str] | None = None) -> PointCheck | None:
    """The first rounding of ``point`` (growing denominators) that passes the exact check."""
    for denominator in DENOMINATORS:
        aux = rationalise(point, denominator)
        if aux is None:
            continue
        check = check_point(cset, plant, gains, aux, subset)
        if check.ok:
            return check
    return None


def _nearest_valid(point: dict[str, float]) -> Auxiliary:
    """A positive rational point near ``point`` (for reporting slacks of an infeasible design)."""
    fixed = {k: (v if v > 0 and not math.isnan(v) else 1e-9) for k, v in point.items()}
    aux = rationalise(fixed, 10 ** 9)
    assert aux is not None
    return aux


def _reference_point(cset: ConditionSet, plant: Plant, gains: Gains, red: Reduction) -> Auxiliary:
    """Where the elimination looks when there is no feasible point: w = its best w, b = R w / 2."""
    one = Fraction(1)
    if red.best_w is None or plant.c == 0:
        return Auxiliary(zeta=one, beta=one, chi1=one, chi2=one, chi3=one, chi4=one)
    C, y, _ = cset.coefficients(plant)
    b = red.R * red.best_w / 2 if red.R is not None else one
    return point_at(cset, plant, gains, red.best_w, b, plant.T / (2 * plant.c * y * C))


def mode_constants(cset: ConditionSet, plant: Plant) -> dict[str, Any]:
    """The mode's C, y, omega at this plant, exact, with their definitions (and PI_LOWER, nu)."""
    C, y, omega = cset.coefficients(plant)
    out: dict[str, Any] = {"C": rational_entry(C), "y": rational_entry(y), "omega": rational_entry(omega),
                           "definitions": {
                               "paper": {"C": "s", "y": "1", "omega": "m max(s, 1)/min(m, T)"},
                               "corrected": {"C": "s^2", "y": "1", "omega": "m max(s^2, 1)/min(m, T)"},
                               "sharpened": {"C": "4 s^2/PI_LOWER^2", "y": "1/2",
                                             "omega": "max(m nu C/T, 1/nu)"}}[cset.name]}
    if cset.name == SHARPENED.name:
        out["PI_LOWER"] = rational_entry(PI_LOWER)
        out["nu"] = rational_entry(sharpened_young_weight(plant))
    return out


@dataclass(frozen=True)
class SolverReport:
    """What the convex program said (untrusted, for the margin), or why it said nothing."""

    min_slack: float | None
    error: str | None = None

    @property
    def ok(self) -> bool:
        return self.error is None

    def to_dict(self) -> dict[str, Any]:
        return {"status": "optimal" if self.ok else "failed", "min_slack": self.min_slack, "error": self.error}


@dataclass(frozen=True)
class Verdict:
    """The certified verdict for one design: the elimination, a point, what the solver said."""

    condition_set: ConditionSet
    reduction: Reduction
    point: PointCheck          # feasible: every condition holds exactly; infeasible: a reference point
    point_source: str
    solver: SolverReport

    @property
    def feasible(self) -> bool:
        return self.reduction.feasible

    @property
    def mode(self) -> str:
        return self.condition_set.name


def certified_verdict(cset: ConditionSet, plant: Plant, gains: Gains, margin: bool = True) -> Verdict:
    """The one certification routine: exact elimination, then a point, then (optionally) the margin.

    ``margin`` runs the feasibility program for the max-min slack; a solver failure is
    recorded in ``Verdict.solver`` and changes nothing else.
    """
    reduction = decide(cset, plant, gains)
    solver = SolverReport(None, "not run")
    solution = None
    if margin:
        try:
            solution = feasibility_program().solve(cset, plant, gains)
            solver = SolverReport(solution.min_slack)
        except SolverError as exc:
            solver = SolverReport(None, str(exc))
    rounded = None
    if solution is not None and solution.min_slack > 0:
        rounded = _round_and_check(cset, plant, gains, solution.point)
    if reduction.feasible:
        if rounded is not None:
            return Verdict(cset, reduction, rounded, "convex program's max-min point, rounded", solver)
        aux = witness(cset, plant, gains)
        if aux is None:
            raise CertificationError(f"the elimination says feasible ({reduction.reason}) but its own "
                                     "construction of a point failed the exact check -- please report this")
        return Verdict(cset, reduction, check_point(cset, plant, gains, aux), "the elimination's witness",
                       solver)
    if rounded is not None:
        raise CertificationError("an exactly verified point exists but the elimination says infeasible: "
                                 f"{rounded.aux} -- please report this")
    if solution is not None:
        aux, source = _nearest_valid(solution.point), "convex program's max-min point (fails, as it must)"
    else:
        aux, source = _reference_point(cset, plant, gains, reduction), "the elimination's best w (fails)"
    return Verdict(cset, reduction, check_point(cset, plant, gains, aux), source, solver)


# --------------------------------------------------------------------------------------
# infeasible designs: a smallest infeasible subset, and the nearest fix
# --------------------------------------------------------------------------------------

@dataclass(frozen=True)
class IrreducibleSubset:
    """A smallest infeasible subset, its certificate, and a feasible point for each proper subset."""

    names: tuple[str, ...]
    certificate: Reduction
    witnesses: dict[str, Auxiliary | None]  # dropped condition -> point satisfying the rest

    def to_dict(self) -> dict[str, Any]:
        return {
            "conditions": list(self.names),
            "certificate": self.certificate.to_dict(),
            "irreducibility": {
                f"without {name}": (None if aux is None else
                                    {k: rational_entry(v) for k, v in aux.as_fractions().items()})
                for name, aux in self.witnesses.items()
            },
        }


def smallest_infeasible_subsets(cset: ConditionSet, plant: Plant, gains: Gains
                                ) -> list[tuple[str, ...]]:
    """All infeasible subsets of smallest size (exhaustive over the 2^9 subsets, exact)."""
    names = CONDITION_NAMES
    for size in range(1, len(names) + 1):
        found = [combo for combo in itertools.combinations(names, size)
                 if not decide(cset, plant, gains, combo).feasible]
        if found:
            return found
    return []


def irreducible_subset(cset: ConditionSet, plant: Plant, gains: Gains) -> IrreducibleSubset | None:
    """A smallest infeasible subset, certified: its elimination, and exact witnesses that
    every proper subset obtained by dropping one condition is feasible."""
    subsets = smallest_infeasible_subsets(cset, plant, gains)
    if not subsets:
        return None
    names = subsets[0]
    certificate = decide(cset, plant, gains, names)
    witnesses: dict[str, Auxiliary | None] = {}
    for dropped in names:
        rest = tuple(n for n in names if n != dropped)
        try:
            witnesses[dropped] = feasible_point(cset, plant, gains, rest)
        except SolverError:
            # The witness is an exhibit, not the certificate: irreducibility is decided
            # exactly above, so a solver failure on a sub-problem leaves it None
            # ("no exact witness found") instead of aborting the verdict.
            witnesses[dropped] = None
    return IrreducibleSubset(names, certificate, witnesses)


def feasible_point(cset: ConditionSet, plant: Plant, gains: Gains,
                   subset: Iterable[str] | None = None) -> Auxiliary | None:
    """An exactly verified rational point for ``subset``: the elimination's witness for the full
    set, the feasibility program's point (rounded and checked) for a proper subset."""
    subset = tuple(CONDITION_NAMES if subset is None else subset)
    if set(subset) == set(CONDITION_NAMES):
        return witness(cset, plant, gains)
    if not subset or set(subset) <= {"(50)", "(51)"}:
        one = Fraction(1)
        aux = Auxiliary(zeta=one, beta=one, chi1=one, chi2=one, chi3=one, chi4=one)
        return aux if check_point(cset, plant, gains, aux, subset).ok else None
    solution = feasibility_program(subset).solve(cset, plant, gains)
    if solution.min_slack <= 0:
        return None
    check = _round_and_check(cset, plant, gains, solution.point, subset)
    return None if check is None else check.aux


@dataclass(frozen=True)
class Remedy:
    """What would make an infeasible design feasible: one gain moved, the others fixed."""

    gain: str
    current: Fraction
    feasible_intervals: list[tuple[float, float]]
    binding: tuple[str, ...]
    note: str

    def to_dict(self) -> dict[str, Any]:
        return {"gain": self.gain, "current": float(self.current),
                "feasible_intervals": [list(iv) for iv in self.feasible_intervals],
                "binding": list(self.binding), "note": self.note}


def remedy(cset: ConditionSet, plant: Plant, gains: Gains, binding: tuple[str, ...]) -> Remedy | None:
    """The gain (k1, k2 or k3; no other gain enters (44)-(51)) whose feasible range lies nearest
    to its current value, in ratio, with that range."""
    best: tuple[float, Remedy] | None = None
    for name in ("k1", "k2", "k3"):
        current = getattr(gains, name)
        x = float(current)
        lo_scan, hi_scan = x / 1000, x * 1000
        intervals = feasible_intervals_along(cset, plant, gains, name, lo_scan, hi_scan)
        if not intervals:
            continue
        distance = min(0.0 if a <= x <= b else min(abs(math.log(x / a)), abs(math.log(x / b)))
                       for a, b in intervals)

        def show(a: float, b: float, lo_scan: float = lo_scan, hi_scan: float = hi_scan) -> str:
            left = f"<= {a:.3g} (scan limit)" if a == lo_scan else f"{a:.7g}"
            right = f">= {b:.3g} (scan limit)" if b == hi_scan else f"{b:.7g}"
            return f"({left}, {right})"

        note = (f"with the other gains fixed, {name} in "
                + " or ".join(show(a, b) for a, b in intervals)
                + f" (scanned {lo_scan:.3g}..{hi_scan:.3g}; boundaries bisected to 1e-6)")
        candidate = Remedy(name, current, intervals, binding, note)
        if best is None or distance < best[0]:
            best = (distance, candidate)
    return None if best is None else best[1]


# --------------------------------------------------------------------------------------
# the check: verdict, certificate, optimum
# --------------------------------------------------------------------------------------

def _q(x: Fraction) -> str:
    return f"{x.numerator}/{x.denominator}"


@dataclass(frozen=True)
class CheckResult:
    """The certified verdict for one design, condition set and objective."""

    design: Design
    condition_set: ConditionSet
    objective: str
    verdict: str                         # "feasible" | "infeasible"
    point: PointCheck                    # the best point (exact slacks); for infeasible: a reference point
    solver_min_slack: float | None       # t* of the feasibility program (untrusted; None if it failed)
    reduction: Reduction                 # the exact elimination: the verdict
    constants: LemmaConstants | None = None
    objective_value: Fraction | None = None
    outer_search: dict[str, Any] | None = None
    iis: IrreducibleSubset | None = None
    remedy: Remedy | None = None
    changes: tuple[str, ...] = field(default=())
    point_source: str = ""
    solver: SolverReport = field(default_factory=lambda: SolverReport(None, "not run"))
    optimum: Optimum | None = None
    notes: tuple[str, ...] = field(default=())

    @property
    def mode(self) -> str:
        """The condition set's name (the JSON's "mode")."""
        return self.condition_set.name

    @property
    def feasible(self) -> bool:
        return self.verdict == "feasible"

    def to_dict(self) -> dict[str, Any]:
        pc, cset, plant = self.point, self.condition_set, self.design.plant
        reduction = self.reduction.to_dict()
        constants = mode_constants(cset, plant)
        certificate: dict[str, Any]
        if self.feasible:
            certificate = {"kind": "exact rational point", "all_conditions_hold_exactly": pc.ok,
                           "point_source": self.point_source, "elimination": reduction,
                           "raw_exact": {n: _q(r) for n, r in pc.raw.items()},
                           "recheck": "evaluate the raw expressions of 'conditions' at 'point' with "
                                      "mode_constants C, y, omega: each > 0 (>= 0 where not strict)"}
        else:
            certificate = {"kind": "exact elimination", **reduction,
                           "recheck": "R = min(1/omega, c/(m + c^2 y^2 C/T)), W = 2 k3; "
                                      "max over w in (0, W] of G(w) = 2 k1 w - (k1 w + max(0, 1 - R w))^2 "
                                      "is best_G <= 0 (or k2 <= 1/2, or c = 0)"}
        return {
            "mode": self.mode,
            "mode_summary": cset.summary,
            "mode_changes": list(self.changes),
            "mode_constants": constants,
            "warnings": mode_warnings(cset, plant),
            "objective": self.objective,
            "verdict": self.verdict,
            "min_slack": float(pc.min_slack),
            "min_slack_exact": _q(pc.min_slack),
            "slacks": {n: float(s) for n, s in pc.slacks.items()},
            "slacks_exact": {n: _q(s) for n, s in pc.slacks.items()},
            "raw": {n: float(r) for n, r in pc.raw.items()},
            "holds": pc.holds,
            "strict": {c.name: c.strict for c in CONDITIONS},
            "conditions": {c.name: {"strict": c.strict, "raw": c.formula, "scale": c.scale_formula}
                           for c in CONDITIONS},
            "point": {k: rational_entry(getattr(pc.aux, k)) for k in AUX_FIELDS},
            "point_checks_exactly": pc.ok,
            "point_source": self.point_source,
            "solver_min_slack": self.solver_min_slack,
            "solver": self.solver.to_dict(),
            "constants": None if self.constants is None else self.constants.to_dict(),
            "constants_exact": None if self.constants is None else self.constants.exact_dict(),
            "objective_value": None if self.objective_value is None else float(self.objective_value),
            "objective_value_exact": None if self.objective_value is None else _q(self.objective_value),
            "optimum": None if self.optimum is None else self.optimum.to_dict(),
            "outer_search": self.outer_search,
            "certificate": certificate,
            "infeasible_subset": [] if self.iis is None else list(self.iis.names),
            "infeasible_subset_certificate": None if self.iis is None else self.iis.to_dict(),
            "remedy": None if self.remedy is None else self.remedy.to_dict(),
            "notes": list(self.notes),
            "design": self.design.to_dict(),
        }


def _solver_cross_check(cset: ConditionSet, plant: Plant, gains: Gains, objective: str, varpi: float
                        ) -> dict[str, Any]:
    """The rate program's optimum at the certified varpi (sigma, or K), and the exact value of its
    point rounded to rationals (None when that point fails the exact check), or why there is none."""
    try:
        out = rate_program(objective).solve(cset, plant, gains, varpi)
    except SolverError as exc:
        return {"solver_value": None, "solver_point_value": None, "solver_error": str(exc)}
    if out is None:
        return {"solver_value": None, "solver_point_value": None,
                "solver_error": "the rate program found no point with sigma3 > 0 at this varpi"}
    value, point = out
    if objective != "decay-rate":  # the program maximises zeta sigma3; K = 2 s (1 + varpi)/(T (1 - varpi) zeta sigma3)
        value = 2 * float(plant.s) * (1 + varpi) / (float(plant.T) * (1 - varpi) * value)
    check = _round_and_check(cset, plant, gains, point)
    exact = None
    if check is not None:
        consts = LemmaConstants.at(cset.values(plant, gains, check.aux, exact=True))
        exact = float(consts.sigma if objective == "decay-rate" else consts.ultimate_coefficient)
    return {"solver_value": value, "solver_point_value": exact, "solver_error": None}


def _optimise(cset: ConditionSet, plant: Plant, gains: Gains, objective: str
              ) -> tuple[Optimum, dict[str, Any], tuple[str, ...]]:
    """The certified optimum, with the convex program's value at the same varpi as a cross-check."""
    optimum = certified_optimum(cset, plant, gains, objective)
    if optimum is None:
        raise CertificationError(f"the elimination says feasible but no point with sigma3 > 0 was found "
                                 f"for objective {objective!r} -- please report this")
    varpi = float(optimum.varpi)
    solver = _solver_cross_check(cset, plant, gains, objective, varpi)
    v = cset.values(plant, gains, optimum.point.aux, exact=True)
    info = {"method": "exact reduction to one variable (varpi), branch and bound; see optimum",
            "varpi": varpi, **solver,
            "grid_points": optimum.intervals, "bracket_width": optimum.bracket_width, "margin": 0.0,
            "relative_gap": optimum.relative_gap,
            "sigma3_terms": {k: float(t) for k, t in sigma3_terms(v).items()}}
    error = solver["solver_error"]
    notes = () if error is None else (f"solver cross-check of the {objective} optimum unavailable: {error}",)
    return optimum, info, notes


def certify(design: Design, mode: str | ConditionSet = "paper", objective: str = "feasibility",
            with_iis: bool = True, with_remedy: bool = True) -> CheckResult:
    """The certified verdict for ``design`` under a condition set (or mode name), optimising ``objective``."""
    if objective not in OBJECTIVES:
        raise ValueError(f"--objective must be one of {', '.join(OBJECTIVES)}, got {objective!r}")
    cset = resolve_mode(mode)
    plant, gains = design.plant, design.gains
    verdict = certified_verdict(cset, plant, gains)
    notes: list[str] = []
    if not verdict.solver.ok:
        notes.append(f"solver failure: the max-min margin is not available ({verdict.solver.error}); "
                     "the verdict does not depend on it")
    common: dict[str, Any] = {"solver_min_slack": verdict.solver.min_slack, "reduction": verdict.reduction,
                              "changes": cset.changes, "point_source": verdict.point_source,
                              "solver": verdict.solver}
    if not verdict.feasible:
        iis = irreducible_subset(cset, plant, gains) if with_iis else None
        binding = tuple(iis.names) if iis is not None else tuple(verdict.point.failing())
        fix = remedy(cset, plant, gains, binding) if with_remedy else None
        return CheckResult(design, cset, objective, "infeasible", verdict.point, iis=iis, remedy=fix,
                           notes=tuple(notes), **common)
    check = verdict.point
    value: Fraction | None = None
    outer: dict[str, Any] | None = None
    optimum: Optimum | None = None
    if objective != "feasibility":
        optimum, outer, extra = _optimise(cset, plant, gains, objective)
        check, value = optimum.point, optimum.value
        notes += extra
        common["point_source"] = f"certified {objective} optimum (exact reduction)"
    consts = LemmaConstants.at(cset.values(plant, gains, check.aux, exact=True))
    if value is None:
        value = check.min_slack
    return CheckResult(design, cset, objective, "feasible", check, constants=consts, objective_value=value,
                       outer_search=outer, optimum=optimum, notes=tuple(notes), **common)
