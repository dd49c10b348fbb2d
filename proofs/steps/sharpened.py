"""The corrected and sharpened condition sets: the steps they change, re-certified.

The checker's modes differ in three coefficients (see ``stabcheck.model.conditions``):
the Poincare constant C of int p^2 <= C int p'^2 in (33) and (42), the Young
factor y of (42) and the coefficient omega of varpi = omega beta/zeta.  This
module certifies the steps of each mode with its constants; :mod:`.checker`
certifies the checker's own objects against what these steps need.
"""

from __future__ import annotations

from typing import Any

import sympy as sp

from stabcheck.model import conditions as checker

from .. import symbols as sym
from ..core import SQUARE, Claim, Fact, Findings, ProofStep, Term, is_zero, square
from ..lemmas import SHARP_POINCARE, pi_lower_step, poincare_term, wirtinger_step, young_integral_term
from ..symbols import Hb_of, Hc_of, Id2, Ip2, T, beta, m, nu, s, zeta
from . import derivatives, lyapunov
from .checker import plant_grid

_PI_LO = sp.Rational(checker.PI_LOWER.numerator, checker.PI_LOWER.denominator)
MAX_FACT = Fact("definition of max", "omega >= each of its arguments", "algebra")


def sharpened_poincare() -> sp.Expr:
    """C = 4 s^2/PI_LOWER^2 (>= 4 s^2/pi^2 since PI_LOWER < pi)."""
    return 4 * s ** 2 / _PI_LO ** 2


def claim_33_weighted(sign: int, C_: sp.Expr) -> tuple[Claim, Claim]:
    """+-Hc <= (beta m nu C/2) Ip2 + (beta m/(2 nu)) Id2 <= (omega beta/zeta) Hb, omega >= both ratios."""
    omega = sp.symbols("omega", positive=True)
    first = Claim("(33)s", "inequality", sign * Hc_of(), beta * m * nu * C_ / 2 * Ip2 + beta * m / (2 * nu) * Id2,
                  (young_integral_term(beta * m / (2 * nu), nu, -sign), poincare_term(beta * m * nu / 2, C_)))
    second = Claim("(33)s", "inequality", beta * m * nu * C_ / 2 * Ip2 + beta * m / (2 * nu) * Id2,
                   omega * beta / zeta * Hb_of(),
                   (Term(beta * T / 2, (omega - m * nu * C_ / T) * Ip2, MAX_FACT),
                    Term(beta * m / 2, (omega - 1 / nu) * Id2, MAX_FACT)))
    return first, second


def optimal_omega_tight() -> dict[str, Any]:
    """No omega below sqrt(m K/T) works: p = sin(pi z/(2s)), pdot = lam p, lam = sqrt(T/(m K)).

    With K = 4 s^2/pi^2: beta m int p pdot = sqrt(m K/T) * beta (m/2 int pdot^2 + T/2 int p'^2).
    """
    K = SHARP_POINCARE
    lam = sp.sqrt(T / (m * K))
    Ip = s / 2                         # int sin^2 over [0, s]
    Ip2_ = Ip / K
    Ipp_ = lam * Ip
    Id2_ = lam ** 2 * Ip
    ratio = sp.simplify(m * Ipp_ / (m / 2 * Id2_ + T / 2 * Ip2_))
    return {"ratio": ratio, "equals sqrt(mK/T)": is_zero(ratio - sp.sqrt(m * K / T))}


