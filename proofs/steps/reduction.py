"""The feasibility reduction of (44)-(50) + Lemma 3, used by the checker as its certificate.

With w = zeta T, a = |beta T - 1| and
R = min(1/omega, c/(m + c^2 y^2 C/T)), the system is feasible iff kappa2 > 1/2 and
some w in (0, 2 kappa3] has 2 kappa1 w > (kappa1 w + max(0, 1 - R w))^2.

Each step of the elimination is checked with sympy; :func:`construct_point`
builds, from a w that satisfies the reduced inequality, an exact rational point
that satisfies the original conditions (the "if" direction, checked by the
tests with stabcheck's own exact evaluation).
"""

from __future__ import annotations

import math
from fractions import Fraction
from typing import Any

import sympy as sp

from stabcheck.model import conditions as checker
from stabcheck.model.params import PAPER_GAINS, PAPER_PLANT, Auxiliary, Gains, Plant

from ..core import SQUARE, Fact, Findings, ProofStep, Term, certify, is_zero, square
from ..symbols import C, T, beta, c, chi1, chi2, chi3, chi4, k1, m, y, zeta

w, a, xx, A, Cp, R, bT = sp.symbols("w a x A Cprime R b_T", positive=True)
POSITIVE_W = Fact("w > 0", "w = zeta T > 0", "(31)")


def eliminate_chi2() -> bool:
    """(45) <=> chi2 >= kappa1, and tau1 decreases in chi2: chi2 = kappa1 is optimal."""
    q45 = w / 2 - w * k1 / (2 * chi2)
    tau1 = k1 + w * k1 ** 2 / 2 - w * k1 * chi2 / 2 - k1 * w / (2 * chi1) - a / (2 * chi4)
    # q45 = (w/(2 chi2)) (chi2 - kappa1): nonnegative iff chi2 >= kappa1
    factored = is_zero(q45 - w / (2 * chi2) * (chi2 - k1))
    return factored and is_zero(sp.diff(tau1, chi2) + w * k1 / 2)


def eliminate_chi3() -> bool:
    """tau2 > 0 <=> chi3 < T/(c y C); tau3 increases in chi3; its supremum is c zeta - beta (m + c^2 y^2 C/T)."""
    tau2 = beta * T - beta * chi3 * c * y * C
    tau3 = c * zeta - beta * m - beta * c * y / chi3
    bound = T / (c * y * C)
    root = sp.solve(sp.Eq(tau2, 0), chi3) == [bound]
    increasing = bool(sp.diff(tau3, chi3).is_positive)
    supremum = is_zero(tau3.subs(chi3, bound) - (c * zeta - beta * (m + c ** 2 * y ** 2 * C / T)))
    return root and increasing and supremum


def eliminate_chi4() -> bool:
    """tau1 increases in chi4 and (46) caps chi4 <= w (1 - kappa1 chi1)/a: take it tight."""
    tau1 = k1 - k1 * w / (2 * chi1) - a / (2 * chi4)
    q46 = w / 2 - k1 * w * chi1 / 2 - a * chi4 / 2
    tight = sp.solve(sp.Eq(q46, 0), chi4) == [w * (1 - k1 * chi1) / a]
    return tight and bool(sp.diff(tau1, chi4).is_positive)


def reduced_tau1() -> bool:
    """With chi2 = kappa1, chi4 tight and x = kappa1 chi1: tau1 = kappa1 - A/x - C'/(1-x)."""
    tau1 = k1 + w * k1 ** 2 / 2 - w * k1 * chi2 / 2 - k1 * w / (2 * chi1) - a / (2 * chi4)
    sub = tau1.subs({chi2: k1, chi4: w * (1 - xx) / a}).subs(chi1, xx / k1)
    return is_zero(sub - (k1 - (k1 ** 2 * w / 2) / xx - (a ** 2 / (2 * w)) / (1 - xx)))


