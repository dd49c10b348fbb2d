"""Lemmas 1-2 and the scalar facts the proof uses, each machine-checked.

* Lemma 1 (5) as printed, psi1 psi2 <= psi1^2/nu + nu psi2^2, and the sharper
  Young form psi1 psi2 <= psi1^2/(2 nu) + nu psi2^2/2 that (30), (33), (41) and
  (43) actually use;
* Lemma 2 (6): the pointwise bound psi(z)^2 <= s int_0^s psi'^2 (Cauchy-Schwarz),
  its integrated form int psi^2 <= s^2 int psi'^2, and the sharp
  Poincare-Wirtinger constant 4 s^2/pi^2 (Picone identity);
* the logarithm inequality ln(1 + x) <= x of [49] used in (52);
* the tanh facts behind (57)-(59).
"""

from __future__ import annotations

from fractions import Fraction
from functools import cache
from typing import Any

import sympy as sp

from .core import INTEGRAL_SQUARE, SQUARE, Claim, Fact, Findings, ProofStep, Term, is_zero, square
from .decide import sign_changes
from .symbols import Ip, Ip2, integral_square, nu, s

psi1, psi2 = sp.symbols("psi1 psi2", real=True)

#: the sharp constant of int_0^s p^2 <= K int_0^s p'^2 for p(0) = 0
SHARP_POINCARE = 4 * s ** 2 / sp.pi ** 2

LOG_BOUND = Fact("logarithm inequality [49]", "ln(1 + x) <= x for x >= 0", "log-bound")
LEMMA2_POINTWISE = Fact("Lemma 2 (pointwise)", "p(z)^2 <= z int_0^z p'^2 <= s int_0^s p'^2",
                        "Lemma 2")
BARRIER_GAP = Fact("barrier region", "B^2 - v1^2 > 0 while |p(s,t)| < B", "hypothesis")
NONNEGATIVE_H = Fact("Ha, Hb >= 0", "Ha >= 0 (|v1| < B) and Hb >= 0 (sum of integrals of squares)",
                     "(31)")


@cache
def poincare_condition(C_: sp.Expr) -> Any:
    """Where int p^2 <= C_ int p'^2 holds for all p with p(0) = 0: C_ >= 4 s^2/pi^2, solved for s."""
    ratio = sp.simplify(C_ * sp.pi ** 2 / (4 * s ** 2))
    if ratio.is_number:
        return sp.true if bool(ratio >= 1) else sp.false
    solved = sp.solve_univariate_inequality(ratio >= 1, s, relational=True)
    return sp.simplify(solved.subs(s, s)) if solved is not None else sp.Ge(ratio, 1)


@cache
def poincare_fact(C_: sp.Expr) -> Fact:
    """The fact C_ int p'^2 - int p^2 >= 0, with the condition on s under which it holds."""
    condition = poincare_condition(C_)
    if condition is not sp.true:
        condition = condition & (s > 0) if condition is not sp.false else condition
        condition = sp.simplify(condition)
    return Fact(f"Poincare with C = {sp.sstr(C_)}", f"int p^2 <= {sp.sstr(C_)} int p'^2 (p(0) = 0)",
                "Poincare-Wirtinger", condition)


def poincare_term(coefficient: sp.Expr, C_: sp.Expr) -> Term:
    """``coefficient * (C_ Ip2 - Ip)``, nonnegative by the Poincare fact."""
    return Term(coefficient, C_ * Ip2 - Ip, poincare_fact(C_))


def young_integral_term(coefficient: sp.Expr, a: sp.Expr, b: sp.Expr) -> Term:
    """``coefficient * int (a p + b pdot)^2``."""
    return Term(coefficient, integral_square(a, b), INTEGRAL_SQUARE)


# --- Lemma 1 ---------------------------------------------------------------------

def lemma1_printed_claim() -> Claim:
    """(5) as printed: psi1 psi2 <= psi1^2/nu + nu psi2^2."""
    return Claim("Lemma 1", "inequality", psi1 * psi2, psi1 ** 2 / nu + nu * psi2 ** 2,
                 (Term(1 / nu, square(psi1 - nu * psi2 / 2), SQUARE),
                  Term(3 * nu / 4, square(psi2), SQUARE)))


