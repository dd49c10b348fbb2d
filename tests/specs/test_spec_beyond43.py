"""The second worked spec: the audit's beyond-family (43) conditions, decided by the SMT path alone."""

from __future__ import annotations

from fractions import Fraction

import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from stabcheck.model.conditions import condition_set
from stabcheck.model.params import PAPER_GAINS, PAPER_PLANT
from stabcheck.model.spec import builtin_spec, load_spec
from stabcheck.search import reduction, smt

BEYOND = load_spec(builtin_spec("beyond43"))
PAPER = load_spec(builtin_spec("paper"))
PARAMS = {**PAPER_PLANT.as_fractions(), **PAPER_GAINS.as_fractions()}


def test_it_is_not_this_papers_family_so_only_the_smt_path_applies() -> None:
    for mode in BEYOND.modes.values():
        assert not mode.paper_family and mode.paper_condition_set() is None
    assert set(BEYOND.mode("paper").condition_names) == {"(44)", "(45)", "(46')", "(47')", "(48)", "(49)",
                                                         "(50)", "(51)", "lemma3"}


@pytest.mark.parametrize("mode", ["paper", "corrected"])
def test_paper_gains_stay_infeasible_with_the_same_binding_conditions(mode: str) -> None:
    inst = BEYOND.mode(mode).instantiate(PARAMS)
    decision = smt.decide(inst)
    assert decision.verdict == "infeasible" and decision.decided_by == ("z3", "cvc5")
    found = smt.irreducible_subset(inst)
    assert found is not None and found.certified
    assert set(found.names) == {"(45)", "(46')", "(47')", "lemma3"}


def test_sharpened_paper_gains_feasible_with_an_exact_witness() -> None:
    decision = smt.decide(BEYOND.mode("sharpened").instantiate(PARAMS))
    assert decision.verdict == "feasible" and decision.witness is not None
    assert all(decision.witness.holds.values())


points = st.fractions(min_value=Fraction(1, 50), max_value=50, max_denominator=50)


@given(st.fixed_dictionaries({n: points for n in ("zeta", "beta", "chi1", "chi2", "chi3", "chi4")}),
       st.fractions(min_value=Fraction(1, 10), max_value=10, max_denominator=10),
       st.sampled_from(["paper", "corrected", "sharpened"]))
@example({"zeta": Fraction(1, 5), "beta": Fraction(1, 5), "chi1": Fraction(1), "chi2": Fraction(3),
          "chi3": Fraction(1), "chi4": Fraction(1)}, Fraction(3), "paper")     # beta T = 1
def test_never_weaker_than_the_printed_pair(point: dict[str, Fraction], k1: Fraction, mode: str) -> None:
    """chi = b/(2 alpha), alpha = k1 w/(2 chi1) + a/(2 chi4), maps a printed point to a beyond point with
    (47') = (47) and (46') >= (46) exactly (the audit's argument, checked in Fraction arithmetic)."""
    params = {**PARAMS, "k1": k1}
    printed = PAPER.mode(mode).instantiate(params).raw(point)
    T = PARAMS["T"]
    w, a = point["zeta"] * T, abs(point["beta"] * T - 1)
    b = abs(point["beta"] * T - 1 - k1 * w)
    if b == 0:
        return
    alpha = k1 * w / (2 * point["chi1"]) + a / (2 * point["chi4"])
    mapped = {"zeta": point["zeta"], "beta": point["beta"], "chi2": point["chi2"], "chi3": point["chi3"],
              "chi": b / (2 * alpha)}
    beyond = BEYOND.mode(mode).instantiate(params).raw(mapped)
    assert beyond["(47')"] == printed["(47)"]
    assert beyond["(46')"] >= printed["(46)"]
    for name in ("(44)", "(45)", "(48)", "(49)", "(50)", "(51)", "lemma3"):
        assert beyond[name] == printed[name]


gain = st.fractions(min_value=Fraction(1, 10), max_value=8, max_denominator=10)


@settings(max_examples=10)
@given(k1=gain, k3=gain, c=st.fractions(min_value=Fraction(1, 10), max_value=3, max_denominator=10),
       mode=st.sampled_from(["paper", "corrected", "sharpened"]))
@example(k1=Fraction(19, 10), k3=Fraction(13, 2), c=Fraction(1, 2), mode="paper")   # just below k1 = 2R
@example(k1=Fraction(2), k3=Fraction(13, 2), c=Fraction(1, 2), mode="paper")        # at k1 = 2R
def test_verdict_equals_the_printed_sets_at_every_design(k1: Fraction, k3: Fraction, c: Fraction, mode: str
                                                         ) -> None:
    """Pointwise weaker, yet the same verdict: for the full set the feasible w = zeta T begin at the same
    root of (k1 - R)^2 w^2 - 2 R w + 1 (a finding, checked here against the printed set's elimination)."""
    params = {**PARAMS, "k1": k1, "k3": k3, "c": c}
    decision = smt.decide(BEYOND.mode(mode).instantiate(params), timeout=60)
    printed = reduction.decide(condition_set(mode), PAPER_PLANT.replace(c=c),
                               PAPER_GAINS.replace(k1=k1, k3=k3)).feasible
    assert decision.verdict == ("feasible" if printed else "infeasible"), decision.reason
