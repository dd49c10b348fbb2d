"""Exact values of (44)-(51) and Lemma 3 at hand-computed rational points, in every mode."""

from __future__ import annotations

import math
from fractions import Fraction as Fr

import pytest
from _sc_independent import MODES3, aux_points, gains, mode_coefficients, plants, printed
from hypothesis import given
from hypothesis import strategies as st

from stabcheck.model.conditions import (
    BY_NAME,
    CONDITION_NAMES,
    CONDITIONS,
    PI_LOWER,
    condition_set,
    sharp_poincare,
    sharpened_young_weight,
    slacks,
    violated,
)
from stabcheck.model.constants import LemmaConstants, sigma3_terms
from stabcheck.model.params import PAPER_GAINS, PAPER_PLANT, Auxiliary

P, G = PAPER_PLANT, PAPER_GAINS
# a point with beta T = 1 exactly (so |beta T - 1| = 0)
A0 = Auxiliary(zeta=Fr(1, 10), beta=Fr(1, 5), chi1=Fr(1, 4), chi2=4, chi3=2, chi4=Fr(1, 2))


def raw(mode, plant, gains, aux):
    v = condition_set(mode).values(plant, gains, aux, exact=True)
    return {c.name: c.raw(v) for c in CONDITIONS}, v


def test_paper_point_by_hand():
    # w = zeta T = 1/2, a = 0, k1 = 3, k3 = 13/2, c = 1/2, m = 1/10, s = 1, omega = 1
    r, v = raw("paper", P, G, A0)
    assert r["(44)"] == Fr(13, 2) - Fr(1, 4) == Fr(25, 4)
    assert r["(45)"] == Fr(1, 4) - Fr(3, 16) == Fr(1, 16)
    assert r["(46)"] == Fr(1, 16)
    assert r["(47)"] == 3 + Fr(9, 4) - 3 - 3 == Fr(-3, 4)
    assert r["(48)"] == 1 - Fr(1, 5) == Fr(4, 5)
    assert r["(49)"] == Fr(1, 20) - Fr(1, 50) - Fr(1, 20) == Fr(-1, 50)
    assert r["(50)"] == Fr(1, 2)
    assert r["(51)"] == 1
    assert r["lemma3"] == Fr(1, 10) - Fr(1, 5) == Fr(-1, 10)   # zeta - omega beta
    assert all(type(x) is Fr for x in r.values())
    # normalised slacks: scales k3, k3, k3, k1, T zbar = 2 k3, c zbar, k2, 1, zbar (zbar = 13/5)
    sl = slacks(v)
    assert sl == {"(44)": Fr(25, 26), "(45)": Fr(1, 104), "(46)": Fr(1, 104), "(47)": Fr(-1, 4),
                  "(48)": Fr(4, 65), "(49)": Fr(-1, 65), "(50)": Fr(1, 2), "(51)": Fr(1),
                  "lemma3": Fr(-1, 26)}
    assert violated(v) == ["(47)", "(49)", "lemma3"]


def test_corrected_equals_paper_at_s_1():
    for aux in (A0, A0.replace(beta=Fr(1, 10), zeta=1)):
        assert raw("paper", P, G, aux)[0] == raw("corrected", P, G, aux)[0]


def test_sharpened_point_by_hand():
    r, v = raw("sharpened", P, G, A0)
    C = 4 / PI_LOWER ** 2
    assert v.C == C and v.y == Fr(1, 2)
    # (48): beta T - beta chi3 c y C = 1 - (1/5)(2)(1/2)(1/2) C
    assert r["(48)"] == 1 - C / 10
    # (49): c zeta - beta m - beta c y / chi3 = 1/20 - 1/50 - 1/40
    assert r["(49)"] == Fr(1, 200)
    # conditions without C, y, omega are the same in every mode
    rp = raw("paper", P, G, A0)[0]
    for name in ("(44)", "(45)", "(46)", "(47)", "(50)", "(51)"):
        assert r[name] == rp[name]


S2 = P.replace(s=2)
A1 = Auxiliary(zeta=Fr(1, 10), beta=Fr(1, 10), chi1=Fr(1, 4), chi2=4, chi3=2, chi4=Fr(1, 2))