def lemma1_sharp_claim() -> Claim:
    """The Young form used in (30), (33), (41), (43): psi1 psi2 <= psi1^2/(2 nu) + nu psi2^2/2."""
    return Claim("Lemma 1 (sharp)", "inequality", psi1 * psi2, psi1 ** 2 / (2 * nu) + nu * psi2 ** 2 / 2,
                 (Term(1 / (2 * nu), square(psi1 - nu * psi2), SQUARE),))


def lemma1_step() -> ProofStep:
    """Lemma 1 (5): true; weaker than the form the proof uses in (30), (33), (41), (43)."""
    printed = lemma1_printed_claim().check()
    sharp = lemma1_sharp_claim().check()
    # the printed form does not imply the sharp one: at psi1 = nu psi2 the sharp form is tight
    tight = sp.simplify((psi1 ** 2 / (2 * nu) + nu * psi2 ** 2 / 2 - psi1 * psi2).subs(psi1, nu * psi2))
    status = Findings(certified=printed.ok and sharp.ok and tight == 0)
    return ProofStep(
        "Lemma 1", "psi1 psi2 <= psi1^2/nu + nu psi2^2 for nu > 0", status,
        "true; the proof mostly uses the sharper psi1 psi2 <= psi1^2/(2nu) + nu psi2^2/2",
        f"printed: slack = (1/nu)(psi1 - nu psi2/2)^2 + (3nu/4) psi2^2 ({printed.describe()}). "
        f"Sharp form: slack = (psi1 - nu psi2)^2/(2nu) ({sharp.describe()}), tight at psi1 = nu psi2, "
        "so it is not a consequence of the printed form with any single nu. Used: sharp form in "
        "(30) (nu = 1), (33), (41) (chi1, chi2), (43) (chi4); printed form in (42) (nu = 1/chi3).",
        None if status.certified else "psi1 psi2 <= psi1^2/(2nu) + nu psi2^2/2")


# --- Lemma 2 and the Poincare-Wirtinger inequality ---------------------------------

def cauchy_schwarz_kernel_ok(degree: int = 3) -> bool:
    """z int_0^z f^2 - (int_0^z f)^2 = (1/2) int int (f(a) - f(b))^2 for a generic polynomial f.

    This is the Lagrange form of Cauchy-Schwarz behind Lemma 2: with f = psi'
    and psi(0) = 0, psi(z)^2 = (int_0^z psi')^2 <= z int_0^z psi'^2.
    """
    zz, a, b = sp.symbols("zz a b", positive=True)
    coeffs = sp.symbols(f"f0:{degree + 1}", real=True)
    f = lambda u: sum(cf * u ** k for k, cf in enumerate(coeffs))
    lhs = zz * sp.integrate(f(a) ** 2, (a, 0, zz)) - sp.integrate(f(a), (a, 0, zz)) ** 2
    rhs = sp.integrate(sp.integrate((f(a) - f(b)) ** 2, (a, 0, zz)), (b, 0, zz)) / 2
    return is_zero(lhs - rhs)


def field_integrals(p: sp.Expr, pdot: sp.Expr, length: sp.Expr, var: sp.Symbol) -> dict[str, sp.Expr]:
    """Exact integrals of a concrete field over [0, length]: Ip, Ip2, Id2, Ipp and boundary values."""
    dp = sp.diff(p, var)
    return {
        "Ip": sp.integrate(p ** 2, (var, 0, length)),
        "Ip2": sp.integrate(dp ** 2, (var, 0, length)),
        "Id2": sp.integrate(pdot ** 2, (var, 0, length)),
        "Ipp": sp.integrate(p * pdot, (var, 0, length)),
        "v1": p.subs(var, length),
        "P": dp.subs(var, length),
    }


def eigenfunction(length: sp.Expr, var: sp.Symbol) -> sp.Expr:
    """sin(pi z/(2 s)): p(0) = 0, p'(s) = 0, the extremal of the Poincare-Wirtinger inequality."""
    return sp.sin(sp.pi * var / (2 * length))


