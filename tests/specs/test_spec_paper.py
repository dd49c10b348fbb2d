"""The shipped spec of this paper equals the hand-coded condition sets exactly (stabcheck.model.conditions)."""

from __future__ import annotations

from fractions import Fraction

import pytest
from hypothesis import example, given
from hypothesis import strategies as st

from stabcheck.model import conditions as hand
from stabcheck.model.params import (
    AUX_FIELDS,
    GAIN_FIELDS,
    PAPER_GAINS,
    PAPER_PLANT,
    PLANT_FIELDS,
    Auxiliary,
    Gains,
    Plant,
)
from stabcheck.model.spec import builtin_spec, load_spec

SPEC = load_spec(builtin_spec("paper"))
positive = st.fractions(min_value=Fraction(1, 1000), max_value=1000, max_denominator=1000)
nonnegative = st.one_of(st.just(Fraction(0)), positive)


@st.composite
def designs(draw: st.DrawFn) -> tuple[Plant, Gains, Auxiliary]:
    plant = Plant(**{n: draw(nonnegative if n in ("c", "D") else positive) for n in PLANT_FIELDS})
    gains = Gains(**{n: draw(positive) for n in GAIN_FIELDS})
    aux = Auxiliary(**{n: draw(positive) for n in AUX_FIELDS})
    return plant, gains, aux


def test_the_spec_has_the_three_modes_and_the_paper_preset() -> None:
    assert tuple(SPEC.modes) == hand.MODES
    assert SPEC.parameter_values("paper") == {**PAPER_PLANT.as_fractions(), **PAPER_GAINS.as_fractions()}


@pytest.mark.parametrize("mode", hand.MODES)
def test_each_mode_is_recognised_as_this_papers_family(mode: str) -> None:
    assert SPEC.mode(mode).paper_family


@given(designs())
@example((Plant(s=1, c="0.5", m="0.1", T=5, M=2, D="0.1"),
          Gains(kappa=8, k1=3, k2=1, k3="6.5", k4="6.5", uM="0.25", B="0.12", omega_x=1),
          Auxiliary(zeta="0.0709677", beta="0.0834288", chi1="0.253218", chi2="2.55192", chi3="7.5169",
                    chi4="0.253218")))
@example((Plant(s=3, c=0, m=7, T=2, M=2, D=0),
          Gains(kappa=1, k1=1, k2="0.5", k3=1, k4=1, uM=1, B=1, omega_x=1),
          Auxiliary(zeta=1, beta="0.5", chi1=1, chi2=1, chi3=1, chi4=1)))   # beta T = 1, c = 0, k2 = 1/2
def test_spec_conditions_equal_the_hand_coded_ones_exactly(design: tuple[Plant, Gains, Auxiliary]) -> None:
    plant, gains, aux = design
    params = {**plant.as_fractions(), **gains.as_fractions()}
    for mode in hand.MODES:
        cset = hand.condition_set(mode)
        v = cset.values(plant, gains, aux, exact=True)
        instance = SPEC.mode(mode).instantiate(params)
        ours = instance.check(aux.as_fractions())
        for c in hand.CONDITIONS:
            theirs = c.raw(v)
            mine = ours.raw[c.name]
            assert ours.holds[c.name] == c.holds(v), (mode, c.name)
            if c.name == "lemma3":
                # either exact form of 0 < varpi < 1: zeta - omega beta, or min(omega beta, zeta - omega beta)
                assert theirs in (mine, min(v.omega * v.beta, mine)), (mode, theirs, mine)
            else:
                assert theirs == mine, (mode, c.name)


@given(designs())
def test_paper_condition_sets_have_the_hand_coded_coefficients(design: tuple[Plant, Gains, Auxiliary]) -> None:
    plant, _, _ = design
    for mode in hand.MODES:
        built = SPEC.mode(mode).paper_condition_set()
        reference = hand.condition_set(mode)
        assert built is not None
        assert built.poincare(plant) == reference.poincare(plant)
        assert built.young42 == reference.young42
        assert built.varpi_coefficient(plant) == reference.varpi_coefficient(plant)
