"""The vectorised decision equals the exact one (everywhere, including next to the boundary), the
one bisection finds the boundary the elimination predicts, and R is one function."""

from __future__ import annotations

from fractions import Fraction as Fr

import numpy as np
import pytest
from _sc_independent import MODES3, NEAR, gains, plants
from hypothesis import example, given
from hypothesis import strategies as st

from stabcheck.model.conditions import condition_set
from stabcheck.model.params import PAPER_GAINS, PAPER_PLANT, ParameterError, Plant
from stabcheck.search.reduction import (
    damping_interval_lemma3_binds,
    decide,
    k1_limit,
    ratio_49,
    ratio_bound,
)
from stabcheck.search.scan import bisect, boundaries_along, decide_batch, design_with, feasible_intervals_along

P, G = PAPER_PLANT, PAPER_GAINS


@given(MODES3, plants(), gains(), st.lists(NEAR, min_size=1, max_size=6),
       st.lists(st.integers(-3, 4), min_size=1, max_size=6))
@example("paper", P, G, [Fr(0)], [0])
def test_batch_equals_exact_decision(mode, plant, g, offsets, k3_exponents):
    """decide_batch's verdict is decide's at every design, with k1 at or within 1e-9 of its limit
    2R and k3 over seven decades (so (44) binds at some)."""
    cs = condition_set(mode)
    limit = float(k1_limit(cs, plant))
    k1 = np.array([limit * (1 + float(o)) for o in offsets])
    k3 = np.array([10.0 ** e for e in k3_exponents])
    K1, K3 = np.meshgrid(k1, k3)
    batch = decide_batch(cs, plant, g, {"k1": K1, "k3": K3})
    assert batch.feasible.shape == K1.shape
    for i in np.ndindex(K1.shape):
        p_i, g_i = design_with(plant, g, {"k1": K1[i], "k3": K3[i]})
        assert bool(batch.feasible[i]) == decide(cs, p_i, g_i).feasible, (K1[i], K3[i])


@given(MODES3, plants(), gains(), st.lists(st.floats(-3, 3), min_size=2, max_size=8))
def test_batch_over_plant_parameters(mode, plant, g, logs):
    """Sweeping s, m and T (the mode's coefficients change per design) and c, k2 (structural cases)."""
    cs = condition_set(mode)
    values = np.exp(np.array(logs))
    for name in ("s", "m", "T", "c", "k2"):
        batch = decide_batch(cs, plant, g, {name: values})
        for x, flag in zip(values, batch.feasible, strict=True):
            p_i, g_i = design_with(plant, g, {name: x})
            assert bool(flag) == decide(cs, p_i, g_i).feasible, (name, x)


def test_structural_cases_and_errors():
    cs = condition_set("sharpened")
    b = decide_batch(cs, P, G, {"k2": np.array([0.5, 0.5000000000001, 0.6]), "c": np.array([0.5, 0.0, 0.5])})
    assert b.feasible.tolist() == [False, False, True] and b.exact[0] and b.exact[1]
    assert b.feasible.tolist() == [decide(cs, *design_with(P, G, {"k2": k2, "c": c})).feasible
                                   for k2, c in ((0.5, 0.5), (0.5000000000001, 0.0), (0.6, 0.5))]
    with pytest.raises(ParameterError, match="cannot be swept"):
        decide_batch(cs, P, G, {"zeta": np.array([1.0])})
    with pytest.raises(ParameterError, match="> 0"):
        decide_batch(cs, P, G, {"k1": np.array([1.0, -1.0])})


def test_boundary_is_the_k1_limit():
    """Along k1 the verdict changes exactly at 2R (paper mode at the paper's plant: R = 1)."""
    for mode in ("paper", "corrected", "sharpened"):
        cs = condition_set(mode)
        xs = np.linspace(0.1, 15, 60)
        flags = decide_batch(cs, P, G.replace(k3=1000), {"k1": xs}).feasible
        (edge,) = [e for _, _, e in boundaries_along(cs, P, G.replace(k3=1000), "k1", xs, flags)]
        assert abs(edge - float(k1_limit(cs, P))) <= 1e-6
    assert k1_limit(condition_set("paper"), P) == 2


