"""The exact initial-state statements, against the control law's own sympy model at random gains."""

from __future__ import annotations

from fractions import Fraction

import sympy as sp
from hypothesis import given
from hypothesis import strategies as st

from stabcheck.design.analysis import initial_state_bound
from stabcheck.design.evaluate import DesignProblem, Evaluation, certify_candidates
from stabcheck.design.output import bound61_at_start
from stabcheck.design.space import SearchSpace
from stabcheck.model.conditions import condition_set
from stabcheck.model.control_law import gamma2
from stabcheck.model.params import PAPER_GAINS, PAPER_PLANT

Y1 = SLOPE = Fraction(1, 10)


def test_paper_state_values_are_exact() -> None:
    b = initial_state_bound(PAPER_PLANT, PAPER_GAINS, Y1, SLOPE, Fraction(3, 100), Fraction(1, 100))
    assert b is not None
    gap = Fraction(144, 10000) - Fraction(1, 100)
    assert b.demand == Fraction(1, 10) / gap - Fraction(1, 2)     # 0.1/0.0044 - 5*0.1 = 22.2272...
    assert b.demand_exceeds_uM
    # 2 s M L w for every positive gain: 2*1*2*L*0.1
    assert b.bound61_squared_all == Fraction(2 * 2, 10) * b.demand
    assert b.bound61_vacuous_everywhere and b.bound61_vacuous_in_box
    assert b.bound61_squared_box >= b.bound61_squared_all


def test_no_statement_where_the_argument_does_not_apply() -> None:
    assert initial_state_bound(PAPER_PLANT, PAPER_GAINS, Fraction(-1, 10), SLOPE) is None
    assert initial_state_bound(PAPER_PLANT, PAPER_GAINS, Fraction(13, 100), SLOPE) is None   # |y1| >= B
    # a slope steep enough that T w exceeds y1/gap: no demand bound
    assert initial_state_bound(PAPER_PLANT, PAPER_GAINS, Y1, Fraction(5)) is None


gain = st.fractions(min_value=Fraction(1, 1000), max_value=Fraction(1000), max_denominator=1000)


@given(k1=gain, k2=gain, k3=gain)
def test_bounds_hold_at_every_gain(k1: Fraction, k2: Fraction, k3: Fraction) -> None:
    """|gamma2(0)| from the control law's sympy model (16) is at least the demand, and
    s M v3(0)^2/(2 k3) (the bound on R(0)^2 through (36), (44)) at least the box bound."""
    gains = PAPER_GAINS.replace(k1=k1, k2=k2, k3=k3)
    low = initial_state_bound(PAPER_PLANT, gains, Y1, SLOPE, k1, k2)
    assert low is not None
    R = sp.Rational
    g2 = gamma2(R(1, 10), 0, R(1, 10), 0, k1=R(k1.numerator, k1.denominator), k2=R(k2.numerator, k2.denominator),
                k3=R(k3.numerator, k3.denominator), B=R(3, 25), T=R(5), M=R(2))
    g2 = Fraction(int(sp.numer(g2)), int(sp.denom(g2)))
    assert abs(g2) >= low.demand
    v3 = -g2                                            # uo(ub(0)) = uo(0) = 0
    r0_squared = PAPER_PLANT.s * PAPER_PLANT.M * v3 ** 2 / (2 * k3)
    assert r0_squared >= low.bound61_squared_box >= low.bound61_squared_all


def test_bound61_at_the_start_respects_the_exact_lower_bound() -> None:
    """R(0) computed from the simulator's first level at the certified point (paper gains, sharpened)
    is at least the gain-independent lower bound of the analysis, and far above B."""
    problem = DesignProblem(PAPER_PLANT, PAPER_GAINS, SearchSpace(("k1",), ((1.0, 10.0),)), condition_set("sharpened"))
    values = {"k1": 3.0}
    cert = certify_candidates(problem, [values])[0]
    assert cert.feasible
    r0 = bound61_at_start(problem, Evaluation(values, 0.0, False, cert))
    low = initial_state_bound(PAPER_PLANT, PAPER_GAINS, Y1, SLOPE)
    assert low is not None and r0 is not None
    assert r0 ** 2 >= float(low.bound61_squared_box) > float(PAPER_GAINS.B) ** 2
