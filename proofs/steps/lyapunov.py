"""Steps (31)-(36): the functional H = Ha + Hb + Hc and Lemma 3's sandwich.

The integrals are the symbols Ip = int p^2, Ip2 = int p'^2, Id2 = int pdot^2,
Ipp = int p pdot.  |Hc| <= ... is checked as the two inequalities +-Hc <= ...
The constants max(s, 1) and min(m, T) of the printed varpi are handled by an
explicit case split (s >= 1 or s <= 1, m <= T or T <= m), each case a
substitution that makes every symbol positive.
"""

from __future__ import annotations

from functools import cache
from typing import Any

import sympy as sp

from ..core import DEFINITION, INTEGRAL_SQUARE, Claim, Fact, Findings, ProofStep, Term, certify, is_zero
from ..decide import sign_changes
from ..lemmas import NONNEGATIVE_H, eigenfunction, field_integrals, poincare_term, young_integral_term
from ..symbols import Hb_of, Hc_of, Id2, Ip2, T, beta, m, s, zeta
from . import nussbaum

_a, _b = sp.symbols("a b", nonnegative=True)

#: the four cases of (max(s,1), min(m,T)) as substitutions, with S = max(s,1), N = min(m,T)
CASES: tuple[tuple[str, dict[Any, Any], sp.Expr, sp.Expr], ...] = (
    ("s >= 1, m <= T", {s: 1 + _a, T: m + _b}, s, m),
    ("s >= 1, T <= m", {s: 1 + _a, m: T + _b}, s, T),
    ("s <= 1, m <= T", {s: 1 / (1 + _a), T: m + _b}, sp.Integer(1), m),
    ("s <= 1, T <= m", {s: 1 / (1 + _a), m: T + _b}, sp.Integer(1), T),
)


def printed_omega(S: sp.Expr, N: sp.Expr) -> sp.Expr:
    """omega of varpi = omega beta/zeta: printed m max(s,1)/min(m,T) = m S/N."""
    return m * S / N


def corrected_omega(S: sp.Expr, N: sp.Expr) -> sp.Expr:
    """Corrected omega = m max(s^2,1)/min(m,T): in the case split max(s^2,1) = S^2."""
    return m * S ** 2 / N


def _hc_claims(sign: int, C_: sp.Expr, weight: sp.Expr) -> Claim:
    """sign * Hc <= (beta m weight C/2) Ip2 + (beta m/(2 weight)) Id2 (Young with weight, Poincare C)."""
    lhs = sign * Hc_of()
    rhs = beta * m * weight * C_ / 2 * Ip2 + beta * m / (2 * weight) * Id2
    terms = (young_integral_term(beta * m / (2 * weight), weight, -sign),
             poincare_term(beta * m * weight / 2, C_))
    return Claim("(33)", "inequality", lhs, rhs, terms)


def claim_33a(sign: int = 1, C_: sp.Expr = s) -> Claim:
    """(33), first inequality as printed (C = s): +-Hc <= (beta m s/2) Ip2 + (beta m/2) Id2."""
    return _hc_claims(sign, C_, sp.Integer(1))


def _second_inequality(C_: sp.Expr, omega_of: Any) -> list[tuple[str, Claim]]:
    """(beta m C/2) Ip2 + (beta m/2) Id2 <= varpi Hb in each case of the split."""
    out = []
    for name, subs, S, N in CASES:
        omega = omega_of(S, N)
        varpi = omega * beta / zeta
        lhs = beta * m * C_ / 2 * Ip2 + beta * m / 2 * Id2
        rhs = varpi * Hb_of()
        terms = (Term(varpi * zeta * T / 2 - beta * m * C_ / 2, Ip2, INTEGRAL_SQUARE),
                 Term(varpi * zeta * m / 2 - beta * m / 2, Id2, INTEGRAL_SQUARE))
        out.append((name, Claim("(33)", "inequality", lhs, rhs, terms, subs)))
    return out


@cache
def conclusion_checks(sign: int, omega_of: Any) -> tuple[Any, ...]:
    """The certificates of :func:`_conclusion` (computed once; used by (33) and (34))."""
    return tuple(c.check() for _, c in _conclusion(sign, omega_of))


def _conclusion(sign: int, omega_of: Any) -> list[tuple[str, Claim]]:
    """+-Hc <= varpi Hb for every s: Young with weight 1/omega, Lemma 2 integrated (C = s^2)."""
    out = []
    for name, subs, S, N in CASES:
        omega = omega_of(S, N)
        nu = 1 / omega
        lhs = sign * Hc_of()
        rhs = omega * beta / zeta * Hb_of()
        terms = (young_integral_term(beta * m / (2 * nu), nu, -sign),
                 poincare_term(beta * m * nu / 2, s ** 2),
                 Term(beta / (2 * omega) * (omega ** 2 * T - m * s ** 2), Ip2, INTEGRAL_SQUARE))
        out.append((name, Claim("(34)", "inequality", lhs, rhs, terms, subs)))
    return out


