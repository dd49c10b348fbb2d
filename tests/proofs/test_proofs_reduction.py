"""The feasibility reduction: sound ('only if') and complete ('if'), against stabcheck's exact check."""

from __future__ import annotations

from fractions import Fraction

from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from proofs.steps.reduction import construct_point, margin, paper_verdicts, ratio_R, reduced_feasible
from stabcheck.model.conditions import CONDITION_SETS, violated
from stabcheck.model.params import Auxiliary, Gains, Plant

rat = lambda lo, hi: st.fractions(min_value=Fraction(lo), max_value=Fraction(hi), max_denominator=40)
modes = st.sampled_from(sorted(CONDITION_SETS))


@st.composite
def designs(draw: st.DrawFn) -> tuple[Plant, Gains]:
    plant = Plant(s=draw(rat("1/4", 4)), c=draw(rat("1/10", 3)), m=draw(rat("1/20", 2)), T=draw(rat("1/2", 10)),
                  M=2, D="1/10")
    gains = Gains(kappa=8, k1=draw(rat("1/10", 5)), k2=draw(rat("3/5", 3)), k3=draw(rat("1/10", 8)), k4=1,
                  uM="1/4", B="3/25", omega_x=1)
    return plant, gains


def test_paper_gains() -> None:
    verdicts = paper_verdicts()
    assert verdicts["paper"]["feasible"] is False and verdicts["paper"]["R"] == "1"
    assert verdicts["corrected"]["feasible"] is False
    assert verdicts["sharpened"]["feasible"] is True
    assert verdicts["sharpened"]["violated (exact)"] == []


@settings(suppress_health_check=[HealthCheck.filter_too_much, HealthCheck.too_slow])
@given(designs(), modes)
def test_if_direction_constructed_points_satisfy_the_conditions(design: tuple[Plant, Gains], mode: str) -> None:
    plant, gains = design
    cs = CONDITION_SETS[mode]
    feasible, best = reduced_feasible(cs, plant, gains)
    assume(feasible and best is not None)
    w = Fraction(best).limit_denominator(10 ** 6)
    assume(margin(float(ratio_R(cs, plant)), float(gains.k1), float(w)) > 1e-6)
    point = construct_point(cs, plant, gains, w)
    assert violated(cs.values(plant, gains, point)) == []


#: perturbation ranges that keep a constructed point feasible often (about 30%)
PERTURB = {"zeta": (0.9, 1.0), "beta": (0.8, 1.0), "chi1": (0.9, 1.0), "chi2": (1.0, 1.1), "chi3": (0.9, 1.0),
           "chi4": (0.8, 1.0)}


@settings(max_examples=15, suppress_health_check=[HealthCheck.filter_too_much, HealthCheck.too_slow])
@given(designs(), modes, st.lists(st.floats(0, 1), min_size=6, max_size=6))
def test_only_if_direction_feasible_points_satisfy_the_reduction(design: tuple[Plant, Gains], mode: str,
                                                                 factors: list[float]) -> None:
    """Perturb a constructed point; whenever it is still feasible, the reduced inequality holds at w = zeta T."""
    plant, gains = design
    cs = CONDITION_SETS[mode]
    feasible, best = reduced_feasible(cs, plant, gains)
    assume(feasible and best is not None)
    base = construct_point(cs, plant, gains, Fraction(best).limit_denominator(10 ** 6)).as_fractions()
    perturbed = Auxiliary(**{k: v * Fraction(PERTURB[k][0] + f * (PERTURB[k][1] - PERTURB[k][0]))
                             .limit_denominator(1000)
                             for (k, v), f in zip(base.items(), factors, strict=True)})
    values = cs.values(plant, gains, perturbed)
    assume(violated(values) == [])
    w = float(perturbed.zeta * plant.T)
    assert w <= 2 * float(gains.k3) + 1e-12
    assert margin(float(ratio_R(cs, plant)), float(gains.k1), w) > 0


@settings(suppress_health_check=[HealthCheck.filter_too_much, HealthCheck.too_slow])
@given(designs(), modes, st.lists(st.fractions(Fraction(1, 100), 10, max_denominator=100), min_size=6, max_size=6))
def test_infeasible_designs_admit_no_random_point(design: tuple[Plant, Gains], mode: str, xs: list[Fraction]) -> None:
    plant, gains = design
    cs = CONDITION_SETS[mode]
    feasible, _ = reduced_feasible(cs, plant, gains)
    assume(not feasible)
    point = Auxiliary(zeta=xs[0], beta=xs[1], chi1=xs[2], chi2=xs[3], chi3=xs[4], chi4=xs[5])
    assert violated(cs.values(plant, gains, point)) != []
