"""Steps (37)-(43): dHb/dt, dHc/dt and the bound on dH/dt.

(37) and the identity inside (42) are integrations by parts: sympy checks that
the integrand, after (1), is an exact z-derivative plus the stated terms, the
boundary term at z = 0 vanishes by (2), and a manufactured exact solution of (1)
reproduces both formulas.  The inequalities use the scalars of
:mod:`proofs.symbols`, with B^2 = Q + v1^2 (Q > 0) substituted for the barrier.
"""

from __future__ import annotations

from functools import lru_cache
from typing import Any

import sympy as sp

from ..core import SQUARE, Claim, Findings, ProofStep, Term, is_zero, square
from ..decide import sign_changes
from ..lemmas import eigenfunction, field_integrals, poincare_term, young_integral_term
from ..symbols import (
    BARRIER,
    ONE,
    B,
    C,
    Id2,
    Ip,
    Ip2,
    Ipp,
    Pds,
    Ps,
    Q,
    T,
    X,
    beta,
    c,
    chi1,
    chi2,
    chi3,
    chi4,
    dd,
    k1,
    k2,
    k3,
    k4,
    m,
    s,
    v1,
    v2,
    v3,
    y,
    zeta,
)

_e = sp.symbols("e", nonnegative=True)   # |beta T - 1| in the two sign cases
_q = B ** 2 - v1 ** 2


# --- (37) and the integration by parts of (42) ---------------------------------------

@lru_cache(maxsize=1)
def integration_by_parts_ok() -> dict[str, bool]:
    """The integrands of dHb/dt and dHc/dt after (1), as z-derivatives plus the stated terms."""
    zz, tt = sp.symbols("z t", real=True)
    p = sp.Function("p")(zz, tt)
    pt, pz = sp.diff(p, tt), sp.diff(p, zz)
    ptt_from_1 = (T * sp.diff(p, zz, 2) - c * pt) / m           # (1)
    hb = zeta * m * pt * ptt_from_1 + zeta * T * pz * sp.diff(pz, tt)
    hb_expected = sp.diff(zeta * T * pt * pz, zz) - c * zeta * pt ** 2
    hc = beta * m * (pt ** 2 + p * ptt_from_1)
    hc_expected = beta * m * pt ** 2 + sp.diff(beta * T * p * pz, zz) - beta * T * pz ** 2 - beta * c * p * pt
    return {"(37)": is_zero(hb - hb_expected), "(42)": is_zero(hc - hc_expected)}


@lru_cache(maxsize=4)
def manufactured_solution_ok(length: int = 2) -> dict[str, bool]:
    """An exact solution of (1) with (2) reproduces (37) and the identity of (42).

    p = e^{lam t} sin(z) with m lam^2 + c lam + T = 0 (m = 1, c = 5, T = 1, real lam),
    zeta = beta = 1: d/dt of the exact Hb, Hc against the formulas.
    """
    zz, tt = sp.symbols("z t", real=True)
    vals = {m: 1, c: 5, T: 1, zeta: 1, beta: 1}
    lam = (-5 + sp.sqrt(21)) / 2
    p = sp.exp(lam * tt) * sp.sin(zz)
    assert is_zero(sp.diff(p, tt, 2) + 5 * sp.diff(p, tt) - sp.diff(p, zz, 2))
    pt, pz = sp.diff(p, tt), sp.diff(p, zz)
    integ = lambda f: sp.integrate(f, (zz, 0, length))
    hb = integ(pt ** 2) / 2 + integ(pz ** 2) / 2
    hc = integ(p * pt)
    hb_formula = (T * pz * pt).subs(zz, length) - c * integ(pt ** 2)
    hc_formula = (m * integ(pt ** 2) + T * (p * pz).subs(zz, length) - T * integ(pz ** 2)
                  - c * integ(p * pt))
    return {"(37)": is_zero(sp.diff(hb, tt) - hb_formula.subs(vals)),
            "(42)": is_zero(sp.diff(hc, tt) - hc_formula.subs(vals))}


def hc_dot() -> sp.Expr:
    """dHc/dt = beta m int pdot^2 + beta T v1 p'(s) - beta T int p'^2 - beta c int p pdot."""
    return beta * m * Id2 + beta * T * v1 * Ps - beta * T * Ip2 - beta * c * Ipp


# --- (38)-(41) -------------------------------------------------------------------------

def claim_38() -> Claim:
    gamma1 = -k1 * v1 - _q * Ps
    return Claim("(38)", "identity", Pds - gamma1, Pds + k1 * v1 + _q * Ps)