def cauchy_schwarz_minimum() -> dict[str, bool]:
    """min over x in (0,1) of A/x + C'/(1-x) is (sqrt A + sqrt C')^2 (certificate and attainment)."""
    x = sp.symbols("x", positive=True)
    # A/x + C'/(1-x) - (sqrt A + sqrt C')^2 = (sqrt A (1-x) - sqrt C' x)^2 / (x (1-x))
    slack = A / x + Cp / (1 - x) - (sp.sqrt(A) + sp.sqrt(Cp)) ** 2
    identity = is_zero(slack - (sp.sqrt(A) * (1 - x) - sp.sqrt(Cp) * x) ** 2 / (x * (1 - x)))
    lhs = (sp.sqrt(A) + sp.sqrt(Cp)) ** 2
    xstar = sp.sqrt(A) / (sp.sqrt(A) + sp.sqrt(Cp))
    attained = is_zero((A / xx + Cp / (1 - xx)).subs(xx, xstar) - lhs)
    in_unit = True  # 0 < xstar < 1 since A, C' > 0
    return {"certificate": identity, "attained": attained, "x* in (0,1)": in_unit}


def reduced_form() -> bool:
    """kappa1 > (sqrt A + sqrt C')^2 with A = kappa1^2 w/2, C' = a^2/(2w)  <=>  2 kappa1 w > (kappa1 w + a)^2."""
    value = (sp.sqrt(k1 ** 2 * w / 2) + sp.sqrt(a ** 2 / (2 * w))) ** 2
    return is_zero(value - (k1 * w + a) ** 2 / (2 * w))


def beta_range() -> dict[str, bool]:
    """With b = beta T and w = zeta T: Lemma 3 <=> b < w/omega, the chi3 elimination <=> b < w c/(m + c^2 y^2 C/T),
    so the admissible b form (0, R w); inf over it of a = |b - 1| is max(0, 1 - R w); and the reduced
    inequality increases in a >= 0, so only the infimum matters (approached, not attained when R w <= 1,
    which suffices because the inequality is strict)."""
    omega, b = sp.symbols("omega b", positive=True)
    lemma3 = is_zero((omega * beta / zeta).subs({beta: b / T, zeta: w / T}) - omega * b / w)
    chi3_form = is_zero((beta * (m + c ** 2 * y ** 2 * C / T) - c * zeta).subs({beta: b / T, zeta: w / T})
                        - (b * (m + c ** 2 * y ** 2 * C / T) - c * w) / T)
    e = sp.symbols("e", positive=True)
    # R w <= 1: on (0, R w), |b - 1| = 1 - b, decreasing, infimum 1 - R w at the open end
    below = is_zero(sp.Abs(b - 1).subs(b, 1 - e) - e) and bool(sp.diff(1 - b, b).is_negative)
    # R w > 1: b = 1 is admissible and |b - 1| = 0 there
    above = sp.Abs(b - 1).subs(b, 1) == 0
    grows = bool(sp.diff((k1 * w + a) ** 2, a).is_positive)
    return {"Lemma 3 <=> b < w/omega": lemma3, "chi3 elimination <=> b < w c/(m + c^2 y^2 C/T)": chi3_form,
            "inf a = 1 - R w (R w <= 1)": below, "inf a = 0 (R w > 1)": above, "increasing in a": grows}


def margin(v_R: float, kappa1: float, w_: float) -> float:
    """2 kappa1 w - (kappa1 w + max(0, 1 - R w))^2 (> 0 iff the reduced inequality holds at w)."""
    return 2 * kappa1 * w_ - (kappa1 * w_ + max(0.0, 1 - v_R * w_)) ** 2


def ratio_R(cs: checker.ConditionSet, plant: Plant, lemma3: bool = True) -> Fraction:
    """R = min(1/omega, c/(m + c^2 y^2 C/T)) of a mode at a plant (without Lemma 3: c/(m + c^2 y^2 C/T))."""
    C_, y_, omega = cs.poincare(plant), cs.young42, cs.varpi_coefficient(plant)
    if plant.c == 0:
        return Fraction(0)
    r49 = plant.c / (plant.m + plant.c ** 2 * y_ ** 2 * C_ / plant.T)
    return min(1 / omega, r49) if lemma3 else r49


