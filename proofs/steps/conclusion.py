"""Steps (52)-(61) and Theorem 1: from (43) to the bound (61).

(52)-(54) are certified inequalities in the scalars of :mod:`proofs.symbols`,
with the decay rates tau1..tau4, sigma3 as positive symbols and sigma3 <= each
rate encoded by a substitution.  (55)-(56) are the comparison lemma and the
definition of rho; (57)-(59) are tanh facts; (60)-(61) chain Lemma 2 with (36).
"""

from __future__ import annotations

import math
from typing import Any

import sympy as sp

from ..core import INTEGRAL_SQUARE, SQUARE, Claim, Fact, Findings, ProofStep, Term, is_zero, square
from ..lemmas import LEMMA2_POINTWISE, LOG_BOUND, NONNEGATIVE_H, cosh_facts_ok
from ..symbols import Hb_of, Id2, Ip2, L, M, Pds, Ps, Q, T, X, dd, k4, m, s, v1, v2, v3, zeta
from . import nussbaum
from .conditions import ASSUMPTION1

tau1, tau2, tau3, tau4, sigma3, rho0, sigma = sp.symbols("tau1 tau2 tau3 tau4 sigma3 rho0 sigma",
                                                         positive=True)
c44, c45, c46 = sp.symbols("c44 c45 c46", nonnegative=True)
_e = sp.symbols("e1:6", nonnegative=True)
LOG_NONNEG = Fact("ln(B^2/(B^2-v1^2)) >= 0", "the barrier term is nonnegative", "(10)")
FACT36 = Fact("(36)", "sigma1 (Ha + Hb) <= H <= sigma2 (Ha + Hb)", "(36)")
FACT56 = Fact("(56)", "H(t) <= H(0) e^{-sigma t} + rho/sigma", "(56)")


def lhs_52() -> sp.Expr:
    """(43) written with the condition quantities (see :mod:`.conditions`)."""
    return (-c44 * v2 ** 2 / Q - c45 * Pds ** 2 / Q - tau2 * Ip2 - tau4 * v2 ** 2 - k4 * v3 ** 2
            - tau3 * Id2 - tau1 * v1 ** 2 / Q - c46 * Q * Ps ** 2 + X + dd ** 2)


def rhs_52(log_term: sp.Expr = L) -> sp.Expr:
    return -tau1 * log_term - tau2 * Ip2 - tau3 * Id2 + rho0 - tau4 * v2 ** 2 - k4 * v3 ** 2 + X


def claim_52(log_term: sp.Expr = L) -> Claim:
    terms = (Term(tau1, v1 ** 2 / Q - L, LOG_BOUND), Term(c44 / Q, square(v2), SQUARE),
             Term(c45 / Q, square(Pds), SQUARE), Term(c46 * Q, square(Ps), SQUARE),
             Term(1, rho0 - dd ** 2, ASSUMPTION1))
    return Claim("(52)", "inequality", lhs_52(), rhs_52(log_term), terms)


def _ha() -> sp.Expr:
    return L / 2 + M * v2 ** 2 / 2 + M * v3 ** 2 / 2


#: sigma3 = min(2 tau1, 2 tau4/M, 2 k4/M, 2 tau2/(zeta T), 2 tau3/(zeta m)) <= each rate
MIN_SUBS = {tau1: sigma3 / 2 + _e[0], tau4: M * (sigma3 + _e[1]) / 2, k4: M * (sigma3 + _e[2]) / 2,
            tau2: zeta * T * (sigma3 + _e[3]) / 2, tau3: zeta * m * (sigma3 + _e[4]) / 2}


def claim_53(rates: tuple[sp.Expr, ...] | None = None) -> Claim:
    """(53) with sigma3 = min of the five rates (default: as printed)."""
    r = rates or (2 * tau1, 2 * tau4 / M, 2 * k4 / M, 2 * tau2 / (zeta * T), 2 * tau3 / (zeta * m))
    terms = (Term((r[0] - sigma3) / 2, L, LOG_NONNEG), Term((r[1] - sigma3) * M / 2, square(v2), SQUARE),
             Term((r[2] - sigma3) * M / 2, square(v3), SQUARE),
             Term((r[3] - sigma3) * zeta * T / 2, Ip2, INTEGRAL_SQUARE),
             Term((r[4] - sigma3) * zeta * m / 2, Id2, INTEGRAL_SQUARE))
    return Claim("(53)", "inequality", rhs_52(), -sigma3 * (_ha() + Hb_of()) + X + rho0, terms, MIN_SUBS)