def test_s2_paper_and_corrected_by_hand():
    # beta T = 1/2, a = 1/2
    rp, vp = raw("paper", S2, G, A1)
    rc, vc = raw("corrected", S2, G, A1)
    assert (vp.C, vp.omega) == (2, 2) and (vc.C, vc.omega) == (4, 4)
    for r in (rp, rc):
        assert r["(46)"] == Fr(1, 4) - Fr(3, 16) - Fr(1, 8) == Fr(-1, 16)
        assert r["(47)"] == Fr(-3, 4) - Fr(1, 2) == Fr(-5, 4)
        assert r["(49)"] == Fr(1, 20) - Fr(1, 100) - Fr(1, 40) == Fr(3, 200)
    assert rp["(48)"] == Fr(1, 2) - Fr(1, 5) == Fr(3, 10)
    assert rc["(48)"] == Fr(1, 2) - Fr(2, 5) == Fr(1, 10)
    # lemma3: zeta - omega beta with omega = 2 (paper), 4 (corrected), beta = 1/10
    assert rp["lemma3"] == Fr(1, 10) - Fr(1, 5) == Fr(-1, 10)
    assert rc["lemma3"] == Fr(1, 10) - Fr(2, 5) == Fr(-3, 10)
    rp1 = raw("paper", S2, G, A1.replace(zeta=1))[0]
    rc1 = raw("corrected", S2, G, A1.replace(zeta=1))[0]
    assert (rp1["lemma3"], rc1["lemma3"]) == (Fr(4, 5), Fr(3, 5))


def test_sharpened_constants():
    for s in (Fr(1, 5), Fr(1), Fr(2), Fr(4)):
        p = P.replace(s=s)
        C = sharp_poincare(p)
        assert C > 4 * float(s) ** 2 / math.pi ** 2          # a rational upper bound ...
        assert C < 4 * float(s) ** 2 / math.pi ** 2 * (1 + 1e-13)  # ... and a tight one
        # omega = max(m nu C / T, 1/nu) >= sqrt(m C / T), with equality at the balanced nu
        omega = condition_set("sharpened").varpi_coefficient(p)
        lower = math.sqrt(float(p.m * C / p.T))
        assert lower <= float(omega) <= lower * (1 + 1e-5)
        nu = sharpened_young_weight(p)
        assert omega == max(p.m * nu * C / p.T, 1 / nu)


def test_strictness_at_exact_zero():
    # beta T = 1 (a = 0), chi2 = k1, zeta = 2 k3 / T: (44) and (45) are exactly 0 and pass
    w = 2 * G.k3
    aux = Auxiliary(zeta=w / P.T, beta=1 / P.T, chi1=w / 2, chi2=G.k1, chi3=1, chi4=1)
    r, v = raw("paper", P, G, aux)
    assert r["(44)"] == 0 and BY_NAME["(44)"].holds(v)
    assert r["(45)"] == 0 and BY_NAME["(45)"].holds(v)
    # chi1 = w/2 makes (47) = k1 - k1 w / (2 chi1) = 0 exactly: a strict condition fails
    assert r["(47)"] == 0 and not BY_NAME["(47)"].holds(v)
    # (46) exactly zero: k1 chi1 = 1 with a = 0
    aux46 = aux.replace(chi1=1 / G.k1)
    r46, v46 = raw("paper", P, G, aux46)
    assert r46["(46)"] == 0 and BY_NAME["(46)"].holds(v46)
    # (48) exactly zero: chi3 = T / (c y C)
    aux48 = aux.replace(chi3=P.T / (P.c * P.s))
    r48, v48 = raw("paper", P, G, aux48)
    assert r48["(48)"] == 0 and not BY_NAME["(48)"].holds(v48)
    # (49) exactly zero: c zeta = beta (m + c / chi3)
    z = aux.beta * (P.m + P.c / 2) / P.c
    r49, v49 = raw("paper", P, G, aux.replace(zeta=z, chi3=2))
    assert r49["(49)"] == 0 and not BY_NAME["(49)"].holds(v49)
    # lemma3 exactly at varpi = 1 (omega = 1 in paper mode): zeta = beta
    r3, v3 = raw("paper", P, G, aux.replace(zeta=aux.beta))
    assert r3["lemma3"] == 0 and not BY_NAME["lemma3"].holds(v3)
    # (50) at k2 = 1/2 exactly
    r50, v50 = raw("paper", P, G.replace(k2=Fr(1, 2)), aux)
    assert r50["(50)"] == 0 and not BY_NAME["(50)"].holds(v50)
    # and one ulp of a rational above zero passes
    r50b, v50b = raw("paper", P, G.replace(k2=Fr(1, 2) + Fr(1, 10 ** 30)), aux)
    assert r50b["(50)"] == Fr(1, 10 ** 30) and BY_NAME["(50)"].holds(v50b)