def lemma2_counterexample(length: int = 3) -> dict[str, Any]:
    """int p^2 > s int p'^2 for p = sin(pi z/(2s)) when s > pi^2/4 (here s = 3)."""
    zz = sp.symbols("z", positive=True)
    f = field_integrals(eigenfunction(sp.Integer(length), zz), sp.Integer(0), sp.Integer(length), zz)
    return {"s": length, "p": f"sin(pi z/{2 * length})", "int p^2": f["Ip"],
            "s int p'^2": sp.simplify(length * f["Ip2"]),
            "violated": bool(f["Ip"] > length * f["Ip2"])}


@cache
def lemma2_integrated_family() -> dict[str, Any]:
    """p = sin(pi z/(2s)) for every s: int p^2 - s int p'^2 = s/2 - pi^2/8, zero exactly at s = pi^2/4.

    The sign change is located symbolically (:func:`proofs.decide.sign_changes`): the
    integrated form int p^2 <= s int p'^2 fails for every s > pi^2/4 along this family.
    """
    zz = sp.symbols("z", positive=True)
    f = field_integrals(eigenfunction(s, zz), sp.Integer(0), s, zz)
    gap = sp.factor(sp.simplify(f["Ip"] - s * f["Ip2"]))
    roots = sign_changes(gap, s)
    beyond = bool(gap.subs(s, 2 * roots[0]) > 0) if roots else False
    return {"family": "p = sin(pi z/(2s))", "int p^2 - s int p'^2": gap, "sign change at s": roots,
            "positive beyond": beyond}


def lemma2_step() -> ProofStep:
    """Lemma 2 (6): pointwise, true for every s."""
    kernel = cauchy_schwarz_kernel_ok()
    status = Findings(certified=kernel)
    family = lemma2_integrated_family()
    return ProofStep(
        "Lemma 2", "psi(0,t) = 0 implies psi(z,t)^2 <= s int_0^s psi'^2 dz", status,
        "true pointwise (Cauchy-Schwarz); integrated over [0,s] it gives s^2, not s",
        "psi(z)^2 = (int_0^z psi')^2 <= z int_0^z psi'^2 <= s int_0^s psi'^2; the Lagrange identity "
        "z int f^2 - (int f)^2 = (1/2) int int (f(a)-f(b))^2 is checked by sympy for a generic cubic f. "
        "Integrated over [0,s]: int psi^2 <= s^2 int psi'^2 (even s^2/2 from the z-weighted form). "
        f"The form int psi^2 <= s int psi'^2 used in (33), (42) is false for every s > pi^2/4: along "
        f"{family['family']}, int p^2 - s int p'^2 = {sp.sstr(family['int p^2 - s int p' + chr(39) + '^2'])}, "
        f"zero at s = {', '.join(sp.sstr(r) for r in family['sign change at s'])} and positive beyond "
        f"({family['positive beyond']}).",
        None if status.certified else "psi^2 <= s int psi'^2")


def picone_identity_ok() -> bool:
    """p'^2 - k^2 p^2 = (p' - k cot(kz) p)^2 + d/dz(k cot(kz) p^2) for every smooth p."""
    zz = sp.symbols("z", positive=True)
    k = sp.symbols("k", positive=True)
    p = sp.Function("p")(zz)
    dp = sp.diff(p, zz)
    expr = dp ** 2 - k ** 2 * p ** 2 - (dp - k * sp.cot(k * zz) * p) ** 2 \
        - sp.diff(k * sp.cot(k * zz) * p ** 2, zz)
    return sp.simplify(sp.expand(expr).rewrite(sp.sin)) == 0