def claim_54() -> Claim:
    Ha, Hb, H = sp.symbols("H_a H_b H", nonnegative=True)
    sigma2 = sp.symbols("sigma2", positive=True)
    return Claim("(54)", "inequality", -sigma3 * (Ha + Hb) + X + rho0, -sigma3 / sigma2 * H + X + rho0,
                 (Term(sigma3 / sigma2, sigma2 * (Ha + Hb) - H, FACT36),))


def claims() -> dict[str, Claim]:
    return {"(52)": claim_52(), "(53)": claim_53(), "(54)": claim_54()}


# --- (55)-(56): the comparison lemma and rho -----------------------------------------

def comparison_ok() -> dict[str, bool]:
    """(55): (H e^{sigma t})' = (Hdot + sigma H) e^{sigma t}; int_0^t rho0 e^{sigma tau}; rearrangement."""
    t, tau = sp.symbols("t tau", nonnegative=True)
    H = sp.Function("H")(t)
    J, H0 = sp.symbols("J H_0", real=True)
    ox = sp.symbols("omega_x", positive=True)
    product = is_zero(sp.diff(H * sp.exp(sigma * t), t) - (sp.diff(H, t) + sigma * H) * sp.exp(sigma * t))
    integral = is_zero(sp.integrate(rho0 * sp.exp(sigma * tau), (tau, 0, t)) - rho0 * (sp.exp(sigma * t) - 1) / sigma)
    integrated = sp.exp(-sigma * t) * (H0 + J / ox + rho0 * (sp.exp(sigma * t) - 1) / sigma)
    printed = H0 * sp.exp(-sigma * t) + sp.exp(-sigma * t) / ox * J + rho0 / sigma * (1 - sp.exp(-sigma * t))
    return {"product rule": product, "integral": integral, "rearrangement": is_zero(integrated - printed)}


def rho_identity_ok() -> bool:
    """(56): the right side of (55) equals H(0) e^{-sigma t} + rho/sigma - rho0 e^{-sigma t}/sigma."""
    t = sp.symbols("t", nonnegative=True)
    J, H0 = sp.symbols("J H_0", real=True)   # J = int_0^t (eta N - 1) xdot e^{sigma tau} dtau
    ox = sp.symbols("omega_x", positive=True)
    rhs55 = H0 * sp.exp(-sigma * t) + sp.exp(-sigma * t) / ox * J + rho0 / sigma * (1 - sp.exp(-sigma * t))
    rho = rho0 + sigma / ox * J * sp.exp(-sigma * t)     # e^{-sigma (t - tau)} = e^{-sigma t} e^{sigma tau}
    return is_zero(rhs55 - (H0 * sp.exp(-sigma * t) + rho / sigma - rho0 * sp.exp(-sigma * t) / sigma))


def rho_along_path(times: tuple[float, ...] = (math.pi, 20.0, 40.0, 60.0), rho0_value: float = 0.01
                   ) -> dict[str, Any]:
    """rho(t) of (56) for the admissible signals x(tau) = tau, eta = 1, sigma = omega_x = 1.

    rho(t) = rho0 + int_0^t (tau^2 cos tau - 1) e^{-(t - tau)} dtau, by adaptive quadrature.
    """
    from scipy.integrate import quad

    def rho(tt: float) -> float:
        value, _ = quad(lambda u: (u * u * math.cos(u) - 1) * math.exp(-(tt - u)), 0, tt, limit=2000)
        return rho0_value + value
    values = {f"{tt:g}": rho(tt) for tt in times}
    return {"x": "tau", "eta": 1, "sigma": 1, "omega_x": 1, "rho0": rho0_value, "rho(t)": values,
            "negative": min(values.values()) < 0,
            "growing": abs(values[f"{times[-1]:g}"]) > 100 * abs(values[f"{times[1]:g}"]) or
            max(abs(v) for v in values.values()) > 1000}


# --- (57)-(59) ---------------------------------------------------------------------

