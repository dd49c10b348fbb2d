"""Every `error` (and every misprint's literal reading) evaluated numerically, independently of sympy.

Integrals by scipy quadrature of the concrete functions; the PDE enters through
pddot = (T p'' - c pdot)/m, not through the audit's integration by parts.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import sympy as sp
from scipy.integrate import quad

from proofs.steps import conclusion, derivatives, design, lyapunov, theorem


def integral(f, a: float, b: float) -> float:
    return quad(f, a, b, limit=2000)[0]


def test_33_counterexample_s3() -> None:
    s = 3.0
    k = math.pi / (2 * s)
    p = lambda z: math.sin(k * z)
    dp = lambda z: k * math.cos(k * z)
    lhs = integral(lambda z: p(z) * p(z), 0, s)               # |Hc|/(beta m) with pdot = p
    rhs = s / 2 * integral(lambda z: dp(z) ** 2, 0, s) + integral(lambda z: p(z) ** 2, 0, s) / 2
    assert lhs > rhs + 0.1
    assert lyapunov.counterexample_33()["violated"]


def test_lemma2_integrated_with_constant_s_fails_beyond_pi2_over_4() -> None:
    for s in (2.6, 3.0, 10.0):
        k = math.pi / (2 * s)
        ip = integral(lambda z, k=k: math.sin(k * z) ** 2, 0, s)
        ip2 = integral(lambda z, k=k: (k * math.cos(k * z)) ** 2, 0, s)
        assert ip > s * ip2
    s = 2.4          # below pi^2/4 = 2.467 the constant s is valid for this (extremal) function
    k = math.pi / (2 * s)
    assert integral(lambda z: math.sin(k * z) ** 2, 0, s) <= s * integral(lambda z: (k * math.cos(k * z)) ** 2, 0, s)


def test_42_counterexample_s20() -> None:
    s, beta, c, m, T, chi3 = 20.0, 1.0, 1.0, 1.0, 1.0, 1.0
    k = math.pi / (2 * s)
    p = lambda z: math.sin(k * z)
    pd = lambda z: -chi3 / 2 * p(z)
    ddp = lambda z: -k * k * p(z)
    pdd = lambda z: (T * ddp(z) - c * pd(z)) / m
    hc_dot = beta * m * integral(lambda z: pd(z) ** 2 + p(z) * pdd(z), 0, s)   # d/dt beta m int p pdot
    dp_s = k * math.cos(k * s)
    bound = (-(beta * T - beta * chi3 * c * s) * integral(lambda z: (k * math.cos(k * z)) ** 2, 0, s)
             + beta * T * p(s) * dp_s + (beta * m + beta * c / chi3) * integral(lambda z: pd(z) ** 2, 0, s))
    assert hc_dot > bound + 1.0
    assert derivatives.counterexample_42()["violated"]


def test_42_alpha_literal_counterexample() -> None:
    # alpha = 0, s = 1, p = z, pdot = -z/2, all constants 1
    hc_dot = integral(lambda z: 0.25 * z * z + z * (0 - (-z / 2)), 0, 1)     # m pdot^2 + p (T p'' - c pdot)
    bound = -(1.0) * integral(lambda z: 1.0, 0, 1) + 1 * 1 * 1 + (1 + 1) * integral(lambda z: z * z / 4, 0, 1)
    assert hc_dot > bound
    assert derivatives.counterexample_42_alpha()["violated"]


def test_theorem_p2_not_bounded_by_energy() -> None:
    for n in (10, 100, 1000):
        energy = integral(lambda z, n=n: math.cos(n * z) ** 2, 0, 1)                 # int p_n'^2
        assert energy <= 0.5 + 1 / (4 * n) + 1e-12
        assert abs(-n * math.sin(n * math.pi / (2 * n))) == n               # |p_n''| at z = pi/(2n)
    assert theorem.p2_counterexample()["unbounded curvature"]


def test_rho_is_not_a_positive_constant() -> None:
    rho0 = 0.01
    rho = lambda t: rho0 + integral(lambda u: (u * u * math.cos(u) - 1) * math.exp(-(t - u)), 0, t)
    assert rho(math.pi) < 0
    assert abs(rho(60.0)) > 1000
    assert conclusion.rho_along_path()["negative"]


def test_misprints_read_literally_fail() -> None:
    # (28): M v3 (eta eps - eps) vs M v3 (eta eps - epsbar): difference M v3 (epsbar - eps)
    M, v3, eps, epsbar = 1.0, 1.0, 2.0, 1.0
    assert M * v3 * (epsbar - eps) != 0
    assert design.step_28().status.value == "misprint"
    # (41) with z1 = 0: the chi1 term vanishes and the bound fails
    zT, k1, chi1, chi2, B, v1, P, pds = 1.0, 1.0, 1.0, 1.0, 0.12, -0.05, 0.01, 0.05
    Q = B * B - v1 * v1
    exact_cross = -zT * k1 * pds * v1 / Q - k1 * zT * v1 * P
    bound_cross = (zT * k1 * pds ** 2 / (2 * chi2 * Q) + zT * k1 * chi2 * v1 ** 2 / (2 * Q)
                   + k1 * zT * chi1 * Q * P ** 2 / 2)
    assert exact_cross > bound_cross
    # (52) with z1 near B and v1 = 0: -tau1 ln(B^2/(B^2 - z1^2)) makes the bound negative
    tau1, z1 = 1.0, 0.119
    assert -tau1 * math.log(B * B / (B * B - z1 * z1)) + 0.0 < 0.0
    # (59) read literally (d uo/d uo = 1): |ub| <= uM/2 fails at ub = uM; the intended bound holds
    uM = 0.25
    assert abs(uM) > uM / 2
    w = np.linspace(-10, 10, 200001)
    assert float(np.max(np.abs(w) / np.cosh(w) ** 2)) < 0.5


# --- the families behind the thresholds, the gaps and Theorem 1, re-evaluated numerically -----------

def _eigen_integrals(s: float, lam: float) -> tuple[float, float, float, float]:
    """int p^2, int p'^2, int pdot^2, int p pdot for p = sin(pi z/(2s)), pdot = lam p, by quadrature."""
    k = math.pi / (2 * s)
    ip = integral(lambda z: math.sin(k * z) ** 2, 0, s)
    ip2 = integral(lambda z: (k * math.cos(k * z)) ** 2, 0, s)
    return ip, ip2, lam * lam * ip, lam * ip


