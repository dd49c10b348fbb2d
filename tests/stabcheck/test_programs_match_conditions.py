"""The convex programs are the conditions: their one description (programs.LIFTED) and their
constraints, evaluated at random points, equal stabcheck.model.conditions and constants.

A change to a condition in stabcheck.model.conditions that is not made to the programs (or the
reverse) fails here."""

from __future__ import annotations

import math
from fractions import Fraction as Fr

import numpy as np
from _sc_independent import MODES3, aux_points, gains, plants
from hypothesis import given
from hypothesis import strategies as st

from stabcheck.model.conditions import BY_NAME, CONDITION_NAMES, condition_set
from stabcheck.model.constants import sigma3_terms, tau1
from stabcheck.model.params import PAPER_GAINS, PAPER_PLANT, Auxiliary
from stabcheck.search.programs import (
    LIFTED,
    atom_value,
    feasibility_program,
    lift,
    lifted_raw,
    natural_sizes,
    rate_program,
)


@given(MODES3, plants(), gains(), aux_points())
def test_lifted_table_is_each_raw_expression_exactly(mode, plant, g, aux):
    """LIFTED, with g = zeta chi1, h = zeta chi2, q = |beta T - 1| chi4, j = beta chi3, equals every
    condition's raw expression in exact arithmetic (so the lifting is an identity, not a bound)."""
    v = condition_set(mode).values(plant, g, aux, exact=True)
    x = lift(aux.as_fractions(), plant.T)
    assert set(LIFTED) == set(CONDITION_NAMES) - {"(50)", "(51)"}
    for name in LIFTED:
        assert lifted_raw(name, v, x) == BY_NAME[name].raw(v), name
        for term in LIFTED[name]:
            assert term.coefficient(v) >= 0 and term.sign in (1, -1), (name, term.atom)


def _assign(program, sizes, values):
    for name, var in program.vars.items():
        var.value = values[name] / sizes[name]
    program.t.value = 0.0   # (50) and (51) are written as constants + 0 t


@given(MODES3, plants(), gains(), aux_points())
def test_feasibility_program_constraints_are_the_normalised_slacks(mode, plant, g, aux):
    """Each constraint expression of the feasibility program, at the (scaled) lifted point,
    is that condition's normalised slack (float arithmetic: relative 1e-9 of the terms)."""
    cs = condition_set(mode)
    program = feasibility_program()
    program.set(cs, plant, g)
    vq = cs.values(plant, g, aux, exact=True)
    x = {k: float(val) for k, val in lift(aux.as_fractions(), plant.T).items()}
    _assign(program, program.sizes, x)
    for name in CONDITION_NAMES:
        expected = float(BY_NAME[name].slack(vq))
        got = float(program.slack_exprs[name].value)
        size = 1 + sum(abs(float(t.coefficient(vq))) * abs(_atom(t.atom, x)) for t in LIFTED.get(name, ()))
        size /= float(BY_NAME[name].scale(vq))
        assert math.isclose(got, expected, rel_tol=1e-9, abs_tol=1e-9 * size), (name, got, expected)


def _atom(atom, x):
    return float(atom_value(atom, x))


@given(MODES3, plants(), gains(), aux_points(), st.sampled_from(["decay-rate", "bound"]))
def test_rate_program_constraints_are_the_sigma3_terms(mode, plant, g, aux, objective):
    """The rate program at varpi = omega beta/zeta of a random point: its (44)-(46) are the raw
    conditions, 2 x its (47) is 2 tau1, its (48), (49) are 2 tau2/(zeta T) and 2 tau3/(zeta m)."""
    cs = condition_set(mode)
    vq = cs.values(plant, g, aux, exact=True)
    varpi = float(vq.omega * aux.beta / aux.zeta)
    program = rate_program(objective)
    values, sizes = program.parameter_values(cs, plant, g, varpi)
    for name, value in values.items():
        program.par[name].value = value
    x = {k: float(val) for k, val in lift(aux.as_fractions(), plant.T).items()}
    # beta T - 1 through the program's own equality, beta = r zeta
    r = varpi / float(vq.omega)
    x["e"] = r * x["zeta"] * float(plant.T) - 1
    for name in ("zeta", "g", "h", "q"):
        program.vars[name].value = x[name] / sizes[name]
    program.vars["e"].value = x["e"]
    program.chi3.value = float(aux.chi3) / sizes["chi3"]
    terms = sigma3_terms(vq)
    checks = {"(44)": BY_NAME["(44)"].raw(vq), "(45)": BY_NAME["(45)"].raw(vq), "(46)": BY_NAME["(46)"].raw(vq),
              "(47)": tau1(vq), "(48)": terms["2 tau2/(zeta T)"], "(49)": terms["2 tau3/(zeta m)"]}
    per_zeta = {"(48)": 2 / (float(plant.T) * x["zeta"]), "(49)": 2 / (float(plant.m) * x["zeta"])}
    for name, expected in checks.items():
        got = float(program.exprs[name].value)
        size = per_zeta.get(name, 1.0) * sum(abs(float(t.coefficient(vq)) * _atom(t.atom, x)) for t in LIFTED[name])
        assert math.isclose(got, float(expected), rel_tol=1e-9, abs_tol=1e-9 * size), (name, got, float(expected))


def test_a_changed_condition_is_caught():
    """Mutating one coefficient of the table breaks the exact identity (the test above can fail)."""
    cs = condition_set("paper")
    aux = Auxiliary(zeta=Fr(1, 10), beta=Fr(1, 7), chi1=Fr(1, 4), chi2=4, chi3=2, chi4=Fr(1, 2))
    v = cs.values(PAPER_PLANT, PAPER_GAINS, aux)
    x = lift(aux.as_fractions(), PAPER_PLANT.T)
    original = LIFTED["(49)"]
    try:
        LIFTED["(49)"] = original[:2] + (type(original[2])(-1, "beta^2/j", lambda v: 2 * v.c * v.y),)
        assert lifted_raw("(49)", v, x) != BY_NAME["(49)"].raw(v)
    finally:
        LIFTED["(49)"] = original
    assert lifted_raw("(49)", v, x) == BY_NAME["(49)"].raw(v)


def test_natural_sizes_are_positive_and_finite():
    for mode in ("paper", "corrected", "sharpened"):
        sizes = natural_sizes(condition_set(mode).values(PAPER_PLANT, PAPER_GAINS, None, exact=False))
        assert all(np.isfinite(s) and s > 0 for s in sizes.values())