def tanh_bounds_ok() -> dict[str, bool]:
    w = sp.symbols("w", real=True)
    sat = is_zero((1 - sp.tanh(w) ** 2 - 1 / sp.cosh(w) ** 2).rewrite(sp.exp))
    eta_le_1 = is_zero(1 - 4 / (sp.exp(w) + sp.exp(-w)) ** 2
                       - (sp.exp(w) - sp.exp(-w)) ** 2 / (sp.exp(w) + sp.exp(-w)) ** 2)
    wp = sp.symbols("w", nonnegative=True)
    # 2|w| <= cosh(w)^2:  cosh^2 - 2w = (sinh^2 - w^2) + (w - 1)^2, and sinh w >= w for w >= 0
    split = is_zero((sp.cosh(wp) ** 2 - 2 * wp - (sp.sinh(wp) ** 2 - wp ** 2) - (wp - 1) ** 2).rewrite(sp.exp))
    sinh_ge = is_zero(sp.diff(sp.sinh(wp) - wp, wp) - (sp.cosh(wp) - 1)) and cosh_facts_ok()
    return {"(57)": sat, "(58)": eta_le_1, "(59)": split and sinh_ge}


def eta_ub_maximum() -> float:
    """max over w of |w| sech(w)^2 (so |ub eta| <= this * uM): attained where 2 w tanh w = 1."""
    import scipy.optimize as so
    root = so.brentq(lambda w: 2 * w * math.tanh(w) - 1, 0.1, 2.0)
    return root / math.cosh(root) ** 2


# --- (60)-(61) ---------------------------------------------------------------------

def claims_60() -> list[Claim]:
    p2 = sp.symbols("p2", nonnegative=True)            # p(z,t)^2
    Ha, Hbs, H = sp.symbols("H_a H_b H", nonnegative=True)
    sigma1 = sp.symbols("sigma1", positive=True)
    return [
        Claim("(60)", "inequality", zeta * T / (2 * s) * p2, zeta * T / 2 * Ip2,
              (Term(zeta * T / (2 * s), s * Ip2 - p2, LEMMA2_POINTWISE),)),
        Claim("(60)", "inequality", zeta * T / 2 * Ip2, Hb_of(), (Term(zeta * m / 2, Id2, INTEGRAL_SQUARE),)),
        Claim("(60)", "inequality", Hbs, H / sigma1,
              (Term(1 / sigma1, H - sigma1 * (Ha + Hbs), FACT36), Term(1, Ha, NONNEGATIVE_H))),
    ]


def claims_61() -> list[Claim]:
    p2 = sp.symbols("p2", nonnegative=True)
    H, H0 = sp.symbols("H H_0", nonnegative=True)
    rho = sp.symbols("rho", real=True)
    sigma1 = sp.symbols("sigma1", positive=True)
    f = sp.symbols("f", nonnegative=True)                # e^{-sigma t} = 1/(1 + f), t >= 0
    decay = 1 / (1 + f)
    k = 2 * s / (zeta * sigma1 * T)
    fact60 = Fact("(60)", "(zeta T/(2s)) p^2 <= H/sigma1", "(60)")
    return [
        Claim("(61)", "inequality", p2, k * (H0 * decay + rho / sigma),
              (Term(k, H - sigma1 * zeta * T / (2 * s) * p2, fact60),
               Term(k, H0 * decay + rho / sigma - H, FACT56))),
        Claim("(61)", "inequality", k * (H0 * decay + rho / sigma), k * (H0 + rho / sigma),
              (Term(k * H0, 1 - decay, Fact("e^{-sigma t} <= 1", "t >= 0", "algebra")),)),
    ]


def step_52() -> ProofStep:
    intended = claim_52().check()
    Lz = sp.symbols("L_z1", nonnegative=True)
    printed = claim_52(Lz).check()
    point = {v1: 0, Lz: 1, tau1: 1, dd: 1, rho0: 1, v2: 0, v3: 0, Ps: 0, Pds: 0, Ip2: 0, Id2: 0, X: 0,
             c44: 0, c45: 0, c46: 0, tau2: 1, tau3: 1, tau4: 1, k4: 1, Q: 1}
    slack = (rhs_52(Lz) - lhs_52()).subs(point)
    status = Findings(certified=printed.ok, refuted=not printed.ok and slack < 0, symbol_fix=intended.ok)
    return ProofStep(
        "(52)", "dH/dt <= -tau1 ln(B^2/(B^2 - z1^2)) - tau2 int p'^2 - tau3 int pdot^2 + rho0 - tau4 v2^2 "
        "- k4 v3^2 + (1/omega_x)(eta N - 1) xdot", status,
        "z1 printed for v1; with v1 it follows from ln(1+x) <= x and dropping the (44)-(46) terms",
        f"with v1: slack = tau1 (v1^2/Q - ln(B^2/Q)) + c44 v2^2/Q + c45 pdot(s)^2/Q + c46 Q p'(s)^2 + "
        f"(rho0 - d^2): {intended.describe()}. With z1 independent: {printed.describe()}; at v1 = 0, "
        f"ln(B^2/(B^2-z1^2)) = 1, d^2 = rho0 = 1, other terms 0: slack = {slack} < 0.",
        "dH/dt <= -tau1 ln(B^2/(B^2 - v1^2)) - tau2 int p'^2 - tau3 int pdot^2 + rho0 - tau4 v2^2 - k4 v3^2 "
        "+ (1/omega_x)(eta N - 1) xdot")


