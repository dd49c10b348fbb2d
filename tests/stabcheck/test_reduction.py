"""The exact elimination: known results on the paper's design, the k1 boundary, monotonicity,
and agreement with the solver and with random sampling on every subset."""

from __future__ import annotations

import itertools
from fractions import Fraction as Fr

import numpy as np
import pytest
from _sc_independent import designs, printed_ok
from hypothesis import event, example, given
from hypothesis import strategies as st

from stabcheck.model.conditions import CONDITION_NAMES, CONDITIONS, condition_set
from stabcheck.model.params import PAPER_GAINS, PAPER_PLANT, Auxiliary, Plant
from stabcheck.search.certify import (
    check_point,
    feasible_point,
    irreducible_subset,
    smallest_infeasible_subsets,
)
from stabcheck.search.programs import feasibility_program
from stabcheck.search.reduction import decide, k1_limit

P, G = PAPER_PLANT, PAPER_GAINS
IIS = ("(45)", "(46)", "(47)", "lemma3")


@pytest.mark.parametrize("mode", ["paper", "corrected"])
def test_paper_gains_infeasible_with_smallest_subset(mode):
    cs = condition_set(mode)
    red = decide(cs, P, G)
    assert not red.feasible
    assert red.R == 1 and red.W == 13        # R = 1/omega = 1 (lemma3 binds), W = 2 k3
    assert red.best_G is not None and red.best_G <= 0
    assert smallest_infeasible_subsets(cs, P, G) == [IIS]
    iis = irreducible_subset(cs, P, G)
    assert iis is not None and iis.names == IIS and not iis.certificate.feasible
    assert set(iis.witnesses) == set(IIS)
    for dropped, aux in iis.witnesses.items():
        rest = [n for n in IIS if n != dropped]
        assert aux is not None, f"no witness without {dropped}"
        assert check_point(cs, P, G, aux, rest).ok
        assert not check_point(cs, P, G, aux).ok  # the whole set still fails there


def test_paper_gains_feasible_sharpened():
    cs = condition_set("sharpened")
    red = decide(cs, P, G)
    assert red.feasible and red.best_G is not None and red.best_G > 0
    # (48)+(49): R49 = c / (m + c^2 y^2 C / T) is the binding bound, 1/omega ~ 11.1 is not
    C = cs.poincare(P)
    assert red.R == P.c / (P.m + P.c ** 2 * Fr(1, 4) * C / P.T)
    assert 2 * red.R > G.k1


def test_k1_boundary_paper_mode():
    cs = condition_set("paper")
    assert k1_limit(cs, P) == 2
    assert decide(cs, P, G.replace(k1="1.999")).feasible
    assert not decide(cs, P, G.replace(k1=2)).feasible
    assert decide(cs, P, G.replace(k1=2 - Fr(1, 10 ** 12))).feasible
    assert not decide(cs, P, G.replace(k1="2.001")).feasible
    # the solver agrees away from the boundary's tolerance band, and the point checks exactly
    t_in = feasibility_program().solve(cs, P, G.replace(k1="1.999")).min_slack
    t_out = feasibility_program().solve(cs, P, G.replace(k1="2.001")).min_slack
    assert 0 < t_in < 1e-3 and -1e-3 < t_out < 0
    aux = feasible_point(cs, P, G.replace(k1="1.999"))
    assert aux is not None and printed_ok("paper", P, G.replace(k1="1.999"), aux)


def test_s2_paper_and_corrected_differ_as_predicted():
    # s = 2: paper omega = 2, R = min(1/2, 5/2) = 1/2, limit 1;
    #        corrected omega = 4, R = min(1/4, 5/3) = 1/4, limit 1/2
    p = P.replace(s=2)
    cp_, cc = condition_set("paper"), condition_set("corrected")
    assert k1_limit(cp_, p) == 1 and k1_limit(cc, p) == Fr(1, 2)
    for k1, paper, corrected in (("0.4", True, True), ("0.75", True, False), ("0.5", True, False),
                                 ("0.4999", True, True), ("1", False, False), ("0.99", True, False)):
        g = G.replace(k1=k1)
        assert decide(cp_, p, g).feasible is paper, k1
        assert decide(cc, p, g).feasible is corrected, k1
        for cs, expected in ((cp_, paper), (cc, corrected)):
            if expected:
                aux = feasible_point(cs, p, g)
                assert aux is not None and printed_ok(cs.name, p, g, aux)


def test_trivial_cases():
    cs = condition_set("paper")
    assert not decide(cs, P, G.replace(k2="0.5")).feasible          # (50)
    assert decide(cs, P, G.replace(k2="0.5"), [n for n in CONDITION_NAMES if n != "(50)"]).feasible is False
    assert not decide(cs, P.replace(c=0), G, ["(49)"]).feasible       # c = 0
    assert decide(cs, P.replace(c=0), G, ["(48)"]).feasible
    assert decide(cs, P, G, [n for n in CONDITION_NAMES if n != "(47)"]).feasible
    assert decide(cs, P, G, []).feasible
    with pytest.raises(ValueError, match="unknown conditions"):
        decide(cs, P, G, ["(52)"])


