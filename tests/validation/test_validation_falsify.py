"""The falsifier against random sampling on planted problems (known violation regions of small measure)."""

from __future__ import annotations

import math
import statistics

import numpy as np
import pytest

from stabcheck.validation.cases import VECTOR_BOUNDS
from stabcheck.validation.falsify import DEFAULT_OPTIMISER, minimise
from stabcheck.validation.planted import PLANTED, PlantedProblem, evaluations_to_violation

BUDGET = 1000
SEEDS = range(6)


def _median(found: list[int | None]) -> float:
    return statistics.median(n if n is not None else BUDGET + 1 for n in found)


@pytest.mark.parametrize("problem", PLANTED, ids=lambda p: p.name)
def test_the_default_optimiser_finds_violations_with_fewer_evaluations_than_random(problem: PlantedProblem):
    ours = [evaluations_to_violation(problem, DEFAULT_OPTIMISER, BUDGET, s) for s in SEEDS]
    random = [evaluations_to_violation(problem, "random", BUDGET, s) for s in SEEDS]
    assert sum(n is not None for n in ours) >= len(SEEDS) - 1, ours
    assert _median(ours) < _median(random), (ours, random)


def test_a_found_violation_really_is_inside_the_planted_region():
    problem = PLANTED[0]
    evaluations = minimise(problem.batch, VECTOR_BOUNDS, BUDGET, seed=0, stop_below=0.0)
    assert evaluations[-1].margin < 0 and problem.violated(evaluations[-1].vector)
    assert all(problem.violated(e.vector) == (e.margin < 0) for e in evaluations)


@pytest.mark.parametrize("problem", PLANTED[:2], ids=lambda p: p.name)
def test_the_stated_measure_is_the_regions(problem: PlantedProblem):
    """Monte Carlo estimate of the region's fraction of the box against the closed form (5 sigma)."""
    rng = np.random.default_rng(5)
    box = np.array(VECTOR_BOUNDS)
    n = 400_000
    u = rng.random((n, len(VECTOR_BOUNDS)))
    d = np.linalg.norm(u[:, list(problem.active)] - np.array(problem.centre), axis=1)
    hits = int((d < problem.radius).sum())
    sd = math.sqrt(n * problem.measure * (1 - problem.measure))
    assert abs(hits - n * problem.measure) < 5 * sd + 1
    x = box[:, 0] + (box[:, 1] - box[:, 0]) * u[0]
    assert problem.violated(tuple(x)) == (d[0] < problem.radius)


def test_the_budget_counts_every_evaluation():
    problem = PLANTED[2]
    for optimiser in ("dual-annealing", "cma", "random"):
        assert len(minimise(problem.batch, VECTOR_BOUNDS, 57, optimiser=optimiser, seed=1)) == 57
