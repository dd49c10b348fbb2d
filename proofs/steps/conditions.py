"""Steps (44)-(51): the gain conditions are the coefficients of (43).

(43) is rewritten as  -c44 v2^2/Q - c45 pdot(s)^2/Q - tau2 int p'^2 - tau4 v2^2
- k4 v3^2 - tau3 int pdot^2 - tau1 v1^2/Q - c46 Q p'(s)^2 + X + d^2  with the
expressions of :func:`proofs.symbols.condition_quantities`; sympy confirms the
rewriting, so (44)-(46) >= 0 make the first, second and eighth terms droppable
and (47)-(50) > 0 are the decay rates used in (52)-(53).
"""

from __future__ import annotations

import sympy as sp

from ..core import Fact, Findings, ProofStep, Term, certify, is_zero
from ..decide import nonnegative, sign_changes
from ..lemmas import SHARP_POINCARE
from ..symbols import ONE, B, C, Id2, Ip2, Pds, Ps, X, chi3, condition_quantities, dd, k4, s, v1, v2, v3, y
from .derivatives import family_42, rhs_43

ASSUMPTION1 = Fact("Assumption 1", "|d(t)| <= D", "Assumption 1")

#: which term of (43) each condition is the (negated) coefficient of
ROLE = {
    "(44)": ("v2^2/(B^2 - v1^2)", ">= 0", "dropped in (52)"),
    "(45)": ("pdot(s)^2/(B^2 - v1^2)", ">= 0", "dropped in (52)"),
    "(46)": ("(B^2 - v1^2) p'(s)^2", ">= 0", "dropped in (52)"),
    "(47)": ("v1^2/(B^2 - v1^2)", "> 0", "tau1, the rate of the barrier term in (52)"),
    "(48)": ("int p'^2", "> 0", "tau2; its form inherits (42)'s constant"),
    "(49)": ("int pdot^2", "> 0", "tau3; its form inherits (42)'s Young factor"),
    "(50)": ("v2^2", "> 0", "tau4"),
}


def rewritten_43(C_: sp.Expr = s, y_: sp.Expr = ONE) -> sp.Expr:
    """(43) rebuilt from the condition quantities (44)-(50)."""
    q = condition_quantities(C_, y_)
    gap = B ** 2 - v1 ** 2
    return (-q["(44)"] * v2 ** 2 / gap - q["(45)"] * Pds ** 2 / gap - q["(48)"] * Ip2 - q["(50)"] * v2 ** 2
            - k4 * v3 ** 2 - q["(49)"] * Id2 - q["(47)"] * v1 ** 2 / gap - q["(46)"] * gap * Ps ** 2
            + X + dd ** 2)


def coefficients_match(C_: sp.Expr = s, y_: sp.Expr = ONE) -> bool:
    """sympy: (43) as transcribed equals its rewriting through (44)-(50)."""
    return is_zero(rhs_43(C_, y_) - rewritten_43(C_, y_))


def steps() -> list[ProofStep]:
    """Steps (44)-(51)."""
    printed = coefficients_match()
    general = coefficients_match(C, y)
    q = condition_quantities()
    family = family_42()
    # (48)-(49) bound beta c |int p pdot| by beta c (a int p'^2 + b int pdot^2): valid for all fields iff
    # 4ab >= K = 4s^2/pi^2 (rows "checker <mode>: C, y in (48)-(49)"); printed a = chi3 s, b = 1/chi3
    printed_pair = sp.factor(4 * (chi3 * s) * (1 / chi3) - SHARP_POINCARE)
    with_corrected_48 = sp.factor(4 * (chi3 * s ** 2) * (1 / chi3) - SHARP_POINCARE)
    roots = sign_changes(printed_pair, s)
    out: list[ProofStep] = []
    for name, (term, relation, role) in ROLE.items():
        ok = printed and general
        findings = Findings(certified=ok)
        extra = ""
        if name == "(48)":
            findings = Findings(certified=ok and nonnegative(printed_pair), refuted=family["refutes"])
            extra = (f" As a rate, tau2 needs (42) with a = chi3 s, b = 1/chi3, valid for every field iff "
                     f"4ab - 4s^2/pi^2 = {sp.sstr(printed_pair)} >= 0, i.e. iff s <= "
                     f"{', '.join(sp.sstr(r) for r in roots)}; counterexample family (that of (42)), violating it "
                     f"for every larger s: {family['text']}. The constant s is Lemma 2's (misused), so "
                     f"the error is (48)'s: with "
                     "tau2 = beta T - beta chi3 c s^2 the printed (49) is valid for every s (see (49)).")
        elif name == "(49)":
            findings = Findings(certified=ok and nonnegative(with_corrected_48))
            extra = (f" With (48) corrected to tau2 = beta T - beta chi3 c s^2, the pair is valid for every s: "
                     f"4ab - 4s^2/pi^2 = {sp.sstr(with_corrected_48)} >= 0 ({nonnegative(with_corrected_48)}).")
        out.append(ProofStep(
            name, f"{sp.sstr(q[name])} {relation}: the negated coefficient of {term} in a valid bound on dH/dt",
            findings, f"the negated coefficient of {term} in (43); {role}"
            + ("; valid only for s <= pi^2" if name == "(48)" else ""),
            f"sympy: (43) minus its rewriting with (44)-(50) as coefficients simplifies to 0 (printed "
            f"constants: {printed}; general Poincare constant C and Young factor y: {general}).{extra}",
            "tau2 = beta T - beta chi3 c s^2 (corrected) or beta T - beta chi3 c C/2 with C = 4 s^2/pi^2 and "
            "tau3 = c zeta - beta m - beta c/(2 chi3) (sharpened)" if name == "(48)" else None))
    D = sp.symbols("D", positive=True)
    dabs = sp.symbols("dabs", nonnegative=True)       # |d|
    cert = certify(dabs ** 2, D ** 2, (Term(D + dabs, D - dabs, ASSUMPTION1),))
    out.append(ProofStep(
        "(51)", "rho0 = max(d^2) = D^2 < +oo", Findings(certified=cert.ok),
        "d^2 <= D^2 by Assumption 1 (a bound; 'max' is sup <= D^2)",
        f"D^2 - d^2 = (D + |d|)(D - |d|) >= 0: {cert.describe()}. Only d^2 <= rho0 is used (in (52)).",
        None if cert.ok else "see evidence"))
    return out
