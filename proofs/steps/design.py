"""Steps (10)-(30): the barrier function, the virtual controls, the auxiliary system, Ha.

Identities are checked with the boundary signals as functions of t
(y1 = p(s,t), P = p'(s,t), u_b, x, d), the boundary condition (3) replacing
pddot(s,t), and the chain rule done by sympy.
"""

from __future__ import annotations

import sympy as sp

from ..core import DEFINITION, SQUARE, Claim, Findings, ProofStep, Term, is_zero, square
from ..symbols import (
    PD,
    PP,
    Y1,
    Y2,
    B,
    M,
    P,
    Ps,
    T,
    X,
    d,
    dd,
    eps,
    epsbar,
    eta,
    g,
    gamma1_of,
    gamma2_of,
    k1,
    k2,
    k3,
    k4,
    kappa,
    mu,
    omega_x,
    on_trajectory,
    t,
    ub,
    ubs,
    uM,
    uo,
    v1,
    v2,
    v3,
    y1,
    y2,
)

E = sp.Function("epsilon", real=True)(t)      # the control law epsilon(t) of (18)
G = sp.Function("gamma2", real=True)(t)       # gamma2 as an unknown signal, for (15)
Nx = sp.symbols("N", real=True)               # N(x)


def _q(v: sp.Expr) -> sp.Expr:
    return B ** 2 - v ** 2


def _traj(expr: sp.Expr) -> sp.Expr:
    """Evaluate a function of (Y1, Y2, P_s, Pdot'_s) on the time signals."""
    return expr.subs({Y1: y1, Y2: y2, PP: P, PD: sp.diff(P, t)}, simultaneous=True)


# --- (10)-(13) -------------------------------------------------------------------

def ha1_of(v: sp.Expr) -> sp.Expr:
    """(10): Ha1 = (1/2) ln(B^2/(B^2 - v1^2))."""
    return sp.log(B ** 2 / _q(v)) / 2


def claim_11() -> Claim:
    """(11): dHa1/dt = v1 y2/(B^2 - v1^2)."""
    return Claim("(11)", "identity", sp.diff(ha1_of(y1), t), y1 * y2 / _q(y1))


def claim_13() -> Claim:
    """(13): v1 (v2 + gamma1)/(B^2 - v1^2) with (12) substituted."""
    lhs = v1 * (v2 + gamma1_of(v1, Ps)) / _q(v1)
    rhs = -k1 * v1 ** 2 / _q(v1) - v1 * Ps + v1 * v2 / _q(v1)
    return Claim("(13)", "identity", lhs, rhs)


def _v2_signal() -> sp.Expr:
    return y2 - gamma1_of(y1, P)


def claim_15() -> Claim:
    """(15): dHa2/dt with M pddot(s) = -T p'(s) + u + d and u = v3 + gamma2."""
    v2t = _v2_signal()
    lhs = on_trajectory(sp.diff(ha1_of(y1) + M * v2t ** 2 / 2, t))
    v3t = uo - G
    rhs = (-k1 * y1 ** 2 / _q(y1) - y1 * P + y1 * v2t / _q(y1)
           + v2t * (-T * P + v3t + G - M * sp.diff(gamma1_of(y1, P), t) + d))
    return Claim("(15)", "identity", lhs, rhs)


def claim_17() -> Claim:
    """(17): (15) with gamma2 from (16)."""
    v2t = _v2_signal()
    gamma2t = _traj(gamma2_of(Y1, Y2, PP, PD))
    lhs = on_trajectory(sp.diff(ha1_of(y1) + M * v2t ** 2 / 2, t))
    v3t = uo - gamma2t
    rhs = (-k1 * y1 ** 2 / _q(y1) - y1 * P - k2 * v2t ** 2 - k3 * v2t ** 2 / _q(y1)
           + v2t * v3t + v2t * d)
    return Claim("(17)", "identity", lhs, rhs)


