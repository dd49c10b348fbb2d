"""The schedule of the SMT decision (cvc5 beside z3, cases side by side, prepared solvers) changes the
wall time only: never a verdict, and never lets a timeout, an unknown or a disagreement through."""

from __future__ import annotations

from fractions import Fraction

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from stabcheck.model.params import PAPER_GAINS, PAPER_PLANT
from stabcheck.model.spec import builtin_spec, load_spec, parse_spec
from stabcheck.search import smt

SPEC = load_spec(builtin_spec("paper"))
PAPER_PARAMS = {**PAPER_PLANT.as_fractions(), **PAPER_GAINS.as_fractions()}


def instance(mode: str, **changes: object):
    return SPEC.mode(mode).instantiate({**PAPER_PARAMS, **{k: Fraction(str(v)) for k, v in changes.items()}})


class _Scripted:
    """A stand-in cvc5 worker that answers ``status`` to every question and counts them."""

    def __init__(self, status: str, model: dict[str, Fraction] | None = None) -> None:
        self.status, self.model, self.asked = status, model, 0

    def solve(self, names, constraints, timeout):
        self.asked += 1
        return self.status, self.model


@pytest.fixture(scope="module")
def pool():
    pool = smt.Cvc5Pool(2)
    yield pool
    pool.close()


@pytest.fixture(scope="module")
def cold():
    worker = smt.Cvc5Worker(prepare=False)
    yield worker
    worker.close()


@pytest.mark.parametrize("expect", [True, None, False])
@pytest.mark.parametrize("status", ["timeout", "unknown", "error"])
def test_a_cvc5_failure_is_undecided_whenever_cvc5_starts(expect: bool | None, status: str) -> None:
    decision = smt.decide(instance("paper"), worker=smt.Cvc5Pool.of([_Scripted(status)]),
                          expect_infeasible=expect)
    assert decision.verdict == "undecided"
    assert status in decision.reason


@pytest.mark.parametrize("expect", [True, None, False])
def test_a_disagreement_is_undecided_whenever_cvc5_starts(expect: bool | None) -> None:
    sat = _Scripted("sat", {"zeta": Fraction(1)})
    decision = smt.decide(instance("paper"), worker=smt.Cvc5Pool.of([sat]), expect_infeasible=expect)
    assert decision.verdict == "undecided" and "cvc5 says sat" in decision.reason


@pytest.mark.parametrize("first, second, statuses", [
    ("unsat", "timeout", ("unsat", "timeout")),  # (and again on z3's infeasible subset: the same)
    ("timeout", "unsat", ("timeout",)),       # stopped at the first case that is not unsat, as in order
    ("sat", "unsat", ("sat",)),
])
def test_cases_side_by_side_answer_as_the_cases_in_order(first: str, second: str, statuses: tuple[str, ...]
                                                          ) -> None:
    """Case 1 goes to the first worker, case 2 to the second; a timeout is retried in z3's form on the
    same worker; the statuses are cut after the first case (in case order) that is not unsat."""
    a, b = _Scripted(first), _Scripted(second)
    decision = smt.decide(instance("paper"), worker=smt.Cvc5Pool.of([a, b]), expect_infeasible=True)
    assert decision.verdict == "undecided"
    cvc5_run = decision.runs[1]
    assert cvc5_run.solver == "cvc5"
    assert cvc5_run.case_status == statuses
    if first == "timeout":
        assert a.asked >= 2     # its own form, then z3's form


def test_an_abandoned_answer_never_reaches_the_next_question(pool: smt.Cvc5Pool) -> None:
    """A job whose answer is not collected (cvc5 started beside z3, then not needed) is dropped: the
    next question on that worker gets its own answer."""
    worker = pool.workers[0]
    sat_case = smt.encode(instance("sharpened")).cases
    unsat_case = smt.encode(instance("paper"), divide_monomials=False).cases[0]
    names = smt.encode(instance("paper")).names
    statuses = [worker.solve(names, case.constraints, 10.0)[0] for case in sat_case]
    assert "sat" in statuses
    sat_index = statuses.index("sat")
    worker.submit(names, sat_case[sat_index].constraints, 10.0)
    worker.abandon()
    assert worker.solve(names, unsat_case.constraints, 10.0)[0] == "unsat"
    worker.submit(names, unsat_case.constraints, 10.0)
    worker.abandon()
    assert worker.solve(names, sat_case[sat_index].constraints, 10.0)[0] == "sat"


def test_a_prepared_solver_carries_nothing_over(pool: smt.Cvc5Pool) -> None:
    """Prepared between jobs for the same unknowns, a solver still starts empty: an unsat question
    followed by a satisfiable one with the same unknowns is answered sat."""
    worker = pool.workers[1]
    names = smt.encode(instance("paper")).names
    n = len(names)
    infeasible = smt.encode(instance("paper"), divide_monomials=False).cases[0].constraints
    trivial = [smt.Constraint(smt.Poly.var(n, i), True, None) for i in range(n)]
    for _ in range(2):
        assert worker.solve(names, infeasible, 10.0)[0] == "unsat"
        status, model = worker.solve(names, trivial, 10.0)
        assert status == "sat" and model is not None and all(v > 0 for v in model.values())


