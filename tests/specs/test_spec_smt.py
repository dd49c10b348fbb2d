"""The SMT decision of a spec: verdicts against the exact elimination, the encoding against exact evaluation."""

from __future__ import annotations

from fractions import Fraction

import pytest
import z3
from hypothesis import given, settings
from hypothesis import strategies as st

from stabcheck.model.conditions import check_point, condition_set
from stabcheck.model.params import PAPER_GAINS, PAPER_PLANT, Auxiliary, Gains, Plant
from stabcheck.model.spec import builtin_spec, load_spec
from stabcheck.search import reduction, smt
from stabcheck.search.certify import smallest_infeasible_subsets

SPEC = load_spec(builtin_spec("paper"))
PAPER_PARAMS = {**PAPER_PLANT.as_fractions(), **PAPER_GAINS.as_fractions()}


def instance(mode: str, **changes: object):
    return SPEC.mode(mode).instantiate({**PAPER_PARAMS, **{k: Fraction(str(v)) for k, v in changes.items()}})


@pytest.mark.parametrize("mode, verdict", [("paper", "infeasible"), ("corrected", "infeasible"),
                                           ("sharpened", "feasible")])
def test_paper_gains_decided_as_the_elimination_decides(mode: str, verdict: str) -> None:
    decision = smt.decide(instance(mode))
    assert decision.verdict == verdict
    assert reduction.decide(condition_set(mode), PAPER_PLANT, PAPER_GAINS).feasible == (verdict == "feasible")
    if verdict == "infeasible":
        assert decision.decided_by == ("z3", "cvc5")
        assert all(r.case_status and set(r.case_status) == {"unsat"} for r in decision.runs)
    else:
        assert decision.witness is not None and decision.witness.ok
        # the witness is checked again, independently, by the hand-coded conditions
        assert check_point(condition_set(mode), PAPER_PLANT, PAPER_GAINS, Auxiliary(**decision.witness.point)).ok


def test_infeasible_subset_is_the_eliminations_smallest() -> None:
    found = smt.irreducible_subset(instance("paper"))
    assert found is not None and found.certified
    assert set(found.names) == {"(45)", "(46)", "(47)", "lemma3"}
    assert tuple(found.names) in smallest_infeasible_subsets(condition_set("paper"), PAPER_PLANT, PAPER_GAINS)
    for dropped, point in found.witnesses.items():
        assert point is not None and point.ok and dropped not in point.holds


gain = st.fractions(min_value=Fraction(1, 10), max_value=10, max_denominator=20)


@settings(max_examples=12)
@given(k1=gain, k3=gain, c=st.fractions(min_value=Fraction(1, 20), max_value=2, max_denominator=20),
       mode=st.sampled_from(["paper", "corrected", "sharpened"]))
def test_verdict_agrees_with_the_exact_elimination(k1: Fraction, k3: Fraction, c: Fraction, mode: str) -> None:
    inst = instance(mode, k1=k1, k3=k3, c=c)
    decision = smt.decide(inst, timeout=60)
    expected = reduction.decide(condition_set(mode), PAPER_PLANT.replace(c=c),
                                PAPER_GAINS.replace(k1=k1, k3=k3)).feasible
    assert decision.verdict != "undecided", decision.reason
    assert (decision.verdict == "feasible") == expected


points = st.fractions(min_value=Fraction(1, 100), max_value=100, max_denominator=100)


@given(st.fixed_dictionaries({n: points for n in ("zeta", "beta", "chi1", "chi2", "chi3", "chi4")}),
       st.sampled_from(["paper", "sharpened"]), st.booleans())
def test_encoding_agrees_with_exact_evaluation(point: dict[str, Fraction], mode: str, divide: bool) -> None:
    """In every case whose case constraints hold at a point, each condition's polynomial constraint
    holds exactly when the condition does (the encoding is an equivalence, not a relaxation)."""
    inst = instance(mode)
    encoding = smt.encode(inst, divide_monomials=divide)
    values = tuple(point[n] for n in encoding.names)
    exact = inst.check(point).holds
    matched = 0
    for case in encoding.cases:
        side = [c for c in case.constraints if c.tag is None]
        if not all(_holds(c, values) for c in side):
            continue
        matched += 1
        for c in case.constraints:
            if c.tag is not None:
                assert _holds(c, values) == exact[c.tag], (case.description, c.tag)
    assert matched >= 1   # the cases cover the domain