def test_subset_lattice_paper_gains():
    """On the paper's gains every subset is infeasible iff it contains the IIS (paper mode)."""
    cs = condition_set("paper")
    for r in range(len(CONDITION_NAMES) + 1):
        for combo in itertools.combinations(CONDITION_NAMES, r):
            assert decide(cs, P, G, combo).feasible is (not set(IIS) <= set(combo)), combo


SUBSETS = st.sets(st.sampled_from(CONDITION_NAMES)).map(lambda s: tuple(n for n in CONDITION_NAMES if n in s))


@given(designs(), SUBSETS, st.sampled_from(CONDITION_NAMES))
def test_monotone_in_the_subset(design, subset, extra):
    mode, plant, g = design
    cs = condition_set(mode)
    bigger = tuple(n for n in CONDITION_NAMES if n in set(subset) | {extra})
    if not decide(cs, plant, g, subset).feasible:
        assert not decide(cs, plant, g, bigger).feasible


@given(designs(), SUBSETS)
# bug (fixed in search.py, CHI_FLOOR): chi2 -> 0+ is optimal without (45), and the solver's
# chi2 ~ 1e-15 rounded to 0 at every denominator, so no witness was returned although t* = 0.17
@example(("corrected", PAPER_PLANT.replace(s=2), PAPER_GAINS.replace(k1="0.75")), ("(46)", "(47)", "lemma3"))
# bug (fixed likewise): for (44) alone t* = 1 at zeta = 0, so chi1 = g/zeta was NaN
@example(("paper", Plant(s=Fr(1, 5), c=Fr(1, 20), m=Fr(1, 50), T=Fr(1, 2), M=Fr(1, 5), D=Fr(1, 10)),
          PAPER_GAINS.replace(k1=Fr(1, 20), k2=Fr(3, 10), k3=Fr(1, 10), k4=Fr(1, 10))), ("(44)",))
# bug (fixed in search.py, CHI_FLOOR for chi4): q -> 0 is optimal for (44), (46) alone, the
# solver's chi4 = q/a = 1.6e-15 rounded to 0 at every denominator, so no point was returned
@example(("paper", Plant(s=Fr(1, 5), c=Fr(1, 20), m=Fr(1, 50), T=Fr(1, 2), M=Fr(1, 5), D=Fr(1, 10)),
          PAPER_GAINS.replace(k1=Fr(1, 20), k2=Fr(3, 10), k3=Fr(1, 10), k4=Fr(1, 10))), ("(44)", "(46)"))
# bug (fixed in search.py): with (51) in the subset its constant slack repeated t <= 1 and
# Clarabel failed ("Solver 'CLARABEL' failed") on this near-boundary design
@example(("sharpened", Plant(s=Fr(852, 1000), c=Fr(660, 1000), m=Fr(20, 1000), T=Fr(3744, 1000), M=Fr(1, 5),
                             D=Fr(1, 10)),
          PAPER_GAINS.replace(k1=Fr(381065425926059350642290396544701, 9160067360708069876132834958665),
                              k2=Fr(3, 10), k4=Fr(1, 10),
                              k3=Fr(390225493286767420518423231503366, 381065425926059350642290396544701))),
         ("(46)", "(47)", "(51)", "lemma3"))
def test_solver_sign_agrees_with_reduction_on_subsets(design, subset):
    """t* > 0 iff the elimination says feasible, on any subset (a band |t*| < 1e-6 is allowed,
    where the solver's tolerance does not decide the sign)."""
    mode, plant, g = design
    cs = condition_set(mode)
    if not subset:
        return
    red = decide(cs, plant, g, subset)
    t = feasibility_program(subset).solve(cs, plant, g).min_slack
    if abs(t) >= 1e-6:
        assert (t > 0) == red.feasible, (t, red.reason)
    # and then a rational point for exactly that subset exists and checks.  Clarabel's own point
    # can miss its reported t* by ~5e-5 near t* = 0 (observed: t* = 4.6e-6, (47) at the point
    # -5.1e-5), so a point from the solver alone is demanded only from t* >= 1e-4 on.
    if t >= 1e-4:
        aux = feasible_point(cs, plant, g, subset)
        assert aux is not None
        assert check_point(cs, plant, g, aux, subset).ok