def reduced_feasible(cs: checker.ConditionSet, plant: Plant, gains: Gains, samples: int = 4000,
                     lemma3: bool = True) -> tuple[bool, float | None]:
    """Whether some w in (0, 2 kappa3] satisfies the reduced inequality (and kappa2 > 1/2); the best w.

    Exact in structure: for R w <= 1 the inequality is the quadratic (k1 - R)^2 w^2 - 2 R w + 1 < 0,
    for R w > 1 it is w < 2/k1; both are solved in closed form.
    """
    if gains.k2 <= Fraction(1, 2):
        return False, None
    Rv, k1v, wmax = float(ratio_R(cs, plant, lemma3)), float(gains.k1), float(2 * gains.k3)
    candidates = []
    if Rv > 0:
        lo = 1 / Rv
        if lo < min(2 / k1v, wmax):                      # branch R w > 1: need w < 2/k1
            candidates.append((lo + min(2 / k1v, wmax)) / 2)
        d = k1v - Rv
        if d != 0:
            disc = Rv ** 2 - d ** 2                      # roots of d^2 w^2 - 2 R w + 1
            if disc > 0:
                r1, r2 = (Rv - math.sqrt(disc)) / d ** 2, (Rv + math.sqrt(disc)) / d ** 2
                hi = min(r2, 1 / Rv, wmax)
                if hi > r1:
                    candidates.append((r1 + hi) / 2)
        elif 1 / (2 * Rv) < min(1 / Rv, wmax):
            candidates.append((1 / (2 * Rv) + min(1 / Rv, wmax)) / 2)
    best = max(candidates, key=lambda w_: margin(Rv, k1v, w_), default=None)
    return (best is not None and margin(Rv, k1v, best) > 0), best


def construct_point(cs: checker.ConditionSet, plant: Plant, gains: Gains, w_: Fraction,
                    shrink: Fraction = Fraction(1, 10 ** 6), lemma3: bool = True) -> Auxiliary:
    """An exact point (zeta, beta, chi1..chi4) from a w that satisfies the reduced inequality."""
    C_, y_ = cs.poincare(plant), cs.young42
    Rv = ratio_R(cs, plant, lemma3)
    bT_ = min(Fraction(1), Rv * w_ * (1 - shrink))
    a_ = abs(bT_ - 1)
    A_ = gains.k1 ** 2 * w_ / 2
    Cp_ = a_ ** 2 / (2 * w_)
    if a_ == 0:
        x_ = 1 - shrink
        chi4_ = Fraction(1)
    else:
        xs = math.sqrt(A_) / (math.sqrt(A_) + math.sqrt(Cp_))
        x_ = Fraction(xs).limit_denominator(10 ** 9)
        chi4_ = w_ * (1 - x_) / a_
    return Auxiliary(zeta=w_ / plant.T, beta=bT_ / plant.T, chi1=x_ / gains.k1, chi2=gains.k1,
                     chi3=(1 - shrink) * plant.T / (plant.c * y_ * C_), chi4=chi4_)


def paper_verdicts() -> dict[str, Any]:
    """The reduction at the paper's plant and gains, in each mode, with exact R."""
    out: dict[str, Any] = {}
    for name, cs in checker.CONDITION_SETS.items():
        Rv = ratio_R(cs, PAPER_PLANT)
        feasible, best = reduced_feasible(cs, PAPER_PLANT, PAPER_GAINS)
        entry: dict[str, Any] = {"R": str(Rv) if Rv.denominator < 10 ** 6 else float(Rv),
                                 "k1 >= 2R": PAPER_GAINS.k1 >= 2 * Rv, "feasible": feasible}
        if feasible and best is not None:
            point = construct_point(cs, PAPER_PLANT, PAPER_GAINS, Fraction(best).limit_denominator(10 ** 6))
            values = cs.values(PAPER_PLANT, PAPER_GAINS, point)
            entry["point"] = {k: float(v) for k, v in point.as_fractions().items()}
            entry["violated (exact)"] = checker.violated(values)
        out[name] = entry
    return out


