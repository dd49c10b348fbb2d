"""Property tests: the checks on hypothesis-drawn cases (strategies shared with the search and the draw).

What is asserted on every example:

* the strategies' guarantees: p(0,0) = 0, |p(s,0)| < B, |d(t)| <= D;
* (36) holds along every trajectory at a valid point (sharpened mode, paper gains);
* |u| <= uM (57) holds;
* the constraint check agrees with the simulator's own monitor (an independent
  computation) and the Lyapunov checks are computed wherever they are defined;
* no proved inequality is confirmed violated after refinement.
"""

from __future__ import annotations

import math
import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings

from sim.monitors import compute_monitors
from stabcheck.model.params import PRESETS, Design
from stabcheck.validation.cases import Case, paper_case
from stabcheck.validation.checks import BY_NAME, LYAPUNOV_CHECKS
from stabcheck.validation.point import choose_point
from stabcheck.validation.runner import validate_case, validate_many, validate_trajectory
from stabcheck.validation.simulation import RunSettings, simulate_case
from stabcheck.validation.strategies import case_strategy, cases_strategy, design_strategy

PLANT, GAINS = PRESETS["paper"]
DESIGN = Design(PLANT, GAINS)
SHARPENED = choose_point(DESIGN, "sharpened")
BATCH = 20
SETTINGS = RunSettings(t_end=20.0)


@settings(max_examples=200)
@given(case_strategy())
def test_strategies_keep_their_guarantees(case: Case) -> None:
    z = np.linspace(0.0, float(PLANT.s), 201)
    p0 = case.initial_deflection(PLANT, GAINS)(z)
    v0 = case.initial_velocity(PLANT)(z)
    t = np.linspace(0.0, 20.0, 4001)
    d = case.disturbance_function(PLANT, 20.0)(t)
    assert p0[0] == 0.0 and v0[0] == 0.0
    assert abs(p0[-1]) < float(GAINS.B) and np.max(np.abs(p0)) <= (1 - case.margin) * float(GAINS.B) + 1e-15
    assert np.max(np.abs(d)) <= float(PLANT.D) * (1 + 1e-12)
    assert Case.from_vector(case.to_vector()) == case


#: found by hypothesis (shrunk): zero deflection, an initial velocity of two modes, constant d = D.
#: (54) is violated by -1454 at t = 0.0225 s on the base grid (dt = 1e-4, dz = 0.05), far beyond the
#: Nussbaum quadrature's bound (0.01) but within the controller's resolution (1.8e3): the input chatters
#: between -uM and uM from one step to the next and the Adams-Bashforth update of x steps against the
#: sign of x'.  Inside its own error estimate: undecided (it used to be called a numerical artefact).
SHRUNK_54 = Case.from_vector((0.0, 0.0, 0.0, 0.0, 0.0, 0.390625, 0.65625, 0.015625, 0.7109375, 0.0, 1.0, 0.0,
                              1.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.5, 0.0, 0.0, 0.0))
#: found by hypothesis (shrunk): everything zero but ub(0) = 2.1e-204 and a constant d weight.  The
#: field then stays of size ~1e-206, whose squares underflow, so H = 0 and (60) "failed" by -1.95e-206
#: at every resolution.  Underflow can only lower the computed bound (verdicts.UNDERFLOW, one-sided
#: headroom), so that is no violation candidate; nor does the check hold.
SHRUNK_60_UNDERFLOW = Case.from_vector((0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0,
                                        0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 2.116435993625391e-204))
PROVED = ("(54)", "(55)", "(56)", "(61)", "(60)", "(36) lower", "(36) upper")


def _assert_checks(r, run) -> None:
    for name in ("(36) lower", "(36) upper", "saturation"):
        assert r.check(name).verdict == "holds", (name, r.check(name), r.case)
    constraint = r.check("constraint")
    left = r.run["stop_reason"] == "left_barrier_domain"
    resolved = run.resolution.resolved
    assert (constraint.verdict == "holds") == (resolved and not left
                                               and constraint.margin > constraint.error_estimate)
    if resolved:
        # the simulator's monitor (independent code) agrees on the constraint
        assert (compute_monitors(run.trajectory).first_breach_time is None) == (constraint.verdict == "holds")
    else:
        # a run that does not resolve the controller is not the loop: every dynamic check is withheld
        assert all(c.verdict in ("undecided", "not applicable") for c in r.checks if not BY_NAME[c.name].pointwise)
    for c in r.checks:
        assert c.verdict in ("holds", "undecided", "not applicable"), c   # nothing is violated unrefined
        assert (c.verdict == "holds") <= (c.margin > c.error_estimate or c.margin == c.error_estimate == 0)
    for name in LYAPUNOV_CHECKS:
        c = r.check(name)
        assert c.worst_time is not None and not math.isnan(c.margin)


