"""Certified optima: the closed form at the paper's gains (sharpened mode), the exact bound on the
other side of every optimum, and agreement with the convex program at the same varpi."""

from __future__ import annotations

import math
from fractions import Fraction as Fr

import numpy as np
import pytest
import sympy as sp
from _perturbations import feasible_perturbations
from _sc_independent import gains, plants, printed_ok
from hypothesis import given, settings
from hypothesis import strategies as st

from stabcheck.model.conditions import SHARPENED, condition_set, sharpened_young_weight
from stabcheck.model.constants import LemmaConstants
from stabcheck.model.params import PAPER_GAINS, PAPER_PLANT, Design, Plant
from stabcheck.search.certify import certify, check_point
from stabcheck.search.optimum import certified_optimum
from stabcheck.search.reduction import decide

P, G = PAPER_PLANT, PAPER_GAINS


def closed_form_sigma(cs, plant, g):
    """sigma* = cap (2 k1 - cap)/(2 k1 - cap + omega k1^2) at r* = k1^2/(2 k1 - cap), w* = 1/r*, b = 1,
    valid when cap <= k1, 1/r* <= 2 k3, omega r* < 1 and the tau2, tau3 terms reach cap at r*
    (docs/checker.md).  Returns None when a validity condition fails."""
    C, y, omega = cs.coefficients(plant)
    cap = min(2 * (g.k2 - Fr(1, 2)) / plant.M, 2 * g.k4 / plant.M)
    k1 = g.k1
    if not 0 < cap <= k1:
        return None
    r = k1 ** 2 / (2 * k1 - cap)
    if not (1 / r <= 2 * g.k3 and omega * r < 1):
        return None
    # tau2, tau3 terms >= cap at r: some chi3 with 2 r (1 - k chi3) >= cap and (2/m)(c - r m - r c y/chi3) >= cap
    k = plant.c * y * C / plant.T
    upper = (1 - cap / (2 * r)) / k
    room = plant.c - r * plant.m - cap * plant.m / 2
    if not (upper > 0 and room > 0 and r * plant.c * y / room <= upper):
        return None
    return cap * (2 * k1 - cap) / (2 * k1 - cap + omega * k1 ** 2)


def test_paper_gains_sharpened_closed_form():
    """The package's own sharpening: C = 4 s^2/PI_LOWER^2 and omega = max(m nu C/T, 1/nu) = 1/nu
    with the rational nu = 4127516/371607, so sigma* = 11/(22 + 36 omega) = 11 nu/(22 nu + 36),
    attained at zeta = 11/90, beta = 1/5 (beta T = 1), chi1 = 1/3, chi2 = 3.  It differs from the
    issue's 55 pi/(110 pi + 36 sqrt 2) (exact pi, exact nu = sqrt(T/(m C))) by -1.7e-14 relative."""
    result = certify(Design(P, G), "sharpened", "decay-rate", with_iis=False, with_remedy=False)
    nu = sharpened_young_weight(P)
    assert nu == Fr(4127516, 371607) and SHARPENED.coefficients(P)[2] == 1 / nu
    expected = Fr(11) * nu / (22 * nu + 36)
    assert closed_form_sigma(SHARPENED, P, G) == expected
    assert result.objective_value == expected == Fr(11350669, 26045801)
    assert result.constants.sigma == expected
    aux = result.point.aux
    assert (aux.zeta, aux.beta, aux.chi1, aux.chi2) == (Fr(11, 90), Fr(1, 5), Fr(1, 3), Fr(3))
    assert printed_ok("sharpened", P, G, aux)
    issue = sp.Rational(55) * sp.pi / (110 * sp.pi + 36 * sp.sqrt(2))
    rel = (sp.Rational(expected.numerator, expected.denominator) - issue) / issue
    assert -2e-14 < float(sp.N(rel, 30)) < -1.5e-14
    # the other side: sup sigma <= bound, exactly verified, within 1e-11
    opt = result.optimum
    assert opt is not None and opt.bound_exact and opt.bound >= expected
    assert opt.relative_gap < 1e-11
    # and the convex program at the same varpi agrees to 1e-9; its rounded point does not beat the bound
    assert abs(result.outer_search["solver_value"] - float(expected)) <= 1e-9 * float(expected)
    assert result.outer_search["solver_point_value"] <= float(opt.bound)