def _holds(c: smt.Constraint, values: tuple[Fraction, ...]) -> bool:
    v = c.poly.evaluate(values)
    return v > 0 if c.strict else v >= 0


class _Worker:
    """A stand-in cvc5 worker that answers ``status`` (for the decision logic, not the solver)."""

    def __init__(self, status: str, model: dict[str, Fraction] | None = None) -> None:
        self.status, self.model = status, model

    def solve(self, names, constraints, timeout):
        return self.status, self.model


@pytest.mark.parametrize("status", ["timeout", "unknown", "error"])
def test_a_cvc5_timeout_or_unknown_is_undecided_never_infeasible(status: str) -> None:
    decision = smt.decide(instance("paper"), worker=_Worker(status))  # type: ignore[arg-type]
    assert decision.verdict == "undecided"
    assert status in decision.reason


def test_disagreement_between_the_solvers_is_undecided() -> None:
    decision = smt.decide(instance("paper"), worker=_Worker("sat", {"zeta": Fraction(1)}))  # type: ignore[arg-type]
    assert decision.verdict == "undecided" and "cvc5 says sat" in decision.reason


def test_z3_alone_never_gives_infeasible() -> None:
    assert smt.decide(instance("paper"), solvers=("z3",)).verdict == "undecided"


def test_a_real_cvc5_timeout_kills_the_worker_and_is_undecided() -> None:
    worker = smt.Cvc5Worker()
    try:
        decision = smt.decide(instance("paper"), timeout=1e-3, worker=worker)
        assert decision.verdict in ("undecided", "infeasible")  # z3 may still be quick enough
        if decision.verdict == "undecided":
            assert "timeout" in decision.reason or "unknown" in decision.reason
    finally:
        worker.close()


def test_smtlib_scripts_recheck_in_z3() -> None:
    scripts = smt.to_smtlib(smt.encode(instance("paper")))
    assert len(scripts) == 2
    for text in scripts:
        solver = z3.SolverFor("QF_NRA")
        solver.set("timeout", 20000)
        solver.from_string(text)
        assert solver.check() == z3.unsat
    sat_scripts = smt.to_smtlib(smt.encode(instance("sharpened")))
    results = []
    for text in sat_scripts:
        solver = z3.SolverFor("QF_NRA")
        solver.set("timeout", 20000)
        solver.from_string(text)
        results.append(solver.check())
    assert z3.sat in results


def test_a_condition_without_unknowns_that_fails_is_its_own_infeasible_subset() -> None:
    inst = instance("sharpened", k2="0.5")          # (50): k2 - 1/2 > 0 fails
    decision = smt.decide(inst)
    assert decision.verdict == "infeasible" and "(50)" in decision.reason
    found = smt.irreducible_subset(inst)
    assert found is not None and found.names == ("(50)",)


def test_design_objects_round_trip() -> None:
    plant_gains = instance("paper").plant_and_gains()
    assert plant_gains == (Plant(**PAPER_PLANT.as_fractions()), Gains(**PAPER_GAINS.as_fractions()))


@pytest.mark.parametrize("divide", [True, False])
def test_every_case_keeps_the_domain_of_every_unknown(divide: bool) -> None:
    """x > 0 for each unknown stays in every case of both forms (dividing it by x would leave 1 > 0)."""
    encoding = smt.encode(instance("paper"), divide_monomials=divide)
    n = len(encoding.names)
    for case in encoding.cases:
        for i in range(n):
            x = smt.Poly.var(n, i)
            assert any(c.poly.key() == x.key() and c.strict for c in case.constraints), encoding.names[i]


def test_cvc5_falls_back_to_z3s_infeasible_subset_where_the_full_set_is_too_hard() -> None:
    """At k1 = 6.1, k3 = 0.6, c = 1.5 cvc5 does not settle the full paper set within 15 s, but does its
    subset (45), (46), (47), lemma3 in well under a second: a subset's infeasibility implies the set's."""
    inst = instance("paper", k1="6.1", k3="0.6", c="1.5")
    decision = smt.decide(inst, timeout=30)
    assert decision.verdict == "infeasible", decision.reason
    assert reduction.decide(condition_set("paper"), PAPER_PLANT.replace(c=Fraction(3, 2)),
                            PAPER_GAINS.replace(k1=Fraction(61, 10), k3=Fraction(3, 5))).feasible is False
