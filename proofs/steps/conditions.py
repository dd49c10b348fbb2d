"""Steps (44)-(51): the gain conditions are the coefficients of (43).

(43) is rewritten as  -c44 v2^2/Q - c45 pdot(s)^2/Q - tau2 int p'^2 - tau4 v2^2
- k4 v3^2 - tau3 int pdot^2 - tau1 v1^2/Q - c46 Q p'(s)^2 + X + d^2  with the
expressions of :func:`proofs.symbols.condition_quantities`; sympy confirms the
rewriting, so (44)-(46) >= 0 make the first, second and eighth terms droppable
and (47)-(50) > 0 are the decay rates used in (52)-(53).
"""

from __future__ import annotations

import sympy as sp

from ..core import Fact, ProofStep, Status, Term, certify, is_zero
from ..symbols import ONE, B, C, Id2, Ip2, Pds, Ps, X, condition_quantities, dd, k4, s, v1, v2, v3, y
from .derivatives import rhs_43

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
    out = []
    for name, (term, relation, role) in ROLE.items():
        ok = printed and general
        out.append(ProofStep(
            name, f"{sp.sstr(q[name])} {relation}", Status.VERIFIED if ok else Status.ERROR,
            f"the negated coefficient of {term} in (43); {role}",
            f"sympy: (43) minus its rewriting with (44)-(50) as coefficients simplifies to 0 (printed "
            f"constants: {printed}; general Poincare constant C and Young factor y: {general}). Sound "
            "as printed where (42) is, i.e. s <= pi^2; see (42) for the corrected tau2, tau3.",
            None if ok else "see evidence"))
    D = sp.symbols("D", positive=True)
    dabs = sp.symbols("dabs", nonnegative=True)       # |d|
    cert = certify(dabs ** 2, D ** 2, (Term(D + dabs, D - dabs, ASSUMPTION1),))
    out.append(ProofStep(
        "(51)", "rho0 = max(d^2) = D^2 < +oo", Status.VERIFIED if cert.ok else Status.ERROR,
        "d^2 <= D^2 by Assumption 1 (a bound; 'max' is sup <= D^2)",
        f"D^2 - d^2 = (D + |d|)(D - |d|) >= 0: {cert.describe()}. Only d^2 <= rho0 is used (in (52)).",
        None if cert.ok else "see evidence"))
    return out