def test_strictness_flags_match_the_paper():
    assert {c.name for c in CONDITIONS if not c.strict} == {"(44)", "(45)", "(46)"}
    assert CONDITION_NAMES == ("(44)", "(45)", "(46)", "(47)", "(48)", "(49)", "(50)", "(51)", "lemma3")


@given(MODES3, plants(), gains(), aux_points())
def test_matches_independent_transcription(mode, plant, g, aux):
    r, v = raw(mode, plant, g, aux)
    mine = printed(mode, plant, g, aux)
    C, y, omega = mode_coefficients(mode, plant)
    assert (v.C, v.y, v.omega) == (C, y, omega)
    for name, (value, strict) in mine.items():
        assert BY_NAME[name].strict == strict
        if name == "lemma3":  # stabcheck multiplies both sides by zeta > 0
            assert r[name] == value * aux.zeta
        else:
            assert r[name] == value, name
        assert BY_NAME[name].holds(v) == ((value > 0) if strict else (value >= 0))


@given(MODES3, plants(), gains(), aux_points())
def test_float_and_fraction_agree(mode, plant, g, aux):
    cs = condition_set(mode)
    vq = cs.values(plant, g, aux, exact=True)
    vf = cs.values(plant, g, aux, exact=False)
    assert all(isinstance(getattr(vf, k), float) for k in ("s", "zeta", "C", "omega"))
    for c in CONDITIONS:
        exact, approx = c.raw(vq), c.raw(vf)
        assert not isinstance(approx, Fr)  # floats in, floats (or the constant 1 of (51)) out
        # the error is relative to the size of the terms, not of their (possibly cancelling) sum
        size = 1 + sum(abs(float(t)) for t in _terms(c.name, vq))
        assert abs(approx - float(exact)) <= 1e-12 * size, c.name
        assert math.isclose(c.slack(vf), float(c.slack(vq)), rel_tol=1e-9,
                            abs_tol=1e-12 * size / abs(float(c.scale(vq))))
        if abs(float(exact)) > 1e-9 * size:  # away from 0 the float verdict is the exact one
            assert c.holds(vf) == c.holds(vq)
    if not violated(vq):
        cq, cf = LemmaConstants.at(vq), LemmaConstants.at(vf)
        for k, x in cq.__dict__.items():
            assert math.isclose(float(x), getattr(cf, k), rel_tol=1e-9), k


def _terms(name, v):
    """The individual terms of each raw expression (to size the float rounding error)."""
    a = abs(v.beta * v.T - 1)
    zt = v.zeta * v.T
    return {
        "(44)": [v.k3, zt / 2], "(45)": [zt / 2, zt * v.k1 / v.chi2],
        "(46)": [zt / 2, v.k1 * zt * v.chi1, a * v.chi4, v.beta * v.T],
        "(47)": [v.k1, zt * v.k1 ** 2, zt * v.k1 * v.chi2, v.k1 * zt / v.chi1, a / v.chi4, v.beta * v.T / v.chi4],
        "(48)": [v.beta * v.T, v.beta * v.chi3 * v.c * v.C], "(49)": [v.c * v.zeta, v.beta * v.m,
                                                                      v.beta * v.c / v.chi3],
        "(50)": [v.k2], "(51)": [1], "lemma3": [v.zeta, v.omega * v.beta],
    }[name]