def test_the_eager_schedule_decides_the_paper_gains_as_the_serial_one(pool: smt.Cvc5Pool) -> None:
    inst = instance("paper")
    eager = smt.decide(inst, worker=pool, expect_infeasible=True)
    serial = smt.decide(inst, worker=pool, parallel=False)
    assert eager.verdict == serial.verdict == "infeasible"
    assert eager.reason == serial.reason and eager.cases == serial.cases
    assert [(r.solver, r.case_status) for r in eager.runs] == [(r.solver, r.case_status) for r in serial.runs]
    feasible = smt.decide(instance("sharpened"), worker=pool, expect_infeasible=True)   # a wrong hint
    assert feasible.verdict == "feasible" and feasible.witness is not None and feasible.witness.ok
    again = smt.decide(inst, worker=pool)      # the pool is sound after the abandoned cvc5 jobs
    assert again.verdict == "infeasible" and again.decided_by == ("z3", "cvc5")


def test_a_real_cvc5_timeout_beside_z3_is_never_infeasible_by_cvc5_alone(pool: smt.Cvc5Pool) -> None:
    decision = smt.decide(instance("paper"), timeout=1e-3, worker=pool, expect_infeasible=True)
    if decision.verdict == "infeasible":   # both solvers fast enough even so
        assert decision.decided_by == ("z3", "cvc5")
    else:
        assert decision.verdict == "undecided"
    assert smt.decide(instance("paper"), worker=pool).verdict == "infeasible"   # workers restarted


gain = st.fractions(min_value=Fraction(1, 10), max_value=8, max_denominator=10)


@settings(max_examples=8, deadline=None)
@given(k1=gain, k3=gain, c=st.fractions(min_value=Fraction(1, 10), max_value=3, max_denominator=10),
       mode=st.sampled_from(["paper", "corrected", "sharpened"]))
def test_prepared_and_cold_workers_never_contradict(pool: smt.Cvc5Pool, cold: smt.Cvc5Worker, k1: Fraction,
                                                     k3: Fraction, c: Fraction, mode: str) -> None:
    """On random rational designs the prepared worker and a cold one (a new solver per job, built on its
    time) give the same definite answers on every case (a timeout on either side proves nothing)."""
    inst = instance(mode, k1=k1, k3=k3, c=c)
    encoding = smt.encode(inst, divide_monomials=False)
    for case in encoding.cases:
        warm_status, warm_model = pool.workers[0].solve(encoding.names, case.constraints, 5.0)
        cold_status, _ = cold.solve(encoding.names, case.constraints, 5.0)
        if {warm_status, cold_status} <= {"sat", "unsat"}:
            assert warm_status == cold_status
        if warm_status == "sat" and warm_model is not None and set(warm_model) == set(encoding.names):
            values = tuple(warm_model[n] for n in encoding.names)
            assert all((con.poly.evaluate(values) > 0) if con.strict else (con.poly.evaluate(values) >= 0)
                       for con in case.constraints)


BEYOND = load_spec(builtin_spec("beyond43"))
#: denominators that are not monomials, outside and inside the abs/max cases
DENOMINATORS = parse_spec('''
[spec]
name = "denominators"
title = "non-monomial denominators beside abs and max"
source = "written for this test"
default_mode = "only"
default_preset = "one"

[parameters]
k1 = { domain = "positive", doc = "a gain" }
k3 = { domain = "positive", doc = "a gain" }
c = { domain = "nonnegative", doc = "a damping" }
s = { domain = "positive", doc = "a length" }

[presets.one]
k1 = "1"
k3 = "1"
c = "1"
s = "1"

[unknowns]
a = { doc = "a weight" }
e = { upper = "2", doc = "a weight" }

[[conditions]]
name = "(A)"
equation = "(1)"
expr = "k1/(a + e) - abs(e*k3 - 1)/(1 + a) + c/(s + e^2) > 0"
source = "k1/(a + e) - |e k3 - 1|/(1 + a) + c/(s + e^2) > 0"

[[conditions]]
name = "(B)"
equation = "(2)"
expr = "max(a, s) - e/(a + 1) + k3/(a + e) >= 1/2"
source = "max(a, s) - e/(a + 1) + k3/(a + e) >= 1/2"

[modes.only]
summary = "the only mode"
''', "denominators.toml")


@settings(max_examples=20, deadline=None)
@given(k1=gain, k3=gain, c=st.fractions(min_value=0, max_value=3, max_denominator=10),
       s=st.fractions(min_value=Fraction(1, 10), max_value=3, max_denominator=10),
       spec=st.sampled_from([SPEC, BEYOND, DENOMINATORS]), divide=st.booleans(), data=st.data())
def test_sharing_the_choice_free_parts_between_cases_changes_no_constraint(
        k1: Fraction, k3: Fraction, c: Fraction, s: Fraction, spec, divide: bool, data) -> None:
    """The encoder converts the parts of a condition outside every abs/max/min once for all cases; the
    cases are constraint for constraint those of a conversion from scratch in each case."""
    mode = data.draw(st.sampled_from(sorted(spec.modes)))
    params = PAPER_PARAMS if spec is not DENOMINATORS else {}
    inst = spec.mode(mode).instantiate({**params, "k1": k1, "k3": k3, "c": c, "s": s})
    shared = smt.encode(inst, divide_monomials=divide)
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(smt, "_choice_free", lambda expressions: {})
        scratch = smt.encode(inst, divide_monomials=divide)
    assert len(shared.cases) == len(scratch.cases) >= 1
    if spec is DENOMINATORS:   # the non-monomial denominators are asserted in every case
        assert all(sum(x.tag is None and len(x.poly.terms) > 1 and "denominator" in x.what
                       for x in case.constraints) >= 2 for case in shared.cases)
    for a, b in zip(shared.cases, scratch.cases, strict=True):
        assert a.description == b.description
        assert [(x.poly.key(), x.strict, x.tag) for x in a.constraints] == \
            [(y.poly.key(), y.strict, y.tag) for y in b.constraints]