def counterexample_33(length: int = 3) -> dict[str, Any]:
    """s = 3, p = sin(pi z/6), pdot = p: |Hc|/(beta m) = int p pdot exceeds (s/2) int p'^2 + (1/2) int pdot^2."""
    zz = sp.symbols("z", positive=True)
    p = eigenfunction(sp.Integer(length), zz)
    f = field_integrals(p, p, sp.Integer(length), zz)
    lhs = f["Ipp"]
    rhs = sp.Integer(length) / 2 * f["Ip2"] + f["Id2"] / 2
    return {"s": length, "p": f"sin(pi z/{2 * length})", "pdot": "p", "|Hc|/(beta m)": lhs,
            "printed bound/(beta m)": sp.nsimplify(rhs), "lhs": float(lhs), "rhs": float(rhs),
            "violated": bool(float(lhs) > float(rhs))}


def claims() -> dict[str, Claim]:
    """The claims of this section (first inequality of (33) with the corrected C = s^2)."""
    return {"(33)": claim_33a(1, s ** 2), "(33)-": claim_33a(-1, s ** 2)}


def step_31() -> ProofStep:
    return ProofStep("(31)", "H = Ha + Hb + Hc, Hb = (zeta m/2) int pdot^2 + (zeta T/2) int p'^2, "
                     "Hc = beta m int p pdot", DEFINITION, "definition; Hb >= 0",
                     "a definition; Hb is a positive combination of integrals of squares.")


def step_33() -> ProofStep:
    """(33): the first inequality uses int p^2 <= s int p'^2, false for s > pi^2/4."""
    printed = [claim_33a(sg, s).check() for sg in (1, -1)]
    corrected = [claim_33a(sg, s ** 2).check() for sg in (1, -1)]
    second = [c.check() for _, c in _second_inequality(s, printed_omega)]
    second_corr = [c.check() for _, c in _second_inequality(s ** 2, corrected_omega)]
    conclusion = [c for sg in (1, -1) for c in conclusion_checks(sg, printed_omega)]
    cx = counterexample_33()
    family = family_33()
    printed_ok = all(c.ok and not c.conditions for c in printed)
    status = Findings(certified=printed_ok, refuted=not printed_ok and family["refutes"])
    return ProofStep(
        "(33)", "|Hc| <= (beta m s/2) int p'^2 + (beta m/2) int pdot^2 <= varpi Hb, "
        "varpi = beta m max(s,1)/(zeta min(m,T))", status,
        "first inequality needs int p^2 <= s int p'^2: false for s > pi^2/4 (Lemma 2 gives s^2)",
        f"first inequality: slack = (beta m/2) int (p -+ pdot)^2 + (beta m/2)(s int p'^2 - int p^2): "
        f"{printed[0].describe()}. Counterexample family for every s > pi^2/4: {family['text']}; at s = 3: "
        f"{cx}. With C = s^2 (Lemma 2 integrated): "
        f"{corrected[0].describe()}. Second inequality (4 cases of max/min): "
        f"{all(c.ok for c in second)}; with s^2 and max(s^2,1): {all(c.ok for c in second_corr)}. "
        f"The conclusion |Hc| <= varpi Hb with the printed varpi nevertheless holds for every s "
        f"(Young with weight 1/omega and C = s^2, 4 cases x 2 signs): {all(c.ok for c in conclusion)}.",
        "|Hc| <= (beta m s^2/2) int p'^2 + (beta m/2) int pdot^2 <= varpi' Hb with "
        "varpi' = beta m max(s^2,1)/(zeta min(m,T)) (corrected set); the printed |Hc| <= varpi Hb "
        "is itself valid for every s (Young weight nu = min(m,T)/(m max(s,1)))")


def step_32() -> ProofStep:
    """(32): H(t) <= H(0) e^{-sigma t} + rho/sigma with constants; (54) does not give a constant rho."""
    family = nussbaum.unbounded_family()
    return ProofStep(
        "(32)", "Lemma 3: H > 0 and H(t) <= H(0) e^{-sigma t} + rho/sigma with constants sigma, rho > 0",
        Findings(certified=False, inference_refuted=family["refutes"]),
        "follows from (56) only with a time-varying rho(t); a family meeting (54)'s premises has H unbounded",
        "positivity: (36) with Ha >= 0 (needs |v1| < B). The bound is (56), whose rho depends on t "
        "through int_0^t (eta N(x) - 1) xdot e^{-sigma(t - tau)} dtau. " + nussbaum.describe(),
        "H(t) <= H(0) e^{-sigma t} + rho(t)/sigma with rho(t) = rho0 + (sigma/omega_x) int_0^t (eta N - 1) "
        "xdot e^{-sigma(t-tau)} dtau; a constant rho needs sup_t rho(t) < oo, which needs a hypothesis that "
        "excludes the family of (56) (a time-varying eta)")