def test_lemma_constants_by_hand():
    # paper mode, s = 1 (omega = 1), a feasible-looking point for the constants only
    aux = Auxiliary(zeta=1, beta=Fr(1, 4), chi1=Fr(1, 4), chi2=4, chi3=2, chi4=Fr(1, 2))
    v = condition_set("paper").values(P, G, aux)
    c = LemmaConstants.at(v)
    assert c.varpi == Fr(1, 4)
    assert (c.phi1, c.phi2, c.sigma1, c.sigma2) == (Fr(3, 4), Fr(5, 4), Fr(3, 4), Fr(5, 4))
    assert c.rho0 == Fr(1, 100)
    # tau1 = 3 + 5*9/2 - 5*3*4/2 - 3*5/(2/4) - |5/4 - 1|/(2/2) = 3 + 45/2 - 30 - 30 - 1/4
    t1 = 3 + Fr(45, 2) - 30 - 30 - Fr(1, 4)
    t2 = Fr(5, 4) - Fr(1, 4) * 2 * Fr(1, 2) * 1
    t3 = Fr(1, 2) - Fr(1, 40) - Fr(1, 4) * Fr(1, 2) / 2
    terms = sigma3_terms(v)
    assert terms == {"2 tau1": 2 * t1, "2 tau4/M": Fr(1, 2), "2 k4/M": Fr(13, 2),
                     "2 tau2/(zeta T)": 2 * t2 / 5, "2 tau3/(zeta m)": 2 * t3 / Fr(1, 10)}
    assert c.sigma3 == min(terms.values()) == 2 * t1
    assert c.sigma == c.sigma3 / Fr(5, 4)
    assert c.ultimate_coefficient == 2 * 1 / (1 * Fr(3, 4) * 5 * c.sigma)


def test_lemma3_margin_is_one_sided():
    """Lemma 3 is scored on varpi < 1 only: a tiny beta (varpi -> 0+) is the best Lemma 3 can do,
    with normalised slack zeta/zeta_bar, not a near-zero margin on the side varpi > 0 that holds
    for every positive point."""
    aux = Auxiliary(zeta=Fr(13, 5), beta=Fr(1, 10 ** 9), chi1=1, chi2=1, chi3=1, chi4=1)
    v = condition_set("paper").values(P, G, aux)
    assert BY_NAME["lemma3"].raw(v) == Fr(13, 5) - Fr(1, 10 ** 9)
    assert BY_NAME["lemma3"].slack(v) == 1 - Fr(5, 13 * 10 ** 9)
    for mode in ("paper", "corrected", "sharpened"):
        cs = condition_set(mode)
        v = cs.values(P, G, A0)
        assert BY_NAME["lemma3"].holds(v) == (v.omega * A0.beta / A0.zeta < 1)


def test_normalisation_table_is_documented():
    """The one table of margins (module docstring and docs/checker.md) lists every condition's
    scale exactly as the Condition objects carry it."""
    import pathlib

    import stabcheck.model.conditions as module
    docs = (pathlib.Path(__file__).resolve().parents[2] / "docs" / "checker.md").read_text()
    for c in CONDITIONS:
        assert c.scale_formula, c.name
        row = [line for line in module.__doc__.splitlines() if line.startswith(c.name + " ")]
        assert len(row) == 1 and row[0].rstrip().endswith(c.scale_formula), (c.name, row)
        assert f"| {c.name} |" in docs and c.scale_formula in docs, c.name


def test_unknown_mode_message():
    with pytest.raises(ValueError, match="unknown mode 'bogus'.*paper, corrected, sharpened"):
        condition_set("bogus")


@given(st.sampled_from(["paper", "corrected"]), plants())
def test_modes_coincide_iff_s_is_1(mode, plant):
    vp = condition_set("paper").values(plant, G, A0)
    vc = condition_set("corrected").values(plant, G, A0)
    same = (vp.C, vp.omega) == (vc.C, vc.omega)
    assert same == (plant.s == 1)
    if plant.s > 1:  # the corrected mode is the more demanding one for s > 1
        assert vc.C > vp.C and vc.omega > vp.omega