def step_56() -> ProofStep:
    """(56): true with rho = rho(t); a constant rho does not follow from (54) (the family of :mod:`.nussbaum`)."""
    identity = rho_identity_ok()
    path = rho_along_path()
    family = nussbaum.unbounded_family()
    return ProofStep(
        "(56)", "H(t) <= H(0) e^{-sigma t} + rho/sigma with a constant rho > 0 (as (32) states), rho = rho0 + "
        "(sigma/omega_x) int_0^t (eta N - 1) xdot e^{-sigma(t-tau)} dtau",
        Findings(certified=False, inference_refuted=identity and family["refutes"]),
        "true with rho = rho(t); a constant rho does not follow from (54): a family meeting its premises "
        "has H unbounded",
        f"sympy: right side of (55) = H(0) e^(-sigma t) + rho/sigma - rho0 e^(-sigma t)/sigma ({identity}), so "
        f"the inequality holds with the t-dependent rho(t). The formula does not make rho positive: along "
        f"x(tau) = tau, eta = 1, {path}. Nor does (54) make it bounded ('Lemma 3 in [50]'): "
        f"{nussbaum.describe()} The Nussbaum argument also needs the solution to exist on [0, oo), and its "
        "bound depends on x(0) and the trajectory.",
        "H(t) <= H(0) e^{-sigma t} + rho(t)/sigma for t in [0, t_f); a constant rho = sup rho(t) < oo needs a "
        "hypothesis that excludes a time-varying control coefficient eta (the family above has eta in "
        "[eta_lo, 1], eta_lo > 0) and t_f = oo")


