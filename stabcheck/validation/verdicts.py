"""Three-valued verdicts: a margin series with its error estimate becomes holds, undecided or a violation.

Every trajectory check produces a :class:`Margins` series: at each instant a signed
margin (right-hand side minus left-hand side, so >= 0 where the inequality holds), the
size of the terms compared, and an error estimate (>= 0) of the margin.  The verdict
of one run (:func:`judge`):

* ``holds``: at every instant the margin exceeds its error estimate (margin - error > 0;
  >= 0 for a non-strict inequality whose margin and error are both exactly 0);
* a *violation candidate*: at some instant the margin is below minus its error estimate
  (margin + error < 0; <= 0 for a strict inequality).  It becomes ``violated`` only when
  refinement confirms it (:mod:`stabcheck.validation.refine`); until then it is
  ``undecided``;
* ``undecided`` otherwise (a margin inside its own error estimate somewhere), or when the
  check names another reason (an envelope still growing at the end of the horizon).

The reported margin, error estimate and worst instant are the ones that decide: for a
candidate the instant where margin + error is smallest, otherwise the instant where
margin - error is smallest.  ``relative_margin`` is the smallest margin/scale over the
run (the falsification search's objective).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = ["HOLDS", "VIOLATED", "UNDECIDED", "NOT_APPLICABLE", "VERDICTS", "ROUNDOFF", "UNDERFLOW",
           "Margins", "Check", "CheckTally", "finite_or_none", "judge", "not_applicable", "overall", "with_verdict",
           "withheld"]

Array = NDArray[np.float64]

HOLDS = "holds"
VIOLATED = "violated"
UNDECIDED = "undecided"
NOT_APPLICABLE = "not applicable"
VERDICTS = (HOLDS, VIOLATED, UNDECIDED, NOT_APPLICABLE)

#: relative round-off of a margin, in units of the terms compared (part of every error estimate)
ROUNDOFF = 1e-12
#: the squares that make up H (31) underflow to 0 below sqrt(tiny) ~ 1.5e-154: a square root of H,
#: as in (60) and (61), is known to no better than this times the square root of its coefficient
UNDERFLOW = float(np.sqrt(np.finfo(float).tiny))


@dataclass(frozen=True)
class Margins:
    """A check's margin series along one run (see the module docstring).

    ``z`` is the worst place at each instant (checks over the string); ``blocking`` a reason
    the check cannot hold whatever its margins (it is then at best undecided);
    ``first_violation``: a candidate is reported at its first violating instant instead of
    its worst (for running suprema, whose worst instant is always the last).  ``headroom``
    is a one-sided error: the true margin may exceed the computed one by ``error + headroom``
    but fall below it by ``error`` only (the underflow of H's squares lowers a computed
    bound, never raises it): it can keep a violation from being a candidate, never a
    margin from holding.
    """

    t: Array
    margin: Array
    scale: Array
    error: Array
    z: Array | None = None
    detail: str = ""
    blocking: str | None = None
    extra: dict[str, float] = field(default_factory=dict)
    first_violation: bool = False
    headroom: Array | float = 0.0

    def __post_init__(self) -> None:
        n = np.asarray(self.t).size
        for name in ("margin", "scale", "error"):
            if np.asarray(getattr(self, name)).shape != (n,):
                raise ValueError(f"Margins.{name} must have one value per instant ({n})")

    def lower(self) -> Array:
        """margin - error (non-finite margins count as -inf)."""
        m = np.where(np.isfinite(self.margin), self.margin, -np.inf)
        return m - self.error

    def upper(self) -> Array:
        """margin + error + headroom (non-finite margins count as -inf)."""
        m = np.where(np.isfinite(self.margin), self.margin, -np.inf)
        return m + self.error + self.headroom

    def relative(self) -> Array:
        with np.errstate(divide="ignore", invalid="ignore"):
            rel = np.where(self.scale > 0, self.margin / np.where(self.scale > 0, self.scale, 1.0),
                           np.sign(self.margin))
        return np.where(np.isfinite(self.margin), rel, -1.0)


@dataclass(frozen=True)
class Check:
    """One inequality along one run: verdict, the deciding margin, its error estimate and instant."""

    name: str
    statement: str
    margin: float
    relative_margin: float
    worst_time: float | None
    verdict: str
    error_estimate: float = 0.0
    worst_z: float | None = None
    needs_constants: bool = False
    detail: str = ""
    refined_margin: float | None = None
    extrapolated_margin: float | None = None
    extra: dict[str, float] = field(default_factory=dict)
    equations: str = ""
    kind: str = "inequality"
    strict: bool = False
    candidate: bool = False
    reason: str = ""
    refinement: dict[str, Any] | None = None

    @property
    def fails(self) -> bool:
        """Violated (confirmed by refinement)."""
        return self.verdict == VIOLATED

    @property
    def applicable(self) -> bool:
        return self.verdict != NOT_APPLICABLE

    def to_dict(self) -> dict[str, Any]:
        num = finite_or_none
        out = {"name": self.name, "statement": self.statement, "equations": self.equations, "kind": self.kind,
               "strict": self.strict, "margin": num(self.margin), "relative_margin": num(self.relative_margin),
               "worst_time": num(self.worst_time), "worst_z": num(self.worst_z), "verdict": self.verdict,
               "error_estimate": num(self.error_estimate), "candidate_violation": self.candidate,
               "reason": self.reason, "needs_constants": self.needs_constants, "detail": self.detail,
               "refined_margin": num(self.refined_margin), "extrapolated_margin": num(self.extrapolated_margin),
               "refinement": self.refinement}
        if self.extra:
            out["extra"] = {k: num(v) for k, v in self.extra.items()}
        return out


def finite_or_none(x: Any) -> float | None:
    """``float(x)`` for JSON, None where ``x`` is None or not finite."""
    return None if x is None or not math.isfinite(float(x)) else float(x)


@dataclass(frozen=True)
class CheckTally:
    """One check's verdicts over many cases: the cases it applies to and, of those, how many hold,
    are undecided without a violation candidate, have a violation candidate (a margin below minus its
    error estimate on the unrefined run) and are violated."""

    name: str
    applicable: int
    holds: int
    undecided: int
    candidates: int
    violated: int


def _fmt(x: float) -> str:
    return f"{x:.6g}"


def judge(name: str, statement: str, series: Margins, *, strict: bool, needs_constants: bool,
          equations: str = "", kind: str = "inequality") -> Check:
    """The verdict of one run's margin series (the module docstring's rule); candidates stay undecided."""
    extra = dict(series.extra)

    def make(margin: float, rel: float, t: float | None, verdict: str, error: float, z: float | None,
             cand: bool, reason: str) -> Check:
        return Check(name, statement, margin, rel, t, verdict, error, z, needs_constants, series.detail,
                     extra=extra, equations=equations, kind=kind, strict=strict, candidate=cand, reason=reason)

    if series.t.size == 0:
        return make(math.nan, math.nan, None, UNDECIDED, 0.0, None, False, "no stored instant to check")
    lower, upper = series.lower(), series.upper()
    rel = float(np.min(series.relative()))
    bad = (upper <= 0) if strict else (upper < 0)
    cand = bool(np.any(bad))
    if cand:
        k = int(np.argmax(bad)) if series.first_violation else int(np.argmin(upper))
    else:
        k = int(np.argmin(lower))
    finite = np.where(np.isfinite(series.margin), series.margin, -np.inf)
    j = int(np.argmin(finite))
    extra.update({"min_margin": float(finite[j]), "min_margin_time": float(series.t[j]),
                  "min_margin_error": float(series.error[j])})
    m, e, t = float(series.margin[k]), float(series.error[k]), float(series.t[k])
    if not math.isfinite(m):
        m = -math.inf
    z = None if series.z is None else float(series.z[k])
    at = f"at t = {_fmt(t)} s" + ("" if z is None else f", z = {_fmt(z)}")
    if cand:
        verdict = UNDECIDED
        reason = (f"margin {_fmt(m)} is below minus its error estimate {_fmt(e)} {at}: a violation on this run, "
                  "not yet confirmed by refinement")
    else:
        exact_zero = (not strict) and bool(np.all(lower >= 0))
        if bool(np.all(lower > 0)) or exact_zero:
            verdict = HOLDS
            reason = (f"the margin exceeds its error estimate at every instant; smallest excess {at}: "
                      f"{_fmt(m)} > {_fmt(e)}")
        else:
            verdict = UNDECIDED
            reason = f"margin {_fmt(m)} lies within its error estimate {_fmt(e)} {at}"
        if verdict == HOLDS and series.blocking:
            verdict = UNDECIDED
            reason = series.blocking
    return make(m, rel, t, verdict, e, z, cand, reason)


def not_applicable(name: str, statement: str, reason: str, *, equations: str = "", kind: str = "inequality",
                   strict: bool = False) -> Check:
    """A Lyapunov check without valid constants."""
    return Check(name, statement, math.nan, math.nan, None, NOT_APPLICABLE, needs_constants=True, detail=reason,
                 equations=equations, kind=kind, strict=strict, reason=reason)


def overall(checks: tuple[Check, ...] | list[Check]) -> str:
    """violated if any check is; else undecided if any applicable check is; else holds."""
    verdicts = {c.verdict for c in checks if c.applicable}
    if VIOLATED in verdicts:
        return VIOLATED
    if UNDECIDED in verdicts:
        return UNDECIDED
    return HOLDS


def withheld(check: Check, reason: str) -> Check:
    """``check`` on a run that is not the loop it claims to be: undecided whatever its margin (never refined)."""
    if not check.applicable:
        return check
    return replace(check, verdict=UNDECIDED, candidate=False, reason=reason)


def with_verdict(check: Check, verdict: str, reason: str, **changes: Any) -> Check:
    """``check`` re-judged (by refinement)."""
    return replace(check, verdict=verdict, reason=reason, **changes)