def wirtinger_step() -> ProofStep:
    """int_0^s p^2 <= (4 s^2/pi^2) int_0^s p'^2 when p(0) = 0; sharp."""
    zz = sp.symbols("z", positive=True)
    k = sp.pi / (2 * s)
    picone = picone_identity_ok()
    boundary_s = sp.cot(k * s) == 0
    limit0 = sp.limit(k * zz * sp.cot(k * zz), zz, 0) == 1
    f = field_integrals(eigenfunction(s, zz), sp.Integer(0), s, zz)
    sharp = is_zero(f["Ip"] - SHARP_POINCARE * f["Ip2"])
    ok = picone and boundary_s and limit0 and sharp
    return ProofStep(
        "Poincare-Wirtinger", "p(0) = 0 implies int_0^s p^2 <= (4 s^2/pi^2) int_0^s p'^2, sharp",
        Findings(certified=ok),
        "Picone identity with sin(pi z/(2s)); equality at that eigenfunction",
        "with k = pi/(2s): p'^2 - k^2 p^2 = (p' - k cot(kz) p)^2 + (k cot(kz) p^2)' (sympy); integrate over "
        "[0,s]: the boundary term vanishes at s (cot(pi/2) = 0) and at 0, since p(z)^2 k cot(kz) <= "
        "(kz cot kz) int_0^z p'^2 by Lemma 2 and kz cot kz -> 1; hence int p'^2 >= k^2 int p^2. "
        "Equality for p = sin(kz) (sympy: int p^2 = s/2, int p'^2 = pi^2/(8 s)). Consequence: the "
        "constant C in int p^2 <= C int p'^2 is valid iff C >= 4 s^2/pi^2; C = s iff s <= pi^2/4, "
        "C = s^2 always.",
        None if ok else "unproved")


def pi_lower_step(pi_lower: Fraction) -> ProofStep:
    """The rational PI_LOWER of stabcheck.model.conditions is below pi, so 4s^2/PI_LOWER^2 >= 4s^2/pi^2."""
    below = bool(sp.Rational(pi_lower.numerator, pi_lower.denominator) < sp.pi)
    return ProofStep(
        "checker PI_LOWER", f"the checker's PI_LOWER = {pi_lower} < pi", Findings(certified=below, refuted=not below),
        "rational lower bound of pi, so the sharpened C = 4s^2/PI_LOWER^2 is a valid constant",
        f"sympy compares the rational {pi_lower} with pi exactly: {'below' if below else 'NOT below'}; "
        "hence C = 4 s^2/PI_LOWER^2 >= 4 s^2/pi^2.",
        None if below else "choose a rational strictly below pi")


# --- the logarithm inequality of [49] and the tanh facts ----------------------------

def log_bound_ok() -> bool:
    """x - ln(1 + x) vanishes at 0 and has derivative x/(1 + x) >= 0 for x >= 0."""
    xx = sp.symbols("x", nonnegative=True)
    f = xx - sp.log(1 + xx)
    return f.subs(xx, 0) == 0 and is_zero(sp.diff(f, xx) - xx / (1 + xx))


def log_bound_step() -> ProofStep:
    """[49]: ln(B^2/(B^2 - v1^2)) <= v1^2/(B^2 - v1^2) for |v1| < B."""
    ok = log_bound_ok()
    return ProofStep(
        "log-bound", "ln(B^2/(B^2 - v1^2)) <= v1^2/(B^2 - v1^2) for |v1| < B ([49], used in (52))",
        Findings(certified=ok), "ln(1 + x) <= x with x = v1^2/(B^2 - v1^2)",
        "B^2/(B^2 - v1^2) = 1 + x with x = v1^2/(B^2 - v1^2) >= 0; f(x) = x - ln(1+x) has f(0) = 0 and "
        "f'(x) = x/(1+x) >= 0 (sympy).", None if ok else "unproved")


def cosh_facts_ok() -> bool:
    """cosh w - 1 = 2 sinh(w/2)^2 and (e^w + e^-w)^2 - 4 = (e^w - e^-w)^2 (behind (58), (59))."""
    w = sp.symbols("w", real=True)
    one = is_zero((sp.cosh(w) - 1 - 2 * sp.sinh(w / 2) ** 2).rewrite(sp.exp))
    two = is_zero(sp.expand((sp.exp(w) + sp.exp(-w)) ** 2 - 4 - (sp.exp(w) - sp.exp(-w)) ** 2))
    return one and two