def mu_of() -> sp.Expr:
    """(20): mu on the time signals (partials of gamma2 in y1, y2, p'(s), pdot'(s))."""
    gam = gamma2_of(Y1, Y2, PP, PD)
    return _traj(sp.diff(gam, Y2) * (uo - T * PP) + M * sp.diff(gam, Y1) * Y2
                 + M * sp.diff(gam, PP) * PD + M * sp.diff(gam, PD) * sp.Symbol("__Pdd"))\
        .subs(sp.Symbol("__Pdd"), sp.diff(P, t, 2))


def claim_19() -> Claim:
    """(19)-(20): M dv3/dt = M eta (-kappa ub + epsilon) - mu - (d gamma2/d y2) d."""
    gamma2t = _traj(gamma2_of(Y1, Y2, PP, PD))
    v3t = uo - gamma2t
    lhs = on_trajectory(M * sp.diff(v3t, t)).subs(sp.diff(ub, t), E - kappa * ub)
    eta_t = sp.diff(uo, ub)
    g_t = _traj(sp.diff(gamma2_of(Y1, Y2, PP, PD), Y2))
    rhs = M * eta_t * (-kappa * ub + E) - mu_of() - g_t * d
    return Claim("(19)", "identity", lhs, rhs)


def claim_21() -> Claim:
    """(21): eta = d uo/d ub = 4/(e^{ub/uM} + e^{-ub/uM})^2."""
    w = sp.symbols("w", real=True)
    lhs = sp.diff(uM * sp.tanh(w / uM), w)
    rhs = 4 / (sp.exp(w / uM) + sp.exp(-w / uM)) ** 2
    return Claim("(21)", "identity", lhs.rewrite(sp.exp), rhs)


# --- (27)-(30): scalar form ---------------------------------------------------------

def _ha2_dot() -> sp.Expr:
    """(17) in scalars."""
    return -k1 * v1 ** 2 / _q(v1) - v1 * Ps - k2 * v2 ** 2 - k3 * v2 ** 2 / _q(v1) + v2 * v3 + v2 * dd


def _m_v3_dot() -> sp.Expr:
    """(19) in scalars: M v3dot = M eta(-kappa ub + eps) - mu - g d."""
    return M * eta * (-kappa * ubs + eps) - mu - g * dd


def epsbar_of() -> sp.Expr:
    """(23): epsbar = eta kappa ub + mu/M - kappa4 v3/M - v2/M - g^2 v3/(2M)."""
    return eta * kappa * ubs + mu / M - k4 * v3 / M - v2 / M - g ** 2 * v3 / (2 * M)


def _ha_common() -> sp.Expr:
    return (-k1 * v1 ** 2 / _q(v1) - v1 * Ps - k2 * v2 ** 2 - k3 * v2 ** 2 / _q(v1) - k4 * v3 ** 2
            + v2 * dd - g ** 2 * v3 ** 2 / 2 - g * v3 * dd)


def claim_27() -> Claim:
    """(27): dHa/dt = dHa2/dt + M v3 v3dot, rewritten with +- M v3 epsilon."""
    W = sp.symbols("W", real=True)
    return Claim("(27)", "identity", _ha2_dot() + v3 * W,
                 _ha2_dot() + v3 * (W + M * eps) - M * v3 * eps)


def _ha_dot() -> sp.Expr:
    """dHa/dt = (17) + v3 M v3dot with (19), and mu eliminated through (23)."""
    mu_from_23 = sp.solve(sp.Eq(epsbar, epsbar_of()), mu)[0]
    return (_ha2_dot() + v3 * _m_v3_dot()).subs(mu, mu_from_23)


def claim_28(printed: bool = True) -> Claim:
    """(28): as printed M v3 (eta eps - eps); intended M v3 (eta eps - epsbar)."""
    last = eps if printed else epsbar
    return Claim("(28)", "identity", _ha_dot(), _ha_common() + M * v3 * (eta * eps - last))


def claim_29() -> Claim:
    """(29): (28) with eps = N(x) epsbar (22)."""
    return Claim("(29)", "identity", _ha_dot().subs(eps, Nx * epsbar),
                 _ha_common() + M * v3 * epsbar * (eta * Nx - 1))


