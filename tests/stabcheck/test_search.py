"""The convex search: DPP, re-solve = fresh build, and an independent non-convex global
cross-check (differential evolution on the raw conditions) of the feasibility, decay-rate and
bound optima."""

from __future__ import annotations

import dataclasses
import math
import time
from fractions import Fraction as Fr

import numpy as np
import pytest
from scipy.optimize import differential_evolution, minimize

from stabcheck.model.conditions import CONDITION_NAMES, CONDITIONS, condition_set
from stabcheck.model.constants import sigma, ultimate_coefficient
from stabcheck.model.params import PAPER_GAINS, PAPER_PLANT, Design, Plant
from stabcheck.search.certify import certify
from stabcheck.search.programs import FeasibilityProgram, RateProgram, feasibility_program, search_varpi
from stabcheck.search.reduction import decide

P, G = PAPER_PLANT, PAPER_GAINS
NAMES = ("zeta", "beta", "chi1", "chi2", "chi3", "chi4")


def test_every_problem_is_dpp():
    subsets = [None, ("(45)", "(46)", "(47)", "lemma3"), ("(47)",), ("(48)", "(49)"),
               tuple(n for n in CONDITION_NAMES if n != "(46)")]
    for subset in subsets:
        prog = FeasibilityProgram(subset)
        assert prog.is_dpp() and prog.problem.is_dpp(), subset
        assert prog.problem.is_dcp()
    for objective in ("decay-rate", "bound"):
        prog = RateProgram(objective)
        assert prog.is_dpp() and prog.problem.is_dpp() and prog.problem.is_dcp(), objective
    with pytest.raises(ValueError, match="objective"):
        RateProgram("fastest")


DESIGNS = [("paper", P, G), ("sharpened", P, G), ("paper", P, G.replace(k1="1.5")),
           ("corrected", P.replace(s=2), G.replace(k1="0.4")),
           ("sharpened", P.replace(s="3.1", T=12, m="0.7"), G.replace(k1=7, k3=2))]


def test_resolve_equals_fresh_build():
    shared = FeasibilityProgram()
    for order in (DESIGNS, DESIGNS[::-1]):
        for mode, plant, g in order:
            cs = condition_set(mode)
            a = shared.solve(cs, plant, g)
            b = FeasibilityProgram().solve(cs, plant, g)
            assert math.isclose(a.min_slack, b.min_slack, rel_tol=1e-7, abs_tol=1e-9), (mode, plant, g)
    rate = {o: RateProgram(o) for o in ("decay-rate", "bound")}
    for mode, plant, g in DESIGNS[::-1] + DESIGNS:
        cs = condition_set(mode)
        for objective, prog in rate.items():
            for varpi in (0.1, 0.5, 0.85):
                a = prog.solve(cs, plant, g, varpi)
                b = RateProgram(objective).solve(cs, plant, g, varpi)
                assert (a is None) == (b is None)
                if a is not None:
                    assert math.isclose(a[0], b[0], rel_tol=1e-6), (objective, varpi, a[0], b[0])


def test_direct_solve_equals_cvxpy_solve():
    """Clarabel on the compiled data (the default path) gives cvxpy's problem.solve optimum."""
    program = FeasibilityProgram()
    for mode, plant, g in DESIGNS:
        cs = condition_set(mode)
        a = program.solve(cs, plant, g)
        b = program.solve(cs, plant, g, via_cvxpy=True)
        # (the maximisers need not be unique, so only the optimum is compared)
        assert math.isclose(a.min_slack, b.min_slack, rel_tol=1e-7, abs_tol=1e-9), (mode, a.min_slack, b.min_slack)
    for objective in ("decay-rate", "bound"):
        rate = RateProgram(objective)
        for mode, plant, g in DESIGNS:
            cs = condition_set(mode)
            for varpi in (0.1, 0.5, 0.85):
                a = rate.solve(cs, plant, g, varpi)
                b = rate.solve(cs, plant, g, varpi, via_cvxpy=True)
                assert (a is None) == (b is None)
                if a is not None:
                    assert math.isclose(a[0], b[0], rel_tol=1e-7), (objective, varpi, a[0], b[0])


def test_cached_program_is_built_once():
    assert feasibility_program() is feasibility_program(CONDITION_NAMES)
    assert feasibility_program(("(47)",)) is feasibility_program(("(47)",))


# --- differential evolution on the raw conditions -------------------------------------

def _float_values(cs, plant, g):
    return cs.values(plant, g, None, exact=False)


def _vector_slacks(base, X):
    """Normalised slacks of stabcheck.model.conditions at the columns of X (log-parameters, 6 x n).

    The condition objects are evaluated on numpy arrays directly."""
    v = dataclasses.replace(base, **dict(zip(NAMES, np.exp(X), strict=True)))
    return np.vstack([np.broadcast_to(c.slack(v), X.shape[1:]) for c in CONDITIONS])


def _scalar_min_slack(base, x):
    v = dataclasses.replace(base, **dict(zip(NAMES, np.exp(x).tolist(), strict=True)))
    return min(c.slack(v) for c in CONDITIONS)