@given(designs(), st.sampled_from(["(45)", "(46)", "(48)", "(49)", "lemma3", "(44)"]))
def test_dropping_a_condition_as_the_elimination_says(design, dropped):
    """The elimination's closed forms for missing (44), (45), (46), (48), (49), lemma3."""
    mode, plant, g = design
    cs = condition_set(mode)
    rest = tuple(n for n in CONDITION_NAMES if n != dropped)
    red_all, red = decide(cs, plant, g), decide(cs, plant, g, rest)
    if red_all.feasible:
        assert red.feasible
    if dropped == "(46)" and g.k2 > Fr(1, 2):
        assert red.feasible  # without (46), (47) tends to k1 > 0


def _samples(cs, plant, g, rng, n):
    """Float-prefiltered random points: log-uniform, plus points near the elimination's optimum."""
    red = decide(cs, plant, g)
    T = float(plant.T)
    logs = rng.uniform(np.log(1e-4), np.log(1e3), size=(n, 6))
    pts = np.exp(logs)
    if red.best_w is not None:  # concentrate half of the samples where the optimum would be
        w = float(red.best_w)
        half = n // 2
        pts[:half, 0] = w / T * np.exp(rng.normal(0, 0.05, half))
        pts[:half, 1] = pts[:half, 0] * np.exp(rng.uniform(np.log(1e-3), 0, half))
        pts[:half, 3] = float(g.k1) * np.exp(rng.normal(0, 0.05, half))
    return pts


@pytest.mark.parametrize("mode,k1", [("paper", "3"), ("corrected", "3"), ("paper", "2"),
                                     ("paper", "2.01"), ("sharpened", "12")])
def test_no_random_point_where_the_reduction_says_infeasible(mode, k1):
    cs = condition_set(mode)
    g = G.replace(k1=k1)
    assert not decide(cs, P, g).feasible
    rng = np.random.default_rng(44)
    vf = cs.values(P, g, None, exact=False)
    import dataclasses
    hits = 0
    for row in _samples(cs, P, g, rng, 4000):
        names = ("zeta", "beta", "chi1", "chi2", "chi3", "chi4")
        v = dataclasses.replace(vf, **dict(zip(names, map(float, row), strict=True)))
        if all(c.raw(v) > -1e-9 for c in CONDITIONS):  # float prefilter, generous
            aux = Auxiliary(**{k: Fr(float(x)) for k, x in zip(names, row, strict=True)})
            assert not check_point(cs, P, g, aux).ok, aux
            hits += 1
    assert hits < 4000


@given(designs())
# found by hypothesis: t* = 4.6e-6 but the solver's point fails (47) by 5.1e-5 after rounding;
# certify still returns an exact point (the elimination's witness)
@example(("sharpened", Plant(s=Fr(1, 5), c=Fr(933, 1000), m=Fr(1, 50), T=Fr(638, 1000), M=Fr(1, 5), D=Fr(1, 10)),
          PAPER_GAINS.replace(k1=Fr(29345232883339334650934822814959159493, 401889280394749890844057592586790000),
                              k2=Fr(929, 1000), k4=Fr(1, 10),
                              k3=Fr(29747122163734084541778880407545949493,
                                    29345232883339334650934822814959159493))))
def test_exact_verdict_against_sampling(design):
    """Where the elimination says infeasible, no sampled point satisfies all conditions exactly;
    where it says feasible, the search (with the elimination's witness as fallback) constructs one."""
    from stabcheck.model.params import Design
    from stabcheck.search.certify import certify
    mode, plant, g = design
    cs = condition_set(mode)
    if decide(cs, plant, g).feasible:
        result = certify(Design(plant, g), mode, with_iis=False, with_remedy=False)
        assert result.feasible and printed_ok(mode, plant, g, result.point.aux)
        return
    rng = np.random.default_rng(7)
    import dataclasses
    vf = cs.values(plant, g, None, exact=False)
    names = ("zeta", "beta", "chi1", "chi2", "chi3", "chi4")
    for row in _samples(cs, plant, g, rng, 300):
        v = dataclasses.replace(vf, **dict(zip(names, map(float, row), strict=True)))
        if all(c.raw(v) > -1e-9 for c in CONDITIONS):
            aux = Auxiliary(**{k: Fr(float(x)) for k, x in zip(names, row, strict=True)})
            assert not printed_ok(mode, plant, g, aux)


@given(st.sampled_from(["paper", "corrected", "sharpened"]), designs(near_boundary=False))
def test_k1_limit_is_the_boundary(mode, design):
    """With k3 large, k1 < 2R is feasible (if k2 > 1/2) and k1 >= 2R is not."""
    _, plant, g = design
    cs = condition_set(mode)
    lim = k1_limit(cs, plant)
    g = g.replace(k2=max(g.k2, Fr(1)), k3=Fr(10) ** 6)
    assert not decide(cs, plant, g.replace(k1=lim)).feasible
    assert not decide(cs, plant, g.replace(k1=lim * (1 + Fr(1, 10 ** 9)))).feasible
    assert decide(cs, plant, g.replace(k1=lim * (1 - Fr(1, 10 ** 9)))).feasible
    assert decide(cs, plant, g.replace(k1=lim / 2)).feasible