def _v2_from_38() -> sp.Expr:
    return Pds + k1 * v1 + _q * Ps


def claim_39() -> Claim:
    rhs = (Pds ** 2 + k1 ** 2 * v1 ** 2 + _q ** 2 * Ps ** 2 + 2 * k1 * Pds * v1 + 2 * k1 * _q * v1 * Ps
           + 2 * _q * Pds * Ps)
    return Claim("(39)", "identity", _v2_from_38() ** 2, rhs)


def hb_dot_40() -> sp.Expr:
    """The right-hand side of (40), in v2 (a symbol) and the boundary values."""
    w = zeta * T
    return (w * v2 ** 2 / (2 * _q) - w * Pds ** 2 / (2 * _q) - w * k1 ** 2 * v1 ** 2 / (2 * _q)
            - w / 2 * _q * Ps ** 2 - w * k1 * Pds * v1 / _q - k1 * w * v1 * Ps - c * zeta * Id2)


def claim_40() -> Claim:
    """(40): (37) rewritten through (39)."""
    lhs = zeta * T * Ps * Pds - c * zeta * Id2
    return Claim("(40)", "identity", lhs, hb_dot_40().subs(v2, _v2_from_38()))


def rhs_41(z1: sp.Expr = v1) -> sp.Expr:
    """(41) as printed, with z1 in the chi1 term (z1 = v1 is the intended reading)."""
    w = zeta * T
    return (w * v2 ** 2 / (2 * _q) - w * Pds ** 2 / (2 * _q) - w * k1 ** 2 * v1 ** 2 / (2 * _q)
            - w / 2 * _q * Ps ** 2 - c * zeta * Id2 + w * k1 * Pds ** 2 / (2 * chi2 * _q)
            + w * k1 * chi2 * v1 ** 2 / (2 * _q) + k1 * w / (2 * chi1 * (B ** 2 - z1 ** 2)) * z1 ** 2
            + k1 * w * chi1 * _q / 2 * Ps ** 2)


def claim_41(z1: sp.Expr = v1) -> Claim:
    w = zeta * T
    terms = (Term(w * k1 / (2 * chi2 * Q), square(Pds + chi2 * v1), SQUARE),
             Term(k1 * w / (2 * chi1 * Q), square(v1 + chi1 * Q * Ps), SQUARE))
    return Claim("(41)", "inequality", hb_dot_40(), rhs_41(z1), terms, BARRIER)


# --- (42) ----------------------------------------------------------------------------

def rhs_42(C_: sp.Expr = s, y_: sp.Expr = ONE, alpha: sp.Expr = beta) -> sp.Expr:
    """(42) with Poincare constant C_, Young factor y_; printed: C = s, y = 1, alpha for beta."""
    return (-(beta * T - alpha * chi3 * c * y_ * C_) * Ip2 + beta * T * v1 * Ps
            + (beta * m + beta * c * y_ / chi3) * Id2)


def claim_42(C_: sp.Expr = s, y_: sp.Expr = ONE, alpha: sp.Expr = beta) -> Claim:
    """(42) certified with y = 1 (printed Lemma 1, nu = 1/chi3) or y = 1/2 (Young with 1/2)."""
    terms: tuple[Term, ...]
    if y_ == 1:
        terms = (poincare_term(beta * c * chi3, C_),
                 young_integral_term(beta * c / chi3, chi3, sp.Rational(1, 2)),
                 Term(3 * beta * c / (4 * chi3), Id2, SQUARE))
    else:
        terms = (poincare_term(beta * c * chi3 * y_, C_),
                 young_integral_term(beta * c * y_ / chi3, chi3, 1))
    return Claim("(42)", "inequality", hc_dot(), rhs_42(C_, y_, alpha), terms)


def claim_42_widest() -> Claim:
    """(42) as printed (alpha = beta, C = s, y = 1) certified on its widest range s <= pi^2.

    slack = (beta c chi3/4)(4 s int p'^2 - int p^2) + (beta c/chi3) int (chi3 p/2 + pdot)^2.
    """
    terms = (poincare_term(beta * c * chi3 / 4, 4 * s),
             young_integral_term(beta * c / chi3, chi3 / 2, 1))
    return Claim("(42)", "inequality", hc_dot(), rhs_42(), terms)


