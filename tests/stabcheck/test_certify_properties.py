"""Properties of the certified verdicts over random plants and gains, in every mode.

(i)   a feasible verdict's point satisfies every condition exactly (check_point, and an
      independent transcription of the printed formulas);
(ii)  the verdict equals the exact elimination's;
(iii) the solver's t* > 0 iff the elimination says feasible -- except in the band
      |t*| < 1e-6, where the solver's tolerance cannot decide the sign and only (ii) is asserted;
(iv)  every infeasibility certificate checks: the subset is infeasible per the elimination, it
      is a smallest one, and each "without X" witness satisfies the remaining conditions exactly;
(v)   a reported optimum (decay-rate, bound) is not improved by small feasible perturbations.
"""

from __future__ import annotations

import math
from fractions import Fraction as Fr

import numpy as np
from _perturbations import feasible_perturbations
from _sc_independent import designs, printed, printed_ok
from hypothesis import example, given, settings
from hypothesis import strategies as st

from stabcheck.model.conditions import condition_set
from stabcheck.model.constants import LemmaConstants
from stabcheck.model.params import PAPER_GAINS, PAPER_PLANT, Design, Plant
from stabcheck.search.certify import certify, check_point, smallest_infeasible_subsets
from stabcheck.search.programs import SolverError, feasibility_program
from stabcheck.search.reduction import decide


@given(designs())
@example(("paper", PAPER_PLANT, PAPER_GAINS))
@example(("sharpened", PAPER_PLANT, PAPER_GAINS))
@example(("paper", PAPER_PLANT, PAPER_GAINS.replace(k1="1.999")))
# bug (fixed in search.py, per-variable boxes): at this corner of the ranges, k1 at 0.999 of its
# limit, j = beta chi3 ~ 2500 exceeded the old box 1e3 and t* was -2.5e-5 for a feasible design
@example(("sharpened", Plant(s="0.2", c="0.05", m="0.02", T="0.5", M="0.2", D="0.1"),
          PAPER_GAINS.replace(k1=Fr(98597347966882489327026186518559, 19759208802178676541947184488200),
                              k2="0.501", k4="0.1",
                              k3=Fr(118356556769061165868973371006759, 98597347966882489327026186518559))))
def test_verdict_point_and_solver_sign(design):
    mode, plant, g = design
    cs = condition_set(mode)
    result = certify(Design(plant, g), mode, with_iis=False, with_remedy=False)
    red = decide(cs, plant, g)
    # (ii)
    assert result.feasible == red.feasible
    assert result.reduction.feasible == red.feasible
    # (iii)
    t = result.solver_min_slack
    assert abs(t - feasibility_program().solve(cs, plant, g).min_slack) <= 1e-9  # deterministic re-solve
    if abs(t) >= 1e-6:
        assert (t > 0) == red.feasible, (t, red.reason)
    # (i)
    if result.feasible:
        aux = result.point.aux
        again = check_point(cs, plant, g, aux)
        assert again.ok and result.point.ok
        assert printed_ok(mode, plant, g, aux), {k: v for k, (v, _) in printed(mode, plant, g, aux).items()}
        assert result.point.slacks == again.slacks
        # the exact min slack cannot exceed the solver's supremum (beyond its tolerance)
        assert float(result.point.min_slack) <= t + 1e-6
        c = result.constants
        assert c is not None and 0 < c.varpi < 1 and c.sigma > 0 and c.sigma1 == 1 - c.varpi
    else:
        assert result.constants is None