def claim_30() -> Claim:
    """(30): with xdot = omega_x M v3 epsbar (25) the Nussbaum term is X; Young on v2 d and g v3 d."""
    lhs = _ha_common() + X
    rhs = (-k1 * v1 ** 2 / _q(v1) - v1 * Ps - (k2 - sp.Rational(1, 2)) * v2 ** 2 - k3 * v2 ** 2 / _q(v1)
           + X - k4 * v3 ** 2 + dd ** 2)
    return Claim("(30)", "inequality", lhs, rhs,
                 (Term(sp.Rational(1, 2), square(v2 - dd), SQUARE),
                  Term(sp.Rational(1, 2), square(g * v3 + dd), SQUARE)))


def claims() -> dict[str, Claim]:
    """Every claim of this section, by step."""
    return {"(11)": claim_11(), "(13)": claim_13(), "(15)": claim_15(), "(17)": claim_17(),
            "(19)": claim_19(), "(21)": claim_21(), "(27)": claim_27(), "(28)": claim_28(False),
            "(29)": claim_29(), "(30)": claim_30()}


# --- results ----------------------------------------------------------------------

def _identity_step(step: str, claim: Claim, text: str, reason: str, evidence: str) -> ProofStep:
    cert = claim.check()
    status = Findings(certified=cert.ok)
    return ProofStep(step, text, status, reason if cert.ok else "identity fails",
                     f"{evidence} {cert.describe()}.", None if cert.ok else "see evidence")


def _definition(step: str, text: str, reason: str, evidence: str) -> ProofStep:
    return ProofStep(step, text, DEFINITION, reason, evidence)


def step_10() -> ProofStep:
    """(10): Ha1 >= 0 on |v1| < B, and Ha1 -> oo as v1^2 -> B^2 (the barrier)."""
    Qs = sp.symbols("Q", positive=True)
    ha1 = sp.log(1 + v1 ** 2 / Qs) / 2      # B^2 = Q + v1^2
    nonneg = bool(sp.simplify(1 + v1 ** 2 / Qs - 1).is_nonnegative)
    blows_up = sp.limit(sp.log(1 + sp.Integer(1) / Qs), Qs, 0, "+") == sp.oo
    ok = nonneg and blows_up and is_zero(ha1 - ha1_of(v1).subs(B, sp.sqrt(Qs + v1 ** 2)))
    return ProofStep("(10)", "Ha1 = (1/2) ln(B^2/(B^2 - v1^2))", Findings(certified=ok),
                     "a barrier: >= 0 on |v1| < B, -> oo as |v1| -> B",
                     "with B^2 = Q + v1^2, Q > 0: Ha1 = (1/2) ln(1 + v1^2/Q) >= 0, and ln(1 + 1/Q) -> oo "
                     "as Q -> 0+ (sympy). Needs |p(s,0)| < B, which Theorem 1 does not state.",
                     None if ok else "unproved")


def step_28() -> ProofStep:
    """(28): printed M v3 (eta eps - eps); the algebra gives M v3 (eta eps - epsbar)."""
    printed = claim_28(True).check()
    intended = claim_28(False).check()
    point = {v1: 0, v2: 0, v3: 1, Ps: 0, dd: 0, g: 0, eta: 1, eps: 2, epsbar: 1, mu: 0, ubs: 0, B: 1, M: 1}
    gap_at_point = (claim_28(True).rhs - claim_28(True).lhs).subs(point)
    status = Findings(certified=printed.ok, refuted=not printed.ok and gap_at_point != 0,
                      symbol_fix=intended.ok)
    reason = {"verified": "identity", "misprint": "eps printed where epsbar is meant"}.get(
        status.status().value, "neither form is an identity")
    return ProofStep(
        "(28)", "dHa/dt = ... + M v3 (eta eps - eps) - kappa4 v3^2 + v2 d - g^2 v3^2/2 - g v3 d "
        "(g = d gamma2/d y2)", status, reason,
        f"substituting (19) and (23) into (27): printed form: {printed.describe()}; with epsbar: "
        f"{intended.describe()}. Counterexample to the printed form: v3 = M = 1, eta = 1, eps = 2, "
        f"epsbar = 1, other signals 0: printed RHS - true dHa/dt = {gap_at_point} (it is M v3 (epsbar - eps)).",
        "dHa/dt = -k1 v1^2/(B^2-v1^2) - v1 p'(s) - k2 v2^2 - k3 v2^2/(B^2-v1^2) + M v3 (eta eps - epsbar) "
        "- k4 v3^2 + v2 d - g^2 v3^2/2 - g v3 d")