def counterexample_42(length: int = 20) -> dict[str, Any]:
    """s = 20 > pi^2, p = sin(pi z/40), pdot = -p/2, chi3 = beta = c = m = T = 1: (42) fails."""
    zz = sp.symbols("z", positive=True)
    p = eigenfunction(sp.Integer(length), zz)
    f = field_integrals(p, -p / 2, sp.Integer(length), zz)
    vals = {beta: 1, c: 1, m: 1, T: 1, chi3: 1, s: length, Ip: f["Ip"], Ip2: f["Ip2"], Id2: f["Id2"],
            Ipp: f["Ipp"], v1: f["v1"], Ps: f["P"]}
    lhs = hc_dot().subs(vals)
    rhs = rhs_42().subs(vals)
    return {"s": length, "p": f"sin(pi z/{2 * length})", "pdot": "-p/2",
            "chi3 = beta = c = m = T": 1, "dHc/dt": float(lhs), "printed bound": float(rhs),
            "violated": bool(float(lhs) > float(rhs))}


def counterexample_42_alpha() -> dict[str, Any]:
    """alpha read literally (alpha = 0): s = 1, p = z, pdot = -p/2, chi3 = beta = c = m = T = 1."""
    zz = sp.symbols("z", positive=True)
    f = field_integrals(zz, -zz / 2, sp.Integer(1), zz)
    alpha = sp.Symbol("alpha")
    vals = {beta: 1, c: 1, m: 1, T: 1, chi3: 1, s: 1, alpha: 0, Ip2: f["Ip2"], Id2: f["Id2"],
            Ipp: f["Ipp"], v1: f["v1"], Ps: f["P"]}
    lhs = hc_dot().subs(vals)
    rhs = rhs_42(alpha=alpha).subs(vals)
    return {"alpha": 0, "s": 1, "p": "z", "pdot": "-z/2", "dHc/dt": lhs, "printed bound": rhs,
            "violated": bool(lhs > rhs)}


# --- (43) ----------------------------------------------------------------------------

def rhs_30() -> sp.Expr:
    return (-k1 * v1 ** 2 / _q - v1 * Ps - (k2 - sp.Rational(1, 2)) * v2 ** 2 - k3 * v2 ** 2 / _q
            + X - k4 * v3 ** 2 + dd ** 2)


def rhs_43(C_: sp.Expr = s, y_: sp.Expr = ONE) -> sp.Expr:
    """(43) as printed (C = s, y = 1), transcribed term by term."""
    w = zeta * T
    a = sp.Abs(beta * T - 1)
    return (-(k3 - w / 2) * v2 ** 2 / _q - (w / 2 - w * k1 / (2 * chi2)) * Pds ** 2 / _q
            - (beta * T - beta * chi3 * c * y_ * C_) * Ip2 - (k2 - sp.Rational(1, 2)) * v2 ** 2
            - k4 * v3 ** 2 - (c * zeta - beta * m - beta * c * y_ / chi3) * Id2
            - (k1 + w * k1 ** 2 / 2 - w * k1 * chi2 / 2 - k1 * w / (2 * chi1) - a / (2 * chi4)) * v1 ** 2 / _q
            - (w / 2 - k1 * w * chi1 / 2 - a * chi4 / 2) * _q * Ps ** 2 + X + dd ** 2)


def claims_43(C_: sp.Expr = s, y_: sp.Expr = ONE) -> list[tuple[str, Claim]]:
    """(30) + (41) + (42) <= (43), in the two cases beta T >= 1 and beta T <= 1."""
    lhs = rhs_30() + rhs_41() + rhs_42(C_, y_)
    out = []
    for name, beta_value, sign in (("beta T >= 1", (1 + _e) / T, -1), ("beta T <= 1", (1 - _e) / T, 1)):
        subs = {**BARRIER, beta: beta_value}
        terms = (Term(_e / (2 * chi4 * Q), square(v1 + sign * chi4 * Q * Ps), SQUARE),)
        out.append((name, Claim("(43)", "inequality", lhs, rhs_43(C_, y_), terms, subs)))
    return out


def claims() -> dict[str, Claim]:
    return {"(38)": claim_38(), "(39)": claim_39(), "(40)": claim_40(), "(41)": claim_41(),
            "(42)": claim_42(s ** 2), "(43)": claims_43(s ** 2)[0][1], "(43)b": claims_43(s ** 2)[1][1]}


# --- results ----------------------------------------------------------------------