@settings(max_examples=200)
@given(case_strategy())
def test_checks_on_drawn_trajectories(case: Case) -> None:
    """200 drawn cases of 20 s each (ci profile), one per example so that a failure shrinks.

    (36) and |u| <= uM hold outright; the constraint agrees with the simulator's monitor; every
    Lyapunov margin is computed (finite worst instant).
    """
    run = simulate_case(DESIGN, case, SETTINGS)
    _assert_checks(validate_trajectory(run, DESIGN, SHARPENED, case), run)


@settings(max_examples=12)
@given(case_strategy())
@example(case=SHRUNK_54)
@example(case=SHRUNK_60_UNDERFLOW)
def test_no_counterexample_to_the_proved_inequalities(case: Case) -> None:
    """A violation candidate of (36), (54)-(56), (60) or (61) is refined (h/2, h/4) and must not be confirmed.

    Shorter horizon (2 s) because every violating case is simulated again at h/2 and h/4.
    """
    r = validate_case(DESIGN, SHARPENED, case, RunSettings(t_end=2.0), refine=True, convergence=False)
    for name in PROVED:
        assert r.check(name).verdict != "violated", (name, r.check(name), case.to_dict())


def test_the_paper_case_is_not_resolved_so_its_dynamic_checks_are_withheld() -> None:
    """At the paper's gains and initial state x'(0) = -2.4e11/s: no dt of the ordinary scheme resolves x's
    phase, so the run is not the continuous-time loop and no dynamic check decides anything (the
    fast-Nussbaum method, sim.fast, is what simulates this regime).  The pointwise checks still hold."""
    r = validate_case(DESIGN, SHARPENED, paper_case(), RunSettings(t_end=0.01), refine=True, convergence=False)
    for name in ("x bounded", "ub bounded", "constraint", "(54)", "(56)", "(61)"):
        c = r.check(name)
        assert c.verdict == "undecided" and not c.candidate and c.reason.startswith("withheld"), c
    assert any("does not resolve the controller's fast dynamics" in note for note in r.notes)
    for name in ("(36) lower", "(36) upper", "saturation"):
        assert r.check(name).verdict == "holds"
    assert r.status == "undecided"


@settings(max_examples=2, suppress_health_check=[HealthCheck.large_base_example, HealthCheck.too_slow])
@given(cases_strategy(BATCH))
def test_checks_on_an_ensemble(cases: list[Case]) -> None:
    """The ensemble path gives the same verdicts as the one-by-one path."""
    results = validate_many(DESIGN, SHARPENED, cases, SETTINGS, batch=BATCH)
    for case, r in zip(cases[:3], results[:3], strict=False):
        single = validate_trajectory(simulate_case(DESIGN, case, SETTINGS), DESIGN, SHARPENED, case)
        assert [c.verdict for c in single.checks] == [c.verdict for c in r.checks]
        assert [c.margin for c in single.checks] == pytest.approx([c.margin for c in r.checks], nan_ok=True)


@settings(max_examples=3)
@given(design_strategy(PLANT, GAINS, relative=0.1), case_strategy(max_amplitude=0.2))
@example(design=(PLANT, GAINS.replace(k1="1.5")), case=paper_case())
def test_perturbed_designs(design: tuple, case: Case) -> None:
    """(36) holds at every perturbed design with a valid point; without one no Lyapunov check applies."""
    plant, gains = design
    d = Design(plant, gains)
    choice = choose_point(d, "sharpened")
    result = validate_many(d, choice, [case], RunSettings(t_end=5.0))[0]
    if choice.valid:
        for name in ("(36) lower", "(36) upper"):
            assert result.check(name).verdict == "holds"
        assert result.bound61 is not None and result.bound61["t0"] > 0
    else:
        assert result.bound61 is None
        assert all(result.check(n).verdict == "not applicable" for n in LYAPUNOV_CHECKS)


def test_the_shrunk_54_violation_is_undecided_not_dismissed() -> None:
    """The case hypothesis shrank: a (54) margin of -1454 inside the controller-resolution error: undecided.

    It is no violation candidate (so nothing refines it away) and it never reads "holds"."""
    r = validate_case(DESIGN, SHARPENED, SHRUNK_54, RunSettings(t_end=0.1), refine=True, convergence=False)
    series = r.margins["(54)"]
    k = int(np.argmin(series.margin))
    c = r.check("(54)")
    assert c.verdict == "undecided" and not c.candidate and c.refinement is None
    if series.margin[k] < 0:
        # a negative margin that is no candidate lies inside its error estimate (or the run is withheld)
        assert -series.margin[k] <= series.error[k] or c.reason.startswith("withheld")


def test_the_shrunk_underflow_case_is_no_violation() -> None:
    """Field ~1e-206: H's squares underflow, (60) 'fails' by -2e-206; the one-sided headroom keeps it from
    being a candidate, and it does not hold either."""
    r = validate_case(DESIGN, SHARPENED, SHRUNK_60_UNDERFLOW, RunSettings(t_end=1.0), refine=True,
                      convergence=False)
    c = r.check("(60)")
    assert -1e-200 < c.margin < 0 and not c.candidate and c.verdict == "undecided"