def step_24() -> ProofStep:
    """(24): N(x) = x^2 cos x has limsup = +oo and liminf = -oo of (1/n) int_0^n N."""
    n, yy = sp.symbols("n y", real=True)
    integral = sp.integrate(yy ** 2 * sp.cos(yy), (yy, 0, n))
    closed = is_zero(integral - (n ** 2 * sp.sin(n) + 2 * n * sp.cos(n) - 2 * sp.sin(n)))
    kk = sp.symbols("k", positive=True, integer=True)
    up = sp.simplify((integral / n).subs(n, sp.pi / 2 + 2 * kk * sp.pi))
    down = sp.simplify((integral / n).subs(n, 3 * sp.pi / 2 + 2 * kk * sp.pi))
    ok = closed and sp.limit(up, kk, sp.oo) == sp.oo and sp.limit(down, kk, sp.oo) == -sp.oo
    even = is_zero((integral / n).subs(n, -n) - integral / n)
    ok = ok and even
    return ProofStep("(24)", "N(x) = x^2 cos(x) is a Nussbaum function", Findings(certified=ok),
                     "(1/n) int_0^n N -> +oo along pi/2 + 2k pi, -oo along 3pi/2 + 2k pi",
                     f"sympy: int_0^n y^2 cos y dy = n^2 sin n + 2n cos n - 2 sin n; along n = pi/2 + 2k pi "
                     f"(1/n) int = {sp.sstr(up)} -> +oo, along 3pi/2 + 2k pi {sp.sstr(down)} -> -oo; "
                     "(1/n) int_0^n N is even in n, so the same holds as n -> -oo.",
                     None if ok else "unproved")


def step_30() -> ProofStep:
    """(30): Young with its factor 1/2 (not the printed Lemma 1) on v2 d; a square for g v3 d."""
    cert = claim_30().check()
    # (25): M v3 epsbar (eta N - 1) = (1/omega_x)(eta N - 1) xdot with xdot = omega_x M v3 epsbar
    xdot = omega_x * M * v3 * epsbar
    nussbaum = is_zero(M * v3 * epsbar * (eta * Nx - 1) - (eta * Nx - 1) * xdot / omega_x)
    ok = cert.ok and nussbaum
    return ProofStep(
        "(30)", "dHa/dt <= -k1 v1^2/(B^2-v1^2) - v1 p'(s) - (k2 - 1/2) v2^2 - k3 v2^2/(B^2-v1^2) "
        "+ (1/omega_x)(eta N - 1) xdot - k4 v3^2 + d^2", Findings(certified=ok),
        "slack = (v2 - d)^2/2 + (g v3 + d)^2/2; uses Young with 1/2, not the printed Lemma 1",
        f"from (29) with (25) (sympy: M v3 epsbar (eta N - 1) = (eta N - 1) xdot/omega_x: {nussbaum}); "
        f"{cert.describe()}. The printed Lemma 1 gives v2 d <= v2^2/nu + nu d^2; matching the "
        "coefficient 1/2 of v2^2 needs nu >= 2 and then d^2 would carry >= 2 + 1/2, so (30) uses "
        "v2 d <= v2^2/2 + d^2/2 (Lemma 1 in its sharp form, nu = 1).",
        None if ok else "see evidence")


