"""The outer search on planted problems with known optima, the certificate as a hard constraint."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from fractions import Fraction

import pytest

from stabcheck.design.evaluate import Certification, DesignProblem, Evaluation, certify_candidates
from stabcheck.design.optimise import optimise
from stabcheck.design.space import SearchSpace
from stabcheck.model.conditions import condition_set
from stabcheck.model.params import PAPER_GAINS, PAPER_PLANT

SHARPENED = condition_set("sharpened")


def _problem(names: tuple[str, ...], bounds: tuple[tuple[float, float], ...]) -> DesignProblem:
    return DesignProblem(PAPER_PLANT, PAPER_GAINS, SearchSpace(names, bounds), SHARPENED)


def _planted(optimum: Mapping[str, float], feasible=lambda v: True):
    """Fitness sum (log10(g/g*))^2 where ``feasible``, a penalty above it elsewhere."""
    def evaluate(cands: Sequence[Mapping[str, float]]) -> list[Evaluation]:
        out = []
        for c in cands:
            value = sum(math.log10(c[n] / g) ** 2 for n, g in optimum.items())
            ok = feasible(c)
            out.append(Evaluation(dict(c), value if ok else 3000.0 + value, ok, objective=value,
                                  stage="working" if ok else "uncertified"))
        return out
    return evaluate


@pytest.mark.parametrize("seed", [0, 1])
def test_finds_a_planted_interior_optimum(seed: int) -> None:
    optimum = {"k1": 0.7, "k3": 40.0, "omega_x": 3e-5}
    problem = _problem(tuple(optimum), ((0.01, 100.0), (0.1, 1000.0), (1e-8, 1.0)))
    result = optimise(problem, budget=300, seed=seed, evaluator=_planted(optimum))
    assert result.found and result.best is not None
    for name, g in optimum.items():
        assert abs(math.log10(result.best.values[name] / g)) < 0.02, (name, result.best.values)
    assert len(result.history) <= 300


def test_the_hard_constraint_moves_the_optimum_to_its_boundary() -> None:
    """The unconstrained optimum k1 = 1 lies where the planted certificate fails (k1 < 2): the
    search ends on the boundary k1 = 2 and never reports an infeasible point as the best."""
    optimum = {"k1": 1.0, "k2": 5.0}
    problem = _problem(tuple(optimum), ((0.01, 100.0), (0.01, 100.0)))
    result = optimise(problem, budget=300, seed=0, evaluator=_planted(optimum, lambda v: v["k1"] >= 2.0))
    assert result.best is not None and result.best.values["k1"] >= 2.0
    assert abs(math.log10(result.best.values["k1"] / 2.0)) < 0.02
    assert abs(math.log10(result.best.values["k2"] / 5.0)) < 0.02


def test_nothing_found_is_reported_with_the_binding_requirement() -> None:
    problem = _problem(("k1",), ((0.01, 100.0),))
    result = optimise(problem, budget=20, seed=0, evaluator=_planted({"k1": 1.0}, lambda v: False))
    assert not result.found and result.best is None
    assert result.binding == "certified"
    assert result.to_dict()["found"] is False


def test_real_certificate_as_the_hard_constraint() -> None:
    """With the exact decision of the sharpened conditions as the planted constraint, every
    design the search calls feasible is certified feasible again, one by one."""
    problem = _problem(("k1", "k2"), ((0.01, 100.0), (0.01, 100.0)))

    def evaluate(cands: Sequence[Mapping[str, float]]) -> list[Evaluation]:
        certs = certify_candidates(problem, cands)
        return [Evaluation(dict(c), (math.log10(c["k1"] / 50.0) ** 2 if cert.feasible else 3000.0), cert.feasible,
                           cert, objective=0.0, stage="working" if cert.feasible else "uncertified")
                for c, cert in zip(cands, certs, strict=True)]

    result = optimise(problem, budget=60, seed=0, evaluator=evaluate)
    working = [e for e in result.history if e.working]
    assert working and any(not e.working for e in result.history)
    for e in working[:5]:
        again = certify_candidates(problem, [e.values])[0]
        assert again.feasible and again.min_slack == e.certification.min_slack
    # k2 <= 1/2 violates (50) exactly: never working
    assert all(e.values["k2"] > 0.5 for e in working)


def test_tradeoff_front_is_among_working_designs() -> None:
    """Planted: objective and margin from the gains; the front is the working candidates no other
    working candidate beats in both, and a failing candidate is never on it."""
    problem = _problem(("k1", "k2"), ((0.01, 100.0), (0.01, 100.0)))

    def evaluate(cands: Sequence[Mapping[str, float]]) -> list[Evaluation]:
        out = []
        for c in cands:
            objective, margin, ok = math.log10(c["k1"]) ** 2, 1.0 / (1.0 + c["k2"]), c["k2"] > 1.0
            cert = Certification(True, 1.0, Fraction(repr(margin)), None, "planted")
            out.append(Evaluation(dict(c), objective if ok else 1000.0 + objective, ok, cert, objective=objective,
                                  stage="working" if ok else "requirements"))
        return out

    result = optimise(problem, budget=40, seed=0, evaluator=evaluate)
    rows = result.tradeoff()
    front = [r for r in rows if r["front"]]
    assert front and all(r["working"] for r in front)
    working = [r for r in rows if r["working"]]
    for r in front:
        assert not any(o["objective"] < r["objective"] and o["certificate_margin"] > r["certificate_margin"]
                       for o in working)
    for r in working:
        if not r["front"]:
            assert any(o["objective"] <= r["objective"] and o["certificate_margin"] >= r["certificate_margin"]
                       for o in front)