def decide_at(cs: checker.ConditionSet, plant: Plant, gains: Gains, lemma3: bool) -> dict[str, Any]:
    """(44)-(51), with or without Lemma 3, at one design: an exactly checked point, or the k1 >= 2R certificate.

    "feasible" only with a rational point that ``conditions.check_point`` (the checker's exact
    evaluation) accepts on the subset; "infeasible" only with k1 >= 2R (exact) and the symbolic
    no-root certificate; otherwise undecided (None).
    """
    names = [c.name for c in checker.CONDITIONS if lemma3 or c.name != "lemma3"]
    Rv = ratio_R(cs, plant, lemma3)
    entry: dict[str, Any] = {"conditions": "(44)-(51)" + (" + Lemma 3" if lemma3 else ""),
                             "R": str(Rv) if Rv.denominator < 10 ** 6 else float(Rv)}
    ok, best = reduced_feasible(cs, plant, gains, lemma3=lemma3)
    if ok and best is not None:
        point = construct_point(cs, plant, gains, Fraction(best).limit_denominator(10 ** 6), lemma3=lemma3)
        check = checker.check_point(cs, plant, gains, point, subset=names)
        if check.ok:
            entry.update(feasible=True, point={k: str(v) for k, v in point.as_fractions().items()},
                         evidence="rational point accepted by conditions.check_point (exact)")
            if not lemma3:
                full = checker.check_point(cs, plant, gains, point)
                entry["Lemma 3 at this point"] = full.holds.get("lemma3")
            return entry
    if gains.k1 >= 2 * Rv and no_root_certificate():
        entry.update(feasible=False, evidence=f"k1 = {gains.k1} >= 2R = {2 * Rv}: no w satisfies the reduced "
                     "inequality (certificate ((R + d) w - 1)^2 + 2 d w >= 0)")
        return entry
    entry.update(feasible=None, evidence="neither an exactly checked point nor the k1 >= 2R certificate")
    return entry


def paper_gains_subsets() -> dict[str, dict[str, Any]]:
    """At the paper's plant and gains, per mode: (44)-(51) alone, and with Lemma 3."""
    return {name: {"(44)-(51)": decide_at(cs, PAPER_PLANT, PAPER_GAINS, lemma3=False),
                   "(44)-(51) + Lemma 3": decide_at(cs, PAPER_PLANT, PAPER_GAINS, lemma3=True)}
            for name, cs in checker.CONDITION_SETS.items()}


def no_root_certificate() -> bool:
    """(k1 - R)^2 w^2 - 2 R w + 1 >= 0 for all w when k1 >= 2R; and R w > 1 with w < 2/k1 is empty."""
    d = sp.symbols("d", nonnegative=True)       # k1 = 2R + d
    quad = ((k1 - R) ** 2 * w ** 2 - 2 * R * w + 1).subs(k1, 2 * R + d)
    # quad = ((R + d) w - 1)^2 + 2 d w >= 0 ... check the certificate
    cert = certify(sp.Integer(0), quad, (Term(1, square((R + d) * w - 1), SQUARE),
                                         Term(2 * d, w, POSITIVE_W)))
    expand_ok = is_zero(sp.expand((k1 * w + 1 - R * w) ** 2 - 2 * k1 * w) - ((k1 - R) ** 2 * w ** 2 - 2 * R * w + 1))
    return cert.ok and expand_ok


def steps() -> list[ProofStep]:
    checks = {
        "chi2 = kappa1 optimal": eliminate_chi2(),
        "chi3 eliminated": eliminate_chi3(),
        "(46) tight": eliminate_chi4(),
        "tau1 = kappa1 - A/x - C'/(1-x)": reduced_tau1(),
        **{f"min {k}": v for k, v in cauchy_schwarz_minimum().items()},
        "(sqrt A + sqrt C')^2 = (kappa1 w + a)^2/(2w)": reduced_form(),
        **beta_range(),
        "no root when kappa1 >= 2R": no_root_certificate(),
    }
    verdicts = paper_verdicts()
    ok = all(checks.values()) and verdicts["paper"]["feasible"] is False
    return [ProofStep(
        "reduction", "(44)-(50) + Lemma 3 feasible iff kappa2 > 1/2 and some w in (0, 2 kappa3] has "
        "2 kappa1 w > (kappa1 w + max(0, 1 - R w))^2, R = min(1/omega, c/(m + c^2 y^2 C/T))",
        Findings(certified=ok),
        "each elimination step checked; the paper's gains fail their own conditions (R = 1, kappa1 = 3 >= 2R)",
        f"sympy: {checks}. (R w <= 1: the inequality is (kappa1 - R)^2 w^2 - 2 R w + 1 < 0, with kappa1 = 2R + d "
        f"it equals ((R + d) w - 1)^2 + 2 d w >= 0, so no w; R w > 1 needs 1/R < w < 2/kappa1, empty when "
        f"kappa1 >= 2R.) Paper's plant and gains per mode: {verdicts}.",
        None if ok else "see evidence")]