def young_family_tightness() -> dict[str, Any]:
    """(42) with the pair (y chi3 C, y/chi3) holds for all fields iff 4 y^2 C >= K = 4 s^2/pi^2.

    For p = sin(pi z/(2s)), pdot = -lam p, the ratio beta c |int p pdot| / (beta c (y chi3 C int p'^2 +
    (y/chi3) int pdot^2)) is maximal at lam = chi3 sqrt(C/K), where it equals sqrt(K)/(2 y sqrt(C)).
    Only y^2 C matters; the sharpened set attains the least admissible value y^2 C = K/4 (up to PI_LOWER).
    """
    C_sym, chi3, y_sym = sym.C, sym.chi3, sym.y
    lam = sp.symbols("lam", positive=True)
    K = SHARP_POINCARE
    Ip_ = s / 2
    ratio = lam * Ip_ / (y_sym * chi3 * C_sym * Ip_ / K + y_sym / chi3 * lam ** 2 * Ip_)
    lam_star = chi3 * sp.sqrt(C_sym / K)
    stationary = is_zero(sp.diff(ratio, lam).subs(lam, lam_star))
    peak = is_zero(ratio.subs(lam, lam_star) - sp.sqrt(K) / (2 * y_sym * sp.sqrt(C_sym)))
    sharpened_value = sp.Rational(1, 4) * sharpened_poincare()
    return {"stationary at lam*": stationary, "peak = sqrt(K)/(2 y sqrt(C))": peak,
            "sharpened y^2 C / (K/4)": float(sp.N(sharpened_value / (K / 4)))}


def steps() -> list[ProofStep]:
    """The rows for the corrected and sharpened sets and their link with the checker."""
    C_sharp = sharpened_poincare()
    c33 = [cl.check() for sg in (1, -1) for cl in claim_33_weighted(sg, C_sharp)]
    c42 = derivatives.claim_42(C_sharp, sp.Rational(1, 2)).check()
    corr33 = [lyapunov.claim_33a(sg, s ** 2).check() for sg in (1, -1)]
    corr33b = [cl.check() for _, cl in lyapunov._second_inequality(s ** 2, lyapunov.corrected_omega)]
    corr42 = derivatives.claim_42(s ** 2).check()
    corr43 = [cl.check() for _, cl in derivatives.claims_43(s ** 2, 1)]
    sharp43 = [cl.check() for _, cl in derivatives.claims_43(C_sharp, sp.Rational(1, 2))]
    tight = optimal_omega_tight()
    family = young_family_tightness()
    ok_corr = all(x.unconditional for x in corr33 + corr33b + [corr42] + corr43)
    ok_sharp33 = all(x.unconditional for x in c33) and tight["equals sqrt(mK/T)"]
    ok_sharp42 = c42.unconditional and all(x.ok for x in sharp43) and family["stationary at lam*"] \
        and family["peak = sqrt(K)/(2 y sqrt(C))"]
    omega_gap = []
    for plant in plant_grid():
        best = (float(plant.m) * float(checker.sharp_poincare(plant)) / float(plant.T)) ** 0.5
        omega_gap.append(float(checker.CONDITION_SETS["sharpened"].varpi_coefficient(plant)) / best - 1)
    return [
        wirtinger_step(),
        pi_lower_step(checker.PI_LOWER),
        ProofStep("corrected set", "C = s^2, y = 1, omega = m max(s^2,1)/min(m,T): (33), (42), (43) hold for every s",
                  Findings(certified=ok_corr),
                  "Lemma 2 integrated over [0,s] gives int p^2 <= s^2 int p'^2; each step re-certified",
                  f"(33) with s^2: {corr33[0].describe()}; second inequality with max(s^2,1) in 4 cases: "
                  f"{all(x.ok for x in corr33b)}; (42) with s^2: {corr42.describe()}; (43): "
                  f"{all(x.ok for x in corr43)}. Conservative in omega: the printed omega = m max(s,1)/min(m,T) "
                  "is already valid for every s (see (34)).", None if ok_corr else "see evidence"),
        ProofStep("sharpened (33)", "|Hc| <= (beta m nu C/2) int p'^2 + (beta m/(2 nu)) int pdot^2 <= "
                  "(omega beta/zeta) Hb, C = 4s^2/PI_LOWER^2, omega = max(m nu C/T, 1/nu), any nu > 0",
                  Findings(certified=ok_sharp33),
                  "Young with weight nu and Poincare-Wirtinger; nu ~ sqrt(T/(mC)) is optimal",
                  f"{c33[0].describe()}; second link: {c33[1].describe()}. Optimality: for p = sin(pi z/(2s)), "
                  f"pdot = sqrt(T/(mK)) p the ratio beta m |int p pdot| / (beta Hb/zeta) equals sqrt(mK/T) "
                  f"({tight['equals sqrt(mK/T)']}), so no omega < sqrt(m K/T) is valid; the checker's omega "
                  f"exceeds sqrt(m C/T) by at most {max(omega_gap):.1e} (relative) on the sample plants.",
                  None if ok_sharp33 else "see evidence"),
        ProofStep("sharpened (42)", "dHc/dt <= -(beta T - beta chi3 c C/2) int p'^2 + beta T v1 p'(s) + "
                  "(beta m + beta c/(2 chi3)) int pdot^2, C = 4s^2/PI_LOWER^2",
                  Findings(certified=ok_sharp42),
                  "Young with its factor 1/2 (y = 1/2) and the sharp Poincare constant; valid for every s",
                  f"slack = (beta c chi3/2)(C int p'^2 - int p^2) + (beta c/(2 chi3)) int (chi3 p + pdot)^2: "
                  f"{c42.describe()}; (43) with these tau2, tau3: {all(x.ok for x in sharp43)}. Hence "
                  "(48) tau2 = beta T - beta chi3 c y C and (49) tau3 = c zeta - beta m - beta c y/chi3 with "
                  f"y = 1/2. Within this family only y^2 C matters (chi3 rescales): (42) holds for all fields iff "
                  f"4 y^2 C >= 4 s^2/pi^2 ({family}); the sharpened set is at that optimum, the printed set "
                  "(y^2 C = s) valid iff s <= pi^2, the corrected one (s^2) loose by pi^2.",
                  None if ok_sharp42 else "see evidence"),
        paper_set_range(),
        combined_cross_terms(),
    ]


