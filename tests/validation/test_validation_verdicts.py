"""Three-valued verdicts and refinement at matched times, on margin series with known answers."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from stabcheck.validation.refine import (
    CONFIRMED,
    DISMISSED,
    NOT_REACHED,
    UNRESOLVED,
    compare,
    decide,
    margin_at,
)
from stabcheck.validation.verdicts import HOLDS, UNDECIDED, VIOLATED, Margins, judge, overall

finite = st.floats(-1e3, 1e3, allow_nan=False, allow_infinity=False)
positive = st.floats(0.0, 1e3, allow_nan=False, allow_infinity=False)


def series(margin, error, t=None, **kw) -> Margins:
    margin = np.asarray(margin, dtype=float)
    t = np.arange(margin.size, dtype=float) if t is None else np.asarray(t, dtype=float)
    return Margins(t, margin, np.ones_like(margin), np.asarray(error, dtype=float) + 0 * margin, **kw)


@settings(max_examples=300)
@given(st.lists(st.tuples(finite, positive), min_size=1, max_size=30), st.booleans())
@example([(1621.7, 3763.9)], False)           # the issue's (54) at the paper gains: inside its error estimate
@example([(0.0098, 0.058)], False)            # and at omega_x = 1e-12
@example([(0.0, 0.0)], False)                 # a non-strict inequality met with equality, exactly
@example([(0.0, 0.0)], True)                  # a strict one: |p(s,t)| = B is a violation candidate
def test_the_verdict_follows_the_rule(pairs, strict) -> None:
    m = np.array([p[0] for p in pairs])
    e = np.array([p[1] for p in pairs])
    c = judge("x", "", series(m, e), strict=strict, needs_constants=False)
    lower, upper = m - e, m + e
    cand = bool(np.any(upper <= 0)) if strict else bool(np.any(upper < 0))
    holds = (not cand) and (bool(np.all(lower > 0)) or (not strict and bool(np.all(lower >= 0))))
    assert c.candidate == cand
    assert c.verdict == (HOLDS if holds else UNDECIDED)          # one run never confirms a violation
    assert c.verdict != VIOLATED
    # the reported triple explains the verdict
    if c.verdict == HOLDS:
        assert c.margin - c.error_estimate >= 0
    elif c.candidate:
        assert c.margin + c.error_estimate <= 0
        assert c.margin + c.error_estimate == pytest.approx(float(upper.min()))
    else:
        assert c.margin - c.error_estimate <= 0
    assert c.relative_margin == pytest.approx(float(m.min()))
    assert c.extra["min_margin"] == float(m.min())


def test_the_issues_numbers_are_undecided() -> None:
    for m, e in ((1621.7, 3763.9), (0.0098, 0.058)):
        assert judge("(54)", "", series([5.0 * m, m], [0.0, e]), strict=False, needs_constants=True).verdict \
            == UNDECIDED


def test_headroom_keeps_a_lowered_bound_from_being_a_candidate_but_not_from_failing_to_hold() -> None:
    c = judge("(60)", "", series([-2e-206], [0.0], headroom=1.5e-154), strict=False, needs_constants=True)
    assert not c.candidate and c.verdict == UNDECIDED
    c = judge("(60)", "", series([0.0], [0.0], headroom=1.5e-154), strict=False, needs_constants=True)
    assert c.verdict == HOLDS


def test_blocking_reason_keeps_a_check_from_holding() -> None:
    c = judge("x bounded", "", series([5.0, 4.0], [0.0, 0.0], blocking="still growing"), strict=True,
              needs_constants=False)
    assert c.verdict == UNDECIDED and c.reason == "still growing"


def test_first_violation_reports_the_first_violating_instant() -> None:
    c = judge("x bounded", "", series([1.0, -0.5, -3.0], [0.0, 0.0, 0.0], first_violation=True), strict=True,
              needs_constants=False)
    assert c.candidate and c.worst_time == 1.0 and c.margin == -0.5


def test_overall() -> None:
    make = lambda v: judge("a", "", series([v], [0.0]), strict=False, needs_constants=False)
    assert overall([make(1.0)]) == HOLDS
    assert overall([make(1.0), make(-1.0)]) == UNDECIDED


# --- refinement -------------------------------------------------------------------------------

def test_margin_at_reads_samples_and_interpolates_between_them() -> None:
    s = series([1.0, 3.0, 7.0], [0.1, 0.2, 0.4], t=[0.0, 1.0, 2.0])
    assert margin_at(s, 1.0, 1.0) == (3.0, 0.2)
    value, err = margin_at(s, 1.5, 1.0)
    assert value == pytest.approx(5.0) and err == pytest.approx(0.4 + 2.0)
    assert margin_at(s, 2.5, 1.0) is None


def ladder(limit: float, C: float, h: float = 1.0, t_star: float = 3.0, error: float = 0.0):
    """Three levels whose margin at t* is limit + C (h/2^k)^2 (second order, like the scheme)."""
    t = np.arange(0.0, 10.0, 0.5)
    out = []
    for k in range(3):
        m = np.full(t.size, 1.0)
        m[t == t_star] = limit + C * (h / 2 ** k) ** 2
        out.append((f"h/{2 ** k}", series(m, np.full(t.size, error), t=t)))
    return out


@settings(max_examples=200)
@given(st.floats(-10, 10).filter(lambda x: abs(x) > 1e-6), st.floats(-50, 50), st.floats(0, 0.1))
def test_a_second_order_ladder_is_never_decided_wrongly(limit: float, C: float, error: float) -> None:
    """m_k = m_0 + C h_k^2: confirmed only if m_0 < 0, dismissed only if m_0 > 0 (the band contains the limit)."""
    comp = compare("c", 3.0, ladder(limit, C, error=error), 0.5, strict=False)
    if comp.outcome == CONFIRMED:
        assert limit < 0
    elif comp.outcome == DISMISSED:
        assert limit > 0
    assert comp.outcome != NOT_REACHED
    if abs(C) > 1e-6 * (1 + abs(limit)):     # above round-off: the order is observed exactly
        assert comp.observed_order == pytest.approx(2.0, abs=1e-6)
        assert comp.extrapolated == pytest.approx(limit, abs=1e-9 * (1 + abs(C)))


def test_a_clear_second_order_violation_is_confirmed_and_an_artefact_dismissed() -> None:
    assert compare("c", 3.0, ladder(-1.0, 0.5), 0.5, strict=False).outcome == CONFIRMED
    assert compare("c", 3.0, ladder(+1.0, -4.0), 0.5, strict=False).outcome == DISMISSED


def test_levels_that_drift_apart_decide_nothing() -> None:
    t = np.arange(0.0, 10.0, 0.5)
    levels = []
    for k, v in enumerate((-1.0, -2.0, -4.0)):           # differences grow: no convergence at t*
        m = np.ones(t.size)
        m[6] = v
        levels.append((f"h/{2 ** k}", series(m, np.zeros(t.size), t=t)))
    comp = compare("c", 3.0, levels, 0.5, strict=False)
    assert comp.outcome == UNRESOLVED and comp.uncertainty is None


def test_a_refined_run_that_stops_before_the_violation_cannot_dismiss_it() -> None:
    """The issue's case: a base (54) margin of -49.9 at t = 16.79 s; the refined run stops at 0.206 s with a
    positive minimum.  Compared at the matched time, the refined run has no value there: undecided."""
    base = series([1.0, -49.9], [0.0, 1.0], t=[1.0, 16.79])
    refined = series([0.5, 2.0], [0.0, 0.0], t=[0.1, 0.206])
    comp = compare("(54)", 16.79, [("h", base), ("h/2", refined)], 0.001, strict=False)
    assert comp.outcome == NOT_REACHED
    check = judge("(54)", "", base, strict=False, needs_constants=True)
    assert check.candidate and check.worst_time == 16.79
    decided = decide(check, comp, judge("(54)", "", refined, strict=False, needs_constants=True))
    assert decided.verdict == UNDECIDED and "ends before the base violation" in decided.reason


def test_a_dismissed_violation_holds_only_if_the_finest_level_holds() -> None:
    base = series([1.0, -5.0], [0.0, 0.0], t=[0.0, 1.0])
    check = judge("c", "", base, strict=False, needs_constants=False)
    levels = ladder(1.0, -4.0, t_star=1.0)
    comp = compare("c", 1.0, levels, 0.5, strict=False)
    assert comp.outcome == DISMISSED
    finest_holds = judge("c", "", levels[-1][1], strict=False, needs_constants=False)
    assert finest_holds.verdict == HOLDS
    decided = decide(check, comp, finest_holds)
    # a "holds" always reports a margin above its error estimate: the finest level's
    assert decided.verdict == HOLDS and decided.margin == finest_holds.margin > decided.error_estimate
    assert decided.refinement["margins"] == list(comp.margins) and "margin -5 at t = 1 s" in decided.reason
    finest_bad = judge("c", "", series([1.0, 0.0], [0.0, 0.5], t=[0.0, 1.0]), strict=False, needs_constants=False)
    assert decide(check, comp, finest_bad).verdict == UNDECIDED


def test_a_continuous_time_reference_decides_alone() -> None:
    base = series([-1.0], [0.0], t=[2.0])
    comp = compare("c", 2.0, [("h", base)], 0.1, strict=False, reference=("continuous-time", series([-0.9], [0.1],
                                                                                                     t=[2.0])))
    assert comp.outcome == CONFIRMED and math.isclose(comp.margins[-1], -0.9)
