"""Refinement that compares like with like: a violation is confirmed, dismissed or left undecided.

A violation candidate of a run (margin + error < 0 at the instant t*) is re-examined on
the same case simulated at refinement levels h/2 and h/4 (dt and dz halved together, the
stored instants kept: :meth:`~stabcheck.validation.simulation.RunSettings.level`):

1. *Matched times.*  Each level's margin is read at t* itself (the stored instant, or the
   interval midpoint for (54); an off-grid t* such as the instant a run left the barrier's
   domain is interpolated linearly between the level's neighbouring samples, half their
   difference added to the error).  A level whose run ends before t* has not reached the
   violation: it can neither confirm nor dismiss it, and the verdict is undecided.
2. *Observed order before extrapolation.*  From the three margins m_h, m_h/2, m_h/4 at t*,
   p = log2(|m_h - m_h/2| / |m_h/2 - m_h/4|).  The finest margin m_h/4 is given an
   uncertainty band by Roache's grid convergence index, GCI = Fs |m_h/2 - m_h/4| / (2^2 - 1)
   plus the finest level's own error estimate: with Fs = 1.25 when the observed order is
   that of the scheme (|p - 2| <= :data:`ORDER_TOLERANCE`; the Richardson extrapolation
   m_h/4 + (m_h/4 - m_h/2)/3 is then reported too), with the cautious Fs = 3 when it is not
   but the differences do not grow (|m_h/2 - m_h/4| <= |m_h - m_h/2|).  When they grow,
   the levels are not converging at t*: no band, undecided.
3. *Decision.*  The band below 0 (its top <= 0 for a strict inequality): violated,
   confirmed.  The band above 0: the base violation is dismissed as a discretisation error
   at t*, and the verdict is the finest level's own verdict of the check if that holds
   (reported with the finest level's margin, error estimate and worst instant), else
   undecided.  A band containing 0: undecided.

Where the simulator provides a converged continuous-time method
(:func:`~stabcheck.validation.simulation.continuous_time_reference`), its run replaces the
ladder: its margin at t* with its error estimate decides by the same rule 3.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from stabcheck.validation.verdicts import HOLDS, UNDECIDED, VIOLATED, Check, Margins, with_verdict

__all__ = ["ORDER", "ORDER_TOLERANCE", "SAFETY_VERIFIED", "SAFETY_UNVERIFIED", "Comparison", "margin_at",
           "compare", "decide"]

#: the scheme's order in h (dt and dz halved together: leapfrog, central differences)
ORDER = 2.0
#: an observed order within this of ORDER counts as the scheme's (asymptotic range)
ORDER_TOLERANCE = 0.5
#: Roache's safety factors of the grid convergence index: order verified, and not verified
SAFETY_VERIFIED = 1.25
SAFETY_UNVERIFIED = 3.0
#: two instants closer than this fraction of the stored spacing are the same instant
MATCH = 1e-6

CONFIRMED = "confirmed"
DISMISSED = "dismissed"
UNRESOLVED = "unresolved"
NOT_REACHED = "not reached"


def margin_at(series: Margins, t_star: float, spacing: float) -> tuple[float, float] | None:
    """(margin, error) of ``series`` at ``t_star``; None when the series ends before it.

    The sample at t* when there is one (within MATCH spacing), else linear interpolation
    between the neighbouring samples with half their difference added to the error.
    """
    t = series.t
    if t.size == 0 or t_star > t[-1] + MATCH * spacing or t_star < t[0] - MATCH * spacing:
        return None
    k = int(np.argmin(np.abs(t - t_star)))
    m = series.margin
    if abs(t[k] - t_star) <= MATCH * spacing:
        return float(m[k]), float(series.error[k])
    j = int(np.searchsorted(t, t_star))
    j = min(max(j, 1), t.size - 1)
    w = (t_star - t[j - 1]) / (t[j] - t[j - 1])
    a, b = float(m[j - 1]), float(m[j])
    if not (math.isfinite(a) and math.isfinite(b)):
        return (min(a, b), 0.0)
    value = (1 - w) * a + w * b
    err = max(float(series.error[j - 1]), float(series.error[j])) + 0.5 * abs(b - a)
    return value, err


@dataclass(frozen=True)
class Comparison:
    """One check's margins at the matched time t* on each level, and what they decide.

    ``uncertainty`` is the half-width of the band around the finest margin that decides
    (the grid convergence index plus the finest error estimate); ``extrapolated`` the
    Richardson value, given only when the observed order is the scheme's.
    """

    check: str
    time: float
    levels: tuple[str, ...]
    margins: tuple[float | None, ...]
    errors: tuple[float | None, ...]
    observed_order: float | None
    extrapolated: float | None
    uncertainty: float | None
    outcome: str
    reason: str

    def to_dict(self) -> dict[str, Any]:
        def num(x: float | None) -> float | None:
            return None if x is None or not math.isfinite(x) else float(x)
        return {"check": self.check, "time": self.time, "levels": list(self.levels),
                "margins": [num(m) for m in self.margins], "errors": [num(e) for e in self.errors],
                "observed_order": num(self.observed_order), "extrapolated": num(self.extrapolated),
                "uncertainty": num(self.uncertainty), "outcome": self.outcome,
                "reason": self.reason}


def _g(x: float) -> str:
    return f"{x:.6g}"


def _decision(value: float, error: float, strict: bool) -> str:
    if value + error < 0 or (strict and value + error <= 0):
        return CONFIRMED
    if value - error > 0:
        return DISMISSED
    return UNRESOLVED


def compare(name: str, t_star: float, levels: Sequence[tuple[str, Margins | None]], spacing: float, *,
            strict: bool, reference: tuple[str, Margins] | None = None) -> Comparison:
    """Compare the margins of ``levels`` (label, series; the base first) at ``t_star`` (module docstring).

    ``reference`` (label, series) is a converged continuous-time run: when given, it decides.
    """
    labels = tuple(label for label, _ in levels)
    read = [None if s is None else margin_at(s, t_star, spacing) for _, s in levels]
    margins = tuple(None if r is None else r[0] for r in read)
    errors = tuple(None if r is None else r[1] for r in read)
    if reference is not None:
        got = margin_at(reference[1], t_star, spacing)
        if got is None:
            return Comparison(name, t_star, labels + (reference[0],), margins + (None,), errors + (None,), None, None,
                              None, NOT_REACHED, f"the {reference[0]} run ends before t* = {_g(t_star)} s")
        outcome = _decision(got[0], got[1], strict)
        return Comparison(name, t_star, labels + (reference[0],), margins + (got[0],), errors + (got[1],), None,
                          got[0], got[1], outcome, f"the {reference[0]} run's margin at t* = {_g(t_star)} s is "
                          f"{_g(got[0])} (error {_g(got[1])})")
    missing = [labels[i] for i, r in enumerate(read) if r is None]
    if missing:
        return Comparison(name, t_star, labels, margins, errors, None, None, None, NOT_REACHED,
                          f"the run at {', '.join(missing)} ends before the base violation's time t* = {_g(t_star)} s: "
                          "it can neither confirm nor dismiss it")
    if len(read) < 3:
        return Comparison(name, t_star, labels, margins, errors, None, None, None, UNRESOLVED,
                          "fewer than three levels: no observed order, no extrapolation")
    got3 = [r for r in read[-3:] if r is not None]
    (m0, _), (m1, _), (m2, e2) = got3
    seq = f"margins {', '.join(_g(m) for m in (m0, m1, m2))} at t* = {_g(t_star)} s"
    if not all(math.isfinite(m) for m in (m0, m1, m2)):
        every = all(m == -math.inf for m in (m0, m1, m2))
        return Comparison(name, t_star, labels, margins, errors, None, None, 0.0, CONFIRMED if every else UNRESOLVED,
                          f"non-finite {seq}" + (" at every level" if every else ": the levels disagree"))
    d01, d12 = m0 - m1, m1 - m2
    order = math.log2(abs(d01) / abs(d12)) if d01 != 0 and d12 != 0 else None
    text = "undefined" if order is None else f"{order:.3g}"
    richardson = m2 - d12 / (2 ** ORDER - 1)
    if order is not None and abs(order - ORDER) <= ORDER_TOLERANCE:
        error = SAFETY_VERIFIED * abs(d12) / (2 ** ORDER - 1) + e2
        how = (f"observed order {text} (the scheme's {ORDER:g}): finest margin {_g(m2)} +- {_g(error)} (grid "
               f"convergence index, Fs = {SAFETY_VERIFIED:g}); extrapolated {_g(richardson)}")
        extrapolated: float | None = richardson
    elif abs(d12) <= abs(d01):
        error = SAFETY_UNVERIFIED * abs(d12) / (2 ** ORDER - 1) + e2
        how = (f"observed order {text}, not the scheme's {ORDER:g}, the differences not growing: finest margin "
               f"{_g(m2)} +- {_g(error)} (grid convergence index, Fs = {SAFETY_UNVERIFIED:g}); no extrapolation")
        extrapolated = None
    else:
        return Comparison(name, t_star, labels, margins, errors, order, None, None, UNRESOLVED,
                          f"{seq}: the differences between levels grow ({_g(abs(d01))}, then {_g(abs(d12))}; observed "
                          f"order {text}): the levels do not converge at t*, so no extrapolation and no decision")
    value = m2
    outcome = _decision(value, error, strict)
    return Comparison(name, t_star, labels, margins, errors, order, extrapolated, error, outcome, f"{seq}; {how}")


def decide(check: Check, comparison: Comparison, finest: Check | None) -> Check:
    """The verdict of a violation candidate after ``comparison`` (rule 3 of the module docstring)."""
    info = {"refinement": comparison.to_dict(), "refined_margin": comparison.margins[-1],
            "extrapolated_margin": comparison.extrapolated}
    note = "; refined: " + comparison.reason
    detail = (check.detail + note) if check.detail else note[2:]
    if comparison.outcome == CONFIRMED:
        return with_verdict(check, VIOLATED, f"{check.reason.split(':')[0]}: confirmed by refinement ("
                            f"{comparison.reason})", detail=detail, **info)
    if comparison.outcome == DISMISSED:
        if finest is not None and finest.verdict == HOLDS:
            # the verdict is the finest level's, and so are the margin, error estimate and instant reported
            return with_verdict(check, HOLDS, f"the base run's violation (margin {_g(check.margin)} at t = "
                                f"{_g(check.worst_time or 0.0)} s) is a discretisation error: refinement dismisses it "
                                f"({comparison.reason}), and at the finest level the check holds ({finest.reason})",
                                detail=detail, margin=finest.margin, relative_margin=finest.relative_margin,
                                worst_time=finest.worst_time, error_estimate=finest.error_estimate,
                                worst_z=finest.worst_z, **info)
        why = "" if finest is None else f" (finest level: {finest.verdict}: {finest.reason})"
        return with_verdict(check, UNDECIDED, f"refinement dismisses the base run's violation at t* "
                            f"({comparison.reason}), but the check does not hold at the finest level{why}",
                            detail=detail, **info)
    return with_verdict(check, UNDECIDED, f"{check.reason.split(':')[0]}, but refinement neither confirms nor "
                        f"dismisses it: {comparison.reason}", detail=detail, **info)