def _de(cost_vec, cost_scalar, seed, maxiter):
    res = differential_evolution(cost_vec, [(-9.0, 7.0)] * 6, seed=seed, maxiter=maxiter, popsize=12,
                                 tol=1e-12, polish=False, init="sobol", vectorized=True,
                                 updating="deferred")
    loc = minimize(cost_scalar, res.x, method="Nelder-Mead",
                   options={"maxiter": 3000, "xatol": 1e-11, "fatol": 1e-14})
    return (res.x, res.fun) if res.fun <= loc.fun else (loc.x, loc.fun)


def _de_min_slack(cs, plant, g, seed):
    """max over log-parameters of the minimum normalised slack, by DE + Nelder-Mead polish."""
    base = _float_values(cs, plant, g)
    x, f = _de(lambda X: -_vector_slacks(base, X).min(axis=0),
               lambda x: -_scalar_min_slack(base, x), seed, maxiter=300)
    # the optimum reported is the scalar (non-vectorised) evaluation at the final point
    assert math.isclose(-f, _scalar_min_slack(base, x), rel_tol=1e-9, abs_tol=1e-12)
    return _scalar_min_slack(base, x)


def _objective_vec(base, X, objective):
    v = dataclasses.replace(base, **dict(zip(NAMES, np.exp(X), strict=True)))
    worst = _vector_slacks(base, X).min(axis=0)
    zt = v.zeta * v.T
    a = np.abs(v.beta * v.T - 1)
    tau1 = v.k1 + zt * v.k1 ** 2 / 2 - zt * v.k1 * v.chi2 / 2 - v.k1 * zt / (2 * v.chi1) - a / (2 * v.chi4)
    tau2 = v.beta * v.T - v.beta * v.chi3 * v.c * v.y * v.C
    tau3 = v.c * v.zeta - v.beta * v.m - v.beta * v.c * v.y / v.chi3
    s3 = np.minimum.reduce([2 * tau1, np.full_like(tau1, 2 * (v.k2 - 0.5) / v.M),
                            np.full_like(tau1, 2 * v.k4 / v.M), 2 * tau2 / (zt), 2 * tau3 / (v.zeta * v.m)])
    varpi = v.omega * v.beta / v.zeta
    sig = s3 / (1 + varpi)
    with np.errstate(divide="ignore", invalid="ignore"):
        value = -sig if objective == "decay-rate" else 2 * v.s / (v.zeta * (1 - varpi) * v.T * sig)
    return np.where(worst > 0, value, 1e6 - 1e3 * worst)


def _de_objective(cs, plant, g, objective, seed):
    """Best sigma (decay-rate) or K (bound) over points satisfying every condition (float)."""
    base = _float_values(cs, plant, g)

    def scalar(x):
        v = dataclasses.replace(base, **dict(zip(NAMES, np.exp(x).tolist(), strict=True)))
        worst = min(c.slack(v) for c in CONDITIONS)
        if worst <= 0:
            return 1e6 - 1e3 * worst
        return -sigma(v) if objective == "decay-rate" else ultimate_coefficient(v)

    x, f = _de(lambda X: _objective_vec(base, X, objective), scalar, seed, maxiter=300)
    best = scalar(x)  # stabcheck.model.constants' own sigma / K at the final point
    if best >= 1e5:
        return None
    return -best if objective == "decay-rate" else best


RNG = np.random.default_rng(2020)


def _random_design(i):
    r = np.random.default_rng(1000 + i)
    u = lambda lo, hi: Fr(str(round(float(r.uniform(lo, hi)), 3)))
    plant = Plant(s=u(0.2, 4), c=u(0.05, 2), m=u(0.02, 2), T=u(0.5, 20), M=u(0.2, 5), D="0.1")
    gains = G.replace(k1=u(0.05, 3), k2=u(0.6, 5), k3=u(0.1, 20), k4=u(0.1, 20))
    return ["paper", "corrected", "sharpened"][i % 3], plant, gains


DE_CASES = ([("paper", P, G), ("corrected", P, G), ("sharpened", P, G),
             ("paper", P, G.replace(k1="1.5")), ("paper", P, G.replace(k1="1.99")),
             ("paper", P, G.replace(k1="2.01"))]
            + [_random_design(i) for i in range(4)])
GAPS: dict[str, float] = {}


@pytest.mark.parametrize("case", range(len(DE_CASES)))
def test_de_does_not_beat_the_convex_optimum(case):
    mode, plant, g = DE_CASES[case]
    cs = condition_set(mode)
    t_star = feasibility_program().solve(cs, plant, g).min_slack
    start = time.perf_counter()
    de = _de_min_slack(cs, plant, g, seed=case)
    elapsed = time.perf_counter() - start
    GAPS[f"{mode} {g.k1}"] = t_star - de
    print(f"\n[DE feasibility] {mode:9s} k1={float(g.k1):<6g} t*={t_star:+.9f} DE={de:+.9f} "
          f"gap={t_star - de:.2e} ({elapsed:.1f}s)")
    # the convex program is exact: no point does better than its optimum
    assert de <= t_star + 1e-6
    # DE is reliable enough here to come close; the verdicts agree whenever |t*| is not tiny
    assert de >= t_star - max(5e-3, 0.05 * abs(t_star))
    if abs(t_star) > 1e-3:
        assert (de > 0) == (t_star > 0) == decide(cs, plant, g).feasible