def steps() -> list[ProofStep]:
    """Steps (52)-(61)."""
    c53 = claim_53().check()
    c54 = claim_54().check()
    comp = comparison_ok()
    tanh = tanh_bounds_ok()
    peak = eta_ub_maximum()
    c60 = [cl.check() for cl in claims_60()]
    c61 = [cl.check() for cl in claims_61()]
    ok60 = all(x.ok for x in c60)
    return [
        step_52(),
        ProofStep("(53)", "dH/dt <= -sigma3 (Ha + Hb) + (1/omega_x)(eta N - 1) xdot + rho0, sigma3 = min(2 tau1, "
                  "2 tau4/M, 2 k4/M, 2 tau2/(zeta T), 2 tau3/(zeta m))", Findings(certified=c53.ok),
                  "term by term: each rate times its part of Ha + Hb, sigma3 the smallest",
                  f"slack = (2tau1 - sigma3) L/2 + (2tau4/M - sigma3) M v2^2/2 + (2k4/M - sigma3) M v3^2/2 + "
                  f"(2tau2/(zeta T) - sigma3) zeta T int p'^2/2 + (2tau3/(zeta m) - sigma3) zeta m int pdot^2/2, "
                  f"coefficients >= 0 since sigma3 is the minimum: {c53.describe()}.",
                  None if c53.ok else "see evidence"),
        ProofStep("(54)", "dH/dt <= -sigma H + (1/omega_x)(eta N - 1) xdot + rho0, sigma = sigma3/sigma2",
                  Findings(certified=c54.ok), "uses the upper half H <= sigma2 (Ha + Hb) of (36)",
                  f"slack = (sigma3/sigma2)(sigma2 (Ha + Hb) - H): {c54.describe()}.",
                  None if c54.ok else "see evidence"),
        ProofStep("(55)", "H(t) <= H(0) e^{-sigma t} + (e^{-sigma t}/omega_x) int_0^t (eta N - 1) xdot e^{sigma tau} "
                  "+ (rho0/sigma)(1 - e^{-sigma t})", Findings(certified=all(comp.values())),
                  "comparison lemma: (H e^{sigma t})' <= ((1/omega_x)(eta N - 1) xdot + rho0) e^{sigma t}",
                  f"sympy: {comp}; integrating the differential inequality over [0, t] (monotonicity of "
                  "the integral) gives (55). Holds on the interval of existence of the solution.",
                  None if all(comp.values()) else "see evidence"),
        step_56(),
        ProofStep("(57)", "|uo(ub)| = uM |tanh(ub/uM)| <= uM", Findings(certified=tanh["(57)"]),
                  "1 - tanh^2 = sech^2 > 0; holds for every ub, whatever the proof",
                  f"sympy: 1 - tanh(w)^2 - sech(w)^2 = 0 ({tanh['(57)']}).", None if tanh["(57)"] else "x"),
        ProofStep("(58)", "|d uo/d ub| = 4/(e^{ub/uM} + e^{-ub/uM})^2 <= 1", Findings(certified=tanh["(58)"]),
                  "(e^w + e^-w)^2 - 4 = (e^w - e^-w)^2 >= 0",
                  f"sympy: 1 - 4/(e^w + e^-w)^2 = (e^w - e^-w)^2/(e^w + e^-w)^2 ({tanh['(58)']}).",
                  None if tanh["(58)"] else "x"),
        step_59(tanh, peak),
        ProofStep("(60)", "(zeta T/(2s)) p(z,t)^2 <= (zeta T/2) int p'^2 <= Hb <= H/sigma1",
                  Findings(certified=ok60), "Lemma 2 (pointwise), Hb's other term >= 0, (36)",
                  "three certified links: " + "; ".join(x.describe() for x in c60) + ".",
                  None if ok60 else "see evidence"),
        ProofStep("(61)", "|p(z,t)| <= sqrt((2s/(zeta sigma1 T)) [H(0) + rho/sigma]) for all (z,t) in [0,s] x [0,oo), "
                  "rho a constant", Findings(certified=False, inference_refuted=all(x.ok for x in c61)
                                             and nussbaum.unbounded_family()["refutes"]),
                  "valid pointwise in t with rho(t); uniform only if sup_t rho(t) < oo, which (56) does not give",
                  "from (60) and (56): " + "; ".join(x.describe() for x in c61) + ". With rho = rho(t) from "
                  "(56) this is a bound at each t; along the family of (56), which meets every premise, rho(t) = "
                  "sigma (H(t) - H(0) e^{-sigma t}) + rho0 e^{-sigma t} is unbounded, so the right side is too.",
                  "|p(z,t)| <= sqrt((2s/(zeta sigma1 T)) [H(0) e^{-sigma t} + rho(t)/sigma]); uniform in t "
                  "under sup_t rho(t) < oo"),
    ]


def step_59(tanh: dict[str, bool], peak: float) -> ProofStep:
    """(59): printed d uo/d uo; read literally (= 1) the bound |ub| <= uM/2 fails at ub = uM.

    With d uo/d ub it holds."""
    ub_, uM_ = sp.symbols("u_b u_M", positive=True)
    u = sp.Symbol("u_o", real=True)
    literal_factor = sp.diff(u, u)                                         # d uo/d uo
    literal = literal_factor * ub_                                         # printed left side: |(d uo/d uo) ub|
    at = {ub_: uM_}                                                        # ub = uM
    literal_fails = bool(sp.simplify((literal - uM_ / 2).subs(at)) > 0)
    return ProofStep(
        "(59)", "|(d uo(ub)/d uo) ub| = |4 ub/(e^{ub/uM} + e^{-ub/uM})^2| <= uM/2",
        Findings(certified=False, refuted=literal_fails, symbol_fix=tanh["(59)"]),
        "d uo/d uo printed for d uo/d ub; the bound itself holds (sharp constant 0.4477 uM)",
        f"read literally, d uo/d uo = {literal_factor} (sympy), so the left side is |ub|, and at ub = uM it is "
        f"uM > uM/2 ({literal_fails}). With d uo/d ub (w = ub/uM): |ub eta| <= uM/2 iff 2|w| <= cosh(w)^2; "
        f"cosh^2 w - 2w = (sinh^2 w - w^2) + (w - 1)^2 for w >= 0 and sinh w >= w (its derivative cosh w - 1 = "
        f"2 sinh^2(w/2) >= 0): {tanh['(59)']}. max_w |w| sech^2 w = {peak:.6f} < 1/2.",
        "|ub d uo/d ub| = |4 ub/(e^{ub/uM} + e^{-ub/uM})^2| <= uM/2 (indeed <= 0.4478 uM)")