def steps() -> list[ProofStep]:
    """Steps (10)-(30)."""
    c = claims()
    out = [
        step_10(),
        _identity_step("(11)", c["(11)"], "dHa1/dt = v1 v1dot/(B^2 - v1^2) = v1 y2/(B^2 - v1^2) = "
                       "v1 (v2 + gamma1)/(B^2 - v1^2)", "identity (chain rule, v1dot = y2 = v2 + gamma1)",
                       "sympy differentiates (10) along y1(t) = p(s,t);"),
        _definition("(12)", "gamma1 = -k1 v1 - (B^2 - v1^2) p'(s,t)", "definition (used in (13), (38))",
                    "a definition; its consequences are checked in (13) and (38)."),
        _identity_step("(13)", c["(13)"], "dHa1/dt = -k1 v1^2/(B^2-v1^2) - v1 p'(s) + v1 v2/(B^2-v1^2)",
                       "identity", "sympy, (12) substituted into (11);"),
        _definition("(14)", "Ha2 = Ha1 + M v2^2/2", "definition; >= 0 with (10)",
                    "a definition; nonnegative where Ha1 is."),
        _identity_step("(15)", c["(15)"], "dHa2/dt = (13) + v2 (-T p'(s) + v3 + gamma2 - M gamma1dot + d)",
                       "identity with the boundary condition (3)",
                       "sympy, with M pddot(s,t) = u + d - T p'(s,t) and u = v3 + gamma2 (9);"),
        _definition("(16)", "gamma2 = -k2 v2 - k3 v2/(B^2-v1^2) - v1/(B^2-v1^2) + T p'(s) + M gamma1dot",
                    "definition; gamma1dot contains pdot'(s,t)",
                    "a definition; gamma1dot = -k1 y2 + 2 y1 y2 p'(s) - (B^2 - y1^2) pdot'(s,t), so the "
                    "control needs the boundary slope rate pdot'(s,t) (and mu in (20) its derivative)."),
        _identity_step("(17)", c["(17)"], "dHa2/dt = -k1 v1^2/(B^2-v1^2) - v1 p'(s) - k2 v2^2 - "
                       "k3 v2^2/(B^2-v1^2) + v2 v3 + v2 d", "identity", "sympy, (16) into (15);"),
        _definition("(18)", "ubdot = eps - kappa ub", "definition (auxiliary system)",
                    "a definition; used in (19)."),
        _identity_step("(19)", c["(19)"], "M v3dot = M eta (-kappa ub + eps) - mu - (d gamma2/d y2) d, "
                       "with mu as in (20)", "identity (chain rule through gamma2(y1, y2, p'(s), pdot'(s)))",
                       "sympy differentiates v3 = uo(ub) - gamma2 along the signals, with (3) and (18), "
                       "and compares with (19)-(20); note mu contains pddot'(s,t), a third derivative;"),
        _definition("(20)", "mu = g (uo - T p'(s)) + M gamma2_y1 y2 + M gamma2_p' pdot'(s) + "
                    "M gamma2_pdot' pddot'(s)", "definition, checked inside (19)",
                    "a definition; (19) is an identity with it (see (19))."),
        _identity_step("(21)", c["(21)"], "eta = d uo/d ub = 4/(e^{ub/uM} + e^{-ub/uM})^2 > 0",
                       "identity; eta = sech^2(ub/uM) in (0, 1]", "sympy;"),
        _definition("(22)", "eps = N(x) epsbar", "definition", "a definition; used in (29)."),
        _definition("(23)", "epsbar = eta kappa ub + mu/M - k4 v3/M - v2/M - g^2 v3/(2M)", "definition",
                    "a definition; used in (28)."),
        step_24(),
        _definition("(25)", "xdot = omega_x M v3 epsbar", "definition", "a definition; used in (30)."),
        _definition("(26)", "Ha = Ha2 + M v3^2/2", "definition; >= 0", "a definition; nonnegative."),
        _identity_step("(27)", c["(27)"], "dHa/dt = dHa2/dt + M v3 v3dot = (17) + v3 (M v3dot + M eps) - "
                       "M v3 eps", "identity", "sympy;"),
        step_28(),
        _identity_step("(29)", c["(29)"], "dHa/dt = ... + M v3 epsbar (eta N(x) - 1) - ...",
                       "identity (from (28) with epsbar, and (22))", "sympy, eps = N epsbar in corrected (28);"),
        step_30(),
    ]
    return out