def combined_cross_terms() -> ProofStep:
    """Beyond the (C, y, omega) family: one Young inequality for all three v1 p'(s) terms of (43).

    (beta T - 1 - kappa1 zeta T) v1 p' <= b (v1^2/(2 chi Q) + chi Q p'^2/2), b = |beta T - 1 - kappa1 zeta T|,
    replaces the chi1 and chi4 terms: (46') zeta T/2 - b chi/2 >= 0, (47') kappa1 + zeta T kappa1^2/2
    - zeta T kappa1 chi2/2 - b/(2 chi) > 0.  It is never worse: the printed pair of coefficients
    (alpha, alpha') = (k1 w/(2 chi1) + a/(2 chi4), k1 w chi1/2 + a chi4/2) has 4 alpha alpha' >= (k1 w + a)^2 >= b^2,
    so chi = b/(2 alpha) gives coefficients (alpha, b^2/(4 alpha)) <= (alpha, alpha').
    """
    Ps, Q, chi1, chi4, k1, v1 = sym.Ps, sym.Q, sym.chi1, sym.chi4, sym.k1, sym.v1
    w, a, chi = sp.symbols("w a chi", positive=True)
    b = sp.symbols("b", nonnegative=True)
    alpha = k1 * w / (2 * chi1) + a / (2 * chi4)
    alpha_p = k1 * w * chi1 / 2 + a * chi4 / 2
    frontier = is_zero(4 * alpha * alpha_p - (k1 * w + a) ** 2 - k1 * w * a * (chi4 - chi1) ** 2 / (chi1 * chi4))
    # Young for the combined term, both signs: b v1 p' <= b (v1^2/(2 chi Q) + chi Q p'^2/2)
    young = all(
        Claim("S(43)", "inequality", sign * b * v1 * Ps, b * (v1 ** 2 / (2 * chi * Q) + chi * Q * Ps ** 2 / 2),
              (Term(b / (2 * chi * Q), square(v1 - sign * chi * Q * Ps), SQUARE),)).check().ok
        for sign in (1, -1))
    # chi = b/(2 alpha): the combined coefficients are (alpha, b^2/(4 alpha)) and b^2/(4 alpha) <= alpha'
    coeffs = is_zero((b / (2 * chi)).subs(chi, b / (2 * alpha)) - alpha) and \
        is_zero((b * chi / 2).subs(chi, b / (2 * alpha)) - b ** 2 / (4 * alpha))
    e = sp.symbols("e", nonnegative=True)
    # beta T = 1 - e <= 1: b = |-e - k1 w| = e + k1 w = a + k1 w, the same as the printed pair's bound
    same_below = is_zero(sp.Abs(-e - k1 * w) - (e + k1 * w))
    # beta T = 1 + e > 1: b = |e - k1 w| <= e + k1 w (strict unless ... e k1 w = 0)
    better_above = is_zero((e + k1 * w) ** 2 - (e - k1 * w) ** 2 - 4 * e * k1 * w)
    ok = frontier and young and coeffs and same_below and better_above
    return ProofStep(
        "beyond-family (43)", "one Young inequality for (beta T - 1 - kappa1 zeta T) v1 p'(s) replaces the chi1, "
        "chi4 terms: (46') zeta T/2 - b chi/2 >= 0, (47') kappa1 + zeta T kappa1^2/2 - zeta T kappa1 chi2/2 - "
        "b/(2 chi) > 0, b = |beta T - 1 - kappa1 zeta T|", Findings(certified=ok),
        "valid and never weaker than (46)-(47); outside the checker's (C, y, omega) family, so not used there",
        f"Young for b v1 p' (both signs): {young}; 4 alpha alpha' - (k1 w + a)^2 = k1 w a (chi4 - chi1)^2/"
        f"(chi1 chi4) (sympy: {frontier}); with chi = b/(2 alpha) the coefficients are (alpha, b^2/(4 alpha)) "
        f"({coeffs}) and b <= a + k1 w. For beta T <= 1, b = a + k1 w exactly ({same_below}), so the reduced "
        "inequality 2 k1 w > (k1 w + a)^2 is unchanged there (the paper's infeasible case R w <= 1); for "
        f"beta T > 1, (a + k1 w)^2 - b^2 = 4 a k1 w > 0 ({better_above}): strictly weaker conditions.",
        None if ok else "see evidence")


