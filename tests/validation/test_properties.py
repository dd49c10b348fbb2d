"""Property tests: the checks on hypothesis-drawn cases (strategies shared with the search).

The ``ci`` profile runs 10 examples of 20 cases each (200 trajectories of 20 s) through
the simulator's ensemble path.  What is asserted on every example:

* the strategies' guarantees: p(0,0) = 0, |p(s,0)| < B, |d(t)| <= D;
* (36) holds along every trajectory at a valid point (sharpened mode, paper gains);
* |u| <= uM (57) holds;
* the constraint check agrees with the simulator's own monitor (an independent
  computation) and the Lyapunov checks are finite wherever they are defined;
* no violation of (54)-(56) or (61) is larger than its estimated numerical error
  (a violation beyond it would be a counterexample candidate, to be refined).
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings

from stabcheck.model.params import PRESETS, Design
from stabcheck.validation.cases import Case, case_strategy, cases_strategy, design_strategy, paper_case
from stabcheck.validation.validate import (
    LYAPUNOV_CHECKS,
    RunSettings,
    choose_point,
    simulate_case,
    validate_case,
    validate_many,
    validate_trajectory,
)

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
#: sign of x'.  With dt and dz halved the violation does not survive (numerical artefact).
SHRUNK_54 = Case.from_vector((0.0, 0.0, 0.0, 0.0, 0.0, 0.390625, 0.65625, 0.015625, 0.7109375, 0.0, 1.0, 0.0,
                              1.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.5, 0.0, 0.0, 0.0))
#: found by hypothesis (shrunk): everything zero but ub(0) = 2.1e-204 and a constant d weight.  The
#: field then stays of size ~1e-206, whose squares underflow, so H = 0 and (60) "failed" by -1.95e-206
#: at every resolution.  A margin below validate.UNDERFLOW (sqrt of the smallest normal float) is
#: lost to underflow and is not a violation.
SHRUNK_60_UNDERFLOW = Case.from_vector((0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0,
                                        0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 2.116435993625391e-204))
PROVED = ("(54)", "(55)", "(56)", "(61)", "(60)", "(36) lower", "(36) upper")


def _assert_checks(r, traj) -> None:
    from sim.monitors import compute_monitors

    for name in ("(36) lower", "(36) upper", "saturation"):
        assert r.check(name).verdict == "holds", (name, r.check(name), r.case)
    constraint = r.check("constraint")
    left = r.run["stop_reason"] == "left_barrier_domain"
    assert (constraint.verdict == "holds") == (not left and constraint.margin > 0)
    # the simulator's monitor (independent code) agrees on the constraint
    assert (compute_monitors(traj).first_breach_time is None) == (constraint.verdict == "holds")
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
    traj = simulate_case(DESIGN, case, SETTINGS)
    r = replace(validate_trajectory(traj, DESIGN, SHARPENED), case=case.to_dict())
    _assert_checks(r, traj)


@settings(max_examples=12)
@given(case_strategy())
@example(case=SHRUNK_54)
@example(case=SHRUNK_60_UNDERFLOW)
def test_no_counterexample_to_the_proved_inequalities(case: Case) -> None:
    """A violation of (54)-(56), (60) or (61) is refined (dt, dz halved) and must not survive.

    Shorter horizon (5 s) because every violating case is simulated again at dt/2, dz/2.
    """
    settings_5s = RunSettings(t_end=5.0)
    r = validate_case(DESIGN, SHARPENED, case, settings_5s, refine=True, convergence=False)
    for name in PROVED:
        assert r.check(name).verdict != "counterexample", (name, r.check(name), case.to_dict())


@pytest.mark.xfail(strict=True, reason="finding: with the paper's gains the Nussbaum state x and the command "
                                       "ub run away (|x| > 1e6, |ub| > 1e6 uM) and the violation survives "
                                       "refinement; see docs/validation.md")
@settings(max_examples=5)
@given(case_strategy())
@example(case=paper_case())   # the paper's own Section IV case: sup |ub| ~ 1e50, sup |x| ~ 1e19
def test_ub_and_x_stay_bounded(case: Case) -> None:
    r = validate_case(DESIGN, SHARPENED, case, RunSettings(t_end=20.0), refine=True, convergence=False)
    assert r.check("ub bounded").verdict == "holds" and r.check("x bounded").verdict == "holds", r.case


@settings(max_examples=2, suppress_health_check=[HealthCheck.large_base_example, HealthCheck.too_slow])
@given(cases_strategy(BATCH))
def test_checks_on_an_ensemble(cases: list[Case]) -> None:
    """The ensemble path gives the same verdicts as the one-by-one path."""
    results = validate_many(DESIGN, SHARPENED, cases, SETTINGS, batch=BATCH)
    for case, r in zip(cases[:3], results[:3], strict=False):
        single = validate_trajectory(simulate_case(DESIGN, case, SETTINGS), DESIGN, SHARPENED)
        assert [c.verdict for c in single.checks] == [c.verdict for c in r.checks]
        assert [c.margin for c in single.checks] == pytest.approx([c.margin for c in r.checks], nan_ok=True)


@settings(max_examples=3)
@given(design_strategy(PLANT, GAINS, relative=0.1), case_strategy(max_amplitude=0.2))
@example(design=(PLANT, GAINS.replace(k1="1.5")), case=paper_case())
def test_perturbed_designs(design: tuple, case: Case) -> None:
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


def test_the_shrunk_54_violation_is_a_numerical_artefact() -> None:
    """The case hypothesis shrank: violated on the base grid, within the controller's resolution, not after refinement."""
    r = validate_case(DESIGN, SHARPENED, SHRUNK_54, RunSettings(t_end=0.1), refine=True, convergence=False)
    c = r.check("(54)")
    assert c.margin < -1000 and -c.margin <= c.error_estimate
    assert c.worst_time == pytest.approx(0.0225, abs=1e-3)
    assert c.verdict == "numerical artefact" and c.refined_margin is not None and c.refined_margin > 0
    # without the controller-resolution term the violation is far beyond the quadrature's own bound
    from stabcheck.validation.validate import nussbaum_increments

    traj = simulate_case(DESIGN, SHRUNK_54, RunSettings(t_end=0.1))
    _, bare = nussbaum_increments(traj, resolution=False)
    k = int(np.argmin(np.abs(0.5 * (traj.t[1:] + traj.t[:-1]) - c.worst_time)))
    assert bare[k] / 1e-3 < 0.1 * -c.margin