OPT_CASES = [("sharpened", P, G), ("paper", P, G.replace(k1="1.5")), ("paper", P, G.replace(k1=1)),
             ("corrected", P.replace(s=2), G.replace(k1="0.4")),
             _random_design(0), _random_design(5), _random_design(6)]  # random feasible ones


@pytest.mark.parametrize("case", range(len(OPT_CASES)))
@pytest.mark.parametrize("objective", ["decay-rate", "bound"])
def test_de_does_not_beat_the_certified_objective(case, objective):
    """Differential evolution on the raw conditions (an optimiser that knows nothing of the
    reduction) does not pass the certified bound (sup sigma <= bound, inf K >= bound) beyond its
    float evaluation, and the certified value is at least (at most) what DE finds, to 1e-3.

    Regression: with k1 = 1.5 (paper mode) the bound objective reported K = 68.4 although
    K = 59.3645 is attainable (the outer search ranked varpi by zeta sigma3, not 1/K)."""
    mode, plant, g = OPT_CASES[case]
    cs = condition_set(mode)
    result = certify(Design(plant, g), mode, objective, with_iis=False, with_remedy=False)
    assert result.feasible and result.optimum is not None
    certified = float(result.objective_value)
    bound = float(result.optimum.bound)
    de = _de_objective(cs, plant, g, objective, seed=case)
    assert de is not None
    print(f"\n[DE {objective}] {mode:9s} k1={float(g.k1):<5g} certified={certified:.12g} "
          f"bound={bound:.12g} DE={de:.12g}")
    if objective == "decay-rate":
        assert de <= bound * (1 + 1e-12)
        assert certified >= de * (1 - 1e-3)
    else:
        assert de >= bound * (1 - 1e-12)
        assert certified <= de * (1 + 1e-3)


def test_bound_objective_regression_k1_1_5():
    cs = condition_set("paper")
    g = G.replace(k1="1.5")
    result = certify(Design(P, g), "paper", "bound", with_iis=False, with_remedy=False)
    K = float(result.objective_value)
    assert K < 59.37, K          # was 68.4 before the fix
    assert K > 59.36             # DE's best: 59.3645
    found = search_varpi(cs, P, g, "bound")
    assert found is not None and abs(found.varpi - 0.853) < 5e-3


# Bug (fixed in search.py: per-variable boxes max(1e3, 10 x natural size)): the feasibility
# program bounded every lifted variable by 1e3.  When a natural scale is larger the box cut the
# optimum off and t* had the wrong sign for feasible designs:
# * BOX_CASE (paper mode, s = 4, c = 0.02, m = 2, T = 0.5, k1 = 0.015, k3 = 100): R = 0.00998,
#   so zeta ~ 1/(R T) ~ 200 and g = zeta chi1 ~ 1e4; t* was -0.051 (DE: +0.0053);
# * CORNER_CASE (sharpened, the corner s = 0.2, c = 0.05, m = 0.02, T = 0.5 of the sampled
#   ranges, k1 at 0.999 of its limit 2R, found by hypothesis): j = beta chi3 ~ beta T/(c y C)
#   ~ 2500; t* was -2.5e-5 (DE: +4.6e-5).
# On BOX_CASE Clarabel's 'optimal' t* was 5% below DE's 0.00533 until the lifted program's
# variables were scaled by their natural sizes; test_box_case_solver_value now holds.
BOX_CASE = ("paper", Plant(s=4, c="0.02", m=2, T="0.5", M=1, D="0.1"), G.replace(k1="0.015", k3=100))
CORNER_CASE = ("sharpened", Plant(s="0.2", c="0.05", m="0.02", T="0.5", M="0.2", D="0.1"),
               G.replace(k1=Fr(98597347966882489327026186518559, 19759208802178676541947184488200),
                         k2="0.501", k4="0.1",
                         k3=Fr(118356556769061165868973371006759, 98597347966882489327026186518559)))


@pytest.mark.parametrize("case", [BOX_CASE, CORNER_CASE], ids=["box", "corner"])
def test_badly_scaled_designs(case):
    mode, plant, g = case
    cs = condition_set(mode)
    assert decide(cs, plant, g).feasible
    t_star = feasibility_program().solve(cs, plant, g).min_slack
    de = _de_min_slack(cs, plant, g, seed=0)
    print(f"\n[badly scaled] {mode} t*={t_star:.6g} DE={de:.6g}")
    assert t_star > 0 and de > 0
    result = certify(Design(plant, g), mode, with_iis=False, with_remedy=False)
    assert result.feasible and result.point.ok


def test_box_case_solver_value():
    # Was a strict xfail (Clarabel 5% below DE) until the feasibility program scaled its
    # variables by their natural sizes.
    mode, plant, g = BOX_CASE
    cs = condition_set(mode)
    t_star = feasibility_program().solve(cs, plant, g).min_slack
    assert _de_min_slack(cs, plant, g, seed=0) <= t_star + 1e-6
