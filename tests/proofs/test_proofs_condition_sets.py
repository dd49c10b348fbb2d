"""The checker's condition sets (stabcheck.model.conditions) are exactly what the audit derives."""

from __future__ import annotations

import math
from fractions import Fraction

from hypothesis import given
from hypothesis import strategies as st

from proofs.steps.sharpened import checker_conditions_match, derived_coefficients
from stabcheck.model.conditions import (
    CONDITION_SETS,
    CORRECTED,
    PAPER,
    PI_LOWER,
    SHARPENED,
    sharp_poincare,
    sharpened_young_weight,
)
from stabcheck.model.params import Plant

rationals = st.fractions(min_value=Fraction(1, 20), max_value=20, max_denominator=50)


@st.composite
def plants(draw: st.DrawFn) -> Plant:
    return Plant(s=draw(rationals), c=draw(rationals), m=draw(rationals), T=draw(rationals), M=2, D="0.1")


@given(plants())
def test_each_mode_uses_the_audited_coefficients(plant: Plant) -> None:
    for name, cs in CONDITION_SETS.items():
        weight = sharpened_young_weight(plant) if name == "sharpened" else None
        assert derived_coefficients(name, plant, weight) == (cs.poincare(plant), cs.young42,
                                                             cs.varpi_coefficient(plant)), name


def test_condition_expressions_match_symbolically() -> None:
    assert all(checker_conditions_match().values())


@given(plants())
def test_poincare_constants_are_valid(plant: Plant) -> None:
    """Every mode's C used in (42) must satisfy 4 y^2 C >= 4 s^2/pi^2 (so that (42) holds)."""
    sharp = 4 * float(plant.s) ** 2 / math.pi ** 2
    assert float(CORRECTED.poincare(plant)) >= sharp
    assert float(SHARPENED.poincare(plant)) >= sharp
    assert float(sharp_poincare(plant)) >= sharp
    assert PI_LOWER < Fraction(math.pi)


@given(plants())
def test_every_omega_is_at_least_the_optimum(plant: Plant) -> None:
    """|Hc| <= (omega beta/zeta) Hb for all fields iff omega >= sqrt(m K/T), K = 4 s^2/pi^2.

    The printed omega already satisfies this for every s, so the corrected one is conservative.
    """
    m, T, s = float(plant.m), float(plant.T), float(plant.s)
    best = math.sqrt(m * 4 * s * s / (math.pi ** 2 * T))
    for cs in (PAPER, CORRECTED, SHARPENED):
        assert float(cs.varpi_coefficient(plant)) >= best * (1 - 1e-12)
    assert float(CORRECTED.varpi_coefficient(plant)) >= float(PAPER.varpi_coefficient(plant))
    assert float(SHARPENED.varpi_coefficient(plant)) <= best * (1 + 1e-6) * math.pi / float(PI_LOWER)


def test_checker_constants_match_the_audited_steps() -> None:
    """stabcheck.model.constants' sigma1, sigma2, sigma3, sigma and (61) are (36), (53), (54), (61) as audited."""
    import sympy as sp

    from proofs import symbols as S
    from proofs.steps.reduction import construct_point, reduced_feasible
    from stabcheck.model import constants
    from stabcheck.model.params import PAPER_GAINS, PAPER_PLANT

    cs = SHARPENED
    feasible, best = reduced_feasible(cs, PAPER_PLANT, PAPER_GAINS)
    assert feasible and best is not None
    point = construct_point(cs, PAPER_PLANT, PAPER_GAINS, Fraction(best).limit_denominator(10 ** 6))
    v = cs.values(PAPER_PLANT, PAPER_GAINS, point)
    subs = {S.s: v.s, S.c: v.c, S.m: v.m, S.T: v.T, S.k1: v.k1, S.k2: v.k2, S.k3: v.k3, S.zeta: v.zeta,
            S.beta: v.beta, S.chi1: v.chi1, S.chi2: v.chi2, S.chi3: v.chi3, S.chi4: v.chi4}
    q = {k: Fraction(str(sp.nsimplify(e.subs({S.C: v.C, S.y: v.y}).subs(subs))))
         for k, e in S.condition_quantities(S.C, S.y).items()}
    varpi = v.omega * v.beta / v.zeta
    rates = [2 * q["(47)"], 2 * q["(50)"] / v.M, 2 * v.k4 / v.M, 2 * q["(48)"] / (v.zeta * v.T),
             2 * q["(49)"] / (v.zeta * v.m)]
    assert constants.sigma1(v) == 1 - varpi
    assert constants.sigma2(v) == 1 + varpi
    assert constants.sigma3(v) == min(rates)
    assert constants.sigma(v) == min(rates) / (1 + varpi)
    H0, rho = Fraction(3, 10), Fraction(1, 100)
    assert constants.bound61_squared(v, H0, rho) == 2 * v.s / (v.zeta * (1 - varpi) * v.T) * (H0 + rho / (min(rates) / (1 + varpi)))