@settings(max_examples=max(10, settings.default.max_examples // 3))  # the slow ones: a third
@given(designs(near_boundary=True))
@example(("paper", PAPER_PLANT, PAPER_GAINS))
# bug (fixed in search.py, CHI_FLOOR): the witness "without (45)" was missing for this design
# (chi2 -> 0+ is optimal there and the solver's 7.8e-15 rounded to 0), although t* = 0.17
@example(("corrected", PAPER_PLANT.replace(s=2), PAPER_GAINS.replace(k1="0.75")))
# bug (fixed in certify.irreducible_subset): Clarabel ended 'optimal_inaccurate' on the sub-problem
# without (45), and the SolverError aborted the whole (exactly certified) verdict with exit 2
@example(("paper", Plant(s=1, c="1.531", m="1.752", T="4.252", M="0.2", D="0.1"),
          PAPER_GAINS.replace(k1=Fr(13019624, 9793465), k2="0.501", k3=Fr(22813089, 13019624), k4="0.1")))
def test_infeasibility_certificate(design):
    """(iv)"""
    mode, plant, g = design
    cs = condition_set(mode)
    result = certify(Design(plant, g), mode, with_iis=True, with_remedy=False)
    if result.feasible:
        assert result.iis is None
        return
    iis = result.iis
    assert iis is not None
    names = iis.names
    assert not decide(cs, plant, g, names).feasible
    assert not iis.certificate.feasible and iis.certificate.subset == names
    assert names in smallest_infeasible_subsets(cs, plant, g)
    assert result.to_dict()["infeasible_subset"] == list(names)
    for dropped in names:
        rest = tuple(n for n in names if n != dropped)
        assert decide(cs, plant, g, rest).feasible, f"{names} is not irreducible: without {dropped}"
        aux = iis.witnesses[dropped]
        if aux is None:  # allowed only if the solver cannot see the point (t* in the band)
            try:
                t = feasibility_program(rest).solve(cs, plant, g).min_slack
            except SolverError:  # reported as "no exact witness found"; the verdict stands
                continue
            assert t < 1e-6, f"witness without {dropped} missing although t* = {t}"
            continue
        assert check_point(cs, plant, g, aux, rest).ok
        mine = printed(mode, plant, g, aux)
        assert all((mine[n][0] > 0) if mine[n][1] else (mine[n][0] >= 0) for n in rest)


def _objective(cs, plant, g, aux, objective):
    v = cs.values(plant, g, aux, exact=True)
    c = LemmaConstants.at(v)
    return c.sigma if objective == "decay-rate" else -c.ultimate_coefficient  # larger is better


@settings(max_examples=max(8, settings.default.max_examples // 5))
@given(designs(near_boundary=False), st.sampled_from(["decay-rate", "bound"]), st.integers(0, 2 ** 32 - 1))
@example(("sharpened", PAPER_PLANT, PAPER_GAINS), "decay-rate", 0)
@example(("sharpened", PAPER_PLANT, PAPER_GAINS), "bound", 0)
@example(("paper", PAPER_PLANT, PAPER_GAINS.replace(k1="1.5")), "bound", 0)
@example(("paper", PAPER_PLANT, PAPER_GAINS.replace(k1="1")), "bound", 0)
# bug (fixed in certify._optimise, margin ladder): the certified sigma was 1.37e-4 below the
# solver's optimum here (the margins jumped from 1e-8 to 1e-6; the solver misses by ~4e-7)
@example(("sharpened", Plant(s=Fr(64, 125), c=Fr(373, 200), m=Fr(589, 1000), T=Fr(1619, 125),
                             M=Fr(4207, 1000), D=Fr(1, 10)),
          PAPER_GAINS.replace(k1=Fr(2931, 1000), k2=Fr(657, 500), k3=Fr(4993, 500), k4=Fr(2873, 200))),
         "decay-rate", 0)
def test_optimum_not_improved_by_perturbation(design, objective, seed):
    """(v) Perturbing the certified optimum by relative 1e-6..1e-2 never passes the certified bound
    (sup sigma <= bound, inf K >= bound); the certified value is the exact value at its point and
    within 1e-6 of the solver's optimum at the same varpi (the solver's own accuracy)."""
    mode, plant, g = design
    cs = condition_set(mode)
    if not decide(cs, plant, g).feasible:
        return
    result = certify(Design(plant, g), mode, objective, with_iis=False, with_remedy=False)
    aux = result.point.aux
    best = _objective(cs, plant, g, aux, objective)
    assert float(result.objective_value) == abs(float(best))
    bound = result.optimum.bound if objective == "decay-rate" else -result.optimum.bound
    assert best <= bound
    solver = result.outer_search["solver_value"]
    if solver is not None:
        assert math.isclose(solver, float(result.objective_value), rel_tol=1e-6), (solver, float(best))
    rng = np.random.default_rng(seed)
    for scale, pert in feasible_perturbations(cs, plant, g, aux, rng, (1e-6, 1e-4, 1e-2), 15):
        assert _objective(cs, plant, g, pert, objective) <= bound, scale


# Found by hypothesis (thorough profile), fixed by scaling the lifted variables: the sharpened corner s = 0.2, c = 0.05,
# m = 0.02, T = 1.336 with k1 at (1 - 1e-6) of its limit 2R.  The supremum of the minimum
# slack is within ~1e-7 of 0 (the elimination: feasible, max G = 4e-6; differential evolution
# reaches -2.3e-7), but Clarabel reports t* = -1.52e-6, outside the 1e-6 band of property (iii).
# certify's verdict was right all along (the elimination's witness).  The lifted program was badly
# scaled here (j = beta chi3 ~ 2.5e3 while the slacks are ~1e-6); its variables are now scaled.
NEAR_ZERO_CASE = ("sharpened", Plant(s="0.2", c="0.05", m="0.02", T="1.336", M="0.2", D="0.1"),
                  PAPER_GAINS.replace(
                      k1=Fr(5494074289193281697776995507249317451, 1099232623321279660835059936509800000),
                      k2="0.501", k4="0.1",
                      k3=Fr(6593306912514561358612055443759117451, 5494074289193281697776995507249317451)))


def test_near_zero_case_verdict():
    mode, plant, g = NEAR_ZERO_CASE
    result = certify(Design(plant, g), mode, with_iis=False, with_remedy=False)
    assert result.feasible and decide(condition_set(mode), plant, g).feasible
    assert printed_ok(mode, plant, g, result.point.aux)


def test_near_zero_case_solver_sign():
    # Was a strict xfail (t* = -1.5e-6) until the feasibility program scaled its variables
    # by their natural sizes.
    mode, plant, g = NEAR_ZERO_CASE
    t = feasibility_program().solve(condition_set(mode), plant, g).min_slack
    assert t > -1e-6