@given(designs())
def test_mode_ordering(design):
    """The modes are nested exactly as their coefficients say: for s >= 1 the corrected set is
    the more demanding one (C = s^2 >= s, omega larger); for s <= 1 the paper's is; the sharpened
    set (C = 4 s^2/pi^2 < s^2, y = 1/2, balanced omega) is never more demanding than the corrected."""
    _, plant, g = design
    feas = {m: decide(condition_set(m), plant, g).feasible for m in ("paper", "corrected", "sharpened")}
    if plant.s >= 1 and feas["corrected"]:
        assert feas["paper"]
    if plant.s <= 1 and feas["paper"]:
        assert feas["corrected"]
    if feas["corrected"]:
        assert feas["sharpened"]


@given(designs(), st.integers(1, 10 ** 6))
def test_larger_k3_never_hurts(design, factor):
    mode, plant, g = design
    cs = condition_set(mode)
    if decide(cs, plant, g).feasible:
        assert decide(cs, plant, g.replace(k3=g.k3 * (1 + Fr(factor, 1000)))).feasible


@given(designs())
@example(("paper", P, G.replace(k1=2 - Fr(1, 10 ** 9))))
@example(("sharpened", P, G))
def test_witness_from_the_elimination(design):
    """reduction.witness builds an exactly valid point whenever the elimination says feasible,
    and its tau1 does not exceed the elimination's supremum max G / (2 w)."""
    from stabcheck.search.reduction import witness
    mode, plant, g = design
    cs = condition_set(mode)
    red = decide(cs, plant, g)
    aux = witness(cs, plant, g)
    if not red.feasible:
        assert aux is None
        return
    assert aux is not None, red.reason
    assert printed_ok(mode, plant, g, aux)
    tau1 = check_point(cs, plant, g, aux).raw["(47)"]
    w = aux.zeta * plant.T
    assert 2 * w * tau1 <= red.best_G * (1 + Fr(1, 10 ** 12)) or 2 * w * tau1 <= red.best_G + Fr(1, 10 ** 12)


def test_remedy_on_the_paper_gains():
    from stabcheck.search.certify import remedy
    cs = condition_set("paper")
    fix = remedy(cs, P, G, IIS)
    assert fix is not None and fix.gain == "k1"
    (lo, hi), = [iv for iv in fix.feasible_intervals if iv[1] > 1]
    assert abs(hi - 2) < 1e-5          # the boundary k1 = 2R = 2, bisected to 1e-6
    assert decide(cs, P, G.replace(k1=Fr(repr(hi)) * (1 - Fr(1, 10 ** 4)))).feasible
    assert not decide(cs, P, G.replace(k1=Fr(repr(hi)) * (1 + Fr(1, 10 ** 4)))).feasible


@given(designs(), st.lists(st.fractions(min_value=Fr(1, 1000), max_value=Fr(999, 1000)), min_size=6, max_size=6))
@example(("paper", P, G), [Fr(1, 2)] * 6)
def test_best_G_bounds_every_point(design, u):
    """Soundness of the certificate: at any point satisfying every condition but (47),
    2 w tau1 <= max G (the elimination's supremum), so max G <= 0 rules (47) out."""
    mode, plant, g = design
    cs = condition_set(mode)
    red = decide(cs, plant, g)
    if red.best_G is None:  # decided before the w-analysis ((50) fails, or c = 0)
        return
    T, k1 = plant.T, g.k1
    W = red.W if red.W is not None else 10 * k1
    w = W * u[0]
    b = red.R * w * u[1] if red.R is not None else 2 * u[1]
    a = abs(b - 1)
    x = u[2]                                   # x = k1 chi1 in (0, 1)
    chi4 = w * (1 - x) / a * u[3] if a > 0 else u[3]
    C, y = cs.poincare(plant), cs.young42
    zeta, beta = w / T, b / T
    lo3 = beta * plant.c * y / (plant.c * zeta - beta * plant.m) if plant.c * zeta > beta * plant.m else None
    if lo3 is None:
        return
    hi3 = T / (plant.c * y * C)
    chi3 = lo3 + (hi3 - lo3) * u[4]
    aux = Auxiliary(zeta=zeta, beta=beta, chi1=x / k1, chi2=k1 * (1 + 10 * u[5]), chi3=chi3, chi4=chi4)
    pc = check_point(cs, plant, g, aux)
    others = [n for n in CONDITION_NAMES if n != "(47)"]
    if not all(pc.holds[n] for n in others):
        return
    tau1 = pc.raw["(47)"]
    event("point satisfies all but (47)")
    assert 2 * w * tau1 <= red.best_G, (float(2 * w * tau1), float(red.best_G))