def step_37() -> ProofStep:
    ibp = integration_by_parts_ok()["(37)"]
    mms = manufactured_solution_ok()["(37)"]
    ok = ibp and mms
    return ProofStep("(37)", "dHb/dt = zeta T p'(s) pdot(s) - c zeta int pdot^2",
                     Findings(certified=ok), "integration by parts with (1) and (2)",
                     f"sympy: zeta m pdot pddot + zeta T p' pdot' with (1) equals (zeta T pdot p')' - c zeta "
                     f"pdot^2 ({ibp}); at z = 0, pdot(0,t) = 0 by (2). Manufactured exact solution "
                     f"p = e^(lam t) sin z of (1) (m=1, c=5, T=1): d/dt Hb matches ({mms}).",
                     None if ok else "see evidence")


def step_41() -> ProofStep:
    intended = claim_41(v1).check()
    printed = claim_41(sp.Symbol("z1", real=True)).check()
    z1 = sp.Symbol("z1", real=True)
    point = {z1: 0, v1: sp.Rational(-1, 20), B: sp.Rational(3, 25), Ps: sp.Rational(1, 100), Pds: sp.Rational(1, 20),
             v2: 0, zeta: 1, T: 1, k1: 1, chi1: 1, chi2: 1, c: 1, Id2: 0}
    slack = (rhs_41(z1) - hb_dot_40()).subs(point)
    status = Findings(certified=printed.ok, refuted=not printed.ok and slack < 0, symbol_fix=intended.ok)
    return ProofStep(
        "(41)", "dHb/dt <= ... + k1 zeta T z1^2/(2 chi1 (B^2 - z1^2)) + k1 zeta T chi1 (B^2-v1^2) p'(s)^2/2",
        status, "z1 printed for v1; with v1 it holds by Young with 1/2 (chi1, chi2)",
        f"with v1: slack = (k1 zeta T/(2 chi2 Q))(pdot(s) + chi2 v1)^2 + (k1 zeta T/(2 chi1 Q))(v1 + chi1 Q "
        f"p'(s))^2, Q = B^2 - v1^2: {intended.describe()}. With z1 an independent symbol: "
        f"{printed.describe()}; counterexample z1 = 0, v1 = -1/20, B = 3/25, p'(s) = 1/100, pdot(s) = 1/20, other "
        f"values 0 or 1: slack = {slack} < 0.",
        "... + k1 zeta T v1^2/(2 chi1 (B^2 - v1^2)) + k1 zeta T chi1 (B^2 - v1^2) p'(s)^2/2")


def step_42() -> ProofStep:
    ibp = integration_by_parts_ok()["(42)"]
    mms = manufactured_solution_ok()["(42)"]
    alpha = sp.Symbol("alpha", positive=True)
    literal = claim_42(alpha=alpha).check()
    as_printed = claim_42().check()              # C = s via int p^2 <= s int p'^2
    widest = claim_42_widest().check()           # valid for s <= pi^2
    corrected = claim_42(s ** 2).check()
    cx = counterexample_42()
    cx_alpha = counterexample_42_alpha()
    family = family_42()
    printed_ok = ibp and mms and as_printed.ok and not as_printed.conditions
    refuted = (cx_alpha["violated"] and not literal.ok) or (family["refutes"] and not printed_ok)
    return ProofStep(
        "(42)", "dHc/dt <= -(beta T - alpha chi3 c s) int p'^2 + beta T v1 p'(s) + (beta m + beta c/chi3) "
        "int pdot^2", Findings(certified=printed_ok and literal.ok, refuted=refuted),
        "alpha is beta; with beta the bound holds only for s <= pi^2 (its proof only for s <= pi^2/4)",
        f"identity: dHc/dt = beta m int pdot^2 + beta T v1 p'(s) - beta T int p'^2 - beta c int p pdot "
        f"(integration by parts {ibp}, manufactured solution {mms}). alpha read literally: "
        f"{literal.describe()}; counterexample {cx_alpha}. With beta, the printed route (Lemma 1 with "
        f"nu = 1/chi3, then int p^2 <= s int p'^2): {as_printed.describe()}. Widest certificate "
        f"(beta c chi3/4)(4s int p'^2 - int p^2) + (beta c/chi3) int (chi3 p/2 + pdot)^2: "
        f"{widest.describe()}. Counterexample family for every s > pi^2: {family['text']}; at s = 20: {cx}. "
        f"With C = s^2: {corrected.describe()}.",
        "dHc/dt <= -(beta T - beta chi3 c s^2) int p'^2 + beta T v1 p'(s) + (beta m + beta c/chi3) int pdot^2 "
        "(so tau2 = beta T - beta chi3 c s^2 in (48)); sharpened: -(beta T - beta chi3 c C/2) int p'^2 + "
        "... + (beta m + beta c/(2 chi3)) int pdot^2 with C = 4 s^2/pi^2")