def paper_set_range() -> ProofStep:
    """The printed conditions are sound for s <= pi^2: (34) holds for every s, (42) for s <= pi^2."""
    conclusion = [c for sg in (1, -1) for c in lyapunov.conclusion_checks(sg, lyapunov.printed_omega)]
    widest = derivatives.claim_42_widest().check()
    combined = [cl.check() for _, cl in derivatives.claims_43(s, 1)]
    cx = derivatives.counterexample_42()
    condition = sp.sstr(widest.conditions[0]) if widest.conditions else "none"
    ok = all(c.unconditional for c in conclusion) and widest.ok and all(c.ok for c in combined) and cx["violated"]
    return ProofStep(
        "paper set", "the printed conditions (44)-(51) with Lemma 3 imply (43), hence (53), for every s "
                     "<= pi^2 (the printed (42) fails beyond)",
        Findings(certified=ok),
        "printed varpi is valid for every s; printed tau2 = beta T - beta chi3 c s is valid iff s <= pi^2",
        f"(34) with the printed varpi, every s: {all(c.unconditional for c in conclusion)}; (42) with C = s, y = 1: "
        f"certified where {condition}; (43) from them: {all(c.ok for c in combined)}; for s > pi^2, (42) fails "
        f"(counterexample at s = {cx['s']}). So at the paper's s = 1 the printed set is sound, and the "
        "corrected set's omega = m max(s^2,1)/min(m,T) is more conservative than needed.",
        None if ok else "see evidence")