def test_33_threshold_is_pi2_over_4() -> None:
    """(33)'s first inequality along pdot = p: bound - |Hc|/(beta m) = pi^2/16 - s/4 changes sign at pi^2/4."""
    threshold = math.pi ** 2 / 4
    for s in (threshold * 0.99, threshold * 1.01, 1.0, 5.0):
        ip, ip2, id2, ipp = _eigen_integrals(s, 1.0)
        slack = s / 2 * ip2 + id2 / 2 - ipp
        assert slack == pytest.approx(math.pi ** 2 / 16 - s / 4, abs=1e-9)
        assert (slack > 0) == (s < threshold)
    family = lyapunov.family_33()
    assert family["refutes"] and family["roots"] == (sp.pi ** 2 / 4,)


def _slack_42_along_family(s: float, chi3: float) -> float:
    """bound (42) - dHc/dt for p = sin(pi z/(2s)), pdot = -(chi3/2) p, with pddot from the PDE (1)."""
    beta = c = m = T = 1.0
    k = math.pi / (2 * s)

    def p(z: float) -> float:
        return math.sin(k * z)

    def pd(z: float) -> float:
        return -chi3 / 2 * p(z)

    def pdd(z: float) -> float:                       # (1): m pddot = T p'' - c pdot
        return (T * (-k * k * p(z)) - c * pd(z)) / m

    hc_dot = beta * m * integral(lambda z: pd(z) ** 2 + p(z) * pdd(z), 0, s)
    ip2 = integral(lambda z: (k * math.cos(k * z)) ** 2, 0, s)
    id2 = integral(lambda z: pd(z) ** 2, 0, s)
    bound = -(beta * T - beta * chi3 * c * s) * ip2 + (beta * m + beta * c / chi3) * id2   # v1 p'(s) = 0
    return bound - hc_dot


def test_42_threshold_is_pi2() -> None:
    """(42) as printed along pdot = -(chi3/2) p: slack = beta c chi3 (pi^2 - s)/8, through the PDE by quadrature."""
    for chi3 in (0.5, 2.0):
        for s in (math.pi ** 2 * 0.99, math.pi ** 2 * 1.01, 3.0):
            assert _slack_42_along_family(s, chi3) == pytest.approx(chi3 * (math.pi ** 2 - s) / 8, abs=1e-8)
    family = derivatives.family_42()
    assert family["refutes"] and family["roots"] == (sp.pi ** 2,)