@lru_cache(maxsize=1)
def family_42() -> dict[str, Any]:
    """p = sin(pi z/(2s)), pdot = -lam p: (42) as printed (alpha = beta) fails for every s > pi^2.

    bound - dHc/dt = beta c (chi3 s int p'^2 + int pdot^2/chi3 + int p pdot), least over lam at
    lam = chi3/2, where it is beta c chi3 (pi^2 - s)/8: the sign changes at s = pi^2.
    """
    zz = sp.symbols("z", positive=True)
    lam = sp.symbols("lam", positive=True)
    p = eigenfunction(s, zz)
    f = field_integrals(p, -lam * p, s, zz)
    vals = {Ip: f["Ip"], Ip2: f["Ip2"], Id2: f["Id2"], Ipp: f["Ipp"], v1: f["v1"], Ps: f["P"]}
    slack = sp.expand(sp.simplify((rhs_42() - hc_dot()).subs(vals)))
    stationary = is_zero(sp.diff(slack, lam).subs(lam, chi3 / 2))
    least = sp.factor(slack.subs(lam, chi3 / 2))
    roots = sign_changes(least, s)
    beyond = bool(least.subs(s, 2 * roots[0]).is_negative) if roots else False
    text = (f"{{'p': 'sin(pi z/(2s))', 'pdot': '-(chi3/2) p', 'bound - dHc/dt': '{sp.sstr(least)}', 'least over "
            f"pdot = -lam p at lam = chi3/2': {stationary}, 'sign change at s': {[sp.sstr(r) for r in roots]}, "
            f"'violated beyond': {beyond}}}")
    return {"slack": least, "roots": roots, "refutes": bool(stationary and beyond and roots == (sp.pi ** 2,)),
            "text": text}


def step_43() -> ProofStep:
    printed = [cl.check() for _, cl in claims_43(s, 1)]
    general = [cl.check() for _, cl in claims_43(C, y)]
    ok = all(c_.ok for c_ in printed + general)
    return ProofStep(
        "(43)", "dH/dt <= -(k3 - zeta T/2) v2^2/(B^2-v1^2) - ... + (1/omega_x)(eta N - 1) xdot + d^2",
        Findings(certified=ok),
        "(30)+(41)+(42) plus Young on (beta T - 1) v1 p'(s); the three v1 p'(s) terms are combined soundly",
        "v1 p'(s) terms: -v1 p' (Ha, (30)), -k1 zeta T v1 p' (Hb, bounded in (41) with chi1), +beta T v1 p' "
        "(Hc, (42)); the remaining (beta T - 1) v1 p' <= |beta T - 1| (v1^2/(2 chi4 Q) + chi4 Q p'^2/2). "
        "Certificate (two cases of the sign of beta T - 1): slack = (|beta T - 1|/(2 chi4 Q))(v1 -+ chi4 Q "
        f"p'(s))^2: {printed[0].describe()}; for a general Poincare constant C and Young factor y in (42) "
        f"as well: {all(c_.ok for c_ in general)}. Inherits (42)'s range of validity in s.",
        None if ok else "see evidence")


def steps() -> list[ProofStep]:
    """Steps (37)-(43)."""
    cl = claims()

    def ident(step: str, claim: Claim, text: str, reason: str) -> ProofStep:
        cert = claim.check()
        return ProofStep(step, text, Findings(certified=cert.ok), reason,
                         f"sympy: {cert.describe()}.", None if cert.ok else "see evidence")

    return [
        step_37(),
        ident("(38)", cl["(38)"], "v2 = pdot(s) + k1 v1 + (B^2 - v1^2) p'(s)", "identity from (8), (12)"),
        ident("(39)", cl["(39)"], "v2^2 = pdot^2 + k1^2 v1^2 + (B^2-v1^2)^2 p'^2 + 2 k1 pdot v1 + "
              "2 k1 (B^2-v1^2) v1 p' + 2 (B^2-v1^2) pdot p'", "identity (square of (38))"),
        ident("(40)", cl["(40)"], "dHb/dt = zeta T v2^2/(2(B^2-v1^2)) - ... - k1 zeta T v1 p'(s) - c zeta int "
              "pdot^2", "identity: zeta T p' pdot from (39)"),
        step_41(),
        step_42(),
        step_43(),
    ]