@cache
def family_33() -> dict[str, Any]:
    """p = sin(pi z/(2s)), pdot = lam p: the printed first inequality of (33) fails for every s > pi^2/4.

    (beta m s/2) int p'^2 + (beta m/2) int pdot^2 - Hc = beta m (pi^2/16 + lam^2 s/4 - lam s/2), least at
    lam = 1, where it is beta m (pi^2/16 - s/4): the gap beta m (s/4 - pi^2/16) changes sign at s = pi^2/4.
    """
    zz = sp.symbols("z", positive=True)
    lam = sp.symbols("lam", positive=True)
    p = eigenfunction(s, zz)
    f = field_integrals(p, lam * p, s, zz)
    slack = sp.expand(sp.simplify(beta * m * s / 2 * f["Ip2"] + beta * m / 2 * f["Id2"] - beta * m * f["Ipp"]))
    stationary = is_zero(sp.diff(slack, lam).subs(lam, 1))
    gap = sp.factor(-slack.subs(lam, 1))
    roots = sign_changes(gap, s)
    beyond = bool(gap.subs(s, 2 * roots[0]) > 0) if roots else False
    text = (f"{{'p': 'sin(pi z/(2s))', 'pdot': 'p', 'Hc - bound': '{sp.sstr(gap)}', 'least over pdot = lam p at "
            f"lam = 1': {stationary}, 'sign change at s': {[sp.sstr(r) for r in roots]}, 'violated beyond': {beyond}}}")
    return {"gap": gap, "roots": roots, "refutes": bool(stationary and beyond and roots == (sp.pi ** 2 / 4,)),
            "text": text}


def step_34() -> ProofStep:
    conclusion = [c for sg in (1, -1) for c in conclusion_checks(sg, printed_omega)]
    ok = all(c.unconditional for c in conclusion)
    return ProofStep("(34)", "-varpi Hb <= Hc <= varpi Hb", Findings(certified=ok),
                     "holds for every s with the printed varpi (not via (33)'s middle term)",
                     "slack = (beta m omega/2) int (p/omega -+ pdot)^2 + (beta m/(2 omega))(s^2 int p'^2 - "
                     "int p^2) + (beta/(2 omega))(omega^2 T - m s^2) int p'^2, omega = m max(s,1)/min(m,T); "
                     f"the last coefficient is >= 0 in each of the 4 cases; {conclusion[0].describe()}.",
                     None if ok else "see (33)")


def step_35() -> ProofStep:
    varpi, Hb, Hc = sp.symbols("varpi H_b H_c", positive=True)
    Hc = sp.symbols("H_c", real=True)
    fact34 = Fact("(34)", "varpi Hb -+ Hc >= 0", "(34)")
    lower = certify((1 - varpi) * Hb, Hb + Hc, (Term(1, Hc + varpi * Hb, fact34),))
    upper = certify(Hb + Hc, (1 + varpi) * Hb, (Term(1, varpi * Hb - Hc, fact34),))
    # 0 < varpi < 1  <=>  beta < zeta min(m,T)/(m max(s,1))
    S, N = sp.symbols("S N", positive=True)
    equivalent = sp.simplify((m * S / N * beta / zeta < 1).subs(beta, zeta * N / (m * S)))
    ok = lower.ok and upper.ok and equivalent is sp.false
    return ProofStep("(35)", "0 < beta < zeta min(m,T)/(m max(s,1)) gives 0 < varpi < 1 and "
                     "phi1 Hb <= Hb + Hc <= phi2 Hb, phi1 = 1 - varpi, phi2 = 1 + varpi",
                     Findings(certified=ok), "linear consequence of (34)",
                     f"lower: {lower.describe()}; upper: {upper.describe()}; varpi = 1 exactly at "
                     "beta = zeta min(m,T)/(m max(s,1)) (sympy).", None if ok else "see evidence")


def step_36() -> ProofStep:
    varpi = sp.symbols("varpi", positive=True)
    Ha, Hb = sp.symbols("H_a H_b", nonnegative=True)
    Hc = sp.symbols("H_c", real=True)
    fact34 = Fact("(34)", "varpi Hb -+ Hc >= 0", "(34)")
    H = Ha + Hb + Hc
    sigma1 = sp.Min(1 - varpi, 1)
    sigma2 = sp.Max(1 + varpi, 1)
    lower = certify(sigma1 * (Ha + Hb), H, (Term(varpi, Ha, NONNEGATIVE_H), Term(1, Hc + varpi * Hb, fact34)))
    upper = certify(H, sigma2 * (Ha + Hb), (Term(varpi, Ha, NONNEGATIVE_H), Term(1, varpi * Hb - Hc, fact34)))
    ok = lower.ok and upper.ok and sigma1 == 1 - varpi and sigma2 == 1 + varpi
    return ProofStep("(36)", "0 <= sigma1 (Ha + Hb) <= H <= sigma2 (Ha + Hb), sigma1 = min(phi1,1), "
                     "sigma2 = max(phi2,1)", Findings(certified=ok),
                     "needs Ha >= 0 (|v1| < B); sigma1 = 1 - varpi, sigma2 = 1 + varpi",
                     f"sympy: min(1 - varpi, 1) = 1 - varpi, max(1 + varpi, 1) = 1 + varpi for varpi > 0; "
                     f"lower: {lower.describe()}; upper: {upper.describe()}.", None if ok else "see evidence")


def steps() -> list[ProofStep]:
    """Steps (31)-(36)."""
    return [step_31(), step_32(), step_33(), step_34(), step_35(), step_36()]
