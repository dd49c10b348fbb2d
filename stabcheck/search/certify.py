"""Certified verdicts: exact rational points, elimination certificates, irreducible subsets.

A solver's answer is never the verdict.  The verdict is

* ``feasible``: a rational point (zeta, beta, chi1..chi4) at which every
  condition holds in exact :class:`fractions.Fraction` arithmetic;
* ``infeasible``: the exact elimination of :mod:`stabcheck.search.reduction` shows
  that no point exists.

The two are cross-checked: if the solver's rounded point fails while the
elimination says a point exists (or the reverse), :class:`CertificationError`
is raised instead of a verdict.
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
    ConditionSet,
    PointCheck,
    check_point,
    condition_set,
    mode_warnings,
)
from stabcheck.model.constants import LemmaConstants, sigma3_terms
from stabcheck.model.params import AUX_FIELDS, Auxiliary, Design, Gains, Plant, rational_entry
from stabcheck.search.programs import (
    SolverError,
    feasibility_program,
    rate_program,
    rationalise,
    search_varpi,
)
from stabcheck.search.reduction import Reduction, decide, witness

OBJECTIVES = ("feasibility", "decay-rate", "bound")
DENOMINATORS = (10 ** 6, 10 ** 9, 10 ** 12)


class CertificationError(RuntimeError):
    """The solver and the exact elimination disagree: no verdict is issued."""


def _round_and_check(cset: ConditionSet, plant: Plant, gains: Gains, point: dict[str, float],
                     subset: Iterable[str] | None = None) -> PointCheck | None:
    """The first rounding of ``point`` (growing denominators) that passes the exact check."""
    best: PointCheck | None = None
    for denominator in DENOMINATORS:
        aux = rationalise(point, denominator)
        if aux is None:
            continue
        check = check_point(cset, plant, gains, aux, subset)
        if check.ok:
            return check
        best = best or check
    return None


def _nearest_valid(point: dict[str, float]) -> Auxiliary:
    """A positive rational point near ``point`` (for reporting slacks of an infeasible design)."""
    fixed = {k: (v if v > 0 and not math.isnan(v) else 1e-9) for k, v in point.items()}
    aux = rationalise(fixed, 10 ** 9)
    assert aux is not None
    return aux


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
    """An exactly verified rational point for ``subset``, from the feasibility program."""
    subset = tuple(CONDITION_NAMES if subset is None else subset)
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


def feasible_intervals_along(cset: ConditionSet, plant: Plant, gains: Gains, name: str,
                             lo: float, hi: float, samples: int = 400, tol: float = 1e-6
                             ) -> list[tuple[float, float]]:
    """Intervals of ``name`` in [lo, hi] (others fixed) where the exact elimination says feasible.

    A log-spaced scan locates sign changes; each boundary is bisected to ``tol``
    (relative to the value, absolute below 1).
    """
    import numpy as np

    def feasible(x: float) -> bool:
        p, g = _with(plant, gains, name, Fraction(repr(x)))
        return decide(cset, p, g).feasible

    xs = np.geomspace(lo, hi, samples)
    flags = [feasible(float(x)) for x in xs]
    intervals: list[tuple[float, float]] = []
    start: float | None = float(xs[0]) if flags[0] else None
    for i in range(1, len(xs)):
        if flags[i] != flags[i - 1]:
            a, b = float(xs[i - 1]), float(xs[i])
            while b - a > tol * max(1.0, abs(a)):
                mid = 0.5 * (a + b)
                if feasible(mid) == flags[i - 1]:
                    a = mid
                else:
                    b = mid
            edge = 0.5 * (a + b)
            if flags[i]:
                start = edge
            else:
                intervals.append((start if start is not None else float(xs[0]), edge))
                start = None
    if start is not None:
        intervals.append((start, float(xs[-1])))
    return intervals


def _with(plant: Plant, gains: Gains, name: str, value: Fraction) -> tuple[Plant, Gains]:
    if name in plant.as_fractions():
        return plant.replace(**{name: value}), gains
    return plant, gains.replace(**{name: value})


def remedy(cset: ConditionSet, plant: Plant, gains: Gains, binding: tuple[str, ...]) -> Remedy | None:
    """The gain (k1, k2 or k3; no other gain enters (44)-(51)) whose feasible range lies nearest
    to its current value, in ratio, with that range."""
    best: tuple[float, Remedy] | None = None
    for name in ("k1", "k2", "k3"):
        current = getattr(gains, name)
        x = float(current)
        intervals = feasible_intervals_along(cset, plant, gains, name, float(x / 1000), float(x * 1000))
        if not intervals:
            continue
        distance = min(0.0 if a <= x <= b else min(abs(math.log(x / a)), abs(math.log(x / b)))
                       for a, b in intervals)
        lo_scan, hi_scan = x / 1000, x * 1000

        def show(a: float, b: float, lo_scan: float = lo_scan, hi_scan: float = hi_scan) -> str:
            left = f"<= {a:.3g} (scan limit)" if a == lo_scan else f"{a:.7g}"
            right = f">= {b:.3g} (scan limit)" if b == hi_scan else f"{b:.7g}"
            return f"({left}, {right})"

        note = (f"with the other gains fixed, {name} in "
                + " or ".join(show(a, b) for a, b in intervals)
                + f" (scanned {x / 1000:.3g}..{x * 1000:.3g}; boundaries bisected to 1e-6)")
        candidate = Remedy(name, current, intervals, binding, note)
        if best is None or distance < best[0]:
            best = (distance, candidate)
    return None if best is None else best[1]


@dataclass(frozen=True)
class CheckResult:
    """The certified verdict for one design, mode and objective."""

    design: Design
    mode: str
    objective: str
    verdict: str                         # "feasible" | "infeasible"
    point: PointCheck                    # the best point (exact slacks); for infeasible: max-min point
    solver_min_slack: float              # t* of the feasibility program (untrusted, for reference)
    reduction: Reduction                 # the exact elimination (agrees with the verdict)
    constants: LemmaConstants | None = None
    objective_value: Fraction | None = None
    outer_search: dict[str, Any] | None = None
    iis: IrreducibleSubset | None = None
    remedy: Remedy | None = None
    changes: tuple[str, ...] = field(default=())

    @property
    def feasible(self) -> bool:
        return self.verdict == "feasible"

    def to_dict(self) -> dict[str, Any]:
        pc = self.point
        out: dict[str, Any] = {
            "mode": self.mode,
            "mode_summary": condition_set(self.mode).summary,
            "mode_changes": list(self.changes),
            "warnings": mode_warnings(self.mode, self.design.plant),
            "objective": self.objective,
            "verdict": self.verdict,
            "min_slack": float(pc.min_slack),
            "min_slack_exact": _q(pc.min_slack),
            "slacks": {n: float(s) for n, s in pc.slacks.items()},
            "slacks_exact": {n: _q(s) for n, s in pc.slacks.items()},
            "raw": {n: float(r) for n, r in pc.raw.items()},
            "holds": pc.holds,
            "strict": {c.name: c.strict for c in CONDITIONS},
            "point": {k: rational_entry(getattr(pc.aux, k)) for k in AUX_FIELDS},
            "point_checks_exactly": pc.ok,
            "solver_min_slack": self.solver_min_slack,
            "constants": None if self.constants is None else self.constants.to_dict(),
            "constants_exact": None if self.constants is None else self.constants.exact_dict(),
            "objective_value": None if self.objective_value is None else float(self.objective_value),
            "outer_search": self.outer_search,
            "certificate": (
                {"kind": "exact rational point", "all_conditions_hold_exactly": pc.ok,
                 "elimination": self.reduction.to_dict()} if self.feasible else
                {"kind": "exact elimination", **self.reduction.to_dict()}),
            "infeasible_subset": [] if self.iis is None else list(self.iis.names),
            "infeasible_subset_certificate": None if self.iis is None else self.iis.to_dict(),
            "remedy": None if self.remedy is None else self.remedy.to_dict(),
            "design": self.design.to_dict(),
        }
        return out


def _q(x: Fraction) -> str:
    return f"{x.numerator}/{x.denominator}"


def _optimise(cset: ConditionSet, plant: Plant, gains: Gains, objective: str
              ) -> tuple[PointCheck, Fraction, dict[str, Any]] | None:
    """Outer varpi search + convex program, then an exact check (tightening until it passes)."""
    found = search_varpi(cset, plant, gains, objective)
    if found is None:
        return None
    program = rate_program(objective)
    for margin in (0.0, 1e-10, 1e-8, 1e-7, 3e-7, 1e-6):
        if margin == 0.0:
            point = found.point
        else:
            out = program.solve(cset, plant, gains, found.varpi, margin=margin)
            if out is None:
                continue
            point = out[1]
        check = _round_and_check(cset, plant, gains, point)
        if check is not None:
            v = cset.values(plant, gains, check.aux, exact=True)
            consts = LemmaConstants.at(v)
            value = consts.sigma if objective == "decay-rate" else consts.ultimate_coefficient
            if objective == "decay-rate":
                solver_value = found.value  # sigma
            else:  # the program maximises zeta sigma3; K = 2 s (1 + varpi) / (T (1 - varpi) zeta sigma3)
                s_, T_ = float(plant.s), float(plant.T)
                solver_value = 2 * s_ * (1 + found.varpi) / (T_ * (1 - found.varpi) * found.value)
            info = {"varpi": found.varpi, "solver_value": solver_value, "grid_points": found.grid_points,
                    "bracket_width": found.resolution, "margin": margin,
                    "sigma3_terms": {k: float(t) for k, t in sigma3_terms(v).items()}}
            return check, value, info
    return None


def certify(design: Design, mode: str = "paper", objective: str = "feasibility",
            with_iis: bool = True, with_remedy: bool = True) -> CheckResult:
    """The certified verdict for ``design`` in ``mode``, optimising ``objective``."""
    if objective not in OBJECTIVES:
        raise ValueError(f"--objective must be one of {', '.join(OBJECTIVES)}, got {objective!r}")
    cset = condition_set(mode)
    plant, gains = design.plant, design.gains
    reduction = decide(cset, plant, gains)
    solution = feasibility_program().solve(cset, plant, gains)
    check: PointCheck | None = None
    if solution.min_slack > 0:
        check = _round_and_check(cset, plant, gains, solution.point)
    if check is not None and not reduction.feasible:
        raise CertificationError(
            "an exactly verified point exists but the elimination says infeasible: "
            f"{check.aux} -- please report this")
    if check is None and reduction.feasible:
        constructed = witness(cset, plant, gains)
        if constructed is not None:
            check = check_point(cset, plant, gains, constructed)
    if check is None and reduction.feasible:
        raise CertificationError(
            f"the elimination says feasible (max 2 w tau1 = {float(reduction.best_G or 0):.3g}) but the "
            f"solver's point (min slack {solution.min_slack:.3g}) does not check exactly")
    if check is None:
        point = check_point(cset, plant, gains, _nearest_valid(solution.point))
        iis = irreducible_subset(cset, plant, gains) if with_iis else None
        binding = tuple(iis.names) if iis is not None else tuple(point.failing())
        fix = remedy(cset, plant, gains, binding) if with_remedy else None
        return CheckResult(design, mode, objective, "infeasible", point, solution.min_slack,
                           reduction, iis=iis, remedy=fix, changes=cset.changes)
    value: Fraction | None = None
    outer: dict[str, Any] | None = None
    if objective != "feasibility":
        optimised = _optimise(cset, plant, gains, objective)
        if optimised is None:
            raise CertificationError(f"no exactly verified optimum for objective {objective!r}")
        check, value, outer = optimised
    consts = LemmaConstants.at(cset.values(plant, gains, check.aux, exact=True))
    if value is None:
        value = check.min_slack
    return CheckResult(design, mode, objective, "feasible", check, solution.min_slack, reduction,
                       constants=consts, objective_value=value, outer_search=outer,
                       changes=cset.changes)