def test_closed_form_derivation_symbolically():
    """At b = 1 the best chi1, chi4 leave 2 tau1 = 2 k1 - k1^2 w; 2 tau1 = cap gives w* = (2 k1 - cap)/k1^2,
    r* = 1/w*, and sigma = cap/(1 + omega r*) is the closed form."""
    k1, cap, omega, w = sp.symbols("k1 cap omega w", positive=True)
    tau1_twice = 2 * k1 - (k1 * w + 0) ** 2 / w          # a = |b - 1| = 0
    w_star = sp.solve(sp.Eq(tau1_twice, cap), w)[0]
    assert sp.simplify(w_star - (2 * k1 - cap) / k1 ** 2) == 0
    sigma = cap / (1 + omega / w_star)
    assert sp.simplify(sigma - cap * (2 * k1 - cap) / (2 * k1 - cap + omega * k1 ** 2)) == 0
    # for s3 < cap the best sigma is s3 (2 k1 - s3)/(2 k1 - s3 + omega k1^2), increasing for s3 <= k1:
    # with s3 = k1 - x its derivative's numerator is (k1 + x)^2 + 2 x omega k1^2 > 0
    s3, x = sp.symbols("s3 x", positive=True)
    f = s3 * (2 * k1 - s3) / (2 * k1 - s3 + omega * k1 ** 2)
    numerator = sp.numer(sp.together(sp.diff(f, s3)))
    assert sp.expand(numerator.subs(s3, k1 - x) - ((k1 + x) ** 2 + 2 * x * omega * k1 ** 2)) == 0


@settings(max_examples=max(8, settings.default.max_examples // 3))
@given(plants(), gains())
def test_closed_form_wherever_it_applies(plant, g):
    """Wherever the closed form's conditions hold, the certified sigma equals it exactly."""
    for mode in ("paper", "corrected", "sharpened"):
        cs = condition_set(mode)
        expected = closed_form_sigma(cs, plant, g)
        if expected is None or not decide(cs, plant, g).feasible:
            continue
        opt = certified_optimum(cs, plant, g, "decay-rate")
        assert opt is not None
        assert opt.value == expected or abs(float(opt.value - expected)) <= 1e-15 * float(expected)
        assert opt.bound >= opt.value


OPT_CASES = [("sharpened", P, G), ("paper", P, G.replace(k1="1.5")), ("paper", P, G.replace(k1=1)),
             ("corrected", P.replace(s=2), G.replace(k1="0.4")),
             ("sharpened", Plant(s="0.05", c="300", m="0.002", T="8000", M="0.05", D="0.1"),
              G.replace(k1="0.9", k3="0.02", k4="0.3")),
             ("paper", Plant(s="0.02", c="0.004", m="900", T="0.002", M="40", D="0.1"),
              G.replace(k1="0.000002", k2="30", k3="1000000"))]   # k1 limit 2R = 4.4e-6


@pytest.mark.parametrize("case", range(len(OPT_CASES)))
@pytest.mark.parametrize("objective", ["decay-rate", "bound"])
def test_optimum_is_bracketed_and_agrees_with_the_solver(case, objective):
    mode, plant, g = OPT_CASES[case]
    cs = condition_set(mode)
    if not decide(cs, plant, g).feasible:
        pytest.skip("infeasible design")
    result = certify(Design(plant, g), mode, objective, with_iis=False, with_remedy=False)
    opt = result.optimum
    assert result.feasible and opt is not None
    assert check_point(cs, plant, g, result.point.aux).ok and printed_ok(mode, plant, g, result.point.aux)
    consts = LemmaConstants.at(cs.values(plant, g, result.point.aux))
    value = consts.sigma if objective == "decay-rate" else consts.ultimate_coefficient
    assert value == opt.value == result.objective_value
    if objective == "decay-rate":
        assert opt.bound >= opt.value
    else:
        assert opt.bound <= opt.value
    assert opt.relative_gap < 1e-9, opt.to_dict()
    search = result.outer_search
    exact_solver = search["solver_point_value"]
    if exact_solver is not None:  # the convex program's point at the same varpi, checked exactly
        assert (exact_solver <= float(opt.bound) * (1 + 1e-12) if objective == "decay-rate"
                else exact_solver >= float(opt.bound) * (1 - 1e-12)), (exact_solver, float(opt.bound))
    if case < 4:  # well scaled: the solver's own optimum agrees to its tolerance
        assert math.isclose(search["solver_value"], float(opt.value), rel_tol=1e-8), \
            (search["solver_value"], float(opt.value))


@settings(max_examples=max(6, settings.default.max_examples // 4))
@given(st.sampled_from(OPT_CASES[:4]), st.sampled_from(["decay-rate", "bound"]), st.integers(0, 2 ** 32 - 1))
def test_no_nearby_point_beats_the_bound(case, objective, seed):
    """Random exact perturbations of the certified point (1e-8..1e-2) that satisfy every condition
    never pass the certified bound."""
    mode, plant, g = case
    cs = condition_set(mode)
    opt = certified_optimum(cs, plant, g, objective)
    rng = np.random.default_rng(seed)
    aux = opt.point.aux
    for _, pert in feasible_perturbations(cs, plant, g, aux, rng, (1e-8, 1e-5, 1e-2), 10):
        c = LemmaConstants.at(cs.values(plant, g, pert))
        if objective == "decay-rate":
            assert c.sigma <= opt.bound
        else:
            assert c.ultimate_coefficient >= opt.bound