def test_lemma2_integrated_threshold() -> None:
    from proofs.lemmas import lemma2_integrated_family
    for s in (math.pi ** 2 / 4 * 0.99, math.pi ** 2 / 4 * 1.01):
        ip, ip2, _, _ = _eigen_integrals(s, 0.0)
        assert (ip > s * ip2) == (s > math.pi ** 2 / 4)
    assert lemma2_integrated_family()["sign change at s"] == (sp.pi ** 2 / 4,)


def test_nussbaum_family_makes_H_unbounded() -> None:
    """Integrate dH/dt = -sigma H + (eta N(x) - 1) xdot + rho0 along the loops numerically: H >= 0 and grows."""
    import numpy as np

    from proofs.steps import nussbaum
    x0, x1 = 2 * math.pi - 0.5, 2 * math.pi + 0.5
    eta_lo = 1 / x1 ** 2
    xs = np.linspace(x0, x1, 10001)
    N = xs ** 2 * np.cos(xs)
    assert N.min() > 1 and (eta_lo * N).max() <= 1
    A = integral(lambda x: x * x * math.cos(x), x0, x1) * (1 - eta_lo)
    assert A == pytest.approx(nussbaum.loop_gain()["A float"], rel=1e-10)
    sigma, rho0, H, steps = 1.0, 0.0, 0.0, 400
    history = {}
    for k in range(1, 301):
        for start, end, eta in ((x0, x1, 1.0), (x1, x0, eta_lo)):
            dt = 1 / (2 * k) / steps
            xdot = (end - start) / (1 / (2 * k))
            x = start + (end - start) * (np.arange(steps) + 0.5) / steps
            X = (eta * x ** 2 * np.cos(x) - 1) * xdot
            assert X.min() >= 0
            for value in X:                                   # exact for piecewise-constant X
                H = H * math.exp(-sigma * dt) + (value + rho0) * (1 - math.exp(-sigma * dt)) / sigma
        history[k] = H
    assert min(history.values()) >= 0
    for n in (100, 300):
        assert history[n] >= float(nussbaum.lower_bound(n)) * (1 - 1e-3)
    assert history[300] > 2.5 * history[100]


def _layer_slope(z: float, n: float, s: float = 1.0) -> float:
    """p_n'(z) for p_n = (n/6)(z - s)^3 (1 - (s - z)/h)^4, h = n^(-1/2)."""
    h = n ** -0.5
    return (n / 6) * (3 * (z - s) ** 2 * (1 - (s - z) / h) ** 4 + (z - s) ** 3 * 4 * (1 - (s - z) / h) ** 3 / h)


def test_epsbar_family_numerically() -> None:
    """p_n = (n/6)(z - s)^3 (1 - (s - z)/h)^4, h = n^(-1/2): int p'^2 -> 0 while the third derivative at s is n."""
    s = 1.0
    for n in (100.0, 10000.0):
        h = n ** -0.5
        energy = integral(lambda z, n=n: _layer_slope(z, n) ** 2, s - h, s)
        assert energy == pytest.approx(1 / (90090 * math.sqrt(n)), rel=1e-6)
        e = 1e-5 * h                                  # third derivative at s: a one-sided difference of p'
        third = (_layer_slope(s, n) - 2 * _layer_slope(s - e, n) + _layer_slope(s - 2 * e, n)) / e ** 2
        assert third == pytest.approx(n, rel=1e-2)
    family = theorem.epsbar_family()
    assert family["refutes"] and family["epsbar"] == "-B**2*M*T*n/m"


def test_paper_gains_against_the_search_layer() -> None:
    """Theorem 1's computation (inside proofs) agrees with stabcheck.search.reduction.decide."""
    from proofs.steps.reduction import paper_gains_subsets
    from stabcheck.model.conditions import CONDITION_NAMES, CONDITION_SETS
    from stabcheck.model.params import PAPER_GAINS, PAPER_PLANT
    from stabcheck.search.reduction import decide
    ours = paper_gains_subsets()
    without = [n for n in CONDITION_NAMES if n != "lemma3"]
    for name, cs in CONDITION_SETS.items():
        assert decide(cs, PAPER_PLANT, PAPER_GAINS, subset=without).feasible is True
        assert ours[name]["(44)-(51)"]["feasible"] is True
        joint = decide(cs, PAPER_PLANT, PAPER_GAINS).feasible
        assert ours[name]["(44)-(51) + Lemma 3"]["feasible"] is joint
        assert joint is (name == "sharpened")