def test_bisect_many_at_once():
    edges = np.array([0.3, 1.7, 2.25])

    def feasible_at(x, which):
        return x < edges[which]

    found = bisect(feasible_at, np.zeros(3), np.full(3, 3.0), tol=1e-9)
    assert np.all(np.abs(found - edges) <= 1e-9)
    rel = bisect(feasible_at, np.zeros(3), np.full(3, 3.0), tol=1e-6, relative=True)
    assert np.all(np.abs(rel - edges) <= 1e-6 * np.maximum(1, edges))
    with pytest.raises(ValueError, match="no verdict change"):
        bisect(feasible_at, np.zeros(3), np.full(3, 0.1), tol=1e-6)


def test_feasible_intervals_match_the_limit():
    cs = condition_set("paper")
    (lo, hi), = feasible_intervals_along(cs, P, G, "k1", 0.003, 3000)
    assert lo == 0.003 and abs(hi - 2) <= 2e-6


def test_R_is_one_function():
    """ratio_bound is the R of decide, k1_limit and the report's damping interval."""
    for mode in ("paper", "corrected", "sharpened"):
        cs = condition_set(mode)
        for plant in (P, P.replace(s=2), P.replace(c="0.05", T=50)):
            R, labels = ratio_bound(cs, plant)
            assert R == decide(cs, plant, G).R and 2 * R == k1_limit(cs, plant) and labels
            C, y, omega = cs.coefficients(plant)
            assert R == min(1 / omega, plant.c / (plant.m + plant.c ** 2 * y * y * C / plant.T))
            interval = damping_interval_lemma3_binds(cs, plant)
            if interval is not None:  # at the ends of the interval R49(c) = 1/omega
                for c_edge in interval:
                    assert abs(float(ratio_49(c_edge, plant.m, plant.T, C, y)) * float(omega) - 1) < 1e-9
                inside = plant.replace(c=Fr(sum(interval) / 2))
                assert ratio_bound(cs, inside)[0] == 1 / omega
    R, labels = ratio_bound(condition_set("paper"), P, ["(47)"])
    assert R is None and labels == ()
    assert ratio_bound(condition_set("paper"), P, ["(49)"])[0] == P.c / P.m


def test_decide_batch_speed_is_reported_not_asserted():
    """Sanity only (speed is benchmarks/bench_checker.py's job): a 60 x 40 map decides every sample."""
    xs, ys = np.linspace(0.2, 15, 60), np.linspace(1, 20, 40)
    X, Y = np.meshgrid(xs, ys)
    batch = decide_batch(condition_set("sharpened"), P, G, {"k1": X, "T": Y})
    assert batch.count == 2400 and 0 < batch.feasible.mean() < 1


def test_wide_designs_in_floats_and_exact_agree():
    rng = np.random.default_rng(12)
    for mode in ("paper", "corrected", "sharpened"):
        cs = condition_set(mode)
        for _ in range(20):
            e = rng.uniform(-3, 3, 6)
            plant = Plant(s=Fr(repr(float(10 ** (e[0] / 3)))), c=Fr(repr(float(10 ** e[1]))),
                          m=Fr(repr(float(10 ** e[2]))),
                          T=Fr(repr(float(10 ** e[3]))), M=1, D="0.1")
            k1 = np.geomspace(1e-3, 1e3, 13)
            batch = decide_batch(cs, plant, G.replace(k3=Fr(repr(float(10 ** e[4])))), {"k1": k1})
            for x, flag in zip(k1, batch.feasible, strict=True):
                p_i, g_i = design_with(plant, G.replace(k3=Fr(repr(float(10 ** e[4])))), {"k1": x})
                assert bool(flag) == decide(cs, p_i, g_i).feasible
